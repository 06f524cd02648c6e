"""Wound Synthesis batch runs: the Add Wound code path without a screen.

Two ways to run the same script::

    blender -b in.blend --python addon/batch.py -- [options]
    .venv/bin/python addon/batch.py --input FILE [options]     # bpy module

Run with ``--help`` for every option and the job-spec format; ``docs/batch.md`` has examples.
The add-on is used through ``wound.add_wound``, exactly what the operator calls. An enabled
extension (``bl_ext.<repo>.wound_synthesis``) is preferred; otherwise the add-on is loaded from
the directory holding this script.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import importlib
import importlib.util
import json
import math
import os
import random
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import bpy
import numpy as np

PACKAGE = "wound_synthesis"
INPUT_SUFFIXES = (".blend", ".obj", ".ply", ".glb", ".gltf")
WOUND_KEYS = ("level", "region", "type", "shape", "aspect", "angle", "depth_scale")
JOB_KEYS = frozenset(
    WOUND_KEYS
    + (
        "input",
        "object",
        "wounds",
        "random",
        "output",
        "render",
        "mask",
        "meta",
        "samples",
        "resolution",
        "unit_scale",
    )
)
SPEC_KEYS = frozenset(("defaults", "jobs"))
RANDOM_KEYS = frozenset(("count", "seed", "within", "attempts"))
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

SPEC_HELP = """\
job spec (--spec jobs.json)
  {
    "defaults": {"level": 3, "type": "laceration", "samples": 16, "resolution": [512, 512]},
    "jobs": [
      {
        "name": "cheek-cut",                 job name for progress lines (default "job N")
        "input": "heads/a.blend",            .blend .obj .ply .glb .gltf
        "object": "Head",                    default: the only mesh, else the active one
        "wounds": [
          {"face": 1200, "level": 5, "region": "cheek", "type": "laceration"},
          {"point": [0.4, -0.8, 0.1], "type": "abrasion", "shape": "seed",
           "aspect": 2.0, "angle": 30, "depth_scale": 1.0, "name": "Scrape"}
        ],
        "random": {"count": 10, "seed": 7, "within": "Face", "attempts": 50},
        "level": "2:5",                      wound settings for this job's wounds
        "unit_scale": 0.001,                 metres per Blender unit (a model in mm)
        "output": "out/a.blend", "render": "out/a.png",
        "mask": "out/a_mask.png", "meta": "out/a.json",
        "samples": 8, "resolution": [256, 256]
      }
    ]
  }
  Each wound gives "face" (an index) or "point" (world x, y, z; its nearest face is the
  seed) and may give a "name". The wound settings level, region, type, shape, aspect,
  angle (degrees) and depth_scale are taken from the wound, else its job, else "defaults",
  else the command line, else the built-in defaults. "random" scatters "count" more
  wounds after the listed ones ("seed" default 0, "within" a vertex group, "attempts" per
  wound before giving up). "defaults" may also set samples, resolution and unit_scale.
  Relative paths are relative to the spec file's folder. A job needs "input" unless
  Blender already has a file open. A job needs at least one of output, render, mask, meta.
  Unknown keys are errors. A bad job fails alone: the other jobs still run.

value ranges (random datasets)
  A number may be a range, drawn per wound from the job's seed: --level 2:6,
  --angle=-45:45, --aspect 1:3 (in JSON: [2, 6] or "2:6"). A name may be a list to pick
  from: --type abrasion,deep --region cheek,jaw (in JSON: ["abrasion", "deep"]).

outputs
  --output  the .blend with the wounds live: reopen it with the extension enabled and
            drag a level in the sidebar. With --render it also holds the camera and light.
  --render  PNG (8-bit RGB), Cycles on the CPU, denoised; a camera looking down the
            wounds' mean normal and fitting them; a sun and a dim world if there is none.
  --mask    label PNG of the same size and camera: the pixels of wound k (1..N, the order
            of --meta) have the value k, background 0. 8-bit grey, lossless, one centred
            sample per pixel, no filtering or dithering (N <= 8: a mesh holds at most 8 UV
            maps, and each wound has one).
  --meta    JSON: job, input, object, face count, resolution, seed, camera (pose, lens)
            and per wound: name, mask_value, seed_face, level, levels_reached, region,
            type, shape, aspect, angle_deg, depth_scale, depth_mm (centre depth, from the
            skin-layer table), faces (tagged), pixels (visible in the mask) and bbox
            [x_min, y_min, x_max, y_max] in pixels, inclusive, origin top-left (null if
            not visible or not rendered); point and point_distance for --point wounds.
  Outputs are written under temporary names and renamed when the whole job succeeded:
  a failed job writes no file.

exit status
  0 every job succeeded; 1 some job failed (the others still ran); 2 bad arguments or
  an unreadable spec (bad JSON is reported with its line and column).
"""


class UsageError(Exception):
    """Bad command line or spec file: exit status 2."""


class JobError(Exception):
    """One job failed; the message names the problem, the caller names the job."""


# ----------------------------------------------------------------------------- values


@dataclass(frozen=True)
class Choice:
    """A value given as one value, a list to pick from, or a numeric range [lo, hi]."""

    values: tuple = ()
    low: float | None = None
    high: float | None = None
    integer: bool = False

    def draw(self, rng: random.Random):
        if self.low is None:
            return self.values[0] if len(self.values) == 1 else rng.choice(self.values)
        if self.integer:
            return rng.randint(int(self.low), int(self.high))
        return rng.uniform(self.low, self.high)

    def all_values(self) -> tuple:
        return self.values if self.low is None else ()


def _number(text, integer: bool, what: str):
    if integer and isinstance(text, float) and not text.is_integer():
        raise UsageError(f"{what}: expected an integer, got {text!r}")
    try:
        value = int(text) if integer else float(text)
    except (TypeError, ValueError):
        kind = "an integer" if integer else "a number"
        raise UsageError(f"{what}: expected {kind}, got {text!r}") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise UsageError(f"{what}: expected a finite number, got {text!r}")
    return value


def parse_choice(value, what: str, *, numeric: bool = False, integer: bool = False) -> Choice:
    """CLI text (``2``, ``2:6``, ``a,b``) or a JSON value (``2``, ``[2, 6]``, ``["a", "b"]``)."""
    if isinstance(value, bool):
        raise UsageError(f"{what}: expected {'a number' if numeric else 'a name'}, got {value}")
    if numeric:
        if isinstance(value, str) and ":" in value:
            parts = value.split(":")
            if len(parts) != 2:
                raise UsageError(f"{what}: a range is LOW:HIGH, got {value!r}")
            value = parts
        if isinstance(value, (list, tuple)):
            if len(value) != 2:
                raise UsageError(f"{what}: a range is [low, high], got {value!r}")
            low, high = (_number(v, integer, what) for v in value)
            if low > high:
                raise UsageError(f"{what}: range {low}:{high} is empty")
            return Choice(low=low, high=high, integer=integer)
        return Choice(values=(_number(value, integer, what),))
    if isinstance(value, str):
        values = tuple(v.strip() for v in value.split(",") if v.strip())
    elif isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
        values = tuple(value)
    else:
        raise UsageError(f"{what}: expected a name or a list of names, got {value!r}")
    if not values:
        raise UsageError(f"{what}: empty")
    return Choice(values=values)


def parse_point(value, what: str) -> tuple[float, float, float]:
    parts = value.split(",") if isinstance(value, str) else value
    if not isinstance(parts, (list, tuple)) or len(parts) != 3:
        raise UsageError(f"{what}: expected X,Y,Z, got {value!r}")
    return tuple(float(_number(p, False, what)) for p in parts)


def parse_resolution(value, what: str = "--resolution") -> tuple[int, int]:
    if isinstance(value, str):
        parts = value.lower().split("x")
        parts = parts * 2 if len(parts) == 1 else parts
    elif isinstance(value, int) and not isinstance(value, bool):
        parts = [value, value]
    else:
        parts = value
    if not isinstance(parts, (list, tuple)) or len(parts) != 2:
        raise UsageError(f"{what}: expected WIDTHxHEIGHT or N, got {value!r}")
    w, h = (_number(p, True, what) for p in parts)
    if not (4 <= w <= 16384 and 4 <= h <= 16384):
        raise UsageError(f"{what}: {w}x{h} is outside 4..16384")
    return w, h


# ----------------------------------------------------------------------------- jobs


@dataclass
class WoundSpec:
    face: int | None = None
    point: tuple[float, float, float] | None = None
    settings: dict = field(default_factory=dict)  # key -> Choice


@dataclass
class RandomSpec:
    count: int
    seed: int = 0
    within: str | None = None
    attempts: int = 50


@dataclass
class Job:
    name: str
    input: Path | None
    object: str | None
    wounds: list[WoundSpec]
    random: RandomSpec | None
    settings: dict  # job-level wound settings (key -> Choice), merged with the defaults
    output: Path | None = None
    render: Path | None = None
    mask: Path | None = None
    meta: Path | None = None
    samples: int = 16
    resolution: tuple[int, int] = (512, 512)
    seed: int = 0
    unit_scale: float | None = None
    error: str | None = None  # a spec problem found while reading: the job fails when run


@dataclass
class Ids:
    regions: tuple
    types: tuple
    shapes: tuple


BUILTIN_SETTINGS = {
    "level": Choice(values=(3,)),
    "region": Choice(values=("cheek",)),
    "type": Choice(values=("laceration",)),
    "shape": Choice(values=("square",)),
    "aspect": Choice(values=(1.0,)),
    "angle": Choice(values=(0.0,)),
    "depth_scale": Choice(values=(1.0,)),
    "name": Choice(values=("Wound",)),
}


def setting_choice(key: str, value, what: str) -> Choice:
    if key == "level":
        return parse_choice(value, what, numeric=True, integer=True)
    if key in ("aspect", "angle", "depth_scale"):
        return parse_choice(value, what, numeric=True)
    return parse_choice(value, what)


def check_settings(settings: dict, ids: Ids, what: str) -> None:
    """Reject names the add-on does not know, listing the valid ones."""
    valid = {"region": ids.regions, "type": ids.types, "shape": ids.shapes}
    for key, names in valid.items():
        for value in settings[key].all_values() if key in settings else ():
            if value not in names:
                raise UsageError(f"{what}unknown {key} {value!r}; valid: {', '.join(names)}")
    if "level" in settings:
        c = settings["level"]
        lowest = c.low if c.low is not None else min(c.values)
        if lowest < 1:
            raise UsageError(f"{what}level must be >= 1, got {int(lowest)}")
    if "aspect" in settings:
        c = settings["aspect"]
        lowest = c.low if c.low is not None else min(c.values)
        if lowest <= 0:
            raise UsageError(f"{what}aspect must be > 0, got {lowest}")


def build_parser(ids: Ids) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="batch.py",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Add wounds to meshes without a screen, as the Add Wound operator does.\n\n"
            "  blender -b in.blend --python addon/batch.py -- [options]\n"
            "  .venv/bin/python addon/batch.py --input FILE [options]\n\n"
            "One job (the options below) or many (--spec). One progress line per job, a\n"
            "summary at the end."
        ),
        epilog=SPEC_HELP,
    )
    io = p.add_argument_group("input")
    io.add_argument(
        "--input",
        metavar="FILE",
        help="mesh to wound: .blend, .obj, .ply, .glb, .gltf (Blender's importers); "
        "under `blender -b in.blend` the open file is the default",
    )
    io.add_argument(
        "--object",
        metavar="NAME",
        help="mesh object to wound (default: the only mesh, else the active one)",
    )
    io.add_argument(
        "--spec",
        metavar="JOBS.json",
        help="run many jobs from a JSON file (format below); the wound options "
        "then act as defaults",
    )
    where = p.add_argument_group("where (repeat --face / --point for several wounds)")
    where.add_argument(
        "--face", metavar="N", action="append", type=int, default=[], help="seed face index"
    )
    where.add_argument(
        "--point",
        metavar="X,Y,Z",
        action="append",
        default=[],
        help="world-space point: the nearest face on the surface is the seed",
    )
    where.add_argument(
        "--random",
        metavar="N",
        type=int,
        help="scatter N wounds that do not overlap (area-weighted seeds)",
    )
    where.add_argument(
        "--seed",
        metavar="S",
        type=int,
        default=0,
        help="random seed for --random and value ranges (default 0)",
    )
    where.add_argument(
        "--within",
        metavar="GROUP",
        help="with --random: only seed faces whose vertices are all in this vertex group",
    )
    wound = p.add_argument_group("wound (ranges and lists allowed, see below)")
    wound.add_argument("--level", metavar="L", help="levels around the seed (default 3)")
    wound.add_argument(
        "--region",
        metavar="R",
        help="skin region, sets layer depths: " + ", ".join(ids.regions) + " (default cheek)",
    )
    wound.add_argument(
        "--type", metavar="T", help="wound type: " + ", ".join(ids.types) + " (default laceration)"
    )
    wound.add_argument("--shape", metavar="S", help=" or ".join(ids.shapes) + " (default square)")
    wound.add_argument("--aspect", metavar="A", help="aspect ratio of the wound box (default 1)")
    wound.add_argument(
        "--angle", metavar="DEG", help="direction of the box's long side, degrees (default 0)"
    )
    wound.add_argument(
        "--depth-scale",
        metavar="K",
        dest="depth_scale",
        help="multiplies the skin-layer depth (default 1)",
    )
    wound.add_argument(
        "--name", metavar="NAME", help="wound name; later ones get .001, .002 ... (default Wound)"
    )
    wound.add_argument(
        "--unit-scale",
        metavar="M",
        dest="unit_scale",
        help="set the scene's unit scale (metres per Blender unit) before wounding, for models "
        "not in metres: 0.001 for millimetres; depths are converted through it",
    )
    out = p.add_argument_group("output")
    out.add_argument("--output", metavar="OUT.blend", help="write the wounded file")
    out.add_argument("--render", metavar="OUT.png", help="Cycles CPU render framing the wounds")
    out.add_argument("--mask", metavar="MASK.png", help="label image aligned with --render")
    out.add_argument("--meta", metavar="META.json", help="per-wound facts and pixel boxes")
    out.add_argument(
        "--samples",
        metavar="N",
        type=int,
        default=16,
        help="Cycles samples for --render (default 16; denoised)",
    )
    out.add_argument(
        "--resolution",
        metavar="WxH",
        default="512",
        help="render size, e.g. 512 or 640x480 (default 512)",
    )
    out.add_argument(
        "--verbose",
        action="store_true",
        help="show Blender's own output (importers, saving, Cycles)",
    )
    return p


def _path(value, base: Path | None, what: str) -> Path | None:
    if value is None:
        return None
    if not isinstance(value, str) or not value:
        raise UsageError(f"{what}: expected a file path, got {value!r}")
    path = Path(value).expanduser()
    if base is not None and not path.is_absolute():
        path = Path(os.path.normpath(base / path))
    return path


def _check_input_suffix(path: Path, what: str) -> None:
    if path.suffix.lower() not in INPUT_SUFFIXES:
        raise UsageError(f"{what}: {path.name}: unsupported input; use " + " ".join(INPUT_SUFFIXES))


def _check_output_suffix(path: Path | None, suffix: str, what: str) -> None:
    if path is not None and path.suffix.lower() != suffix:
        raise UsageError(f"{what}: {path} should end in {suffix}")


def cli_settings(args) -> dict:
    settings = {}
    for key in WOUND_KEYS + ("name",):
        value = getattr(args, key)
        if value is not None:
            settings[key] = setting_choice(key, value, f"--{key.replace('_', '-')}")
    return settings


def jobs_from_args(args, ids: Ids, current_file: Path | None) -> list[Job]:
    settings = cli_settings(args)
    check_settings(settings, ids, "")
    resolution = parse_resolution(args.resolution)
    unit_scale = None if args.unit_scale is None else _unit_scale(args.unit_scale, "--unit-scale")
    if args.samples < 1:
        raise UsageError("--samples must be >= 1")
    if args.spec:
        given = [
            o
            for o, v in (
                ("--input", args.input),
                ("--object", args.object),
                ("--face", args.face),
                ("--point", args.point),
                ("--random", args.random),
                ("--within", args.within),
                ("--output", args.output),
                ("--render", args.render),
                ("--mask", args.mask),
                ("--meta", args.meta),
            )
            if v
        ]
        if given:
            raise UsageError(f"{', '.join(given)}: with --spec, set these per job in the spec")
        return jobs_from_spec(
            Path(args.spec), settings, ids, args.samples, resolution, args.seed, unit_scale
        )
    if args.face and args.point:
        raise UsageError("--face and --point: give one kind of seed per job (or use --spec)")
    if args.random is not None and args.random < 1:
        raise UsageError(f"--random must be >= 1, got {args.random}")
    if args.within and args.random is None:
        raise UsageError("--within only applies to --random")
    if not (args.face or args.point or args.random):
        raise UsageError("nothing to do: give --face, --point, --random or --spec")
    if not (args.output or args.render or args.mask or args.meta):
        raise UsageError("no output: give --output, --render, --mask or --meta")
    if args.input:
        source = Path(args.input)
        _check_input_suffix(source, "--input")
    elif current_file is not None:
        source = None
    else:
        raise UsageError("no input: give --input FILE (or open a .blend in Blender)")
    for path, suffix, opt in (
        (args.output, ".blend", "--output"),
        (args.render, ".png", "--render"),
        (args.mask, ".png", "--mask"),
        (args.meta, ".json", "--meta"),
    ):
        _check_output_suffix(_path(path, None, opt), suffix, opt)
    wounds = [WoundSpec(face=f) for f in args.face]
    wounds += [WoundSpec(point=parse_point(p, "--point")) for p in args.point]
    rnd = RandomSpec(args.random, args.seed, args.within) if args.random else None
    name = (source or current_file).stem
    return [
        Job(
            name=name,
            input=source,
            object=args.object,
            wounds=wounds,
            random=rnd,
            settings=settings,
            output=_path(args.output, None, ""),
            render=_path(args.render, None, ""),
            mask=_path(args.mask, None, ""),
            meta=_path(args.meta, None, ""),
            samples=args.samples,
            resolution=resolution,
            seed=args.seed,
            unit_scale=unit_scale,
        )
    ]


def load_spec_json(path: Path):
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise UsageError(f"--spec {path}: cannot read: {e.strerror}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise UsageError(
            f"--spec {path}: bad JSON at line {e.lineno}, column {e.colno}: {e.msg}"
        ) from None


def _unknown_keys(obj: dict, allowed, what: str) -> None:
    extra = sorted(set(obj) - set(allowed))
    if extra:
        raise UsageError(
            f"{what}unknown key{'s' if len(extra) > 1 else ''} "
            f"{', '.join(map(repr, extra))}; valid: {', '.join(sorted(allowed))}"
        )


def _unit_scale(value, what: str) -> float:
    scale = _number(value, False, what)
    if not scale > 0:
        raise UsageError(f"{what}: metres per Blender unit must be > 0, got {value!r}")
    return float(scale)


def jobs_from_spec(
    path: Path, cli: dict, ids: Ids, samples: int, resolution, seed: int, unit_scale
):
    data = load_spec_json(path)
    if not isinstance(data, dict) or not isinstance(data.get("jobs"), list):
        raise UsageError(f'--spec {path}: expected an object with a "jobs" list')
    _unknown_keys(data, SPEC_KEYS, f"--spec {path}: ")
    if not data["jobs"]:
        raise UsageError(f'--spec {path}: "jobs" is empty')
    base = path.parent
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict):
        raise UsageError(f'--spec {path}: "defaults" must be an object')
    _unknown_keys(
        defaults, WOUND_KEYS + ("samples", "resolution", "unit_scale"), f"--spec {path}: defaults: "
    )
    settings = dict(cli)
    for key in WOUND_KEYS:
        if key in defaults:
            settings[key] = setting_choice(key, defaults[key], f"defaults: {key}")
    check_settings(settings, ids, f"--spec {path}: defaults: ")
    if "unit_scale" in defaults:
        unit_scale = _unit_scale(defaults["unit_scale"], "defaults: unit_scale")
    if "samples" in defaults:
        samples = _number(defaults["samples"], True, "defaults: samples")
    if "resolution" in defaults:
        resolution = parse_resolution(defaults["resolution"], "defaults: resolution")
    jobs = []
    for i, raw in enumerate(data["jobs"], 1):
        name = raw.get("name") if isinstance(raw, dict) else None
        name = name if isinstance(name, str) and name else f"job {i}"
        job = Job(
            name=name,
            input=None,
            object=None,
            wounds=[],
            random=None,
            settings=dict(settings),
            samples=samples,
            resolution=resolution,
            seed=seed,
            unit_scale=unit_scale,
        )
        try:
            _fill_job(job, raw, base, ids)
        except UsageError as e:
            job.error = str(e)
        jobs.append(job)
    return jobs


def _fill_job(job: Job, raw, base: Path, ids: Ids) -> None:
    if not isinstance(raw, dict):
        raise UsageError(f"expected an object, got {type(raw).__name__}")
    _unknown_keys(raw, JOB_KEYS | {"name"}, "")
    for key in WOUND_KEYS:
        if key in raw:
            job.settings[key] = setting_choice(key, raw[key], key)
    check_settings(job.settings, ids, "")
    job.input = _path(raw.get("input"), base, "input")
    if job.input is not None:
        _check_input_suffix(job.input, "input")
    obj = raw.get("object")
    if obj is not None and not isinstance(obj, str):
        raise UsageError(f"object: expected a name, got {obj!r}")
    job.object = obj
    for key, suffix in (
        ("output", ".blend"),
        ("render", ".png"),
        ("mask", ".png"),
        ("meta", ".json"),
    ):
        value = _path(raw.get(key), base, key)
        _check_output_suffix(value, suffix, key)
        setattr(job, key, value)
    if not (job.output or job.render or job.mask or job.meta):
        raise UsageError('no output: give "output", "render", "mask" or "meta"')
    if "unit_scale" in raw:
        job.unit_scale = _unit_scale(raw["unit_scale"], "unit_scale")
    if "samples" in raw:
        job.samples = _number(raw["samples"], True, "samples")
        if job.samples < 1:
            raise UsageError("samples must be >= 1")
    if "resolution" in raw:
        job.resolution = parse_resolution(raw["resolution"], "resolution")
    wounds = raw.get("wounds", [])
    if not isinstance(wounds, list):
        raise UsageError("wounds: expected a list")
    for k, w in enumerate(wounds, 1):
        what = f"wounds[{k}]: "
        if not isinstance(w, dict):
            raise UsageError(f"{what}expected an object")
        _unknown_keys(w, WOUND_KEYS + ("face", "point", "name"), what)
        if ("face" in w) == ("point" in w):
            raise UsageError(f'{what}give exactly one of "face" and "point"')
        spec = WoundSpec()
        if "face" in w:
            face = w["face"]
            if not isinstance(face, int) or isinstance(face, bool):
                raise UsageError(f"{what}face: expected an integer, got {face!r}")
            spec.face = face
        else:
            spec.point = parse_point(w["point"], f"{what}point")
        for key in WOUND_KEYS + ("name",):
            if key in w:
                spec.settings[key] = setting_choice(key, w[key], f"{what}{key}")
        check_settings(spec.settings, ids, what)
        job.wounds.append(spec)
    if "random" in raw:
        r = raw["random"]
        if not isinstance(r, dict):
            raise UsageError('random: expected an object like {"count": 10, "seed": 1}')
        _unknown_keys(r, RANDOM_KEYS, "random: ")
        count = _number(r.get("count"), True, "random: count")
        if count < 1:
            raise UsageError(f"random: count must be >= 1, got {count}")
        within = r.get("within")
        if within is not None and not isinstance(within, str):
            raise UsageError(f"random: within: expected a vertex group name, got {within!r}")
        job.random = RandomSpec(
            count,
            _number(r.get("seed", job.seed), True, "random: seed"),
            within,
            _number(r.get("attempts", 50), True, "random: attempts"),
        )
        job.seed = job.random.seed
    if not job.wounds and job.random is None:
        raise UsageError('no wounds: give "wounds" or "random"')


# ----------------------------------------------------------------------------- Blender


def script_argv() -> list[str]:
    """Arguments after ``--`` under ``blender``; all arguments under the bpy module."""
    if "--" in sys.argv:
        return sys.argv[sys.argv.index("--") + 1 :]
    return sys.argv[1:] if not bpy.app.binary_path else []


def load_addon():
    """The add-on package: an enabled extension first, else the directory of this script."""
    for key in bpy.context.preferences.addons.keys():
        if key == PACKAGE or key.endswith("." + PACKAGE):
            importlib.import_module(key + ".wound")
            return importlib.import_module(key)
    if PACKAGE in sys.modules and hasattr(sys.modules[PACKAGE], "wound"):
        return sys.modules[PACKAGE]  # already loaded and registered in this process
    here = Path(os.path.abspath(__file__)).parent
    spec = importlib.util.spec_from_file_location(
        PACKAGE, here / "__init__.py", submodule_search_locations=[str(here)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[PACKAGE] = module
    try:
        spec.loader.exec_module(module)
        module.register()
    except Exception:
        del sys.modules[PACKAGE]
        raise
    importlib.import_module(PACKAGE + ".wound")
    return module


def load_skin():
    """``skin.py`` alone (no bpy, no meshtag): the region and type ids for ``--help``."""
    here = Path(os.path.abspath(__file__)).parent
    spec = importlib.util.spec_from_file_location(f"_{PACKAGE}_skin", here / "skin.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def skin_ids(skin) -> Ids:
    """Region, type and shape ids of the add-on's skin-layer table (its enums' items)."""
    return Ids(tuple(skin.REGIONS), tuple(skin.WOUND_TYPES), tuple(skin.SHAPES))


_libc = None


@contextlib.contextmanager
def quiet(verbose: bool):
    """Send what Blender prints (importers, saving, Cycles) to a buffer; replay it on error."""
    global _libc
    if verbose:
        yield
        return
    if _libc is None:
        _libc = ctypes.CDLL(None)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with tempfile.TemporaryFile() as buf:
        os.dup2(buf.fileno(), 1)
        os.dup2(buf.fileno(), 2)
        ok = False
        try:
            yield
            ok = True
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            _libc.fflush(None)
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            if not ok:
                buf.seek(0)
                tail = buf.read()[-4000:].decode("utf-8", "replace")
                if tail.strip():
                    sys.stderr.write(tail if tail.endswith("\n") else tail + "\n")


def load_input(job: Job, state: dict, verbose: bool) -> None:
    path = job.input
    if path is None:
        if state["touched"]:
            current = state["current_file"]
            if current is None:
                raise JobError('no "input", and the file Blender started with is unsaved')
            path = current
        else:
            state["touched"] = True
            return
    state["touched"] = True
    if not path.is_file():
        raise JobError(f"input not found: {path}")
    suffix = path.suffix.lower()
    with quiet(verbose):
        if suffix == ".blend":
            bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
            return
        bpy.ops.wm.read_homefile(use_empty=True)
        if suffix == ".obj":
            result = bpy.ops.wm.obj_import(filepath=str(path))
        elif suffix == ".ply":
            result = bpy.ops.wm.ply_import(filepath=str(path))
        else:
            result = bpy.ops.import_scene.gltf(filepath=str(path))
    if "FINISHED" not in result or not any(o.type == "MESH" for o in bpy.data.objects):
        raise JobError(f"{path}: Blender's importer read no mesh")


def find_object(name: str | None):
    scene = bpy.context.scene
    meshes = [o for o in scene.objects if o.type == "MESH"]
    if name is not None:
        obj = scene.objects.get(name)
        if obj is None or obj.type != "MESH":
            names = ", ".join(sorted(o.name for o in meshes)) or "none"
            raise JobError(f"no mesh object {name!r}; meshes: {names}")
        return obj
    if len(meshes) == 1:
        return meshes[0]
    active = bpy.context.view_layer.objects.active
    if active is not None and active.type == "MESH":
        return active
    if not meshes:
        raise JobError("the file has no mesh object")
    names = ", ".join(sorted(o.name for o in meshes))
    raise JobError(f"several meshes and none active ({names}); choose one with --object")


class MeshArrays:
    """Bulk copies of what scattering, framing and masks need (foreach_get, exact dtypes).

    Face areas and normals are computed here with numpy (a fan of triangles per face):
    reading ``MeshPolygon.area`` / ``.normal`` goes through RNA one face at a time.
    """

    def __init__(self, obj):
        me = obj.data
        nf, nv, nc = len(me.polygons), len(me.vertices), len(me.loops)
        self.co = np.empty(nv * 3, np.float32)
        if nv:
            me.attributes["position"].data.foreach_get("vector", self.co)
        self.co = self.co.reshape(nv, 3)
        start = np.empty(nf, np.int32)
        me.polygons.foreach_get("loop_start", start)
        self.corner_vert = np.empty(nc, np.int32)
        if nc:
            me.attributes[".corner_vert"].data.foreach_get("value", self.corner_vert)
        total = np.diff(np.append(start, nc)).astype(np.int32)
        self.corner_face = np.repeat(np.arange(nf, dtype=np.int32), total)
        self.face_start = start
        self.face_count, self.vertex_count = nf, nv
        self._area = self._normal = None

    def _fan(self) -> None:
        if len(self.corner_vert) == 3 * self.face_count:  # all triangles
            t = self.co[self.corner_vert].reshape(-1, 3, 3)
            vec = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]).astype(np.float64)
            self._fan_done(vec)
            return
        p = self.co.astype(np.float64)[self.corner_vert]
        first = p[self.face_start[self.corner_face]]
        nxt = np.arange(1, len(p) + 1)
        ends = np.append(self.face_start[1:], len(p)) - 1
        nxt[ends] = self.face_start
        cross = np.cross(p - first, p[nxt] - first)
        vec = np.zeros((self.face_count, 3))
        for k in range(3):
            vec[:, k] = np.bincount(self.corner_face, cross[:, k], self.face_count)
        self._fan_done(vec)

    def _fan_done(self, vec: np.ndarray) -> None:
        length = np.linalg.norm(vec, axis=1)
        self._area = 0.5 * length
        self._normal = vec / np.where(length > 0, length, 1.0)[:, None]

    @property
    def area(self) -> np.ndarray:
        if self._area is None:
            self._fan()
        return self._area

    @property
    def normal(self) -> np.ndarray:
        if self._normal is None:
            self._fan()
        return self._normal

    def face_vertices(self, faces_mask: np.ndarray) -> np.ndarray:
        return np.unique(self.corner_vert[faces_mask[self.corner_face]])


def wound_levels(obj, name: str) -> np.ndarray:
    """The face attribute ``<name>_level``: level of each face, -1 outside the wound."""
    attr = obj.data.attributes.get(f"{name}_level")
    if attr is None:
        raise JobError(f"wound {name!r} left no face attribute {name}_level")
    levels = np.empty(len(obj.data.polygons), np.int32)
    attr.data.foreach_get("value", levels)
    return levels


def nearest_face(obj, point) -> tuple[int, float]:
    from mathutils import Vector
    from mathutils.bvhtree import BVHTree

    depsgraph = bpy.context.evaluated_depsgraph_get()
    tree = BVHTree.FromObject(obj, depsgraph)
    evaluated = obj.evaluated_get(depsgraph)
    if len(evaluated.data.polygons) != len(obj.data.polygons):
        import bmesh  # modifiers change the topology: search the original mesh instead

        bm = bmesh.new()
        bm.from_mesh(obj.data)
        tree = BVHTree.FromBMesh(bm)
        bm.free()
    local = obj.matrix_world.inverted() @ Vector(point)
    hit, _normal, index, _dist = tree.find_nearest(local)
    if index is None:
        raise JobError(f"point {point}: no face found")
    distance = (obj.matrix_world @ hit - Vector(point)).length
    return int(index), distance


def resolve_settings(job: Job, wound: WoundSpec | None, rng: random.Random) -> dict:
    merged = dict(BUILTIN_SETTINGS)
    merged.update(job.settings)
    if wound is not None:
        merged.update(wound.settings)
    return {key: choice.draw(rng) for key, choice in merged.items()}


def place(wound_mod, obj, face: int, s: dict) -> str:
    return wound_mod.add_wound(
        obj,
        face,
        level=int(s["level"]),
        region=s["region"],
        wound_type=s["type"],
        shape=s["shape"],
        aspect=float(s["aspect"]),
        angle=math.radians(float(s["angle"])),
        depth_scale=float(s["depth_scale"]),
        name=s["name"],
    )


def existing_wound_faces(obj) -> np.ndarray:
    used = np.zeros(len(obj.data.polygons), bool)
    for w in getattr(obj, "wounds", ()):
        attr = obj.data.attributes.get(f"{w.name}_level")
        if attr is not None:
            used |= wound_levels(obj, w.name) >= 0
    return used


def add_wounds(job: Job, obj, wound_mod) -> list[dict]:
    """Place the listed wounds, then the random ones; returns one record per new wound."""
    rng = random.Random(job.seed)
    arrays = MeshArrays(obj)
    nf = arrays.face_count
    wanted = len(job.wounds) + (job.random.count if job.random else 0)
    limit = getattr(wound_mod, "MAX_UV_MAPS", 8)
    have = len(obj.data.uv_layers)
    if have + wanted > limit:
        raise JobError(
            f"{wanted} wounds need {wanted} UV maps (one each) but {obj.name!r} has {have} "
            f"and Blender allows {limit} per mesh: at most {max(limit - have, 0)} more wounds"
        )
    records = []
    for k, spec in enumerate(job.wounds, 1):
        label = f"wound {k}: " if len(job.wounds) > 1 else ""
        extra = {}
        if spec.point is not None:
            face, distance = nearest_face(obj, spec.point)
            extra = {"point": list(spec.point), "point_distance": round(distance, 6)}
        else:
            face = spec.face
        if not 0 <= face < nf:
            raise JobError(
                f"{label}face {face} is out of range: {obj.name!r} has {nf} faces (0..{nf - 1})"
            )
        s = resolve_settings(job, spec, rng)
        try:
            name = place(wound_mod, obj, face, s)
        except wound_mod.WoundError as e:
            raise JobError(f"{label}face {face}: {e}") from None
        records.append(dict(name=name, seed_face=face, settings=s, **extra))
    if job.random is not None:
        records += scatter(job, obj, wound_mod, arrays, rng)
    return records


def scatter(job: Job, obj, wound_mod, arrays: MeshArrays, rng: random.Random) -> list[dict]:
    """N wounds whose regions share no vertex with another wound (old ones included).

    Seeds are drawn area-weighted from the candidate faces; a wound that would touch an
    earlier one is removed again and another seed drawn, so a seed gives one result.
    """
    r = job.random
    nf = arrays.face_count
    candidates = np.ones(nf, bool)
    if r.within is not None:
        group = obj.vertex_groups.get(r.within)
        if group is None:
            names = ", ".join(g.name for g in obj.vertex_groups) or "none"
            raise JobError(
                f"--within {r.within!r}: no such vertex group on {obj.name!r}; groups: {names}"
            )
        member = np.zeros(arrays.vertex_count, bool)
        member[group_vertices(obj, group.index)] = True
        candidates &= (
            np.logical_and.reduceat(member[arrays.corner_vert], first_corners(arrays))
            if nf
            else candidates
        )
    used_v = np.zeros(arrays.vertex_count, bool)
    weights = np.where(candidates, arrays.area.astype(np.float64), 0.0)

    def block(verts: np.ndarray) -> None:  # no seed on a face touching these vertices
        used_v[verts] = True
        fresh = np.zeros(arrays.vertex_count, bool)
        fresh[verts] = True
        weights[arrays.corner_face[fresh[arrays.corner_vert]]] = 0.0

    block(arrays.face_vertices(existing_wound_faces(obj)))
    records, attempts = [], 0
    max_attempts = r.attempts * r.count
    while len(records) < r.count:
        cumulative = np.cumsum(weights)
        total = float(cumulative[-1]) if nf else 0.0
        if total <= 0 or attempts >= max_attempts:
            where = f" within {r.within!r}" if r.within else ""
            raise JobError(
                f"random: placed {len(records)} of {r.count} wounds without overlap"
                f"{where} after {attempts} tries; ask for fewer or lower levels"
            )
        attempts += 1
        face = int(np.searchsorted(cumulative, rng.random() * total, side="right"))
        face = min(face, nf - 1)
        s = resolve_settings(job, None, rng)
        try:
            name = place(wound_mod, obj, face, s)
        except wound_mod.WoundError as e:
            raise JobError(f"random wound at face {face}: {e}") from None
        verts = arrays.face_vertices(wound_levels(obj, name) >= 0)
        if used_v[verts].any():
            wound_mod.remove_wound(obj, name)
            weights[face] = 0.0  # never the same seed twice
            continue
        block(verts)
        records.append(dict(name=name, seed_face=face, settings=s))
    return records


def first_corners(arrays: MeshArrays) -> np.ndarray:
    starts = np.flatnonzero(np.r_[True, arrays.corner_face[1:] != arrays.corner_face[:-1]])
    return starts


def group_vertices(obj, group_index: int) -> np.ndarray:
    """Vertices with a weight > 0 in the group (one pass over the vertices' groups)."""
    verts = [
        v.index
        for v in obj.data.vertices
        if any(g.group == group_index and g.weight > 0 for g in v.groups)
    ]
    return np.asarray(verts, dtype=np.int64)


# ----------------------------------------------------------------------------- render


def frame_camera(obj, labels: np.ndarray, arrays: MeshArrays, resolution) -> tuple:
    """Add a camera fitting the wounds, looking down their mean normal.

    ``labels`` gives each face its wound's value (0 outside). Each wound's unit mean normal
    counts once, so a large wound does not turn the camera away from the small ones.
    """
    from mathutils import Matrix, Vector

    mw = obj.matrix_world
    faces = labels > 0
    verts = arrays.face_vertices(faces)
    pts = np.asarray(arrays.co[verts], np.float64) @ np.asarray(mw.to_3x3()).T
    pts += np.asarray(mw.translation)
    centre = (pts.min(0) + pts.max(0)) / 2
    radius = float(np.linalg.norm(pts - centre, axis=1).max()) or 1.0
    normal_matrix = np.asarray(mw.to_3x3().inverted_safe().transposed())
    weighted = (arrays.normal * arrays.area[:, None]).astype(np.float64) @ normal_matrix.T
    sums = np.zeros((int(labels.max()) + 1, 3))
    np.add.at(sums, labels, weighted)
    lengths = np.linalg.norm(sums[1:], axis=1, keepdims=True)
    units = sums[1:] / np.where(lengths > 0, lengths, 1.0)
    direction = units.sum(0)
    if np.linalg.norm(direction) < 0.3 * len(units):  # wounds all round: look from outside
        bbox = np.asarray([mw @ Vector(c) for c in obj.bound_box])
        direction = centre - bbox.mean(0)
    if np.linalg.norm(direction) < 1e-9:
        direction = np.array([0.0, -1.0, 0.0])
    direction = Vector(direction).normalized()
    cam_data = bpy.data.cameras.new("WoundCamera")
    cam_data.lens = 50.0
    cam_data.sensor_fit = "AUTO"
    w, h = resolution
    half_fov = math.atan(cam_data.sensor_width / 2 / cam_data.lens * min(w, h) / max(w, h))
    framed = radius * 1.3
    distance = framed / math.sin(half_fov)
    cam = bpy.data.objects.new("WoundCamera", cam_data)
    bpy.context.scene.collection.objects.link(cam)
    location = Vector(centre) + direction * distance
    rotation = (-direction).to_track_quat("-Z", "Y")
    cam.matrix_world = Matrix.Translation(location) @ rotation.to_matrix().to_4x4()
    size = max(obj.dimensions) * max(mw.to_scale()) + distance
    cam_data.clip_start = distance * 0.01
    cam_data.clip_end = size * 4
    bpy.context.scene.camera = cam
    return cam, direction, distance


def ensure_light(cam, direction) -> None:
    from mathutils import Vector

    scene = bpy.context.scene
    if scene.world is None:
        world = bpy.data.worlds.new("WoundWorld")
        if world.node_tree is None:
            world.use_nodes = True  # Blender < 5.0
        bg = world.node_tree.nodes.get("Background")
        if bg is not None:
            bg.inputs["Color"].default_value = (0.05, 0.05, 0.055, 1.0)
            bg.inputs["Strength"].default_value = 1.0
        scene.world = world
    if any(o.type == "LIGHT" and not o.hide_render for o in scene.objects):
        return
    rot = cam.matrix_world.to_3x3()
    up, right = rot @ Vector((0, 1, 0)), rot @ Vector((1, 0, 0))
    towards = -(direction + up * 0.7 - right * 0.5).normalized()
    sun_data = bpy.data.lights.new("WoundSun", "SUN")
    sun_data.energy = 3.0
    sun_data.angle = math.radians(8)
    sun = bpy.data.objects.new("WoundSun", sun_data)
    sun.rotation_euler = towards.to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(sun)


def setup_render(job: Job) -> None:
    scene = bpy.context.scene
    r = scene.render
    r.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = job.samples
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = True
    scene.cycles.denoiser = "OPENIMAGEDENOISE"
    r.resolution_x, r.resolution_y = job.resolution
    r.resolution_percentage = 100
    r.use_border = False
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGB"
    r.image_settings.color_depth = "8"


def render_to(path: str, verbose: bool) -> None:
    bpy.context.scene.render.filepath = path
    with quiet(verbose):
        bpy.ops.render.render(write_still=True)
    if not os.path.isfile(path):
        raise JobError(f"Cycles wrote no image to {path}")


@contextlib.contextmanager
def mask_pass(obj, labels: np.ndarray):
    """Per-face flat emission labels, everything else held out; restores the scene after.

    ``labels`` holds for each face of ``obj`` its wound's value (0 outside wounds). One centred
    sample per pixel and a raw view transform make a pixel carry its label exactly.
    """
    scene = bpy.context.scene
    me = obj.data
    saved_mi = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("material_index", saved_mi)
    saved_slots = len(obj.material_slots)
    saved_links = [s.link for s in obj.material_slots]
    saved_scene = _scene_state(scene)
    holdouts = [(o, o.is_holdout) for o in scene.objects if o is not obj]
    lights = [(o, o.hide_render) for o in scene.objects if o.type == "LIGHT"]
    values = np.unique(labels)
    materials = []
    try:
        for value in values:
            m = bpy.data.materials.new(f"WoundMask{int(value)}")
            if m.node_tree is None:
                m.use_nodes = True  # Blender < 5.0
            nodes = m.node_tree.nodes
            nodes.clear()
            emit = nodes.new("ShaderNodeEmission")
            v = float(value) / 255.0
            emit.inputs["Color"].default_value = (v, v, v, 1.0)
            emit.inputs["Strength"].default_value = 1.0
            out = nodes.new("ShaderNodeOutputMaterial")
            m.node_tree.links.new(emit.outputs[0], out.inputs["Surface"])
            materials.append(m)
        for m in materials:
            obj.data.materials.append(m)
        for slot in obj.material_slots:
            slot.link = "DATA"
        lut = np.zeros(int(values.max()) + 1, np.int32)
        lut[values] = saved_slots + np.arange(len(values), dtype=np.int32)
        me.polygons.foreach_set("material_index", lut[labels])
        me.update()
        for o, _ in holdouts:
            o.is_holdout = True
        for o, _ in lights:
            o.hide_render = True
        c = scene.cycles
        c.samples = 1
        c.use_denoising = False
        c.filter_width = 0.01
        c.max_bounces = 0
        scene.render.film_transparent = True
        scene.render.dither_intensity = 0.0
        scene.render.use_motion_blur = False
        scene.render.use_compositing = False
        scene.render.use_sequencer = False
        vs = scene.view_settings
        vs.view_transform = "Raw"
        vs.look = "None"
        vs.exposure = 0.0
        vs.gamma = 1.0
        vs.use_curve_mapping = False
        scene.display_settings.display_device = "sRGB"
        fmt = scene.render.image_settings
        fmt.color_mode = "BW"
        fmt.color_depth = "8"
        fmt.compression = 15
        if hasattr(fmt, "color_management"):
            fmt.color_management = "FOLLOW_SCENE"  # the Raw view above, not a file override
        yield
    finally:
        for _ in range(len(obj.data.materials) - saved_slots):
            obj.data.materials.pop()
        for slot, link in zip(obj.material_slots, saved_links, strict=False):
            slot.link = link
        me.polygons.foreach_set("material_index", saved_mi)
        me.update()
        for m in materials:
            bpy.data.materials.remove(m)
        for o, flag in holdouts:
            o.is_holdout = flag
        for o, flag in lights:
            o.hide_render = flag
        _restore_scene(scene, saved_scene)


_SCENE_FIELDS = (
    ("cycles", ("samples", "use_denoising", "filter_width", "max_bounces")),
    (
        "render",
        (
            "film_transparent",
            "dither_intensity",
            "use_motion_blur",
            "use_compositing",
            "use_sequencer",
        ),
    ),
    ("view_settings", ("view_transform", "look", "exposure", "gamma", "use_curve_mapping")),
    ("display_settings", ("display_device",)),
    ("render.image_settings", ("color_mode", "color_depth", "compression", "color_management")),
)


def _owner(scene, path):
    for part in path.split("."):
        scene = getattr(scene, part)
    return scene


def _scene_state(scene) -> list:
    return [
        (path, name, getattr(_owner(scene, path), name))
        for path, names in _SCENE_FIELDS
        for name in names
        if hasattr(_owner(scene, path), name)  # color_management: Blender 4.x and later
    ]


def _restore_scene(scene, state) -> None:
    for path, name, value in state:
        setattr(_owner(scene, path), name, value)


def read_labels(path: str) -> np.ndarray:
    """The mask PNG as an integer array, row 0 at the top."""
    img = bpy.data.images.load(path, check_existing=False)
    try:
        img.colorspace_settings.name = "Non-Color"
        w, h = img.size
        px = np.empty(w * h * img.channels, np.float32)
        img.pixels.foreach_get(px)
    finally:
        bpy.data.images.remove(img)
    top = 255.0
    grey = px.reshape(h, w, -1)[::-1, :, 0]
    return np.rint(grey * top).astype(np.int32)


def pixel_boxes(labels: np.ndarray, count: int) -> dict:
    boxes = {}
    for value in range(1, count + 1):
        ys, xs = np.nonzero(labels == value)
        if len(xs):
            boxes[value] = (
                [int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())],
                int(len(xs)),
            )
    return boxes


# ----------------------------------------------------------------------------- a job


def depth_mm(addon, record: dict) -> float:
    """Centre depth of a wound in millimetres: the skin-layer table times ``depth_scale``."""
    s = record["settings"]
    skin = importlib.import_module(addon.__name__ + ".skin")
    return round(skin.centre_depth_mm(s["region"], s["type"]) * float(s["depth_scale"]), 6)


def wound_record(addon, obj, record: dict, levels: np.ndarray, value: int) -> dict:
    s = record["settings"]
    entry = obj.wounds.get(record["name"]) if hasattr(obj, "wounds") else None
    out = {
        "name": record["name"],
        "mask_value": value,
        "seed_face": record["seed_face"],
        "level": int(getattr(entry, "level", s["level"])),
        "region": s["region"],
        "type": s["type"],
        "shape": s["shape"],
        "aspect": float(s["aspect"]),
        "angle_deg": float(s["angle"]),
        "depth_scale": float(s["depth_scale"]),
        "depth_mm": depth_mm(addon, record),
        "faces": int((levels >= 0).sum()),
        "levels_reached": int(levels.max()) if (levels >= 0).any() else -1,
        "bbox": None,
        "pixels": 0,
    }
    for key in ("point", "point_distance"):
        if key in record:
            out[key] = record[key]
    return out


def camera_facts(cam) -> dict:
    """What reprojects a point into the render: the camera's pose and pinhole settings."""
    data = cam.data
    return {
        "name": cam.name,
        "matrix_world": [list(map(float, row)) for row in cam.matrix_world],
        "lens_mm": float(data.lens),
        "sensor_width_mm": float(data.sensor_width),
        "sensor_fit": data.sensor_fit,
        "clip": [float(data.clip_start), float(data.clip_end)],
    }


class Staged:
    """Output files written under temporary names beside their targets, renamed at the end."""

    def __init__(self):
        self.pending: list[tuple[str, Path]] = []

    def temp(self, target: Path) -> str:
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(
                prefix=f".{target.stem}-", suffix=target.suffix, dir=target.parent
            )
        except OSError as e:
            raise JobError(f"cannot write {target}: {e.strerror}") from None
        os.close(fd)
        os.unlink(tmp)  # Blender writes the file itself
        self.pending.append((tmp, target))
        return tmp

    def commit(self) -> None:
        for tmp, target in self.pending:
            os.replace(tmp, target)
        self.pending.clear()

    def discard(self) -> None:
        for tmp, _ in self.pending:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self.pending.clear()


def run_job(job: Job, addon, state: dict, verbose: bool) -> tuple[int, list[Path], object]:
    if job.error:
        raise JobError(job.error)
    load_input(job, state, verbose)
    if job.unit_scale is not None:
        bpy.context.scene.unit_settings.scale_length = job.unit_scale
    obj = find_object(job.object)
    if bpy.context.view_layer.objects.active is not obj:
        bpy.context.view_layer.objects.active = obj
    if obj.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    records = add_wounds(job, obj, addon.wound)
    arrays = MeshArrays(obj)
    levels = {r["name"]: wound_levels(obj, r["name"]) for r in records}
    meta = [wound_record(addon, obj, r, levels[r["name"]], k) for k, r in enumerate(records, 1)]
    staged = Staged()
    try:
        cam = None
        if job.render or job.mask:
            label_faces = np.zeros(arrays.face_count, np.int32)
            for k, r in enumerate(records, 1):
                label_faces[levels[r["name"]] >= 0] = k
            cam, direction, _ = frame_camera(obj, label_faces, arrays, job.resolution)
            ensure_light(cam, direction)
            with quiet(verbose):
                setup_render(job)
        if job.output:
            with quiet(verbose):
                bpy.ops.wm.save_as_mainfile(
                    filepath=staged.temp(job.output), copy=True, compress=True
                )
        if job.render:
            render_to(staged.temp(job.render), verbose)
        if job.render or job.mask:
            mask_path = staged.temp(job.mask) if job.mask else None
            with tempfile.TemporaryDirectory() as scratch:
                target = mask_path or os.path.join(scratch, "mask.png")
                with mask_pass(obj, label_faces):
                    render_to(target, verbose)
                image = read_labels(target)
            for value, (box, pixels) in pixel_boxes(image, len(records)).items():
                meta[value - 1]["bbox"] = box
                meta[value - 1]["pixels"] = pixels
        if job.meta:
            doc = {
                "job": job.name,
                "input": str(job.input or state["current_file"]),
                "object": obj.name,
                "faces": arrays.face_count,
                "render": str(job.render) if job.render else None,
                "mask": str(job.mask) if job.mask else None,
                "resolution": list(job.resolution) if (job.render or job.mask) else None,
                "seed": job.seed,
                "camera": camera_facts(cam) if cam is not None else None,
                "wounds": meta,
            }
            tmp = staged.temp(job.meta)
            Path(tmp).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        written = [target for _, target in staged.pending]
        staged.commit()
    except BaseException:
        staged.discard()
        raise
    return len(records), written, obj


def main(argv: list[str] | None = None) -> int:
    argv = script_argv() if argv is None else argv
    if "-h" in argv or "--help" in argv:
        build_parser(skin_ids(load_skin())).parse_args(argv)  # prints, exits 0
    try:
        with quiet(False):
            addon = load_addon()
    except Exception as e:
        print(
            f"batch.py: cannot load the Wound Synthesis add-on: {type(e).__name__}: {e}",
            file=sys.stderr,
        )
        return EXIT_FAILED
    try:
        import meshtag  # noqa: F401  (the add-on imports it lazily; fail once, here)
    except ImportError as e:
        print(
            f"batch.py: the meshtag package is not importable in this Python ({e}). In "
            "Blender, install and enable the extension first: blender --command extension "
            "install-file -r user_default -e wound_synthesis-<version>.zip; or run this "
            "script with the project's .venv/bin/python.",
            file=sys.stderr,
        )
        return EXIT_FAILED
    ids = skin_ids(importlib.import_module(addon.__name__ + ".skin"))
    parser = build_parser(ids)
    args = parser.parse_args(argv)  # exits 2 on its own errors
    if args.verbose:
        print(f"batch: add-on {addon.__name__} from {Path(addon.__file__).parent}", flush=True)
    current = Path(bpy.data.filepath) if bpy.data.filepath else None
    try:
        jobs = jobs_from_args(args, ids, current)
    except UsageError as e:
        parser.print_usage(sys.stderr)
        print(f"batch.py: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    state = {"touched": False, "current_file": current}
    failed, wounds, start = [], 0, time.perf_counter()
    width = len(str(len(jobs)))
    for i, job in enumerate(jobs, 1):
        t0 = time.perf_counter()
        prefix = f"[{i:>{width}}/{len(jobs)}] {job.name}:"
        try:
            count, written, obj = run_job(job, addon, state, args.verbose)
        except JobError as e:
            failed.append(job.name)
            print(f"{prefix} FAILED: {e} ({time.perf_counter() - t0:.2f} s)", flush=True)
            continue
        except Exception as e:  # a bug or a Blender error: report it, keep going
            failed.append(job.name)
            print(
                f"{prefix} FAILED: {type(e).__name__}: {e} ({time.perf_counter() - t0:.2f} s)",
                flush=True,
            )
            continue
        wounds += count
        files = ", ".join(str(p) for p in written)
        print(
            f"{prefix} ok, {count} wound{'s' if count != 1 else ''} on {obj.name!r} "
            f"-> {files} ({time.perf_counter() - t0:.2f} s)",
            flush=True,
        )
    ok = len(jobs) - len(failed)
    summary = (
        f"batch: {ok} of {len(jobs)} job{'s' if len(jobs) != 1 else ''} ok, "
        f"{wounds} wound{'s' if wounds != 1 else ''}, "
        f"{time.perf_counter() - start:.2f} s"
    )
    if failed:
        summary += f"; failed: {', '.join(failed)}"
    print(summary, flush=True)
    return EXIT_FAILED if failed else EXIT_OK


if __name__ == "__main__":
    status = main()
    if bpy.app.background:  # never quit an interactive Blender that ran this script
        sys.exit(status)
