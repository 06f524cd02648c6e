"""Facial regions found on the geometry (``addon/regions.py``), in any orientation and scale,
and random wounds placed in the regions asked for, each with the region it landed in."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import bpy_free

regions, skin = bpy_free("regions", "skin")
meshtag = pytest.importorskip("meshtag")


def _generator():
    """``blend_fixtures/make_head.py`` (bpy-free): the generated head's own parameters."""
    import importlib.util

    from conftest import FIXTURES

    spec = importlib.util.spec_from_file_location("make_head", FIXTURES / "make_head.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def triangles(positions, corners):
    t = positions[np.asarray(corners, np.int64).reshape(-1, 3)]
    cross = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    length = np.linalg.norm(cross, axis=1)
    keep = length > 0
    return t.mean(1)[keep], (cross[keep] / length[keep, None]), 0.5 * length[keep]


def rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def face_ints(obj, *names) -> list[np.ndarray]:
    """The object's INT face attributes ``names``."""
    out = []
    for name in names:
        values = np.empty(len(obj.data.polygons), np.int32)
        obj.data.attributes[name].data.foreach_get("value", values)
        out.append(values)
    return out


def batch_meta(tmp_path, *args, meta="m.json") -> dict:
    """``batch.py *args --meta tmp_path/meta``, which must succeed; its ``--meta``."""
    from test_batch import run

    proc = run(*args, "--meta", tmp_path / meta)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads((tmp_path / meta).read_text())


def landed_regions(blend, name: str, *truth: str) -> list[np.ndarray]:
    """The batch's ``WS_region`` (and the ``truth`` attributes) of object ``name`` in the
    output file ``blend``."""
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(blend))
    return face_ints(bpy.data.objects[name], "WS_region", *truth)


@pytest.fixture(scope="module")
def scan():
    positions, _, corners = meshtag.hard_scan("head", seed=5, faces=20000)
    return triangles(positions, corners)


def test_the_nose_tip_is_the_scans_sharp_nose(scan):
    centres, normals, areas = scan  # the landmarks alone: this ellipsoid is no human face
    frame = regions.find_frame(centres, normals, areas, check=False)
    foremost = centres[np.argmax(centres[:, 1])]  # the hard scan's nose points along +y
    size = np.linalg.norm(centres.max(0) - centres.min(0))
    assert np.linalg.norm(frame.nose_tip - foremost) < 0.03 * size
    assert frame.forward @ [0, 1, 0] > 0.99 and frame.found == "landmarks"
    for a, b in ((frame.lateral, frame.up), (frame.up, frame.forward)):
        assert abs(a @ b) < 1e-9


@pytest.mark.parametrize("seed, scale", [(1, 0.001), (2, 1.0), (3, 250.0)])
def test_regions_follow_the_head_when_rotated_and_scaled(scan, seed, scale):
    """The same faces get the same regions on a copy turned any way and scaled (mm, m)."""
    centres, normals, areas = scan
    up = [0.0, 0.0, 1.0]
    before, _ = regions.find_regions(centres, normals, areas, up=up)
    rot = rotation(seed)
    moved = centres @ rot.T * scale + np.array([3.0, -2.0, 7.0]) * scale
    after, frame = regions.find_regions(moved, normals @ rot.T, areas * scale**2, up=rot @ up)
    assert (after == before).mean() > 0.995
    assert (before >= 0).sum() > 0.05 * len(before), "a face is found at all"
    wanted = {regions.REGIONS.index(n) for n in ("nose", "nose_tip", "cheek", "forehead")}
    assert set(np.unique(before[before >= 0])) >= wanted
    np.testing.assert_allclose(frame.up, rot @ up, atol=1e-9)


def test_a_given_up_and_forward_are_used_as_they_are(scan):
    centres, normals, areas = scan
    frame = regions.find_frame(centres, normals, areas, up=[0, 0, 2], forward=[0, 3, 0.1])
    assert frame.found == "given"
    np.testing.assert_allclose(frame.up, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(frame.forward, [0, 1, 0], atol=1e-12)
    assert frame.nose_tip[1] == pytest.approx(centres[:, 1].max(), rel=0.02)


def test_faces_that_share_an_edge_are_paired():
    # a quad split in two, a triangle on its far edge, and a loose triangle
    offsets = [0, 3, 6, 9, 12]
    corners = [0, 1, 2, 0, 2, 3, 2, 1, 4, 5, 6, 7]
    pairs = {tuple(sorted(p)) for p in regions.face_adjacency(offsets, corners).tolist()}
    assert pairs == {(0, 1), (0, 2)}


def test_grown_regions_leave_loose_pieces_off_the_skin_and_keep_the_template_elsewhere(scan):
    """A loose shell inside the face (an eyeball, teeth) is no facial skin, whatever the
    template says; on the connected surface, the regions' cores keep their region."""
    positions, offsets, corners = meshtag.hard_scan("head", seed=5, faces=20000)
    tri = np.asarray(corners, np.int64).reshape(-1, 3)
    t = positions[tri]
    cross = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    keep = np.linalg.norm(cross, axis=1) > 0
    tri, t, cross = tri[keep], t[keep], cross[keep]
    centres, normals = t.mean(1), cross / np.linalg.norm(cross, axis=1, keepdims=True)
    areas = 0.5 * np.linalg.norm(cross, axis=1)
    frame = regions.find_frame(centres, normals, areas, up=[0, 0, 1])
    template = regions.face_regions(centres, normals, frame)
    pairs = regions.face_adjacency(np.arange(0, 3 * len(tri) + 1, 3), tri.ravel())
    loose = np.flatnonzero(template == regions.REGIONS.index("cheek"))[:3]
    pairs = pairs[~np.isin(pairs, loose).any(1)]  # three cheek faces cut off the surface
    grown = regions.grown_regions(centres, normals, template, frame, pairs)
    assert (grown[loose] == -1).all()
    others = np.setdiff1d(np.arange(len(tri)), loose)
    assert (grown[others] == template[others]).mean() > 0.85  # the scan's cracks cut pieces off
    assert set(np.unique(grown[others])) == set(np.unique(template[others]))


def test_too_small_a_mesh_is_refused():
    with pytest.raises(regions.RegionError, match="too few faces"):
        regions.find_frame(np.zeros((10, 3)), np.zeros((10, 3)), np.ones(10))


# ----------------------------------------------------------------------------- the batch


def test_random_wounds_land_in_the_regions_asked_for(addon, tmp_path):
    pytest.importorskip("bpy")
    from test_batch import SUZANNE

    meta = batch_meta(tmp_path, "--input", SUZANNE, "--random", 3, "--seed", 1, "--level", 2,
                      "--type", "laceration", "--regions", "cheek,forehead",
                      "--head-up", "0,0,1", "--head-forward", "0,-1,0",
                      "--output", tmp_path / "o.blend")  # fmt: skip
    assert meta["regions"]["allowed"] == ["cheek", "forehead"]
    assert meta["regions"]["frame"]["found"] == "given"
    (found,) = landed_regions(tmp_path / "o.blend", "Suzanne")
    for w in meta["wounds"]:
        landed = regions.REGIONS[found[w["seed_face"]]]
        assert landed in ("cheek", "forehead") and w["region"] == landed
        assert w["depth_mm"] == pytest.approx(skin.centre_depth_mm(landed, "laceration"))


def test_unknown_regions_are_refused(tmp_path):
    pytest.importorskip("bpy")
    from test_batch import SUZANNE, run

    proc = run("--input", SUZANNE, "--random", 1, "--regions", "cheek,ear",
               "--meta", tmp_path / "m.json")  # fmt: skip
    assert proc.returncode == 2 and "unknown region 'ear'" in proc.stderr
    assert not (tmp_path / "m.json").exists()


# ----------------------------------------------------------------------------- the head


def faces_and_truth(obj, truth: bool = True):
    """An object's faces (centres, normals, areas, in its own space) and, with ``truth``, its
    ``truth_region`` and ``truth_skin`` face attributes."""
    me = obj.data
    n = len(me.polygons)
    centres, normals, areas = np.empty(n * 3), np.empty(n * 3), np.empty(n)
    me.polygons.foreach_get("center", centres)
    me.polygons.foreach_get("normal", normals)
    me.polygons.foreach_get("area", areas)
    faces = (centres.reshape(-1, 3), normals.reshape(-1, 3), areas)
    if not truth:
        return faces
    return (*faces, *face_ints(obj, "truth_region", "truth_skin"))


def pairs_of(obj):
    """The object's faces that share an edge (``regions.face_adjacency``)."""
    me = obj.data
    offsets = np.empty(len(me.polygons) + 1, np.int32)
    me.polygons.foreach_get("loop_start", offsets[:-1])
    offsets[-1] = len(me.loops)
    verts = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", verts)
    return regions.face_adjacency(offsets, verts)


def open_head():
    """``blend_fixtures/head.blend`` opened; its object ``Head``."""
    import bpy
    from conftest import FIXTURES

    bpy.ops.wm.open_mainfile(filepath=str(FIXTURES / "head.blend"))
    return bpy.data.objects["Head"]


def decimated(obj, ratio: float, truth: np.ndarray):
    """``obj`` re-meshed in place by Blender's Decimate (collapse) at ``ratio``: its faces'
    centres, normals and areas, and ``truth`` (per face before) carried over from the nearest
    face before."""
    import bpy
    from mathutils import Vector
    from mathutils.bvhtree import BVHTree

    me = obj.data
    tree = BVHTree.FromPolygons(
        [v.co[:] for v in me.vertices], [p.vertices[:] for p in me.polygons]
    )
    modifier = obj.modifiers.new("decimate", "DECIMATE")
    modifier.ratio = ratio
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.modifier_apply(modifier=modifier.name)
    centres, normals, areas = faces_and_truth(obj, truth=False)
    carried = np.array([truth[tree.find_nearest(Vector(c))[2]] for c in centres])
    return centres, normals, areas, carried


@pytest.fixture(scope="module")
def head_and_pairs():
    pytest.importorskip("bpy")
    obj = open_head()
    return faces_and_truth(obj), pairs_of(obj)


@pytest.fixture(scope="module")
def head(head_and_pairs):
    """The generated head's faces and its truth (blend_fixtures/head.blend)."""
    return head_and_pairs[0]


@pytest.fixture(scope="module")
def head_pairs(head_and_pairs):
    """The generated head's faces that share an edge (its regions grown on the surface)."""
    return head_and_pairs[1]


@pytest.mark.parametrize("seed, scale", [(0, 1.0), (4, 1000.0), (7, 0.05)])
def test_regions_on_the_generated_head_turned_and_scaled_match_its_truth(
    head, head_pairs, seed, scale
):
    """No hint: the landmarks give the frame (the head is metres, +Z up, looking -Y, before
    it is turned); the regions grown on its surface match the head's own truth_region
    (``bench/bench_regions.py``: 0.916 of the facial faces, 0.972 of the skin split, each
    region's IoU 0.55 or more; the code before the truth's curves, 0.864, 0.970 and 0.34)."""
    centres, normals, areas, truth, truth_skin = head
    rot = np.eye(3) if seed == 0 else rotation(seed)
    moved = centres @ rot.T * scale + np.array([0.4, 1.0, -2.0]) * scale
    found, frame = regions.find_regions(moved, normals @ rot.T, areas * scale**2,
                                        pairs=head_pairs)  # fmt: skip
    assert frame.found == "landmarks"
    assert rot.T @ frame.up @ [0, 0, 1] > 0.98 and rot.T @ frame.forward @ [0, -1, 0] > 0.98
    tip_truth = centres[truth == regions.REGIONS.index("nose_tip")].mean(0)
    tip = rot.T @ (frame.nose_tip / scale - np.array([0.4, 1.0, -2.0]))
    assert np.linalg.norm(tip - tip_truth) < 0.01, "the nose tip within 1 cm"
    face = truth >= 0
    assert (found[face] == truth[face]).mean() > 0.905
    assert ((found >= 0) == (truth_skin == 1)).mean() > 0.965
    for i, name in enumerate(regions.REGIONS):
        iou = ((found == i) & (truth == i)).sum() / ((found == i) | (truth == i)).sum()
        assert iou > 0.53, (name, iou)


def test_a_landmark_is_the_profiles_dip_near_its_place_or_stays_where_it_was():
    """``find_landmarks``: on a midline profile with a dip 0.4 cm under the generated head's
    stomion, the stomion is found there; a profile with no dip keeps every default."""
    y = np.linspace(-8.0, 8.0, 4001)
    x = np.zeros_like(y)
    flat = -0.1 * y  # a straight slope: no dip anywhere
    assert regions.find_landmarks(x, y, flat) == regions.LANDMARKS_CM
    at = regions.LANDMARKS_CM["stomion"] - 0.4
    dipped = flat - 0.8 * np.exp(-(((y - at) / 0.15) ** 2))
    found = regions.find_landmarks(x, y, dipped)
    assert found["stomion"] == pytest.approx(at, abs=0.11)
    assert found["nasion"] == regions.LANDMARKS_CM["nasion"]
    far = np.c_[np.full(4001, 3.0)]  # off the midline: no profile, the defaults
    assert regions.find_landmarks(far[:, 0], y, dipped) == regions.LANDMARKS_CM


def test_region_borders_on_the_generated_head_follow_its_face(head, head_pairs):
    """The lips' borders sit at the dips of its profile, where its truth has them; the
    nasolabial fold widens the upper lip towards the mouth; the cheek / jaw border rises
    from the mouth's corner back along the mandible (no straight template cut)."""
    centres, normals, areas, truth, _ = head
    found, frame = regions.find_regions(centres, normals, areas, pairs=head_pairs)
    x, y, z = frame.template_cm(centres)
    names = regions.REGIONS
    mid = (x < 0.5) & (z > -3.5)

    def truth_border(upper, lower):  # the midline height where the truth turns upper to lower
        return 0.5 * (y[mid & (truth == names.index(upper))].min()
                      + y[mid & (truth == names.index(lower))].max())  # fmt: skip

    offsets = dict(zip(("subnasale", "stomion", "labiomental"), regions.BORDERS_CM["lips"],
                       strict=True))  # fmt: skip
    for mark, upper, lower in (("stomion", "upper_lip", "lower_lip"),
                               ("labiomental", "lower_lip", "chin")):  # fmt: skip
        at = frame.landmarks[mark] + offsets[mark]
        assert at == pytest.approx(truth_border(upper, lower), abs=0.3), mark
    lip = found == names.index("upper_lip")

    def widest(low, high):
        return x[lip & (y >= low) & (y < high)].max()

    stomion = frame.landmarks["stomion"]
    assert widest(stomion, stomion + 0.4) > widest(-1.4, -1.0) + 0.5
    jaw = found == names.index("jaw")
    # (5 and 9 cm behind the nose tip: along the mandible's body, behind the chin's side)
    tops = [y[jaw & (np.abs(z - depth) < 0.5)].max() for depth in (-5.0, -9.0)]
    assert tops[1] > tops[0] + 0.3


# ----------------------------------------------------------------------------- sizes in mm


def test_wounds_drawn_in_mm_on_skin_of_the_generated_head(addon, tmp_path):
    pytest.importorskip("bpy")
    from conftest import FIXTURES

    meta = batch_meta(tmp_path, "--input", FIXTURES / "head.blend", "--random", 3, "--seed", 3,
                      "--level", "2:5", "--type", "abrasion,deep,laceration,burn_full",
                      "--aspect", "0.5:3", "--regions", "skin",
                      "--size-mm", "default")  # fmt: skip
    assert meta["regions"]["frame"]["found"] == "landmarks"
    cli = bpy_free("batching.cli")
    for w in meta["wounds"]:
        low, high = cli.DEFAULT_SIZES_MM[w["type"]]
        assert low <= w["size_mm"] <= high
        assert w["width_mm"] == pytest.approx(w["size_mm"] / max(w["aspect"], 1 / w["aspect"]))
        assert w["level_size_mm"] == pytest.approx(w["width_mm"] / (2 * w["level"]), abs=1e-5)
        assert w["region"] in regions.REGIONS
        assert w["depth_mm"] == pytest.approx(skin.centre_depth_mm(w["region"], w["type"]))


def test_a_wound_over_the_face_bound_is_refused_before_its_tag(addon, tmp_path):
    pytest.importorskip("bpy")
    from conftest import FIXTURES
    from test_batch import run

    big = run("--input", FIXTURES / "head.blend", "--face", 100, "--level", 10,
              "--size-mm", "200", "--max-faces", 2000, "--meta", tmp_path / "m.json",
              "--output", tmp_path / "o.blend")  # fmt: skip
    assert big.returncode == 1, big.stdout + big.stderr
    assert "exceed max_faces 2000" in big.stdout and "200.0 mm across" in big.stdout
    assert not list(tmp_path.iterdir())
    head = FIXTURES / "head.blend"
    scattered = run("--input", head, "--random", 1, "--level", 10, "--size-mm", "300",
                    "--max-faces", 100, "--meta", tmp_path / "m.json")  # fmt: skip
    assert scattered.returncode == 1 and "placed 0 of 1 wounds" in scattered.stdout
    bad = run("--input", FIXTURES / "head.blend", "--random", 1, "--size-mm", "0:5",
              "--meta", tmp_path / "m.json")  # fmt: skip
    assert bad.returncode == 2 and "0.1..1000" in bad.stderr


# ----------------------------------------------------------------------------- unseen heads


def read_obj(path):
    """Faces of an OBJ file (polygons fanned into triangles): centres, normals, areas."""
    positions, corners = [], []
    for line in open(path, encoding="utf-8"):
        part = line.split()
        if part and part[0] == "v":
            positions.append([float(x) for x in part[1:4]])
        elif part and part[0] == "f":
            ids = [int(p.split("/")[0]) - 1 for p in part[1:]]
            corners += [c for k in range(1, len(ids) - 1) for c in (ids[0], ids[k], ids[k + 1])]
    return triangles(np.asarray(positions), corners)


@pytest.mark.parametrize("name", ["spot.obj", "suzanne.obj"])
def test_a_mesh_that_is_no_human_head_is_refused(name):
    """A cow and Blender's monkey: no face's profile round the nose tip found, so no regions
    (the batch then asks for the head's axes, or "any")."""
    from conftest import ROOT

    centres, normals, areas = read_obj(ROOT / "tests" / "meshes" / name)
    for seed in (0, 5):
        rot = rotation(seed) if seed else np.eye(3)
        with pytest.raises(regions.RegionError, match="no face found"):
            regions.find_regions(centres @ rot.T * 3.0, normals @ rot.T, areas * 9.0)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_hard_scan_heads_are_found_facing_their_nose_or_refused(seed):
    """Hard scans the template was not fitted to (an ellipsoid with a sharp nose along +y,
    each seed its own noise, holes and cracks), turned and scaled: without a hint either the
    frame faces the nose, or the head is refused; with its up given it always faces it."""
    positions, _, corners = meshtag.hard_scan("head", seed=seed, faces=20000)
    centres, normals, areas = triangles(positions, corners)
    rot, scale = rotation(10 + seed), 0.1
    moved, turned = centres @ rot.T * scale, normals @ rot.T
    try:
        frame = regions.find_frame(moved, turned, areas * scale**2)
    except regions.RegionError as e:
        assert "no face found" in str(e)
    else:
        assert rot.T @ frame.forward @ [0, 1, 0] > 0.95
    frame = regions.find_frame(moved, turned, areas * scale**2, up=rot @ [0, 0, 1])
    assert rot.T @ frame.forward @ [0, 1, 0] > 0.95 and frame.profile_cm < regions.MAX_PROFILE_CM


def stretched(head, s):
    """The generated head scaled by ``s`` per axis: a broader, longer or narrower head (a
    head shape the template was not fitted to), its truth carried along."""
    centres, normals, areas, truth, truth_skin = head
    m = np.diag(s)
    n = normals @ np.linalg.inv(m)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return centres @ m, n, areas * float(np.prod(s)) ** (2 / 3), truth, truth_skin


def right_fraction(found, truth):
    face = truth >= 0
    return float((found[face] == truth[face]).mean())


@pytest.mark.parametrize("s", [(1.15, 1.0, 1.0), (1.0, 0.9, 1.1), (0.9, 1.1, 0.95)])
def test_regions_on_a_stretched_head_turned_and_scaled(head, head_pairs, s):
    """The template scaled by the head's own width and height (``regions.head_proportions``):
    0.909-0.913 right (``bench/bench_regions.py``; 0.859-0.868 with the code before the
    truth's curves)."""
    centres, normals, areas, truth, _ = stretched(head, s)
    rot, scale = rotation(int(s[0] * 100)), 25.0
    found, frame = regions.find_regions(centres @ rot.T * scale, normals @ rot.T,
                                        areas * scale**2, pairs=head_pairs)  # fmt: skip
    assert frame.found == "landmarks"
    assert rot.T @ frame.forward @ [0, -1, 0] > 0.98
    got = right_fraction(found, truth)
    print(f"stretched {s}: {got:.3f} of the facial faces in their true region")
    assert got > 0.905


@pytest.mark.parametrize("ratio", [0.3, 0.1])
def test_regions_on_a_decimated_copy_of_the_head(addon, ratio):
    """The generated head re-meshed by Blender's Decimate (collapse: triangles of every size),
    turned; its truth carried over from the nearest face of the original."""
    pytest.importorskip("bpy")
    obj = open_head()
    (truth,) = face_ints(obj, "truth_region")
    centres, normals, areas, carried = decimated(obj, ratio, truth)
    n = len(obj.data.polygons)
    rot = rotation(21)
    found, frame = regions.find_regions(centres @ rot.T, normals @ rot.T, areas,
                                        pairs=pairs_of(obj))  # fmt: skip
    assert rot.T @ frame.forward @ [0, -1, 0] > 0.98
    got = right_fraction(found, carried)
    print(f"decimated {ratio} ({n} faces): {got:.3f} of the facial faces in their true region")
    assert got > 0.905  # bench/bench_regions.py: 0.916 and 0.918 (0.857 and 0.864 before)


# ----------------------------------------------------------------------------- the default


def test_random_wounds_go_on_facial_skin_by_default(addon, tmp_path, monkeypatch):
    pytest.importorskip("bpy")
    from conftest import FIXTURES

    head = ("--input", FIXTURES / "head.blend", "--random", 3, "--seed", 2, "--level", 2,
            "--type", "abrasion")  # fmt: skip
    timings = tmp_path / "timings.jsonl"  # the region finding is a stage of its own
    monkeypatch.setenv("WOUND_SYNTHESIS_TIMINGS", str(timings))  # batching/run.py TIMINGS_ENV
    meta = batch_meta(tmp_path, *head, "--output", tmp_path / "o.blend")
    (line,) = timings.read_text().splitlines()
    assert json.loads(line)["stages"]["regions"] > 0
    assert meta["regions"]["by_default"] and meta["regions"]["allowed"] == regions.REGIONS
    assert set(meta["regions"]["frame"]["landmarks_cm"]) == set(regions.LANDMARKS_CM)
    found, truth_skin = landed_regions(tmp_path / "o.blend", "Head", "truth_skin")
    for w in meta["wounds"]:
        assert found[w["seed_face"]] >= 0 and truth_skin[w["seed_face"]] == 1
        assert w["region"] == regions.REGIONS[found[w["seed_face"]]]
    assert batch_meta(tmp_path, *head, "--regions", "any", meta="a.json")["regions"] is None
    assert "regions" not in json.loads(timings.read_text().splitlines()[1])["stages"]


def test_random_wounds_on_a_mesh_with_no_face_fail_saying_what_to_do(addon, tmp_path):
    pytest.importorskip("bpy")
    from test_batch import SUZANNE, run

    proc = run("--input", SUZANNE, "--random", 1, "--meta", tmp_path / "m.json")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "no face found" in proc.stdout and "--regions any" in proc.stdout
    assert "--head-up and --head-forward" in proc.stdout
    assert not (tmp_path / "m.json").exists()
    proc = run("--input", SUZANNE, "--random", 1, "--regions", "any", "--meta", tmp_path / "m.json")
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_skin_between_the_eye_and_the_brow_is_upper_eyelid(head, head_pairs):
    """Between the upper lid's ellipse and the eyebrow's lower edge (the generator's own eye
    and brow, ``make_head.EYE_CENTRE`` and ``brow_arc``), over the eye, neither the truth nor
    the regions found call the skin cheek: it is the upper eyelid (skin-layers.md's thinnest
    skin); the eyebrow itself and what lies above it is forehead."""
    gen = _generator()
    centres, normals, areas, truth, _ = head
    found, _ = regions.find_regions(centres, normals, areas, pairs=head_pairs)
    ax, y, z = np.abs(centres[:, 0]), centres[:, 1], centres[:, 2]
    ex, _, ez = gen.EYE_CENTRE
    _, zb, half = gen.brow_arc(ax)
    over = (np.abs(ax - ex) < 0.01) & (y < -0.05) & (truth >= 0)  # the truth's skin over the eye
    band = over & (z > ez + 0.0155) & (z < zb - half - 0.001)
    brow = over & (np.abs(z - zb) < 0.5 * half)
    assert band.sum() > 10 and brow.sum() > 10
    eyelid, cheek = regions.REGIONS.index("eyelid"), regions.REGIONS.index("cheek")
    forehead = regions.REGIONS.index("forehead")
    for labels in (truth, found):
        assert not (labels[band] == cheek).any()
        assert (labels[band] == eyelid).mean() > 0.7
        assert (labels[brow] == forehead).mean() > 0.7


def test_the_lower_lip_stays_within_the_mouths_corners(head, head_pairs):
    """The lower lip ends at the mouth's corners, on the generated head (the corners from the
    generator's own mouth slit, ``make_head.MOUTH_SLIT_RADII``; truth and regions found) and on
    the hard scans (the corners where the mouth's slit found on them ends), 3 mm of margin."""
    gen = _generator()
    centres, normals, areas, truth, _ = head
    found, frame = regions.find_regions(centres, normals, areas, pairs=head_pairs)
    lower = regions.REGIONS.index("lower_lip")
    corner = np.array([[gen.MOUTH_SLIT_RADII[0], gen.MOUTH[1], gen.MOUTH_Z]])
    corner_cm = frame.template_cm(corner)[0][0]
    x = frame.template_cm(centres)[0]
    assert x[truth == lower].max() < corner_cm + 0.15
    assert x[found == lower].max() < corner_cm + 0.3
    for seed in (0, 1, 2, 3, 5):
        positions, _, corners = meshtag.hard_scan("head", seed=seed, faces=20000)
        c, n, a = triangles(positions, corners)
        found, frame = regions.find_regions(c, n, a, up=[0.0, 0.0, 1.0])
        x = frame.template_cm(c)[0]
        assert frame.slit.sum() >= 10, seed
        assert x[found == lower].max() < x[frame.slit].max() + 0.3, seed


def _border_over_fit(cm, tris, labels, pairs_of_labels) -> tuple[float, float]:
    """The mesh edges between faces of the label pairs ``pairs_of_labels``, per side of the
    head: their length in the side view (template cm, up against forward) and the length of
    a cubic fit ``up(forward)`` through their midpoints over the same span, each summed."""
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    face = np.tile(np.arange(len(tris)), 3)
    e = np.sort(e, 1)
    key = e[:, 0] * (len(cm) + 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, face, e = key[order], face[order], e[order]
    same = key[1:] == key[:-1]
    la, lb, e = labels[face[:-1][same]], labels[face[1:][same]], e[:-1][same]
    border = fit = 0.0
    for first, second in pairs_of_labels:
        sel = ((la == first) & (lb == second)) | ((la == second) & (lb == first))
        for side in (-1.0, 1.0):
            p0, p1 = cm[e[sel, 0]], cm[e[sel, 1]]
            mid = 0.5 * (p0 + p1)
            keep = np.sign(mid[:, 0]) == side
            if keep.sum() < 6:
                continue
            border += np.linalg.norm((p1 - p0)[keep][:, 1:], axis=1).sum()
            coef = np.polyfit(mid[keep, 2], mid[keep, 1], 3)
            zs = np.linspace(mid[keep, 2].min(), mid[keep, 2].max(), 400)
            fit += np.hypot(np.diff(zs), np.diff(np.polyval(coef, zs))).sum()
    return border, fit


def test_the_jaws_borders_on_the_hard_scans_follow_a_smooth_curve():
    """The cheek / jaw and jaw / not-skin borders on the hard scans (seeds 0-3 and 5, their
    faces 0.3-1 cm triangles on a noisy surface): their length is at most 1.95 times that of
    a smooth (cubic) fit through them, all summed. Measured 1.84 with the borders' cleaning
    (``regions.smoothed_borders``) and the skin split decided on a smoothed field
    (``regions._split_field``); 2.15 with the fronts' meeting and per-face labels as grown."""
    names = regions.REGIONS
    jaw, cheek = names.index("jaw"), names.index("cheek")
    border = fit = 0.0
    for seed in (0, 1, 2, 3, 5):
        positions, _, corners = meshtag.hard_scan("head", seed=seed, faces=20000)
        tris = np.asarray(corners, np.int64).reshape(-1, 3)
        t = positions[tris]
        tris = tris[np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1) > 0]
        c, n, a = triangles(positions, corners)
        pairs = regions.face_adjacency(np.arange(0, 3 * len(tris) + 1, 3), tris.ravel())
        found, frame = regions.find_regions(c, n, a, up=[0.0, 0.0, 1.0], pairs=pairs)
        rel = np.asarray(positions, np.float64) - frame.nose_tip
        sx, sy, sz = frame.cm_per_unit()
        cm = np.stack([(rel @ frame.lateral) * sx, (rel @ frame.up) * sy,
                       (rel @ frame.forward) * sz], axis=1)  # fmt: skip
        b, f = _border_over_fit(cm, tris, found, ((cheek, jaw), (jaw, -1)))
        border, fit = border + b, fit + f
    print(f"jaw borders over their smooth fit: {border / fit:.3f}")
    assert fit > 20.0
    assert border / fit < 1.95


def test_the_skin_behind_the_eyeballs_is_no_facial_skin(head, head_pairs):
    """The generated head's skin dips behind its eyeballs (inside ``make_head.EYE_RADIUS`` of
    an eye's centre): hidden, so no region; the lids round the eyeballs keep theirs."""
    gen = _generator()
    centres, normals, areas, truth, _ = head
    found, _ = regions.find_regions(centres, normals, areas, pairs=head_pairs)
    ex, ey, ez = gen.EYE_CENTRE
    skin = np.flatnonzero(truth >= 0).max() + 1  # the eyeballs' faces come after the skin's
    ball = np.linalg.norm(np.abs(centres[:skin]) - [ex, -ey, ez], axis=1) < gen.EYE_RADIUS
    assert ball.sum() > 50
    assert (found[:skin][ball] < 0).mean() > 0.98
    lids = truth == regions.REGIONS.index("eyelid")
    assert (found[lids] == regions.REGIONS.index("eyelid")).mean() > 0.85


def test_the_temples_lower_border_follows_the_zygomatic_arch(head, head_pairs):
    """The temple / cheek border, in the generated head's truth (its own curves in the
    generator's space, ``make_head.face_labels``; no code of ``addon/regions.py``) and as
    found, rises from the orbit's outer rim back along the arch: the border's lowest faces
    (its 10 % quantile) in the back third of its run lie 3 mm or more above those in its
    front third (a box's border, ``z > 0.104``, is level)."""
    centres, normals, areas, truth, _ = head
    found, _ = regions.find_regions(centres, normals, areas, pairs=head_pairs)
    temple, cheek = regions.REGIONS.index("temple"), regions.REGIONS.index("cheek")
    a, b = head_pairs[:, 0], head_pairs[:, 1]
    for labels in (truth, found):
        meet = ((labels[a] == temple) & (labels[b] == cheek)) | (
            (labels[a] == cheek) & (labels[b] == temple)
        )
        faces = np.unique(np.r_[a[meet], b[meet]])
        y, z = centres[faces, 1], centres[faces, 2]
        front, back = np.quantile(y, [1 / 3, 2 / 3])
        assert len(faces) > 30
        rise = np.quantile(z[y > back], 0.1) - np.quantile(z[y < front], 0.1)
        print(f"the temple's lower border rises {rise * 1000:.1f} mm")
        assert rise > 0.0015  # measured 1.8 mm in the truth and as found, -1.2 to -1.5 before


def test_the_generators_truth_is_its_own():
    """``truth_region`` is drawn by the generator alone: ``make_head.py`` imports nothing of
    the add-on (its regions' names are checked against ``skin.REGIONS`` by ``test_head``)."""
    from conftest import FIXTURES

    source = (FIXTURES / "make_head.py").read_text().splitlines()
    imports = [line for line in source if line.lstrip().startswith(("import ", "from "))]
    assert imports and not [line for line in imports if "addon" in line or "regions" in line]
