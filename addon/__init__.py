"""Wound Synthesis: grow a wound level by level from a face, with skin-layer depth."""

from __future__ import annotations

import bpy

from . import mesh_bridge, operators, properties, ui, wound

_modules = (properties, operators, ui)


@bpy.app.handlers.persistent
def _forget(*_args):
    """After these the edit BMesh or the meshes may hold other data than the add-on last
    wrote."""
    mesh_bridge.clear_cache()
    wound.forget_state()


@bpy.app.handlers.persistent
def _after_undo(*_args):
    """Undo and redo in Edit Mode restore the mesh, not the objects' wound lists: set each
    entry back to what its mesh shows."""
    _forget()
    wound.reconcile_all()


@bpy.app.handlers.persistent
def _loaded(*_args):
    _forget()
    wound.forget_written()


_HANDLERS = (("load_post", _loaded), ("undo_post", _after_undo), ("redo_post", _after_undo))


def register():
    for mod in _modules:
        mod.register()
    for name, fn in _HANDLERS:
        getattr(bpy.app.handlers, name).append(fn)


def unregister():
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn in handlers:
            handlers.remove(fn)
    for mod in reversed(_modules):
        mod.unregister()
    _forget()
