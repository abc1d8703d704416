//! The argument groups more than one subcommand flattens in, below the subcommands that share
//! them: the scan, cameras, photos, masks and transform a colouring reads (`colorize` and
//! `tiles plan`), the local correction's options (`colorize` and `tiles plan`), and the memory
//! and tiling options (`colorize` and `run`).

use std::path::PathBuf;

use photofuse::Result;
use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::io::photo_files::ImageSource;
use photofuse::tiling::TileInputs;
use photofuse::tiling::memory::{MemoryBudget, parse_bytes};

#[derive(clap::Args, Clone)]
pub struct ScanInputArgs {
    /// The scan: a mesh (PLY with faces) or a point cloud (normals estimated when it has none).
    #[arg(long)]
    pub scan: PathBuf,
    /// The cameras: Bundler .out (with list.txt), a COLMAP model folder, or a MeshLab .mlp.
    #[arg(long)]
    pub cameras: PathBuf,
    /// The photos are in this folder (by the file names the camera file gives).
    #[arg(long, conflicts_with = "image_list")]
    pub images: Option<PathBuf>,
    /// The photos, one path per line in camera order.
    #[arg(long)]
    pub image_list: Option<PathBuf>,
    /// Background masks, one per photo with the photo's file stem (white = object).
    #[arg(long)]
    pub masks: Option<PathBuf>,
    /// Move the cameras into the scan's frame with this transform (a `register` result).
    #[arg(long)]
    pub transform: Option<PathBuf>,
}

impl ScanInputArgs {
    pub fn image_source(&self) -> ImageSource {
        match (&self.images, &self.image_list) {
            (Some(dir), _) => ImageSource::Folder(dir.clone()),
            (None, Some(list)) => ImageSource::List(list.clone()),
            (None, None) => ImageSource::FromCameras,
        }
    }

    pub fn tile_inputs(&self) -> TileInputs {
        TileInputs {
            scan: self.scan.clone(),
            cameras: self.cameras.clone(),
            images: self.image_source(),
            masks: self.masks.clone(),
            transform: self.transform.clone(),
        }
    }
}

/// The local correction's options, shared by `colorize` and `tiles plan`.
#[derive(clap::Args, Clone)]
pub struct CorrectionArgs {
    /// Blending only, without the local error correction (the same as `--correction off`).
    #[arg(long, conflicts_with = "correction")]
    no_correction: bool,
    /// Local error correction: `consensus` (joint per-photo displacement fields from block
    /// matches and silhouettes), `paper` (the paper's per-point matching in the best three
    /// photos) or `off`.
    #[arg(long, default_value = "consensus")]
    correction: String,
    /// Correction block side in pixels, odd (0: 1 % of the photo diagonal, 7 to 15).
    #[arg(long, default_value_t = 0)]
    block: usize,
    /// Largest displacement the correction searches, pixels (0: max(12, 2 % of the diagonal); a photo whose searches saturate widens its own once).
    #[arg(long, default_value_t = 0.0)]
    search: f64,
    /// Photos per point the correction matches and re-blends (0: 3 for paper, 6 for consensus).
    #[arg(long, default_value_t = 0)]
    correction_photos: usize,
    /// Tile by tile, consensus: the scan's vertices its one global fit samples, at most (0: 16
    /// times the anchors, 192 000; a scan this small is fitted on every vertex, as in memory).
    #[arg(long, default_value_t = 0)]
    fit_points: usize,
}

impl CorrectionArgs {
    pub fn params(&self) -> Result<CorrectionParams> {
        let mode = if self.no_correction { CorrectionMode::Off } else { CorrectionMode::parse(&self.correction)? };
        let correction = CorrectionParams {
            mode,
            block_px: self.block,
            search_px: self.search,
            max_photos: self.correction_photos,
            fit_points: self.fit_points,
            ..Default::default()
        };
        correction.validate()?;
        Ok(correction)
    }
}

/// Memory and tiling options, shared by `colorize` and `tiles`.
#[derive(clap::Args, Clone)]
pub struct TilingArgs {
    /// Memory the colouring may hold at once (`6GiB`, `512MiB`; default: 60 % of the memory
    /// available). A scan that does not fit is coloured tile by tile.
    #[arg(long)]
    pub max_memory: Option<String>,
    /// Folder for the tiles (default: `<out>.tiles` beside colorize's output, `<out>/work/tiles`
    /// for run); a killed run resumes from it, and it is kept after the run.
    #[arg(long)]
    pub work_dir: Option<PathBuf>,
    /// Colour tile by tile, at most this many points a tile (default: as the memory cap allows).
    #[arg(long)]
    pub tile_points: Option<usize>,
}

impl TilingArgs {
    pub fn budget(&self) -> Result<MemoryBudget> {
        let cap = match &self.max_memory {
            Some(s) => parse_bytes(s)?,
            None => MemoryBudget::default_cap(),
        };
        Ok(MemoryBudget::new(cap))
    }
}
