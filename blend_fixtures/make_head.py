"""A generated adult human head and neck, with its facial regions known by construction.

Run: ``.venv/bin/python blend_fixtures/make_head.py`` (writes ``blend_fixtures/head.blend``);
with ``--stats`` it prints the sizes and counts ``blend_fixtures/README.md`` lists, without bpy.

``make_head()`` is pure numpy (no ``bpy``): the skin is the zero level set of a signed distance
function built from ellipsoids, capsules and cones (cranium, forehead, brow ridge, eye sockets,
nose, cheekbones, lips, chin, jaw, ears, neck), meshed by surface nets on a regular grid (one
quad per grid edge the surface crosses), then relaxed along the surface so the quads are even.
The grid's bottom face cuts the neck: the skin is one closed surface apart from that one
boundary loop. Two closed eyeballs (UV spheres, iris and pupil as their own faces) sit in the
eye sockets. Every face gets a facial region (an index into ``addon/skin.REGIONS``, -1 off the
face) from where it lies, and ``skin`` = 1 on facial skin. Everything is deterministic.

Units are metres, +Z up, the face looks along -Y (Blender's front view). The chin (menton) is at
z = 0, the crown (vertex) at z = 0.23, the ear canals near y = 0.
"""

from __future__ import annotations

import pathlib
import sys
from typing import NamedTuple

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent

# Facial regions, in the order of ``addon/skin.REGIONS`` (checked by tests/test_head.py).
REGION_IDS = (
    "forehead",
    "temple",
    "eyelid",
    "nose",
    "nose_tip",
    "cheek",
    "upper_lip",
    "lower_lip",
    "chin",
    "jaw",
)
R = {name: i for i, name in enumerate(REGION_IDS)}

# Material slots of the mesh.
MATERIALS = ("Skin", "Eye", "Iris", "Pupil")

# Parts (what a face is), returned alongside the regions; ``skin`` is 1 only on FACE.
PARTS = ("face", "scalp", "ear", "neck", "eye_hidden", "mouth", "eyeball")
P = {name: i for i, name in enumerate(PARTS)}

VOXEL = 0.002  # grid step of the mesher, metres
NECK_CUT = -0.085  # z of the neck's cut
EYE_CENTRE = (0.032, -0.071, 0.115)  # right-left symmetric: x = +-0.032
EYE_RADIUS = 0.0120
CHIN_Z = 0.0
MOUTH_Z = 0.045  # stomion
HAIRLINE_Z = 0.188  # trichion
UPPER_VERMILION = ((0.0, -0.077, 0.0506), (0.0235, 0.027, 0.0058))  # ellipsoid: centre, radii
LOWER_VERMILION = ((0.0, -0.077, 0.0388), (0.0215, 0.028, 0.0076))

# Linear RGB of the vertex colour ``skin_colour`` the material ``Skin`` shows.
SKIN_RGB = (0.62, 0.36, 0.26)
LIP_RGB = (0.48, 0.18, 0.15)
BROW_RGB = (0.07, 0.045, 0.03)
HAIR_RGB = (0.16, 0.11, 0.08)  # a close-cropped scalp
FLUSH_RGB = (0.62, 0.26, 0.2)
MOUTH = (0.0, -0.106, MOUTH_Z)  # centre of the mouth line's slit
MOUTH_SLIT_RADII = (0.024, 0.014, 0.0018)  # its half width (the mouth's corners), depth, height


class Head(NamedTuple):
    """The head mesh as Blender stores polygons, and its labels per face."""

    positions: np.ndarray  # (N, 3) float64, metres
    face_offsets: np.ndarray  # (F + 1,) int64
    face_vertices: np.ndarray  # (C,) int64, counter-clockwise seen from outside
    material_index: np.ndarray  # (F,) int32, index into MATERIALS
    truth_region: np.ndarray  # (F,) int32, index into REGION_IDS, -1 off the face
    truth_skin: np.ndarray  # (F,) int32, 1 on facial skin
    part: np.ndarray  # (F,) int32, index into PARTS
    skin_colour: np.ndarray  # (N, 4) float32 linear RGBA per vertex: lips, brows, cropped hair


# ---------------------------------------------------------------------------------------------
# Signed distance primitives (negative inside). ``x, y, z`` are flat float64 arrays.


def _len(*c):
    return np.sqrt(sum(ci * ci for ci in c))


def ellipsoid(x, y, z, c, r):
    """Approximate distance to an axis-aligned ellipsoid (Quilez's bound), centre c, radii r."""
    px, py, pz = (x - c[0]) / r[0], (y - c[1]) / r[1], (z - c[2]) / r[2]
    k0 = _len(px, py, pz)
    k1 = _len(px / r[0], py / r[1], pz / r[2])
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def rot_ellipsoid(x, y, z, c, r, yaw=0.0, pitch=0.0, roll=0.0):
    """Ellipsoid rotated by yaw (about z), then pitch (about x), then roll (about y)."""
    u, v, w = _local(x, y, z, c, yaw, pitch, roll)
    return ellipsoid(u, v, w, (0.0, 0.0, 0.0), r)


def _local(x, y, z, c, yaw=0.0, pitch=0.0, roll=0.0):
    """Coordinates of the points in a frame at c turned by yaw, pitch and roll (inverse turn)."""
    u, v, w = x - c[0], y - c[1], z - c[2]
    if yaw:
        cs, sn = np.cos(yaw), np.sin(yaw)
        u, v = cs * u + sn * v, -sn * u + cs * v
    if pitch:
        cs, sn = np.cos(pitch), np.sin(pitch)
        v, w = cs * v + sn * w, -sn * v + cs * w
    if roll:
        cs, sn = np.cos(roll), np.sin(roll)
        w, u = cs * w + sn * u, -sn * w + cs * u
    return u, v, w


def sphere(x, y, z, c, r):
    return _len(x - c[0], y - c[1], z - c[2]) - r


def capsule(x, y, z, a, b, r):
    """Distance to the segment a-b, minus r."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    ba = b - a
    px, py, pz = x - a[0], y - a[1], z - a[2]
    t = np.clip((px * ba[0] + py * ba[1] + pz * ba[2]) / float(ba @ ba), 0.0, 1.0)
    return _len(px - t * ba[0], py - t * ba[1], pz - t * ba[2]) - r


def round_cone(x, y, z, a, b, ra, rb):
    """A cone between spheres (a, ra) and (b, rb) (Quilez's sdRoundCone)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    ba = b - a
    l2 = float(ba @ ba)
    rr = ra - rb
    a2 = l2 - rr * rr
    il2 = 1.0 / l2
    px, py, pz = x - a[0], y - a[1], z - a[2]
    yv = px * ba[0] + py * ba[1] + pz * ba[2]
    zv = yv - l2
    xx = _len(px * l2 - ba[0] * yv, py * l2 - ba[1] * yv, pz * l2 - ba[2] * yv) ** 2
    y2 = yv * yv * l2
    z2 = zv * zv * l2
    k = np.sign(rr) * rr * rr * xx
    d_b = np.sqrt(xx + z2) * il2 - rb
    d_a = np.sqrt(xx + y2) * il2 - ra
    d_m = (np.sqrt(xx * a2 * il2) + yv * rr) * il2 - ra
    return np.where(np.sign(zv) * a2 * z2 > k, d_b, np.where(np.sign(yv) * a2 * y2 < k, d_a, d_m))


def smin(a, b, k):
    """Smooth union (polynomial, blend width k)."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def smax(a, b, k):
    """Smooth intersection; smax(a, -b, k) subtracts b from a."""
    return -smin(-a, -b, k)


def smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


# ---------------------------------------------------------------------------------------------
# The head


def _eye_local(ax, y, z):
    """Mirrored point relative to the eye centre: (lateral, forward, up), lateral > 0 outward."""
    return ax - EYE_CENTRE[0], -(y - EYE_CENTRE[1]), z - EYE_CENTRE[2]


def _aperture(ax, y, z):
    """Angular signed distance (times radius) to the eyelids' opening, negative inside it."""
    qx, qf, qz = _eye_local(ax, y, z)
    az = np.arctan2(qx, qf)  # azimuth, lateral positive
    el = np.arctan2(qz, np.hypot(qx, qf))  # elevation
    a_med, a_lat = -1.05, 1.2
    ac, hw = 0.5 * (a_med + a_lat), 0.5 * (a_lat - a_med)
    s = (az - ac) / hw
    base = 0.06 * s  # lateral canthus a little higher
    bump = np.clip(1.0 - s * s, 0.0, 1.0)
    up = base + 0.44 * bump**0.75
    lo = base - 0.32 * bump**0.9
    dang = np.maximum(np.maximum(el - up, lo - el), (np.abs(s) - 1.0) * hw)
    return dang * _len(qx, qf, qz)


def head_sdf(x, y, z):
    """Signed distance to the skin (approximate, but a bound good enough for meshing)."""
    ax = np.abs(x)
    # cranium: vault, parietal breadth, the back of the skull
    d = ellipsoid(x, y, z, (0.0, 0.002, 0.142), (0.071, 0.093, 0.088))
    d = smin(d, ellipsoid(x, y, z, (0.0, 0.018, 0.155), (0.0715, 0.07, 0.07)), 0.02)
    d = smin(d, ellipsoid(x, y, z, (0.0, 0.03, 0.112), (0.064, 0.06, 0.062)), 0.02)
    # forehead: a broad flattened front
    d = smin(d, ellipsoid(x, y, z, (0.0, -0.04, 0.153), (0.06, 0.058, 0.05)), 0.02)
    # mid and lower face mass (maxilla, mandible)
    d = smin(d, ellipsoid(x, y, z, (0.0, -0.047, 0.08), (0.05, 0.052, 0.07)), 0.03)
    # zygomatic arches and cheekbones, cheek fat
    d = smin(d, capsule(ax, y, z, (0.047, -0.058, 0.099), (0.062, -0.01, 0.094), 0.006), 0.02)
    d = smin(d, ellipsoid(ax, y, z, (0.045, -0.064, 0.098), (0.016, 0.013, 0.01)), 0.015)
    d = smin(d, ellipsoid(ax, y, z, (0.036, -0.067, 0.083), (0.02, 0.017, 0.022)), 0.02)
    # mandible: ramus and body to the chin
    d = smin(d, capsule(ax, y, z, (0.044, -0.006, 0.075), (0.039, -0.013, 0.038), 0.0065), 0.02)
    d = smin(d, capsule(ax, y, z, (0.039, -0.013, 0.038), (0.015, -0.077, 0.011), 0.0065), 0.02)
    d = smin(d, ellipsoid(x, y, z, (0.0, -0.082, 0.014), (0.018, 0.013, 0.013)), 0.012)
    # brow ridge
    d = smin(d, capsule(ax, y, z, (0.0, -0.092, 0.132), (0.040, -0.083, 0.136), 0.006), 0.012)
    # eye socket hollow, then the lids over the eyeball, then the lids' opening
    d = smax(d, -sphere(ax, y, z, (0.031, -0.088, 0.115), 0.0145), 0.01)
    lid = sphere(ax, y, z, EYE_CENTRE, EYE_RADIUS + 0.0022)
    d = smin(d, lid, 0.004)
    r_eye = _len(ax - EYE_CENTRE[0], y - EYE_CENTRE[1], z - EYE_CENTRE[2])
    cut = np.maximum(_aperture(ax, y, z), (EYE_RADIUS - 0.0015) - r_eye)
    cut = np.maximum(cut, r_eye - (EYE_RADIUS + 0.007))
    d = smax(d, -cut, 0.0008)
    # nose: bridge, tip, alae, nostrils
    d = smin(
        d, round_cone(x, y, z, (0.0, -0.091, 0.121), (0.0, -0.111, 0.082), 0.0058, 0.0088), 0.006
    )
    d = smin(d, ellipsoid(x, y, z, (0.0, -0.099, 0.083), (0.0125, 0.012, 0.017)), 0.006)
    d = smin(d, ellipsoid(x, y, z, (0.0, -0.115, 0.078), (0.0095, 0.010, 0.009)), 0.006)
    d = smin(d, ellipsoid(ax, y, z, (0.0125, -0.104, 0.0735), (0.0068, 0.0085, 0.0066)), 0.007)
    d = smax(d, -ellipsoid(ax, y, z, (0.0068, -0.1085, 0.0665), (0.0031, 0.0052, 0.0026)), 0.0012)
    # nasolabial folds: soft creases from beside the alae to past the mouth corners
    fold = capsule(ax, y, z, (0.0205, -0.098, 0.071), (0.0305, -0.085, 0.04), 0.0012)
    d = smax(d, -fold, 0.004)
    # lips, following the dental arch; the mouth line between them
    d = smin(d, ellipsoid(x, y, z, (0.0, -0.079, 0.058), (0.029, 0.023, 0.013)), 0.01)
    d = smin(d, ellipsoid(x, y, z, *UPPER_VERMILION), 0.0035)
    d = smin(d, ellipsoid(x, y, z, *LOWER_VERMILION), 0.006)
    d = smax(d, -sphere(ax, y, z, (0.0245, -0.09, MOUTH_Z), 0.0028), 0.004)  # the corners
    d = smax(d, -capsule(x, y, z, (0.0, -0.1075, 0.0655), (0.0, -0.1085, 0.0565), 0.0022), 0.002)
    d = smax(d, -ellipsoid(x, y, z, MOUTH, MOUTH_SLIT_RADII), 0.0008)
    # ears
    d = smin(d, ear_sdf(ax, y, z), 0.004)
    # neck (the grid's bottom face cuts it)
    taper = 0.16 * np.clip(z + 0.01, 0.0, None)  # narrower up into the head
    rx, ry = 0.057 - taper, 0.056 - 0.5 * taper
    rn = _len(x / rx, (y - 0.012) / ry) - 1.0
    neck = np.maximum(rn * np.minimum(rx, ry), z - 0.09)
    # sternocleidomastoids from behind the ears to the sternum, the laryngeal prominence
    scm = np.minimum(
        capsule(ax, y, z, (0.048, 0.004, 0.05), (0.038, -0.022, -0.02), 0.0075),
        capsule(ax, y, z, (0.038, -0.022, -0.02), (0.014, -0.036, -0.1), 0.0078),
    )
    neck = smin(neck, scm, 0.012)
    neck = smin(neck, ellipsoid(x, y, z, (0.0, -0.0405, -0.026), (0.007, 0.0055, 0.011)), 0.008)
    d = smin(d, neck, 0.014)
    return d


EAR = dict(c=(0.068, 0.006, 0.099), yaw=-0.2, pitch=0.12)


def _disc(u, v, w, c, rv, rw, half, rounding):
    """A rounded elliptical disc in the v-w plane: outline radii rv, rw, half thickness in u."""
    d2 = (_len((v - c[1]) / rv, (w - c[2]) / rw) - 1.0) * min(rv, rw)
    du = np.abs(u - c[0]) - half
    return (
        _len(np.maximum(d2, 0.0), np.maximum(du, 0.0))
        + np.minimum(np.maximum(d2, du), 0.0)
        - rounding
    )


def ear_sdf(ax, y, z):
    """A simple ear: a disc with a rolled rim (helix) round a bowl, the antihelix, the concha,
    the tragus and the lobe, joined to the head at the front and flaring out at the back."""
    u, v, w = _local(ax, y, z, EAR["c"], yaw=EAR["yaw"], pitch=EAR["pitch"])
    # u: outward, v: backward, w: up
    e = _disc(u, v, w, (0.0075, 0.004, 0.0), 0.0155, 0.0295, 0.0048, 0.0018)
    e = smin(e, ellipsoid(u, v, w, (0.0015, -0.004, -0.002), (0.008, 0.009, 0.018)), 0.004)
    bowl = ellipsoid(u, v, w, (0.0152, 0.0035, 0.0045), (0.0078, 0.0118, 0.0212))
    e = smax(e, -bowl, 0.0012)
    anti = np.minimum(
        capsule(u, v, w, (0.0095, 0.0065, -0.012), (0.0095, 0.0085, 0.006), 0.0024),
        capsule(u, v, w, (0.0095, 0.0085, 0.006), (0.0093, 0.0005, 0.016), 0.002),
    )
    e = smin(e, anti, 0.0018)
    concha = ellipsoid(u, v, w, (0.0125, -0.0005, -0.006), (0.008, 0.0068, 0.0085))
    e = smax(e, -concha, 0.0015)
    e = smin(e, sphere(u, v, w, (0.0105, -0.0098, -0.0065), 0.003), 0.002)  # tragus
    return e


def ear_mask(ax, y, z):
    u, v, w = _local(ax, y, z, EAR["c"], yaw=EAR["yaw"], pitch=EAR["pitch"])
    return ellipsoid(u, v, w, (0.006, 0.004, 0.0), (0.02, 0.021, 0.035)) < 0.0


def sdf(p):
    p = np.asarray(p, dtype=np.float64)
    return head_sdf(p[..., 0], p[..., 1], p[..., 2])


# ---------------------------------------------------------------------------------------------
# Meshing


def _grid():
    lo = np.array([-0.096, -0.135, NECK_CUT])
    hi = np.array([0.096, 0.112, 0.245])
    n = np.ceil((hi - lo) / VOXEL).astype(int) + 1
    return lo, n


def sample_grid():
    """The distance on the grid: exact near the surface, interpolated from a coarse grid away.

    Grid faces whose four corners alternate in sign (two sheets through one face) would give a
    non-manifold edge; their outside corner nearest zero is moved just inside until none is left.
    """
    lo, n = _grid()
    step = 4
    nc = (n - 1) // step + 2
    cx = lo[0] + VOXEL * step * np.arange(nc[0])
    cy = lo[1] + VOXEL * step * np.arange(nc[1])
    cz = lo[2] + VOXEL * step * np.arange(nc[2])
    C = np.meshgrid(cx, cy, cz, indexing="ij")
    coarse = head_sdf(C[0].ravel(), C[1].ravel(), C[2].ravel()).reshape(tuple(nc))
    idx = np.meshgrid(*[np.arange(k) for k in n], indexing="ij")
    # trilinear interpolation of the coarse grid at every fine node
    g = [i / step for i in idx]
    i0 = [np.minimum(np.floor(gi).astype(int), nc[a] - 2) for a, gi in enumerate(g)]
    t = [gi - ii for gi, ii in zip(g, i0, strict=True)]
    f = np.zeros(tuple(n))
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                w = (
                    (t[0] if dx else 1 - t[0])
                    * (t[1] if dy else 1 - t[1])
                    * (t[2] if dz else 1 - t[2])
                )
                f += w * coarse[i0[0] + dx, i0[1] + dy, i0[2] + dz]
    band = np.abs(f) < 0.6 * step * VOXEL * np.sqrt(3.0) + 0.004
    pts = [lo[a] + VOXEL * idx[a][band] for a in range(3)]
    f[band] = head_sdf(*pts)
    _unambiguous(f)
    return lo, f


def _unambiguous(f):
    """Nudge grid values so no grid face has diagonally alternating signs (in place)."""
    for _ in range(100):
        s = f < 0.0
        bad = False
        for axis in range(3):
            o1, o2 = [(1, 2), (2, 0), (0, 1)][axis]
            a = s
            a00 = a
            a10 = np.roll(a, -1, o1)
            a11 = np.roll(a10, -1, o2)
            a01 = np.roll(a, -1, o2)
            amb = (a00 == a11) & (a10 == a01) & (a00 != a10)
            # no wrap-around faces
            sl = [slice(None)] * 3
            sl[o1] = slice(-1, None)
            amb[tuple(sl)] = False
            sl = [slice(None)] * 3
            sl[o2] = slice(-1, None)
            amb[tuple(sl)] = False
            if not amb.any():
                continue
            bad = True
            for i, j, k in np.argwhere(amb):
                corners = [(i, j, k)]
                for d1, d2 in ((1, 0), (1, 1), (0, 1)):
                    c = [i, j, k]
                    c[o1] += d1
                    c[o2] += d2
                    corners.append(tuple(c))
                # join the two sheets: the outside corner nearest zero goes inside, so every
                # pass only adds inside nodes and the loop ends
                outside = [c for c in corners if f[c] >= 0.0]
                c = min(outside, key=lambda c: f[c])
                f[c] = -1e-7
        if not bad:
            return
    raise RuntimeError("could not make the grid unambiguous")


def trilinear(arr, lo, p):
    """Values of the grid ``arr`` (step VOXEL from ``lo``) at points p (M, 3)."""
    g = (p - lo) / VOXEL
    i0 = np.clip(np.floor(g).astype(int), 0, np.array(arr.shape) - 2)
    t = g - i0
    out = np.zeros(len(p))
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                w = (
                    (t[:, 0] if dx else 1 - t[:, 0])
                    * (t[:, 1] if dy else 1 - t[:, 1])
                    * (t[:, 2] if dz else 1 - t[:, 2])
                )
                out += w * arr[i0[:, 0] + dx, i0[:, 1] + dy, i0[:, 2] + dz]
    return out


def surface_nets(f, lo, h):
    """Quads of the surface f = 0 (f < 0 inside), one per grid edge with a sign change.

    The grid's bottom layer (k = 0) is open: the surface ends there with its vertices on the
    plane z = lo[2]. Returns positions (V, 3), quads (Q, 4) counter-clockwise from outside.
    """
    nx, ny, nz = f.shape
    inside = f < 0.0
    cells = (nx - 1, ny - 1, nz - 1)
    ncell = cells[0] * cells[1] * cells[2]
    acc = np.zeros((ncell, 3))
    cnt = np.zeros(ncell)
    bot_acc = np.zeros((ncell, 3))
    bot_cnt = np.zeros(ncell)
    quads = []
    for axis in range(3):
        sl0 = [slice(None)] * 3
        sl1 = [slice(None)] * 3
        sl0[axis] = slice(0, -1)
        sl1[axis] = slice(1, None)
        a, b = f[tuple(sl0)], f[tuple(sl1)]
        ia, ib = inside[tuple(sl0)], inside[tuple(sl1)]
        cross = ia != ib
        idx = np.argwhere(cross)
        fa, fb = a[cross], b[cross]
        t = fa / (fa - fb)
        pt = lo + h * idx.astype(np.float64)
        pt[:, axis] += h * t
        # the edge belongs to the 4 cells around it
        o1, o2 = [(1, 2), (2, 0), (0, 1)][axis]
        cid = []
        for d1, d2 in ((0, 0), (1, 0), (1, 1), (0, 1)):
            c = idx.copy()
            c[:, o1] -= 1 - d1
            c[:, o2] -= 1 - d2
            ok = np.all((c >= 0) & (c < np.array(cells)), axis=1)
            flat = np.ravel_multi_index(tuple(np.clip(c, 0, np.array(cells) - 1).T), cells)
            np.add.at(acc, flat[ok], pt[ok])
            np.add.at(cnt, flat[ok], 1.0)
            if axis != 2:
                on_bottom = ok & (c[:, 2] == 0) & (idx[:, 2] == 0)
                np.add.at(bot_acc, flat[on_bottom], pt[on_bottom])
                np.add.at(bot_cnt, flat[on_bottom], 1.0)
            cid.append(np.where(ok, flat, -1))
        cid = np.stack(cid, axis=1)
        full = np.all(cid >= 0, axis=1)
        q = cid[full]
        flip = ~ia[cross][full]  # outside -> inside along +axis: the normal points -axis
        q[flip] = q[flip][:, ::-1]
        quads.append(q)
    quads = np.concatenate(quads)
    used = cnt > 0
    pos = acc[used] / cnt[used, None]
    bot = bot_cnt[used] > 0
    pos[bot] = bot_acc[used][bot] / bot_cnt[used][bot, None]
    remap = -np.ones(ncell, dtype=np.int64)
    remap[used] = np.arange(int(used.sum()))
    return pos, remap[quads]


class _Field:
    """The sampled distance and its gradient, trilinearly interpolated (one gather for all)."""

    def __init__(self, lo, f):
        self.lo = lo
        self.fg = np.stack([f, *np.gradient(f, VOXEL)], axis=-1)

    def sample(self, p):
        """(value, gradient) at points p (M, 3)."""
        g = (p - self.lo) / VOXEL
        i0 = np.clip(np.floor(g).astype(np.int64), 0, np.array(self.fg.shape[:3]) - 2)
        t = g - i0
        out = np.zeros((len(p), 4))
        for dx in (0, 1):
            wx = t[:, 0] if dx else 1.0 - t[:, 0]
            for dy in (0, 1):
                wy = t[:, 1] if dy else 1.0 - t[:, 1]
                for dz in (0, 1):
                    wz = t[:, 2] if dz else 1.0 - t[:, 2]
                    out += (wx * wy * wz)[:, None] * self.fg[
                        i0[:, 0] + dx, i0[:, 1] + dy, i0[:, 2] + dz
                    ]
        return out[:, 0], out[:, 1:]

    def grad(self, p):
        return self.sample(p)[1]

    def project(self, p, fixed_z, iters=2):
        """Newton steps onto f = 0; vertices with fixed_z stay in their z plane."""
        for _ in range(iters):
            f, g = self.sample(p)
            g[fixed_z, 2] = 0.0
            step = f / np.maximum((g * g).sum(1), 1e-12)
            step = np.clip(step, -0.5 * VOXEL, 0.5 * VOXEL)
            p = p - step[:, None] * g
        return p


def relax(pos, quads, field, iters=8):
    """Tangential Laplacian smoothing, projected back onto the surface after each step."""
    n = len(pos)
    e = np.concatenate([quads[:, [0, 1]], quads[:, [1, 2]], quads[:, [2, 3]], quads[:, [3, 0]]])
    # boundary edges: used once
    key = np.sort(e, axis=1)
    uniq, counts = np.unique(key, axis=0, return_counts=True)
    bedges = uniq[counts == 1]
    on_b = np.zeros(n, bool)
    on_b[bedges.ravel()] = True
    # interior vertices average all neighbours; boundary ones their boundary neighbours
    src = np.concatenate([e[:, 0], e[:, 1]])
    dst = np.concatenate([e[:, 1], e[:, 0]])
    keep = ~on_b[src]
    bsrc = np.concatenate([bedges[:, 0], bedges[:, 1]])
    bdst = np.concatenate([bedges[:, 1], bedges[:, 0]])
    src = np.concatenate([src[keep], bsrc])
    dst = np.concatenate([dst[keep], bdst])
    deg = np.bincount(src, minlength=n).astype(np.float64)
    p = pos.copy()
    for _ in range(iters):
        avg = np.zeros_like(p)
        for i in range(3):
            avg[:, i] = np.bincount(src, weights=p[dst, i], minlength=n) / deg
        g = field.grad(p)
        g[on_b, 2] = 0.0
        nrm = g / np.maximum(np.linalg.norm(g, axis=1), 1e-12)[:, None]
        delta = avg - p
        delta -= (delta * nrm).sum(1)[:, None] * nrm
        p = p + 0.6 * delta
        p = field.project(p, on_b)
    p[on_b, 2] = NECK_CUT
    return p


def uv_sphere(centre, radius, forward, rings=24, segments=32):
    """A closed UV sphere with its pole on ``forward``: quads, triangles at the two poles."""
    fwd = np.asarray(forward, float)
    fwd /= np.linalg.norm(fwd)
    up = np.array([0.0, 0.0, 1.0])
    side = np.cross(fwd, up)
    side /= np.linalg.norm(side)
    up = np.cross(side, fwd)
    th = np.pi * np.arange(1, rings) / rings  # polar angle from the front pole
    ph = 2.0 * np.pi * np.arange(segments) / segments
    T, PH = np.meshgrid(th, ph, indexing="ij")
    dirs = (
        np.cos(T)[..., None] * fwd
        + (np.sin(T) * np.cos(PH))[..., None] * side
        + (np.sin(T) * np.sin(PH))[..., None] * up
    ).reshape(-1, 3)
    pos = np.vstack([fwd, dirs, -fwd]) * radius + np.asarray(centre, float)
    faces = []
    polar = []
    s = segments
    for j in range(s):  # front cap
        faces.append([0, 1 + j, 1 + (j + 1) % s])
        polar.append(0)
    for i in range(rings - 2):
        for j in range(s):
            a = 1 + i * s + j
            b = 1 + i * s + (j + 1) % s
            faces.append([a, a + s, b + s, b])
            polar.append(i + 1)
    last = len(pos) - 1
    base = 1 + (rings - 2) * s
    for j in range(s):
        faces.append([base + j, last, base + (j + 1) % s])
        polar.append(rings - 1)
    # winding: check against the outward normal and flip all if needed
    f0 = faces[s + 3]
    a, b, c = pos[f0[0]], pos[f0[1]], pos[f0[2]]
    if np.cross(b - a, c - a) @ (a - np.asarray(centre)) < 0:
        faces = [f[::-1] for f in faces]
    return pos, faces, np.asarray(polar)


# ---------------------------------------------------------------------------------------------
# Labels


def face_labels(c, n):
    """(region, part) of faces with centroids c and unit normals n (skin faces only)."""
    x, y, z = c[:, 0], c[:, 1], c[:, 2]
    ax = np.abs(x)
    F = len(c)
    region = -np.ones(F, dtype=np.int32)
    part = np.full(F, P["scalp"], dtype=np.int32)

    # the face: in front of the ears and the hairline, above the jaw line
    hairline = HAIRLINE_Z - 14.0 * np.clip(ax - 0.02, 0.0, None) ** 2
    # the temples' hair in front, the sideburns down to the tragus, then in front of the ear
    front_limit = np.where(z > 0.095, -0.036, -0.014 + 0.25 * np.clip(0.095 - z, 0.0, None))
    z_jawline = 0.002 + 0.62 * np.clip(y + 0.084, 0.0, None)  # menton -> gonion
    facial = (z < hairline) & (y < front_limit) & (z > z_jawline) & (n[:, 2] > -0.75)
    facial &= (z > 0.0) | (y < -0.07)
    neck = ~facial & (z < 0.08) & ((z < z_jawline + 0.01) | (y > 0.02))
    part[neck] = P["neck"]
    part[facial] = P["face"]

    # regions on the face
    ex, ey, ez = EYE_CENTRE
    nose_w = 0.0085 + 0.24 * np.clip(0.125 - z, 0.0, None)
    in_nose = (ax < nose_w) & (z > 0.064) & (z < 0.127) & (y < -0.086)
    tip = _len(x, y + 0.116, (z - 0.077) * 1.1) < 0.0125
    # the eyelid: under the eye half an ellipse; above it the upper lid's skin up to the
    # eyebrow's lower edge (a superellipse across); the eyebrow and above it is forehead
    _, zb, half = brow_arc(np.clip(ax, 0.011, 0.054))
    brow_low = zb - half
    eye_dx = np.abs(ax - ex) / 0.021
    lower_lid = (z <= ez) & (eye_dx**2 + ((z - ez) / 0.0115) ** 2 < 1.0)
    upper_lid = (z > ez) & (eye_dx**4 + ((z - ez) / (brow_low - ez)) ** 2 < 1.0)
    in_eyelid = (lower_lid | upper_lid) & ~in_nose
    # nasolabial fold: from beside the ala to past the mouth corner
    fold_d = np.clip(0.072 - z, 0.0, 0.06)  # (curving round the mouth: out fast, then less)
    fold_x = 0.021 + 0.5 * fold_d - 4.0 * fold_d**2
    lips_x = fold_x
    r = np.full(F, R["cheek"], dtype=np.int32)
    r[z > brow_low] = R["forehead"]
    # the temple: beside the temporal line (the orbit's outer rim at the brow, curving out
    # towards the hairline) and above the zygomatic arch (from the orbit's outer rim back to
    # the ear's top, bowed up in the middle); each a smooth curve in the head's own space
    temporal_x = 0.047 + 8.0 * (z - 0.14) ** 2
    arch = smoothstep(-0.075, 0.0, y)
    arch_z = 0.101 + 0.007 * np.sin(np.pi * arch) - 0.003 * arch
    r[(ax > temporal_x) & (z > arch_z) & ~in_eyelid] = R["temple"]
    r[in_eyelid] = R["eyelid"]
    r[in_nose] = R["nose"]
    r[in_nose & tip] = R["nose_tip"]
    # the upper lip under the nose's base, which rises towards the alae
    below_nose = (z < 0.066 + 8.0 * ax**2) & (ax < lips_x)
    r[below_nose & (z >= MOUTH_Z)] = R["upper_lip"]
    # the lower lip: half an ellipse under the mouth line, to the mouth's corners (the mouth
    # slit's half width, 1 mm more) and down to the labiomental groove; the chin under and
    # beside it, its sides narrowing to the menton
    lower_sulcus = 0.026
    corner = MOUTH_SLIT_RADII[0] + 0.001
    lower = (z < MOUTH_Z) & (
        (ax / corner) ** 2 + ((MOUTH_Z - z) / (MOUTH_Z - lower_sulcus)) ** 2 < 1
    )
    r[lower] = R["lower_lip"]
    chin_x = 0.024 + 0.15 * (z - lower_sulcus)
    r[(z < MOUTH_Z) & ~lower & (ax < chin_x)] = R["chin"]
    # cheek / jaw: from the mouth's corner back along the mandible's body, rising towards its
    # angle (a parabola in depth)
    jaw_z = 0.044 + 2.5 * np.clip(y + 0.09, 0.0, None) ** 2
    jaw = (z < jaw_z) & ~(ax < lips_x) & (r == R["cheek"])
    r[jaw] = R["jaw"]
    r[(z < lower_sulcus) & ~lower & (ax >= chin_x)] = R["jaw"]
    region[facial] = r[facial]
    return region, part


def brow_arc(ax):
    """The eyebrow over the eye at ``|x|`` = ax: (t, its middle's z, its half height), t from 0
    at its medial end (|x| 11 mm) to 1 at its lateral end (|x| 54 mm)."""
    t = (ax - 0.011) / 0.043
    zb = 0.1355 + 0.005 * np.sin(np.pi * np.clip(t, 0.0, 1.0)) - 0.004 * t
    half = 0.0055 - 0.003 * np.clip(t, 0.0, 1.0)
    return t, zb, half


def vertex_colours(pos, quads, part):
    """Linear RGBA per skin vertex: skin, the lips' vermilion, eyebrows, a cropped scalp."""
    x, y, z = pos[:, 0], pos[:, 1], pos[:, 2]
    ax = np.abs(x)
    n = len(pos)
    col = np.tile(np.array(SKIN_RGB), (n, 1))

    def mix(c, rgb, w):
        return c + (np.asarray(rgb) - c) * w[:, None]

    # the scalp's share of each vertex's faces, spread a little so the hairline is soft
    corner = quads.ravel()
    scalp_face = np.repeat((part == P["scalp"]).astype(np.float64), 4)
    deg = np.bincount(corner, minlength=n)
    w = np.bincount(corner, weights=scalp_face, minlength=n) / deg
    for _ in range(6):
        per_face = w[quads].mean(axis=1)
        w = np.bincount(corner, weights=np.repeat(per_face, 4), minlength=n) / deg
    w *= smoothstep(0.06, 0.1, z)  # the neck and behind the ears' lobes stay bare
    col = mix(col, HAIR_RGB, 0.85 * w)
    # eyebrows: an arc above each eye, thick medially, thin laterally, broken into strands
    t, zb, half = brow_arc(ax)
    brow = 1.0 - smoothstep(0.55 * half, half, np.abs(z - zb))
    brow *= smoothstep(0.0, 0.12, t) * (1.0 - smoothstep(0.85, 1.0, t)) * (y < -0.05)
    strands = 0.5 + 0.5 * np.sin(2600.0 * (x + 0.35 * z)) * np.sin(1900.0 * z + 700.0 * ax)
    col = mix(col, BROW_RGB, brow * (0.75 + 0.25 * strands))
    # a little redness on the cheeks, the nose and the ears
    flush = np.exp(-(((ax - 0.042) / 0.014) ** 2 + ((z - 0.085) / 0.014) ** 2)) * (y < -0.05)
    flush += 0.7 * np.exp(
        -((x / 0.01) ** 2 + ((y + 0.115) / 0.012) ** 2 + ((z - 0.078) / 0.01) ** 2)
    )
    flush += 0.5 * ear_mask(ax, y, z)
    col = mix(col, FLUSH_RGB, 0.35 * np.clip(flush, 0.0, 1.0))
    # lash lines along the lids' margins, darker on the upper lid
    r_eye = _len(ax - EYE_CENTRE[0], y - EYE_CENTRE[1], z - EYE_CENTRE[2])
    margin = (1.0 - smoothstep(0.0, 0.0016, np.abs(_aperture(ax, y, z)))) * (
        r_eye < EYE_RADIUS + 0.004
    )
    upper = z > EYE_CENTRE[2] - 0.001
    col = mix(col, BROW_RGB, margin * np.where(upper, 0.85, 0.35))
    # the vermilion of the lips
    d = np.minimum(ellipsoid(x, y, z, *UPPER_VERMILION), ellipsoid(x, y, z, *LOWER_VERMILION))
    verm = (1.0 - smoothstep(0.0002, 0.0014, d)) * (y < -0.088)
    col = mix(col, LIP_RGB, 0.9 * verm)
    return np.hstack([col, np.ones((n, 1))]).astype(np.float32)


def make_head() -> Head:
    """The head: positions, polygons, materials and labels. Deterministic, bpy-free."""
    lo, f = sample_grid()
    pos, quads = surface_nets(f, lo, VOXEL)
    pos = relax(pos, quads, _Field(lo, f))
    # skin face centroids and normals
    cq = pos[quads].mean(axis=1)
    nq = np.cross(pos[quads[:, 2]] - pos[quads[:, 0]], pos[quads[:, 3]] - pos[quads[:, 1]])
    nq /= np.maximum(np.linalg.norm(nq, axis=1), 1e-12)[:, None]
    region, part = face_labels(cq, nq)
    ax, y, z = np.abs(cq[:, 0]), cq[:, 1], cq[:, 2]
    # ears, the hidden skin behind the eyeballs, the mouth's slit, the neck cut's ring
    earm = ear_mask(ax, y, z) & (ear_sdf(ax, y, z) < 0.0015)  # on the ear's own surface
    part[earm & (part != P["face"])] = P["ear"]
    part[earm] = P["ear"]
    r_eye = _len(ax - EYE_CENTRE[0], y - EYE_CENTRE[1], z - EYE_CENTRE[2])
    part[r_eye < EYE_RADIUS] = P["eye_hidden"]
    mouth = ellipsoid(cq[:, 0], y, z, MOUTH, MOUTH_SLIT_RADII) < 0.0008
    mouth &= (np.abs(z - MOUTH_Z) < 0.0018) & (nq[:, 2] ** 2 > 0.25)
    part[mouth & (part == P["face"])] = P["mouth"]
    region[part != P["face"]] = -1

    colours = [vertex_colours(pos, quads, part)]
    faces = [q for q in quads]
    offsets_list = [4] * len(quads)
    mat = [0] * len(quads)
    parts = list(part)
    regions = list(region)
    allpos = [pos]
    nbase = len(pos)
    for sx in (-1.0, 1.0):
        c = np.array([sx * EYE_CENTRE[0], EYE_CENTRE[1], EYE_CENTRE[2]])
        fwd = np.array([0.0, -1.0, 0.0])
        spos, sfaces, polar = uv_sphere(c, EYE_RADIUS, fwd)
        allpos.append(spos)
        colours.append(np.ones((len(spos), 4), dtype=np.float32))
        for fc, pr in zip(sfaces, polar, strict=True):
            faces.append(np.asarray(fc) + nbase)
            offsets_list.append(len(fc))
            mat.append(3 if pr < 2 else 2 if pr < 4 else 1)
            parts.append(P["eyeball"])
            regions.append(-1)
        nbase += len(spos)
    positions = np.vstack(allpos)
    face_vertices = np.concatenate(faces).astype(np.int64)
    offsets = np.concatenate([[0], np.cumsum(offsets_list)]).astype(np.int64)
    region = np.asarray(regions, dtype=np.int32)
    part = np.asarray(parts, dtype=np.int32)
    return Head(
        positions=positions,
        face_offsets=offsets,
        face_vertices=face_vertices,
        material_index=np.asarray(mat, dtype=np.int32),
        truth_region=region,
        truth_skin=(region >= 0).astype(np.int32),
        part=part,
        skin_colour=np.vstack(colours),
    )


def stats(head: Head) -> dict[str, object]:
    """The numbers ``blend_fixtures/README.md`` lists (sizes in metres, counts)."""
    off = head.face_offsets
    sizes = np.diff(off)
    cen = np.add.reduceat(head.positions[head.face_vertices], off[:-1], axis=0) / sizes[:, None]
    pos = head.positions

    def verts(mask):
        return np.unique(head.face_vertices[np.repeat(mask, sizes)])

    bare = ~np.isin(head.part, [P["ear"], P["neck"]])
    nxt = np.arange(len(head.face_vertices)) + 1
    nxt[off[1:] - 1] = off[:-1]
    fv = head.face_vertices
    edge = np.linalg.norm(pos[fv] - pos[fv[nxt]], axis=1)[
        np.repeat(head.part != P["eyeball"], sizes)
    ]
    qs = (0.01, 0.5, 0.99)
    chin = cen[head.truth_region == R["chin"], 2].min()
    return {
        "vertices": len(pos),
        "faces": len(sizes),
        "corners": len(head.face_vertices),
        "quads": int((sizes == 4).sum()),
        "triangles": int((sizes == 3).sum()),
        "crown_to_chin": float(pos[:, 2].max() - chin),
        "breadth": float(np.ptp(pos[verts(bare), 0])),
        "breadth_with_ears": float(np.ptp(pos[:, 0])),
        "depth_above_brow": float(np.ptp(pos[verts(bare & (cen[:, 2] > 0.13)), 1])),
        "skin_edge_length_p01_p50_p99": [round(float(q), 5) for q in np.quantile(edge, qs)],
        "regions": {name: int((head.truth_region == i).sum()) for i, name in enumerate(REGION_IDS)},
        "facial_skin_faces": int(head.truth_skin.sum()),
    }


# ---------------------------------------------------------------------------------------------
# Blender


def _material(bpy, name, colour, roughness, sss=0.0):
    m = bpy.data.materials.new(name)
    m.diffuse_color = (*colour, 1.0)
    m.use_nodes = True
    bsdf = m.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*colour, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    if sss:
        bsdf.inputs["Subsurface Weight"].default_value = sss
        bsdf.inputs["Subsurface Radius"].default_value = (1.0, 0.35, 0.2)
        bsdf.inputs["Subsurface Scale"].default_value = 0.002
    return m


def build_object(bpy, head: Head, name: str = "Head"):
    """A smooth-shaded mesh object ``name`` holding ``head``, with its materials and labels."""
    import runpy  # the one builder of a mesh object from arrays; it needs bpy

    new_object = runpy.run_path(str(HERE.parent / "scripts" / "blender_mesh.py"))["new_object"]
    obj = new_object(name, head.positions, head.face_offsets, head.face_vertices)
    me = obj.data
    me.validate(verbose=False)
    me.polygons.foreach_set("material_index", head.material_index)
    me.shade_smooth()
    for attr in ("truth_region", "truth_skin"):
        a = me.attributes.new(attr, "INT", "FACE")
        a.data.foreach_set("value", getattr(head, attr))
    colour = me.color_attributes.new("skin_colour", "FLOAT_COLOR", "POINT")
    colour.data.foreach_set("color", head.skin_colour.ravel())
    skin = _material(bpy, "Skin", SKIN_RGB, 0.45, sss=0.15)
    nodes = skin.node_tree.nodes
    attr = nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = "skin_colour"
    attr.location = (-300.0, 300.0)
    skin.node_tree.links.new(attr.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])
    eye = _material(bpy, "Eye", (0.72, 0.68, 0.64), 0.08)
    iris = _material(bpy, "Iris", (0.22, 0.15, 0.08), 0.1)
    pupil = _material(bpy, "Pupil", (0.01, 0.01, 0.01), 0.05)
    for m in (skin, eye, iris, pupil):
        me.materials.append(m)
    return obj


def main():
    import bpy

    head = make_head()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.filepaths.save_version = 0
    obj = build_object(bpy, head)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    path = HERE / "head.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), compress=True)
    me = obj.data
    print(
        f"head.blend: object {obj.name!r} vertices {len(me.vertices)} faces {len(me.polygons)} "
        f"corners {len(me.loops)} size {path.stat().st_size} bytes"
    )


if __name__ == "__main__":
    if "--stats" in sys.argv[1:]:
        for key, value in stats(make_head()).items():
            print(f"{key}: {value}")
    else:
        main()
    sys.exit(0)
