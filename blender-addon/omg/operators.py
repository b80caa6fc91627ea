"""The add-on's operators: `omg.generate` (run `omg generate`, then import the clip),
`omg.import_batch` (import the results of an `omg batch` manifest in a grid) and
`omg.refresh_species`.

`omg.generate` runs omg as a child process. From the UI it is modal: a timer polls the process,
the status bar shows omg's progress, and Esc terminates omg and removes its partial files. With
`wait=True`, in background Blender (no event loop) or without a window it waits instead, which is
what scripts and tests use. Errors are reported with omg's own message, never as a traceback."""
from __future__ import annotations

import fnmatch
import os

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy.types import Operator
from bpy_extras.io_utils import ImportHelper

from . import cli, importer, preferences, properties, target

#: The outcome of the last omg operator, for scripts (a failed operator called from Python raises
#: RuntimeError with its report, so its return value is kept here too): "operator", "result"
#: ({'FINISHED'} or {'CANCELLED'}), "message", "armatures" (object names), "manifest".
last_result: dict = {}

# The `cli.Run` of the modal generate in progress (one at a time), for the panel.
_active = {"run": None}

TIMER_S = 0.2


def running():
    """The `cli.Run` of the omg.generate in progress in the UI, or None."""
    return _active["run"]


def _record(op: str, result: set, message: str, armatures=(), manifest: str = ""):
    last_result.clear()
    last_result.update(operator=op, result=set(result), message=message, armatures=list(armatures),
                       manifest=manifest)


def _redraw(context):
    for window in getattr(context.window_manager, "windows", []):
        for area in window.screen.areas:
            if area.type == 'VIEW_3D':
                area.tag_redraw()


class OMG_OT_generate(Operator):
    """Generate an animal animation from the prompt with omg and import it"""
    bl_idname = "omg.generate"
    bl_label = "Generate"
    # No 'REGISTER': redoing from the Adjust Last Operation panel would start omg again.
    bl_options = {'UNDO'}

    # Options not given take the panel's settings (scene.omg).
    prompt: StringProperty(name="Prompt", description="What the animal does", options={'SKIP_SAVE'})
    species: StringProperty(name="Species", description="A species name from `omg species`",
                            options={'SKIP_SAVE'})
    seed: IntProperty(name="Seed", min=0, options={'SKIP_SAVE'})
    seconds: FloatProperty(name="Seconds", min=cli.MIN_SECONDS, max=cli.MAX_SECONDS,
                           default=cli.DEFAULT_SECONDS, options={'SKIP_SAVE'})
    fps: FloatProperty(name="FPS", description="Frame rate; 0 uses the panel's setting", min=0.0,
                       max=cli.MAX_FPS, options={'SKIP_SAVE'})
    in_place: BoolProperty(name="In Place", options={'SKIP_SAVE'})
    output_dir: StringProperty(name="Output", description="Folder for omg's files", subtype='DIR_PATH',
                               options={'SKIP_SAVE'})
    import_format: EnumProperty(name="Import", items=importer.format_items(), default='GLB',
                                options={'SKIP_SAVE'})
    target: EnumProperty(name="Target Rig", items=[('SPECIES', "Species", ""), ('ARMATURE', "Armature", ""),
                                                   ('FILE', "File", "")], default='SPECIES', options={'SKIP_SAVE'})
    target_armature: StringProperty(name="Armature", description="Name of the armature object to animate",
                                    options={'SKIP_SAVE'})
    target_file: StringProperty(name="Character", description="A .glb, .gltf, USD or .bvh character", subtype='FILE_PATH',
                                options={'SKIP_SAVE'})
    wait: BoolProperty(name="Wait", description="Block until omg finishes (for scripts)",
                       options={'SKIP_SAVE', 'HIDDEN'})
    timeout: FloatProperty(name="Timeout", description="With wait: seconds before omg is stopped (0: none)",
                           min=0.0, options={'SKIP_SAVE', 'HIDDEN'})

    def _params(self, context) -> dict:
        # Read a panel setting only when needed: reading `species` may ask omg for its list.
        s = context.scene.omg
        names = ("prompt", "species", "seed", "seconds", "in_place", "output_dir", "import_format")
        p = {n: getattr(self if self.properties.is_property_set(n) else s, n) for n in names}
        if s.use_timeline and not self.properties.is_property_set("prompt"):
            # The panel's timeline is the prompt, and its length the clip's unless one is given.
            p["prompt"], total = properties.timeline_prompt(s.segments)
            if not self.properties.is_property_set("seconds"):
                p["seconds"] = total
        p["fps"] = self.fps if self.properties.is_property_set("fps") and self.fps > 0 else (
            properties.scene_fps(context.scene) if s.use_scene_fps else s.fps)
        p["target"] = self.target if self.properties.is_property_set("target") else s.target
        if self.properties.is_property_set("target_armature"):
            p["armature"] = bpy.data.objects.get(self.target_armature)
            if p["armature"] is None or p["armature"].type != 'ARMATURE':
                p["armature"] = None
        else:
            p["armature"] = s.target_armature
        p["target_file"] = self.target_file if self.properties.is_property_set("target_file") else s.target_file
        return p

    def _rig(self, p) -> str:
        """The character file to pass as --rig ("" for the species' skeleton); an armature is
        exported first."""
        self._armature = None
        if p["target"] == 'ARMATURE':
            if p["armature"] is None:
                raise cli.OmgError("Target Rig is Armature but no armature is chosen")
            self._armature = p["armature"]
            return target.export_armature(p["armature"], target.scratch_folder())
        if p["target"] == 'FILE':
            path = bpy.path.abspath(p["target_file"]) if p["target_file"] else ""
            if not path or not os.path.isfile(path):
                raise cli.OmgError(f"target rig file '{p['target_file']}' not found")
            return path
        return ""

    def _fail(self, context, message: str):
        self.report({'ERROR'}, message)
        context.scene.omg.status = message
        _record("generate", {'CANCELLED'}, message)
        return {'CANCELLED'}

    def execute(self, context):
        """Starts omg; waits for it (wait=True, background) or continues modally."""
        if running() is not None:
            return self._fail(context, "omg is already running (press Esc in the viewport to cancel it)")
        try:
            p = self._params(context)
        except cli.OmgError as e:
            return self._fail(context, str(e))
        self._fmt = p["import_format"]
        root = properties.output_root(p["output_dir"])
        try:
            exe = preferences.executable(context)
            try:
                staging = cli.make_staging(root)
            except OSError as e:
                raise cli.OmgError(f"cannot create the output folder {root}: {e.strerror or e}") from None
            prefs = preferences.get(context)
            rig = self._rig(p)
            args = cli.generate_args(p["prompt"], p["species"], staging, seed=p["seed"], seconds=p["seconds"],
                                     fps=p["fps"], in_place=p["in_place"], rig=rig,
                                     formats=("glb",) if self._armature is not None else (),
                                     checkpoint=bpy.path.abspath(prefs.checkpoint) if prefs.checkpoint else "",
                                     text_model=bpy.path.abspath(prefs.text_model) if prefs.text_model else "")
            self._run = cli.Run([exe, *args], staging)
        except cli.OmgError as e:
            return self._fail(context, str(e))
        self._root = root
        if self.wait or bpy.app.background or context.window is None:
            try:
                self._run.wait(self.timeout)
            except cli.OmgError as e:
                return self._fail(context, str(e))
            return self._finish(context)
        _active["run"] = self._run
        wm = context.window_manager
        self._timer = wm.event_timer_add(TIMER_S, window=context.window)
        wm.modal_handler_add(self)
        self._show(context)
        return {'RUNNING_MODAL'}

    def invoke(self, context, event):
        """From the UI: the same as execute (which goes modal)."""
        return self.execute(context)

    def _show(self, context):
        run = self._run
        text = run.status_text()
        context.scene.omg.status = text
        if context.workspace is not None:
            context.workspace.status_text_set(text)
        _redraw(context)

    def _end(self, context):
        wm = context.window_manager
        if getattr(self, "_timer", None) is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        _active["run"] = None
        _redraw(context)

    def modal(self, context, event):
        """Esc cancels omg; each timer tick shows progress and, once omg exits, imports."""
        try:
            return self._step(context, event)
        except Exception as e:          # never leave omg running or the panel stuck on a bug
            self._run.cancel()
            self._end(context)
            return self._fail(context, f"omg add-on error: {type(e).__name__}: {e}")

    def _step(self, context, event):
        if event.type == 'ESC' and event.value == 'PRESS':
            self._run.cancel()
            self._end(context)
            message = "omg cancelled; its partial files were removed"
            self.report({'WARNING'}, message)
            context.scene.omg.status = message
            _record("generate", {'CANCELLED'}, message)
            return {'CANCELLED'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        self._run.poll()
        if self._run.returncode is None:
            self._show(context)
            return {'PASS_THROUGH'}
        self._end(context)
        return self._finish(context)

    def cancel(self, context):
        """Blender stops the operator (file load, quit): stop omg too."""
        if getattr(self, "_run", None) is not None:
            self._run.cancel()
        self._end(context)

    def _finish(self, context):
        run = self._run
        try:
            run.check()
            try:
                done = [t for t in cli.load_manifest(os.path.join(run.staging, "manifest.json"))
                        if t.status == "done"]
                if not done:
                    raise cli.OmgError("omg finished but its manifest has no finished task")
                stem = os.path.splitext(os.path.basename(next(iter(done[0].files.values()), "clip")))[0]
                dest = cli.publish(run.staging, os.path.join(self._root, f"{done[0].species}-{stem}"))
            except (cli.OmgError, OSError):
                run.discard()
                raise
            manifest = os.path.join(dest, "manifest.json")
            task = [t for t in cli.load_manifest(manifest) if t.status == "done"][0]
            scene = context.scene
            if self._armature is not None:
                # The user's own armature: the motion becomes a new action on it.
                arm = self._armature
                importer.set_scene_fps(scene, task.fps)
                action = target.apply_result(task.files["glb"], arm, importer.short_name(task.label),
                                             task.prompt)
                arm["omg_task"] = task.id
                rng = (int(round(action.frame_range[0])), int(round(action.frame_range[1])))
            else:
                arm, _objects, rng = importer.import_task(task, self._fmt, scene)
            importer.set_frame_range(scene, [rng])
        except cli.OmgError as e:
            return self._fail(context, str(e))
        except OSError as e:
            return self._fail(context, f"cannot move omg's files into {self._root}: {e.strerror or e}")
        message = "omg: " + cli.describe(task)
        used = task.entry.get("prompt_used")
        if used and used != task.prompt:
            message += f", prompt used: '{used}'"
        self.report({'INFO'}, message)
        scene.omg.status = f"imported {arm.name}"
        sheet = task.files.get("png", "")
        scene.omg.preview = sheet if os.path.isfile(sheet) else ""
        if scene.omg.preview:
            properties.preview_icon(sheet)
        _record("generate", {'FINISHED'}, message, [arm.name], manifest)
        return {'FINISHED'}


class OMG_OT_import_batch(Operator, ImportHelper):
    """Import the results of an omg batch (its manifest.json), one armature each, in a grid"""
    bl_idname = "omg.import_batch"
    bl_label = "Import omg Batch"
    bl_options = {'REGISTER', 'UNDO'}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={'HIDDEN'})
    import_format: EnumProperty(name="Import", items=importer.format_items(), default='GLB')
    select: StringProperty(name="Select", description="Only tasks whose id matches one of these patterns "
                           "(comma separated, * and ? allowed, e.g. 'quickstart/dog/*'); empty: all")
    columns: IntProperty(name="Columns", description="Results per grid row (0: a square grid)", default=0, min=0)
    spacing: FloatProperty(name="Spacing", description="Gap between the areas the results move over",
                           default=1.0, min=0.0, unit='LENGTH')

    def _fail(self, message: str):
        self.report({'ERROR'}, message)
        _record("import_batch", {'CANCELLED'}, message)
        return {'CANCELLED'}

    def _selected(self, tasks):
        pats = [p.strip() for p in self.select.split(",") if p.strip()]
        return [t for t in tasks if not pats or any(fnmatch.fnmatchcase(t.id, p) for p in pats)]

    def execute(self, context):
        """Imports every selected finished task of the manifest at `filepath`."""
        try:
            tasks = self._selected(cli.load_manifest(self.filepath))
        except cli.OmgError as e:
            return self._fail(str(e))
        failed = [t for t in tasks if t.status != "done"]
        tasks = [t for t in tasks if t.status == "done"]
        if not tasks:
            what = f" matching '{self.select}'" if self.select else ""
            return self._fail(f"{self.filepath}: no finished tasks{what} to import")
        scene = context.scene
        folder = os.path.basename(os.path.dirname(os.path.abspath(self.filepath))) or "batch"
        collection = bpy.data.collections.new(f"omg {folder}")
        scene.collection.children.link(collection)
        columns = self.columns or importer.auto_columns(len(tasks))
        results, ranges = [], []
        try:
            for task in tasks:
                arm, objects, rng = importer.import_task(task, self.import_format, scene, collection)
                results.append((arm, objects))
                ranges.append(rng)
        except cli.OmgError as e:
            return self._fail(f"{e} (after importing {len(results)} of {len(tasks)})")
        importer.set_frame_range(scene, ranges)
        boxes = importer.footprints(scene, [arm for arm, _ in results])
        for (_, objects), (dx, dy) in zip(results, importer.grid_offsets(boxes, columns, self.spacing)):
            importer.offset(objects, dx, dy)
        names = [arm.name for arm, _ in results]
        if len({t.fps for t in tasks}) > 1:
            self.report({'WARNING'}, "the results have different frame rates; the scene uses the last one's")
        for t in failed:
            self.report({'WARNING'}, f"skipped failed task {t.id}: {t.error}")
        message = f"imported {len(names)} omg results from {self.filepath}"
        if failed:
            message += f" ({len(failed)} failed tasks skipped)"
        self.report({'INFO'}, message)
        _record("import_batch", {'FINISHED'}, message, names, self.filepath)
        return {'FINISHED'}

    def draw(self, context):
        """The file browser's side panel: format, selection and grid."""
        layout = self.layout
        layout.use_property_split = True
        for name in ("import_format", "select", "columns", "spacing"):
            layout.prop(self, name)


class OMG_OT_refresh_species(Operator):
    """Ask omg again for the species it can animate"""
    bl_idname = "omg.refresh_species"
    bl_label = "Refresh Species"
    bl_options = {'REGISTER', 'INTERNAL'}

    def execute(self, context):
        """Re-reads `omg species --json`."""
        properties.refresh_species()
        items = properties.species_items(None, context)
        if bpy.app.background:
            # A script (or the test suite) wants the answer now; the UI gets it by a redraw.
            properties.wait_species()
            items = properties.species_items(None, context)
        error = properties.species_error()
        if error:
            self.report({'ERROR'}, error)
            return {'CANCELLED'}
        self.report({'INFO'}, f"omg lists {len(items)} species")
        return {'FINISHED'}


classes = (OMG_OT_generate, OMG_OT_import_batch, OMG_OT_refresh_species)
