"""The add-on's preferences: where the omg executable is (default: found on PATH), optional
checkpoint and text-model folders, and the Check button that runs `omg --version`."""
from __future__ import annotations

import bpy
from bpy.props import StringProperty
from bpy.types import AddonPreferences, Operator

from . import cli


def get(context=None):
    """This add-on's preferences (works for any package name Blender gives it)."""
    context = context or bpy.context
    return context.preferences.addons[__package__].preferences


def executable(context=None) -> str:
    """The omg executable to run, resolved from the preferences; raises cli.OmgError."""
    prefs = get(context)
    configured = bpy.path.abspath(prefs.executable) if prefs.executable else ""
    return cli.find_executable(configured)


class OMG_AddonPreferences(AddonPreferences):
    """Preferences of the omg add-on."""
    bl_idname = __package__

    executable: StringProperty(
        name="omg Executable",
        description="Path of the omg program; leave empty to use the omg found on PATH",
        subtype='FILE_PATH',
    )
    checkpoint: StringProperty(
        name="Checkpoint",
        description="Checkpoint folder (omg --checkpoint); leave empty for the one built into omg",
        subtype='DIR_PATH',
    )
    text_model: StringProperty(
        name="Text Model",
        description="Text model folder (omg --text-model); leave empty for the one omg's setup installed",
        subtype='DIR_PATH',
    )

    def draw(self, context):
        """Draws the three paths and the Check button."""
        layout = self.layout
        row = layout.row(align=True)
        row.prop(self, "executable")
        row.operator(OMG_OT_check.bl_idname, text="Check", icon='CHECKMARK')
        layout.prop(self, "checkpoint")
        layout.prop(self, "text_model")


class OMG_OT_check(Operator):
    """Run `omg --version` with the configured executable and report the result"""
    bl_idname = "omg.check"
    bl_label = "Check omg"
    bl_options = {'REGISTER', 'INTERNAL'}

    def execute(self, context):
        """Reports omg's version and path, or why it cannot be run."""
        try:
            exe = executable(context)
            text = cli.version(exe)
        except cli.OmgError as e:
            self.report({'ERROR'}, str(e))
            return {'CANCELLED'}
        self.report({'INFO'}, f"{text} ({exe})")
        return {'FINISHED'}


classes = (OMG_AddonPreferences, OMG_OT_check)
