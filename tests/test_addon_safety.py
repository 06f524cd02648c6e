"""Nothing lost: edits that renumber faces, a deleted or split seed, undo in Edit Mode, the
user's own data, linked duplicates and the selection the user sees. Driven as a user drives
the add-on (Edit Mode, the active face, ``bpy.ops.mesh.add_wound``, the sidebar property); where
the add-on refuses, the mesh must be bit-identical to before."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import edit_with_active_face, object_mode, select_faces, snapshot
from test_addon import (
    add_from_edit_mode,
    check_matches_reference,
    face_attr,
    group_vertices,
    material_index,
    reference_tag,
)

bpy = pytest.importorskip("bpy")
import bmesh  # noqa: E402  (after bpy: part of the bpy module)


def positions(obj):
    pos = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.vertices.foreach_get("co", pos)
    return pos


def state(obj):
    """Everything the add-on may touch, bit for bit (snapshot: groups, every attribute
    (positions, faces, material indices, ...), UV maps, materials, modifiers, counts)."""
    object_mode()
    return snapshot(obj), positions(obj).tobytes()


def with_user_materials(obj):
    """A second user material on every third face, and the test's own record of each face's
    material in a face attribute that moves with the faces through any edit."""
    me = obj.data
    me.materials.append(bpy.data.materials.new("Eye"))
    mi = (np.arange(len(me.polygons)) % 3 == 0).astype(np.int32)
    me.attributes.new("material_index", "INT", "FACE").data.foreach_set("value", mi)
    me.attributes.new("orig_mat", "INT", "FACE").data.foreach_set("value", mi)
    return mi


def assert_outside_has_original_material(obj, wounds=None):
    me = obj.data
    inside = np.zeros(len(me.polygons), dtype=bool)
    for w in wounds if wounds is not None else [w.name for w in obj.wounds]:
        inside |= face_attr(me, f"{w}_level") >= 0
    orig = face_attr(me, "orig_mat")
    mi = material_index(me)
    bad = np.flatnonzero((mi != orig) & ~inside)
    assert len(bad) == 0, f"{len(bad)} faces outside the wounds lost their material: {bad[:10]}"
    return inside


# ----------------------------------------------------------------------------- 1. materials


@pytest.mark.parametrize("mode", ["EDIT", "OBJECT"])
def test_faces_renumbered_by_a_delete_get_their_own_material_back(suzanne, mode):
    with_user_materials(suzanne)
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=4)
    me = suzanne.data
    assert [m.name for m in me.materials] == ["Skin", "Eye", "Wound"]
    gone = [f for f in range(30) if face_attr(me, "Wound_level")[f] < 0][:20]
    select_faces(suzanne, gone)  # far from the wound: every face after them is renumbered
    bpy.ops.mesh.delete(type="FACE")
    if mode == "OBJECT":
        object_mode()
    suzanne.wounds[0].level = 2  # gives faces back
    assert suzanne.wounds[0].error == ""
    object_mode()
    inside = assert_outside_has_original_material(suzanne)
    assert (material_index(me)[inside] == 2).all()
    suzanne.wounds[0].level = 5  # takes new faces, then Remove gives every one back
    assert_outside_has_original_material(suzanne)
    bpy.ops.mesh.remove_wound()
    assert_outside_has_original_material(suzanne, wounds=[])
    assert [m.name for m in me.materials] == ["Skin", "Eye"]
    assert not any(a.name.startswith("Wound") for a in me.attributes)


def test_overlapping_wounds_give_back_materials_after_an_edit(suzanne):
    with_user_materials(suzanne)
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    tag, _ = reference_tag(suzanne, seed, 3)
    add_from_edit_mode(suzanne, int(tag.faces[-1]), level=3)  # on the first one's rim
    me = suzanne.data
    covered = (face_attr(me, "Wound_level") >= 0) | (face_attr(me, "Wound.001_level") >= 0)
    select_faces(suzanne, [f for f in range(40) if not covered[f]][:25])
    bpy.ops.mesh.delete(type="FACE")
    object_mode()
    suzanne.wounds["Wound"].level = 1
    assert_outside_has_original_material(suzanne)
    bpy.ops.mesh.remove_wound(name="Wound.001")
    assert_outside_has_original_material(suzanne)
    bpy.ops.mesh.remove_wound(name="Wound")
    assert_outside_has_original_material(suzanne, wounds=[])


# ----------------------------------------------------------------------------- 2. the seed


def test_the_wound_follows_its_seed_face_to_a_new_index(suzanne):
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    select_faces(suzanne, [0, 1, 2])
    bpy.ops.mesh.delete(type="FACE")
    suzanne.wounds[0].level = 4  # in Edit Mode, as the sidebar does
    assert suzanne.wounds[0].error == ""
    assert suzanne.wounds[0].face == seed - 3
    object_mode()
    check_matches_reference(suzanne, "Wound", seed - 3, 4)


def test_a_deleted_seed_is_reported_and_changes_nothing(suzanne):
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    select_faces(suzanne, [seed])
    bpy.ops.mesh.select_mode(type="VERT")  # the seed face's vertices
    bpy.ops.mesh.delete(type="VERT")
    before = state(suzanne)
    suzanne.wounds[0].level = 5
    assert "lost its seed face" in suzanne.wounds[0].error
    assert state(suzanne) == before
    # in Edit Mode too
    bpy.ops.object.mode_set(mode="EDIT")
    suzanne.wounds[0].level = 4
    assert "lost its seed face" in suzanne.wounds[0].error
    assert state(suzanne) == before
    # picking a new seed in the sidebar grows the wound from there
    suzanne.wounds[0].face = 100
    assert suzanne.wounds[0].error == ""
    check_matches_reference(suzanne, "Wound", 100, 4)
    # and Remove works whatever happened to the seed
    bpy.ops.mesh.remove_wound()
    assert not any(g.name.startswith("Wound") for g in suzanne.vertex_groups)


def test_a_split_seed_is_reported_and_changes_nothing(suzanne):
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    select_faces(suzanne, [seed])
    bpy.ops.mesh.subdivide()
    before = state(suzanne)
    suzanne.wounds[0].level = 2
    assert "split into 4 faces" in suzanne.wounds[0].error
    assert state(suzanne) == before


# ----------------------------------------------------------------------------- 3. undo


def test_undo_and_redo_of_a_level_change_in_edit_mode(suzanne):
    """Edit Mode undo restores the mesh, not the object's wound list: the entry must follow."""
    seed = suzanne["seed_face"]
    edit_with_active_face(suzanne, seed)
    bpy.ops.ed.undo_push(message="Select")
    assert bpy.ops.mesh.add_wound(level=3) == {"FINISHED"}
    bpy.ops.ed.undo_push(message="Add Wound")
    suzanne.wounds[0].level = 6
    bpy.ops.ed.undo_push(message="Level")
    suzanne.wounds[0].region = "chin"
    suzanne.wounds[0].wound_type = "deep"
    bpy.ops.ed.undo_push(message="Type")
    chin = bpy.data.objects["Suzanne"].modifiers["Wound"].strength
    for steps, level, region in ((1, 6, "cheek"), (1, 3, "cheek")):
        for _ in range(steps):
            assert bpy.ops.ed.undo() == {"FINISHED"}
        obj = bpy.data.objects["Suzanne"]
        assert obj.mode == "EDIT"
        w = obj.wounds[0]
        assert (w.level, w.region) == (level, region)
        object_mode()
        check_matches_reference(obj, "Wound", seed, level)
        assert w.levels_reached == level
        cheek = -(0.05 + 1.0 + 6.0 / 4) / 1000.0
        assert obj.modifiers["Wound"].strength == pytest.approx(cheek)
        bpy.ops.object.mode_set(mode="EDIT")
    for level, region in ((6, "cheek"), (6, "chin")):
        assert bpy.ops.ed.redo() == {"FINISHED"}
        obj = bpy.data.objects["Suzanne"]
        w = obj.wounds[0]
        assert (w.level, w.region) == (level, region)
        object_mode()
        check_matches_reference(obj, "Wound", seed, level)
        bpy.ops.object.mode_set(mode="EDIT")
    assert obj.modifiers["Wound"].strength == pytest.approx(chin)
    obj.wounds[0].level = 2  # still live
    object_mode()
    check_matches_reference(obj, "Wound", seed, 2)


# ----------------------------------------------------------------------------- 4. user data


def test_a_users_group_named_like_a_higher_level_is_never_touched(suzanne):
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    mine = suzanne.vertex_groups.new(name="Wound_L7")  # the user's, made after the wound
    mine.add([1, 2, 3], 0.25, "REPLACE")
    suzanne.wounds[0].level = 2
    assert suzanne.wounds[0].error == ""
    assert "Wound_L7" in suzanne.vertex_groups
    np.testing.assert_array_equal(group_vertices(suzanne, "Wound_L7"), [1, 2, 3])
    # growing into it would take it over: refused, nothing changes
    before = state(suzanne)
    suzanne.wounds[0].level = 8
    assert "'Wound_L7' already exists" in suzanne.wounds[0].error
    assert state(suzanne) == before
    suzanne.wounds[0].level = 6  # below it: fine
    assert suzanne.wounds[0].error == ""
    check_matches_reference_but(suzanne, seed, 6, "Wound_L7")
    bpy.ops.mesh.remove_wound()
    assert [g.name for g in suzanne.vertex_groups] == ["Wound_L7"]
    np.testing.assert_array_equal(group_vertices(suzanne, "Wound_L7"), [1, 2, 3])


def check_matches_reference_but(obj, seed, level, foreign):
    vg = obj.vertex_groups[foreign]
    vg.name = "user group"
    try:
        check_matches_reference(obj, "Wound", seed, level)
    finally:
        vg.name = foreign


# ----------------------------------------------------------------------------- 5. linked meshes


def test_a_mesh_shared_by_two_objects_is_refused_with_a_message(suzanne):
    """Decision: a wound lives on one object; a mesh several objects share (Alt+D) is refused
    until it is made single-user, instead of leaving the other object's entry stale."""
    seed = suzanne["seed_face"]
    add_from_edit_mode(suzanne, seed, level=3)
    twin = suzanne.copy()  # a linked duplicate: the same mesh, the wound list copied
    bpy.context.scene.collection.objects.link(twin)
    assert twin.data == suzanne.data and [w.name for w in twin.wounds] == ["Wound"]
    before = state(suzanne)
    suzanne.wounds[0].level = 5
    assert "shared by 2 objects" in suzanne.wounds[0].error
    assert "Make Single User" in suzanne.wounds[0].error
    twin.wounds[0].level = 4
    assert "shared by 2 objects" in twin.wounds[0].error
    with pytest.raises(RuntimeError, match="shared by 2 objects"):
        bpy.ops.mesh.remove_wound()
    edit_with_active_face(suzanne, seed + 500)
    with pytest.raises(RuntimeError, match="shared by 2 objects"):
        bpy.ops.mesh.add_wound(level=2)
    with pytest.raises(RuntimeError, match="has 2 users; make it single-user to apply"):
        bpy.ops.mesh.apply_wound()
    assert state(suzanne) == before
    assert [w.level for w in twin.wounds] == [4] and len(suzanne.wounds) == 1
    # single-user again: each object's wound works on its own mesh
    twin.data = suzanne.data.copy()
    twin_before = snapshot(twin)
    suzanne.wounds[0].level = 5
    assert suzanne.wounds[0].error == ""
    check_matches_reference(suzanne, "Wound", seed, 5)
    assert snapshot(twin) == twin_before


# ----------------------------------------------------------------------------- 6. selection


def test_vertex_select_mode_ignores_an_old_active_face(suzanne):
    seed = suzanne["seed_face"]
    old = seed + 500
    edit_with_active_face(suzanne, old)  # an earlier click in face select mode
    bpy.ops.mesh.select_mode(type="VERT")
    bpy.ops.mesh.select_all(action="DESELECT")
    bm = bmesh.from_edit_mesh(suzanne.data)
    assert bm.faces.active is not None and bm.faces.active.index == old
    before = state(suzanne)
    bpy.ops.object.mode_set(mode="EDIT")
    with pytest.raises(RuntimeError, match="no active face"):
        bpy.ops.mesh.add_wound(level=2)
    assert state(suzanne) == before
    # click a vertex of the seed face: the wound grows from a face round it, not the old face
    bpy.ops.object.mode_set(mode="EDIT")
    bm = bmesh.from_edit_mesh(suzanne.data)
    bm.faces.ensure_lookup_table()
    v = bm.faces[seed].verts[0]
    v.select = True
    bm.select_history.clear()
    bm.select_history.add(v)
    around = sorted(f.index for f in v.link_faces)
    bmesh.update_edit_mesh(suzanne.data)
    assert bpy.ops.mesh.add_wound(level=2) == {"FINISHED"}
    w = suzanne.wounds[0]
    assert w.face == around[0] and w.face != old
    object_mode()
    check_matches_reference(suzanne, "Wound", around[0], 2)


# ----------------------------------------------------------------------------- 3. undo, all ops


def seen(obj):
    """What the user sees and the add-on keeps, comparable between two moments: each live
    wound's entry, the evaluated (displaced) positions, the modifiers, the wound layers."""
    object_mode()
    obj = bpy.data.objects[obj.name]
    me = obj.data
    entries = [(w.name, w.face, w.level, w.levels_reached, w.region, w.error) for w in obj.wounds]
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph).data
    shown = np.empty(len(ev.vertices) * 3, dtype=np.float32)
    ev.vertices.foreach_get("co", shown)
    mods = [(m.name, m.type, round(m.strength, 9)) for m in obj.modifiers]
    layers = sorted(a.name for a in me.attributes if a.name.startswith("Wound"))
    return entries, mods, layers, shown.tobytes()


def assert_entries_agree_with_the_mesh(obj, wound):
    """Every wound the mesh shows live (its ``W_seed``) has an entry and a Displace modifier of
    its depth, and its data equal a fresh tag; a baked wound has neither."""
    object_mode()
    obj = bpy.data.objects[obj.name]
    me = obj.data
    live = sorted(a.name[: -len("_seed")] for a in me.attributes if a.name.endswith("_seed"))
    assert sorted(w.name for w in obj.wounds) == live
    # each with its halo band's swelling modifier
    assert sorted(m.name for m in obj.modifiers) == sorted(live + [f"{w}_swell" for w in live])
    for w in obj.wounds:
        assert w.error == "", w.error
        assert obj.modifiers[w.name].strength == pytest.approx(
            -wound.depth_scene_units(obj, wound.settings_of(w))
        )
        assert obj.modifiers[f"{w.name}_swell"].strength == pytest.approx(
            wound.swell_scene_units(obj, wound.settings_of(w))
        )
        seed = np.flatnonzero(face_attr(me, f"{w.name}_seed"))
        assert seed.tolist() == [w.face]
        check_matches_reference(obj, w.name, w.face, w.level)


@pytest.mark.parametrize(
    "script",
    [
        ("add", "level", "apply"),
        ("add", "level", "remove"),
        ("add", "add2", "apply", "level2"),
        ("add", "level", "apply", "add2", "remove2"),
    ],
)
def test_undo_and_redo_of_every_wound_operation_in_edit_mode(suzanne, wound, script):
    """Edit Mode, an undo step after each operation as the UI pushes it; then every step
    undone and redone: at each, what the user sees (entries, displaced positions, modifiers,
    wound layers) is what they saw at that step, and the entries agree with the mesh. An
    undone Apply brings the live wound back with its modifier; a redone Apply never leaves a
    modifier displacing the baked wound a second time."""
    seed = suzanne["seed_face"]
    edit_with_active_face(suzanne, seed)
    bpy.ops.ed.undo_push(message="Select")
    states = [seen(suzanne)]
    bpy.ops.object.mode_set(mode="EDIT")
    for op in script:
        obj = bpy.data.objects["Suzanne"]
        if op in ("add", "add2"):
            edit_with_active_face(obj, seed if op == "add" else seed + 3000)
            assert bpy.ops.mesh.add_wound(level=3 if op == "add" else 2) == {"FINISHED"}
        elif op in ("level", "level2"):
            obj.wounds[0 if op == "level" else -1].level = 5
        elif op == "apply":
            assert bpy.ops.mesh.apply_wound(name=obj.wounds[0].name) == {"FINISHED"}
        else:
            assert bpy.ops.mesh.remove_wound(name=obj.wounds[-1].name) == {"FINISHED"}
        assert obj.mode == "EDIT"
        bpy.ops.ed.undo_push(message=op)
        states.append(seen(obj))
        assert_entries_agree_with_the_mesh(obj, wound)
        bpy.ops.object.mode_set(mode="EDIT")
    for k in range(len(script) - 1, -1, -1):
        assert bpy.ops.ed.undo() == {"FINISHED"}
        obj = bpy.data.objects["Suzanne"]
        assert obj.mode == "EDIT"
        assert seen(obj) == states[k], f"undo to step {k} ({script[:k]})"
        assert_entries_agree_with_the_mesh(obj, wound)
        bpy.ops.object.mode_set(mode="EDIT")
    for k in range(1, len(script) + 1):
        assert bpy.ops.ed.redo() == {"FINISHED"}
        obj = bpy.data.objects["Suzanne"]
        assert seen(obj) == states[k], f"redo to step {k} ({script[:k]})"
        assert_entries_agree_with_the_mesh(obj, wound)
        bpy.ops.object.mode_set(mode="EDIT")
    obj = bpy.data.objects["Suzanne"]
    for w in list(obj.wounds):  # still live: a change rewrites it
        w.level = 2
        assert w.error == ""
        object_mode()
        check_matches_reference(obj, w.name, w.face, 2)
        bpy.ops.object.mode_set(mode="EDIT")


def test_a_vertex_clicked_after_a_face_picks_a_face_round_the_vertex(suzanne):
    """Vertex select mode, the old face still selected and active, then a vertex elsewhere
    shift-clicked: the vertex is the element clicked last (drawn white), so the wound grows
    from a face round it, not from the old face."""
    seed = suzanne["seed_face"]
    old = seed + 500
    edit_with_active_face(suzanne, old)
    bpy.ops.mesh.select_mode(type="VERT")
    bm = bmesh.from_edit_mesh(suzanne.data)
    bm.faces.ensure_lookup_table()
    assert bm.faces[old].select and bm.faces.active.index == old
    v = bm.faces[seed].verts[0]
    v.select = True  # shift-click: added to the selection, the active element now
    bm.select_history.add(v)
    around = sorted(f.index for f in v.link_faces)
    bmesh.update_edit_mesh(suzanne.data)
    assert bpy.ops.mesh.add_wound(level=2) == {"FINISHED"}
    assert suzanne.wounds[0].face == around[0] != old
    object_mode()
    check_matches_reference(suzanne, "Wound", around[0], 2)


def test_a_plan_made_before_is_written_as_it_is_and_a_stale_one_is_not(suzanne, wound, monkeypatch):
    """``add_wound(planned=...)`` (the batch tests a plan for overlap, then writes it) tags
    once, and leaves the mesh as a plain ``add_wound`` does; a plan for other settings is
    ignored (tagged again)."""
    import bpy

    obj = suzanne
    base = bpy.data.meshes.new_from_object(obj)  # the untouched mesh, to start over
    s = wound.Settings.of(1155, {"level": 3, "wound_type": "deep"})
    planned = wound.plan(obj, s)
    tags = []
    real = wound._tag
    monkeypatch.setattr(wound, "_tag", lambda *a: tags.append(a) or real(*a))
    wound.add_wound(obj, 1155, level=3, wound_type="deep", planned=planned)
    assert tags == [], "the plan was tagged again"
    once = snapshot(obj)
    wound.remove_wound(obj, "Wound")
    obj.data = base.copy()
    wound.add_wound(obj, 1155, level=3, wound_type="deep")
    assert snapshot(obj) == once
    assert len(tags) == 1
    wound.remove_wound(obj, "Wound")
    obj.data = base.copy()
    wound.add_wound(obj, 1155, level=4, wound_type="deep", planned=planned)  # not its plan
    assert len(tags) == 2
    assert max(int(g.name.rsplit("_L", 1)[1]) for g in obj.vertex_groups if "_L" in g.name) == 4
