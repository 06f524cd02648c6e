"""``.venv/bin/python -m eval [--seeds N] [--skip PART ...]``: writes docs/evaluation.md.

Parts: 1 paper versus robust (Rust example), 2 shape, 3 wound UV quality, 4 speed,
5 Blender renders. Each part's results are kept in ``out/eval/*.json``; a part that fails
is reported on the page, the others still run.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import platform
import subprocess
import sys
import time
import traceback

from . import meshes, report

OUT = meshes.ROOT / "out" / "eval"
DOCS = meshes.ROOT / "docs"
FIGS = DOCS / "eval"


def machine() -> dict:
    def sh(cmd: str) -> str:
        try:
            return subprocess.run(cmd, shell=True, capture_output=True, text=True).stdout.strip()
        except OSError:
            return "?"

    import numpy
    import scipy

    info = {
        "cpu": sh("grep -m1 'model name' /proc/cpuinfo | cut -d: -f2").strip(),
        "cores": sh("nproc"),
        "memory": sh("free -h | awk '/Mem:/{print $2}'"),
        "os": platform.platform(),
        "python": platform.python_version(),
        "rustc": sh("rustc --version"),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "load": sh("cat /proc/loadavg"),
    }
    import datetime

    import meshtag

    def mtime(p) -> str:
        t = datetime.datetime.fromtimestamp(p.stat().st_mtime, datetime.UTC)
        return t.strftime("%Y-%m-%d %H:%M UTC")

    native = pathlib.Path(meshtag._native.__file__)
    sources = (meshes.ROOT / "rust" / "meshtag" / "src").glob("*.rs")
    src = max(sources, key=lambda p: p.stat().st_mtime)
    info["native_built"] = mtime(native)
    info["core_changed"] = mtime(src)
    info["commit"] = sh(f"git -C {meshes.ROOT} log -1 --format='%h %s'")
    info["dirty"] = sh(f"git -C {meshes.ROOT} status --short rust addon | wc -l")
    try:
        import importlib.metadata as md

        info["potpourri3d"] = md.version("potpourri3d")
        info["bpy"] = md.version("bpy")
        info["meshtag"] = md.version("meshtag")
    except Exception:  # noqa: BLE001
        pass
    return info


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval", description=__doc__)
    ap.add_argument("--seeds", type=int, default=500, help="random seed faces per mesh")
    ap.add_argument("--skip", nargs="*", default=[], help="parts to skip (1..5)")
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    FIGS.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    results: dict = {"machine": machine(), "argv": sys.argv[1:], "seeds": args.seeds}
    results["times"] = {}

    def part(key: str, fn):
        if key in args.skip:
            cached = OUT / f"part{key}.json"
            if cached.exists():
                results[f"part{key}"] = json.loads(cached.read_text())
            return
        t0 = time.perf_counter()
        print(f"part {key} ...", flush=True)
        try:
            r = fn()
            (OUT / f"part{key}.json").write_text(json.dumps(r, indent=1, default=float))
            results[f"part{key}"] = r
        except Exception:  # noqa: BLE001
            results[f"part{key}_error"] = traceback.format_exc()
            print(results[f"part{key}_error"], file=sys.stderr)
        results["times"][key] = time.perf_counter() - t0
        print(f"part {key}: {results['times'][key]:.1f} s", flush=True)

    from . import part1

    def do1():
        data = part1.run_rust(OUT / "part1_rust.json", args.seeds)
        data["figure"] = part1.failure_figure(data, FIGS / "part1_failure.png")
        data["prefix"] = part1.prefix_check(data)
        return data

    part("1", do1)
    seeds = None
    if "part1" in results:
        seeds = {m["name"]: m["seed_faces"] for m in results["part1"]["meshes"]}

    def do2():
        from . import part2

        return part2.run(seeds, FIGS)

    def do3():
        from . import part3

        return part3.run(FIGS)

    def do4():
        from . import part4

        return part4.run()

    def do5():
        from . import part5

        return part5.run(FIGS)

    part("2", do2)
    part("3", do3)
    part("4", do4)
    part("5", do5)
    results["total_s"] = time.perf_counter() - t_start
    (DOCS / "evaluation.md").write_text(report.page(results))
    print(f"wrote docs/evaluation.md in {results['total_s']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
