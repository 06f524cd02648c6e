"""Wound Synthesis: grow a wound level by level from a face, with skin-layer depth."""

from __future__ import annotations

import bpy

from . import mesh_bridge, operators, properties, ui, wound

_modules = (properties, operators, ui)
# After these the edit BMesh or the meshes may hold other data than the add-on last wrote.
_HANDLERS = ("load_post", "undo_post", "redo_post")


@bpy.app.handlers.persistent
def _forget(*_args):
    mesh_bridge.clear_cache()
    wound.forget_state()


def register():
    for mod in _modules:
        mod.register()
    for name in _HANDLERS:
        getattr(bpy.app.handlers, name).append(_forget)


def unregister():
    for name in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if _forget in handlers:
            handlers.remove(_forget)
    for mod in reversed(_modules):
        mod.unregister()
    _forget()
