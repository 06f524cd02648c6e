"""``scripts/blender_mesh.py``: the one builder of a mesh object from arrays (benchmarks,
scripts, evaluation)."""

from __future__ import annotations

import runpy

import numpy as np
import pytest
from conftest import ROOT, mesh_arrays

pytest.importorskip("bpy")

new_object = runpy.run_path(str(ROOT / "scripts" / "blender_mesh.py"))["new_object"]


def _two_faces():
    """A quad and a triangle sharing an edge, float64 positions and int64 indices."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0.5, 0]], np.float64)
    offsets = np.array([0, 4, 7], np.int64)
    corner_vert = np.array([0, 1, 2, 3, 1, 4, 2], np.int64)
    return positions, offsets, corner_vert


def test_the_object_holds_the_arrays():
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    positions, offsets, corner_vert = _two_faces()
    obj = new_object("Two", positions, offsets, corner_vert)
    assert obj.name == "Two" and obj.name in bpy.context.scene.collection.objects
    pos, off, cv = mesh_arrays(obj.data)
    np.testing.assert_array_equal(pos, positions.astype(np.float32))
    np.testing.assert_array_equal(off, offsets)
    np.testing.assert_array_equal(cv, corner_vert)
    assert len(obj.data.edges) == 6  # 4 + 3 sides, one shared
    assert not obj.data.validate(verbose=False)  # nothing to fix
    assert bpy.context.view_layer.objects.active is not obj


def test_activate_selects_it():
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj = new_object("Two", *_two_faces(), activate=True)
    assert bpy.context.view_layer.objects.active is obj and obj.select_get()


def test_bad_arrays_are_refused_before_anything_is_made():
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    positions, offsets, corner_vert = _two_faces()
    meshes = len(bpy.data.meshes)
    with pytest.raises(ValueError, match=r"positions must be \(N, 3\)"):
        new_object("Bad", positions[:, :2], offsets, corner_vert)
    with pytest.raises(ValueError, match="offsets must run from 0"):
        new_object("Bad", positions, offsets[:-1], corner_vert)
    with pytest.raises(ValueError, match="at least 3 corners"):
        new_object("Bad", positions, np.array([0, 2, 7]), corner_vert)
    with pytest.raises(ValueError, match="must index the 5 positions"):
        new_object("Bad", positions, offsets, np.where(corner_vert == 4, 5, corner_vert))
    assert len(bpy.data.meshes) == meshes
