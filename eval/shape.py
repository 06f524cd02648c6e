"""Shape: anisotropy of the tagged region and IoU with a geodesic disk of equal area.

For every seed face of the paper-versus-robust run (robust mode, exp chart, ``LEVELS``
levels): the region of ``shape="seed"``, of ``shape="square"``, and of Blender-style ring
growth (Select More ``LEVELS`` times from the seed face). The reference is potpourri3d's
heat-method distance from the seed face's vertices: the geodesic disk of the same area is the
set of faces nearest the seed (by the mean distance of their vertices) whose area adds up to
the region's.
"""

from __future__ import annotations

import numpy as np
import potpourri3d as pp3d

from . import meshes

LEVELS = 5
METHODS = ("seed", "square", "rings", "rings_eq")
LABELS = {
    "seed": 'shape="seed"',
    "square": 'shape="square"',
    "rings": "Select More",
    "rings_eq": "Select More, equal area",
}


def anisotropy(mesh: meshes.Mesh, mask: np.ndarray) -> float:
    """Ratio of the principal extents of the region in its tangent plane.

    Area-weighted second moment of the face centroids, projected on the plane normal to the
    region's area-weighted normal; the ratio is sqrt(largest / smallest eigenvalue).
    """
    fs = np.nonzero(mask)[0]
    a = mesh.face_areas[fs]
    c = mesh.centroids[fs]
    n = mesh.face_area_vectors[fs].sum(0)
    n /= np.linalg.norm(n)
    x = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    mu = (a[:, None] * c).sum(0) / a.sum()
    p = np.stack([(c - mu) @ x, (c - mu) @ y], 1)
    cov = (a[:, None, None] * p[:, :, None] * p[:, None, :]).sum(0) / a.sum()
    ev = np.linalg.eigvalsh(cov)
    return float(np.sqrt(ev[1] / max(ev[0], 1e-300)))


def disk_iou(mesh: meshes.Mesh, order: np.ndarray, cum_area: np.ndarray, mask: np.ndarray):
    """IoU (by area) of ``mask`` with the geodesic disk of equal area."""
    area = mesh.face_areas[mask].sum()
    k = int(np.searchsorted(cum_area, area))
    # The prefix of k + 1 faces reaches the area, k faces stay below it: take the closer.
    if k < len(cum_area) and (k == 0 or cum_area[k] - area < area - cum_area[k - 1]):
        k += 1
    disk = np.zeros(mesh.num_faces, bool)
    disk[order[:k]] = True  # the k nearest faces
    inter = mesh.face_areas[disk & mask].sum()
    union = mesh.face_areas[disk | mask].sum()
    return float(inter / union)


def run(seeds: dict[str, list[int]] | None, figs) -> dict:
    out: dict = {"levels": LEVELS, "meshes": {}}
    for name in meshes.available():
        mesh = meshes.load(name)
        faces = (seeds or {}).get(name) or list(
            np.random.default_rng(0).integers(0, mesh.num_faces, 100)
        )
        solver = pp3d.MeshHeatMethodDistanceSolver(mesh.positions, mesh.triangles)
        topo = mesh.topology
        res = {m: {"anisotropy": [], "iou": [], "faces": []} for m in METHODS}
        for f in faces:
            f = int(f)
            dist = solver.compute_distance_multisource([int(v) for v in mesh.face(f)])
            fd = np.bincount(mesh.corner_face, dist[mesh.corners], minlength=mesh.num_faces)
            fd /= mesh.sizes
            order = np.argsort(fd, kind="stable")
            cum = np.cumsum(mesh.face_areas[order])
            regions = {
                "seed": meshes.tag_mask(mesh, topo.tag(f, LEVELS, shape="seed")),
                "square": meshes.tag_mask(mesh, topo.tag(f, LEVELS, shape="square")),
            }
            ring = meshes.ring_index(mesh, f, 4 * LEVELS)
            regions["rings"] = (ring >= 0) & (ring <= LEVELS)
            # As many rings as make the area closest to the square tag's.
            target = mesh.face_areas[regions["square"]].sum()
            ok = ring >= 0
            ring_area = np.cumsum(np.bincount(ring[ok], mesh.face_areas[ok]))
            k = int(np.argmin(np.abs(ring_area - target)))
            regions["rings_eq"] = ok & (ring <= k)
            for m, mask in regions.items():
                res[m]["anisotropy"].append(anisotropy(mesh, mask))
                res[m]["iou"].append(disk_iou(mesh, order, cum, mask))
                res[m]["faces"].append(int(mask.sum()))
        out["meshes"][name] = {"seeds": len(faces), **res}
    figure(out, figs / "shape.png")
    return out


def _stats(xs) -> tuple[float, float, float]:
    q = np.percentile(np.asarray(xs, float), [25, 50, 75])
    return float(q[0]), float(q[1]), float(q[2])


def figure(out: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, key, label in (
        (axes[0], "anisotropy", "anisotropy (principal extent ratio, 1 = round)"),
        (axes[1], "iou", "IoU with the geodesic disk of equal area"),
    ):
        data, labels = [], []
        for m in METHODS:
            data.append(np.concatenate([out["meshes"][n][m][key] for n in out["meshes"]]))
            labels.append(LABELS[m].replace(", ", ",\n"))
        ax.boxplot(data, showfliers=False)
        ax.set_xticks(range(1, len(labels) + 1), labels)
        ax.set_title(label, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"all meshes and seeds, {out['levels']} levels / rings", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def section2(r: dict) -> list[str]:
    lv = r["levels"]
    out = [
        "## 2. Shape: how round is the region, how close to a geodesic disk?",
        "",
        f"For the same seed faces as section 1 (robust mode, exp chart, {lv} levels): the region "
        f'of `shape="seed"` (the paper), of `shape="square"` (the default) and of '
        f"Blender-style ring growth (faces sharing a vertex, i.e. Select More {lv} times from "
        "the seed face; numpy CSR gather in `eval/meshes.py`), and ring growth continued to the "
        "number of rings whose area is closest to the square tag's (*equal area*: the IoU of a "
        "small region is lower just because its rim is a larger share of its area, so that "
        "column is the fair comparison with `square`). **Anisotropy** is the ratio of "
        "the principal extents of the region in its tangent plane: the square root of the "
        "eigenvalue ratio of the area-weighted second moment of the face centroids, projected "
        "on the plane normal to the region's mean normal (1 = round or square). **IoU** is the "
        "area-weighted intersection over union with the geodesic disk of the same area round "
        "the seed face (heat-method distance from the seed face's vertices, potpourri3d "
        "`MeshHeatMethodDistanceSolver.compute_distance_multisource`; suzanne's quads are "
        "fan-triangulated for it). Median [25th–75th percentile]:",
        "",
        "| mesh | seeds | "
        + " | ".join(f"anisotropy {LABELS[m]}" for m in METHODS)
        + " | "
        + " | ".join(f"IoU {LABELS[m]}" for m in METHODS)
        + " | median faces |",
        "|---|---:|" + "---|" * (2 * len(METHODS) + 1),
    ]

    def fmt(xs, p=2):
        a, b, c = _stats(xs)
        return f"{b:.{p}f} [{a:.{p}f}–{c:.{p}f}]"

    allm = {m: {"anisotropy": [], "iou": [], "faces": []} for m in METHODS}
    for name, d in r["meshes"].items():
        for m in METHODS:
            for k in allm[m]:
                allm[m][k] += d[m][k]
        out.append(
            f"| {name} | {d['seeds']} | "
            + " | ".join(fmt(d[m]["anisotropy"]) for m in METHODS)
            + " | "
            + " | ".join(fmt(d[m]["iou"]) for m in METHODS)
            + " | "
            + " / ".join(f"{np.median(d[m]['faces']):.0f}" for m in METHODS)
            + " |"
        )
    out.append(
        "| **all** | "
        + str(sum(d["seeds"] for d in r["meshes"].values()))
        + " | "
        + " | ".join(f"**{fmt(allm[m]['anisotropy'])}**" for m in METHODS)
        + " | "
        + " | ".join(f"**{fmt(allm[m]['iou'])}**" for m in METHODS)
        + " | "
        + " / ".join(f"{np.median(allm[m]['faces']):.0f}" for m in METHODS)
        + " |"
    )
    share = {m: float(np.mean(np.asarray(allm[m]["anisotropy"]) > 1.5)) for m in METHODS}
    out += [
        "",
        "Share of regions more than 1.5 times longer than wide: "
        + ", ".join(f"{m} {100 * v:.0f}%" for m, v in share.items())
        + ".",
        "",
        "![shape box plots](eval/shape.png)",
        "",
    ]
    r["_summary"] = {m: {k: _stats(allm[m][k])[1] for k in ("anisotropy", "iou")} for m in METHODS}
    return out
