"""What `omg batch` and `omg generate` write (issue 6), read back with the real tools.

Once per session: `omg batch pipelines/quickstart.toml --progress json` (3 prompts × dog/fox/horse,
6 s at 30 fps, BVH + GLB + USDA, the shipped checkpoint), the same batch a second time into another
folder (determinism), and `omg generate "a cat walks" --species cat --seconds 2.5 --fps 24
--in-place`. Every task of the manifests is checked: the files against the manifest's sha256 and
size; the USD with UsdValidation, its time codes and UsdSkel world positions; the GLB with the
Khronos validator, its keyframe times and world positions; all three with Blender's importers; and
the motion itself for physical sanity (paws above the floor, the in-place root on the spot).

The reference is `omg inspect <task>.bvh --positions`: omg's forward kinematics of the BVH of the
same task (metres, Y up); the BVH itself is checked by Blender's BVH importer against it."""
from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation

import common
from test_blender import blender_frame, frame_set, import_file, reset_scene
from test_gltf import evaluate_animation
from test_usd import open_skel

import bpy  # noqa: E402  (a missing bpy is an error, not a skip)

QUICKSTART = common.REPO / "pipelines" / "quickstart.toml"
FORMATS = ("bvh", "glb", "usda")
CAT = dict(prompt="a cat walks", species="cat", seconds=2.5, fps=24.0, in_place=True)
PAWS = ("LeftHand", "RightHand", "LeftFoot", "RightFoot")   # the four leg ends of the dog-mann rig
FLOOR_TOL_M = 1e-3      # a paw may dip at most this far below y = 0
IN_PLACE_TOL_M = 1e-3   # an in-place root stays this close to (0, 0) horizontally


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def _expected_tasks() -> list[dict]:
    """The tasks the session must find: the quickstart job's prompts × species, then the cat."""
    with QUICKSTART.open("rb") as fh:
        job = tomllib.load(fh)
    defaults = job.get("defaults", {})
    out = []
    for j in job["job"]:
        for prompt in j["prompts"]:
            for species in j["species"]:
                out.append(dict(run="batch", prompt=prompt, species=species,
                                seconds=float(j.get("seconds", defaults["seconds"])),
                                fps=float(j.get("fps", defaults["fps"])), in_place=False))
    out.append(dict(run="generate", **CAT))
    return out


EXPECTED = _expected_tasks()
IDS = [f"{t['species']}-{_slug(t['prompt'])}" for t in EXPECTED]


# --------------------------------------------------------------------------- the runs

@dataclass
class Run:
    out: Path
    manifest_path: Path
    manifest: dict
    stdout: str
    seconds: float


def _run_omg(cmd: list, out: Path) -> Run:
    t0 = time.perf_counter()
    p = common.run(cmd, timeout=600)
    dt = time.perf_counter() - t0
    assert p.returncode == 0, (f"`{' '.join(map(str, cmd))}` exited {p.returncode}\nstdout:\n{p.stdout[-3000:]}\n"
                               f"stderr:\n{p.stderr[-3000:]}")
    mpath = out / "manifest.json"
    assert mpath.is_file(), f"omg wrote no {mpath}"
    return Run(out, mpath, json.loads(mpath.read_text()), p.stdout, dt)


@pytest.fixture(scope="session")
def gen_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("omg-generated")


@pytest.fixture(scope="session")
def batch_run(omg, gen_root) -> Run:
    assert QUICKSTART.is_file(), f"{QUICKSTART} is missing"
    out = gen_root / "batch-a"
    r = _run_omg([omg, "batch", QUICKSTART, "--out", out, "--progress", "json"], out)
    common.record("generated", "omg batch quickstart", f"{len(r.manifest['tasks'])} tasks in {r.seconds:.2f} s")
    return r


@pytest.fixture(scope="session")
def batch_run_again(omg, gen_root, batch_run) -> Run:
    out = gen_root / "batch-b"
    r = _run_omg([omg, "batch", QUICKSTART, "--out", out, "--progress", "json"], out)
    common.record("generated", "omg batch quickstart (again)", f"{r.seconds:.2f} s")
    return r


@pytest.fixture(scope="session")
def generate_run(omg, gen_root) -> Run:
    out = gen_root / "generate-cat"
    r = _run_omg([omg, "generate", CAT["prompt"], "--species", CAT["species"], "--seconds", str(CAT["seconds"]),
                  "--fps", f"{CAT['fps']:g}", "--in-place", "-o", out], out)
    common.record("generated", "omg generate cat", f"{r.seconds:.2f} s")
    return r


@pytest.fixture(scope="session")
def species_joints(omg) -> dict:
    p = common.run([omg, "species", "--json"])
    assert p.returncode == 0, f"omg species --json exited {p.returncode}: {p.stderr}"
    return {s["name"]: int(s["joints"]) for s in json.loads(p.stdout)}


@dataclass
class Task:
    id: str                      # this file's short id (the pytest parameter)
    entry: dict                  # the manifest's task object
    root: Path                   # the manifest's folder: file paths are relative to it
    files: dict                  # format -> Path
    ref: common.Reference        # omg inspect --positions of the task's BVH
    want: dict = field(default_factory=dict)   # what was asked for (prompt, species, seconds, fps, in_place)

    def __repr__(self):
        return f"Task({self.id})"


@pytest.fixture(scope="session", params=EXPECTED, ids=IDS)
def task(request, omg, gen_root, batch_run, generate_run) -> Task:
    want = request.param
    run = batch_run if want["run"] == "batch" else generate_run
    tasks = run.manifest["tasks"]
    found = [t for t in tasks if t["prompt"] == want["prompt"] and t["species"] == want["species"]]
    assert len(found) == 1, (f"{run.manifest_path}: {len(found)} tasks for prompt {want['prompt']!r}, species "
                             f"{want['species']!r}; tasks: {[t['id'] for t in tasks]}")
    entry = found[0]
    files = {}
    for f in entry.get("files", []):
        p = Path(f["path"])
        assert not p.is_absolute() and ".." not in p.parts, f"{entry['id']}: file path {f['path']!r} is not relative"
        assert f["format"] not in files, f"{entry['id']}: two {f['format']} files"
        files[f["format"]] = run.out / p
    assert sorted(files) == sorted(FORMATS), f"{entry['id']}: formats {sorted(files)}, expected {sorted(FORMATS)}"
    tid = f"{want['species']}-{_slug(want['prompt'])}"
    ref_path = gen_root / "refs" / f"{tid}.ref.json"        # outside the output folders (determinism test)
    ref_path.parent.mkdir(exist_ok=True)
    p = common.run([omg, "inspect", files["bvh"], "--positions", ref_path])
    assert p.returncode == 0, f"omg inspect {files['bvh']} exited {p.returncode}: {p.stderr}"
    return Task(tid, entry, run.out, files, common.Reference.load(ref_path), want)


def rid(task: Task) -> str:
    """Case id in the summary."""
    return f"gen {task.id}"


# --------------------------------------------------------------------------- the runs themselves

def test_batch_progress_events(batch_run):
    """--progress json: one JSON object per line; started, a task_done per task, finished 9/0/0."""
    events = [json.loads(ln) for ln in batch_run.stdout.splitlines() if ln.strip()]
    kinds = [e.get("event") for e in events]
    assert kinds and kinds[0] == "started" and kinds[-1] == "finished", f"events {kinds}"
    n = sum(1 for t in EXPECTED if t["run"] == "batch")
    assert events[0].get("tasks") == n, f"started event {events[0]}, expected tasks = {n}"
    done = {e["id"] for e in events if e.get("event") == "task_done"}
    assert done == {t["id"] for t in batch_run.manifest["tasks"]}, \
        f"task_done ids {sorted(done)} != manifest ids {sorted(t['id'] for t in batch_run.manifest['tasks'])}"
    assert not [e for e in events if e.get("event") == "task_failed"]
    fin = events[-1]
    assert (fin.get("done"), fin.get("failed"), fin.get("skipped")) == (n, 0, 0), f"finished event {fin}"
    assert Path(fin["manifest"]).resolve() == batch_run.manifest_path.resolve(), fin


def test_manifests_list_the_requested_tasks(batch_run, generate_run):
    m = batch_run.manifest
    want = {(t["prompt"], t["species"]) for t in EXPECTED if t["run"] == "batch"}
    got = [(t["prompt"], t["species"]) for t in m["tasks"]]
    assert sorted(got) == sorted(want), f"batch manifest tasks {got}, expected {sorted(want)}"
    assert m["tasks_total"] == len(want), f"tasks_total {m['tasks_total']}"
    assert len({t["id"] for t in m["tasks"]}) == len(want), "duplicate task ids"
    g = generate_run.manifest
    assert [(t["prompt"], t["species"]) for t in g["tasks"]] == [(CAT["prompt"], CAT["species"])], g["tasks"]


# --------------------------------------------------------------------------- per task: manifest

def test_manifest_task_and_files(task, species_joints, record):
    e, w = task.entry, task.want
    assert e["status"] == "done" and e.get("error") is None, f"{e['id']}: status {e['status']}, error {e.get('error')}"
    assert e["species"] == w["species"], e["species"]
    assert e["in_place"] is w["in_place"], f"in_place {e['in_place']}, asked {w['in_place']}"
    assert math.isclose(e["seconds"], w["seconds"]) and math.isclose(e["fps"], w["fps"]), (e["seconds"], e["fps"])
    assert e["frames"] == round(w["seconds"] * w["fps"]), \
        f"frames {e['frames']} != round(seconds × fps) = {round(w['seconds'] * w['fps'])}"
    total = 0
    for f in e["files"]:
        path = task.root / f["path"]
        assert path.is_file(), f"{e['id']}: {path} listed in the manifest but missing"
        data = path.read_bytes()
        assert len(data) == f["bytes"], f"{path}: {len(data)} bytes, manifest says {f['bytes']}"
        digest = hashlib.sha256(data).hexdigest()
        assert digest == f["sha256"], f"{path}: sha256 {digest}, manifest says {f['sha256']}"
        total += len(data)
    # the reference (omg's FK of the BVH) has the species' rig, the frames and the rate of the task
    ref = task.ref
    assert len(ref.joints) == species_joints[e["species"]], \
        f"BVH has {len(ref.joints)} joints, species {e['species']} has {species_joints[e['species']]}"
    assert ref.frames == e["frames"], f"BVH has {ref.frames} frames, manifest {e['frames']}"
    assert math.isclose(ref.fps, e["fps"], rel_tol=1e-6), f"BVH at {ref.fps} fps, manifest {e['fps']}"
    assert np.isfinite(ref.positions).all(), "non-finite joint positions"
    record(rid(task), "manifest files", f"3 files, {total} bytes, sha256 ok; {e['frames']} frames @ {e['fps']:g} fps")


# --------------------------------------------------------------------------- per task: USD

def test_generated_usd(task, record):
    path, e, ref = task.files["usda"], task.entry, task.ref
    stage = Usd.Stage.Open(str(path))
    assert stage, f"pxr could not open {path}"
    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    issues = ctx.Validate(stage)
    errors = [i for i in issues if i.GetType() == UsdValidation.ValidationErrorType.Error]
    lines = [f"{i.GetType().displayName}: {i.GetIdentifier()}: {i.GetMessage()}" for i in issues]
    assert not errors, f"{path}: UsdValidation reported {len(errors)} error(s):\n" + "\n".join(lines)

    fps, frames = float(e["fps"]), int(e["frames"])
    for key in ("timeCodesPerSecond", "framesPerSecond", "startTimeCode", "endTimeCode", "upAxis", "metersPerUnit"):
        assert stage.HasAuthoredMetadata(key), f"{path}: stage metadata {key} not authored"
    assert stage.GetTimeCodesPerSecond() == fps, f"timeCodesPerSecond {stage.GetTimeCodesPerSecond()} != fps {fps}"
    assert stage.GetFramesPerSecond() == fps, f"framesPerSecond {stage.GetFramesPerSecond()} != fps {fps}"
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    assert end - start + 1 == frames, f"time codes {start}..{end} are not {frames} frames"

    stage, skel_prim, sq = open_skel(path)
    ok, why = sq.GetTopology().Validate()
    assert ok, f"joint topology invalid: {why}"
    names = [str(t).split("/")[-1] for t in sq.GetJointOrder()]
    assert names == ref.joints, f"USD joints {names} != BVH joints {ref.joints}"
    aq = sq.GetAnimQuery()
    assert aq, f"{skel_prim.GetPath()}: no animation bound"
    anim = UsdSkel.Animation(aq.GetPrim())
    want_times = [start + i for i in range(frames)]
    for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(), anim.GetScalesAttr()):
        assert attr.HasAuthoredValue(), f"{attr.GetPath()} not authored"
        times = list(attr.GetTimeSamples())
        assert times == want_times, (f"{attr.GetName()}: {len(times)} time samples {times[:2]}…{times[-2:]}, "
                                     f"expected {frames} at {start:g}..{end:g}")
    assert list(aq.GetJointTransformTimeSamples()) == want_times

    xc = UsdGeom.XformCache()
    got = np.empty_like(ref.positions)
    for i, t in enumerate(want_times):
        xc.SetTime(t)
        mats = np.array(sq.ComputeJointWorldTransforms(xc), dtype=np.float64)
        got[i] = mats[:, 3, :3]
    err, idx = common.max_error(got, ref.positions)
    record(rid(task), "usd", f"{len(errors)} errors, {len(issues)} issues; {frames} samples "
                             f"{start:g}..{end:g} @ {fps:g}; world pos max err {err:.3e} m")
    assert err <= common.POS_TOL_M, common.describe_error(f"{path.name} UsdSkel world transforms vs BVH FK", err,
                                                          idx, ref.joints, got, ref.positions)


# --------------------------------------------------------------------------- per task: glTF

def test_generated_gltf(task, record):
    path, e, ref = task.files["glb"], task.entry, task.ref
    node = shutil.which("node")
    assert node, "node not found on PATH (needed for tests/js/validate.js)"
    p = common.run([node, common.JS_VALIDATE, path], timeout=300)
    lines = [ln for ln in p.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1, f"validate.js printed {len(lines)} lines (rc {p.returncode}):\n{p.stdout}\n{p.stderr}"
    rep = json.loads(lines[0])
    bad = [m for m in rep["messages"] if m["severity"] in (0, 1)]
    assert rep["errors"] == 0 and rep["warnings"] == 0, \
        f"{path}: validator: {rep['errors']} errors, {rep['warnings']} warnings:\n" + \
        "\n".join(f"  {m['code']} {m.get('pointer')}: {m['message']}" for m in bad)

    g = common.Glb(path)
    fps, frames = float(e["fps"]), int(e["frames"])
    anims = g.json.get("animations", [])
    assert len(anims) == 1, f"{len(anims)} animations"
    skins = g.json.get("skins", [])
    assert len(skins) == 1, f"{len(skins)} skins"
    names = [g.json["nodes"][j].get("name") for j in skins[0]["joints"]]
    assert names == ref.joints, f"skin joints {names} != BVH joints {ref.joints}"
    last_want = (frames - 1) / fps
    for s in anims[0]["samplers"]:
        acc = g.json["accessors"][s["input"]]
        t = g.accessor(s["input"])[:, 0]
        assert len(t) == frames, f"sampler input {s['input']}: {len(t)} keyframes, expected {frames}"
        assert t[0] == 0.0, f"sampler input {s['input']}: first key at {t[0]}"
        assert abs(t[-1] - last_want) <= 1e-6 * last_want, \
            f"sampler input {s['input']}: last key at {t[-1]!r} s, expected (frames-1)/fps = {last_want!r}"
        assert np.float32(acc["max"][0]) == np.float32(t[-1]), f"input max {acc['max']} != last key {t[-1]}"
    got, quat_err = evaluate_animation(g, ref)
    err, idx = common.max_error(got, ref.positions)
    record(rid(task), "gltf", f"{rep['errors']} errors, {rep['warnings']} warnings, {rep['infos']} infos; "
                              f"{frames} keys, last {t[-1]:.6f} s; world pos max err {err:.3e} m")
    assert err <= common.POS_TOL_M, common.describe_error(f"{path.name} node TRS + animation vs BVH FK", err, idx,
                                                          ref.joints, got, ref.positions)


# --------------------------------------------------------------------------- per task: Blender

@pytest.mark.parametrize("fmt", FORMATS)
def test_generated_blender(task, fmt, species_joints, record):
    path, e, ref = task.files[fmt], task.entry, task.ref
    fps, frames = float(e["fps"]), int(e["frames"])
    reset_scene(fps)
    import_file(fmt, path, fps)
    scene = bpy.context.scene
    arms = [o for o in scene.objects if o.type == 'ARMATURE']
    assert len(arms) == 1, f"{fmt}: {len(arms)} armatures ({[(o.name, o.type) for o in scene.objects]})"
    arm = arms[0]
    n = species_joints[e["species"]]
    bones = [b.name for b in arm.data.bones]
    assert len(bones) == n, f"{fmt}: {len(bones)} bones, {e['species']} has {n} joints"
    assert set(bones) == set(ref.joints), f"{fmt}: bones {sorted(bones)} != joints {sorted(ref.joints)}"
    action = arm.animation_data.action if arm.animation_data else None
    assert action is not None, f"{fmt}: no action on {arm.name}"
    a0, a1 = action.frame_range
    assert a1 - a0 + 1 == frames, f"{fmt}: action frames {a0:g}..{a1:g} span {a1 - a0 + 1:g}, expected {frames}"
    first = blender_frame(fmt, 0, fps, scene)
    assert a0 == first, f"{fmt}: action starts at frame {a0:g}, expected {first:g}"
    if fmt == "usda":
        assert (scene.frame_start, scene.frame_end) == (1, frames), \
            f"USD set_frame_range gave {scene.frame_start}..{scene.frame_end}, expected 1..{frames}"
    if fmt == "bvh":
        assert scene.render.fps / scene.render.fps_base == pytest.approx(fps, rel=1e-4), \
            f"BVH Frame Time gives {scene.render.fps}/{scene.render.fps_base} fps, expected {fps}"

    sample = common.sample_frames(frames)
    want = common.yup_to_zup(ref.positions[sample])
    got = np.empty_like(want)
    for k, i in enumerate(sample):
        frame_set(scene, blender_frame(fmt, i, fps, scene))
        ev = arm.evaluated_get(bpy.context.evaluated_depsgraph_get())
        for j, name in enumerate(ref.joints):
            got[k, j] = tuple(ev.matrix_world @ ev.pose.bones[name].head)
    err, idx = common.max_error(got, want)
    record(rid(task), f"blender {fmt}", f"{len(bones)} bones, action {a0:g}..{a1:g}; "
                                        f"max err {err:.3e} m at {len(sample)} frames")
    assert err <= common.BLENDER_TOL_M, (
        f"{fmt}: Blender pose-bone head differs from the BVH FK by {err:.3e} m at frame {sample[idx[0]]}, joint "
        f"{ref.joints[idx[1]]!r}: got {np.round(got[idx], 5).tolist()}, want {np.round(want[idx], 5).tolist()} (Z-up)")


# --------------------------------------------------------------------------- per task: BVH, physical sanity

def test_generated_bvh_header(task):
    """The BVH's own MOTION header: Frames = frames, Frame Time = 1/fps."""
    text = task.files["bvh"].read_text()
    m_frames = re.search(r"^Frames:\s*(\d+)\s*$", text, re.M)
    m_time = re.search(r"^Frame Time:\s*(\S+)\s*$", text, re.M)
    assert m_frames and m_time, "BVH lacks `Frames:` / `Frame Time:`"
    assert int(m_frames.group(1)) == task.entry["frames"], f"Frames: {m_frames.group(1)}, manifest {task.entry['frames']}"
    ft = float(m_time.group(1))
    assert abs(ft * task.entry["fps"] - 1) < 1e-5, f"Frame Time {ft} != 1/{task.entry['fps']}"


def test_generated_paws_above_floor(task, record):
    ref = task.ref
    for p in PAWS:
        assert p in ref.joints, f"no joint {p!r} in {ref.joints}"
        assert ref.joints.index(p) not in ref.parents, f"{p} is not a leaf joint"
    paws = [ref.joints.index(p) for p in PAWS]
    y = ref.positions[:, paws, 1]                       # (frames, 4)
    lowest = y.min(axis=0)
    all_min = ref.positions[:, :, 1].min(axis=0)
    j_low = int(np.argmin(all_min))
    root = ref.positions[:, 0]
    speed = np.linalg.norm(np.diff(root[:, [0, 2]], axis=0), axis=1) * ref.fps
    travel = float(np.linalg.norm(root[-1, [0, 2]] - root[0, [0, 2]]))
    record(rid(task), "paws min y", " ".join(f"{p} {v * 1000:+.1f}" for p, v in zip(PAWS, lowest)) + " mm")
    record(rid(task), "lowest joint / root speed",
           f"{ref.joints[j_low]} {all_min[j_low] * 1000:+.1f} mm; root travels {travel:.2f} m, "
           f"max {speed.max():.2f} m/s")
    f, k = np.unravel_index(int(np.argmin(y)), y.shape)
    assert y[f, k] >= -FLOOR_TOL_M, (f"{task.entry['id']}: paw {PAWS[k]} at y = {y[f, k] * 1000:.2f} mm at frame {f} "
                                     f"(below the floor by more than {FLOOR_TOL_M * 1000:g} mm)")


IN_PLACE = [i for i, t in enumerate(EXPECTED) if t["in_place"]]


@pytest.mark.parametrize("task", [EXPECTED[i] for i in IN_PLACE], ids=[IDS[i] for i in IN_PLACE], indirect=True)
def test_generated_in_place_root(task, record):
    assert task.entry["in_place"] is True, f"{task.entry['id']}: manifest in_place {task.entry['in_place']}"
    root = task.ref.positions[:, 0, :]
    r = np.linalg.norm(root[:, [0, 2]], axis=1)
    f = int(np.argmax(r))
    record(rid(task), "in-place root xz max", f"{r[f] * 1000:.3g} mm (frame {f})")
    assert r[f] <= IN_PLACE_TOL_M, (f"--in-place root {task.ref.joints[0]} is {r[f] * 1000:.2f} mm from (0, 0) at "
                                    f"frame {f}: x = {root[f, 0]:.5f}, z = {root[f, 2]:.5f} m")


# --------------------------------------------------------------------------- determinism

def _tree(root: Path) -> dict:
    """relative path -> bytes of every file under root (the resume journal folder .omg excluded)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and ".omg" not in p.relative_to(root).parts}


def test_batch_is_deterministic(batch_run, batch_run_again, record):
    a = batch_run.manifest_path.read_bytes()
    b = batch_run_again.manifest_path.read_bytes()
    if a != b:
        at = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
        pytest.fail(f"manifest.json differs between two identical runs ({batch_run.manifest_path} vs "
                    f"{batch_run_again.manifest_path}) from byte {at}: {a[at:at + 80]!r} vs {b[at:at + 80]!r}")
    ta, tb = _tree(batch_run.out), _tree(batch_run_again.out)
    assert sorted(ta) == sorted(tb), f"different files: {sorted(set(ta) ^ set(tb))}"
    differ = [k for k in ta if ta[k] != tb[k]]
    assert not differ, f"files differ between two identical runs: {differ}"
    listed = {f["path"] for t in batch_run.manifest["tasks"] for f in t["files"]}
    assert listed <= set(ta), f"listed but not written: {sorted(listed - set(ta))}"
    record("generated", "determinism", f"manifest + {len(ta) - 1} files byte-identical across 2 runs")
