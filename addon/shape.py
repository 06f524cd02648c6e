"""A wound's outline and bed, per vertex, from its chart coordinates: no ``bpy``, numpy only.

The chart ``W_UV`` maps the wound's outermost box onto the unit square (its long side along the
wound's angle), so the outline is drawn in chart coordinates ``q = 2 * uv - 1`` (-1..1 on the
box). Each type has its own outline, broken by seeded value noise:

- abrasion: a broad, ragged patch, stretched along the angle;
- laceration: a narrow slit along the angle, pointed at its ends, with ragged edges;
- deep: a round crater with steep walls;
- partial burn: a broad, irregular "geographic" patch;
- full burn: the same, a little smaller and firmer at the margin.

``outline`` returns per vertex the wound's mask (1 inside the outline, 0 outside, a narrow
ramp across it), its depth fraction (the bed: steep walls for cuts and craters, shallow for
abrasions and burns, noisy) and the halo weight: 1 at the outline, falling off smoothly with
the distance from the outline (``HALO``: a thin rim for a cut, a wide erythema for a burn) to
0 well before the chart's box edge, so no face of the footprint's rim shows in it.
The add-on writes them as the vertex groups ``W_mask``, ``W_depth`` and ``W_halo``; the
material reads the same groups, so the geometry, the render and the mask follow one outline.
"""

from __future__ import annotations

import numpy as np

# type -> (half length along the angle, half width, margin noise amplitude, noise frequency,
#          wall steepness: the depth fraction reaches 1 this far inside the outline)
OUTLINES = {
    "abrasion": (0.80, 0.62, 0.22, 3.0, 0.35),
    "laceration": (0.84, 0.20, 0.30, 6.0, 1.0),
    "deep": (0.62, 0.58, 0.14, 3.5, 0.30),
    "burn_partial": (0.62, 0.56, 0.22, 2.5, 0.30),
    "burn_full": (0.56, 0.52, 0.26, 3.0, 0.25),
}

# a wall spans at least WALL_SPAN vertex spacings (estimated from the number of vertices on the
# chart's square: 2 / sqrt(n) chart units), up to WALL_MAX outline units: on faces as coarse as
# the crater (the demo's chin: a 6 mm crater over 2 mm faces) a wall 0.3 wide dropped one ring
# of faces by most of the depth, edges at 74 degrees, and shaded into dark spikes round it
# (wider than 0.6, the ring next to the seed's vertices, cut to full depth, fell steeply again)
WALL_SPAN = 2.0
WALL_MAX = 0.6

MASK_RAMP = 0.10  # half width of the mask's ramp across the outline, in outline units
# ... and at least this many chart units across a narrow outline, so a slit's mask reaches the
# vertices either side of it and the material's slit (gated by the mask) is not cut into dashes
MASK_RAMP_CHART = 0.06

# type -> the halo's width beyond the outline in chart units (q = 2 * uv - 1) for a fresh
# wound: a cut a thin red rim, blunt wounds a bruise, burns a wide erythema. The ages spread
# it by up to HALO_SPREAD_MAX (a bruise spreads and fades over days; ``material.AGE_LOOK``).
HALO = {
    "abrasion": 0.18,
    "laceration": 0.08,
    "deep": 0.16,
    "burn_partial": 0.40,
    "burn_full": 0.44,
}
HALO_SPREAD_MAX = 1.4
# the halo is whole where the box radius (q_u^4 + q_v^4)^(1/4) is below BOX_FADE[0] and 0
# from BOX_FADE[1] on, so it ends inside the footprint whatever its rim's faces look like
BOX_FADE = (0.80, 0.98)


def _hash(ix: np.ndarray, iy: np.ndarray, seed: int) -> np.ndarray:
    """A float in [0, 1) per lattice point (integer hash; the same on every machine)."""
    h = ix.astype(np.int64) * 374761393 + iy.astype(np.int64) * 668265263 + seed * 2654435761
    h = h & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    h = h ^ (h >> 16)
    return (h & 0xFFFFFF).astype(np.float64) / float(1 << 24)


_DX = np.array([[0], [1], [0], [1]], np.int64)  # the corners (0, 0), (1, 0), (0, 1), (1, 1)
_DY = np.array([[0], [0], [1], [1]], np.int64)


def value_noise(p: np.ndarray, seed: int) -> np.ndarray:
    """Smooth value noise of points ``p`` (N, 2), in [-1, 1]."""
    p = np.asarray(p, dtype=np.float64)
    i = np.floor(p)
    f = p - i
    f = f * f * (3.0 - 2.0 * f)
    ix, iy = i[:, 0].astype(np.int64), i[:, 1].astype(np.int64)
    # the four lattice corners of each point in one pass (a numpy call each costs as much as
    # a few thousand points' work)
    a, b, c, d = _hash(ix + _DX, iy + _DY, seed)
    x0 = a + (b - a) * f[:, 0]
    x1 = c + (d - c) * f[:, 0]
    return (x0 + (x1 - x0) * f[:, 1]) * 2.0 - 1.0


def fbm(p: np.ndarray, seed: int, octaves: int = 3) -> np.ndarray:
    """Fractal sum of ``value_noise``, about [-1, 1]."""
    total = np.zeros(len(p))
    amp, norm = 1.0, 0.0
    for k in range(octaves):
        total += amp * value_noise(np.asarray(p) * (2.0**k) + 17.0 * k, seed + 31 * k)
        norm += amp
        amp *= 0.5
    return total / norm


def outline_distance(uv: np.ndarray, wound_type: str, seed: int, widen: float = 0.0) -> np.ndarray:
    """Per point: < 1 inside the wound's outline, 1 on it, > 1 outside (noise-broken).
    ``widen``: a slit's half width grown by this many chart units at its middle (tapering to
    its tips)."""
    length, width, amp, freq, _ = OUTLINES[wound_type]
    q = np.asarray(uv, dtype=np.float64).reshape(-1, 2) * 2.0 - 1.0
    u, v = q[:, 0], q[:, 1]
    if wound_type == "laceration":
        # a slit: a lens pointed at both ends, its width varying raggedly along it (the
        # material draws the same lens per pixel). The noise breaks its width, not its
        # length: a tip pushed out along the angle would cut a spur into the coarse faces
        # past the slit's end
        a2 = (u / length) ** 2
        w = width * np.sqrt(np.clip(1.0 - a2, 1e-4, 1.0))
        w = w * (1.0 + amp * fbm(q * freq, seed)) + widen * np.sqrt(np.clip(1.0 - a2, 0.0, 1.0))
        return np.sqrt(a2 + (v / np.maximum(w, 1e-3)) ** 2)
    r = np.sqrt((u / length) ** 2 + (v / width) ** 2)
    ang = np.arctan2(v / width, u / length)
    ring = np.stack([np.cos(ang), np.sin(ang)], 1) * freq * 0.5
    return r * (1.0 + amp * fbm(ring, seed)) + 0.5 * amp * fbm(q * freq * 1.5, seed + 3) * r


def smoothstep(x: np.ndarray) -> np.ndarray:
    """3x^2 - 2x^3 of ``x`` clipped to 0..1 (Blender's Map Range, smooth step)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def grown_distance(q: np.ndarray, wound_type: str, grow: float) -> np.ndarray:
    """Per point ``q`` (chart coordinates, -1..1): 1 on the type's plain outline (the
    ellipse, or the lens of a slit) grown by ``grow`` chart units, < 1 inside it. The material
    draws the same per pixel."""
    length, width = OUTLINES[wound_type][:2]
    length, width = length + grow, width + grow
    taper = 0.5 if wound_type == "laceration" else 0.0
    a2 = (q[:, 0] / length) ** 2
    w = np.maximum(width * np.maximum(1.0 - a2, 1e-4) ** taper, 1e-3)
    return np.sqrt(a2 + (q[:, 1] / w) ** 2)


def halo_inner(wound_type: str, grow: float) -> float:
    """``grown_distance`` on the plain outline across its width: where the halo is whole."""
    width = OUTLINES[wound_type][1]
    return width / (width + grow)


def box_fade(q: np.ndarray) -> np.ndarray:
    """1 well inside the chart's box, 0 from its ``BOX_FADE[1]`` radius on (fourth powers, as
    the material computes them)."""
    r4 = q[:, 0] ** 4 + q[:, 1] ** 4
    lo, hi = BOX_FADE[0] ** 4, BOX_FADE[1] ** 4
    return smoothstep((hi - r4) / (hi - lo))


def halo_weight(uv: np.ndarray, wound_type: str, seed: int, grow: float) -> np.ndarray:
    """The erythema / bruise per point: 1 on the outline, falling off smoothly with the
    distance from it to 0 at ``grow`` chart units beyond it (its reach broken by seeded noise),
    and to 0 before the chart box's edge."""
    q = np.asarray(uv, dtype=np.float64).reshape(-1, 2) * 2.0 - 1.0
    hd = grown_distance(q, wound_type, grow) * (1.0 + 0.12 * fbm(q * 3.0, seed + 23))
    inner = halo_inner(wound_type, grow)
    return smoothstep((1.0 - hd) / (1.0 - inner)) * box_fade(q)


def outline(
    uv: np.ndarray, wound_type: str, seed: int, rim: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(mask, depth, halo)`` per vertex (float32, 0..1) for chart coordinates ``uv``.

    ``rim``: vertices on the footprint's rim, where all three are 0 (the displacement and the
    wound's colour never reach the faces outside). ``seed``: the wound's seed (its seed face),
    so the same wound always gets the same outline."""
    if wound_type not in OUTLINES:
        raise KeyError(f"unknown wound type {wound_type!r}; expected one of {', '.join(OUTLINES)}")
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    d = outline_distance(uv, wound_type, seed)
    ramp = max(MASK_RAMP, MASK_RAMP_CHART / OUTLINES[wound_type][1])
    mask = np.clip((1.0 + ramp - d) / (2.0 * ramp), 0.0, 1.0)
    spacing = 2.0 / np.sqrt(max(len(uv), 1))
    wall = max(OUTLINES[wound_type][4],
               min(WALL_MAX, WALL_SPAN * spacing / OUTLINES[wound_type][1]))  # fmt: skip
    if wound_type == "laceration":
        # the bed of a slit narrower than the faces round it: a groove reaching the vertices
        # either side (as its mask does), not single vertices cut down into spikes
        d_bed = outline_distance(uv, wound_type, seed, widen=MASK_RAMP_CHART)
        inside = np.clip((1.0 - d_bed) / wall, 0.0, 1.0) * smoothstep(2.0 * mask)
    else:
        inside = np.clip((1.0 - d) / wall, 0.0, 1.0)
    depth = inside * inside * (3.0 - 2.0 * inside)
    # an uneven bed
    depth = depth * (1.0 + 0.15 * fbm(uv * 7.0, seed + 11))
    if wound_type == "abrasion":  # scratches along the angle: grooves across the width,
        # short and of varied depth (grooves the abrasion's length, each as deep as the next,
        # shaded it as combed hair)
        q = uv * 2.0 - 1.0
        groove = value_noise(np.stack([q[:, 0] * 6.0, q[:, 1] * 14.0], 1), seed + 5)
        strength = smoothstep(0.5 + value_noise(q * 2.5, seed + 9))
        depth = depth * (0.75 + 0.25 * groove * strength)
    depth = np.clip(depth, 0.0, 1.0)
    halo = halo_weight(uv, wound_type, seed, HALO[wound_type] * HALO_SPREAD_MAX)
    halo = np.maximum(halo, mask)
    if rim is not None:
        rim = np.asarray(rim, dtype=bool)
        mask[rim] = depth[rim] = halo[rim] = 0.0
    return mask.astype(np.float32), depth.astype(np.float32), halo.astype(np.float32)
