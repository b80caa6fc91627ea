"""`omg retarget` onto the real fox (issue 19): the output .glb checked by the Khronos glTF
validator and imported by Blender 5.0.1's own importer (PyPI bpy): the user's mesh, material and
animations are there, the new animation skins the mesh, lasts seconds × fps, and the fox's paws
stand on the floor while the source's are planted."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import common

import bpy  # noqa: E402  (a missing bpy is an error, not a skip)

PROMPT = "a dog waves its right front paw"
STEM = "a-dog-waves-its-right-front-paw-s0"
SECONDS, FPS = 4.0, 30.0
FLOOR_TOL = 0.02  # the fox's file units (its paws' rest heights are ~1 unit; it stands ~70)


@pytest.fixture(scope="module")
def retargeted(omg, data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("retarget")
    p = common.run([str(omg), "generate", PROMPT, "--species", "dog", "--formats", "bvh",
                    "--seconds", str(SECONDS), "--fps", str(FPS), "-o", str(out)])
    assert p.returncode == 0, p.stderr
    fox = data_dir / "assets" / "fox" / "Fox.glb"
    p = common.run([str(omg), "retarget", str(out / f"{STEM}.bvh"), "--rig", str(fox),
                    "-o", str(out / "fox")])
    assert p.returncode == 0, p.stderr
    return out / "fox" / f"{STEM}.glb", fox


def test_validator_finds_nothing(retargeted):
    glb, _ = retargeted
    node = shutil.which("node")
    assert node, "node not found on PATH (needed for tests/js/validate.js)"
    p = common.run([node, common.JS_VALIDATE, glb], timeout=300)
    rep = json.loads([ln for ln in p.stdout.splitlines() if ln.strip()][0])
    assert rep["errors"] == 0 and rep["warnings"] == 0, rep["messages"][:10]


def test_blender_plays_it_on_the_fox(retargeted):
    glb, fox = retargeted
    original = common.Glb(fox)
    ours = common.Glb(glb)
    extras = ours.json["animations"][-1]["extras"]["omg"]
    vertices = original.json["accessors"][original.json["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]["count"]

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = int(FPS), 1.0
    assert bpy.ops.import_scene.gltf(filepath=str(glb)) == {"FINISHED"}
    # The skinned meshes (the importer adds an unskinned bone-shape sphere of its own).
    meshes = [o for o in scene.objects
              if o.type == "MESH" and any(m.type == "ARMATURE" for m in o.modifiers)]
    assert [m.name for m in meshes] == ["fox"], [o.name for o in scene.objects]
    mesh = meshes[0]
    assert len(mesh.data.vertices) == vertices
    assert [m.name for m in mesh.data.materials] == ["fox_material"]
    names = sorted(a.name for a in bpy.data.actions)
    for kept in ("Survey", "Walk", "Run"):
        assert any(n.startswith(kept) for n in names), names
    action = next(a for a in bpy.data.actions if a.name.startswith(STEM))
    arm = next(o for o in scene.objects if o.type == "ARMATURE")
    arm.animation_data.action = action
    if hasattr(arm.animation_data, "action_slot") and action.slots:
        arm.animation_data.action_slot = action.slots[0]
    start, end = action.frame_range
    frames = round(SECONDS * FPS)
    assert start == pytest.approx(0.0) and end == pytest.approx(frames - 1), (start, end)

    def verts(frame):
        scene.frame_set(frame)
        ev = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
        return np.array([tuple(ev.matrix_world @ v.co) for v in ev.data.vertices])

    def paw_heights(frame):
        scene.frame_set(frame)
        return {name: (arm.matrix_world @ arm.pose.bones[name].head).z for name in extras["contacts"]}

    # Skinning works: the mesh moves with the animation.
    assert np.abs(verts(0) - verts(frames // 2)).max() > 1.0
    # Paws on the floor while the source's are planted (heights over the rest pose's).
    arm.data.pose_position = "REST"
    rest = paw_heights(0)
    arm.data.pose_position = "POSE"
    checked = 0
    for name, runs in extras["contacts"].items():
        for first, last in runs:
            for f in sorted({first, (first + last) // 2, last}):
                h = paw_heights(f)[name] - rest[name]
                assert abs(h) <= FLOOR_TOL, f"{name} at frame {f}: {h:.4f} over its rest height"
                checked += 1
    assert checked >= 4, extras["contacts"]
