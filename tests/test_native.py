"""Tests of the native API (`meshtag`), numpy only: the contract in README.md, "The Python API",
and the typed stub `_native.pyi`.

Every error test checks three things: the exception is `meshtag.MeshError`, that is a
`ValueError`, and the message names the problem.
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from meshdata import MESHES, Absent, read_obj

import meshtag

CONTRACT = {
    # name: (dtype, number of dimensions)
    "faces": (np.uint32, 1),
    "level_offsets": (np.uint32, 1),
    "anchor_vertices": (np.int64, 2),
    "anchor_points": (np.float32, 3),
    "vertices": (np.uint32, 1),
    "vertex_levels": (np.uint32, 1),
    "vertex_uv": (np.float32, 2),
}
ARRAYS = [*CONTRACT, "anchor_chart", "vertex_chart", "seed_center", "seed_normal"]
MODES = ["robust", "faithful"]
CHARTS = ["exp", "planar"]


# ---------------------------------------------------------------------------------------------
# Meshes


def grid(n: int, jitter: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """An n x n grid of unit cells, two CCW triangles per cell (one diagonal direction).

    Returns float64 positions ((n+1)^2, 3) and uint32 triangles (2 n^2, 3); cell (i, j) holds
    faces 2 (j n + i) and 2 (j n + i) + 1.
    """
    j, i = np.mgrid[0 : n + 1, 0 : n + 1]
    pos = np.stack([i.ravel(), j.ravel(), np.zeros(i.size)], axis=1).astype(np.float64)
    if jitter:
        pos[:, :2] += np.random.default_rng(seed).uniform(-jitter, jitter, (pos.shape[0], 2))
    cj, ci = np.mgrid[0:n, 0:n]
    a = (cj * (n + 1) + ci).ravel()
    lower = np.stack([a, a + 1, a + n + 2], axis=1)
    upper = np.stack([a, a + n + 2, a + n + 1], axis=1)
    tris = np.stack([lower, upper], axis=1).reshape(-1, 3).astype(np.uint32)
    return pos, tris


def centre_face(n: int) -> int:
    """The lower triangle of the grid's middle cell."""
    c = n // 2
    return 2 * (c * n + c)


def quad_grid(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An n x n grid of unit quads (CCW), as positions, offsets and corners."""
    pos, _ = grid(n)
    cj, ci = np.mgrid[0:n, 0:n]
    a = (cj * (n + 1) + ci).ravel()
    quads = np.stack([a, a + 1, a + n + 2, a + n + 1], axis=1)
    offsets = np.arange(0, 4 * n * n + 1, 4)
    return pos, offsets, quads.ravel()


def offsets_of(tris: np.ndarray) -> np.ndarray:
    return np.arange(0, 3 * len(tris) + 1, 3)


def face_list(offsets: np.ndarray, corners: np.ndarray) -> list[np.ndarray]:
    return [corners[offsets[f] : offsets[f + 1]] for f in range(len(offsets) - 1)]


def arrays(tag: meshtag.Tag) -> dict[str, object]:
    out: dict[str, object] = {name: getattr(tag, name) for name in ARRAYS}
    out["levels_reached"] = tag.levels_reached
    out["hit_boundary"] = tag.hit_boundary
    return out


def assert_same(a: meshtag.Tag, b: meshtag.Tag) -> None:
    x, y = arrays(a), arrays(b)
    for name in x:
        np.testing.assert_array_equal(x[name], y[name], err_msg=name)


def assert_consistent(tag: meshtag.Tag, faces: list[np.ndarray], positions: np.ndarray) -> None:
    """The contract's shapes and dtypes, and the derived arrays agree with the faces."""
    L = tag.levels_reached
    assert isinstance(L, int) and isinstance(tag.hit_boundary, bool)
    for name, (dtype, ndim) in CONTRACT.items():
        value = getattr(tag, name)
        assert isinstance(value, np.ndarray), name
        assert value.dtype == dtype, (name, value.dtype)
        assert value.ndim == ndim, (name, value.shape)
    k, m = len(tag.faces), len(tag.vertices)
    assert tag.level_offsets.shape == (L + 2,)
    assert tag.level_offsets[0] == 0 and tag.level_offsets[-1] == k
    sizes = np.diff(tag.level_offsets.astype(np.int64))
    assert (sizes >= 0).all() and sizes[0] > 0 and sizes[-1] > 0, sizes
    assert tag.anchor_vertices.shape == (L + 1, 4)
    assert tag.anchor_points.shape == (L + 1, 4, 3)
    assert tag.vertex_levels.shape == (m,) and tag.vertex_uv.shape == (m, 2)
    assert tag.vertex_chart.shape == (m, 2) and tag.vertex_chart.dtype == np.float64
    assert np.isfinite(tag.vertex_uv).all() and np.isfinite(tag.anchor_points).all()

    assert len(np.unique(tag.faces)) == k, "a face is tagged twice"
    assert tag.faces[0] == tag.seed_face
    assert tag.faces.max() < len(faces)
    levels = tag.face_levels()
    assert levels.dtype == np.uint32 and levels.shape == (k,)
    for level in range(L + 1):
        a, b = tag.level_offsets[level], tag.level_offsets[level + 1]
        np.testing.assert_array_equal(tag.level(level), tag.faces[a:b])
        assert (levels[a:b] == level).all()

    # vertices: the vertices of the tagged faces, increasing; vertex_levels: the lowest level.
    lowest: dict[int, int] = {}
    for f, level in zip(tag.faces.tolist(), levels.tolist(), strict=True):
        for v in faces[f].tolist():
            lowest[v] = min(lowest.get(v, level), level)
    np.testing.assert_array_equal(tag.vertices, sorted(lowest))
    np.testing.assert_array_equal(tag.vertex_levels, [lowest[v] for v in sorted(lowest)])

    # Anchors: -1 or a vertex; a real anchor's point is that vertex's position.
    av = tag.anchor_vertices
    assert ((av == -1) | ((av >= 0) & (av < len(positions)))).all()
    real = av >= 0
    np.testing.assert_allclose(
        tag.anchor_points[real], positions[av[real]].astype(np.float32), rtol=1e-6, atol=1e-6
    )


def uv_signed_areas(tag: meshtag.Tag, faces: list[np.ndarray]) -> np.ndarray:
    """Signed area (shoelace) of each tagged face in the wound UV map."""
    areas = []
    for f in tag.faces.tolist():
        uv = tag.vertex_uv[np.searchsorted(tag.vertices, faces[f])].astype(np.float64)
        x, y = uv[:, 0], uv[:, 1]
        areas.append(0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))
    return np.array(areas)


@pytest.fixture(scope="module")
def grid30():
    pos, tris = grid(30)
    return pos, tris, meshtag.Topology.from_triangles(pos, tris)


# ---------------------------------------------------------------------------------------------
# The API contract


def test_public_names():
    assert set(meshtag.__all__) >= {"Topology", "Tag", "MeshError"}
    for name in meshtag.__all__:
        assert getattr(meshtag, name) is getattr(meshtag._native, name)
    assert issubclass(meshtag.MeshError, ValueError)
    assert meshtag.MeshError.__module__ == "meshtag"
    assert isinstance(meshtag.__version__, str)


def test_topology_counts_and_repr(grid30):
    pos, tris, topo = grid30
    assert topo.num_faces == len(tris) == 1800
    assert topo.num_vertices == len(pos) == 961
    assert repr(topo) == "meshtag.Topology(num_vertices=961, num_faces=1800)"


def test_topology_is_frozen(grid30):
    topo = grid30[2]
    with pytest.raises(AttributeError):
        topo.num_faces = 3


def test_tag_contract(grid30):
    pos, tris, topo = grid30
    tag = topo.tag(centre_face(30), 4)
    assert isinstance(tag, meshtag.Tag)
    assert tag.levels_reached == 4 and tag.hit_boundary is False
    assert_consistent(tag, list(tris), pos)
    assert set(tag.stats) == {
        "patch_faces",
        "patch_vertices",
        "rings",
        "safety_net_faces",
        "deferred",
        "swallowed_component",
        "uv_conformal",
        "uv_square",
        "uv_flipped",
        "uv_moved",
        "uv_global",
        "uv_circle",
    }
    assert tag.stats["safety_net_faces"] == 0
    assert repr(tag).startswith(f"meshtag.Tag(seed_face={centre_face(30)}, levels_reached=4")
    tag.check()
    with pytest.raises(IndexError):
        tag.level(5)


def test_tag_defaults_are_the_documented_ones(grid30):
    topo = grid30[2]
    f = centre_face(30)
    assert_same(topo.tag(f, 3), topo.tag(f, 3, "robust", "exp", "square", 1.0, 0.0))
    assert_same(
        topo.tag(f, 3),
        topo.tag(f, 3, mode="robust", chart="exp", shape="square", aspect=1.0, angle=0.0),
    )


def test_tag_accepts_numpy_integers(grid30):
    topo = grid30[2]
    f = centre_face(30)
    assert_same(topo.tag(np.uint32(f), np.int64(3)), topo.tag(f, 3))


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("chart", CHARTS)
def test_regular_grid_level_i_has_16i_triangles(grid30, mode, chart):
    """The paper's count (docs/algorithm.md): shape="seed" on a regular grid, level i >= 1 is the
    i-th ring of cells (16 i triangles), level 0 the seed cell."""
    pos, tris, topo = grid30
    f = centre_face(30)
    levels = 6
    tag = topo.tag(f, levels, mode=mode, chart=chart, shape="seed")
    assert tag.levels_reached == levels and not tag.hit_boundary
    np.testing.assert_array_equal(np.diff(tag.level_offsets), [2] + [16 * i for i in range(1, 7)])
    np.testing.assert_array_equal(tag.faces[:2], [f, f + 1])
    # Level i is exactly the i-th ring of cells around the seed cell (Chebyshev distance i).
    c = 30 // 2
    cell = tag.faces.astype(np.int64) // 2
    ring = np.maximum(np.abs(cell % 30 - c), np.abs(cell // 30 - c))
    np.testing.assert_array_equal(ring, tag.face_levels())
    assert_consistent(tag, list(tris), pos)


def test_levels_zero_is_the_seed_quad(grid30):
    topo = grid30[2]
    f = centre_face(30)
    tag = topo.tag(f, 0, shape="seed")
    assert tag.levels_reached == 0
    np.testing.assert_array_equal(tag.level_offsets, [0, 2])
    np.testing.assert_array_equal(tag.faces, [f, f + 1])


def test_support_names_what_the_tag_read():
    pos, tris = grid(30, jitter=0.3, seed=4)
    topo = meshtag.Topology.from_triangles(pos, tris)
    f = centre_face(30)
    tag = topo.tag(f, 5)
    fans, fan_sizes, faces, points = tag.support()
    for a in (fans, faces, points):
        assert a.dtype == np.uint32 and a.ndim == 1
        assert np.all(np.diff(a.astype(np.int64)) > 0)  # sorted, distinct
    assert fan_sizes.dtype == np.uint32
    np.testing.assert_array_equal(fan_sizes, np.bincount(tris.ravel())[fans])
    # the faces round the fans, and their vertices (numpy, from the triangle list)
    round_fans = np.flatnonzero(np.isin(tris, fans).any(axis=1))
    np.testing.assert_array_equal(faces, round_fans)
    np.testing.assert_array_equal(points, np.unique(tris[faces]))
    assert set(tag.vertices.tolist()) <= set(fans.tolist())
    # moving every other vertex changes nothing
    moved = pos.copy()
    outside = np.setdiff1d(np.arange(len(pos)), points)
    assert len(outside) > 0
    moved[outside] += np.random.default_rng(1).normal(0.0, 0.4, (len(outside), 3))
    assert_same(tag, meshtag.Topology.from_triangles(moved, tris).tag(f, 5))


def test_border_stops_growth_and_is_reported():
    pos, tris = grid(4)
    topo = meshtag.Topology.from_triangles(pos, tris)
    tag = topo.tag(centre_face(4), 20)
    assert tag.hit_boundary is True
    assert tag.levels_requested == 20 and tag.levels_reached < 20
    assert_consistent(tag, list(tris), pos)


def test_float32_and_float64_positions_give_identical_results():
    pos, tris = grid(24, jitter=0.3, seed=1)
    pos32 = pos.astype(np.float32)
    pos64 = pos32.astype(np.float64)  # the same numbers, exactly
    t32 = meshtag.Topology.from_triangles(pos32, tris)
    t64 = meshtag.Topology.from_triangles(pos64, tris)
    for f in [centre_face(24), centre_face(24) + 1, 2 * (10 * 24 + 13)]:
        for chart in CHARTS:
            assert_same(t32.tag(f, 5, chart=chart), t64.tag(f, 5, chart=chart))


INT_DTYPES = [np.int8, np.uint8, np.int16, np.uint16, np.int32, np.uint32, np.int64, np.uint64]


@pytest.mark.parametrize("dtype", INT_DTYPES, ids=lambda d: np.dtype(d).name)
def test_any_integer_dtype_for_indices(dtype):
    pos, tris = grid(8, jitter=0.2)  # 81 vertices: fits int8
    reference = meshtag.Topology.from_triangles(pos, tris).tag(centre_face(8), 3)
    t = tris.astype(dtype)
    assert_same(meshtag.Topology.from_triangles(pos, t).tag(centre_face(8), 3), reference)
    offsets = offsets_of(tris)
    offsets = offsets.astype(dtype if np.iinfo(dtype).max >= offsets[-1] else np.int64)
    polys = meshtag.Topology(pos, offsets, t.ravel())
    assert_same(polys.tag(centre_face(8), 3), reference)


@pytest.mark.parametrize(
    "layout",
    ["fortran", "strided", "byteswapped", "readonly", "lists"],
)
def test_any_array_layout(layout):
    pos, tris = grid(10, jitter=0.2)
    reference = meshtag.Topology.from_triangles(pos, tris).tag(centre_face(10), 3)
    if layout == "fortran":
        p, t = np.asfortranarray(pos), np.asfortranarray(tris)
    elif layout == "strided":
        p = np.repeat(pos, 2, axis=0)[::2]
        t = np.repeat(tris.astype(np.int64), 3, axis=1)[:, ::3]
    elif layout == "byteswapped":
        p, t = pos.astype(">f8"), tris.astype(">i4")
    elif layout == "readonly":
        p, t = pos.copy(), tris.copy()
        p.setflags(write=False)
        t.setflags(write=False)
    else:
        p, t = pos.tolist(), tris.tolist()
    if layout in ("fortran", "strided"):
        assert not p.flags.c_contiguous and not t.flags.c_contiguous
    assert_same(meshtag.Topology.from_triangles(p, t).tag(centre_face(10), 3), reference)


def test_inputs_are_left_untouched():
    pos, tris = grid(6)
    p, t = pos.copy(), tris.copy()
    meshtag.Topology.from_triangles(p, t)
    np.testing.assert_array_equal(p, pos)
    np.testing.assert_array_equal(t, tris)
    assert p.flags.writeable and t.flags.writeable
    p[0, 0] = 5.0  # still writable: the borrow was released


def test_fortran_order_positions_are_read_in_logical_order():
    """A Fortran-ordered (N, 3) array is contiguous but not row-major: reading its memory as
    rows would scramble the vertices. The error names the vertex that really is NaN."""
    pos, tris = grid(4)
    pos[7, 2] = np.nan
    f = np.asfortranarray(pos)
    with pytest.raises(meshtag.MeshError, match="vertex 7 has a non-finite"):
        meshtag.Topology.from_triangles(f, tris)


def test_strided_indices_are_read_in_logical_order():
    pos, tris = grid(4)
    big = np.zeros((2 * len(tris), 3), np.int64)
    big[::2] = tris
    big[1::2] = 99
    big[2 * 5, 1] = 1000  # face 5 of the strided view
    with pytest.raises(meshtag.MeshError, match="face 5 refers to vertex 1000"):
        meshtag.Topology.from_triangles(pos, big[::2])


# ---------------------------------------------------------------------------------------------
# Polygons


def test_polygon_input_agrees_with_from_triangles():
    pos, tris = grid(20, jitter=0.25, seed=3)
    a = meshtag.Topology.from_triangles(pos, tris)
    b = meshtag.Topology(pos, offsets_of(tris), tris.ravel())
    assert (a.num_faces, a.num_vertices) == (b.num_faces, b.num_vertices)
    for f in [centre_face(20), 2 * (7 * 20 + 12) + 1]:
        for mode in MODES:
            assert_same(a.tag(f, 5, mode=mode), b.tag(f, 5, mode=mode))


def test_quads_tag_ring_by_ring():
    n = 21
    pos, offsets, corners = quad_grid(n)
    topo = meshtag.Topology(pos, offsets, corners)
    assert topo.num_faces == n * n
    seed = (n // 2) * n + n // 2
    tag = topo.tag(seed, 5, shape="seed")
    # A quad is its own seed quad: level 0 is the quad alone, level i the i-th ring of cells.
    np.testing.assert_array_equal(np.diff(tag.level_offsets), [1] + [8 * i for i in range(1, 6)])
    assert_consistent(tag, face_list(offsets, corners), pos)
    tag.check()


def mixed_mesh() -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """A 12 x 12 quad grid whose two middle cells of row 6 are merged into one hexagon and
    whose row 3 is split into triangles: quads, triangles and an n-gon mixed."""
    n = 12
    pos, _, _ = quad_grid(n)
    faces: list[list[int]] = []
    hexagon = -1
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            quad = [a, a + 1, a + n + 2, a + n + 1]
            if j == 6 and i == 6:
                continue  # merged into the hexagon at i == 5
            if j == 6 and i == 5:
                hexagon = len(faces)
                faces.append([a, a + 1, a + 2, a + n + 3, a + n + 2, a + n + 1])
            elif j == 3:
                faces += [[a, a + 1, a + n + 2], [a, a + n + 2, a + n + 1]]
            else:
                faces.append(quad)
    offsets = np.cumsum([0] + [len(f) for f in faces])
    return pos, offsets, np.concatenate(faces), hexagon


@pytest.mark.parametrize("mode", MODES)
def test_ngons_via_offsets(mode):
    pos, offsets, corners, hexagon = mixed_mesh()
    topo = meshtag.Topology(pos, offsets, corners)
    faces = face_list(offsets, corners)
    for seed in [hexagon, hexagon - 1, len(faces) // 4]:
        tag = topo.tag(seed, 3, mode=mode)
        assert_consistent(tag, faces, pos)
        if mode == "robust":
            tag.check()
    # The n-gon is its own seed quad.
    assert topo.tag(hexagon, 0).faces.tolist() == [hexagon]


# ---------------------------------------------------------------------------------------------
# Real meshes (tests/meshdata.py: the bundled ones, and the optional ones where fetched)


@pytest.mark.parametrize("name", list(MESHES))
def test_real_meshes(name):
    try:
        pos, offsets, corners = MESHES[name]()
    except Absent as why:
        pytest.skip(str(why))
    topo = meshtag.Topology(pos, offsets, corners)
    faces = face_list(offsets, corners)
    assert topo.num_faces == len(faces) and topo.num_vertices == len(pos)
    if all(len(f) == 3 for f in faces):
        tris = corners.reshape(-1, 3)
        same = meshtag.Topology.from_triangles(pos.astype(np.float32), tris.astype(np.int32))
        assert same.num_faces == topo.num_faces
    rng = np.random.default_rng(7)
    for seed in rng.choice(len(faces), size=5, replace=False).tolist():
        for mode in MODES:
            tag = topo.tag(seed, 5, mode=mode)
            assert len(np.unique(tag.faces)) == len(tag.faces)
            assert_consistent(tag, faces, pos)
            if mode == "robust":
                tag.check()
                # Robust mode promises a flip-free wound UV: no tagged face folded in the map.
                assert (uv_signed_areas(tag, faces) > 0).all(), (name, seed)


def test_obj_reader_handles_slash_forms(tmp_path):
    obj = tmp_path / "t.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1/1/1 2/2/2 3/3/3\nf 1//1 3//3 -1\n")
    pos, offsets, corners = read_obj(obj)
    assert pos.shape == (4, 3)
    np.testing.assert_array_equal(offsets, [0, 3, 6])
    np.testing.assert_array_equal(corners, [0, 1, 2, 0, 2, 3])


# ---------------------------------------------------------------------------------------------
# Threads and the GIL


def test_two_threads_tagging_at_once_match_serial():
    pos, tris = grid(60, jitter=0.3, seed=5)
    topo = meshtag.Topology.from_triangles(pos, tris)
    rng = np.random.default_rng(11)
    cells = rng.integers(15, 45, size=(16, 2))
    jobs = [
        (int(2 * (j * 60 + i)), MODES[k % 2], CHARTS[(k // 2) % 2])
        for k, (i, j) in enumerate(cells)
    ]

    def run(job):
        f, mode, chart = job
        return topo.tag(f, 8, mode=mode, chart=chart)

    serial = [run(job) for job in jobs]
    with ThreadPoolExecutor(max_workers=2) as pool:
        parallel = list(pool.map(run, jobs + jobs))
    for a, b in zip(serial + serial, parallel, strict=True):
        assert_same(a, b)


def main_thread_progress(work, calls: int = 3) -> list[float]:
    """Runs `work()` `calls` times in a worker thread while this thread spins; returns, per
    call, the longest stretch of that call during which this thread did not get to run Python,
    as a fraction of the call's duration. Near 1 if the call held the GIL throughout."""
    windows: list[tuple[float, float]] = []

    def worker():
        for _ in range(calls):
            start = time.perf_counter()
            work()
            windows.append((start, time.perf_counter()))

    ticks = []
    thread = threading.Thread(target=worker)
    thread.start()
    while thread.is_alive():
        ticks.append(time.perf_counter())
        sum(range(500))  # a few microseconds of Python between ticks
    thread.join()
    t = np.array(ticks)
    fractions = []
    for a, b in windows:
        inside = t[(t > a) & (t < b)]
        gaps = np.diff(np.concatenate([[a], inside, [b]]))
        fractions.append(float(gaps.max() / (b - a)))
    return fractions


def test_gil_is_released_while_building_a_topology():
    pos, tris = grid(1000, jitter=0.3)  # 2M triangles
    start = time.perf_counter()
    meshtag.Topology.from_triangles(pos, tris)
    once = time.perf_counter() - start
    assert once > 0.02, "the build is too quick to measure; use a bigger mesh"
    fractions = main_thread_progress(lambda: meshtag.Topology.from_triangles(pos, tris))
    # Holding the GIL would stall this thread for (almost) the whole call.
    assert sorted(fractions)[len(fractions) // 2] < 0.5, fractions


def test_gil_is_released_while_tagging():
    n = 500
    pos, tris = grid(n, jitter=0.3)
    topo = meshtag.Topology.from_triangles(pos, tris)
    f = centre_face(n)
    levels = 24
    while True:
        start = time.perf_counter()
        tag = topo.tag(f, levels)
        once = time.perf_counter() - start
        if once > 0.1 or tag.hit_boundary or levels >= 200:
            break
        levels *= 2
    assert once > 0.02, "the tag is too quick to measure; use a bigger mesh"
    fractions = main_thread_progress(lambda: topo.tag(f, levels))
    assert sorted(fractions)[len(fractions) // 2] < 0.5, fractions


# ---------------------------------------------------------------------------------------------
# Bad input: every one is a MeshError (a ValueError) whose message names the problem.


def raises_mesh_error(match: str):
    assert issubclass(meshtag.MeshError, ValueError)
    return pytest.raises(meshtag.MeshError, match=match)


SQUARE = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float64)
TWO_TRIS = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)


@pytest.mark.parametrize(
    ("positions", "triangles", "match"),
    [
        (SQUARE[:, :2], TWO_TRIS, r"positions must have shape \(N, 3\), got \(4, 2\)"),
        (SQUARE.ravel(), TWO_TRIS, r"positions must have shape \(N, 3\), got \(12,\)"),
        (SQUARE[None], TWO_TRIS, r"positions must have shape \(N, 3\), got \(1, 4, 3\)"),
        (SQUARE, np.array([[0, 1, 2, 3]]), r"triangles must have shape \(F, 3\), got \(1, 4\)"),
        (SQUARE, TWO_TRIS.ravel(), r"triangles must have shape \(F, 3\), got \(6,\)"),
        (SQUARE, TWO_TRIS.astype(np.float64), "triangles must have an integer dtype, got float64"),
        (SQUARE, TWO_TRIS.astype(bool), "triangles must have an integer dtype, got bool"),
        (SQUARE.astype(np.int64), TWO_TRIS, "positions must have a floating-point dtype"),
        (SQUARE.astype(complex), TWO_TRIS, "positions must have a floating-point dtype"),
        (SQUARE, [[0, 1, 2], [0, 2]], "triangles cannot be read as an array"),
        (None, TWO_TRIS, r"positions must have shape \(N, 3\), got \(\)"),
        (SQUARE, [["a", "b", "c"]], "triangles must have an integer dtype, got <U1"),
    ],
)
def test_wrong_shapes_and_dtypes(positions, triangles, match):
    with raises_mesh_error(match):
        meshtag.Topology.from_triangles(positions, triangles)


def test_wrong_shapes_of_offsets_and_corners():
    corners = TWO_TRIS.ravel()
    with raises_mesh_error(r"face_offsets must have shape \(F \+ 1,\), got \(1, 3\)"):
        meshtag.Topology(SQUARE, np.array([[0, 3, 6]]), corners)
    with raises_mesh_error(r"face_vertices must have shape \(C,\), got \(2, 3\)"):
        meshtag.Topology(SQUARE, [0, 3, 6], TWO_TRIS)
    with raises_mesh_error("face_offsets must have an integer dtype, got float32"):
        meshtag.Topology(SQUARE, np.array([0, 3, 6], np.float32), corners)


@pytest.mark.parametrize("dtype", [np.int8, np.int32, np.int64])
def test_negative_index(dtype):
    tris = TWO_TRIS.astype(dtype)
    tris[1, 2] = -1
    with raises_mesh_error(r"triangles\[1, 2\] is -1: indices must be >= 0"):
        meshtag.Topology.from_triangles(SQUARE, tris)
    with raises_mesh_error(r"face_vertices\[5\] is -1: indices must be >= 0"):
        meshtag.Topology(SQUARE, [0, 3, 6], tris.ravel())
    with raises_mesh_error(r"face_offsets\[0\] is -3: indices must be >= 0"):
        meshtag.Topology(SQUARE, np.array([-3, 3, 6], dtype), TWO_TRIS.ravel())


@pytest.mark.parametrize("dtype", [np.int64, np.uint64])
def test_index_past_32_bits(dtype):
    tris = TWO_TRIS.astype(dtype)
    tris[0, 1] = 2**32
    with raises_mesh_error(r"triangles\[0, 1\] is 4294967296: indices must fit in 32 bits"):
        meshtag.Topology.from_triangles(SQUARE, tris)


def test_index_out_of_range():
    with raises_mesh_error("face 1 refers to vertex 9, out of range for a mesh of 4 vertices"):
        meshtag.Topology.from_triangles(SQUARE, [[0, 1, 2], [0, 9, 3]])
    with raises_mesh_error("face 0 refers to vertex 4, out of range"):
        meshtag.Topology(SQUARE, [0, 4], [0, 1, 2, 4])


@pytest.mark.parametrize(
    ("offsets", "match"),
    [
        ([1, 3, 6], "invalid face offsets: the first offset is 1, it must be 0"),
        ([0, 3, 5], r"invalid face offsets: the last offset is 5, it must equal the number"),
        ([0, 3, 7], r"invalid face offsets: the last offset is 7"),
        ([0, 3, 2, 6], r"invalid face offsets: offsets decrease at face 1: 3 then 2"),
        ([0, 2, 6], "face 0 has 2 vertices; a face needs at least 3"),
        ([0, 3, 3, 6], "face 1 has 0 vertices; a face needs at least 3"),
    ],
)
def test_bad_offsets(offsets, match):
    with raises_mesh_error(match):
        meshtag.Topology(SQUARE, np.array(offsets), TWO_TRIS.ravel())


def test_face_with_fewer_than_three_vertices():
    with raises_mesh_error("face 1 has 2 vertices; a face needs at least 3"):
        meshtag.Topology(SQUARE, [0, 3, 5], [0, 1, 2, 0, 2])


def test_repeated_vertex():
    with raises_mesh_error("face 1 uses vertex 2 more than once"):
        meshtag.Topology.from_triangles(SQUARE, [[0, 1, 2], [0, 2, 2]])


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_non_finite_positions(value, dtype):
    pos = SQUARE.astype(dtype)
    pos[2, 1] = value
    with raises_mesh_error(r"vertex 2 has a non-finite position \(NaN or infinity\)"):
        meshtag.Topology.from_triangles(pos, TWO_TRIS)


def test_empty_mesh():
    with raises_mesh_error("empty mesh: it has no vertices"):
        meshtag.Topology.from_triangles(np.zeros((0, 3)), np.zeros((0, 3), np.uint32))
    with raises_mesh_error("empty mesh: it has no faces"):
        meshtag.Topology.from_triangles(SQUARE, np.zeros((0, 3), np.int64))
    with raises_mesh_error("empty mesh: it has no faces"):
        meshtag.Topology(SQUARE, np.array([0]), np.array([], np.int32))


@pytest.fixture(scope="module")
def square():
    return meshtag.Topology.from_triangles(SQUARE, TWO_TRIS)


@pytest.mark.parametrize(
    "face", [2, 3, 2**31, 2**32, 2**40, -1, -(2**40), 2**63, 2**64, 2**200, -(2**64)]
)
def test_seed_face_out_of_range(square, face):
    with raises_mesh_error(
        rf"seed face {face} is out of range: the mesh has 2 faces \(valid: 0 to 1\)"
    ):
        square.tag(face, 1)


def test_seed_face_range_is_inclusive(grid30):
    topo = grid30[2]
    with raises_mesh_error(r"seed face 1800 is out of range: .* 1800 faces \(valid: 0 to 1799\)"):
        topo.tag(1800, 1)
    assert topo.tag(1799, 0).seed_face == 1799


@pytest.mark.parametrize("levels", [-1, -(2**40), 2**32, 2**64, -(2**64), 2**200])
def test_bad_levels(square, levels):
    with raises_mesh_error(rf"invalid levels {levels}: expected an integer >= 0"):
        square.tag(0, levels)


@pytest.mark.parametrize(
    ("option", "value", "match"),
    [
        ("mode", "fast", r'invalid mode "fast": expected "robust" or "faithful"'),
        ("mode", "Robust", r'invalid mode "Robust"'),
        ("chart", "sphere", r'invalid chart "sphere": expected "exp" or "planar"'),
        ("shape", "round", r'invalid shape "round": expected "square" or "seed"'),
        ("aspect", 0.0, "invalid aspect 0: expected a finite number > 0"),
        ("aspect", -2.0, "invalid aspect -2: expected a finite number > 0"),
        ("aspect", float("nan"), "invalid aspect NaN: expected a finite number > 0"),
        ("aspect", float("inf"), "invalid aspect inf"),
        ("angle", float("inf"), "invalid angle inf: expected a finite number of radians"),
    ],
)
def test_bad_options(square, option, value, match):
    with raises_mesh_error(match):
        square.tag(0, 1, **{option: value})


# ---------------------------------------------------------------------------------------------
# Arguments of the wrong type: MeshError (a ValueError) naming the argument, never TypeError


@pytest.mark.parametrize(
    ("value", "shown"),
    [
        (1.0, "float 1.0"),
        (np.float64(1.0), "float64"),
        ("1", "str '1'"),
        (None, "NoneType None"),
        ([1], r"list \[1\]"),
        (True, "bool True"),
        (False, "bool False"),
        (np.bool_(True), "bool"),
    ],
)
@pytest.mark.parametrize("argument", ["face", "levels"])
def test_face_and_levels_of_the_wrong_type(square, argument, value, shown):
    args = {"face": 0, "levels": 1, argument: value}
    with raises_mesh_error(rf"^{argument} must be an integer, got {shown}"):
        square.tag(**args)
    with raises_mesh_error(rf"^{argument} must be an integer"):
        square.tag(*args.values())


@pytest.mark.parametrize(
    ("option", "value", "match"),
    [
        ("mode", 1, "mode must be a string, got int 1"),
        ("chart", b"exp", "chart must be a string, got bytes b'exp'"),
        ("shape", ["square"], "shape must be a string, got list"),
        ("aspect", "1.0", "aspect must be a number, got str '1.0'"),
        ("aspect", True, "aspect must be a number, got bool True"),
        ("aspect", np.bool_(True), "aspect must be a number, got bool"),
        ("aspect", 1 + 0j, "aspect must be a number, got complex"),
        ("aspect", 10**400, "aspect 1000+ is too large: expected a finite number"),
        ("angle", [0.0], "angle must be a number, got list"),
        ("angle", False, "angle must be a number, got bool False"),
        ("step", True, "invalid step True: expected"),
        ("step", np.bool_(False), "invalid step .*False_?: expected"),
        ("step", b"seed", "invalid step b'seed': expected"),
        ("step", [1.0], r"invalid step \[1.0\]: expected"),
        ("step", 10**400, "invalid step 1000+: expected"),
        ("step", "far", 'invalid step "far"'),
        ("step", 0, "invalid step 0: expected"),
    ],
)
def test_options_of_the_wrong_type(square, option, value, match):
    with raises_mesh_error(match):
        square.tag(0, 1, **{option: value})


def test_none_options_are_the_defaults_and_numbers_of_any_kind_work(grid30):
    topo = grid30[2]
    f = centre_face(30)
    none = dict(mode=None, chart=None, shape=None, aspect=None, angle=None, step=None)
    assert_same(topo.tag(f, 3, **none), topo.tag(f, 3))
    assert_same(topo.tag(f, 3, aspect=2, angle=0), topo.tag(f, 3, aspect=2.0, angle=0.0))
    assert_same(
        topo.tag(f, 3, aspect=np.float32(2.0), angle=np.int64(0), step=np.float64(0.5)),
        topo.tag(f, 3, aspect=2.0, step=0.5),
    )
    assert_same(topo.tag(f, 3, step=1), topo.tag(f, 3, step=1.0))
    assert_same(topo.tag(np.int32(f), np.uint8(3), step="local"), topo.tag(f, 3, step="local"))


def test_arrays_numpy_cannot_read_or_of_the_wrong_kind_are_mesh_errors():
    for positions in ("abc", object(), {"x": 1}, 3.0, True):
        with raises_mesh_error("positions must have shape"):
            meshtag.Topology.from_triangles(positions, TWO_TRIS)
    with raises_mesh_error("positions must have a floating-point dtype .*, got bool"):
        meshtag.Topology.from_triangles(SQUARE > 0, TWO_TRIS)
    with raises_mesh_error("face_offsets must have an integer dtype, got object"):
        meshtag.Topology(SQUARE, [0, 3, 2**64], TWO_TRIS.ravel())
    with raises_mesh_error("face_vertices must have an integer dtype, got bool"):
        meshtag.Topology(SQUARE, [0, 3, 6], TWO_TRIS.ravel() > 0)
    with raises_mesh_error("triangles must have an integer dtype, got object"):
        meshtag.Topology.from_triangles(SQUARE, [[0, 1, 2**70]])
    with raises_mesh_error("positions must have a floating-point dtype .*, got object"):
        meshtag.Topology.from_triangles([[10**400, 0, 0]] * 4, TWO_TRIS)


# ---------------------------------------------------------------------------------------------
# Positions at extreme scales


@pytest.mark.parametrize("scale", [1e61, 1e155, 1e300])
def test_finite_positions_beyond_the_bound_are_rejected(scale):
    pos, tris = grid(6)
    with raises_mesh_error(
        r"^vertex 1 has a coordinate of magnitude \d\.?\d*e\d+: positions must lie within "
        r"\+-1e60 \(scale the mesh down\)$"
    ):
        meshtag.Topology.from_triangles(pos * scale, tris)
    offsets = np.arange(0, 3 * len(tris) + 1, 3)
    with raises_mesh_error("vertex 1 has a coordinate of magnitude"):
        meshtag.Topology(pos * scale, offsets, tris.ravel())


@pytest.mark.parametrize(("exponent", "dtype"), [(-60, np.float64), (-40, np.float32),
                                                 (100, np.float64), (120, np.float32),
                                                 (-100, np.float64)])  # fmt: skip
def test_a_power_of_two_scale_gives_the_unscaled_tag(exponent, dtype):
    pos, tris = grid(12, jitter=0.3, seed=2)
    pos = pos.astype(dtype)  # scaling by a power of two is then exact in either dtype
    plain = meshtag.Topology.from_triangles(pos, tris).tag(centre_face(12), 4)
    by = 2.0**exponent
    topo = meshtag.Topology.from_triangles((pos.astype(np.float64) * by).astype(dtype), tris)
    tag = topo.tag(centre_face(12), 4)
    tag.check()
    np.testing.assert_array_equal(tag.faces, plain.faces)
    assert tag.levels_reached == plain.levels_reached == 4
    for name in ARRAYS:
        assert np.isfinite(getattr(tag, name)).all(), name
    np.testing.assert_allclose(tag.vertex_uv, plain.vertex_uv, atol=1e-4)
    anchors = tag.anchor_points.astype(np.float64) / by
    np.testing.assert_allclose(anchors, plain.anchor_points, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("scale", [1e-31, 1e-45, 1e-80, 1e-170, 1e-300, 0.0])
def test_a_mesh_spanning_less_than_the_bound_is_rejected(scale):
    """The counterpart of the upper bound: a float64 mesh this small tagged other faces (1e-80)
    or fewer levels (1e-170) without an error (its lengths to the fourth power underflow), and
    its float32 anchor points were 0 (below 1e-38). 2**-100 (the test above) is within."""
    pos, tris = grid(6)
    with raises_mesh_error(
        r"^the mesh spans only \d\.?\d*e-?\d+ \(the largest side of its bounding box\): "
        r"positions must span at least 1e-30 \(scale the mesh up\)$"
    ):
        meshtag.Topology.from_triangles(pos * scale, tris)
    offsets = np.arange(0, 3 * len(tris) + 1, 3)
    with raises_mesh_error("the mesh spans only"):
        meshtag.Topology(pos * scale, offsets, tris.ravel())
    # Far from the origin, small in extent: the extent counts, not the coordinates.
    with raises_mesh_error("the mesh spans only"):
        meshtag.Topology.from_triangles(pos * scale + 1.0, tris)


def test_anchor_points_beyond_float32_are_a_mesh_error():
    """A float64 mesh within the bound but past float32's range: the float32 anchor points
    cannot hold it."""
    pos, tris = grid(8)
    topo = meshtag.Topology.from_triangles(pos * 1e40, tris)
    with raises_mesh_error(r"anchor point \d of level 0 is at .*: beyond float32's range"):
        topo.tag(centre_face(8), 2)
    # Just inside float32's range it works.
    tag = meshtag.Topology.from_triangles(pos * 1e37, tris).tag(centre_face(8), 2)
    assert np.isfinite(tag.anchor_points).all() and np.isfinite(tag.vertex_uv).all()


# ---------------------------------------------------------------------------------------------
# A tag's arrays are read-only


def test_tag_arrays_are_read_only(grid30):
    topo = grid30[2]
    tag = topo.tag(centre_face(30), 3)
    before = {name: getattr(tag, name).copy() for name in ARRAYS}
    for name in ARRAYS:
        array = getattr(tag, name)
        assert not array.flags.writeable, name
        assert getattr(tag, name) is array, "one array per attribute"
        with pytest.raises(ValueError, match="read-only"):
            array[...] = 0
        with pytest.raises(ValueError, match="read-only"):
            np.asarray(array)[0] = 0
        with pytest.raises(ValueError, match="WRITEABLE"):  # nor can it be made writeable
            array.setflags(write=True)
    for level in range(tag.levels_reached + 1):
        view = tag.level(level)
        assert not view.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            view[0] = 0
        with pytest.raises(ValueError, match="WRITEABLE"):
            view.setflags(write=True)
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(tag, name), before[name])
    tag.check()
    # Fresh arrays every call: those are the caller's.
    assert tag.face_levels().flags.writeable
    assert all(a.flags.writeable for a in tag.support())


def test_a_panic_inside_rust_is_a_python_exception(square):
    with pytest.raises(RuntimeError, match="internal error in meshtag: deliberate panic") as e:
        meshtag._native._panic_for_test()
    assert not isinstance(e.value, meshtag.MeshError)
    # The interpreter and the module carry on.
    assert square.num_faces == 2
    with pytest.raises(RuntimeError, match="internal error in meshtag"):
        meshtag._native._panic_for_test()
