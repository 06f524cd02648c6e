"""The wound engine: what Add Wound, the sidebar, Remove, Apply and the batch all call.

A wound named ``W`` leaves on its object:
  vertex groups ``W_L0 .. W_Ln`` (the vertices of each level's faces), ``W_depth`` (depth
  fraction 0..1), the INT face attributes ``W_level`` (-1 outside), ``W_saved_material``
  (each covered face's material before the wound, -1 outside) and ``W_seed`` (the write's
  stamp on the seed face), the UV map ``W_UV``, the material ``W`` on the tagged faces (a new
  slot; faces outside keep theirs), the Displace modifier ``W`` (normal direction, group
  ``W_depth``, mid level 0, strength = -depth in scene units) and, right after it, the halo
  band's swelling: the vertex group and Displace modifier ``W_swell`` (strength + the age's
  swelling, ``SWELL_MM``). Its settings live in
  ``obj.wounds[W]`` (``properties.WOUND_PG_settings``). The face attributes move with their
  faces through any edit of the mesh, so the wound finds its faces, their materials and its
  seed again at their new indices.

Every public function validates everything and computes the tag before it writes anything, so
a ``WoundError`` leaves the mesh exactly as it was. Writes happen in Object Mode (vertex
groups cannot be written in Edit Mode and mesh arrays are stale there); a function called in
another mode leaves it and comes back.

``apply_wound`` bakes the displacement into the mesh and ends the wound's life as a live
wound: the modifiers are applied and the entry removed (with ``W_seed`` and
``W_saved_material``), while the vertex groups, ``W_level``, ``W_UV`` and the material stay as
plain data, so the baked wound keeps its look.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import re
from dataclasses import dataclass, replace

import bpy
import numpy as np

from . import material, mesh_bridge, shape, skin, vertex_data
from . import settings as schema

MAX_LEVEL = schema.MAX_LEVEL
MAX_UV_MAPS = 8  # Blender's limit per mesh
# What a wound's entry stores: its seed face and every setting of ``settings.SETTINGS``.
SETTINGS = ("face",) + schema.NAMES
# The same in the order the redo panel and the sidebar show them.
SHOWN = schema.NAMES + ("face",)


class WoundError(ValueError):
    """A wound could not be made or changed; the mesh is as it was before the call."""


# ---------------------------------------------------------------------------------------------
# Settings and checks


@dataclass(frozen=True)
class Settings:
    """A wound's seed face and the values of every setting in ``settings.SETTINGS``, checked
    (``Settings.of``): ``s.level``, ``s.region``, ... read them by name."""

    face: int
    values: dict  # setting name -> value as stored (radians for the angle)

    @classmethod
    def of(cls, face, values: dict) -> Settings:
        """Check ``values`` against the schema (defaults for those missing); ``WoundError``
        names an unknown setting, a wrong type or a value out of range."""
        try:
            return cls(face, schema.validate(values))
        except schema.SettingError as exc:
            raise WoundError(str(exc)) from None

    def __getattr__(self, name):
        values = self.__dict__.get("values")
        if values is not None and name in values:
            return values[name]
        raise AttributeError(name)

    def validate(self, num_faces: int | None) -> None:
        """Raise ``WoundError`` for a bad seed face; ``num_faces=None`` skips the check (the
        settings were checked when made)."""
        if num_faces is None:
            return
        if not isinstance(self.face, (int, np.integer)) or not 0 <= self.face < num_faces:
            raise WoundError(
                f"seed face {self.face} is out of range: the mesh has {num_faces} faces"
            )

    def depth_mm(self) -> float:
        """The bed's centre depth in mm at the wound's healing stage (``skin.wound_depth_mm``)."""
        return skin.wound_depth_mm(self.region, self.wound_type, self.depth_scale, self.age)


def settings_of(entry) -> Settings:
    return Settings.of(entry.face, {k: getattr(entry, k) for k in schema.NAMES})


def check_object(obj) -> None:
    """The object must be an editable mesh object of this file (not linked library data)."""
    if obj is None:
        raise WoundError("no active object")
    if obj.type != "MESH":
        raise WoundError(f"{obj.name!r} is a {obj.type.lower()} object, not a mesh")
    for idb in (obj, obj.data):
        if idb.library is not None or not getattr(idb, "is_editable", True):
            raise WoundError(
                f"{idb.name!r} is linked from "
                f"{idb.library.filepath if idb.library else 'a library'}"
                " and cannot be edited; make it local first"
            )


def _scale_length(obj) -> float:
    scene = obj.users_scene[0] if obj.users_scene else bpy.context.scene
    return float(scene.unit_settings.scale_length)


def depth_scene_units(obj, settings: Settings) -> float:
    """Centre depth in Blender units (1 unit = scene.unit_settings.scale_length metres), at the
    wound's healing stage (a scar is all but flush: ``skin.healed_depth_mm``)."""
    return skin.mm_to_scene_units(settings.depth_mm(), _scale_length(obj))


@contextlib.contextmanager
def object_mode(obj):
    """Run the body in Object Mode and return to the mode ``obj`` was in."""
    mode = obj.mode
    if mode == "OBJECT":
        yield
        return
    with bpy.context.temp_override(active_object=obj, object=obj, selected_objects=[obj]):
        bpy.ops.object.mode_set(mode="OBJECT")
    try:
        yield
    finally:
        with bpy.context.temp_override(active_object=obj, object=obj, selected_objects=[obj]):
            bpy.ops.object.mode_set(mode=mode)


_suspended = 0


@contextlib.contextmanager
def suspended():
    """Property writes inside this block do not re-tag (the engine sets them itself)."""
    global _suspended
    _suspended += 1
    try:
        yield
    finally:
        _suspended -= 1


def names(w: str, levels: int) -> dict[str, object]:
    return {
        "levels": [f"{w}_L{i}" for i in range(levels + 1)],
        "depth": f"{w}_depth",
        "mask": f"{w}_mask",
        "halo": f"{w}_halo",
        "bed": f"{w}_bed",
        "level_attr": f"{w}_level",
        "seed": f"{w}_seed",
        "saved": f"{w}_saved_material",
        "uv": f"{w}_UV",
        "material": w,
        "modifier": w,
        "swell": f"{w}_swell",  # the halo band's raise: vertex group and Displace modifier
    }


def _level_groups(obj, w: str) -> dict[int, object]:
    pat = re.compile(re.escape(w) + r"_L(\d+)$")
    out = {}
    for vg in obj.vertex_groups:
        m = pat.match(vg.name)
        if m:
            out[int(m.group(1))] = vg
    return out


def _name_taken(obj, name: str) -> bool:
    me = obj.data
    n = names(name, 0)
    return (
        name in obj.wounds
        or n["depth"] in obj.vertex_groups
        or n["swell"] in obj.vertex_groups
        or n["swell"] in obj.modifiers
        or bool(_level_groups(obj, name))
        or n["level_attr"] in me.attributes
        or n["seed"] in me.attributes
        or n["saved"] in me.attributes
        or n["mask"] in me.attributes
        or n["halo"] in me.attributes
        or n["bed"] in me.attributes
        or n["uv"] in me.attributes
        or name in obj.modifiers
        or name in bpy.data.materials
    )


def unique_name(obj, base: str = "Wound") -> str:
    """``base``, or ``base.001``, ``base.002`` ...: the first name nothing on ``obj`` uses."""
    base = re.sub(r"\.\d{3}$", "", base.strip()) or "Wound"
    if not _name_taken(obj, base):
        return base
    for i in range(1, 10000):
        cand = f"{base}.{i:03d}"
        if not _name_taken(obj, cand):
            return cand
    raise WoundError(f"no free wound name for {base!r}")


# ---------------------------------------------------------------------------------------------
# The plan: everything a wound writes, computed before anything is written


@dataclass
class Plan:
    md: mesh_bridge.MeshData
    levels_reached: int
    hit_boundary: bool
    faces: np.ndarray  # int64, all tagged faces
    face_level: np.ndarray  # int32 (F,), -1 outside
    level_vertices: list  # per level, sorted int64
    vertices: np.ndarray  # sorted int64, all wound vertices
    weights: np.ndarray  # float32, depth fraction of ``vertices``
    corners: np.ndarray  # int64 corners of the tagged faces
    corner_uv: np.ndarray  # float32 (len(corners), 2)
    depth: float  # scene units
    # ``md`` is known to equal the whole mesh; False: only what the tag read was checked
    exact: bool = True
    size: tuple[float, float] = (0.0, 0.0)  # length, width in mm (``size_mm``)
    mask: np.ndarray | None = None  # float32, inside the outline (``shape.outline``)
    halo: np.ndarray | None = None  # float32, the erythema / bruise round it
    settings: Settings | None = None  # what it was planned for
    # what the weights are drawn from (``look_weights``), per vertex of ``vertices``: its
    # level, its chart coordinates, whether it is on the rim; the tag and its ``step``
    vertex_levels: np.ndarray | None = None
    vertex_uv: np.ndarray | None = None
    rim: np.ndarray | None = None
    tag: object = None
    step: float | str | None = None
    swell: np.ndarray | None = None  # float32, the halo band's raise (``swell_weights``)


CHECK_ENV = "WOUND_SYNTHESIS_CHECK"


def checking_tags() -> bool:
    """Whether every tag is checked as it is made: the environment variable
    ``WOUND_SYNTHESIS_CHECK`` is ``1`` (or ``true``/``yes``/``on``). Read on every tag, so a
    test may set it with ``monkeypatch.setenv``. For debugging and the test suite: the check
    costs O(region) per tag."""
    return os.environ.get(CHECK_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def level_step(obj, s: Settings) -> float | str:
    """The tag's ``step``: ``s.level_size`` millimetres through the scene's unit scale, in scene
    units; for a level size of 0, ``"local"`` (the median edge length within two rings of the
    seed, so that one odd triangle does not set the wound's size)."""
    if not s.level_size > 0.0:
        return "local"
    return skin.mm_to_scene_units(float(s.level_size), _scale_length(obj))


_COS_SIN = (
    np.cos(np.radians(np.arange(0.0, 90.0, 0.5))),
    np.sin(np.radians(np.arange(0.0, 90.0, 0.5))),
)


def size_mm(md, rim: np.ndarray, seed: int, scale_length: float) -> tuple[float, float]:
    """The wound's length and width in millimetres: the sides of the smallest rectangle that
    holds its rim vertices ``rim`` projected on the seed face's plane (tried every half degree),
    longest first. A measure for the sidebar, not a geodesic one: on a curved region it reads a
    little short."""
    p = md.positions[rim].astype(np.float64)
    ring = md.positions[md.corner_vert[md.offsets[seed] : md.offsets[seed + 1]]].astype(np.float64)
    centre = ring.mean(axis=0)
    # Newell's normal: the sum of the fan's cross products, in one call
    n = np.cross(ring - centre, np.roll(ring, -1, axis=0) - centre).sum(axis=0)
    if len(p) < 3 or not np.linalg.norm(n) > 0.0:
        return 0.0, 0.0
    n /= np.linalg.norm(n)
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    d = p - centre
    x, y = (d @ u)[:, None], (d @ np.cross(n, u))[:, None]
    cos, sin = _COS_SIN
    along = x * cos + y * sin  # (rim, angles), by broadcasting: a (rim, 2) @ (2, angles)
    across = y * cos - x * sin  # product took 5x as long
    a = along.max(axis=0) - along.min(axis=0)
    b = across.max(axis=0) - across.min(axis=0)
    best = int(np.argmin(a * b))
    mm = 1000.0 * scale_length
    return float(max(a[best], b[best]) * mm), float(min(a[best], b[best]) * mm)


def _tag(md, s: Settings, step: float | str | None = None):
    """The one place the add-on and the batch make a tag (``plan`` calls it); ``step`` is
    ``level_step``'s. With ``checking_tags()``, the tag's invariant check runs right after; a
    broken invariant is a ``WoundError`` raised before anything is written.

    A tag depends on the topology and these arguments alone, and ``md`` (its topology) is never
    changed in place: the last few tags of each ``md`` are kept and handed out again, so a
    sidebar change that leaves the region as it is (age, skin tone, type, depth) tags nothing."""
    key = (int(s.face), int(s.level), s.shape, float(s.aspect), float(s.angle), step)
    key += (checking_tags(),)
    kept = md.tags
    if key in kept:
        mesh_bridge.count("tags_reused")
        return kept[key]
    try:
        tag = md.topology.tag(
            int(s.face),
            int(s.level),
            mode="robust",
            chart="exp",
            shape=s.shape,
            aspect=float(s.aspect),
            angle=float(s.angle),
            step=step,
        )
    except ValueError as exc:  # meshtag.MeshError is a ValueError
        raise WoundError(f"the tagging core rejected the wound: {exc}") from exc
    except RuntimeError as exc:  # an internal error (a Rust panic) surfaces as RuntimeError
        raise WoundError(f"the tagging core failed: {exc}") from exc
    if checking_tags():
        try:
            tag.check()
        except (RuntimeError, ValueError) as exc:  # a broken invariant is a RuntimeError
            raise WoundError(
                f"the tag of face {int(s.face)} failed its invariant check ({CHECK_ENV}=1): {exc}"
            ) from exc
    if len(kept) >= TAGS_KEPT:
        del kept[next(iter(kept))]  # the oldest
    kept[key] = tag
    return tag


TAGS_KEPT = 8  # tags kept per mesh topology (``_tag``)


def mesh_data(obj, cached: bool) -> tuple[mesh_bridge.MeshData, bool]:
    """``(md, exact)``: the (cached) topology of ``obj``'s mesh as it is now, in Object or
    Edit Mode. With ``cached``, in Edit Mode ``md`` may be a cached topology still to be
    spot-checked (``exact`` False, see ``plan``); otherwise ``exact`` is True."""
    me = obj.data
    try:
        if obj.mode != "EDIT":
            return mesh_bridge.topology(me), True
        if cached:
            return mesh_bridge.edit_topology_cached(obj)
        return mesh_bridge.edit_topology(obj), True
    except ImportError as exc:
        raise WoundError(f"the meshtag package is not installed: {exc}") from exc
    except ValueError as exc:
        raise WoundError(f"the tagging core rejected mesh {me.name!r}: {exc}") from exc


def plan(obj, s: Settings, also_faces: np.ndarray | None = None) -> Plan:
    """Validate ``s`` against ``obj``'s mesh and compute the wound. Writes nothing.

    In Edit Mode a cached topology that may be out of date is used if the edit mesh agrees
    with it on everything the tag read, and on ``also_faces`` (the faces the wound covered
    before, whose old members the write clears): a region-sized check instead of reading the
    whole edit mesh again (``mesh_bridge.spot_check``)."""
    md, exact = mesh_data(obj, cached=True)
    s.validate(md.num_faces)
    step = level_step(obj, s)
    tag = _tag(md, s, step)
    if not exact:
        fans, fan_sizes, faces, points = tag.support()
        if also_faces is not None:
            faces = np.union1d(faces, also_faces)
        if mesh_bridge.spot_check(obj, md, fans, fan_sizes, faces, points):
            mesh_bridge.count("spot_checked")
        else:
            mesh_bridge.count("spot_check_failed")
            md, exact = mesh_data(obj, cached=False)
            s.validate(md.num_faces)
            tag = _tag(md, s, step)
    L = int(tag.levels_reached)
    lo = np.asarray(tag.level_offsets, dtype=np.int64)
    faces = np.asarray(tag.faces, dtype=np.int64)
    face_level = np.full(md.num_faces, -1, dtype=np.int32)
    face_level[faces] = np.repeat(np.arange(L + 1, dtype=np.int32), np.diff(lo[: L + 2]))
    level_vertices = mesh_bridge.vertices_by_level(md, faces, face_level[faces], L + 1)

    tv = np.asarray(tag.vertices, dtype=np.int64)
    order = np.argsort(tv, kind="stable")
    vertices = tv[order]
    vlev = np.asarray(tag.vertex_levels, dtype=np.int64)[order]
    vuv = np.asarray(tag.vertex_uv, dtype=np.float32).reshape(-1, 2)[order]
    rim = np.isin(vertices, mesh_bridge.rim_vertices(md, faces), assume_unique=True)
    weights, mask, halo = look_weights(vlev, L, rim, vuv, s)

    corners = mesh_bridge.face_corners(md, faces)
    at = np.searchsorted(vertices, md.corner_vert[corners])
    corner_uv = vuv[at]
    return Plan(
        md,
        L,
        bool(tag.hit_boundary),
        faces,
        face_level,
        level_vertices,
        vertices,
        weights,
        corners,
        corner_uv,
        depth_scene_units(obj, s),
        exact,
        size_mm(md, vertices[rim], int(s.face), _scale_length(obj)),
        mask,
        halo,
        s,
        vlev,
        vuv,
        rim,
        tag,
        step,
        swell_weights(vlev, L, mask, halo),
    )


# The swelling of a fresh wound's halo band, in mm of raise where the halo is whole (a second
# Displace modifier, ``W_swell``, on the band outside the outline): facial oedema round a fresh
# wound stands proud of the skin (at 0.5 mm it did not show in a close-up render; at 1.25 mm and
# more the raised margin moved the halo's rendered fall-off, test_look's halo test, off);
# the ages not named here do not swell (the oedema is gone once the wound scabs).
SWELL_MM = {"fresh": 1.0, "clotted": 0.6}
SWELL_FROM = 0.4  # the halo weight below which the skin is not swollen


def swell_scene_units(obj, s: Settings) -> float:
    """The halo band's raise at wound ``s``'s age, in Blender units."""
    return skin.mm_to_scene_units(SWELL_MM.get(s.age, 0.0), _scale_length(obj))


def swell_weights(vlev, L: int, mask, halo) -> np.ndarray:
    """Per wound vertex, the raise fraction of the halo band outside the outline: the oedema
    ``smoothstep((h - SWELL_FROM) / (0.8 - SWELL_FROM)) (1 - 0.4 smoothstep((h - 0.8) / 0.2))
    (1 - mask)`` of the halo weight ``h`` (1 at the outline, falling off outward), so the skin
    is raised most a little outside the margin (at ``h`` 0.8; 0.6 of that at the margin) and
    falls off smoothly to 0 while the halo is still strong (a ridge ``4 h (1 - h)`` reached
    the halo's outer end, where the chart box cuts it, and raised a square plateau on a grid);
    0 inside the outline and on the outermost level (the footprint's rim stays where it is);
    in steps of 1/WEIGHT_STEPS like the depth."""
    h = np.asarray(halo, dtype=np.float64)
    band = shape.smoothstep((h - SWELL_FROM) / (0.8 - SWELL_FROM))
    band = band * (1.0 - 0.4 * shape.smoothstep((h - 0.8) / 0.2))  # the margin itself less
    band = band * (1.0 - np.asarray(mask, dtype=np.float64))
    band[np.asarray(vlev) >= L] = 0.0
    steps = skin.WEIGHT_STEPS
    return (np.round(np.clip(band, 0.0, 1.0) * steps) / steps).astype(np.float32)


def look_weights(vlev, L: int, rim, vuv, s: Settings):
    """``(depth, mask, halo)`` per wound vertex: the type's seeded, noise-broken outline and
    bed (``shape.outline``, seeded by the seed face), full depth on the seed's vertices inside
    the outline, 0 on the outermost level and the rim; the depth in steps of 1/WEIGHT_STEPS."""
    if L <= 0:
        zero = np.zeros(len(vlev), dtype=np.float32)
        return zero, zero.copy(), zero.copy()
    mask, depth, halo = shape.outline(vuv, s.wound_type, int(s.face), rim)
    # the seed face's vertices inside the outline are cut to full depth; one a slit narrower
    # than the faces passes by keeps the outline's depth (cut down, it folded the skin beside
    # the slit into a dark tick)
    seed = (vlev == 0) & (mask > 0.0)
    depth[seed] = mask[seed] = halo[seed] = 1.0
    outer = vlev >= L
    rim = np.zeros(len(vlev), bool) if rim is None else np.asarray(rim, dtype=bool)
    depth[outer | rim] = mask[outer | rim] = 0.0
    halo[rim] = 0.0  # the halo falls off from the outline (``shape.halo_weight``)
    steps = skin.WEIGHT_STEPS
    return (np.round(depth * steps) / steps).astype(np.float32), mask, halo


# ---------------------------------------------------------------------------------------------
# What must survive edits is kept on the mesh, in face attributes that move with their faces
# (deleting, subdividing, dissolving or merging renumbers faces; an attribute follows them):
#   ``W_level``           the face's level, -1 outside: which faces the wound covers
#   ``W_saved_material``  the material index the face showed before the wound claimed it,
#                         -1 outside: what it gets back when the wound shrinks or goes
#   ``W_seed``            the wound's stamp on its seed face, 0 elsewhere
# Each write stamps the seed anew and records the settings it wrote under that stamp in the
# entry's history, so the entry can be set back to what the mesh shows after an Edit Mode undo,
# which restores the mesh but not the object's wound list (``reconcile``).

HISTORY = 64  # stamps remembered per wound


class SeedLost(WoundError):
    """The seed face cannot be found on the mesh any more (deleted, or split by an edit)."""


def check_single_user(obj) -> None:
    """A wound lives on one object: refuse a mesh that several objects share (linked
    duplicates), whose other objects' wound lists would go stale."""
    me = obj.data
    if me.users <= 1:
        return
    users = sorted(o.name for o in bpy.data.objects if o.data == me)
    if len(users) > 1:
        raise WoundError(
            f"mesh {me.name!r} is shared by {len(users)} objects ({', '.join(users)}); "
            "wounds live on one object: make the mesh single-user first "
            "(Object > Relations > Make Single User)"
        )


def _seed_error(w: str, marked: int) -> SeedLost:
    if marked == 0:
        return SeedLost(
            f"wound {w!r} lost its seed face (deleted, or merged away by an edit): set its "
            "Seed Face to grow it from another face, or remove it"
        )
    return SeedLost(
        f"wound {w!r}: its seed face was split into {marked} faces by an edit: set its Seed "
        "Face to the one to grow from, or remove it"
    )


def find_seed(obj, entry) -> int:
    """The index of wound ``entry``'s seed face on the mesh as it is now (Object Mode): the one
    face carrying its stamp. ``SeedLost`` if there is none or more than one."""
    me = obj.data
    mark = mesh_bridge.read_face_int(me, f"{entry.name}_seed")
    if mark is None:  # a wound made before seeds were marked: its stored index
        Settings(entry.face, {}).validate(len(me.polygons))
        return int(entry.face)
    marked = np.flatnonzero(mark)
    if len(marked) != 1:
        raise _seed_error(entry.name, len(marked))
    return int(marked[0])


def _history(entry) -> dict:
    """stamp (str) -> state recorded by the write that left it, the most recent last; "top":
    the highest stamp ever given."""
    return json.loads(entry.history) if entry.history else {"top": entry.stamp}


def _state(s: Settings, p: Plan) -> dict:
    """What a write records under its stamp."""
    return {
        "face": int(s.face),
        **s.values,
        "levels_reached": p.levels_reached,
        "hit_boundary": p.hit_boundary,
        "size_mm": [round(p.size[0], 3), round(p.size[1], 3)],
    }


# Every state written in this Blender session, per (mesh session_uid, wound name): stamp -> state,
# and the wound's material and image by name. An undo or redo may restore the object's wound
# list to an older state than the one its mesh shows (or not at all: an Edit Mode undo
# restores the mesh alone), so the entry's own history may lack the stamp on the mesh, or the
# entry may be gone while the mesh shows the wound live again (an undone Apply or Remove).
# Undo lives as long as the session, so a session-wide record is enough; never rolled back.
_WRITTEN: dict[tuple[int, str], dict] = {}
WRITTEN_MAX = 512  # states kept per wound (Blender keeps 32 undo steps by default)


def _written(obj, w: str) -> dict:
    """``{"states": {stamp: state}, "top": highest stamp, "material": name, "albedo": name}``
    of wound ``w`` on ``obj``'s mesh in this Blender session (empty if none)."""
    return _WRITTEN.get((obj.data.session_uid, w), {})


def _remember_place(obj, w: str) -> None:
    """Before Apply or Remove takes wound ``w``'s entry and modifier: where they were, for an
    undo that brings them back."""
    written = _WRITTEN.get((obj.data.session_uid, w))
    if written is not None:
        written["index"] = obj.wounds.find(w)
        written["modifier_index"] = obj.modifiers.find(w)


def forget_written() -> None:
    """A file was loaded: its undo history is gone, so is what it may ask back (and the
    materials ``_new_material`` may copy)."""
    _WRITTEN.clear()
    _MADE.clear()


def _stamp_for(entry, state: dict) -> int:
    """The stamp of a write leaving ``state``: that of an earlier write that left the same (so
    rewriting a wound unchanged changes nothing), else a new one, never given before in the
    entry's history or in this Blender session (an undo may have rolled the entry back)."""
    history = _history(entry)
    for key, old in history.items():
        if key != "top" and old == state:
            return int(key)
    written = _written(entry.id_data, entry.name)
    for key, old in written.get("states", {}).items():
        if old == state:
            return key
    return max(int(history["top"]), written.get("top", 0)) + 1


def _record(entry, stamp: int, state: dict) -> None:
    history = _history(entry)
    history.pop(str(stamp), None)
    history[str(stamp)] = state  # the most recent last
    history["top"] = max(int(history["top"]), stamp)
    while len(history) > HISTORY + 1:
        del history[next(k for k in history if k != "top")]
    entry.history = json.dumps(history, separators=(",", ":"))
    entry.stamp = stamp
    obj = entry.id_data
    written = _WRITTEN.setdefault((obj.data.session_uid, entry.name), {"states": {}, "top": 0})
    states = written["states"]
    states.pop(stamp, None)
    states[stamp] = dict(state)  # the most recent last
    written["top"] = max(written["top"], stamp)
    while len(states) > WRITTEN_MAX:  # more than any undo history reaches back
        del states[next(iter(states))]
    written["material"] = entry.material.name if entry.material is not None else None
    written["albedo"] = entry.albedo.name if entry.albedo is not None else None


def _decode(text: str) -> tuple[np.ndarray, np.ndarray]:
    """The material indices of files made before ``W_saved_material``: (faces, materials)."""
    if not text:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int32)
    arr = np.frombuffer(base64.b64decode(text), dtype=np.int32).reshape(2, -1)
    return arr[0].astype(np.int64), arr[1].copy()


def _migrate(obj) -> None:
    """Object Mode: give wounds of older files their ``W_saved_material`` attribute."""
    me = obj.data
    for entry in obj.wounds:
        if not entry.saved_material:
            continue
        n = names(entry.name, 0)
        level = mesh_bridge.read_face_int(me, n["level_attr"])
        if n["saved"] not in me.attributes and level is not None:
            saved = np.full(len(level), -1, dtype=np.int32)
            saved[level >= 0] = 0
            faces, mats = _decode(entry.saved_material)
            ok = (faces < len(level)) & (level[np.minimum(faces, len(level) - 1)] >= 0)
            saved[faces[ok]] = mats[ok]
            mesh_bridge.write_face_int(me, n["saved"], saved)
        with suspended():
            entry.saved_material = ""


def _release(obj, writer, entry, slot: int, leaving, cur, saved) -> np.ndarray:
    """Material indices for faces ``leaving`` wound ``entry`` (showing ``cur`` now, ``saved``
    their ``W_saved_material``): what they showed before it claimed them. A face another wound
    has claimed since keeps that wound's material, and that wound learns the older material."""
    back = np.where(saved < 0, 0, saved).astype(np.int32)
    mine = cur == slot
    new = np.where(mine, back, cur).astype(np.int32)
    if mine.all():
        return new
    others, others_back = leaving[~mine], back[~mine]
    for other in obj.wounds:
        if other.name == entry.name:
            continue
        name = names(other.name, 0)["saved"]
        ov = writer.face_ints(name, others)
        if ov is None:
            continue
        hit = ov == slot
        if hit.any():
            writer.set_face_ints(name, others[hit], others_back[hit])
    return new


# The mesh's custom property set when a wound added an empty slot 0 to a mesh without
# materials (so the faces outside keep Blender's default surface); the last Remove takes it out.
EMPTY_SLOT = "WS_empty_slot"  # (no package name in the sources: test_addon_packaging)


def _stack(obj, mat, faces, saved, read) -> tuple[dict, list] | None:
    """What wound material ``mat`` wraps on ``faces``, which showed the slots ``saved`` before
    it (-1: slot 0): ``(originals, layers)`` for ``material.set_originals``. A face showing
    another wound's material is followed down through that wound's ``W_saved_material``
    (``read(name, faces)``: its values there, None if it has none) to the material beneath,
    and that wound becomes a layer, the deepest first; the originals are the materials at the
    bottom, slot index -> material (None: an empty slot or none yet). None: ``saved`` None."""
    if saved is None:
        return None
    me = obj.data
    saved_of = {}
    for other in obj.wounds:
        m = other.material
        if m is not None and m != mat and material.layer(m) is not None:
            saved_of[m.name] = names(other.name, 0)["saved"]
    originals, layers, placed = {}, [], set()

    def visit(faces, saved, path):
        slots = np.where(np.asarray(saved) < 0, 0, saved)
        for slot in np.unique(slots).tolist():
            m = me.materials[slot] if 0 <= slot < len(me.materials) else None
            attr = saved_of.get(m.name) if m is not None else None
            if attr is None or m.name in path:  # a material of the mesh's own (or a cycle)
                if m != mat:
                    originals[int(slot)] = m
                continue
            at = faces[slots == slot]
            beneath = read(attr, at)
            visit(at, beneath if beneath is not None else np.full(len(at), -1), path | {m.name})
            if m.name not in placed:
                placed.add(m.name)
                layers.append((m, int(slot), attr))

    visit(np.asarray(faces), saved, frozenset())
    if not originals:
        originals[0] = me.materials[0] if len(me.materials) else None
    return originals, layers


def _set_originals(obj, mat, saved_attr: str, faces, saved, read) -> None:
    """Make wound material ``mat`` wrap what ``faces`` showed before it (``_stack``)."""
    stack = _stack(obj, mat, faces, saved, read)
    if stack is not None:
        material.set_originals(mat, saved_attr, *stack)


# The wound materials made since the file was loaded: material name -> (its wound's name,
# the material's ``session_uid``, its layer group's node and link counts as the add-on left
# them). A new wound's material is a copy of one of them whose layer still has those nodes
# and links, wrapping the same originals if one does (``Material.copy`` copies the material's
# own tree; the layer group is copied too, the original groups and the layers beneath are
# shared, and ``material.remove`` drops a group with its last user), retuned with
# ``material.update``: 11 ms on the hard head (load 4-5) against 30-35 for a copy of the
# template, its originals built and every value set.
_MADE: dict[str, tuple[str, int, int, int]] = {}
MADE_MAX = 16


def _material_source(stack: tuple[dict, list] | None):
    """``(material, wound name)``: a wound material made in this session, as it was made
    (its layer's node and link counts), to copy; one wrapping ``stack`` (``_stack``) if there
    is one."""
    key = material.originals_key(*stack) if stack is not None else None
    found = None
    for name, (w, uid, nodes, links) in reversed(list(_MADE.items())):
        mat = bpy.data.materials.get(name)
        if mat is None or mat.session_uid != uid or mat.library is not None:
            continue
        tree = material.layer(mat)
        if tree is None:
            continue
        if len(tree.nodes) != nodes or len(tree.links) != links:
            continue  # edited since: its tree is not the add-on's
        if mat.get("wound_look_version") != material.VERSION:
            continue
        if key is None or mat.get(material.ORIGINALS) == key:
            return mat, w
        found = found or (mat, w)
    return found


def _made(w: str, mat) -> None:
    tree = material.layer(mat)
    _MADE[mat.name] = (w, mat.session_uid, len(tree.nodes), len(tree.links))


def _new_material(w: str, n: dict, s: Settings, image, stack: tuple[dict, list] | None):
    """Wound ``w``'s new material ``w`` for settings ``s``: a copy of a material made before
    (``_MADE``), one wrapping ``stack`` (``_stack``) if there is one, with its attribute and
    UV map names turned into ``w``'s, else ``material.build`` wrapping ``stack`` (None: none
    yet); ``_write`` then makes it wrap what its faces showed (``_set_originals``)."""
    found = _material_source(stack)
    originals, layers = stack if stack is not None else (None, ())
    if found is None:
        mat = material.build(
            w, n["depth"], n["uv"], s.region, s.wound_type, image,
            mask_group=n["mask"], halo_group=n["halo"], saved_attr=n["saved"], bed=n["bed"],
            age=s.age, skin_tone=s.skin_tone, seed=int(s.face), originals=originals,
            layers=layers,
        )  # fmt: skip
    else:
        src, src_w = found
        mat = src.copy()
        mat.name = w
        mat.use_fake_user = False
        group = material.layer(src).copy()
        group.name = material.LAYER_PREFIX + w
        mat.node_tree.nodes[material.LAYER].node_tree = group
        theirs, mine = names(src_w, 0), names(w, 0)
        rename = {theirs[k]: mine[k] for k in mine if isinstance(mine[k], str)}
        for node in (*mat.node_tree.nodes, *group.nodes):
            for prop in ("attribute_name", "uv_map"):
                value = getattr(node, prop, None)
                if value in rename:
                    setattr(node, prop, rename[value])
        material.update(
            mat, s.region, s.wound_type, image, age=s.age, skin_tone=s.skin_tone,
            seed=int(s.face),
        )  # fmt: skip
        # its originals: ``_write`` sets them from the faces' ``W_saved_material`` (a no-op
        # where the copied material already wraps them)
    _made(w, mat)
    while len(_MADE) > MADE_MAX:
        del _MADE[next(iter(_MADE))]
    return mat


def _slot_of(me, mat) -> int:
    for i, m in enumerate(me.materials):
        if m is not None and m == mat:
            return i
    return -1


def made_levels(obj, entry) -> int:
    """The highest level group wound ``entry`` made (-1: none yet); groups named like higher
    levels are not the wound's."""
    written = entry.stamp or entry.history or f"{entry.name}_level" in obj.data.attributes
    return int(entry.levels_reached) if written else -1


def _check_groups(obj, w: str, made: int, levels: int) -> None:
    """Refuse to take over vertex groups the wound did not make."""
    foreign = [f"{w}_L{k}" for k in range(made + 1, levels + 1) if f"{w}_L{k}" in obj.vertex_groups]
    if foreign:
        many = len(foreign) > 1
        raise WoundError(
            f"vertex group{'s' if many else ''} {', '.join(map(repr, foreign))} already "
            f"exist{'' if many else 's'} and {'are' if many else 'is'} not wound {w!r}'s: "
            f"rename {'them' if many else 'it'} to let the wound grow to level {levels}"
        )


# ---------------------------------------------------------------------------------------------
# Writing


@dataclass
class Last:
    """What the last write of a wound left, for the Edit Mode writer (which cannot read
    attributes in bulk): valid while the topology is ``md``."""

    faces: np.ndarray
    levels: np.ndarray
    md: object
    seed: int
    plan: Plan | None = None  # the plan it wrote (valid while the topology is ``md``)
    stamp: int = 0  # the stamp it left on ``seed``
    albedo: object = None  # the albedo image it gave the material


# Last written state per (mesh, wound). Cleared on undo/redo/load (the BMesh may then hold
# another state): the writer then leaves Edit Mode and reads the mesh instead.
_LAST: dict[tuple[int, str], Last] = {}


def forget_state() -> None:
    _LAST.clear()


@dataclass
class Prev:
    """What a wound covered before a write, in the mesh's current face indices."""

    faces: np.ndarray  # int64
    levels: np.ndarray  # int64
    exact: bool  # the groups hold exactly these faces' vertices (no topology edit since)
    seed: int | None  # the face carrying the stamp, if known (Edit Mode)
    # the plan the mesh shows (the last write's, on this topology, over these faces): its
    # per-level vertices and weights stand for reading them back, and a write sets only
    # the weights and values that differ from it
    plan: Plan | None = None


def _new_prev() -> Prev:
    empty = np.empty(0, dtype=np.int64)
    return Prev(empty, empty, True, None)


def _same_connectivity(a, b) -> bool:
    return a is b or (
        a is not None
        and a.num_vertices == b.num_vertices
        and np.array_equal(a.offsets, b.offsets)
        and np.array_equal(a.corner_vert, b.corner_vert)
    )


def _previous(obj, w: str, md) -> Prev:
    """Object Mode: the faces wound ``w`` covers, from its ``W_level`` (which moved with the
    faces through any edit)."""
    prev = mesh_bridge.read_face_int(obj.data, f"{w}_level")
    if prev is None or len(prev) != md.num_faces:
        return Prev(np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), False, None)
    faces = np.flatnonzero(prev >= 0)
    last = _LAST.get((obj.data.session_uid, w))
    exact = last is not None and _same_connectivity(last.md, md)
    shown = None
    if exact and last.plan is not None and last.md is md:
        shown = last.plan if np.array_equal(last.plan.face_level, prev) else None
    return Prev(faces, prev[faces].astype(np.int64), exact, None, shown)


def _write(obj, w: str, p: Plan, s: Settings, entry, image=None, prev: Prev | None = None):
    """Make everything wound ``w`` leaves match plan ``p``, creating what is missing.

    Object Mode: bulk writes on the mesh. Edit Mode: region-sized writes on the edit BMesh
    (``prev`` must then be exact). ``prev``: what the wound covered before (None: a new wound).
    Everything that can refuse has been checked before the first change.
    """
    me = obj.data
    md = p.md
    edit = obj.mode == "EDIT"
    prev = prev or _new_prev()
    made = made_levels(obj, entry)
    _check_groups(obj, w, made, p.levels_reached)
    # only a topology known to equal the whole edit mesh is trusted afterwards
    writer = (
        mesh_bridge.EditMeshWriter(obj, md if p.exact else None)
        if edit
        else mesh_bridge.MeshWriter(obj)
    )
    n = names(w, p.levels_reached)
    writer.ensure_face_layers({n["level_attr"]: -1, n["saved"]: -1, n["seed"]: 0})
    prev_faces, prev_levels = prev.faces, prev.levels
    # the plan the mesh shows, on this topology: what the wound holds now, without reading it
    shown = prev.plan if prev.plan is not None and prev.plan.md is md else None

    def old_vertices(mask):
        if shown is not None:
            return shown.vertices
        return mesh_bridge.vertices_of_faces(md, prev_faces[mask])

    old_by_level = None  # the old members of each level group, read once when first needed

    # a group whose members may have moved with an edit: clear it whole
    everything = None if prev.exact else np.arange(md.num_vertices, dtype=np.int64)

    # vertex groups, one per level; only groups the wound made are removed
    for lvl, new in enumerate(p.level_vertices):
        vg = obj.vertex_groups.get(n["levels"][lvl]) if lvl <= made else None
        if vg is None:
            vg = obj.vertex_groups.new(name=n["levels"][lvl])
            old = np.empty(0, dtype=np.int64)
        elif everything is not None:
            old = everything
        else:
            if old_by_level is None:
                if shown is not None and len(shown.level_vertices) == made + 1:
                    old_by_level = shown.level_vertices
                else:
                    old_by_level = mesh_bridge.vertices_by_level(
                        md, prev_faces, prev_levels, made + 1
                    )
            old = old_by_level[lvl]
        writer.set_group(vg, old, new)
    for lvl in range(p.levels_reached + 1, made + 1):  # levels the wound no longer reaches
        vg = obj.vertex_groups.get(f"{w}_L{lvl}")
        if vg is not None:
            obj.vertex_groups.remove(vg)

    # depth weights
    for key, weights, before in (
        (n["depth"], p.weights, None if shown is None else shown.weights),
        (n["swell"], p.swell, None if shown is None else shown.swell),
    ):
        if weights is None:
            continue
        vg = obj.vertex_groups.get(key)
        if vg is None:
            vg = obj.vertex_groups.new(name=key)
            writer.set_group(vg, np.empty(0, dtype=np.int64), p.vertices, weights)
        elif before is not None:  # only the weights that differ
            gone, differs = _changes(shown.vertices, before, p.vertices, weights)
            writer.set_group(vg, gone, p.vertices[differs], weights[differs])
        else:
            old = everything if everything is not None else old_vertices(slice(None))
            writer.set_group(vg, old, p.vertices, weights)
    looked = []

    def old_look():
        if not looked:
            whole = everything is not None and not edit
            looked.append(
                np.arange(md.num_vertices, dtype=np.int64) if whole else old_vertices(slice(None))
            )
        return looked[0]

    _set_look_values(writer, n, p, shown, old_look)

    # level attribute, seed stamp and UV map
    levels = p.face_level[p.faces]
    writer.set_face_levels(
        n["level_attr"], p.face_level, prev_faces, p.faces, levels,
        None if shown is None else shown.face_level,
    )  # fmt: skip
    state = _state(s, p)
    stamp = _stamp_for(entry, state)
    writer.set_seed(n["seed"], prev.seed, int(s.face), stamp)
    if n["uv"] not in me.uv_layers:
        active, active_render = me.uv_layers.active_index, None
        for i, layer in enumerate(me.uv_layers):
            if layer.active_render:
                active_render = i
        # a UV map is a FLOAT2 corner attribute: made as one, in Edit Mode the edit BMesh
        # gains that one loop layer (``uv_layers.new`` also adds the pin layer and Blender's
        # UV selection layers, each reallocating every corner: 3-5x the time at 124k faces)
        me.attributes.new(n["uv"], "FLOAT2", "CORNER")
        if active >= 0:
            me.uv_layers.active_index = active
        if active_render is not None:
            me.uv_layers[active_render].active_render = True
    writer.set_uv(n["uv"], md, prev_faces, p.faces, p.corners, p.corner_uv)

    # material: one slot, on the tagged faces; each face remembers what it showed before
    mat = entry.material if entry.material is not None else bpy.data.materials.get(w)
    if mat is None:
        # what it will wrap: for a new wound the materials its faces show now (a wound
        # rebuilt without its material learns them from ``W_saved_material`` below)
        stack = None
        if not len(prev_faces):
            stack = _stack(obj, None, p.faces, writer.get_material(p.faces), writer.face_ints)
        mat = _new_material(w, n, s, image, stack)
    else:
        material.update(
            mat, s.region, s.wound_type, image, age=s.age, skin_tone=s.skin_tone,
            seed=int(s.face),
        )  # fmt: skip
    material.set_unit(mat, skin.mm_to_scene_units(1.0, _scale_length(obj)))
    entry.material = mat
    slot = _slot_of(me, mat)
    if slot < 0:
        if len(me.materials) == 0:
            # keep slot 0 empty (Blender's default surface) for the faces outside the wound
            me.materials.append(None)
            me[EMPTY_SLOT] = True
        me.materials.append(mat)
        slot = len(me.materials) - 1
    new_faces = np.sort(p.faces)
    old_faces = np.unique(prev_faces)
    leaving = mesh_bridge.not_in(old_faces, new_faces)
    entering = mesh_bridge.not_in(new_faces, old_faces)
    cur_leaving = writer.get_material(leaving)
    cur_entering = writer.get_material(entering)
    saved_leaving = writer.face_ints(n["saved"], leaving)
    if saved_leaving is None:  # a new wound, or one from before W_saved_material
        saved_leaving = np.full(len(leaving), -1, dtype=np.int32)
    back = _release(obj, writer, entry, slot, leaving, cur_leaving, saved_leaving)
    change = np.concatenate((leaving, entering))
    writer.set_face_ints(
        n["saved"], change, np.concatenate((np.full(len(leaving), -1, np.int32), cur_entering))
    )
    # faces that stay keep whichever wound claimed them last
    values = np.concatenate((back, np.full(len(entering), slot, dtype=np.int32)))
    differs = values != np.concatenate((cur_leaving, cur_entering))
    writer.set_material(change[differs], values[differs])
    # the wound material wraps the materials its faces showed before it
    _set_originals(obj, mat, n["saved"], p.faces, writer.face_ints(n["saved"], p.faces),
                   writer.face_ints)  # fmt: skip
    if mat.name in _MADE:  # as the add-on left it
        _made(w, mat)

    _displace(obj, w, p.depth)  # the displacement, live
    _swell(obj, w, swell_scene_units(obj, s))

    entry.face = int(s.face)
    entry.levels_reached = p.levels_reached
    entry.hit_boundary = p.hit_boundary
    entry.size_mm = state["size_mm"]
    entry.error = ""
    _record(entry, stamp, state)
    writer.finish()
    _LAST[(me.session_uid, w)] = Last(
        p.faces.copy(), levels.astype(np.int64), md, int(s.face), p, stamp, image
    )


def _changes(old_v, old_x, new_v, new_x) -> tuple[np.ndarray, np.ndarray]:
    """``(gone, differs)``: the vertices of sorted ``old_v`` not in sorted ``new_v``, and per
    vertex of ``new_v`` whether its value ``new_x`` is new or differs from its ``old_x``."""
    gone = mesh_bridge.not_in(old_v, new_v)
    if len(old_v) == 0:
        return gone, np.ones(len(new_v), dtype=bool)
    at = np.minimum(np.searchsorted(old_v, new_v), len(old_v) - 1)
    return gone, (old_v[at] != new_v) | (np.asarray(old_x)[at] != np.asarray(new_x))


def _set_look_values(writer, n, p: Plan, shown: Plan | None, old_look) -> None:
    """The FLOAT point attributes ``W_mask``, ``W_halo`` and ``W_bed`` of plan ``p``: with
    ``shown`` (the plan the mesh shows) only the values that differ from it; otherwise
    ``old_look()`` gives the vertices the wound held (cleared where it no longer is)."""
    for key, values, before in (
        (n["mask"], p.mask, None if shown is None else shown.mask),
        (n["halo"], p.halo, None if shown is None else shown.halo),
        (n["bed"], p.weights, None if shown is None else shown.weights),
    ):
        if values is None:
            continue
        if before is not None and vertex_data.has_point_floats(writer, key):
            gone, differs = _changes(shown.vertices, before, p.vertices, values)
            vertex_data.set_point_floats(writer, key, gone, p.vertices[differs], values[differs])
            continue
        vertex_data.set_point_floats(writer, key, old_look(), p.vertices, values)


def _swell(obj, w: str, height: float):
    """Wound ``w``'s swelling modifier ``W_swell``, made if missing (right after the wound's
    own Displace): along the normal by ``height`` scene units times the ``W_swell`` group."""
    name = names(w, 0)["swell"]
    return _normal_displace(obj, name, name, height, after=w)


def _displace(obj, w: str, depth: float):
    """Wound ``w``'s Displace modifier, made if missing: along the normal by ``depth`` scene
    units times ``W_depth``."""
    n = names(w, 0)
    return _normal_displace(obj, n["modifier"], n["depth"], -depth)


def _normal_displace(obj, name: str, group: str, strength: float, after: str | None = None):
    """The Displace modifier ``name`` (made if missing, then moved right after the modifier
    ``after`` if given): along the normal by ``strength`` scene units times ``group``."""
    mods = obj.modifiers
    mod = mods.get(name)
    if mod is None or mod.type != "DISPLACE":
        mod = mods.new(name, "DISPLACE")
        at = mods.find(after) if after is not None else -1
        if 0 <= at < len(mods) - 2:
            mods.move(len(mods) - 1, at + 1)
    mod.direction = "NORMAL"
    mod.vertex_group = group
    mod.mid_level = 0.0
    mod.strength = strength
    mod.texture = None
    # Blender's default for Displace: off in Edit Mode, so editing stays light on big meshes
    mod.show_in_editmode = False
    return mod


def _entry(obj, name: str):
    entry = obj.wounds.get(name) if obj is not None and obj.type == "MESH" else None
    if entry is None:
        raise WoundError(f"{getattr(obj, 'name', None)!r} has no wound named {name!r}")
    return entry


# ---------------------------------------------------------------------------------------------
# Public API (operators, sidebar callbacks and the batch, ``batching/placement.py``)


def add_wound(obj, face_index, *, name="Wound", planned: Plan | None = None, **settings) -> str:
    """Add a wound seeded at ``face_index``; returns its unique name (Wound, Wound.001, ...).

    ``settings``: any of ``settings.SETTINGS`` by name (``level=3, region="cheek", ...``);
    the others take their defaults. Works in Object or Edit Mode and returns to the mode it
    found. Raises ``WoundError`` (mesh untouched) on any bad input. ``planned``: a ``plan``
    of the same seed and settings made before (the batch tests a plan for overlap first), used
    instead of tagging again if the mesh is still the one it was made on (the cached, exact
    mesh data), else ignored.
    """
    check_object(obj)
    check_single_user(obj)
    s = Settings.of(int(face_index), settings)  # everything but the seed, before any read
    edit = obj.mode == "EDIT"
    if len(obj.data.uv_layers) >= MAX_UV_MAPS:
        raise WoundError(f"{obj.data.name!r} already has {MAX_UV_MAPS} UV maps, Blender's limit")
    # Edit Mode writes go straight into the edit BMesh; other modes (sculpt, ...) leave for
    # Object Mode and come back.
    with contextlib.nullcontext() if edit else object_mode(obj):
        fresh = (
            planned is not None
            and planned.settings == s
            and planned.exact
            and planned.md is mesh_bridge.cached(obj.data)
        )
        p = planned if fresh else plan(obj, s)
        w = unique_name(obj, name)
        with suspended():
            entry = obj.wounds.add()
            entry.name = w
            for k in SETTINGS:
                setattr(entry, k, getattr(s, k))
            _write(obj, w, p, s, entry)
            obj.wounds_index = len(obj.wounds) - 1
    return w


def _edit_seed_stamp(obj, w: str, face: int) -> int:
    """The ``W_seed`` value of one face of the edit BMesh (0 if there is no such layer)."""
    bm = mesh_bridge.edit_bmesh(obj.data)
    layer = bm.faces.layers.int.get(f"{w}_seed")
    if layer is None or not 0 <= face < len(bm.faces):
        return 0
    bm.faces.ensure_lookup_table()
    return bm.faces[face][layer]


def rebuild_wound(obj, name, *, reseed: bool = False) -> None:
    """Rewrite everything wound ``name`` left, from its stored settings (cached topology).

    The seed is the face carrying the wound's stamp, wherever edits moved it; ``reseed``: the
    entry's ``face`` is a new seed chosen by the user (the sidebar's Seed Face). ``WoundError``
    (``SeedLost`` when the seed is gone) leaves the mesh as it was."""
    check_object(obj)
    entry = _entry(obj, name)
    check_single_user(obj)
    values = {k: getattr(entry, k) for k in schema.NAMES}
    w = entry.name
    if obj.mode == "EDIT" and not reseed:
        last = _LAST.get((obj.data.session_uid, w))
        if last is not None and mesh_bridge.cached(obj.data) is last.md:
            # Edit Mode, nothing but the add-on's own writes since on this wound's region: the
            # seed and covered faces are where the last write left them
            s = Settings.of(last.seed, values)
            try:
                p = plan(obj, s, last.faces)
            except WoundError:
                p = None  # perhaps stale indices: the Object Mode path below decides
            if (
                p is not None
                and p.md is last.md
                and _edit_seed_stamp(obj, w, last.seed) == entry.stamp
            ):
                with suspended():
                    prev = Prev(last.faces, last.levels, True, last.seed, last.plan)
                    _write(obj, w, p, s, entry, entry.albedo, prev)
                return
    with object_mode(obj):
        _migrate(obj)
        if reseed:
            seed = int(entry.face)
            Settings(seed, {}).validate(len(obj.data.polygons))
        else:
            seed = find_seed(obj, entry)
        s = Settings.of(seed, values)
        p = plan(obj, s)
        prev = _previous(obj, w, p.md)
        with suspended():
            _write(obj, w, p, s, entry, entry.albedo, prev)


# Settings whose change leaves the wound's region and its per-vertex weights as they are: the
# material, the Displace modifier's depth and the seed's stamp are all they rewrite.
LOOK_ONLY = ("region", "depth_scale", "age", "skin_tone")
# Settings whose change leaves the region but redraws the outline: the depth weights and the
# look attributes (``W_mask``, ``W_halo``, ``W_bed``) are rewritten too, where they differ.
OUTLINE_ONLY = ("wound_type",)


def retune_wound(obj, name) -> bool:
    """The sidebar's fast path: rewrite wound ``name`` for its stored settings if they differ
    from what its mesh shows in the look settings alone (``_retune``); False, with nothing
    written, when ``rebuild_wound`` is needed."""
    check_object(obj)
    entry = _entry(obj, name)
    check_single_user(obj)
    return _retune(obj, entry, {k: getattr(entry, k) for k in schema.NAMES})


def _retune(obj, entry, values: dict) -> bool:
    """Rewrite wound ``entry`` for ``values`` if they differ from what its mesh shows in the
    settings of ``LOOK_ONLY`` and ``OUTLINE_ONLY`` alone (or in its albedo image); False,
    having written nothing, when the whole rewrite is needed.

    The mesh shows the last write of this Blender session (``_LAST``), with its stamp on its
    seed; a look-only change reads nothing else of the mesh: the region, groups, UV and face
    attributes stay as that write left them, whatever edits the mesh had since (a footprint
    change tags it again). A type change draws the outline anew from the kept tag, on the
    topology that write used (re-read or spot-checked as for a tag, ``plan``), and writes the
    weights and values that differ."""
    me = obj.data
    w = entry.name
    last = _LAST.get((me.session_uid, w))
    if last is None or last.plan is None or not entry.stamp or last.stamp != entry.stamp:
        return False
    record = _history(entry).get(str(entry.stamp))
    if record is None or record.get("face") != last.seed:
        return False
    changed = {k for k in schema.NAMES if record.get(k) != values[k]}
    if not changed <= set(LOOK_ONLY + OUTLINE_ONLY):
        return False
    if not changed and entry.albedo == last.albedo:
        return False  # nothing differs: a value set again rewrites the wound whole, as before
    old = last.plan
    try:
        s = Settings.of(last.seed, values)
    except WoundError:
        return False
    if level_step(obj, s) != old.step:  # the scene's unit scale moved the level size
        return False
    mat = entry.material
    mod = obj.modifiers.get(w)
    if mat is None or _slot_of(me, mat) < 0 or mod is None or mod.type != "DISPLACE":
        return False
    if obj.mode == "EDIT":
        if mesh_bridge.cached(me) is not last.md:
            return False
        if mesh_bridge.edit_counts(me) != (last.md.num_vertices, last.md.num_faces):
            return False
        if _edit_seed_stamp(obj, w, last.seed) != entry.stamp:
            return False
    elif obj.mode == "OBJECT":
        mark = mesh_bridge.read_face_int(me, names(w, 0)["seed"])
        if mark is None or len(mark) <= last.seed or mark[last.seed] != entry.stamp:
            return False
        if np.count_nonzero(mark) != 1:
            return False
    else:
        return False  # other modes: the whole rewrite, through Object Mode
    p = replace(old, settings=s, depth=depth_scene_units(obj, s))
    if changed & set(OUTLINE_ONLY):
        if obj.mode == "EDIT":
            # Blender tags the mesh after every sidebar change, so the trust is gone: no
            # depsgraph flush to ask (it would evaluate the mesh now and again after this
            # write); the spot check below vouches for the region (its counts agree, above)
            md, exact = last.md, False
        else:
            md, exact = mesh_data(obj, cached=True)
        if md is not last.md:
            return False
        if not exact:
            fans, fan_sizes, faces, points = old.tag.support()
            faces = np.union1d(faces, old.faces)
            if not mesh_bridge.spot_check(obj, md, fans, fan_sizes, faces, points):
                mesh_bridge.count("spot_check_failed")
                return False
            mesh_bridge.count("spot_checked")
        vlev, rim, vuv = old.vertex_levels, old.rim, old.vertex_uv
        weights, mask, halo = look_weights(vlev, old.levels_reached, rim, vuv, s)
        swell = swell_weights(vlev, old.levels_reached, mask, halo)
        p = replace(p, weights=weights, mask=mask, halo=halo, swell=swell, exact=exact)
    with suspended():
        _write_look(obj, w, p, s, entry, last, old if p.weights is not old.weights else None)
    mesh_bridge.count("retuned")
    return True


def _write_look(obj, w: str, p: Plan, s: Settings, entry, last: Last, shown: Plan | None):
    """``_retune``'s write: plan ``p`` differs from ``shown`` (the plan the mesh shows) in its
    weights only (``shown`` None: in nothing the mesh holds), and from the entry's record in
    settings the material and the depth take."""
    me = obj.data
    n = names(w, p.levels_reached)
    edit = obj.mode == "EDIT"
    writer = None
    if shown is not None:
        writer = (
            mesh_bridge.EditMeshWriter(obj, p.md if p.exact else None)
            if edit
            else mesh_bridge.MeshWriter(obj)
        )
        for key, weights, before in (
            (n["depth"], p.weights, shown.weights),
            (n["swell"], p.swell, shown.swell),
        ):
            vg = obj.vertex_groups.get(key)
            if vg is None or before is None:
                if vg is None:
                    vg = obj.vertex_groups.new(name=key)
                writer.set_group(vg, shown.vertices, p.vertices, weights)
                continue
            gone, differs = _changes(shown.vertices, before, p.vertices, weights)
            writer.set_group(vg, gone, p.vertices[differs], weights[differs])
        _set_look_values(writer, n, p, shown, lambda: shown.vertices)
    mat = entry.material
    material.update(
        mat, s.region, s.wound_type, entry.albedo, age=s.age, skin_tone=s.skin_tone,
        seed=int(s.face),
    )  # fmt: skip
    material.set_unit(mat, skin.mm_to_scene_units(1.0, _scale_length(obj)))
    _displace(obj, w, p.depth)
    _swell(obj, w, swell_scene_units(obj, s))
    state = _state(s, p)
    stamp = _stamp_for(entry, state)
    seed = int(s.face)
    if stamp != last.stamp:
        if edit:
            bm = mesh_bridge.edit_bmesh(me)
            bm.faces.ensure_lookup_table()
            bm.faces[seed][bm.faces.layers.int[n["seed"]]] = stamp
        else:
            me.attributes[n["seed"]].data[seed].value = stamp
    entry.error = ""
    _record(entry, stamp, state)
    if writer is not None:
        writer.finish()
    last.plan, last.stamp, last.albedo = p, stamp, entry.albedo


def remove_wound(obj, name) -> None:
    """Delete everything wound ``name`` created, and nothing else; every face it covered gets
    back the material it showed before."""
    check_object(obj)
    entry = _entry(obj, name)
    check_single_user(obj)
    w = entry.name
    with object_mode(obj), suspended():
        _migrate(obj)
        me = obj.data
        n = names(w, 0)
        mat = entry.material if entry.material is not None else bpy.data.materials.get(w)
        slot = _slot_of(me, mat) if mat is not None else -1
        if slot >= 0:
            writer = mesh_bridge.MeshWriter(obj)
            level = mesh_bridge.read_face_int(me, n["level_attr"])
            saved = mesh_bridge.read_face_int(me, n["saved"])
            if saved is not None:
                faces = np.flatnonzero(saved >= 0)
                back = saved[faces]
            else:
                faces = np.flatnonzero(level >= 0) if level is not None else np.empty(0, int)
                back = np.zeros(len(faces), dtype=np.int32)
            faces = faces.astype(np.int64)
            mat_index = mesh_bridge.read_material_index(me)
            mat_index[faces] = _release(obj, writer, entry, slot, faces, mat_index[faces], back)
            mat_index[mat_index == slot] = 0  # faces only this wound claimed and nobody saved
            if mat_index.any():
                mesh_bridge.write_material_index(me, mat_index)
            elif "material_index" in me.attributes:  # all 0: Blender stores that as no attribute
                me.attributes.remove(me.attributes["material_index"])
            me.materials.pop(index=slot)  # shifts the indices above ``slot`` down by one
            others = [o for o in obj.wounds if o.name != w]
            if me.get(EMPTY_SLOT) and not others and [*me.materials] == [None]:
                me.materials.pop(index=0)
                del me[EMPTY_SLOT]
            kept = {}
            for other in obj.wounds:
                if other.name == w:
                    continue
                key = names(other.name, 0)["saved"]
                ov = mesh_bridge.read_face_int(me, key)
                if ov is not None:
                    ov[ov == slot] = 0
                    ov[ov > slot] -= 1
                    mesh_bridge.write_face_int(me, key, ov)
                    kept[key] = (other, ov)

            def read(name, faces):  # (every wound with saved slots is in ``kept``)
                return kept[name][1][faces] if name in kept else None

            # every wound's saved slots are renumbered before any of them is re-wrapped: the
            # wounds beneath one are read through theirs
            for key, (other, ov) in kept.items():
                if other.material is not None:
                    lv = mesh_bridge.read_face_int(me, names(other.name, 0)["level_attr"])
                    if lv is not None:
                        faces_o = np.flatnonzero(lv >= 0)
                        _set_originals(obj, other.material, key, faces_o, ov[faces_o], read)
        for lvl in range(made_levels(obj, entry) + 1):  # only the groups the wound made
            vg = obj.vertex_groups.get(f"{w}_L{lvl}")
            if vg is not None:
                obj.vertex_groups.remove(vg)
        for key in (n["depth"], n["swell"]):
            vg = obj.vertex_groups.get(key)
            if vg is not None:
                obj.vertex_groups.remove(vg)
        for key in (n["level_attr"], n["seed"], n["saved"], n["uv"], n["mask"], n["halo"],
                    n["bed"]):  # fmt: skip
            attr = me.attributes.get(key)
            if attr is not None:
                me.attributes.remove(attr)
        _remember_place(obj, w)
        for key in (n["modifier"], n["swell"]):
            mod = obj.modifiers.get(key)
            if mod is not None:
                obj.modifiers.remove(mod)
        entry.material = None  # the pointer is a user of the material too
        obj.wounds.remove(obj.wounds.find(w))
        _LAST.pop((me.session_uid, w), None)
        if mat is not None and mat.users == 0:
            material.remove(mat)
        obj.wounds_index = min(obj.wounds_index, len(obj.wounds) - 1)
        me.update()


def apply_wound(obj, name) -> None:
    """Bake wound ``name``'s displacement into the mesh; the wound stops being live.

    The Displace modifier is applied and the entry removed, with the wound's seed stamp
    (``W_seed``); the vertex groups, ``W_level``, ``W_UV``, ``W_saved_material`` and the
    material stay as ordinary data, so the baked wound keeps its look (its material picks the
    materials it wraps by ``W_saved_material``, and a wound above it looks through it).
    """
    check_object(obj)
    entry = _entry(obj, name)
    w = entry.name
    if obj.data.users > 1:
        raise WoundError(
            f"mesh {obj.data.name!r} has {obj.data.users} users; make it single-user to apply"
        )
    if obj.modifiers.get(w) is None:
        raise WoundError(f"wound {w!r} has no Displace modifier to apply")
    with object_mode(obj), suspended():
        _remember_place(obj, w)
        swell = names(w, 0)["swell"]
        mods = [w] + ([swell] if swell in obj.modifiers else [])
        try:
            with bpy.context.temp_override(object=obj, active_object=obj, selected_objects=[obj]):
                for key in mods:  # the cut, then the halo band's swelling
                    bpy.ops.object.modifier_apply(modifier=key)
        except RuntimeError as exc:  # Blender refused (hidden object, shape keys, ...)
            raise WoundError(f"cannot apply {w!r}: {exc}") from exc
        n = names(w, 0)
        attr = obj.data.attributes.get(n["seed"])
        if attr is not None:
            obj.data.attributes.remove(attr)
        obj.wounds.remove(obj.wounds.find(w))
        obj.wounds_index = min(obj.wounds_index, len(obj.wounds) - 1)
        _LAST.pop((obj.data.session_uid, w), None)


def on_setting_changed(entry, reseed: bool = False) -> None:
    """Sidebar update callback: rewrite the wound now -- only its look for a change of look
    settings (``retune_wound``), else re-tagged (``rebuild_wound``); an error is shown in the
    panel (and the mesh is left as it was)."""
    if _suspended:
        return
    obj = entry.id_data
    try:
        if reseed or not retune_wound(obj, entry.name):
            rebuild_wound(obj, entry.name, reseed=reseed)
    except WoundError as exc:
        with suspended():
            entry.error = str(exc)


# ---------------------------------------------------------------------------------------------
# Undo: the entry follows the mesh


def _stamp_on_mesh(obj, w: str, face: int):
    """``(seed face, stamp)`` wound ``w``'s ``W_seed`` shows now: ``(-1, stamp)`` if several
    faces carry the stamp (an edit split the seed), ``(-1, 0)`` if no face carries one (or
    faces carry different ones), ``None`` if the mesh has no ``W_seed`` for it."""
    name = f"{w}_seed"
    if obj.mode == "EDIT":
        bm = mesh_bridge.edit_bmesh(obj.data)
        layer = bm.faces.layers.int.get(name)
        if layer is None:
            return None
        bm.faces.ensure_lookup_table()
        if 0 <= face < len(bm.faces) and bm.faces[face][layer]:
            return face, int(bm.faces[face][layer])
        bm.faces.index_update()
        values = np.fromiter((f[layer] for f in bm.faces), np.int64, len(bm.faces))
    else:
        values = mesh_bridge.read_face_int(obj.data, name)
        if values is None:
            return None
    marked = np.flatnonzero(values)
    stamps = np.unique(values[marked])
    if len(stamps) != 1:
        return -1, 0
    # one face, or several an edit split the seed into (-1): they carry the same stamp
    return (int(marked[0]) if len(marked) == 1 else -1), int(stamps[0])


def _has_level_attr(obj, w: str) -> bool:
    if obj.mode == "EDIT":
        return mesh_bridge.edit_bmesh(obj.data).faces.layers.int.get(f"{w}_level") is not None
    return f"{w}_level" in obj.data.attributes


def _drop(obj, entry) -> None:
    """Take entry ``entry`` and its modifier off ``obj`` (the mesh no longer shows it live);
    its material goes only if nothing uses it."""
    w = entry.name
    with suspended():
        for key in (w, names(w, 0)["swell"]):
            mod = obj.modifiers.get(key)
            if mod is not None:
                obj.modifiers.remove(mod)
        mat = entry.material
        entry.material = None
        obj.wounds.remove(obj.wounds.find(w))
        if mat is not None and mat.users == 0:
            material.remove(mat)
        obj.wounds_index = min(obj.wounds_index, len(obj.wounds) - 1)


def _show(obj, entry, face: int, stamp: int, record: dict) -> None:
    """Set ``entry`` to the state ``record`` its mesh shows under ``stamp`` on ``face``, with
    its modifier and material."""
    w = entry.name
    with suspended():
        for k in schema.NAMES:
            if k in record:
                setattr(entry, k, record[k])
        entry.face = face
        entry.levels_reached = record["levels_reached"]
        entry.hit_boundary = record["hit_boundary"]
        entry.size_mm = record.get("size_mm", (0.0, 0.0))
        if str(stamp) not in _history(entry):
            _record(entry, stamp, record)  # the entry was rolled back past this write
        entry.stamp = stamp
        entry.error = ""
        s = settings_of(entry)
        _displace(obj, w, depth_scene_units(obj, s))
        _swell(obj, w, swell_scene_units(obj, s))
        if entry.material is None:
            entry.material = bpy.data.materials.get(_written(obj, w).get("material") or w)
        if entry.material is not None:
            material.update(
                entry.material, s.region, s.wound_type, entry.albedo,
                age=s.age, skin_tone=s.skin_tone,
            )  # fmt: skip


def _seed_layers(obj) -> list[str]:
    """Names of the wounds whose ``W_seed`` layer the mesh holds (this Blender session's wounds)."""
    if obj.mode == "EDIT":
        layers = mesh_bridge.edit_bmesh(obj.data).faces.layers.int.keys()
    else:
        layers = [a.name for a in obj.data.attributes if a.domain == "FACE"]
    uid = obj.data.session_uid
    return [k[: -len("_seed")] for k in layers
            if k.endswith("_seed") and (uid, k[: -len("_seed")]) in _WRITTEN]  # fmt: skip


def reconcile(obj) -> None:
    """Make ``obj``'s wound list agree with what its mesh shows, after an undo or redo (an
    Edit Mode undo restores the mesh alone; one that crosses a global step may restore the
    wound list to an older state than the mesh):

    - a wound whose ``W_seed`` the mesh holds: its entry set to the settings recorded under
      the stamp on its seed face (the entry's history, else this Blender session's record), with its
      Displace modifier; an entry the undo took away (an undone Apply or Remove) made again;
    - an entry whose wound the mesh shows baked (``W_level`` but no ``W_seed``: an Apply the
      redo brought back) or not at all (the undo went back before the wound): dropped with
      its modifier, so that a baked wound is never displaced twice."""
    for entry in list(obj.wounds):
        w = entry.name
        found = _stamp_on_mesh(obj, w, int(entry.face))
        if found is None:
            # no W_seed: before the wound, or (for a wound written with a stamp) applied;
            # a wound from a file made before seeds were marked keeps its entry
            if not _has_level_attr(obj, w) or entry.stamp or entry.history:
                _drop(obj, entry)
            continue
        face, stamp = found
        if stamp == 0 or face < 0:
            continue  # no seed, or a split one: a change will say so
        record = _history(entry).get(str(stamp))
        if record is None:
            record = _written(obj, w).get("states", {}).get(stamp)
        if (
            stamp == entry.stamp
            and record is not None
            and all(record.get(k) == getattr(entry, k) for k in schema.NAMES)
            and obj.modifiers.get(w) is not None
        ):
            continue  # also a refused change leaves a setting the mesh does not show
        if record is None:
            with suspended():
                entry.error = (
                    f"the mesh shows a state of wound {w!r} its history no longer holds: "
                    "change a setting to rewrite it"
                )
            continue
        _show(obj, entry, face, stamp, record)
    for w in _seed_layers(obj):
        if w in obj.wounds:
            continue
        found = _stamp_on_mesh(obj, w, -1)
        written = _written(obj, w)
        record = written["states"].get(found[1]) if found else None
        if record is None:
            continue
        with suspended():
            entry = obj.wounds.add()
            entry.name = w
            image = bpy.data.images.get(written.get("albedo") or "")
            if image is not None:
                entry.albedo = image
            entry.history = json.dumps(
                {"top": written["top"],
                 **{str(k): v for k, v in sorted(written["states"].items())}},
                separators=(",", ":"),
            )  # fmt: skip
        # a seed an edit split: the index the write left (a change will report the split)
        _show(obj, entry, found[0] if found[0] >= 0 else int(record["face"]), found[1], record)
        # back where they were
        index = min(written.get("index", -1), len(obj.wounds) - 1)
        if index >= 0:
            obj.wounds.move(len(obj.wounds) - 1, index)
        at, mods = written.get("modifier_index", -1), obj.modifiers
        if 0 <= at < len(mods):
            mods.move(mods.find(w), at)
        i, j = mods.find(w), mods.find(names(w, 0)["swell"])
        if i >= 0 and j >= 0 and j != i + 1:  # the swelling right after the cut, as made
            mods.move(j, i + 1 if j > i else i)


def reconcile_all() -> None:
    """``reconcile`` every editable mesh object with wounds (the undo and redo handlers)."""
    for obj in bpy.data.objects:
        if obj.type != "MESH" or obj.library is not None or obj.data.library is not None:
            continue
        uid = obj.data.session_uid
        if len(obj.wounds) or any(key[0] == uid for key in _WRITTEN):
            reconcile(obj)
