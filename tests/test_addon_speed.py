"""What the add-on does to be fast must not change what it leaves: a later wound's material
is a copy of an earlier one's (``wound._new_material``), and the region helpers' set
difference (``mesh_bridge.not_in``) is numpy's."""

from __future__ import annotations

import re
import sys

import numpy as np
import pytest
from conftest import edit_with_active_face, object_mode

bpy = pytest.importorskip("bpy")
pytest.importorskip("meshtag")


def test_not_in_is_setdiff1d(bridge):
    rng = np.random.default_rng(3)
    for n, m in [(0, 0), (0, 5), (5, 0), (1, 1), (40, 30), (500, 2000), (2000, 500)]:
        a = rng.choice(3000, size=n, replace=False)  # any order
        b = np.sort(rng.choice(3000, size=m, replace=False))
        got = bridge.not_in(a, b)
        np.testing.assert_array_equal(got, np.setdiff1d(a, b, assume_unique=True))
        assert got.dtype == a.dtype
        # ``b`` holding all of ``a``, and ``a`` past both ends of ``b``
        np.testing.assert_array_equal(bridge.not_in(b, b), b[:0])
        np.testing.assert_array_equal(bridge.not_in(np.array([-1, 5000]), b), [-1, 5000])


def _far_face(obj, face: int) -> int:
    centres = np.empty(len(obj.data.polygons) * 3)
    obj.data.polygons.foreach_get("center", centres)
    centres = centres.reshape(-1, 3)
    return int(np.argmax(np.linalg.norm(centres - centres[face], axis=1)))


def _tree(tree, rename=None):
    """Per node (by name): its type, its inputs' and outputs' values, its attribute or UV map
    name (``rename``d), its group's kind (the group's name without a ``.001`` suffix, a wound's
    layer group as ``layer``); and the links."""
    rename = rename or {}
    nodes = {}
    for node in tree.nodes:
        values = []
        for sock in list(node.inputs) + list(node.outputs):
            v = getattr(sock, "default_value", None)
            values.append(tuple(v) if hasattr(v, "__len__") else v)
        refs = tuple(rename.get(getattr(node, p, None), getattr(node, p, None))
                     for p in ("attribute_name", "uv_map"))  # fmt: skip
        group = getattr(node, "node_tree", None)
        group = None if group is None else re.sub(r"\.\d{3}$", "", group.name)
        group = "layer" if group and group.startswith(".W layer ") else group
        ramp = getattr(node, "color_ramp", None)
        ramp = None if ramp is None else [tuple(e.color) + (e.position,) for e in ramp.elements]
        nodes[node.name] = (node.bl_idname, values, refs, group, ramp)
    links = sorted((lk.from_node.name, lk.from_socket.identifier, lk.to_node.name,
                    lk.to_socket.identifier) for lk in tree.links)  # fmt: skip
    return nodes, links


@pytest.mark.parametrize("look", ["same", "other"])
def test_a_later_wounds_material_is_the_one_build_makes(suzanne, wound, addon, look):
    """The second wound's material, copied from the first's and retuned, holds what
    ``material.build`` makes for it: the same nodes, values, links and originals, and every
    attribute and UV map name its own; removing both wounds leaves no material or group."""
    material = sys.modules[f"{addon.__name__}.material"]
    seed = suzanne["seed_face"]
    edit_with_active_face(suzanne, seed)
    assert bpy.ops.mesh.add_wound(level=2) == {"FINISHED"}
    assert "Wound" in wound._MADE  # the material the next one copies
    other = _far_face(suzanne, seed)
    settings = {}
    if look == "other":
        types, ages = list(material.TYPES), list(material.AGE_LOOK)
        settings = {
            "wound_type": types[-1],
            "age": ages[-1],
            "region": list(wound.skin.REGIONS)[-1],
        }
    edit_with_active_face(suzanne, other)
    assert bpy.ops.mesh.add_wound(level=2, **settings) == {"FINISHED"}
    object_mode()
    first, second = suzanne.wounds
    assert second.name == "Wound.001" and second.error == ""
    assert second.material is not first.material and second.material.name == "Wound.001"
    s = wound.settings_of(second)
    n = wound.names("Wound.001", 0)
    me = suzanne.data
    ref = material.build(
        "Ref", n["depth"], n["uv"], s.region, s.wound_type, None,
        mask_group=n["mask"], halo_group=n["halo"], saved_attr=n["saved"], bed=n["bed"],
        age=s.age, skin_tone=s.skin_tone, seed=int(s.face), originals={0: me.materials[0]},
    )  # fmt: skip
    material.set_unit(ref, wound.skin.mm_to_scene_units(1.0, wound._scale_length(suzanne)))
    try:
        mine, theirs = second.material, ref
        assert material.layer(mine) is not material.layer(first.material)
        pairs = ((mine.node_tree, theirs.node_tree), (material.layer(mine), material.layer(theirs)))
        for got, want in ((_tree(a), _tree(b)) for a, b in pairs):
            assert set(got[0]) == set(want[0])
            for name in want[0]:
                assert got[0][name] == want[0][name], name
            assert got[1] == want[1]
        assert second.material.get(material.ORIGINALS) == ref.get(material.ORIGINALS)
        refs = {r for node in (*mine.node_tree.nodes, *material.layer(mine).nodes)
                for r in (getattr(node, "attribute_name", None), getattr(node, "uv_map", None))
                if r}  # fmt: skip
        assert refs and all(r.startswith("Wound.001_") for r in refs), refs
    finally:
        material.remove(ref)
    bpy.ops.mesh.remove_wound(name="Wound.001")
    bpy.ops.mesh.remove_wound(name="Wound")
    assert not [m for m in bpy.data.materials if m.name.startswith("Wound")]
    assert not [g for g in bpy.data.node_groups if g.name.startswith((".W skin", ".W layer W"))]
