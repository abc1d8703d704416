//! `photofuse run`: the whole pipeline from a folder of photos and a scan to a coloured model.
//!
//! 1. Equalisation (HSV V channel) of copies of the photos, which feed SfM only.
//! 2. SfM with COLMAP on the copies (or cameras the user already has).
//! 3. SICP with automatic coarse alignment of the SfM points onto the scan (or a transform the
//!    user already has); a fitness below the threshold stops the run with the figures, so a wrong
//!    pose never colours the model.
//! 4. The cameras moved into the scan's frame, colour projection from the original photos, with
//!    local correction.
//! 5. Outputs: the coloured PLY, a MeshLab project (the PLY and the aligned photos), the aligned
//!    cameras (COLMAP text), the transform, `run.json` and `report.html` with its figures.
//!
//! Intermediate files (the equalised copies, COLMAP's work folder) go to `OUT/work/`. The outputs
//! are built in a temporary folder inside `OUT` and moved into place only when every stage has
//! succeeded, so a failed run leaves no half-written result.

mod cameras;
mod colouring;
pub mod demo;
mod outputs;
pub mod photo_table;
pub mod plot;
mod register;
pub mod registration_check;
pub mod report;
mod report_texture;
mod report_views;
mod scan;
mod state;
mod summary;

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use crate::camera::CameraSet;
use crate::error::Result;
use crate::fusion::ColorField;
use crate::io::ply::PlyData;
use crate::projection::ProjectionParams;
use crate::registration::{IcpParams, IcpResult};
use crate::sfm::SfmParams;
use colouring::Colouring;
use registration_check::RegistrationCheck;

/// Everything `run` needs.
#[derive(Debug, Clone)]
pub struct RunConfig {
    pub images: PathBuf,
    pub scan: PathBuf,
    pub out: PathBuf,
    /// Background masks (photo stems), used by SfM, the projection and the correction.
    pub masks: Option<PathBuf>,
    /// Start from these cameras instead of SfM (any format photofuse reads).
    pub cameras: Option<PathBuf>,
    /// Start from this `scan_from_cameras` transform instead of SICP.
    pub transform: Option<PathBuf>,
    /// The cameras are already in the scan's frame (no SICP, no transform).
    pub cameras_in_scan_frame: bool,
    /// Equalise copies of the photos for SfM.
    pub equalize: bool,
    pub sfm: SfmParams,
    pub icp: IcpParams,
    /// The run stops when fewer than this fraction of the SfM points end within 1 % of the scan's
    /// size of its surface after SICP.
    pub min_fitness: f64,
    pub projection: ProjectionParams,
    pub depth16: bool,
    /// Memory the run may hold, bytes (`None`: 60 % of what the system has available). A scan
    /// that does not fit is registered on a regular sample of its vertices and coloured tile by
    /// tile (`crate::tiling`).
    pub max_memory: Option<u64>,
    /// The tile folder (default `<out>/work/tiles`); a killed run resumes from it.
    pub work_dir: Option<PathBuf>,
    /// Colour tile by tile, at most this many points a tile, whatever the memory.
    pub tile_points: Option<usize>,
    /// Also write a textured mesh into `result/texture/` (`run --texture`): how to build it and
    /// the GLB's units. Needs the scan in memory.
    pub texture: Option<(crate::texture::colour::TexturedOptions, crate::io::gltf::GlbOptions)>,
}

impl RunConfig {
    /// The defaults for the given folders: equalisation on, SfM with one shared camera, SICP with
    /// coarse alignment, a minimum fitness of 0.3, consensus correction.
    pub fn new(images: PathBuf, scan: PathBuf, out: PathBuf) -> Self {
        let mut projection = ProjectionParams::default();
        projection.correction.mode = crate::correction::CorrectionMode::Consensus;
        RunConfig {
            images,
            scan,
            out,
            masks: None,
            cameras: None,
            transform: None,
            cameras_in_scan_frame: false,
            equalize: true,
            sfm: SfmParams::default(),
            icp: IcpParams::default(),
            min_fitness: 0.3,
            projection,
            depth16: false,
            max_memory: None,
            work_dir: None,
            tile_points: None,
            texture: None,
        }
    }
}

/// A stage and how far it is (0..=1), for progress bars.
#[derive(Debug, Clone, PartialEq)]
pub struct RunProgress {
    pub stage: &'static str,
    pub fraction: f64,
}

/// Seconds per stage.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct StageTimes {
    pub read_scan: f64,
    pub equalize: f64,
    pub sfm: f64,
    pub register: f64,
    pub colorize: f64,
    pub correction: f64,
    pub write: f64,
    pub total: f64,
}

/// What a run did, written as `run.json` (and printed with `--json`).
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub photofuse_version: String,
    pub colmap_version: Option<String>,
    pub images: PathBuf,
    pub scan: PathBuf,
    pub photos: usize,
    pub registered_photos: usize,
    pub unregistered_photos: Vec<String>,
    /// Per camera, the observations of triangulated SfM points it has (empty when the cameras
    /// came without points); a camera far below the others' is named in the warnings.
    pub sfm_support: Vec<usize>,
    pub sfm_points: usize,
    pub scan_points: usize,
    pub scan_faces: usize,
    pub cameras_from: String,
    pub transform_from: String,
    pub scale: f64,
    /// SICP's fitness (inlier fraction at its final, adaptive inlier distance).
    pub fitness: Option<f64>,
    /// The gate: the fraction of SfM points within 1 % of the scan's size of its surface.
    pub near_fraction: Option<f64>,
    pub rmse: Option<f64>,
    pub coloured_points: usize,
    pub correction: String,
    pub correction_matches: usize,
    pub mean_displacement_px: f64,
    /// What the consensus correction did with each photo (empty for other modes).
    pub correction_photos: Vec<crate::correction::summary::PhotoReport>,
    /// The same in words.
    pub correction_notes: Vec<String>,
    /// Rasters of `project.mlp` shown through undistorted copies of their photos (in
    /// `undistorted/`), for cameras with lens distortion, which MeshLab does not apply.
    pub undistorted_rasters: usize,
    /// The largest shift those cameras' distortion makes at a frame corner, pixels: how far
    /// MeshLab's rasters would be off on the original photos.
    pub undistortion_corner_shift_px: f64,
    /// With `--texture`: the texture's figures (texel size, atlases, fill, charts, stretch).
    pub texture: Option<crate::texture::output::TextureFigures>,
    pub times: StageTimes,
    pub outputs: Vec<PathBuf>,
    pub settings: serde_json::Value,
    pub warnings: Vec<String>,
}

/// What the report needs besides the summary.
pub(crate) struct RunArtifacts<'a> {
    pub scan: &'a PlyData,
    pub coloured: &'a PlyData,
    pub field: &'a ColorField,
    pub cameras: &'a CameraSet,
    pub photo_paths: &'a [PathBuf],
    pub registration: Option<&'a IcpResult>,
    /// The SfM points' distances to the scan in its frame (when the cameras came with points).
    pub check: Option<&'a RegistrationCheck>,
    /// Every photo in the folder, registered or not (sorted).
    pub all_photos: &'a [PathBuf],
    pub config: &'a RunConfig,
    /// With `--texture`: the textured mesh (its atlases and renderings go in the report).
    pub texture: Option<&'a crate::io::textured_mesh::TexturedMesh>,
}

/// The folder in OUT with the undistorted copies of the photos that `project.mlp` shows.
pub const UNDISTORTED_DIR: &str = "undistorted";

/// Runs the pipeline; see the module docs. Returns the summary and the projection's colour
/// field (with the blend before correction; `None` when the scan was coloured tile by tile).
/// Errors name the stage's file or figures.
pub fn run(config: &RunConfig, progress: &(dyn Fn(RunProgress) + Sync)) -> Result<(RunSummary, Option<ColorField>)> {
    let t_all = Instant::now();
    let mut state = state::begin(config)?;
    let scan = scan::read_scan(config, &mut state, progress)?;
    let cameras = cameras::find_cameras(config, &mut state, progress)?;
    let registered = register::register_cameras(config, &scan, &cameras, &mut state, progress)?;
    let coloured = colouring::colour_scan(config, scan, &cameras, &registered, &mut state, progress)?;
    let t_write = Instant::now();
    let mut staged = outputs::stage_outputs(config, &registered, &coloured, progress)?;
    let mut summary = summary::summarise(config, &state, cameras, &registered, &coloured, &staged);
    let artifacts = summary::artifacts(config, &state.photos, &registered, &coloured);
    outputs::stage_report(&mut staged, &summary, artifacts, progress)?;
    outputs::finish(config, staged, &mut summary, t_write, t_all)?;
    let field = match coloured.colouring {
        Colouring::InMemory { field, .. } => Some(field),
        Colouring::Tiled { .. } => None,
    };
    Ok((summary, field))
}

/// The scan vertices SICP registers onto when the scan is coloured tile by tile (every
/// ⌈n / this⌉-th): at the FZ36147 scale (1.9M vertices) SICP uses them all.
pub const REGISTRATION_SAMPLE: usize = 4_000_000;
