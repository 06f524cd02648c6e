"""Domain randomisation of the lighting, drawn from the job's seed and recorded.

``lights``: ``count`` suns, each with ``energy`` (W/m^2), ``temperature`` (kelvin, Blender's
blackbody light colour), ``angle`` (degrees of the sun's disc) and a direction given as
``azimuth`` / ``elevation`` in degrees *relative to the camera* (azimuth 0 is from the
camera, positive to its right; elevation above the camera's horizon), so the default ranges
never light the wounds from behind; with ``total`` the suns' energies are scaled to sum to a
value drawn from it (``energy`` then draws their shares). ``world``: a ``color``
(``[[r, g, b], [r, g, b]]``, low and high, drawn per channel) and ``strength``, or an ``hdri``
file with a ``rotation`` range.

The file's own lights: with ``lights`` given they are hidden from the render (and stay so in
the saved ``--output``); without, they are kept and a default sun is added only when there
is none. The camera and lights an earlier batch run left in a chained input (``WoundCamera``,
``WoundSun``, ``WoundLight`` objects) are always removed first: they were placed for another
view and would backlight this one.
"""

from __future__ import annotations

import math
import random
from pathlib import Path

import bpy

from .cli import JobError, LightsSpec, WorldSpec

RIG_PREFIXES = ("WoundCamera", "WoundSun", "WoundLight")


def clear_batch_rig() -> int:
    """Remove the cameras and lights an earlier batch run added; returns how many."""
    gone = 0
    for obj in list(bpy.data.objects):
        if obj.type in ("CAMERA", "LIGHT") and obj.name.startswith(RIG_PREFIXES):
            data = obj.data
            bpy.data.objects.remove(obj)
            if data is not None and data.users == 0:
                (bpy.data.cameras if isinstance(data, bpy.types.Camera) else bpy.data.lights
                 ).remove(data)  # fmt: skip
            gone += 1
    return gone


def add_lights(spec: LightsSpec, rng: random.Random, cam) -> list[dict]:
    """Hide the file's lights and add ``spec``'s drawn suns round the camera; the record."""
    from mathutils import Vector

    scene = bpy.context.scene
    for o in scene.objects:
        if o.type == "LIGHT":
            o.hide_render = True
    rot = cam.matrix_world.to_3x3()
    back, up, right = rot @ Vector((0, 0, 1)), rot @ Vector((0, 1, 0)), rot @ Vector((1, 0, 0))
    suns = [
        {
            "energy": spec.energy.draw(rng),
            "temperature_k": spec.temperature.draw(rng),
            "angle_deg": spec.angle.draw(rng),
            "azimuth_deg": spec.azimuth.draw(rng),
            "elevation_deg": spec.elevation.draw(rng),
        }
        for _ in range(spec.count.draw(rng))
    ]
    if spec.total is not None:
        # ``energy`` drew the shares; the sum is ``total``'s (drawn after the suns, so a spec
        # without it draws exactly what it did before ``total`` existed)
        total, summed = spec.total.draw(rng), sum(d["energy"] for d in suns)
        for d in suns:
            d["energy"] = total * d["energy"] / summed if summed > 0 else total / len(suns)
    out = []
    for i, drawn in enumerate(suns):
        a, e = math.radians(drawn["azimuth_deg"]), math.radians(drawn["elevation_deg"])
        towards_light = (back * math.cos(a) + right * math.sin(a)) * math.cos(e) + up * math.sin(e)
        data = bpy.data.lights.new(f"WoundLight{i + 1}", "SUN")
        data.energy = drawn["energy"]
        data.angle = math.radians(drawn["angle_deg"])
        data.use_temperature = True
        data.temperature = drawn["temperature_k"]
        data.color = (1.0, 1.0, 1.0)
        light = bpy.data.objects.new(f"WoundLight{i + 1}", data)
        light.rotation_euler = (-towards_light).to_track_quat("-Z", "Y").to_euler()
        scene.collection.objects.link(light)
        out.append({k: round(float(v), 6) for k, v in drawn.items()})
    return out


def set_world(spec: WorldSpec, rng: random.Random) -> dict:
    """A new world from ``spec``: a drawn colour, or the HDRI file; the record."""
    world = bpy.data.worlds.new("WoundWorld")
    if world.node_tree is None:
        world.use_nodes = True  # Blender < 5.0
    nodes, links = world.node_tree.nodes, world.node_tree.links
    bg = nodes.get("Background")
    strength = spec.strength.draw(rng)
    bg.inputs["Strength"].default_value = strength
    record = {"strength": round(float(strength), 6)}
    if spec.hdri is not None:
        path = Path(spec.hdri)
        if not path.is_file():
            raise JobError(f"world: hdri not found: {path}")
        try:
            image = bpy.data.images.load(str(path), check_existing=True)
        except RuntimeError as e:
            raise JobError(f"world: hdri {path}: Blender cannot read it ({e})") from None
        env = nodes.new("ShaderNodeTexEnvironment")
        env.image = image
        mapping = nodes.new("ShaderNodeMapping")
        coords = nodes.new("ShaderNodeTexCoord")
        rotation = spec.rotation.draw(rng)
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(rotation))
        links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
        links.new(mapping.outputs["Vector"], env.inputs["Vector"])
        links.new(env.outputs["Color"], bg.inputs["Color"])
        record.update(hdri=str(path), rotation_deg=round(float(rotation), 6))
    else:
        low, high = spec.color
        rgb = [rng.uniform(lo, hi) for lo, hi in zip(low, high, strict=True)]
        bg.inputs["Color"].default_value = (*rgb, 1.0)
        record["color"] = [round(float(c), 6) for c in rgb]
    bpy.context.scene.world = world
    return record
