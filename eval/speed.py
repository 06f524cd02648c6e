"""Speed, side by side in one run on the nefertiti bust (99,938 triangles).

From the same seed faces (the four landmarks of ``uv.py``), ``LEVELS`` levels: the core's tag
(through the Python binding, as the add-on calls it) against numpy ring growth with as many
rings as give the tag's area (CSR gather, and sparse mat-vec products), scipy's Dijkstra on the
edge graph with a radius (``limit``) of the geodesic disk of the tag's area, potpourri3d's heat
distance (solver build and query separately) and Blender's ``bpy.ops.mesh.select_more`` in Edit
Mode (the same number of rings). Then the add-on's end-to-end Add Wound (``wound.add_wound``
from Edit Mode, the way the operator runs) beside Select More. Medians over repeats.
"""

from __future__ import annotations

import time

import numpy as np
import potpourri3d as pp3d
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from . import landmarks, meshes

LEVELS = 6
REPEATS = 9


def timed(fn, repeats: int = REPEATS) -> tuple[float, object]:
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), out


def run() -> dict:
    import bpy

    from . import blender

    mesh = meshes.load("nefertiti")
    marks = landmarks.find(mesh)
    res: dict = {
        "levels": LEVELS,
        "repeats": REPEATS,
        "mesh": mesh.name,
        "faces": mesh.num_faces,
        "vertices": mesh.num_vertices,
        "seeds": {},
    }
    # One-off builds, each timed on its own.
    res["topology_s"], topo = timed(
        lambda: __import__("meshtag").Topology(mesh.positions, mesh.offsets, mesh.corners), 5
    )
    e = mesh.edges
    w = np.linalg.norm(mesh.positions[e[:, 0]] - mesh.positions[e[:, 1]], axis=1)
    n = mesh.num_vertices

    def graph():
        return sp.csr_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n))

    res["graph_s"], G = timed(graph, 5)

    def adjacency():
        fv = sp.csr_matrix(
            (np.ones(len(mesh.corners), np.int8), (mesh.corner_face, mesh.corners)),
            shape=(mesh.num_faces, n),
        )
        return fv, fv.T.tocsr()

    res["adjacency_s"], _ = timed(adjacency, 5)
    res["heat_build_s"], heat = timed(
        lambda: pp3d.MeshHeatMethodDistanceSolver(mesh.positions, mesh.triangles), 3
    )
    heat.compute_distance(0)  # the first query finishes the factorisation: not a query cost

    blender.empty_scene()
    addon = blender.load_addon()
    wound = __import__(f"{addon.__name__}.wound", fromlist=["wound"])
    obj = blender.make_object(mesh)
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_mode(type="FACE")
    first = True
    for region, mk in marks.items():
        f = mk["face"]
        row: dict = {"face": f}
        row["tag_s"], tag = timed(lambda f=f: topo.tag(f, LEVELS))
        row["tag_faces"] = int(len(tag.faces))
        target = mesh.face_areas[tag.faces].sum()
        ring = meshes.ring_index(mesh, f, 8 * LEVELS)
        ok = ring >= 0
        area = np.cumsum(np.bincount(ring[ok], mesh.face_areas[ok]))
        k = int(np.argmin(np.abs(area - target)))
        row["rings"] = k
        row["ring_faces"] = int((ok & (ring <= k)).sum())
        row["ring_gather_s"], _ = timed(lambda f=f, k=k: meshes.ring_growth(mesh, f, k))
        row["ring_sparse_s"], _ = timed(lambda f=f, k=k: meshes.ring_growth_sparse(mesh, f, k))
        radius = float(np.sqrt(target / np.pi))
        centre = np.asarray(tag.seed_center)
        src = int(np.argmin(np.linalg.norm(mesh.positions - centre, axis=1)))
        row["radius"] = radius
        row["dijkstra_s"], d = timed(
            lambda src=src, r=radius: dijkstra(G, directed=False, indices=src, limit=r)
        )
        row["dijkstra_vertices"] = int(np.isfinite(d).sum())
        row["heat_query_s"], _ = timed(lambda src=src: heat.compute_distance(src), 5)

        def select_more(f=f, k=k):
            blender.select_only_face(obj, f)
            t0 = time.perf_counter()
            for _ in range(k):
                bpy.ops.mesh.select_more()
            return time.perf_counter() - t0

        ts = [select_more() for _ in range(5)]
        row["select_more_s"] = float(np.median(ts))
        row["select_more_faces"] = blender.selected_faces(obj)
        # Add Wound end to end, from Edit Mode; the first call of the run also builds and
        # caches the topology.
        times = []
        for _ in range(5):
            blender.select_only_face(obj, f)
            t0 = time.perf_counter()
            name = wound.add_wound(obj, f, level=LEVELS, region=region, wound_type="laceration")
            times.append(time.perf_counter() - t0)
            wound.remove_wound(obj, name)
        if first:
            res["add_wound_cold_s"] = times[0]
            first = False
        row["add_wound_s"] = float(np.median(times[1:]))
        res["seeds"][region] = row
    bpy.ops.object.mode_set(mode="OBJECT")
    return res


METHODS = (
    ("tag_s", "meshtag `tag` (core, via Python)"),
    ("ring_gather_s", "numpy ring growth, CSR gather (O(region))"),
    ("ring_sparse_s", "numpy/scipy ring growth, sparse mat-vec (O(n) per ring)"),
    ("dijkstra_s", "scipy `dijkstra(limit=r)`"),
    ("heat_query_s", "potpourri3d heat distance, query"),
    ("select_more_s", "Blender `select_more` × rings (Edit Mode)"),
    ("add_wound_s", "add-on Add Wound, end to end (Edit Mode)"),
)


def section4(r: dict) -> list[str]:
    seeds = r["seeds"]
    regions = list(seeds)
    out = [
        "## 4. Speed, side by side in one run",
        "",
        f"nefertiti ({r['faces']:,} triangles, {r['vertices']:,} vertices), from the seed faces "
        f"of section 3, {r['levels']} levels. Ring growth, Select More and Dijkstra are asked for "
        "the same area as the tag (rings: the count whose area is closest; Dijkstra: the "
        "radius of a disk of that area). Median of "
        f"{r['repeats']} repeats (Select More and Add Wound: 5; the heat query: 5), all in "
        "this one process, one after the other. Ratio = time / the core's tag time from the "
        "same face.",
        "",
        "| method | " + " | ".join(f"{k} (ms)" for k in regions) + " | median ratio to tag |",
        "|---|" + "---:|" * (len(regions) + 1),
    ]
    for key, label in METHODS:
        cells = [f"{1e3 * seeds[k][key]:.2f}" for k in regions]
        ratio = np.median([seeds[k][key] / seeds[k]["tag_s"] for k in regions])
        out.append(f"| {label} | " + " | ".join(cells) + f" | **{ratio:.1f}×** |")
    out += [
        "| *(sizes)* tag faces / rings / Select More faces / ring faces | "
        + " | ".join(
            f"{seeds[k]['tag_faces']} / {seeds[k]['rings']} / {seeds[k]['select_more_faces']}"
            f" / {seeds[k]['ring_faces']}"
            for k in regions
        )
        + " | |",
        "",
        "One-off costs on the same mesh (medians): "
        f"meshtag `Topology` {1e3 * r['topology_s']:.0f} ms, scipy edge graph "
        f"{1e3 * r['graph_s']:.0f} ms, face-vertex incidence for ring growth "
        f"{1e3 * r['adjacency_s']:.0f} ms, potpourri3d heat solver build "
        f"{1e3 * r['heat_build_s']:.0f} ms (plus its first query, which finishes the "
        "factorisation and is left out of the query time). "
        f"First Add Wound of the run (builds and caches the add-on's topology): "
        f"{1e3 * r.get('add_wound_cold_s', float('nan')):.0f} ms.",
        "",
    ]
    aw = np.median([seeds[k]["add_wound_s"] / seeds[k]["select_more_s"] for k in regions])
    out += [
        f"Add Wound end to end takes **{aw:.1f}×** the time of the Select More clicks that "
        "give a region of the same area (median over the four faces), and it writes vertex "
        "groups, a face attribute, a UV map, a material and a modifier besides.",
        "",
    ]
    r["_aw_ratio"] = float(aw)
    return out
