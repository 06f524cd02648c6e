"""A 20-image example dataset and its contact sheet (docs/dataset_sheet.png).

    .venv/bin/python bench/dataset_sheet.py [--out out/sheet] [--images 20] [--size 256]

Writes the spec (2 or 3 random wounds of all five types per image, on the facial regions a
view from the front sees together on the generated head, blend_fixtures/head.blend, their
lengths in mm; drawn views, from 5 degrees under the horizontal to 25 over it, and
lighting from the front; three times as many jobs as images, as an image is dropped when no
view in 30 shows each wound at least half and on 0.15 % of its pixels), runs it with a
manifest and a COCO file, then a sheet of the first images kept (fewer when fewer were
kept): per image the render with each wound's outline in its type's colour, beside its tissue
map. No bpy here: the batch runs as a subprocess.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pictures import ROOT, png, rgb_of  # noqa: E402

TYPE_COLOURS = {1: (255, 230, 0), 2: (0, 200, 255), 3: (255, 0, 200), 4: (0, 255, 90),
                5: (255, 110, 0)}  # fmt: skip
TISSUE_COLOURS = np.array([[0, 0, 0], [205, 170, 150], [240, 215, 120], [200, 60, 60],
                           [250, 235, 60]], np.uint8)  # fmt: skip


# Each wound covers at least this share of its image (at 256 px, 98 pixels): with the
# distance a multiple of the one at which the wound set fills the frame, the views frame them.
MIN_FRACTION = 0.0015
JOBS_PER_IMAGE = 3  # wound sets no view frames all together are dropped
# 2-4 wounds per image on the regions a view from the front sees together (not the temples
# and the jaw, round the side of the head, where one wound hides another; not the nose's
# tip, where a cut of these lengths runs across a nostril)
FRONT_REGIONS = "forehead,eyelid,nose,cheek,upper_lip,lower_lip,chin"
# lengths in mm: the upper part (about half) of each type's default range
# (``cli.DEFAULT_SIZES_MM``), so that each of several wounds in a view of the whole face
# covers enough pixels; full burns past theirs (the default's cigarette burns, 5-10 mm, are
# about 100 px in a view of the whole face, and at 9-10 mm all but one of them fell under the
# 0.15 % floor): 15-25 mm, a contact burn's size, the sheet's choice, not a published one
SIZES_MM = {"abrasion": [25, 40], "laceration": [25, 40], "deep": [18, 25],
            "burn_partial": [35, 60], "burn_full": [15, 25]}  # fmt: skip


def spec(out: Path, images: int, size: int) -> Path:
    jobs = []
    for i in range(images * JOBS_PER_IMAGE):  # views that cannot see the wounds are dropped
        stem = f"img{i:03d}"
        jobs.append({"name": stem, "input": str(ROOT / "blend_fixtures" / "head.blend"),
                     "random": {"count": 2 + i % 2, "seed": i}, "render": f"{stem}.png",
                     "instances": f"{stem}_inst.png", "semantic": f"{stem}_sem.png",
                     "tissue_map": f"{stem}_tissue.png", "depth_map": f"{stem}_depth.png",
                     "meta": f"{stem}.json"})  # fmt: skip
    defaults = {
        "regions": FRONT_REGIONS,
        "size_mm": SIZES_MM,
        "level": "3:5",
        "type": ["abrasion", "laceration", "deep", "burn_partial", "burn_full"],
        "aspect": [1, 2.5],
        "angle": [-90, 90],
        "samples": 16,
        "resolution": [size, size],
        "camera": {"azimuth": [-35, 35], "elevation": [-5, 15], "horizon": [-5, 25],
                   "distance": [0.9, 1.3], "lens": [50, 85], "roll": [-6, 6],
                   "min_visible": 0.5, "min_fraction": MIN_FRACTION, "attempts": 30,
                   "not_visible": "drop"},
        # key lights in front, within 40 degrees of the camera and above it, two or three,
        # and a brighter world to fill: no face half in shadow; their summed energy held to
        # 5-9 W/m^2 (three suns of up to 5 each washed a face out)
        "lights": {"count": [2, 3], "energy": [2, 5], "total": [5, 9],
                   "temperature": [3500, 7000], "azimuth": [-40, 40], "elevation": [10, 45]},
        "world": {"color": [[0.05, 0.05, 0.05], [0.35, 0.35, 0.35]], "strength": [0.8, 1.5]},
    }  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    path = out / "jobs.json"
    path.write_text(json.dumps({"defaults": defaults, "jobs": jobs}, indent=1))
    return path


def tile(out: Path, stem: str) -> np.ndarray:
    from test_batch import read_png

    render = rgb_of(out / f"{stem}.png")
    inst = read_png(out / f"{stem}_inst.png")[0][..., 0]
    sem = read_png(out / f"{stem}_sem.png")[0][..., 0]
    tissue = read_png(out / f"{stem}_tissue.png")[0][..., 0]
    edge = np.zeros(inst.shape, bool)
    edge[1:, :] |= inst[1:, :] != inst[:-1, :]
    edge[:, 1:] |= inst[:, 1:] != inst[:, :-1]
    edge &= inst > 0
    shown = render.copy()
    for t, colour in TYPE_COLOURS.items():
        shown[edge & (sem == t)] = colour
    return np.hstack([shown, TISSUE_COLOURS[np.clip(tissue, 0, 4)]])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(ROOT / "out" / "sheet"))
    p.add_argument("--images", type=int, default=20)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--sheet", default=str(ROOT / "docs" / "dataset_sheet.png"))
    args = p.parse_args()
    out = Path(args.out)
    path = spec(out, args.images, args.size)
    cmd = [sys.executable, str(ROOT / "addon" / "batch.py"), "--spec", str(path),
           "--manifest", str(out / "manifest.jsonl"), "--coco", str(out / "coco.json")]  # fmt: skip
    status = subprocess.call(cmd)
    if status != 0:
        return status
    done = [json.loads(x) for x in (out / "manifest.jsonl").read_text().splitlines()]
    stems = [Path(e["outputs"]["render"]).stem for e in done if "render" in e["outputs"]]
    stems = stems[: args.images]
    tiles = [tile(out, s) for s in stems]
    cols = 4
    while len(tiles) % cols:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.hstack(tiles[r : r + cols]) for r in range(0, len(tiles), cols)]
    Path(args.sheet).write_bytes(png(np.vstack(rows)))
    print(f"sheet: {len(stems)} images -> {args.sheet}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
