//! The chart: 2-D coordinates for every patch vertex, where all box tests happen
//! (ALGORITHM.md, "Chart").
//!
//! `Planar` projects onto the seed quad's plane. `Exp` is a discrete exponential map
//! (Schmidt, Grimm & Wyvill 2006): Dijkstra over patch edges from the seed; a vertex's position
//! is the weighted average of the estimates from its settled neighbours ("upwind averaging"),
//! each estimate being the neighbour's position plus the edge vector expressed in the
//! neighbour's tangent frame; frames are carried from the Dijkstra parent by the minimal
//! rotation between vertex normals.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use glam::{DQuat, DVec2, DVec3};

use crate::leveling::Patch;
use crate::seed::{SeedQuad, tangent_frame};
use crate::{ChartKind, Topology};

/// A tangent frame: `[e1, e2, normal]`.
type Frame = [DVec3; 3];

/// A heap entry: a tentative distance offered to `vertex` through `parent`, packed so that the
/// smallest distance comes first, ties broken by vertex then parent (deterministic).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Entry(Reverse<u128>);

impl Entry {
    fn new(dist: f64, vertex: u32, parent: u32) -> Entry {
        // Distances are finite and >= 0: their bits sort as the numbers do.
        debug_assert!(dist >= 0.0);
        Entry(Reverse(u128::from(dist.to_bits()) << 64 | u128::from(vertex) << 32 | u128::from(parent)))
    }

    fn dist(self) -> f64 {
        f64::from_bits((self.0.0 >> 64) as u64)
    }

    fn vertex(self) -> u32 {
        (self.0.0 >> 32) as u32
    }

    fn parent(self) -> u32 {
        self.0.0 as u32
    }
}

/// Chart coordinates of the patch's vertices, indexed by local vertex id. Grows with the patch.
#[derive(Debug, Clone)]
pub(crate) struct Chart {
    kind: ChartKind,
    center: DVec3,
    seed_frame: Frame,
    /// Chart position per local vertex.
    pub uv: Vec<DVec2>,
    /// Position in space per local vertex (a compact copy of the mesh's, read many times).
    pos: Vec<DVec3>,
    frames: Vec<Frame>,
    /// Area-weighted vertex normal per local vertex (zero if degenerate).
    normals: Vec<DVec3>,
    dist: Vec<f64>,
    settled: Vec<bool>,
    heap: BinaryHeap<Entry>,
    /// `false`: single-parent estimates only (kept to measure upwind averaging against).
    pub upwind: bool,
    /// Scratch lists of a vertex's settled neighbours, and of all its neighbours.
    sources: Vec<usize>,
    neighbors: Vec<u32>,
}

impl Chart {
    /// Charts the level-0 vertices: their projection onto the seed plane. O(level 0).
    pub fn new(kind: ChartKind, seed: &SeedQuad, topo: &Topology, patch: &Patch) -> Chart {
        let seed_frame = [seed.e1, seed.e2, seed.normal];
        // A patch's vertex arrays keep the capacity of the last tag's patch: so many vertices
        // are likely again, and growing by doubling would copy them.
        let cap = patch.verts.capacity();
        let mut chart = Chart {
            kind,
            center: seed.center,
            seed_frame,
            uv: Vec::with_capacity(cap),
            pos: Vec::with_capacity(cap),
            frames: Vec::with_capacity(cap),
            normals: Vec::with_capacity(cap),
            dist: Vec::with_capacity(cap),
            settled: Vec::with_capacity(cap),
            heap: BinaryHeap::new(),
            upwind: true,
            sources: Vec::new(),
            neighbors: Vec::new(),
        };
        chart.resize(topo, patch);
        for (local, &v) in patch.verts.iter().enumerate() {
            let p = chart.pos[local];
            chart.uv[local] = chart.project(p);
            chart.dist[local] = p.distance(seed.center);
            chart.normals[local] = topo.vertex_normal(v);
            chart.frames[local] = transport(seed_frame, or(chart.normals[local], seed.normal));
            chart.settled[local] = true;
        }
        chart
    }

    /// Area-weighted unit normal of local vertex `lv` (zero if every face round it is
    /// degenerate).
    #[inline]
    pub fn normal(&self, lv: usize) -> DVec3 {
        self.normals[lv]
    }

    /// Orthogonal projection onto the seed plane, in the seed frame.
    pub fn project(&self, p: DVec3) -> DVec2 {
        let d = p - self.center;
        DVec2::new(d.dot(self.seed_frame[0]), d.dot(self.seed_frame[1]))
    }

    /// Room for the patch's vertices, the new ones' positions copied.
    fn resize(&mut self, topo: &Topology, patch: &Patch) {
        let n = patch.verts.len();
        self.pos.extend(patch.verts[self.pos.len()..].iter().map(|&v| topo.position(v)));
        self.uv.resize(n, DVec2::ZERO);
        self.frames.resize(n, self.seed_frame);
        self.normals.resize(n, DVec3::ZERO);
        self.dist.resize(n, f64::INFINITY);
        self.settled.resize(n, false);
    }

    /// Charts the vertices of patch faces `first_new_face..`. O(new faces · degree · log).
    pub fn extend(&mut self, topo: &Topology, patch: &Patch, first_new_face: usize) {
        self.resize(topo, patch);
        if self.kind == ChartKind::Planar {
            for local in 0..patch.verts.len() {
                if !self.settled[local] {
                    self.uv[local] = self.project(self.pos[local]);
                    self.normals[local] = topo.vertex_normal(patch.verts[local]);
                    self.settled[local] = true;
                }
            }
            return;
        }
        for lf in first_new_face..patch.faces.len() {
            let corners = patch.face_corners(lf);
            let k = corners.len();
            for j in 0..k {
                let (a, b) = (corners[j], corners[crate::topology::next(j, k)]);
                for (s, t) in [(a, b), (b, a)] {
                    if self.settled[s as usize] && !self.settled[t as usize] {
                        self.push(topo, patch, s, t);
                    }
                }
            }
        }
        let mut neighbors = std::mem::take(&mut self.neighbors); // reused: no allocation per vertex
        while let Some(e) = self.heap.pop() {
            let (vertex, parent, dist) = (e.vertex(), e.parent(), e.dist());
            let w = vertex as usize;
            if self.settled[w] || dist > self.dist[w] {
                continue; // settled, or a stale offer beaten by a shorter one
            }
            // Enumerated once: the settled ones are the upwind sources, the others are offered
            // a path through `w` once it is settled.
            neighbors.clear();
            patch.for_each_neighbor(vertex, |x| neighbors.push(x));
            self.settle(topo, patch, w, parent as usize, dist, &neighbors);
            for &x in &neighbors {
                if !self.settled[x as usize] {
                    self.push(topo, patch, vertex, x);
                }
            }
        }
        self.neighbors = neighbors;
    }

    /// Offers `to` a path through settled `from`; queued only if shorter than its best so far
    /// (`dist` holds tentative distances of unsettled vertices).
    fn push(&mut self, topo: &Topology, patch: &Patch, from: u32, to: u32) {
        let len = self.pos[from as usize].distance(self.pos[to as usize]);
        let dist = self.dist[from as usize] + len;
        if dist < self.dist[to as usize] {
            if self.dist[to as usize] == f64::INFINITY {
                // First offer: its settling will read the faces round it (its normal).
                topo.prefetch_fan(patch.verts[to as usize]);
            }
            self.dist[to as usize] = dist;
            self.heap.push(Entry::new(dist, to, from));
        }
    }

    /// Settles `w`, reached through `parent`, from its settled `neighbors` (with repeats).
    fn settle(
        &mut self,
        topo: &Topology,
        patch: &Patch,
        w: usize,
        parent: usize,
        dist: f64,
        neighbors: &[u32],
    ) {
        let gw = patch.verts[w];
        let pw = self.pos[w];
        let mut sources = std::mem::take(&mut self.sources); // reused: no allocation per vertex
        sources.clear();
        if self.upwind {
            for &u in neighbors {
                if self.settled[u as usize] && !sources.contains(&(u as usize)) {
                    sources.push(u as usize);
                }
            }
        }
        if sources.is_empty() {
            sources.push(parent);
        }
        let (mut sum, mut weight) = (DVec2::ZERO, 0.0);
        for &u in &sources {
            let (est, len2) = self.estimate(u, pw - self.pos[u]);
            // Inverse squared edge length; a zero-length edge decides alone.
            let wgt = if len2 > 0.0 { 1.0 / len2 } else { 1e300 };
            sum += est * wgt;
            weight += wgt;
        }
        self.sources = sources;
        self.uv[w] = sum / weight;
        self.dist[w] = dist;
        self.normals[w] = topo.vertex_normal(gw);
        self.frames[w] = transport(self.frames[parent], or(self.normals[w], self.frames[parent][2]));
        self.settled[w] = true;
    }

    /// The estimate of a neighbour at offset `e` from settled vertex `u`: `u`'s chart position
    /// plus `e` projected onto `u`'s tangent plane, rescaled to its length.
    fn estimate(&self, u: usize, e: DVec3) -> (DVec2, f64) {
        let [e1, e2, n] = self.frames[u];
        let len2 = e.length_squared();
        let t = e - n * n.dot(e);
        let tl2 = t.length_squared();
        let t = if tl2 > 0.0 { t * (len2 / tl2).sqrt() } else { t };
        (self.uv[u] + DVec2::new(t.dot(e1), t.dot(e2)), len2)
    }

    /// A chart point carried back to space: through the seed plane (planar), or from the
    /// nearest charted vertex along its tangent frame (exp). O(patch vertices).
    pub fn to_space(&self, q: DVec2) -> DVec3 {
        if self.kind == ChartKind::Planar {
            let [e1, e2, _] = self.seed_frame;
            return self.center + e1 * q.x + e2 * q.y;
        }
        let nearest = (0..self.uv.len())
            .filter(|&u| self.settled[u])
            .min_by(|&a, &b| self.uv[a].distance_squared(q).total_cmp(&self.uv[b].distance_squared(q)))
            .expect("level 0 is charted");
        let [e1, e2, _] = self.frames[nearest];
        let d = q - self.uv[nearest];
        self.pos[nearest] + e1 * d.x + e2 * d.y
    }
}

fn or(n: DVec3, fallback: DVec3) -> DVec3 {
    if n == DVec3::ZERO { fallback } else { n }
}

/// Carries a frame onto the tangent plane of `normal` by the minimal rotation between normals.
fn transport(frame: Frame, normal: DVec3) -> Frame {
    let [e1, _, n] = frame;
    let rotated = if n.dot(normal) > -0.999_999 { DQuat::from_rotation_arc(n, normal) * e1 } else { e1 };
    let (e1, e2) = tangent_frame(normal, &[rotated, frame[1]]);
    [e1, e2, normal]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mean relative errors `(radius, position)` of the chart against the sphere's exact
    /// logarithmic map at the seed centre, on an irregular triangulation of a sphere cap, with
    /// and without upwind averaging (ALGORITHM.md asks for this measurement).
    fn sphere_cap_error(upwind: bool) -> (f64, f64) {
        use crate::seed::seed_quad;
        let (n, radius) = (40usize, 2.0);
        let mut state = 12345u64;
        let mut rand = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut positions = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let jit = if i > 0 && j > 0 && i < n && j < n { 0.35 } else { 0.0 };
                let u = (i as f64 + jit * (rand() - 0.5)) / n as f64 * 2.0 - 1.0;
                let v = (j as f64 + jit * (rand() - 0.5)) / n as f64 * 2.0 - 1.0;
                positions.push(DVec3::new(u, v, 0.9).normalize() * radius);
            }
        }
        let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        let mut tris = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                if rand() < 0.5 {
                    tris.extend([[a, b, c], [a, c, d]]);
                } else {
                    tris.extend([[a, b, d], [b, c, d]]);
                }
            }
        }
        let topo = Topology::from_triangles(positions, &tris).unwrap();
        let face = (2 * (n / 2 * n + n / 2)) as u32;
        let seed = seed_quad(&topo, face);
        let mut patch = Patch::new(&topo, &seed.level0);
        let mut chart = Chart::new(ChartKind::Exp, &seed, &topo, &patch);
        chart.upwind = upwind;
        while !patch.exhausted {
            let first = patch.grow(&topo, |_| true);
            chart.extend(&topo, &patch, first);
        }
        // The exact logarithmic map of the sphere at the seed centre, in the seed frame.
        let centre = seed.center.normalize();
        let (e1, e2) = tangent_frame(centre, &[seed.e1]);
        let (mut radial, mut full, mut count) = (0.0, 0.0, 0);
        for (lv, &v) in patch.verts.iter().enumerate() {
            let p = topo.position(v).normalize();
            let geodesic = radius * centre.angle_between(p);
            if geodesic > 0.2 {
                let t = (p - centre * centre.dot(p)).normalize();
                let exact = DVec2::new(t.dot(e1), t.dot(e2)) * geodesic;
                radial += (chart.uv[lv].length() - geodesic).abs() / geodesic;
                full += (chart.uv[lv] - exact).length() / geodesic;
                count += 1;
            }
        }
        (radial / count as f64, full / count as f64)
    }

    #[test]
    fn upwind_averaging_measures_closer_to_the_exact_log_map_than_one_parent() {
        let (single, upwind) = (sphere_cap_error(false), sphere_cap_error(true));
        println!(
            "sphere cap, mean relative error: radius single {:.4} upwind {:.4}; \
             position (exact log map) single {:.4} upwind {:.4}",
            single.0, upwind.0, single.1, upwind.1
        );
        assert!(upwind.1 < single.1, "upwind {upwind:?} vs single parent {single:?}");
        assert!(upwind.1 < 0.02 && upwind.0 < 0.02, "upwind error {upwind:?}");
    }

    #[test]
    fn transport_keeps_a_right_handed_orthonormal_frame() {
        let f = [DVec3::X, DVec3::Y, DVec3::Z];
        let n = DVec3::new(0.3, -0.2, 1.0).normalize();
        let [a, b, c] = transport(f, n);
        assert!((a.length() - 1.0).abs() < 1e-12 && (b.length() - 1.0).abs() < 1e-12);
        assert!(a.dot(c).abs() < 1e-12 && b.dot(c).abs() < 1e-12);
        assert!((a.cross(b) - c).length() < 1e-12);
        // Minimal rotation: e1 stays close to X.
        assert!(a.dot(DVec3::X) > 0.95);
    }
}
