//! Making a wound UV that folds a few faces flip-free: a local relaxation widened ring by ring,
//! the mean-value and Tutte re-embeddings it falls back on, and a polish back toward conformal.

use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};
use glam::{DVec2, DVec3};
use rustc_hash::FxHashMap;

use super::{UvRepair, boundary_loop, conformal_distortion, folds};

/// Makes the wound UV of a disk-shaped region flip-free. Where the chart folds (a region that
/// wraps round a nose by more than about 110 degrees), the vertices of the folded faces are
/// relaxed, widening the neighbourhood ring by ring until no face is folded: first with the rim
/// held (interior vertices to the mean of their neighbours, Tutte's uniform weights), then with
/// the rim free too (a rim vertex also towards where its corners, set similar to the ones in
/// space, put it); if that fails, the whole region is re-embedded (mean-value weights on a
/// squircle, then uniform ones on a circle, by arc length), which is one-to-one by Floater's
/// theorem for a triangulated disk (polygons are fan-triangulated). `faces` are the region's faces as local
/// vertex lists; `uv` is changed in place; `edges` and `rim` are the region's
/// [`super::edge_counts`] and [`super::rim_of`]. Returns what was done and whether `uv` now
/// folds nothing. O(region · iterations).
pub(crate) fn flip_free_uv(
    faces: &[Vec<u32>],
    positions: &[DVec3],
    uv: &mut [DVec2],
    edges: &FxHashMap<(u32, u32), u32>,
    rim: &[bool],
) -> (UvRepair, bool) {
    let flipped = faces.iter().filter(|p| folds(uv, p)).count() as u32;
    if flipped == 0 {
        return (UvRepair::default(), true);
    }
    let before = uv.to_vec();
    let report = unfold_uv(faces, positions, uv, edges, rim, flipped);
    let fold_free = faces.iter().all(|p| !folds(uv, p));
    if fold_free {
        // The repair bends the map where it folded (uniform weights, or a fixed boundary):
        // polish it back towards conformal where it moved vertices and a few rings round,
        // the rim held so that the UV still fills the box.
        let mut near: Vec<bool> = (0..uv.len()).map(|v| uv[v] != before[v]).collect();
        for _ in 0..POLISH_RINGS {
            let mut wider = near.clone();
            for p in faces.iter().filter(|p| p.iter().any(|&v| near[v as usize])) {
                for &v in p {
                    wider[v as usize] = true;
                }
            }
            near = wider;
        }
        let movable: Vec<bool> = (0..uv.len()).map(|v| near[v] && !rim[v]).collect();
        conformal_polish(faces, positions, uv, &movable, POLISH_SWEEPS); // keeps it fold-free
    }
    (report, fold_free)
}

/// Sweeps of [`conformal_polish`] after a repair, and the rings round the repaired vertices it
/// may move. On the nefertiti bust (docs/evaluation.md, part 3) the area-weighted
/// sigma1/sigma2 of a repaired cheek at level 6 goes from 1.294 to 1.155 with 5 sweeps over
/// the whole region, 1.138 with 20.
const POLISH_SWEEPS: usize = 10;
const POLISH_RINGS: usize = 4;
/// A whole-region mean-value embedding more distorted than this (area-weighted sigma1 /
/// sigma2) is compared with the uniform one on the circle.
const GLOBAL_GOOD: f64 = 1.5;

/// [`flip_free_uv`] without the polish, for a `uv` that folds `flipped` faces; `edges` and
/// `boundary` are the region's [`super::edge_counts`] and [`super::rim_of`] them.
fn unfold_uv(
    faces: &[Vec<u32>],
    positions: &[DVec3],
    uv: &mut [DVec2],
    edges: &FxHashMap<(u32, u32), u32>,
    boundary: &[bool],
    flipped: u32,
) -> UvRepair {
    let n = uv.len();
    let mut report = UvRepair { flipped, ..Default::default() };
    // Neighbours by polygon edges.
    let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
    for &(a, b) in edges.keys() {
        neighbours[a as usize].push(b);
        neighbours[b as usize].push(a);
    }
    for list in &mut neighbours {
        list.sort_unstable(); // deterministic sweeps
    }
    // A rim vertex's faces as seen from it: (previous, next) polygon neighbours and where it
    // sits on the chord between them in space: `at + across * right_perp(chord)` in the plane
    // makes its corner similar to the one in space and on the face's side of the chord. Only
    // the relaxation that moves the rim reads them.
    type RimCorners = FxHashMap<u32, Vec<(u32, u32, f64, f64)>>;
    let rim_corners = || {
        let mut corners: RimCorners = FxHashMap::default();
        for p in faces {
            let k = p.len();
            for j in 0..k {
                let (v, prev, next) = (p[j], p[(j + k - 1) % k], p[(j + 1) % k]);
                if !boundary[v as usize] {
                    continue;
                }
                let (a, b) = (positions[prev as usize], positions[next as usize]);
                let (chord, to_v) = (b - a, positions[v as usize] - a);
                let square = chord.length_squared();
                let across = chord.cross(to_v).length() / square;
                if square > 0.0 && across.is_finite() && across > 0.0 {
                    corners.entry(v).or_default().push((prev, next, chord.dot(to_v) / square, across));
                }
            }
        }
        corners
    };
    // Interior vertices go to the mean of their neighbours (Tutte's uniform weights); rim
    // vertices halfway between that and the mean of the places their faces' corners, set
    // similar on the chord between their neighbours, give them (the mean of the neighbours
    // alone would lay a rim vertex with two neighbours on their chord, flattening its face;
    // the corners alone, chained along the rim, can run away).
    let relax = |uv: &mut [DVec2], free: &[u32], sweeps: usize, rim_corners: Option<&RimCorners>| {
        for _ in 0..sweeps {
            for &v in free {
                let corners = rim_corners.filter(|_| boundary[v as usize]).and_then(|c| c.get(&v));
                let nb = &neighbours[v as usize];
                let mean = nb.iter().map(|&w| uv[w as usize]).sum::<DVec2>() / nb.len() as f64;
                uv[v as usize] = match corners {
                    Some(corners) => {
                        let similar = corners
                            .iter()
                            .map(|&(prev, next, at, across)| {
                                let (a, b) = (uv[prev as usize], uv[next as usize]);
                                let chord = b - a;
                                a + at * chord + across * DVec2::new(chord.y, -chord.x)
                            })
                            .sum::<DVec2>()
                            / corners.len() as f64;
                        0.5 * (similar + mean)
                    }
                    None => mean,
                };
            }
        }
    };
    // Local repair: the vertices of the folded faces, widened ring by ring, relaxed towards
    // their neighbours. First with the rim held: a rim vertex pulled to the mean of its
    // neighbours folds the faces it has (a rim vertex of two neighbours lands on their chord),
    // so a fold inside the region (a flat face of fine relief) is mended by the interior
    // round it alone. Where that does not suffice, the rim moves too: folds of a region that
    // wraps round a nose sit mostly at the rim, and pulling it in unfolds them.
    let original: Vec<DVec2> = uv.to_vec();
    // `Ok(moved)` once nothing folds, `Err(moved)` if the widest free set still folds a face.
    // `rim_corners` given: the rim moves too.
    let local = |uv: &mut [DVec2], rim_corners: Option<&RimCorners>| -> Result<usize, usize> {
        let rim_moves = rim_corners.is_some();
        let movable = |v: u32| rim_moves || !boundary[v as usize];
        let mut in_free = vec![false; n];
        let mut free: Vec<u32> = Vec::new();
        for p in faces.iter().filter(|p| folds(uv, p)) {
            for &v in p.iter().filter(|&&v| movable(v)) {
                if !std::mem::replace(&mut in_free[v as usize], true) {
                    free.push(v);
                }
            }
        }
        // Each round relaxes the free vertices round the faces that still fold (their part of
        // the free set: a fold mended stays mended and its part stops growing), then widens
        // that part by a ring. `LOCAL_ROUNDS` rounds at least; after them, more while they
        // still pay: while the fewest folded faces so far fell within the last
        // `LOCAL_STALL` rounds (a large region's rim folds, mended a few faces per ring, need
        // more rings than a sliver does; a fold the held rim pins stays put from the start),
        // and while the free set is local: at most a `1 / PATCH_SHARE` of the region, as for
        // the patches (beyond it the re-embeddings are the better tool).
        let mut active = free.clone();
        let mut in_active = vec![false; n];
        let (mut fewest, mut fewest_at) = (usize::MAX, 0);
        for round in 0..LOCAL_ROUNDS_MAX {
            if round >= LOCAL_ROUNDS && (round - fewest_at > LOCAL_STALL || free.len() * PATCH_SHARE > n) {
                break;
            }
            active.sort_unstable();
            relax(uv, &active, LOCAL_SWEEPS, rim_corners);
            active.clear();
            in_active.fill(false);
            let mut folded = 0;
            for p in faces.iter().filter(|p| folds(uv, p)) {
                folded += 1;
                for &v in p {
                    if in_free[v as usize] && !std::mem::replace(&mut in_active[v as usize], true) {
                        active.push(v);
                    }
                }
            }
            if folded == 0 {
                return Ok(free.len());
            }
            if folded < fewest {
                (fewest, fewest_at) = (folded, round);
            }
            let mut next = 0;
            while next < active.len() {
                let v = active[next];
                next += 1;
                for &w in &neighbours[v as usize] {
                    if in_free[w as usize] && !std::mem::replace(&mut in_active[w as usize], true) {
                        active.push(w);
                    }
                }
            }
            let ring: Vec<u32> = active
                .iter()
                .flat_map(|&v| neighbours[v as usize].iter().copied())
                .filter(|&w| movable(w))
                .collect();
            for w in ring {
                if !std::mem::replace(&mut in_free[w as usize], true) {
                    free.push(w);
                    active.push(w);
                }
            }
        }
        Err(free.len())
    };
    let mut moved = local(uv, None);
    if moved.is_err() {
        uv.copy_from_slice(&original);
        moved = local(uv, Some(&rim_corners()));
    }
    let moved = match moved {
        Err(moved) => {
            // What the relaxation left folded is re-embedded patch by patch, before the whole.
            if reembed_patches(faces, positions, uv, &neighbours, boundary, edges) {
                report.moved = (0..n).filter(|&v| uv[v] != original[v]).count() as u32;
                return report;
            }
            moved
        }
        Ok(moved) => {
            report.moved = moved as u32;
            // Where the relaxation moved a real share of the region, the mean-value embedding
            // may be closer to conformal: keep the better one. A few moved vertices (a sliver)
            // are not worth a global solve.
            let worth_it = moved * 10 > n;
            if let Some(mapped) =
                worth_it.then(|| mean_value_embedding(faces, positions, boundary, edges, &original)).flatten()
            {
                if conformal_distortion(faces, positions, &mapped)
                    < conformal_distortion(faces, positions, uv)
                {
                    uv.copy_from_slice(&mapped);
                    report.global = true;
                    report.moved = n as u32;
                }
            }
            return report;
        }
    };
    // Global: the mean-value embedding, or Tutte's uniform one with the boundary loop on a
    // circle. Impossible for a region that is not consistently oriented: then the local
    // relaxation is the best there is.
    let relaxed: Vec<DVec2> = uv.to_vec();
    uv.copy_from_slice(&original);
    // Mean-value weights from faces in space can crowd a large region's interior into a
    // corner of the squircle (sigma1/sigma2 24.8 on one 65k-face region of the hard head,
    // where the uniform map on the circle gives 2.65): a distorted one is compared with the
    // circle's, and the better kept. The two solves are independent, so the circle's is made
    // beside the mean-value one (on another core) rather than after it: it is needed for
    // most regions that get this far, and waiting for both costs the slower of the two.
    let (mapped, circle) = rayon::join(
        || {
            let mapped = mean_value_embedding(faces, positions, boundary, edges, &original);
            let distortion = mapped.as_ref().map(|m| conformal_distortion(faces, positions, m));
            (mapped, distortion)
        },
        || {
            let mut circle = original.clone();
            tutte_on_circle(faces, positions, &neighbours, boundary, edges, &mut circle).then_some(circle)
        },
    );
    let (mapped, distortion) = mapped;
    if let Some(circle) = circle.filter(|circle| {
        distortion.is_none_or(|d| d > GLOBAL_GOOD && conformal_distortion(faces, positions, circle) < d)
    }) {
        uv.copy_from_slice(&circle);
        report.global = true;
        report.circle = true;
        report.moved = n as u32;
    } else if let Some(mapped) = mapped {
        uv.copy_from_slice(&mapped);
        report.global = true;
        report.moved = n as u32;
    } else {
        uv.copy_from_slice(&relaxed);
        report.moved = moved as u32;
    }
    report
}

/// Local repair rounds (each widens the free set by one ring) and Gauss-Seidel sweeps per round:
/// `LOCAL_ROUNDS` always, then up to `LOCAL_ROUNDS_MAX` while they gain (the stop rule, with
/// `LOCAL_STALL`, is at the loop in [`unfold_uv`]). On the 124k-face hard head
/// (`examples/bigregions 64 8`), four of the five level-64 regions (65k-108k faces) that were
/// re-embedded whole after 6 rounds are mended locally in 7-23: their UV stays the conformal
/// map's (sigma1/sigma2 1.35-1.52 against 1.96-5.94 on the circle), in 0.36-0.74 s instead of
/// 0.86-1.59 s.
const LOCAL_ROUNDS: usize = 6;
const LOCAL_ROUNDS_MAX: usize = 32;
const LOCAL_STALL: usize = 5;
const LOCAL_SWEEPS: usize = 40;

/// Rings round a fold that [`reembed_patches`] grows to first, and the share of the region a
/// patch may reach before the whole region is re-embedded instead.
const PATCH_RINGS: usize = 3;
const PATCH_SHARE: usize = 4;

/// Re-embeds the neighbourhood of every face of `uv` that still folds: the vertices within a
/// few rings of the folded faces (a patch) by Tutte's uniform weights, the patch's border held
/// where it is. The region's rim inside a patch goes onto an arc bulging slightly outwards
/// between the nearest held rim vertices on either side (the relaxation may have left a notch
/// there the fold sits in). Where that still folds, the patches grow (twice the rings) up to
/// a `1 / PATCH_SHARE` of the region. Returns whether `uv` folds nothing; if not, `uv` is as
/// it was given.
fn reembed_patches(
    faces: &[Vec<u32>],
    positions: &[DVec3],
    uv: &mut [DVec2],
    neighbours: &[Vec<u32>],
    rim: &[bool],
    edges: &FxHashMap<(u32, u32), u32>,
) -> bool {
    let n = uv.len();
    let Some(loop_) = boundary_loop(faces, edges, n) else { return false };
    let given = uv.to_vec();
    let uniform = uniform_weights(neighbours);
    let mut rings = PATCH_RINGS;
    loop {
        let mut in_patch = vec![false; n];
        let mut patch: Vec<u32> = Vec::new();
        for p in faces.iter().filter(|p| folds(&given, p)) {
            for &v in p {
                if !std::mem::replace(&mut in_patch[v as usize], true) {
                    patch.push(v);
                }
            }
        }
        let mut from = 0;
        for _ in 0..rings {
            let to = patch.len();
            for k in from..to {
                for &w in &neighbours[patch[k] as usize] {
                    if !std::mem::replace(&mut in_patch[w as usize], true) {
                        patch.push(w);
                    }
                }
            }
            from = to;
        }
        uv.copy_from_slice(&given);
        if patch.len() * PATCH_SHARE > n {
            return false;
        }
        // Runs of the rim inside a patch, between held rim vertices a and b: an arc from a to
        // b, by [`arc_parameters`] in space, its sagitta a tenth of the chord, outwards (the
        // region is on the loop's left).
        let k = loop_.len();
        let Some(start) = (0..k).find(|&i| !in_patch[loop_[i] as usize]) else {
            return false; // the whole rim in a patch: that is the whole region's re-embedding
        };
        let mut i = start;
        while i < start + k {
            if in_patch[loop_[(i + 1) % k] as usize] {
                let a = i;
                let mut b = i + 1;
                while in_patch[loop_[b % k] as usize] {
                    b += 1;
                }
                let at = |j: usize| positions[loop_[j % k] as usize];
                let lengths: Vec<f64> = (a..b).map(|j| at(j).distance(at(j + 1))).collect();
                let (ua, ub) = (uv[loop_[a % k] as usize], uv[loop_[b % k] as usize]);
                let chord = ub - ua;
                let outward = DVec2::new(chord.y, -chord.x) * 0.1;
                for (j, t) in (a + 1..b).zip(&arc_parameters(&lengths)[1..]) {
                    uv[loop_[j % k] as usize] = ua + t * chord + 4.0 * t * (1.0 - t) * outward;
                }
                i = b;
            } else {
                i += 1;
            }
        }
        let held: Vec<bool> = (0..n).map(|v| !in_patch[v] || rim[v]).collect();
        let ok = harmonic_interior(uv, &held, |v| &uniform[v], true);
        if ok && faces.iter().all(|p| !folds(uv, p)) {
            return true;
        }
        rings *= 2;
    }
}

/// Parameters in [0, 1) along a boundary loop: [`arc_parameters`] of its edges.
fn loop_parameters(loop_: &[u32], positions: &[DVec3]) -> Vec<f64> {
    let k = loop_.len();
    let lengths: Vec<f64> = (0..k)
        .map(|i| positions[loop_[i] as usize].distance(positions[loop_[(i + 1) % k] as usize]))
        .collect();
    let mut t = arc_parameters(&lengths);
    t.truncate(k);
    t
}

/// Parameters in [0, 1] of the `m + 1` ends of a chain of `m` segments of `lengths`: mostly
/// arc length, partly uniform, so they increase strictly even across coincident vertices.
fn arc_parameters(lengths: &[f64]) -> Vec<f64> {
    let m = lengths.len();
    let total: f64 = lengths.iter().sum();
    let mut at = 0.0;
    (0..=m)
        .map(|i| {
            let uniform = i as f64 / m as f64;
            let t = if total > 0.0 { 0.9 * at / total + 0.1 * uniform } else { uniform };
            at += lengths.get(i).copied().unwrap_or(0.0);
            t
        })
        .collect()
}

/// Tutte's uniform weights: `(neighbour, 1)` for every vertex's neighbours.
fn uniform_weights(neighbours: &[Vec<u32>]) -> Vec<Vec<(u32, f64)>> {
    neighbours.iter().map(|list| list.iter().map(|&w| (w, 1.0)).collect()).collect()
}

/// Floater's mean-value embedding of a disk: boundary on the squircle `x^4 + y^4 = 1` scaled
/// onto the unit square (strictly convex, close to the wound box's square), starting at the
/// polar angle the chart gives the loop's first vertex; the interior by one sparse LU solve.
/// `None` if the region is not a disk or the result still folds a face.
fn mean_value_embedding(
    faces: &[Vec<u32>],
    positions: &[DVec3],
    boundary: &[bool],
    edges: &FxHashMap<(u32, u32), u32>,
    chart: &[DVec2],
) -> Option<Vec<DVec2>> {
    let n = chart.len();
    let loop_ = boundary_loop(faces, edges, n)?;
    let t = loop_parameters(&loop_, positions);
    let centre = DVec2::splat(0.5);
    let start = (chart[loop_[0] as usize] - centre).to_angle();
    let mut uv = chart.to_vec();
    for (&v, &t) in loop_.iter().zip(&t) {
        let (sin, cos) = (start + std::f64::consts::TAU * t).sin_cos();
        let r = (cos.powi(4) + sin.powi(4)).powf(-0.25);
        uv[v as usize] = centre + 0.5 * r * DVec2::new(cos, sin);
    }
    // Mean-value weights from the 3-D angles: w_ij += tan(a/2) / |e_ij| for each face angle a
    // at i next to edge ij. Positive (clamped), so the map is a convex combination. An edge of
    // two coincident vertices (a zero-area face of a scan) has no angle: it counts as a right
    // angle, its length as a thousandth of the region's mean edge (not zero: the weight would
    // swamp the solve).
    let (mut total, mut count) = (0.0, 0usize);
    for &(a, b) in edges.keys() {
        total += positions[a as usize].distance(positions[b as usize]);
        count += 1;
    }
    let shortest = 1e-3 * total / count.max(1) as f64;
    let mut weights: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
    for p in faces {
        let k = p.len();
        for j in 0..k {
            let (i, prev, next) = (p[j] as usize, p[(j + k - 1) % k], p[(j + 1) % k]);
            if boundary[i] {
                continue;
            }
            let (a, b) = (positions[prev as usize] - positions[i], positions[next as usize] - positions[i]);
            let angle = a.angle_between(b);
            let angle = if angle.is_finite() { angle } else { std::f64::consts::FRAC_PI_2 };
            let half_tan = (angle / 2.0).tan().clamp(1e-6, 1e6);
            for (w, e) in [(prev, a), (next, b)] {
                let wij = half_tan / e.length().max(shortest).max(1e-300);
                match weights[i].iter_mut().find(|(x, _)| *x == w) {
                    Some(entry) => entry.1 += wij,
                    None => weights[i].push((w, wij)),
                }
            }
        }
    }
    // Not symmetric: w_ij and w_ji come from the angles at i and at j.
    if !harmonic_interior(&mut uv, boundary, |i| &weights[i], false) {
        return None;
    }
    faces.iter().all(|p| !folds(&uv, p)).then_some(uv)
}

/// Lowers the conformal distortion of `uv` by moving the `movable` vertices one at a time,
/// never folding a face: each takes a gradient step on the area-weighted MIPS energy
/// (sigma1/sigma2 + sigma2/sigma1) of its fan-split faces, with a backtracking line search
/// that keeps the energy falling and every one of its faces at positive area (the energy grows
/// without bound as a face degenerates, so it is a barrier too). A flip-free `uv` stays
/// flip-free. O(sweeps · region).
fn conformal_polish(
    faces: &[Vec<u32>],
    positions: &[DVec3],
    uv: &mut [DVec2],
    movable: &[bool],
    sweeps: usize,
) {
    // Per triangle: corners, area, and h_k: the gradients of the barycentric coordinates in
    // the triangle's isometric flattening, so that the map's Jacobian is sum_k uv_k h_k^T.
    struct Tri {
        c: [u32; 3],
        area: f64,
        h: [DVec2; 3],
    }
    // Only triangles with a movable corner are ever evaluated: the others are not built.
    let mut tris: Vec<Tri> = Vec::new();
    for p in faces.iter().filter(|p| p.iter().any(|&v| movable[v as usize])) {
        for k in 1..p.len() - 1 {
            let c = [p[0], p[k], p[k + 1]];
            let e = positions[c[1] as usize] - positions[c[0] as usize];
            let f = positions[c[2] as usize] - positions[c[0] as usize];
            let normal = e.cross(f);
            let area = 0.5 * normal.length();
            if area <= 0.0 || !area.is_finite() {
                // A degenerate face adds no energy, but must not fold either.
                tris.push(Tri { c, area: 0.0, h: [DVec2::ZERO; 3] });
                continue;
            }
            let x = e.normalize();
            let y = normal.normalize().cross(x);
            let s = glam::DMat2::from_cols(DVec2::new(e.length(), 0.0), DVec2::new(f.dot(x), f.dot(y)));
            let g = s.inverse(); // rows: gradients of the 2nd and 3rd barycentric coordinates
            let (g1, g2) = (g.row(0), g.row(1));
            tris.push(Tri { c, area, h: [-(g1 + g2), g1, g2] });
        }
    }
    let mut incident: Vec<Vec<(u32, u8)>> = vec![Vec::new(); uv.len()];
    for (t, tri) in tris.iter().enumerate() {
        for (k, &v) in tri.c.iter().enumerate() {
            if movable[v as usize] {
                incident[v as usize].push((t as u32, k as u8));
            }
        }
    }
    // Energy of one triangle, or None if folded: `folds`, the test the repair and the
    // invariant checker apply (at the float32 precision of the output).
    let energy = |uv: &[DVec2], tri: &Tri| -> Option<f64> {
        if folds(uv, &tri.c) {
            return None;
        }
        if tri.area == 0.0 {
            return Some(0.0);
        }
        let j = jacobian(uv, tri.c, tri.h);
        let det = j.determinant();
        (det > 0.0).then(|| tri.area * (j.x_axis.length_squared() + j.y_axis.length_squared()) / det)
    };
    fn jacobian(uv: &[DVec2], c: [u32; 3], h: [DVec2; 3]) -> glam::DMat2 {
        // J[r][s] = sum_k uv_k[r] h_k[s]; columns of a DMat2 are J's columns (index s).
        let mut j = glam::DMat2::ZERO;
        for k in 0..3 {
            let w = uv[c[k] as usize];
            j.x_axis += w * h[k].x;
            j.y_axis += w * h[k].y;
        }
        j
    }
    let local = |uv: &[DVec2], inc: &[(u32, u8)]| -> Option<f64> {
        inc.iter().map(|&(t, _)| energy(uv, &tris[t as usize])).sum()
    };
    // Only vertices whose fan changed since they last failed to improve are tried again: a
    // vertex at its optimum would otherwise spend a full line search each sweep.
    let mut dirty: Vec<bool> = incident.iter().map(|inc| !inc.is_empty()).collect();
    for _ in 0..sweeps {
        let mut any = false;
        for v in 0..uv.len() {
            if !std::mem::replace(&mut dirty[v], false) {
                continue;
            }
            let inc = &incident[v];
            let Some(before) = local(uv, inc) else { continue };
            let (mut grad, mut reach) = (DVec2::ZERO, f64::INFINITY);
            for &(t, k) in inc {
                let tri = &tris[t as usize];
                if tri.area == 0.0 {
                    continue;
                }
                let j = jacobian(uv, tri.c, tri.h);
                let (n, det) = (j.x_axis.length_squared() + j.y_axis.length_squared(), j.determinant());
                let h = tri.h[k as usize];
                let jh = j * h; // d(N)/d(uv_k) = 2 J h
                let cof = glam::DMat2::from_cols(
                    DVec2::new(j.y_axis.y, -j.y_axis.x),
                    DVec2::new(-j.x_axis.y, j.x_axis.x),
                );
                let ch = cof * h; // d(det J)/d(uv_k)
                grad += tri.area * (2.0 * jh * det - n * ch) / (det * det);
                for m in 1..3 {
                    reach = reach.min(uv[v].distance(uv[tri.c[(k as usize + m) % 3] as usize]));
                }
            }
            let len = grad.length();
            if len == 0.0 || !len.is_finite() || !reach.is_finite() {
                continue;
            }
            let old = uv[v];
            let mut step = grad * (0.25 * reach / len);
            for _ in 0..8 {
                uv[v] = old - step;
                if let Some(after) = local(uv, inc).filter(|&e| e < before) {
                    // A real gain: this vertex and its fan's may gain again next sweep.
                    if before - after > POLISH_GAIN * before {
                        any = true;
                        for &(t, _) in inc {
                            for &w in &tris[t as usize].c {
                                dirty[w as usize] = !incident[w as usize].is_empty();
                            }
                        }
                    }
                    break;
                }
                uv[v] = old;
                step *= 0.5;
            }
        }
        if !any {
            break;
        }
    }
}

/// A move of [`conformal_polish`] that lowers a vertex's energy by less than this share is kept
/// but does not wake its neighbours: the polish stops where it no longer gains.
const POLISH_GAIN: f64 = 1e-4;

/// Tutte's embedding of a disk: the boundary loop on the circle of radius 1/2 round (1/2, 1/2)
/// by 3-D arc length, every interior vertex the mean of its neighbours (one sparse Cholesky
/// solve of the uniform Laplacian). Returns false if the region has no single boundary loop or
/// the solve fails.
fn tutte_on_circle(
    faces: &[Vec<u32>],
    positions: &[DVec3],
    neighbours: &[Vec<u32>],
    boundary: &[bool],
    edges: &FxHashMap<(u32, u32), u32>,
    uv: &mut [DVec2],
) -> bool {
    let n = uv.len();
    let Some(loop_) = boundary_loop(faces, edges, n) else { return false };
    for (&v, t) in loop_.iter().zip(loop_parameters(&loop_, positions)) {
        let a = std::f64::consts::TAU * t;
        uv[v as usize] = DVec2::new(0.5 + 0.5 * a.cos(), 0.5 + 0.5 * a.sin());
    }
    let uniform = uniform_weights(neighbours);
    harmonic_interior(uv, boundary, |v| &uniform[v], true)
}

/// Solves `sum_j w_ij (x_i - x_j) = 0` at every vertex not on the `boundary` (both UV
/// coordinates at once, the boundary's `uv` given), `rows(i)` listing `(j, w_ij)`: one sparse
/// factorisation, Cholesky where the weights are `symmetric` (then the matrix is symmetric
/// positive definite with the rim fixed), LU otherwise. `false` if it fails or the result is
/// not finite.
fn harmonic_interior<'w>(
    uv: &mut [DVec2],
    boundary: &[bool],
    rows: impl Fn(usize) -> &'w [(u32, f64)],
    symmetric: bool,
) -> bool {
    let n = uv.len();
    let interior: Vec<usize> = (0..n).filter(|&v| !boundary[v]).collect();
    let mut index = vec![u32::MAX; n];
    for (k, &v) in interior.iter().enumerate() {
        index[v] = k as u32;
    }
    let m = interior.len();
    if m == 0 {
        return true;
    }
    let mut triplets: Vec<Triplet<u32, u32, f64>> = Vec::with_capacity(7 * m);
    let mut rhs = Mat::<f64>::zeros(m, 2);
    for (k, &i) in interior.iter().enumerate() {
        let row = k as u32;
        triplets.push(Triplet::new(row, row, rows(i).iter().map(|e| e.1).sum()));
        for &(j, w) in rows(i) {
            match index[j as usize] {
                u32::MAX => {
                    rhs[(k, 0)] += w * uv[j as usize].x;
                    rhs[(k, 1)] += w * uv[j as usize].y;
                }
                // The lower triangle only, for the Cholesky factorisation.
                col if symmetric && col < row => {}
                col => triplets.push(Triplet::new(
                    if symmetric { col } else { row },
                    if symmetric { row } else { col },
                    -w,
                )),
            }
        }
    }
    let Ok(matrix) = SparseColMat::<u32, f64>::try_new_from_triplets(m, m, &triplets) else { return false };
    if symmetric {
        let Ok(llt) = matrix.sp_cholesky(Side::Lower) else { return false };
        llt.solve_in_place(rhs.as_mut());
    } else {
        let Ok(lu) = matrix.sp_lu() else { return false };
        lu.solve_in_place(rhs.as_mut());
    }
    for (k, &v) in interior.iter().enumerate() {
        uv[v] = DVec2::new(rhs[(k, 0)], rhs[(k, 1)]);
    }
    uv.iter().all(|p| p.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::uv::{edge_counts, rim_of};

    /// A 6 x 6 grid of unit squares (two triangles each), flat, with a UV whose interior is
    /// pushed into one corner: flip-free but far from conformal.
    fn squeezed_grid() -> (Vec<Vec<u32>>, Vec<DVec3>, Vec<DVec2>) {
        let n = 6u32;
        let id = |i: u32, j: u32| j * (n + 1) + i;
        let mut faces = Vec::new();
        for j in 0..n {
            for i in 0..n {
                faces.push(vec![id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push(vec![id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let mut positions = Vec::new();
        let mut uv = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let (x, y) = (f64::from(i) / f64::from(n), f64::from(j) / f64::from(n));
                positions.push(DVec3::new(x, y, 0.0));
                uv.push(DVec2::new(x * x, y * y)); // monotone: no fold, strongly non-conformal
            }
        }
        (faces, positions, uv)
    }

    #[test]
    fn polish_lowers_the_distortion_and_folds_nothing() {
        let (faces, positions, mut uv) = squeezed_grid();
        let before = conformal_distortion(&faces, &positions, &uv);
        let rim = rim_of(&edge_counts(&faces), uv.len());
        let movable: Vec<bool> = rim.iter().map(|&r| !r).collect();
        let fixed: Vec<DVec2> = (0..uv.len()).filter(|&v| rim[v]).map(|v| uv[v]).collect();
        conformal_polish(&faces, &positions, &mut uv, &movable, POLISH_SWEEPS);
        let after = conformal_distortion(&faces, &positions, &uv);
        assert!(after < 0.9 * before, "sigma1/sigma2 {before:.3} -> {after:.3}");
        assert!(faces.iter().all(|p| !folds(&uv, p)), "a face folded");
        let still: Vec<DVec2> = (0..uv.len()).filter(|&v| rim[v]).map(|v| uv[v]).collect();
        assert_eq!(fixed, still, "the rim moved");
    }
}
