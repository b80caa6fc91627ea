"""The panel's timeline: a list of segments (text and seconds) that `omg.generate` sends as one
prompt (`text # seconds; ...`, see omg's GUIDE), edited with add, remove and move, or read from
the scene's timeline markers (each marker's name is a segment's text, lasting to the next marker
or the scene's end)."""
from __future__ import annotations

import bpy
from bpy.props import EnumProperty
from bpy.types import Operator, UIList

from . import properties


class OMG_UL_segments(UIList):
    """A timeline segment: its text and seconds on one row."""
    bl_idname = "OMG_UL_segments"

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        """One row: the text (editable in place) and the seconds."""
        row = layout.row(align=True)
        row.prop(item, "text", text="", emboss=False, placeholder="what the animal does")
        row.prop(item, "seconds", text="")


class OMG_OT_segment_add(Operator):
    """Add a timeline segment after the selected one"""
    bl_idname = "omg.segment_add"
    bl_label = "Add Segment"
    bl_options = {'REGISTER', 'UNDO', 'INTERNAL'}

    def execute(self, context):
        """Adds a segment (with the prompt's text when the timeline is empty) and selects it."""
        s = context.scene.omg
        seg = s.segments.add()
        seg.text = s.prompt if len(s.segments) == 1 else ""
        at = min(s.segment_index + 1, len(s.segments) - 1) if len(s.segments) > 1 else 0
        s.segments.move(len(s.segments) - 1, at)
        s.segment_index = at
        return {'FINISHED'}


class OMG_OT_segment_remove(Operator):
    """Remove the selected timeline segment"""
    bl_idname = "omg.segment_remove"
    bl_label = "Remove Segment"
    bl_options = {'REGISTER', 'UNDO', 'INTERNAL'}

    @classmethod
    def poll(cls, context):
        """Only while there is a segment to remove."""
        return len(context.scene.omg.segments) > 0

    def execute(self, context):
        """Removes the selected segment; the one before it is selected."""
        s = context.scene.omg
        s.segments.remove(s.segment_index)
        s.segment_index = max(0, min(s.segment_index, len(s.segments) - 1))
        return {'FINISHED'}


class OMG_OT_segment_move(Operator):
    """Move the selected timeline segment earlier or later"""
    bl_idname = "omg.segment_move"
    bl_label = "Move Segment"
    bl_options = {'REGISTER', 'UNDO', 'INTERNAL'}

    direction: EnumProperty(items=[('UP', "Up", "Earlier"), ('DOWN', "Down", "Later")])

    def execute(self, context):
        """Swaps the selected segment with its neighbour."""
        s = context.scene.omg
        to = s.segment_index + (-1 if self.direction == 'UP' else 1)
        if not 0 <= to < len(s.segments):
            return {'CANCELLED'}
        s.segments.move(s.segment_index, to)
        s.segment_index = to
        return {'FINISHED'}


class OMG_OT_segments_from_markers(Operator):
    """Make the timeline from the scene's markers: each marker's name is a segment's text, lasting
    to the next marker (the last one to the scene's end frame)"""
    bl_idname = "omg.segments_from_markers"
    bl_label = "From Markers"
    bl_options = {'REGISTER', 'UNDO'}

    def execute(self, context):
        """Replaces the segments with the markers' (in frame order) and turns the timeline on."""
        scene = context.scene
        markers = sorted(scene.timeline_markers, key=lambda m: m.frame)
        if not markers:
            self.report({'ERROR'}, "the scene has no timeline markers (add some with M in the timeline)")
            return {'CANCELLED'}
        fps = properties.scene_fps(scene)
        ends = [m.frame for m in markers[1:]] + [scene.frame_end + 1]
        if any(end <= m.frame for m, end in zip(markers, ends)):
            self.report({'ERROR'}, "two markers share a frame, or a marker is past the scene's end frame")
            return {'CANCELLED'}
        s = scene.omg
        s.segments.clear()
        for m, end in zip(markers, ends):
            seg = s.segments.add()
            seg.text, seg.seconds = m.name, (end - m.frame) / fps
        s.segment_index, s.use_timeline = 0, True
        self.report({'INFO'}, f"timeline of {len(markers)} segments from the markers")
        return {'FINISHED'}


def draw(layout, s):
    """The timeline's list and its buttons, in the panel."""
    row = layout.row()
    row.template_list(OMG_UL_segments.bl_idname, "", s, "segments", s, "segment_index", rows=3)
    col = row.column(align=True)
    col.operator(OMG_OT_segment_add.bl_idname, text="", icon='ADD')
    col.operator(OMG_OT_segment_remove.bl_idname, text="", icon='REMOVE')
    col.separator()
    col.operator(OMG_OT_segment_move.bl_idname, text="", icon='TRIA_UP').direction = 'UP'
    col.operator(OMG_OT_segment_move.bl_idname, text="", icon='TRIA_DOWN').direction = 'DOWN'
    total = sum(seg.seconds for seg in s.segments)
    row = layout.row()
    row.label(text=f"{len(s.segments)} segments, {total:g} s")
    row.operator(OMG_OT_segments_from_markers.bl_idname, icon='MARKER_HLT')


classes = (OMG_UL_segments, OMG_OT_segment_add, OMG_OT_segment_remove, OMG_OT_segment_move,
           OMG_OT_segments_from_markers)
