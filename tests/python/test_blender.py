"""omg's .bvh, .glb and .usda imported by Blender's own importers (PyPI bpy 5.0.1): bone names and
pose-bone head positions at sampled frames must match omg's reference joint positions."""
from __future__ import annotations

import math

import numpy as np
import pytest

import common

import bpy  # noqa: E402  (a missing bpy is an error, not a skip)

FORMATS = ["bvh", "glb", "usda"]


def reset_scene(fps: float):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    ifps = int(round(fps))
    scene.render.fps = ifps
    scene.render.fps_base = ifps / fps  # effective rate fps / fps_base == fps (1.0 for integer fps)
    return scene


def import_file(fmt: str, path, fps: float):
    if fmt == "bvh":
        res = bpy.ops.import_anim.bvh(filepath=str(path), global_scale=1.0, rotate_mode='NATIVE',
                                      axis_forward='-Z', axis_up='Y', frame_start=1,
                                      update_scene_fps=True, update_scene_duration=True)
    elif fmt == "glb":
        res = bpy.ops.import_scene.gltf(filepath=str(path), bone_heuristic='BLENDER', guess_original_bind_pose=True)
    else:
        res = bpy.ops.wm.usd_import(filepath=str(path), import_skeletons=True, set_frame_range=True)
    assert res == {'FINISHED'}, f"{fmt} import of {path} returned {res}"


def blender_frame(fmt: str, i: int, fps: float, scene) -> float:
    """Blender frame at which reference frame i appears."""
    if fmt == "bvh":      # io_anim_bvh: BVH frame i -> frame_start + i, frame_start = 1
        return i + 1.0
    if fmt == "usda":     # Blender USD: time code == Blender frame; omg writes frame i at time code i+1
        return i + 1.0
    # io_scene_gltf2 5.0.1 (blender/imp/animation_node.py): key frame = t * render.fps * render.fps_base,
    # no offset; omg writes frame i at t = i / fps.
    return (i / fps) * scene.render.fps * scene.render.fps_base


def frame_set(scene, f: float):
    whole = math.floor(f + 1e-9)
    sub = f - whole
    if sub < 1e-6:
        scene.frame_set(int(whole))
    else:
        scene.frame_set(int(whole), subframe=sub)


@pytest.mark.parametrize("fmt", FORMATS)
def test_blender_import(case, fmt, record):
    ref = case.ref
    path = {"bvh": case.bvh, "glb": case.glb, "usda": case.usda}[fmt]
    scene = reset_scene(ref.fps)
    import_file(fmt, path, ref.fps)
    scene = bpy.context.scene

    arms = [o for o in scene.objects if o.type == 'ARMATURE']
    assert len(arms) == 1, f"{fmt}: expected 1 armature object, got {[o.name for o in arms]} " \
                           f"(objects: {[(o.name, o.type) for o in scene.objects]})"
    arm = arms[0]
    bone_names = [b.name for b in arm.data.bones]
    assert len(bone_names) == len(ref.joints), f"{fmt}: {len(bone_names)} bones, reference has {len(ref.joints)} joints"
    assert set(bone_names) == set(ref.joints), \
        f"{fmt}: bone names differ: missing {sorted(set(ref.joints) - set(bone_names))}, " \
        f"extra {sorted(set(bone_names) - set(ref.joints))}"

    ad = arm.animation_data
    action = ad.action if ad else None
    assert action is not None, f"{fmt}: armature {arm.name} has no active action"
    fr = tuple(action.frame_range)
    print(f"{case.case.id} {fmt}: action {action.name!r} frame_range {fr}, scene frames "
          f"{scene.frame_start}-{scene.frame_end}, fps {scene.render.fps}/{scene.render.fps_base}")
    record(case.case.id, f"blender {fmt} action range", f"{fr[0]:g}..{fr[1]:g} (scene fps {scene.render.fps}/"
                                                        f"{scene.render.fps_base:g})")
    if fmt == "usda":
        assert (scene.frame_start, scene.frame_end) == (1, ref.frames), \
            f"USD set_frame_range gave {scene.frame_start}-{scene.frame_end}, expected 1-{ref.frames}"

    frames = common.sample_frames(ref.frames)
    want = common.yup_to_zup(ref.positions[frames])           # (k, J, 3) in Blender Z-up
    got = np.empty_like(want)
    for k, i in enumerate(frames):
        frame_set(scene, blender_frame(fmt, i, ref.fps, scene))
        dg = bpy.context.evaluated_depsgraph_get()
        ev = arm.evaluated_get(dg)
        mw = ev.matrix_world
        for j, name in enumerate(ref.joints):
            got[k, j] = tuple(mw @ ev.pose.bones[name].head)
    err, idx = common.max_error(got, want)
    record(case.case.id, f"blender {fmt} max err", f"{err:.3e} m at {len(frames)} frames")
    assert err <= common.BLENDER_TOL_M, (
        f"{fmt}: Blender pose-bone head differs from the reference by {err:.3e} m at reference frame "
        f"{frames[idx[0]]} (Blender frame {blender_frame(fmt, frames[idx[0]], ref.fps, scene):g}), joint "
        f"{ref.joints[idx[1]]!r}: got {np.round(got[idx], 5).tolist()}, want {np.round(want[idx], 5).tolist()} "
        f"(Z-up); action frame range {fr}")


def test_blender_source_bvh_matches_reference(case, record):
    """The reference itself is checked against an independent FK: Blender's importer reading the SOURCE
    .bvh with global_scale = --scale. Only reference frames that fall on a source frame are compared
    (all of them at the source rate; every 4th source frame for 120 -> 30 fps)."""
    ref = case.ref
    args = list(case.case.args)
    scale = float(args[args.index("--scale") + 1])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    res = bpy.ops.import_anim.bvh(filepath=str(case.source), global_scale=scale, rotate_mode='NATIVE',
                                  axis_forward='-Z', axis_up='Y', frame_start=1,
                                  update_scene_fps=True, update_scene_duration=True)
    assert res == {'FINISHED'}
    scene = bpy.context.scene
    arms = [o for o in scene.objects if o.type == 'ARMATURE']
    assert len(arms) == 1
    arm = arms[0]
    missing = set(ref.joints) - {b.name for b in arm.data.bones}
    assert not missing, f"reference joints not in the source BVH as Blender reads it: {sorted(missing)}"
    src_fps = scene.render.fps / scene.render.fps_base      # Blender: fps = round(1/FrameTime), base fixes the rest
    ratio = src_fps / ref.fps
    r_int = round(ratio)
    # a BVH Frame Time is printed with few digits (0.0083333): snap near-integer rate ratios
    if r_int >= 1 and abs(ratio - r_int) < 1e-4 * r_int:
        ratio = float(r_int)
    aligned = [i for i in range(ref.frames) if abs(i * ratio - round(i * ratio)) < 1e-6]
    frames = [aligned[k] for k in common.sample_frames(len(aligned))]
    assert len(frames) >= 2, f"no reference frames on source frames (rate ratio {ratio})"
    want = common.yup_to_zup(ref.positions[frames])
    got = np.empty_like(want)
    for k, i in enumerate(frames):
        scene.frame_set(int(round(i * ratio)) + 1)
        ev = arm.evaluated_get(bpy.context.evaluated_depsgraph_get())
        for j, name in enumerate(ref.joints):
            got[k, j] = tuple(ev.matrix_world @ ev.pose.bones[name].head)
    err, idx = common.max_error(got, want)
    record(case.case.id, "blender SOURCE bvh vs ref", f"{err:.3e} m at {len(frames)} frames (rate ratio {ratio:g})")
    assert err <= common.BLENDER_TOL_M, (
        f"omg inspect reference differs from Blender's FK of the source {case.source.name} by {err:.3e} m at "
        f"reference frame {frames[idx[0]]}, joint {ref.joints[idx[1]]!r}: Blender {np.round(got[idx], 5).tolist()}, "
        f"reference {np.round(want[idx], 5).tolist()} (Z-up)")
