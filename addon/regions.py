"""Facial regions found on a head's geometry, in any orientation and scale. No bpy.

Landmarks first, then a template in the head's own frame:

1. The symmetry plane: of the three principal axes of the surface (area-weighted face
   centres), the one whose mirror image of the surface lies closest to the surface itself is
   the left-right axis.
2. The nose tip: among the points near that plane, the one that stands out most from its
   surroundings (its height above the mean of the points within 8 % of the head's size,
   along the radius from the centre; then the apex round it); with ``up`` given, only points
   at mid height; with ``forward`` given, the foremost of them.
3. Forward is from the centre towards the nose tip (in the plane); up is the remaining axis,
   pointing to the side where, 4-12 % of the head's depth from the nose tip along the mirror
   plane, the surface reaches further forward: the nose's bridge above the tip, against the
   upper lip under it. A user may give ``up`` (and
   ``forward``) instead: the documented fallback for a bust with a long neck, or a head the
   landmarks miss.
4. The template's scale: the depth along forward, the head's own skull width and crown
   height across and up (``head_proportions``), so a broad, narrow, long or short head keeps
   its regions in place.
5. Landmarks on the face's midline profile (``find_landmarks``): the subnasale, the lips'
   meeting (stomion), the labiomental groove and the nasion, each the profile's deepest dip
   near where the generated head has it.
6. Each face is given its region by smooth curves in the head's frame (nose tip at the
   origin, template cm; ``BORDERS_CM``) through those landmarks and the eye: the brow's
   lower edge (forehead; the eyebrow is forehead), the temporal line (forehead / temple), the
   zygomatic arch from the orbit's outer rim back towards the ear, bowed up (temple / cheek),
   the nasolabial fold from the nose's wing past the mouth's corner (upper lip / cheek), the
   lower lip a half ellipse ending at the mouth's corners (``mouth_corner_cm``), a parabola
   from the mouth's corner rising back along the mandible (cheek / jaw), the chin's sides;
   the eyelid half an ellipse under the eye and the upper lid's skin up to the brow above it
   (``in_eyelid``), the nose tapering to its root. Inside the face's outline (hairline,
   sideburns, jaw line: ``facial_outline``) only; elsewhere -1 (not facial skin: scalp, back
   of the head, ears, neck, the mouth's slit, cut bases).
7. With the mesh's edges (``face_adjacency``), the regions are grown again on the surface
   (``grown_regions``): loose pieces (eyeballs, teeth) leave the skin, the skin / not-skin
   border is the zero line of a smoothed field (how much nearer the skin's fronts are than
   the others'), and the regions' borders follow the mesh's faces from cores that keep the
   curves nearly where they are, their one-face teeth and islands cleaned
   (``smoothed_borders``).

The curves' constants are in cm for a head 20 cm deep from the nose tip to the back
(``BORDERS_CM``, ``LANDMARKS_CM``, the eyelid's ellipse, the nose's taper, the outline); they
were set from the generated head ``blend_fixtures/head.blend`` (its ``truth_region``), so that
head as it is is no test of heads the curves were not fitted to: its stretched and decimated
copies and the hard scans are (``bench/bench_regions.py`` measures them all).

A crease-weighted metric (a cost per radian the surface turns between two faces) was
measured and is off (``CREASE_CM_PER_RADIAN = 0``): at 1, 3 and 8 cm per radian the stretched
copy (1.15, 1, 1) of the generated head matched its truth of boxes worse (0.912, 0.904, 0.895
right against 0.915), as that truth's borders are drawn in the head's frame, not along its
folds (not measured again against its truth of curves).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import skin

REGIONS = list(skin.REGIONS)

# The regions' borders: smooth curves in template cm (x = |lateral|, y up, z forward from the
# nose tip), anchored on the landmarks found on the midline profile (``find_landmarks``) and
# the eye's centre; set against the generated head's truth (``bench/bench_regions.py``).
BORDERS_CM = {
    # the forehead lies above the brow's lower edge (the eyebrow is forehead, the skin under it
    # upper eyelid): y = peak - bend (x - eye x)^2, highest over the eye
    "brow": (4.8, 0.28),
    # forehead / temple, the temporal line: x = a + b (y - eye y) + c (y - eye y)^2
    "temporal": (4.61, -0.41, 0.09),
    # temple / cheek, the zygomatic arch from the orbit's outer rim back to the ear's top, bowed
    # up between: y = eye y - a + bow sin(pi s) - drop s, s = (-z - front) / (back - front) in
    # [0, 1] (how far back, in depth behind the nose tip)
    "zygoma": (1.3, 0.5, 0.3, 5.0, 11.0),
    # the nasolabial fold from the nose's wing past the mouth's corner, bounding both lips:
    # x = a + b d + c d^2, d = how far under the subnasale
    "fold": (2.0, 0.46, -0.04),
    # chin / jaw beside it: x = a + b (how far under the labiomental groove)
    "chin": (2.1, -0.135),
    # cheek / jaw, from the mouth's corner back along the mandible's body, rising towards its
    # angle: y = stomion + a + b max(-z - c, 0)^2
    "jaw": (-0.3, 0.018, 3.3),
    # the nose's base (the upper lip's top) rises towards the alae: subnasale + bend x^2
    "nose_base": 0.09,
    # the lips' borders from the landmarks: the top under the subnasale, the lips' meeting at
    # the stomion, the lower lip's bottom under the labiomental groove, each this far above
    "lips": (0.04, -0.05, -0.34),
}
# Landmarks on the midline profile (the frontmost surface within PROFILE_HALF_CM of the mirror
# plane), each the deepest point of the profile within LANDMARK_SLACK_CM of its height on the
# generated head: the subnasale (under the nose), the stomion (the lips' meeting), the
# labiomental groove (lower lip / chin); the nasion (the nose's root) above the tip.
LANDMARKS_CM = {"subnasale": -1.0, "stomion": -3.0, "labiomental": -4.8, "nasion": 3.9}
LANDMARK_SLACK_CM = 0.8
LANDMARK_MIN_DIP_CM = 0.05  # how far behind the line across its window a dip must reach
# The mouth's slit, not skin: within MOUTH_SLIT_CM[0] of the lips' meeting, inside the fold,
# faces whose normal is further than MOUTH_SLIT_CM[1] (cosine) along up or down.
MOUTH_SLIT_CM = (0.3, 0.7)
# The mouth's corners (``mouth_corner_cm``): the generated head's, 2.2 cm from the midline;
# a slit of at least 10 faces that reaches further moves them out, at most 1.3 times as far.
MOUTH_CORNER_CM = (2.2, 10, (1.0, 1.3))
PROFILE_HALF_CM = 0.5
PROFILE_STEP_CM = 0.2
# The face's profile: (|x|, y, z) in template cm, z the frontmost surface within PROFILE_RADIUS_CM
# of (|x|, y), measured on the generated head: mid forehead, nasion, nose bridge, upper lip,
# lower lip, chin; eye, cheek, forehead beside the midline, beside the mouth. A frame whose
# surface is further off it than MAX_PROFILE_CM (root mean square) is no face: refused.
PROFILE_CM = (
    (0.0, 7.0, -2.7),
    (0.0, 4.5, -2.4),
    (0.0, 2.0, -1.0),
    (0.0, -2.0, -1.6),
    (0.0, -4.0, -1.5),
    (0.0, -6.0, -2.1),
    (3.2, 3.0, -3.9),
    (5.0, 0.0, -3.6),
    (3.0, 7.0, -3.3),
    (2.5, -1.0, -2.4),
)
PROFILE_RADIUS_CM = 0.8
MAX_PROFILE_CM = 2.0
NOSE_TIP_CM = 1.0  # radius round the nose tip
FRONT_CM = 9.8  # faces further behind the nose tip than this are not face
# The face's outline (``facial_outline``), in template cm, measured on the generated head:
# hairline y < top - bend * (|x| - start)^2; in front of y = -upper behind the nose tip above
# y = step (sideburns), -lower at the nose tip's height and under it; jaw line
# y > low + rise * (-z - corner).
HAIRLINE = (9.77, 0.159, 1.76)
FRONT_CM_AT = (7.8, 10.8, 1.58)
JAW_LINE = (-6.6, 0.62, 3.58)
DEPTH_CM = 20.0
# The generated head's proportions in template cm (its depth 20): the skull's half width
# 5-9 cm above the nose tip, and the crown's height above it; a head's own are scaled to them.
WIDTH_CM = 6.62
WIDTH_BAND_CM = (5.0, 9.0)
CROWN_CM = 12.6
PROPORTION_LIMITS = (0.8, 1.25)
# The eyelid: an ellipse round the eye's centre in (|x|, y), radii across, above and below
# (measured on the generated head: its eye centres and the orbit's opening).
# The surface re-growth (``grown_regions``).
MIN_PIECE = 0.02
# loose pieces of at least this many faces (at most this many of them) hide the skin inside
# their ball (``hidden_in_pieces``): the socket behind an eyeball
MIN_HIDDEN_PIECE, MAX_HIDDEN_PIECES = 50, 8
CORE_CM = 1.0
REGION_CORE_CM = 0.2
CREASE_CM_PER_RADIAN = 0.0
SMOOTH_PASSES = 4  # the borders' cleaning passes (``smoothed_borders``)
SPLIT_SMOOTH_PASSES = 8  # the skin / not-skin field's smoothing passes (``_split_field``)
EYE_CM = (2.82, 3.02)
EYE_RADII_CM = (1.85, 1.15, 1.0)  # across, above (unused: the upper lid reaches the brow), below
EYELID_POWER = 4.0
# The nose narrows towards its root: its half width is NOSE_WIDTH_CM[0] - NOSE_WIDTH_CM[1] * y.
NOSE_WIDTH_CM = (1.76, 0.24)


class RegionError(ValueError):
    """The landmarks cannot be found: give ``up`` and ``forward``."""


@dataclass
class Frame:
    """The head's frame: nose tip, unit axes (lateral, up, forward), its depth (scene units),
    and how each axis was found (``"landmarks"`` or ``"given"``)."""

    nose_tip: np.ndarray
    lateral: np.ndarray
    up: np.ndarray
    forward: np.ndarray
    depth: float
    found: str
    profile_cm: float = 0.0  # how far the surface is off the face's profile (PROFILE_CM), rms
    # template cm per scene unit along (lateral, up, forward): the depth's scale, times the
    # head's own width and height against the generated head's (``head_proportions``)
    scale: np.ndarray | None = None
    # heights of the midline profile's landmarks in template cm (``find_landmarks``)
    landmarks: dict | None = None
    slit: np.ndarray | None = None  # per face: the mouth's slit (``mouth_slit``)
    mouth_corner: float | None = None  # the corners' |x|, template cm (``mouth_corner_cm``)

    def cm_per_unit(self) -> np.ndarray:
        if self.scale is None:
            return np.full(3, DEPTH_CM / self.depth)
        return np.asarray(self.scale, np.float64)

    def template_cm(self, centres) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Face centres in template cm: |lateral|, up, forward from the nose tip."""
        rel = np.asarray(centres, np.float64) - self.nose_tip
        sx, sy, sz = self.cm_per_unit()
        return np.abs(rel @ self.lateral) * sx, (rel @ self.up) * sy, (rel @ self.forward) * sz

    def record(self) -> dict:
        def r(v):
            return [round(float(x), 6) for x in v]

        return {"nose_tip": r(self.nose_tip), "lateral": r(self.lateral), "up": r(self.up),
                "forward": r(self.forward), "depth": round(float(self.depth), 6),
                "found": self.found, "profile_cm": round(float(self.profile_cm), 3),
                "cm_per_unit": r(self.cm_per_unit()),
                "mouth_corner_cm": None if self.mouth_corner is None
                else round(float(self.mouth_corner), 3),
                "landmarks_cm": {k: round(float(v), 3)
                                 for k, v in (self.landmarks or {}).items()}}  # fmt: skip


def head_proportions(centres, frame: Frame) -> np.ndarray:
    """Template cm per scene unit along (lateral, up, forward). Forward is the depth's scale;
    lateral the skull's width above the ears (``WIDTH_CM``: the 99th percentile of the
    distance from the mirror plane, ``WIDTH_BAND_CM`` above the nose tip) and up the crown's
    height above the nose tip (``CROWN_CM``), each against the generated head's, within
    ``PROPORTION_LIMITS``: a broad, narrow, long or short head keeps its regions' places."""
    base = DEPTH_CM / frame.depth
    rel = np.asarray(centres, np.float64) - frame.nose_tip
    x = np.abs(rel @ frame.lateral) * base
    y = (rel @ frame.up) * base
    low, high = PROPORTION_LIMITS
    band = (y > WIDTH_BAND_CM[0]) & (y < WIDTH_BAND_CM[1])
    kx = WIDTH_CM / float(np.percentile(x[band], 99)) if band.sum() > 10 else 1.0
    ky = CROWN_CM / float(y.max()) if y.max() > 0 else 1.0
    return base * np.array([np.clip(kx, low, high), np.clip(ky, low, high), 1.0])


def profile_error_cm(centres, frame: Frame) -> float:
    """Root mean square, in template cm, of how far the frontmost surface round each point of
    ``PROFILE_CM`` is from the generated head's (a point with no surface counts 20 cm)."""
    x, y, z = frame.template_cm(centres)
    errors = []
    for px, py, pz in PROFILE_CM:
        near = (x - px) ** 2 + (y - py) ** 2 < PROFILE_RADIUS_CM**2
        errors.append(min(abs(float(z[near].max()) - pz), DEPTH_CM) if near.any() else DEPTH_CM)
    return float(np.sqrt(np.mean(np.square(errors))))


def _sample(n: int, count: int, seed: int = 0) -> np.ndarray:
    if n <= count:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, count, replace=False))


def _sq_distances(queries: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(Q, P) squared distances, by one matrix product."""
    d2 = (queries**2).sum(1)[:, None] + (points**2).sum(1)[None, :] - 2.0 * queries @ points.T
    return np.maximum(d2, 0.0)


def _nearest_distance(queries: np.ndarray, points: np.ndarray) -> np.ndarray:
    return np.sqrt(_sq_distances(queries, points).min(1))


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    if n < 1e-12:
        raise RegionError("degenerate direction")
    return v / n


def find_frame(centres, normals, areas, up=None, forward=None, check: bool = True) -> Frame:
    """The head's frame from its faces (world-space centres, unit normals, areas). Unless
    both axes are given (or ``check`` is False), a frame whose surface is off a face's profile
    (``profile_error_cm`` > ``MAX_PROFILE_CM``) is refused: ``RegionError``."""
    centres = np.asarray(centres, np.float64)
    normals = np.asarray(normals, np.float64)
    w = np.asarray(areas, np.float64)
    if len(centres) < 100 or w.sum() <= 0:
        raise RegionError(f"too few faces ({len(centres)}) to find a head's landmarks")
    c = (centres * w[:, None]).sum(0) / w.sum()
    d = centres - c
    cov = (d * w[:, None]).T @ d / w.sum()
    _, axes = np.linalg.eigh(cov)
    axes = axes.T  # rows
    pts = centres[_sample(len(centres), 2000, 1)] - c
    size = 2.0 * float(np.linalg.norm(d, axis=1).max())  # turns with the head, unlike a box
    found = "landmarks"
    if up is not None and forward is not None:
        u, f = _unit(np.asarray(up, float)), _unit(np.asarray(forward, float))
        f = _unit(f - (f @ u) * u)
        lateral = np.cross(f, u)
        found = "given"
    else:
        if up is not None:  # the mirror plane holds up: try the principal axes across it
            u = _unit(np.asarray(up, float))
            flat = d - np.outer(d @ u, u)
            _, vecs = np.linalg.eigh((flat * w[:, None]).T @ flat / w.sum())
            axes = [_unit(v - (v @ u) * u) for v in vecs.T if abs(v @ u) < 0.5]
            found = "landmarks, up given"
        errors = []
        for a in axes:
            mirrored = pts - 2.0 * (pts @ a)[:, None] * a
            errors.append(float(np.median(_nearest_distance(mirrored[::4], pts))))
        lateral = axes[int(np.argmin(errors))]
    # the nose tip: the point near the mirror plane that stands out most
    near = np.abs((centres - c) @ lateral) < 0.03 * size
    if up is not None:  # the nose tip is at mid height, not at the crown or a cut base
        height = (centres - c) @ _unit(np.asarray(up, float))
        near &= np.abs(height - np.median(height)) < 0.25 * (height.max() - height.min())
    candidates = np.flatnonzero(near)
    if len(candidates) < 5:
        raise RegionError("no surface near the symmetry plane: give up and forward")
    candidates = candidates[_sample(len(candidates), 400, 2)]
    radius = 0.08 * size
    pick = _sample(len(centres), 5000, 3)
    every, every_w = centres[pick], w[pick]  # area-weighted: a mesh's density is no bias
    within = (_sq_distances(centres[candidates], every) < radius * radius) * every_w
    means = (within @ every) / np.maximum(within.sum(1), 1e-300)[:, None]
    outward = centres[candidates] - c  # scans' normals are noisy: measure along the radius
    outward /= np.maximum(np.linalg.norm(outward, axis=1, keepdims=True), 1e-12)
    heights = ((centres[candidates] - means) * outward).sum(1)
    if forward is not None:  # the face's direction is known: the nose tip is its foremost point
        f_given = _unit(np.asarray(forward, float))
        heights = (centres[candidates] - c) @ f_given
    best = candidates[int(np.argmax(heights))]
    # refined to the apex: the point round it that reaches furthest along its normal
    close = np.flatnonzero(np.linalg.norm(centres - centres[best], axis=1) < 0.05 * size)
    tip = centres[close[int(np.argmax((centres[close] - c) @ _unit(centres[best] - c)))]]
    if found != "given":
        f = tip - c
        f = _unit(f - (f @ lateral) * lateral)
        if up is not None:
            u = _unit(np.asarray(up, float))
            f = _unit(f - (f @ u) * u)
        else:  # up: the side of the nose's bridge, which stays near the front for a few
            # cm above the tip, where under the tip the face falls back to the upper lip
            u = np.cross(lateral, f)
            rel = centres - tip
            along, ahead = rel @ u, rel @ f
            depth0 = float(-ahead.min())
            band = (np.abs(along) > 0.04 * depth0) & (np.abs(along) < 0.12 * depth0)
            band &= np.abs(rel @ lateral) < 0.03 * depth0
            above = ahead[band & (along > 0)]
            below = ahead[band & (along < 0)]
            if (below.max() if len(below) else -np.inf) > (above.max() if len(above) else -np.inf):
                u = -u
        lateral = np.cross(f, u)
    depth = float(((tip - centres) @ f).max())
    frame = Frame(tip, _unit(lateral), _unit(u), _unit(f), depth, found)
    frame.scale = head_proportions(centres, frame)
    frame.profile_cm = profile_error_cm(centres, frame)
    if check and found != "given" and frame.profile_cm > MAX_PROFILE_CM:
        raise RegionError(
            f"no face found: round the most prominent point of the symmetry plane the surface "
            f"is {frame.profile_cm:.1f} cm (rms, at a 20 cm head) off a face's profile "
            f"(at most {MAX_PROFILE_CM:g}): give the head's up and forward"
        )
    return frame


def facial_outline(x, y, z) -> np.ndarray:
    """Inside the face's outline, in template cm: under the hairline (an arch, ``HAIRLINE``),
    in front of the sideburns and the ear (``FRONT_CM`` behind the nose tip at temple height,
    further back below it), above the jaw line (rising from the chin to the angle of the
    mandible, ``JAW_LINE``)."""
    top, bend, start = HAIRLINE
    hairline = top - bend * np.clip(x - start, 0.0, None) ** 2
    upper, lower, step = FRONT_CM_AT
    behind = np.where(y > step, upper, lower + (upper - lower) * np.clip(y / step, 0.0, 1.0))
    low, rise, corner = JAW_LINE
    jaw = low + rise * np.clip(-z - corner, 0.0, None)
    return (y < hairline) & (z > -behind) & (y > jaw)


def find_landmarks(x, y, z) -> dict[str, float]:
    """Heights (template cm above the nose tip) of the midline profile's landmarks
    (``LANDMARKS_CM``): each the deepest point of the frontmost surface near the mirror plane
    within ``LANDMARK_SLACK_CM`` of where the generated head has it, at least
    ``LANDMARK_MIN_DIP_CM`` behind the line across that window; or that height where the
    profile has no surface there or no dip (such a head keeps the generated head's)."""
    mid = np.asarray(x) < PROFILE_HALF_CM
    ys, zs = np.asarray(y)[mid], np.asarray(z)[mid]
    out = {}
    for name, at in LANDMARKS_CM.items():
        edges = np.arange(at - LANDMARK_SLACK_CM, at + LANDMARK_SLACK_CM + 1e-9, PROFILE_STEP_CM)
        k = np.digitize(ys, edges) - 1
        inside = (k >= 0) & (k < len(edges) - 1)
        front = np.full(len(edges) - 1, -np.inf)
        np.maximum.at(front, k[inside], zs[inside])
        if not np.isfinite(front).all():
            out[name] = at
            continue
        # the dip: the bin furthest behind the line joining the window's two ends
        line = np.linspace(front[0], front[-1], len(front))
        dip = int(np.argmin(front - line))
        deep = front[dip] < line[dip] - LANDMARK_MIN_DIP_CM
        out[name] = float(0.5 * (edges[dip] + edges[dip + 1])) if deep else at
    return out


def _brow(x, eye_x):
    peak, bend = BORDERS_CM["brow"]
    return peak - bend * (x - eye_x) ** 2


def in_eyelid(x, y) -> np.ndarray:
    """The eyelid in template cm: under the eye's centre an ellipse (``EYE_RADII_CM`` across
    and below); above it, within the same width, the upper lid's skin up to the brow's lower
    edge (``BORDERS_CM["brow"]``), ``|dx / rx|^EYELID_POWER + (dy / (brow - eye y))^2 < 1``."""
    ex, ey = EYE_CM
    rx, _, under = EYE_RADII_CM
    dx = np.abs(x - ex) / rx
    lower = (y <= ey) & (dx**2 + ((y - ey) / under) ** 2 < 1.0)
    reach = np.maximum(_brow(x, ex) - ey, 1e-6)
    upper = (y > ey) & (dx**EYELID_POWER + ((y - ey) / reach) ** 2 < 1.0)
    return lower | upper


def face_regions(centres, normals, frame: Frame) -> np.ndarray:
    """Per face the index into ``REGIONS`` of its region, or -1 (not facial skin): inside the
    face's outline, each region bounded by the smooth curves of ``BORDERS_CM`` through the
    landmarks (``find_landmarks``, kept on ``frame.landmarks``), the eyelid an ellipse round
    the eye and the nose tapering to its root."""
    x, y, z = frame.template_cm(centres)
    facing = np.asarray(normals, np.float64) @ frame.forward
    if frame.landmarks is None:
        frame.landmarks = find_landmarks(x, y, z)
    mark = dict(frame.landmarks)  # the lips' borders: their landmarks, moved by BORDERS_CM
    for name, offset in zip(("subnasale", "stomion", "labiomental"), BORDERS_CM["lips"],
                            strict=True):  # fmt: skip
        mark[name] += offset
    ex, ey = EYE_CM
    front = facial_outline(x, y, z) & (facing > -0.1)
    r = np.full(len(x), REGIONS.index("cheek"), np.int32)
    # cheek / jaw: under a line from the mouth's corner back along the mandible, beside the fold
    a, b, c = BORDERS_CM["jaw"]
    r[y < mark["stomion"] + a + b * np.clip(-z - c, 0.0, None) ** 2] = REGIONS.index("jaw")
    # the temple: above the zygomatic arch, beside the temporal line
    a, b, c = BORDERS_CM["temporal"]
    dy = y - ey
    beside = x > a + b * dy + c * dy * dy
    za, bow, drop, z0, z1 = BORDERS_CM["zygoma"]
    back = np.clip((-z - z0) / (z1 - z0), 0.0, 1.0)
    r[beside & (y > ey - za + bow * np.sin(np.pi * back) - drop * back)] = REGIONS.index("temple")
    r[~beside & (y > _brow(x, ex))] = REGIONS.index("forehead")
    # the lips and the chin, inside the nasolabial fold
    a, b, c = BORDERS_CM["fold"]
    d = np.clip(mark["subnasale"] - y, 0.0, None)
    inside_fold = x < a + b * d + c * d * d
    under_nose = inside_fold & (y < mark["subnasale"] + BORDERS_CM["nose_base"] * x * x)
    r[under_nose & (y >= mark["stomion"])] = REGIONS.index("upper_lip")
    # the lower lip: half an ellipse under the lips' meeting, as wide as the mouth's corners
    # (``mouth_corner_cm``), as deep as the labiomental groove; the chin under and beside it
    frame.slit = mouth_slit(normals, frame, y, mark["stomion"], inside_fold)
    frame.mouth_corner = mouth_corner_cm(x, frame.slit)
    drop = (mark["stomion"] - y) / max(mark["stomion"] - mark["labiomental"], 1e-6)
    under_mouth = inside_fold & (y < mark["stomion"])
    lower = under_mouth & ((x / frame.mouth_corner) ** 2 + drop**2 < 1.0)
    r[lower] = REGIONS.index("lower_lip")
    a, b = BORDERS_CM["chin"]
    beside = (y < mark["stomion"]) & ~lower
    chin_side = x < a + b * (mark["labiomental"] - y)
    r[beside & chin_side] = REGIONS.index("chin")
    r[beside & ~chin_side & (y < mark["labiomental"])] = REGIONS.index("jaw")
    # the eyelid: under the eye half an ellipse; above it the upper lid's skin up to the brow
    # (a superellipse, ``EYELID_POWER`` across, reaching the brow's lower edge over the eye)
    r[in_eyelid(x, y)] = REGIONS.index("eyelid")
    # the nose: from under its tip to its root, narrowing upwards
    nose = (y >= mark["subnasale"] + 0.1) & (y < mark["nasion"])
    r[nose & (x < NOSE_WIDTH_CM[0] - NOSE_WIDTH_CM[1] * y)] = REGIONS.index("nose")
    tip = np.sqrt(x * x + y * y + z * z) < NOSE_TIP_CM
    r[tip & (facing > 0.0)] = REGIONS.index("nose_tip")
    front &= ~frame.slit
    return np.where(front, r, -1).astype(np.int32)


def mouth_corner_cm(x, slit) -> float:
    """How far the mouth's corners lie from the midline (template cm): the lateral extent of
    the mouth's slit (its faces' 98th percentile |x|) where it has ``MOUTH_CORNER_CM[1]`` faces
    or more, within ``MOUTH_CORNER_CM[2]`` of the generated head's ``MOUTH_CORNER_CM[0]``
    (which a mouth with a shallower slit keeps)."""
    at, count, limits = MOUTH_CORNER_CM
    if slit is None or int(np.sum(slit)) < count:
        return at
    reach = float(np.percentile(np.asarray(x)[slit], 98))
    return float(np.clip(reach, at * limits[0], at * limits[1])) if reach > at else at


def mouth_slit(normals, frame: Frame, y, stomion: float, inside_fold) -> np.ndarray:
    """The mouth's slit (not skin): within ``MOUTH_SLIT_CM[0]`` of the lips' meeting, inside
    the nasolabial fold, the faces turned up or down (``MOUTH_SLIT_CM[1]``, a cosine)."""
    half, turned = MOUTH_SLIT_CM
    vertical = np.abs(np.asarray(normals, np.float64) @ frame.up) > turned
    return (np.abs(y - stomion) < half) & vertical & inside_fold


def face_adjacency(offsets, corner_vert) -> np.ndarray:
    """(E, 2) pairs of faces that share an edge, from a mesh's face offsets (F + 1) and its
    corners' vertices; an edge with more than two faces pairs each with the first."""
    offsets = np.asarray(offsets, np.int64)
    verts = np.asarray(corner_vert, np.int64)
    face = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    nxt = np.arange(1, len(verts) + 1)
    nxt[offsets[1:] - 1] = offsets[:-1]
    a, b = verts, verts[nxt]
    key = np.minimum(a, b) * (int(verts.max(initial=0)) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    key, face = key[order], face[order]
    first = np.r_[True, key[1:] != key[:-1]]
    lead = np.maximum.accumulate(np.where(first, np.arange(len(key)), 0))
    pairs = np.stack([face[lead], face], axis=1)[~first]
    return pairs[pairs[:, 0] != pairs[:, 1]]


def _graph(n: int, pairs: np.ndarray, weight: np.ndarray):
    """CSR lists (start, neighbour, weight) of an undirected graph, as Python lists."""
    both = np.concatenate([pairs, pairs[:, ::-1]])
    w = np.concatenate([weight, weight])
    order = np.argsort(both[:, 0], kind="stable")
    start = np.searchsorted(both[order, 0], np.arange(n + 1))
    return start.tolist(), both[order, 1].tolist(), w[order].tolist()


def _grow(graph, sources: np.ndarray, labels: np.ndarray, limit: float = float("inf"),
          fronts: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Multi-source Dijkstra: each face's distance to the nearest source and that source's
    label (-2 where none reaches). Distances past ``limit`` are not followed (inf there).
    ``fronts``: the sources the search starts from (the others are only fixed at 0), those
    next to a face that is no source; the result is the same, with fewer faces to visit."""
    import heapq

    start, nbr, w = graph
    dist = np.where(sources, 0.0, np.inf).tolist()
    lab = np.where(sources, labels, -2).tolist()
    begin = sources if fronts is None else fronts
    heap = [(0.0, f) for f in np.flatnonzero(begin).tolist()]
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        d, f = pop(heap)
        if d > dist[f]:
            continue
        lf = lab[f]
        for k in range(start[f], start[f + 1]):
            j = nbr[k]
            nd = d + w[k]
            if nd < dist[j] and nd <= limit:
                dist[j], lab[j] = nd, lf
                push(heap, (nd, j))
    return np.asarray(dist), np.asarray(lab, np.int64)


def hidden_in_pieces(centres, piece: np.ndarray, loose: np.ndarray) -> np.ndarray:
    """Per face: inside the ball round a loose piece (an eyeball: its faces' mean centre,
    radius their furthest) of at least ``MIN_HIDDEN_PIECE`` faces, and not of that piece.
    The skin there (behind an eyeball, in the socket) is hidden, not facial skin."""
    centres = np.asarray(centres, np.float64)
    out = np.zeros(len(piece), bool)
    roots, counts = np.unique(piece[loose], return_counts=True)
    for root in roots[counts >= MIN_HIDDEN_PIECE][:MAX_HIDDEN_PIECES]:
        own = piece == root
        middle = centres[own].mean(0)
        radius = float(np.linalg.norm(centres[own] - middle, axis=1).max())
        out |= ~own & (np.linalg.norm(centres - middle, axis=1) < radius)
    return out


def _pieces(n: int, pairs: np.ndarray) -> np.ndarray:
    """Per face a label of its connected component (the least face index in it)."""
    parent = np.arange(n)
    a, b = pairs[:, 0].copy(), pairs[:, 1].copy()
    while True:  # min-label propagation over the edges, with pointer jumping
        low = np.minimum(parent[a], parent[b])
        before = parent.copy()
        np.minimum.at(parent, a, low)
        np.minimum.at(parent, b, low)
        parent = parent[parent]
        if np.array_equal(parent, before):
            break
    return parent


def _cores(n: int, pairs: np.ndarray, by_length, labels: np.ndarray, core_cm: float,
           seeds: np.ndarray) -> np.ndarray:  # fmt: skip
    """Per face whether it is a core of its label: a ``seeds`` face at least ``core_cm`` (or
    half its label's own inner depth, for a small one) from a face of another label, by length
    on the surface (the ``_graph`` ``by_length``)."""
    a, b = pairs[:, 0], pairs[:, 1]
    border = np.zeros(n, bool)
    differ = labels[a] != labels[b]
    border[a[differ]] = border[b[differ]] = True
    # followed only to twice core_cm, as far as the core's test below looks: a face further
    # from every border is a core face whatever its label's depth (so is a piece with none)
    inner, _ = _grow(by_length, border, labels, limit=2.0 * core_cm)
    inner[~np.isfinite(inner)] = 2.0 * core_cm
    deepest = np.zeros(int(labels.max(initial=0)) + 2)
    np.maximum.at(deepest, labels + 1, inner)
    return (inner >= np.minimum(core_cm, 0.5 * deepest[labels + 1])) & seeds


def _grown(n: int, pairs: np.ndarray, by_cost, labels: np.ndarray,
           core: np.ndarray) -> np.ndarray:  # fmt: skip
    """``labels`` re-grown over the faces from their ``core`` faces (``_cores``): every face
    reached takes the label of the core nearest by cost (``by_cost``; -2 where none reaches)."""
    a, b = pairs[:, 0], pairs[:, 1]
    outside = np.zeros(n, bool)  # core faces with a face outside the cores beside them
    outside[a[~core[b]]] = outside[b[~core[a]]] = True
    _, grown = _grow(by_cost, core, labels, fronts=core & outside)
    return grown


def _split_field(n: int, pairs: np.ndarray, by_cost, core: np.ndarray, labels: np.ndarray):
    """Skin (1), not skin (0) or unreached (-2) per face: the sign of how much nearer (by cost
    on the surface) the skin's cores are than the others', that field averaged over each
    face and its edge neighbours ``SPLIT_SMOOTH_PASSES`` times. The border where the two
    fronts meet, a zigzag of the graph's own steps where they meet at a slant, becomes the
    zero line of a smooth field, decided on the faces' centres."""
    skin = labels >= 0
    near_skin, _ = _grow(by_cost, core & skin, labels)
    near_other, _ = _grow(by_cost, core & ~skin, labels)
    reached = np.isfinite(near_skin) | np.isfinite(near_other)
    far = 4.0 * CORE_CM  # a face only one side reaches is that far on its side
    field = np.clip(np.where(reached, np.minimum(near_other, 1e9) - np.minimum(near_skin, 1e9),
                             0.0), -far, far)  # fmt: skip
    a, b = pairs[:, 0], pairs[:, 1]
    degree = np.bincount(np.concatenate([a, b]), minlength=n) + 1.0
    for _ in range(SPLIT_SMOOTH_PASSES):
        total = field.copy()
        np.add.at(total, a, field[b])
        np.add.at(total, b, field[a])
        field = total / degree
    return np.where(reached, (field > 0).astype(np.int64), -2)


def grown_regions(centres, normals, template: np.ndarray, frame: Frame,
                  pairs: np.ndarray) -> np.ndarray:  # fmt: skip
    """The template's regions re-grown over the surface, so that its borders lie on the mesh
    where the fronts grown from either side meet.

    1. Faces of a connected piece smaller than ``MIN_PIECE`` of the mesh (eyeballs, teeth,
       loose shells) are not facial skin, nor the faces inside such a piece's ball (the skin
       behind an eyeball, ``hidden_in_pieces``).
    2. The skin / not-skin split: the skin's cores and the not-skin's (the faces at least
       ``CORE_CM`` from the template's borders, by distance on the surface) each grown over
       the surface; skin is where the skin's are nearer, that difference smoothed over the
       faces' neighbours first (``_split_field``).
    3. The regions on that skin: each region's core, the faces at least ``REGION_CORE_CM``
       from its template border (the smooth curves of ``BORDERS_CM``, kept nearly as they
       are), grown over the skin. The metric charges ``CREASE_CM_PER_RADIAN`` for every radian
       the surface turns between two faces.
    4. The borders' teeth cleaned (``smoothed_borders``).
    """
    n = len(template)
    if len(pairs) == 0:
        return template
    sx, sy, sz = frame.cm_per_unit()
    rel = np.asarray(centres, np.float64) - frame.nose_tip
    cm = np.stack([(rel @ frame.lateral) * sx, (rel @ frame.up) * sy,
                   (rel @ frame.forward) * sz], axis=1)  # fmt: skip
    a, b = pairs[:, 0], pairs[:, 1]
    length = np.linalg.norm(cm[a] - cm[b], axis=1)
    nrm = np.asarray(normals, np.float64)
    turn = np.arccos(np.clip((nrm[a] * nrm[b]).sum(1), -1.0, 1.0))
    cost = length + CREASE_CM_PER_RADIAN * turn
    labels = template.astype(np.int64)
    piece = _pieces(n, pairs)
    whole = np.bincount(piece, minlength=n)[piece] >= MIN_PIECE * n
    whole &= ~hidden_in_pieces(centres, piece, ~whole)
    labels = np.where(whole, labels, -1)
    # both growths search the same two graphs: built once
    by_length, by_cost = _graph(n, pairs, length), _graph(n, pairs, cost)
    # the skin side's cores against the others', each grown alone: a signed field
    split_cores = _cores(n, pairs, by_length, labels, CORE_CM, whole)
    split = _split_field(n, pairs, by_cost, split_cores, labels)
    skin_side = np.where(split == -2, labels >= 0, split == 1)
    region_cores = _cores(n, pairs, by_length, labels, REGION_CORE_CM, whole & (labels >= 0))
    grown = _grown(n, pairs, by_cost, labels, region_cores)
    skin_side &= whole & (grown >= 0)
    if frame.slit is not None and len(frame.slit) == n:
        skin_side &= ~frame.slit
    out = np.where(skin_side, grown, -1).astype(np.int32)
    return smoothed_borders(out, pairs)


def smoothed_borders(labels: np.ndarray, pairs: np.ndarray, passes: int = SMOOTH_PASSES):
    """The regions' borders with their teeth cleaned: a skin face most of whose neighbours
    (more than half of those that share an edge with it) lie in one other region takes that
    region, ``passes`` times over (each pass from the labels before it). A border decided
    face by face zigzags round the curve it follows by a face's width; cleaned, it crosses
    fewer faces' corners, and a region's one-face islands and notches go. The skin / not-skin
    split is kept as it is (only skin faces change, only to another region)."""
    out = np.asarray(labels, np.int32).copy()
    if len(pairs) == 0:
        return out
    a, b = pairs[:, 0], pairs[:, 1]
    degree = np.bincount(np.concatenate([a, b]), minlength=len(out))
    k = len(REGIONS)
    for _ in range(passes):
        counts = np.zeros((len(out), k + 1), np.int32)  # column 0: not skin
        np.add.at(counts, (a, out[b] + 1), 1)
        np.add.at(counts, (b, out[a] + 1), 1)
        counts[:, 0] = 0  # a face does not leave the skin
        best = counts.argmax(1) - 1
        flip = (out >= 0) & (best >= 0) & (best != out) & (2 * counts.max(1) > degree)
        if not flip.any():
            break
        out[flip] = best[flip]
    return out


def find_regions(centres, normals, areas, up=None, forward=None,
                 pairs=None) -> tuple[np.ndarray, Frame]:  # fmt: skip
    """``(per-face region index or -1, the head's frame)``. With ``pairs`` (the faces that
    share an edge, ``face_adjacency``) the template's regions are re-grown on the surface
    (``grown_regions``); without, they are the template's."""
    frame = find_frame(centres, normals, areas, up, forward)
    found = face_regions(centres, normals, frame)
    if pairs is not None:
        found = grown_regions(centres, normals, found, frame, np.asarray(pairs, np.int64))
    return found, frame
