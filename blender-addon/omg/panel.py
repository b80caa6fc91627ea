"""The sidebar panel (3D viewport, tab "omg") and the File > Import menu entry."""
from __future__ import annotations

import os

import bpy
from bpy.types import Panel

from . import operators, properties, timeline


class OMG_PT_generate(Panel):
    """Prompt or timeline, species, seed, length, frame rate, output and the Generate button"""
    bl_idname = "OMG_PT_generate"
    bl_label = "omg"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "omg"

    def draw(self, context):
        """Draws the settings of `scene.omg`, the Generate button and omg's status."""
        layout = self.layout
        s = context.scene.omg
        layout.prop(s, "use_timeline")
        if s.use_timeline:
            timeline.draw(layout, s)
        else:
            layout.prop(s, "prompt", text="")
        row = layout.row(align=True)
        row.prop(s, "species")
        row.operator(operators.OMG_OT_refresh_species.bl_idname, text="", icon='FILE_REFRESH')
        if properties.species_error():
            layout.label(text=properties.species_error(), icon='ERROR')

        col = layout.column(align=True)
        col.prop(s, "seed")
        if not s.use_timeline:
            col.prop(s, "seconds")
        row = col.row(align=True)
        row.prop(s, "use_scene_fps")
        if s.use_scene_fps:
            row.label(text=f"{properties.scene_fps(context.scene):g} fps")
        else:
            row.prop(s, "fps")
        col.prop(s, "in_place")

        layout.prop(s, "target")
        if s.target == 'ARMATURE':
            layout.prop(s, "target_armature")
        elif s.target == 'FILE':
            layout.prop(s, "target_file")
        layout.prop(s, "output_dir")
        layout.prop(s, "import_format", expand=True)

        run = operators.running()
        row = layout.row()
        row.scale_y = 1.4
        row.enabled = run is None
        row.operator(operators.OMG_OT_generate.bl_idname, text="Generating..." if run else "Generate",
                     icon='PLAY')
        if s.status:
            layout.label(text=s.status, icon='SORTTIME' if run else 'INFO')
        if s.preview and os.path.isfile(s.preview):
            # The contact sheet of the last clip: keep it, or generate again with another seed.
            layout.template_icon(icon_value=properties.preview_icon(s.preview), scale=8.0)
        layout.operator(operators.OMG_OT_import_batch.bl_idname, text="Import Batch...", icon='IMPORT')


def menu_import(self, context):
    """File > Import > omg Batch (manifest.json)."""
    self.layout.operator(operators.OMG_OT_import_batch.bl_idname, text="omg Batch (manifest.json)")


classes = (OMG_PT_generate,)


def register():
    """Adds the import menu entry."""
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def unregister():
    """Removes the import menu entry."""
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
