"""Render a wound on the bundled head: ``.venv/bin/python scripts/render_wound.py [out.png]``.

Opens ``blend_fixtures/head.blend`` (the generated head, object ``Head``, metres), adds a
laceration on the left cheek and an abrasion on the forehead through ``bpy.ops.mesh.add_wound``
from Edit Mode, frames the laceration with a camera along its normal, lights it and renders
with Cycles on the CPU. Default output: ``docs/wound_render.png``.
"""

from __future__ import annotations

import pathlib
import runpy
import sys

import bpy
from mathutils import Vector

ROOT = pathlib.Path(__file__).resolve().parent.parent


kit = runpy.run_path(str(ROOT / "scripts" / "look_scene.py"))  # the shared scene set-up


def main(out: pathlib.Path, samples: int = 16, size: int = 512) -> None:
    kit["load_addon"]()
    bpy.ops.wm.open_mainfile(filepath=str(ROOT / "blend_fixtures" / "head.blend"))
    scene = bpy.context.scene
    obj = bpy.data.objects["Head"]
    cheek = kit["nearest_face"](obj, (0.0451, -0.0873, 0.075))
    kit["add_wound"](
        obj, cheek, level=6, region="cheek", wound_type="laceration", aspect=1.8, angle=0.5
    )
    forehead = kit["nearest_face"](obj, (0.02, -0.1, 0.16))
    kit["add_wound"](obj, forehead, level=4, region="forehead", wound_type="abrasion")

    centre, normal = kit["face_frame"](obj, cheek)
    # three-quarter view from the front (the head looks down -Y), aimed at the cheek wound
    view = (normal + Vector((0.0, -1.5, 0.35))).normalized()
    kit["camera"](scene, centre + view * 0.085, centre, clip=(0.005, 10.0))
    base = centre + view * 0.12
    kit["area_light"](scene, "Key", 0.5, 0.15, base + Vector((0.08, -0.03, 0.12)), centre)
    kit["area_light"](scene, "Fill", 0.12, 0.2, base + Vector((-0.12, 0.0, -0.02)), centre)
    scene.world = bpy.data.worlds.new("World")
    kit["dark_world"](scene)

    kit["render_settings"](scene, "CYCLES", size, samples)
    scene.render.filepath = str(out)
    bpy.ops.render.render(write_still=True)
    print(f"render_wound: wrote {out}")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--"]
    main(pathlib.Path(args[0]) if args else ROOT / "docs" / "wound_render.png")
