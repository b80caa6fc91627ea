"""`omg retarget` onto the real fox (issue 19): the output .glb checked by the Khronos glTF
validator and imported by Blender 5.0.1's own importer (PyPI bpy): the user's mesh, material and
animations are there, the new animation skins the mesh, lasts seconds × fps, and the fox's paws
stand on the floor while the source's are planted. The .usda is checked by usd-core (validation,
skeleton topology, a valid skinning query whose skinned points move and match the .glb's joints)
and by Blender's USD importer (the skinned mesh, its vertex count, its animation)."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import common

import bpy  # noqa: E402  (a missing bpy is an error, not a skip)
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation  # noqa: E402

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


def fox_vertices(fox) -> int:
    g = common.Glb(fox)
    return g.json["accessors"][g.json["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]["count"]


def test_validator_finds_nothing(retargeted):
    glb, _ = retargeted
    node = shutil.which("node")
    assert node, "node not found on PATH (needed for tests/js/validate.js)"
    p = common.run([node, common.JS_VALIDATE, glb], timeout=300)
    rep = json.loads([ln for ln in p.stdout.splitlines() if ln.strip()][0])
    assert rep["errors"] == 0 and rep["warnings"] == 0, rep["messages"][:10]


def test_blender_plays_it_on_the_fox(retargeted):
    glb, fox = retargeted
    ours = common.Glb(glb)
    extras = ours.json["animations"][-1]["extras"]["omg"]
    vertices = fox_vertices(fox)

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


def test_usd_is_valid_and_skins_the_fox(retargeted, omg, tmp_path):
    glb, fox = retargeted
    usda = glb.with_suffix(".usda")
    stage = Usd.Stage.Open(str(usda))
    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    errors = [e for e in ctx.Validate(stage) if e.GetType() == UsdValidation.ValidationErrorType.Error]
    assert not errors, [e.GetMessage() for e in errors][:10]
    root = UsdSkel.Root(stage.GetDefaultPrim())
    assert root, "the default prim is not a SkelRoot"
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(root.GetPath().AppendChild("Skel")))
    sq = cache.GetSkelQuery(skel)
    ok, why = sq.GetTopology().Validate()
    assert ok, why
    assert len(sq.GetJointOrder()) == 24
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert len(meshes) == 1
    mesh = UsdGeom.Mesh(meshes[0])
    points = mesh.GetPointsAttr().Get()
    assert len(points) == fox_vertices(fox)
    q = cache.GetSkinningQuery(meshes[0])
    assert q and q.HasJointInfluences() and q.GetNumInfluencesPerComponent() == 4

    def skinned(time):
        xf = sq.ComputeSkinningTransforms(time)
        pts = mesh.GetPointsAttr().Get(time)
        assert q.ComputeSkinnedPoints(xf, pts, time)
        return np.array(pts)

    frames = round(SECONDS * FPS)
    first, middle = skinned(1), skinned(frames // 2)
    assert np.abs(first - middle).max() > 1.0, "the skinned mesh does not move"
    # The USD joints' world positions equal the BVH's on the same rig, frame by frame (omg's own
    # reader of the BVH, `omg inspect --positions`; the hips under the still root joint move).
    ref = tmp_path / "positions.json"
    p = common.run([str(omg), "inspect", str(glb.with_suffix(".bvh")), "--keep-translations",
                    "--positions", str(ref)])
    assert p.returncode == 0, p.stderr
    d = json.loads(ref.read_text())
    by_name = {name: k for k, name in enumerate(d["joints"])}
    order = [str(t).rsplit("/", 1)[-1] for t in sq.GetJointOrder()]
    worst = 0.0
    for f in range(0, frames, 17):
        world = sq.ComputeJointWorldTransforms(UsdGeom.XformCache(f + 1))
        got = np.array([[m[3][0], m[3][1], m[3][2]] for m in world])
        want = np.array([d["positions"][f][by_name[n]] for n in order])
        worst = max(worst, float(np.abs(got - want).max()))
    assert worst < 1e-3, f"USD and BVH joints differ by {worst} units"


def test_blender_imports_the_usd_on_the_fox(retargeted):
    glb, fox = retargeted
    bpy.ops.wm.read_factory_settings(use_empty=True)
    res = bpy.ops.wm.usd_import(filepath=str(glb.with_suffix(".usda")), import_skeletons=True,
                                set_frame_range=True)
    assert res == {"FINISHED"}
    scene = bpy.context.scene
    meshes = [o for o in scene.objects if o.type == "MESH"]
    assert len(meshes) == 1 and len(meshes[0].data.vertices) == fox_vertices(fox)
    assert any(m.type == "ARMATURE" for m in meshes[0].modifiers), "the mesh is not skinned"
    arm = next(o for o in scene.objects if o.type == "ARMATURE")
    assert arm.animation_data and arm.animation_data.action
    start, end = arm.animation_data.action.frame_range
    assert end - start == pytest.approx(round(SECONDS * FPS) - 1), (start, end)

    def verts(frame):
        scene.frame_set(frame)
        ev = meshes[0].evaluated_get(bpy.context.evaluated_depsgraph_get())
        return np.array([tuple(ev.matrix_world @ v.co) for v in ev.data.vertices])

    assert np.abs(verts(int(start)) - verts(int(start + end) // 2)).max() > 1.0


def test_a_usd_character_from_blender(retargeted, omg, tmp_path):
    """The fox exported by Blender's own USD exporter (Z up, its own prim layout) as the
    character: omg's .usda is a layer over that file; usd-core validates it, its joints equal
    the BVH omg wrote beside it (Z up turned to Y up), the skinned mesh moves and stands on the
    floor, and Blender imports the layer with the fox's mesh skinned and animated."""
    glb, fox = retargeted
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.import_scene.gltf(filepath=str(fox)) == {"FINISHED"}
    character = tmp_path / "character" / "fox.usda"
    character.parent.mkdir()
    assert bpy.ops.wm.usd_export(filepath=str(character), export_animation=False) == {"FINISHED"}
    out = tmp_path / "out"
    dog = glb.parent.parent / f"{STEM}.bvh"             # omg's dog clip, the fixture's source
    p = common.run([str(omg), "retarget", str(dog), "--rig", str(character), "-o", str(out)])
    assert p.returncode == 0, p.stderr
    usda, bvh = out / f"{STEM}.usda", out / f"{STEM}.bvh"
    assert sorted(x.name for x in out.iterdir()) == [bvh.name, usda.name]
    stage = Usd.Stage.Open(str(usda))
    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    errors = [e for e in ctx.Validate(stage) if e.GetType() == UsdValidation.ValidationErrorType.Error]
    assert not errors, [e.GetMessage() for e in errors][:10]
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    root = next(x for x in stage.Traverse() if x.IsA(UsdSkel.Root))
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(root), Usd.PrimDefaultPredicate)
    skel = next(x for x in stage.Traverse() if x.IsA(UsdSkel.Skeleton))
    sq = cache.GetSkelQuery(UsdSkel.Skeleton(skel))
    assert sq.GetAnimQuery(), "no animation bound to the character's skeleton"
    ref = tmp_path / "positions.json"
    p = common.run([str(omg), "inspect", str(bvh), "--keep-translations", "--positions", str(ref)])
    assert p.returncode == 0, p.stderr
    d = json.loads(ref.read_text())
    order = [str(t).rsplit("/", 1)[-1] for t in sq.GetJointOrder()]
    frames = round(SECONDS * FPS)
    worst = 0.0
    for f in range(0, frames, 17):
        world = sq.ComputeJointWorldTransforms(UsdGeom.XformCache(f + 1))
        got = np.array([[m[3][0], m[3][2], -m[3][1]] for m in world])       # Z up → Y up
        want = np.array([d["positions"][f][d["joints"].index(n)] for n in order])
        worst = max(worst, float(np.abs(got - want).max()))
    assert worst < 1e-3, f"USD and BVH joints differ by {worst} units"
    mesh = next(x for x in stage.Traverse() if x.IsA(UsdGeom.Mesh))
    q = cache.GetSkinningQuery(mesh)

    def skinned(time):
        pts = UsdGeom.Mesh(mesh).GetPointsAttr().Get(time)
        assert q.ComputeSkinnedPoints(sq.ComputeSkinningTransforms(time), pts, time)
        return np.array(pts)

    first, middle = skinned(1), skinned(frames // 2)
    assert np.abs(first - middle).max() > 1.0
    assert abs(first[:, 2].min()) < 2.0, f"the skinned fox's lowest point is at z {first[:, 2].min()}"

    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.wm.usd_import(filepath=str(usda), import_skeletons=True, set_frame_range=True) == {"FINISHED"}
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    assert len(meshes) == 1 and len(meshes[0].data.vertices) == fox_vertices(fox)
    arm = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
    assert arm.animation_data and arm.animation_data.action
