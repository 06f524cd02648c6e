"""The wound material: the face's own material, with the wound's layers blended over it.

One material ``W`` per wound, on the faces it covers. Its tree has three parts:

1. **The originals.** Each material of the mesh's own the covered faces showed before the
   wound (their slot in ``W_saved_material``) is copied into a node group ``.W skin
   <material>`` with two outputs: its surface shader, and the colour feeding its first
   Principled / Diffuse BSDF (the skin's colour, textured or not). The groups are picked per
   face by ``W_saved_material`` (a face attribute the Attribute node reads): several originals
   in one material. A slot with no material (and a mesh without materials) is Blender's
   default surface, a grey diffuse. Where a face showed another wound's material, that wound
   is drawn over its originals by its own live layer group (below), and the face is followed
   down through that wound's ``W_saved_material``: a stack of wounds costs one layer each.
2. **The wound**, in the node group ``.W layer W`` (``LAYER``), over the shader and colour
   beneath. One Principled BSDF whose colour, roughness, coat, subsurface and bump are
   built from the wound's vertex groups (``W_mask``: inside the outline; ``W_depth``: how
   deep the bed is cut, which sets the exposed layer; ``W_halo``: the erythema / bruise round
   it) and from procedural textures on ``W_UV``: scratches and pinpoint bleeding (abrasion),
   fat lobules (where the cut reaches the subcutis; drawn in the object's space, in mm), blood
   pools and dried crust, blisters and peeling epidermis (partial burn), eschar and char (full
   burn), granulation and scar (age).
3. **The blend.** A Mix Shader puts the wound over the shader beneath by the wound's cover
   (mask, or halo times its strength): where both are 0 (the footprint's rim) the face renders
   exactly as what it showed before.

Everything that depends on a setting (type, age, skin tone, region) is a value of a named node
(``p_*``), set by ``update``; a change of setting retunes values and rebuilds nothing.
"""

from __future__ import annotations

import bpy

from . import shape, skin

# linear RGB
DEFAULT_SURFACE = (0.8, 0.8, 0.8, 1.0)  # Blender's surface for faces without a material
SKIN = (0.62, 0.36, 0.26, 1.0)  # the solid-mode viewport colour

SKIN_TONES = skin.SKIN_TONES
AGES = skin.AGES

# Per wound type: the colours and amounts of its layers (linear RGB; amounts 0..1). ``island``:
# patches of intact skin left inside the outline (an abrasion's patchy epidermis loss);
# ``rim``: the pale cut epidermis just inside the outline (cuts; none round an abrasion or a
# burn); ``waxy``: waxy white-tan patches in an eschar; ``fray``: how ragged the margin is.
# Full burns only (0, 1 or absent elsewhere): ``zone``, the partial-thickness zone round the
# eschar (pink-red, peeling; a hard dark disc in a red ring without it); ``halo_sat``, how
# saturated its hyperaemia is; ``blotch``, how uneven.
TYPES = {
    "abrasion": {
        "dermis": (0.66, 0.07, 0.05),
        "deep": (0.52, 0.04, 0.035),
        "blood": 0.2,
        "pinpoint": 1.0,
        "scratch": 1.0,
        "blister": 0.0,
        "eschar": 0.0,
        "char": 0.0,
        "rough": 0.55,
        "sss": 0.35,
        "bump": 0.35,
        "wet": 0.6,
        "peel": 0.0,
        "island": 0.55,
        "rim": 0.0,
        "waxy": 0.0,
        "fray": 1.0,
    },
    "laceration": {
        "dermis": (0.50, 0.06, 0.05),
        "deep": (0.22, 0.012, 0.015),
        "blood": 0.9,
        "pinpoint": 0.0,
        "scratch": 0.0,
        "blister": 0.0,
        "eschar": 0.0,
        "char": 0.0,
        "rough": 0.4,
        "sss": 0.4,
        "bump": 0.3,
        "wet": 1.0,
        "peel": 0.0,
        "island": 0.0,
        "rim": 0.35,
        "waxy": 0.0,
        "fray": 0.3,
    },
    "deep": {
        "dermis": (0.45, 0.05, 0.045),
        "deep": (0.20, 0.008, 0.012),
        "blood": 0.6,
        "pinpoint": 0.0,
        "scratch": 0.0,
        "blister": 0.0,
        "eschar": 0.0,
        "char": 0.0,
        "rough": 0.35,
        "sss": 0.4,
        "bump": 0.45,
        "wet": 1.0,
        "peel": 0.0,
        "island": 0.0,
        "rim": 0.45,
        "waxy": 0.0,
        "fray": 0.4,
    },
    "burn_partial": {
        "dermis": (0.72, 0.22, 0.18),
        "deep": (0.62, 0.12, 0.10),
        "blood": 0.0,
        "pinpoint": 0.0,
        "scratch": 0.0,
        "blister": 1.0,
        "eschar": 0.0,
        "char": 0.0,
        "rough": 0.25,
        "sss": 0.3,
        "bump": 0.2,
        "wet": 0.9,
        "peel": 0.6,
        "island": 0.0,
        "rim": 0.0,
        "waxy": 0.0,
        "fray": 0.5,
    },
    "burn_full": {
        "dermis": (0.30, 0.20, 0.12),
        "deep": (0.20, 0.13, 0.08),
        "blood": 0.0,
        "pinpoint": 0.0,
        "scratch": 0.0,
        "blister": 0.0,
        "eschar": 1.0,
        "char": 1.0,
        "rough": 0.9,
        "sss": 0.0,
        "bump": 0.5,
        "wet": 0.0,
        "peel": 0.15,
        "island": 0.0,
        "rim": 0.0,
        "waxy": 1.0,
        "fray": 0.5,
        "zone": 1.0,
        "halo_sat": 0.5,
        "blotch": 0.75,
    },
}

# Per type, its scar (the scarred age): ``pale`` how far it goes towards the pale pink SCAR;
# ``pig`` patches of hyper- and hypopigmented skin; ``red`` pink-red raised plaques and bands
# (a hypertrophic full-thickness burn scar's; a partial-thickness one is flat, mostly pigment);
# ``dip`` an atrophic scar's depression and ``ridge`` a hypertrophic one's raised plaques
# (bump); ``thin`` how much narrower than the wound it is (a cut heals to a line);
# ``faint`` how much of the skin shows through it.
SCARS = {
    "abrasion": {"pale": 0.15, "pig": 0.8, "red": 0.0, "dip": 0.0, "ridge": 0.0, "thin": 0.0,
                 "faint": 0.45},
    "laceration": {"pale": 0.75, "pig": 0.0, "red": 0.15, "dip": 0.3, "ridge": 0.0, "thin": 0.55,
                   "faint": 0.0},
    "deep": {"pale": 0.85, "pig": 0.15, "red": 0.0, "dip": 1.0, "ridge": 0.0, "thin": 0.0,
             "faint": 0.0},
    "burn_partial": {"pale": 0.2, "pig": 0.9, "red": 0.1, "dip": 0.0, "ridge": 0.1, "thin": 0.0,
                     "faint": 0.15},
    "burn_full": {"pale": 0.3, "pig": 0.9, "red": 1.0, "dip": 0.0, "ridge": 1.0, "thin": 0.0,
                  "faint": 0.0},
}  # fmt: skip

# Per age: multipliers and amounts.
AGE_LOOK = {
    "fresh": {"blood": 1.0, "dry": 0.0, "crust": 0.0, "gran": 0.0, "scar": 0.0, "wet": 1.0},
    "clotted": {"blood": 1.0, "dry": 0.55, "crust": 0.25, "gran": 0.0, "scar": 0.0, "wet": 0.6},
    "scabbed": {"blood": 0.5, "dry": 1.0, "crust": 0.85, "gran": 0.1, "scar": 0.0, "wet": 0.1},
    "granulating": {"blood": 0.1, "dry": 0.6, "crust": 0.15, "gran": 0.9, "scar": 0.0, "wet": 0.7},
    "scarred": {"blood": 0.0, "dry": 0.0, "crust": 0.0, "gran": 0.0, "scar": 1.0, "wet": 0.0},
}  # fmt: skip

# The halo round the outline, per age: (tint multiplying the skin colour, strength, spread of
# its width ``shape.HALO``). Erythema (inflamed skin: cuts and burns) reddens and fades; a
# bruise (blood in the skin round blunt wounds) goes red-purple -> blue-purple -> green ->
# yellow-brown, spreading and fading. Each type mixes them by its ``HALO_BRUISE``.
ERYTHEMA = {
    "fresh": ((1.0, 0.30, 0.26), 1.0, 1.0),
    "clotted": ((0.98, 0.36, 0.32), 0.95, 1.1),
    "scabbed": ((0.98, 0.50, 0.45), 0.70, 1.2),
    "granulating": ((1.0, 0.60, 0.55), 0.50, 1.2),
    "scarred": ((1.0, 0.80, 0.78), 0.12, 0.8),
}
BRUISE = {
    "fresh": ((0.70, 0.22, 0.32), 0.85, 1.0),
    "clotted": ((0.36, 0.20, 0.48), 0.95, 1.15),
    "scabbed": ((0.48, 0.66, 0.40), 0.85, 1.3),
    "granulating": ((0.95, 0.70, 0.20), 0.75, 1.4),
    "scarred": ((0.98, 0.90, 0.80), 0.10, 1.0),
}
HALO_BRUISE = {"abrasion": 0.5, "laceration": 0.25, "deep": 0.85, "burn_partial": 0.0,
               "burn_full": 0.0}  # fmt: skip


# a burn's crust: an eschar's dark, a partial burn's serous crust amber-brown
BURN_CRUST = {"burn_full": (0.10, 0.05, 0.03), "burn_partial": (0.30, 0.13, 0.045)}
# the yellow of subcutaneous fat (0.80, 0.56, 0.17 read as an orange paint; 0.84, 0.66, 0.36,
# with tops lighter still, as white rice grains)
FAT = (0.80, 0.60, 0.22)
SEPTA = (0.45, 0.10, 0.06)
BLOOD = (0.13, 0.006, 0.006)
CRUST = (0.07, 0.018, 0.010)
BLISTER = (0.92, 0.62, 0.48)  # serum: over a fifth of the base, the base through a film of it
SHEET = (0.74, 0.68, 0.62, 1.0)  # peeling dead epidermis: greyish-white, translucent
CHAR = (0.008, 0.007, 0.006)
GRANULATION = (0.50, 0.05, 0.05)
SCAR = (0.85, 0.55, 0.52)  # pale pink, mixed with the skin

BLISTER_MM = 1.5  # a blister's height at its top
# the fat lobules' cells, in the object's space: a deep wound's bed and walls are a bowl the
# wound's UV stretches radially (on a nose tip, lobules drawn on the UV came out as long pale
# shards pointing at the centre); in space they stay round on any slope and keep their size
LOBULE_MM = 1.3

# Widths of the blends, as fractions of the centre depth.
INFLAMED_BAND = 0.12
DERMIS_BLEND = 0.12
FAT_BLEND = 0.08
# how far below the dermis-fat boundary (as a fraction of the centre depth) the fat lobules show:
# in the bed's depth, not in its walls (from the boundary on, they ringed a deep wound's
# crater as yellow flecks)
FAT_DEPTH = 0.3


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
        "fat": (f0 + FAT_DEPTH, f0 + FAT_DEPTH + FAT_BLEND),
    }


def look(
    region: str, wound_type: str, age: str = "fresh", skin_tone: str = "material", seed: int = 0
) -> dict:
    """Every ``p_*`` value of the material for these settings (name -> float or RGBA)."""
    t = TYPES.get(wound_type, TYPES["laceration"])
    scar = SCARS.get(wound_type, SCARS["laceration"])
    a = AGE_LOOK.get(age, AGE_LOOK["fresh"])
    tone = SKIN_TONES.get(skin_tone, SKIN_TONES["material"])[2]
    bruise = HALO_BRUISE.get(wound_type, 0.0)
    ery, bru = ERYTHEMA.get(age, ERYTHEMA["fresh"]), BRUISE.get(age, BRUISE["fresh"])
    tint = tuple(e + bruise * (b - e) for e, b in zip(ery[0], bru[0], strict=True))
    tint = tuple(1.0 - t.get("halo_sat", 1.0) * (1.0 - c) for c in tint)
    strength = ery[1] + bruise * (bru[1] - ery[1])
    grow = shape.HALO.get(wound_type, 0.1) * min(
        ery[2] + bruise * (bru[2] - ery[2]), shape.HALO_SPREAD_MAX
    )
    length, width = shape.OUTLINES.get(wound_type, shape.OUTLINES["laceration"])[:2]
    scar_width = width * (1.0 - scar["thin"] * a["scar"])
    rgba = lambda c: (*c[:3], 1.0)  # noqa: E731
    return {
        "p_dermis": rgba(t["dermis"]),
        "p_deep": rgba(t["deep"]),
        "p_fat": rgba(FAT),
        "p_septa": rgba(SEPTA),
        "p_blood_col": rgba(BLOOD),
        "p_crust_col": rgba(BURN_CRUST.get(wound_type, CRUST)),
        "p_blister_col": rgba(BLISTER),
        "p_char_col": rgba(CHAR),
        "p_gran_col": rgba(GRANULATION),
        "p_scar_col": rgba(SCAR),
        "p_halo_tint": rgba(tint),
        "p_tone": rgba(tone or DEFAULT_SURFACE),
        "p_tone_on": 0.0 if tone is None else 1.0,
        "p_halo": strength,
        "p_blood": t["blood"] * a["blood"],
        "p_dry": a["dry"],
        "p_crust": a["crust"] * (0.5 if wound_type == "burn_full" else 1.0),
        "p_pinpoint": t["pinpoint"] * (1.0 - a["scar"]) * (1.0 - 0.7 * a["crust"]),
        "p_scratch": t["scratch"] * (1.0 - a["scar"]),
        "p_blister": t["blister"] * (1.0 - a["crust"]) * (1.0 - a["gran"]) * (1.0 - a["scar"]),
        "p_eschar": t["eschar"] * (1.0 - a["scar"]),
        "p_char": t["char"] * (1.0 - a["scar"]),
        "p_gran": a["gran"],
        "p_scar": a["scar"],
        "p_peel": t["peel"] * (1.0 - a["scar"]),
        # a healing partial burn's desquamation: flakes of dead epidermis over its crusts
        "p_flake": t["blister"] * a["crust"],
        "p_patchy": t["blister"],
        "p_rough": t["rough"] * (1.0 - 0.5 * a["scar"]) + 0.3 * a["crust"],
        "p_wet": t["wet"] * a["wet"],
        "p_sss": t["sss"],
        "p_bump": t["bump"] * (1.0 - a["scar"]),
        "p_len": length,
        "p_wid": scar_width,
        "p_taper": 0.5 if wound_type == "laceration" else 0.0,
        "p_follow": (1.0 - a["scar"]) if wound_type == "laceration" else 0.0,
        "p_follow_depth": (1.0 - a["scar"]) if wound_type in ("laceration", "deep") else 0.0,
        "p_island": t["island"] * (1.0 - 0.5 * a["scar"]),
        "p_rim": t["rim"] * (1.0 - a["scar"]),
        "p_waxy": t["waxy"] * (1.0 - a["scar"]),
        "p_zone": t.get("zone", 0.0) * (1.0 - a["scar"]),
        "p_blotch": t.get("blotch", 0.0) * (1.0 - a["scar"]),
        "p_fray": t["fray"] * (1.0 - 0.5 * a["scar"]),
        # a scar's margin blends softly into the skin; its fine lines run along the angle
        "p_soft": 0.06 + 0.16 * a["scar"],
        "p_scar_lines": a["scar"] * (0.7 if wound_type == "laceration" else 0.0),
        # the type's scar (``SCARS``): set by the type alone, shown by ``p_scar``
        **{f"p_scar_{k}": v for k, v in scar.items() if k != "thin"},
        "p_strip": t["scratch"] * a["crust"],
        "p_amp": 2.0 * shape.OUTLINES[wound_type][2],
        "p_halo_len": length + grow,
        "p_halo_wid": width + grow,
        "p_halo_in": shape.halo_inner(wound_type, grow),
        "p_seed": (seed * 0.6180339887) % 1.0 * 13.0,
    }


# ---------------------------------------------------------------------------------------------
# Building blocks


class _B:
    """Small helpers to wire a node tree."""

    def __init__(self, nt):
        self.nt = nt
        self.x = 0

    def node(self, kind, name=None, **props):
        n = self.nt.nodes.new(kind)
        if name:
            n.name = n.label = name
        for k, v in props.items():
            setattr(n, k, v)
        self.x += 1
        n.location = (200 * (self.x % 12), -200 * (self.x // 12))
        return n

    def link(self, src, dst):
        if isinstance(src, bpy.types.NodeSocket):
            self.nt.links.new(src, dst)
        else:
            dst.default_value = src

    def value(self, name, default=0.0):
        n = self.node("ShaderNodeValue", name)
        n.outputs[0].default_value = default
        return n.outputs[0]

    def rgb(self, name, default=(1.0, 1.0, 1.0, 1.0)):
        n = self.node("ShaderNodeRGB", name)
        n.outputs[0].default_value = default
        return n.outputs[0]

    def math(self, op, a, b=0.0, clamp=False, name=None):
        n = self.node("ShaderNodeMath", name, operation=op, use_clamp=clamp)
        self.link(a, n.inputs[0])
        self.link(b, n.inputs[1])
        return n.outputs[0]

    def ramp(self, v, lo, hi, to_lo=0.0, to_hi=1.0, name=None):
        n = self.node("ShaderNodeMapRange", name, interpolation_type="SMOOTHSTEP")
        self.link(v, n.inputs["Value"])
        self.link(lo, n.inputs["From Min"])
        self.link(hi, n.inputs["From Max"])
        self.link(to_lo, n.inputs["To Min"])
        self.link(to_hi, n.inputs["To Max"])
        return n.outputs["Result"]

    def weight(self, v, lo, hi, amount):
        """``amount`` times the smooth step of ``v`` from ``lo`` (0) to ``hi`` (1): a layer's
        factor from a texture or a depth (``lo > hi`` runs it the other way)."""
        return self.math("MULTIPLY", self.ramp(v, lo, hi), amount)

    def mix(self, fac, a, b, blend="MIX", name=None):
        n = self.node("ShaderNodeMix", name, data_type="RGBA", blend_type=blend)
        s = {x.identifier: x for x in n.inputs}
        self.link(fac, s["Factor_Float"])
        self.link(a, s["A_Color"])
        self.link(b, s["B_Color"])
        return next(o for o in n.outputs if o.identifier == "Result_Color")

    def fmix(self, fac, a, b):
        n = self.node("ShaderNodeMix", data_type="FLOAT")
        s = {x.identifier: x for x in n.inputs}
        self.link(fac, s["Factor_Float"])
        self.link(a, s["A_Float"])
        self.link(b, s["B_Float"])
        return next(o for o in n.outputs if o.identifier == "Result_Float")

    def attr(self, name, attribute):
        n = self.node("ShaderNodeAttribute", name, attribute_type="GEOMETRY")
        n.attribute_name = attribute
        return n.outputs["Fac"]

    def noise(self, vec, scale, detail=4.0, name=None):
        n = self.node("ShaderNodeTexNoise", name)
        self.link(vec, n.inputs["Vector"])
        n.inputs["Scale"].default_value = scale
        n.inputs["Detail"].default_value = detail
        return n.outputs["Fac"]

    def voronoi(self, vec, scale, feature="F1", name=None):
        n = self.node("ShaderNodeTexVoronoi", name, feature=feature)
        self.link(vec, n.inputs["Vector"])
        n.inputs["Scale"].default_value = scale
        return n.outputs["Distance"]

    def lens(self, u, v, length, width, taper):
        """``shape.grown_distance`` per pixel: 1 on the ellipse (taper 0) or the slit's lens
        (taper 0.5) of half ``length`` along u and half ``width`` across, < 1 inside."""
        m = self.math
        a2 = m("POWER", m("DIVIDE", u, length), 2.0)
        narrow = m("POWER", m("MAXIMUM", m("SUBTRACT", 1.0, a2), 1e-4), taper)
        w = m("MAXIMUM", m("MULTIPLY", width, narrow), 1e-3)
        return m("SQRT", m("ADD", a2, m("POWER", m("DIVIDE", v, w), 2.0)))

    def scaled(self, vec, sx, sy, offset=(0.0, 0.0, 0.0)):
        n = self.node("ShaderNodeMapping")
        self.link(vec, n.inputs["Vector"])
        n.inputs["Scale"].default_value = (sx, sy, 1.0)
        n.inputs["Location"].default_value = offset
        return n.outputs["Vector"]


# ---------------------------------------------------------------------------------------------
# The originals, as node groups

_OUTPUTS = ("ShaderNodeOutputMaterial", "ShaderNodeOutputAOV", "ShaderNodeOutputLight")
_SKIP = {"name", "label", "location", "location_absolute", "parent", "select", "dimensions",
         "width", "height", "rna_type", "type", "bl_idname", "bl_label", "bl_description",
         "bl_icon", "bl_static_type", "bl_width_default", "bl_width_min", "bl_width_max",
         "bl_height_default", "bl_height_min", "bl_height_max", "inputs", "outputs",
         "internal_links", "show_options", "show_preview", "hide", "mute", "show_texture",
         "use_custom_color", "color", "warning_propagation", "color_tag"}  # fmt: skip


def _copy_node(src, dst_tree):
    n = dst_tree.nodes.new(src.bl_idname)
    for p in src.bl_rna.properties:
        if p.is_readonly or p.identifier in _SKIP:
            continue
        try:
            setattr(n, p.identifier, getattr(src, p.identifier))
        except (AttributeError, TypeError, ValueError, RuntimeError):
            pass
    ramp = getattr(src, "color_ramp", None)
    if ramp is not None:
        out = n.color_ramp
        out.interpolation = ramp.interpolation
        out.color_mode = ramp.color_mode
        while len(out.elements) < len(ramp.elements):
            out.elements.new(0.5)
        for e_out, e in zip(out.elements, ramp.elements, strict=False):
            e_out.position = e.position
            e_out.color = e.color
    curves = getattr(src, "mapping", None)
    if isinstance(curves, bpy.types.CurveMapping):
        for c_out, c in zip(n.mapping.curves, curves.curves, strict=False):
            while len(c_out.points) < len(c.points):
                c_out.points.new(0.5, 0.5)
            for p_out, p in zip(c_out.points, c.points, strict=False):
                p_out.location = p.location
                p_out.handle_type = p.handle_type
        n.mapping.update()
    for sockets_src, sockets_dst in ((src.inputs, n.inputs), (src.outputs, n.outputs)):
        by_id = {s.identifier: s for s in sockets_dst}
        for s in sockets_src:
            d = by_id.get(s.identifier)
            if d is not None and hasattr(s, "default_value") and hasattr(d, "default_value"):
                try:
                    d.default_value = s.default_value
                except (AttributeError, TypeError, ValueError):
                    pass
    return n


def _surface_output(tree):
    outs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    for n in outs:
        if n.is_active_output and n.target in ("ALL", "CYCLES"):
            return n
    return outs[0] if outs else None


def _skin_bsdf(tree, start):
    """The first Principled / Diffuse BSDF upstream of socket ``start`` (breadth first)."""
    seen, todo = set(), [start]
    while todo:
        sock = todo.pop(0)
        for link in sock.links:
            node = link.from_node
            if node.name in seen:
                continue
            seen.add(node.name)
            if node.bl_idname in ("ShaderNodeBsdfPrincipled", "ShaderNodeBsdfDiffuse"):
                return node
            todo.extend(node.inputs)
    return None


def original_group(mat) -> bpy.types.ShaderNodeTree:
    """A node group made from material ``mat``'s tree (``None``: Blender's default surface):
    outputs its surface shader and its skin colour."""
    g = bpy.data.node_groups.new(f".W skin {mat.name if mat else '(none)'}", "ShaderNodeTree")
    g.interface.new_socket("Shader", in_out="OUTPUT", socket_type="NodeSocketShader")
    g.interface.new_socket("Color", in_out="OUTPUT", socket_type="NodeSocketColor")
    out = g.nodes.new("NodeGroupOutput")
    tree = mat.node_tree if mat is not None else None
    surface = _surface_output(tree) if tree is not None else None
    if surface is None:
        colour = tuple(mat.diffuse_color) if mat is not None else DEFAULT_SURFACE
        bsdf = g.nodes.new("ShaderNodeBsdfDiffuse")
        bsdf.inputs["Color"].default_value = colour
        g.links.new(bsdf.outputs[0], out.inputs["Shader"])
        rgb = g.nodes.new("ShaderNodeRGB")
        rgb.outputs[0].default_value = colour
        g.links.new(rgb.outputs[0], out.inputs["Color"])
        return g
    copies = {}
    for n in tree.nodes:
        if n.bl_idname in _OUTPUTS or n.bl_idname == "NodeFrame":
            continue
        copies[n.name] = _copy_node(n, g)
    for link in tree.links:
        a, b = copies.get(link.from_node.name), copies.get(link.to_node.name)
        if a is None or b is None or not link.is_valid:
            continue
        fs = next(s for s in a.outputs if s.identifier == link.from_socket.identifier)
        ts = next(s for s in b.inputs if s.identifier == link.to_socket.identifier)
        g.links.new(fs, ts)
    surf = surface.inputs["Surface"]
    if surf.links:
        link = surf.links[0]
        src = copies[link.from_node.name]
        g.links.new(
            next(s for s in src.outputs if s.identifier == link.from_socket.identifier),
            out.inputs["Shader"],
        )
    bsdf = _skin_bsdf(tree, surf)
    if bsdf is not None:
        sock = bsdf.inputs["Base Color" if "Base Color" in bsdf.inputs else "Color"]
        if sock.links:
            link = sock.links[0]
            src = copies[link.from_node.name]
            g.links.new(
                next(s for s in src.outputs if s.identifier == link.from_socket.identifier),
                out.inputs["Color"],
            )
            return g
        colour = tuple(sock.default_value)
    else:
        colour = tuple(mat.diffuse_color)
    rgb = g.nodes.new("ShaderNodeRGB")
    rgb.outputs[0].default_value = colour
    g.links.new(rgb.outputs[0], out.inputs["Color"])
    return g


ORIGINALS = "wound_originals"  # the material's custom property: what it wraps (``originals_key``)
LAYER = "wound"  # the material's group node holding its wound's layer (``layer``)
LAYER_PREFIX = ".W layer "  # the layer group's name: LAYER_PREFIX + the wound's name


def _layer_node(tree):
    """The group node ``LAYER`` of a wound material's tree (None: no such group node)."""
    node = tree.nodes.get(LAYER) if tree is not None else None
    return node if node is not None and node.bl_idname == "ShaderNodeGroup" else None


def layer(mat):
    """The node tree holding wound material ``mat``'s own layer: its ``LAYER`` group's (None
    if it has none: not a wound material, or one made before the layers were groups, whose
    whole tree is the layer)."""
    node = _layer_node(mat.node_tree if mat is not None else None)
    return node.node_tree if node is not None else None


def look_tree(mat):
    """The tree ``update`` retunes: the layer group's, or an older material's own."""
    tree = layer(mat)
    return tree if tree is not None else mat.node_tree


def cover(mat):
    """The socket in ``mat``'s tree giving its wound's cover (0..1, ``COVER_NODE``), or None
    if ``mat`` is no wound material."""
    tree = mat.node_tree if mat is not None else None
    if tree is None:
        return None
    node = _layer_node(tree)
    if node is not None and "Cover" in node.outputs:
        return node.outputs["Cover"]
    node = tree.nodes.get(COVER_NODE)
    return node.outputs[0] if node is not None else None


def originals_key(originals: dict, layers=()) -> str:
    """How a wound material records what it wraps (``ORIGINALS``): slot index -> material
    name (empty: an empty slot), then the wound layers under it, bottom first."""
    key = ";".join(f"{i}={m.name if m else ''}" for i, m in sorted(originals.items()))
    if layers:
        key += "|" + ";".join(f"{slot}={m.name}@{attr}" for m, slot, attr in layers)
    return key


def set_originals(mat, saved_attr: str, originals: dict, layers=()) -> None:
    """Make ``mat`` wrap ``originals`` (slot index -> material or None, never a wound material
    with a ``layer``), picked per face by the INT face attribute ``saved_attr``, under
    ``layers``: the other wounds its faces show beneath it, ``(material, slot, saved_attr)``
    bottom first. Each of those is drawn by its own live layer group (no copy), so a stack of
    n wounds costs n layers, not 2**n copies, and follows their settings; a face showing one
    of them finds its original through that wound's ``saved_attr`` (top first). Nothing is
    rebuilt when they are what it wraps."""
    key = originals_key(originals, layers)
    if mat.get(ORIGINALS) == key:
        return
    nt = mat.node_tree
    for n in [n for n in nt.nodes if n.name.startswith("orig")]:
        tree = n.node_tree if n.bl_idname == "ShaderNodeGroup" else None
        nt.nodes.remove(n)
        if tree is not None and tree.users == 0:
            bpy.data.node_groups.remove(tree)
    b = _B(nt)
    b.x = 100
    own = _layer_node(nt)
    if own is not None:
        shader_in, colour_in = own.inputs["Shader"], own.inputs["Color"]
    else:  # an older material: the layer is the tree itself
        shader_in, colour_in = nt.nodes["blend"].inputs[1], nt.nodes["skin"].inputs[0]
    if not originals:
        originals = {0: None}
    items = sorted(originals.items())
    saved = None
    if len(items) > 1:
        saved = b.attr("orig saved", saved_attr)
        for i, (_m, slot, attr) in enumerate(reversed(layers)):  # through the wounds beneath
            beneath = b.attr(f"orig saved {i}", attr)
            at = b.math("COMPARE", saved, float(slot))
            at.node.inputs[2].default_value = 0.5
            saved = b.fmix(at, saved, beneath)
    shader = colour = None
    for slot, m in items:
        gn = b.node("ShaderNodeGroup", f"orig {slot}")
        gn.node_tree = original_group(m)
        if shader is None:
            shader, colour = gn.outputs["Shader"], gn.outputs["Color"]
            continue
        pick = b.node("ShaderNodeMath", "orig pick", operation="COMPARE")
        b.link(saved, pick.inputs[0])
        pick.inputs[1].default_value = float(slot)
        pick.inputs[2].default_value = 0.5
        ms = b.node("ShaderNodeMixShader", "orig mix")
        b.link(pick.outputs[0], ms.inputs[0])
        b.link(shader, ms.inputs[1])
        b.link(gn.outputs["Shader"], ms.inputs[2])
        shader = ms.outputs[0]
        colour = b.mix(pick.outputs[0], colour, gn.outputs["Color"], name="orig mixc")
    for i, (m, _slot, _attr) in enumerate(layers):
        gn = b.node("ShaderNodeGroup", f"orig layer {i}")
        gn.node_tree = layer(m)
        b.link(shader, gn.inputs["Shader"])
        b.link(colour, gn.inputs["Color"])
        shader, colour = gn.outputs["Shader"], gn.outputs["Color"]
    nt.links.new(shader, shader_in)
    nt.links.new(colour, colour_in)
    mat[ORIGINALS] = key


# ---------------------------------------------------------------------------------------------
# The wound material


def build(
    name: str,
    depth_group: str,
    uv_map: str,
    region: str,
    wound_type: str,
    image=None,
    *,
    mask_group: str | None = None,
    halo_group: str | None = None,
    saved_attr: str | None = None,
    originals: dict | None = None,
    layers=(),
    age: str = "fresh",
    skin_tone: str = "material",
    bed: str | None = None,
    seed: int = 0,
):
    """A new material ``name`` (no existing one is reused): a group node ``LAYER`` holding
    the wound's layer, a copy ``LAYER_PREFIX + name`` of a template group built once per file
    (building ~200 nodes through bpy takes ~0.5 s), over what it wraps (``set_originals``).
    O(1) in the mesh size."""
    w = name
    tpl = bpy.data.node_groups.get(TEMPLATE)
    if tpl is None or tpl.get("wound_look_version") != VERSION:
        tpl = _template()
    group = tpl.copy()
    group.name = LAYER_PREFIX + name
    group.use_fake_user = False
    nodes = group.nodes
    nodes["uv"].uv_map = uv_map
    nodes["depth"].attribute_name = bed or f"{w}_bed"
    nodes["mask"].attribute_name = mask_group or f"{w}_mask"
    nodes["halo"].attribute_name = halo_group or f"{w}_halo"
    mat = bpy.data.materials.new(name)
    mat["wound_look_version"] = VERSION
    if mat.node_tree is None:  # Blender < 5 makes materials without a node tree
        mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    own = nt.nodes.new("ShaderNodeGroup")
    own.name = own.label = LAYER
    own.node_tree = group
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    out.name = "output"
    out.location = (300, 0)
    nt.links.new(own.outputs["Shader"], out.inputs["Surface"])
    set_originals(mat, saved_attr or f"{w}_saved_material", originals or {}, layers)
    mat.diffuse_color = SKIN  # solid-mode viewport colour
    update(mat, region, wound_type, image, age=age, skin_tone=skin_tone, seed=seed)
    return mat


TEMPLATE = ".W layer template"  # a node group
# the node whose value mixes the wound over the skin (0..1): the batch labels a pixel by it
COVER_NODE = "wound cover"
VERSION = 27


def _template():
    """The wound's layer as a node group, without attribute names (``build`` copies it)."""
    old = bpy.data.node_groups.get(TEMPLATE)
    if old is not None:
        bpy.data.node_groups.remove(old)
    legacy = bpy.data.materials.get(".W look template")  # the whole-material template of old
    if legacy is not None and legacy.users == 0:
        bpy.data.materials.remove(legacy)
    nt = bpy.data.node_groups.new(TEMPLATE, "ShaderNodeTree")
    nt["wound_look_version"] = VERSION
    for name, kind in (("Shader", "NodeSocketShader"), ("Color", "NodeSocketColor")):
        nt.interface.new_socket(name, in_out="INPUT", socket_type=kind)
    for name, kind in (("Shader", "NodeSocketShader"), ("Color", "NodeSocketColor"),
                       ("Cover", "NodeSocketFloat")):  # fmt: skip
        nt.interface.new_socket(name, in_out="OUTPUT", socket_type=kind)
    uv_map = depth_group = mask_group = halo_group = ""
    region, wound_type, age, skin_tone = "cheek", "laceration", "fresh", "material"
    b = _B(nt)
    under = b.node("NodeGroupInput", "under")
    P = {k: b.rgb(k) for k, v in look(region, wound_type, age, skin_tone).items()
         if isinstance(v, tuple) and k not in TABLE_COLOURS}  # fmt: skip
    # ``p_pack0``: the (type, age) combination's index, the skin tone's switch and the seed's
    # shift, one socket write for any change of type or age (``update``)
    sep = b.node("ShaderNodeSeparateColor")
    b.link(b.rgb("p_pack0", (0.0, 0.0, 0.0, 1.0)), sep.inputs[0])
    P["p_tone_on"], P["p_seed"] = sep.outputs[1], sep.outputs[2]
    pick = b.math("DIVIDE", b.math("ADD", sep.outputs[0], 0.5), float(len(COMBOS)))
    # every value set by the type and age: a table of one constant colour ramp element per
    # combination, four values a ramp (RGB and alpha), or one colour
    table = {key: [look(region, t, a)[key] for t, a in COMBOS]
             for keys in TABLES for key in keys}  # fmt: skip
    for i, keys in enumerate(TABLES):
        ramp = b.node("ShaderNodeValToRGB", f"p_table{i}")
        b.link(pick, ramp.inputs["Fac"])
        cr = ramp.color_ramp
        cr.interpolation = "CONSTANT"
        cr.elements[0].position, cr.elements[1].position = 0.0, (len(COMBOS) - 1) / len(COMBOS)
        for j in range(1, len(COMBOS) - 1):
            cr.elements.new(j / len(COMBOS))
        for j, element in enumerate(sorted(cr.elements, key=lambda e: e.position)):
            if keys[0] in TABLE_COLOURS:
                element.color = table[keys[0]][j]
            else:
                vals = [table[k][j] for k in keys]
                element.color = (*vals, *(0.0,) * (4 - len(vals)))
        if keys[0] in TABLE_COLOURS:
            P[keys[0]] = ramp.outputs["Color"]
            continue
        tsep = b.node("ShaderNodeSeparateColor")
        b.link(ramp.outputs["Color"], tsep.inputs[0])
        for j, key in enumerate(keys):
            P[key] = tsep.outputs[j] if j < 3 else ramp.outputs["Alpha"]

    uv_node = b.node("ShaderNodeUVMap", "uv")
    uv_node.uv_map = uv_map
    # the chart, its long side on u (the core's W_UV runs u along the wound's angle)
    uv = uv_node.outputs["UV"]
    # the textures' coordinates, shifted per wound (``p_seed``, from its seed face)
    shift = b.node("ShaderNodeVectorMath", operation="MULTIPLY_ADD")
    b.link(P["p_seed"], shift.inputs[0])
    shift.inputs[1].default_value = (1.0, 0.61, 0.37)
    b.link(uv, shift.inputs[2])
    tex_uv = shift.outputs["Vector"]
    # the depth fraction: ``W_depth``'s weights, also as the point attribute ``W_bed`` (EEVEE's
    # Attribute node does not read vertex groups)
    depth = b.attr("depth", depth_group)
    mask_raw = b.attr("mask", mask_group)
    halo_raw = b.attr("halo", halo_group)

    # the skin colour: the original's, or the skin-tone preset
    skin_node = b.node("NodeReroute", "skin")
    b.link(under.outputs["Color"], skin_node.inputs[0])
    skin_col = b.mix(P["p_tone_on"], skin_node.outputs[0], P["p_tone"])

    # the outline, drawn per pixel from W_UV with the same shape as ``shape.outline_distance``
    # (an ellipse, or a lens pointed at both ends for a slit) and broken by finer noise, and
    # frayed by finer still (``p_fray``: an abrasion's or a burn's ragged margin); the mesh's
    # W_mask, interpolated, keeps it to where the geometry is cut
    xyz = b.node("ShaderNodeSeparateXYZ")
    b.link(uv, xyz.inputs[0])
    u = b.math("SUBTRACT", b.math("MULTIPLY", xyz.outputs[0], 2.0), 1.0)
    v = b.math("SUBTRACT", b.math("MULTIPLY", xyz.outputs[1], 2.0), 1.0)
    dist = b.lens(u, v, P["p_len"], P["p_wid"], P["p_taper"])
    edge_noise = b.noise(tex_uv, 14.0, 4.0, "edge noise")
    wobble = b.math("MULTIPLY", b.math("SUBTRACT", edge_noise, 0.5), P["p_amp"])
    bed_noise = b.noise(tex_uv, 40.0, 4.0, "bed noise")
    fray = b.math(
        "MULTIPLY", b.math("SUBTRACT", bed_noise, 0.5), b.math("MULTIPLY", P["p_fray"], 0.5)
    )
    # a slit's tips stay where its lens ends: the noise fades out towards them
    a2 = b.math("POWER", b.math("DIVIDE", u, P["p_len"]), 2.0)
    tips = b.math("SUBTRACT", 1.0, b.math("MULTIPLY", a2, b.math("MULTIPLY", P["p_taper"], 2.0)))
    jag = b.math("MULTIPLY", b.math("ADD", wobble, fray), b.math("MAXIMUM", tips, 0.0))
    dist = b.math("MULTIPLY", dist, b.math("ADD", 1.0, jag))
    m_in = b.math("SUBTRACT", 1.5, b.math("MULTIPLY", dist, 1.0))  # 0.5 on the outline
    inside_mesh = b.ramp(mask_raw, 0.0, 0.1)
    # the margin's blend: sharp for an open wound, soft for a scar (``p_soft``)
    m_lo = b.math("SUBTRACT", 0.5, P["p_soft"])
    m_hi = b.math("ADD", 0.5, P["p_soft"])
    # ... and a cut's colour reaches wherever its geometry is cut: the mesh's outline (its seed
    # face's vertices cut to full depth even where a slit narrower than the faces passes them
    # by), or the cut's wall showed as a dark tick of shaded skin by the slit (``p_follow``)
    # ... and a steep wound's colour reaches wherever its geometry dips (``p_follow_depth``:
    # the Displace modifier's depth, interpolated over each face, from 0.12 of it on): the
    # walls between a cut vertex and the uncut ring round it are the wound's, not skin shaded
    # into dark spikes where the per-pixel outline stops short of the mesh's (from 0 on, a face
    # with one cut corner was coloured whole, and the outline ran along the faces' edges)
    follow = b.math("MAXIMUM", b.math("MULTIPLY", b.ramp(mask_raw, 0.6, 0.95), P["p_follow"]),
                    b.math("MULTIPLY", b.ramp(depth, 0.12, 0.3), P["p_follow_depth"]))  # fmt: skip
    m = b.math("MAXIMUM", b.ramp(m_in, m_lo, m_hi), follow)
    m = b.math("MULTIPLY", m, inside_mesh, name=COVER_NODE)

    # layers by depth: epidermis edge -> dermis (pink to red with depth) -> fat lobules
    epi = b.mix(0.45, skin_col, (0.86, 0.72, 0.64, 1.0))  # macerated epidermis: pale skin
    f_derm = b.ramp(depth, 0.1, 0.2, name="dermis")
    f_deep = b.ramp(depth, 0.2, 1.0, name="deeper")
    dermis = b.mix(f_deep, P["p_dermis"], P["p_deep"])
    dermis = b.mix(b.math("MULTIPLY", bed_noise, 0.35), dermis, P["p_deep"])
    # peeling epidermis (burns): soft sheets of a greyish-white, translucent dead epidermis
    # along the margin, shaped by a coarse noise (a fine one scattered it as confetti)
    peel_noise = b.noise(tex_uv, 9.0, 4.0, "peel noise")
    sheet_noise = b.noise(tex_uv, 6.0, 1.0, "sheet noise")
    peel = b.math("MULTIPLY", b.ramp(m_in, 0.5, 0.8, 1.0, 0.0), P["p_peel"])
    peel = b.math("MULTIPLY", peel, b.ramp(sheet_noise, 0.42, 0.6), clamp=True, name="peel")
    # the shallow margin: the pale cut epidermis of a cut, or (``p_rim`` 0) the pink of the
    # scraped or scalded papillary dermis, not a white ring
    # (the pale cut epidermis is the rim's, below: a slit's tips, shallow across their whole
    # width, showed it as a pale band that broke the tip off as a dash)
    shallow = b.mix(b.math("ADD", 0.5, P["p_rim"], clamp=True), skin_col, P["p_dermis"])
    col = b.mix(f_derm, shallow, dermis)
    col = b.mix(b.math("MULTIPLY", peel, 0.6), col, SHEET)
    # the cut epidermis: a pale margin just inside the outline, broken (``p_rim``: cuts only)
    # (a band: past the per-pixel outline, where the colour follows the geometry's dip, the
    # wall shows the dermis by its depth, not a wide pale ring)
    rim_f = b.math("MULTIPLY", b.ramp(m_in, 0.5, 0.6, 1.0, 0.0), P["p_rim"])
    rim_f = b.math("MULTIPLY", rim_f, b.ramp(m_in, 0.3, 0.45))
    rim_f = b.math("MULTIPLY", rim_f, b.ramp(peel_noise, 0.3, 0.55), clamp=True)
    # ... along its sides only: near a slit's tips the band just inside the outline spans the
    # whole slit, and a pale band across it broke the tip off as a dash
    rim_f = b.math("MULTIPLY", rim_f, b.ramp(tips, 0.15, 0.45))
    col = b.mix(rim_f, col, epi)
    # fat lobules in the bed's depth: rounded, of varied size (each cell's own radius), pale
    # yellow and lighter at their tops, glistening (roughness and coat below), in a net of red
    # septa, and partly veiled by a thin pink-white fascia and stained by blood (pools cover
    # them below); a flat yellow by a cell edge's distance read as paint flecks
    # (cells in space cut by the surface: a point is further from its cell's centre than in a
    # plane, so a lobule reaches further out than it did on W_UV, up to 0.8 cell units)
    lob_node = b.node("ShaderNodeTexVoronoi", "lobules", feature="F1")
    lob_space = b.node("ShaderNodeTexCoord")
    lob_at = b.node("ShaderNodeVectorMath", "lobule space", operation="MULTIPLY_ADD")
    b.link(P["p_seed"], lob_at.inputs[0])  # a wound's own lobules (its seed's shift)
    lob_at.inputs[1].default_value = (1.0, 0.61, 0.37)
    b.link(lob_space.outputs["Object"], lob_at.inputs[2])
    b.link(lob_at.outputs["Vector"], lob_node.inputs["Vector"])
    lob_node.inputs["Scale"].default_value = 1.0 / (LOBULE_MM * 0.001)  # ``set_unit`` sets it
    lob_cell = b.node("ShaderNodeSeparateColor")
    b.link(lob_node.outputs["Color"], lob_cell.inputs[0])
    lob_r = b.math("DIVIDE", lob_node.outputs["Distance"],
                   b.math("ADD", 0.62, b.math("MULTIPLY", lob_cell.outputs[0], 0.22)))  # fmt: skip
    lobe = b.ramp(lob_r, 1.0, 0.85)  # 1 inside a lobule, 0 on the septa
    fat_col = b.mix(b.ramp(lob_r, 0.9, 0.3), P["p_fat"], (0.86, 0.67, 0.31, 1.0))
    fat_col = b.mix(b.math("MULTIPLY", bed_noise, 0.2), fat_col, (0.55, 0.16, 0.10, 1.0))
    fascia = b.ramp(sheet_noise, 0.5, 0.62)
    fat_col = b.mix(b.math("MULTIPLY", fascia, 0.45), fat_col, (0.72, 0.44, 0.40, 1.0))
    lobule = b.mix(lobe, P["p_septa"], fat_col)
    f_fat = b.ramp(depth, 2.0, 2.1, name="fat")
    # ... and inside the per-pixel outline, away from its margin: past it, where the colour
    # follows the geometry's dip, the crater's walls show the dermis, not lobules cut by the edge
    f_fat = b.math("MULTIPLY", f_fat, b.ramp(m_in, 0.55, 0.75))
    col = b.mix(f_fat, col, lobule)
    fat_f = b.math(
        "MULTIPLY",
        b.math("MULTIPLY", f_fat, lobe),
        b.math("SUBTRACT", 1.0, P["p_scar"]),
        name="fat cover",
    )

    # abrasion: parallel striae along the angle (bands across the chart's v, wavy, broken
    # into strokes of varied length), deeper and darker red; pinpoint bleeding (a few of the
    # cells of a fine Voronoi: small dark-red dots); islands of intact skin (below)
    striae = b.node("ShaderNodeTexWave", "striae", wave_type="BANDS", bands_direction="Y")
    # not a comb: the bands' spacing varies across the abrasion (their coordinate across it
    # shifted by a noise that varies across more than along: striae bunch and spread), and so
    # do their widths (the band's threshold), their lengths (strokes broken by a noise of
    # varied scale along them) and their strength
    spacing = b.node("ShaderNodeTexNoise", "striae spacing")
    b.link(b.scaled(tex_uv, 0.8, 5.0), spacing.inputs["Vector"])
    spacing.inputs["Detail"].default_value = 1.0
    spaced = b.node("ShaderNodeVectorMath", operation="MULTIPLY_ADD")
    b.link(spacing.outputs["Color"], spaced.inputs[0])
    spaced.inputs[1].default_value = (0.0, 0.12, 0.0)
    b.link(tex_uv, spaced.inputs[2])
    b.link(b.scaled(spaced.outputs["Vector"], 1.0, 2.4), striae.inputs["Vector"])
    # ~15 striae across the chart (a scratch every ~1.4 mm on a 2 cm box): at 60 (~140) they
    # were finer than a pixel at a close-up's scale, and EEVEE's few samples aliased them into
    # wavy loops on the abrasion and a net on its scar (Cycles' many samples averaged them out)
    striae.inputs["Scale"].default_value = 2.6
    striae.inputs["Distortion"].default_value = 0.2  # (0.4: wavier, less directional)
    striae.inputs["Detail"].default_value = 2.0
    width_noise = b.noise(b.scaled(tex_uv, 1.2, 9.0), 1.0, 1.0, "striae widths")
    lo = b.math("ADD", 0.4, b.math("MULTIPLY", width_noise, 0.4))
    # strokes short against the abrasion (most under a fifth of its length: at a third to a
    # half they ran its whole length as combed hair), denser in some places than in others
    # (the pool noise: scratches bunch where the skin met the surface hardest)
    stroke = b.noise(b.scaled(tex_uv, 6.0, 14.0), 1.0, 3.0, "strokes")
    stria = b.math("MULTIPLY", b.ramp(striae.outputs["Fac"], lo, b.math("ADD", lo, 0.18)),
                   b.ramp(stroke, 0.4, 0.5))  # fmt: skip
    stria = b.math(
        "MULTIPLY", stria, b.ramp(width_noise, 0.7, 0.35, 0.3, 1.0)
    )  # (narrower, stronger)
    pool_noise = b.noise(tex_uv, 4.0, 3.0, "pool noise")
    dense = b.ramp(pool_noise, 0.3, 0.55, 0.3, 1.0)
    stria = b.math("MULTIPLY", stria, dense)
    stria_f = b.math("MULTIPLY", stria, P["p_scratch"], name="stria")
    col = b.mix(b.math("MULTIPLY", stria_f, 0.95), col, (0.12, 0.008, 0.007, 1.0))
    # between the striae, the ridges of the scraped papillary dermis: paler, pinker, where the
    # strokes run and the scratches bunch (unbroken pale lines between the dark ones over the
    # whole abrasion combed it like hair)
    ridge = b.math("MULTIPLY", b.ramp(striae.outputs["Fac"], 0.4, 0.2), P["p_scratch"])
    ridge = b.math("MULTIPLY", ridge, b.math("MULTIPLY", b.ramp(stroke, 0.35, 0.5), dense))
    col = b.mix(b.math("MULTIPLY", ridge, 0.7), col, (0.88, 0.42, 0.33, 1.0))
    pin_node = b.node("ShaderNodeTexVoronoi", "pinpoints", feature="F1")
    b.link(tex_uv, pin_node.inputs["Vector"])
    pin_node.inputs["Scale"].default_value = 32.0
    pin_node.inputs["Randomness"].default_value = 1.0
    pin_keep = b.node("ShaderNodeSeparateColor")
    b.link(pin_node.outputs["Color"], pin_keep.inputs[0])
    pin_f = b.ramp(pin_node.outputs["Distance"], 0.2, 0.1)
    pin_f = b.math("MULTIPLY", pin_f, b.ramp(pin_keep.outputs[0], 0.55, 0.6))
    pin_f = b.math("MULTIPLY", pin_f, P["p_pinpoint"], name="pinpoint")
    col = b.mix(pin_f, col, (0.16, 0.008, 0.008, 1.0))

    # burns: blisters (glossy domes of clear fluid over the moist base) with peeling
    # epidermis round their edges; eschar and char
    # (each cell's random colour sets its blister's size and whether it has one: a few of
    # varied size, not an even cobblestone)
    blis_node = b.node("ShaderNodeTexVoronoi", "blister cells", feature="F1")
    b.link(tex_uv, blis_node.inputs["Vector"])
    # large cells, under half of them blistered: a handful on a level-6 burn (at scale 6 with
    # four in five cells blistered they packed the bed like frogspawn)
    blis_node.inputs["Scale"].default_value = 5.0
    blis = blis_node.outputs["Distance"]
    blis_cell = b.node("ShaderNodeSeparateColor")
    b.link(blis_node.outputs["Color"], blis_cell.inputs[0])
    blis_noise = b.noise(tex_uv, 3.0, 2.0, "blister noise")
    blis_on = b.math("MULTIPLY", b.ramp(blis_noise, 0.05, 0.15), P["p_blister"])
    blis_on = b.math("MULTIPLY", blis_on, b.ramp(blis_cell.outputs[1], 0.34, 0.39))
    # each blister's size from its cell: from a small bleb to one filling its cell
    size = b.math("ADD", 0.3, b.math("MULTIPLY", blis_cell.outputs[0], 0.45))
    blis = b.math("DIVIDE", blis, b.math("DIVIDE", size, 0.46))  # 0.46 on its foot
    blis_f = b.math("MULTIPLY", b.ramp(blis, 0.46, 0.34), blis_on, name="blister")
    # a blister is a dome of clear fluid under a thin roof: the moist pink-red base shows
    # through it, a little paler and yellower (the serum, ``p_blister_col`` over a fifth of
    # it: an opaque beige read as frogspawn); raised as a smooth dome from the cell's centre
    # (the bump below), glossy (a highlight on each dome), and pale round its edge, where the
    # roof lifts off the base (the white of the separated epidermis)
    r = b.math("DIVIDE", blis, 0.46)
    dome = b.math("MAXIMUM", b.math("SUBTRACT", 1.0, b.math("MULTIPLY", r, r)), 0.0)
    dome = b.math("POWER", dome, 1.5)  # flat at its foot: no dark line round the dome
    dome = b.math("MULTIPLY", dome, blis_on)
    col = b.mix(b.math("MULTIPLY", blis_f, 0.2), col, P["p_blister_col"])
    lift = b.math("MULTIPLY", b.ramp(r, 0.6, 0.85), blis_f)
    lift = b.math("MULTIPLY", lift, b.ramp(sheet_noise, 0.3, 0.45), name="blister rims")
    col = b.mix(b.math("MULTIPLY", lift, 0.55), col, (0.86, 0.74, 0.66, 1.0))
    # the roof's torn edge: a soft greyish-white fringe of peeling sheets round some
    ring = b.math("MULTIPLY", b.ramp(blis, 0.38, 0.46), b.ramp(blis, 0.62, 0.52))
    ring = b.math("MULTIPLY", ring, b.math("MULTIPLY", blis_on, b.ramp(sheet_noise, 0.35, 0.55)))
    col = b.mix(b.math("MULTIPLY", ring, 0.6), col, SHEET)
    # full burn: dry leathery eschar. Plates of irregular size and outline (a Voronoi on
    # coordinates warped by a coarse noise), dark brown leather going grey-black, each plate's
    # shade only a little of its tone (the coarse noise the rest: no flat plates with hard
    # edges), split by thin dark fissures; charred patches and a few dull waxy areas where the
    # dermis coagulated without charring, both soft-edged, by coarse noise, so that the eschar
    # fills its footprint evenly (no ring, no lighter centre)
    char_noise = b.noise(tex_uv, 7.0, 4.0, "char noise")
    warp = b.node("ShaderNodeTexNoise", "eschar warp")
    b.link(tex_uv, warp.inputs["Vector"])
    warp.inputs["Scale"].default_value = 3.0
    warp.inputs["Detail"].default_value = 2.0
    warped = b.node("ShaderNodeVectorMath", operation="MULTIPLY_ADD")
    b.link(warp.outputs["Color"], warped.inputs[0])
    warped.inputs[1].default_value = (0.35, 0.35, 0.35)
    b.link(tex_uv, warped.inputs[2])
    plate_node = b.node("ShaderNodeTexVoronoi", "eschar plates", feature="F1")
    b.link(warped.outputs["Vector"], plate_node.inputs["Vector"])
    plate_node.inputs["Scale"].default_value = 9.0
    plate_shade = b.node("ShaderNodeSeparateColor")
    b.link(plate_node.outputs["Color"], plate_shade.inputs[0])
    crack_node = b.node("ShaderNodeTexVoronoi", "eschar cracks", feature="DISTANCE_TO_EDGE")
    b.link(warped.outputs["Vector"], crack_node.inputs["Vector"])
    crack_node.inputs["Scale"].default_value = 9.0
    plates = crack_node.outputs["Distance"]
    # the leather's tone: the plates' blended shades, broken by the coarse and the fine noise
    jitter = b.math("SUBTRACT", char_noise, 0.5)
    tone = b.math("ADD", b.math("MULTIPLY", plate_shade.outputs[2], 0.45),
                  b.math("ADD", b.math("MULTIPLY", jitter, 1.6), 0.275))  # fmt: skip
    tone = b.math("ADD", tone, b.math("MULTIPLY", b.math("SUBTRACT", bed_noise, 0.5), 0.6))
    leather = b.mix(b.ramp(tone, 0.15, 0.85), (0.11, 0.058, 0.028, 1.0), (0.026, 0.023, 0.021, 1.0))
    # round the eschar, the partial-thickness zone (``p_zone``): a band of moist pink-red dermis
    # just inside the outline, of uneven width (0 to half the radius, by a coarse noise), where
    # the eschar, its char, fissures and waxy areas give way (peeling sheets over it, above)
    # (its width by the char's noise: each texture node costs render time, so they are shared)
    reach_in = b.math("ADD", m_in, b.math("MULTIPLY", b.math("SUBTRACT", char_noise, 0.5), 0.6))
    zone_f = b.math("MULTIPLY", b.ramp(reach_in, 1.0, 0.66), P["p_zone"], name="partial zone")
    keep = b.math("SUBTRACT", 1.0, zone_f)
    zone_col = b.mix(
        b.math("MULTIPLY", bed_noise, 0.6), (0.70, 0.26, 0.20, 1.0), (0.56, 0.15, 0.12, 1.0)
    )
    col = b.mix(zone_f, col, zone_col)
    col = b.mix(b.math("MULTIPLY", P["p_eschar"], keep), col, leather)
    # waxy areas: few, soft-edged, dull yellow-tan (coagulated dermis), not white specks
    waxy_noise = b.noise(tex_uv, 5.0, 2.0, "waxy noise")
    waxy_field = b.math("ADD", waxy_noise, b.math("MULTIPLY", jitter, 0.3))
    waxy_f = b.weight(waxy_field, 0.57, 0.69, b.math("MULTIPLY", P["p_waxy"], 0.85))
    waxy_f = b.math("MULTIPLY", waxy_f, keep)
    col = b.mix(waxy_f, col, (0.34, 0.27, 0.16, 1.0))  # (0.40, 0.33, 0.22: a grey patch lit)
    # the fissures: thin, dark, broken where the coarse noise is low
    crack = b.weight(plates, 0.045, 0.0, b.math("MULTIPLY", P["p_eschar"], keep))
    crack = b.math("MULTIPLY", crack, b.ramp(warp.outputs["Fac"], 0.35, 0.5), True, "fissures")
    col = b.mix(crack, col, (0.018, 0.010, 0.008, 1.0))
    # charred patches: soft-edged, from the coarse noise and the plates' shades
    char_field = b.math("ADD", b.math("MULTIPLY", plate_shade.outputs[0], 0.3),
                        b.math("ADD", b.math("MULTIPLY", jitter, 2.2), 0.35))  # fmt: skip
    char_f = b.weight(char_field, 0.5, 0.8, b.math("MULTIPLY", P["p_char"], keep))
    col = b.mix(char_f, col, P["p_char_col"])

    # age: granulation (beefy red, granular), scar (pale pink, from the skin colour, with fine
    # lines along the angle: ``p_scar_lines``)
    gran = b.voronoi(tex_uv, 120.0, "F1", "granules")
    gran_col = b.mix(b.ramp(gran, 0.0, 0.5), P["p_gran_col"], (0.25, 0.01, 0.02, 1.0))
    col = b.mix(P["p_gran"], col, gran_col)
    # per type (``SCARS``): a cut's thin pale line, an abrasion's faint patchy pigment, a deep
    # wound's pale depressed scar, a burn's mottled hypertrophic one
    scar_col = b.mix(b.math("MULTIPLY", P["p_scar_pale"], 0.5), skin_col, P["p_scar_col"])
    # mottled by a soft noise, not by the striae's bands (a regular hatching on every scar)
    scar_col = b.mix(b.math("MULTIPLY", peel_noise, 0.35), scar_col, skin_col)
    pig_noise = b.noise(tex_uv, 4.0, 3.0, "scar pigment")
    hyper = b.weight(pig_noise, 0.53, 0.64, P["p_scar_pig"])
    hypo = b.weight(pig_noise, 0.47, 0.36, P["p_scar_pig"])
    scar_col = b.mix(hyper, scar_col, (0.55, 0.42, 0.36, 1.0), "MULTIPLY")  # browner, darker
    scar_col = b.mix(b.math("MULTIPLY", hypo, 0.7), scar_col, (0.93, 0.86, 0.82, 1.0))  # paler
    # a hypertrophic burn scar: raised pink-red plaques and bands of irregular outline (a
    # coarse noise stretched along the angle; thin cords along a noise's mid-line read as worms
    # or veins), their surface uneven, redder where they stand highest
    plaque_noise = b.noise(b.scaled(tex_uv, 1.0, 1.8), 4.0, 3.0, "scar plaques")
    cord = b.ramp(plaque_noise, 0.42, 0.54)
    cord = b.math("MULTIPLY", cord, b.ramp(bed_noise, 0.2, 0.6, 0.6, 1.0), name="scar plaque")
    scar_col = b.mix(b.math("MULTIPLY", cord, P["p_scar_red"]), scar_col, (0.60, 0.18, 0.16, 1))
    scar_col = b.mix(b.math("MULTIPLY", stria, P["p_scar_lines"]), scar_col, (0.95, 0.8, 0.76, 1))
    scar_col = b.mix(P["p_scar_faint"], scar_col, skin_col)  # an abrasion's is faint
    col = b.mix(P["p_scar"], col, scar_col)

    # blood: pools in the bed (deeper = more), wet when fresh, crust when dry; a crust cover
    # (an abrasion's in strips along its striae)
    fill = b.math("MULTIPLY", depth, b.math("MULTIPLY", P["p_blood"], 0.7))
    pool = b.ramp(b.math("ADD", pool_noise, fill), 0.6, 0.7)
    pool = b.math("MULTIPLY", pool, b.math("MULTIPLY", P["p_blood"], 2.0), clamp=True)
    # the fat lobules' tops stand out of the pooled blood (the septa between them stay under it)
    pool = b.math(
        "MULTIPLY",
        pool,
        b.math("SUBTRACT", 1.0, b.math("MULTIPLY", b.ramp(lob_r, 0.9, 0.6), f_fat)),
    )
    blood_col = b.mix(P["p_dry"], P["p_blood_col"], P["p_crust_col"])
    col = b.mix(pool, col, blood_col)
    # a drying abrasion's bed between its crusts: serous, yellower and paler
    col = b.mix(b.math("MULTIPLY", P["p_strip"], 0.7), col, (0.72, 0.30, 0.20, 1.0))
    crust_lo = b.math("ADD", 0.25, b.math("MULTIPLY", P["p_patchy"], 0.12))  # patchier crusts
    crust_f = b.math(
        "MULTIPLY", b.ramp(pool_noise, crust_lo, b.math("ADD", crust_lo, 0.12)), P["p_crust"]
    )
    strip = b.math("MULTIPLY", b.ramp(striae.outputs["Fac"], 0.55, 0.8), P["p_strip"])
    crust_f = b.fmix(P["p_strip"], crust_f, b.math("MULTIPLY", strip, b.ramp(stroke, 0.3, 0.45)))
    crust_col = b.mix(b.math("MULTIPLY", char_noise, 0.6), P["p_crust_col"], (0.18, 0.07, 0.03, 1))
    col = b.mix(crust_f, col, crust_col)
    # flakes of dead epidermis peeling off a healing partial burn (``p_flake``)
    flake = b.weight(sheet_noise, 0.6, 0.7, P["p_flake"])
    col = b.mix(b.math("MULTIPLY", flake, 0.8), col, (0.70, 0.63, 0.54, 1.0))

    # patchy epidermis loss: islands of intact skin inside the outline (they show the skin,
    # reddened by the halo); more towards the margin
    islands = peel_noise
    toward_edge = b.ramp(m_in, 0.9, 0.55, 0.35, 1.0)
    island = b.math(
        "MULTIPLY", b.ramp(islands, 0.54, 0.6), b.math("MULTIPLY", P["p_island"], toward_edge)
    )
    m_open = b.math("MULTIPLY", m, b.math("SUBTRACT", 1.0, island, clamp=True), name="open cover")

    # the halo: the skin's own colour times the age's tint, falling off smoothly with the
    # distance from the outline (``shape.halo_weight`` per pixel: the plain outline grown by
    # the type's and age's width, its reach broken by noise, blotchy), 0 before the chart box's
    # edge, and kept by ``W_halo`` to the footprint (0 on its rim's vertices)
    halo_noise = b.noise(tex_uv, 5.0, 2.0, "halo noise")
    reach = b.lens(u, v, P["p_halo_len"], P["p_halo_wid"], P["p_taper"])
    reach = b.math("MULTIPLY", reach, b.math("ADD", 0.82, b.math("MULTIPLY", halo_noise, 0.36)))
    halo = b.ramp(reach, 1.0, P["p_halo_in"])
    r4 = b.math("ADD", b.math("POWER", u, 4.0), b.math("POWER", v, 4.0))
    lo, hi = shape.BOX_FADE
    halo = b.math("MULTIPLY", halo, b.ramp(r4, hi**4, lo**4))
    halo = b.math("MULTIPLY", halo, b.ramp(halo_raw, 0.0, 0.04))
    halo = b.math("MULTIPLY", halo, b.ramp(islands, 0.25, 0.75, 0.65, 1.0), clamp=True)
    # a full burn's hyperaemia: uneven, in blotches (``p_blotch``), not a uniform ring
    blotch = b.ramp(pool_noise, 0.32, 0.62)
    halo = b.math(
        "MULTIPLY",
        halo,
        b.math("SUBTRACT", 1.0, b.math("MULTIPLY", P["p_blotch"], b.math("SUBTRACT", 1.0, blotch))),
    )
    halo = b.math("MULTIPLY", halo, P["p_halo"], name="halo cover")
    halo_col = b.mix(1.0, skin_col, P["p_halo_tint"], "MULTIPLY")
    colour = b.mix(m_open, halo_col, col, name="wound colour")

    # optics: roughness (wet blood and moist bed smooth, crust and eschar rough, a scar
    # shiny), coat on wet blood and blisters, subsurface in the dermis and through blister
    # fluid, bump from the bed, striae, blisters and granules
    wet_pool = b.math("MULTIPLY", pool, b.math("SUBTRACT", 1.0, P["p_dry"]), clamp=True)
    # wet, but not mirror-like: at 0.06 the cut's walls and tips caught the key light as
    # white flecks; the shallow margin and a slit's tips (their skin-pink) less wet than its bed
    wet_bed = b.math("MULTIPLY", P["p_wet"], f_derm)
    wet_rough = b.math("MAXIMUM", b.math("MULTIPLY", P["p_rough"], 0.45), 0.25)
    rough = b.fmix(wet_bed, P["p_rough"], wet_rough)
    rough = b.fmix(wet_pool, rough, 0.25)
    rough = b.fmix(zone_f, rough, 0.65)  # the zone: moist, not wet (no blood, no coat)
    rough = b.fmix(crust_f, rough, 0.8)
    rough = b.fmix(blis_f, rough, 0.04)  # tense, glossy blister roofs
    rough = b.fmix(fat_f, rough, 0.26)  # glistening fat (its coat), not a mirror
    rough = b.fmix(P["p_scar"], rough, 0.38)  # a scar: a little smoother than skin, not wet
    rough = b.fmix(m_open, 0.5, rough)
    wet = b.math("MAXIMUM", wet_pool, b.math("MULTIPLY", wet_bed, 0.4))
    coat = b.math("MAXIMUM", b.math("MAXIMUM", wet, blis_f), b.math("MULTIPLY", fat_f, 0.7))
    coat = b.math("MULTIPLY", coat, m_open)
    sss = b.fmix(m_open, 0.15, b.math("MAXIMUM", P["p_sss"], b.math("MULTIPLY", blis_f, 0.4)))
    # a scar scatters as the skin round it (no wound-bed translucency to speckle at few samples)
    sss = b.fmix(b.math("MULTIPLY", P["p_scar"], m_open), sss, 0.15)
    # the bed's relief: broad undulations (a fine grain would glitter where the bed is wet)
    height = b.math("MULTIPLY", pool_noise, depth)
    # the eschar's plates: each raised by its own amount, split by the cracks
    plate_h = b.math("ADD", char_noise, b.math("MULTIPLY", plate_shade.outputs[2], 0.5))
    relief = b.math(
        "SUBTRACT", b.math("MULTIPLY", plate_h, b.math("MULTIPLY", P["p_eschar"], keep)), crack
    )
    relief = b.math("SUBTRACT", relief, b.math("MULTIPLY", stria_f, 0.8))
    relief = b.math("ADD", relief, b.math("MULTIPLY", ring, 0.6))
    height = b.math("ADD", height, relief)
    height = b.math(
        "SUBTRACT", height, b.math("MULTIPLY", stria, b.math("MULTIPLY", P["p_scar_lines"], 0.5))
    )
    # a scar's relief: an atrophic scar sunk below the skin (its soft margin the slope), a
    # hypertrophic one's raised cords
    scar_h = b.math("SUBTRACT", b.math("MULTIPLY", cord, P["p_scar_ridge"]),
                    b.math("MULTIPLY", m_open, P["p_scar_dip"]))  # fmt: skip
    height = b.math("ADD", height, b.math("MULTIPLY", scar_h, P["p_scar"]))
    bump = b.node("ShaderNodeBump", "bump")
    bump_amount = b.math("MAXIMUM", P["p_bump"], b.math("MULTIPLY", P["p_scar_lines"], 0.05))
    scar_bump = b.math(
        "MULTIPLY", P["p_scar"], b.math("MAXIMUM", P["p_scar_dip"], P["p_scar_ridge"])
    )
    bump_amount = b.math("MAXIMUM", bump_amount, b.math("MULTIPLY", scar_bump, 0.5))
    b.link(b.math("MULTIPLY", m_open, bump_amount), bump.inputs["Strength"])
    # the blisters: domes BLISTER_MM high (``set_unit`` sets the distance in scene units)
    domes = b.node("ShaderNodeBump", "blister domes")
    b.link(b.math("MULTIPLY", m_open, blis_on), domes.inputs["Strength"])
    b.link(dome, domes.inputs["Height"])
    b.link(bump.outputs["Normal"], domes.inputs["Normal"])
    b.link(height, bump.inputs["Height"])

    bsdf = b.node("ShaderNodeBsdfPrincipled", "bsdf")
    b.link(colour, bsdf.inputs["Base Color"])
    b.link(rough, bsdf.inputs["Roughness"])
    # a dry eschar is dull, char duller still: less specular (a charred patch stays black)
    spec = b.fmix(b.math("MULTIPLY", P["p_eschar"], m_open), 0.5, 0.3)
    b.link(
        b.fmix(b.math("MULTIPLY", char_f, m_open), spec, 0.08), bsdf.inputs["Specular IOR Level"]
    )
    b.link(coat, bsdf.inputs["Coat Weight"])
    bsdf.inputs["Coat Roughness"].default_value = 0.25
    b.link(sss, bsdf.inputs["Subsurface Weight"])
    bsdf.inputs["Subsurface Radius"].default_value = (1.0, 0.25, 0.12)
    bsdf.inputs["Subsurface Scale"].default_value = 0.001
    b.link(domes.outputs["Normal"], bsdf.inputs["Normal"])

    cover = b.math("MAXIMUM", m_open, halo)
    blend = b.node("ShaderNodeMixShader", "blend")
    b.link(cover, blend.inputs[0])
    b.link(under.outputs["Shader"], blend.inputs[1])
    b.link(bsdf.outputs["BSDF"], blend.inputs[2])
    out = b.node("NodeGroupOutput", "output")
    b.link(blend.outputs[0], out.inputs["Shader"])
    b.link(nt.nodes[COVER_NODE].outputs[0], out.inputs["Cover"])

    # an optional albedo image on the bed, through the wound's UV map
    albedo = b.node("ShaderNodeTexImage", "albedo")
    b.link(uv, albedo.inputs["Vector"])
    strength = b.value("albedo_strength")
    f_alb = b.math("MULTIPLY", b.math("MULTIPLY", f_derm, m_open), strength)
    final = b.mix(f_alb, colour, albedo.outputs["Color"])
    b.link(final, bsdf.inputs["Base Color"])
    # the colour it shows, over the one beneath by its cover: a wound layered above this one
    # takes it for its skin's (its halo reddens what it covers, not the skin under both)
    b.link(b.mix(cover, under.outputs["Color"], final), out.inputs["Color"])
    return nt


def update(
    mat,
    region: str,
    wound_type: str,
    image=None,
    *,
    age="fresh",
    skin_tone="material",
    seed=0,
):
    """Retune an existing wound material for new settings: sets node values, builds nothing."""
    nodes = look_tree(mat).nodes
    th = thresholds(region, wound_type)
    th["deeper"] = (th["dermis"][1], max(1.0, th["dermis"][1] + 0.1))
    for key, (lo, hi) in th.items():
        node = nodes.get(key)
        if node is not None:
            _set(node.inputs["From Min"], lo)
            _set(node.inputs["From Max"], hi)
    values = look(region, wound_type, age, skin_tone, seed)
    values["albedo_strength"] = 1.0 if image is not None else 0.0
    combo = COMBOS.index((wound_type if wound_type in TYPES else "laceration",
                          age if age in AGE_LOOK else "fresh"))  # fmt: skip
    _set(nodes["p_pack0"].outputs[0], (float(combo), values["p_tone_on"], values["p_seed"], 1.0))
    for key, value in values.items():
        if key in TABLED or key in ("p_tone_on", "p_seed"):
            continue
        node = nodes.get(key)
        if node is not None:
            _set(node.outputs[0], value)
    tex = nodes.get("albedo")
    if tex is not None and tex.image != image:
        tex.image = image


# Every (type, age) combination, in the tables' order: a type or age change sets one index.
COMBOS = [(t, a) for t in TYPES for a in AGE_LOOK]


def _tables() -> tuple[list[tuple[str, ...]], set[str]]:
    """The ``p_*`` values the type and age set, as the material's tables: the scalars four to
    a colour ramp, each colour that varies one to a ramp. A socket write makes Blender re-tag
    the whole tree (~0.8 ms on a big mesh), so a change of type or age writes one index
    (``p_pack0``) instead of a dozen values; the tables are built once, with the template."""
    looks = [look("cheek", t, a) for t, a in COMBOS]
    scalars = [k for k, v in looks[0].items()
               if not isinstance(v, tuple) and k not in ("p_tone_on", "p_seed")]  # fmt: skip
    colours = [k for k, v in looks[0].items()
               if isinstance(v, tuple) and any(lk[k] != v for lk in looks)]  # fmt: skip
    tables = [tuple(scalars[i : i + 4]) for i in range(0, len(scalars), 4)]
    return tables + [(k,) for k in colours], set(colours)


TABLES, TABLE_COLOURS = _tables()
TABLED = {k for keys in TABLES for k in keys}
if len(COMBOS) > 32:  # a colour ramp holds at most 32 elements
    raise ValueError(f"{len(COMBOS)} type and age combinations: at most 32 fit a table")


def value(mat, key: str):
    """The value ``p_*`` material ``mat`` holds now (a float, or an RGBA tuple)."""
    nodes = look_tree(mat).nodes
    pack = nodes["p_pack0"].outputs[0].default_value
    if key in ("p_tone_on", "p_seed"):
        return pack[1 if key == "p_tone_on" else 2]
    for i, keys in enumerate(TABLES):
        if key in keys:
            cr = nodes[f"p_table{i}"].color_ramp
            element = sorted(cr.elements, key=lambda e: e.position)[int(round(pack[0]))]
            return tuple(element.color) if key in TABLE_COLOURS else element.color[keys.index(key)]
    return tuple(nodes[key].outputs[0].default_value)


def _set(socket, value) -> None:
    """Set a socket's value only if it differs: each write makes Blender tag the whole tree
    for an update (and the render engines recompile it), so unchanged values are left alone."""
    old = socket.default_value
    if isinstance(value, tuple):
        if all(abs(a - b) < 1e-7 for a, b in zip(old, value, strict=True)):
            return
    elif abs(old - value) < 1e-7:
        return
    socket.default_value = value


def set_unit(mat, mm: float) -> None:
    """The lengths the look draws in millimetres (subsurface scale, blister height, fat lobules),
    for ``mm``: 1 mm in scene units."""
    nodes = look_tree(mat).nodes
    bsdf = nodes.get("bsdf")
    if bsdf is not None:
        _set(bsdf.inputs["Subsurface Scale"], mm)
    domes = nodes.get("blister domes")
    if domes is not None:
        _set(domes.inputs["Distance"], BLISTER_MM * mm)
    lobules = nodes.get("lobules")
    if lobules is not None and "lobule space" in nodes:  # (older materials draw them on W_UV)
        _set(lobules.inputs["Scale"], 1.0 / (LOBULE_MM * mm))


def remove(mat) -> None:
    """Remove material ``mat`` (no users left), its layer group and the original groups, once
    nothing else uses them (another wound's material may draw this one's layer beneath it)."""
    groups = [n.node_tree for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeGroup"]
    bpy.data.materials.remove(mat)
    for g in groups:
        if g is not None and g.users == 0:
            bpy.data.node_groups.remove(g)
