"""Add-on speed, beside Blender's own Select More (not a test).

    .venv/bin/python bench/bench_addon.py [--repeat 7] [--level 8] [--quick]

For each mesh -- the shared nefertiti bust (100k triangles, ``wm.obj_import``) and a 1M-quad
grid -- in one run:
  * baseline: 8 calls of ``bpy.ops.mesh.select_more`` from the seed face (Edit Mode);
  * Add Wound from Edit Mode (``bpy.ops.mesh.add_wound``, level 8: ~8 rings), cold (first
    call on the mesh after entering Edit Mode: syncs the edit mesh and builds the topology)
    and warm (further wounds in the same Edit Mode session: topology cached and trusted);
  * a level change from the sidebar (``obj.wounds[0].level = ...``) in Object Mode (bulk
    writes on the mesh) and in Edit Mode (region-sized writes on the edit BMesh).
Medians of ``--repeat`` runs, in milliseconds; a Markdown table on stdout.
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib
import statistics
import sys
import time

import bpy

ROOT = pathlib.Path(__file__).resolve().parent.parent
NEFERTITI = ROOT.parent / "shared" / "meshes" / "nefertiti.obj"


def load_addon():
    path = ROOT / "addon"
    spec = importlib.util.spec_from_file_location(
        "wound_synthesis", path / "__init__.py", submodule_search_locations=[str(path)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["wound_synthesis"] = module
    spec.loader.exec_module(module)
    module.register()
    return module


def fresh_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def nefertiti():
    fresh_scene()
    bpy.ops.wm.obj_import(filepath=str(NEFERTITI))
    obj = bpy.context.selected_objects[0]
    bpy.context.view_layer.objects.active = obj
    return obj


def grid_1m():
    fresh_scene()
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=1000, y_subdivisions=1000, size=10.0)
    return bpy.context.active_object


def set_active_face(obj, face):
    import bmesh  # after bpy: the bpy module makes bmesh importable

    bpy.ops.mesh.select_mode(type="FACE")
    bpy.ops.mesh.select_all(action="DESELECT")
    bm = bmesh.from_edit_mesh(obj.data)
    bm.faces.ensure_lookup_table()
    bm.faces[face].select = True
    bm.faces.active = bm.faces[face]
    bmesh.update_edit_mesh(obj.data)


def ms(f):
    t = time.perf_counter()
    f()
    return 1000.0 * (time.perf_counter() - t)


def bench_mesh(label, obj, face, level, repeat, wound):
    me = obj.data
    row = {"mesh": label, "faces": len(me.polygons)}
    bpy.ops.object.mode_set(mode="EDIT")

    def select_more_8():
        for _ in range(8):
            bpy.ops.mesh.select_more()

    sel = []
    for _ in range(repeat):
        set_active_face(obj, face)
        sel.append(ms(select_more_8))
    row["select_more_8"] = statistics.median(sel)

    # first Add Wound on the mesh: builds the topology (and syncs the edit mesh)
    set_active_face(obj, face)
    row["add_cold"] = ms(lambda: bpy.ops.mesh.add_wound(level=level))
    assert obj.mode == "EDIT" and len(obj.wounds) == 1, "Add Wound failed"
    # further wounds in the same Edit Mode session: cached topology
    adds = []
    step = len(me.polygons) // (2 * repeat + 2)
    for i in range(min(repeat, 6)):  # Blender allows 8 UV maps per mesh
        set_active_face(obj, (face + (i + 1) * step) % len(me.polygons))
        adds.append(ms(lambda: bpy.ops.mesh.add_wound(level=level)))
    row["add_warm"] = statistics.median(adds)
    bpy.ops.object.mode_set(mode="OBJECT")
    for name in [w.name for w in obj.wounds]:
        wound.remove_wound(obj, name)
    bpy.ops.object.mode_set(mode="EDIT")

    set_active_face(obj, face)
    bpy.ops.mesh.add_wound(level=level)
    bpy.ops.object.mode_set(mode="OBJECT")
    w = obj.wounds[0]
    changes = []
    for i in range(repeat):
        new = level + 1 if i % 2 == 0 else level
        changes.append(ms(lambda new=new: setattr(w, "level", new)))
        assert w.error == "", w.error
    row["level_object"] = statistics.median(changes)
    bpy.ops.object.mode_set(mode="EDIT")
    changes = []
    for i in range(max(3, repeat // 2)):
        new = level + 1 if i % 2 == 0 else level
        changes.append(ms(lambda new=new: setattr(w, "level", new)))
    row["level_edit"] = statistics.median(changes)
    bpy.ops.object.mode_set(mode="OBJECT")
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--level", type=int, default=8)
    ap.add_argument("--quick", action="store_true", help="nefertiti only")
    args = ap.parse_args([a for a in sys.argv[1:] if a != "--"])
    addon = load_addon()
    wound = sys.modules[f"{addon.__name__}.wound"]
    rows = []
    obj = nefertiti()
    rows.append(
        bench_mesh("nefertiti", obj, len(obj.data.polygons) // 2, args.level, args.repeat, wound)
    )
    if not args.quick:
        obj = grid_1m()
        rows.append(bench_mesh("grid 1000²", obj, 500 * 1000 + 500, args.level, args.repeat, wound))
    print()
    print(f"level {args.level}, medians of {args.repeat} runs, ms (bpy {bpy.app.version_string})")
    print()
    print(
        "| mesh | faces | 8× Select More | Add Wound, first | speed-up | Add Wound, next "
        "| speed-up | level change, Object Mode | level change, Edit Mode |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        base = r["select_more_8"]
        print(
            f"| {r['mesh']} | {r['faces']:,} | {base:.1f} | {r['add_cold']:.1f} "
            f"| {base / r['add_cold']:.1f}× | {r['add_warm']:.1f} | {base / r['add_warm']:.1f}× "
            f"| {r['level_object']:.1f} | {r['level_edit']:.1f} |"
        )
    addon.unregister()


if __name__ == "__main__":
    main()
