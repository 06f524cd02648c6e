"""Forehead, cheek, nose and chin of the nefertiti bust, found from the geometry.

The bust stands along +z and looks along -y (its nose is the vertex of smallest y). With
``w`` = a tenth of the bust's width along x:

- nose: among vertices within ``w`` of the mid-plane x = 0 and in the head's height band
  (the upper half of the bust below the crown's top), the one of smallest y (most forward);
- chin: within ``w / 2`` of the mid-plane and 40 to 80 units below the nose tip
  (the scan is in millimetres), the most forward vertex;
- forehead: within ``w / 2`` of the mid-plane and 48 to 56 units above the nose tip, the most
  forward vertex: above the brows (the eyes are about 30 above the nose tip) and below the
  crown's front edge (about 60 above it, where the faces become five times larger);
- cheek: within 4 units of the plane x = +35 and 5 to 20 units below the nose tip, the most
  forward vertex.

The seed face of each is the face whose centroid is nearest that vertex.
"""

from __future__ import annotations

import numpy as np

from . import meshes

REGIONS = ("forehead", "cheek", "nose", "chin")


def find(mesh: meshes.Mesh | None = None) -> dict[str, dict]:
    mesh = mesh or meshes.load("nefertiti")
    v = mesh.positions
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    w = 0.1 * (x.max() - x.min())
    zmid = 0.5 * (z.min() + z.max())
    band = (np.abs(x) < w) & (z > zmid - 0.1 * (z.max() - z.min())) & (z < zmid + 60)
    nose = np.nonzero(band)[0][np.argmin(y[band])]
    nz = z[nose]

    def forward(mask) -> int:
        idx = np.nonzero(mask)[0]
        return int(idx[np.argmin(y[idx])])

    mid = np.abs(x) < w / 2
    pts = {
        "forehead": forward(mid & (z > nz + 48) & (z < nz + 56)),
        "cheek": forward((np.abs(x - 35) < 4) & (z < nz - 5) & (z > nz - 20)),
        "nose": int(nose),
        "chin": forward(mid & (z < nz - 40) & (z > nz - 80)),
    }
    out = {}
    for name in REGIONS:
        p = v[pts[name]]
        face = int(np.argmin(np.linalg.norm(mesh.centroids - p, axis=1)))
        out[name] = {"vertex": pts[name], "point": p.tolist(), "face": face}
    return out


if __name__ == "__main__":
    for k, d in find().items():
        print(k, d)
