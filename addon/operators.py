"""Operators: Add Wound (Edit Mode, active face), Remove Wound, Apply Wound."""

from __future__ import annotations

import bmesh
import bpy
from bpy.props import IntProperty, StringProperty

from . import properties, wound
from . import settings as schema


def active_face_index(obj) -> int:
    """The face the user has picked on a mesh object, or -1.

    Edit Mode: the element clicked last (the selection history's active one, drawn white):
    a face, or after a click in vertex or edge select mode a face round the vertex or edge (a
    selected one if there is one, else the lowest-numbered visible one); without one, the
    active face if it is selected. A face left active by an earlier click but deselected
    since, or clicked before the vertex clicked last, is not what the user sees. Object Mode:
    the mesh's active face."""
    me = obj.data
    if obj.mode == "EDIT":
        bm = bmesh.from_edit_mesh(me)
        elem = bm.select_history.active
        if isinstance(elem, bmesh.types.BMFace) and elem.select and not elem.hide:
            return elem.index
        if isinstance(elem, (bmesh.types.BMVert, bmesh.types.BMEdge)) and elem.select:
            faces = [f for f in elem.link_faces if not f.hide]
            chosen = [f for f in faces if f.select] or faces
            if chosen:
                return min(f.index for f in chosen)
        face = bm.faces.active
        if face is not None and face.select and not face.hide:
            return face.index
        return -1
    idx = me.polygons.active
    return idx if 0 <= idx < len(me.polygons) else -1


class MESH_OT_add_wound(bpy.types.Operator):
    """Add a wound grown level by level from the active face"""

    bl_idname = "mesh.add_wound"
    bl_label = "Add Wound"
    bl_options = {"REGISTER", "UNDO"}

    face: IntProperty(
        name="Seed Face",
        description="Face the wound grows from (-1: the active face)",
        default=-1,
        min=-1,
        options={"SKIP_SAVE"},
    )
    wound_name: StringProperty(
        name="Wound",
        description="Name of the wound this operator made (redo replaces it)",
        options={"HIDDEN", "SKIP_SAVE"},
    )

    # level, region, wound_type, shape, aspect, angle, depth_scale, ...: added from the schema
    # below, without hard bounds, so that a script's out-of-range value reaches ``execute``
    # and is reported there instead of being clamped.

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or obj.type != "MESH":
            cls.poll_message_set("The active object is not a mesh")
            return False
        if context.mode != "EDIT_MESH":
            cls.poll_message_set("Enter Edit Mode and make a face active")
            return False
        return True

    def execute(self, context):
        obj = context.edit_object or context.active_object
        try:
            wound.check_object(obj)
            if self.face < 0:
                self.face = active_face_index(obj)
                if self.face < 0:
                    raise wound.WoundError(
                        "no active face: click a face in Face Select mode (or, in Vertex or "
                        "Edge Select mode, a vertex or edge with a face round it)"
                    )
            settings = {k: getattr(self, k) for k in schema.NAMES}
            if self.wound_name and self.wound_name in obj.wounds:
                # Adjust Last Operation after an undo that kept the wound's entry: update it
                entry = obj.wounds[self.wound_name]
                with wound.suspended():
                    old = wound.settings_of(entry)
                    entry.face = self.face
                    for k, v in settings.items():
                        setattr(entry, k, v)
                try:
                    wound.rebuild_wound(obj, entry.name, reseed=True)
                except wound.WoundError:
                    with wound.suspended():
                        for k in wound.SETTINGS:
                            setattr(entry, k, getattr(old, k))
                    raise
            else:
                self.wound_name = wound.add_wound(obj, self.face, **settings)
        except wound.WoundError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Added {self.wound_name}")
        return {"FINISHED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        for k in wound.SHOWN:
            layout.prop(self, k)


MESH_OT_add_wound.__annotations__.update(properties.setting_properties(hard=False))


class _WoundTarget:
    name: StringProperty(name="Wound", description="Wound to act on (empty: the active wound)")

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or obj.type != "MESH" or not len(obj.wounds):
            cls.poll_message_set("The active object has no wounds")
            return False
        return True

    def target(self, context):
        obj = context.active_object
        if self.name:
            return obj, self.name
        i = obj.wounds_index
        if not 0 <= i < len(obj.wounds):
            raise wound.WoundError("no active wound")
        return obj, obj.wounds[i].name


class MESH_OT_remove_wound(_WoundTarget, bpy.types.Operator):
    """Remove the wound and everything it created (groups, attribute, UV map, material, modifier)"""

    bl_idname = "mesh.remove_wound"
    bl_label = "Remove Wound"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            obj, name = self.target(context)
            wound.remove_wound(obj, name)
        except wound.WoundError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return {"FINISHED"}


class MESH_OT_apply_wound(_WoundTarget, bpy.types.Operator):
    """Bake the wound's displacement into the mesh; groups, UV map and material stay"""

    bl_idname = "mesh.apply_wound"
    bl_label = "Apply Wound"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            obj, name = self.target(context)
            wound.apply_wound(obj, name)
        except wound.WoundError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return {"FINISHED"}


classes = (MESH_OT_add_wound, MESH_OT_remove_wound, MESH_OT_apply_wound)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
