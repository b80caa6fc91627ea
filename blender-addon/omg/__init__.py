"""omg for Blender: generate skeletal animal animation from a text prompt with the omg command
line tool and import it (sidebar > omg), or import the results of an `omg batch`.

This file only registers; see operators.py, panel.py, preferences.py, properties.py, timeline.py (the UI),
cli.py (running omg, no bpy) and importer.py (Blender's glTF/USD importers)."""

from . import operators, panel, preferences, properties, timeline

_modules = (preferences, properties, operators, timeline, panel)


def register():
    """Registers the classes of each module, then its extra hooks."""
    from bpy.utils import register_class
    for mod in _modules:
        for cls in mod.classes:
            register_class(cls)
        if hasattr(mod, "register"):
            mod.register()


def unregister():
    """Undoes `register`, in reverse order."""
    from bpy.utils import unregister_class
    for mod in reversed(_modules):
        if hasattr(mod, "unregister"):
            mod.unregister()
        for cls in reversed(mod.classes):
            unregister_class(cls)
