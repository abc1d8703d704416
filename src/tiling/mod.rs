//! Colouring scans larger than memory, tile by tile (after Pintus, Gobbetti and Callieri,
//! "Fast Low-Memory Seamless Photo Blending on Massive Point Clouds using a Streaming
//! Framework", JOCCH 2011: a spatially reordered point stream, memory bounded by the working set).
//!
//! Three steps, each its own job:
//! 1. [`plan::plan_tiles`] streams the scan once for its vertices and once per batch of photos
//!    for its faces: vertex normals, a Morton-ordered split into tiles of bounded size (one tile
//!    file each, [`files`]), and every photo's depth buffer drawn from every face of the scan (so
//!    a tile's points are hidden by occluders in other tiles), stored on disk. `plan.json` holds
//!    the inputs' digest, the parameters and the tiles.
//! 2. [`job::colour_tile`] colours one tile: the photos that see it are decoded, their weight
//!    maps built from the stored depth buffers, and the tile's points blended in photo order:
//!    the same arithmetic, in the same order, as the in-memory projection. Tiles are
//!    independent jobs (a cluster engine can run them anywhere the tile folder is mounted).
//! 3. [`merge::merge_tiles`] checks every tile's output against the plan's digest and its own
//!    checksum, and writes the final PLY in the scan's vertex order with the scan's faces.
//!
//! [`run::colour_tiled`] does all three in one process, resuming from what a killed run left.

pub mod cloud;
pub mod digest;
pub mod files;
pub mod fit;
pub mod job;
pub mod memory;
pub mod merge;
pub mod plan;
pub mod positions;
pub mod run;
pub mod types;

pub use memory::MemoryBudget;
pub use plan::{TileInputs, TilePlan};
