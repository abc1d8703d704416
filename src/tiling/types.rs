//! The types the planner and the steps it drives (tile neighbourhoods, the global fit, the
//! position files) share, below all of them: a tile's entry in the plan and the progress
//! callback.

use serde::{Deserialize, Serialize};

/// One tile: its points' file, count and bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TileEntry {
    pub id: usize,
    pub points: usize,
    /// Relative to the tile folder.
    pub file: String,
    pub min: [f64; 3],
    pub max: [f64; 3],
}

/// Progress of a long step: (what, done, total).
pub type Progress<'a> = &'a (dyn Fn(&str, usize, usize) + Sync);
