"""Shared pytest fixtures for the Blender tests (bpy module, headless).

The add-on is loaded from ``addon/`` as the package ``wound_synthesis`` (as Blender would import
an extension, by file location, so its relative imports are exercised) and registered once per
session. ``bpy`` is imported lazily so numpy-only tests don't pay for it.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import runpy
import sys

import numpy as np
import pytest

# Every tag the add-on or the batch makes in the suite is checked with ``tag.check()``
# (docs/addon.md, "Checking every tag"); batch subprocesses inherit it.
os.environ["WOUND_SYNTHESIS_CHECK"] = "1"

ROOT = pathlib.Path(__file__).resolve().parent.parent
ADDON = ROOT / "addon"
FIXTURES = ROOT / "blend_fixtures"


# The project's one add-on loader (``addon/batching/loader.py``), run by path.
LOADER = runpy.run_path(str(ADDON / "batching" / "loader.py"))


def import_addon(name: str = "wound_synthesis", path: pathlib.Path = ADDON):
    """Import the add-on package at ``path`` under the module name ``name``, not registered
    (the loader's ``load_addon`` also registers it)."""
    return LOADER["import_package"](name, path)


def bpy_free(*modules: str):
    """The add-on's bpy-free modules (``"settings"``, ``"batching.cli"``), without bpy."""
    return LOADER["import_bpy_free"](*modules)


@pytest.fixture(scope="session")
def addon():
    pytest.importorskip("bpy")
    module = import_addon()
    module.register()
    yield module
    module.unregister()


@pytest.fixture
def wound(addon):
    """The add-on's ``wound`` engine module."""
    return sys.modules[f"{addon.__name__}.wound"]


@pytest.fixture
def bridge(addon):
    return sys.modules[f"{addon.__name__}.mesh_bridge"]


def open_fixture(name: str, object_name: str):
    """Open ``blend_fixtures/<name>`` and make ``object_name`` the active, selected object."""
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(FIXTURES / name))
    obj = bpy.data.objects[object_name]
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    return obj


@pytest.fixture
def suzanne(addon):
    return open_fixture("suzanne_tri.blend", "Suzanne")


@pytest.fixture
def grid(addon):
    return open_fixture("grid.blend", "Grid")


@pytest.fixture
def quads(addon):
    return open_fixture("quads.blend", "Quads")


@pytest.fixture
def border(addon):
    return open_fixture("border.blend", "Border")


def layer_tree(name: str = "Wound"):
    """The node tree of wound material ``name``'s own layer (``material.look_tree``), where the
    tests read and rewire the wound's nodes; its group output is named ``output``."""
    import bpy

    return sys.modules["wound_synthesis.material"].look_tree(bpy.data.materials[name])


def select_faces(obj, faces, active: int | None = None):
    """Enter Edit Mode (face select) with exactly ``faces`` selected and ``active`` (if given)
    the active face, as a user clicks them."""
    import bmesh
    import bpy

    if obj.mode != "EDIT":
        bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_mode(type="FACE")
    bpy.ops.mesh.select_all(action="DESELECT")
    bm = bmesh.from_edit_mesh(obj.data)
    bm.faces.ensure_lookup_table()
    for f in faces:
        bm.faces[f].select = True
    bm.faces.active = None if active is None else bm.faces[active]
    bmesh.update_edit_mesh(obj.data)


def edit_with_active_face(obj, face: int | None):
    """Enter Edit Mode (face select) with ``face`` selected and active, as a user clicks it."""
    select_faces(obj, [] if face is None else [face], active=face)


def object_mode():
    import bpy

    if bpy.context.object is not None and bpy.context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")


_ATTR_KEY = {
    "FLOAT": "value", "INT": "value", "INT8": "value", "BOOLEAN": "value",
    "FLOAT_VECTOR": "vector", "FLOAT2": "vector", "INT32_2D": "value",
    "FLOAT_COLOR": "color", "BYTE_COLOR": "color", "QUATERNION": "value",
}  # fmt: skip


SELECTION_PREFIXES = (".select", ".uv_select", ".pn.", ".vs.", ".es.")


def snapshot(obj) -> dict:
    """Everything a wound may touch, as comparable values (O(n) reads: test meshes are small)."""
    me = obj.data
    groups = {}
    for vg in obj.vertex_groups:
        groups[vg.name] = []
    names = [vg.name for vg in obj.vertex_groups]
    for v in me.vertices:
        for g in v.groups:
            groups[names[g.group]].append((v.index, round(g.weight, 6)))
    attrs = {}
    for a in me.attributes:
        if a.name.startswith(SELECTION_PREFIXES):
            continue  # selection state: the tests themselves click faces
        key = _ATTR_KEY.get(a.data_type)
        digest = None
        if key is not None and len(a.data):
            width = {"vector": 3 if a.data_type == "FLOAT_VECTOR" else 2, "color": 4}.get(key, 1)
            if a.data_type in ("INT32_2D",):
                width = 2
            if a.data_type == "QUATERNION":
                width = 4
            buf = np.empty(len(a.data) * width, dtype=np.float64)
            a.data.foreach_get(key, buf)
            digest = hashlib.sha256(buf.tobytes()).hexdigest()
        attrs[a.name] = (a.domain, a.data_type, digest)
    mods = [
        (
            m.name,
            m.type,
            tuple(
                sorted(
                    (p.identifier, str(getattr(m, p.identifier)))
                    for p in m.bl_rna.properties
                    if not p.is_readonly and p.identifier != "is_active"
                )
            ),
        )
        for m in obj.modifiers
    ]
    return {
        "groups": groups,
        "attributes": attrs,
        "uv_maps": [u.name for u in me.uv_layers],
        "materials": [m.name if m else None for m in me.materials],
        "modifiers": mods,
        "wounds": [w.name for w in obj.wounds],
        "counts": (len(me.vertices), len(me.edges), len(me.polygons), len(me.loops)),
    }


def mesh_arrays(me):
    """(positions float32 (N,3), offsets int64 (F+1,), corner_vert int64 (C,)) in bulk."""
    pos = np.empty(len(me.vertices) * 3, dtype=np.float32)
    me.vertices.foreach_get("co", pos)
    ls = np.empty(len(me.polygons), dtype=np.int64)
    me.polygons.foreach_get("loop_start", ls)
    cv = np.empty(len(me.loops), dtype=np.int64)
    me.loops.foreach_get("vertex_index", cv)
    return pos.reshape(-1, 3), np.append(ls, len(me.loops)), cv
