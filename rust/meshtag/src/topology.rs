//! Mesh connectivity (vertex -> faces in CSR form) and the per-element geometry the later steps
//! read. Built once per mesh in O(n); everything after it is O(size of the region).

use glam::DVec3;
use rayon::prelude::*;

use crate::MeshError;

/// A validated polygon mesh with its vertex -> face adjacency.
///
/// Faces are stored as Blender stores them: a flat list of vertex indices and per-face offsets
/// (`face_offsets[f]..face_offsets[f + 1]`), triangles, quads and n-gons mixed, counter-clockwise
/// seen from outside. The adjacency is a CSR array: the faces around vertex `v` are
/// `vertex_faces[vertex_face_offsets[v]..vertex_face_offsets[v + 1]]`, in increasing face order.
///
/// Per-face and per-vertex geometry (normals, centroids) is computed on demand in O(degree):
/// a tag reads it for its region only, so precomputing it for the whole mesh would add O(n)
/// work to every build for no gain.
#[derive(Debug, Clone)]
pub struct Topology {
    scratch: ScratchPool,
    positions: Vec<DVec3>,
    face_offsets: Vec<u32>,
    face_vertices: Vec<u32>,
    /// Every face is a triangle: face `f` is `face_vertices[3f..3f + 3]`, found without the
    /// offsets (one memory access fewer per face, which a large mesh pays as a cache miss).
    all_triangles: bool,
    vertex_face_offsets: Vec<u32>,
    vertex_faces: Vec<u32>,
}

/// Fewest faces per parallel chunk when counting and filling the CSR arrays.
const MIN_CHUNK: usize = 1 << 15;

impl Topology {
    /// Validates a polygon mesh and builds its adjacency. O(n), parallel.
    ///
    /// Errors: empty mesh, offsets not starting at 0 / not ending at `face_vertices.len()` /
    /// not increasing, a face with fewer than 3 vertices, a vertex index out of range, a face
    /// naming a vertex twice, a non-finite position.
    pub fn new(
        positions: Vec<DVec3>,
        face_offsets: Vec<u32>,
        face_vertices: Vec<u32>,
    ) -> Result<Self, MeshError> {
        validate_positions(&positions)?;
        let (vertex_face_offsets, vertex_faces) =
            build_vertex_faces(positions.len(), &face_offsets, &face_vertices)?;
        let all_triangles = face_vertices.len() == 3 * (face_offsets.len() - 1)
            && face_offsets.par_iter().enumerate().all(|(f, &o)| o as usize == 3 * f);
        Ok(Topology {
            scratch: ScratchPool::default(),
            positions,
            all_triangles,
            face_offsets,
            face_vertices,
            vertex_face_offsets,
            vertex_faces,
        })
    }

    /// Same as [`Topology::new`] for a triangle mesh given as `(a, b, c)` rows.
    pub fn from_triangles(positions: Vec<DVec3>, triangles: &[[u32; 3]]) -> Result<Self, MeshError> {
        let n = u32::try_from(triangles.len().saturating_mul(3))
            .map_err(|_| MeshError::TooLarge { what: "face corners" })?;
        let offsets: Vec<u32> = (0..=n).step_by(3).collect();
        let corners: Vec<u32> = triangles.iter().flatten().copied().collect();
        Topology::new(positions, offsets, corners)
    }

    /// Number of vertices.
    #[inline]
    pub fn num_vertices(&self) -> usize {
        self.positions.len()
    }

    /// Number of faces.
    #[inline]
    pub fn num_faces(&self) -> usize {
        self.face_offsets.len() - 1
    }

    /// The vertices of face `f`, in winding order.
    #[inline]
    pub fn face(&self, f: u32) -> &[u32] {
        let f = f as usize;
        if self.all_triangles {
            return &self.face_vertices[3 * f..3 * f + 3];
        }
        &self.face_vertices[self.face_offsets[f] as usize..self.face_offsets[f + 1] as usize]
    }

    /// Whether every face is a triangle.
    #[inline]
    pub(crate) fn all_triangles(&self) -> bool {
        self.all_triangles
    }

    /// The faces around vertex `v`, in increasing index order. O(1).
    #[inline]
    pub fn vertex_faces(&self, v: u32) -> &[u32] {
        let v = v as usize;
        &self.vertex_faces[self.vertex_face_offsets[v] as usize..self.vertex_face_offsets[v + 1] as usize]
    }

    /// The flat CSR arrays `(vertex_face_offsets, vertex_faces)`.
    pub fn vertex_face_csr(&self) -> (&[u32], &[u32]) {
        (&self.vertex_face_offsets, &self.vertex_faces)
    }

    /// The face offsets and corner array the mesh was built from.
    pub fn face_csr(&self) -> (&[u32], &[u32]) {
        (&self.face_offsets, &self.face_vertices)
    }

    /// Whether face `f` has `a -> b` or `b -> a` as one of its edges. O(face size).
    #[inline]
    pub fn face_has_edge(&self, f: u32, a: u32, b: u32) -> bool {
        let vs = self.face(f);
        let k = vs.len();
        (0..k).any(|j| {
            let (x, y) = (vs[j], vs[next(j, k)]);
            (x == a && y == b) || (x == b && y == a)
        })
    }

    /// The faces that have the edge `a - b`, in increasing order. O(degree of `a`).
    pub fn edge_faces(&self, a: u32, b: u32) -> impl Iterator<Item = u32> + '_ {
        self.vertex_faces(a).iter().copied().filter(move |&f| self.face_has_edge(f, a, b))
    }

    /// Whether `a - b` is an edge with exactly one face (a mesh border). O(degree of `a`).
    pub fn is_border_edge(&self, a: u32, b: u32) -> bool {
        self.edge_faces(a, b).count() == 1
    }

    /// Whether vertex `v` lies on a border edge. O(degree · face size).
    pub fn is_border_vertex(&self, v: u32) -> bool {
        self.vertex_faces(v).iter().any(|&f| {
            let vs = self.face(f);
            let k = vs.len();
            let j = vs.iter().position(|&x| x == v).expect("CSR lists faces that hold v");
            self.is_border_edge(v, vs[(j + 1) % k]) || self.is_border_edge(v, vs[(j + k - 1) % k])
        })
    }

    // Geometry: reads positions, never walks adjacency beyond one face or one vertex fan.

    /// Position of vertex `v`.
    #[inline]
    pub fn position(&self, v: u32) -> DVec3 {
        self.positions[v as usize]
    }

    /// All positions.
    pub fn positions(&self) -> &[DVec3] {
        &self.positions
    }

    /// Average of the face's corners. O(face size).
    pub fn face_centroid(&self, f: u32) -> DVec3 {
        let vs = self.face(f);
        vs.iter().map(|&v| self.position(v)).sum::<DVec3>() / vs.len() as f64
    }

    /// Newell normal of face `f`, not normalised: its length is twice the face's area, zero for
    /// a degenerate face. O(face size).
    pub fn face_area_normal(&self, f: u32) -> DVec3 {
        match *self.face(f) {
            [a, b, c] => self.triangle_area_normal(a, b, c),
            ref vs => newell(vs.iter().map(|&v| self.position(v))),
        }
    }

    /// [`Topology::face_area_normal`] of triangle `a b c`.
    #[inline]
    fn triangle_area_normal(&self, a: u32, b: u32, c: u32) -> DVec3 {
        let p = self.position(a);
        (self.position(b) - p).cross(self.position(c) - p)
    }

    /// Unit normal of face `f`, or zero for a degenerate face.
    pub fn face_normal(&self, f: u32) -> DVec3 {
        self.face_area_normal(f).normalize_or_zero()
    }

    /// Area-weighted unit normal at vertex `v` (zero if every face around it is degenerate).
    /// O(degree · face size).
    pub fn vertex_normal(&self, v: u32) -> DVec3 {
        if self.all_triangles {
            // `face_area_normal` of each triangle, summed in the same order, without its match.
            let mut n = DVec3::ZERO;
            for &f in self.vertex_faces(v) {
                let vs = &self.face_vertices[3 * f as usize..3 * f as usize + 3];
                n += self.triangle_area_normal(vs[0], vs[1], vs[2]);
            }
            return n.normalize_or_zero();
        }
        self.vertex_faces(v).iter().map(|&f| self.face_area_normal(f)).sum::<DVec3>().normalize_or_zero()
    }
}

/// The corner after `j` in a face of `k` corners (no division: hot loops walk faces).
#[inline]
pub(crate) fn next(j: usize, k: usize) -> usize {
    if j + 1 == k { 0 } else { j + 1 }
}

/// The corner before `j` in a face of `k` corners.
#[inline]
pub(crate) fn prev(j: usize, k: usize) -> usize {
    if j == 0 { k - 1 } else { j - 1 }
}

/// "No local index" in a [`Scratch`] array.
pub(crate) const ABSENT: u32 = u32::MAX;

/// Global -> local index arrays for one tag (one entry per face and per vertex, all
/// [`ABSENT`] between tags). A tag sets and resets only the entries of its patch, so after the
/// first tag (which allocates them, O(n) once) a tag stays O(region).
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    pub faces: Vec<u32>,
    pub verts: Vec<u32>,
    /// The last patch's arrays, emptied, kept for their capacity: a tag of the same size as
    /// the last one allocates and copies nothing while its patch grows.
    pub patch: PatchBuffers,
}

/// The growable arrays of a [`crate::leveling::Patch`], empty between tags.
#[derive(Debug, Default)]
pub(crate) struct PatchBuffers {
    pub faces: Vec<u32>,
    pub ring: Vec<u32>,
    pub corners: Vec<u32>,
    pub corner_offsets: Vec<u32>,
    pub mates: Vec<u32>,
    pub verts: Vec<u32>,
    pub vertex_ring: Vec<u32>,
    pub fans: Vec<crate::leveling::Fan>,
    pub fan: Vec<u32>,
    pub frontier: Vec<u32>,
    pub spare: Vec<u32>,
    pub seen: Vec<u32>,
}

/// Scratch arrays kept for the next tag; one per tag running at once.
#[derive(Debug, Default)]
struct ScratchPool(std::sync::Mutex<Vec<Scratch>>);

impl Clone for ScratchPool {
    fn clone(&self) -> Self {
        ScratchPool::default()
    }
}

impl Topology {
    /// Scratch arrays for a tag: a kept one, or new ones (O(n), the first time).
    pub(crate) fn take_scratch(&self) -> Scratch {
        let kept = self.scratch.0.lock().unwrap_or_else(|e| e.into_inner()).pop();
        kept.unwrap_or_else(|| Scratch {
            faces: vec![ABSENT; self.num_faces()],
            verts: vec![ABSENT; self.num_vertices()],
            patch: PatchBuffers::default(),
        })
    }

    /// Returns scratch arrays (all entries [`ABSENT`] again) for the next tag.
    pub(crate) fn give_scratch(&self, scratch: Scratch) {
        if scratch.faces.len() == self.num_faces() && scratch.verts.len() == self.num_vertices() {
            self.scratch.0.lock().unwrap_or_else(|e| e.into_inner()).push(scratch);
        }
    }
}

/// Newell's normal of a polygon: twice its vector area.
pub(crate) fn newell(points: impl Iterator<Item = DVec3> + Clone) -> DVec3 {
    let mut n = DVec3::ZERO;
    let mut it = points.clone();
    let Some(first) = it.next() else { return n };
    let mut prev = first;
    for p in it.chain(std::iter::once(first)) {
        n += prev.cross(p);
        prev = p;
    }
    n
}

fn validate_positions(positions: &[DVec3]) -> Result<(), MeshError> {
    if positions.is_empty() {
        return Err(MeshError::Empty { what: "vertices" });
    }
    if u32::try_from(positions.len()).is_err() {
        return Err(MeshError::TooLarge { what: "vertices" });
    }
    match positions.par_iter().position_first(|p| !p.is_finite()) {
        Some(v) => Err(MeshError::NonFinite { vertex: v as u32 }),
        None => Ok(()),
    }
}

/// Checks the offset array's ends; the per-face checks run inside [`build_vertex_faces`].
fn validate_offsets(offsets: &[u32], corners: &[u32]) -> Result<(), MeshError> {
    let bad = |reason: String| Err(MeshError::InvalidOffsets { reason });
    if offsets.len() < 2 {
        return if corners.is_empty() {
            Err(MeshError::Empty { what: "faces" })
        } else {
            bad(format!(
                "{} offsets for {} corners; need one more offset than faces",
                offsets.len(),
                corners.len()
            ))
        };
    }
    if offsets[0] != 0 {
        return bad(format!("the first offset is {}, it must be 0", offsets[0]));
    }
    let last = *offsets.last().expect("len >= 2");
    if last as usize != corners.len() {
        return bad(format!(
            "the last offset is {last}, it must equal the number of corners ({})",
            corners.len()
        ));
    }
    Ok(())
}

/// Whether face `f` is well formed: increasing offsets within the corner array, at least three
/// distinct vertices, all in range.
#[inline]
fn face_is_valid(f: usize, num_vertices: u32, offsets: &[u32], corners: &[u32]) -> bool {
    let (s, e) = (offsets[f], offsets[f + 1]);
    if e < s.saturating_add(3) || e as usize > corners.len() {
        return false;
    }
    let vs = &corners[s as usize..e as usize];
    vs.iter().enumerate().all(|(j, &v)| v < num_vertices && !vs[..j].contains(&v))
}

/// The error that describes invalid face `f`.
fn face_error(f: usize, num_vertices: u32, offsets: &[u32], corners: &[u32]) -> MeshError {
    let (s, e) = (offsets[f], offsets[f + 1]);
    let face = f as u32;
    if e < s {
        return MeshError::InvalidOffsets { reason: format!("offsets decrease at face {f}: {s} then {e}") };
    }
    if e as usize > corners.len() {
        return MeshError::InvalidOffsets {
            reason: format!("offset {e} of face {f} is past the {} corners", corners.len()),
        };
    }
    if e - s < 3 {
        return MeshError::FaceTooSmall { face, corners: e - s };
    }
    let vs = &corners[s as usize..e as usize];
    if let Some(&v) = vs.iter().find(|&&v| v >= num_vertices) {
        return MeshError::IndexOutOfRange { face, vertex: v as u64, num_vertices };
    }
    let j = (0..vs.len()).find(|&j| vs[j + 1..].contains(&vs[j])).expect("the face is invalid");
    MeshError::RepeatedVertex { face, vertex: vs[j] }
}

/// Validates every face and builds the vertex -> face CSR: a counting sort of (vertex, face)
/// pairs by vertex, in parallel chunks of faces (validation fused into the counting pass, so
/// the corners are read twice in all, not three times). The result is the same as the serial
/// one: within a vertex, faces come in increasing order; the error is the lowest bad face's.
fn build_vertex_faces(
    num_vertices: usize,
    offsets: &[u32],
    corners: &[u32],
) -> Result<(Vec<u32>, Vec<u32>), MeshError> {
    validate_offsets(offsets, corners)?;
    let num_faces = offsets.len() - 1;
    let nv = num_vertices as u32;
    // One chunk per thread (each needs a counter per vertex), at least MIN_CHUNK faces each.
    let per = num_faces.div_ceil(rayon::current_num_threads().max(1)).max(MIN_CHUNK);
    let chunks: Vec<(usize, usize)> =
        (0..num_faces).step_by(per).map(|s| (s, (s + per).min(num_faces))).collect();
    let counted: Vec<Result<Vec<u32>, usize>> = chunks
        .par_iter()
        .map(|&(s, e)| {
            let mut count = vec![0u32; num_vertices];
            for f in s..e {
                if !face_is_valid(f, nv, offsets, corners) {
                    return Err(f);
                }
                for &v in &corners[offsets[f] as usize..offsets[f + 1] as usize] {
                    count[v as usize] += 1;
                }
            }
            Ok(count)
        })
        .collect();
    let mut counts = Vec::with_capacity(counted.len());
    for c in counted {
        counts.push(c.map_err(|f| face_error(f, nv, offsets, corners))?);
    }
    // Turn counts into each chunk's write cursor per vertex.
    let mut vertex_offsets = vec![0u32; num_vertices + 1];
    let mut total = 0u32;
    for v in 0..num_vertices {
        vertex_offsets[v] = total;
        for count in counts.iter_mut() {
            let c = count[v];
            count[v] = total;
            total += c;
        }
    }
    vertex_offsets[num_vertices] = total;
    let mut vertex_faces = vec![0u32; total as usize];
    let slots = SharedSlots(vertex_faces.as_mut_ptr());
    chunks.par_iter().zip(counts.par_iter_mut()).for_each(|(&(s, e), cursor)| {
        let slots = &slots;
        for f in s..e {
            for &v in &corners[offsets[f] as usize..offsets[f + 1] as usize] {
                let at = &mut cursor[v as usize];
                // SAFETY: cursor ranges of different chunks are disjoint by construction of
                // the prefix sums above, and each slot is written once.
                unsafe { slots.write(*at as usize, f as u32) };
                *at += 1;
            }
        }
    });
    Ok((vertex_offsets, vertex_faces))
}

struct SharedSlots(*mut u32);
// SAFETY: used only for disjoint writes, see `build_vertex_faces`.
unsafe impl Sync for SharedSlots {}
impl SharedSlots {
    /// # Safety
    /// `i` must be in bounds and written by no other thread.
    unsafe fn write(&self, i: usize, value: u32) {
        // SAFETY: guaranteed by the caller.
        unsafe { self.0.add(i).write(value) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Topology {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y];
        Topology::from_triangles(p, &[[0, 1, 2], [0, 2, 3]]).unwrap()
    }

    #[test]
    fn builds_vertex_faces_in_face_order() {
        let t = square();
        assert_eq!(t.vertex_faces(0), &[0, 1]);
        assert_eq!(t.vertex_faces(1), &[0]);
        assert_eq!(t.vertex_faces(2), &[0, 1]);
        assert_eq!(t.vertex_faces(3), &[1]);
        assert!(t.is_border_edge(0, 1));
        assert!(!t.is_border_edge(0, 2));
        assert_eq!(t.edge_faces(2, 0).collect::<Vec<_>>(), vec![0, 1]);
    }

    #[test]
    fn parallel_csr_equals_serial_on_many_chunks() {
        // Enough faces for several chunks; compare with a plain serial counting sort.
        let n = 200usize;
        let mut p = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                p.push(DVec3::new(i as f64, j as f64, 0.0));
            }
        }
        let mut tris = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let a = (j * (n + 1) + i) as u32;
                tris.push([a, a + 1, a + n as u32 + 2]);
                tris.push([a, a + n as u32 + 2, a + n as u32 + 1]);
            }
        }
        assert!(tris.len() > 2 * MIN_CHUNK);
        let t = Topology::from_triangles(p, &tris).unwrap();
        let mut serial: Vec<Vec<u32>> = vec![Vec::new(); t.num_vertices()];
        for (f, tri) in tris.iter().enumerate() {
            for &v in tri {
                serial[v as usize].push(f as u32);
            }
        }
        for (v, faces) in serial.iter().enumerate() {
            assert_eq!(t.vertex_faces(v as u32), faces.as_slice());
        }
    }

    #[test]
    fn rejects_bad_input_with_a_message_naming_it() {
        let p = || vec![DVec3::ZERO, DVec3::X, DVec3::Y];
        let e = Topology::new(p(), vec![0, 3], vec![0, 1, 5]).unwrap_err();
        assert!(matches!(e, MeshError::IndexOutOfRange { face: 0, vertex: 5, .. }), "{e}");
        let e = Topology::new(p(), vec![0, 2], vec![0, 1]).unwrap_err();
        assert!(matches!(e, MeshError::FaceTooSmall { face: 0, corners: 2 }), "{e}");
        let e = Topology::new(p(), vec![1, 3], vec![0, 1, 2]).unwrap_err();
        assert!(e.to_string().contains("first offset"), "{e}");
        let e = Topology::new(p(), vec![0, 3, 2], vec![0, 1, 2]).unwrap_err();
        assert!(e.to_string().contains("last offset") || e.to_string().contains("decrease"), "{e}");
        let e = Topology::new(p(), vec![0, 3], vec![0, 1, 1]).unwrap_err();
        assert!(matches!(e, MeshError::RepeatedVertex { face: 0, vertex: 1 }), "{e}");
        let mut q = p();
        q[1].y = f64::NAN;
        let e = Topology::new(q, vec![0, 3], vec![0, 1, 2]).unwrap_err();
        assert_eq!(e, MeshError::NonFinite { vertex: 1 });
        assert_eq!(
            Topology::new(vec![], vec![0], vec![]).unwrap_err(),
            MeshError::Empty { what: "vertices" }
        );
        assert_eq!(Topology::new(p(), vec![0], vec![]).unwrap_err(), MeshError::Empty { what: "faces" });
    }

    #[test]
    fn geometry_of_a_degenerate_face_is_zero_not_nan() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::X * 2.0];
        let t = Topology::from_triangles(p, &[[0, 1, 2]]).unwrap();
        assert_eq!(t.face_normal(0), DVec3::ZERO);
        assert_eq!(t.vertex_normal(1), DVec3::ZERO);
    }
}
