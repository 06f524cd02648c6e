"""The chart on hard meshes: ``python -m eval.chart [--seeds N] [--out FILE]``.

For each mesh (generated hard scans from ``meshtag.hard_scan``, the bundled spot and suzanne,
and the optional nefertiti, homer and cheburashka from ``out/meshes/`` where
``scripts/fetch_meshes.py`` puts them: an absent one is skipped with a message) and each of N
seed faces, one tag at level 8 with each chart, ``chart="exp"`` (the default) and
``chart="planar"`` (the paper's projection), both with the defaults ``shape="square"``,
``step="seed"``, measured against:

- the chord (straight line) from the seed centre: a geodesic is never shorter;
- the shortest edge path (Dijkstra, scipy) from the seed centre through the level-0 corners;
- exact geodesic distance (MMP, ``pygeodesic``) from the seed centre, inserted as a vertex into
  the seed quad: relative error of vertices beyond the first two levels;
- the polar angle of potpourri3d's Vector Heat log map from the same vertex, after the best
  rotation (and reflection) between the two charts' frames, on vertices beyond the first two
  levels and away from borders (farther than three median edge lengths from every border
  vertex: near one it is no oracle). Vector Heat refuses zero-area triangles (non-finite
  entries), so it is given the mesh without them and without the vertices no triangle uses
  any more, re-indexed; the borders are those of the mesh it is given (a dropped zero-area
  triangle leaves one);
- the exact polar angle, on a few vertices per tag (``--path-angles``, 12; drawn among those
  beyond level 1 in both charts' regions): the direction in which the vertex's MMP shortest
  path leaves the seed centre, projected on the seed plane, as the exp chart places level 0;
  errors after the best rotation (and reflection), the 95th percentile over the vertices of
  all tags pooled (each path is its own MMP propagation, so they are few);
- region area over the area of the last box (5 levels, a length step of twice the median edge
  length, tags that reached no border);
- order: levels 1-4 whose centroids, projected on the seed plane, do not wind once
  counter-clockwise round the seed (seen from outside), or step back by more than 90 degrees;
- the wound UV: area-weighted sigma1/sigma2 and flipped faces, beside the free-boundary LSCM of
  the same region (``eval/lscm.py``, the peer);
- tag time (median of 5).

Vector Heat's own log map is measured as the peer against the same chord, edge-path and MMP
references (on the vertices away from borders). The oracles run in a forked child process each,
so one that crashes (a segmentation fault, not an exception) is reported and the table still
finished. ``eval/exact.py`` measures the charts against the exact log map of a plane, a sphere
cap, a cylinder and a cone; its table is printed after this one.

Needs numpy, scipy, potpourri3d and pygeodesic; pygeodesic wants numpy 2 while bpy wants
numpy 1, so this runs in a virtual environment of its own, outside the repository::

    python3 -m venv /tmp/evalenv
    /tmp/evalenv/bin/pip install numpy scipy potpourri3d pygeodesic maturin
    /tmp/evalenv/bin/maturin build --release -m rust/meshtag-py/Cargo.toml -o /tmp/evalwheel
    /tmp/evalenv/bin/pip install /tmp/evalwheel/meshtag-*.whl
    /tmp/evalenv/bin/python -m eval.chart --seeds 10

It prints Markdown tables (and writes them to ``--out``).
"""

from __future__ import annotations

import argparse
import multiprocessing
import pathlib
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

import meshtag

from . import exact
from . import meshes as named
from .lscm import free_lscm

ROOT = pathlib.Path(__file__).resolve().parent.parent
CHARTS = ("exp", "planar")
PEER = "Vector Heat (peer)"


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


def sources():
    """(name, arrays or None, note): the meshes in table order; an absent optional mesh comes
    with ``None`` and the reason."""
    yield "hard head (relief 1)", meshtag.hard_scan("head", seed=1, faces=30000), ""
    yield "hard face (relief 1)", meshtag.hard_scan("face", seed=1, faces=30000), ""
    yield (
        "hard face (relief 0.3)",
        meshtag.hard_scan("face", seed=2, faces=30000, relief=0.3),
        "",
    )
    for name in ("spot", "suzanne", "nefertiti", "homer", "cheburashka"):
        try:
            m = named.load(name)
        except named.Absent as exc:
            yield name, None, str(exc)
            continue
        yield name, (m.positions, m.offsets, m.corners), ""


def edge_lists(P: np.ndarray, tris: np.ndarray):
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    return e[:, 0], e[:, 1], np.linalg.norm(P[e[:, 0]] - P[e[:, 1]], axis=1)


def graph(rows, cols, w, n: int) -> sp.csr_matrix:
    g = sp.coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
    return g.maximum(g.T)


def border_vertices(T: np.ndarray, n: int) -> np.ndarray:
    """Vertices on an edge that only one triangle of ``T`` uses."""
    E = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    key = np.minimum(E[:, 0], E[:, 1]) * (n + 1) + np.maximum(E[:, 0], E[:, 1])
    uniq, count = np.unique(key, return_counts=True)
    once = uniq[count == 1]
    return np.unique(np.concatenate([once // (n + 1), once % (n + 1)]))


def without_zero_area(P: np.ndarray, T: np.ndarray):
    """The triangles of ``T`` with an area above 1e-12 of the largest's, and the vertices they
    use, re-indexed: (positions, triangles, old index -> new index or -1)."""
    twice = np.linalg.norm(np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]), axis=1)
    T = T[twice > 1e-12 * twice.max()]
    used = np.unique(T)
    remap = np.full(len(P), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return P[used], remap[T], remap


def isolated(fn, *args):
    """``fn(*args)`` in a forked child: (value, None), or (None, why) if it raised or the child
    died."""
    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)

    def child() -> None:
        try:
            send.send((fn(*args), None))
        except Exception as exc:  # noqa: BLE001 - reported to the parent
            send.send((None, f"{type(exc).__name__}: {exc}"))

    proc = ctx.Process(target=child)
    proc.start()
    send.close()
    try:
        out = recv.recv()
    except EOFError:
        out = None
    proc.join()
    return out if out is not None else (None, f"the process died (exit code {proc.exitcode})")


def mmp(P2: np.ndarray, T2: np.ndarray, src: int, targets: np.ndarray, paths: np.ndarray, frame):
    """Exact distances from ``src`` to ``targets``, and the exact log map at the vertices
    ``paths``: each one's MMP distance along the direction in which its shortest path leaves
    ``src``, projected on the seed plane (``frame``: two unit vectors spanning it), as the exp
    chart places the level-0 vertices: (distances, (len(paths), 2))."""
    import pygeodesic.geodesic as geodesic

    algo = geodesic.PyGeodesicAlgorithmExact(P2, T2.astype(np.int32))
    gd, _ = algo.geodesicDistances(np.array([src]), targets.astype(np.int32))
    log = np.full((len(paths), 2), np.nan)
    for k, v in enumerate(paths):
        d, path = algo.geodesicDistance(src, int(v))
        path = np.asarray(path, dtype=np.float64)
        if len(path) < 2 or not np.isfinite(d):
            continue
        if np.linalg.norm(path[-1] - P2[src]) < np.linalg.norm(path[0] - P2[src]):
            path = path[::-1]
        q = path[1] - path[0]
        a = np.arctan2(q @ frame[1], q @ frame[0])
        log[k] = d * np.cos(a), d * np.sin(a)
    return np.asarray(gd, dtype=np.float64), log


def vector_heat(P2: np.ndarray, T2: np.ndarray, src: int, h: float):
    """The log map from ``src`` at every vertex of ``P2`` (nan where potpourri3d is not given
    the vertex) and which vertices are away from borders, on the mesh without zero-area
    triangles."""
    import potpourri3d as pp3d

    Pc, Tc, remap = without_zero_area(P2, T2)
    logmap = pp3d.MeshVectorHeatSolver(Pc, Tc).compute_log_map(int(remap[src]))
    border = border_vertices(Tc, len(Pc))
    far_c = np.ones(len(Pc), bool)
    if len(border):
        rows, cols, w = edge_lists(Pc, Tc)
        far_c = dijkstra(graph(rows, cols, w, len(Pc)), indices=border, min_only=True) > 3 * h
    out = np.full((len(P2), 2), np.nan)
    far = np.zeros(len(P2), bool)
    seen = remap >= 0
    out[seen] = logmap[remap[seen]]
    far[seen] = far_c[remap[seen]]
    return out, far, int(len(T2) - len(Tc))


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


KEYS = (
    *("chord", "path", "geo", "angle", "exact_angle", "area"),
    *("order", "sigma", "floor", "flips", "ms"),
)


def evaluate(name, arrays, seeds: int, rng: np.random.Generator, path_angles: int = 12) -> dict:
    """Per row (each chart and the peer) lists of per-tag measurements, and notes."""
    P, offsets, corners = (np.asarray(a) for a in arrays)
    P = P.astype(np.float64)
    offsets, corners = offsets.astype(np.int64), corners.astype(np.int64)
    topo = meshtag.Topology(P, offsets.astype(np.uint32), corners.astype(np.uint32))
    tris = triangles(offsets, corners)
    face_of_tri = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets) - 2)
    first_tri = np.searchsorted(face_of_tri, np.arange(len(offsets) - 1))

    def face_vertices(f):
        return corners[offsets[f] : offsets[f + 1]]

    def tris_of(faces):
        return np.concatenate(
            [np.arange(first_tri[f], first_tri[f] + len(face_vertices(f)) - 2) for f in faces]
        )

    e = np.linalg.norm(P[tris[:, 0]] - P[tris[:, 1]], axis=1)
    h = float(np.median(e[e > 0]))
    base = edge_lists(P, tris)
    rows = {row: {k: [] for k in KEYS} for row in (*CHARTS, PEER)}
    notes: list[str] = []
    faces = rng.choice(topo.num_faces, size=min(topo.num_faces, seeds * 3), replace=False)
    used = 0
    for face in faces:
        if used == seeds:
            break
        tags = {chart: topo.tag(int(face), 8, chart=chart) for chart in CHARTS}
        exp_tag = tags["exp"]
        if exp_tag.stats["swallowed_component"] or len(exp_tag.faces) < 20:
            continue
        used += 1
        c = np.asarray(exp_tag.seed_center)
        # The seed centre as a new vertex src, joined to the level-0 corners (Dijkstra) and
        # fanned into the seed quad's faces in place of their triangles (MMP, Vector Heat).
        src = len(P)
        level0_faces = exp_tag.level(0)
        level0 = np.unique(np.concatenate([face_vertices(f) for f in level0_faces]))
        w0 = np.linalg.norm(P[level0] - c, axis=1)
        g = graph(
            np.concatenate([base[0], np.full(len(level0), src)]),
            np.concatenate([base[1], level0]),
            np.concatenate([base[2], w0]),
            len(P) + 1,
        )
        path = dijkstra(g, indices=src)
        P2, T2, _ = exact.with_centre(P, tris, c, tris_of(level0_faces))
        targets = np.unique(np.concatenate([np.asarray(t.vertices) for t in tags.values()]))
        # A few vertices beyond level 1 in both regions for the exact (MMP path) angle.
        both = set.intersection(
            *(
                set(np.asarray(t.vertices)[np.asarray(t.vertex_levels) >= 2].tolist())
                for t in tags.values()
            )
        )
        paths = np.sort(list(both))
        paths = rng.choice(paths, size=min(len(paths), path_angles), replace=False)
        n = np.asarray(exp_tag.seed_normal)
        e1 = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        out, why = isolated(mmp, P2, T2, src, targets, paths, (e1, np.cross(n, e1)))
        geo = np.full(len(P2), np.nan)
        exact_log = np.full((len(P2), 2), np.nan)
        if why:
            notes.append(f"face {face}: pygeodesic: {why}")
        else:
            geo[targets] = out[0]
            exact_log[paths] = out[1]
        vh, why = isolated(vector_heat, P2, T2, src, h)
        if why:
            notes.append(f"face {face}: potpourri3d: {why}")
            logmap, far = np.full((len(P2), 2), np.nan), np.zeros(len(P2), bool)
        else:
            logmap, far, dropped = vh
            if dropped:
                notes.append(f"{dropped} zero-area triangles left out for Vector Heat")
        for chart, tag in tags.items():
            row = rows[chart]
            times = []
            for _ in range(5):
                t0 = time.perf_counter()
                topo.tag(int(face), 8, chart=chart)
                times.append(time.perf_counter() - t0)
            row["ms"].append(1e3 * float(np.median(times)))
            verts = np.asarray(tag.vertices)
            chart_xy = np.asarray(tag.vertex_chart)
            r = np.linalg.norm(chart_xy, axis=1)
            chord = np.linalg.norm(P[verts] - c, axis=1)
            ok = chord > 0
            row["chord"].append(float((r[ok] / chord[ok]).min()))
            dist = path[verts]
            ok = dist > 0
            row["path"].append(float((r[ok] / dist[ok]).max()))
            beyond = np.asarray(tag.vertex_levels) >= 2
            gd = geo[verts]
            sel = beyond & np.isfinite(gd) & (gd > 0)
            rel = np.abs(r[sel] - gd[sel]) / gd[sel]
            row["geo"].append(float(np.percentile(rel, 95)) if sel.any() else np.nan)
            sel = beyond & far[verts]
            if sel.sum() > 10:
                err = exact.angle_error(chart_xy[sel], logmap[verts][sel])
                row["angle"].append(float(np.degrees(np.percentile(err, 95))))
            sel = np.isfinite(exact_log[verts, 0])
            if sel.sum() >= 3:
                row["exact_angle"].append(exact.angle_error(chart_xy[sel], exact_log[verts][sel]))
            # Region area over box area, a length step of two median edges, 5 levels.
            t5 = topo.tag(int(face), 5, step=2 * h, chart=chart)
            if not t5.hit_boundary:
                t5_tris = tris_of(t5.faces)
                a = (
                    np.linalg.norm(
                        np.cross(
                            P[tris[t5_tris, 1]] - P[tris[t5_tris, 0]],
                            P[tris[t5_tris, 2]] - P[tris[t5_tris, 0]],
                        ),
                        axis=1,
                    ).sum()
                    / 2
                )
                b = np.asarray(t5.anchor_chart)[-1]
                box = 0.5 * sum(
                    b[d, 0] * b[(d + 1) % 4, 1] - b[d, 1] * b[(d + 1) % 4, 0] for d in range(4)
                )
                row["area"].append(float(a / box))
            row["order"].append(projected_order_faults(P, face_vertices, tag))
            lt = region_triangles(tag, offsets, corners)
            sig, flips = sigma_ratio(P[verts], np.asarray(tag.vertex_uv, np.float64), lt)
            row["sigma"].append(sig)
            row["floor"].append(sigma_ratio(P[verts], free_lscm(P[verts], lt), lt)[0])
            row["flips"].append(flips)
        # The peer on the exp region's vertices away from borders.
        verts = np.asarray(exp_tag.vertices)
        beyond = np.asarray(exp_tag.vertex_levels) >= 2
        sel = far[verts] & np.isfinite(logmap[verts, 0])
        if sel.sum() > 10:
            peer = rows[PEER]
            vs = verts[sel]
            r = np.linalg.norm(logmap[vs], axis=1)
            chord = np.linalg.norm(P[vs] - c, axis=1)
            ok = chord > 0
            peer["chord"].append(float((r[ok] / chord[ok]).min()))
            ok = path[vs] > 0
            peer["path"].append(float((r[ok] / path[vs][ok]).max()))
            sel_exact = np.isfinite(exact_log[verts, 0]) & np.isfinite(logmap[verts, 0])
            if sel_exact.sum() >= 3:
                vs = verts[sel_exact]
                peer["exact_angle"].append(exact.angle_error(logmap[vs], exact_log[vs]))
            vs = verts[sel & beyond]
            gd = geo[vs]
            ok = np.isfinite(gd) & (gd > 0)
            if ok.any():
                r = np.linalg.norm(logmap[vs][ok], axis=1)
                peer["geo"].append(float(np.percentile(np.abs(r - gd[ok]) / gd[ok], 95)))
    return {"rows": rows, "notes": sorted(set(notes)), "h": h}


def summary(name, chart, rows) -> str:
    def q(key, p, fmt="{:.3f}"):
        xs = np.asarray([x for x in rows[key] if np.isfinite(x)])
        return fmt.format(np.percentile(xs, p)) if len(xs) else "–"

    def lo(key):
        xs = np.asarray(rows[key])
        return f"{xs.min():.3f}" if len(xs) else "–"

    def hi(key):
        xs = np.asarray(rows[key])
        return f"{xs.max():.3f}" if len(xs) else "–"

    def both(key, fmt="{:.3f}", p=95):
        if not rows[key]:
            return "–"
        return f"{q(key, 50, fmt)} / {q(key, p, fmt)}"

    def pooled(key):
        if not rows[key]:
            return "–"
        err = np.degrees(np.concatenate(rows[key]))
        return f"{np.percentile(err, 95):.1f} ({len(err)})"

    area = np.asarray(rows["area"])
    area_text = f"{area.min():.2f}–{area.max():.2f}" if len(area) else "–"
    tags = len(rows["ms"]) if rows["ms"] else len(rows["chord"])
    cells = [
        name,
        chart,
        str(tags),
        lo("chord"),
        hi("path"),
        both("geo", p=100),
        both("angle", "{:.1f}", p=100),
        pooled("exact_angle"),
        area_text,
        str(int(np.sum(rows["order"]))) if rows["order"] else "–",
        both("sigma"),
        both("floor"),
        str(int(np.sum(rows["flips"]))) if rows["flips"] else "–",
        both("ms", "{:.2f}"),
    ]
    return "| " + " | ".join(cells) + " |"


HEADER = (
    "| mesh | chart | tags | min radius / chord | max radius / edge path"
    " | p95 geodesic error: median / worst tag"
    " | p95 angle error vs Vector Heat (deg): median / worst"
    " | p95 angle error vs exact (MMP path, deg; vertices) | region / box area"
    " | order faults (levels 1–4) | UV sigma1/sigma2: median / p95"
    " | free LSCM sigma1/sigma2 (the peer): median / p95 | flipped UV faces"
    " | tag ms: median / p95 |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--exact-seeds", type=int, default=10)
    parser.add_argument(
        "--path-angles", type=int, default=12, help="vertices per tag for the exact angle"
    )
    parser.add_argument("--only", nargs="*", help="mesh names (as in the table) to run")
    parser.add_argument("--out", type=pathlib.Path)
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    lines, notes = [HEADER], []
    for name, arrays, absent in sources():
        if args.only and name not in args.only:
            continue
        if arrays is None:
            notes.append(f"- {name}: skipped: {absent}")
            print(notes[-1], flush=True)
            continue
        t0 = time.perf_counter()
        result = evaluate(name, arrays, args.seeds, rng, args.path_angles)
        for chart in (*CHARTS, PEER):
            lines.append(summary(name, chart, result["rows"][chart]))
            print(lines[-1], flush=True)
        notes += [f"- {name}: {n}" for n in result["notes"]]
        print(f"{name}: {time.perf_counter() - t0:.0f} s", flush=True)
    lines += ["", exact.HEADER]
    erng = np.random.default_rng(11)
    for surface in exact.surfaces(erng):
        lines.append(exact.row(surface, exact.measure(surface, args.exact_seeds, erng)))
        print(lines[-1], flush=True)
    text = "\n".join(lines + [""] + notes) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
