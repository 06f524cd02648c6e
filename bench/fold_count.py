"""Invariant-check failures of tags on the generated hard scans (not a test).

    .venv/bin/python bench/fold_count.py [--seeds 240] [--faces 124000]

Issue 15, case 12 reported ``tag.check()`` failing ("face ... is folded in vertex_uv") on 19 of
960 tags on a held-out 124k scan and 13 of 960 on a quad sculpt. This tags ``--seeds`` random
seed faces at levels 2, 4, 6 and 8 (4 x 240 = 960 tags) on each mesh, with the default options
(robust, exp chart, square, local step) and with ``shape="seed"``, and counts the tags whose
``check()`` fails and the tags with a real (not zero-area) face of zero or negative area in the
float32 ``vertex_uv``. Meshes: ``meshtag.hard_scan("head", seed=11)`` (the benchmarks' hard
head), ``hard_scan("face", seed=3)``, and the hard head made quad-dominant (each triangle paired
with the neighbour across its longest edge when that edge is the neighbour's longest too: a
mesh of quads and triangles, as a sculpt retopologised by hand).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import meshtag


def quads_from_triangles(corners: np.ndarray, positions: np.ndarray):
    """(offsets, corners) of the mesh with mutually-longest-edge triangle pairs merged."""
    tri = corners.reshape(-1, 3).astype(np.int64)
    p = positions[tri]
    lengths = np.stack([np.linalg.norm(p[:, (k + 1) % 3] - p[:, k], axis=1) for k in range(3)], 1)
    longest = lengths.argmax(axis=1)  # edge k runs tri[:, k] -> tri[:, k + 1]
    a = tri[np.arange(len(tri)), longest]
    b = tri[np.arange(len(tri)), (longest + 1) % 3]
    n = len(positions)
    key = {int(x): i for i, x in enumerate(a * n + b)}
    faces, used = [], np.zeros(len(tri), bool)
    for i in range(len(tri)):
        if used[i]:
            continue
        j = key.get(int(b[i] * n + a[i]))
        k = longest[i]
        if j is not None and not used[j] and j != i:
            c = tri[i, (k + 2) % 3]
            d = tri[j, (longest[j] + 2) % 3]
            faces.append([a[i], d, b[i], c])  # a -> (j's apex) -> b -> (i's apex): CCW
            used[i] = used[j] = True
        else:
            faces.append(tri[i].tolist())
            used[i] = True
    offsets = np.cumsum([0] + [len(f) for f in faces]).astype(np.int64)
    return offsets, np.concatenate([np.asarray(f, np.int64) for f in faces])


def count(name, positions, offsets, corners, seeds: int) -> None:
    topo = meshtag.Topology(positions, offsets, corners)
    off = np.asarray(offsets, np.int64)
    cv = np.asarray(corners, np.int64)
    sizes = np.diff(off)
    area = np.zeros(len(sizes))
    for k in range(1, sizes.max() - 1):  # fan areas
        has = sizes > k + 1
        f0 = positions[cv[off[:-1][has]]]
        f1 = positions[cv[off[:-1][has] + k]]
        f2 = positions[cv[off[:-1][has] + k + 1]]
        area[has] += 0.5 * np.linalg.norm(np.cross(f1 - f0, f2 - f0), axis=1)
    real = area > 1e-12 * area.mean()
    faces = np.random.default_rng(0).choice(topo.num_faces, seeds, replace=False)
    for shape in ("square", "seed"):
        tags = failed = flat = 0
        t0 = time.perf_counter()
        for f in faces:
            for level in (2, 4, 6, 8):
                tag = topo.tag(int(f), level, shape=shape)
                tags += 1
                try:
                    tag.check()
                except RuntimeError:
                    failed += 1
                g = tag.faces.astype(np.int64)
                g = g[real[g]]
                n = sizes[g]
                start = np.repeat(off[g], n)
                corner = start + np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
                after = np.where(corner + 1 < np.repeat(off[g] + n, n), corner + 1, start)
                uv = tag.vertex_uv.astype(np.float64)
                p, q = (uv[np.searchsorted(tag.vertices, cv[c])] for c in (corner, after))
                cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
                signed = np.add.reduceat(cross, np.cumsum(n) - n) if len(n) else cross
                bad = bool((signed <= 0.0).any())
                flat += bad
        print(f"{name} ({topo.num_faces} faces, shape={shape}): {tags} tags, {failed} check() "
              f"failures, {flat} with a real face of area <= 0 in vertex_uv "
              f"({time.perf_counter() - t0:.1f} s)")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=240)
    ap.add_argument("--faces", type=int, default=124000)
    args = ap.parse_args()
    pos, off, cv = meshtag.hard_scan("head", seed=11, faces=args.faces)
    count("hard head", pos, off, cv, args.seeds)
    qoff, qcv = quads_from_triangles(cv, pos)
    count("hard head, quad-dominant", pos, qoff, qcv, args.seeds)
    pos, off, cv = meshtag.hard_scan("face", seed=3, faces=args.faces)
    count("hard face", pos, off, cv, args.seeds)


if __name__ == "__main__":
    main()
