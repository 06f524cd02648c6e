//! ML — mesh leveling (Section 3.2): the level boxes `B^i` grown from the seed box by the
//! anchor vectors, the patch grown lazily to cover each, anchor snapping, and the pinwheel
//! sub-boxes `b_d` of each ring. [`Leveling`] owns that state and its growth loop; MT
//! (`tagging`) tags the faces of each ring it offers, and follows the patch as it grows.

use glam::{DVec2, DVec3};
use robust::{Coord, orient2d};

use crate::chart::Chart;
use crate::seed::{SeedQuad, seed_quad};
use crate::topology::next;
use crate::topology::patch::{LocalFace, LocalVertex, Patch};
use crate::{Anchor, ChartKind, Shape, Step, TagOptions, Topology};

/// Relative tolerance of the box tests, scaled by the seed's anchor-vector length.
const REL_TOL: f64 = 1e-9;
/// The interior angles a seed quad may have for `Shape::Seed`: 30 to 150 degrees.
const MIN_SEED_CORNER_ANGLE: f64 = 30.0 * std::f64::consts::PI / 180.0;
const MAX_SEED_CORNER_ANGLE: f64 = 150.0 * std::f64::consts::PI / 180.0;
/// Snap radius of an anchor, as a fraction of its anchor vector's length.
const SNAP_FRACTION: f64 = 1.0 / 3.0;
/// How many times an empty level's box is enlarged before growth is declared stopped.
const EMPTY_LEVEL_RETRIES: u32 = 4;

/// What ML offers each level's ring to: MT's re-leveling, admission and sorting.
pub(crate) trait LevelTagger {
    /// The patch grew (the faces past those `mt` has seen are new), and the chart charted the
    /// local vertices `changed` again (their paths got shorter).
    fn patch_grew(&mut self, ml: &Leveling, changed: Vec<LocalVertex>);
    /// Tags level `i` in `ring` (MT, Section 3.3): the level's local faces in order, or none
    /// where no face fell in it.
    fn tag_level(&mut self, ml: &Leveling, i: u32, ring: &Ring) -> Vec<LocalFace>;
    /// Whether an untagged patch face still touches the region (growth can go on).
    fn can_grow(&self, ml: &Leveling) -> bool;
}

/// ML's state: the seed, the patch grown lazily round it, its chart, the level boxes
/// `B^0..B^i` with their anchors, and the anchor vectors that grow one box into the next.
pub(crate) struct Leveling<'a> {
    pub topo: &'a Topology,
    pub opts: TagOptions,
    pub seed: SeedQuad,
    pub patch: Patch<'a>,
    pub chart: Chart,
    /// The anchor vectors `v_d` (Eq. 1), scaled to the step asked for.
    vectors: [DVec2; 4],
    /// Tolerance of the box tests.
    pub tol: f64,
    pub boxes: Vec<Quad>,
    pub anchors: Vec<[Anchor; 4]>,
    /// Local vertices outside the last box (anchor candidates), and how many patch vertices
    /// it has seen.
    open: Vec<LocalVertex>,
    open_seen: usize,
    /// Quarter turns from `B^i`'s corner labels to the box's own corners (`Shape::Square`; 0
    /// for `Shape::Seed`): the wound UV turns by them so that u runs along `angle`.
    pub uv_turn: u8,
}

impl<'a> Leveling<'a> {
    /// MS and `B^0`: the seed quad, the patch of its level 0, its chart, the seed box and the
    /// anchor vectors.
    pub fn new(topo: &'a Topology, face: u32, opts: TagOptions) -> Self {
        let seed = seed_quad(topo, face);
        let patch = Patch::new(topo, &seed.level0);
        let chart = Chart::new(opts.chart, &seed, topo, &patch);
        let mut ml = Leveling {
            topo,
            opts,
            seed,
            patch,
            chart,
            vectors: [DVec2::ZERO; 4],
            tol: 0.0,
            boxes: Vec::new(),
            anchors: Vec::new(),
            open: Vec::new(),
            open_seen: 0,
            uv_turn: 0,
        };
        ml.open = (0..ml.patch.num_vertices() as u32).map(LocalVertex).collect();
        ml.open_seen = ml.patch.num_vertices();
        ml.init_seed_box();
        ml
    }

    /// ML for level `i`: the candidate box from `B^{i-1}` and the anchor vectors (Eq. 2), the
    /// patch grown to cover it (step 1), anchors snapped (step 2), and the ring offered to MT.
    /// Where no face falls in it (faces much larger than the seed), the box is enlarged and
    /// offered again, up to `EMPTY_LEVEL_RETRIES` times. Pushes `B^i` and its anchors and
    /// returns the level's faces; `None` where growth has stopped.
    pub fn level(&mut self, i: u32, mt: &mut impl LevelTagger) -> Option<Vec<LocalFace>> {
        let prev = *self.boxes.last().expect("B^0 exists");
        // Boxes are nested: a vertex inside B^{i-1} is never an anchor again.
        let tol = self.tol;
        let uv = &self.chart.uv;
        self.open.retain(|&lv| !prev.contains(uv[lv.idx()], tol));
        let mut outer = candidates(&prev, &self.vectors, self.tol);
        for _ in 0..=EMPTY_LEVEL_RETRIES {
            let radius = self.vectors.map(|v| v.length() * SNAP_FRACTION);
            self.grow_to_cover(&outer, radius.iter().copied().fold(0.0, f64::max), 0.0, mt);
            let (chosen, quad) = snap_anchors(
                &prev,
                &outer,
                &radius,
                &self.chart,
                &self.open,
                |u| self.usable_vertex(u),
                self.tol,
            );
            // The patch covers the disc round the seed through the box's farthest corner, so
            // that the chart's distance to each of the level's vertices is settled by every
            // path shorter than it: a vertex on such a path is charted no farther than the
            // path's length, so it is inside the disc and the patch reaches it. Without it the
            // radius of a vertex near the last level's rim could exceed its edge-path distance
            // in the whole mesh (the shortest path leaves the patch): up to 1.089x on the 12k
            // hard scans and 1.085x on cheburashka; a box widened by a level step still left
            // 1.065x on cheburashka (docs/evaluation.md).
            let reach = quad.0.iter().map(|c| c.length()).fold(0.0, f64::max);
            self.grow_to_cover(&quad, 0.0, reach, mt);
            let ring = Ring { inner: prev, outer: quad, tol: self.tol };
            let faces = mt.tag_level(self, i, &ring);
            if !faces.is_empty() {
                let anchors = [0, 1, 2, 3].map(|d| {
                    let vertex = chosen[d].map(|lv| self.patch.global_vertex(lv));
                    Anchor {
                        vertex,
                        chart: quad.0[d],
                        point: match vertex {
                            Some(v) => self.topo.position(v),
                            None => self.chart.to_space(&self.patch, quad.0[d]),
                        },
                    }
                });
                self.boxes.push(quad);
                self.anchors.push(anchors);
                return Some(faces);
            }
            if self.patch.exhausted && self.patch.frontier.is_empty() && !mt.can_grow(self) {
                break;
            }
            // Nothing fell in this box (faces much larger than the seed): enlarge it.
            outer = candidates(&quad, &self.vectors, self.tol);
        }
        None
    }

    /// Grows the patch ring by ring until no frontier vertex lies in `quad`, within `radius` of
    /// one of its corners or within `reach` of the seed centre, or the component is used up
    /// (ML step 1); tells `mt` after each ring.
    fn grow_to_cover(&mut self, quad: &Quad, radius: f64, reach: f64, mt: &mut impl LevelTagger) {
        // Per local vertex: 0 not judged yet, 1 in the box or a corner disc, 2 outside. A
        // vertex is judged once per call, however many steps the frontier takes round it.
        let mut judged = vec![0u8; self.patch.num_vertices()];
        loop {
            judged.resize(self.patch.num_vertices(), 0); // new vertices since the last step
            let (chart, tol, planar, up) =
                (&self.chart, self.tol, self.opts.chart == ChartKind::Planar, self.seed.normal);
            let mut any = false;
            for &lv in &self.patch.frontier {
                let j = &mut judged[lv.idx()];
                if *j == 0 {
                    // The box itself, discs of the snap radius round its corners (where
                    // anchors are looked for; not the whole box widened, which would grow a
                    // ring too many), and the disc of radius `reach` round the seed.
                    let (x, n) = (chart.uv[lv.idx()], chart.normal(lv));
                    let inside = (!planar || faces_up(n, up))
                        && (quad.contains(x, tol)
                            || x.length() <= reach
                            || quad.0.iter().any(|c| c.distance(x) <= radius));
                    *j = if inside { 1 } else { 2 };
                }
                any |= *j == 1;
            }
            if !any || self.patch.exhausted {
                return;
            }
            // Grow only where the box is not covered yet: the patch hugs the box.
            let first = self.patch.grow(self.topo, |lv| judged[lv.idx()] == 1);
            self.chart.extend(self.topo, &self.patch, first);
            self.open.extend((self.open_seen as u32..self.patch.num_vertices() as u32).map(LocalVertex));
            self.open_seen = self.patch.num_vertices();
            let changed = self.chart.take_changed();
            mt.patch_grew(self, changed);
        }
    }

    /// In the planar chart, a vertex whose normal points away from the seed's is never used.
    fn usable_vertex(&self, lv: LocalVertex) -> bool {
        self.opts.chart != ChartKind::Planar || faces_up(self.chart.normal(lv), self.seed.normal)
    }

    /// `B^0` and the anchor vectors (Eq. 1), for the chosen shape.
    fn init_seed_box(&mut self) {
        let q: [DVec2; 4] = [0, 1, 2, 3].map(|d| match self.seed.corner_vertices[d] {
            Some(v) => self.chart.uv[self.patch.local_vertex(v).expect("seed corners are in level 0").idx()],
            None => self.chart.project(self.seed.corners[d]),
        });
        let seed_box = Quad::new(q);
        let scale = q.iter().map(|p| p.length()).fold(0.0, f64::max);
        // A seed quad with a nearly straight or a needle corner (a sliver mate, almost a
        // triangle) cannot split a ring into four sub-boxes: two anchor lines nearly coincide
        // and the pinwheel skews. It uses the square instead; thin quads with proper corners
        // keep their shape.
        let (lo, hi) = seed_box.corner_angle_range();
        let use_seed = self.opts.shape == Shape::Seed
            && seed_box.is_strictly_convex(REL_TOL * scale)
            && lo >= MIN_SEED_CORNER_ANGLE
            && hi <= MAX_SEED_CORNER_ANGLE;
        let (b0, vertices) = if use_seed {
            (seed_box, self.seed.corner_vertices)
        } else {
            let (b0, turn) = self.square_box(&q);
            self.uv_turn = turn;
            (b0, [None; 4])
        };
        self.vectors = [0, 1, 2, 3].map(|d| b0.0[d] - b0.0[(d + 2) % 4]);
        // The vectors grow the box by their length over sqrt(1 + aspect^2) along the short
        // side per level: scaled to the step asked for.
        let aspect = if use_seed { 1.0 } else { self.opts.aspect };
        let grows_by =
            self.vectors.iter().map(|v| v.length()).sum::<f64>() / 4.0 / (1.0 + aspect * aspect).sqrt();
        let step = match self.opts.step {
            Step::Seed => None,
            Step::Local => self.local_edge_length(),
            Step::Length(len) => Some(len),
        };
        if let Some(step) = step.filter(|_| grows_by > 0.0) {
            self.vectors = self.vectors.map(|v| v * (step / grows_by));
        }
        let reach = self.vectors.iter().map(|v| v.length()).fold(0.0, f64::max);
        self.tol = REL_TOL * reach;
        let anchors = [0, 1, 2, 3].map(|d| Anchor {
            vertex: vertices[d],
            chart: b0.0[d],
            point: match vertices[d] {
                Some(v) => self.topo.position(v),
                None => self.chart.to_space(&self.patch, b0.0[d]),
            },
        });
        self.boxes.push(b0);
        self.anchors.push(anchors);
    }

    /// The smallest `aspect` rectangle turned by `angle`, centred on the seed centre, holding
    /// the seed quad; corners labelled to match `p0..p3` (docs/algorithm.md, MS step 3). Also
    /// the quarter turns `r` of that labelling: corner `d` is the rectangle's own corner
    /// `(d + r) mod 4`, counted from `-aspect u - w` (`u` along `angle`).
    fn square_box(&self, q: &[DVec2; 4]) -> (Quad, u8) {
        let (s, c) = self.opts.angle.sin_cos();
        let (u, w) = (DVec2::new(c, s), DVec2::new(-s, c));
        let a = self.opts.aspect;
        let mut k = q.iter().map(|p| (p.dot(u).abs() / a).max(p.dot(w).abs())).fold(0.0, f64::max);
        if k.is_nan() || k <= 0.0 {
            k = self.fallback_half_size();
        }
        let sq = [-a * u - w, a * u - w, a * u + w, -a * u + w].map(|p| p * k);
        let cost = |r: usize| (0..4).map(|d| sq[(d + r) % 4].distance_squared(q[d])).sum::<f64>();
        let r = (0..4).min_by(|&x, &y| cost(x).total_cmp(&cost(y))).expect("four rotations");
        (Quad::new([0, 1, 2, 3].map(|d| sq[(d + r) % 4])), r as u8)
    }

    /// The median length of the non-degenerate edges of the faces within two rings of the
    /// seed (faces sharing a vertex with level 0, and with those); `None` if all are zero.
    /// O(two rings).
    fn local_edge_length(&self) -> Option<f64> {
        let topo = self.topo;
        let mut faces: Vec<u32> = self.seed.level0.clone();
        for _ in 0..2 {
            let mut next = faces.clone();
            for &f in &faces {
                for &v in topo.face(f) {
                    next.extend_from_slice(topo.vertex_faces(v));
                }
            }
            next.sort_unstable();
            next.dedup();
            faces = next;
        }
        let mut lengths: Vec<f64> = Vec::with_capacity(3 * faces.len());
        for &f in &faces {
            let vs = topo.face(f);
            for j in 0..vs.len() {
                let len = topo.position(vs[j]).distance(topo.position(vs[next(j, vs.len())]));
                if len > 0.0 {
                    lengths.push(len);
                }
            }
        }
        if lengths.is_empty() {
            return None;
        }
        let mid = lengths.len() / 2;
        Some(*lengths.select_nth_unstable_by(mid, f64::total_cmp).1)
    }

    /// Half the mean edge length round the seed, for a seed of zero size.
    fn fallback_half_size(&self) -> f64 {
        let topo = self.topo;
        let (mut sum, mut n) = (0.0, 0usize);
        for &v in topo.face(self.seed.level0[0]) {
            for &f in topo.vertex_faces(v) {
                let vs = topo.face(f);
                for j in 0..vs.len() {
                    sum += topo.position(vs[j]).distance(topo.position(vs[(j + 1) % vs.len()]));
                    n += 1;
                }
            }
        }
        let h = 0.5 * sum / n.max(1) as f64;
        if h > 0.0 { h } else { 1.0 }
    }
}

/// A normal that does not point away from the seed's (degenerate elements count as facing).
pub(crate) fn faces_up(n: DVec3, seed_normal: DVec3) -> bool {
    n == DVec3::ZERO || n.dot(seed_normal) > 0.0
}

/// A convex quad in the chart, corners counter-clockwise: a level box `B^i`, with the unit
/// normals of its anchor lines precomputed for the hot tests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Quad(pub [DVec2; 4], Lines);

/// Anchor line `d` is `{x : n[d] . x = c[d]}`, `n[d]` the unit normal on its left (inside).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Lines {
    n: [DVec2; 4],
    c: [f64; 4],
}

#[inline]
fn coord(p: DVec2) -> Coord<f64> {
    Coord { x: p.x, y: p.y }
}

impl Quad {
    /// The quad with these corners.
    pub fn new(corners: [DVec2; 4]) -> Quad {
        let n = [0, 1, 2, 3].map(|d| (corners[(d + 1) % 4] - corners[d]).normalize_or_zero().perp());
        let c = [0, 1, 2, 3].map(|d| n[d].dot(corners[d]));
        Quad(corners, Lines { n, c })
    }

    /// Signed distance of `x` from anchor line `d` (`p_d -> p_{d+1}`), positive on the left
    /// (inside). Plain arithmetic: its error (~1e-16 of the coordinates) is far below the
    /// seed-scaled tolerance every caller compares it with.
    #[inline]
    pub fn side(&self, d: usize, x: DVec2) -> f64 {
        let d = d % 4;
        self.1.n[d].dot(x) - self.1.c[d]
    }

    /// Inside or on the boundary, within `tol` (a positive `tol` widens the quad).
    #[inline]
    pub fn contains(&self, x: DVec2, tol: f64) -> bool {
        (0..4).all(|d| self.side(d, x) >= -tol)
    }

    /// Strictly inside, by more than `tol`.
    #[inline]
    pub fn strictly_contains(&self, x: DVec2, tol: f64) -> bool {
        (0..4).all(|d| self.side(d, x) > tol)
    }

    /// Every corner turns left: Shewchuk's exact orient2d, and by more than `tol` in distance.
    pub fn is_strictly_convex(&self, tol: f64) -> bool {
        let c = &self.0;
        (0..4).all(|d| {
            let (a, b, e) = (c[d], c[(d + 1) % 4], c[(d + 2) % 4]);
            orient2d(coord(a), coord(b), coord(e)) > 0.0
                && self.side(d, e) > tol
                && self.side(d, c[(d + 3) % 4]) > tol
        })
    }

    /// Strictly convex and holding `inner` strictly inside.
    pub fn surrounds(&self, inner: &Quad, tol: f64) -> bool {
        self.is_strictly_convex(tol) && inner.0.iter().all(|&c| self.strictly_contains(c, tol))
    }

    /// The smallest and largest interior angles (radians).
    pub fn corner_angle_range(&self) -> (f64, f64) {
        let c = &self.0;
        (0..4)
            .map(|d| (c[(d + 3) % 4] - c[d]).angle_to(c[(d + 1) % 4] - c[d]).abs())
            .fold((f64::MAX, 0.0), |(lo, hi), a| (lo.min(a), hi.max(a)))
    }

    /// Mean of the corners.
    pub fn centroid(&self) -> DVec2 {
        self.0.iter().sum::<DVec2>() / 4.0
    }

    /// Unit direction of anchor line `d`.
    pub fn direction(&self, d: usize) -> DVec2 {
        -self.1.n[d % 4].perp()
    }

    /// Axis-aligned bounds `(min, max)` of the corners.
    pub fn bounds(&self) -> (DVec2, DVec2) {
        let c = &self.0;
        (c[0].min(c[1]).min(c[2]).min(c[3]), c[0].max(c[1]).max(c[2]).max(c[3]))
    }
}

/// The ring between `inner = B^{i-1}` and `outer = B^i`, split like a pinwheel into four
/// sub-boxes (Section 3.2.1): `x in b_d <=> L(x,N_d) >= 0, L(x,n_d) <= 0, L(x,n_{d+1}) >= 0,
/// L(x,N_{d-1}) >= 0`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ring {
    pub inner: Quad,
    pub outer: Quad,
    pub tol: f64,
}

impl Ring {
    /// The first sub-box holding `x`, boundary included (pass 1).
    pub fn sub_box(&self, x: DVec2) -> Option<usize> {
        let t = self.tol;
        (0..4).find(|&d| {
            self.outer.side(d, x) >= -t
                && self.inner.side(d, x) <= t
                && self.inner.side(d + 1, x) >= -t
                && self.outer.side(d + 3, x) >= -t
        })
    }

    /// The sub-box holding `x` strictly inside (pass 2).
    pub fn sub_box_strict(&self, x: DVec2) -> Option<usize> {
        let t = self.tol;
        (0..4).find(|&d| {
            self.outer.side(d, x) > t
                && self.inner.side(d, x) < -t
                && self.inner.side(d + 1, x) > t
                && self.outer.side(d + 3, x) > t
        })
    }
}

/// Candidate corners of `B^i` (Eq. 2): `p_d^{i-1} + v_d`; where those do not make a convex quad
/// around `B^{i-1}` (snapping can skew a box), `B^{i-1}` scaled about its centroid instead,
/// by the mean anchor-vector length: always convex and around it.
pub(crate) fn candidates(prev: &Quad, v: &[DVec2; 4], tol: f64) -> Quad {
    let c = Quad::new([0, 1, 2, 3].map(|d| prev.0[d] + v[d]));
    if c.surrounds(prev, tol) {
        return c;
    }
    let m = prev.centroid();
    let reach = v.iter().map(|x| x.length()).sum::<f64>() / 4.0;
    let radius = prev.0.iter().map(|p| p.distance(m)).sum::<f64>() / 4.0;
    let s = 1.0 + reach / radius.max(tol.max(f64::MIN_POSITIVE));
    Quad::new(prev.0.map(|p| m + (p - m) * s))
}

/// Snaps each candidate corner to the nearest patch vertex within `radius[d]` that lies
/// strictly outside `prev` and keeps the box convex and around `prev` (ML step 2); otherwise
/// the corner stays virtual. `open` lists the local vertices that may still qualify (those not
/// inside `prev`). Returns local vertex ids (or `None`) and the box. O(open).
pub(crate) fn snap_anchors(
    prev: &Quad,
    cand: &Quad,
    radius: &[f64; 4],
    chart: &Chart,
    open: &[LocalVertex],
    usable: impl Fn(LocalVertex) -> bool,
    tol: f64,
) -> ([Option<LocalVertex>; 4], Quad) {
    // The vertices near each corner, in one pass over `open` (they depend on the candidate
    // corners only, not on the corners chosen before).
    let mut nears: [Vec<(f64, LocalVertex)>; 4] = Default::default();
    for &u in open.iter().filter(|&&u| usable(u)) {
        let x = chart.uv[u.idx()];
        let mut outside = None; // of `prev`, asked at most once
        for d in 0..4 {
            let dist = x.distance(cand.0[d]);
            if dist <= radius[d] && *outside.get_or_insert_with(|| !prev.contains(x, tol)) {
                nears[d].push((dist, u));
            }
        }
    }
    let mut quad = *cand;
    let mut chosen = [None; 4];
    for (d, mut near) in nears.into_iter().enumerate() {
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (_, u) in near {
            let mut corners = quad.0;
            corners[d] = chart.uv[u.idx()];
            let trial = Quad::new(corners);
            if trial.surrounds(prev, tol) {
                quad = trial;
                chosen[d] = Some(u);
                break;
            }
        }
    }
    (chosen, quad)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sq(lo: f64, hi: f64) -> Quad {
        Quad::new([DVec2::new(lo, lo), DVec2::new(hi, lo), DVec2::new(hi, hi), DVec2::new(lo, hi)])
    }

    #[test]
    fn pinwheel_sub_boxes_tile_the_ring_as_documented() {
        // docs/algorithm.md: inner [0,1]^2, outer [-1,2]^2 gives b0 = [-1,1]x[-1,0],
        // b1 = [1,2]x[-1,1], b2 = [0,2]x[1,2], b3 = [-1,0]x[0,2].
        let ring = Ring { inner: sq(0.0, 1.0), outer: sq(-1.0, 2.0), tol: 1e-12 };
        let at = |x: f64, y: f64| ring.sub_box_strict(DVec2::new(x, y));
        assert_eq!(at(-0.5, -0.5), Some(0));
        assert_eq!(at(0.5, -0.5), Some(0));
        assert_eq!(at(1.5, -0.5), Some(1));
        assert_eq!(at(1.5, 0.5), Some(1));
        assert_eq!(at(1.5, 1.5), Some(2));
        assert_eq!(at(0.5, 1.5), Some(2));
        assert_eq!(at(-0.5, 1.5), Some(3));
        assert_eq!(at(-0.5, 0.5), Some(3));
        assert_eq!(at(0.5, 0.5), None, "inside the inner box");
        assert_eq!(at(2.5, 0.5), None, "outside the outer box");
        // Every point of a fine lattice in the ring is in exactly one strict sub-box or on a
        // boundary line.
        for i in 0..60 {
            for j in 0..60 {
                let p =
                    DVec2::new(-1.0 + 3.0 * (i as f64 + 0.5) / 60.0, -1.0 + 3.0 * (j as f64 + 0.5) / 60.0);
                let inner = ring.inner.strictly_contains(p, 0.0);
                let hits = (0..4).filter(|&d| {
                    ring.outer.side(d, p) > 0.0
                        && ring.inner.side(d, p) < 0.0
                        && ring.inner.side(d + 1, p) > 0.0
                        && ring.outer.side(d + 3, p) > 0.0
                });
                assert_eq!(hits.count(), usize::from(!inner), "{p}");
            }
        }
    }

    #[test]
    fn candidates_fall_back_to_a_scaled_box_when_skewed() {
        let prev = sq(0.0, 1.0);
        let v = [DVec2::new(-1.0, -1.0), DVec2::new(1.0, -1.0), DVec2::new(1.0, 1.0), DVec2::new(-1.0, 1.0)];
        assert_eq!(candidates(&prev, &v, 1e-12), sq(-1.0, 2.0));
        // A vector set that folds the box: corner 0 pushed across the diagonal.
        let bad = [DVec2::new(3.0, 3.0), v[1], v[2], v[3]];
        let c = candidates(&prev, &bad, 1e-12);
        assert!(c.surrounds(&prev, 1e-12));
    }
}
