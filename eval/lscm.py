"""The free-boundary least-squares conformal map (LSCM, Lévy et al. 2002) of a triangulated
disk: the peer the wound UV's distortion is measured against.

Among maps of a region onto the plane linear on each triangle it has the least area-weighted
conformal energy, with no boundary prescribed: its sigma1 / sigma2 is about the floor for the
wound UV (which also has to place the region on the unit square), not exactly, since it
minimises the squared energy rather than the ratio. Two
vertices (the farthest pair) are pinned; triangles of (near) zero area are left out.

``square_lscm`` is the same energy with the rim on the unit square's sides (corners pinned,
each rim vertex sliding on its side): what a wound UV that kept the square exactly would cost.
``python -m eval.lscm`` prints both beside the wound UV on the hard scans.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl


def energy_matrix(P: np.ndarray, tris: np.ndarray) -> sp.csr_matrix:
    """M with ``|M uv|^2`` the area-weighted conformal energy, uv as (x0, y0, x1, y1, ...)."""
    a, b, c = P[tris[:, 0]], P[tris[:, 1]], P[tris[:, 2]]
    e, f = b - a, c - a
    normal = np.cross(e, f)
    twice = np.linalg.norm(normal, axis=1)
    keep = twice > 1e-12 * twice.max()
    tris, e, f, normal, twice = tris[keep], e[keep], f[keep], normal[keep], twice[keep]
    s00 = np.linalg.norm(e, axis=1)
    x = e / s00[:, None]
    y = np.cross(normal / twice[:, None], x)
    s01, s11 = (f * x).sum(1), (f * y).sum(1)
    i00, i01, i11 = 1 / s00, -s01 / (s00 * s11), 1 / s11
    zero = np.zeros_like(i00)
    # Rows (a - d) and (b + c) of each triangle's anti-conformal part, over (x0, y0, .., y2).
    r0 = np.stack([-i00, i01 + i11, i00, -i01, zero, -i11], 1)
    r1 = np.stack([-(i01 + i11), -i00, i01, i00, i11, zero], 1)
    w = np.sqrt(twice / 2)[:, None]
    cols = np.stack([2 * tris[:, 0], 2 * tris[:, 0] + 1, 2 * tris[:, 1], 2 * tris[:, 1] + 1,
                     2 * tris[:, 2], 2 * tris[:, 2] + 1], 1)  # fmt: skip
    k = len(tris)
    rows = np.repeat(np.arange(2 * k), 6)
    return sp.csr_matrix(
        (np.concatenate([w * r0, w * r1]).ravel(), (rows, np.concatenate([cols, cols]).ravel())),
        shape=(2 * k, 2 * len(P)),
    )


def solve(M: sp.csr_matrix, used: np.ndarray, fixed: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The least-squares uv with the coordinates ``fixed`` at ``values``, (n, 2)."""
    free = np.setdiff1d(np.concatenate([2 * used, 2 * used + 1]), fixed)
    Mf = M[:, free]
    x = spl.spsolve((Mf.T @ Mf).tocsc(), -(Mf.T @ (M[:, fixed] @ values)))
    uv = np.zeros(M.shape[1])
    uv[fixed], uv[free] = values, x
    return uv.reshape(-1, 2)


def free_lscm(P: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """(n, 2) UV of the vertices ``P`` (n, 3) of the triangles ``tris`` (k, 3)."""
    M = energy_matrix(P, tris)
    used = np.unique(tris)
    far = np.linalg.norm(P[used] - P[used].mean(0), axis=1)
    p0 = used[np.argmax(far)]
    p1 = used[np.argmax(np.linalg.norm(P[used] - P[p0], axis=1))]
    fixed = np.array([2 * p0, 2 * p0 + 1, 2 * p1, 2 * p1 + 1])
    return solve(M, used, fixed, np.array([0.0, 0.0, 1.0, 0.0]))


def rim_loop(tris: np.ndarray) -> np.ndarray:
    """The boundary loop of a triangulated disk, in the triangles' winding."""
    directed = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    inner = {(a, b) for a, b in directed.tolist()}
    after = {a: b for a, b in directed.tolist() if (b, a) not in inner}
    start = next(iter(after))
    loop = [start]
    while after[loop[-1]] != start:
        loop.append(after[loop[-1]])
    if len(loop) != len(after):
        raise ValueError("the region's rim is not one loop")
    return np.asarray(loop)


def square_lscm(P: np.ndarray, tris: np.ndarray, near: np.ndarray) -> np.ndarray:
    """The conformal energy's minimiser with the rim on the unit square's sides: the rim vertices
    nearest the square's corners in ``near`` (n, 2; e.g. the wound UV) pinned on them, the rim
    between two corners sliding on that side."""
    rim = rim_loop(tris)
    squares = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    at = [int(np.argmin(np.linalg.norm(near[rim] - c, axis=1))) for c in squares]
    k = len(rim)
    rel = [(a - at[0]) % k for a in at]
    if rel != sorted(rel) or len(set(rel)) != 4:
        raise ValueError("the corners are not four in counter-clockwise order on the rim")
    fixed: dict[int, float] = {}
    for step in range(k):
        v = int(rim[(at[0] + step) % k])
        if step in rel:
            fixed[2 * v], fixed[2 * v + 1] = squares[rel.index(step)]
            continue
        side = max(d for d in range(4) if rel[d] <= step)
        # side 0: y = 0, 1: x = 1, 2: y = 1, 3: x = 0
        fixed[2 * v + (1 if side in (0, 2) else 0)] = 0.0 if side in (0, 3) else 1.0
    keys = np.array(sorted(fixed))
    return solve(energy_matrix(P, tris), np.unique(tris), keys, np.array([fixed[i] for i in keys]))


def main() -> None:
    import meshtag

    from .chart import region_triangles, sigma_ratio

    def q(xs):
        return f"{np.median(xs):.3f} / {np.percentile(xs, 95):.3f}"

    print(
        "| hard scan | tags | wound UV sigma1/sigma2 | free LSCM (the peer)"
        " | LSCM, rim on the square | wound UV rim off the square's sides (largest per tag) |"
    )
    print("|---|---|---|---|---|---|")
    for kind, relief in (("head", 1.0), ("face", 1.0), ("face", 0.3), ("head", 0.0)):
        arrays = meshtag.hard_scan(kind, seed=1, faces=30000, relief=relief)
        P, offsets, corners = (np.asarray(a) for a in arrays)
        P = P.astype(np.float64)
        topo = meshtag.Topology(P, offsets, corners)
        rng = np.random.default_rng(0)
        rows: tuple[list, list, list, list] = ([], [], [], [])
        for face in rng.choice(topo.num_faces, 80, replace=False):
            if len(rows[3]) == 12:
                break
            tag = topo.tag(int(face), 8)
            if tag.stats["swallowed_component"] or len(tag.faces) < 20:
                continue
            verts = np.asarray(tag.vertices)
            tris = region_triangles(tag, offsets, corners)
            local, uv = P[verts], np.asarray(tag.vertex_uv, np.float64)
            maps = (uv, free_lscm(local, tris), square_lscm(local, tris, uv))
            for row, mapped in zip(rows[:3], maps, strict=True):
                row.append(sigma_ratio(local, mapped, tris)[0])
            r = uv[rim_loop(tris)]
            rows[3].append(float(np.minimum(np.abs(r), np.abs(r - 1)).min(axis=1).max()))
        name = f"{kind}, relief {relief:g}"
        cells = [name, str(len(rows[3])), *(q(r) for r in rows)]
        print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
