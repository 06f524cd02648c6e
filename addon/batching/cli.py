"""The batch's command line and job specs: options, spec keys, values and their checks.

No bpy: the tests import this module on its own. The wound options and spec keys, their
ranges, defaults and help come from the settings schema (``settings.SETTINGS``), so a value
the add-on would refuse is refused here, before any job runs (exit status 2). In a spec, a
value of the wrong JSON type stops the run too; other problems of one job (an unknown key or
name, a value out of range) fail that job alone.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
from dataclasses import dataclass, field, replace
from pathlib import Path

from .. import settings as schema

INPUT_SUFFIXES = (".blend", ".obj", ".ply", ".glb", ".gltf")
WOUND_KEYS = schema.KEYS  # the wound settings' names in the batch: --key, "key"
OUTPUT_KEYS = (
    "output",
    "render",
    "mask",
    "meta",
    "instances",
    "semantic",
    "depth_map",
    "normal_map",
    "tissue_map",
)
OUTPUT_SUFFIXES = dict(
    zip(OUTPUT_KEYS, (".blend", ".png", ".png", ".json") + (".png",) * 5, strict=True)
)
OUTPUT_HELP = {
    "instances": "16-bit instance mask: wound k has value k (no limit of 255)",
    "semantic": "8-bit semantic mask: each pixel its wound type id (see --meta)",
    "depth_map": "16-bit depth along the view axis, 0.1 mm per count (0 = no surface)",
    "normal_map": "camera-space normals (OpenCV axes) as 8-bit RGB",
    "tissue_map": "8-bit exposed tissue: 1 skin, 2 epidermis, 3 dermis, 4 subcutis",
}
JOB_KEYS = frozenset(
    WOUND_KEYS
    + OUTPUT_KEYS
    + ("name", "input", "object", "wounds", "random", "samples", "resolution", "unit_scale")
    + ("camera", "lights", "world", "regions", "head_up", "head_forward", "size_mm", "max_faces")
    + ("cycles", "skin_tones")
)
DEFAULTS_KEYS = WOUND_KEYS + (
    "samples", "resolution", "unit_scale", "camera", "lights", "world", "regions", "head_up",
    "head_forward", "size_mm", "max_faces", "cycles", "skin_tones",
)  # fmt: skip
SPEC_KEYS = frozenset(("defaults", "jobs"))
RANDOM_KEYS = frozenset(("count", "seed", "within", "attempts"))
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

_SPEC_HELP = """\
job spec (--spec jobs.json)
  {{
    "defaults": {{"level": 3, "type": "laceration", "samples": 16, "resolution": [512, 512]}},
    "jobs": [
      {{
        "name": "cheek-cut",                 job name for progress lines (default "job N")
        "input": "heads/a.blend",            .blend .obj .ply .glb .gltf
        "object": "Head",                    default: the only mesh, else the active one
        "wounds": [
          {{"face": 1200, "level": 5, "region": "cheek", "type": "laceration"}},
          {{"point": [0.4, -0.8, 0.1], "type": "abrasion", "shape": "seed",
           "aspect": 2.0, "angle": 30, "depth_scale": 1.0, "name": "Scrape"}}
        ],
        "random": {{"count": 10, "seed": 7, "within": "Face", "attempts": 50}},
        "level": "2:5",                      wound settings for this job's wounds
        "unit_scale": 0.001,                 metres per Blender unit (a model in mm)
        "output": "out/a.blend", "render": "out/a.png",
        "mask": "out/a_mask.png", "meta": "out/a.json",
        "samples": 8, "resolution": [256, 256]
      }}
    ]
  }}
  Each wound gives "face" (an index) or "point" (world x, y, z; its nearest face is the
  seed) and may give a "name". The wound settings {settings} are taken from the wound,
  else its job, else "defaults", else the command line, else the built-in defaults (each
  one's range is in the options above). "random" scatters "count" more
  wounds after the listed ones ("seed" default 0, "within" a vertex group, "attempts" per
  wound before giving up). "defaults" may also set samples, resolution and unit_scale.
  Relative paths are relative to the spec file's folder. A job needs "input" unless
  Blender already has a file open. A job needs at least one of output, render, mask, meta;
  no two outputs of a spec (of one job or of two) may be the same file.
  Unknown keys are errors. A value of the wrong JSON type ("count": "3", "name": 7) stops
  the run before any job (status 2); any other bad job fails alone: the others still run.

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
  Outputs are written under temporary names (.<name>.batch-<pid>-...) and put in place
  all together when the whole job succeeded: a failed job writes no file. A later job
  writing the same target removes the temporaries of a run that was killed.

datasets (docs/batch.md)
  --instances, --semantic, --depth-map, --normal-map, --tissue-map: label maps from one
            label pass (16-bit instances; depth in 0.1 mm counts; OpenCV-axes normals;
            tissue 1 skin, 2 epidermis, 3 dermis, 4 subcutis); --meta adds K and the
            camera-to-world pose in OpenCV and Blender conventions.
  "camera", "lights", "world" (or --camera/--lights/--world JSON): views on a shell round
            the wounds, drawn suns, a drawn world or HDRI; every drawn value in --meta.
  --manifest M: one line per finished job, a rerun skips them; --coco C: one COCO file.
  --shard K/N (or SLURM_ARRAY_TASK_ID / JOB_COMPLETION_INDEX with --shards N), then
            batch.py merge --manifest M --coco C

exit status
  0 every job succeeded; 1 some job failed (the others still ran); 2 bad arguments (a
  value out of range on the command line or in "defaults" too) or an unreadable spec (bad
  JSON is reported with its line and column); nothing runs then.
"""


def _settings_list() -> str:
    keys = [
        s.batch_key + (f" ({schema.UNITS[s.unit].batch})" if schema.UNITS[s.unit].batch else "")
        for s in schema.SETTINGS
    ]
    return ", ".join(keys[:-1]) + " and " + keys[-1]


SPEC_HELP = _SPEC_HELP.format(settings=_settings_list())


class UsageError(Exception):
    """Bad command line or spec file: exit status 2."""


class SpecTypeError(UsageError):
    """A spec value of the wrong JSON type: exit status 2 even inside a job."""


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


def _text_number(text: str, integer: bool, what: str):
    """A number written on the command line (or inside a JSON string such as "2:6")."""
    try:
        value = int(text) if integer else float(text)
    except (TypeError, ValueError):
        kind = "an integer" if integer else "a number"
        raise UsageError(f"{what}: expected {kind}, got {text!r}") from None
    if not math.isfinite(value):
        raise UsageError(f"{what}: expected a finite number, got {text!r}")
    return value


def _json_number(value, integer: bool, what: str):
    """A JSON number: an integer (not ``3.0``, not ``"3"``) or any finite number."""
    ok = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok:
        kind = "an integer" if integer else "a number"
        raise SpecTypeError(f"{what}: expected {kind}, got {value!r}")
    if not math.isfinite(value):
        raise UsageError(f"{what}: expected a finite number, got {value!r}")
    return value


def _json_string(value, what: str, kind: str = "a name") -> str:
    if not isinstance(value, str):
        raise SpecTypeError(f"{what}: expected {kind}, got {value!r}")
    return value


def _checked(setting: schema.Setting, value, what: str):
    """``value`` (in the batch's unit) if the add-on accepts it, else ``UsageError``."""
    try:
        setting.check(setting.from_batch(value))
    except schema.SettingError as e:
        raise UsageError(f"{what}: {e}") from None
    return value


def setting_choice(setting: schema.Setting, value, what: str, *, text: bool) -> Choice:
    """One wound setting from the command line (``text``: ``2``, ``2:6``, ``a,b``) or a spec
    (``2``, ``[2, 6]``, ``"2:6"``, ``"a"``, ``["a", "b"]``), checked against the schema."""
    kind = setting.kind
    if kind == "enum":
        if isinstance(value, str):
            values = tuple(v.strip() for v in value.split(",") if v.strip())
        elif not text and isinstance(value, list) and all(isinstance(v, str) for v in value):
            values = tuple(value)
        else:
            raise SpecTypeError(f"{what}: expected a name or a list of names, got {value!r}")
        if not values:
            raise UsageError(f"{what}: empty")
        return Choice(values=tuple(_checked(setting, v, what) for v in values))
    if kind == "bool":
        if text:
            words = {"true": True, "1": True, "false": False, "0": False}
            if value.lower() not in words:
                raise UsageError(f"{what}: expected true or false, got {value!r}")
            return Choice(values=(words[value.lower()],))
        if not isinstance(value, bool):
            raise SpecTypeError(f"{what}: expected true or false, got {value!r}")
        return Choice(values=(value,))
    integer = kind == "int"
    if isinstance(value, str) and (text or ":" in value):
        parts = value.split(":")
        if len(parts) > 2:
            raise UsageError(f"{what}: a range is LOW:HIGH, got {value!r}")
        numbers = [_text_number(p, integer, what) for p in parts]
    elif isinstance(value, list) and not text:
        if len(value) != 2:
            raise UsageError(f"{what}: a range is [low, high], got {value!r}")
        numbers = [_json_number(v, integer, what) for v in value]
    elif not text:
        if isinstance(value, str):
            kind_text = "an integer" if integer else "a number"
            raise SpecTypeError(
                f'{what}: expected {kind_text}, [low, high] or "low:high", got {value!r}'
            )
        numbers = [_json_number(value, integer, what)]
    else:
        raise UsageError(f"{what}: expected a number, got {value!r}")
    for n in numbers:
        _checked(setting, n, what)
    if len(numbers) == 1:
        return Choice(values=(numbers[0],))
    low, high = numbers
    if low > high:
        raise UsageError(f"{what}: range {low}:{high} is empty")
    return Choice(low=low, high=high, integer=integer)


def name_choice(value, what: str, *, text: bool) -> Choice:
    """A wound name, or names to pick from (``a,b``; in JSON also ``["a", "b"]``)."""
    if isinstance(value, str):
        values = tuple(v.strip() for v in value.split(",") if v.strip())
    elif not text and isinstance(value, list) and value and all(isinstance(v, str) for v in value):
        values = tuple(value)
    else:
        raise SpecTypeError(f"{what}: expected a wound name, got {value!r}")
    if not values:
        raise UsageError(f"{what}: empty")
    return Choice(values=values)


def parse_point(value, what: str, *, text: bool) -> tuple[float, float, float]:
    if text:
        parts = value.split(",")
        if len(parts) != 3:
            raise UsageError(f"{what}: expected X,Y,Z, got {value!r}")
        return tuple(float(_text_number(p, False, what)) for p in parts)
    if not isinstance(value, list) or len(value) != 3:
        raise SpecTypeError(f"{what}: expected [x, y, z], got {value!r}")
    return tuple(float(_json_number(p, False, what)) for p in value)


def parse_resolution(value, what: str = "--resolution") -> tuple[int, int]:
    """``512``, ``640x480`` (text or JSON string), a JSON integer or ``[w, h]``."""
    if isinstance(value, str):
        parts = value.lower().split("x")
        parts = parts * 2 if len(parts) == 1 else parts
        if len(parts) != 2:
            raise UsageError(f"{what}: expected WIDTHxHEIGHT or N, got {value!r}")
        w, h = (_text_number(p, True, what) for p in parts)
    elif isinstance(value, list):
        if len(value) != 2:
            raise UsageError(f"{what}: expected [width, height], got {value!r}")
        w, h = (_json_number(p, True, what) for p in value)
    else:
        w = h = _json_number(value, True, what)
    if not (4 <= w <= 16384 and 4 <= h <= 16384):
        raise UsageError(f"{what}: {w}x{h} is outside 4..16384")
    return w, h


def _unit_scale(value, what: str, *, text: bool) -> float:
    scale = _text_number(value, False, what) if text else _json_number(value, False, what)
    if not scale > 0:
        raise UsageError(f"{what}: metres per Blender unit must be > 0, got {value!r}")
    return float(scale)


def _samples(value, what: str) -> int:
    samples = _json_number(value, True, what)
    if samples < 1:
        raise UsageError(f"{what} must be >= 1, got {samples}")
    return samples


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


CAMERA_KEYS = frozenset(
    ("views", "distance", "elevation", "azimuth", "roll", "lens", "min_visible",
     "min_pixels", "min_fraction", "horizon", "not_visible", "attempts", "up", "trajectory")
)  # fmt: skip
# name -> (default, low, high): ranges in degrees, mm, or multiples of the framing distance
CAMERA_RANGES = {
    "distance": (1.0, 0.2, 20.0),
    "elevation": (0.0, -85.0, 85.0),
    "azimuth": (0.0, -180.0, 180.0),
    "roll": (0.0, -45.0, 45.0),
    "lens": (50.0, 8.0, 400.0),
}


@dataclass(frozen=True)
class CameraSpec:
    """Views on a shell round the wound set (``views.place_camera``): each range a Choice."""

    distance: Choice = Choice(values=(1.0,))
    elevation: Choice = Choice(values=(0.0,))
    azimuth: Choice = Choice(values=(0.0,))
    roll: Choice = Choice(values=(0.0,))
    lens: Choice = Choice(values=(50.0,))
    min_visible: float = 0.0
    min_pixels: int = 1  # with min_visible: labelled pixels each wound needs
    min_fraction: float = 0.0  # with min_visible: the same, as a share of the image's pixels
    horizon: tuple = (-85.0, 85.0)  # the view's elevation above the horizontal, clamped to it
    not_visible: str = "resample"
    attempts: int = 20
    views: int = 1
    up: tuple = (0.0, 0.0, 1.0)
    trajectory: str = "none"  # "orbit": the views step along the azimuth range (one arc)


def parse_camera(raw, what: str = "camera") -> CameraSpec:
    """A ``camera`` object: ranges ``[low, high]`` (or one number) for distance (a multiple of
    the distance that frames the wounds), elevation, azimuth and roll (degrees, relative to
    the wounds' mean normal and the up axis) and lens (mm); min_visible (0..1), min_pixels,
    min_fraction (0..1), horizon ([low, high] degrees above the horizontal), not_visible
    (resample or drop), attempts, views, up ([x, y, z]), trajectory (none or orbit)."""
    if not isinstance(raw, dict):
        raise SpecTypeError(f'{what}: expected an object like {{"views": 3, "azimuth": [-40, 40]}}')
    _unknown_keys(raw, CAMERA_KEYS, f"{what}: ")
    values = {}
    for key, (default, low, high) in CAMERA_RANGES.items():
        v = raw.get(key, default)
        nums = v if isinstance(v, list) else [v]
        if not 1 <= len(nums) <= 2:
            raise UsageError(f"{what}: {key}: a range is [low, high], got {v!r}")
        nums = [float(_json_number(x, False, f"{what}: {key}")) for x in nums]
        if not all(low <= x <= high for x in nums) or nums[0] > nums[-1]:
            raise UsageError(f"{what}: {key}: {v!r} is outside {low:g}..{high:g} or empty")
        values[key] = (
            Choice(values=(nums[0],)) if len(nums) == 1 else Choice(low=nums[0], high=nums[1])
        )
    fraction = float(_json_number(raw.get("min_visible", 0.0), False, f"{what}: min_visible"))
    if not 0.0 <= fraction <= 1.0:
        raise UsageError(f"{what}: min_visible must be in 0..1, got {fraction}")
    mode = _json_string(raw.get("not_visible", "resample"), f"{what}: not_visible")
    if mode not in ("resample", "drop"):
        raise UsageError(f"{what}: not_visible is resample or drop, got {mode!r}")
    attempts = _json_number(raw.get("attempts", 20), True, f"{what}: attempts")
    views = _json_number(raw.get("views", 1), True, f"{what}: views")
    if attempts < 1 or not 1 <= views <= 1000:
        raise UsageError(f"{what}: attempts >= 1 and views 1..1000, got {attempts}, {views}")
    up = parse_point(raw.get("up", [0.0, 0.0, 1.0]), f"{what}: up", text=False)
    if math.hypot(*up) < 1e-9:
        raise UsageError(f"{what}: up must not be zero")
    pixels = _json_number(raw.get("min_pixels", 1), True, f"{what}: min_pixels")
    if pixels < 0:
        raise UsageError(f"{what}: min_pixels must be >= 0, got {pixels}")
    share = float(_json_number(raw.get("min_fraction", 0.0), False, f"{what}: min_fraction"))
    if not 0.0 <= share <= 1.0:
        raise UsageError(f"{what}: min_fraction must be in 0..1, got {share}")
    horizon = raw.get("horizon", [-85.0, 85.0])
    if not isinstance(horizon, list) or len(horizon) != 2:
        raise UsageError(f"{what}: horizon is [low, high] in degrees, got {horizon!r}")
    horizon = tuple(float(_json_number(x, False, f"{what}: horizon")) for x in horizon)
    if not -85.0 <= horizon[0] <= horizon[1] <= 85.0:
        raise UsageError(f"{what}: horizon {list(horizon)} is outside -85..85 or empty")
    path = _json_string(raw.get("trajectory", "none"), f"{what}: trajectory")
    if path not in ("none", "orbit"):
        raise UsageError(f"{what}: trajectory is none or orbit, got {path!r}")
    if path == "orbit" and values["azimuth"].low is None:
        raise UsageError(f"{what}: trajectory orbit needs an azimuth range [from, to] (its arc)")
    return CameraSpec(**values, min_visible=fraction, min_pixels=pixels, min_fraction=share,
                      horizon=horizon, not_visible=mode, attempts=attempts, views=views, up=up,
                      trajectory=path)  # fmt: skip


LIGHT_RANGES = {  # name -> (default, low, high)
    "count": ((1, 3), 1, 8),
    "energy": ((2.0, 5.0), 0.0, 100.0),
    "temperature": ((3200.0, 7500.0), 800.0, 20000.0),
    "angle": ((2.0, 15.0), 0.0, 90.0),
    "azimuth": ((-70.0, 70.0), -180.0, 180.0),
    "elevation": ((0.0, 60.0), -89.0, 89.0),
}
TOTAL_ENERGY = (0.0, 800.0)  # lights.total's bounds: LIGHT_RANGES' count x energy
WORLD_KEYS = frozenset(("color", "strength", "hdri", "rotation"))


@dataclass(frozen=True)
class LightsSpec:
    """Drawn suns (``look.add_lights``): each field a Choice."""

    count: Choice
    energy: Choice
    temperature: Choice
    angle: Choice
    azimuth: Choice
    elevation: Choice
    total: Choice | None = None  # the suns' summed energy; ``energy`` then sets their shares


@dataclass(frozen=True)
class WorldSpec:
    """A drawn world colour (``color``: low and high RGB) or an HDRI file, and its strength."""

    color: tuple = ((0.02, 0.02, 0.02), (0.3, 0.3, 0.3))
    strength: Choice = Choice(values=(1.0,))
    hdri: str | None = None
    rotation: Choice = Choice(low=0.0, high=360.0)


def _range(raw: dict, key: str, default, low, high, what: str, integer: bool = False) -> Choice:
    v = raw.get(key, default)
    nums = list(v) if isinstance(v, (list, tuple)) else [v]
    if not 1 <= len(nums) <= 2:
        raise UsageError(f"{what}: {key}: a range is [low, high], got {v!r}")
    nums = [_json_number(x, integer, f"{what}: {key}") for x in nums]
    if not all(low <= x <= high for x in nums) or nums[0] > nums[-1]:
        raise UsageError(f"{what}: {key}: {v!r} is outside {low:g}..{high:g} or empty")
    if len(nums) == 1 or nums[0] == nums[1]:
        return Choice(values=(nums[0],))
    return Choice(low=nums[0], high=nums[1], integer=integer)


def parse_lights(raw, what: str = "lights") -> LightsSpec:
    """A ``lights`` object: ranges for count, energy (W/m^2), temperature (K), angle,
    azimuth and elevation (degrees, relative to the camera); each has a default. ``total``
    (W/m^2, no default) bounds the suns' summed energy: with it, ``energy`` draws their
    shares and the sum is drawn from ``total`` (an exposure that holds however many suns)."""
    if not isinstance(raw, dict):
        raise SpecTypeError(f'{what}: expected an object like {{"count": [1, 3]}}')
    _unknown_keys(raw, {*LIGHT_RANGES, "total"}, f"{what}: ")
    ranges = {
        key: _range(raw, key, d, lo, hi, what, integer=key == "count")
        for key, (d, lo, hi) in LIGHT_RANGES.items()
    }
    if "total" in raw:
        ranges["total"] = _range(raw, "total", None, *TOTAL_ENERGY, what)
    if ranges["energy"].low is None and ranges["energy"].values == (0.0,) and "total" in ranges:
        raise UsageError(f"{what}: total needs an energy above 0 to share out")
    return LightsSpec(**ranges)


def parse_world(raw, what: str = "world", base: Path | None = None) -> WorldSpec:
    """A ``world`` object: ``color`` ``[[r, g, b], [r, g, b]]`` (or one ``[r, g, b]``) and
    ``strength``, or ``hdri`` (a file path) with ``rotation`` (degrees round Z)."""
    if not isinstance(raw, dict):
        raise SpecTypeError(f'{what}: expected an object like {{"hdri": "sky.exr"}}')
    _unknown_keys(raw, WORLD_KEYS, f"{what}: ")
    color = WorldSpec.color
    if "color" in raw:
        c = raw["color"]
        pair = c if isinstance(c, list) and len(c) == 2 and isinstance(c[0], list) else [c, c]
        rows = []
        for row in pair:
            if not isinstance(row, list) or len(row) != 3:
                raise SpecTypeError(f"{what}: color: expected [r, g, b] or two of them, got {c!r}")
            row = [float(_json_number(x, False, f"{what}: color")) for x in row]
            if not all(0.0 <= x <= 100.0 for x in row):
                raise UsageError(f"{what}: color: values are 0..100, got {row}")
            rows.append(tuple(row))
        if any(a > b for a, b in zip(rows[0], rows[1], strict=True)):
            raise UsageError(f"{what}: color: low {rows[0]} is above high {rows[1]}")
        color = tuple(rows)
    hdri = None
    if "hdri" in raw:
        hdri = str(_path(raw["hdri"], base, f"{what}: hdri"))
        if "color" in raw:
            raise UsageError(f"{what}: give color or hdri, not both")
    return WorldSpec(
        color=color,
        strength=_range(raw, "strength", 1.0, 0.0, 100.0, what),
        hdri=hdri,
        rotation=_range(raw, "rotation", [0.0, 360.0], -360.0, 360.0, what),
    )


def parse_regions(value, what: str, *, text: bool) -> tuple:
    """``skin`` (every facial region), ``any`` (the whole mesh: no regions found; returns
    ``()``) or region names: ``cheek,forehead`` or a JSON list."""
    from .. import skin

    if isinstance(value, str):
        names = [v.strip() for v in value.split(",") if v.strip()]
    elif not text and isinstance(value, list) and all(isinstance(v, str) for v in value):
        names = list(value)
    else:
        raise SpecTypeError(f'{what}: expected region names, "skin" or "any", got {value!r}')
    if not names:
        raise UsageError(f"{what}: empty")
    if names == ["skin"]:
        return tuple(skin.REGIONS)
    if names == ["any"]:
        return ()
    bad = [n for n in names if n not in skin.REGIONS]
    if bad:
        raise UsageError(
            f"{what}: unknown region {bad[0]!r}; expected skin, any or some of "
            f"{', '.join(skin.REGIONS)}"
        )
    return tuple(dict.fromkeys(names))


SKIN_TONE_PRESETS = ("I", "II", "III", "IV", "V", "VI")  # "presets": the six of skin.SKIN_TONES


def parse_skin_tones(value, what: str, *, text: bool) -> tuple:
    """The skin tones one is drawn from per wound set: ``presets`` (the six Fitzpatrick-like
    ones), or names (``I,III,V`` or a JSON list; ``material`` allowed); one name fixes it."""
    from .. import skin

    if isinstance(value, str):
        names = [v.strip() for v in value.split(",") if v.strip()]
    elif not text and isinstance(value, list) and all(isinstance(v, str) for v in value):
        names = list(value)
    else:
        raise SpecTypeError(f'{what}: expected skin tone names or "presets", got {value!r}')
    if not names:
        raise UsageError(f"{what}: empty")
    if names == ["presets"]:
        return SKIN_TONE_PRESETS
    bad = [n for n in names if n not in skin.SKIN_TONES]
    if bad:
        raise UsageError(
            f"{what}: unknown skin tone {bad[0]!r}; expected presets or some of "
            f"{', '.join(skin.SKIN_TONES)}"
        )
    return tuple(dict.fromkeys(names))


# Default sizes in mm (a wound's length, its longest side) per wound type when "size_mm" is
# "default"; docs/batch.md ("Sizes") gives the source of each, or says there is none:
# laceration: facial lacerations in an emergency department, mean length 24 mm, lengths over
# 50 mm singled out (a uniform 10..40 mm has mean 25 mm); burn_full: cigarette burns, the one
# full-thickness facial burn published in mm, 5..8 mm typical, 8..9 mm seen; abrasion, deep,
# burn_partial: no published size in mm found, this project's choice.
DEFAULT_SIZES_MM = {
    "abrasion": (10.0, 40.0),
    "laceration": (10.0, 40.0),
    "deep": (5.0, 25.0),
    "burn_partial": (15.0, 60.0),
    "burn_full": (5.0, 10.0),
}


def parse_sizes(value, what: str, *, text: bool) -> dict:
    """Wound lengths in mm: ``"default"`` (``DEFAULT_SIZES_MM``), one range for every type
    (``"10:30"``, ``[10, 30]``) or, in JSON, ``{"abrasion": [10, 40], ...}``."""
    from .. import skin

    if value == "default":
        pairs = {t: list(r) for t, r in DEFAULT_SIZES_MM.items()}
    elif isinstance(value, dict) and not text:
        bad = sorted(set(value) - set(skin.WOUND_TYPES))
        if bad:
            raise UsageError(f"{what}: unknown wound type {bad[0]!r}")
        pairs = {t: value.get(t, list(DEFAULT_SIZES_MM[t])) for t in skin.WOUND_TYPES}
    else:
        if isinstance(value, str):
            parts = value.split(":")
            nums = [_text_number(x, False, what) for x in parts]
        elif isinstance(value, list) and not text:
            nums = [_json_number(x, False, what) for x in value]
        else:
            nums = [_json_number(value, False, what)]
        pairs = {t: nums for t in skin.WOUND_TYPES}
    out = {}
    for t, nums in pairs.items():
        nums = list(nums) if isinstance(nums, (list, tuple)) else [nums]
        nums = [float(_json_number(x, False, f"{what}: {t}")) for x in nums]
        if not 1 <= len(nums) <= 2 or not all(0.1 <= x <= 1000 for x in nums) or nums[0] > nums[-1]:
            raise UsageError(f"{what}: {t}: a length in mm is 0.1..1000, or a range; got {nums}")
        out[t] = Choice(values=(nums[0],)) if len(nums) == 1 else Choice(low=nums[0], high=nums[1])
    return out


CYCLES_KEYS = {"adaptive": bool, "denoiser": str, "persistent_data": bool, "tile_size": int}


def parse_cycles(raw, what: str = "cycles") -> dict:
    """Render options: ``adaptive`` (adaptive sampling, default false), ``denoiser``
    (``OPENIMAGEDENOISE``, the default, or ``none``), ``persistent_data`` (default false),
    ``tile_size`` (pixels, 8..8192; default Blender's 2048)."""
    if not isinstance(raw, dict):
        raise SpecTypeError(f'{what}: expected an object like {{"adaptive": true}}')
    _unknown_keys(raw, CYCLES_KEYS, f"{what}: ")
    for key, kind in CYCLES_KEYS.items():
        if key in raw and not isinstance(raw[key], kind):
            raise SpecTypeError(f"{what}: {key}: expected {kind.__name__}, got {raw[key]!r}")
    if raw.get("denoiser", "none") not in ("OPENIMAGEDENOISE", "none"):
        raise UsageError(f"{what}: denoiser is OPENIMAGEDENOISE or none, got {raw['denoiser']!r}")
    if "tile_size" in raw and (
        isinstance(raw["tile_size"], bool) or not 8 <= raw["tile_size"] <= 8192
    ):
        raise UsageError(f"{what}: tile_size is 8..8192 pixels, got {raw['tile_size']!r}")
    return dict(raw)


def expand_views(jobs: list) -> list:
    """A job with ``"views": N`` becomes N jobs, one image each: ``name view j``, outputs
    ``<stem>.v<j><suffix>``; each view draws its camera from the job's seed and j."""
    out = []
    for job in jobs:
        if job.camera is None or job.camera.views == 1 or job.error:
            out.append(job)
            continue
        for j in range(1, job.camera.views + 1):
            paths = {}
            for key in OUTPUT_KEYS:
                path = getattr(job, key)
                if path is not None:
                    paths[key] = path.with_name(f"{path.stem}.v{j}{path.suffix}")
            out.append(replace(job, name=f"{job.name} view {j}", view=j, **paths))
    return out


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
    instances: Path | None = None
    semantic: Path | None = None
    depth_map: Path | None = None
    normal_map: Path | None = None
    tissue_map: Path | None = None
    samples: int = 16
    resolution: tuple[int, int] = (512, 512)
    seed: int = 0
    unit_scale: float | None = None
    camera: CameraSpec | None = None  # a view drawn on a shell (None: the fixed camera)
    lights: LightsSpec | None = None  # drawn suns (None: the file's lights, else one sun)
    world: WorldSpec | None = None  # a drawn world (None: the file's, else a dim grey)
    # facial regions random wounds may land in; () anywhere ("any"); None not given: every
    # facial region for --random without --within (wanted_regions), else none found
    regions: tuple | None = None
    head_up: tuple | None = None  # the head's up and forward, if the landmarks are not to
    head_forward: tuple | None = None  # be trusted (regions.find_frame)
    size_mm: dict | None = None  # wound type -> Choice of the width in mm (None: by level)
    max_faces: int = 50000  # a wound estimated to tag more faces is refused before its tag
    cycles: dict | None = None  # render options: adaptive, denoiser, persistent_data
    skin_tones: tuple | None = None  # one drawn per wound set for its new wounds (None: none)
    view: int = 0  # which of the camera's views this job renders (1..views), 0 if one
    error: str | None = None  # a spec problem found while reading: the job fails when run


def wanted_regions(job: Job) -> tuple:
    """The facial regions to find and to scatter ``--random`` wounds in: those given; by
    default every one (wounds on facial skin) for random wounds not restricted by ``within``;
    ``()``: find none (``"any"``, or no random wounds asked for)."""
    if job.regions is not None:
        return job.regions
    if job.random is not None and job.random.within is None:
        from .. import skin

        return tuple(skin.REGIONS)
    return ()


# The built-in defaults, in the batch's units (the angle in degrees), and the wound's name.
BUILTIN_SETTINGS = {s.batch_key: Choice(values=(s.batch_default,)) for s in schema.SETTINGS}
BUILTIN_SETTINGS["name"] = Choice(values=("Wound",))


def resolve_settings(job: Job, wound: WoundSpec | None, rng: random.Random) -> dict:
    """One wound's settings (batch key -> value): the wound's, else the job's, else the
    defaults; ranges and lists drawn from ``rng`` in ``SETTINGS`` order."""
    merged = dict(BUILTIN_SETTINGS)
    merged.update(job.settings)
    if wound is not None:
        merged.update(wound.settings)
    return {key: choice.draw(rng) for key, choice in merged.items()}


def add_wound_arguments(group) -> None:
    """One option per setting of the schema (``--level``, ``--depth-scale`` ...), whose
    argparse type checks the value as the add-on does: argparse exits 2 on a bad one."""
    for s in schema.SETTINGS:

        def parse(text, s=s):
            try:
                return setting_choice(s, text, s.option, text=True)
            except UsageError as e:
                raise argparse.ArgumentTypeError(str(e).removeprefix(f"{s.option}: ")) from None

        metavar = {"angle": "DEG", "mm": "MM"}.get(s.unit, s.batch_key.upper())
        group.add_argument(
            s.option, dest=s.batch_key, metavar=metavar, type=parse, help=s.batch_help()
        )


def build_parser() -> argparse.ArgumentParser:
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
    where.add_argument(
        "--regions",
        metavar="NAMES",
        help="find the facial regions on the head (docs/batch.md) and scatter --random "
        "wounds only in these (skin: every facial region, the default for --random without "
        "--within; or e.g. cheek,forehead; any: anywhere on the mesh, no regions found); "
        "each wound's region is then the one it landed in",
    )
    where.add_argument(
        "--head-up",
        metavar="X,Y,Z",
        dest="head_up",
        help="the head's up axis, when its landmarks are not to be trusted (with --regions)",
    )
    where.add_argument(
        "--head-forward",
        metavar="X,Y,Z",
        dest="head_forward",
        help="the direction the face looks, with --head-up (with --regions)",
    )
    where.add_argument(
        "--size-mm",
        metavar="MM",
        dest="size_mm",
        help="each wound's length (longest side) in mm (a range LOW:HIGH, or 'default' for "
        "the per-type ranges of docs/batch.md, from published sizes where there are any); its "
        "width is the length over the aspect, its level size follows from its level",
    )
    where.add_argument(
        "--max-faces",
        metavar="N",
        dest="max_faces",
        help="refuse, before tagging, a wound estimated to cover more faces (default 50000)",
    )
    wound = p.add_argument_group("wound (ranges and lists allowed, see below)")
    add_wound_arguments(wound)
    wound.add_argument(
        "--name", metavar="NAME", help="wound name; later ones get .001, .002 ... (default Wound)"
    )
    wound.add_argument(
        "--skin-tones",
        metavar="NAMES",
        dest="skin_tones",
        help="draw one skin tone per wound set (an image and its views) from these, seeded "
        "by --seed, for its new wounds: presets (I..VI) or e.g. I,III,V; one name fixes it. "
        "A wound's own skin_tone in a spec wins; recorded in --meta and COCO",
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
    for key, text in OUTPUT_HELP.items():
        out.add_argument("--" + key.replace("_", "-"), dest=key, metavar="OUT.png", help=text)
    out.add_argument(
        "--camera",
        metavar="JSON",
        help='views on a shell round the wounds, e.g. \'{"views": 4, "azimuth": [-40, 40], '
        '"elevation": [-10, 30], "distance": [0.9, 1.5], "lens": [35, 85], "roll": [-5, 5], '
        '"min_visible": 0.5, "not_visible": "resample"}\' (see docs/batch.md)',
    )
    out.add_argument(
        "--cycles",
        metavar="JSON",
        help='render options: \'{"adaptive": true, "denoiser": "none", "persistent_data": '
        'true, "tile_size": 128}\' (defaults false, OPENIMAGEDENOISE, false, 2048)',
    )
    out.add_argument(
        "--lights",
        metavar="JSON",
        help='drawn suns instead of the file\'s lights, e.g. \'{"count": [1, 3], "energy": '
        '[2, 5], "temperature": [3200, 7500], "azimuth": [-70, 70], "elevation": [0, 60]}\' '
        "(relative to the camera; see docs/batch.md)",
    )
    out.add_argument(
        "--world",
        metavar="JSON",
        help='a drawn world: \'{"color": [[0, 0, 0], [0.3, 0.3, 0.3]], "strength": [0.5, 1]}\' '
        'or \'{"hdri": "sky.exr", "rotation": [0, 360]}\'',
    )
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
    runs = p.add_argument_group("runs across machines (docs/batch.md)")
    runs.add_argument(
        "--manifest",
        metavar="MANIFEST.jsonl",
        help="one JSON line per finished job (its outputs and labels); a rerun skips the "
        "jobs it lists as done with the same definition and files in place",
    )
    runs.add_argument(
        "--coco", metavar="COCO.json", help="write one COCO instances file (needs --manifest)"
    )
    runs.add_argument(
        "--shard",
        metavar="K/N",
        help="run every N-th job from the K-th (1-based); default from SLURM_ARRAY_TASK_ID "
        "or JOB_COMPLETION_INDEX; the manifest becomes <stem>.shard-K-of-N<suffix>; "
        "then `batch.py merge --manifest M --coco C`",
    )
    runs.add_argument(
        "--shards",
        metavar="N",
        type=int,
        help="the shard count when the index comes from the environment "
        "(default SLURM_ARRAY_TASK_COUNT)",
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
    _json_string(value, what, "a file path")
    if not value:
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
    """The wound options given on the command line: key -> Choice (checked by argparse)."""
    settings = {key: getattr(args, key) for key in WOUND_KEYS if getattr(args, key) is not None}
    if args.name is not None:
        settings["name"] = name_choice(args.name, "--name", text=True)
    return settings


def _cycles_option(value, what: str, *, text: bool) -> dict:
    if text:
        try:
            value = json.loads(value)
        except json.JSONDecodeError as e:
            raise UsageError(f"{what}: bad JSON: {e.msg}") from None
    try:
        return parse_cycles(value, what)
    except SpecTypeError as e:
        if text:
            raise UsageError(str(e)) from None
        raise


def _positive(value, what: str, *, text: bool) -> int:
    if text:
        value = _text_number(value, True, what)
    return _samples(value, what)


# The job options beside the wound settings, the view and the lighting: the same key in a
# job, in "defaults" and (as --key-name) on the command line, each read by one parser
# (value, what, text=) that checks it.
JOB_OPTIONS = {
    "regions": parse_regions,
    "head_up": parse_point,
    "head_forward": parse_point,
    "size_mm": parse_sizes,
    "skin_tones": parse_skin_tones,
    "max_faces": _positive,
    "cycles": _cycles_option,
}


def job_options(raw: dict, prefix: str = "") -> dict:
    """The ``JOB_OPTIONS`` given in a job or in ``defaults`` (JSON values), checked."""
    return {
        k: parse(raw[k], prefix + k, text=False) for k, parse in JOB_OPTIONS.items() if k in raw
    }


def jobs_from_args(args, current_file: Path | None) -> list[Job]:
    settings = cli_settings(args)
    resolution = parse_resolution(args.resolution)
    unit_scale = (
        None if args.unit_scale is None else _unit_scale(args.unit_scale, "--unit-scale", text=True)
    )
    if args.samples < 1:
        raise UsageError("--samples must be >= 1")
    head = {
        key: parse(getattr(args, key), "--" + key.replace("_", "-"), text=True)
        for key, parse in JOB_OPTIONS.items()
        if getattr(args, key) is not None
    }
    camera = lights = world = None
    for option, parse in (("camera", parse_camera), ("lights", parse_lights),
                          ("world", parse_world)):  # fmt: skip
        text = getattr(args, option)
        if text is None:
            continue
        try:
            raw = json.loads(text)
        except json.JSONDecodeError as e:
            raise UsageError(f"--{option}: bad JSON: {e.msg}") from None
        try:
            value = parse(raw, f"--{option}")
        except SpecTypeError as e:
            raise UsageError(str(e)) from None
        camera = value if option == "camera" else camera
        lights = value if option == "lights" else lights
        world = value if option == "world" else world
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
            + tuple(("--" + k.replace("_", "-"), getattr(args, k)) for k in OUTPUT_HELP)
            if v
        ]
        if given:
            raise UsageError(f"{', '.join(given)}: with --spec, set these per job in the spec")
        return jobs_from_spec(
            Path(args.spec),
            settings,
            args.samples,
            resolution,
            args.seed,
            unit_scale,
            current_file=current_file,
            camera=camera,
            lights=lights,
            world=world,
            head=head,
        )
    negative = [f for f in args.face if f < 0]
    if negative:
        raise UsageError(f"--face: a face index is >= 0, got {negative[0]}")
    if args.face and args.point:
        raise UsageError("--face and --point: give one kind of seed per job (or use --spec)")
    if args.random is not None and args.random < 1:
        raise UsageError(f"--random must be >= 1, got {args.random}")
    if args.within and args.random is None:
        raise UsageError("--within only applies to --random")
    if not (args.face or args.point or args.random):
        raise UsageError("nothing to do: give --face, --point, --random or --spec")
    if not any(getattr(args, key) for key in OUTPUT_KEYS):
        raise UsageError("no output: give --output, --render, --mask, --meta or a label map")
    if args.input:
        source = Path(args.input)
        _check_input_suffix(source, "--input")
    elif current_file is not None:
        source = None
    else:
        raise UsageError("no input: give --input FILE (or open a .blend in Blender)")
    seen: dict[str, str] = {}
    for key in OUTPUT_KEYS:
        path, opt = getattr(args, key), "--" + key.replace("_", "-")
        _check_output_suffix(_path(path, None, opt), OUTPUT_SUFFIXES[key], opt)
        if path:
            first = seen.setdefault(_file_key(Path(path)), opt)
            if first != opt:
                raise UsageError(f"{first} and {opt}: both write {path}")
    wounds = [WoundSpec(face=f) for f in args.face]
    wounds += [WoundSpec(point=parse_point(p, "--point", text=True)) for p in args.point]
    rnd = RandomSpec(args.random, args.seed, args.within) if args.random else None
    name = (source or current_file).stem
    jobs = [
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
            **{key: _path(getattr(args, key), None, "") for key in OUTPUT_HELP},
            samples=args.samples,
            resolution=resolution,
            seed=args.seed,
            unit_scale=unit_scale,
            camera=camera,
            lights=lights,
            world=world,
            **head,
        )
    ]
    return expand_views(jobs)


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


def _spec_settings(raw: dict, what: str) -> dict:
    """The wound settings a spec object gives: key -> Choice."""
    return {
        key: setting_choice(schema.BY_KEY[key], raw[key], f"{what}{key}", text=False)
        for key in WOUND_KEYS
        if key in raw
    }


def _same_file(a: Path, b: Path) -> bool:
    return _file_key(a) == _file_key(b)


def _file_key(path: Path) -> str:
    return os.path.normcase(os.path.realpath(path))


def _check_distinct_outputs(jobs: list[Job], labels: list[str], where: str) -> None:
    """Two outputs on one path (in one job or in two) would overwrite each other: refuse the
    spec, naming both."""
    seen: dict[str, str] = {}
    for job, label in zip(jobs, labels, strict=True):
        if job.error:
            continue  # it writes nothing
        for key in OUTPUT_KEYS:
            path = getattr(job, key)
            if path is None:
                continue
            here = f'{label} "{key}"'
            first = seen.setdefault(_file_key(path), here)
            if first != here:
                raise UsageError(f"{where}{first} and {here} both write {path}")


def jobs_from_spec(
    path: Path,
    cli: dict,
    samples: int,
    resolution,
    seed: int,
    unit_scale,
    *,
    current_file: Path | None = None,
    camera: CameraSpec | None = None,
    lights: LightsSpec | None = None,
    world: WorldSpec | None = None,
    head: dict | None = None,
):
    """The jobs of spec file ``path``. ``current_file``: the file Blender has open (the input
    of a job without ``"input"``); without one, such a job fails before it runs."""
    data = load_spec_json(path)
    where = f"--spec {path}: "
    if not isinstance(data, dict) or not isinstance(data.get("jobs"), list):
        raise UsageError(f'{where}expected an object with a "jobs" list')
    _unknown_keys(data, SPEC_KEYS, where)
    if not data["jobs"]:
        raise UsageError(f'{where}"jobs" is empty')
    base = path.parent
    head = dict(head or {})
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict):
        raise UsageError(f'{where}"defaults" must be an object')
    try:
        _unknown_keys(defaults, DEFAULTS_KEYS, "defaults: ")
        settings = dict(cli)
        settings.update(_spec_settings(defaults, "defaults: "))
        if "unit_scale" in defaults:
            unit_scale = _unit_scale(defaults["unit_scale"], "defaults: unit_scale", text=False)
        if "samples" in defaults:
            samples = _samples(defaults["samples"], "defaults: samples")
        if "resolution" in defaults:
            resolution = parse_resolution(defaults["resolution"], "defaults: resolution")
        if "camera" in defaults:
            camera = parse_camera(defaults["camera"], "defaults: camera")
        if "lights" in defaults:
            lights = parse_lights(defaults["lights"], "defaults: lights")
        if "world" in defaults:
            world = parse_world(defaults["world"], "defaults: world", base)
        head.update(job_options(defaults, "defaults: "))
    except UsageError as e:
        raise UsageError(f"{where}{e}") from None
    jobs, labels = [], []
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
            camera=camera,
            lights=lights,
            world=world,
            **head,
        )
        label = job.name if job.name == f"job {i}" else f"job {i} ({job.name!r})"
        try:
            _fill_job(job, raw, base)
            if job.input is None and current_file is None:
                raise UsageError('no "input", and Blender has no file open to wound instead')
        except SpecTypeError as e:
            raise UsageError(f"{where}{label}: {e}") from None
        except UsageError as e:
            job.error = str(e)
        views = expand_views([job])
        jobs += views
        labels += (
            [label] if len(views) == 1 else [f"{label} view {j}" for j in range(1, len(views) + 1)]
        )
    _check_distinct_outputs(jobs, labels, where)
    return jobs


def _fill_job(job: Job, raw, base: Path) -> None:
    if not isinstance(raw, dict):
        raise SpecTypeError(f"expected an object, got {type(raw).__name__}")
    if "name" in raw:
        _json_string(raw["name"], "name", "a job name")
    _unknown_keys(raw, JOB_KEYS, "")
    job.settings.update(_spec_settings(raw, ""))
    if "input" in raw and raw["input"] is None:
        raise SpecTypeError("input: expected a file path, got null")
    job.input = _path(raw.get("input"), base, "input")
    if job.input is not None:
        _check_input_suffix(job.input, "input")
    if raw.get("object") is not None:
        job.object = _json_string(raw["object"], "object")
    for key, suffix in OUTPUT_SUFFIXES.items():
        value = _path(raw.get(key), base, key)
        _check_output_suffix(value, suffix, key)
        setattr(job, key, value)
    if not any(getattr(job, key) for key in OUTPUT_KEYS):
        raise UsageError('no output: give "output", "render", "mask", "meta" or a label map')
    if "unit_scale" in raw:
        job.unit_scale = _unit_scale(raw["unit_scale"], "unit_scale", text=False)
    if "samples" in raw:
        job.samples = _samples(raw["samples"], "samples")
    if "camera" in raw:
        job.camera = parse_camera(raw["camera"])
    if "lights" in raw:
        job.lights = parse_lights(raw["lights"])
    if "world" in raw:
        job.world = parse_world(raw["world"], "world", base)
    for key, value in job_options(raw).items():
        setattr(job, key, value)
    if "resolution" in raw:
        job.resolution = parse_resolution(raw["resolution"], "resolution")
    wounds = raw.get("wounds", [])
    if not isinstance(wounds, list):
        raise SpecTypeError(f"wounds: expected a list, got {wounds!r}")
    for k, w in enumerate(wounds, 1):
        what = f"wounds[{k}]: "
        if not isinstance(w, dict):
            raise SpecTypeError(f"{what}expected an object, got {w!r}")
        _unknown_keys(w, WOUND_KEYS + ("face", "point", "name"), what)
        spec = WoundSpec(settings=_spec_settings(w, what))
        if "name" in w:
            spec.settings["name"] = name_choice(w["name"], f"{what}name", text=False)
        if ("face" in w) == ("point" in w):
            raise UsageError(f'{what}give exactly one of "face" and "point"')
        if "face" in w:
            spec.face = _json_number(w["face"], True, f"{what}face")
            if spec.face < 0:
                raise UsageError(f"{what}face: a face index is >= 0, got {spec.face}")
        else:
            spec.point = parse_point(w["point"], f"{what}point", text=False)
        job.wounds.append(spec)
    if "random" in raw:
        r = raw["random"]
        if not isinstance(r, dict):
            raise SpecTypeError('random: expected an object like {"count": 10, "seed": 1}')
        _unknown_keys(r, RANDOM_KEYS, "random: ")
        if "count" not in r:
            raise UsageError('random: "count" is missing')
        count = _json_number(r["count"], True, "random: count")
        if count < 1:
            raise UsageError(f"random: count must be >= 1, got {count}")
        within = r.get("within")
        if within is not None:
            _json_string(within, "random: within", "a vertex group name")
        attempts = _json_number(r.get("attempts", 50), True, "random: attempts")
        if attempts < 1:
            raise UsageError(f"random: attempts must be >= 1, got {attempts}")
        job.random = RandomSpec(
            count, _json_number(r.get("seed", job.seed), True, "random: seed"), within, attempts
        )
        job.seed = job.random.seed
    if not job.wounds and job.random is None:
        raise UsageError('no wounds: give "wounds" or "random"')
