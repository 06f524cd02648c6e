"""Wound UV quality: conformal distortion and flips of ``W_UV`` on the nefertiti bust.

At forehead, cheek, nose and chin (``landmarks.py``) the core tags ``LEVELS`` levels (robust,
square) with ``chart="exp"`` and ``chart="planar"``; ``tag.vertex_uv`` is what the add-on
writes as ``W_UV``. Beside them, potpourri3d's logarithmic map (vector heat method) from the
vertex nearest the tag's seed centre, on the same faces. Per triangle, the map from its 3-D
shape to the 2-D chart has singular values s1 >= s2: the conformal distortion is s1 / s2
(1 = angles kept), area-weighted over the region; a triangle is flipped when the map's
determinant is negative (the chart is counter-clockwise seen from outside, like the mesh).
"""

from __future__ import annotations

import numpy as np
import potpourri3d as pp3d

from . import landmarks, meshes

LEVELS = (3, 6)
CHARTS = ("exp", "planar", "plane_same", "logmap")
# The exp tag's raw chart (``vertex_chart``, before B^L is mapped onto the unit square): in the
# table, not in the figure.
RAW = "exp_chart"


def triangle_maps(mesh: meshes.Mesh, faces: np.ndarray, uv_of) -> tuple[np.ndarray, np.ndarray]:
    """(s1/s2, det) of the 3-D -> 2-D map of each triangle of ``faces`` (triangles only)."""
    tri = np.stack([mesh.face(f) for f in faces])
    p = mesh.positions[tri]
    u = uv_of(tri)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    bx = e1 / np.linalg.norm(e1, axis=1, keepdims=True)
    by = np.cross(n, bx)
    P = np.stack(
        [
            np.stack([(e1 * bx).sum(1), (e2 * bx).sum(1)], 1),
            np.stack([(e1 * by).sum(1), (e2 * by).sum(1)], 1),
        ],
        1,
    )  # (k, 2, 2): columns are the edges in the triangle's own frame
    U = np.stack([u[:, 1] - u[:, 0], u[:, 2] - u[:, 0]], 2)  # (k, 2, 2) columns = uv edges
    J = U @ np.linalg.inv(P)
    s = np.linalg.svd(J, compute_uv=False)
    ratio = s[:, 0] / np.maximum(s[:, 1], 1e-300)
    return ratio, np.linalg.det(J)


def curvature_facts(mesh: meshes.Mesh, faces: np.ndarray, normal: np.ndarray) -> dict:
    """How much the region curves: the largest angle of a face normal from the seed normal,
    and the area the planar projection loses (1 - projected area / surface area)."""
    av = mesh.face_area_vectors[faces]
    a = np.linalg.norm(av, axis=1)
    cos = (av @ normal) / a
    return {
        "max_normal_angle_deg": float(np.degrees(np.arccos(np.clip(cos.min(), -1, 1)))),
        "projected_area_loss": float(1 - np.abs(av @ normal).sum() / a.sum()),
        "back_facing_faces": int((cos < 0).sum()),
    }


def run(figs) -> dict:
    mesh = meshes.load("nefertiti")
    topo = mesh.topology
    marks = landmarks.find(mesh)
    vh = pp3d.MeshVectorHeatSolver(mesh.positions, mesh.triangles)
    out: dict = {"landmarks": marks, "levels": list(LEVELS), "rows": []}
    pictures = {}
    for region, mk in marks.items():
        for lv in LEVELS:
            tags = {c: topo.tag(mk["face"], lv, chart=c) for c in ("exp", "planar")}
            faces = tags["exp"].faces
            centre = np.asarray(tags["exp"].seed_center)
            src = int(np.argmin(np.linalg.norm(mesh.positions - centre, axis=1)))
            logmap = vh.compute_log_map(src)
            facts = curvature_facts(mesh, faces, np.asarray(tags["exp"].seed_normal))
            box = np.asarray(tags["exp"].anchor_points[-1], float)
            side = float(np.mean(np.linalg.norm(box - np.roll(box, 1, axis=0), axis=1)))
            row = {
                "region": region,
                "level": lv,
                "faces": int(len(faces)),
                "box_side": side,
                "planar_faces": int(len(tags["planar"].faces)),
                # faces the raw exponential map folded, before the wound-UV repair
                "exp_chart_folds": int(tags["exp"].stats["uv_flipped"]),
                **facts,
            }
            maps = {}
            for c in (*CHARTS, RAW):
                if c == "logmap":
                    uv_of = lambda tri, L=logmap: L[tri]  # noqa: E731
                    fs = faces
                elif c == "plane_same":
                    # The seed plane, on the faces of the exp tag (the same region as exp).
                    n = np.asarray(tags["exp"].seed_normal, float)
                    a0 = np.asarray(tags["exp"].anchor_points[0], float)
                    bx = a0[1] - a0[0]
                    bx -= n * (bx @ n)
                    bx /= np.linalg.norm(bx)
                    by = np.cross(n, bx)
                    rel = mesh.positions - centre
                    plane = np.stack([rel @ bx, rel @ by], 1)
                    uv_of = lambda tri, P=plane: P[tri]  # noqa: E731
                    fs = faces
                else:
                    t = tags["exp" if c == RAW else c]
                    uv = np.asarray(t.vertex_chart if c == RAW else t.vertex_uv, float)
                    verts = np.asarray(t.vertices)
                    uv_of = lambda tri, verts=verts, uv=uv: uv[np.searchsorted(verts, tri)]  # noqa: E731
                    fs = t.faces
                ratio, det = triangle_maps(mesh, fs, uv_of)
                flipped = det < 0
                if c == "logmap" and flipped.mean() > 0.5:
                    # potpourri3d's log map may come out mirrored: orient it by its majority.
                    flipped = ~flipped
                    row["logmap_mirrored"] = True
                area = mesh.face_areas[fs]
                row[c] = {
                    "distortion": float((ratio * area).sum() / area.sum()),
                    "distortion_p95": float(np.percentile(ratio, 95)),
                    "flipped": int(flipped.sum()),
                    "flipped_area": float(area[flipped].sum() / area.sum()),
                }
                maps[c] = (fs, uv_of, flipped)
            out["rows"].append(row)
            if lv == max(LEVELS):
                pictures[region] = maps
    figure(mesh, pictures, figs / "uv_layouts.png")
    return out


def figure(mesh, pictures, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    regions = list(pictures)
    fig, axes = plt.subplots(len(CHARTS), len(regions), figsize=(3 * len(regions), 11.5))
    for j, region in enumerate(regions):
        for i, c in enumerate(CHARTS):
            ax = axes[i, j]
            fs, uv_of, flipped = pictures[region][c]
            tri = np.stack([mesh.face(f) for f in fs])
            uv = uv_of(tri)
            col = np.where(flipped, "#e41a1c", "#cfe3f5")
            ax.add_collection(PolyCollection(uv, facecolors=col, edgecolors="#333333", lw=0.2))
            ax.autoscale_view()
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{region}: {c} ({int(flipped.sum())} flipped)", fontsize=9)
    fig.suptitle(
        f"wound UV of the level-{max(LEVELS)} region (red: flipped triangles)", fontsize=10
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def section3(r: dict) -> list[str]:
    marks = r["landmarks"]
    out = [
        "## 3. Wound UV quality at forehead, cheek, nose and chin",
        "",
        "Points on the nefertiti bust, found from the geometry (`eval/landmarks.py`): the bust "
        "stands along +z and looks along −y. The nose tip is the most forward vertex (smallest "
        "y) near the mid-plane x = 0 in the head's height band; the forehead is the most "
        "forward mid-plane vertex 48–56 units (mm) above the nose tip, above the brows and "
        "below the crown; the "
        "chin the most forward mid-plane vertex 40–80 below it; the cheek the most forward "
        "vertex on the plane x = +35 (±4), 5–20 below the nose tip. The seed face is the face "
        "whose centroid is nearest that vertex:",
        "",
        "| region | vertex | point (x, y, z) | seed face |",
        "|---|---:|---|---:|",
    ]
    for k, m in marks.items():
        p = ", ".join(f"{c:.1f}" for c in m["point"])
        out.append(f"| {k} | {m['vertex']} | ({p}) | **{m['face']}** |")
    out += [
        "",
        "Robust mode, square shape; `exp` and `planar` are `tag.vertex_uv` (what the add-on "
        "writes as `W_UV`), `logmap` is potpourri3d's `MeshVectorHeatSolver.compute_log_map` "
        "from the vertex nearest the seed centre, evaluated on the faces of the exp tag. The "
        "planar chart's tag covers other faces than the exp tag (it never accepts a face "
        "turned away from the seed normal), so *plane on exp's faces* projects exactly the exp "
        "region on the seed plane: the like-for-like comparison. "
        "Distortion = area-weighted mean of σ1/σ2 over the region's triangles (1 is "
        "conformal; 95th percentile in brackets); *flipped* = triangles whose map has a "
        "negative determinant (count, and share of the region's area). *Box side* is the mean "
        "side of the outermost level box B^L in space (the scan is in millimetres). "
        "*Curvature* is the largest angle between a region face's normal "
        "and the seed normal, and the share of surface area the plane projection loses. "
        "The last column is the exp tag's raw chart (`tag.vertex_chart`), before the wound "
        "UV maps the box B^L onto the unit square: the box's anchors snap to vertices, so B^L "
        "is not quite a square, and mapping its corners onto the square's corners stretches "
        "the UV by as much as the box's sides differ (typically ±5–10 %); the raw chart also "
        "still has the folds the wound UV repairs.",
        "",
        "| region | levels | box side (mm) | faces (exp / planar) "
        "| curvature: max normal angle, area lost "
        "| exp distortion | exp flipped | planar distortion | planar flipped "
        "| plane on exp's faces: distortion | flipped "
        "| logmap distortion | logmap flipped "
        "| exp chart before the square: distortion | flipped |",
        "|---|---:|---:|---|---|---|---:|---|---:|---|---:|---|---:|---|---:|",
    ]
    for row in r["rows"]:
        cells = []
        for c in (*CHARTS, RAW):
            d = row[c]
            cells.append(f"{d['distortion']:.3f} ({d['distortion_p95']:.2f})")
            cells.append(f"{d['flipped']} ({100 * d['flipped_area']:.1f}%)")
        out.append(
            f"| {row['region']} | {row['level']} | {row['box_side']:.0f} | "
            f"{row['faces']} / {row['planar_faces']} | "
            f"{row['max_normal_angle_deg']:.0f}°, {100 * row['projected_area_loss']:.0f}% | "
            + " | ".join(cells)
            + " |"
        )
    exp_flips = sum(row["exp"]["flipped"] for row in r["rows"])
    flip_rows = [
        f"{row['region']} L{row['level']} ({row['exp']['flipped']})"
        for row in r["rows"]
        if row["exp"]["flipped"]
    ]
    same_worse = [
        f"{row['region']} L{row['level']} ({row['exp']['distortion']:.3f} against "
        f"{row['plane_same']['distortion']:.3f}; the projection loses "
        f"{100 * row['projected_area_loss']:.0f}% of the area there"
        + (
            f" and folds {row['plane_same']['flipped']} triangles"
            if row["plane_same"]["flipped"]
            else ""
        )
        + ")"
        for row in r["rows"]
        if row["exp"]["distortion"] > row["plane_same"]["distortion"]
    ]
    tag_worse = [
        f"{row['region']} L{row['level']}"
        for row in r["rows"]
        if row["exp"]["distortion"] > row["planar"]["distortion"]
    ]
    log_better = sum(row["logmap"]["distortion"] < row["exp"]["distortion"] for row in r["rows"])
    raw_folds = sum(row.get("exp_chart_folds", 0) for row in r["rows"])
    out += [
        "",
        f"- Faces the raw exponential map folds, all rows: **{raw_folds}**; the wound UV "
        "(`vertex_uv`, what the add-on writes) repairs them and polishes the repaired part "
        'back towards conformal (README, "How it works").',
        f"- Flipped triangles in the exp chart, all rows: **{exp_flips}**"
        + (f" ({', '.join(flip_rows)})." if flip_rows else "."),
        "- Like for like (the plane on the exp region's own faces), the exp chart is less "
        f"distorted in {len(r['rows']) - len(same_worse)} of {len(r['rows'])} rows"
        + (f"; more distorted in {', '.join(same_worse)}." if same_worse else "."),
        "- Against the planar chart's own tag (another set of faces: it drops faces turned "
        "away from the seed, and where the skin slopes away the projection shortens "
        "distances, so the same box takes more faces), the exp chart is more distorted in "
        + (", ".join(tag_worse) if tag_worse else "no row")
        + ".",
        f"- The heat-method log map is less distorted than the exp chart in {log_better} of "
        f"{len(r['rows'])} rows.",
        "- The raw exp chart, before its box is mapped onto the square, is less distorted "
        "than the plane on the same faces in "
        f"{sum(row[RAW]['distortion'] < row['plane_same']['distortion'] for row in r['rows'])} "
        f"of {len(r['rows'])} rows"
        + "".join(
            f"; in {row['region']} L{row['level']} {row[RAW]['distortion']:.3f} against the "
            f"plane's {row['plane_same']['distortion']:.3f}"
            for row in r["rows"]
            if row["exp"]["distortion"] > row["plane_same"]["distortion"]
        )
        + ".",
        "",
        "![wound UV layouts](eval/uv_layouts.png)",
        "",
        f"The level-{max(r['levels'])} UV layouts (rows: exp, planar tag, plane on exp's "
        "faces, log map; one column per region; red = flipped).",
        "",
    ]
    if any(row.get("logmap_mirrored") for row in r["rows"]):
        out += [
            "(potpourri3d's log map came out mirrored relative to the mesh orientation; it is "
            "oriented by its majority before counting flips.)",
            "",
        ]
    return out
