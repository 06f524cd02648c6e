"""The batch's labels are what the render shows of the wound, not its halo: a pixel is
labelled where the wound's material covers it (its ``wound cover`` at least 0.5: the per-pixel
outline inside the point attribute ``<name>_mask``, and the walls a steep wound's colour
follows), so the bruise halo round the outline, on the same tagged faces, is background in the
masks and in COCO."""

from __future__ import annotations

import importlib
import json

import numpy as np
import pytest
from test_batch import level_attr, read_png, suzanne_faces
from test_dataset import one_image, rle_decode

bpy = pytest.importorskip("bpy")
pytest.importorskip("meshtag")

W, H = 120, 96


@pytest.fixture(scope="module")
def labelled(addon, tmp_path_factory):
    """A laceration (a slit: most of its footprint is halo) and an abrasion, with the masks,
    COCO and the saved file; then, from the saved file, the label pass over the whole tagged
    footprint with each wound's ``_mask`` and ``_halo`` rendered as values."""
    d = tmp_path_factory.mktemp("labels")
    faces = suzanne_faces(addon, 2)
    wounds = [{"face": faces[0], "type": "laceration", "region": "cheek"},
              {"face": faces[1], "type": "abrasion", "region": "forehead"}]  # fmt: skip
    outputs = {"mask": "mask.png", "instances": "instances.png", "semantic": "semantic.png"}
    meta = one_image(d, wounds, outputs, (W, H))

    render_mod = importlib.import_module(f"{addon.__name__}.batching.render")
    bpy.ops.wm.open_mainfile(filepath=str(d / "o.blend"))
    obj = bpy.data.objects["Suzanne"]
    me = obj.data
    footprint_faces = np.zeros(len(me.polygons), np.int32)
    values = {}
    for w in meta["wounds"]:
        footprint_faces[level_attr(obj, w["name"]) >= 0] = w["mask_value"]
        for kind in ("mask", "halo"):
            a = np.empty(len(me.vertices), np.float32)
            me.attributes[f"{w['name']}_{kind}"].data.foreach_get("value", a)
            values[kind] = np.maximum(values.get(kind, a), a)
    passes = {}
    for kind in ("mask", "halo"):  # whole faces labelled; the value rides in the cut channel
        path = d / f"footprint_{kind}.exr"
        with render_mod.label_pass(obj, footprint_faces, values[kind], "labels"):
            render_mod.render_to(str(path), False)
        passes[kind] = render_mod.read_float_image(str(path))
    footprint = np.rint(passes["mask"][..., 0]).astype(np.int32)
    np.testing.assert_array_equal(footprint, np.rint(passes["halo"][..., 0]))
    return {
        "cover": cover_pass(d / "cover.exr", render_mod),
        "dir": d,
        "meta": meta,
        "instances": read_png(d / "instances.png")[0][..., 0],
        "footprint": footprint,
        "w_mask": passes["mask"][..., 1],
        "w_halo": passes["halo"][..., 1],
    }


def cover_pass(path, render_mod) -> np.ndarray:
    """The open file's wound materials' ``wound cover`` rendered as a flat emission from the
    saved camera (every other material black), first channel."""
    scene = bpy.context.scene
    for m in bpy.data.materials:
        if m.node_tree is None:
            continue
        nt = m.node_tree
        emit = nt.nodes.new("ShaderNodeEmission")
        cover = render_mod.material.cover(m)
        if cover is not None:
            nt.links.new(cover, emit.inputs["Color"])
        else:
            emit.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        for out in [n for n in nt.nodes if n.type == "OUTPUT_MATERIAL"]:
            nt.links.new(emit.outputs[0], out.inputs["Surface"])
    for o in scene.objects:
        o.hide_render = o.type == "LIGHT"
    scene.world = None
    scene.view_settings.view_transform = "Raw"
    scene.cycles.samples, scene.cycles.filter_width = 1, 0.01
    scene.cycles.use_denoising = False
    fmt = scene.render.image_settings
    fmt.file_format, fmt.color_depth = "OPEN_EXR", "32"
    render_mod.render_to(str(path), False)
    return render_mod.read_float_image(str(path))[..., 0]


def test_labels_are_what_the_material_shows_not_the_footprint(labelled):
    """Every labelled pixel is on its wound's footprint, where its material covers the skin
    with the wound (``wound cover`` >= 0.5) and inside its mesh outline (W_mask > 0); every
    covered footprint pixel is labelled; the laceration's halo makes its footprint far larger
    than its label, and its colour (the per-pixel outline, the walls its colour follows)
    reaches past W_mask 0.5, labelled too (the labels by W_mask >= 0.5 stopped there)."""
    inst, foot, w_mask = labelled["instances"], labelled["footprint"], labelled["w_mask"]
    cover = labelled["cover"] >= 0.5
    assert inst.shape == foot.shape == cover.shape == (H, W)
    for w in labelled["meta"]["wounds"]:
        k = w["mask_value"]
        label, on = inst == k, foot == k
        assert label.sum() > 20, w["name"]
        assert (on[label]).all(), "a label outside the wound's faces"
        assert (w_mask[label] > 0.0).all(), np.sort(w_mask[label])[:5]
        np.testing.assert_array_equal(label, on & cover)
        assert label.sum() < on.sum(), (w["type"], label.sum(), on.sum())
        assert w["pixels"] == label.sum()
    lac = labelled["meta"]["wounds"][0]
    assert lac["type"] == "laceration"
    assert (inst == 1).sum() < 0.6 * (foot == 1).sum(), ((inst == 1).sum(), (foot == 1).sum())
    walls = ((inst == 1) & (w_mask < 0.5)).sum()
    assert walls > 0, "no labelled pixel past the laceration's mesh outline"


def test_the_halo_is_visible_and_background(labelled):
    """Pixels of the halo (W_halo > 0 on a footprint, not covered by the wound) are seen, and
    each one is 0 in the instance mask and the semantic mask."""
    d = labelled["dir"]
    inst, foot = labelled["instances"], labelled["footprint"]
    halo = (foot > 0) & (labelled["w_halo"] > 0.05) & (labelled["cover"] < 0.5)
    assert halo.sum() > 50, halo.sum()
    assert (inst[halo] == 0).all()
    assert (read_png(d / "semantic.png")[0][..., 0][halo] == 0).all()
    assert (read_png(d / "mask.png")[0][..., 0][halo] == 0).all()


def test_coco_segments_are_the_outlines(labelled):
    coco = json.loads((labelled["dir"] / "coco.json").read_text())
    inst, cover = labelled["instances"], labelled["cover"]
    assert len(coco["annotations"]) == 2
    for ann in coco["annotations"]:
        k = ann["attributes"]["mask_value"]
        seg = rle_decode(ann["segmentation"])
        np.testing.assert_array_equal(seg, inst == k)
        assert ann["area"] == seg.sum() and (cover[seg] >= 0.5).all()
