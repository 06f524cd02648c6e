//! The wound UV (`Tagging::vertex_uv`): a disk region mapped onto the unit square, its four
//! corners near the square's corners, close to conformal and with no folded face
//! (docs/algorithm.md, "Wound UV").
//!
//! [`conformal_uv`] is tried first: the least-squares conformal map (LSCM, Lévy et al. 2002)
//! of the region's fan triangles, with the rim pulled softly toward the chart's rim and every
//! vertex very weakly toward the chart (so that a vertex held only by degenerate faces stays
//! put); the caller maps the box `B^L` onto the unit square as it does the chart's points, so
//! the square's corners stay near the box's. One sparse Cholesky factorisation (faer) of the
//! `n x n` complex Hermitian normal matrix.
//!
//! Where that folds a face, [`square_uv`] is the fallback: two harmonic solves with mixed
//! boundary conditions place the rim: `u` is 0 on the side from corner 3 to corner 0 and 1 on
//! the side from corner 1 to corner 2, free (natural boundary) elsewhere; `v` likewise between
//! the other two sides. Their pair is, for a conformal Laplacian, the conformal map of the
//! region onto a rectangle, each side scaled to the unit square; every rim vertex is then put
//! on its side at the coordinate the solve gave it (a slight outward bulge keeps the rim
//! strictly convex, so that a face with two rim edges on one side keeps its area). The interior
//! is then the harmonic map with that rim: Tutte's theorem (positive weights, a convex rim)
//! says it folds nothing. Weights are the cotangent weights from the faces in space, clamped
//! above a small positive floor, plus a small uniform share so that degenerate faces keep
//! their vertices connected. The solves are Jacobi-preconditioned conjugate gradients started
//! from the chart.

//!
//! [`wound_uv`] chooses among them; `repair` holds the local repair of a map that folds a few
//! faces, the re-embeddings it falls back on, and the polish after it.
//!
//! Every function here takes a region as `faces` (polygons as indices into the region's own
//! vertex numbering, `0..n`), `positions` (space) and per-vertex arrays of length `n`.

use glam::{DVec2, DVec3};
use rustc_hash::FxHashMap;

mod maps;
mod repair;

pub(crate) use maps::{conformal_uv, square_uv};
pub(crate) use repair::flip_free_uv;

/// How the wound UV was made (robust mode): the conformal square map, or the chart's bilinear
/// UV made flip-free where that map could not be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UvRepair {
    /// The near-conformal map (LSCM with the rim pulled toward the chart's) was kept.
    pub conformal: bool,
    /// The harmonic map onto the unit square (corners on corners) was kept.
    pub square: bool,
    /// Region faces whose chart image was folded (non-positive signed area).
    pub flipped: u32,
    /// Vertices moved by the local repair.
    pub moved: u32,
    /// The local repair did not suffice: the whole region was re-embedded (mean-value
    /// weights, boundary on a squircle).
    pub global: bool,
    /// Even that folded a face: uniform weights and a circle were used (the last resort).
    pub circle: bool,
}

/// The area-weighted sigma1 / sigma2 of the chart's UV above which the square map is tried.
const SQUARE_UV_ABOVE: f64 = 1.25;
/// Where the chart's UV folds, a square map at most this distorted is kept without trying the
/// slower repair of the chart's.
const SQUARE_UV_GOOD: f64 = 1.5;

/// The wound UV of a disk region (robust mode). `bilinear` is the chart's UV (the chart's points
/// through the inverse bilinear map of `B^L`), `chart` the chart's points in lengths, and
/// `onto_square` the rotation and scale per axis taking `B^L` onto the unit square.
///
/// The near-conformal map (LSCM, the rim pulled toward the chart's) where it folds nothing
/// and is less distorted than the chart's bilinear UV (area-weighted sigma1 / sigma2). Where it
/// folds: the chart's UV, or the harmonic square map where the chart's folds or is visibly far
/// from conformal and the square map folds nothing and does better; a chart UV that folds and
/// no square map to replace it is repaired (slower: relaxation and re-embedding). Returns the
/// UV and how it was made; `flipped` counts the chart UV's folded faces.
pub(crate) fn wound_uv(
    faces: &[Vec<u32>],
    positions: &[DVec3],
    bilinear: Vec<DVec2>,
    chart: &[DVec2],
    onto_square: impl Fn(DVec2) -> DVec2,
) -> (Vec<DVec2>, UvRepair) {
    let folded = |uv: &[DVec2]| faces.iter().filter(|p| folds(uv, p)).count();
    let edges = edge_counts(faces);
    let rim = rim_of(&edges, chart.len());
    let mut uv = bilinear;
    let chart_folded = folded(&uv);
    let chart_distortion =
        if chart_folded == 0 { conformal_distortion(faces, positions, &uv) } else { f64::INFINITY };
    // Solved in the chart's lengths (B^L a rectangle of the wound's aspect), then B^L onto the
    // unit square by a rotation and a scale per axis (not the chart's bilinear map, which bends
    // a skewed box): a long wound's UV is stretched by its aspect only.
    let conformal = conformal_uv(faces, positions, chart, &rim).and_then(|c| {
        let mut c: Vec<DVec2> = c.into_iter().map(&onto_square).collect();
        let (repair, fold_free) = flip_free_uv(faces, positions, &mut c, &edges, &rim);
        fold_free.then(|| (conformal_distortion(faces, positions, &c), c, repair))
    });
    if let Some((d, c, repair)) = conformal.filter(|(d, _, _)| *d < chart_distortion) {
        debug_assert!(d.is_finite());
        return (c, UvRepair { conformal: true, flipped: chart_folded as u32, ..repair });
    }
    let mut report = UvRepair::default();
    let square = (chart_distortion > SQUARE_UV_ABOVE)
        .then(|| square_uv(faces, positions, &uv, &edges))
        .flatten()
        .filter(|sq| folded(sq) == 0)
        .map(|sq| (conformal_distortion(faces, positions, &sq), sq));
    let mut best = chart_distortion;
    if chart_folded > 0 && square.as_ref().is_none_or(|(d, _)| *d > SQUARE_UV_GOOD) {
        let fold_free;
        (report, fold_free) = flip_free_uv(faces, positions, &mut uv, &edges, &rim);
        // a repair that still folds loses to any square map, which folds nothing
        best = if fold_free { conformal_distortion(faces, positions, &uv) } else { f64::INFINITY };
    }
    if let Some((d, sq)) = square.filter(|(d, _)| *d < best) {
        debug_assert!(d.is_finite());
        uv = sq;
        report.square = true;
    }
    (uv, report)
}

/// Whether a polygon (local vertex ids) folds in `uv`: one of its fan triangles from corner 0
/// has no positive area, at the float32 precision the UV is handed out in (a sliver can fold by
/// rounding alone). A polygon's own (shoelace) area is not enough: a non-convex quad has a
/// positive one while one of its fan triangles, which a renderer may draw, is turned over. The
/// fan is the triangulation the repair's embeddings are one-to-one for (Floater).
pub(crate) fn folds(uv: &[DVec2], poly: &[u32]) -> bool {
    let at = |j: usize| uv[poly[j] as usize].as_vec2().as_dvec2();
    let first = at(0);
    (1..poly.len().saturating_sub(1)).any(|m| (at(m) - first).perp_dot(at(m + 1) - first) <= 0.0)
}

/// The boundary loop of a disk, in the faces' winding (the region on its left), or `None` if
/// the region has no single boundary loop (a pinch, several holes, a closed surface).
pub(crate) fn boundary_loop(
    faces: &[Vec<u32>],
    edges: &FxHashMap<(u32, u32), u32>,
    n: usize,
) -> Option<Vec<u32>> {
    let mut next = vec![u32::MAX; n];
    let mut count = 0;
    for p in faces {
        for j in 0..p.len() {
            let (a, b) = (p[j], p[(j + 1) % p.len()]);
            if edges[&(a.min(b), a.max(b))] == 1 {
                if next[a as usize] != u32::MAX {
                    return None;
                }
                next[a as usize] = b;
                count += 1;
            }
        }
    }
    let start = (0..n).find(|&v| next[v] != u32::MAX)? as u32;
    let mut loop_ = vec![start];
    loop {
        let v = next[*loop_.last().expect("non-empty") as usize];
        if v == start {
            break;
        }
        if v == u32::MAX || loop_.len() > count {
            return None;
        }
        loop_.push(v);
    }
    (loop_.len() == count && loop_.len() >= 3).then_some(loop_)
}

/// Area-weighted mean of sigma1 / sigma2 of the map from each (fan) triangle in space to the
/// plane: 1 for a conformal map. Degenerate triangles are skipped.
pub(crate) fn conformal_distortion(faces: &[Vec<u32>], positions: &[DVec3], uv: &[DVec2]) -> f64 {
    let (mut sum, mut area) = (0.0, 0.0);
    for p in faces {
        for k in 1..p.len() - 1 {
            let (a, b, c) = (p[0] as usize, p[k] as usize, p[k + 1] as usize);
            let (e, f) = (positions[b] - positions[a], positions[c] - positions[a]);
            let normal = e.cross(f);
            let (x, double_area) = (e.normalize_or_zero(), normal.length());
            let y = normal.normalize_or_zero().cross(x);
            let space = glam::DMat2::from_cols(DVec2::new(e.length(), 0.0), DVec2::new(f.dot(x), f.dot(y)));
            let flat = glam::DMat2::from_cols(uv[b] - uv[a], uv[c] - uv[a]);
            if double_area == 0.0 || flat.determinant() == 0.0 {
                continue;
            }
            let j = space * flat.inverse();
            let (fro, det) = (j.x_axis.length_squared() + j.y_axis.length_squared(), j.determinant().abs());
            let root = (fro * fro - 4.0 * det * det).max(0.0).sqrt();
            let (s1, s2) = (((fro + root) / 2.0).sqrt(), ((fro - root) / 2.0).max(0.0).sqrt());
            if s2 > 0.0 {
                sum += s1 / s2 * double_area;
                area += double_area;
            }
        }
    }
    if area > 0.0 { sum / area } else { 1.0 }
}

/// How many of the region's polygons use each undirected edge `(min, max)`.
pub(crate) fn edge_counts(faces: &[Vec<u32>]) -> FxHashMap<(u32, u32), u32> {
    let mut edges: FxHashMap<(u32, u32), u32> = FxHashMap::default();
    for p in faces {
        for j in 0..p.len() {
            let (a, b) = (p[j], p[(j + 1) % p.len()]);
            *edges.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    edges
}

/// The `n` vertices' membership of the region's rim: the ends of edges one polygon uses.
pub(crate) fn rim_of(edges: &FxHashMap<(u32, u32), u32>, n: usize) -> Vec<bool> {
    let mut rim = vec![false; n];
    for (&(a, b), &count) in edges {
        if count == 1 {
            rim[a as usize] = true;
            rim[b as usize] = true;
        }
    }
    rim
}
