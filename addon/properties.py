"""Wound settings stored on the object: ``Object.wounds`` and ``Object.wounds_index``.

Changing any setting in the sidebar re-tags that wound from the cached topology and rewrites
its data at once (``wound.on_setting_changed``). The settings are saved with the .blend file,
so wounds stay live and editable after a reload.
"""

from __future__ import annotations

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from . import skin


def region_items():
    return [
        (
            k,
            label,
            f"{label}: epidermis {lay.epidermis} mm, dermis {lay.dermis} mm, "
            f"subcutis {lay.subcutis} mm",
        )
        for k, (label, lay) in skin.REGIONS.items()
    ]


def wound_type_items():
    return [(k, label, desc) for k, (label, desc, _) in skin.WOUND_TYPES.items()]


def shape_items():
    return [(k, label, desc) for k, (label, desc) in skin.SHAPES.items()]


# Enum items must stay referenced while registered (Blender keeps pointers into them).
REGION_ITEMS = region_items()
WOUND_TYPE_ITEMS = wound_type_items()
SHAPE_ITEMS = shape_items()


def _changed(self, context):
    from . import wound

    wound.on_setting_changed(self)


class WOUND_PG_settings(bpy.types.PropertyGroup):
    """One wound: its seed face and settings, plus what the last tag reported."""

    # ``name`` (inherited) is the wound's name: the prefix of everything it leaves on the mesh.
    face: IntProperty(
        name="Seed Face",
        description="Index of the face the wound grows from",
        min=0,
        update=_changed,
    )
    level: IntProperty(
        name="Level",
        description="How many levels (rings) the wound spreads over",
        default=3,
        min=1,
        max=200,
        soft_max=20,
        update=_changed,
    )
    region: EnumProperty(
        name="Region",
        items=REGION_ITEMS,
        default="cheek",
        update=_changed,
        description="Facial region: sets the skin layer thicknesses",
    )
    wound_type: EnumProperty(
        name="Type",
        items=WOUND_TYPE_ITEMS,
        default="laceration",
        update=_changed,
        description="Which skin layers the wound reaches at its centre",
    )
    shape: EnumProperty(name="Shape", items=SHAPE_ITEMS, default="square", update=_changed)
    aspect: FloatProperty(
        name="Aspect",
        description="Length / width (1 = square)",
        default=1.0,
        min=0.05,
        max=20.0,
        soft_min=0.2,
        soft_max=6.0,
        update=_changed,
    )
    angle: FloatProperty(
        name="Angle",
        description="Direction of the long side",
        default=0.0,
        subtype="ANGLE",
        update=_changed,
    )
    depth_scale: FloatProperty(
        name="Depth Scale",
        description="Multiplies the table's centre depth",
        default=1.0,
        min=0.0,
        soft_max=5.0,
        update=_changed,
    )
    albedo: PointerProperty(
        name="Albedo",
        type=bpy.types.Image,
        update=_changed,
        description="Optional wound image, mapped through the wound's UV map",
    )
    material: PointerProperty(name="Material", type=bpy.types.Material)
    saved_material: StringProperty(options={"HIDDEN"})  # faces' material indices before the wound
    levels_reached: IntProperty(name="Levels Reached", default=0)
    hit_boundary: BoolProperty(name="Hit Boundary", default=False)
    error: StringProperty(name="Error")


classes = (WOUND_PG_settings,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.wounds = CollectionProperty(type=WOUND_PG_settings, name="Wounds")
    bpy.types.Object.wounds_index = IntProperty(name="Active Wound", default=0)


def unregister():
    del bpy.types.Object.wounds_index
    del bpy.types.Object.wounds
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
