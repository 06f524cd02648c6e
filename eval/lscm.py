"""The free-boundary least-squares conformal map (LSCM, Lévy et al. 2002) of a triangulated
disk: the peer the wound UV's distortion is measured against.

No map of a region onto the plane that is linear on each triangle does much better than this
in area-weighted conformal energy, with or without a prescribed boundary: its sigma1 / sigma2
is the floor for the wound UV, which also has to place the region on the unit square. Two
vertices (the farthest pair) are pinned; triangles of (near) zero area are left out.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl


def free_lscm(P: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """(n, 2) UV of the vertices ``P`` (n, 3) of the triangles ``tris`` (k, 3)."""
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
    M = sp.csr_matrix(
        (np.concatenate([w * r0, w * r1]).ravel(), (rows, np.concatenate([cols, cols]).ravel())),
        shape=(2 * k, 2 * len(P)),
    )
    used = np.unique(tris)
    far = np.linalg.norm(P[used] - P[used].mean(0), axis=1)
    p0 = used[np.argmax(far)]
    p1 = used[np.argmax(np.linalg.norm(P[used] - P[p0], axis=1))]
    fixed = np.array([2 * p0, 2 * p0 + 1, 2 * p1, 2 * p1 + 1])
    values = np.array([0.0, 0.0, 1.0, 0.0])
    free = np.setdiff1d(np.concatenate([2 * used, 2 * used + 1]), fixed)
    Mf = M[:, free]
    x = spl.spsolve((Mf.T @ Mf).tocsc(), -(Mf.T @ (M[:, fixed] @ values)))
    uv = np.zeros(2 * len(P))
    uv[fixed], uv[free] = values, x
    return uv.reshape(-1, 2)
