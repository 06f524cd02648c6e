"""The render (Cycles, CPU, denoised) and the label pass: one flat value per wound."""

from __future__ import annotations

import contextlib
import os

import bpy
import numpy as np

from .. import material, mesh_bridge
from .cli import Job, JobError
from .console import quiet


def setup_render(job: Job) -> None:
    scene = bpy.context.scene
    r = scene.render
    r.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = job.samples
    c = job.cycles or {}
    scene.cycles.use_adaptive_sampling = bool(c.get("adaptive", False))
    scene.cycles.use_denoising = c.get("denoiser", "OPENIMAGEDENOISE") != "none"
    scene.cycles.denoiser = "OPENIMAGEDENOISE"
    r.use_persistent_data = bool(c.get("persistent_data", False))
    scene.cycles.use_auto_tile = True
    scene.cycles.tile_size = int(c.get("tile_size", 2048))
    r.resolution_x, r.resolution_y = job.resolution
    r.resolution_percentage = 100
    r.use_border = False
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGB"
    r.image_settings.color_depth = "8"


def render_to(path: str, verbose: bool) -> None:
    # absolute: Blender cannot save a bare file name ("r.png", no folder) relative to the
    # working folder ("Couldn't create directory for file")
    path = os.path.abspath(path)
    bpy.context.scene.render.filepath = path
    with quiet(verbose):
        bpy.ops.render.render(write_still=True)
    if not os.path.isfile(path):
        raise JobError(f"Cycles wrote no image to {path}")


CUT_ATTR = "WS_batch_cut_mm"  # a temporary point attribute: cut depth in mm, for the pass
# and the wounds' outline (``W_mask``): a face without a wound material is labelled where >= 0.5
INSIDE_ATTR = "WS_batch_inside"


def _emission_material(name: str, kind: str, value: int, wound_material=None):
    """A flat emission: ``labels`` emits (value where the interpolated ``INSIDE_ATTR`` is at
    least 0.5, else 0; cut depth mm; view depth), ``normals`` the shading normal in Cycles'
    camera space (x right, y up, z forward).

    ``wound_material``: one to label by instead (``labels`` only): the pass's material is a
    copy of it whose output is that emission, with the value where its own
    ``material.COVER_NODE`` is at least 0.5, the same per-pixel outline its colour is mixed
    over the skin by."""
    if wound_material is not None:
        m = wound_material.copy()
        m.name = name
        nodes, links = m.node_tree.nodes, m.node_tree.links
        for node in [n for n in nodes if n.type == "OUTPUT_MATERIAL"]:
            nodes.remove(node)
        cover = material.cover(m)
    else:
        m = bpy.data.materials.new(name)
        if m.node_tree is None:
            m.use_nodes = True  # Blender < 5.0
        nodes, links = m.node_tree.nodes, m.node_tree.links
        nodes.clear()
    # Not a light: with emission sampling on, Cycles builds a light tree over every emissive
    # triangle of the head before it renders (1.5-2 s of the pass on the 60k-face head, for
    # a pass that needs no lighting at all)
    m.cycles.emission_sampling = "NONE"
    emit = nodes.new("ShaderNodeEmission")
    emit.inputs["Strength"].default_value = 1.0
    if kind == "labels":
        xyz = nodes.new("ShaderNodeCombineXYZ")
        if wound_material is None:
            inside = nodes.new("ShaderNodeAttribute")
            inside.attribute_type = "GEOMETRY"
            inside.attribute_name = INSIDE_ATTR
            cover = inside.outputs["Fac"]
        below = nodes.new("ShaderNodeMath")  # 1 where the outline value is below 0.5
        below.operation = "LESS_THAN"
        below.inputs[1].default_value = 0.5
        links.new(cover, below.inputs[0])
        label = nodes.new("ShaderNodeMath")  # value * (1 - below): exact 0 or value
        label.operation = "MULTIPLY_ADD"
        label.inputs[1].default_value = -float(value)
        label.inputs[2].default_value = float(value)
        links.new(below.outputs[0], label.inputs[0])
        links.new(label.outputs[0], xyz.inputs["X"])
        cut = nodes.new("ShaderNodeAttribute")
        cut.attribute_type = "GEOMETRY"
        cut.attribute_name = CUT_ATTR
        links.new(cut.outputs["Fac"], xyz.inputs["Y"])
        camera = nodes.new("ShaderNodeCameraData")
        links.new(camera.outputs["View Z Depth"], xyz.inputs["Z"])
        links.new(xyz.outputs["Vector"], emit.inputs["Color"])
    else:
        geometry = nodes.new("ShaderNodeNewGeometry")
        to_camera = nodes.new("ShaderNodeVectorTransform")
        to_camera.vector_type = "NORMAL"
        to_camera.convert_from = "WORLD"
        to_camera.convert_to = "CAMERA"
        links.new(geometry.outputs["Normal"], to_camera.inputs["Vector"])
        links.new(to_camera.outputs["Vector"], emit.inputs["Color"])
    out = nodes.new("ShaderNodeOutputMaterial")
    links.new(emit.outputs[0], out.inputs["Surface"])
    return m


def has_cover(mat) -> bool:
    """Whether ``mat`` is a wound material the label pass can label by (it has the
    ``material.COVER_NODE``)."""
    return material.cover(mat) is not None


@contextlib.contextmanager
def label_pass(
    obj,
    labels: np.ndarray,
    cut_mm: np.ndarray | None,
    kind: str = "labels",
    inside: np.ndarray | None = None,
    look: bool = False,
):
    """Per-face flat emission, everything else held out; restores the scene after.

    ``labels`` holds for each face of ``obj`` its wound's number (0 outside wounds); ``cut_mm``
    per vertex the cut depth in mm; ``inside`` per vertex the wounds' outline
    (``placement.wound_mask``; None: 1 everywhere, whole faces labelled). ``kind="labels"``:
    each pixel gets (number where ``inside``, interpolated across the face, is at least 0.5,
    else 0; cut depth; view-space depth); ``"normals"``: the camera-space normal. Written as
    a 32-bit float EXR, one centred sample per pixel with the Raw view transform, so values
    are exact.

    ``look``: a labelled face whose material is a wound material (``has_cover``) is labelled
    where that material shows the wound (its cover at least 0.5: the per-pixel outline, the
    walls a steep wound's colour follows), so that the label is what the render shows; other
    labelled faces by ``inside``.
    """
    scene = bpy.context.scene
    me = obj.data
    saved_mi = mesh_bridge.read_material_index(me)
    saved_slots = len(obj.material_slots)
    saved_links = [s.link for s in obj.material_slots]
    saved_scene = _scene_state(scene)
    holdouts = [(o, o.is_holdout) for o in scene.objects if o is not obj]
    lights = [(o, o.hide_render) for o in scene.objects if o.type == "LIGHT"]
    shown = [slot.material for slot in obj.material_slots]  # as rendered, before the links
    # one pass material per (label, wound material it is labelled by; 0: by ``inside``)
    by = np.zeros(len(labels), np.int64)
    if kind == "labels" and look:
        lookable = np.array([has_cover(m) for m in shown] + [False], bool)
        face_slot = np.where(saved_mi < len(shown), saved_mi, len(shown))
        by = np.where((labels > 0) & lookable[face_slot], face_slot + 1, 0)
    key = (labels.astype(np.int64) * (len(shown) + 1) + by) if kind == "labels" else by
    keys, face_key = np.unique(key, return_inverse=True)
    materials = []
    temporary = []
    try:
        if kind == "labels":
            n = len(me.vertices)
            for name, per_vertex in (
                (CUT_ATTR, np.zeros(n, np.float32) if cut_mm is None else cut_mm),
                (INSIDE_ATTR, np.ones(n, np.float32) if inside is None else inside),
            ):
                per_vertex = np.asarray(per_vertex, np.float32)
                if per_vertex.shape != (n,):
                    raise ValueError(f"label pass: {name} needs {n} values, not {per_vertex.shape}")
                if name in me.attributes:
                    me.attributes.remove(me.attributes[name])
                temporary.append(name)
                me.attributes.new(name, "FLOAT", "POINT").data.foreach_set("value", per_vertex)
        for k in keys:
            value, slot = divmod(int(k), len(shown) + 1)
            name = f"WoundLabel{value}" + (f".{slot - 1}" if slot else "")
            wound_mat = shown[slot - 1] if slot else None
            materials.append(_emission_material(name, kind, value, wound_mat))
        for m in materials:
            obj.data.materials.append(m)
        for slot in obj.material_slots:
            slot.link = "DATA"
        mesh_bridge.write_material_index(me, saved_slots + face_key.astype(np.int32))
        me.update()
        for o, _ in holdouts:
            o.is_holdout = True
        for o, _ in lights:
            o.hide_render = True
        c = scene.cycles
        c.samples = 1
        c.use_denoising = False
        c.use_adaptive_sampling = False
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
        fmt.file_format = "OPEN_EXR"
        fmt.color_mode = "RGB"
        fmt.color_depth = "32"
        fmt.exr_codec = "ZIP"
        if hasattr(fmt, "color_management"):
            fmt.color_management = "FOLLOW_SCENE"  # the Raw view above, not a file override
        yield
    finally:
        for _ in range(len(obj.data.materials) - saved_slots):
            obj.data.materials.pop()
        for slot, link in zip(obj.material_slots, saved_links, strict=False):
            slot.link = link
        mesh_bridge.write_material_index(me, saved_mi)
        for name in temporary:
            if name in me.attributes:
                me.attributes.remove(me.attributes[name])
        me.update()
        for m in materials:
            bpy.data.materials.remove(m)
        for o, flag in holdouts:
            o.is_holdout = flag
        for o, flag in lights:
            o.hide_render = flag
        _restore_scene(scene, saved_scene)


_SCENE_FIELDS = (
    (
        "cycles",
        ("samples", "use_denoising", "use_adaptive_sampling", "filter_width", "max_bounces"),
    ),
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
    (
        "render.image_settings",
        (
            "file_format",
            "color_mode",
            "color_depth",
            "exr_codec",
            "compression",
            "color_management",
        ),
    ),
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


def read_float_image(path: str) -> np.ndarray:
    """An EXR the label pass wrote, as float32 (H, W, 3), row 0 at the top, values as stored."""
    img = bpy.data.images.load(path, check_existing=False)
    try:
        img.colorspace_settings.name = "Non-Color"
        w, h = img.size
        px = np.empty(w * h * img.channels, np.float32)
        img.pixels.foreach_get(px)
    finally:
        bpy.data.images.remove(img)
    return px.reshape(h, w, -1)[::-1, :, :3].copy()
