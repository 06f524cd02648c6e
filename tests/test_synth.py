"""`meshtag.hard_scan`: the generated hard scans are valid input with the claimed properties,
and the tagger runs on them (numpy only)."""

from __future__ import annotations

import pathlib
import runpy

import numpy as np
import pytest

import meshtag


def areas(positions: np.ndarray, corners: np.ndarray) -> np.ndarray:
    tri = positions[corners.reshape(-1, 3)]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


@pytest.mark.parametrize("kind", ["head", "face"])
def test_hard_scan_builds_a_topology_with_the_claimed_properties(kind: str) -> None:
    positions, offsets, corners = meshtag.hard_scan(kind, seed=5, faces=20000)
    assert positions.dtype == np.float64 and positions.shape[1] == 3
    assert offsets.dtype == np.uint32 and corners.dtype == np.uint32
    assert np.array_equal(offsets, 3 * np.arange(len(offsets), dtype=np.uint32))
    topo = meshtag.Topology(positions, offsets, corners)
    assert 16000 <= topo.num_faces <= 27000

    a = areas(positions, corners)
    good = a[a > 1e-9 * a.mean()]
    assert 0.8 * 50 <= good.max() / good.min() <= 2 * 50
    assert 4 <= int((a < 1e-12 * a.mean()).sum()) <= 5  # the zero-area faces

    # Oriented edges are unique (consistent winding); holes and cracks leave border edges.
    tri = corners.reshape(-1, 3).astype(np.int64)
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    keys = edges[:, 0] * len(positions) + edges[:, 1]
    assert len(np.unique(keys)) == len(keys)
    twins = edges[:, 1] * len(positions) + edges[:, 0]
    assert (~np.isin(twins, keys)).sum() > 0

    # Tag a few faces spread over the surface; the tagger must run on every one.
    for face in np.linspace(0, topo.num_faces - 1, 5).astype(int):
        tag = topo.tag(int(face), 4)
        assert tag.levels_reached >= 0 and len(tag.faces) >= 1


def test_hard_scan_is_deterministic_and_seeded() -> None:
    a = meshtag.hard_scan("face", seed=1, faces=3000)
    b = meshtag.hard_scan("face", seed=1, faces=3000)
    c = meshtag.hard_scan("face", seed=2, faces=3000)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0][: len(c[0])], c[0][: len(a[0])])


def test_hard_scan_rejects_bad_arguments() -> None:
    with pytest.raises(meshtag.MeshError, match="kind"):
        meshtag.hard_scan("torso")
    with pytest.raises(meshtag.MeshError, match="size_ratio"):
        meshtag.hard_scan(size_ratio=1.0)
    with pytest.raises(meshtag.MeshError, match="relief"):
        meshtag.hard_scan(relief=-1.0)


def test_tags_on_the_124k_hard_head_fold_no_face() -> None:
    """Issue 15, case 12 (a tag's check failing on a held-out scan: a face folded in
    vertex_uv): on the 124k-face generated hard head, every tag of a spread of seeds and levels
    passes ``check()``, which includes no face folded in the float32 ``vertex_uv``, and no
    real face (zero-area input faces aside) has zero area there either. 120 tags here; the
    count over 960 tags per mesh and shape: ``.venv/bin/python bench/fold_count.py``."""
    positions, offsets, corners = meshtag.hard_scan("head", seed=11, faces=124000)
    topo = meshtag.Topology(positions, offsets, corners)
    tri = corners.reshape(-1, 3).astype(np.int64)
    area = areas(positions, corners)
    seeds = np.random.default_rng(0).choice(topo.num_faces, 30, replace=False)
    for face in seeds:
        for level in (2, 4, 6, 8):
            tag = topo.tag(int(face), level)
            tag.check()
            faces = tag.faces.astype(np.int64)
            uv = tag.vertex_uv.astype(np.float64)[np.searchsorted(tag.vertices, tri[faces])]
            d1, d2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
            signed = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
            real = area[faces] > 1e-12 * area.mean()
            assert (signed[real] > 0).all(), (int(face), level, np.flatnonzero(signed <= 0))


def quad_dominant(positions: np.ndarray, corners: np.ndarray):
    """The hard scan with triangle pairs merged into quads (``bench/fold_count.py``)."""
    bench = pathlib.Path(__file__).resolve().parent.parent / "bench"
    fold_count = runpy.run_path(str(bench / "fold_count.py"))
    return fold_count["quads_from_triangles"](corners, positions)


def test_a_tag_on_the_quad_dominant_hard_head_folds_no_face() -> None:
    """Seed face 47479, level 2, on the 124k hard head made quad-dominant: the chart folded
    a face and the repair left quad 47457 folded in ``vertex_uv`` (signed area -2.9e-3), yet a
    fold-free square map was turned down because the folded repair measured less distorted.
    A repair that still folds now loses to any square map."""
    positions, _, corners = meshtag.hard_scan("head", seed=11, faces=124000)
    offsets, quads = quad_dominant(positions, corners)
    topo = meshtag.Topology(positions, offsets, quads)
    topo.tag(47479, 2).check()
