//! ML — mesh leveling (Section 3.2): the patch of initial rings, grown lazily; level boxes
//! `B^i`, their pinwheel sub-boxes `b_d`, and anchor snapping.

use glam::DVec2;
use robust::{Coord, orient2d};

use crate::Topology;
use crate::chart::Chart;
use crate::topology::{ABSENT, PatchBuffers, Scratch};

/// No face across this edge: a mesh border.
pub(crate) const NO_MATE: u32 = u32::MAX;
/// More than one face across this edge: a non-manifold edge.
pub(crate) const MANY_MATES: u32 = u32::MAX - 1;

/// The faces visited by ML, with local indices for faces and vertices. Everything here is
/// O(patch): the patch grows one initial ring at a time and never touches the rest of the mesh.
/// Global -> local lookups go through index arrays borrowed from the topology's scratch pool;
/// only the entries the patch set are reset when it is dropped.
#[derive(Debug)]
pub(crate) struct Patch<'t> {
    topo: &'t Topology,
    scratch: Scratch,
    /// Global id per local face.
    pub faces: Vec<u32>,
    /// Initial ring per local face (ring 0 = level 0).
    pub ring: Vec<u32>,
    /// Local vertex ids of each local face's corners: `corners[corner_offsets[f]..]`.
    corners: Vec<u32>,
    corner_offsets: Vec<u32>,
    /// Per corner `j` of each local face: the other face across edge `j -> j+1` (global id),
    /// [`NO_MATE`] on a border, [`MANY_MATES`] on a non-manifold edge.
    mates: Vec<u32>,
    /// Global id per local vertex.
    pub verts: Vec<u32>,
    /// Lowest initial ring of the patch faces round each local vertex.
    vertex_ring: Vec<u32>,
    /// Local vertices with a face outside the patch.
    pub frontier: Vec<u32>,
    /// The previous frontier's storage, empty.
    spare: Vec<u32>,
    /// Per local vertex: the stamp under which it was last offered to a frontier.
    seen: Vec<u32>,
    stamp: u32,
    /// Highest initial ring in the patch.
    pub rings: u32,
    /// The connected component has no more faces to grow into.
    pub exhausted: bool,
}

impl Drop for Patch<'_> {
    fn drop(&mut self) {
        for &f in &self.faces {
            self.scratch.faces[f as usize] = ABSENT;
        }
        for &v in &self.verts {
            self.scratch.verts[v as usize] = ABSENT;
        }
        let emptied = |v: &mut Vec<u32>| {
            let mut v = std::mem::take(v);
            v.clear();
            v
        };
        self.scratch.patch = PatchBuffers {
            faces: emptied(&mut self.faces),
            ring: emptied(&mut self.ring),
            corners: emptied(&mut self.corners),
            corner_offsets: emptied(&mut self.corner_offsets),
            mates: emptied(&mut self.mates),
            verts: emptied(&mut self.verts),
            vertex_ring: emptied(&mut self.vertex_ring),
            frontier: emptied(&mut self.frontier),
            spare: emptied(&mut self.spare),
            seen: emptied(&mut self.seen),
        };
        self.topo.give_scratch(std::mem::take(&mut self.scratch));
    }
}

impl<'t> Patch<'t> {
    /// A patch holding the level-0 faces as ring 0.
    pub fn new(topo: &'t Topology, level0: &[u32]) -> Patch<'t> {
        let mut scratch = topo.take_scratch();
        let b = std::mem::take(&mut scratch.patch); // empty, with the last patch's capacity
        let mut p = Patch {
            topo,
            scratch,
            faces: b.faces,
            ring: b.ring,
            corners: b.corners,
            corner_offsets: b.corner_offsets,
            mates: b.mates,
            verts: b.verts,
            vertex_ring: b.vertex_ring,
            frontier: b.frontier,
            spare: b.spare,
            seen: b.seen,
            stamp: 0,
            rings: 0,
            exhausted: false,
        };
        p.corner_offsets.push(0);
        for &f in level0 {
            p.add_face(topo, f, 0);
        }
        // The frontier: distinct level-0 vertices with a face outside, in first-seen order.
        let stamp = p.next_stamp();
        let mut frontier = std::mem::take(&mut p.frontier);
        p.offer_corners(topo, 0, stamp, &mut frontier);
        p.frontier = frontier;
        p
    }

    fn add_face(&mut self, topo: &Topology, f: u32, ring: u32) {
        let local = self.faces.len() as u32;
        self.scratch.faces[f as usize] = local;
        self.faces.push(f);
        self.ring.push(ring);
        self.rings = self.rings.max(ring);
        let vs = topo.face(f);
        if let &[a, b, c] = vs {
            self.mates.extend(triangle_mates(topo, f, a, b, c));
        } else {
            for j in 0..vs.len() {
                self.mates.push(edge_mate(topo, f, vs[j], vs[(j + 1) % vs.len()]));
            }
        }
        for &v in vs {
            let next = self.verts.len() as u32;
            let slot = &mut self.scratch.verts[v as usize];
            if *slot == ABSENT {
                *slot = next;
            }
            let lv = *slot;
            if lv == next {
                self.verts.push(v);
                self.vertex_ring.push(ring);
            }
            let r = &mut self.vertex_ring[lv as usize];
            *r = (*r).min(ring);
            self.corners.push(lv);
        }
        self.corner_offsets.push(self.corners.len() as u32);
    }

    /// Local id of global face `f`, if it is in the patch.
    #[inline]
    pub fn local_face(&self, f: u32) -> Option<u32> {
        let l = self.scratch.faces[f as usize];
        (l != ABSENT).then_some(l)
    }

    /// Local id of global vertex `v`, if it is in the patch.
    #[inline]
    pub fn local_vertex(&self, v: u32) -> Option<u32> {
        let l = self.scratch.verts[v as usize];
        (l != ABSENT).then_some(l)
    }

    /// Local corner ids of local face `lf`.
    #[inline]
    pub fn face_corners(&self, lf: usize) -> &[u32] {
        &self.corners[self.corner_offsets[lf] as usize..self.corner_offsets[lf + 1] as usize]
    }

    /// The faces across the edges of local face `lf`, aligned with [`Patch::face_corners`].
    #[inline]
    pub fn edge_mates(&self, lf: usize) -> &[u32] {
        &self.mates[self.corner_offsets[lf] as usize..self.corner_offsets[lf + 1] as usize]
    }

    /// Whether global vertex `v` has a face outside the patch or lies on a mesh border: the
    /// patch's outer frontier, in the sense of the safety net. O(degree).
    pub fn is_outer_vertex(&self, topo: &Topology, v: u32) -> bool {
        topo.vertex_faces(v).iter().any(|&g| {
            let Some(lg) = self.local_face(g) else { return true };
            let vs = topo.face(g);
            let k = vs.len();
            let j = vs.iter().position(|&x| x == v).expect("a face around v holds v");
            let mates = self.edge_mates(lg as usize);
            mates[j] == NO_MATE || mates[(j + k - 1) % k] == NO_MATE
        })
    }

    /// Whether some face around global vertex `v` is outside the patch.
    fn has_outside_face(&self, topo: &Topology, v: u32) -> bool {
        topo.vertex_faces(v).iter().any(|&f| self.scratch.faces[f as usize] == ABSENT)
    }

    /// Grows the patch by the faces round the frontier vertices `grow` says to (all of them:
    /// one initial ring). A new face's ring is one more than the lowest ring round its corners
    /// already in the patch. Returns the local id of the first new face. O(new faces · degree).
    pub fn grow(&mut self, topo: &Topology, grow: impl Fn(u32) -> bool) -> usize {
        let first = self.faces.len();
        let frontier = std::mem::take(&mut self.frontier);
        let mut next = std::mem::take(&mut self.spare); // empty; becomes the new frontier
        // The kept vertices first, then the new faces' corners, each once, in that order.
        let stamp = self.next_stamp();
        let mut any_kept = false;
        for &lv in &frontier {
            if !grow(lv) {
                any_kept = true;
                self.offer(topo, lv, stamp, &mut next);
                continue;
            }
            for &f in topo.vertex_faces(self.verts[lv as usize]) {
                if self.scratch.faces[f as usize] == ABSENT {
                    let ring = 1 + topo
                        .face(f)
                        .iter()
                        .filter_map(|&v| self.local_vertex(v))
                        .map(|x| self.vertex_ring[x as usize])
                        .min()
                        .expect("a face round a patch vertex has it");
                    self.add_face(topo, f, ring);
                }
            }
        }
        if self.faces.len() == first && !any_kept {
            self.exhausted = true;
        }
        self.offer_corners(topo, first, stamp, &mut next);
        self.frontier = next;
        self.spare = frontier;
        self.spare.clear();
        first
    }

    /// A new stamp for [`Patch::offer`]: every vertex counts as not seen under it.
    fn next_stamp(&mut self) -> u32 {
        self.stamp += 1;
        self.stamp
    }

    /// [`Patch::offer`]s the corners of local faces `first..`, face after face.
    fn offer_corners(&mut self, topo: &Topology, first: usize, stamp: u32, out: &mut Vec<u32>) {
        self.seen.resize(self.verts.len(), 0);
        for c in self.corner_offsets[first] as usize..self.corners.len() {
            self.offer(topo, self.corners[c], stamp, out);
        }
    }

    /// Appends local vertex `lv` to `out` the first time it is offered under `stamp`, if it has
    /// a face outside the patch.
    fn offer(&mut self, topo: &Topology, lv: u32, stamp: u32, out: &mut Vec<u32>) {
        let seen = &mut self.seen[lv as usize];
        if *seen != stamp {
            *seen = stamp;
            if self.has_outside_face(topo, self.verts[lv as usize]) {
                out.push(lv);
            }
        }
    }

    /// Calls `f` with each local vertex joined to local vertex `lv` by an edge of a patch face.
    pub fn for_each_neighbor(&self, topo: &Topology, lv: u32, mut f: impl FnMut(u32)) {
        let v = self.verts[lv as usize];
        for &g in topo.vertex_faces(v) {
            let Some(lg) = self.local_face(g) else {
                continue;
            };
            let cs = self.face_corners(lg as usize);
            let k = cs.len();
            let j = cs.iter().position(|&c| c == lv).expect("a face around v holds v");
            f(cs[(j + 1) % k]);
            f(cs[(j + k - 1) % k]);
        }
    }
}

/// The face other than `f` across edge `a - b`: a merge of the two sorted vertex -> face
/// lists, O(degree of a + degree of b).
fn edge_mate(topo: &Topology, f: u32, a: u32, b: u32) -> u32 {
    let (fa, fb) = (topo.vertex_faces(a), topo.vertex_faces(b));
    let (mut i, mut j, mut mate) = (0, 0, NO_MATE);
    while i < fa.len() && j < fb.len() {
        match fa[i].cmp(&fb[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                let g = fa[i];
                // Two shared vertices make a shared edge on triangles; check n-gons.
                if g != f && (topo.face(g).len() == 3 || topo.face_has_edge(g, a, b)) {
                    mate = if mate == NO_MATE { g } else { MANY_MATES };
                }
                i += 1;
                j += 1;
            }
        }
    }
    mate
}

/// [`edge_mate`] of the three edges `a - b`, `b - c`, `c - a` of triangle `f`, from one scan of
/// the faces round `a` (edges `a - b` and `c - a`) and one round `b` (`b - c`).
fn triangle_mates(topo: &Topology, f: u32, a: u32, b: u32, c: u32) -> [u32; 3] {
    let mut mates = [NO_MATE; 3];
    let put = |slot: &mut u32, g: u32| *slot = if *slot == NO_MATE { g } else { MANY_MATES };
    for &g in topo.vertex_faces(a) {
        if g == f {
            continue;
        }
        let gv = topo.face(g);
        // A triangle holding both ends has the edge; an n-gon is checked.
        let tri = gv.len() == 3;
        if if tri { gv.contains(&b) } else { topo.face_has_edge(g, a, b) } {
            put(&mut mates[0], g);
        }
        if if tri { gv.contains(&c) } else { topo.face_has_edge(g, c, a) } {
            put(&mut mates[2], g);
        }
    }
    for &g in topo.vertex_faces(b) {
        if g == f {
            continue;
        }
        let gv = topo.face(g);
        if if gv.len() == 3 { gv.contains(&c) } else { topo.face_has_edge(g, b, c) } {
            put(&mut mates[1], g);
        }
    }
    mates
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
    open: &[u32],
    usable: impl Fn(usize) -> bool,
    tol: f64,
) -> ([Option<u32>; 4], Quad) {
    let mut quad = *cand;
    let mut chosen = [None; 4];
    for d in 0..4 {
        let target = cand.0[d];
        let mut near: Vec<(f64, usize)> = open
            .iter()
            .map(|&u| u as usize)
            .filter(|&u| usable(u))
            .map(|u| (chart.uv[u].distance(target), u))
            .filter(|&(dist, u)| dist <= radius[d] && !prev.contains(chart.uv[u], tol))
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (_, u) in near {
            let mut corners = quad.0;
            corners[d] = chart.uv[u];
            let trial = Quad::new(corners);
            if trial.surrounds(prev, tol) {
                quad = trial;
                chosen[d] = Some(u as u32);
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
        // ALGORITHM.md: inner [0,1]^2, outer [-1,2]^2 gives b0 = [-1,1]x[-1,0],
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
