"""Regenerate the .blend fixtures the add-on tests open.

Run: ``.venv/bin/python blend_fixtures/make_fixtures.py``.

Everything is built with Blender's own operators from the factory startup state, so the files
are deterministic. Each object stores the seed face the tests use in ``obj["seed_face"]`` (and
README.md lists the numbers).
"""

from __future__ import annotations

import pathlib
import sys

import bpy
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent


def _fresh():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.filepaths.save_version = 0  # no .blend1 backups


def _apply_modifiers(obj):
    with bpy.context.temp_override(object=obj, active_object=obj, selected_objects=[obj]):
        for mod in list(obj.modifiers):
            bpy.ops.object.modifier_apply(modifier=mod.name)


def _triangulate(obj, quad_method="BEAUTY"):
    mod = obj.modifiers.new("tri", "TRIANGULATE")
    mod.quad_method = quad_method
    mod.ngon_method = "BEAUTY"
    _apply_modifiers(obj)


def _centroids(me):
    pos = np.empty(len(me.vertices) * 3, np.float64)
    me.vertices.foreach_get("co", pos)
    pos = pos.reshape(-1, 3)
    ls = np.empty(len(me.polygons), np.int64)
    me.polygons.foreach_get("loop_start", ls)
    lt = np.empty(len(me.polygons), np.int64)
    me.polygons.foreach_get("loop_total", lt)
    cv = np.empty(len(me.loops), np.int64)
    me.loops.foreach_get("vertex_index", cv)
    face = np.repeat(np.arange(len(me.polygons)), lt)
    c = np.zeros((len(me.polygons), 3))
    np.add.at(c, face, pos[cv])
    return c / lt[:, None]


def _nearest_face(obj, point):
    c = _centroids(obj.data)
    return int(np.argmin(np.linalg.norm(c - np.asarray(point), axis=1)))


def _save(name, obj, seed_point):
    obj["seed_face"] = _nearest_face(obj, seed_point)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    path = HERE / name
    bpy.ops.wm.save_as_mainfile(filepath=str(path), compress=True)
    me = obj.data
    print(
        f"{name}: object {obj.name!r} vertices {len(me.vertices)} faces {len(me.polygons)} "
        f"corners {len(me.loops)} seed_face {obj['seed_face']}"
    )


def suzanne():
    _fresh()
    bpy.ops.mesh.primitive_monkey_add(size=2.0)
    obj = bpy.context.active_object
    obj.name = obj.data.name = "Suzanne"
    mod = obj.modifiers.new("subsurf", "SUBSURF")
    mod.levels = mod.render_levels = 2
    _apply_modifiers(obj)
    _triangulate(obj)
    bpy.ops.object.shade_smooth()
    skin = bpy.data.materials.new("Skin")
    skin.diffuse_color = (0.62, 0.36, 0.26, 1.0)
    skin.use_nodes = True
    bsdf = skin.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.62, 0.36, 0.26, 1.0)  # as the wound's rim
    bsdf.inputs["Roughness"].default_value = 0.45
    obj.data.materials.append(skin)
    # left cheek (Suzanne looks down -Y)
    _save("suzanne_tri.blend", obj, (0.62, -0.78, -0.18))


def grid():
    _fresh()
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=40, y_subdivisions=40, size=40.0)
    obj = bpy.context.active_object
    obj.name = obj.data.name = "Grid"
    _triangulate(obj, "FIXED")
    _save("grid.blend", obj, (0.33, 0.66, 0.0))  # a triangle of a centre cell


def quads():
    _fresh()
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    obj = bpy.context.active_object
    obj.name = obj.data.name = "Quads"
    mod = obj.modifiers.new("subsurf", "SUBSURF")
    mod.levels = mod.render_levels = 4
    _apply_modifiers(obj)
    _save("quads.blend", obj, (0.0, -1.0, 0.0))


def border():
    _fresh()
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=20, y_subdivisions=20, size=20.0)
    obj = bpy.context.active_object
    obj.name = obj.data.name = "Border"
    _triangulate(obj, "FIXED")
    _save("border.blend", obj, (-8.33, 0.33, 0.0))  # two cells from the left border


def main():
    for make in (suzanne, grid, quads, border):
        make()


if __name__ == "__main__":
    main()
    sys.exit(0)
