"""bpy <-> numpy, in bulk only, and the per-mesh topology cache.

Every read and write here is one ``foreach_get`` / ``foreach_set`` into a numpy array of the
exact dtype the attribute stores (float32 positions, int32 indices), never a per-element loop
over the whole mesh (the Edit Mode writers loop over a wound's region: BMesh has no bulk API).
``topology`` keeps one ``meshtag.Topology`` per mesh and checks it against the mesh on every
lookup; in Edit Mode a cached topology is trusted while Blender reports no geometry update of
the mesh, and otherwise spot-checked on what a tag read. Why each of these is exact, and what
it costs: ``docs/addon.md``, "Topology cache", "Edit Mode trust" and "Spot checks".
"""

from __future__ import annotations

import itertools
import operator
from collections import deque
from dataclasses import dataclass, field

import bpy
import numpy as np

# meshtag is imported lazily: registering the add-on (menus, panels) must work and say what is
# missing even when the wheel is not installed.


@dataclass
class MeshData:
    """One mesh's arrays, as the core saw them, and its ``meshtag.Topology``."""

    positions: np.ndarray  # float32 (N, 3)
    offsets: np.ndarray  # int32 (F + 1,)
    corner_vert: np.ndarray  # int32 (C,)
    topology: object
    builds: int = 1
    # the last tags made on ``topology``, by their arguments (``wound._tag``)
    tags: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def num_faces(self) -> int:
        return len(self.offsets) - 1

    @property
    def num_vertices(self) -> int:
        return len(self.positions)


_CACHE: dict[int, MeshData] = {}
_STATS = {
    "builds": 0,
    "hits": 0,
    "trusted": 0,
    "spot_checked": 0,
    "spot_check_failed": 0,
    "tags_reused": 0,
    "retuned": 0,  # sidebar changes that rewrote the look alone (``wound._retune``)
}
# mesh key -> the cached MeshData the edit BMesh is known to equal (no geometry update since)
_TRUSTED: dict[int, MeshData] = {}


# mesh key -> the Python wrapper of its edit BMesh, kept alive on purpose: while a wrapper
# exists, BMesh keeps one pointer slot per element for the element wrappers (a custom data
# layer); freeing the wrapper removes those layers and the next access adds them again, each
# time reallocating every vertex, face and corner block (~10 ms at 100k faces). Blender
# invalidates the wrapper itself when the edit BMesh goes (leaving Edit Mode, undo).
_BMESH: dict[int, object] = {}


def clear_cache() -> None:
    """Forget every cached topology (on unregister, file load, undo and redo).

    Also removes the depsgraph handlers; the next Edit Mode lookup installs them again."""
    _CACHE.clear()
    _TRUSTED.clear()
    _BMESH.clear()
    _uninstall()


def cached(mesh) -> MeshData | None:
    """The cached ``MeshData`` of ``mesh``, unchecked (None if there is none)."""
    return _CACHE.get(mesh.session_uid)


def edit_bmesh(mesh):
    """``bmesh.from_edit_mesh(mesh)``, with the wrapper kept alive (see ``_BMESH``)."""
    import bmesh

    bm = bmesh.from_edit_mesh(mesh)  # the existing wrapper while one is alive
    _BMESH[mesh.session_uid] = bm
    return bm


def cache_stats() -> dict[str, int]:
    """How often ``topology`` built a new ``Topology`` or reused the cached one, an Edit Mode
    lookup trusted it, and a spot check passed or failed."""
    return dict(_STATS)


def count(name: str) -> None:
    _STATS[name] += 1


def read_positions(mesh) -> np.ndarray:
    n = len(mesh.vertices)
    pos = np.empty(n * 3, dtype=np.float32)
    if n and mesh.is_editmode:  # attributes resolve to the edit BMesh: read the synced mesh
        mesh.vertices.foreach_get("co", pos)
    elif n:
        mesh.attributes["position"].data.foreach_get("vector", pos)
    return pos.reshape(n, 3)


def read_corner_vert(mesh) -> np.ndarray:
    c = len(mesh.loops)
    cv = np.empty(c, dtype=np.int32)
    if c and mesh.is_editmode:
        mesh.loops.foreach_get("vertex_index", cv)
    elif c:
        mesh.attributes[".corner_vert"].data.foreach_get("value", cv)
    return cv


def read_offsets(mesh) -> np.ndarray:
    f, c = len(mesh.polygons), len(mesh.loops)
    if c == 3 * f:  # every face has >= 3 corners, so all are triangles
        return np.arange(0, c + 1, 3, dtype=np.int32)
    off = np.empty(f + 1, dtype=np.int32)
    if f:
        mesh.polygons.foreach_get("loop_start", off[:-1])
    off[-1] = c
    return off


def topology(mesh, key: int | None = None) -> MeshData:
    """The cached ``MeshData`` of ``mesh``, rebuilt if the mesh changed. Raises ``MeshError``.

    ``key``: the cache slot (default ``mesh.session_uid``; a temporary copy passes its
    original's)."""
    import meshtag

    key = mesh.session_uid if key is None else key
    pos = read_positions(mesh)
    cv = read_corner_vert(mesh)
    nf = len(mesh.polygons)
    hit = _CACHE.get(key)
    if (
        hit is not None
        and hit.num_faces == nf
        and np.array_equal(hit.corner_vert, cv)
        and np.array_equal(hit.positions, pos)
    ):
        _STATS["hits"] += 1
        return hit
    off = read_offsets(mesh)
    topo = meshtag.Topology(pos, off, cv)
    _STATS["builds"] += 1
    data = MeshData(pos, off, cv, topo, builds=(hit.builds + 1) if hit else 1)
    _CACHE[key] = data
    return data


# Edit Mode: the mesh's own arrays are stale there, and syncing them
# (``Object.update_from_editmode``) then reading them item by item costs 50 ms at 100k faces
# and ~0.7 s at 1M. The evaluated object's ``to_mesh()`` converts the edit BMesh once per
# change (Blender keeps the result until the next edit) and its attributes read in bulk. That is
# the edit BMesh as it is only while no modifier is shown in Edit Mode (the add-on's own
# Displace is not); otherwise the slow, exact path is taken. Either read is skipped while the
# mesh is trusted (docs/addon.md, "Edit Mode trust").


def _edit_cage_is_plain(obj) -> bool:
    return not any(m.show_viewport and m.show_in_editmode for m in obj.modifiers)


@bpy.app.handlers.persistent
def _on_depsgraph_update(_scene, depsgraph):
    """Stop trusting every mesh Blender reports a geometry update for."""
    if not _TRUSTED:
        return
    for update in depsgraph.updates:
        if not update.is_updated_geometry:
            continue
        idb = update.id
        idb = getattr(idb, "original", None) or idb
        if isinstance(idb, bpy.types.Object):
            idb = idb.data
        if isinstance(idb, bpy.types.Mesh):
            _TRUSTED.pop(idb.session_uid, None)


@bpy.app.handlers.persistent
def _on_frame_change(*_args):
    _TRUSTED.clear()  # a frame change evaluates pending updates too: trust nothing


_HANDLERS = (
    ("depsgraph_update_post", _on_depsgraph_update),
    ("frame_change_post", _on_frame_change),
)


def _install() -> None:
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn not in handlers:
            handlers.append(fn)


def _uninstall() -> None:
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        while fn in handlers:
            handlers.remove(fn)


def edit_counts(mesh) -> tuple[int, int]:
    """The edit BMesh's vertex and face counts (O(1))."""
    bm = edit_bmesh(mesh)
    return len(bm.verts), len(bm.faces)


_edit_counts = edit_counts


def trust(obj, md: MeshData) -> None:
    """End of an Edit Mode write: flush the write's own depsgraph update, then trust ``md``.

    ``md`` must come from ``edit_topology`` in the same call, with only the add-on's own
    writes (which change no geometry) since."""
    bpy.context.evaluated_depsgraph_get()
    key = obj.data.session_uid
    if _CACHE.get(key) is md:
        _TRUSTED[key] = md


def _trusted(obj):
    """``(md, depsgraph)``: the trusted ``MeshData`` of ``obj``'s edit mesh (``None`` if the
    trust is gone: then it is dropped), after flushing pending updates to the handler."""
    me = obj.data
    key = me.session_uid
    _install()
    depsgraph = bpy.context.evaluated_depsgraph_get()  # pending updates reach the handler
    md = _TRUSTED.get(key)
    if (
        md is not None
        and _CACHE.get(key) is md
        and _edit_counts(me) == (md.num_vertices, md.num_faces)
    ):
        _STATS["trusted"] += 1
        return md, depsgraph
    _TRUSTED.pop(key, None)
    return None, depsgraph


def _read_edit(obj, depsgraph) -> MeshData:
    """``topology`` of the edit BMesh, read whole; trusted from then on."""
    me = obj.data
    key = me.session_uid
    md = None
    if _edit_cage_is_plain(obj):
        ev = obj.evaluated_get(depsgraph)
        tmp = ev.to_mesh()
        try:
            md = topology(tmp, key=key)
        finally:
            ev.to_mesh_clear()
        if _edit_counts(me) != (md.num_vertices, md.num_faces):
            md = None  # the BMesh was changed without an update: the evaluated copy is stale
    if md is None:
        obj.update_from_editmode()  # the BMesh itself, converted
        md = topology(me)
    _TRUSTED[key] = md
    return md


def edit_topology(obj) -> MeshData:
    """``topology`` of an object in Edit Mode, read from the edit BMesh as it is now."""
    md, depsgraph = _trusted(obj)
    return md if md is not None else _read_edit(obj, depsgraph)


def edit_topology_cached(obj) -> tuple[MeshData, bool]:
    """``(md, exact)`` for an object in Edit Mode, reading the whole edit mesh only if needed.

    ``exact``: ``md`` is known to equal the edit BMesh (trusted, or read just now). Otherwise
    ``md`` is the cached topology, with the BMesh's vertex and face counts but possibly out of
    date: the caller tags with it and then ``spot_check``s what the tag read ("Spot checks"
    in docs/addon.md), falling back to ``edit_topology`` if that fails."""
    md, depsgraph = _trusted(obj)
    if md is not None:
        return md, True
    md = _CACHE.get(obj.data.session_uid)
    if md is not None and _edit_counts(obj.data) == (md.num_vertices, md.num_faces):
        return md, False
    return _read_edit(obj, depsgraph), True


def spot_check(obj, md: MeshData, fans, fan_sizes, faces, points) -> bool:
    """Whether the edit BMesh agrees with ``md`` on ``fans`` (``fan_sizes`` faces round each,
    and ``faces`` holds all of them), ``faces`` (their vertex lists, in order) and ``points``
    (positions, exactly): what a tag read (``meshtag.Tag.support``).

    O(len of the arguments), a Python loop over BMesh elements (~4 us per face): for a wound,
    a few milliseconds, against ~15 ms (100k faces) to ~0.2 s (1M) for converting the whole
    edit mesh."""
    bm = edit_bmesh(obj.data)
    if (len(bm.verts), len(bm.faces)) != (md.num_vertices, md.num_faces):
        return False
    bv, bf = bm.verts, bm.faces
    bv.ensure_lookup_table()  # O(1) while no element was added or removed
    bf.ensure_lookup_table()
    bv.index_update()  # O(1) unless an edit left the indices dirty
    points = np.asarray(points, dtype=np.int64)
    got = np.array([bv[v].co[:] for v in points.tolist()], dtype=np.float32).reshape(-1, 3)
    if not np.array_equal(got, md.positions[points]):
        return False
    faces = np.asarray(faces, dtype=np.int64)
    lists = [[v.index for v in bf[f].verts] for f in faces.tolist()]
    sizes = np.fromiter(map(len, lists), np.int64, len(lists))
    if not np.array_equal(sizes, face_sizes(md, faces)):
        return False
    flat = np.fromiter(itertools.chain.from_iterable(lists), np.int64)
    if not np.array_equal(flat, md.corner_vert[face_corners(md, faces)]):
        return False
    # Each cached face round a fan vertex is in ``faces``, now known to hold that vertex in
    # the BMesh too; the same number of faces round it leaves no room for another.
    fans = np.asarray(fans, dtype=np.int64)
    sizes = np.fromiter((len(bv[v].link_faces) for v in fans.tolist()), np.int64, len(fans))
    return bool(np.array_equal(sizes, np.asarray(fan_sizes, dtype=np.int64)))


# ---------------------------------------------------------------------------------------------
# Whole-mesh arrays for the batch (Object Mode): the same bulk readers, plus face areas and
# normals computed with numpy (``MeshPolygon.area`` / ``.normal`` go through RNA one face at a
# time).


class MeshArrays:
    """A mesh's positions (float32 (N, 3)), face offsets (int32 (F + 1,)), corner -> vertex
    (int32 (C,)) and corner -> face lists, read in bulk; face areas and unit normals (a fan of
    triangles per face) computed on first use."""

    def __init__(self, mesh):
        self.positions = read_positions(mesh)
        self.offsets = read_offsets(mesh)
        self.corner_vert = read_corner_vert(mesh)
        self.face_count, self.vertex_count = len(self.offsets) - 1, len(self.positions)
        sizes = np.diff(self.offsets)
        self.corner_face = np.repeat(np.arange(self.face_count, dtype=np.int32), sizes)
        self._area = self._normal = None

    def _fan(self) -> None:
        if len(self.corner_vert) == 3 * self.face_count:  # all triangles
            t = self.positions[self.corner_vert].reshape(-1, 3, 3)
            vec = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]).astype(np.float64)
        else:
            start = self.offsets[:-1]
            p = self.positions.astype(np.float64)[self.corner_vert]
            first = p[start[self.corner_face]]
            nxt = np.arange(1, len(p) + 1)
            nxt[self.offsets[1:] - 1] = start
            cross = np.cross(p - first, p[nxt] - first)
            vec = np.zeros((self.face_count, 3))
            for k in range(3):
                vec[:, k] = np.bincount(self.corner_face, cross[:, k], self.face_count)
        length = np.linalg.norm(vec, axis=1)
        self._area = 0.5 * length
        self._normal = vec / np.where(length > 0, length, 1.0)[:, None]

    @property
    def area(self) -> np.ndarray:
        if self._area is None:
            self._fan()
        return self._area

    @property
    def normal(self) -> np.ndarray:
        if self._normal is None:
            self._fan()
        return self._normal

    def face_vertices(self, faces_mask: np.ndarray) -> np.ndarray:
        """Sorted vertices of the faces where ``faces_mask`` is set."""
        return np.unique(self.corner_vert[faces_mask[self.corner_face]])

    def faces_within(self, vertex_mask: np.ndarray) -> np.ndarray:
        """Per face: all its vertices are set in ``vertex_mask``."""
        if self.face_count == 0:
            return np.zeros(0, bool)
        return np.logical_and.reduceat(vertex_mask[self.corner_vert], self.offsets[:-1])


# ---------------------------------------------------------------------------------------------
# Region helpers: O(size of the region), numpy only.


def not_in(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The elements of ``a`` not in ``b`` (sorted), in ``a``'s order: ``np.setdiff1d(a, b,
    assume_unique=True)`` for a sorted ``b``, by binary search instead of a sort of both
    (a level change makes some fifty of these)."""
    a = np.asarray(a)
    if len(b) == 0 or len(a) == 0:
        return a.copy()
    at = np.searchsorted(b, a)
    at[at == len(b)] = 0
    return a[b[at] != a]


def face_corners(md: MeshData, faces: np.ndarray) -> np.ndarray:
    """Corner indices of ``faces``, face after face (int64)."""
    faces = np.asarray(faces, dtype=np.int64)
    starts = md.offsets[faces].astype(np.int64)
    sizes = md.offsets[faces + 1].astype(np.int64) - starts
    if len(faces) == 0:
        return np.empty(0, dtype=np.int64)
    first = np.repeat(starts - np.concatenate(([0], np.cumsum(sizes)[:-1])), sizes)
    return first + np.arange(int(sizes.sum()), dtype=np.int64)


def face_sizes(md: MeshData, faces: np.ndarray) -> np.ndarray:
    faces = np.asarray(faces, dtype=np.int64)
    return (md.offsets[faces + 1] - md.offsets[faces]).astype(np.int64)


def vertices_of_faces(md: MeshData, faces: np.ndarray) -> np.ndarray:
    """Sorted unique vertex indices of ``faces`` (int64)."""
    return np.unique(md.corner_vert[face_corners(md, faces)]).astype(np.int64)


def vertices_by_level(md: MeshData, faces: np.ndarray, levels: np.ndarray, count: int) -> list:
    """Per level ``0..count - 1``: the sorted unique vertex indices (int64) of the ``faces``
    whose ``levels`` entry is that level; one sort for all levels instead of one per level."""
    faces = np.asarray(faces, dtype=np.int64)
    corners = face_corners(md, faces)
    corner_level = np.repeat(np.asarray(levels, dtype=np.int64), face_sizes(md, faces))
    keep = (corner_level >= 0) & (corner_level < count)
    n = np.int64(md.num_vertices)
    keys = np.unique(corner_level[keep] * n + md.corner_vert[corners[keep]].astype(np.int64))
    bounds = np.searchsorted(keys, np.arange(count + 1, dtype=np.int64) * n)
    return [keys[bounds[i] : bounds[i + 1]] - i * n for i in range(count)]


def rim_vertices(md: MeshData, faces: np.ndarray) -> np.ndarray:
    """Vertices on the boundary of the face set: ends of edges used by exactly one of them."""
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) == 0:
        return np.empty(0, dtype=np.int64)
    corners = face_corners(md, faces)
    sizes = face_sizes(md, faces)
    a = md.corner_vert[corners].astype(np.int64)
    # next corner within the same face: shift by one, wrapping at each face's end
    nxt = np.arange(1, len(corners) + 1, dtype=np.int64)
    ends = np.cumsum(sizes) - 1
    nxt[ends] = ends - sizes + 1
    b = a[nxt]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * (np.int64(md.num_vertices) + 1) + hi
    uniq, counts = np.unique(key, return_counts=True)
    once = uniq[counts == 1]
    n1 = np.int64(md.num_vertices) + 1
    return np.unique(np.concatenate((once // n1, once % n1)))


# ---------------------------------------------------------------------------------------------
# Attribute reads and writes (whole domain, one call each).


def read_face_int(mesh, name: str) -> np.ndarray | None:
    """An INT face attribute as int32 (F,), or None if the mesh has none by that name."""
    attr = mesh.attributes.get(name)
    if attr is None or attr.domain != "FACE" or attr.data_type != "INT":
        return None
    out = np.empty(len(mesh.polygons), dtype=np.int32)
    if len(out):
        attr.data.foreach_get("value", out)
    return out


def read_face_vectors(mesh, name: str, dtype=np.float64) -> np.ndarray:
    """A polygon property of three floats (``"center"``, ``"normal"``) as ``dtype`` (F, 3)."""
    out = np.empty(len(mesh.polygons) * 3, dtype=dtype)
    if len(out):
        mesh.polygons.foreach_get(name, out)
    return out.reshape(-1, 3)


def read_face_areas(mesh, dtype=np.float64) -> np.ndarray:
    """Each polygon's area, as Blender computes it, as ``dtype`` (F,)."""
    out = np.empty(len(mesh.polygons), dtype=dtype)
    if len(out):
        mesh.polygons.foreach_get("area", out)
    return out


def write_face_int(mesh, name: str, values: np.ndarray) -> None:
    attr = mesh.attributes.get(name)
    if attr is None:
        attr = mesh.attributes.new(name, "INT", "FACE")
    attr.data.foreach_set("value", np.ascontiguousarray(values, dtype=np.int32))


def read_material_index(mesh) -> np.ndarray:
    out = read_face_int(mesh, "material_index")
    if out is None:
        out = np.zeros(len(mesh.polygons), dtype=np.int32)
    return out


def write_material_index(mesh, values: np.ndarray) -> None:
    write_face_int(mesh, "material_index", values)


def write_uv(mesh, name: str, corners: np.ndarray, uv: np.ndarray) -> None:
    """Write the UV map ``name``: ``uv`` at ``corners``, (0, 0) on every other corner."""
    full = np.zeros((len(mesh.loops), 2), dtype=np.float32)
    full[corners] = uv
    mesh.attributes[name].data.foreach_set("vector", full.ravel())


def read_uv(mesh, name: str) -> np.ndarray:
    out = np.empty(len(mesh.loops) * 2, dtype=np.float32)
    mesh.attributes[name].data.foreach_get("vector", out)
    return out.reshape(-1, 2)


def set_group(vg, old: np.ndarray, new: np.ndarray, weights: np.ndarray | None = None) -> None:
    """Make vertex group ``vg`` hold exactly ``new`` (sorted int64), given it held ``old``.

    One ``remove`` for the vertices that leave, one ``add`` per distinct weight (a level group
    has one weight, the depth group one per level), so the cost is O(|old| + |new|). Indices
    must be in range: ``VertexGroup.remove`` does not check them. A level group (no
    ``weights``: all 1.0) that keeps its members is left as it is (a level change rewrites only
    the levels that move).
    """
    if weights is None and len(old) == len(new) and np.array_equal(old, new):
        return
    gone = not_in(old, new)
    if len(gone):
        vg.remove(gone.tolist())
    if len(new) == 0:
        return
    if weights is None:
        vg.add(new.tolist(), 1.0, "REPLACE")
        return
    values, inverse = np.unique(weights, return_inverse=True)
    order = np.argsort(inverse, kind="stable")
    bounds = np.searchsorted(inverse[order], np.arange(len(values) + 1))
    for k, w in enumerate(values.tolist()):
        vg.add(new[order[bounds[k] : bounds[k + 1]]].tolist(), w, "REPLACE")


def group_members(obj, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(vertex indices, weights) of a vertex group. O(n) per-vertex reads (Blender has no bulk
    read of vertex group weights): the tests, and the batch's ``--within`` once per job."""
    vg = obj.vertex_groups[name]
    idx, w = [], []
    gi = vg.index
    for v in obj.data.vertices:
        for g in v.groups:
            if g.group == gi:
                idx.append(v.index)
                w.append(g.weight)
    return np.array(idx, dtype=np.int64), np.array(w, dtype=np.float32)


# ---------------------------------------------------------------------------------------------
# Writers: the same edits, on the Mesh (Object Mode, whole-domain bulk calls) or on the edit
# BMesh (Edit Mode: BMesh has no bulk API, so these loop in Python over the region only --
# the faces and vertices a wound covers now or covered before -- never over the whole mesh,
# except once when a wound's level layer is created).


class MeshWriter:
    """Object Mode: one ``foreach_get``/``foreach_set`` per attribute, ``vg.add`` per weight."""

    def __init__(self, obj):
        self.obj = obj
        self.mesh = obj.data
        self._mat = None
        self._ints: dict[str, np.ndarray | None] = {}

    def set_group(self, vg, old, new, weights=None):
        set_group(vg, old, new, weights)

    def ensure_face_layers(self, fills: dict) -> None:
        """Nothing to do: a missing INT face attribute is written whole when first set."""

    def _face_array(self, name):
        if name not in self._ints:
            self._ints[name] = read_face_int(self.mesh, name)
        return self._ints[name]

    def face_ints(self, name, faces):
        """An INT face attribute at ``faces`` (int32), or None if there is none by that name."""
        arr = self._face_array(name)
        return None if arr is None else arr[faces]

    def set_face_ints(self, name, faces, values, fill=-1):
        """Set an INT face attribute at ``faces`` (created, ``fill`` elsewhere, if missing)."""
        arr = self._face_array(name)
        if arr is None:
            arr = np.full(len(self.mesh.polygons), fill, dtype=np.int32)
        elif not len(faces):
            return
        arr[faces] = values
        write_face_int(self.mesh, name, arr)
        self._ints[name] = arr

    def set_face_levels(self, name, face_level, prev_faces, faces, levels, shown=None):
        """``shown``: the levels the attribute holds now, if known (nothing is written when
        they are the same)."""
        same = shown is not None and np.array_equal(shown, face_level)
        if not same or name not in self.mesh.attributes:
            write_face_int(self.mesh, name, face_level)
        self._ints[name] = np.asarray(face_level, dtype=np.int32)

    def set_seed(self, name, old_seed, seed, stamp):
        mark = np.zeros(len(self.mesh.polygons), dtype=np.int32)
        mark[seed] = stamp
        write_face_int(self.mesh, name, mark)
        self._ints[name] = mark

    def set_uv(self, name, md, prev_faces, faces, corners, uv):
        write_uv(self.mesh, name, corners, uv)

    def get_material(self, faces):
        if self._mat is None:
            self._mat = read_material_index(self.mesh)
        return self._mat[faces]

    def set_material(self, faces, values):
        mat = self._mat if self._mat is not None else read_material_index(self.mesh)
        mat[faces] = values
        write_material_index(self.mesh, mat)
        self._mat = mat

    def finish(self):
        self.mesh.update()


class EditMeshWriter:
    """Edit Mode: writes into the edit BMesh, so no mode switch is needed.

    ``md``: the ``MeshData`` the write was planned on (from ``edit_topology`` in this call);
    ``finish`` trusts it again once the write's own depsgraph update is flushed."""

    def __init__(self, obj, md: MeshData | None = None):
        import bmesh

        self.bmesh = bmesh
        self.obj = obj
        self.mesh = obj.data
        self.md = md
        self.bm = edit_bmesh(obj.data)
        # O(1) when the tables are current (no element added or removed since the last call)
        self.bm.verts.ensure_lookup_table()
        self.bm.faces.ensure_lookup_table()
        self.deform = self.bm.verts.layers.deform.verify()

    def set_group(self, vg, old, new, weights=None):
        gi = vg.index
        verts, dl = self.bm.verts, self.deform
        for v in not_in(old, new).tolist():
            dv = verts[v][dl]
            if gi in dv:
                del dv[gi]
        if weights is None:
            for v in new.tolist():
                verts[v][dl][gi] = 1.0
        else:
            for v, w in zip(new.tolist(), weights.tolist(), strict=True):
                verts[v][dl][gi] = w

    def ensure_face_layers(self, fills: dict) -> None:
        """Create the INT face layers ``fills`` names that are missing, each set to its fill
        value everywhere. A new BMesh layer starts at 0 and BMesh has no bulk write: one
        per-element pass over the whole mesh (``map`` over the faces, no Python loop body)
        for the first layer of each non-zero fill value, the others of that value copied
        from it in C (``BMLayerItem.copy_from``), once per wound. At 124k faces, load 4.4:
        23 ms for the pass against 33 for a ``for`` loop, 6.5 ms for a copy."""
        layers = self.bm.faces.layers.int
        new = [(layers.new(name), v) for name, v in fills.items() if layers.get(name) is None]
        filled = {}
        for layer, v in new:
            if v == 0:
                continue
            if v in filled:
                layer.copy_from(filled[v])
                continue
            faces = self.bm.faces
            deque(map(operator.setitem, faces, itertools.repeat(layer, len(faces)),
                      itertools.repeat(v)), maxlen=0)  # fmt: skip
            filled[v] = layer

    def face_ints(self, name, faces):
        layer = self.bm.faces.layers.int.get(name)
        if layer is None:
            return None
        bfaces = self.bm.faces
        return np.array([bfaces[f][layer] for f in np.asarray(faces).tolist()], dtype=np.int32)

    def set_face_ints(self, name, faces, values, fill=-1):
        layers = self.bm.faces.layers.int
        if layers.get(name) is None:
            self.ensure_face_layers({name: fill})
        layer = layers.get(name)
        bfaces = self.bm.faces
        for f, v in zip(np.asarray(faces).tolist(), np.asarray(values).tolist(), strict=True):
            bfaces[f][layer] = v

    def set_face_levels(self, name, face_level, prev_faces, faces, levels, shown=None):
        """``shown``: the levels (F,) the layer holds now, if known: only the faces whose
        level differs are written."""
        self.ensure_face_layers({name: -1})
        layer = self.bm.faces.layers.int.get(name)
        bfaces = self.bm.faces
        leaving = np.setdiff1d(prev_faces, faces)
        for f in leaving.tolist():
            bfaces[f][layer] = -1
        if shown is not None:
            differs = shown[faces] != levels
            faces, levels = faces[differs], levels[differs]
        for f, lvl in zip(faces.tolist(), levels.tolist(), strict=True):
            bfaces[f][layer] = lvl

    def set_seed(self, name, old_seed, seed, stamp):
        self.ensure_face_layers({name: 0})
        layer = self.bm.faces.layers.int.get(name)
        if old_seed is not None:
            self.bm.faces[old_seed][layer] = 0
        self.bm.faces[seed][layer] = stamp

    def set_uv(self, name, md, prev_faces, faces, corners, uv):
        layers = self.bm.loops.layers.uv
        layer = layers.get(name)
        if layer is None:
            layer = layers.new(name)
        bfaces = self.bm.faces
        # corners of faces that leave the wound go back to (0, 0); the others are overwritten
        for f in np.setdiff1d(prev_faces, faces).tolist():
            for loop in bfaces[f].loops:
                loop[layer].uv = (0.0, 0.0)
        # ``corners`` run face after face in BMesh loop order (from the face's first loop), so
        # the k-th loop visited is the k-th row of ``uv``
        loops = [loop for f in faces.tolist() for loop in bfaces[f].loops]
        for loop, value in zip(loops, uv.tolist(), strict=True):
            loop[layer].uv = value

    def get_material(self, faces):
        bfaces = self.bm.faces
        return np.array([bfaces[f].material_index for f in faces.tolist()], dtype=np.int32)

    def set_material(self, faces, values):
        bfaces = self.bm.faces
        for f, m in zip(faces.tolist(), values.tolist(), strict=True):
            bfaces[f].material_index = m

    def finish(self):
        # Only custom data, deform weights and material indices changed: no loop triangles
        # to recompute (topology and positions are as they were), nothing destructive.
        self.bmesh.update_edit_mesh(self.mesh, loop_triangles=False, destructive=False)
        if self.md is not None:
            trust(self.obj, self.md)
