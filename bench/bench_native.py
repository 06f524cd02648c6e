"""Benchmark of the native API (not a test): topology build against numpy, and tag cost.

1. `meshtag.Topology.from_triangles` on a ~1M-triangle mesh (a 708 x 708-cell grid, jittered),
   faces in grid order and shuffled, against numpy: `np.argsort` of the corner array (the
   default, unstable sort: the issue's baseline) and the same vertex -> face CSR as meshtag's
   (stable argsort + bincount/cumsum offsets). All timed in turn, repeat by repeat. meshtag
   also validates the mesh (index range, repeated vertices, finite positions); numpy does not.
2. `topo.tag(face, L)` for L = 8, 16, 32 on a ~100k-face and a ~1M-face mesh of the same kind,
   seeds near the middle, the two meshes timed in turn seed by seed, in several passes; the
   ratio 1M / 100k shows whether a tag costs O(region), not O(n). Warm (a seed tagged once
   before it is timed) and first (each seed's first tag at the level: colder caches).

Medians over repeats (and over seeds for tags). Prints markdown tables.

    .venv/bin/python bench/bench_native.py [--repeats 11] [--seeds 15] [--passes 5]
"""

from __future__ import annotations

import argparse
import os
import platform
import shlex
import statistics
import sys
import time

import numpy as np

import meshtag


def grid_mesh(n: int, seed: int, shuffle: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """n x n cells, two triangles each, positions jittered, faces in random or grid order."""
    rng = np.random.default_rng(seed)
    j, i = np.mgrid[0 : n + 1, 0 : n + 1]
    pos = np.stack([i.ravel(), j.ravel(), np.zeros(i.size)], axis=1).astype(np.float64)
    pos[:, :2] += rng.uniform(-0.3, 0.3, (pos.shape[0], 2))
    cj, ci = np.mgrid[0:n, 0:n]
    a = (cj * (n + 1) + ci).ravel()
    tris = np.stack(
        [np.stack([a, a + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + n + 1], 1)], 1
    ).reshape(-1, 3)
    order = rng.permutation(len(tris))
    return pos, (tris[order] if shuffle else tris).astype(np.uint32)


def middle_seeds(pos: np.ndarray, tris: np.ndarray, n: int, count: int, seed: int) -> list[int]:
    """`count` faces whose centroid lies within 5% of the grid's size from its centre."""
    centroids = pos[tris].mean(axis=1)[:, :2]
    near = np.flatnonzero(np.abs(centroids - n / 2).max(axis=1) < 0.05 * n)
    return np.random.default_rng(seed).choice(near, size=count, replace=False).tolist()


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def median_times_in_turn(fns: dict[str, object], repeats: int) -> dict[str, float]:
    """Median time of each function, the functions timed in turn, repeat by repeat (a change of
    the machine's speed hits them alike), the order rotated at each repeat: a call that follows
    another gets the memory that one freed, already mapped, where the first in line pays the
    kernel for fresh pages; rotating gives every function every place in line."""
    times: dict[str, list[float]] = {name: [] for name in fns}
    names = list(fns)
    for r in range(repeats):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            fn = fns[name]
            start = time.perf_counter()
            result = fn()
            times[name].append(time.perf_counter() - start)
            del result  # freed before the next one runs
    return {name: statistics.median(t) for name, t in times.items()}


def numpy_csr(tris: np.ndarray, num_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    corners = tris.ravel()
    order = np.argsort(corners, kind="stable")
    vertex_faces = (order // 3).astype(np.uint32)
    offsets = np.zeros(num_vertices + 1, np.int64)
    np.cumsum(np.bincount(corners, minlength=num_vertices), out=offsets[1:])
    return offsets, vertex_faces


def ms(seconds: float) -> str:
    return f"{seconds * 1e3:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=11, help="repeats per build timing (>= 7)")
    parser.add_argument("--seeds", type=int, default=15, help="seeds per tag timing")
    parser.add_argument("--passes", type=int, default=5, help="passes over the seeds per level")
    args = parser.parse_args()
    repeats = max(args.repeats, 7)

    command = " ".join(shlex.quote(a) for a in [os.path.relpath(sys.executable), *sys.argv])
    print("# meshtag native benchmark\n")
    print(f"Command: `{command}`  ")
    print(
        f"meshtag {meshtag.__version__}, numpy {np.__version__}, Python "
        f"{platform.python_version()}, {os.cpu_count()} CPUs ({platform.machine()})\n"
    )

    # 1. Topology build against numpy.
    n_big = 708
    print(f"## Topology build: {2 * n_big * n_big:,} triangles (median of {repeats}, in turn)\n")
    print(
        "| face order | numpy `argsort`, ms | numpy CSR (stable argsort), ms | "
        "`from_triangles` (float64, uint32), ms | (int64 indices), ms | "
        "ratio to `argsort` | ratio to CSR |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    for order in ["grid", "shuffled"]:
        pos, tris = grid_mesh(n_big, seed=1, shuffle=order == "shuffled")
        nv = len(pos)
        offsets, vertex_faces = numpy_csr(tris, nv)
        topo = meshtag.Topology.from_triangles(pos, tris)
        assert topo.num_faces == len(tris) and topo.num_vertices == nv
        assert offsets[-1] == 3 * len(tris) and len(vertex_faces) == 3 * len(tris)
        tris64 = tris.astype(np.int64)
        corners = tris.ravel()
        t = median_times_in_turn(
            {
                "argsort": lambda c=corners: np.argsort(c),
                "csr": lambda t=tris, n=nv: numpy_csr(t, n),
                "core": lambda p=pos, t=tris: meshtag.Topology.from_triangles(p, t),
                "core_i64": lambda p=pos, t=tris64: meshtag.Topology.from_triangles(p, t),
            },
            repeats,
        )
        print(
            f"| {order} | {ms(t['argsort'])} | {ms(t['csr'])} | {ms(t['core'])} | "
            f"{ms(t['core_i64'])} | {t['core'] / t['argsort']:.2f} | {t['core'] / t['csr']:.2f} |"
        )
    print()
    pos, tris = grid_mesh(n_big, seed=1)

    # 2. Tag cost against mesh size.
    n_small = 224
    meshes = {"100k": (n_small, grid_mesh(n_small, seed=2)), "1M": (n_big, (pos, tris))}
    results: dict[tuple[str, int], float] = {}
    regions: dict[tuple[str, int], float] = {}
    levels = [8, 16, 32]
    # The two meshes are timed in turn, seed by seed, so that a change of load on this shared
    # machine hits both sides of the ratio alike.
    prepared = {}
    for name, (n, (p, t)) in meshes.items():
        topology = meshtag.Topology.from_triangles(p, t)
        prepared[name] = (topology, middle_seeds(p, t, n, args.seeds, seed=3))
    # Each seed is timed in several passes spread over the run (this machine's speed moves by
    # a third within a minute): the median over passes and seeds spans those swings.
    pass_medians: dict[tuple[str, int], list[float]] = {}
    # The first tag of each seed at a level, in the first pass: the region's mesh data is not
    # in the caches yet (as for a batch wound in a fresh place), unless a neighbouring seed's
    # region brought part of it in.
    firsts: dict[tuple[str, int], float] = {}
    for level in levels:
        first: dict[str, list[float]] = {name: [] for name in meshes}
        times: dict[str, list[float]] = {name: [] for name in meshes}
        sizes: dict[str, list[int]] = {name: [] for name in meshes}
        for p in range(args.passes):
            this_pass: dict[str, list[float]] = {name: [] for name in meshes}
            for k in range(args.seeds):
                for name, (topology, seeds) in prepared.items():
                    f = seeds[k]
                    start = time.perf_counter()
                    sizes[name].append(len(topology.tag(f, level).faces))  # also warms the caches
                    if p == 0:
                        first[name].append(time.perf_counter() - start)
                    t = median_time(lambda f=f, lv=level, t=topology: t.tag(f, lv), 3)
                    this_pass[name].append(t)
                    times[name].append(t)
            for name in meshes:
                pass_medians.setdefault((name, level), []).append(
                    statistics.median(this_pass[name])
                )
        for name in meshes:
            results[name, level] = statistics.median(times[name])
            regions[name, level] = statistics.median(sizes[name])
            firsts[name, level] = statistics.median(first[name])
    f100k = 2 * n_small * n_small
    f1m = 2 * n_big * n_big
    print(
        f"## `topo.tag(face, L)`: {f100k:,} vs {f1m:,} faces "
        f"(median over {args.seeds} seeds near the middle x {args.passes} passes, "
        "each the median of 3; and the first tag of each seed at the level, first pass)\n"
    )
    print(
        "| L | region faces | 100k: ms | 1M: ms | 1M / 100k "
        "| first tag 100k: ms | 1M: ms | 1M / 100k |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for level in levels:
        a, b = results["100k", level], results["1M", level]
        c, d = firsts["100k", level], firsts["1M", level]
        print(
            f"| {level} | {regions['1M', level]:,.0f} | {ms(a)} | {ms(b)} | {b / a:.2f} "
            f"| {ms(c)} | {ms(d)} | {d / c:.2f} |"
        )
    print("\nMedian of each pass, ms (the spread is the machine's, not the seeds'):\n")
    for level in levels:
        for name in meshes:
            spread = " ".join(ms(t) for t in pass_medians[name, level])
            print(f"- L = {level}, {name}: {spread}")


if __name__ == "__main__":
    main()
