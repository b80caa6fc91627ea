"""The "Target rig" of the panel: the user's own armature (or a character file) that omg animates
instead of the species' skeleton.

An armature is exported with its skinned meshes to a temporary .glb (Blender's glTF exporter) and
passed to `omg generate --rig`; omg writes that file back with the animation added. The result is
not imported as a new object: it is read into a scratch import, and each bone's motion, as a change
from its rest pose in world space, is keyed onto the user's armature as a new action, whatever the
bones' rolls after the round trip. The scratch objects are then removed."""
from __future__ import annotations

import os
import tempfile

import bpy

from .cli import OmgError


def skinned_meshes(arm) -> list:
    """The mesh objects an armature deforms (an Armature modifier pointing at it)."""
    return [o for o in bpy.data.objects if o.type == 'MESH'
            and any(m.type == 'ARMATURE' and m.object == arm for m in o.modifiers)]


def export_armature(arm, folder: str) -> str:
    """Writes `arm` with the meshes it deforms to `folder`/<name>.glb and returns the path.
    Raises OmgError when it has no skinned mesh (omg reads a character's rig from its skin)."""
    meshes = skinned_meshes(arm)
    if not meshes:
        raise OmgError(f"target rig '{arm.name}' deforms no mesh: omg needs a skinned character "
                       f"(a mesh with an Armature modifier using it)")
    os.makedirs(folder, exist_ok=True)
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in arm.name) or "rig"
    path = os.path.join(folder, f"{safe}.glb")
    view_layer = bpy.context.view_layer
    selected = [o for o in view_layer.objects if o.select_get()]
    active = view_layer.objects.active
    try:
        for o in selected:
            o.select_set(False)
        for o in (arm, *meshes):
            o.select_set(True)
        view_layer.objects.active = arm
        res = bpy.ops.export_scene.gltf(filepath=path, export_format='GLB', use_selection=True,
                                        export_animations=False, export_skins=True, export_yup=True)
    finally:
        for o in view_layer.objects:
            o.select_set(o in selected)
        view_layer.objects.active = active
    if res != {'FINISHED'} or not os.path.isfile(path):
        raise OmgError(f"Blender could not export target rig '{arm.name}' to {path}")
    return path


def scratch_folder() -> str:
    """A fresh temporary folder for an exported rig."""
    return tempfile.mkdtemp(prefix="omg-rig-")


def apply_result(glb: str, arm, name: str, animation: str):
    """Keys the animation `animation` of omg's output `glb` (the user's rig with the animation
    added) onto `arm` as a new action named `name`, and returns the action.

    Per frame and bone: the imported bone's world change from its rest (pose · rest⁻¹) is put on
    the user's bone's rest, so bone rolls that differ after the round trip do not matter. Bones
    the output does not have keep their rest pose."""
    scene = bpy.context.scene
    before = {o.as_pointer() for o in bpy.data.objects}
    actions_before = {a.as_pointer() for a in bpy.data.actions}
    res = bpy.ops.import_scene.gltf(filepath=glb)
    if res != {'FINISHED'}:
        raise OmgError(f"Blender could not import omg's result {glb}")
    added = [o for o in bpy.data.objects if o.as_pointer() not in before]
    try:
        source = next((o for o in added if o.type == 'ARMATURE'), None)
        if source is None:
            raise OmgError(f"omg's result {glb} has no armature")
        chosen = next((a for a in bpy.data.actions
                       if a.as_pointer() not in actions_before and a.name.startswith(animation)), None)
        if chosen is None:
            raise OmgError(f"omg's result {glb} has no animation '{animation}'")
        source.animation_data.action = chosen
        if hasattr(source.animation_data, "action_slot") and chosen.slots:
            source.animation_data.action_slot = chosen.slots[0]
        start, end = (int(round(f)) for f in chosen.frame_range)
        action = bpy.data.actions.new(name)
        if arm.animation_data is None:
            arm.animation_data_create()
        arm.animation_data.action = action
        bones = [pb for pb in arm.pose.bones if pb.name in source.pose.bones]
        for pb in bones:
            pb.rotation_mode = 'QUATERNION'
        # Parents first, so each bone's basis is taken against its parent's new pose.
        order = sorted(bones, key=lambda pb: len(pb.parent_recursive))
        mw_user_inv = arm.matrix_world.inverted()
        for f in range(start, end + 1):
            scene.frame_set(f)
            src = source.evaluated_get(bpy.context.evaluated_depsgraph_get())
            posed = {}
            for pb in order:
                spb = src.pose.bones[pb.name]
                delta = (src.matrix_world @ spb.matrix) @ (src.matrix_world @ spb.bone.matrix_local).inverted()
                posed[pb.name] = mw_user_inv @ delta @ arm.matrix_world @ pb.bone.matrix_local
            for pb in order:
                rest = pb.bone.matrix_local
                if pb.parent is not None and pb.parent.name in posed:
                    parent_rest = pb.parent.bone.matrix_local
                    basis = (parent_rest.inverted() @ rest).inverted() @ posed[pb.parent.name].inverted() @ posed[pb.name]
                elif pb.parent is not None:       # under a bone omg does not drive: at rest
                    parent_rest = pb.parent.bone.matrix_local
                    basis = (parent_rest.inverted() @ rest).inverted() @ parent_rest.inverted() @ posed[pb.name]
                else:
                    basis = rest.inverted() @ posed[pb.name]
                pb.matrix_basis = basis
                pb.keyframe_insert("location", frame=f)
                pb.keyframe_insert("rotation_quaternion", frame=f)
                pb.keyframe_insert("scale", frame=f)
        scene.frame_set(start)
        return action
    finally:
        for o in added:
            data = o.data
            bpy.data.objects.remove(o, do_unlink=True)
            if data is not None and data.users == 0:
                if isinstance(data, bpy.types.Mesh):
                    bpy.data.meshes.remove(data)
                elif isinstance(data, bpy.types.Armature):
                    bpy.data.armatures.remove(data)
        for a in [a for a in bpy.data.actions if a.as_pointer() not in actions_before]:
            if a.name != name and a.users == 0:
                bpy.data.actions.remove(a)
