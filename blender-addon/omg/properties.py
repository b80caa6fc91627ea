"""The panel's settings, stored per scene (`scene.omg`): prompt or timeline, species (listed by
`omg species --json`), seed, length, frame rate, in-place, output folder and import format."""
from __future__ import annotations

import os
import tempfile
import threading

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty,
                       PointerProperty, StringProperty)
from bpy.types import PropertyGroup

from . import cli, importer, preferences

DEFAULT_OUTPUT = "//omg/"

# Blender keeps only references to dynamic enum item strings, so they live here, keyed by the
# executable they were read from; every list handed out stays referenced in `_handed`. The list is
# read on a worker thread (`omg species --json` starts a process), never on the UI thread:
# `loading` names the executable being read, `error` says why the list could not be read.
_species = {"exe": None, "items": [], "error": "", "loading": None}
_lock = threading.Lock()
_done = threading.Condition(_lock)
_handed = []
_UNAVAILABLE = [("dog", "dog", "omg's species list is unavailable")]
_READING = [("dog", "dog", "reading omg's species list")]


def _read(exe: str):
    """Worker thread: reads the species list of `exe` into `_species`."""
    items, error = [], ""
    try:
        items = [(s["name"], s["name"], s.get("description", "")) for s in cli.species(exe)]
        # The default (the first item) is the dog: the species omg's animal motion was captured on.
        items.sort(key=lambda item: item[0] != "dog")
        error = "" if items else "omg lists no species"
    except cli.OmgError as e:
        error = str(e)
    with _done:
        if _species["loading"] == exe:
            _species.update(exe=exe, items=items or _UNAVAILABLE, error=error, loading=None)
            _handed.append(_species["items"])
        _done.notify_all()


def _redraw_when_read():
    """Timer on the main thread: redraws every area once the list has been read."""
    with _lock:
        if _species["loading"] is not None:
            return 0.2
    for window in bpy.context.window_manager.windows:
        for area in window.screen.areas:
            area.tag_redraw()
    return None


def species_items(self, context):
    """EnumProperty items from `omg species --json`, read once per executable (and again after
    `refresh_species()`) on a worker thread; a single "dog" item while the list is being read or
    omg cannot be asked."""
    try:
        exe, error = preferences.executable(context), ""
    except (cli.OmgError, KeyError) as e:
        exe, error = None, str(e)
    with _lock:
        if exe is None:
            _species.update(exe=None, items=_UNAVAILABLE, error=error, loading=None)
            return _UNAVAILABLE
        if _species["items"] and _species["exe"] == exe and _species["loading"] is None:
            return _species["items"]
        start = _species["loading"] != exe
        if start:
            _species["loading"] = exe
    if start:
        threading.Thread(target=_read, args=(exe,), name="omg species", daemon=True).start()
        if not bpy.app.background:
            bpy.app.timers.register(_redraw_when_read, first_interval=0.2)
    return _READING


def wait_species(timeout: float = 60.0) -> bool:
    """Blocks until a species list being read is in (for scripts and tests); False on timeout."""
    with _done:
        return _done.wait_for(lambda: _species["loading"] is None, timeout)


def species_error() -> str:
    """Why the species list could not be read from omg ("" when it was)."""
    return _species["error"]


def refresh_species():
    """Forgets the cached species list, so it is read from omg again."""
    with _lock:
        _species.update(exe=None, items=[], error="", loading=None)


# The contact sheet of the last generated clip, as a Blender preview icon.
_previews = {"collection": None}


def preview_icon(path: str) -> int:
    """The icon id of the picture at `path` (loaded once into the add-on's preview collection)."""
    import bpy.utils.previews
    if _previews["collection"] is None:
        _previews["collection"] = bpy.utils.previews.new()
    collection = _previews["collection"]
    if path not in collection:
        collection.load(path, path, 'IMAGE')
    return collection[path].icon_id


def has_preview(path: str) -> bool:
    """Whether the picture at `path` is in the preview collection."""
    collection = _previews["collection"]
    return collection is not None and path in collection


def scene_fps(scene) -> float:
    """The scene's frame rate in frames per second."""
    return scene.render.fps / scene.render.fps_base


def output_root(path: str) -> str:
    """The absolute output folder for a setting like "//omg/": relative to the .blend's folder,
    or inside the temporary folder while the file is unsaved."""
    path = path or DEFAULT_OUTPUT
    if path.startswith("//") and not bpy.data.filepath:
        rest = path[2:].strip("/\\") or "omg"
        return os.path.join(tempfile.gettempdir(), "omg-blender", rest)
    return os.path.normpath(bpy.path.abspath(path))


class OMG_PG_segment(PropertyGroup):
    """One segment of a timeline: what the animal does, for how long."""

    text: StringProperty(name="Text", description="What the animal does in this segment, e.g. 'sits down' "
                         "(a segment without a subject takes the first one's)", default="")
    seconds: FloatProperty(name="Seconds", description="How long the segment lasts", default=2.0,
                           min=0.1, max=cli.MAX_SECONDS, soft_max=30.0, precision=1)


def timeline_prompt(segments) -> tuple[str, float]:
    """The prompt omg reads for `segments` (`text # seconds; ...`) and their total length in
    seconds; raises cli.OmgError naming the segment when one cannot be said that way."""
    if not segments:
        raise cli.OmgError("the timeline has no segments (add one, or turn Timeline off)")
    parts, total = [], 0.0
    for i, seg in enumerate(segments, 1):
        text = " ".join(seg.text.split())
        if not text:
            raise cli.OmgError(f"timeline segment {i} has no text")
        if "#" in text or ";" in text:
            raise cli.OmgError(f"timeline segment {i} '{text}' holds '#' or ';', which separate segments")
        parts.append(f"{text} # {seg.seconds:g}")
        total += seg.seconds
    if total > cli.MAX_SECONDS:
        raise cli.OmgError(f"the timeline lasts {total:g} s, over omg's {cli.MAX_SECONDS:g} s")
    return "; ".join(parts), total


class OMG_PG_settings(PropertyGroup):
    """What the omg panel generates next."""

    prompt: StringProperty(name="Prompt", description="What the animal does, e.g. 'a dog trots forward'",
                           default="a dog walks forward")
    use_timeline: BoolProperty(name="Timeline", description="Generate the segments below in order, "
                               "each for its own seconds, instead of the prompt", default=False)
    segments: CollectionProperty(name="Segments", type=OMG_PG_segment)
    segment_index: IntProperty(name="Segment", description="The segment selected in the list", default=0)
    species: EnumProperty(name="Species", description="The animal (its skeleton and proportions)",
                          items=species_items)
    seed: IntProperty(name="Seed", description="Random seed: the same seed gives the same motion",
                      default=0, min=0)
    seconds: FloatProperty(name="Seconds", description="Length of the clip", default=cli.DEFAULT_SECONDS,
                           min=cli.MIN_SECONDS, max=cli.MAX_SECONDS, soft_max=60.0, precision=1)
    use_scene_fps: BoolProperty(name="Scene Frame Rate", description="Generate at the scene's frame rate",
                                default=True)
    fps: FloatProperty(name="FPS", description="Frame rate of the clip", default=cli.DEFAULT_FPS,
                       min=cli.MIN_FPS, max=cli.MAX_FPS)
    in_place: BoolProperty(name="In Place", description="Keep the root over the origin (no travel)",
                           default=False)
    output_dir: StringProperty(name="Output", description="Folder for omg's files; '//' is the .blend's folder "
                               "(a temporary folder while the file is unsaved)",
                               default=DEFAULT_OUTPUT, subtype='DIR_PATH')
    import_format: EnumProperty(name="Import", description="Which of omg's files to import",
                                items=importer.format_items(), default='GLB')
    target: EnumProperty(name="Target Rig", description="What omg animates",
                         items=[('SPECIES', "Species", "omg's own skeleton of the species, imported as a new object"),
                                ('ARMATURE', "Armature", "Your armature (with the mesh it deforms): the motion "
                                 "is added to it as a new action"),
                                ('FILE', "File", "A character file (.glb, .gltf, USD or .bvh): imported with the motion")],
                         default='SPECIES')
    target_armature: PointerProperty(name="Armature", description="The armature to animate",
                                     type=bpy.types.Object, poll=lambda self, o: o.type == 'ARMATURE')
    target_file: StringProperty(name="Character", description="A quadruped character: .glb/.gltf or .usda/.usd/.usdc (skinned) or .bvh",
                                default="", subtype='FILE_PATH')
    status: StringProperty(name="Status", description="What omg is doing or did last", default="")
    preview: StringProperty(name="Preview", description="Contact sheet of the last generated clip",
                            default="", subtype='FILE_PATH')


classes = (OMG_PG_segment, OMG_PG_settings)


def register():
    """Adds `scene.omg`."""
    bpy.types.Scene.omg = bpy.props.PointerProperty(type=OMG_PG_settings)


def unregister():
    """Removes `scene.omg` and the preview collection."""
    del bpy.types.Scene.omg
    if _previews["collection"] is not None:
        import bpy.utils.previews
        bpy.utils.previews.remove(_previews["collection"])
        _previews["collection"] = None
