//! The whole tiled colouring in one process: plan (or reuse a plan made for the same inputs),
//! colour the tiles not yet done, merge.

use std::path::Path;

use super::fit::{GlobalFit, needs_fit};
use super::job::{TileState, colour_tile, tile_state};
use super::memory::MemoryBudget;
use super::merge::{MergeReport, merge_tiles};
use super::plan::{TileInputs, plan_or_reuse};
use crate::error::Result;
use crate::projection::ProjectionParams;

/// Where a tiled colouring is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TileEvent<'a> {
    /// Planning: a step, and how far it is.
    Plan { step: &'a str, done: usize, total: usize },
    /// Tile `tile` of `tiles`: photos blended of those that see it.
    Tile { tile: usize, tiles: usize, photos_done: usize, photos: usize },
    /// A tile found complete from an earlier run.
    Resumed { tile: usize, tiles: usize },
    /// Merging: vertices written.
    Merge { done: usize, total: usize },
}

/// What a tiled colouring did.
#[derive(Debug, Clone, PartialEq)]
pub struct TiledReport {
    /// The plan of an earlier run was reused.
    pub plan_reused: bool,
    pub tiles: usize,
    /// Tiles an earlier run had finished.
    pub tiles_resumed: usize,
    /// Photo decodes over the tiles coloured now.
    pub photos_decoded: usize,
    pub merge: MergeReport,
    /// The correction's fields and the exposure gains fitted once for all tiles, when the
    /// parameters ask for them.
    pub fit: Option<GlobalFit>,
    /// The photos' names (their cameras').
    pub photo_names: Vec<String>,
    /// Bytes of the triangles the planner dereferenced out of core (0: it held the positions).
    pub triangle_bytes: u64,
}

/// Colours `inputs` tile by tile in `dir` and writes the coloured scan to `out`. A `dir` with a
/// plan for the same inputs is resumed (finished tiles are checked and kept, others redone); a
/// `dir` made for other inputs is refused.
#[allow(clippy::too_many_arguments)]
pub fn colour_tiled(
    inputs: &TileInputs,
    params: &ProjectionParams,
    depth16: bool,
    dir: &Path,
    out: &Path,
    budget: &MemoryBudget,
    tile_points: Option<usize>,
    progress: &(dyn Fn(TileEvent) + Sync),
) -> Result<TiledReport> {
    let plan_progress = |step: &str, done: usize, total: usize| progress(TileEvent::Plan { step, done, total });
    let (plan, plan_reused) = plan_or_reuse(inputs, params, depth16, dir, budget, tile_points, &plan_progress)?;
    let tiles = plan.tiles.len();
    let mut resumed = 0;
    let mut decoded = 0;
    for t in 0..tiles {
        match tile_state(dir, &plan, t) {
            TileState::Done(_) => {
                resumed += 1;
                progress(TileEvent::Resumed { tile: t, tiles });
            }
            TileState::Missing | TileState::Invalid(_) => {
                let tick = |photos_done: usize, photos: usize| {
                    progress(TileEvent::Tile { tile: t, tiles, photos_done, photos })
                };
                decoded += colour_tile(dir, &plan, t, &tick)?.photos_decoded;
            }
        }
    }
    let merge = merge_tiles(dir, &plan, out, budget, &|done, total| progress(TileEvent::Merge { done, total }))?;
    let fit = if needs_fit(&plan.params) { Some(GlobalFit::load(dir)?) } else { None };
    let photo_names = plan.cameras()?.cameras.into_iter().map(|c| c.name).collect();
    Ok(TiledReport {
        plan_reused,
        tiles,
        tiles_resumed: resumed,
        photos_decoded: decoded,
        merge,
        fit,
        photo_names,
        triangle_bytes: plan.triangle_bytes,
    })
}
