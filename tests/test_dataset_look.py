"""Domain randomisation of the lighting: drawn suns and worlds, recorded in the metadata,
reproducible from the seed; a chained file's old camera and sun never light the new view."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_batch import SUZANNE, read_png, run

bpy = pytest.importorskip("bpy")
pytest.importorskip("meshtag")

LIGHTS = {"count": [2, 4], "energy": [1, 6], "temperature": [3000, 8000],
          "azimuth": [-60, 60], "elevation": [5, 50], "angle": [1, 10]}  # fmt: skip
WORLD = {"color": [[0.0, 0.1, 0.0], [0.2, 0.3, 0.4]], "strength": [0.5, 2.0]}


def lit(folder, *extra, source=SUZANNE, seed=3):
    return run("--input", source, "--random", 1, "--regions", "any", "--seed", seed, "--level", 2,
               "--render", folder / "r.png", "--meta", folder / "m.json",
               "--output", folder / "o.blend", "--resolution", "40x32", "--samples", 1,
               *extra)  # fmt: skip


@pytest.fixture(scope="module")
def drawn(addon, tmp_path_factory):
    d = tmp_path_factory.mktemp("look")
    proc = lit(d, "--lights", json.dumps(LIGHTS), "--world", json.dumps(WORLD))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return d, json.loads((d / "m.json").read_text())


def test_every_drawn_value_is_in_its_range_and_recorded(drawn):
    _, meta = drawn
    lighting = meta["lighting"]
    assert 2 <= len(lighting["lights"]) <= 4 and lighting["file_lights"] == "hidden"
    names = {"energy": "energy", "temperature_k": "temperature", "azimuth_deg": "azimuth",
             "elevation_deg": "elevation", "angle_deg": "angle"}  # fmt: skip
    for light in lighting["lights"]:
        for key, name in names.items():
            low, high = LIGHTS[name]
            assert low <= light[key] <= high, (key, light[key])
    low, high = WORLD["color"]
    assert all(a <= c <= b for a, c, b in zip(low, lighting["world"]["color"], high, strict=True))
    assert 0.5 <= lighting["world"]["strength"] <= 2.0
    assert meta["render_settings"] == {"samples": 1, "resolution": [40, 32]}


def test_the_saved_file_holds_what_the_metadata_says(drawn, addon):
    d, meta = drawn
    bpy.ops.wm.open_mainfile(filepath=str(d / "o.blend"))
    scene = bpy.context.scene
    lights = sorted((o for o in scene.objects if o.type == "LIGHT" and not o.hide_render),
                    key=lambda o: o.name)  # fmt: skip
    assert [o.name for o in lights] == [f"WoundLight{i + 1}" for i in range(len(lights))]
    forward = -np.array(scene.camera.matrix_world.to_3x3().col[2])
    for o, rec in zip(lights, meta["lighting"]["lights"], strict=True):
        assert o.data.energy == pytest.approx(rec["energy"], rel=1e-5)
        assert o.data.use_temperature and o.data.temperature == pytest.approx(rec["temperature_k"])
        travel = -np.array(o.matrix_world.to_3x3().col[2])  # a sun shines down its -Z
        assert travel @ forward > 0, "lit from the camera's side, never from behind"
        assert math.degrees(o.data.angle) == pytest.approx(rec["angle_deg"], abs=1e-4)
    bg = scene.world.node_tree.nodes["Background"]
    assert list(bg.inputs["Color"].default_value)[:3] == pytest.approx(
        meta["lighting"]["world"]["color"], abs=1e-6)  # fmt: skip


def test_lighting_is_reproducible_from_the_seed(drawn, tmp_path):
    d, meta = drawn
    again = lit(tmp_path, "--lights", json.dumps(LIGHTS), "--world", json.dumps(WORLD))
    assert again.returncode == 0, again.stdout + again.stderr
    assert json.loads((tmp_path / "m.json").read_text())["lighting"] == meta["lighting"]
    # the pixels (Blender's PNG also carries the file name and render time it was made with)
    np.testing.assert_array_equal(read_png(tmp_path / "r.png")[0], read_png(d / "r.png")[0])
    other = lit(tmp_path / "b", "--lights", json.dumps(LIGHTS), seed=4)
    assert other.returncode == 0, other.stdout + other.stderr
    assert json.loads((tmp_path / "b" / "m.json").read_text())["lighting"]["lights"] != (
        meta["lighting"]["lights"])  # fmt: skip


def test_a_total_holds_the_suns_summed_energy_and_energy_their_shares(drawn, addon, tmp_path):
    _, meta = drawn
    spec = {**LIGHTS, "total": [3, 4]}
    proc = lit(tmp_path, "--lights", json.dumps(spec), "--world", json.dumps(WORLD))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    suns = json.loads((tmp_path / "m.json").read_text())["lighting"]["lights"]
    unscaled = meta["lighting"]["lights"]  # the same seed without a total
    assert len(suns) == len(unscaled) >= 2
    assert 3 <= sum(s["energy"] for s in suns) <= 4
    scale = suns[0]["energy"] / unscaled[0]["energy"]
    for sun, before in zip(suns, unscaled, strict=True):
        assert sun["energy"] == pytest.approx(before["energy"] * scale, rel=1e-4)
        assert {k: v for k, v in sun.items() if k != "energy"} == (
            {k: v for k, v in before.items() if k != "energy"})  # fmt: skip
    assert scale < 1, "LIGHTS' suns sum to more than 4 W/m^2 unscaled at this seed"


def test_a_chained_file_gets_a_new_camera_and_sun_not_the_old_ones(addon, tmp_path):
    first = lit(tmp_path / "a")
    assert first.returncode == 0, first.stdout + first.stderr
    second = lit(tmp_path / "b", source=tmp_path / "a" / "o.blend", seed=9)
    assert second.returncode == 0, second.stdout + second.stderr
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "b" / "o.blend"))
    scene = bpy.context.scene
    cameras = [o for o in scene.objects if o.type == "CAMERA"]
    suns = [o for o in scene.objects if o.type == "LIGHT"]
    assert len(cameras) == 1 and cameras[0] == scene.camera
    assert len(suns) == 1, [o.name for o in suns]
    forward = -np.array(scene.camera.matrix_world.to_3x3().col[2])
    travel = -np.array(suns[0].matrix_world.to_3x3().col[2])
    assert travel @ forward > 0
    meta = json.loads((tmp_path / "b" / "m.json").read_text())
    assert meta["lighting"]["file_lights"] == "kept"
    assert [w["existing"] for w in meta["wounds"]] == [True, False]


def test_an_hdri_world_is_used_and_recorded(addon, tmp_path):
    image = bpy.data.images.new("sky", 16, 8, float_buffer=True)
    image.pixels.foreach_set(np.tile([0.2, 0.4, 0.9, 1.0], 16 * 8).astype(np.float32))
    image.filepath_raw = str(tmp_path / "sky.exr")
    image.file_format = "OPEN_EXR"
    image.save()
    world = {"hdri": str(tmp_path / "sky.exr"), "rotation": [10, 20], "strength": 1.5}
    proc = lit(tmp_path / "out", "--world", json.dumps(world))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rec = json.loads((tmp_path / "out" / "m.json").read_text())["lighting"]["world"]
    assert rec["hdri"] == str(tmp_path / "sky.exr") and 10 <= rec["rotation_deg"] <= 20
    assert rec["strength"] == 1.5
    missing = lit(tmp_path / "none", "--world", json.dumps({"hdri": str(tmp_path / "no.exr")}))
    assert missing.returncode == 1 and "hdri not found" in missing.stdout
    assert not (tmp_path / "none").exists() or not list((tmp_path / "none").iterdir())


@pytest.mark.parametrize(
    "option, value, message",
    [
        ("--lights", {"count": 0}, "count"),
        ("--lights", {"energy": [5, 1]}, "energy"),
        ("--lights", {"colour": 1}, "unknown key 'colour'"),
        ("--lights", {"total": [6, 2]}, "total"),
        ("--lights", {"total": -1}, "total"),
        ("--lights", {"energy": 0, "total": 3}, "energy above 0"),
        ("--world", {"color": [1, 2]}, "color"),
        ("--world", {"color": [0, 0, 0], "hdri": "x.exr"}, "color or hdri"),
        ("--world", "sky", "expected an object"),
    ],
)
def test_bad_lighting_options_exit_2(tmp_path, option, value, message):
    proc = lit(tmp_path, option, json.dumps(value))
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
