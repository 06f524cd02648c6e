//! What a tag returns (ALGORITHM.md, "Outputs"), and the derived per-vertex data.

use glam::{DVec2, DVec3};

/// One corner of a level box `B^i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchor {
    /// The mesh vertex the anchor snapped to, or `None` for a virtual anchor.
    pub vertex: Option<u32>,
    /// Position in the chart.
    pub chart: DVec2,
    /// Position in space (the vertex's, or the chart point carried back to the surface).
    pub point: DVec3,
}

/// The result of one tag: faces grouped by level, each level in counter-clockwise order.
#[derive(Debug, Clone, PartialEq)]
pub struct Tagging {
    /// The seed face the tag started from.
    pub seed_face: u32,
    /// The number of levels asked for.
    pub levels_requested: u32,
    /// Tagged faces, level 0 first, each level in its order.
    pub faces: Vec<u32>,
    /// Level `l` is `faces[level_offsets[l]..level_offsets[l + 1]]`; `levels_reached + 2` entries.
    pub level_offsets: Vec<u32>,
    /// The highest level that holds faces (`<=` the levels asked for).
    pub levels_reached: u32,
    /// A mesh border or the end of the connected component stopped growth, or swallowed it.
    pub hit_boundary: bool,
    /// The four anchors of each box `B^0 ..= B^levels_reached`.
    pub anchors: Vec<[Anchor; 4]>,
    /// The vertices of tagged faces, in increasing index order.
    pub vertices: Vec<u32>,
    /// Per entry of `vertices`: the lowest level of its tagged faces.
    pub vertex_levels: Vec<u32>,
    /// Per entry of `vertices`: chart coordinates (seed centre at the origin, x along `p0 -> p1`).
    pub vertex_chart: Vec<DVec2>,
    /// Per entry of `vertices`: chart coordinates mapped so that `B^levels_reached` fills the
    /// unit square (`p0 -> (0,0)`, `p1 -> (1,0)`, `p2 -> (1,1)`, `p3 -> (0,1)`).
    pub vertex_uv: Vec<[f32; 2]>,
    /// Centre of the seed quad, the chart's origin.
    pub seed_center: DVec3,
    /// Unit normal of the seed quad.
    pub seed_normal: DVec3,
    /// Work done, for tests and benchmarks.
    pub stats: TagStats,
}

/// Counters of one tag; they describe the work, not the result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TagStats {
    /// Faces the patch (the faces visited by ML) grew to.
    pub patch_faces: u32,
    /// Vertices charted.
    pub patch_vertices: u32,
    /// Initial rings grown.
    pub rings: u32,
    /// Faces added by the safety net (d): should stay 0 in robust mode.
    pub safety_net_faces: u32,
    /// Candidates that robust admission deferred to a later level.
    pub deferred: u32,
    /// The region closed up a whole closed component.
    pub swallowed_component: bool,
}

impl Tagging {
    /// The faces of level `l`, in order. Panics if `l > levels_reached`.
    pub fn level(&self, l: u32) -> &[u32] {
        let l = l as usize;
        &self.faces[self.level_offsets[l] as usize..self.level_offsets[l + 1] as usize]
    }

    /// `(face, level)` pairs of every tagged face.
    pub fn face_levels(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        (0..=self.levels_reached).flat_map(move |l| self.level(l).iter().map(move |&f| (f, l)))
    }
}
