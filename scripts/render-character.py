"""Renders one animation of a skinned glTF character as a contact sheet: N evenly spaced frames,
a side view above a top view, Blender's Workbench renderer, in headless bpy (the test venv).

    .venv/bin/python scripts/render-character.py OUT.glb "animation name" SHEET.png [FRAMES]

Used for reports/retarget.md (omg's motion on the user's own character, as a person sees it).
Each cell is framed on the skinned mesh at that frame, so the sheet shows posture, not travel."""
from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import bpy
import numpy as np

CELL = (320, 240)


def main(glb: str, animation: str, out: str, frames: int = 6) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.import_scene.gltf(filepath=glb) == {'FINISHED'}, glb
    scene = bpy.context.scene
    arm = next(o for o in scene.objects if o.type == 'ARMATURE')
    action = next((a for a in bpy.data.actions if a.name.startswith(animation)), None)
    if action is None:
        sys.exit(f"{glb}: no animation '{animation}' (it has {[a.name for a in bpy.data.actions]})")
    arm.animation_data.action = action
    if hasattr(arm.animation_data, "action_slot") and action.slots:
        arm.animation_data.action_slot = action.slots[0]
    mesh = next(o for o in scene.objects
                if o.type == 'MESH' and any(m.type == 'ARMATURE' for m in o.modifiers))
    scene.render.engine = 'BLENDER_WORKBENCH'
    scene.display.shading.light = 'STUDIO'
    scene.display.shading.color_type = 'TEXTURE'
    scene.render.resolution_x, scene.render.resolution_y = CELL
    cam = bpy.data.objects.new("sheet camera", bpy.data.cameras.new("sheet camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.data.type = 'ORTHO'
    first, last = action.frame_range
    picks = [round(first + (last - first) * i / max(1, frames - 1)) for i in range(frames)]
    w, h = CELL
    sheet = np.zeros((2 * h, frames * w, 4), dtype=np.float32)
    cell = Path(tempfile.mkdtemp(prefix="omg-render-")) / "cell.png"
    for k, f in enumerate(picks):
        scene.frame_set(int(f))
        ev = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
        vs = np.array([tuple(ev.matrix_world @ v.co) for v in ev.data.vertices])
        lo, hi = vs.min(0), vs.max(0)
        c, size = (lo + hi) / 2, float(max(hi - lo)) * 1.3
        views = [((c[0] + 3 * size, c[1], c[2]), (math.pi / 2, 0, math.pi / 2)),   # from +X
                 ((c[0], c[1], c[2] + 3 * size), (0, 0, 0))]                       # from above
        for row, (loc, rot) in enumerate(views):
            cam.location, cam.rotation_euler = loc, rot
            cam.data.ortho_scale, cam.data.clip_end = size, 10 * size
            scene.render.filepath = str(cell)
            bpy.ops.render.render(write_still=True)
            img = bpy.data.images.load(str(cell), check_existing=False)
            px = np.array(img.pixels[:], dtype=np.float32).reshape(h, w, 4)[::-1]
            sheet[row * h:(row + 1) * h, k * w:(k + 1) * w] = px
            bpy.data.images.remove(img)
    img = bpy.data.images.new("sheet", frames * w, 2 * h)
    img.pixels[:] = sheet[::-1].ravel()
    img.filepath_raw = out
    img.file_format = 'PNG'
    img.save()
    print(f"wrote {out}: frames {picks}")


if __name__ == "__main__":
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]) if len(sys.argv) == 5 else 6)
