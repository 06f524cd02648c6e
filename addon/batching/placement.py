"""Where the wounds go: listed seeds (faces, points) and scattered ones that never overlap."""

from __future__ import annotations

import json
import random

import bpy
import numpy as np

from .. import mesh_bridge, skin, wound
from .. import settings as schema
from .cli import Job, JobError, WoundSpec, resolve_settings, wanted_regions


def wound_levels(obj, name: str) -> np.ndarray:
    """The face attribute ``<name>_level``: level of each face, -1 outside the wound."""
    levels = mesh_bridge.read_face_int(obj.data, f"{name}_level")
    if levels is None:
        raise JobError(f"wound {name!r} left no face attribute {name}_level")
    return levels


def nearest_face(obj, point) -> tuple[int, float]:
    """The face nearest to a world-space point (BVH ``find_nearest``), and its distance."""
    from mathutils import Vector
    from mathutils.bvhtree import BVHTree

    depsgraph = bpy.context.evaluated_depsgraph_get()
    tree = BVHTree.FromObject(obj, depsgraph)
    evaluated = obj.evaluated_get(depsgraph)
    if len(evaluated.data.polygons) != len(obj.data.polygons):
        import bmesh  # modifiers change the topology: search the original mesh instead

        bm = bmesh.new()
        bm.from_mesh(obj.data)
        tree = BVHTree.FromBMesh(bm)
        bm.free()
    local = obj.matrix_world.inverted() @ Vector(point)
    hit, _normal, index, _dist = tree.find_nearest(local)
    if index is None:
        raise JobError(f"point {point}: no face found")
    distance = (obj.matrix_world @ hit - Vector(point)).length
    return int(index), distance


def _values(s: dict) -> dict:
    return {st.name: st.from_batch(s[st.batch_key]) for st in schema.SETTINGS}


def place(obj, face: int, s: dict, planned=None) -> str:
    """``wound.add_wound`` with one wound's batch settings (batch keys and units); ``planned``:
    its ``planned`` (a ``wound.plan`` of the same, made before)."""
    return wound.add_wound(obj, face, name=s["name"], planned=planned, **_values(s))


def plan(obj, face: int, s: dict):
    """The ``wound.plan`` of wound ``s`` at ``face``: a tag, nothing written."""
    return wound.plan(obj, wound.Settings.of(int(face), _values(s)))


def existing_wound_faces(obj) -> np.ndarray:
    used = np.zeros(len(obj.data.polygons), bool)
    for w in getattr(obj, "wounds", ()):
        levels = mesh_bridge.read_face_int(obj.data, f"{w.name}_level")
        if levels is not None:
            used |= levels >= 0
    return used


REGION_ATTR = "WS_region"  # face attribute: index into skin.REGIONS, -1 not facial skin


def head_regions(obj, job: Job) -> tuple[np.ndarray, dict] | None:
    """With regions wanted (``cli.wanted_regions``: given, or by default for random wounds):
    each face's facial region (``regions.find_regions`` on the world-space surface, grown
    over the mesh's edges), written
    to the face attribute ``WS_region``; and the record. No face found fails the job."""
    allowed = wanted_regions(job)
    if not allowed:
        return None
    from .. import regions

    me = obj.data
    centres = mesh_bridge.read_face_vectors(me, "center")
    normals = mesh_bridge.read_face_vectors(me, "normal")
    areas = mesh_bridge.read_face_areas(me)
    mw = np.asarray(obj.matrix_world, np.float64)
    centres = centres @ mw[:3, :3].T + mw[:3, 3]
    normals = normals @ np.linalg.inv(mw[:3, :3])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    areas = areas * abs(np.linalg.det(mw[:3, :3])) ** (2.0 / 3.0)
    pairs = regions.face_adjacency(mesh_bridge.read_offsets(me), mesh_bridge.read_corner_vert(me))
    try:
        found, frame = regions.find_regions(centres, normals, areas, job.head_up,
                                            job.head_forward, pairs)  # fmt: skip
    except regions.RegionError as e:
        hint = '(--head-up and --head-forward), or --regions any ("regions": "any" in a spec) '
        hint += "to place on the whole mesh"
        given = "" if job.regions is not None else " (random wounds go on facial skin by default)"
        raise JobError(f"regions{given}: {e} {hint}") from None
    mesh_bridge.write_face_int(me, REGION_ATTR, found.astype(np.int32))
    counts = np.bincount(found + 1, minlength=len(regions.REGIONS) + 1)
    record = {
        "frame": frame.record(),
        "allowed": list(allowed),
        "by_default": job.regions is None,
        "faces": {name: int(counts[i + 1]) for i, name in enumerate(regions.REGIONS)},
        "not_skin": int(counts[0]),
        "attribute": REGION_ATTR,
    }
    return found, record


def skin_tone(job: Job) -> str | None:
    """With ``job.skin_tones``: the one skin tone of the job's wound set, drawn from its own
    stream of the seed (so the other draws do not move, and a job's views share it)."""
    if not job.skin_tones:
        return None
    return random.Random(f"skin tone:{job.seed}").choice(job.skin_tones)


def _toned(s: dict, spec: WoundSpec | None, tone: str | None) -> dict:
    """The wound set's drawn tone, unless the wound names its own ``skin_tone``."""
    if tone is None or (spec is not None and "skin_tone" in spec.settings):
        return s
    return {**s, "skin_tone": tone}


def add_wounds(job: Job, obj, lap=None) -> list[dict]:
    """Place the listed wounds, then the random ones; returns one record per new wound.
    ``lap``: called with ``"regions"`` once the facial regions are found (``run.Laps``)."""
    rng = random.Random(job.seed)
    wanted = len(job.wounds) + (job.random.count if job.random else 0)
    limit = wound.MAX_UV_MAPS
    have = len(obj.data.uv_layers)
    if have + wanted > limit:
        raise JobError(
            f"{wanted} wounds need {wanted} UV maps (one each) but {obj.name!r} has {have} "
            f"and Blender allows {limit} per mesh: at most {max(limit - have, 0)} more wounds"
        )
    found = head_regions(obj, job)
    if lap is not None and found is not None:
        lap("regions")
    job_regions = None if found is None else found[0]
    if found is not None:
        obj["wound_synthesis_regions"] = json.dumps(found[1])
    arrays = mesh_bridge.MeshArrays(obj.data)
    nf = arrays.face_count
    records = []
    for k, spec in enumerate(job.wounds, 1):
        records.append(_listed(job, obj, spec, k, nf, rng, job_regions))
    if job.random is not None:
        records += scatter(job, obj, arrays, rng, job_regions)
    return records


class TooBig(JobError):
    """A wound whose estimated face count exceeds the job's ``max_faces``."""


def sized(job: Job, obj, arrays, face: int, s: dict, rng: random.Random) -> dict:
    """With ``job.size_mm``: the wound's length (its longest side) drawn for its type, its
    width the length over the aspect (or times it, below 1), and its level size set so that
    its levels span that width (``width / (2 * level)`` mm). Then the face bound: the
    wound's area over the faces' area round the seed estimates the faces it would tag; more
    than ``job.max_faces`` raises ``TooBig`` before any tag is made."""
    s = dict(s)
    scale = bpy.context.scene.unit_settings.scale_length
    if job.size_mm is not None:
        length = float(job.size_mm[s["type"]].draw(rng))
        aspect = float(s["aspect"])
        width = length / max(aspect, 1.0 / aspect)
        s["level_size"] = round(width / (2.0 * int(s["level"])), 6)
        s["size_mm"] = round(length, 6)
        s["width_mm"] = round(width, 6)
    if s["level_size"] > 0:
        side = 2.0 * int(s["level"]) * float(s["level_size"]) / 1000.0 / scale  # scene units
        ring = arrays.corner_face[np.isin(arrays.corner_vert, arrays.corner_vert[
            arrays.offsets[face] : arrays.offsets[face + 1]])]  # fmt: skip
        local = float(np.median(arrays.area[np.unique(ring)])) or float(np.median(arrays.area))
        estimate = side * side * max(float(s["aspect"]), 1.0 / float(s["aspect"])) / local
        if estimate > job.max_faces:
            across = 2 * int(s["level"]) * float(s["level_size"])
            raise TooBig(
                f"face {face}: about {estimate:.0f} faces ({across:.1f} mm across, aspect "
                f"{float(s['aspect']):g}) exceed max_faces {job.max_faces}; "
                "ask for smaller sizes or fewer levels, or raise max_faces"
            )
    return s


def _landed(s: dict, face: int, found: np.ndarray | None) -> dict:
    """The wound's region is the one its seed face is in, when regions were found there."""
    if found is not None and 0 <= face < len(found) and found[face] >= 0:
        s = dict(s)
        s["region"] = list(skin.REGIONS)[int(found[face])]
    return s


def _listed(job: Job, obj, spec: WoundSpec, k: int, nf: int, rng: random.Random,
            found=None) -> dict:  # fmt: skip
    label = f"wound {k}: " if len(job.wounds) > 1 else ""
    extra = {}
    if spec.point is not None:
        face, distance = nearest_face(obj, spec.point)
        extra = {"point": list(spec.point), "point_distance": round(distance, 6)}
    else:
        face = spec.face
    if not 0 <= face < nf:
        raise JobError(
            f"{label}face {face} is out of range: {obj.name!r} has {nf} faces (0..{nf - 1})"
        )
    s = _toned(_landed(resolve_settings(job, spec, rng), face, found), spec, skin_tone(job))
    s = sized(job, obj, mesh_bridge.MeshArrays(obj.data), face, s, rng)
    try:
        name = place(obj, face, s)
    except wound.WoundError as e:
        raise JobError(f"{label}face {face}: {e}") from None
    return dict(name=name, seed_face=face, settings=s, **extra)


def scatter(job: Job, obj, arrays, rng: random.Random, found=None) -> list[dict]:
    """N wounds whose regions share no vertex with another wound (old ones included).

    Seeds are drawn area-weighted from the candidate faces; a wound that would touch an
    earlier one is removed again and another seed drawn, so a seed gives one result.
    """
    r = job.random
    nf = arrays.face_count
    candidates = np.ones(nf, bool)
    if r.within is not None:
        group = obj.vertex_groups.get(r.within)
        if group is None:
            names = ", ".join(g.name for g in obj.vertex_groups) or "none"
            raise JobError(
                f"--within {r.within!r}: no such vertex group on {obj.name!r}; groups: {names}"
            )
        verts, weights = mesh_bridge.group_members(obj, group.name)
        member = np.zeros(arrays.vertex_count, bool)
        member[verts[weights > 0]] = True
        candidates &= arrays.faces_within(member)
    if found is not None:
        allowed = [list(skin.REGIONS).index(n) for n in wanted_regions(job)]
        candidates &= np.isin(found, allowed)
    used_v = np.zeros(arrays.vertex_count, bool)
    weights = np.where(candidates, arrays.area.astype(np.float64), 0.0)

    def block(verts: np.ndarray) -> None:  # no seed on a face touching these vertices
        used_v[verts] = True
        fresh = np.zeros(arrays.vertex_count, bool)
        fresh[verts] = True
        weights[arrays.corner_face[fresh[arrays.corner_vert]]] = 0.0

    block(arrays.face_vertices(existing_wound_faces(obj)))
    records, attempts = [], 0
    max_attempts = r.attempts * r.count
    while len(records) < r.count:
        cumulative = np.cumsum(weights)
        total = float(cumulative[-1]) if nf else 0.0
        if total <= 0 or attempts >= max_attempts:
            where = f" within {r.within!r}" if r.within else ""
            where += f" in {', '.join(wanted_regions(job))}" if found is not None else ""
            raise JobError(
                f"random: placed {len(records)} of {r.count} wounds without overlap"
                f"{where} after {attempts} tries; ask for fewer or lower levels"
            )
        attempts += 1
        face = int(np.searchsorted(cumulative, rng.random() * total, side="right"))
        face = min(face, nf - 1)
        s = _toned(_landed(resolve_settings(job, None, rng), face, found), None, skin_tone(job))
        try:
            s = sized(job, obj, arrays, face, s, rng)
        except TooBig:
            weights[face] = 0.0  # refused before its tag: another seed
            continue
        try:
            planned = plan(obj, face, s)
            if used_v[planned.vertices].any():
                weights[face] = 0.0  # never the same seed twice
                continue
            # tagged once: the plan is written as it is (or, were it stale, planned again with
            # the same settings on the same mesh: the same tag), so its vertices are the
            # wound's and the level attribute need not be read back
            name = place(obj, face, s, planned)
        except wound.WoundError as e:
            raise JobError(f"random wound at face {face}: {e}") from None
        block(planned.vertices)
        records.append(dict(name=name, seed_face=face, settings=s))
    return records


def existing_records(obj) -> list[dict]:
    """The wounds already in the file (``Object.wounds``), as records like the new ones', so
    they are labelled the same way; marked ``existing``."""
    out = []
    for entry in getattr(obj, "wounds", ()):
        if mesh_bridge.read_face_int(obj.data, f"{entry.name}_level") is None:
            continue  # an entry whose data is gone (e.g. applied): nothing to label
        s = {st.batch_key: st.to_batch(getattr(entry, st.name)) for st in schema.SETTINGS}
        s["name"] = entry.name
        out.append(dict(name=entry.name, seed_face=int(entry.face), settings=s, existing=True))
    return out


def cut_depth_mm(obj, records: list[dict], meta: list[dict]) -> np.ndarray:
    """Per vertex, the depth of the cut in mm: each wound's depth weights (its ``_depth``
    vertex group, the Displace modifier's) times its centre depth; the deepest where two
    meet."""
    cut = np.zeros(len(obj.data.vertices), np.float32)
    for r, m in zip(records, meta, strict=True):
        group = obj.vertex_groups.get(wound.names(r["name"], 0)["depth"])
        if group is None:
            continue
        verts, weights = mesh_bridge.group_members(obj, group.name)
        np.maximum.at(cut, verts, (weights * m["depth_mm"]).astype(np.float32))
    return cut


def wound_mask(obj, records: list[dict]) -> np.ndarray:
    """Per vertex, the wounds' outline: each wound's point attribute ``<name>_mask`` (1 inside
    its outline, 0 on its halo and rim), the largest where two meet. The label pass labels a
    pixel of a face without a wound material only where this, interpolated, is at least 0.5
    (one with it, by the material's cover); the views sample the faces it reaches. A wound
    without the attribute (made before the add-on wrote it) counts as 1 on its tagged faces'
    vertices: labelled whole."""
    me = obj.data
    mask = np.zeros(len(me.vertices), np.float32)
    for r in records:
        attr = me.attributes.get(wound.names(r["name"], 0)["mask"])
        if attr is not None and attr.domain == "POINT" and attr.data_type == "FLOAT":
            values = np.empty(len(me.vertices), np.float32)
            attr.data.foreach_get("value", values)
            np.maximum(mask, values, out=mask)
            continue
        offsets = mesh_bridge.read_offsets(me)
        corner_face = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
        tagged = wound_levels(obj, r["name"]) >= 0
        mask[mesh_bridge.read_corner_vert(me)[tagged[corner_face]]] = 1.0
    return mask
