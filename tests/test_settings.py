"""The settings schema (``addon/settings.py``) without bpy: one range per setting, checked the
same way by the engine's validation and the batch's command line and spec."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import ADDON, bpy_free

settings = bpy_free("settings")
skin = bpy_free("skin")


def test_importing_the_schema_needs_no_bpy():
    code = (
        "import runpy, sys; "
        f"loader = runpy.run_path({str(ADDON / 'batching' / 'loader.py')!r}); "
        "loader['import_bpy_free']('settings', 'batching.cli'); "
        "assert 'bpy' not in sys.modules, 'bpy was imported'"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_every_setting_once_with_its_range():
    names = [s.name for s in settings.SETTINGS]
    assert names == [
        "level",
        "region",
        "wound_type",
        "shape",
        "aspect",
        "angle",
        "level_size",
        "depth_scale",
        "age",
        "skin_tone",
    ]
    level = settings.BY_NAME["level"]
    assert (level.kind, level.default, level.min, level.max) == ("int", 3, 1, 200)
    assert (level.soft_min, level.soft_max) == (1, 20)
    assert settings.MAX_LEVEL == 200
    assert settings.BY_NAME["aspect"].min == 0.05 and settings.BY_NAME["aspect"].max == 20.0
    depth = settings.BY_NAME["depth_scale"]
    assert depth.min == 0.0 and depth.max is None
    assert settings.BY_NAME["region"].ids == tuple(skin.REGIONS)
    assert settings.BY_NAME["wound_type"].ids == tuple(skin.WOUND_TYPES)
    assert settings.BY_NAME["shape"].ids == tuple(skin.SHAPES)
    assert all(len(item) == 3 and item[2] for s in settings.SETTINGS for item in s.items)
    assert settings.KEYS == (
        "level",
        "region",
        "type",
        "shape",
        "aspect",
        "angle",
        "level_size",
        "depth_scale",
        "age",
        "skin_tone",
    )
    assert settings.BY_KEY["depth_scale"].option == "--depth-scale"
    assert settings.BY_KEY["angle"].record_key == "angle_deg"


def test_validate_fills_defaults_and_keeps_types():
    got = settings.validate({"level": np.int64(5), "aspect": 2, "region": "jaw"})
    assert list(got) == list(settings.NAMES)
    assert got["level"] == 5 and type(got["level"]) is int
    assert got["aspect"] == 2.0 and type(got["aspect"]) is float
    assert got["region"] == "jaw" and got["wound_type"] == "laceration"
    assert settings.validate({"level": 200})["level"] == 200
    assert settings.validate({"level": 1}, complete=False) == {"level": 1}


@pytest.mark.parametrize(
    "values, message",
    [
        ({"level": 0}, "level must be >= 1, got 0: out of range 1..200"),
        ({"level": 201}, "level must be <= 200, got 201: out of range 1..200"),
        ({"level": -3}, "level must be >= 1"),
        ({"level": 2.5}, "level must be an integer, got 2.5"),
        ({"level": 3.0}, "level must be an integer, got 3.0"),
        ({"level": "3"}, "level must be an integer, got '3'"),
        ({"level": True}, "level must be an integer, got True"),
        ({"aspect": 0.0}, "aspect must be >= 0.05, got 0.0"),
        ({"aspect": 21}, "aspect must be <= 20"),
        ({"aspect": math.nan}, "aspect must be a finite number, got nan"),
        ({"aspect": "2"}, "aspect must be a number, got '2'"),
        ({"angle": math.inf}, "angle must be a finite number"),
        ({"depth_scale": -1.0}, "depth scale must be >= 0, got -1.0"),
        ({"region": "elbow"}, "unknown region 'elbow'; expected one of forehead, temple"),
        ({"region": 3}, "region must be a name (forehead"),
        ({"wound_type": "bite"}, "unknown wound type 'bite'; expected one of abrasion"),
        ({"shape": "circle"}, "unknown shape 'circle'; expected one of square, seed"),
        ({"colour": "red"}, "unknown setting 'colour'; expected level, region"),
    ],
)
def test_validation_rejects_wrong_types_and_values_out_of_range(values, message):
    with pytest.raises(settings.SettingError) as err:
        settings.validate(values)
    assert message in str(err.value)
    assert isinstance(err.value, ValueError)


def test_blender_properties_from_the_schema():
    kind, kw = settings.BY_NAME["level"].blender_property(update=print)
    assert kind == "IntProperty" and kw["update"] is print
    bounds = (kw["min"], kw["max"], kw["soft_min"], kw["soft_max"], kw["default"])
    assert bounds == (1, 200, 1, 20, 3)
    kind, kw = settings.BY_NAME["level"].blender_property(hard=False)
    assert "min" not in kw and "max" not in kw and kw["soft_max"] == 20
    kind, kw = settings.BY_NAME["angle"].blender_property()
    assert kind == "FloatProperty" and kw["subtype"] == "ANGLE"
    kind, kw = settings.BY_NAME["region"].blender_property()
    assert kind == "EnumProperty" and [i[0] for i in kw["items"]] == list(skin.REGIONS)
    assert kw["default"] == "cheek" and kw["description"]


def test_batch_units_and_help():
    angle = settings.BY_NAME["angle"]
    assert angle.from_batch(90) == pytest.approx(math.pi / 2)
    assert angle.to_batch(math.pi) == pytest.approx(180)
    assert settings.BY_NAME["level"].batch_help().endswith("1..200 (default 3)")
    assert "in degrees" in angle.batch_help()
    assert "burn_full" in settings.BY_NAME["wound_type"].batch_help()


def test_a_new_setting_is_one_entry():
    """What a ``level_size`` (mm) and an ``age`` enum would be: the schema's own
    checks, help and Blender properties follow from the entry alone."""
    size = settings.Setting("level_size", "Level Size", "Spacing of the levels", default=0.0,
                            min=0.0, soft_max=10.0, unit="mm")  # fmt: skip
    assert size.check(2.5) == 2.5 and size.record_key == "level_size_mm"
    with pytest.raises(settings.SettingError, match="level size must be >= 0"):
        size.check(-1.0)
    assert "in mm" in size.batch_help() and size.option == "--level-size"
    items = (("fresh", "Fresh", "Hours"), ("healing", "Healing", "Days"))
    age = settings.Setting("age", "Age", "How old the wound is", default="fresh", items=items)
    assert age.blender_property()[0] == "EnumProperty"
    with pytest.raises(settings.SettingError, match="unknown age 'old'"):
        age.check("old")
    with pytest.raises(ValueError, match="default"):
        settings.Setting("bad", "Bad", "Out of its own range", default=0, min=1)
