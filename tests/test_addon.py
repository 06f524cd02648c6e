"""The add-on driven as a user drives it: Edit Mode, active face, Add Wound, the sidebar."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import (
    edit_with_active_face,
    layer_tree,
    mesh_arrays,
    object_mode,
    open_fixture,
    snapshot,
)

bpy = pytest.importorskip("bpy")
meshtag = pytest.importorskip("meshtag")


def reference_tag(obj, face, level, shape="square", aspect=1.0, angle=0.0, step="local"):
    """The tag meshtag itself gives for the object's mesh: what the add-on must reproduce (its
    default Level Size, 0, is the ``"local"`` step)."""
    pos, off, cv = mesh_arrays(obj.data)
    topo = meshtag.Topology(pos, off, cv)
    tag = topo.tag(face, level, mode="robust", chart="exp", shape=shape, aspect=aspect,
                   angle=angle, step=step)  # fmt: skip
    lo = tag.level_offsets.astype(np.int64)
    per_level = []
    for i in range(tag.levels_reached + 1):
        faces = tag.faces[lo[i] : lo[i + 1]].astype(np.int64)
        verts = np.unique(np.concatenate([cv[off[f] : off[f + 1]] for f in faces]))
        per_level.append((faces, verts))
    return tag, per_level


def group_vertices(obj, name):
    vg = obj.vertex_groups[name]
    return np.array(
        sorted(v.index for v in obj.data.vertices if any(g.group == vg.index for g in v.groups)),
        dtype=np.int64,
    )


def group_weights(obj, name):
    vg = obj.vertex_groups[name]
    out = {}
    for v in obj.data.vertices:
        for g in v.groups:
            if g.group == vg.index:
                out[v.index] = g.weight
    return out


def face_attr(me, name):
    a = me.attributes[name]
    out = np.empty(len(a.data), dtype=np.int32)
    a.data.foreach_get("value", out)
    return out


def material_index(me):
    out = np.empty(len(me.polygons), dtype=np.int32)
    me.polygons.foreach_get("material_index", out)
    return out


def add_from_edit_mode(obj, face, **props):
    edit_with_active_face(obj, face)
    result = bpy.ops.mesh.add_wound(**props)
    assert result == {"FINISHED"}
    assert obj.mode == "EDIT", "Add Wound must return to Edit Mode"
    object_mode()


def check_matches_reference(obj, name, face, level, **kw):
    tag, per_level = reference_tag(obj, face, level, **kw)
    L = tag.levels_reached
    me = obj.data
    groups = sorted(g.name for g in obj.vertex_groups if g.name.startswith(f"{name}_L"))
    assert groups == sorted(f"{name}_L{i}" for i in range(L + 1))
    for i, (_faces, verts) in enumerate(per_level):
        np.testing.assert_array_equal(group_vertices(obj, f"{name}_L{i}"), verts, f"level {i}")
    lev = face_attr(me, f"{name}_level")
    expect = np.full(len(me.polygons), -1, dtype=np.int32)
    for i, (faces, _verts) in enumerate(per_level):
        expect[faces] = i
    np.testing.assert_array_equal(lev, expect)
    # UV map: every corner of a tagged face carries its vertex's chart coordinate
    pos, off, cv = mesh_arrays(me)
    uv = np.empty(len(me.loops) * 2, dtype=np.float32)
    me.uv_layers[f"{name}_UV"].uv.foreach_get("vector", uv)
    uv = uv.reshape(-1, 2)
    vuv = dict(zip(tag.vertices.tolist(), tag.vertex_uv.tolist(), strict=True))
    for f in tag.faces[:: max(1, len(tag.faces) // 50)].tolist():
        for c in range(off[f], off[f + 1]):
            np.testing.assert_allclose(uv[c], vuv[int(cv[c])], atol=1e-6)
    return tag, per_level


# ---------------------------------------------------------------------------------------------


def test_add_wound_creates_everything_like_meshtag(suzanne):
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=4)
    assert [w.name for w in suzanne.wounds] == ["Wound"]
    w = suzanne.wounds[0]
    assert (w.face, w.level, w.region, w.wound_type) == (seed, 4, "cheek", "laceration")
    tag, per_level = check_matches_reference(suzanne, "Wound", seed, 4)
    me = suzanne.data
    # the material: appended after Skin, on exactly the tagged faces
    assert [m.name for m in me.materials] == ["Skin", "Wound"]
    mi = material_index(me)
    tagged = np.zeros(len(me.polygons), dtype=bool)
    tagged[tag.faces.astype(np.int64)] = True
    assert (mi[tagged] == 1).all() and (mi[~tagged] == 0).all()
    # the modifier
    mod = suzanne.modifiers["Wound"]
    assert mod.type == "DISPLACE" and mod.direction == "NORMAL"
    assert mod.vertex_group == "Wound_depth" and mod.mid_level == 0.0
    assert mod.strength == pytest.approx(-(0.05 + 1.0 + 6.0 / 4) / 1000.0)
    # depth: 1 on the seed faces' inner vertices, 0 on the outer rim
    weights = group_weights(suzanne, "Wound_depth")
    assert set(weights) == set(tag.vertices.tolist())
    for v in per_level[0][1].tolist():
        assert weights[v] == pytest.approx(1.0)
    outer = set(per_level[-1][1].tolist()) - set(per_level[-2][1].tolist())
    assert outer and all(weights[v] == 0.0 for v in outer)


def test_second_wound_is_named_001_and_leaves_the_first_alone(suzanne):
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    before = snapshot(suzanne)
    tag, _ = reference_tag(suzanne, seed, 3)
    other = int(tag.faces[-1])  # on the first wound's rim: the two overlap
    add_from_edit_mode(suzanne, other, level=2, region="jaw", wound_type="abrasion")
    assert [w.name for w in suzanne.wounds] == ["Wound", "Wound.001"]
    check_matches_reference(suzanne, "Wound.001", other, 2)
    after = snapshot(suzanne)
    for name in [n for n in before["groups"]]:
        assert after["groups"][name] == before["groups"][name], name
    for name in ("Wound_level", "Wound_UV"):
        assert after["attributes"][name] == before["attributes"][name]
    assert after["modifiers"][0] == before["modifiers"][0]
    # editing the second wound does not touch the first either
    suzanne.wounds["Wound.001"].level = 4
    check_matches_reference(suzanne, "Wound.001", other, 4)
    check_matches_reference(suzanne, "Wound", seed, 3)
    # removing it restores exactly the state before it was added
    bpy.ops.mesh.remove_wound(name="Wound.001")
    assert snapshot(suzanne) == before
    assert "Wound.001" not in bpy.data.materials


def test_a_change_that_keeps_the_region_tags_nothing_and_the_region_stays(suzanne, bridge):
    """Age, skin tone and type change the look, not the region: they are retuned without a
    tag (``wound._retune``), and a level changed back reuses its kept tag (``_tag``); the
    groups are those of a fresh tag."""
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    bpy.ops.object.mode_set(mode="OBJECT")
    e = suzanne.wounds[0]
    reused, retuned = bridge.cache_stats()["tags_reused"], bridge.cache_stats()["retuned"]
    e.age = "scabbed"
    e.skin_tone = "V"
    e.wound_type = "abrasion"
    assert e.error == ""
    assert bridge.cache_stats()["retuned"] == retuned + 3
    assert bridge.cache_stats()["tags_reused"] == reused
    check_matches_reference(suzanne, "Wound", seed, 3)
    e.level = 4
    assert bridge.cache_stats()["tags_reused"] == reused, "a new level is a new tag"
    e.level = 3
    assert bridge.cache_stats()["tags_reused"] == reused + 1
    assert bridge.cache_stats()["retuned"] == retuned + 3, "a level change is no retune"
    check_matches_reference(suzanne, "Wound", seed, 3)


def test_sidebar_level_change_rewrites_the_wound(suzanne, bridge):
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    builds = bridge.cache_stats()["builds"]
    suzanne.wounds[0].level = 5
    assert suzanne.wounds[0].error == ""
    check_matches_reference(suzanne, "Wound", seed, 5)
    suzanne.wounds[0].level = 2
    tag, _ = check_matches_reference(suzanne, "Wound", seed, 2)
    assert "Wound_L3" not in suzanne.vertex_groups
    # faces the wound gave back show their own material again
    mi = material_index(suzanne.data)
    tagged = np.zeros(len(mi), dtype=bool)
    tagged[tag.faces.astype(np.int64)] = True
    assert (mi[tagged] == 1).all() and (mi[~tagged] == 0).all()
    assert bridge.cache_stats()["builds"] == builds, "level changes must reuse the topology"
    # shape, aspect and angle are settings too
    suzanne.wounds[0].aspect = 2.5
    suzanne.wounds[0].angle = 0.7
    check_matches_reference(suzanne, "Wound", seed, 2, aspect=2.5, angle=0.7)


def test_topology_cache_is_invalidated_when_the_mesh_changes(suzanne, bridge):
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    builds = bridge.cache_stats()["builds"]
    suzanne.wounds[0].level = 4
    assert bridge.cache_stats()["builds"] == builds
    # move every vertex of the seed's neighbourhood: the wound must follow the new geometry
    v = suzanne.data.vertices[suzanne.data.polygons[seed].vertices[0]]
    v.co.z += 0.05
    suzanne.wounds[0].level = 3
    assert bridge.cache_stats()["builds"] == builds + 1
    check_matches_reference(suzanne, "Wound", seed, 3)


def evaluated_positions(obj):
    dg = bpy.context.evaluated_depsgraph_get()
    me = obj.evaluated_get(dg).data
    pos = np.empty(len(me.vertices) * 3, dtype=np.float64)
    me.vertices.foreach_get("co", pos)
    return pos.reshape(-1, 3)


# expected centre depths in mm, from the table in docs/addon.md: (epidermis, dermis, subcutis)
DEPTH_CASES = [
    ("cheek", "laceration", 0.05 + 1.0 + 6.0 / 4, 1.0),
    ("forehead", "abrasion", 0.05 + 1.0 / 3, 1.0),
    ("nose_tip", "deep", 0.06 + 2.35 + 1.6, 0.01),  # 1 unit = 1 cm
    ("eyelid", "burn_full", 0.04 + 0.62, 0.001),  # 1 unit = 1 mm
    ("temple", "burn_partial", 0.05 + 0.93 / 3, 1.0),
]


@pytest.mark.parametrize(("region", "wound_type", "mm", "scale_length"), DEPTH_CASES)
def test_seed_displacement_follows_the_skin_table(suzanne, region, wound_type, mm, scale_length):
    bpy.context.scene.unit_settings.scale_length = scale_length
    seed = suzanne["seed_face"]
    base = evaluated_positions(suzanne)
    add_from_edit_mode(suzanne, seed, level=4, region=region, wound_type=wound_type)
    moved = evaluated_positions(suzanne) - base
    dist = np.linalg.norm(moved, axis=1)
    expect = mm / 1000.0 / scale_length
    tag, per_level = reference_tag(suzanne, seed, 4)
    seed_verts = per_level[0][1]
    np.testing.assert_allclose(dist[seed_verts], expect, rtol=1e-3)
    # inward: against the vertex normals
    normals = np.array([suzanne.data.vertices[v].normal[:] for v in seed_verts.tolist()])
    assert (np.einsum("ij,ij->i", moved[seed_verts], normals) < 0).all()
    outside = np.ones(len(dist), dtype=bool)
    outside[tag.vertices.astype(np.int64)] = False
    assert dist[outside].max() == 0.0
    # the outermost level's own vertices: on none of an inner level's faces (a ring may pinch
    # to a vertex, where a level-4 face touches a level-2 one)
    outer = np.setdiff1d(per_level[-1][1], np.concatenate([v for _, v in per_level[:-1]]))
    assert dist[outer].max() < 1e-9, "the profile must fall to 0 at the outermost level"


def test_depth_scale_and_region_change_retune_the_live_wound(suzanne):
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    w = suzanne.wounds[0]
    w.region = "chin"
    w.wound_type = "deep"
    w.depth_scale = 0.5
    assert suzanne.modifiers["Wound"].strength == pytest.approx(-0.5 * (0.05 + 1.2 + 5.0) / 1000)
    fat = layer_tree().nodes["fat"]
    # the lobules show from 0.3 of the centre depth below the dermis (material.FAT_DEPTH)
    assert fat.inputs["From Min"].default_value == pytest.approx(
        (0.05 + 1.2) / (0.05 + 1.2 + 5.0) + 0.3
    )


def test_apply_bakes_the_displacement(suzanne):
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=4, wound_type="deep")
    expect = evaluated_positions(suzanne)
    bpy.ops.mesh.apply_wound()
    pos, _, _ = mesh_arrays(suzanne.data)
    np.testing.assert_allclose(pos, expect, atol=1e-6)
    assert "Wound" not in suzanne.modifiers and len(suzanne.wounds) == 0
    assert "Wound_L0" in suzanne.vertex_groups and "Wound" in suzanne.data.materials
    # the baked material still picks its originals by the faces' saved slots
    assert "Wound_saved_material" in suzanne.data.attributes
    assert "Wound_seed" not in suzanne.data.attributes
    # the next wound gets a fresh name: the baked one's data is still there
    add_from_edit_mode(suzanne, seed, level=2)
    assert suzanne.wounds[0].name == "Wound.001"


def test_save_and_reload_keeps_wounds_live(suzanne, tmp_path):
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3, region="nose", wound_type="abrasion")
    path = tmp_path / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = bpy.data.objects["Suzanne"]
    w = obj.wounds["Wound"]
    assert (w.level, w.region, w.wound_type, w.face) == (3, "nose", "abrasion", seed)
    w.level = 5
    assert w.error == ""
    check_matches_reference(obj, "Wound", seed, 5)
    mi = material_index(obj.data)
    assert (mi == 1).sum() == (face_attr(obj.data, "Wound_level") >= 0).sum()


def test_execute_depends_only_on_properties(suzanne):
    """Redo and scripts: the seed face is a property; a different active face changes nothing."""
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    first = snapshot(suzanne)
    edit_with_active_face(suzanne, 0)
    # what Adjust Last Operation does: run again with the stored properties (same wound)
    assert bpy.ops.mesh.add_wound(face=seed, level=3, wound_name="Wound") == {"FINISHED"}
    object_mode()
    assert snapshot(suzanne) == first
    edit_with_active_face(suzanne, 0)
    bpy.ops.mesh.add_wound(face=seed, level=5, wound_type="deep", wound_name="Wound")
    object_mode()
    assert [w.name for w in suzanne.wounds] == ["Wound"]
    check_matches_reference(suzanne, "Wound", seed, 5)


def test_undo_of_a_sidebar_change(suzanne):
    """Memfile undo (Object Mode) runs under the bpy module once undo steps are pushed."""
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    bpy.ops.ed.undo_push(message="Add Wound")
    bpy.data.objects["Suzanne"].wounds[0].level = 6
    bpy.ops.ed.undo_push(message="Level")
    assert "Wound_L6" in bpy.data.objects["Suzanne"].vertex_groups
    bpy.ops.ed.undo()
    obj = bpy.data.objects["Suzanne"]
    assert obj.wounds[0].level == 3
    assert "Wound_L4" not in obj.vertex_groups
    check_matches_reference(obj, "Wound", seed, 3)
    obj.wounds[0].level = 4  # still live after undo
    check_matches_reference(obj, "Wound", seed, 4)


def test_quads_and_border(quads, addon):
    seed = quads["seed_face"]
    add_from_edit_mode(quads, seed, level=3)
    check_matches_reference(quads, "Wound", seed, 3)
    border = open_fixture("border.blend", "Border")
    seed = border["seed_face"]
    add_from_edit_mode(border, seed, level=6)
    w = border.wounds[0]
    tag, _ = check_matches_reference(border, "Wound", seed, 6)
    assert w.hit_boundary == bool(tag.hit_boundary)
    assert w.hit_boundary, "two cells from the border, 6 levels must hit it"


def test_grid_level_counts(grid):
    seed = grid["seed_face"]
    add_from_edit_mode(grid, seed, level=4, shape="seed")
    lev = face_attr(grid.data, "Wound_level")
    counts = [int((lev == i).sum()) for i in range(5)]
    assert counts == [2, 16, 32, 48, 64]  # the paper's 16·i triangles per ring of cells


def test_several_wounds_and_remove_all_restores_the_mesh(suzanne):
    original = snapshot(suzanne)
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    add_from_edit_mode(suzanne, seed + 500, level=2)
    add_from_edit_mode(suzanne, seed, level=1, wound_type="burn_full")
    assert [w.name for w in suzanne.wounds] == ["Wound", "Wound.001", "Wound.002"]
    suzanne.wounds_index = 0
    bpy.ops.mesh.remove_wound()
    assert [w.name for w in suzanne.wounds] == ["Wound.001", "Wound.002"]
    check_matches_reference(suzanne, "Wound.002", seed, 1)
    # material slots shifted down; every face still shows the right material
    me = suzanne.data
    names = [m.name for m in me.materials]
    assert names == ["Skin", "Wound.001", "Wound.002"]
    shown = np.array(names)[material_index(me)]
    in2 = face_attr(me, "Wound.002_level") >= 0
    in1 = face_attr(me, "Wound.001_level") >= 0
    assert (shown[in2] == "Wound.002").all()
    assert (shown[in1 & ~in2] == "Wound.001").all()
    assert (shown[~in1 & ~in2] == "Skin").all()
    bpy.ops.mesh.remove_wound(name="Wound.002")
    bpy.ops.mesh.remove_wound(name="Wound.001")
    assert snapshot(suzanne) == original


def test_angle_property_is_radians(suzanne):
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3, aspect=3.0, angle=math.pi / 4)
    check_matches_reference(suzanne, "Wound", seed, 3, aspect=3.0, angle=math.pi / 4)


def test_edit_mode_and_object_mode_writers_agree(suzanne):
    """A level change in Edit Mode writes the edit BMesh; in Object Mode, the mesh in bulk.
    Both must leave the same data."""
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    suzanne.wounds[0].level = 6
    suzanne.wounds[0].level = 4
    by_object_mode = snapshot(suzanne)
    bpy.ops.mesh.remove_wound()
    edit_with_active_face(suzanne, seed)
    bpy.ops.mesh.add_wound(level=3)
    assert suzanne.mode == "EDIT"
    suzanne.wounds[0].level = 6
    suzanne.wounds[0].level = 4
    assert suzanne.mode == "EDIT" and suzanne.wounds[0].error == ""
    object_mode()
    check_matches_reference(suzanne, "Wound", seed, 4)
    by_edit_mode = snapshot(suzanne)
    assert by_edit_mode == by_object_mode


def test_edit_mode_cache_is_invalidated_by_an_edit(suzanne, bridge):
    """In Edit Mode the cache is trusted until Blender reports an edit the add-on didn't make."""
    import bmesh

    seed = suzanne["seed_face"]
    edit_with_active_face(suzanne, seed)
    bpy.ops.mesh.add_wound(level=3)
    builds = bridge.cache_stats()["builds"]
    suzanne.wounds[0].level = 4  # our own writes do not untrust the cache
    suzanne.wounds[0].level = 3
    assert bridge.cache_stats()["builds"] == builds
    bm = bmesh.from_edit_mesh(suzanne.data)
    bm.verts.ensure_lookup_table()
    for v in bm.faces[seed].verts:
        v.co.z += 0.03
    bmesh.update_edit_mesh(suzanne.data)
    suzanne.wounds[0].level = 5
    assert bridge.cache_stats()["builds"] == builds + 1
    object_mode()
    check_matches_reference(suzanne, "Wound", seed, 5)
    # delete a face before the seed in Edit Mode: indices shift, the wound follows its seed
    assert seed > 10
    edit_with_active_face(suzanne, 10)
    bpy.ops.mesh.delete(type="FACE")
    suzanne.wounds[0].level = 4
    assert suzanne.wounds[0].error == ""
    assert suzanne.wounds[0].face == seed - 1
    object_mode()
    check_matches_reference(suzanne, "Wound", seed - 1, 4)


def test_undo_and_redo_of_add_wound_in_edit_mode(suzanne):
    """The bpy module runs ``ed.undo`` / ``ed.redo`` once undo steps are pushed (operator calls
    from a script push none by themselves; the UI does)."""
    seed = suzanne["seed_face"]
    groups_before = [g.name for g in suzanne.vertex_groups]
    materials_before = [m.name for m in suzanne.data.materials]
    edit_with_active_face(suzanne, seed)
    bpy.ops.ed.undo_push(message="Select")
    assert bpy.ops.mesh.add_wound(level=3) == {"FINISHED"}
    bpy.ops.ed.undo_push(message="Add Wound")
    assert bpy.ops.ed.undo() == {"FINISHED"}
    obj = bpy.data.objects["Suzanne"]
    assert obj.mode == "EDIT" and len(obj.wounds) == 0
    assert [g.name for g in obj.vertex_groups] == groups_before
    assert [m.name for m in obj.data.materials] == materials_before
    assert "Wound" not in obj.modifiers and "Wound_UV" not in obj.data.uv_layers
    assert bpy.ops.ed.redo() == {"FINISHED"}
    obj = bpy.data.objects["Suzanne"]
    assert [w.name for w in obj.wounds] == ["Wound"]
    obj.wounds[0].level = 4  # live again after redo
    object_mode()
    check_matches_reference(obj, "Wound", seed, 4)


def test_albedo_image_goes_through_the_wound_uv(suzanne):
    add_from_edit_mode(suzanne, suzanne["seed_face"], level=3)
    img = bpy.data.images.new("Scab", 8, 8)
    suzanne.wounds[0].albedo = img
    nodes = layer_tree().nodes
    assert nodes["albedo"].image == img
    assert nodes["albedo_strength"].outputs[0].default_value == 1.0
    assert nodes["uv"].uv_map == "Wound_UV"
    links = layer_tree().links
    assert any(lk.from_node == nodes["uv"] and lk.to_node == nodes["albedo"] for lk in links)
    suzanne.wounds[0].albedo = None
    assert nodes["albedo_strength"].outputs[0].default_value == 0.0


def test_a_modifier_shown_in_edit_mode_does_not_leak_into_the_tag(quads):
    """With a Triangulate shown in Edit Mode the evaluated mesh is not the edit mesh (twice the
    faces, other indices): the wound must still be tagged on the mesh itself."""
    mod = quads.modifiers.new("Triangulate", "TRIANGULATE")
    mod.show_in_editmode = True
    seed = quads["seed_face"]
    add_from_edit_mode(quads, seed, level=3)
    check_matches_reference(quads, "Wound", seed, 3)
    edit_with_active_face(quads, seed)
    quads.wounds[0].level = 4
    object_mode()
    check_matches_reference(quads, "Wound", seed, 4)


def test_edit_mode_trust_skips_rereads_until_blender_reports_an_edit(suzanne, bridge, wound):
    """In Edit Mode the topology is trusted without re-reading the edit BMesh while Blender has
    reported no geometry update since the add-on's last read or write; every kind of edit
    between two calls is still seen."""
    import bmesh

    seed = suzanne["seed_face"]
    edit_with_active_face(suzanne, seed)
    bpy.ops.mesh.add_wound(level=3)
    stats = bridge.cache_stats()
    # nothing happened since the write: the next wound and a rebuild trust the cache
    assert bpy.ops.mesh.add_wound(face=seed + 500, level=2) == {"FINISHED"}
    wound.rebuild_wound(suzanne, "Wound")
    after = bridge.cache_stats()
    assert after["trusted"] == stats["trusted"] + 2
    assert (after["builds"], after["hits"]) == (stats["builds"], stats["hits"])
    # a move through bmesh, notified: re-read, rebuilt
    bm = bmesh.from_edit_mesh(suzanne.data)
    bm.verts.ensure_lookup_table()
    for v in bm.faces[seed].verts:
        v.co.x += 0.02
    bmesh.update_edit_mesh(suzanne.data)
    wound.rebuild_wound(suzanne, "Wound")
    assert bridge.cache_stats()["builds"] == after["builds"] + 1
    # an operator edit (indices shift): re-read, rebuilt
    builds = bridge.cache_stats()["builds"]
    edit_with_active_face(suzanne, 10)
    bpy.ops.mesh.delete(type="FACE")
    wound.rebuild_wound(suzanne, "Wound")
    assert bridge.cache_stats()["builds"] == builds + 1
    # a face removed through bmesh with no update at all: the counts differ, re-read
    builds = bridge.cache_stats()["builds"]
    bm = bmesh.from_edit_mesh(suzanne.data)
    bm.faces.ensure_lookup_table()
    bm.faces.remove(bm.faces[20])
    wound.rebuild_wound(suzanne, "Wound")
    assert bridge.cache_stats()["builds"] == builds + 1
    # face indices shifted under the second wound (two faces before it are gone): it follows
    # its seed face to its new index
    wound.rebuild_wound(suzanne, "Wound.001")
    assert suzanne.mode == "EDIT"
    object_mode()
    assert (suzanne.wounds[0].face, suzanne.wounds[1].face) == (seed - 2, seed + 498)
    check_matches_reference(suzanne, "Wound", seed - 2, 3)
    check_matches_reference(suzanne, "Wound.001", seed + 498, 2)


def test_sidebar_change_in_edit_mode_after_an_unflushed_edit(suzanne, bridge):
    """A script edits the BMesh right after a sidebar change, with no depsgraph evaluation in
    between: Blender's own update tag for the property and the edit arrive together, and the
    add-on must re-read."""
    import bmesh

    seed = suzanne["seed_face"]
    edit_with_active_face(suzanne, seed)
    bpy.ops.mesh.add_wound(level=3)
    suzanne.wounds[0].level = 4
    builds = bridge.cache_stats()["builds"]
    bm = bmesh.from_edit_mesh(suzanne.data)
    bm.verts.ensure_lookup_table()
    for v in bm.faces[seed].verts:
        v.co.z -= 0.02
    bmesh.update_edit_mesh(suzanne.data, loop_triangles=False, destructive=False)
    suzanne.wounds[0].level = 3
    assert bridge.cache_stats()["builds"] == builds + 1
    object_mode()
    check_matches_reference(suzanne, "Wound", seed, 3)


def test_edit_mode_spot_checks_what_the_tag_read_instead_of_rereading(suzanne, bridge):
    """Untrusted (a sidebar change, an edit elsewhere), the add-on tags on its cached topology
    and compares the edit BMesh with it on what that tag read: no whole-mesh re-read while
    that agrees, a re-read when it does not -- and every result is the reference one."""
    import bmesh

    seed = suzanne["seed_face"]
    object_mode()
    _tag5, _ = reference_tag(suzanne, seed, 5)
    _fans, _sizes, _faces, points = _tag5.support()
    pos, off, cv = mesh_arrays(suzanne.data)
    far = np.setdiff1d(np.arange(len(pos)), points)
    v_far = int(far[len(far) // 2])  # a vertex the level-5 wound never looks at
    corner = int(np.flatnonzero(cv == v_far)[0])
    f_far = int(np.searchsorted(off, corner, side="right") - 1)  # a face at that vertex
    assert v_far in cv[off[f_far] : off[f_far + 1]]

    edit_with_active_face(suzanne, seed)
    bpy.ops.mesh.add_wound(level=3)
    s0 = bridge.cache_stats()
    for lvl in (4, 2, 5):  # Blender tags the mesh after each: the last two are spot-checked
        suzanne.wounds[0].level = lvl
    s1 = bridge.cache_stats()
    assert s1["spot_checked"] == s0["spot_checked"] + 2
    assert (s1["builds"], s1["hits"], s1["spot_check_failed"]) == (
        s0["builds"], s0["hits"], s0["spot_check_failed"])  # fmt: skip
    # an edit outside what the wound reads: still no re-read, and the result is exact
    bm = bmesh.from_edit_mesh(suzanne.data)
    bm.verts.ensure_lookup_table()
    bm.verts[v_far].co.z += 0.05
    bmesh.update_edit_mesh(suzanne.data, loop_triangles=False, destructive=False)
    suzanne.wounds[0].level = 5
    s2 = bridge.cache_stats()
    assert s2["spot_checked"] == s1["spot_checked"] + 1 and s2["builds"] == s1["builds"]
    # a wound at the moved vertex reads it: the check fails, the mesh is re-read
    edit_with_active_face(suzanne, f_far)
    assert bpy.ops.mesh.add_wound(level=2) == {"FINISHED"}
    s3 = bridge.cache_stats()
    assert s3["spot_check_failed"] == s2["spot_check_failed"] + 1
    assert s3["builds"] == s2["builds"] + 1
    # connectivity changed with the counts kept (an edge turned) next to the second wound
    bm = bmesh.from_edit_mesh(suzanne.data)
    bm.faces.ensure_lookup_table()
    # an edge of a neighbour of the seed, not of the seed itself (turning one of the seed's
    # own edges replaces the seed face: the wound would report its seed lost)
    seed_face = bm.faces[f_far]
    nb = next(f for e in seed_face.edges for f in e.link_faces if f != seed_face)
    edge = next(e for e in nb.edges if len(e.link_faces) == 2 and seed_face not in e.link_faces)
    bmesh.ops.rotate_edges(bm, edges=[edge], use_ccw=False)
    bmesh.update_edit_mesh(suzanne.data)
    wound_b = suzanne.wounds[1].name
    suzanne.wounds[1].level = 3
    assert suzanne.wounds[1].error == ""
    assert bridge.cache_stats()["spot_check_failed"] == s3["spot_check_failed"] + 1
    object_mode()
    check_matches_reference(suzanne, "Wound", seed, 5)
    check_matches_reference(suzanne, wound_b, f_far, 3)


def test_edit_mode_trust_is_forgotten_on_undo_and_unregister(suzanne, bridge):
    seed = suzanne["seed_face"]
    edit_with_active_face(suzanne, seed)
    bpy.ops.ed.undo_push(message="Select")
    bpy.ops.mesh.add_wound(level=3)
    key = suzanne.data.session_uid
    assert key in bridge._TRUSTED
    assert bridge._on_depsgraph_update in bpy.app.handlers.depsgraph_update_post
    bpy.ops.ed.undo_push(message="Add Wound")
    bpy.ops.ed.undo()
    assert not bridge._TRUSTED
    bridge.clear_cache()  # what unregister does: the handlers go too
    assert bridge._on_depsgraph_update not in bpy.app.handlers.depsgraph_update_post
    assert bridge._on_frame_change not in bpy.app.handlers.frame_change_post
    obj = bpy.data.objects["Suzanne"]
    edit_with_active_face(obj, seed)
    assert bpy.ops.mesh.add_wound(level=2) == {"FINISHED"}
    object_mode()
    check_matches_reference(obj, "Wound", seed, 2)


def exact_state(obj) -> dict:
    """``snapshot`` with every vertex group's weights exact (not rounded), in Object Mode."""
    state = snapshot(obj)
    state["weights"] = {vg.name: group_weights(obj, vg.name) for vg in obj.vertex_groups}
    return state


def rewritten_whole(obj, wound) -> dict:
    """The state a whole rewrite of the wound leaves (``rebuild_wound`` with the last write
    forgotten: every group, attribute and UV written from a fresh plan), in Object Mode."""
    object_mode()
    wound.forget_state()
    wound.rebuild_wound(obj, "Wound")
    assert obj.wounds[0].error == ""
    return exact_state(obj)


@pytest.mark.parametrize("mode", ["OBJECT", "EDIT"])
def test_a_look_only_change_leaves_the_mesh_data_bit_identical(suzanne, bridge, wound, mode):
    """Age, skin tone, region and depth scale change the material, the depth and the seed's
    stamp alone: the vertex groups, the UV map and every other attribute stay bit-identical,
    nothing is tagged, and the result is what a whole rewrite for the same settings leaves."""
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3, wound_type="abrasion")
    object_mode()
    before = exact_state(suzanne)
    mat = suzanne.wounds[0].material
    crust = layer_tree(mat.name).nodes["p_pack0"].outputs[0].default_value[:]
    if mode == "EDIT":
        bpy.ops.object.mode_set(mode="EDIT")
    e = suzanne.wounds[0]
    stats = bridge.cache_stats()
    stamp = e.stamp
    e.age = "scabbed"
    e.skin_tone = "V"
    e.region = "chin"
    e.depth_scale = 0.5
    assert e.error == ""
    after_stats = bridge.cache_stats()
    assert after_stats["retuned"] == stats["retuned"] + 4
    assert (after_stats["builds"], after_stats["hits"], after_stats["tags_reused"]) == (
        stats["builds"], stats["hits"], stats["tags_reused"])  # fmt: skip
    assert e.stamp != stamp
    object_mode()
    after = exact_state(suzanne)
    assert after["weights"] == before["weights"]
    assert after["groups"] == before["groups"]
    seed_attr = "Wound_seed"
    for name, value in before["attributes"].items():
        if name != seed_attr:
            assert after["attributes"][name] == value, name
    assert face_attr(suzanne.data, seed_attr)[seed] == e.stamp
    assert layer_tree(mat.name).nodes["p_pack0"].outputs[0].default_value[:] != crust
    assert suzanne.modifiers["Wound"].strength == pytest.approx(-0.5 * (0.05 + 1.2 / 3) / 1000)
    assert rewritten_whole(suzanne, wound) == after


@pytest.mark.parametrize("mode", ["OBJECT", "EDIT"])
def test_a_type_change_rewrites_what_the_type_decides(suzanne, bridge, wound, mode):
    """A type change keeps the region (level groups, UV, ``W_level``, materials) and redraws
    the outline: the depth weights and ``W_mask`` / ``W_halo`` / ``W_bed`` change, and are
    exactly what a whole rewrite for the new type writes."""
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=4, wound_type="laceration", aspect=2.0)
    object_mode()
    before = exact_state(suzanne)
    if mode == "EDIT":
        bpy.ops.object.mode_set(mode="EDIT")
    e = suzanne.wounds[0]
    retuned = bridge.cache_stats()["retuned"]
    e.wound_type = "deep"
    assert e.error == ""
    assert bridge.cache_stats()["retuned"] == retuned + 1
    object_mode()
    after = exact_state(suzanne)
    for name in ("Wound_mask", "Wound_halo", "Wound_bed"):
        assert after["attributes"][name] != before["attributes"][name], name
    assert after["weights"]["Wound_depth"] != before["weights"]["Wound_depth"]
    for name in ("Wound_level", "Wound_UV", "Wound_saved_material"):
        assert after["attributes"][name] == before["attributes"][name], name
    for lvl in range(5):
        name = f"Wound_L{lvl}"
        assert after["weights"][name] == before["weights"][name], name
    assert rewritten_whole(suzanne, wound) == after
    # and back: the laceration's values again, bit for bit
    e.wound_type = "laceration"
    back = exact_state(suzanne)
    assert back["weights"] == before["weights"]
    assert {k: v for k, v in back["attributes"].items() if k != "Wound_seed"} == {
        k: v for k, v in before["attributes"].items() if k != "Wound_seed"}  # fmt: skip


def test_a_fresh_wound_raises_its_halo_band_and_a_scab_does_not(suzanne, wound):
    """The halo band outside the outline is raised along the normal by ``W_swell`` times the
    age's swelling (fresh 1 mm, clotted 0.6 mm, later ages none): a second Displace
    modifier, applied with Apply Wound and removed with the wound."""
    bpy.context.scene.unit_settings.scale_length = 0.01  # 1 unit = 1 cm
    seed = suzanne["seed_face"]
    base = evaluated_positions(suzanne)
    before = snapshot(suzanne)
    add_from_edit_mode(suzanne, seed, level=5, wound_type="burn_partial", age="fresh")
    mods = [m.name for m in suzanne.modifiers]
    assert mods[-2:] == ["Wound", "Wound_swell"]
    swell = group_weights(suzanne, "Wound_swell")
    depth = group_weights(suzanne, "Wound_depth")
    band = np.array(sorted(v for v, x in swell.items() if x > 0 and depth.get(v, 0.0) == 0.0))
    assert len(band) > 10
    height = {v: swell[v] * 1.0e-3 / 0.01 for v in band.tolist()}  # scene units
    moved = evaluated_positions(suzanne) - base
    np.testing.assert_allclose(
        np.linalg.norm(moved[band], axis=1), [height[v] for v in band.tolist()], atol=1e-6
    )
    normals = np.array([suzanne.data.vertices[v].normal[:] for v in band.tolist()])
    assert (np.einsum("ij,ij->i", moved[band], normals) > 0).all(), "raised, not cut"
    outside = np.setdiff1d(np.arange(len(base)), np.fromiter(swell, np.int64))
    assert np.abs(moved[outside]).max() == 0.0
    e = suzanne.wounds[0]
    e.age = "clotted"
    moved = evaluated_positions(suzanne) - base
    np.testing.assert_allclose(
        np.linalg.norm(moved[band], axis=1), [0.6 * height[v] for v in band.tolist()], atol=1e-6
    )
    e.age = "scabbed"
    moved = evaluated_positions(suzanne) - base
    assert np.abs(moved[band]).max() == 0.0
    e.age = "fresh"
    expect = evaluated_positions(suzanne)
    wound.apply_wound(suzanne, "Wound")
    pos, _, _ = mesh_arrays(suzanne.data)
    np.testing.assert_allclose(pos, expect, atol=1e-6)
    assert not any(m.type == "DISPLACE" for m in suzanne.modifiers)
    # a second wound, removed: its swelling group and modifier go with it
    bpy.ops.ed.undo_push(message="applied")
    state = snapshot(suzanne)
    add_from_edit_mode(suzanne, seed, level=3)
    again = suzanne.wounds[0].name
    assert again != "Wound", "the baked wound's data keeps its name taken"
    assert f"{again}_swell" in suzanne.modifiers and f"{again}_swell" in suzanne.vertex_groups
    wound.remove_wound(suzanne, again)
    assert snapshot(suzanne) == state
    assert before != state  # the applied wound stays baked
