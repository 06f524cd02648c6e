"""The chart on hard meshes: ``python -m eval.chart [--seeds N] [--out FILE]``.

For each mesh (generated hard scans from ``meshtag.hard_scan``, the bundled spot,
and the optional nefertiti bust when present) and each of N seed faces, one default tag at
level 8, measured against:

- the chord (straight line) from the seed centre: a geodesic is never shorter;
- the shortest edge path (Dijkstra, scipy) from the seed centre through the level-0 corners;
- exact geodesic distance (MMP, ``pygeodesic``) from the seed centre, inserted as a vertex into
  the seed quad: relative error of vertices beyond the first two levels;
- the polar angle of potpourri3d's Vector Heat log map from the same vertex, away from borders
  (vertices within three median edge lengths of a border are left out: near one it is no
  oracle), after the best rotation (and reflection) between the two charts' frames;
- region area over the area of the last box (a length step of twice the median edge length);
- order: levels 1-4 whose centroids, projected on the seed plane, do not wind once
  counter-clockwise round the seed (seen from outside), or step back by more than 90 degrees;
- the wound UV: area-weighted sigma1/sigma2 and flipped faces;
- tag time (median of 5).

Needs numpy, scipy, potpourri3d and pygeodesic; pygeodesic wants numpy 2 while bpy wants
numpy 1, so this runs in a virtual environment of its own::

    python3 -m venv .venv-chart
    .venv-chart/bin/pip install numpy scipy potpourri3d pygeodesic dist/meshtag-*.whl
    .venv-chart/bin/python -m eval.chart --seeds 10

It prints a Markdown table (and writes it to ``--out``).
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

import meshtag

from .lscm import free_lscm

ROOT = pathlib.Path(__file__).resolve().parent.parent


def triangles(offsets: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Fan triangles of a polygon mesh, (T, 3)."""
    tris = []
    for f in range(len(offsets) - 1):
        vs = corners[offsets[f] : offsets[f + 1]]
        for k in range(1, len(vs) - 1):
            tris.append((vs[0], vs[k], vs[k + 1]))
    return np.asarray(tris, dtype=np.int64)


def region_triangles(tag, offsets: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Fan triangles of a tag's faces as indices into ``tag.vertices``, (T, 3)."""
    verts = np.asarray(tag.vertices)
    tris = []
    for f in tag.faces:
        vs = np.searchsorted(verts, corners[offsets[f] : offsets[f + 1]])
        tris += [(vs[0], vs[j], vs[j + 1]) for j in range(1, len(vs) - 1)]
    return np.asarray(tris)


def read_obj(path: pathlib.Path):
    v, faces = [], []
    for line in path.read_text().splitlines():
        w = line.split()
        if not w:
            continue
        if w[0] == "v":
            v.append([float(x) for x in w[1:4]])
        elif w[0] == "f":
            faces.append([int(x.split("/")[0]) - 1 for x in w[1:]])
    offsets = np.cumsum([0] + [len(f) for f in faces]).astype(np.uint32)
    return np.asarray(v), offsets, np.concatenate(faces).astype(np.uint32)


def sources(with_optional: bool = True):
    yield "hard head (relief 1)", meshtag.hard_scan("head", seed=1, faces=30000)
    yield "hard face (relief 1)", meshtag.hard_scan("face", seed=1, faces=30000)
    yield "hard face (relief 0.3)", meshtag.hard_scan("face", seed=2, faces=30000, relief=0.3)
    # suzanne is left out: one of the oracles crashes the process on it (a segmentation fault,
    # not an exception), so the table could not be finished with it.
    yield "spot", read_obj(ROOT / "tests" / "meshes" / "spot.obj")
    bust = ROOT / "out" / "meshes" / "nefertiti.obj"
    if with_optional and bust.exists():
        yield "nefertiti", read_obj(bust)


def edge_graph(P: np.ndarray, tris: np.ndarray, extra: int = 0) -> sp.csr_matrix:
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    w = np.linalg.norm(P[e[:, 0]] - P[e[:, 1]], axis=1)
    n = len(P) + extra
    g = sp.coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    return g.maximum(g.T)


def sigma_ratio(P, uv, tris) -> tuple[float, int]:
    """Area-weighted sigma1/sigma2 of the map space -> UV, and the flipped triangle count."""
    a, b, c = P[tris[:, 0]], P[tris[:, 1]], P[tris[:, 2]]
    e1, e2 = b - a, c - a
    n = np.cross(e1, e2)
    area = np.linalg.norm(n, axis=1)
    ok = area > 1e-14 * area.max()
    x = e1 / np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
    y = np.cross(n / np.maximum(area[:, None], 1e-300), x)
    S = np.stack(
        [
            np.stack([np.linalg.norm(e1, axis=1), np.zeros(len(e1))], 1),
            np.stack([(e2 * x).sum(1), (e2 * y).sum(1)], 1),
        ],
        2,
    )
    ua, ub, uc = uv[tris[:, 0]], uv[tris[:, 1]], uv[tris[:, 2]]
    U = np.stack([ub - ua, uc - ua], 2)
    det = np.linalg.det(U)
    flipped = int(((det <= 0) & ok).sum())
    good = ok & (np.abs(det) > 0)
    J = U[good] @ np.linalg.inv(S[good])
    s = np.linalg.svd(J, compute_uv=False)
    ratio = s[:, 0] / np.maximum(s[:, 1], 1e-300)
    return float((ratio * area[good]).sum() / area[good].sum()), flipped


def projected_order_faults(P, tris_of_face, tag) -> int:
    """Levels 1-4 that do not wind once counter-clockwise round the seed seen from outside, on
    the seed plane, or step back by more than 90 degrees."""
    n = np.asarray(tag.seed_normal)
    c0 = np.asarray(tag.seed_center)
    e1 = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    faults = 0
    for level in range(1, min(4, tag.levels_reached) + 1):
        cen = np.array([P[tris_of_face(f)].mean(0) for f in tag.level(level)]) - c0
        ang = np.arctan2(cen @ e2, cen @ e1)
        d = np.angle(np.exp(1j * np.diff(ang)))
        walk = np.concatenate([[0], np.cumsum(d)])
        back = float((np.maximum.accumulate(walk) - walk).max())
        turns = (walk[-1] + np.angle(np.exp(1j * (ang[0] - ang[-1])))) / (2 * np.pi)
        if back > np.pi / 2 or (not tag.hit_boundary and round(turns) != 1):
            faults += 1
    return faults


def evaluate(name, arrays, seeds: int, rng: np.random.Generator) -> dict:
    import potpourri3d as pp3d
    import pygeodesic.geodesic as geodesic

    P, offsets, corners = (np.asarray(a) for a in arrays)
    P = P.astype(np.float64)
    topo = meshtag.Topology(P, offsets, corners)
    tris = triangles(offsets, corners)
    face_of_tri = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets).astype(np.int64) - 2)
    first_tri = np.searchsorted(face_of_tri, np.arange(len(offsets) - 1))

    def face_vertices(f):
        return corners[offsets[f] : offsets[f + 1]]

    e = np.linalg.norm(P[tris[:, 0]] - P[tris[:, 1]], axis=1)
    h = float(np.median(e[e > 0]))
    rows = {
        k: []
        for k in ("chord", "path", "geo", "angle", "area", "order", "sigma", "floor", "flips", "ms")
    }
    faces = rng.choice(topo.num_faces, size=seeds * 3, replace=False)
    used = 0
    for face in faces:
        if used == seeds:
            break
        tag = topo.tag(int(face), 8)
        if tag.stats["swallowed_component"] or len(tag.faces) < 20:
            continue
        used += 1
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            topo.tag(int(face), 8)
            times.append(time.perf_counter() - t0)
        rows["ms"].append(1e3 * float(np.median(times)))
        verts = np.asarray(tag.vertices)
        r = np.linalg.norm(np.asarray(tag.vertex_chart), axis=1)
        c = np.asarray(tag.seed_center)
        chord = np.linalg.norm(P[verts] - c, axis=1)
        rows["chord"].append(float((r[chord > 0] / chord[chord > 0]).min()))
        # The seed centre as a new vertex, joined to the level-0 corners.
        level0 = np.unique(np.concatenate([face_vertices(f) for f in tag.level(0)]))
        g = edge_graph(P, tris, extra=1).tolil()
        src = len(P)
        for v in level0:
            w = float(np.linalg.norm(P[v] - c))
            g[src, v] = g[v, src] = w
        dist = dijkstra(g.tocsr(), indices=src)[verts]
        ok = dist > 0
        rows["path"].append(float((r[ok] / dist[ok]).max()))
        # Exact geodesics and the Vector Heat log map from the centre inserted into the seed
        # quad's faces (their triangles replaced by a fan round it).
        seed_tris = np.concatenate(
            [
                np.arange(first_tri[f], first_tri[f] + len(face_vertices(f)) - 2)
                for f in tag.level(0)
            ]
        )
        keep = np.ones(len(tris), bool)
        keep[seed_tris] = False
        rim = []
        for f in tag.level(0):
            vs = face_vertices(f)
            rim += [(vs[k], vs[(k + 1) % len(vs)]) for k in range(len(vs))]
        rim_set = {(a, b) for a, b in rim}
        fan = [(a, b, src) for a, b in rim if (b, a) not in rim_set]
        T2 = np.concatenate([tris[keep], np.asarray(fan)])
        P2 = np.vstack([P, c])
        beyond = np.asarray(tag.vertex_levels) >= 2
        try:
            algo = geodesic.PyGeodesicAlgorithmExact(P2, T2.astype(np.int32))
            gd, _ = algo.geodesicDistances(np.array([src]), verts.astype(np.int32))
            gd = np.asarray(gd)
            sel = beyond & np.isfinite(gd) & (gd > 0)
            rows["geo"].append(
                float(np.percentile(np.abs(r[sel] - gd[sel]) / gd[sel], 95))
                if sel.any()
                else np.nan
            )
        except Exception as exc:  # noqa: BLE001 - an oracle that cannot run is reported, not fatal
            rows["geo"].append(np.nan)
            print(f"{name} face {face}: pygeodesic: {exc}")
        try:
            solver = pp3d.MeshVectorHeatSolver(P2, T2)
            logmap = solver.compute_log_map(src)[verts]
            # Away from borders: vertices farther than 3 median edges from every border vertex.
            E = np.concatenate([T2[:, [0, 1]], T2[:, [1, 2]], T2[:, [2, 0]]])
            key = np.minimum(E[:, 0], E[:, 1]) * (len(P2) + 1) + np.maximum(E[:, 0], E[:, 1])
            uniq, count = np.unique(key, return_counts=True)
            border = np.unique(
                np.concatenate(
                    [uniq[count == 1] // (len(P2) + 1), uniq[count == 1] % (len(P2) + 1)]
                )
            )
            far = np.ones(len(verts), bool)
            if len(border):
                d_border = dijkstra(edge_graph(P2, T2), indices=border, min_only=True)[verts]
                far = d_border > 3 * h
            a_ours = np.arctan2(
                np.asarray(tag.vertex_chart)[:, 1], np.asarray(tag.vertex_chart)[:, 0]
            )
            a_vh = np.arctan2(logmap[:, 1], logmap[:, 0])
            sel = beyond & far
            if sel.sum() > 10:
                # The two charts' frames differ by a rotation (and maybe a reflection).
                best = np.inf
                for s in (1, -1):
                    d = a_ours[sel] - s * a_vh[sel]
                    rot = np.angle(np.mean(np.exp(1j * d)))
                    err = np.abs(np.angle(np.exp(1j * (d - rot))))
                    best = min(best, float(np.degrees(np.percentile(err, 95))))
                rows["angle"].append(best)
        except Exception as exc:  # noqa: BLE001
            print(f"{name} face {face}: potpourri3d: {exc}")
        # Region area over box area, a length step of two median edges, 5 levels.
        t5 = topo.tag(int(face), 5, step=2 * h)
        if not t5.hit_boundary:
            tri5 = np.concatenate(
                [
                    np.arange(first_tri[f], first_tri[f] + len(face_vertices(f)) - 2)
                    for f in t5.faces
                ]
            )
            a = (
                np.linalg.norm(
                    np.cross(
                        P[tris[tri5, 1]] - P[tris[tri5, 0]], P[tris[tri5, 2]] - P[tris[tri5, 0]]
                    ),
                    axis=1,
                ).sum()
                / 2
            )
            b = np.asarray(t5.anchor_chart)[-1]
            box = 0.5 * sum(
                b[d, 0] * b[(d + 1) % 4, 1] - b[d, 1] * b[(d + 1) % 4, 0] for d in range(4)
            )
            rows["area"].append(float(a / box))
        rows["order"].append(projected_order_faults(P, lambda f: np.asarray(face_vertices(f)), tag))
        # The wound UV.
        lt = region_triangles(tag, offsets, corners)
        sig, flips = sigma_ratio(P[verts], np.asarray(tag.vertex_uv, np.float64), lt)
        rows["sigma"].append(sig)
        rows["floor"].append(sigma_ratio(P[verts], free_lscm(P[verts], lt), lt)[0])
        rows["flips"].append(flips)
    return rows


def summary(name, rows) -> str:
    def q(key, p, fmt="{:.3f}"):
        xs = np.asarray([x for x in rows[key] if np.isfinite(x)])
        return fmt.format(np.percentile(xs, p)) if len(xs) else "–"

    def lo(key):
        xs = np.asarray(rows[key])
        return f"{xs.min():.3f}" if len(xs) else "–"

    def hi(key):
        xs = np.asarray(rows[key])
        return f"{xs.max():.3f}" if len(xs) else "–"

    area = np.asarray(rows["area"])
    area_text = f"{area.min():.2f}–{area.max():.2f}" if len(area) else "–"
    cells = [
        name,
        str(len(rows["ms"])),
        lo("chord"),
        hi("path"),
        f"{q('geo', 50)} / {q('geo', 100)}",
        f"{q('angle', 50, '{:.1f}')} / {q('angle', 100, '{:.1f}')}",
        area_text,
        str(int(np.sum(rows["order"]))),
        f"{q('sigma', 50)} / {q('sigma', 95)}",
        f"{q('floor', 50)} / {q('floor', 95)}",
        str(int(np.sum(rows["flips"]))),
        f"{q('ms', 50, '{:.2f}')} / {q('ms', 95, '{:.2f}')}",
    ]
    return "| " + " | ".join(cells) + " |"


HEADER = (
    "| mesh | tags | min radius / chord | max radius / edge path"
    " | p95 geodesic error: median / worst tag"
    " | p95 angle error vs Vector Heat (deg): median / worst | region / box area"
    " | order faults (levels 1–4) | UV sigma1/sigma2: median / p95"
    " | free LSCM sigma1/sigma2 (the peer): median / p95 | flipped UV faces"
    " | tag ms: median / p95 |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--out", type=pathlib.Path)
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    lines = [HEADER]
    for name, arrays in sources():
        rows = evaluate(name, arrays, args.seeds, rng)
        lines.append(summary(name, rows))
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
