"""The generated head (``blend_fixtures/make_head.py``, ``blend_fixtures/head.blend``).

The generator's arrays are checked directly (size, topology, the facial regions and their
anatomical order), then the committed .blend is checked to hold exactly those arrays, and the
core tags a few seeds on it.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from conftest import FIXTURES, bpy_free, mesh_arrays, open_fixture


def _load(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


make_head = _load("make_head", FIXTURES / "make_head.py")
skin = bpy_free("skin")  # the add-on's depth table, through the one loader


@pytest.fixture(scope="module")
def head():
    return make_head.make_head()


def centroids(h):
    counts = np.diff(h.face_offsets)
    sums = np.add.reduceat(h.positions[h.face_vertices], h.face_offsets[:-1], axis=0)
    return sums / counts[:, None]


def normals(h):
    """Unit face normals (Newell's method), outward for counter-clockwise faces."""
    p = h.positions[h.face_vertices]
    nxt = np.arange(len(h.face_vertices)) + 1
    ends = h.face_offsets[1:] - 1
    nxt[ends] = h.face_offsets[:-1]
    q = h.positions[h.face_vertices[nxt]]
    cr = np.cross(p, q)
    n = np.add.reduceat(cr, h.face_offsets[:-1], axis=0)
    return n / np.linalg.norm(n, axis=1)[:, None]


def directed_edges(h):
    nxt = np.arange(len(h.face_vertices)) + 1
    nxt[h.face_offsets[1:] - 1] = h.face_offsets[:-1]
    return np.stack([h.face_vertices, h.face_vertices[nxt]], axis=1)


def part(h, name):
    return h.part == make_head.PARTS.index(name)


def test_regions_are_the_add_ons():
    assert list(make_head.REGION_IDS) == list(skin.REGIONS)


def test_size_and_orientation(head):
    pos = head.positions
    c = centroids(head)
    chin = c[head.truth_region == skin_index("chin")]
    crown = pos[:, 2].max()
    menton = chin[:, 2].min()
    assert 0.21 <= crown - menton <= 0.25, crown - menton  # vertex to chin
    f = head.face_offsets
    head_skin = ~part(head, "ear") & ~part(head, "neck")
    corners = np.repeat(head_skin, np.diff(f))
    vs = np.unique(head.face_vertices[corners])
    width = np.ptp(pos[vs, 0])
    assert 0.14 <= width <= 0.16, width  # head breadth, ears excluded
    above_nose = np.repeat(head_skin & (c[:, 2] > 0.13), np.diff(f))
    vs = np.unique(head.face_vertices[above_nose])
    depth = np.ptp(pos[vs, 1])
    assert 0.18 <= depth <= 0.21, depth  # glabella to the back of the head
    # the face looks along -Y, +Z up: the nose tip is the frontmost point, the crown on top
    tip = c[head.truth_region == skin_index("nose_tip")]
    assert tip[:, 1].min() == pytest.approx(pos[:, 1].min(), abs=2e-3)
    assert abs(pos[np.argmax(pos[:, 2]), 0]) < 0.02
    # left-right symmetric to a voxel
    assert abs(pos[:, 0].min() + pos[:, 0].max()) < 2e-3


def skin_index(name):
    return list(skin.REGIONS).index(name)


def test_face_count_and_shape(head):
    sizes = np.diff(head.face_offsets)
    assert 30_000 <= len(sizes) <= 80_000
    assert np.all((sizes == 3) | (sizes == 4))
    assert np.mean(sizes == 4) > 0.95
    # even sizes: edge lengths of the skin within a factor of a few of the median
    e = directed_edges(head)
    length = np.linalg.norm(head.positions[e[:, 0]] - head.positions[e[:, 1]], axis=1)
    med = np.median(length)
    assert 0.0012 < med < 0.0025, med
    assert np.quantile(length, 0.01) > 0.3 * med
    assert np.quantile(length, 0.99) < 2.2 * med


def test_closed_but_the_neck_cut(head):
    e = directed_edges(head)
    # consistently oriented: every directed edge once
    assert len(np.unique(e, axis=0)) == len(e)
    key = np.sort(e, axis=1)
    uniq, counts = np.unique(key, axis=0, return_counts=True)
    assert set(counts.tolist()) == {1, 2}
    boundary = uniq[counts == 1]
    # one loop: every boundary vertex has two boundary edges, and walking visits them all
    deg = np.bincount(boundary.ravel())
    verts = np.flatnonzero(deg)
    assert np.all(deg[verts] == 2)
    nbrs = {}
    for a, b in boundary:
        nbrs.setdefault(a, []).append(b)
        nbrs.setdefault(b, []).append(a)
    start = int(verts[0])
    prev, cur, seen = -1, start, 1
    while True:
        nxt = nbrs[cur][0] if nbrs[cur][0] != prev else nbrs[cur][1]
        prev, cur = cur, nxt
        if cur == start:
            break
        seen += 1
    assert seen == len(verts)
    # the loop is the neck's cut: flat, at the bottom, round the neck
    z = head.positions[verts, 2]
    assert np.all(z == make_head.NECK_CUT)
    assert head.positions[:, 2].min() == make_head.NECK_CUT
    ring = head.positions[verts]
    assert 0.09 < np.ptp(ring[:, 0]) < 0.14
    # vertex manifold: each vertex's faces form one fan (edges round it one cycle)
    assert _vertex_fans_ok(head)


def _vertex_fans_ok(h):
    """Each vertex's faces form one fan: a cycle round an inner vertex, one open fan on the cut.

    The corner at v in face (u -> v -> w) is followed by the corner at v in the face across the
    edge v -> w (the face holding the edge w -> v).
    """
    fv = h.face_vertices
    prv = np.arange(len(fv)) - 1
    prv[h.face_offsets[:-1]] = h.face_offsets[1:] - 1
    nxt = np.arange(len(fv)) + 1
    nxt[h.face_offsets[1:] - 1] = h.face_offsets[:-1]
    corner_of = {
        (a, b): c for c, (a, b) in enumerate(zip(fv[prv].tolist(), fv.tolist(), strict=True))
    }
    follow = [corner_of.get((w, v), -1) for v, w in zip(fv.tolist(), fv[nxt].tolist(), strict=True)]
    has_pred = np.zeros(len(fv), bool)
    has_pred[[c for c in follow if c >= 0]] = True
    corners = np.bincount(fv, minlength=len(h.positions))
    fan_starts = np.bincount(fv[~has_pred], minlength=len(h.positions))
    first = {}
    for c, v in enumerate(fv.tolist()):
        if not has_pred[c]:
            first[v] = c  # an open fan starts here
        else:
            first.setdefault(v, c)
    walked = np.zeros(len(h.positions), np.int64)
    for v, c0 in first.items():
        c, n = c0, 0
        while True:
            n += 1
            c = follow[c]
            if c in (-1, c0):
                break
        walked[v] = n
    used = corners > 0
    return bool(np.all(walked[used] == corners[used]) and np.all(fan_starts <= 1))


def test_parts(head):
    # two closed eyeballs plus the skin; the eyeballs are no skin
    eye = part(head, "eyeball")
    assert np.all(head.truth_skin[eye] == 0)
    assert np.all(head.material_index[eye] >= 1) and np.all(head.material_index[~eye] == 0)
    assert np.all((head.truth_skin == 1) == (head.truth_region >= 0))
    assert np.all(head.truth_region >= -1) and np.all(head.truth_region < len(skin.REGIONS))
    for name in ("scalp", "ear", "neck", "eye_hidden", "mouth"):
        assert part(head, name).any(), name
        assert np.all(head.truth_skin[part(head, name)] == 0), name
    c = centroids(head)
    # ears on the sides, beside the eyes' height; the neck below the chin
    ears = c[part(head, "ear")]
    assert np.all(np.abs(ears[:, 0]) > 0.06)
    assert 0.06 < np.median(ears[:, 2]) < 0.13
    assert np.median(c[part(head, "neck"), 2]) < 0.04
    # the hidden skin behind the eyeballs is inside them
    hid = c[part(head, "eye_hidden")]
    ec = np.array(make_head.EYE_CENTRE)
    r = np.linalg.norm(np.abs(hid) * [1, 0, 0] + hid * [0, 1, 1] - ec, axis=1)
    assert np.all(r < make_head.EYE_RADIUS)


def test_regions_in_anatomical_order(head):
    c = centroids(head)
    n = normals(head)
    at = {}
    for name in skin.REGIONS:
        sel = head.truth_region == skin_index(name)
        assert sel.sum() >= 60, name  # every region present, with room for a wound
        at[name] = (np.median(c[sel], axis=0), np.median(np.abs(c[sel, 0])))
        # on the front: in front of the ears, facing forward on average
        assert at[name][0][1] < -0.02, name
        assert n[sel, 1].mean() < -0.2, name
        # both sides, about equally
        left, right = (c[sel, 0] < 0).sum(), (c[sel, 0] > 0).sum()
        assert 0.8 < left / right < 1.25, name
    z = {k: v[0][2] for k, v in at.items()}
    ax = {k: v[1] for k, v in at.items()}
    y = {k: v[0][1] for k, v in at.items()}
    # top to bottom
    assert z["forehead"] > z["eyelid"] > z["nose_tip"] > z["upper_lip"] > z["lower_lip"]
    assert z["lower_lip"] > z["chin"]
    assert z["forehead"] > z["nose"] > z["nose_tip"]
    assert z["eyelid"] > z["cheek"] > z["jaw"]
    assert z["temple"] > z["cheek"]
    # medial to lateral
    assert ax["nose"] < ax["eyelid"] < ax["temple"]
    assert ax["nose_tip"] < ax["cheek"] and ax["upper_lip"] < ax["cheek"]
    assert ax["chin"] < ax["jaw"]
    # front to back: the nose tip furthest forward, the temples and the jaw furthest back
    assert y["nose_tip"] == min(y.values())
    assert y["temple"] > y["eyelid"] and y["jaw"] > y["chin"]
    # the lips meet at the mouth line
    up = c[head.truth_region == skin_index("upper_lip"), 2]
    lo = c[head.truth_region == skin_index("lower_lip"), 2]
    assert up.min() > make_head.MOUTH_Z - 0.001 > lo.max() - 0.002


def test_blend_holds_the_generators_mesh(addon, head):
    obj = open_fixture("head.blend", "Head")
    me = obj.data
    assert me.name == "Head"
    pos, off, cv = mesh_arrays(me)
    assert np.array_equal(pos, head.positions.astype(np.float32))
    assert np.array_equal(off, head.face_offsets)
    assert np.array_equal(cv, head.face_vertices)
    for name in ("truth_region", "truth_skin"):
        a = me.attributes[name]
        assert (a.domain, a.data_type) == ("FACE", "INT")
        got = np.empty(len(a.data), dtype=np.int32)
        a.data.foreach_get("value", got)
        assert np.array_equal(got, getattr(head, name)), name
    colour = me.color_attributes["skin_colour"]
    assert (colour.domain, colour.data_type) == ("POINT", "FLOAT_COLOR")
    got = np.empty(len(colour.data) * 4, dtype=np.float32)
    colour.data.foreach_get("color", got)
    assert np.array_equal(got.reshape(-1, 4), head.skin_colour)
    mi = np.empty(len(me.polygons), dtype=np.int32)
    me.polygons.foreach_get("material_index", mi)
    assert np.array_equal(mi, head.material_index)
    assert [m.name for m in me.materials][: len(make_head.MATERIALS)] == list(make_head.MATERIALS)
    smooth = np.empty(len(me.polygons), dtype=bool)
    me.polygons.foreach_get("use_smooth", smooth)
    assert smooth.all()
    assert tuple(obj.location) == (0.0, 0.0, 0.0) and tuple(obj.scale) == (1.0, 1.0, 1.0)


@pytest.mark.parametrize("name", ["cheek", "forehead", "nose_tip", "chin", "eyelid", "jaw"])
def test_meshtag_tags_on_the_head(head, name):
    meshtag = pytest.importorskip("meshtag")
    topo = meshtag.Topology(head.positions, head.face_offsets, head.face_vertices)
    c = centroids(head)
    sel = np.flatnonzero(head.truth_region == skin_index(name))
    rng = np.random.default_rng(len(name))
    for face in rng.choice(sel, 3, replace=False):
        tag = topo.tag(int(face), 5)
        tag.check()
        assert tag.levels_reached == 5 and not tag.hit_boundary
        assert c[tag.faces[0]][1] < 0.0
