"""FLOAT point attributes a wound writes for its look (``W_mask``, ``W_halo``), in Object Mode
(one bulk read and write of the attribute) or in Edit Mode (the edit BMesh's float layer,
region-sized loops), through the same writer the engine already has open."""

from __future__ import annotations

import numpy as np

from .mesh_bridge import not_in


def has_point_floats(writer, name: str) -> bool:
    """Whether the mesh has FLOAT point attribute ``name`` (the edit BMesh's float layer)."""
    bm = getattr(writer, "bm", None)
    if bm is not None:
        return bm.verts.layers.float.get(name) is not None
    attr = writer.mesh.attributes.get(name)
    return attr is not None and attr.domain == "POINT" and attr.data_type == "FLOAT"


def set_point_floats(writer, name: str, old: np.ndarray, new: np.ndarray, values) -> None:
    """Make FLOAT point attribute ``name`` hold ``values`` on vertices ``new`` and 0 on the
    vertices ``old`` that leave (created, 0 elsewhere, if missing); the other vertices keep
    their values, and nothing is written when there is nothing to set."""
    values = np.asarray(values, dtype=np.float32)
    gone = np.unique(not_in(old, new))
    if not len(gone) and not len(new) and has_point_floats(writer, name):
        return
    bm = getattr(writer, "bm", None)
    if bm is not None:  # Edit Mode
        layers = bm.verts.layers.float
        layer = layers.get(name) or layers.new(name)
        verts = bm.verts
        for v in gone.tolist():
            verts[v][layer] = 0.0
        for v, x in zip(new.tolist(), values.tolist(), strict=True):
            verts[v][layer] = x
        return
    me = writer.mesh
    attr = me.attributes.get(name)
    n = len(me.vertices)
    if attr is not None and (attr.domain != "POINT" or attr.data_type != "FLOAT"):
        me.attributes.remove(attr)
        attr = None
    arr = np.zeros(n, dtype=np.float32)
    if attr is None:
        attr = me.attributes.new(name, "FLOAT", "POINT")
    else:
        attr.data.foreach_get("value", arr)
        arr[gone] = 0.0
    arr[new] = values
    me.attributes[name].data.foreach_set("value", arr)
