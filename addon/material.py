"""The procedural wound material: built once per wound, retuned in place when settings change.

Layers follow the depth a point is cut to, ``W_depth`` (0..1, read by an Attribute node)
times the centre depth: skin at the rim (depth 0), an inflamed edge just inside it, the dermis
(red) once the epidermis is cut through, fat (yellow) where the cut reaches the subcutis, and a
rough, bumpy wound bed. The thresholds are set from ``skin.py`` for the wound's region and
type, the colours and roughness from the type (``PALETTES``: burns look like burns). An
optional albedo image is mapped through the wound's UV map ``W_UV`` onto the bed.
"""

from __future__ import annotations

import bpy

from . import skin

# linear RGB
SKIN = (0.62, 0.36, 0.26, 1.0)
INFLAMED = (0.55, 0.09, 0.07, 1.0)
DERMIS = (0.32, 0.012, 0.018, 1.0)
FAT = (0.85, 0.58, 0.10, 1.0)

# Per wound type: (inflamed edge, exposed dermis / wound bed, fat, roughness of the bed). A
# partial-thickness burn is a glossy, blistered pink-white; a full-thickness burn a dry,
# leathery eschar, tan to dark brown; a deep wound a darker, wetter bed than a laceration.
PALETTES = {
    "abrasion": (INFLAMED, (0.45, 0.03, 0.03, 1.0), FAT, 0.85),
    "laceration": (INFLAMED, DERMIS, FAT, 0.9),
    "deep": ((0.45, 0.05, 0.04, 1.0), (0.20, 0.006, 0.01, 1.0), FAT, 0.6),
    "burn_partial": ((0.75, 0.12, 0.09, 1.0), (0.80, 0.52, 0.45, 1.0), FAT, 0.3),
    "burn_full": ((0.30, 0.06, 0.04, 1.0), (0.33, 0.24, 0.15, 1.0), (0.05, 0.03, 0.02, 1.0), 0.95),
}

# Widths of the blends, as fractions of the centre depth.
INFLAMED_BAND = 0.12
DERMIS_BLEND = 0.12
FAT_BLEND = 0.08


def thresholds(region: str, wound_type: str) -> dict[str, tuple[float, float]]:
    """Depth-fraction ranges (from, to) over which each layer blends in."""
    centre = skin.centre_depth_mm(region, wound_type)
    lay = skin.layers(region)
    d0 = max(lay.epidermis / centre, INFLAMED_BAND) if centre > 0 else 2.0
    f0 = (lay.epidermis + lay.dermis) / centre if centre > 0 else 2.0
    return {
        "inflamed": (0.0, INFLAMED_BAND),
        "dermis": (d0, d0 + DERMIS_BLEND),
        # f0 >= 1 (abrasions, partial burns): the fat never shows
        "fat": (f0, f0 + FAT_BLEND),
    }


def _mix(nt, name, factor, a, b, loc):
    node = nt.nodes.new("ShaderNodeMix")
    node.name = node.label = name
    node.data_type = "RGBA"
    node.location = loc
    sock = {s.identifier: s for s in node.inputs}
    _connect(nt, factor, sock["Factor_Float"])
    _connect(nt, a, sock["A_Color"])
    _connect(nt, b, sock["B_Color"])
    return next(s for s in node.outputs if s.identifier == "Result_Color")


def _connect(nt, src, dst):
    if isinstance(src, bpy.types.NodeSocket):
        nt.links.new(src, dst)
    else:
        dst.default_value = src


def _ramp(nt, name, value, loc):
    node = nt.nodes.new("ShaderNodeMapRange")
    node.name = node.label = name
    node.interpolation_type = "SMOOTHSTEP"
    node.location = loc
    nt.links.new(value, node.inputs["Value"])
    return node.outputs["Result"]


def build(name: str, depth_group: str, uv_map: str, region: str, wound_type: str, image=None):
    """A new material ``name`` (no existing one is reused). O(1)."""
    mat = bpy.data.materials.new(name)
    if mat.node_tree is None:  # Blender < 5 makes materials without a node tree
        mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    out.location = (1400, 0)
    bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.name = "bsdf"
    bsdf.location = (1100, 0)
    nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])

    depth = nt.nodes.new("ShaderNodeAttribute")
    depth.name = "depth"
    depth.attribute_type = "GEOMETRY"
    depth.attribute_name = depth_group
    depth.location = (-600, 0)
    w = depth.outputs["Fac"]

    uv = nt.nodes.new("ShaderNodeUVMap")
    uv.name = "uv"
    uv.uv_map = uv_map
    uv.location = (-600, -400)

    f_infl = _ramp(nt, "inflamed", w, (-300, 300))
    f_derm = _ramp(nt, "dermis", w, (-300, 0))
    f_fat = _ramp(nt, "fat", w, (-300, -250))

    albedo = nt.nodes.new("ShaderNodeTexImage")
    albedo.name = "albedo"
    albedo.location = (-300, -550)
    nt.links.new(uv.outputs["UV"], albedo.inputs["Vector"])
    strength = nt.nodes.new("ShaderNodeValue")
    strength.name = "albedo_strength"
    strength.location = (-300, -800)
    f_alb = nt.nodes.new("ShaderNodeMath")
    f_alb.operation = "MULTIPLY"
    f_alb.location = (0, -600)
    nt.links.new(f_derm, f_alb.inputs[0])
    nt.links.new(strength.outputs[0], f_alb.inputs[1])

    col = _mix(nt, "mix_inflamed", f_infl, SKIN, INFLAMED, (100, 300))
    col = _mix(nt, "mix_dermis", f_derm, col, DERMIS, (300, 200))
    col = _mix(nt, "mix_fat", f_fat, col, FAT, (500, 100))
    col = _mix(nt, "mix_albedo", f_alb.outputs[0], col, albedo.outputs["Color"], (700, 0))
    nt.links.new(col, bsdf.inputs["Base Color"])

    # rough, bumpy wound bed; smooth skin
    rough = nt.nodes.new("ShaderNodeMapRange")
    rough.name = "roughness"
    rough.location = (700, -250)
    nt.links.new(f_derm, rough.inputs["Value"])
    rough.inputs["To Min"].default_value = 0.45
    rough.inputs["To Max"].default_value = 0.9
    nt.links.new(rough.outputs["Result"], bsdf.inputs["Roughness"])

    noise = nt.nodes.new("ShaderNodeTexNoise")
    noise.location = (300, -450)
    noise.inputs["Scale"].default_value = 30.0
    noise.inputs["Detail"].default_value = 6.0
    nt.links.new(uv.outputs["UV"], noise.inputs["Vector"])
    bump_strength = nt.nodes.new("ShaderNodeMath")
    bump_strength.operation = "MULTIPLY"
    bump_strength.location = (500, -400)
    nt.links.new(f_derm, bump_strength.inputs[0])
    bump_strength.inputs[1].default_value = 0.5
    bump = nt.nodes.new("ShaderNodeBump")
    bump.name = "bump"
    bump.location = (800, -450)
    nt.links.new(bump_strength.outputs[0], bump.inputs["Strength"])
    nt.links.new(noise.outputs["Fac"], bump.inputs["Height"])
    nt.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    if "Subsurface Weight" in bsdf.inputs:
        bsdf.inputs["Subsurface Weight"].default_value = 0.05

    mat.diffuse_color = SKIN  # solid-mode viewport colour
    update(mat, region, wound_type, image)
    return mat


def update(mat, region: str, wound_type: str, image=None) -> None:
    """Retune an existing wound material for new settings: thresholds, the type's colours and
    roughness, and the albedo image."""
    nodes = mat.node_tree.nodes
    for key, (lo, hi) in thresholds(region, wound_type).items():
        node = nodes.get(key)
        if node is not None:
            node.inputs["From Min"].default_value = lo
            node.inputs["From Max"].default_value = hi
    inflamed, bed, deepest, roughness = PALETTES.get(wound_type, PALETTES["laceration"])
    for key, colour in (("mix_inflamed", inflamed), ("mix_dermis", bed), ("mix_fat", deepest)):
        node = nodes.get(key)
        if node is not None:
            next(s for s in node.inputs if s.identifier == "B_Color").default_value = colour
    rough = nodes.get("roughness")
    if rough is not None:
        rough.inputs["To Max"].default_value = roughness
    tex = nodes.get("albedo")
    if tex is not None:
        tex.image = image
    strength = nodes.get("albedo_strength")
    if strength is not None:
        strength.outputs[0].default_value = 1.0 if image is not None else 0.0
