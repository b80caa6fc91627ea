"""Bringing omg's files into the scene with Blender's own importers (glTF by default, USD as an
option): one armature per clip, named after species and prompt, the scene's frame rate and range
set to the clip, and several clips laid out in a grid whose cells fit the paths they travel.

Nothing here runs omg; `cli` does that."""
from __future__ import annotations

import math

import bpy

from .cli import OmgError

#: The import choices: enum identifier -> (manifest format, UI name, description).
IMPORT_FORMATS = {
    'GLB': ("glb", "glTF", "Import the .glb with Blender's glTF importer"),
    'USD': ("usda", "USD", "Import the .usda (UsdSkel) with Blender's USD importer"),
}

#: Longest object/action name used, so names stay valid in Blender 4.2 (63 bytes).
MAX_NAME = 63


def format_items():
    """EnumProperty items for the import format."""
    return [(key, name, desc) for key, (_, name, desc) in IMPORT_FORMATS.items()]


def set_scene_fps(scene, fps: float):
    """Sets the scene's frame rate to `fps` (non-integer rates through fps_base), so the importers
    key one Blender frame per clip frame."""
    ifps = max(1, int(round(fps)))
    scene.render.fps = ifps
    scene.render.fps_base = ifps / fps


def short_name(name: str) -> str:
    """`name` cut to Blender's name length (63 bytes), with an ellipsis when cut."""
    return _short(name)


def _short(name: str) -> str:
    data = name.encode("utf-8")
    if len(data) <= MAX_NAME:
        return name
    return data[:MAX_NAME - 3].decode("utf-8", errors="ignore").rstrip() + "..."


def import_clip(path: str, fmt: str) -> list:
    """Imports one file (`fmt` a key of IMPORT_FORMATS) into the current scene and returns the
    objects it added to the scene.
    Raises OmgError when the importer is missing or fails."""
    scene = bpy.context.scene
    before = {o.as_pointer() for o in scene.objects}
    try:
        if fmt == 'GLB':
            res = bpy.ops.import_scene.gltf(filepath=path, bone_heuristic='BLENDER',
                                            guess_original_bind_pose=True)
        elif fmt == 'USD':
            res = bpy.ops.wm.usd_import(filepath=path, import_skeletons=True, set_frame_range=False)
        else:
            raise OmgError(f"unknown import format '{fmt}' (known: {', '.join(IMPORT_FORMATS)})")
    except (AttributeError, RuntimeError) as e:
        raise OmgError(f"Blender could not import {path}: {str(e).strip()}") from None
    if res != {'FINISHED'}:
        raise OmgError(f"Blender's importer did not import {path} ({', '.join(sorted(res))})")
    # Only what went into the scene: the glTF importer also makes an unlinked bone-shape object.
    return [o for o in scene.objects if o.as_pointer() not in before]


def armature_of(objects: list, path: str):
    """The one armature among `objects` (what an import of `path` created)."""
    arms = [o for o in objects if o.type == 'ARMATURE']
    if len(arms) != 1:
        raise OmgError(f"expected one armature in {path}, the importer made {len(arms)}")
    return arms[0]


def action_of(arm):
    """The armature's active action, or None."""
    ad = arm.animation_data
    return ad.action if ad else None


def name_result(arm, label: str):
    """Names the armature object, its data and its action after `label` ("species: prompt")."""
    name = _short(label)
    arm.name = name
    arm.data.name = name
    action = action_of(arm)
    if action is not None:
        action.name = name
    arm["omg_label"] = label


def frame_range(arm) -> tuple[int, int] | None:
    """The (first, last) frame of the armature's action, rounded to whole frames."""
    action = action_of(arm)
    if action is None:
        return None
    start, end = action.frame_range
    return int(math.floor(start + 1e-6)), int(math.ceil(end - 1e-6))


def set_frame_range(scene, ranges: list[tuple[int, int]]):
    """Sets the scene's frame range to cover all `ranges`."""
    ranges = [r for r in ranges if r is not None]
    if not ranges:
        return
    scene.frame_start = min(r[0] for r in ranges)
    scene.frame_end = max(r[1] for r in ranges)
    scene.frame_set(scene.frame_start)


def result_objects(arm, objects: list) -> list:
    """The armature's own objects among those an import made: its topmost new ancestor (USD's
    SkelRoot) with all that one's descendants. Helpers such as the glTF importer's bone shapes
    (in its hidden "glTF_not_exported" collection) are not included."""
    new = {o.as_pointer() for o in objects}
    top = arm
    while top.parent is not None and top.parent.as_pointer() in new:
        top = top.parent
    return [top, *top.children_recursive]


def offset(objects: list, dx: float, dy: float):
    """Moves a result (its first object is the topmost) by (dx, dy) metres in the ground plane."""
    objects[0].location.x += dx
    objects[0].location.y += dy


def footprints(scene, arms: list, samples: int = 16) -> list[tuple[float, float, float, float]]:
    """The ground-plane box (min x, min y, max x, max y) each armature's bones cover over the
    scene's frame range, from `samples` evaluated frames (one scene evaluation per frame)."""
    first, last = scene.frame_start, scene.frame_end
    frames = sorted({round(first + (last - first) * k / max(1, samples - 1)) for k in range(samples)})
    boxes = [[math.inf, math.inf, -math.inf, -math.inf] for _ in arms]
    for f in frames:
        scene.frame_set(f)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for box, arm in zip(boxes, arms):
            ev = arm.evaluated_get(depsgraph)
            for pb in ev.pose.bones:
                p = ev.matrix_world @ pb.head
                box[0], box[1] = min(box[0], p.x), min(box[1], p.y)
                box[2], box[3] = max(box[2], p.x), max(box[3], p.y)
    scene.frame_set(first)
    return [tuple(b) for b in boxes]


def grid_offsets(boxes: list, columns: int, gap: float) -> list[tuple[float, float]]:
    """Ground-plane offsets that put result i in column i % columns (along +X) and row
    i // columns (along -Y), with cells as large as all the boxes together plus `gap`, so no two
    results' paths overlap however far they travel."""
    width = max(b[2] for b in boxes) - min(b[0] for b in boxes) + gap
    depth = max(b[3] for b in boxes) - min(b[1] for b in boxes) + gap
    return [((i % columns) * width, -(i // columns) * depth) for i in range(len(boxes))]


def auto_columns(n: int) -> int:
    """Columns of a square-ish grid for n results."""
    return max(1, math.ceil(math.sqrt(n)))


def import_task(task, fmt: str, scene, collection=None):
    """Imports one manifest task in format `fmt` (falling back to the other importable format
    when the task lacks it), moving it into `collection` when given. Returns (armature, the
    result's objects with the topmost first, frame range)."""
    want = IMPORT_FORMATS[fmt][0]
    if want not in task.files:
        others = [k for k, (f, _, _) in IMPORT_FORMATS.items() if f in task.files]
        if not others:
            raise OmgError(f"{task.id}: no .glb or .usda file in the manifest")
        fmt = others[0]
        want = IMPORT_FORMATS[fmt][0]
    path = task.files[want]
    set_scene_fps(scene, task.fps)
    imported = import_clip(path, fmt)
    arm = armature_of(imported, path)
    objects = result_objects(arm, imported)
    if collection is not None:
        for o in objects:
            for c in list(o.users_collection):
                c.objects.unlink(o)
            collection.objects.link(o)
    name_result(arm, task.label)
    arm["omg_task"] = task.id
    return arm, objects, frame_range(arm)
