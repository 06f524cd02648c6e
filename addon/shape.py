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
abrasions and burns, noisy) and the halo weight (1 at the outline, 0 at the footprint's rim).
The add-on writes them as the vertex groups ``W_mask``, ``W_depth`` and ``W_halo``; the
material reads the same groups, so the geometry, the render and the mask follow one outline.
"""

from __future__ import annotations

import numpy as np

# type -> (half length along the angle, half width, margin noise amplitude, noise frequency,
#          wall steepness: the depth fraction reaches 1 this far inside the outline)
OUTLINES = {
    "abrasion": (0.84, 0.68, 0.22, 3.0, 0.35),
    "laceration": (0.86, 0.20, 0.30, 6.0, 0.45),
    "deep": (0.66, 0.62, 0.14, 3.5, 0.30),
    "burn_partial": (0.80, 0.74, 0.22, 2.5, 0.30),
    "burn_full": (0.76, 0.70, 0.16, 2.5, 0.25),
}

MASK_RAMP = 0.10  # half width of the mask's ramp across the outline, in outline units


def _hash(ix: np.ndarray, iy: np.ndarray, seed: int) -> np.ndarray:
    """A float in [0, 1) per lattice point (integer hash; the same on every machine)."""
    h = ix.astype(np.int64) * 374761393 + iy.astype(np.int64) * 668265263 + seed * 2654435761
    h = h & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    h = h ^ (h >> 16)
    return (h & 0xFFFFFF).astype(np.float64) / float(1 << 24)


def value_noise(p: np.ndarray, seed: int) -> np.ndarray:
    """Smooth value noise of points ``p`` (N, 2), in [-1, 1]."""
    p = np.asarray(p, dtype=np.float64)
    i = np.floor(p)
    f = p - i
    f = f * f * (3.0 - 2.0 * f)
    ix, iy = i[:, 0].astype(np.int64), i[:, 1].astype(np.int64)
    a = _hash(ix, iy, seed)
    b = _hash(ix + 1, iy, seed)
    c = _hash(ix, iy + 1, seed)
    d = _hash(ix + 1, iy + 1, seed)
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


def outline_distance(uv: np.ndarray, wound_type: str, seed: int) -> np.ndarray:
    """Per point: < 1 inside the wound's outline, 1 on it, > 1 outside (noise-broken)."""
    length, width, amp, freq, _ = OUTLINES[wound_type]
    q = np.asarray(uv, dtype=np.float64).reshape(-1, 2) * 2.0 - 1.0
    u, v = q[:, 0], q[:, 1]
    if wound_type == "laceration":
        # a slit: a lens pointed at both ends, its width varying raggedly along it (the
        # material draws the same lens per pixel)
        a2 = (u / length) ** 2
        w = width * np.sqrt(np.clip(1.0 - a2, 1e-4, 1.0))
        d = np.sqrt(a2 + (v / np.maximum(w, 1e-3)) ** 2)
        return d * (1.0 + amp * fbm(q * freq, seed))
    r = np.sqrt((u / length) ** 2 + (v / width) ** 2)
    ang = np.arctan2(v / width, u / length)
    ring = np.stack([np.cos(ang), np.sin(ang)], 1) * freq * 0.5
    return r * (1.0 + amp * fbm(ring, seed)) + 0.5 * amp * fbm(q * freq * 1.5, seed + 3) * r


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
    mask = np.clip((1.0 + MASK_RAMP - d) / (2.0 * MASK_RAMP), 0.0, 1.0)
    wall = OUTLINES[wound_type][4]
    inside = np.clip((1.0 - d) / wall, 0.0, 1.0)
    depth = inside * inside * (3.0 - 2.0 * inside)
    # an uneven bed
    depth = depth * (1.0 + 0.15 * fbm(uv * 7.0, seed + 11))
    if wound_type == "abrasion":  # scratches along the angle: grooves across the width
        q = uv * 2.0 - 1.0
        groove = value_noise(np.stack([q[:, 0] * 1.5, q[:, 1] * 14.0], 1), seed + 5)
        depth = depth * (0.75 + 0.25 * groove)
    depth = np.clip(depth, 0.0, 1.0)
    # the halo: erythema / bruise from the outline out to the footprint's rim
    q = uv * 2.0 - 1.0
    r_box = (np.abs(q[:, 0]) ** 4 + np.abs(q[:, 1]) ** 4) ** 0.25
    halo = np.clip((1.0 - r_box) * 6.0, 0.0, 1.0)
    halo = np.maximum(halo, mask)
    if rim is not None:
        rim = np.asarray(rim, dtype=bool)
        mask[rim] = depth[rim] = halo[rim] = 0.0
    return mask.astype(np.float32), depth.astype(np.float32), halo.astype(np.float32)
