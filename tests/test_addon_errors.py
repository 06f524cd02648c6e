"""Every failure: a clear message, {'CANCELLED'}, and the mesh exactly as it was."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import FIXTURES, edit_with_active_face, object_mode, open_fixture, snapshot

bpy = pytest.importorskip("bpy")


def positions(obj):
    pos = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.vertices.foreach_get("co", pos)
    return pos


def assert_unchanged(obj, before, pos_before):
    object_mode()
    assert snapshot(obj) == before
    np.testing.assert_array_equal(positions(obj), pos_before)


def test_not_a_mesh(addon, wound):
    open_fixture("suzanne_tri.blend", "Suzanne")
    empty = bpy.data.objects.new("Empty", None)
    bpy.context.scene.collection.objects.link(empty)
    bpy.context.view_layer.objects.active = empty
    assert not bpy.ops.mesh.add_wound.poll()
    with pytest.raises(wound.WoundError, match="not a mesh"):
        wound.add_wound(empty, 0)


def test_not_in_edit_mode(suzanne):
    assert suzanne.mode == "OBJECT"
    assert not bpy.ops.mesh.add_wound.poll()
    with pytest.raises(RuntimeError, match="poll"):
        bpy.ops.mesh.add_wound()


def test_no_active_face(suzanne):
    before, pos = snapshot(suzanne), positions(suzanne)
    edit_with_active_face(suzanne, None)
    with pytest.raises(RuntimeError, match="no active face"):
        bpy.ops.mesh.add_wound()
    assert suzanne.mode == "EDIT"
    assert_unchanged(suzanne, before, pos)


@pytest.mark.parametrize("level", [0, -3, 201, 1000])
def test_level_out_of_range(suzanne, level):
    before, pos = snapshot(suzanne), positions(suzanne)
    edit_with_active_face(suzanne, suzanne["seed_face"])
    with pytest.raises(RuntimeError, match="level .* out of range"):
        bpy.ops.mesh.add_wound(level=level)
    assert_unchanged(suzanne, before, pos)


def test_seed_face_out_of_range(suzanne):
    before, pos = snapshot(suzanne), positions(suzanne)
    edit_with_active_face(suzanne, suzanne["seed_face"])
    with pytest.raises(RuntimeError, match="seed face 99999 is out of range"):
        bpy.ops.mesh.add_wound(face=99999)
    assert_unchanged(suzanne, before, pos)


def test_mesh_the_core_rejects(suzanne):
    suzanne.data.vertices[10].co.x = math.nan
    before, pos = snapshot(suzanne), positions(suzanne)
    edit_with_active_face(suzanne, suzanne["seed_face"])
    with pytest.raises(RuntimeError, match="rejected"):
        bpy.ops.mesh.add_wound()
    object_mode()
    assert snapshot(suzanne) == before
    np.testing.assert_array_equal(np.isnan(positions(suzanne)), np.isnan(pos))


def test_bad_settings_from_a_script(suzanne, wound):
    before, pos = snapshot(suzanne), positions(suzanne)
    seed = suzanne["seed_face"]
    for kw, msg in [
        ({"region": "elbow"}, "unknown region"),
        ({"wound_type": "bite"}, "unknown wound type"),
        ({"shape": "circle"}, "unknown shape"),
        ({"aspect": 0.0}, "aspect"),
        ({"depth_scale": -1.0}, "depth scale"),
    ]:
        with pytest.raises(wound.WoundError, match=msg):
            wound.add_wound(suzanne, seed, **kw)
    assert_unchanged(suzanne, before, pos)


def test_linked_mesh(addon, wound, tmp_path):
    """Library data cannot be edited: the engine refuses, Edit Mode is not even reachable."""
    lib = FIXTURES / "suzanne_tri.blend"
    bpy.ops.wm.read_homefile(use_empty=True)
    with bpy.data.libraries.load(str(lib), link=True) as (src, dst):
        dst.objects = ["Suzanne"]
    obj = dst.objects[0]
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    assert obj.library is not None and obj.data.library is not None
    before, pos = snapshot(obj), positions(obj)
    with pytest.raises(wound.WoundError, match="linked"):
        wound.add_wound(obj, obj["seed_face"])
    assert snapshot(obj) == before
    np.testing.assert_array_equal(positions(obj), pos)
    assert not bpy.ops.mesh.add_wound.poll()


def test_linked_mesh_data_on_a_local_object(addon, wound):
    lib = FIXTURES / "suzanne_tri.blend"
    bpy.ops.wm.read_homefile(use_empty=True)
    with bpy.data.libraries.load(str(lib), link=True) as (src, dst):
        dst.meshes = ["Suzanne"]
    obj = bpy.data.objects.new("Local", dst.meshes[0])
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    before, pos = snapshot(obj), positions(obj)
    with pytest.raises(wound.WoundError, match="linked"):
        wound.add_wound(obj, 0)
    assert snapshot(obj) == before
    np.testing.assert_array_equal(positions(obj), pos)


def test_sidebar_error_is_shown_and_changes_nothing(suzanne, wound):
    edit_with_active_face(suzanne, suzanne["seed_face"])
    bpy.ops.mesh.add_wound(level=3)
    object_mode()
    before = snapshot(suzanne)
    suzanne.data.vertices[10].co.x = math.nan  # the core will reject the mesh now
    suzanne.wounds[0].level = 5
    assert "rejected" in suzanne.wounds[0].error
    after = snapshot(suzanne)
    assert after["groups"] == before["groups"]
    assert after["modifiers"] == before["modifiers"]
    assert after["materials"] == before["materials"]
    for name in ("Wound_level", "Wound_UV", "material_index"):
        assert after["attributes"][name] == before["attributes"][name]


def test_remove_and_apply_unknown_wound(suzanne, wound):
    with pytest.raises(wound.WoundError, match="no wound named"):
        wound.remove_wound(suzanne, "Nope")
    with pytest.raises(wound.WoundError, match="no wound named"):
        wound.apply_wound(suzanne, "Nope")
    assert not bpy.ops.mesh.remove_wound.poll()
