"""Views drawn on a shell round the wound set: ranges, an upright camera, the minimum visible
fraction (re-sample or drop), N views per wound set, reproducible from the seed."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_batch import SUZANNE, read_png, run

pytest.importorskip("bpy")
pytest.importorskip("meshtag")

CAMERA = {"views": 3, "azimuth": [-50, 50], "elevation": [-10, 30], "distance": [1.0, 1.6],
          "lens": [35, 85], "roll": [-8, 8], "min_visible": 0.6}  # fmt: skip


def views_run(folder, camera, *extra):
    # abrasions: a level-3 laceration's slit (its label: W_mask >= 0.5) can fall between the
    # pixel centres of a 64x48 image while its faces count as seen
    return run("--input", SUZANNE, "--random", 2, "--regions", "any", "--seed", 4, "--level", 3,
               "--type", "abrasion",
               "--instances", folder / "i.png", "--meta", folder / "m.json",
               "--resolution", "64x48", "--samples", 1, "--camera", json.dumps(camera),
               *extra)  # fmt: skip


@pytest.fixture(scope="module")
def shell(addon, tmp_path_factory):
    d = tmp_path_factory.mktemp("views")
    proc = views_run(d, CAMERA)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return d, proc


def test_n_views_per_wound_set_each_an_image(shell):
    d, proc = shell
    assert proc.stdout.count(" view ") == 3 and "3 of 3 jobs ok" in proc.stdout
    metas = [json.loads((d / f"m.v{j}.json").read_text()) for j in (1, 2, 3)]
    wounds = [[(w["name"], w["seed_face"]) for w in m["wounds"]] for m in metas]
    assert wounds[0] == wounds[1] == wounds[2], "the same wounds, seen from several views"
    poses = [np.array(m["camera"]["cam_to_world_blender"]) for m in metas]
    pairs = ((0, 1), (1, 2), (0, 2))
    assert min(np.linalg.norm(poses[a][:3, 3] - poses[b][:3, 3]) for a, b in pairs) > 1e-3


def test_drawn_values_lie_in_their_ranges_and_are_recorded(shell):
    d, _ = shell
    for j in (1, 2, 3):
        meta = json.loads((d / f"m.v{j}.json").read_text())
        view = meta["camera"]["view"]
        assert view["view"] == j
        names = {"azimuth_deg": "azimuth", "elevation_deg": "elevation", "roll_deg": "roll",
                 "lens_mm": "lens", "distance": "distance"}  # fmt: skip
        for key, name in names.items():
            low, high = CAMERA[name]
            assert low <= view[key] <= high, (key, view[key])
        assert meta["camera"]["lens_mm"] == pytest.approx(view["lens_mm"], abs=1e-5)
        k = np.array(meta["camera"]["K"])
        assert k[0, 0] == pytest.approx(view["lens_mm"] / 36.0 * 64, rel=1e-6)
        # upright: the camera's x axis is level, tilted at most by the roll
        right = np.array(meta["camera"]["cam_to_world_blender"])[:3, 0]
        assert abs(math.degrees(math.asin(right[2]))) <= abs(view["roll_deg"]) + 1e-3
        up = np.array(meta["camera"]["cam_to_world_blender"])[:3, 1]
        # never upside down: image up is world up tilted by the view's elevation alone
        assert up[2] > 0.0, "never upside down"
        tilt = math.degrees(math.asin(min(1.0, abs(np.array(view["direction"]) @ [0, 0, 1]))))
        assert up[2] == pytest.approx(math.cos(math.radians(tilt)), abs=0.01 + abs(right[2]))


def test_every_wound_is_seen_at_least_the_minimum(shell):
    d, _ = shell
    for j in (1, 2, 3):
        meta = json.loads((d / f"m.v{j}.json").read_text())
        assert min(meta["camera"]["view"]["visible"]) >= CAMERA["min_visible"]
        instances = read_png(d / f"i.v{j}.png")[0][..., 0]
        for w in meta["wounds"]:
            assert w["pixels"] > 0 and (instances == w["mask_value"]).sum() == w["pixels"]


def test_views_are_reproducible_from_the_seed(shell, tmp_path):
    d, _ = shell
    proc = views_run(tmp_path, CAMERA)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for j in (1, 2, 3):
        a = json.loads((d / f"m.v{j}.json").read_text())["camera"]
        b = json.loads((tmp_path / f"m.v{j}.json").read_text())["camera"]
        assert a["view"] == b["view"] and a["cam_to_world_opencv"] == b["cam_to_world_opencv"]
        assert (d / f"i.v{j}.png").read_bytes() == (tmp_path / f"i.v{j}.png").read_bytes()


def test_a_view_that_cannot_see_the_wounds_is_dropped_or_fails(addon, tmp_path):
    behind = {"azimuth": 180, "elevation": 0, "min_visible": 0.9, "attempts": 3}
    dropped = views_run(tmp_path, {**behind, "not_visible": "drop"})
    assert dropped.returncode == 0, dropped.stdout + dropped.stderr
    assert "dropped: no view in 3 tries" in dropped.stdout and "1 dropped" in dropped.stdout
    assert not list(tmp_path.iterdir()), "a dropped image writes nothing"
    failed = views_run(tmp_path, behind)
    assert failed.returncode == 1 and "FAILED: no view in 3 tries" in failed.stdout
    assert 'set "not_visible": "drop"' in failed.stdout
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    "camera, message",
    [
        ({"azimuth": [10, -10]}, "azimuth"),
        ({"lens": 2}, "lens"),
        ({"min_visible": 1.5}, "min_visible"),
        ({"not_visible": "skip"}, "resample or drop"),
        ({"views": 0}, "views"),
        ({"zoom": 2}, "unknown key 'zoom'"),
        ({"up": [0, 0, 0]}, "up must not be zero"),
    ],
)
def test_bad_camera_options_exit_2(tmp_path, camera, message):
    proc = views_run(tmp_path, camera)
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr


# ----------------------------------------------------------------------------- labelled pixels


def test_a_view_is_accepted_on_the_labelled_pixels_of_a_slit(addon, tmp_path):
    """Level-3 lacerations at 96x72: a slit's label (W_mask >= 0.5) may fall between pixel
    centres while its faces are in view; every accepted view shows each wound in at least
    min_pixels labelled pixels, counted by the label pass (recorded as "pixels"). (At 64x48
    these slits' labels reach at most 1 px in 40 views since the patch is grown a level step
    round each box, which changes the tags' regions, and the batch then fails the jobs, as it
    must.)"""
    camera = {**CAMERA, "min_pixels": 3, "attempts": 40}
    proc = run("--input", SUZANNE, "--random", 2, "--regions", "any", "--seed", 4, "--level", 3,
               "--type", "laceration", "--aspect", 4, "--instances", tmp_path / "i.png",
               "--meta", tmp_path / "m.json", "--resolution", "96x72", "--samples", 1,
               "--camera", json.dumps(camera))  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for j in (1, 2, 3):
        meta = json.loads((tmp_path / f"m.v{j}.json").read_text())
        instances = read_png(tmp_path / f"i.v{j}.png")[0][..., 0]
        counts = [int((instances == w["mask_value"]).sum()) for w in meta["wounds"]]
        assert meta["camera"]["view"]["pixels"] == counts
        assert min(counts) >= 3


def test_without_the_pixel_check_a_view_need_not_show_the_label(addon, tmp_path):
    """min_pixels 0: the faces' visibility alone decides; 50: the same views are refused for
    the few pixels the slit's label covers (what the check adds)."""
    camera = {"azimuth": [-50, 50], "distance": 6.0, "min_visible": 0.5, "min_pixels": 0}
    strict = {**camera, "min_pixels": 50, "attempts": 2}
    loose = run("--input", SUZANNE, "--random", 1, "--regions", "any", "--seed", 4, "--level", 2,
                "--type", "laceration", "--aspect", 6, "--meta", tmp_path / "a.json",
                "--instances", tmp_path / "a.png",
                "--resolution", "32x24", "--samples", 1,
                "--camera", json.dumps(camera))  # fmt: skip
    assert loose.returncode == 0, loose.stdout + loose.stderr
    meta = json.loads((tmp_path / "a.json").read_text())
    assert meta["camera"]["view"]["pixels"] == [meta["wounds"][0]["pixels"]]
    assert meta["wounds"][0]["pixels"] < 50
    refused = run("--input", SUZANNE, "--random", 1, "--regions", "any", "--seed", 4,
                  "--level", 2, "--type", "laceration", "--aspect", 6,
                  "--meta", tmp_path / "b.json", "--instances", tmp_path / "b.png",
                  "--resolution", "32x24", "--samples", 1,
                  "--camera", json.dumps(strict))  # fmt: skip
    assert refused.returncode == 1 and "50 labelled pixels" in refused.stdout
    assert not (tmp_path / "b.json").exists() and not (tmp_path / "b.png").exists()


# ----------------------------------------------------------------------------- trajectories


def test_an_orbit_steps_along_the_azimuth_arc_with_one_draw_for_the_set(addon, tmp_path):
    camera = {"views": 3, "trajectory": "orbit", "azimuth": [-40, 40], "elevation": [-10, 20],
              "distance": [1.2, 1.6], "lens": [35, 85], "roll": [-5, 5]}  # fmt: skip
    proc = views_run(tmp_path, camera)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    views = [json.loads((tmp_path / f"m.v{j}.json").read_text())["camera"]["view"]
             for j in (1, 2, 3)]  # fmt: skip
    assert [v["azimuth_deg"] for v in views] == [-40.0, 0.0, 40.0]
    for key in ("distance", "elevation_deg", "roll_deg", "lens_mm"):
        assert views[0][key] == views[1][key] == views[2][key], key
    assert [v["trajectory"] for v in views] == [
        {"kind": "orbit", "view": j, "of": 3} for j in (1, 2, 3)
    ]
    d = [np.array(v["direction"]) for v in views]
    up = np.array([0.0, 0.0, 1.0])
    assert abs(d[0] @ up - d[2] @ up) < 1e-6, "one elevation along the arc"
    flat = [v - (v @ up) * up for v in d]
    turn = math.degrees(
        math.acos(flat[0] @ flat[2] / np.linalg.norm(flat[0]) / np.linalg.norm(flat[2]))
    )
    assert turn == pytest.approx(80.0, abs=1e-3)


def test_an_orbit_needs_an_arc(tmp_path):
    proc = views_run(tmp_path, {"views": 3, "trajectory": "orbit", "azimuth": 10})
    assert proc.returncode == 2 and "needs an azimuth range" in proc.stderr
    proc = views_run(tmp_path, {"trajectory": "spiral"})
    assert proc.returncode == 2 and "none or orbit" in proc.stderr


def test_the_horizon_and_the_wounds_share_of_the_image_bound_the_views(addon, tmp_path):
    """Views drawn from under the wounds (elevation -60..-40) are clamped to 0..20 degrees
    above the horizontal; the wound then covers at least min_fraction of the image."""
    camera = {"elevation": [-60, -40], "horizon": [0, 20], "distance": [0.8, 1.2],
              "azimuth": [-60, 60], "min_visible": 0.3, "min_fraction": 0.05,
              "attempts": 40}  # fmt: skip
    proc = views_run(tmp_path, camera, "--random", 1)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    meta = json.loads((tmp_path / "m.json").read_text())
    view = meta["camera"]["view"]
    height = math.degrees(math.asin(np.array(view["direction"]) @ [0, 0, 1]))
    assert -1e-6 <= height <= 20 + 1e-6, height
    least = math.ceil(0.05 * 64 * 48)  # 154 px (this job's first view without the two bounds: 126)
    assert min(view["pixels"]) >= least
    assert all(w["pixels"] >= least for w in meta["wounds"])


@pytest.mark.parametrize("camera, message", [
    ({"horizon": [30, 10]}, "outside -85..85 or empty"),
    ({"horizon": 10}, "horizon is [low, high]"),
    ({"min_fraction": 2}, "min_fraction must be in 0..1"),
])  # fmt: skip
def test_bad_horizons_and_fractions_are_refused(tmp_path, camera, message):
    proc = views_run(tmp_path, camera)
    assert proc.returncode == 2 and message in proc.stderr, proc.stdout + proc.stderr
    assert not list(tmp_path.iterdir())


def test_a_sample_whose_ray_misses_the_mesh_counts_as_seen(addon):
    """A ray to a sample on the mesh's very edge may miss it (``ray_cast`` gives None): then
    nothing hides the sample; it was a TypeError that failed the job."""
    import importlib

    from mathutils import Matrix

    views = importlib.import_module(f"{addon.__name__}.batching.views")
    labels = importlib.import_module(f"{addon.__name__}.batching.labels")

    class Missing:
        def ray_cast(self, origin, direction):
            return None, None, None, None

    seen = views.Visibility.__new__(views.Visibility)
    seen.tree, seen.to_local = Missing(), Matrix.Identity(4)
    seen.points = [np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])]
    seen.normals = [np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])]  # the second looks away
    pose = np.eye(4)
    pose[2, 3] = 5.0  # Blender's camera looks down -Z: at the points from above
    k = labels.intrinsics(50.0, 36.0, 24.0, "AUTO", (64, 48))
    assert seen.fractions(pose, k, (64, 48)) == [0.5]
