//! The two maps of a region onto the plane: [`conformal_uv`] (LSCM) and the fallback
//! [`square_uv`] (harmonic, the rim on the square's sides); see the module above.

use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Mat, Side, c64};
use glam::{DVec2, DVec3};
use rustc_hash::FxHashMap;

use super::{boundary_loop, folds};

/// The rim's pull toward the chart's rim in [`conformal_uv`], relative to the mean diagonal of
/// the conformal energy's matrix: small enough that the map stays near conformal (the pull
/// only places the region on the square), large enough that the rim keeps near the chart's.
/// On the hard scans (`eval/chart.py`), 0.01 gives sigma1 / sigma2 within a few per cent of
/// the free-boundary LSCM's with the rim at most a third of the square off the chart's.
const RIM_PULL: f64 = 0.01;
/// Every vertex's pull toward the chart, relative likewise: keeps the matrix positive definite
/// where only degenerate faces hold a vertex, and changes nothing measurable elsewhere.
const ANCHOR_PULL: f64 = 1e-9;
/// A fan triangle whose area is below this share of the largest is left out of the energy.
const DEGENERATE_AREA: f64 = 1e-12;

/// The near-conformal map of a region to the plane: `faces` as indices into `positions`
/// (space) and `chart` (the chart's points, in lengths: the result is in the chart's frame),
/// `rim` the region's rim vertices ([`super::rim_of`]). Minimises the area-weighted conformal
/// energy `sum A |J - J'|^2 / 2` (`J` each fan triangle's map to the plane, `J'` its nearest
/// similarity) plus the soft pulls above, in one sparse Cholesky solve. `None` if the system
/// cannot be factored or the result is not finite. The map may fold a few faces (next to
/// sharp cones of fine relief, where a conformal map contracts or turns a face over): the
/// caller repairs them.
/// O(region) to assemble; the factorisation is near-linear on a disk's graph.
pub(crate) fn conformal_uv(
    faces: &[Vec<u32>],
    positions: &[DVec3],
    chart: &[DVec2],
    rim: &[bool],
) -> Option<Vec<DVec2>> {
    let n = chart.len();
    let fan =
        || faces.iter().flat_map(|p| (1..p.len().saturating_sub(1)).map(move |m| [p[0], p[m], p[m + 1]]));
    let double_area = |t: [u32; 3]| {
        let [a, b, c] = t.map(|v| positions[v as usize]);
        (b - a).cross(c - a).length()
    };
    let largest = fan().map(double_area).fold(0.0, f64::max);
    if !(largest > 0.0 && largest.is_finite()) {
        return None;
    }
    // With the UV as one complex number per vertex, `u = s + i t`, the anti-conformal part of
    // a triangle's map is `2 df/dz-bar = sum_k c_k u_k`, `c_k = dphi_k/dx + i dphi_k/dy` (the
    // gradient of the k-th barycentric coordinate in the triangle's frame): its real part is
    // `s_x - t_y`, its imaginary part `s_y + t_x`. The energy `A |sum_k c_k u_k|^2` is then a
    // Hermitian form, and the whole system is one `n x n` complex Hermitian positive definite
    // matrix: the same minimiser as the real `2n x 2n` one, with a quarter of the entries to
    // order and factor. The lower triangle (row >= column) is assembled straight into
    // compressed columns: its pattern from the kept triangles' edges and the diagonal, then
    // each triangle's entries added where they fall.
    let mut kept: Vec<([u32; 3], [c64; 3], f64)> = Vec::with_capacity(faces.len() * 2);
    for t in fan() {
        let [a, b, c] = t.map(|v| positions[v as usize]);
        let (e, f) = (b - a, c - a);
        let normal = e.cross(f);
        let twice = normal.length();
        if twice <= DEGENERATE_AREA * largest {
            continue;
        }
        // The triangle in its own frame: e along x, f at (s01, s11), s11 > 0; the rows of the
        // inverse of [e f] are the gradients of the 2nd and 3rd barycentric coordinates.
        let s00 = e.length();
        let x = e / s00;
        let y = (normal / twice).cross(x);
        let (s01, s11) = (f.dot(x), f.dot(y));
        let (i00, i01, i11) = (1.0 / s00, -s01 / (s00 * s11), 1.0 / s11);
        let grad = [c64::new(-i00, -(i01 + i11)), c64::new(i00, i01), c64::new(0.0, i11)];
        kept.push((t, grad, 0.5 * twice));
    }
    // (column, row) pairs, column-major once sorted.
    let mut pattern: Vec<u64> = Vec::with_capacity(kept.len() * 3 + n);
    pattern.extend((0..n as u64).map(|v| v << 32 | v));
    for (t, _, _) in &kept {
        for (i, j) in [(0, 1), (1, 2), (2, 0)] {
            let (lo, hi) = (t[i].min(t[j]), t[i].max(t[j]));
            pattern.push(u64::from(lo) << 32 | u64::from(hi));
        }
    }
    pattern.sort_unstable();
    pattern.dedup();
    let mut col_ptr = vec![0u32; n + 1];
    for &key in &pattern {
        col_ptr[(key >> 32) as usize + 1] += 1;
    }
    for c in 0..n {
        col_ptr[c + 1] += col_ptr[c];
    }
    let row_idx: Vec<u32> = pattern.iter().map(|&key| key as u32).collect();
    let at = |row: u32, col: u32| -> usize {
        let (from, to) = (col_ptr[col as usize] as usize, col_ptr[col as usize + 1] as usize);
        from + row_idx[from..to].partition_point(|&r| r < row)
    };
    let mut values = vec![c64::new(0.0, 0.0); row_idx.len()];
    let mut diag = vec![0.0f64; n];
    for (t, grad, w) in &kept {
        for i in 0..3 {
            for j in 0..3 {
                let (row, col) = (t[i], t[j]);
                if row < col || (row == col && i != j) {
                    continue;
                }
                let value = grad[i].conj() * grad[j] * *w;
                if i == j {
                    diag[row as usize] += value.re;
                }
                values[at(row, col)] += value;
            }
        }
    }
    let held: Vec<f64> = diag.iter().copied().filter(|&d| d > 0.0).collect();
    if held.is_empty() {
        return None;
    }
    // The mean diagonal entry: the same as the real form's (each of its two rows per vertex).
    let mean = held.iter().sum::<f64>() / held.len() as f64;
    let mut rhs = Mat::<c64>::zeros(n, 1);
    for v in 0..n {
        let pull = mean * (ANCHOR_PULL + if rim[v] { RIM_PULL } else { 0.0 });
        values[col_ptr[v] as usize] += c64::new(pull, 0.0); // the diagonal leads its column
        rhs[(v, 0)] = c64::new(pull * chart[v].x, pull * chart[v].y);
    }
    let symbolic = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
    let matrix = SparseColMatRef::new(symbolic, &values);
    let llt = matrix.sp_cholesky(Side::Lower).ok()?;
    llt.solve_in_place(rhs.as_mut());
    let uv: Vec<DVec2> = (0..n).map(|v| DVec2::new(rhs[(v, 0)].re, rhs[(v, 0)].im)).collect();
    uv.iter().all(|p| p.is_finite()).then_some(uv)
}

/// How far the middle of each side of the square bulges out (in UV units).
const BULGE: f64 = 0.01;
/// The uniform share added to every edge's weight, relative to the median cotangent weight.
const UNIFORM_SHARE: f64 = 1e-3;

/// The fallback square wound UV of a disk region: `faces` as indices into `positions` (space) and
/// `chart` (the chart's UV, B^L's corners on the unit square's, the solves' start), `edges`
/// the region's [`super::edge_counts`]. `None`
/// if the region has no single rim loop, the rim's nearest vertices to the corners are not four
/// distinct ones in counter-clockwise order, or the result folds a face. O(region · solver
/// iterations).
pub(crate) fn square_uv(
    faces: &[Vec<u32>],
    positions: &[DVec3],
    chart: &[DVec2],
    edges: &FxHashMap<(u32, u32), u32>,
) -> Option<Vec<DVec2>> {
    let n = chart.len();
    let rim = boundary_loop(faces, edges, n)?;
    let k = rim.len();
    let targets = [DVec2::new(0.0, 0.0), DVec2::new(1.0, 0.0), DVec2::new(1.0, 1.0), DVec2::new(0.0, 1.0)];
    let at: [usize; 4] = targets.map(|t| {
        (0..k)
            .min_by(|&a, &b| {
                chart[rim[a] as usize]
                    .distance_squared(t)
                    .total_cmp(&chart[rim[b] as usize].distance_squared(t))
            })
            .expect("a rim")
    });
    // Distinct and counter-clockwise along the rim (which has the region on its left).
    let rel = at.map(|i| (i + k - at[0]) % k);
    if !(rel[0] < rel[1] && rel[1] < rel[2] && rel[2] < rel[3]) {
        return None;
    }
    let weights = Weights::new(faces, positions, n);
    // Rim positions along each side: side d runs from corner d to corner d + 1.
    let side_of = |step: usize| -> (usize, usize) {
        // (side, position of the rim vertex `step` after corner 0 in rim order)
        let d = (0..4).rev().find(|&d| rel[d] <= step).expect("rel[0] = 0");
        (d, step)
    };
    let mut fixed = vec![false; n];
    let mut value = vec![0.0; n];
    // u: 0 on side 3 (corner 3 -> corner 0), 1 on side 1 (corner 1 -> corner 2).
    let mut sides = vec![usize::MAX; n]; // interior
    for step in 0..k {
        let (d, _) = side_of(step);
        sides[rim[(at[0] + step) % k] as usize] = d;
    }
    for d in 0..4 {
        sides[rim[at[d]] as usize] = 4 + d; // corners: 4..8
    }
    let solve_axis = |zero: [usize; 3], one: [usize; 3], start: &dyn Fn(usize) -> f64| -> Option<Vec<f64>> {
        let mut fixed = vec![false; n];
        let mut x: Vec<f64> = (0..n).map(start).collect();
        for v in 0..n {
            if zero.contains(&sides[v]) {
                fixed[v] = true;
                x[v] = 0.0;
            } else if one.contains(&sides[v]) {
                fixed[v] = true;
                x[v] = 1.0;
            }
        }
        weights.solve(&fixed, &mut x).then_some(x)
    };
    // Side 3 with corners 3 and 0 (4 + 3, 4 + 0) for u = 0; side 1 with corners 1 and 2.
    let u = solve_axis([3, 7, 4], [1, 5, 6], &|v| chart[v].x)?;
    let v = solve_axis([0, 4, 5], [2, 6, 7], &|v| chart[v].y)?;
    // The rim on the square's sides, each side's coordinate made increasing along it.
    let mut uv: Vec<DVec2> = chart.to_vec();
    for d in 0..4 {
        let (a, b) = (rel[d], if d == 3 { k } else { rel[d + 1] });
        let len = b - a;
        let mut last = 0.0f64;
        for (j, step) in (a..=b).enumerate() {
            let w = rim[(at[0] + step) % k] as usize;
            let s = if j == 0 {
                0.0
            } else if step == b {
                1.0
            } else {
                let raw = match d {
                    0 => u[w],
                    1 => v[w],
                    2 => 1.0 - u[w],
                    _ => 1.0 - v[w],
                };
                // Strictly increasing, and leaving room for the rest of the side.
                let floor = last + 1e-9;
                let ceiling = 1.0 - (len - j) as f64 * 1e-9;
                raw.clamp(floor, ceiling.max(floor))
            };
            last = s;
            let out = BULGE * 4.0 * s * (1.0 - s);
            uv[w] = match d {
                0 => DVec2::new(s, -out),
                1 => DVec2::new(1.0 + out, s),
                2 => DVec2::new(1.0 - s, 1.0 + out),
                _ => DVec2::new(-out, 1.0 - s),
            };
            fixed[w] = true;
        }
    }
    // The interior: harmonic with the rim fixed, one coordinate at a time.
    for axis in 0..2 {
        for (w, val) in value.iter_mut().enumerate() {
            *val = if axis == 0 { uv[w].x } else { uv[w].y };
        }
        if !weights.solve(&fixed, &mut value) {
            return None;
        }
        for (w, &val) in value.iter().enumerate() {
            if axis == 0 {
                uv[w].x = val;
            } else {
                uv[w].y = val;
            }
        }
    }
    faces.iter().all(|p| !folds(&uv, p)).then_some(uv)
}

/// The symmetric weight matrix of the region's Laplacian, rows in compressed form.
struct Weights {
    offsets: Vec<usize>,
    cols: Vec<u32>,
    vals: Vec<f64>,
    diag: Vec<f64>,
}

impl Weights {
    fn new(faces: &[Vec<u32>], positions: &[DVec3], n: usize) -> Weights {
        // Cotangent weight per directed corner pair, from each fan triangle.
        let mut pairs: Vec<(u32, u32, f64)> = Vec::new();
        for p in faces {
            for m in 1..p.len().saturating_sub(1) {
                let t = [p[0], p[m], p[m + 1]];
                for c in 0..3 {
                    let (o, a, b) = (t[c], t[(c + 1) % 3], t[(c + 2) % 3]);
                    let (e, f) = (
                        positions[a as usize] - positions[o as usize],
                        positions[b as usize] - positions[o as usize],
                    );
                    let cross = e.cross(f).length();
                    let cot = if cross > 0.0 { (e.dot(f) / cross).clamp(-1e6, 1e6) } else { 0.0 };
                    pairs.push((a.min(b), a.max(b), 0.5 * cot));
                }
            }
            // Polygon edges not in a fan triangle's opposite list still join: the uniform share.
            for j in 0..p.len() {
                let (a, b) = (p[j], p[(j + 1) % p.len()]);
                pairs.push((a.min(b), a.max(b), 0.0));
            }
        }
        pairs.sort_unstable_by_key(|x| (x.0, x.1));
        let mut merged: Vec<(u32, u32, f64)> = Vec::with_capacity(pairs.len() / 2);
        for (a, b, w) in pairs {
            match merged.last_mut() {
                Some(last) if last.0 == a && last.1 == b => last.2 += w,
                _ => merged.push((a, b, w)),
            }
        }
        let mut positive: Vec<f64> = merged.iter().map(|e| e.2).filter(|&w| w > 0.0).collect();
        let median = if positive.is_empty() {
            1.0
        } else {
            let mid = positive.len() / 2;
            *positive.select_nth_unstable_by(mid, f64::total_cmp).1
        };
        let floor = UNIFORM_SHARE * median;
        let mut rows: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
        for (a, b, w) in merged {
            let w = w.max(0.0) + floor;
            rows[a as usize].push((b, w));
            rows[b as usize].push((a, w));
        }
        let mut offsets = Vec::with_capacity(n + 1);
        let (mut cols, mut vals, mut diag) = (Vec::new(), Vec::new(), vec![0.0; n]);
        offsets.push(0);
        for (i, row) in rows.iter().enumerate() {
            for &(j, w) in row {
                cols.push(j);
                vals.push(w);
                diag[i] += w;
            }
            offsets.push(cols.len());
        }
        Weights { offsets, cols, vals, diag }
    }

    /// Solves `L x = 0` at the free vertices, `x` given at the `fixed` ones, starting from `x`:
    /// Jacobi-preconditioned conjugate gradients, a bounded number of steps. `false` if the
    /// matrix is not positive definite on the free vertices (a free part with no fixed one).
    fn solve(&self, fixed: &[bool], x: &mut [f64]) -> bool {
        let n = x.len();
        let free: Vec<usize> = (0..n).filter(|&i| !fixed[i]).collect();
        if free.is_empty() {
            return true;
        }
        // Residual r = -(L x) at the free rows, L = D - W.
        let apply = |x: &[f64], i: usize| -> f64 {
            let s: f64 =
                (self.offsets[i]..self.offsets[i + 1]).map(|e| self.vals[e] * x[self.cols[e] as usize]).sum();
            self.diag[i] * x[i] - s
        };
        let mut r: Vec<f64> = vec![0.0; n];
        for &i in &free {
            r[i] = -apply(x, i);
        }
        let mut z: Vec<f64> = vec![0.0; n];
        for &i in &free {
            z[i] = r[i] / self.diag[i];
        }
        let mut p = z.clone();
        let mut rz: f64 = free.iter().map(|&i| r[i] * z[i]).sum();
        // Down to a millionth of the starting residual (the start is the chart, already close),
        // in at most a few times sqrt(n) steps: the UV is handed out in float32, and whatever
        // the solve leaves is judged by the fold test and the distortion after it.
        let tol = 1e-12 * free.iter().map(|&i| r[i] * r[i]).sum::<f64>();
        let steps = 100 + 8 * (free.len() as f64).sqrt() as usize;
        let mut ap = vec![0.0; n];
        for _ in 0..steps {
            if free.iter().map(|&i| r[i] * r[i]).sum::<f64>() <= tol {
                return true;
            }
            // A p on the free rows, with p zero at the fixed vertices.
            for &i in &free {
                let s: f64 = (self.offsets[i]..self.offsets[i + 1])
                    .filter(|&e| !fixed[self.cols[e] as usize])
                    .map(|e| self.vals[e] * p[self.cols[e] as usize])
                    .sum();
                ap[i] = self.diag[i] * p[i] - s;
            }
            let pap: f64 = free.iter().map(|&i| p[i] * ap[i]).sum();
            if pap <= 0.0 {
                return false;
            }
            let alpha = rz / pap;
            for &i in &free {
                x[i] += alpha * p[i];
                r[i] -= alpha * ap[i];
                z[i] = r[i] / self.diag[i];
            }
            let rz_next: f64 = free.iter().map(|&i| r[i] * z[i]).sum();
            let beta = rz_next / rz;
            rz = rz_next;
            for &i in &free {
                p[i] = z[i] + beta * p[i];
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::uv::edge_counts;

    /// An `n x n` grid of unit cells over `[0, 1]^2`, two triangles each.
    fn grid(n: usize) -> (Vec<Vec<u32>>, Vec<DVec3>, Vec<DVec2>) {
        let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        let mut faces = Vec::new();
        for j in 0..n {
            for i in 0..n {
                faces.push(vec![id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push(vec![id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let chart: Vec<DVec2> =
            (0..=n).flat_map(|j| (0..=n).map(move |i| DVec2::new(i as f64, j as f64) / n as f64)).collect();
        let positions = chart.iter().map(|c| c.extend(0.0)).collect();
        (faces, positions, chart)
    }

    #[test]
    fn a_square_grid_maps_onto_itself() {
        let (faces, positions, chart) = grid(8);
        let uv = square_uv(&faces, &positions, &chart, &edge_counts(&faces)).expect("a disk");
        for (a, b) in uv.iter().zip(&chart) {
            assert!(a.distance(*b) < 0.011, "{a} vs {b}");
        }
    }
}
