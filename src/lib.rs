//! photofuse colours 3D scans of heritage objects from ordinary photographs.
//!
//! Stage 2 of the pipeline lives here now: [`registration::register`] maps an SfM cloud
//! into a scan's frame with bidirectional scaling ICP (Zhu et al. 2010) after an automatic
//! coarse alignment. [`io::ply`] reads and writes the PLY files that MeshLab and
//! CloudCompare open. [`ffi`] is the C ABI (`include/photofuse.h`).

// `!(x > 0.0)` is deliberate: it is true for NaN, which a positive-check must reject.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over the three coordinates read as the formulas do.
#![allow(clippy::needless_range_loop)]

pub mod camera;
pub mod cloud;
pub mod colorize;
pub mod correction;
pub mod correction_params;
pub mod error;
pub mod ffi;
pub mod fusion;
pub mod io;
pub mod neighbors;
pub mod normals;
pub mod pipeline;
pub mod preprocess;
pub mod projection;
pub mod registration;
pub mod render;
pub mod sfm;
pub mod sfm_support;
pub mod synthetic;
pub mod texture;
pub mod tiling;
pub mod transform;

pub use cloud::{Colors, PointCloud};
pub use error::{Error, Result};
pub use transform::Similarity;
