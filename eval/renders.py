"""Pictures rendered with Blender (Cycles on the CPU, few samples).

- ``render_levels.png``: levels 0..7 of one tag on the nefertiti bust, each level its own
  colour (per-level material slots on a copy of the mesh), like the paper's figure 9;
- ``render_wounds.png``: one render per wound type, each with a wound on the forehead, cheek,
  nose and chin, made through the add-on engine (``wound.add_wound``), as a contact sheet.
"""

from __future__ import annotations

import math
import time

import numpy as np

from . import faithful_vs_robust, landmarks, meshes

LEVEL_SEED = "cheek"
LEVELS = 7
WOUND_LEVELS = 4
TYPES = ("abrasion", "laceration", "deep", "burn_partial", "burn_full")
SAMPLES = 12
SIZE = 560


def _srgb_to_linear(hex_colour: str) -> tuple[float, float, float, float]:
    c = [int(hex_colour[i : i + 2], 16) / 255 for i in (1, 3, 5)]
    lin = [x / 12.92 if x <= 0.04045 else ((x + 0.055) / 1.055) ** 2.4 for x in c]
    return (*lin, 1.0)


def _material(bpy, name: str, colour, roughness: float = 0.55):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = colour
    bsdf.inputs["Roughness"].default_value = roughness
    return mat


def _scene(bpy, target, view_dir, distance: float, lens: float = 85.0):
    """Camera looking at ``target`` from ``target + view_dir * distance``, a key light, a fill
    light and a grey world; Cycles on the CPU."""
    from mathutils import Vector

    scene = bpy.context.scene
    target = Vector(target)
    view = Vector(view_dir).normalized()
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.data.lens = lens
    cam.data.clip_start = 1.0
    cam.data.clip_end = 5000.0
    scene.collection.objects.link(cam)
    cam.location = target + view * distance
    cam.rotation_euler = (target - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    side = view.cross(Vector((0, 0, 1))).normalized()
    key = bpy.data.objects.new("Key", bpy.data.lights.new("Key", "AREA"))
    key.data.energy = 2.5e6
    key.data.size = 250.0
    key.location = target + view * 600 - side * 350 + Vector((0, 0, 400))
    key.rotation_euler = (target - key.location).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(key)
    fill = bpy.data.objects.new("Fill", bpy.data.lights.new("Fill", "AREA"))
    fill.data.energy = 8e5
    fill.data.size = 300.0
    fill.location = target + view * 600 + side * 450
    fill.rotation_euler = (target - fill.location).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(fill)
    world = bpy.data.worlds.new("World")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.05, 0.05, 0.06, 1)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
    scene.world = world
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = SAMPLES
    scene.cycles.use_denoising = True
    scene.cycles.max_bounces = 4
    scene.render.resolution_x = SIZE
    scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.view_settings.view_transform = "Standard"
    return scene


def _render(bpy, scene, path) -> float:
    scene.render.filepath = str(path)
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    return time.perf_counter() - t0


def render_levels(bpy, blender, mesh, marks, path) -> dict:
    blender.empty_scene()
    obj = blender.make_object(mesh, "bust_levels")
    seed = marks[LEVEL_SEED]["face"]
    tag = mesh.topology.tag(seed, LEVELS)
    me = obj.data
    me.materials.append(_material(bpy, "stone", (0.55, 0.52, 0.48, 1.0)))
    for lv in range(LEVELS + 1):
        colour = _srgb_to_linear(faithful_vs_robust.LEVEL_COLOURS[1 + lv])
        me.materials.append(_material(bpy, f"level_{lv}", colour, 0.7))
    idx = np.zeros(mesh.num_faces, dtype=np.int32)
    idx[tag.faces] = 1 + tag.face_levels().astype(np.int32)
    me.polygons.foreach_set("material_index", idx)
    me.update()
    n = np.asarray(tag.seed_normal)
    centre = np.asarray(tag.seed_center)
    # Between the seed normal and the bust's forward axis (-y), a little from above.
    view = 0.6 * n + np.array([0.0, -1.0, 0.15])
    scene = _scene(bpy, centre, view, 380.0)
    secs = _render(bpy, scene, path)
    sizes = [int(tag.level_offsets[i + 1] - tag.level_offsets[i]) for i in range(LEVELS + 1)]
    return {"seed_face": seed, "region": LEVEL_SEED, "level_sizes": sizes, "render_s": secs}


def render_wounds(bpy, blender, mesh, marks, outdir) -> dict:
    from . import blender as _b

    wound = __import__(f"{_b.load_addon().__name__}.wound", fromlist=["wound"])
    out = {"renders": {}, "wounds": {}}
    files = []
    for wt in TYPES:
        blender.empty_scene()
        bpy.context.scene.unit_settings.scale_length = 0.001  # the scan is in millimetres
        obj = blender.make_object(mesh, f"bust_{wt}")
        obj.data.materials.append(_material(bpy, "skin", (0.62, 0.40, 0.30, 1.0), 0.5))
        made = {}
        for region, mk in marks.items():
            aspect = 2.5 if wt == "laceration" else 1.0
            name = wound.add_wound(
                obj,
                mk["face"],
                level=WOUND_LEVELS,
                region=region,
                wound_type=wt,
                aspect=aspect,
                angle=0.6 if wt == "laceration" else 0.0,
                name=f"{wt}_{region}",
            )
            made[region] = name
        out["wounds"][wt] = made
        centre = np.mean([marks[k]["point"] for k in marks], axis=0)
        scene = _scene(bpy, centre + np.array([0.0, 0.0, 2.0]), (0.35, -1.0, 0.1), 440.0)
        path = outdir / f"render_wound_{wt}.png"
        out["renders"][wt] = _render(bpy, scene, path)
        files.append((wt, path))
    sheet(files, outdir / "render_wounds.png")
    return out


def sheet(files, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    cols = 3
    rows = math.ceil(len(files) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 4.2 * rows))
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (label, p) in zip(axes.ravel(), files, strict=False):
        ax.imshow(mpimg.imread(p))
        ax.set_title(label, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def run(figs) -> dict:
    import bpy

    from . import blender

    mesh = meshes.load("nefertiti")
    marks = landmarks.find(mesh)
    blender.load_addon()
    res = {"samples": SAMPLES, "size": SIZE}
    res["levels"] = render_levels(bpy, blender, mesh, marks, figs / "render_levels.png")
    res["wounds"] = render_wounds(bpy, blender, mesh, marks, figs)
    return res


def section5(r: dict) -> list[str]:
    lv = r["levels"]
    w = r["wounds"]
    return [
        "## 5. Pictures (Blender, Cycles on the CPU)",
        "",
        f"{r['size']}×{r['size']} pixels, {r['samples']} samples with denoising, an area key "
        "light, an area fill light and a dark grey world; the camera is set up by "
        "`eval/renders.py`.",
        "",
        f"![levels 0 to {len(lv['level_sizes']) - 1}](eval/render_levels.png)",
        "",
        f"Levels 0–{len(lv['level_sizes']) - 1} of one tag (robust, exp chart, square shape) "
        f"from seed face {lv['seed_face']} on the {lv['region']}, each level its own colour "
        "through per-level material slots on a copy of the bust (colours as in the section 1 "
        "figure: level 0 red, 1 blue, 2 green, 3 purple, 4 orange, 5 yellow, 6 brown, 7 pink); "
        f"faces per level: {', '.join(map(str, lv['level_sizes']))}. "
        f"Render {lv['render_s']:.0f} s.",
        "",
        "![wounds of each type](eval/render_wounds.png)",
        "",
        f"One render per wound type, each with four wounds of {WOUND_LEVELS} levels made by "
        "the add-on engine (`wound.add_wound`: vertex groups, `W_UV`, the procedural wound "
        "material and the live Displace modifier at the skin-layer depth of the region) on "
        "the forehead, cheek, nose and chin seed faces of section 3; lacerations use aspect 2.5. "
        "Scene unit scale 0.001 (the scan is in millimetres). Render times: "
        + ", ".join(f"{k} {v:.0f} s" for k, v in w["renders"].items())
        + ".",
        "",
    ]
