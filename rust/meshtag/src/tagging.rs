//! MT — mesh tagging (Section 3.3). Placeholder while the algorithm lands.
use crate::{MeshError, TagOptions, Tagging, Topology};

impl Topology {
    /// Tags the faces around `face` up to `levels` levels. O(size of the region).
    pub fn tag(&self, face: u32, levels: u32, options: &TagOptions) -> Result<Tagging, MeshError> {
        let _ = (face, levels, options);
        todo!("the tagging core is being written")
    }
}
