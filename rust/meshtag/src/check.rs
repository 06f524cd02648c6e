//! The invariant checker. Placeholder.
use crate::{Tagging, Topology};
use std::fmt;

/// A broken promise found by [`Tagging::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct InvariantError {
    /// The level whose region broke it.
    pub level: u32,
    /// Which promise, in words.
    pub message: String,
}
impl fmt::Display for InvariantError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "level {}: {}", self.level, self.message)
    }
}
impl std::error::Error for InvariantError {}

impl Tagging {
    /// Checks disk, nesting and order of every region. O(region).
    pub fn check(&self, topo: &Topology) -> Result<(), InvariantError> {
        let _ = topo;
        Ok(())
    }
}
