"""A Blender mesh object from numpy arrays, in bulk (``foreach_set``): the one helper the
benchmarks, the scripts and the evaluation build their objects with. It imports bpy and numpy
only, and runs by path like the add-on's loader::

    new_object = runpy.run_path("scripts/blender_mesh.py")["new_object"]
    obj = new_object("Head", positions, offsets, corner_vert, activate=True)
"""

from __future__ import annotations

import bpy
import numpy as np


def new_object(name, positions, offsets, corner_vert, *, activate: bool = False):
    """A mesh object ``name`` linked to the scene's collection: vertices ``positions`` (N, 3),
    face ``f`` the corners ``offsets[f]:offsets[f + 1]`` of ``corner_vert`` (vertex indices);
    edges are computed. ``activate``: also the selected, active object."""
    positions = np.asarray(positions)
    offsets = np.asarray(offsets)
    corner_vert = np.asarray(corner_vert)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError(f"positions must be (N, 3), not {positions.shape}")
    if offsets.ndim != 1 or len(offsets) < 1 or offsets[0] != 0 or offsets[-1] != len(corner_vert):
        raise ValueError("offsets must run from 0 to len(corner_vert)")
    if np.any(np.diff(offsets) < 3):
        raise ValueError("every face needs at least 3 corners")
    if len(corner_vert) and (corner_vert.min() < 0 or corner_vert.max() >= len(positions)):
        raise ValueError(f"corner_vert must index the {len(positions)} positions")
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(positions))
    me.vertices.foreach_set("co", positions.astype(np.float32).ravel())
    me.loops.add(len(corner_vert))
    me.loops.foreach_set("vertex_index", corner_vert.astype(np.int32))
    me.polygons.add(len(offsets) - 1)
    me.polygons.foreach_set("loop_start", offsets[:-1].astype(np.int32))
    me.update(calc_edges=True)
    obj = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(obj)
    if activate:
        bpy.context.view_layer.objects.active = obj
        obj.select_set(True)
    return obj
