"""The wound material's speed (not a test).

    .venv/bin/python bench/bench_look.py [--repeat 5] [--samples 32] [--size 256]

In one run:
  * a sidebar change of age and of type (``obj.wounds[0].age = ...``,
    ``obj.wounds[0].wound_type = ...``) on a ~100k-face mesh (``--mesh head``: the bundled
    head subdivided once and decimated to ~100k triangles, a level-5 wound of 2 mm levels on
    the cheek; ``--mesh grid``: a 224 x 224 grid of quads, triangulated, a level-8 wound), in
    Object Mode and in Edit Mode: the whole update the sidebar's callback makes
    (``wound.on_setting_changed``: for these settings the material, the depth and, for the type,
    the weights that differ, ``wound.retune_wound``), and the material's own retune
    (``material.update``) alone, and alternated with the retune of ``addon/material.py`` at
    ``--base`` on the same wound's slot (a type change);
  * the render time of the wound material against the material before it (``addon/material.py``
    at git ``main`` by default, ``--base REV``), on Suzanne at head size with the same wound,
    camera, lights and samples (Cycles, CPU): the ratio of the medians of ``--repeat``
    alternating renders; and against a plain Principled skin on the wound's faces (the ratio
    new / plain).
Medians in milliseconds, a Markdown table on stdout.
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib
import runpy
import statistics
import subprocess
import sys
import tempfile
import time

import bpy

ROOT = pathlib.Path(__file__).resolve().parent.parent
load_addon = runpy.run_path(str(ROOT / "addon" / "batching" / "loader.py"))["load_addon"]
look = runpy.run_path(str(ROOT / "scripts" / "render_look.py"), run_name="bench")


def ms(f) -> float:
    t = time.perf_counter()
    f()
    return (time.perf_counter() - t) * 1000.0


def grid_100k():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=225, y_subdivisions=225, size=2.0)
    obj = bpy.context.active_object
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.mesh.quads_convert_to_tris()
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.context.scene.unit_settings.scale_length = 0.1
    obj.data.materials.append(bpy.data.materials.new("Skin"))
    return obj


def head_100k():
    """The bundled head (60k faces), subdivided once and decimated back to ~100k triangles;
    the seed face the look sheets use, on the left cheek."""
    obj, seed = look["open_head"]()
    target = obj.matrix_world @ obj.data.polygons[seed].center
    sub = obj.modifiers.new("sub", "SUBSURF")
    sub.levels = 1
    dec = obj.modifiers.new("dec", "DECIMATE")
    dec.ratio = 0.26
    bpy.context.view_layer.objects.active = obj
    for name in ("sub", "dec"):
        bpy.ops.object.modifier_apply(modifier=name)
    return obj, look["scene_kit"]["nearest_face"](obj, target)


def sidebar(repeat: int, mesh: str, rev: str) -> list[tuple[str, float]]:
    from wound_synthesis import material

    if mesh == "grid":
        obj = grid_100k()
        face = len(obj.data.polygons) // 2 + 224
        look["add_wound"](obj, face, level=8)
    else:
        obj, face = head_100k()
        look["add_wound"](obj, face, level=5, level_size=2.0, region="cheek")
    entry = obj.wounds[0]
    ages = ("clotted", "scabbed", "fresh")
    types = ("deep", "laceration")
    rows = []
    for mode in ("OBJECT", "EDIT"):
        bpy.ops.object.mode_set(mode=mode)
        t_age = [ms(lambda i=i: setattr(entry, "age", ages[i % 3])) for i in range(repeat)]
        t_type = [ms(lambda i=i: setattr(entry, "wound_type", types[i % 2])) for i in range(repeat)]
        rows.append((f"sidebar age change, {mode.title()} Mode", statistics.median(t_age)))
        rows.append((f"sidebar type change, {mode.title()} Mode", statistics.median(t_type)))
    bpy.ops.object.mode_set(mode="OBJECT")
    mat = entry.material
    t = [ms(lambda i=i: material.update(mat, "cheek", types[i % 2], age=ages[i % 3]))
         for i in range(repeat)]  # fmt: skip
    rows.append(("material.update alone, type and age change", statistics.median(t)))
    t = [ms(lambda i=i: material.update(mat, "cheek", "deep", age=ages[i % 3]))
         for i in range(repeat)]  # fmt: skip
    rows.append(("material.update alone, age change", statistics.median(t)))
    t = [ms(lambda: material.update(mat, "cheek", "deep", age="fresh")) for i in range(repeat)]
    rows.append(("material.update alone, nothing changed", statistics.median(t)))
    # the material's retune at ``rev`` and now, alternated on the same wound's slot
    base = base_material(rev)
    w = entry.name
    old = base.build(w + "_base", f"{w}_depth", f"{w}_UV", "cheek", "deep", bed=f"{w}_bed")
    slot = next(i for i, m in enumerate(obj.data.materials) if m == mat)
    t_old, t_new = [], []
    for i in range(repeat):
        obj.data.materials[slot] = old
        t_old.append(ms(lambda i=i: base.update(old, "cheek", types[i % 2], age="fresh")))
        obj.data.materials[slot] = mat
        t_new.append(ms(lambda i=i: material.update(mat, "cheek", types[i % 2], age="fresh")))
    rows.append((f"material.update alone, type change, at {rev}", statistics.median(t_old)))
    rows.append(("material.update alone, type change, now", statistics.median(t_new)))
    rows.append((f"(mesh faces: {len(obj.data.polygons)})", 0.0))
    return rows


def base_material(rev: str):
    """``addon/material.py`` at git ``rev``, imported as a submodule of the add-on."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:addon/material.py"],
                         check=True, capture_output=True, text=True).stdout  # fmt: skip
    path = pathlib.Path(tempfile.mkdtemp()) / "material_base.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("wound_synthesis._material_base", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def renders(repeat: int, samples: int, size: int, rev: str) -> list[tuple[str, float]]:
    base = base_material(rev)
    obj, seed = look["open_head"]()
    scene = bpy.context.scene
    entry = look["add_wound"](obj, seed, level=3, wound_type="laceration", aspect=2.0)
    look["stage"](scene, obj, seed, 1.4 * look["wound_size"](obj, entry.name))
    new = entry.material
    w = entry.name
    old = base.build(w + "_base", f"{w}_depth", f"{w}_UV", "cheek", "laceration")
    plain = bpy.data.materials.new("PlainSkin")  # a plain Principled skin, no wound
    plain.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (
        0.62, 0.36, 0.26, 1.0)  # fmt: skip
    slot = next(i for i, m in enumerate(obj.data.materials) if m == new)
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    times = {"new": [], "base": [], "plain": []}
    for _ in range(repeat + 1):  # the first round warms the caches and is dropped
        for key, mat in (("plain", plain), ("base", old), ("new", new)):
            obj.data.materials[slot] = mat
            times[key].append(ms(lambda: bpy.ops.render.render(write_still=False)))
    b, n = statistics.median(times["base"][1:]), statistics.median(times["new"][1:])
    p = statistics.median(times["plain"][1:])
    return [
        (f"render, plain Principled skin ({samples} samples, {size}^2)", p),
        (f"render, material at {rev} ({samples} samples, {size}^2)", b),
        (f"render, wound look material ({samples} samples, {size}^2)", n),
        ("render ratio new / base", n / b),
        ("render ratio new / plain Principled skin", n / p),
    ]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--base", default="main")
    ap.add_argument("--mesh", choices=("head", "grid"), default="head")
    args = ap.parse_args([a for a in sys.argv[1:] if a != "--"])
    load_addon()
    rows = sidebar(args.repeat, args.mesh, args.base) + renders(
        args.repeat, args.samples, args.size, args.base
    )
    print("| what | median |")
    print("|---|---:|")
    for what, value in rows:
        unit = "" if "ratio" in what else " ms"
        print(f"| {what} | {value:.2f}{unit} |")


if __name__ == "__main__":
    main()
