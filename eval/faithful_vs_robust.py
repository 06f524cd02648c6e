"""Paper versus robust (faithful against robust mode): the Rust example's failure counts and a
picture of a failure."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

from . import meshes  # noqa: E402

CLASSES = ("holes", "pinched", "disconnected", "order", "missing", "any")
LEVEL_COLOURS = (
    "#f0f0f0 #e41a1c #377eb8 #4daf4a #984ea3 #ff7f00 #ffff33 #a65628 #f781bf #999999"
).split()
COMMAND = "cargo run --release -p meshtag --example evaluate -- {out} {seeds}"


def run_rust(out: pathlib.Path, seeds: int) -> dict:
    """Builds and runs ``examples/evaluate.rs``; returns its JSON."""
    cmd = [
        "cargo",
        "run",
        "--quiet",
        "--release",
        "-p",
        "meshtag",
        "--example",
        "evaluate",
        "--",
        str(out),
        str(seeds),
    ]
    env = dict(os.environ)
    # The Rust example reads the optional meshes from the same folder as this evaluation.
    env["MESHTAG_MESHES"] = str(meshes.external_dir())
    log = out.with_suffix(".log")
    with open(log, "w") as fh:
        subprocess.run(cmd, cwd=meshes.ROOT, check=True, stderr=fh, env=env)
    return json.loads(out.read_text())


def table(data: dict) -> str:
    """Markdown: trials (of N) whose regions R_1..R_8 break, per mesh x mode x chart x shape."""
    n = data["seeds_per_mesh"]
    lines = [
        "| mesh | shape | mode | chart | any | holes | pinches | disconnected | order "
        "| level missing | `check()` fails | median tag (µs) |",
        "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in data["rows"]:
        b = dict(zip(CLASSES, r["broken"], strict=True))
        lines.append(
            f"| {r['mesh']} | {r['shape']} | {r['mode']} | {r['chart']} | "
            f"**{b['any']}** ({100 * b['any'] / n:.0f}%) | {b['holes']} | {b['pinched']} | "
            f"{b['disconnected']} | {b['order']} | {b['missing']} | {r['check_failed']} | "
            f"{r['median_tag_us']:.0f} |"
        )
    return "\n".join(lines)


def summary(data: dict) -> dict[tuple[str, str, str], tuple[int, int]]:
    """(mode, chart, shape) -> (broken trials, trials) summed over meshes."""
    out: dict[tuple[str, str, str], tuple[int, int]] = {}
    for r in data["rows"]:
        k = (r["mode"], r["chart"], r["shape"])
        a, t = out.get(k, (0, 0))
        out[k] = (a + r["broken"][5], t + r["trials"])
    return out


def per_level_table(data: dict) -> str:
    """Faithful mode, all meshes summed: broken regions R_L per level L (any class)."""
    levels = data["levels"]
    acc: dict[tuple[str, str], np.ndarray] = {}
    trials: dict[tuple[str, str], int] = {}
    for r in data["rows"]:
        if r["mode"] != "faithful":
            continue
        k = (r["chart"], r["shape"])
        pl = np.array(r["per_level"])[:, 5]
        acc[k] = acc.get(k, 0) + pl
        trials[k] = trials.get(k, 0) + r["trials"]
    head = "| faithful: chart, shape | " + " | ".join(f"R_{i}" for i in range(1, levels + 1))
    lines = [head + " |", "|---|" + "---:|" * levels]
    for k, v in acc.items():
        cells = " | ".join(f"{100 * x / trials[k]:.0f}%" for x in v)
        lines.append(f"| {k[0]}, {k[1]} | {cells} |")
    return "\n".join(lines)


def prefix_check(data: dict, seeds: int = 50) -> dict:
    """Is R_L of an 8-level tag the region of an L-level tag? (The Rust example reads every
    R_L off one 8-level tag.) Both modes, both charts, seed shape, L = 2 and 5."""
    levels = data["levels"]
    out = {"compared": 0, "different": 0}
    for m in data["meshes"][:2]:
        mesh = meshes.load(m["name"])
        for f in m["seed_faces"][:seeds]:
            for mode in ("faithful", "robust"):
                for chart in ("exp", "planar"):
                    big = mesh.topology.tag(f, levels, mode=mode, chart=chart, shape="seed")
                    for lv in (2, 5):
                        if big.levels_reached < lv:
                            continue  # a border or the end of the mesh came first: no R_L
                        small = mesh.topology.tag(f, lv, mode=mode, chart=chart, shape="seed")
                        a = np.sort(big.faces[: big.level_offsets[lv + 1]])
                        out["compared"] += 1
                        out["different"] += int(not np.array_equal(a, np.sort(small.faces)))
    out["meshes"] = [m["name"] for m in data["meshes"][:2]]
    out["seeds"] = seeds
    return out


# ---------------------------------------------------------------------------------------------
# Picture


def _frame(tag) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = np.asarray(tag.seed_normal, float)
    a = np.asarray(tag.anchor_points[0], float)
    x = a[1] - a[0]
    x -= n * (x @ n)
    x /= np.linalg.norm(x)
    return np.asarray(tag.seed_center, float), x, np.cross(n, x)


def _holes_and_pinches(mesh: meshes.Mesh, region: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Untagged faces enclosed by ``region`` (mask) and vertices where it is pinched."""
    faces = np.nonzero(region)[0]
    # Two rings round the region: untagged faces there not joined (by edges) to its outer
    # frontier are holes.
    near = region.copy()
    for _ in range(3):
        vs = np.unique(np.concatenate([mesh.face(f) for f in np.nonzero(near)[0]]))
        near[np.unique(meshes._gather(mesh.vertex_faces, vs))] = True
    outside = near & ~region
    cand = np.nonzero(outside)[0]
    edge_faces: dict[tuple[int, int], list[int]] = {}
    for f in np.nonzero(near)[0]:
        vs = mesh.face(f)
        for j in range(len(vs)):
            e = tuple(sorted((int(vs[j]), int(vs[(j + 1) % len(vs)]))))
            edge_faces.setdefault(e, []).append(int(f))
    parent = {int(f): int(f) for f in cand}

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    rim = set()
    for fs in edge_faces.values():
        out = [f for f in fs if outside[f]]
        for a, b in zip(out, out[1:], strict=False):
            parent[find(a)] = find(b)
        if len(fs) == 1 and outside[fs[0]]:
            rim.add(fs[0])  # border of the neighbourhood: the outside
    # Faces on the outer edge of ``near`` touch faces beyond it.
    vs_near = np.unique(np.concatenate([mesh.face(f) for f in cand]))
    beyond = meshes._gather(mesh.vertex_faces, vs_near)
    beyond_set = set(beyond[~near[beyond]].tolist())
    for f in cand:
        if any(int(g) in beyond_set for g in meshes._gather(mesh.vertex_faces, mesh.face(f))):
            rim.add(int(f))
    rim_roots = {find(f) for f in rim}
    holes = np.array([f for f in cand if find(int(f)) not in rim_roots], dtype=int)
    # Pinches: a vertex whose region faces form more than one fan.
    pinched = []
    for v in np.unique(np.concatenate([mesh.face(f) for f in faces])):
        fs = [int(f) for f in meshes._gather(mesh.vertex_faces, np.array([v])) if region[f]]
        p = {f: f for f in fs}

        def fnd(x, p=p):
            while p[x] != x:
                x = p[x]
            return x

        for f in fs:
            vs = mesh.face(f)
            j = int(np.nonzero(vs == v)[0][0])
            for w in (vs[(j + 1) % len(vs)], vs[j - 1]):
                for g in edge_faces.get(tuple(sorted((int(v), int(w)))), []):
                    if g in p:
                        p[fnd(f)] = fnd(g)
        if len({fnd(f) for f in fs}) > 1:
            pinched.append(v)
    return holes, np.array(pinched, dtype=int)


def draw_region(ax, mesh: meshes.Mesh, tag, frame, title: str, levels: int) -> dict:
    c, x, y = frame
    lv = np.full(mesh.num_faces, -1)
    lv[tag.faces] = tag.face_levels()
    region = lv >= 0
    holes, pinched = _holes_and_pinches(mesh, region)
    near = region.copy()
    for _ in range(2):
        vs = np.unique(np.concatenate([mesh.face(f) for f in np.nonzero(near)[0]]))
        near[np.unique(meshes._gather(mesh.vertex_faces, vs))] = True
    fs = np.nonzero(near)[0]
    polys, colours = [], []
    hole_set = set(holes.tolist())
    for f in fs:
        p = mesh.positions[mesh.face(f)] - c
        polys.append(np.stack([p @ x, p @ y], 1))
        if f in hole_set:
            colours.append("#000000")
        elif lv[f] >= 0:
            colours.append(LEVEL_COLOURS[1 + lv[f] % (len(LEVEL_COLOURS) - 1)])
        else:
            colours.append(LEVEL_COLOURS[0])
    ax.add_collection(PolyCollection(polys, facecolors=colours, edgecolors="#555555", lw=0.25))
    if len(pinched):
        p = mesh.positions[pinched] - c
        ax.scatter(p @ x, p @ y, s=40, facecolors="none", edgecolors="k", lw=1.5, zorder=3)
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=9)
    return {"holes": len(holes), "pinched": len(pinched)}


def failure_figure(data: dict, out: pathlib.Path, mesh_name: str = "nefertiti") -> dict:
    """A typical faithful failure (the paper's setting: planar chart, seed shape) next to the
    robust result for the same seed face, both 8 levels, projected on the seed plane."""
    ex = [
        e
        for e in data["examples"]
        if e["mesh"] == mesh_name
        and e["mode"] == "faithful"
        and e["chart"] == "planar"
        and e["shape"] == "seed"
        and e["class"] == "holes"
    ] or [e for e in data["examples"] if e["mode"] == "faithful" and e["class"] == "any"]
    e = ex[0]
    mesh = meshes.load(e["mesh"])
    levels = data["levels"]
    opts = {"chart": e["chart"], "shape": e["shape"]}
    faithful = mesh.topology.tag(e["face"], levels, mode="faithful", **opts)
    robust = mesh.topology.tag(e["face"], levels, mode="robust", **opts)
    frame = _frame(robust)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.3))
    info = {"mesh": e["mesh"], "face": e["face"], **opts}
    info["faithful"] = draw_region(
        axes[0], mesh, faithful, frame, f"faithful ({e['chart']}, {e['shape']})", levels
    )
    info["robust"] = draw_region(
        axes[1], mesh, robust, frame, f"robust ({e['chart']}, {e['shape']})", levels
    )
    for ax in axes[1:]:
        ax.set_xlim(axes[0].get_xlim())
        ax.set_ylim(axes[0].get_ylim())
    handles = [plt.Rectangle((0, 0), 1, 1, fc=LEVEL_COLOURS[1 + i]) for i in range(levels + 1)] + [
        plt.Rectangle((0, 0), 1, 1, fc="#000000"),
        plt.Line2D([], [], marker="o", ls="", mfc="none", mec="k"),
    ]
    fig.legend(
        handles,
        [f"level {i}" for i in range(levels + 1)] + ["hole", "pinched vertex"],
        loc="lower center",
        ncol=6,
        fontsize=8,
    )
    fig.suptitle(
        f"{e['mesh']}, seed face {e['face']}, {levels} levels, seen along the seed normal",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return info
