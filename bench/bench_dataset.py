"""Dataset throughput: images per minute of this batch against another version of it, at
equal samples and resolution, the time per stage, and Cycles options.

    .venv/bin/python bench/bench_dataset.py [--images 2] [--rounds 3] [--size 256]
                        [--samples 16] [--baseline-ref main] [--out out/bench_dataset]
                        [--only regions]

Every run is the same spec (the generated head, 2 random wounds per image, one image per
job) in one process, as ``addon/batch.py --spec`` runs it:

- ``baseline``: the add-on of ``--baseline-ref`` (``git archive`` of that commit's
  ``addon/``, run from a temporary folder) writing render, mask and meta;
- ``this``: this checkout writing the same files; the ratio of the two is the speed-up;
- ``this, + regions``: the same with the facial regions found and the wounds on skin;
- ``this, + regions, all maps``: plus instances, semantic, depth, normal and tissue maps
  and COCO;
- Cycles options on ``this``: adaptive sampling, no denoiser, persistent data, tile size 64,
  adaptive sampling without the denoiser.

Random wounds go anywhere on the mesh (``"regions": "any"``) except in the ``+ regions``
runs, which find the facial regions and place on skin; the baseline's spec leaves
``regions`` out, so a baseline that knows it places its random wounds as its default says
(on skin, for ``main`` once regions came in). ``--only regions``: the baseline and the runs
without Cycles options alone.

Every configuration runs once per round, in turn, ``--rounds`` times (the ratios then hold
on a machine whose load changes); the table gives medians: seconds per image of wall time
(process start included), and per image the render, the label pass and their ratio; then
each run's stages (``regions`` the facial regions, split from ``wound``; the baseline's
too when it writes them, its regions then inside ``wound``). Stage times come from
``$WOUND_SYNTHESIS_TIMINGS`` (``batching/run.py``). Prints a Markdown table.
No bpy here: the batch runs as subprocesses.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEAD = ROOT / "blend_fixtures" / "head.blend"
MAPS = ("instances", "semantic", "depth_map", "normal_map", "tissue_map")


def spec(folder: Path, images: int, size: int, samples: int, maps: bool, cycles=None,
         regions: str | None = "skin") -> Path:  # fmt: skip
    jobs = []
    for i in range(images):
        job = {"name": f"img{i}", "input": str(HEAD), "random": {"count": 2, "seed": i}}
        job.update(render=f"img{i}.png", mask=f"img{i}_m.png", meta=f"img{i}.json")
        if maps:
            job.update({key: f"img{i}_{key}.png" for key in MAPS})
        jobs.append(job)
    defaults = {"level": 3, "samples": samples, "resolution": [size, size]}
    if regions is not None:  # None: the key left out (a baseline may not know it)
        defaults["regions"] = regions
    if cycles:
        defaults["cycles"] = cycles
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "jobs.json"
    path.write_text(json.dumps({"defaults": defaults, "jobs": jobs}))
    return path


def run(batch: Path, path: Path, extra=(), timings: Path | None = None) -> float:
    env = dict(os.environ)
    env.pop("WOUND_SYNTHESIS_CHECK", None)
    if timings is not None:
        env["WOUND_SYNTHESIS_TIMINGS"] = str(timings)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(batch), "--spec", str(path), *extra],
                          capture_output=True, text=True, env=env)  # fmt: skip
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{batch} failed:\n{proc.stdout}\n{proc.stderr}")
    return elapsed


def baseline_addon(ref: str, into: Path) -> Path:
    data = subprocess.run(["git", "-C", str(ROOT), "archive", ref, "addon"],
                          capture_output=True, check=True).stdout  # fmt: skip
    archive = into / "addon.tar"
    archive.write_bytes(data)
    with tarfile.open(archive) as tar:
        tar.extractall(into, filter="data")
    return into / "addon" / "batch.py"


def per_image(path: Path) -> list[dict]:
    return [json.loads(line)["stages"] for line in path.read_text().splitlines()]


def median(values) -> float:
    values = sorted(values)
    n = len(values)
    return (values[n // 2] + values[(n - 1) // 2]) / 2 if n else float("nan")


CONFIGS = (  # name, maps, cycles options, regions
    ("this: render, mask, meta", False, None, "any"),
    ("this: + regions", False, None, "skin"),
    ("this: + regions, all maps, COCO", True, None, "skin"),
    ("this: adaptive sampling", False, {"adaptive": True}, "any"),
    ("this: no denoiser", False, {"denoiser": "none"}, "any"),
    ("this: persistent data", False, {"persistent_data": True}, "any"),
    ("this: tile size 64", False, {"tile_size": 64}, "any"),
    ("this: adaptive, no denoiser", False, {"adaptive": True, "denoiser": "none"}, "any"),
)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--images", type=int, default=2, help="images per run")
    p.add_argument("--rounds", type=int, default=3, help="rounds of every run, interleaved")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--baseline-ref", default="main")
    p.add_argument("--out", default=str(ROOT / "out" / "bench_dataset"))
    p.add_argument("--only", choices=["regions"], help="the runs without Cycles options")
    args = p.parse_args()
    configs = [c for c in CONFIGS if args.only is None or c[2] is None]
    out = Path(args.out)
    this = ROOT / "addon" / "batch.py"
    n, size, samples = args.images, args.size, args.samples
    walls: dict[str, list[float]] = {}
    images: dict[str, list[dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        base = baseline_addon(args.baseline_ref, Path(tmp))
        for r in range(args.rounds):  # each round runs every configuration once, in turn,
            # so that a machine getting busier or quieter slows them all alike
            name = "baseline " + args.baseline_ref + ": render, mask, meta"
            folder = out / f"r{r}" / "baseline"
            timing = folder / "timings.jsonl"  # read if the baseline writes them
            folder.mkdir(parents=True, exist_ok=True)
            timing.unlink(missing_ok=True)
            path = spec(folder, n, size, samples, False, regions=None)
            walls.setdefault(name, []).append(run(base, path, timings=timing) / n)
            if timing.exists():
                images.setdefault(name, []).extend(per_image(timing))
            for name, maps, cycles, regions in configs:
                folder = out / f"r{r}" / name.split(": ")[1].replace(" ", "_").replace(",", "")
                timing = folder / "timings.jsonl"
                folder.mkdir(parents=True, exist_ok=True)
                timing.unlink(missing_ok=True)
                (folder / "m.jsonl").unlink(missing_ok=True)  # else a rerun skips its images
                extra = (["--manifest", str(folder / "m.jsonl"), "--coco", str(folder / "c.json")]
                         if maps else [])  # fmt: skip
                path = spec(folder, n, size, samples, maps, cycles, regions=regions)
                walls.setdefault(name, []).append(run(this, path, extra, timings=timing) / n)
                images.setdefault(name, []).extend(per_image(timing))
    load = os.getloadavg()[0]
    print(f"{args.rounds} rounds of {n} images per run, {size}x{size}, {samples} samples, "
          f"head.blend, 2 random wounds each; medians; load {load:.1f} at the end\n")  # fmt: skip
    print("| run | s per image | images/min | vs baseline | vs this | render s | label pass s "
          "| label / render |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    t_base = median(walls["baseline " + args.baseline_ref + ": render, mask, meta"])
    t_this = median(walls[CONFIGS[0][0]])
    for name, w in walls.items():
        t = median(w)
        st = images.get(name)
        render = median([i.get("render", 0.0) for i in st]) if st else None
        label = median([i.get("labels", 0.0) for i in st]) if st else None
        share = median([i.get("labels", 0.0) / i["render"] for i in st]) if st else None
        print(f"| {name} | {t:.2f} | {60 / t:.1f} | {t_base / t:.2f}x | {t_this / t:.2f}x | "
              f"{'' if render is None else f'{render:.2f}'} | "
              f"{'' if label is None else f'{label:.2f}'} | "
              f"{'' if share is None else f'{share:.1%}'} |")  # fmt: skip
    for name, st in images.items():
        keys = list(dict.fromkeys(k for i in st for k in i))
        med = {k: median([i.get(k, 0.0) for i in st]) for k in keys}
        total = sum(med.values())
        print(f"\nstages of '{name}', median per image: "
              + ", ".join(f"{k} {v:.2f} s ({v / total:.0%})" for k, v in med.items()))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
