"""How well the facial regions found on the geometry (``addon/regions.py``) agree with the
generated head's ``truth_region``, on every head the region tests use.

    .venv/bin/python bench/bench_regions.py

Per head: the fraction of the truth's facial faces given their true region, the skin/not-skin
agreement over all faces, the lowest per-region IoU, and the time ``find_regions`` took.
The heads: ``blend_fixtures/head.blend`` as it is, turned and scaled (seeds 4 and 7), stretched
per axis (the three stretches of ``test_regions_on_a_stretched_head_turned_and_scaled``) and
re-meshed by Blender's Decimate at 0.3 and 0.1 (``test_regions_on_a_decimated_copy_of_the_head``).
Then the hard scans the tests use (``meshtag.hard_scan("head")``, seeds 0-3 and 5, up given),
which have no truth: the share of their faces found facial, the regions found, the lips'
landmarks, and how many faces keep their region on a copy turned and scaled (seed 2, x250).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))


def main() -> int:
    import bpy
    from conftest import FIXTURES, bpy_free
    from test_dataset_regions import decimated, faces_and_truth, pairs_of, rotation, stretched

    regions = bpy_free("regions")
    names = regions.REGIONS

    def report(label, centres, normals, areas, truth, truth_skin=None):
        for how in ("template", "grown"):
            one(f"{label} {how}", centres, normals, areas, truth, truth_skin,
                None if how == "template" else pairs)  # fmt: skip

    def one(label, centres, normals, areas, truth, truth_skin, pairs):
        t = time.perf_counter()
        found, _ = regions.find_regions(centres, normals, areas, pairs=pairs)
        took = time.perf_counter() - t
        face = truth >= 0
        right = float((found[face] == truth[face]).mean())
        skin = truth >= 0 if truth_skin is None else truth_skin == 1
        split = float(((found >= 0) == skin).mean())
        ious = []
        for i in range(len(names)):
            union = ((found == i) | (truth == i)).sum()
            ious.append(((found == i) & (truth == i)).sum() / union if union else 1.0)
        worst = int(np.argmin(ious))
        print(f"{label:43s} {len(truth):7d} faces  right {right:.3f}  skin {split:.3f}  "
              f"min IoU {ious[worst]:.2f} ({names[worst]})  {took:.2f} s")  # fmt: skip
        return right

    bpy.ops.wm.open_mainfile(filepath=str(FIXTURES / "head.blend"))
    head = faces_and_truth(bpy.data.objects["Head"])
    pairs = pairs_of(bpy.data.objects["Head"])
    centres, normals, areas, truth, truth_skin = head
    for seed, scale in ((0, 1.0), (4, 1000.0), (7, 0.05)):
        rot = np.eye(3) if seed == 0 else rotation(seed)
        moved = centres @ rot.T * scale + np.array([0.4, 1.0, -2.0]) * scale
        report(f"head seed {seed} scale {scale:g}", moved, normals @ rot.T, areas * scale**2,
               truth, truth_skin)  # fmt: skip
    for s in ((1.15, 1.0, 1.0), (1.0, 0.9, 1.1), (0.9, 1.1, 0.95)):
        c, n, a, t, ts = stretched(head, s)
        rot, scale = rotation(int(s[0] * 100)), 25.0
        report(f"stretched {s}", c @ rot.T * scale, n @ rot.T, a * scale**2, t, ts)
    for ratio in (0.3, 0.1):
        bpy.ops.wm.open_mainfile(filepath=str(FIXTURES / "head.blend"))
        obj = bpy.data.objects["Head"]
        c, n, a, carried = decimated(obj, ratio, truth)
        pairs = pairs_of(obj)
        rot = rotation(21)
        report(f"decimated {ratio}", c @ rot.T, n @ rot.T, a, carried)
    from test_dataset_regions import triangles

    import meshtag

    for seed in (0, 1, 2, 3, 5):
        positions, offsets, corners = meshtag.hard_scan("head", seed=seed, faces=20000)
        c, n, a = triangles(positions, corners)
        up = np.array([0.0, 0.0, 1.0])
        t = time.perf_counter()
        found, frame = regions.find_regions(c, n, a, up=up)
        took = time.perf_counter() - t
        rot = rotation(2)
        turned, _ = regions.find_regions(c @ rot.T * 250.0, n @ rot.T, a * 250.0**2, up=rot @ up)
        marks = " ".join(f"{k} {v:.1f}" for k, v in frame.landmarks.items())
        kinds = len(np.unique(found[found >= 0]))
        print(f"{f'hard scan seed {seed} template':43s} {len(c):7d} faces  "
              f"facial {(found >= 0).mean():.3f}  {kinds} regions  "
              f"turned same {(turned == found).mean():.3f}  {marks}  {took:.2f} s")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
