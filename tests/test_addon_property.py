"""Property-style test: seeded random mesh edits (delete faces / vertices, subdivide, dissolve,
merge by distance; through bmesh and through Edit Mode operators) between random wound
operations (add, level change, remove, apply, undo of a level change, an Apply or a Remove, in
Object or Edit Mode), with checks after every step:

- every face outside every wound shows its original material (the test's own face attribute
  ``orig_mat`` records it and moves with the faces through every edit);
- every face inside a wound shows the material of a wound covering it;
- a wound just rewritten matches a fresh ``meshtag`` tag of its seed face on the mesh as it is
  (its levels, level groups and depth group), or it reports why it cannot be, and then the mesh
  is bit-identical to before;
- the wound list agrees with the mesh: an entry and a Displace modifier for every wound the
  mesh shows live, none for a baked one; an undone Apply or Remove restores everything;
- nothing the user made is gone or changed by a wound operation (their vertex groups, one of
  them named like a wound's level, their face attribute, their materials).

A bounded number of steps per seed: a few seconds each.
"""

from __future__ import annotations

import random

import numpy as np
import pytest
from conftest import edit_with_active_face, object_mode, snapshot
from test_addon import face_attr, material_index, reference_tag

bpy = pytest.importorskip("bpy")
import bmesh  # noqa: E402  (after bpy: part of the bpy module)

STEPS = 36
SEEDS = tuple(range(1, 9))


def positions(obj):
    pos = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.vertices.foreach_get("co", pos)
    return pos


def state(obj):
    object_mode()
    return snapshot(obj), positions(obj).tobytes()


def differences(a, b):
    """What differs between two ``state`` values, by name."""
    (sa, pa), (sb, pb) = a, b
    out = [] if pa == pb else ["positions"]
    for key in sa:
        if sa[key] != sb[key]:
            if isinstance(sa[key], dict):
                keys = sorted(set(sa[key]) | set(sb[key]))
                out += [f"{key}[{k}]" for k in keys if sa[key].get(k) != sb[key].get(k)]
            else:
                out.append(f"{key}: {sa[key]} != {sb[key]}")
    return out


def obj_now():
    return bpy.data.objects["Grid"]  # undo replaces the Python objects: look it up again


def wound_names(obj):
    return [w.name for w in obj.wounds]


def baked_names(obj):
    """Applied wounds: their level attribute stays, their entry is gone."""
    me, live = obj.data, set(wound_names(obj))
    return [a.name[: -len("_level")] for a in me.attributes
            if a.name.endswith("_level") and a.name[: -len("_level")] not in live]  # fmt: skip


# ----------------------------------------------------------------------------- mesh edits


def bmesh_edit(obj, rng):
    me = obj.data
    bm = bmesh.new()
    bm.from_mesh(me)
    faces = targets(bm, rng)
    verts = sorted({v for f in faces for v in f.verts}, key=lambda v: v.index)  # a set's order is
    # by address: sort, or the seeded steps differ from run to run
    kind = rng.choice(("delete faces", "delete verts", "subdivide", "dissolve", "merge"))
    if kind == "delete faces":
        bmesh.ops.delete(bm, geom=rng.sample(faces, min(len(faces), rng.randint(1, 12))),
                         context="FACES")  # fmt: skip
    elif kind == "delete verts":
        bmesh.ops.delete(bm, geom=rng.sample(verts, min(len(verts), rng.randint(1, 3))),
                         context="VERTS")  # fmt: skip
    elif kind == "subdivide":
        picked = rng.sample(faces, min(len(faces), rng.randint(1, 4)))
        edges = sorted({e for f in picked for e in f.edges}, key=lambda e: e.index)
        bmesh.ops.subdivide_edges(bm, edges=edges, cuts=1, use_grid_fill=True)
    elif kind == "dissolve":
        inner = sorted(
            {e for f in faces for e in f.edges if len(e.link_faces) == 2}, key=lambda e: e.index
        )
        if inner:
            k = min(len(inner), rng.randint(1, 4))
            bmesh.ops.dissolve_edges(bm, edges=rng.sample(inner, k))
    else:
        v = rng.choice([v for v in verts if v.link_edges])
        u = rng.choice(v.link_edges).other_vert(v)
        v.co = u.co.copy()
        bmesh.ops.remove_doubles(bm, verts=[u, v], dist=1e-6)
    bm.to_mesh(me)
    bm.free()
    me.update()
    return f"bmesh {kind}"


def targets(bm, rng):
    """Faces to edit: often round a wound's seed or inside a wound, else anywhere."""
    faces = list(bm.faces)
    roll = rng.random()
    seeds = [layer for name, layer in bm.faces.layers.int.items() if name.endswith("_seed")]
    levels = [layer for name, layer in bm.faces.layers.int.items() if name.endswith("_level")]
    if roll < 0.3 and seeds:
        layer = rng.choice(seeds)
        marked = [f for f in faces if f[layer]]
        if marked:
            return marked  # the seed itself
    if roll < 0.7 and levels:
        layer = rng.choice(levels)
        inside = [f for f in faces if f[layer] >= 0]
        if inside:
            return inside
    return faces


def operator_edit(obj, rng):
    """Edit Mode operators on a random selection; stays in Edit Mode."""
    if obj.mode != "EDIT":
        bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_mode(type="FACE")
    bpy.ops.mesh.select_all(action="DESELECT")
    bm = bmesh.from_edit_mesh(obj.data)
    bm.faces.ensure_lookup_table()
    pool = targets(bm, rng)
    for f in rng.sample(pool, min(len(pool), rng.randint(1, 6))):
        f.select = True
    bmesh.update_edit_mesh(obj.data)
    kind = rng.choice(("delete", "subdivide", "dissolve", "merge"))
    if kind == "delete":
        bpy.ops.mesh.delete(type="FACE")
    elif kind == "subdivide":
        bpy.ops.mesh.subdivide()
    elif kind == "dissolve":
        bpy.ops.mesh.dissolve_faces()
    else:
        bpy.ops.mesh.remove_doubles(threshold=0.02)  # the grid's cells are larger: often none
    return f"operator {kind}"


# ----------------------------------------------------------------------------- checks


def user_data(obj):
    snap = snapshot(obj)
    groups = {k: v for k, v in snap["groups"].items() if not is_wound_group(obj, k)}
    return groups, snap["attributes"]["paint"], [m.name for m in obj.data.materials][:3]


def is_wound_group(obj, name):
    for w in wound_names(obj) + baked_names(obj):
        if name in (f"{w}_depth", f"{w}_swell"):
            return True
        if name.startswith(f"{w}_L") and name[len(w) + 2 :].isdigit():
            return name not in USER_TRAPS
    return False


USER_TRAPS: set = set()


def check_materials(obj):
    me = obj.data
    mi, orig = material_index(me), face_attr(me, "orig_mat")
    names = [m.name if m else None for m in me.materials]
    covering = np.zeros(len(mi), dtype=bool)
    for w in wound_names(obj) + baked_names(obj):
        inside = face_attr(me, f"{w}_level") >= 0
        covering |= inside
    bad = np.flatnonzero(~covering & (mi != orig))
    assert len(bad) == 0, f"faces outside every wound lost their material: {bad[:10]}"
    wound_mats = set(wound_names(obj) + baked_names(obj))
    shown = {names[i] for i in np.unique(mi[covering])} if covering.any() else set()
    assert shown <= wound_mats | {"A", "B", "C"}, shown
    for w in wound_names(obj):  # a face a live wound covers shows some wound's material
        inside = face_attr(me, f"{w}_level") >= 0
        assert {names[i] for i in np.unique(mi[inside])} <= wound_mats, w


def check_agreement(obj, where):
    """The wound list agrees with the mesh: an entry and a Displace modifier for each wound the
    mesh shows live (its ``W_seed``), none for a baked one."""
    me = obj.data
    live = sorted(a.name[: -len("_seed")] for a in me.attributes if a.name.endswith("_seed"))
    assert sorted(wound_names(obj)) == live, where
    for name in live:
        mod = obj.modifiers.get(name)
        assert mod is not None and mod.type == "DISPLACE", (name, where)
    for name in baked_names(obj):
        assert name not in obj.modifiers, (name, where)


def check_fresh(obj, name):
    """Wound ``name`` equals a fresh tag of its seed on the mesh as it is now."""
    me, w = obj.data, obj.wounds[name]
    seed = np.flatnonzero(face_attr(me, f"{name}_seed"))
    assert seed.tolist() == [w.face], (name, seed[:5], w.face)
    tag, per_level = reference_tag(obj, w.face, w.level, shape=w.shape, aspect=w.aspect,
                                   angle=w.angle)  # fmt: skip
    expect = np.full(len(me.polygons), -1, dtype=np.int32)
    for i, (faces, _verts) in enumerate(per_level):
        expect[faces] = i
    np.testing.assert_array_equal(face_attr(me, f"{name}_level"), expect, name)
    groups = snapshot(obj)["groups"]
    for i, (_faces, verts) in enumerate(per_level):
        got = [v for v, _ in groups[f"{name}_L{i}"]]
        assert got == verts.tolist(), f"{name}_L{i}"
    assert f"{name}_L{len(per_level)}" not in groups or f"{name}_L{len(per_level)}" in USER_TRAPS
    got = sorted(v for v, _ in groups[f"{name}_depth"])
    assert got == sorted(tag.vertices.tolist()), f"{name}_depth"
    assert w.levels_reached == tag.levels_reached


# ----------------------------------------------------------------------------- the test


def setup_user_data(obj, rng):
    me = obj.data
    for name in ("A", "B", "C"):
        me.materials.append(bpy.data.materials.new(name))
    n = len(me.polygons)
    mi = np.array([rng.randrange(3) for _ in range(n)], dtype=np.int32)
    me.attributes.new("material_index", "INT", "FACE").data.foreach_set("value", mi)
    me.attributes.new("orig_mat", "INT", "FACE").data.foreach_set("value", mi)
    paint = np.array([rng.random() for _ in range(n)], dtype=np.float32)
    me.attributes.new("paint", "FLOAT", "FACE").data.foreach_set("value", paint)
    obj.vertex_groups.new(name="Mine").add(rng.sample(range(len(me.vertices)), 50), 0.5, "REPLACE")


@pytest.mark.parametrize("seed", SEEDS)
def test_random_edits_between_wound_operations_lose_nothing(grid, wound, seed):
    rng = random.Random(seed)
    USER_TRAPS.clear()
    obj = grid
    setup_user_data(obj, rng)
    log, fresh, refused = [], 0, 0
    for step in range(STEPS):
        obj = obj_now()
        roll = rng.random()
        if roll < 0.35 and len(obj.data.polygons) > 100:
            log.append(operator_edit(obj, rng) if rng.random() < 0.3 else bmesh_edit(obj, rng))
            object_mode()
            check_materials(obj_now())
            continue
        ops = (
            ["add"] * 3
            if not len(obj.wounds)
            else [
                "add",
                "level",
                "level",
                "level",
                "remove",
                "apply",
                "undo",
                "undo",
                "refresh",
                "reseed",
            ]
        )
        op = rng.choice(ops)
        log.append(op)
        where = f"seed {seed}, step {step}: {log[-6:]}"
        before = state(obj)
        user_before = user_data(obj)
        if obj.mode != "EDIT" and rng.random() < 0.4:
            bpy.ops.object.mode_set(mode="EDIT")
        rebuilt, failed = [], False
        if op == "add":
            face = rng.randrange(len(obj.data.polygons))
            edit_with_active_face(obj, face)
            try:
                bpy.ops.mesh.add_wound(level=rng.randint(1, 7))
                rebuilt = [obj.wounds[obj.wounds_index].name]
            except RuntimeError:
                failed = True
            if len(obj.wounds) == 1 and not USER_TRAPS and not failed:  # the user's own group
                trap = f"{obj.wounds[0].name}_L6"
                if trap not in obj.vertex_groups:
                    object_mode()
                    obj.vertex_groups.new(name=trap).add([0, 1, 2], 0.75, "REPLACE")
                    USER_TRAPS.add(trap)
                    before, user_before = state(obj), user_data(obj)
        elif op == "level":
            w = rng.choice(list(obj.wounds))
            w.level = rng.randint(1, 8)
            failed = bool(w.error)
            rebuilt = [] if failed else [w.name]
        elif op == "refresh":  # what any sidebar change does, for every wound
            mode = obj.mode
            for w in obj.wounds:
                alone = state(obj)
                if mode == "EDIT":
                    bpy.ops.object.mode_set(mode="EDIT")
                wound.on_setting_changed(w)
                if w.error:
                    assert state(obj) == alone, f"a refusal changed the mesh ({where})"
                    refused += 1
                else:
                    rebuilt.append(w.name)
                if mode == "EDIT":
                    bpy.ops.object.mode_set(mode="EDIT")
        elif op == "reseed":  # the sidebar's Seed Face: grow the wound from another face
            w = rng.choice(list(obj.wounds))
            w.face = rng.randrange(len(obj.data.polygons))
            failed = bool(w.error)
            rebuilt = [] if failed else [w.name]
        elif op == "remove":
            name = rng.choice(wound_names(obj))
            assert bpy.ops.mesh.remove_wound(name=name) == {"FINISHED"}, where
        elif op == "apply":
            object_mode()
            name = rng.choice(wound_names(obj))
            assert bpy.ops.mesh.apply_wound(name=name) == {"FINISHED"}, where
        else:  # undo: one step back, pushed just before a level change, an Apply or a Remove
            if rng.random() < 0.5:  # Object Mode (a global undo step) or Edit Mode (the mesh's)
                object_mode()
            elif obj.mode != "EDIT":
                bpy.ops.object.mode_set(mode="EDIT")
            bpy.ops.ed.undo_push(message="before")
            w = rng.choice(list(obj.wounds))
            name, level, shown = w.name, w.level, not w.error
            what = rng.choice(("level", "level", "apply", "remove"))
            log[-1] = f"undo {what} ({obj.mode})"
            if what == "level":
                w.level = rng.randint(1, 8)
                written = not w.error
                failed = not written  # then the mesh after the undo is as before: checked below
            elif what == "apply":
                assert bpy.ops.mesh.apply_wound(name=name) == {"FINISHED"}, where
            else:
                assert bpy.ops.mesh.remove_wound(name=name) == {"FINISHED"}, where
            bpy.ops.ed.undo_push(message=what)
            assert bpy.ops.ed.undo() == {"FINISHED"}, where
            obj = obj_now()
            if what != "level":  # the wound is back, live, as it was: everything as before
                after = state(obj)
                assert after == before, (
                    f"the undo of {what} did not restore {differences(before, after)} ({where})"
                )
            else:
                w = obj.wounds[name]
                if shown and written:  # the undo takes back a write: the entry is as before it
                    assert w.level == level and w.error == "", where
                # A refused change (its seed lost to an edit) left the mesh as it was; an Edit
                # Mode undo does not restore the entry, which keeps the refused value and says
                # why.
                object_mode()  # (an edit since its last write may have deleted its outer faces)
                assert face_attr(obj.data, f"{name}_level").max() <= w.levels_reached, where
                if not w.error:  # the entry shows what the mesh does
                    assert w.levels_reached <= w.level, where
        obj = obj_now()
        object_mode()
        if failed:
            assert state(obj) == before, f"a refusal changed the mesh ({where})"
            refused += 1
        check_materials(obj)
        check_agreement(obj, where)
        for name in rebuilt:
            check_fresh(obj, name)
            fresh += 1
        if op != "undo":
            groups, paint, mats = user_data(obj)
            assert groups == user_before[0], where
            assert paint == user_before[1] and mats == user_before[2], where
    # at the end, removing every wound gives every face its own material back
    obj = obj_now()
    object_mode()
    for name in wound_names(obj):
        bpy.ops.mesh.remove_wound(name=name)
    check_materials(obj)
    assert not obj.wounds
    print(f"seed {seed}: {fresh} wounds checked against a fresh tag, {refused} refusals; {log}")
    assert fresh >= 5
