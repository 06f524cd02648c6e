"""The wound's look over the head's own material (issue 12): renders, the wrapped originals,
the outline shared by geometry and shader, the age and skin-tone settings."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import edit_with_active_face, layer_tree, object_mode, snapshot

bpy = pytest.importorskip("bpy")


def add(obj, face, **props):
    edit_with_active_face(obj, face)
    assert bpy.ops.mesh.add_wound(**props) == {"FINISHED"}
    object_mode()
    return obj.wounds[len(obj.wounds) - 1]


def image_skin(obj, size=64):
    """An image-textured skin material made here (stripes and blotches the rim must match)."""
    y, x = np.mgrid[0:size, 0:size] / size
    pattern = 0.5 + 0.25 * np.sin(2 * np.pi * 5 * x) + 0.25 * np.sin(2 * np.pi * 3 * (x + y))
    rgb = np.stack([0.35 + 0.4 * pattern, 0.2 + 0.25 * pattern, 0.15 + 0.1 * pattern], -1)
    img = bpy.data.images.new("TestSkin", size, size)
    rgba = np.concatenate([rgb, np.ones((size, size, 1))], -1)
    img.pixels.foreach_set(rgba.astype(np.float32).ravel())
    img.pack()
    mat = bpy.data.materials.new("ImageSkin")
    nt = mat.node_tree
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    tex.interpolation = "Closest"
    coord = nt.nodes.new("ShaderNodeTexCoord")
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (4.0, 4.0, 4.0)
    nt.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    nt.links.new(tex.outputs["Color"], nt.nodes["Principled BSDF"].inputs["Base Color"])
    obj.data.materials.clear()
    obj.data.materials.append(mat)
    return mat


def stage(obj, face, size=96, distance=1.6):
    from mathutils import Vector

    scene = bpy.context.scene
    poly = obj.data.polygons[face]
    centre = obj.matrix_world @ poly.center
    normal = (obj.matrix_world.to_3x3() @ poly.normal).normalized()
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.location = centre + normal * distance
    cam.data.clip_start = distance * 0.01
    cam.rotation_euler = (centre - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (Vector((0, 0, 0)) - normal).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(sun)
    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device, c.samples, c.use_denoising, c.max_bounces = "CPU", 4, False, 0
    c.use_adaptive_sampling = False
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "16"


def render(tmp_path, name, scale=1) -> np.ndarray:
    scene = bpy.context.scene
    path = tmp_path / f"{name}.png"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(str(path), check_existing=False)
    n = scene.render.resolution_x * scale
    px = np.array(img.pixels[:], dtype=np.float64).reshape(n, n, 4)[..., :3]
    bpy.data.images.remove(img)
    return px


def footprint(obj, wound, tmp_path, name) -> np.ndarray:
    """Pixels showing a face the wound's material is on (its footprint and halo), as a bool
    image, from the batch's flat label pass."""
    import importlib

    render_mod = importlib.import_module(f"{wound.__name__.rsplit('.', 1)[0]}.batching.render")
    me = obj.data
    mi = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("material_index", mi)
    slot = next(i for i, m in enumerate(me.materials) if m is not None and m.name == "Wound")
    labels = (mi == slot).astype(np.int32)
    path = tmp_path / f"{name}.exr"
    with render_mod.label_pass(obj, labels, None, "labels"):
        render_mod.render_to(str(path), False)
    # the pass's first channel is the label; rows bottom-up, as the renders' pixels read here
    return render_mod.read_float_image(str(path))[::-1, :, 0] > 0.5


def lab(rgb):
    """sRGB display values (0..1) to CIE L*a*b* (D65)."""
    c = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = c @ m.T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 216 / 24389, np.cbrt(xyz), (24389 / 27 * xyz + 16) / 116)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]),
                     200 * (f[..., 1] - f[..., 2])], -1)  # fmt: skip


def delta_e(a, b):
    return np.linalg.norm(lab(a) - lab(b), axis=-1)


def dilate(mask, k):
    out = mask.copy()
    for _ in range(k):
        m = out.copy()
        m[1:] |= out[:-1]
        m[:-1] |= out[1:]
        m[:, 1:] |= out[:, :-1]
        m[:, :-1] |= out[:, 1:]
        out = m
    return out


def erode(mask, k):
    return ~dilate(~mask, k)


@pytest.mark.parametrize("wound_type", ["laceration", "burn_full"])
def test_wound_over_an_image_textured_skin(suzanne, wound, tmp_path, wound_type):
    """Outside the faces the wound's material is on, the render equals the unwounded one
    (ΔE < 2 on every pixel off a 2-pixel seam); the footprint's rim matches the texture round
    it; inside its outline, the wound shows."""
    seed = suzanne["seed_face"]
    image_skin(suzanne)
    stage(suzanne, seed)
    before = render(tmp_path, "before")
    add(suzanne, seed, level=2, wound_type=wound_type, aspect=1.5)
    after = render(tmp_path, "after")
    covered = footprint(suzanne, wound, tmp_path, "mask")
    assert covered.sum() > 200, "the wound fills too little of the view to judge"
    outside = ~dilate(covered, 2)
    de = delta_e(before, after)
    assert de[outside].max() < 2.0, f"a pixel outside the wound changed: ΔE {de[outside].max()}"
    rim = covered & ~erode(covered, 2)  # the footprint's outer 2 pixels
    assert np.median(de[rim]) < 2.0, f"the rim does not match the skin: ΔE {np.median(de[rim])}"
    me = suzanne.data
    mask_v = np.empty(len(me.vertices), np.float32)
    me.attributes["Wound_mask"].data.foreach_get("value", mask_v)
    labels = np.zeros(len(me.polygons), np.int32)
    me.attributes["Wound_level"].data.foreach_get("value", labels)
    inner = label_image(suzanne, wound, (labels >= 0).astype(np.int32), mask_v, tmp_path, "in")
    inner = erode(inner, 1)  # the outline's pixels, off its edge
    assert inner.sum() > 10 and np.median(de[inner]) > 10.0, "the wound does not show"


def test_no_material_mesh_keeps_its_surface_outside(suzanne, wound):
    me = suzanne.data
    me.materials.clear()
    before = snapshot(suzanne)
    seed = suzanne["seed_face"]
    add(suzanne, seed, level=2)
    assert [m.name if m else None for m in me.materials] == [None, "Wound"]
    mi = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("material_index", mi)
    lv = np.empty(len(me.polygons), np.int32)
    me.attributes["Wound_level"].data.foreach_get("value", lv)
    assert (mi[lv < 0] == 0).all() and (mi[lv >= 0] == 1).all()
    nodes = bpy.data.materials["Wound"].node_tree.nodes
    groups = [n for n in nodes if n.bl_idname == "ShaderNodeGroup" and n.name != "wound"]
    assert len(groups) == 1 and groups[0].node_tree.name == ".W skin (none)"
    bpy.ops.object.mode_set(mode="EDIT")
    assert bpy.ops.mesh.remove_wound() == {"FINISHED"}
    object_mode()
    assert snapshot(suzanne) == before
    assert not [g for g in bpy.data.node_groups if g.name.startswith(".W skin")]


def test_several_originals_are_wrapped_and_given_back(suzanne, wound):
    me = suzanne.data
    other = bpy.data.materials.new("Lips")
    me.materials.append(other)
    seed = suzanne["seed_face"]
    mi = np.zeros(len(me.polygons), np.int32)
    c = np.array([p.center[:] for p in me.polygons])
    mi[c[:, 0] > c[seed, 0]] = 1  # half the faces round the seed show the second material
    me.polygons.foreach_set("material_index", mi)
    me.update()
    before = snapshot(suzanne)
    add(suzanne, seed, level=2)
    nodes = bpy.data.materials["Wound"].node_tree.nodes
    wrapped = sorted(n.node_tree.name for n in nodes
                     if n.bl_idname == "ShaderNodeGroup" and n.name != "wound")  # fmt: skip
    assert wrapped == [".W skin Lips", ".W skin Skin"]
    assert nodes["orig pick"].inputs[1].default_value == 1.0
    assert nodes["orig saved"].attribute_name == "Wound_saved_material"
    bpy.ops.object.mode_set(mode="EDIT")
    assert bpy.ops.mesh.remove_wound() == {"FINISHED"}
    object_mode()
    assert snapshot(suzanne) == before


def _inline(tree, kind="ShaderNodeBsdfPrincipled") -> int:
    """How many ``kind`` nodes a render engine compiles for ``tree``: its groups inlined."""
    return sum(1 if n.bl_idname == kind else
               _inline(n.node_tree, kind) if n.bl_idname == "ShaderNodeGroup" and n.node_tree
               else 0 for n in tree.nodes)  # fmt: skip


@pytest.mark.parametrize("order", [(0, 1, 2, 3, 4), (2, 4, 0, 3, 1)])
def test_stacked_wounds_draw_the_ones_beneath_by_their_live_layers(suzanne, wound, order):
    """Five wounds on one spot over two materials: each wound material draws the wounds
    beneath it by their own layer groups (no copies), so it compiles one Principled BSDF per
    wound in the stack and one per original (the copies it made before doubled with each: 2,
    3, 7, 13, 27); a face showing a wound beneath is followed down through that wound's saved
    slots to its original; a wound retuned beneath shows retuned in the ones above; removing
    them in any ``order`` leaves each one left drawing those left beneath it, and in the end
    gives back exactly the mesh and leaves no group."""
    material = sys.modules[f"{wound.__name__.rsplit('.', 1)[0]}.material"]
    me = suzanne.data
    me.materials.append(bpy.data.materials.new("Lips"))
    seed = suzanne["seed_face"]
    c = np.array([p.center[:] for p in me.polygons])
    mi = (c[:, 0] > c[seed, 0]).astype(np.int32)  # the faces on one side show the second
    me.polygons.foreach_set("material_index", mi)
    me.update()
    near = np.argsort(np.linalg.norm(c - c[seed], axis=1))
    before = snapshot(suzanne)
    # (names, not the entries: a collection property's items move when it grows)
    names = [add(suzanne, int(near[2 * k]), level=3).name for k in range(5)]
    mats = [bpy.data.materials[w] for w in names]
    level = np.empty((len(names), len(me.polygons)), np.int32)
    for w, lv in zip(names, level, strict=True):
        me.attributes[f"{w}_level"].data.foreach_get("value", lv)
    assert ((level >= 0).all(axis=0) & (mi == 0)).any() and ((level >= 0).all(axis=0) & mi).any()
    for k, mat in enumerate(mats):
        nodes = mat.node_tree.nodes
        beneath = [n.node_tree for n in nodes if n.name.startswith("orig layer")]
        assert beneath == [material.layer(m) for m in mats[:k]]  # the live groups, bottom first
        assert mat.get(material.ORIGINALS).startswith("0=Skin;1=Lips")
        assert _inline(mat.node_tree) == k + 3  # two originals, the k beneath, its own
        through = sorted(n.attribute_name for n in nodes if n.name.startswith("orig saved "))
        assert through == sorted(f"{w}_saved_material" for w in names[:k])
    # a setting of the bottom wound changes what every material above draws
    suzanne.wounds[names[0]].wound_type = "burn_full"
    assert material.value(mats[0], "p_char") == material.look("cheek", "burn_full")["p_char"]
    for mat in mats[1:]:
        assert mat.node_tree.nodes["orig layer 0"].node_tree is material.layer(mats[0])
    edit_with_active_face(suzanne, seed)
    left = list(range(len(names)))
    for i in order:
        assert bpy.ops.mesh.remove_wound(name=names[i]) == {"FINISHED"}
        left.remove(i)
        for j in left:  # each draws the ones left beneath it, bottom first
            nodes = bpy.data.materials[names[j]].node_tree.nodes
            drawn = [n.node_tree.name for n in nodes if n.name.startswith("orig layer")]
            assert drawn == [material.LAYER_PREFIX + names[x] for x in left if x < j], (i, j)
    object_mode()
    assert snapshot(suzanne) == before
    assert not [g for g in bpy.data.node_groups if g.name.startswith((".W skin", ".W layer W"))]
    assert not [m for m in bpy.data.materials if m.name.startswith("Wound")]


def test_outline_is_seeded_per_type_and_shared_by_depth_and_mask(suzanne, wound):
    seed = suzanne["seed_face"]
    e = add(suzanne, seed, level=3, wound_type="laceration", aspect=2.0)
    me = suzanne.data
    mask = np.empty(len(me.vertices), np.float32)
    me.attributes["Wound_mask"].data.foreach_get("value", mask)
    weights = {}
    gi = suzanne.vertex_groups["Wound_depth"].index
    for v in me.vertices:
        for g in v.groups:
            if g.group == gi:
                weights[v.index] = g.weight
    depth = np.zeros(len(me.vertices), np.float32)
    depth[list(weights)] = list(weights.values())
    # the bed is cut only inside the outline, and everywhere well inside it
    assert (depth[mask == 0.0] == 0.0).all()
    assert (depth[mask == 1.0] > 0.0).mean() > 0.9
    assert 5 < (mask > 0.5).sum() < len(weights) * 0.5  # a narrow slit in its box
    lac = mask.copy()
    e.wound_type = "deep"  # the sidebar: another outline
    me.attributes["Wound_mask"].data.foreach_get("value", mask)
    assert (mask > 0.5).sum() > 1.5 * (lac > 0.5).sum()
    e.wound_type = "laceration"  # and back: the same, seeded
    me.attributes["Wound_mask"].data.foreach_get("value", mask)
    np.testing.assert_array_equal(mask, lac)


def test_age_and_skin_tone_retune_without_rebuilding(suzanne, wound):
    material = importlib_material(sys.modules[wound.__name__.rsplit(".", 1)[0]])
    seed = suzanne["seed_face"]
    e = add(suzanne, seed, level=2, wound_type="abrasion", age="fresh")
    mat = bpy.data.materials["Wound"]
    names = sorted(n.name for n in mat.node_tree.nodes)
    assert material.value(mat, "p_crust") == 0.0 and material.value(mat, "p_tone_on") == 0.0
    e.age = "scabbed"
    assert material.value(mat, "p_crust") > 0.5
    e.skin_tone = "V"
    assert material.value(mat, "p_tone_on") == 1.0
    assert material.value(mat, "p_tone")[:3] == pytest.approx((0.22, 0.12, 0.07))
    assert sorted(n.name for n in mat.node_tree.nodes) == names  # nothing rebuilt
    assert bpy.data.materials["Wound"] is mat


def test_a_type_or_age_change_writes_one_socket(suzanne, wound):
    """Each socket write re-tags the whole tree (~0.8 ms on a big mesh): an age change writes
    one socket (the type and age's index into the material's tables), a type change that one
    and the layer thresholds that move with the depth; the tables hold every combination's
    values as ``look`` gives them."""
    material = sys.modules[f"{wound.__name__.rsplit('.', 1)[0]}.material"]
    e = add(suzanne, suzanne["seed_face"], level=2, wound_type="deep")
    nodes = layer_tree(e.material.name).nodes

    def sockets():
        out = {}
        for n in nodes:
            for s in (*n.inputs, *n.outputs):
                if hasattr(s, "default_value"):
                    v = s.default_value
                    out[(n.name, s.identifier)] = tuple(v) if hasattr(v, "__len__") else v
        return out

    for wound_type, age, most in (("deep", "scabbed", 1), ("laceration", "scabbed", 3),
                                  ("laceration", "scarred", 1)):  # fmt: skip
        was = sockets()
        material.update(e.material, "cheek", wound_type, age=age)
        now = sockets()
        changed = [k for k in now if now[k] != was[k]]
        assert 1 <= len(changed) <= most, (wound_type, age, changed)
        expected = material.look("cheek", wound_type, age)
        for key in material.TABLED:
            got = material.value(e.material, key)
            assert got == pytest.approx(expected[key], abs=1e-6), (key, got, expected[key])


def test_unknown_age_is_refused(suzanne, wound):
    before = snapshot(suzanne)
    with pytest.raises(wound.WoundError, match="unknown age 'ancient'"):
        wound.add_wound(suzanne, suzanne["seed_face"], age="ancient")
    assert snapshot(suzanne) == before


def test_shape_module_is_deterministic_and_bounded():
    from conftest import bpy_free

    shape = bpy_free("shape")
    rng = np.random.default_rng(0)
    uv = rng.random((500, 2))
    for t in shape.OUTLINES:
        a = shape.outline(uv, t, 7)
        b = shape.outline(uv, t, 7)
        c = shape.outline(uv, t, 8)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
        assert not np.array_equal(a[0], c[0]), t  # another seed, another outline
        for x in a:
            assert x.dtype == np.float32 and x.min() >= 0.0 and x.max() <= 1.0
        rim = np.ones(len(uv), bool)
        assert all((x == 0).all() for x in shape.outline(uv, t, 7, rim))
    with pytest.raises(KeyError, match="unknown wound type"):
        shape.outline(uv, "bite", 1)


# ---------------------------------------------------------------------------------------------
# The halo (erythema / bruise) on the bundled head: soft, from the outline, no face edges


def head_wound(wound_type, level=3, point=(0.0451, -0.0873, 0.075), region="cheek", **props):
    """The bundled head with one wound on its left cheek (or at ``point``), a camera square on
    to it, and the faces' wound number per face (1 on the footprint)."""
    from conftest import open_fixture

    obj = open_fixture("head.blend", "Head")
    me = obj.data
    c = np.array([p.center[:] for p in me.polygons])
    face = int(np.argmin(np.linalg.norm(c - np.array(point), axis=1)))
    add(obj, face, level=level, wound_type=wound_type, region=region, **props)
    lv = np.empty(len(me.polygons), np.int32)
    me.attributes["Wound_level"].data.foreach_get("value", lv)
    size = float(np.ptp(c[lv >= 0], axis=0).max())
    stage(obj, face, 96, distance=2.2 * size)
    return obj, (lv >= 0).astype(np.int32)


def label_image(obj, wound, labels, inside, tmp_path, name):
    import importlib

    render_mod = importlib.import_module(f"{wound.__name__.rsplit('.', 1)[0]}.batching.render")
    path = tmp_path / f"{name}.exr"
    with render_mod.label_pass(obj, labels, None, "labels", inside=inside):
        render_mod.render_to(str(path), False)
    return render_mod.read_float_image(str(path))[::-1, :, 0] > 0.5


def cover_image(tmp_path, name, halo_only=False, scale=1):
    """The wound material's cover (the factor mixing the wound over the skin: its mask inside
    the outline, its halo round it), or its halo alone, rendered as a flat, linear emission."""
    nt = layer_tree()
    if halo_only:
        factor = nt.nodes["halo cover"].outputs[0]
    else:
        factor = nt.nodes["blend"].inputs[0].links[0].from_socket
    emit = nt.nodes.new("ShaderNodeEmission")
    nt.links.new(factor, emit.inputs["Color"])
    nt.links.new(emit.outputs[0], nt.nodes["output"].inputs[0])
    scene = bpy.context.scene
    scene.view_settings.view_transform = "Raw"
    scene.cycles.samples, width = 1, scene.cycles.filter_width
    scene.cycles.filter_width = 0.01  # one centred sample per pixel: no blend with the skin
    scene.render.resolution_percentage = 100 * scale
    try:
        return render(tmp_path, name, scale)[..., 0]
    finally:
        scene.render.resolution_percentage = 100
        scene.view_settings.view_transform = "Standard"
        scene.cycles.filter_width = width
        nt.nodes.remove(emit)
        nt.links.new(nt.nodes["blend"].outputs[0], nt.nodes["output"].inputs[0])


def grow_distance(seed, within):
    """Per pixel of ``within``: the number of 4-neighbour steps to the nearest pixel of
    ``seed`` (a large number where none is reached)."""
    dist = np.full(seed.shape, 10**6)
    reached = seed.copy()
    dist[reached] = 0
    for k in range(1, 200):
        grown = dilate(reached, 1) & within
        new = grown & ~reached
        if not new.any():
            break
        dist[new] = k
        reached = grown
    return dist


@pytest.mark.parametrize("wound_type", ["burn_partial", "deep"])
def test_halo_falls_off_from_the_outline_without_face_edges(wound, tmp_path, wound_type):
    """The rendered halo is strong next to the outline, well below that at the footprint's
    corners far from it, nothing at the footprint's edge, and smooth from pixel to pixel (no
    face-shaped tile or stair-stepped face edges)."""
    obj, labels = head_wound(wound_type)
    me = obj.data
    mask_v = np.empty(len(me.vertices), np.float32)
    me.attributes["Wound_mask"].data.foreach_get("value", mask_v)
    covered = label_image(obj, wound, labels, None, tmp_path, "footprint")
    inside = label_image(obj, wound, labels, mask_v, tmp_path, "outline")
    cover = cover_image(tmp_path, "cover")
    assert inside.sum() > 100 and covered.sum() > 2 * inside.sum(), (inside.sum(), covered.sum())
    halo_px = covered & ~inside
    d = grow_distance(inside, covered)
    near = halo_px & (d >= 2) & (d <= 4)
    reach = d[halo_px & (d < 10**6)]
    far = halo_px & (d >= np.percentile(reach, 85))
    h_near, h_far = np.median(cover[near]), np.percentile(cover[far], 90)
    assert h_near > 0.2, f"no halo next to the outline: {h_near:.2f}"
    assert h_far < 0.3 * h_near, f"the halo fills the footprint: {h_far:.2f} vs {h_near:.2f}"
    edge = covered & ~erode(covered, 1)
    assert np.percentile(cover[edge], 98) < 0.05, "the halo reaches the footprint's edge"
    # the halo alone, pixel to pixel over the footprint round the outline (at twice the
    # resolution: a smooth fall-off halves its steps, an edge keeps its own): no step
    halo = cover_image(tmp_path, "halo", halo_only=True, scale=2)
    away = erode(np.kron(covered & ~inside, np.ones((2, 2), bool)), 2)
    dy = np.abs(np.diff(halo, axis=0))[away[1:] & away[:-1]]
    dx = np.abs(np.diff(halo, axis=1))[away[:, 1:] & away[:, :-1]]
    step = max(dy.max(), dx.max())
    assert step < 0.2, f"a step of {step:.2f} between neighbouring pixels"


def test_halo_per_type_and_age(addon):
    """A cut gets a thin rim, a burn a wide erythema; a bruise goes purple, green, yellow."""
    from conftest import bpy_free

    material = importlib_material(addon)
    shape = bpy_free("shape")
    wid = {t: material.look("cheek", t)["p_halo_wid"] - shape.OUTLINES[t][1] for t in shape.HALO}
    assert wid["laceration"] < 0.5 * wid["burn_partial"]
    tint = {a: material.look("cheek", "deep", a)["p_halo_tint"][:3] for a in material.AGES}
    r, g, b = tint["clotted"]
    assert b > g and r > g, "a day-old bruise is purple"
    r, g, b = tint["scabbed"]
    assert g > r > b, "a bruise of some days is green"
    r, g, b = tint["granulating"]
    assert r > g > b and r - b > 0.3, "an old bruise is yellow-brown"
    burn = {a: material.look("cheek", "burn_partial", a)["p_halo_tint"][:3] for a in material.AGES}
    assert all(c[0] > c[1] and c[0] > c[2] for c in burn.values()), "a burn's erythema is red"


def importlib_material(addon):
    import importlib

    return importlib.import_module(f"{addon.__name__}.material")


def test_a_scar_is_not_a_crater(suzanne, wound):
    """At the scarred age the bed is all but flush (< 1 mm at its centre); fresh it is cut to
    the type's depth; the sidebar's age change sets it."""
    bpy.context.scene.unit_settings.scale_length = 0.1  # Suzanne at head size
    e = add(suzanne, suzanne["seed_face"], level=2, wound_type="deep", age="fresh")
    mod = (
        suzanne.modifiers["Wound_displace"]
        if "Wound_displace" in suzanne.modifiers
        else next(m for m in suzanne.modifiers if m.type == "DISPLACE")
    )
    mm = 1e-3 / bpy.context.scene.unit_settings.scale_length  # 1 mm in scene units
    assert -mod.strength > 3 * mm
    e.age = "scarred"
    assert 0 < -mod.strength < 1 * mm
    e.age = "granulating"
    assert 1 * mm < -mod.strength


@pytest.mark.parametrize("degrees", [0, 60, 90])
def test_a_long_laceration_is_a_slit_along_its_footprint(wound, degrees):
    """An aspect-3 laceration's outline (the vertices where W_mask >= 0.5) is a narrow slit,
    as long as most of its footprint's length along the wound's angle, at any angle."""
    import math

    obj, _ = head_wound("laceration", aspect=3.0, angle=math.radians(degrees), level_size=2.5)
    me = obj.data
    mask = np.empty(len(me.vertices), np.float32)
    me.attributes["Wound_mask"].data.foreach_get("value", mask)
    co = np.array([v.co[:] for v in me.vertices])[mask >= 0.5] * 1000.0  # mm
    s = np.linalg.svd(co - co.mean(0), compute_uv=False)
    extent = 4.0 * s / np.sqrt(len(co))  # about the full length of a uniform spread
    length_mm = obj.wounds[0].size_mm[0]
    assert extent[0] > 0.5 * length_mm, (extent, length_mm)
    assert extent[1] < 0.35 * extent[0], extent


# ---------------------------------------------------------------------------------------------
# Per type, on a flat patch seen square on (a sun straight above, an orthographic camera over
# the footprint): what a medical artist looks for, measured on the rendered pixels


def flat_wound(wound_type, aspect, size=160, samples=16):
    """A 6 cm grid of 0.5 mm quads (metres) with one wound in its middle, a camera square on to
    the footprint and a sun above. Returns the object, the render without the wound and with
    it, and the footprint's pixels inside the outline (``Wound cover`` > 0.5)."""
    from mathutils import Vector

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=120, y_subdivisions=120, size=0.06)
    obj = bpy.context.active_object
    skin = bpy.data.materials.new("Skin")
    skin.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (
        0.62, 0.36, 0.26, 1.0)  # fmt: skip
    obj.data.materials.append(skin)
    c = np.array([p.center[:] for p in obj.data.polygons])
    face = int(np.argmin(np.linalg.norm(c - np.array([0.0003, 0.0002, 0.0]), axis=1)))
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 0.045 if aspect > 1.5 else 0.03
    cam.location = (*c[face, :2], 0.1)
    cam.data.clip_start = 0.01  # not on the patch (0.1 below): a raised halo would be clipped
    scene.collection.objects.link(cam)
    scene.camera = cam
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = Vector((0.2, 0.1, 1.0)).to_track_quat("Z", "Y").to_euler()
    scene.collection.objects.link(sun)
    scene.world = bpy.data.worlds.new("World")
    scene.world.color = (0.3, 0.3, 0.3)
    scene.render.engine = "CYCLES"
    cy = scene.cycles
    cy.device, cy.samples, cy.use_denoising, cy.use_adaptive_sampling = "CPU", samples, False, False
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "16"
    return obj, face


def emitted(tmp_path, name, socket):
    """Material ``Wound``'s ``socket`` rendered as a flat, linear emission (one sample a pixel)."""
    nt = layer_tree()
    emit = nt.nodes.new("ShaderNodeEmission")
    nt.links.new(socket, emit.inputs["Color"])
    nt.links.new(emit.outputs[0], nt.nodes["output"].inputs[0])
    # Every other material black for the pass, so that the skin round the wound reads as 0
    # whatever light falls on it (not by its colour under the sun, nor by the near clip plane).
    unlit = []
    for m in bpy.data.materials:
        if m.name == "Wound" or m.node_tree is None:
            continue
        nodes = m.node_tree.nodes
        out = next(n for n in nodes if n.type == "OUTPUT_MATERIAL" and n.is_active_output)
        was = [link.from_socket for link in out.inputs["Surface"].links]
        black = m.node_tree.nodes.new("ShaderNodeEmission")
        black.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        m.node_tree.links.new(black.outputs[0], out.inputs["Surface"])
        unlit.append((m, out, black, was))
    scene = bpy.context.scene
    scene.view_settings.view_transform = "Raw"
    samples, width = scene.cycles.samples, scene.cycles.filter_width
    scene.cycles.samples, scene.cycles.filter_width = 1, 0.01
    try:
        return render(tmp_path, name)
    finally:
        scene.view_settings.view_transform = "Standard"
        scene.cycles.samples, scene.cycles.filter_width = samples, width
        nt.nodes.remove(emit)
        nt.links.new(nt.nodes["blend"].outputs[0], nt.nodes["output"].inputs[0])
        for m, out, black, was in unlit:
            m.node_tree.nodes.remove(black)
            for socket_was in was:
                m.node_tree.links.new(socket_was, out.inputs["Surface"])


def look_of(tmp_path, wound_type, age="fresh", aspect=2.0):
    """``(before, after, inside)``: the flat patch rendered without and with the wound, and
    its pixels inside the outline."""
    obj, face = flat_wound(wound_type, aspect)
    before = render(tmp_path, "before")
    e = add(obj, face, level=6, level_size=2.0, wound_type=wound_type, age=age, aspect=aspect,
            region="cheek")  # fmt: skip
    after = render(tmp_path, "after")
    nt = layer_tree()
    inside = emitted(tmp_path, "inside", nt.nodes["wound cover"].outputs[0])[..., 0] > 0.5
    assert inside.sum() > 400, "the wound fills too little of the view to judge"
    return before, after, inside, e


def luminance(rgb):
    return lab(rgb)[..., 0]


def anisotropy(img, inside):
    """Mean absolute difference between neighbours across the wound's long axis over that
    along it (> 1: stripes along the long axis), the long axis being the one ``inside`` spans
    further; on the image blurred by a 3 x 3 box (the render's noise is the same both ways)."""
    ys, xs = np.nonzero(inside)
    h, w = img.shape
    img = sum(img[1 + a : h - 1 + a, 1 + b : w - 1 + b] for a in (-1, 0, 1) for b in (-1, 0, 1))
    inside = erode(inside, 1)[1:-1, 1:-1]
    dy = np.abs(np.diff(img, axis=0))[inside[1:] & inside[:-1]].mean()
    dx = np.abs(np.diff(img, axis=1))[inside[:, 1:] & inside[:, :-1]].mean()
    return dy / dx if np.ptp(xs) > np.ptp(ys) else dx / dy


def components(mask):
    """Sizes of the 4-connected components of ``mask``."""
    label = np.zeros(mask.shape, np.int32)
    sizes = []
    for start in zip(*np.nonzero(mask), strict=True):
        if label[start]:
            continue
        sizes.append(0)
        todo = [start]
        label[start] = len(sizes)
        while todo:
            y, x = todo.pop()
            sizes[-1] += 1
            for ny, nx in ((y + 1, x), (y - 1, x), (y, x + 1), (y, x - 1)):
                if 0 <= ny < mask.shape[0] and 0 <= nx < mask.shape[1] and mask[ny, nx]:
                    if not label[ny, nx]:
                        label[ny, nx] = len(sizes)
                        todo.append((ny, nx))
    return np.array(sizes, dtype=np.int64)


def test_abrasion_shows_striae_pinpoint_bleeding_and_islands_without_a_white_rim(wound, tmp_path):
    before, after, inside, _ = look_of(tmp_path, "abrasion")
    lum = luminance(after)
    core = erode(inside, 2)
    # parallel striae along the wound's angle: the colour changes across the long axis far
    # more than along it
    ratio = anisotropy(lum, core)
    assert ratio > 1.8, f"no directional scratches: anisotropy {ratio:.2f}"
    # pinpoint bleeding: small dark-red dots, darker than the bed round them
    dark = core & (lum < np.median(lum[core]) - 12.0) & (after[..., 0] > 1.5 * after[..., 2])
    sizes = components(dark)
    dots = ((sizes >= 1) & (sizes <= 12)).sum()
    assert dots >= 6, f"{dots} pinpoint dots"
    # patchy epidermis loss: islands of intact skin inside the outline (the skin's hue and
    # lightness, within the halo's reddening: ΔE to the unwounded skin below 20)
    skin_like = core & (delta_e(before, after) < 20.0)
    share = skin_like.sum() / core.sum()
    assert 0.02 < share < 0.4, f"islands of intact skin: {share:.1%} of the wound"
    # no continuous white rim: the band just inside the outline is not paler than the skin
    band = inside & ~erode(inside, 3)
    paler = np.median(lum[band]) - np.median(luminance(before)[band])
    assert paler < 2.0, f"the margin is {paler:.1f} L* paler than the skin round it"


def test_an_older_abrasion_crusts_in_strips_along_its_striae(wound, tmp_path):
    _, after, inside, _ = look_of(tmp_path, "abrasion", age="scabbed")
    lum = luminance(after)
    core = erode(inside, 2)
    crust = lum < 25.0  # dark, dry crust
    assert 0.15 < crust[core].mean() < 0.8, f"crust covers {crust[core].mean():.0%}"
    ratio = anisotropy(lum, core)
    assert ratio > 1.5, f"the crust is not in strips along the scratches: {ratio:.2f}"


def display(linear):
    """Linear RGB to sRGB display values: ``render`` returns the 16-bit PNG's pixels as
    Blender loads them, linearised, where ``lab`` expects display values."""
    linear = np.clip(linear, 0.0, 1.0)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)


def test_a_full_burn_is_a_dry_eschar_with_char_waxy_patches_and_a_wide_erythema(wound, tmp_path):
    """Dry leathery eschar as a medical artist draws it: dark brown to grey-black leather in
    irregular plates blended softly into each other, split by thin dark fissures, charred black
    patches, a few soft dull waxy areas (no white flecks), filling the footprint (no ring),
    matte; no blood; an irregular margin and a wide erythema round it.
    L*a*b* of the display values."""
    before, after, inside, _ = look_of(tmp_path, "burn_full", aspect=1.0)
    c = lab(display(after))
    lum, chroma = c[..., 0], np.hypot(c[..., 1], c[..., 2])
    core = erode(inside, 2)
    black = (lum < 18.0) & core
    assert 0.05 < black.sum() / core.sum() < 0.4, f"charred: {black.sum() / core.sum():.0%}"
    char_patches = components(black)
    assert (char_patches >= 20).sum() >= 2, f"charred patches: {sorted(char_patches)[-4:]}"
    # a few dull, soft-edged waxy areas (yellow-tan to grey-white), not bright white specks
    # (flecks like broken glass or white paint)
    waxy = core & (lum > 40.0) & (chroma < 30.0)
    share = waxy.sum() / core.sum()
    assert 0.01 < share < 0.2, f"waxy areas: {share:.1%}"
    bright = (core & (lum > 70.0)).sum() / core.sum()
    assert bright < 0.003, f"white flecks in the eschar: {bright:.1%} of it above L* 70"
    patches = components(waxy)
    assert patches[patches >= 20].sum() > 0.6 * waxy.sum(), f"waxy specks: {sorted(patches)[-5:]}"
    blood = ((c[..., 1] > 35.0) & (lum < 50.0))[core].mean()
    assert blood < 0.01, f"a full burn does not bleed: {blood:.1%} blood-red"
    # dark leather, brown to grey-black, not a tan: the eschar between its char and waxy
    # areas (a light tan eschar, linear (0.36, 0.24, 0.13), reads L* 60, C* 25 here)
    leather = core & ~black & ~waxy
    assert np.median(lum[leather]) < 45.0, f"a light eschar: L* {np.median(lum[leather]):.1f}"
    assert np.median(chroma[leather]) < 20.0, f"a tan eschar: C* {np.median(chroma[leather]):.1f}"
    # the fissures between the plates: dark thin cracks, not bright gaps
    nt = layer_tree()
    fissure = emitted(tmp_path, "fissure", nt.nodes["fissures"].outputs[0])[..., 0] > 0.5
    fissure &= core & ~black
    assert 0.01 < fissure.sum() / core.sum() < 0.2, f"fissures: {fissure.sum() / core.sum():.1%}"
    plate = leather & ~dilate(fissure, 1)
    dark = np.median(lum[plate]) - np.median(lum[fissure])
    assert dark > 4.0, f"the fissures are {dark:.1f} L* darker than the plates"
    # the eschar fills its footprint: no dark ring round a lighter centre (its margin shades
    # through the lighter partial-thickness zone:
    # ``test_a_full_burn_shades_through_a_partial_zone_into_an_uneven_muted_hyperaemia``)
    centre = erode(inside, 8)
    margin = core & ~erode(inside, 6)
    lighter = np.median(lum[centre]) - np.median(lum[margin])
    assert lighter < 8.0, f"a ring: the centre is {lighter:.1f} L* lighter than the margin"
    # irregular plates, not an even cobblestone: at the scale of a few plates (a 9-pixel box
    # blur) the eschar still varies, in broad soft patches of char, leather and waxy tan (an
    # even eschar spreads ~2 L*)
    k = 9
    h, w = lum.shape
    blur = sum(lum[a : h - k + 1 + a, b : w - k + 1 + b] for a in range(k) for b in range(k))
    blur /= k * k
    inner = erode(core, k // 2)[k // 2 : h - k // 2, k // 2 : w - k // 2]
    assert blur[inner].std() > 5.0, f"an even eschar: blurred L* spread {blur[inner].std():.1f}"
    # an irregular margin: the outline's length against a circle's of the same area
    edge = (inside & ~erode(inside, 1)).sum()
    q = edge**2 / (4 * np.pi * inside.sum())
    assert q > 1.3, f"a round, smooth margin: {q:.2f}"
    # the erythema round it: skin visibly reddened over more than the burn's own area
    ring = (delta_e(display(before), display(after)) > 6.0) & ~dilate(inside, 1)
    assert ring.sum() > inside.sum(), f"erythema {ring.sum()} px round a {inside.sum()} px burn"
    # matte, dry: no wet sheen, no coat
    inputs = layer_tree().nodes["bsdf"].inputs
    rough = display(emitted(tmp_path, "rough", inputs["Roughness"].links[0].from_socket))[..., 0]
    assert np.median(rough[core]) > 0.8 and rough[core].min() > 0.6, "a glossy eschar"
    coat = display(emitted(tmp_path, "coat", inputs["Coat Weight"].links[0].from_socket))[..., 0]
    assert coat[core].max() < 0.05, f"a wet eschar: coat {coat[core].max():.2f}"


def test_a_partial_burn_shows_glossy_blisters_with_peeling_edges_on_a_moist_red_base(
    wound, tmp_path
):
    _, after, inside, _ = look_of(tmp_path, "burn_partial", aspect=1.0)
    c = lab(after)
    lum, chroma = c[..., 0], np.hypot(c[..., 1], c[..., 2])
    core = erode(inside, 2)
    nt = layer_tree()
    blister = emitted(tmp_path, "blister", nt.nodes["blister"].outputs[0])[..., 0] > 0.5
    blister &= core
    sizes = components(blister)
    # several, not one or two: a level-6 burn blisters in many places
    assert (sizes >= 15).sum() >= 3, f"blister domes: {sorted(sizes)[-5:]}"
    share = blister.sum() / core.sum()
    assert 0.08 < share < 0.6, f"blisters cover {share:.0%}"
    # clear fluid under a thin glossy roof: the base shows through, a little yellower (the
    # serum; an opaque beige roof, paler and far yellower, read as frogspawn: the
    # translucency is ``test_a_fresh_partial_burn_has_a_handful_of_large_translucent_blisters``)
    base = core & ~dilate(blister, 2)
    hue = np.degrees(np.arctan2(c[..., 2], c[..., 1]))  # 0 red, 90 yellow
    yellower = np.median(hue[blister]) - np.median(hue[base])
    assert 2.0 < yellower < 20.0, f"the blisters' hue is {yellower:.1f} degrees off the base's"
    rough = nt.nodes["bsdf"].inputs["Roughness"].links[0].from_socket
    roughness = emitted(tmp_path, "rough", rough)[..., 0]
    assert np.median(roughness[erode(blister, 1)]) < 0.15, "the blister roofs are not glossy"
    # peeling epidermis: pale shreds, most of them round the blisters' edges or the margin
    # (the glossy highlights on the domes' tops are the roofs', not shreds)
    pale = core & (lum > 70.0) & (chroma < 30.0) & ~erode(blister, 2)
    assert pale.mean() > 0.0 and 0.01 < pale.sum() / core.sum() < 0.3
    edges = (dilate(blister, 7) & ~erode(blister, 2)) | ~erode(inside, 10)  # (the peel band)
    assert (pale & edges).sum() > 0.5 * pale.sum(), "the pale shreds are not at the edges"
    # in soft sheets, not scattered white specks like confetti: judged on the sheets' own
    # factor (``peel``, flat; in the lit render the wet base's glints, a larger part of the
    # pale pixels with a handful of blisters, are specks too)
    peel = emitted(tmp_path, "peel", nt.nodes["peel"].outputs[0])[..., 0]
    peel = inside & (peel > 0.5 * peel[inside].max())
    sheets = components(peel)
    specks = sheets[sheets <= 6].sum() / max(int(peel.sum()), 1)
    assert peel.sum() > 20 and specks < 0.25, f"confetti: {specks:.0%} of {peel.sum()} px in specks"
    # a moist pink-red base
    assert np.median(c[..., 1][base]) > 25.0, "the base is not red"
    # domes, not flat discs or rings: the shading normal tilts across each blister (lit side,
    # shaded side, a highlight on top) while the base round them faces up
    dome = erode(blister, 1)
    spread = np.percentile(lum[dome], 95) - np.percentile(lum[dome], 5)
    assert spread > 15.0, f"flat blisters: L* spread {spread:.1f}"
    normal = nt.nodes["bsdf"].inputs["Normal"].links[0].from_socket
    tilt = display(emitted(tmp_path, "normal", normal))[..., 2]  # its z (facing up: 1)
    assert np.percentile(tilt[dome], 10) < 0.9 < np.median(tilt[base]), "the domes are not raised"


def test_a_scabbed_partial_burn_has_crusts_and_peeling_flakes(wound, tmp_path):
    """Days old, a partial burn is not a flat pink disc: amber-brown crust patches over part
    of it, the moist pink between them, and pale flakes of peeling epidermis."""
    _, after, inside, _ = look_of(tmp_path, "burn_partial", age="scabbed", aspect=1.0)
    c = lab(display(after))
    lum, chroma = c[..., 0], np.hypot(c[..., 1], c[..., 2])
    core = erode(inside, 2)
    hue = np.degrees(np.arctan2(c[..., 2], c[..., 1]))
    crust = core & (lum < 50.0) & (hue > 35.0)  # brown: darker and yellower than the base
    pink = core & (lum > 50.0) & (c[..., 1] > 20.0) & (hue < 40.0)
    flakes = core & (lum > 70.0) & (chroma < 20.0)
    share = {k: m.sum() / core.sum() for k, m in (("crust", crust), ("pink", pink),
                                                   ("flakes", flakes))}  # fmt: skip
    assert 0.15 < share["crust"] < 0.85 and share["pink"] > 0.1, share
    assert 0.01 < share["flakes"] < 0.25, share
    assert lum[core].std() > 8.0, f"an even disc: L* spread {lum[core].std():.1f}"


@pytest.mark.parametrize("tone", ["I", "III", "VI"])
def test_a_bruise_moves_purple_green_yellow_on_light_and_dark_skin(addon, tone):
    """The halo's colour over a skin-tone preset (the skin times the age's tint, by the age's
    strength), against the skin: visible (ΔE > 6) while the wound heals, bluer and purple in
    the first days, then greener, then yellower; on light and dark skin alike."""
    material = importlib_material(addon)
    skin_rgb = np.array(material.SKIN_TONES[tone][2][:3])

    def display(linear):
        linear = np.clip(linear, 0.0, 1.0)
        return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)

    base = lab(display(skin_rgb))
    shift = {}
    for age in ("fresh", "clotted", "scabbed", "granulating"):
        p = material.look("cheek", "deep", age, tone)
        tint, strength = np.array(p["p_halo_tint"][:3]), p["p_halo"]
        halo = skin_rgb * (1.0 - strength + strength * tint)
        shift[age] = lab(display(halo)) - base
        assert np.linalg.norm(shift[age]) > 6.0, (age, shift[age])
    hue = {a: np.degrees(np.arctan2(d[2], d[1])) % 360 for a, d in shift.items()}
    assert shift["clotted"][2] < -2.0 and shift["clotted"][2] < shift["fresh"][2], shift
    assert shift["scabbed"][1] < shift["clotted"][1] - 3.0, "no green after the purple"
    assert shift["granulating"][2] > shift["scabbed"][2] + 3.0, "no yellow-brown at the end"
    assert hue["fresh"] != hue["granulating"]


def test_a_slit_ends_where_its_lens_ends():
    """The laceration's noise breaks its width, not its length: no vertex past the lens's
    tips along the angle is cut or inside the outline, whatever the seed (a tip pushed out
    cut dark spurs into the coarse faces past the slit's ends)."""
    from conftest import bpy_free

    shape = bpy_free("shape")
    length = shape.OUTLINES["laceration"][0]
    g = np.linspace(0.0, 1.0, 161)
    uv = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    q_u = np.abs(uv[:, 0] * 2.0 - 1.0)
    for seed in range(40):
        mask, depth, _ = shape.outline(uv, "laceration", seed)
        assert q_u[depth > 0].max() <= length + 1e-6, seed
        assert q_u[mask >= 0.5].max() <= length + 1e-6, seed
        assert (mask >= 0.5).sum() > 50, seed  # still a slit


def test_a_scar_has_a_soft_margin_a_sheen_and_the_skins_colour(wound, tmp_path):
    """Fresh, the wound's cover steps from skin to wound within about a pixel; scarred (the
    sidebar's age) it blends over several, is smoother than the skin round it and is a pale
    version of the skin, not a wound colour."""
    before, _, inside, e = look_of(tmp_path, "deep", aspect=1.0)
    nt = layer_tree()

    def blend_width():
        cover = emitted(tmp_path, "cover", nt.nodes["open cover"].outputs[0])[..., 0]
        near = dilate(inside, 8) & ~erode(inside, 8)  # on the footprint, off its other faces
        partial = ((cover > 0.05) & (cover < 0.95) & near).sum()
        return partial / (inside & ~erode(inside, 1)).sum()

    sharp = blend_width()
    e.age = "scarred"
    soft = blend_width()
    assert soft > 2.0 * sharp and soft > 1.5, f"the scar's margin: {soft:.2f} vs {sharp:.2f}"
    rough = emitted(tmp_path, "rough", nt.nodes["bsdf"].inputs["Roughness"].links[0].from_socket)
    core = erode(inside, 3)
    assert np.median(rough[..., 0][core]) < 0.4, "a scar is smoother than skin"
    after = render(tmp_path, "scar")
    de = delta_e(before, after)[core]
    assert 3.0 < np.median(de) < 25.0, f"the scar against the skin: ΔE {np.median(de):.1f}"
    assert np.median(lab(after)[..., 0][core]) > np.median(lab(before)[..., 0][core]), "not pale"


def lit_from_above_and_removed(tmp_path, size: int):
    """The head's one wound rendered (``size``² px, 16 samples) lit from above the view, not
    head-on, so that a wall tilted by the cut shades dark: ``(after, before, inside)``, the
    render with the wound and after Remove Wound (CIE Lab), and the pixels the wound's colour
    covers (its ``wound cover`` emitted alone)."""
    from mathutils import Vector

    scene = bpy.context.scene
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.cycles.samples = 16
    cam, sun = scene.camera, bpy.data.objects["Sun"]
    bpy.context.view_layer.update()
    normal = cam.matrix_world.to_3x3() @ Vector((0.0, 0.0, 1.0))  # towards the camera
    towards = (normal + Vector((0.0, 0.0, 0.8))).normalized()  # from above, not head-on
    sun.rotation_euler = towards.to_track_quat("Z", "Y").to_euler()
    sun.data.energy = 3.0
    after = render(tmp_path, "after")
    nt = layer_tree()
    sun.hide_render, world = True, scene.world
    scene.world = None  # only the emission shows
    inside = emitted(tmp_path, "inside", nt.nodes["wound cover"].outputs[0])[..., 0] > 0.5
    sun.hide_render, scene.world = False, world
    bpy.ops.object.mode_set(mode="EDIT")
    assert bpy.ops.mesh.remove_wound() == {"FINISHED"}
    object_mode()
    before = render(tmp_path, "before")
    return lab(display(after)), lab(display(before)), inside


def test_a_laceration_is_one_unbroken_slit_without_ticks_on_its_edges(wound, tmp_path):
    """The demo's cut on the head's coarse cheek (aspect 3, 60°), lit from above: its dark
    red runs unbroken to both tips (a pale band across a tip broke it into dashes), and the
    skin just outside its outline has no dark ticks (a cut's walls, folded along the coarse
    faces past the slit's colour)."""
    import math

    head_wound("laceration", aspect=3.0, angle=math.radians(60), level_size=2.5)
    c_a, c_b, inside = lit_from_above_and_removed(tmp_path, 160)
    lum_a, lum_b = c_a[..., 0], c_b[..., 0]
    assert inside.sum() > 60, "the slit fills too little of the view to judge"
    red = inside & (lum_a < lum_b - 15.0)
    sizes = components(red)
    assert sizes.max() > 0.95 * sizes.sum(), f"the slit breaks into pieces: {sorted(sizes)[-4:]}"
    ys, xs = np.nonzero(inside)
    ry, rx = np.nonzero(red)
    axis = np.array([np.ptp(xs), np.ptp(ys)], float)
    reach = np.hypot(np.ptp(rx), np.ptp(ry)) / np.hypot(*axis)
    assert reach > 0.85, f"the red stops short of the tips: {reach:.0%} of the slit's length"
    near = dilate(inside, 6) & ~dilate(inside, 2)  # off the cut's own walls
    # darker and no redder: shadowed skin, not the cut's thin erythema
    greyer = np.hypot(c_a[..., 1], c_a[..., 2]) < np.hypot(c_b[..., 1], c_b[..., 2]) + 4.0
    ticks = near & (lum_a < lum_b - 10.0) & greyer
    # (the ticks made 181 of about 740 such pixels dark; the groove's shaded wall 53)
    assert ticks.sum() < 0.1 * near.sum(), f"dark ticks by the slit: {ticks.sum()} px"


@pytest.mark.parametrize("wound_type", ["deep", "laceration"])
def test_a_scar_is_matte_smooth_and_not_speckled_at_few_samples(wound, tmp_path, wound_type):
    """Scar tissue is smooth but not wet: a roughness a little below the skin's (0.45 on the
    patch), no coat; at 8 samples not speckled (its coat and
    wound-bed subsurface speckled it): within 2 L* of its converged render."""
    _, _, inside, e = look_of(tmp_path, wound_type, aspect=1.0 if wound_type == "deep" else 2.0)
    e.age = "scarred"
    inputs = layer_tree().nodes["bsdf"].inputs
    core = erode(inside, 3)
    rough = display(emitted(tmp_path, "rough", inputs["Roughness"].links[0].from_socket))[..., 0]
    assert 0.3 < np.median(rough[core]) < 0.45, f"scar roughness {np.median(rough[core]):.2f}"
    coat = display(emitted(tmp_path, "coat", inputs["Coat Weight"].links[0].from_socket))[..., 0]
    assert coat[core].max() < 0.05, f"a wet-looking scar: coat {coat[core].max():.2f}"
    scene = bpy.context.scene
    scene.cycles.samples = 8
    few = lab(display(render(tmp_path, "scar8")))[..., 0]
    scene.cycles.samples = 96
    many = lab(display(render(tmp_path, "scar96")))[..., 0]
    speckle = float(np.std((few - many)[core]))
    # (with its coat, wound-bed subsurface and full bump: 4.1 L* for a deep wound, 3.5 a cut)
    assert speckle < 2.0, f"a speckled scar at 8 samples: {speckle:.2f} L* from the converged one"


def test_the_demo_cut_does_not_cut_skin_beside_its_slit(wound):
    """The demo's cut (aspect 3, 60°, 2.5 mm levels on the head's cheek): the slit is narrower
    than the seed face, and a seed vertex beside it, cut to full depth, folded the skin into a
    dark tick on the slit's edge. No vertex outside the outline (``shape.outline``'s mask 0 at
    its chart coordinates) is cut deeper than a tenth of the depth."""
    import math

    shape = sys.modules[f"{wound.__name__.rsplit('.', 1)[0]}.shape"]
    obj, _ = head_wound("laceration", aspect=3.0, angle=math.radians(60), level_size=2.5)
    me = obj.data
    entry = obj.wounds[0]
    vg = obj.vertex_groups[f"{entry.name}_depth"]
    depth, member = np.zeros(len(me.vertices)), np.zeros(len(me.vertices), bool)
    for v in me.vertices:
        for g in v.groups:
            if g.group == vg.index:
                depth[v.index], member[v.index] = g.weight, True
    uv = np.zeros((len(me.loops), 2))
    me.uv_layers[f"{entry.name}_UV"].data.foreach_get("uv", uv.ravel())
    corner_vertex = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", corner_vertex)
    cut = np.nonzero(member)[0]
    vuv = np.zeros((len(me.vertices), 2))
    vuv[corner_vertex] = uv
    mask, _, _ = shape.outline(vuv[cut], "laceration", entry.face)
    outside = mask == 0.0
    assert outside.any() and (~outside).any()
    deepest = depth[cut][outside].max()
    assert deepest <= 0.1, f"skin beside the slit cut to {deepest:.2f} of the depth"


@pytest.mark.parametrize("wound_type", ["laceration", "deep"])
def test_a_wet_cut_has_no_mirror_like_spots(wound, tmp_path, wound_type):
    """Wet blood and a moist bed are glossy, not mirrors: at roughness 0.06 the walls and tips
    of a cut caught the key light as white flecks (like white paint). Its roughness stays at
    or above 0.25 (blisters' roofs, the one glossier layer, are a burn's), and its shallow
    margin is less wet than its bed."""
    _, _, inside, _ = look_of(
        tmp_path, wound_type, aspect=2.0 if wound_type == "laceration" else 1.0
    )
    nt = layer_tree()
    inputs = nt.nodes["bsdf"].inputs
    rough = display(emitted(tmp_path, "rough", inputs["Roughness"].links[0].from_socket))[..., 0]
    assert rough[inside].min() > 0.24, f"mirror-like spots: roughness {rough[inside].min():.2f}"
    assert inputs["Coat Roughness"].default_value >= 0.2
    coat = display(emitted(tmp_path, "coat", inputs["Coat Weight"].links[0].from_socket))[..., 0]
    margin = inside & ~erode(inside, 2)
    bed = erode(inside, 4)
    assert np.median(coat[margin]) < np.median(coat[bed]), "the margin is as wet as the bed"


def test_scars_differ_by_type(wound, tmp_path):
    """Each type heals to its own scar (the scarred age on the flat patch): a cut to a thin
    pale line along it, an abrasion to a faint patchy area, a deep wound to a pale depressed
    scar, a burn to an irregular mottled one (pink-red cords, hyper- and hypopigmented
    patches). Measured on the pixels the scar visibly changes (ΔE > 3 to the unwounded
    render) and on its shading normal."""
    stats = {}
    for wound_type in ("laceration", "abrasion", "deep", "burn_partial", "burn_full"):
        aspect = 2.5 if wound_type in ("laceration", "abrasion") else 1.0
        before, after, inside, _ = look_of(tmp_path, wound_type, "scarred", aspect)
        de = delta_e(display(before), display(after))
        seen = (de > 3.0) & dilate(inside, 3)
        ys, xs = np.nonzero(seen)
        ev = np.linalg.eigvalsh(np.cov(np.stack([xs, ys]).astype(float)))
        c = lab(display(after))
        normal = layer_tree().nodes["bsdf"].inputs["Normal"]
        tilt = display(emitted(tmp_path, "normal", normal.links[0].from_socket))[..., 2]
        margin = dilate(inside, 2) & ~erode(inside, 4)
        stats[wound_type] = {
            "elongation": float(np.sqrt(ev[1] / ev[0])),
            "de": float(np.median(de[seen])),
            "seen": float(seen.sum() / inside.sum()),
            "a_spread": float(c[..., 1][seen].std()),
            "l_spread": float(c[..., 0][seen].std()),
            "tilt": float(np.percentile(tilt[margin], 10)),
        }
    lac, abr, deep = stats["laceration"], stats["abrasion"], stats["deep"]
    # (the one pale disc every type healed to: a cut's scar 9.4 long for 1 wide, a burn's a*
    # spread 3.0 as a deep wound's 3.1, an abrasion's ΔE 0.89 of a deep wound's)
    assert lac["elongation"] > 12.0, f"a cut's scar is not a thin line: {lac['elongation']:.1f}"
    # a full burn's scar mottled red (its plaques), a partial burn's by its pigment
    # (``test_a_full_burns_scar_is_raised_and_red_a_partial_burns_flatter_and_mostly_pigment``)
    for burn, key, k in (("burn_partial", "l_spread", 1.3), ("burn_full", "a_spread", 1.6)):
        spread = stats[burn][key] / deep[key]
        assert spread > k, f"a {burn} scar is not mottled: {key} {spread:.2f} of a deep one's"
    assert abr["de"] < 0.8 * deep["de"], f"an abrasion's scar is not faint: ΔE {abr['de']:.1f}"
    assert abr["l_spread"] > 4.0, f"an abrasion's scar is not patchy: L* {abr['l_spread']:.1f}"
    # a deep wound's scar sunk below the skin: its margin slopes (the normal tilts) more than
    # an abrasion's or a cut's
    assert deep["tilt"] < min(abr["tilt"], lac["tilt"]) - 0.02, stats


def test_an_abrasions_striae_stand_out_in_cycles_at_8_samples(wound, tmp_path):
    """At a preview's 8 samples the striae still read as scratches along the angle, not a red
    patch: the gradient across the long axis is well over that along it."""
    obj, face = flat_wound("abrasion", 2.0, size=160, samples=8)
    add(obj, face, level=6, level_size=2.0, wound_type="abrasion", aspect=2.0, region="cheek")
    after = render(tmp_path, "after8")
    nt = layer_tree()
    inside = emitted(tmp_path, "inside", nt.nodes["wound cover"].outputs[0])[..., 0] > 0.5
    ratio = anisotropy(luminance(after), erode(inside, 2))
    assert ratio > 2.4, f"faint striae at 8 samples: anisotropy {ratio:.2f}"


def test_an_abrasions_striae_run_straight_on_the_curved_head_in_eevee(wound, tmp_path):
    """On the head's curved cheek, in EEVEE (a few samples), the striae run one way along the
    angle and do not curl into loops (finer striae aliased into wavy loops): the luminance
    gradient's direction is coherent over the wound (the resultant length of its doubled
    angles, weighted by its magnitude, 1 for parallel stripes, 0 for loops or noise)."""
    obj, _ = head_wound("abrasion", aspect=2.5, angle=0.6)
    scene = bpy.context.scene
    cam = scene.camera  # closer than ``head_wound``'s framing: the wound fills the view
    face = obj.wounds[0].face
    centre = obj.matrix_world @ obj.data.polygons[face].center
    cam.location = centre + (cam.location - centre) * 0.5
    bpy.data.objects["Sun"].data.energy = 0.7  # not overexposed in EEVEE
    scene.render.resolution_x = scene.render.resolution_y = 160
    nt = layer_tree()
    inside = emitted(tmp_path, "inside", nt.nodes["wound cover"].outputs[0])[..., 0] > 0.5
    scene.render.engine = "BLENDER_EEVEE"
    scene.eevee.taa_render_samples = 4
    lum = luminance(display(render(tmp_path, "eevee")))
    gy, gx = np.gradient(lum)
    core = erode(inside, 3)
    assert core.sum() > 300, "the abrasion fills too little of the view to judge"
    mag = np.hypot(gx, gy)[core]
    theta = np.arctan2(gy, gx)[core]
    coherence = abs(np.sum(mag * np.exp(2j * theta))) / np.sum(mag)
    assert coherence > 0.5, f"the striae curl: gradient coherence {coherence:.2f}"


def test_a_scabbed_deep_wound_has_a_thin_soft_halo_not_a_dark_smudge(wound, tmp_path):
    """Days old, a deep wound's halo is a thin, soft erythema / bruise band: the skin visibly
    darkened round the outline covers well under the wound's own area."""
    before, after, inside, _ = look_of(tmp_path, "deep", age="scabbed", aspect=1.0)
    c_b, c_a = lab(display(before)), lab(display(after))
    outside = dilate(inside, 20) & ~dilate(inside, 1)
    dark = outside & (c_a[..., 0] < c_b[..., 0] - 4.0)
    share = dark.sum() / inside.sum()
    assert share < 0.35, f"a dark smudge round the wound: {share:.0%} of its area"


def test_a_fresh_partial_burn_has_a_handful_of_large_translucent_blisters(wound, tmp_path):
    """Not frogspawn: a level-6 partial burn raises a handful of blisters of varied size, each
    a thin glossy roof over clear fluid, through which the pink-red base shows (the blister's
    albedo keeps most of the base's redness, not an opaque beige), with a pale rim where the
    roof lifts off the base (the albedo paler at a blister's edge than at its top). Measured on
    the blister cover (``blister`` > 0.5) and the flat albedo (the BSDF's base colour)."""
    _, _, inside, _ = look_of(tmp_path, "burn_partial", aspect=1.0)
    nt = layer_tree()
    core = erode(inside, 2)
    blister = emitted(tmp_path, "blister", nt.nodes["blister"].outputs[0])[..., 0] > 0.5
    blister &= core
    sizes = np.sort(components(blister))
    domes = sizes[sizes >= 15]
    assert 2 <= len(domes) <= 6, f"{len(domes)} blisters (sizes {sizes[-10:]})"
    assert domes.max() > 2.0 * domes.min(), f"blisters of one size: {domes}"
    assert np.median(domes) > 0.015 * core.sum(), f"small blisters: {domes} in {core.sum()} px"
    albedo = nt.nodes["bsdf"].inputs["Base Color"].links[0].from_socket
    c = lab(display(emitted(tmp_path, "albedo", albedo)))
    base = core & ~dilate(blister, 2)
    red = np.median(c[..., 1][erode(blister, 2)]) / np.median(c[..., 1][base])
    assert red > 0.72, f"opaque blisters: {red:.0%} of the base's a*"
    rim = blister & ~erode(blister, 2)
    top = erode(blister, 3)
    paler = np.median(c[..., 0][rim]) - np.median(c[..., 0][top])
    assert paler > 3.0, f"no pale rim where the roof lifts: {paler:.1f} L*"


def test_a_full_burn_shades_through_a_partial_zone_into_an_uneven_muted_hyperaemia(wound, tmp_path):
    """Not a hard dark disc in a bright red ring: the eschar's margin shades through a
    partial-thickness zone (a band just inside the outline, lighter and redder than the
    eschar's centre), and the zone of hyperaemia round it is uneven and less saturated (its
    chroma raised little over the skin's, its ΔE to the unwounded skin varying round it)."""
    before, after, inside, _ = look_of(tmp_path, "burn_full", aspect=1.0)
    c_b, c_a = lab(display(before)), lab(display(after))
    band = inside & ~erode(inside, 4)
    centre = erode(inside, 8)
    redness = np.median(c_a[..., 1][band])
    assert redness > 15.0, f"the margin is eschar, not a pink-red partial zone: a* {redness:.1f}"
    lighter = np.median(c_a[..., 0][band]) - np.median(c_a[..., 0][centre])
    assert lighter > 15.0, f"a dark disc to its edge: the margin {lighter:.1f} L* over the centre"
    ring = dilate(inside, 10) & ~dilate(inside, 2)
    chroma = np.hypot(c_a[..., 1], c_a[..., 2]) - np.hypot(c_b[..., 1], c_b[..., 2])
    assert np.median(chroma[ring]) < 12.0, f"a saturated ring: C* +{np.median(chroma[ring]):.1f}"
    de = delta_e(display(before), display(after))[ring]
    assert de.std() / de.mean() > 0.33, f"a uniform ring: ΔE varies {de.std() / de.mean():.2f}"


def test_a_fresh_deep_wounds_fat_is_pale_rounded_glistening_lobules_in_its_depth(wound, tmp_path):
    """Not yellow paint flecks round the crater: where the bed reaches the subcutis, the fat
    shows as yellow lobules (the albedo light and clearly yellow: C* 40-65, hue 70-95°; at
    C* 35 they read as white rice grains), rounded (each
    a compact blob), glistening (low roughness), in the bed's depth only (none where the
    crater is shallow), and partly covered (they fill only part of the deep bed)."""
    _, _, inside, _ = look_of(tmp_path, "deep", aspect=1.0)
    inputs = layer_tree().nodes["bsdf"].inputs
    core = erode(inside, 4)  # (inside the pale cut epidermis of the rim)
    c = lab(display(emitted(tmp_path, "albedo", inputs["Base Color"].links[0].from_socket)))
    hue = np.degrees(np.arctan2(c[..., 2], c[..., 1]))
    chroma = np.hypot(c[..., 1], c[..., 2])
    # yellow, light and clearly coloured
    fat = core & (hue > 55.0) & (hue < 110.0) & (c[..., 0] > 55.0) & (chroma > 22.0)
    assert fat.sum() > 0.01 * core.sum(), f"no fat: {fat.sum()} px"
    depth = emitted(tmp_path, "depth", layer_tree().nodes["depth"]
                    .outputs["Fac"])[..., 0]  # fmt: skip
    shallow = np.percentile(depth[fat], 10)
    assert shallow > 0.35, f"fat in the crater's walls: at depth {shallow:.2f}"
    deep_bed = core & (depth > 0.5)
    assert fat.sum() < 0.7 * deep_bed.sum(), "the fat is bare: no blood or fascia over it"
    lum_f, chroma_f, hue_f = (float(np.median(x[fat])) for x in (c[..., 0], chroma, hue))
    assert lum_f > 65.0 and 40.0 < chroma_f < 65.0 and 70.0 < hue_f < 95.0, (
        f"not the yellow of fat: L* {lum_f:.1f}, C* {chroma_f:.1f}, hue {hue_f:.0f}°"
    )
    sizes = components(fat)
    blobs = sizes[sizes >= 8]
    assert len(blobs) >= 2 and blobs.sum() > 0.6 * fat.sum(), f"flecks: {sorted(sizes)[-8:]}"
    rough = display(emitted(tmp_path, "rough", inputs["Roughness"].links[0].from_socket))[..., 0]
    assert np.median(rough[erode(fat, 1) | (fat & ~dilate(~fat, 1))]) < 0.35, "dull fat"


def runs(line):
    """Lengths of the runs of True and of False inside a bool line (its two ends dropped)."""
    edges = np.flatnonzero(np.diff(line.astype(np.int8))) + 1
    lengths = np.diff(edges)
    first_on = bool(line[edges[0]]) if len(edges) else False
    on = lengths[0::2] if first_on else lengths[1::2]
    off = lengths[1::2] if first_on else lengths[0::2]
    return on, off


def abrasion_stria(tmp_path):
    """A flat abrasion's ``stria`` factor per pixel and the pixels well inside its outline
    (``core``), turned so that its long axis runs along x, with the core's rows and columns."""
    _, _, inside, _ = look_of(tmp_path, "abrasion")
    nt = layer_tree()
    stria = emitted(tmp_path, "stria", nt.nodes["stria"].outputs[0])[..., 0]
    core = erode(inside, 3)
    ys, xs = np.nonzero(core)
    if np.ptp(xs) < np.ptp(ys):  # the long axis along x
        stria, core = stria.T, core.T
        ys, xs = xs, ys
    return stria, core, ys, xs


def test_an_abrasions_striae_vary_in_spacing_width_length_and_strength(wound, tmp_path):
    """Not a comb: the scratches (the ``stria`` factor, flat) vary in their spacing and width
    across the abrasion, in their length along it, and in their strength. Measured on lines
    across the long axis (the widths of the striae and of the gaps between them) and along it
    (the strokes' lengths): coefficients of variation."""
    stria, core, ys, xs = abrasion_stria(tmp_path)
    on = stria > 0.25
    widths, gaps, lengths = [], [], []
    for x in range(xs.min() + 4, xs.max() - 4, 4):
        rows = np.flatnonzero(core[:, x])
        w, g = runs(on[rows[0] : rows[-1] + 1, x])
        widths += list(w)
        gaps += list(g)
    for y in range(ys.min() + 2, ys.max() - 2, 2):
        cols = np.flatnonzero(core[y])
        lengths += list(runs(on[y, cols[0] : cols[-1] + 1])[0])
    cv = {k: float(np.std(v) / np.mean(v)) for k, v in (("width", widths), ("gap", gaps),
                                                           ("length", lengths))}  # fmt: skip
    strength = stria[on & core]
    cv["strength"] = float(np.std(strength) / np.mean(strength))
    assert cv["gap"] > 0.5 and cv["width"] > 0.45, f"evenly spaced striae: {cv}"
    assert cv["length"] > 0.5, f"strokes of one length: {cv}"
    assert cv["strength"] > 0.3, f"striae of one strength: {cv}"


def test_a_full_burns_scar_is_raised_and_red_a_partial_burns_flatter_and_mostly_pigment(
    wound, tmp_path
):
    """A hypertrophic (full-thickness) burn scar is raised in irregular plaques and bands and
    redder than the skin; a partial-thickness burn scar is flatter (its shading normal tilts
    far less) and milder (its colour change mostly pigment: lighter and darker, not redder).
    Measured inside the outline on the flat patch, the scarred age of each."""
    stats = {}
    for wound_type in ("burn_partial", "burn_full"):
        before, after, inside, _ = look_of(tmp_path, wound_type, "scarred", aspect=1.0)
        core = erode(inside, 2)
        c_b, c_a = lab(display(before)), lab(display(after))
        normal = layer_tree().nodes["bsdf"].inputs["Normal"]
        tilt = display(emitted(tmp_path, "normal", normal.links[0].from_socket))[..., 2]
        stats[wound_type] = {
            "relief": float(np.percentile(1.0 - tilt[core], 90)),
            "red": float(np.median(c_a[..., 1][core] - c_b[..., 1][core])),
            "pigment": float(np.median(np.abs(c_a[..., 0] - c_b[..., 0])[core])),
        }
    part, full = stats["burn_partial"], stats["burn_full"]
    assert full["relief"] > 2.0 * part["relief"], f"the partial burn's scar is as raised: {stats}"
    assert full["red"] > part["red"] + 4.0, f"the partial burn's scar is as red: {stats}"
    assert part["pigment"] > part["red"], f"the partial burn's scar is not mostly pigment: {stats}"


CHIN = (0.0, -0.097, 0.0124)  # the demo's deep wound (docs/demo_spec.json, "Gash")


def evaluated_tilt(obj):
    """Per triangle of the mesh: the cosine between its normal before and after the
    modifiers (the cut and the swelling)."""

    def normals(me):
        me.calc_loop_triangles()
        t = np.zeros(len(me.loop_triangles) * 3, np.int32)
        me.loop_triangles.foreach_get("vertices", t)
        co = np.zeros(len(me.vertices) * 3)
        me.vertices.foreach_get("co", co)
        co, t = co.reshape(-1, 3), t.reshape(-1, 3)
        n = np.cross(co[t[:, 1]] - co[t[:, 0]], co[t[:, 2]] - co[t[:, 0]])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    before = normals(obj.data)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    after = normals(ev.to_mesh())
    ev.to_mesh_clear()
    return (before * after).sum(1)


def test_the_demo_chin_crater_has_walls_its_faces_can_show(wound):
    """The demo's deep wound on the chin (level 2, 3 mm levels: a 6 mm crater over 2 mm
    faces). With the depth whole 0.3 outline units inside the outline, one ring of faces fell
    by 4.6 mm: edges at 74°, the rim's normals tilted into the crater, and the swelling and the
    smooth shading drew dark spikes round it. Its walls spread over two vertex spacings
    inside (``shape.WALL_SPAN``, up to 0.6 outline units): no edge steeper than 2.2 mm a mm
    (3.5 before) and at most 10 triangles tilted past 72° by the modifiers (24 before), none
    turned over."""
    obj, _ = head_wound("deep", level=2, point=CHIN, region="chin", level_size=3.0)
    me, entry = obj.data, obj.wounds[0]
    vg = obj.vertex_groups[f"{entry.name}_depth"]
    depth = np.zeros(len(me.vertices))
    for v in me.vertices:
        for g in v.groups:
            if g.group == vg.index:
                depth[v.index] = g.weight
    depth_mm = -obj.modifiers[entry.name].strength * 1000.0
    assert depth_mm > 4.0, f"the chin's crater is only {depth_mm:.1f} mm deep"
    co = np.array([v.co[:] for v in me.vertices]) * 1000.0
    e = np.array([ed.vertices[:] for ed in me.edges])
    drop = np.abs(depth[e[:, 0]] - depth[e[:, 1]]) * depth_mm
    slope = drop / np.linalg.norm(co[e[:, 0]] - co[e[:, 1]], axis=1)
    assert slope.max() < 2.2, f"a crater wall at {slope.max():.2f} mm a mm"
    tilt = evaluated_tilt(obj)
    assert tilt.min() > 0.0, "a face turned over by the cut"
    assert (tilt < 0.3).sum() <= 10, f"{(tilt < 0.3).sum()} triangles tilted past 72°"


def test_the_demo_chin_crater_has_no_dark_spikes_round_it(wound, tmp_path):
    """Lit from above, the skin just outside the demo chin crater's colour shows no dark
    spikes (its walls, tilted by the cut, shaded as skin where the per-pixel outline stopped
    short of the mesh's dip): the wound's colour reaches wherever the geometry dips
    (``p_follow_depth``), and the walls spread over the faces inside."""
    head_wound("deep", level=2, point=CHIN, region="chin", level_size=3.0)
    c_a, c_b, inside = lit_from_above_and_removed(tmp_path, 128)
    assert inside.sum() > 150, "the crater fills too little of the view to judge"
    near = dilate(inside, 5) & ~dilate(inside, 1)
    greyer = np.hypot(c_a[..., 1], c_a[..., 2]) < np.hypot(c_b[..., 1], c_b[..., 2]) + 4.0
    spikes = near & (c_a[..., 0] < c_b[..., 0] - 10.0) & greyer
    # (86 of 523 such pixels with the steep walls and the per-pixel outline alone; 39 of 613)
    assert spikes.sum() < 0.1 * near.sum(), f"dark spikes round the crater: {spikes.sum()} px"


def test_an_abrasions_scratches_are_short_strokes_of_varied_density_not_combed_stripes(
    wound, tmp_path
):
    """Not combed hair: an abrasion's scratches (the ``stria`` factor, flat) are strokes much
    shorter than the abrasion, most under a fifth of its length, and they lie denser in some
    places than in others (the share of stria pixels in 12-pixel blocks of the abrasion
    varies)."""
    stria, core, ys, xs = abrasion_stria(tmp_path)
    on = stria > 0.25
    lengths = []
    for y in range(ys.min() + 2, ys.max() - 2, 2):
        cols = np.flatnonzero(core[y])
        lengths += list(runs(on[y, cols[0] : cols[-1] + 1])[0])
    long = float(np.ptp(xs))
    p50, p90 = np.percentile(lengths, [50, 90]) / long
    blocks = [(y, x) for y in range(ys.min(), ys.max() - 11, 12)
              for x in range(xs.min(), xs.max() - 11, 12)]  # fmt: skip
    density = np.array([on[y : y + 12, x : x + 12].mean() for y, x in blocks
                        if core[y : y + 12, x : x + 12].all()])  # fmt: skip
    cv = float(density.std() / density.mean())
    # (the strokes at a third to a half of the abrasion's length: p90 0.33, density cv 0.40)
    assert p90 < 0.2, f"scratches the abrasion's length: p50 {p50:.2f}, p90 {p90:.2f} of it"
    assert p50 < 0.08, f"long scratches: p50 {p50:.2f} of the abrasion's length"
    assert cv > 0.6, f"scratches spread evenly over the abrasion: density cv {cv:.2f}"
