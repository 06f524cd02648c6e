"""bpy helpers shared by the speed and picture parts: the add-on, a mesh object, selection.
Imports bpy and the standard library only (no scipy)."""

from __future__ import annotations

import pathlib
import runpy

import bpy

ROOT = pathlib.Path(__file__).resolve().parent.parent
# The one builder of a mesh object from arrays (``scripts/blender_mesh.py``).
_new_object = runpy.run_path(str(ROOT / "scripts" / "blender_mesh.py"))["new_object"]


def load_addon():
    """The add-on as package ``wound_synthesis`` from ``addon/``, registered once (the
    project's one loader, ``addon/batching/loader.py``)."""
    loader = runpy.run_path(str(ROOT / "addon" / "batching" / "loader.py"))
    return loader["load_addon"]()


def empty_scene() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)


def make_object(mesh, name: str | None = None):
    """A selected, active Blender mesh object with the vertices and polygons of ``mesh`` (an
    ``eval.meshes.Mesh``)."""
    return _new_object(name or mesh.name, mesh.positions, mesh.offsets, mesh.corners,
                       activate=True)  # fmt: skip


def select_only_face(obj, face: int) -> None:
    """In Edit Mode: deselect everything, select ``face`` and make it active."""
    import bmesh

    bm = bmesh.from_edit_mesh(obj.data)
    for f in bm.faces:
        f.select = False
    for e in bm.edges:
        e.select = False
    for v in bm.verts:
        v.select = False
    bm.faces.ensure_lookup_table()
    bm.faces[face].select = True
    bm.faces.active = bm.faces[face]
    bm.select_flush(True)
    bmesh.update_edit_mesh(obj.data)


def selected_faces(obj) -> int:
    import bmesh

    bm = bmesh.from_edit_mesh(obj.data)
    return sum(1 for f in bm.faces if f.select)
