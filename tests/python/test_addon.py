"""The Blender add-on (issue 8) in headless PyPI bpy 5.0.1, against the real omg binary and its
shipped checkpoint: the add-on is enabled as an extension from the source folder (a local
extension repository on blender-addon/), `omg.check` runs `omg --version`, `omg.generate` runs
synchronously (wait=True) and imports an armature with the species' bones and an action of
seconds × fps frames whose bones move, `omg.import_batch` lays out the results of
`omg batch pipelines/quickstart.toml` in a grid, and the error paths (no executable, a prompt or
species omg rejects with exit code 2, a file that is no manifest) are reports, not tracebacks."""
from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

import common

import bpy  # noqa: E402  (a missing bpy is an error, not a skip)
import addon_utils  # noqa: E402

REPO_MODULE = "omg_source"
ADDON_ROOT = common.REPO / "blender-addon"
QUICKSTART = common.REPO / "pipelines" / "quickstart.toml"
SECONDS, FPS = 2.0, 30.0
MOVE_M = 0.01      # a bone head must travel at least this far (metres) over the clip


# --------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="module")
def addon():
    """The add-on enabled as the extension bl_ext.omg_source.omg from blender-addon/omg."""
    repos = bpy.context.preferences.extensions.repos
    repo = repos.new(name="omg source", module=REPO_MODULE, custom_directory=str(ADDON_ROOT), source='USER')
    errors = []
    mod = addon_utils.enable(f"bl_ext.{REPO_MODULE}.omg", default_set=True, handle_error=errors.append)
    assert mod is not None and not errors, f"enabling the add-on failed: {errors}"
    ns = type("Addon", (), {})()
    ns.name = mod.__name__
    for sub in ("cli", "importer", "operators", "properties", "preferences"):
        setattr(ns, sub, sys.modules[f"{mod.__name__}.{sub}"])
    yield ns
    repos.remove(repo)                  # disables (unregisters) the repository's extensions too
    assert not hasattr(bpy.types, "OMG_OT_generate"), "removing the repository left the add-on registered"


@pytest.fixture()
def prefs(addon, omg):
    """Preferences pointing at the omg under test; restored afterwards."""
    p = bpy.context.preferences.addons[addon.name].preferences
    p.executable, p.checkpoint, p.text_model = str(omg), "", ""
    yield p
    p.executable = str(omg)


@pytest.fixture()
def scene(prefs):
    """An empty scene at 30 fps."""
    bpy.ops.wm.read_homefile(use_empty=True)
    sc = bpy.context.scene
    sc.render.fps, sc.render.fps_base = 30, 1.0
    return sc


@pytest.fixture(scope="session")
def omg_cli(omg) -> Path:
    """The omg binary, once it has `generate` and `batch` (the contract the add-on is built against)."""
    for sub in ("generate", "batch"):
        p = common.run([omg, sub, "--help"], timeout=60)
        if p.returncode != 0:
            pytest.fail(f"`omg {sub} --help` exited {p.returncode}: {p.stderr.strip()[:300]}", pytrace=False)
    return omg


@pytest.fixture(scope="session")
def species_info(omg) -> dict:
    p = common.run([omg, "species", "--json"])
    assert p.returncode == 0, p.stderr
    return {s["name"]: s for s in json.loads(p.stdout)}


def generate(addon, expect_ok=True, **kw):
    """bpy.ops.omg.generate(wait=True, **kw): (result, last_result, error text or None, seconds)."""
    t0 = time.perf_counter()
    try:
        res, err = bpy.ops.omg.generate(wait=True, timeout=600, **kw), None
    except RuntimeError as e:           # Blender raises the operator's ERROR report for Python callers
        res, err = None, str(e)
    dt = time.perf_counter() - t0
    last = dict(addon.operators.last_result)
    if expect_ok:
        assert err is None and res == {'FINISHED'}, f"omg.generate failed: {err or res}"
    return res, last, err, dt


def armatures(sc):
    return [o for o in sc.objects if o.type == 'ARMATURE']


def heads(sc, arm, frames) -> np.ndarray:
    """World positions of every pose bone's head at each frame: (frames, bones, 3)."""
    out = []
    for f in frames:
        sc.frame_set(f)
        ev = arm.evaluated_get(bpy.context.evaluated_depsgraph_get())
        out.append([tuple(ev.matrix_world @ pb.head) for pb in ev.pose.bones])
    return np.asarray(out)


def check_clip(sc, arm, n_bones, frames, label):
    """The armature has n_bones, its action spans `frames` frames (= the scene's range) and it moves."""
    assert len(arm.data.bones) == n_bones, f"{label}: {len(arm.data.bones)} bones, species has {n_bones}"
    action = arm.animation_data.action if arm.animation_data else None
    assert action is not None, f"{label}: no action"
    start, end = (round(x) for x in action.frame_range)
    assert end - start + 1 == frames, f"{label}: action frames {start}..{end}, expected {frames} frames"
    assert (sc.frame_start, sc.frame_end) == (start, end), \
        f"{label}: scene range {sc.frame_start}..{sc.frame_end}, action {start}..{end}"
    pos = heads(sc, arm, common.sample_frames(frames, 8) if start == 0 else
                [f + start for f in common.sample_frames(frames, 8)])
    travel = np.linalg.norm(pos - pos[0], axis=-1).max()
    rel = pos - pos[:, :1]                              # relative to the root: the legs articulate
    articulation = np.linalg.norm(rel - rel[0], axis=-1).max()
    assert travel > MOVE_M and articulation > MOVE_M, \
        f"{label}: bones barely move (max travel {travel:.4f} m, max articulation {articulation:.4f} m)"
    return travel, articulation


def partial_dirs(root: Path):
    return sorted(p.name for p in root.rglob(".omg-partial-*")) if root.exists() else []


# --------------------------------------------------------------------------- preferences, species

def test_check_reports_version(addon, prefs, omg, tmp_path, monkeypatch, capfd):
    capfd.readouterr()
    assert bpy.ops.omg.check() == {'FINISHED'}
    version = common.run([omg, "--version"]).stdout.strip()
    printed = capfd.readouterr().out                        # background Blender prints reports
    assert f"Info: {version} ({omg})" in printed, printed
    prefs.executable = str(tmp_path / "nowhere" / "omg")
    with pytest.raises(RuntimeError, match=r"omg executable '.*nowhere/omg' not found"):
        bpy.ops.omg.check()
    prefs.executable = ""                                   # empty: found on PATH
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(RuntimeError, match="not found on PATH"):
        bpy.ops.omg.check()
    monkeypatch.setenv("PATH", str(Path(omg).parent))
    assert bpy.ops.omg.check() == {'FINISHED'}


def test_species_enum_from_omg(addon, prefs, scene, species_info):
    addon.properties.refresh_species()
    # The list is read on a worker thread: the first answer is the placeholder, never a wait.
    t0 = time.monotonic()
    first = addon.properties.species_items(None, bpy.context)
    assert time.monotonic() - t0 < 0.05 and [i[0] for i in first] == ["dog"], first
    assert addon.properties.wait_species(60)
    items = addon.properties.species_items(None, bpy.context)
    assert sorted(i[0] for i in items) == sorted(species_info), items
    assert items[0][0] == "dog" and scene.omg.species == "dog"
    assert addon.properties.species_error() == ""
    assert bpy.ops.omg.refresh_species() == {'FINISHED'}
    prefs.executable = "/nonexistent/omg"                   # no omg: one fallback item and the reason
    with pytest.raises(RuntimeError, match="not found"):
        bpy.ops.omg.refresh_species()
    assert [i[0] for i in addon.properties.species_items(None, bpy.context)] == ["dog"]
    assert "not found" in addon.properties.species_error()
    prefs.executable = str(common.omg_bin())
    assert bpy.ops.omg.refresh_species() == {'FINISHED'} and addon.properties.species_error() == ""


def test_output_folder_default(addon, scene, tmp_path):
    unsaved = addon.properties.output_root("//omg/")
    assert unsaved.startswith(tempfile.gettempdir()), unsaved
    blend = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    assert addon.properties.output_root("//omg/") == str(tmp_path / "omg")


# --------------------------------------------------------------------------- errors

def test_generate_missing_executable(addon, prefs, scene, tmp_path):
    prefs.executable = str(tmp_path / "missing-omg")
    res, last, err, _ = generate(addon, expect_ok=False, prompt="a dog walks", species="dog",
                                 output_dir=str(tmp_path / "out"))
    assert err is not None and "missing-omg' not found" in err and "Traceback" not in err, err
    assert last["result"] == {'CANCELLED'} and last["message"] in err
    assert not armatures(scene) and partial_dirs(tmp_path / "out") == []


@pytest.mark.parametrize("prompt,species", [("", "dog"), ("a dog walks", "dgo")], ids=["empty-prompt", "bad-species"])
def test_generate_rejected_by_omg(addon, prefs, scene, omg_cli, tmp_path, prompt, species, record):
    out = tmp_path / "out"
    direct = common.run([omg_cli, "generate", "--species", species, "--seconds", "2", "-o", tmp_path / "direct",
                         "--", prompt])
    assert direct.returncode == 2, f"omg accepted {prompt!r}/{species!r}: exit {direct.returncode}"
    want = addon.cli.error_message(direct.stderr, 2)
    res, last, err, dt = generate(addon, expect_ok=False, prompt=prompt, species=species, seconds=SECONDS,
                                  output_dir=str(out))
    record("addon", f"generate rejected ({species}, {prompt!r})", f"{want} [{dt:.2f} s]")
    assert err is not None and want in err and "Traceback" not in err, f"report {err!r}, omg said {want!r}"
    assert last["result"] == {'CANCELLED'} and last["message"] == want
    assert not armatures(scene) and partial_dirs(out) == []


@pytest.mark.parametrize("mode,message", [
    ("fail", "omg: generate/dog/x-s0: decoder produced NaN"),       # exit 1: the failed task's error
    ("ok", "omg finished but wrote no manifest.json"),
])
def test_generate_failed_task(addon, prefs, scene, tmp_path, monkeypatch, mode, message):
    prefs.executable = str(common.write_fake_omg(tmp_path / "fake-omg"))
    monkeypatch.setenv("FAKE_MODE", mode)
    out = tmp_path / "out"
    res, last, err, _ = generate(addon, expect_ok=False, prompt="a dog walks", species="dog", output_dir=str(out))
    assert err is not None and message in err and "Traceback" not in err, err
    assert last["result"] == {'CANCELLED'} and last["message"] == message
    assert not armatures(scene) and partial_dirs(out) == []


def test_import_batch_not_a_manifest(addon, scene, tmp_path):
    bad = tmp_path / "manifest.json"
    bad.write_text('{"jobs": []}')
    with pytest.raises(RuntimeError, match="not an omg manifest"):
        bpy.ops.omg.import_batch(filepath=str(bad))
    assert addon.operators.last_result["result"] == {'CANCELLED'}


# --------------------------------------------------------------------------- generate

@pytest.mark.parametrize("fmt,species", [("GLB", "dog"), ("USD", "cat")])
def test_generate_imports_clip(addon, scene, omg_cli, species_info, tmp_path, fmt, species, record):
    out = tmp_path / "out"
    prompt = f"a {species} walks forward"
    res, last, err, dt = generate(addon, prompt=prompt, species=species, seed=7, seconds=SECONDS, fps=FPS,
                                  import_format=fmt, output_dir=str(out))
    frames = round(SECONDS * FPS)
    arms = armatures(scene)
    assert len(arms) == 1, [o.name for o in scene.objects]
    arm = arms[0]
    assert arm.name == f"{species}: {prompt}" and last["armatures"] == [arm.name]
    travel, art = check_clip(scene, arm, species_info[species]["joints"], frames, f"{fmt} {species}")
    record("addon", f"generate+import {fmt} {species}",
           f"{dt:.2f} s, {frames} frames, travel {travel:.2f} m, articulation {art:.2f} m")
    manifest = Path(last["manifest"])
    task = json.loads(manifest.read_text())["tasks"][0]
    assert task["species"] == species and task["seed"] == 7 and task["frames"] == frames
    assert task["id"] in last["message"], last["message"]
    assert manifest.parent.parent == out and partial_dirs(out) == []
    assert {f["format"] for f in task["files"]} >= {"glb", "usda", "png", "gif"}
    assert all((manifest.parent / f["path"]).is_file() for f in task["files"])
    # The contact sheet is shown in the panel, through the add-on's preview collection.
    sheet = Path(scene.omg.preview)
    assert sheet.suffix == ".png" and sheet.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", sheet
    assert addon.properties.has_preview(str(sheet))


def test_generate_uses_scene_settings(addon, scene, omg_cli, species_info, tmp_path):
    """Without options the operator takes the panel's settings; fps defaults to the scene's."""
    scene.render.fps = 24
    s = scene.omg
    s.prompt, s.species, s.seconds, s.output_dir = "a dog trots", "dog", SECONDS, str(tmp_path / "out")
    generate(addon)
    arm = armatures(scene)[0]
    check_clip(scene, arm, species_info["dog"]["joints"], round(SECONDS * 24), "scene settings")
    assert scene.render.fps == 24 and s.status.startswith("imported")


def test_timeline_from_markers_generates_its_segments_in_order(addon, scene, omg_cli, species_info, tmp_path,
                                                                record):
    """Markers name the segments; the timeline is edited with add, move and remove; omg.generate
    sends it as one prompt and the clip lasts the timeline, its manifest listing the segments."""
    scene.frame_start, scene.frame_end = 1, 150
    for frame, name in ((61, "sits down"), (1, "a dog walks forward")):
        scene.timeline_markers.new(name, frame=frame)
    assert bpy.ops.omg.segments_from_markers() == {'FINISHED'}
    s = scene.omg
    assert s.use_timeline and [(g.text, round(g.seconds, 3)) for g in s.segments] == \
        [("a dog walks forward", 2.0), ("sits down", 3.0)]
    # Editing: a third segment added after the first, moved last, then removed.
    assert bpy.ops.omg.segment_add() == {'FINISHED'} and s.segment_index == 1
    s.segments[1].text = "turns left"
    assert bpy.ops.omg.segment_move(direction='DOWN') == {'FINISHED'} and s.segment_index == 2
    assert [g.text for g in s.segments] == ["a dog walks forward", "sits down", "turns left"]
    assert addon.properties.timeline_prompt(s.segments)[0] == \
        "a dog walks forward # 2; sits down # 3; turns left # 2"
    assert bpy.ops.omg.segment_remove() == {'FINISHED'} and len(s.segments) == 2
    s.species, s.output_dir = "dog", str(tmp_path / "out")
    _, last, _, dt = generate(addon)
    arm = armatures(scene)[0]
    check_clip(scene, arm, species_info["dog"]["joints"], 150, "timeline")
    task = json.loads(Path(last["manifest"]).read_text())["tasks"][0]
    assert [(p["text"], p["start_frame"], p["step"]) for p in task["segments"]] == \
        [("a dog walks forward", 0, "action"), ("a dog sits down", 60, "change")], task["segments"]
    record("addon", "timeline from markers (2 segments, 5 s)", f"{dt:.2f} s")
    # A segment omg could not read is the add-on's error, before omg runs.
    s.segments[1].text = "sits # down"
    _, last, err, _ = generate(addon, expect_ok=False)
    assert err and "segment 2" in err and last["result"] == {'CANCELLED'}, err


# --------------------------------------------------------------------------- batch

@pytest.fixture(scope="module")
def batch_manifest(omg_cli, tmp_path_factory) -> Path:
    assert QUICKSTART.is_file(), f"{QUICKSTART} is missing"
    out = tmp_path_factory.mktemp("omg-batch")
    t0 = time.perf_counter()
    p = common.run([omg_cli, "batch", QUICKSTART, "--out", out, "--progress", "none"], timeout=1800)
    assert p.returncode == 0, f"omg batch exited {p.returncode}:\n{p.stderr[-3000:]}"
    common.record("addon", "omg batch quickstart", f"{time.perf_counter() - t0:.1f} s")
    return out / "manifest.json"


def test_import_batch_grid(addon, scene, batch_manifest, species_info, record):
    tasks = json.loads(batch_manifest.read_text())["tasks"]
    assert len(tasks) == 9 and all(t["status"] == "done" for t in tasks), [t["id"] for t in tasks]
    t0 = time.perf_counter()
    assert bpy.ops.omg.import_batch(filepath=str(batch_manifest), spacing=1.0) == {'FINISHED'}
    dt = time.perf_counter() - t0
    arms = armatures(scene)
    assert len(arms) == 9 and sorted(a.name for a in arms) == sorted(addon.operators.last_result["armatures"])
    by_task = {a["omg_task"]: a for a in arms}
    assert set(by_task) == {t["id"] for t in tasks}
    cells = []
    for t in tasks:                                        # manifest order = grid order
        arm = by_task[t["id"]]
        assert arm.name == f"{t['species']}: {t.get('prompt_used') or t['prompt']}"[:63], arm.name
        assert len(arm.data.bones) == species_info[t["species"]]["joints"]
        start, end = (round(x) for x in arm.animation_data.action.frame_range)
        assert end - start + 1 == t["frames"], f"{t['id']}: action {start}..{end}, manifest {t['frames']} frames"
        root = arm if arm.parent is None else arm.parent
        cells.append((root.location.x, root.location.y))
        assert all(c.name.startswith("omg ") for c in arm.users_collection)
    xs, ys = np.array(cells).T
    assert np.allclose(xs, np.tile(xs[:3], 3)) and np.allclose(ys, np.repeat(ys[::3], 3)), cells
    pitch = (xs[1] - xs[0], ys[0] - ys[3])
    assert np.allclose(np.diff(xs[:3]), pitch[0]) and np.allclose(-np.diff(ys[::3]), pitch[1]) \
        and min(pitch) >= 1.0, f"not a regular 3 x 3 grid: {cells}"
    # side by side: the areas the results move over (all bones, whole clip) do not overlap
    boxes = addon.importer.footprints(scene, [by_task[t["id"]] for t in tasks])
    for i in range(9):
        for j in range(i + 1, 9):
            a, b = boxes[i], boxes[j]
            assert a[2] < b[0] or b[2] < a[0] or a[3] < b[1] or b[3] < a[1], \
                f"{tasks[i]['id']} and {tasks[j]['id']} overlap: {a} {b}"
    assert scene.frame_end - scene.frame_start + 1 == max(t["frames"] for t in tasks)
    record("addon", "import_batch 9 results", f"{dt:.2f} s, grid pitch {pitch[0]:.1f} x {pitch[1]:.1f} m")


def test_import_batch_selected(addon, scene, batch_manifest):
    tasks = json.loads(batch_manifest.read_text())["tasks"]
    species = tasks[0]["species"]
    pattern = f"*/{species}/*"
    assert bpy.ops.omg.import_batch(filepath=str(batch_manifest), select=pattern, columns=5) == {'FINISHED'}
    want = [t for t in tasks if t["species"] == species]
    arms = armatures(scene)
    assert len(arms) == len(want) and {a["omg_task"] for a in arms} == {t["id"] for t in want}
    with pytest.raises(RuntimeError, match="no finished tasks matching"):
        bpy.ops.omg.import_batch(filepath=str(batch_manifest), select="nothing/*")


# --------------------------------------------------------------------------- UI definitions

class RecordingLayout:
    """Stands in for bpy's UILayout in draw(): checks each prop() names a real property and each
    operator() a registered operator, and records them."""

    def __init__(self, log):
        self.log, self.enabled, self.scale_y, self.use_property_split = log, True, 1.0, False

    def _sub(self, *a, **k):
        return RecordingLayout(self.log)
    row = column = box = split = _sub

    def prop(self, data, name, **kw):
        assert name in data.bl_rna.properties, f"draw() uses missing property {name!r} of {data}"
        self.log.append(("prop", name))

    def operator(self, idname, **kw):
        cat, _, op = idname.partition(".")
        assert hasattr(getattr(bpy.ops, cat), op) and getattr(getattr(bpy.ops, cat), op).idname(), idname
        self.log.append(("operator", idname))
        return type("Props", (), {})()

    def label(self, **kw):
        self.log.append(("label", kw.get("text", "")))


def test_panel_and_preferences_draw(addon, prefs, scene):
    panel = bpy.types.OMG_PT_generate
    assert (panel.bl_space_type, panel.bl_region_type, panel.bl_category) == ('VIEW_3D', 'UI', "omg")
    log = []
    panel.draw(type("P", (), {"layout": RecordingLayout(log)})(), bpy.context)
    props = {n for k, n in log if k == "prop"}
    assert {"prompt", "species", "seed", "seconds", "use_scene_fps", "in_place", "output_dir", "import_format"} <= props
    assert ("operator", "omg.generate") in log and ("operator", "omg.import_batch") in log
    log.clear()
    type(prefs).draw(_PrefsView(prefs, log), bpy.context)
    assert {n for k, n in log if k == "prop"} == {"executable", "checkpoint", "text_model"}
    assert ("operator", "omg.check") in log


class _PrefsView:
    """The preferences object with a recording layout (draw() reads self.layout and self's props)."""

    def __init__(self, prefs, log):
        self._prefs, self.layout = prefs, RecordingLayout(log)

    def __getattr__(self, name):
        return getattr(self._prefs, name)

    @property
    def bl_rna(self):
        return self._prefs.bl_rna


def test_generate_in_place(addon, scene, omg_cli, tmp_path, record):
    """--in-place keeps the root over the origin; without it the walk travels."""
    travel = {}
    for in_place in (False, True):
        bpy.ops.wm.read_homefile(use_empty=True)
        sc = bpy.context.scene
        sc.render.fps = 30
        generate(addon, prompt="a dog walks forward", species="dog", seconds=SECONDS, fps=FPS, in_place=in_place,
                 output_dir=str(tmp_path / f"out-{in_place}"))
        arm = armatures(sc)[0]
        frames = round(SECONDS * FPS)
        pos = heads(sc, arm, [0, frames - 1])
        travel[in_place] = float(np.linalg.norm(pos[-1, 0, :2] - pos[0, 0, :2]))    # root, ground plane
    record("addon", "root travel (2 s walk)", f"{travel[False]:.3f} m, in place {travel[True]:.4f} m")
    assert travel[False] > 0.3 and travel[True] < 0.05, f"root travel in the ground plane: {travel}"


def test_generate_onto_the_users_armature(addon, scene, omg_cli, data_dir, tmp_path, record):
    """Target Rig = Armature: the fox imported from its .glb gets the motion as a new action on
    its own armature (no new object), its mesh follows, and every bone's head is where omg's
    output puts it (the result imported separately and compared frame by frame)."""
    fox = data_dir / "assets" / "fox" / "Fox.glb"
    assert bpy.ops.import_scene.gltf(filepath=str(fox)) == {'FINISHED'}
    arm = next(o for o in scene.objects if o.type == 'ARMATURE')
    mesh = next(o for o in scene.objects if o.type == 'MESH' and any(m.type == 'ARMATURE' for m in o.modifiers))
    objects = {o.name for o in scene.objects}
    _, last, _, dt = generate(addon, prompt="a dog walks forward", species="dog", seconds=2.0, fps=30.0,
                              output_dir=str(tmp_path), target='ARMATURE', target_armature=arm.name)
    assert {o.name for o in scene.objects} == objects, "the result was imported as new objects"
    assert last["armatures"] == [arm.name]
    action = arm.animation_data.action
    assert action.name.startswith("dog: a dog walks forward"), action.name
    start, end = (round(x) for x in action.frame_range)
    assert end - start + 1 == 60 and (scene.frame_start, scene.frame_end) == (start, end)

    def verts(f):
        scene.frame_set(f)
        ev = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
        return np.array([tuple(ev.matrix_world @ v.co) for v in ev.data.vertices])

    assert np.abs(verts(start) - verts(end)).max() > 1.0, "the fox's mesh does not move"
    # omg's own output, imported on its own, as the reference.
    manifest = next(Path(tmp_path).rglob("manifest.json"))
    glb = next(manifest.parent.rglob("*.glb"))
    frames = [start, (start + end) // 2, end]
    ours = {pb.name: heads(scene, arm, frames)[:, k] for k, pb in enumerate(arm.pose.bones)}
    before = {o.as_pointer() for o in scene.objects}
    assert bpy.ops.import_scene.gltf(filepath=str(glb)) == {'FINISHED'}
    ref = next(o for o in scene.objects if o.type == 'ARMATURE' and o.as_pointer() not in before)
    ref_action = next(a for a in bpy.data.actions if a.name.startswith("a dog walks forward"))
    ref.animation_data.action = ref_action
    if hasattr(ref.animation_data, "action_slot") and ref_action.slots:
        ref.animation_data.action_slot = ref_action.slots[0]
    theirs = {pb.name: heads(scene, ref, frames)[:, k] for k, pb in enumerate(ref.pose.bones)}
    worst = max(float(np.abs(ours[n] - theirs[n]).max()) for n in ours if n in theirs)
    record("fox armature", "target rig", f"{dt:.1f} s, bone heads within {worst:.2e} of omg's output")
    assert worst < 1e-3, f"the armature's bones are up to {worst} from omg's output"


def test_generate_onto_an_armature_without_mesh(addon, scene, omg_cli, tmp_path):
    """An armature that deforms no mesh is refused with a message, before omg runs."""
    bpy.ops.object.armature_add()
    arm = bpy.context.active_object
    _, last, err, _ = generate(addon, expect_ok=False, prompt="a dog walks", species="dog",
                               output_dir=str(tmp_path), target='ARMATURE', target_armature=arm.name)
    assert err and "deforms no mesh" in err, err
