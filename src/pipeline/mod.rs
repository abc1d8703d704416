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

pub mod demo;
pub mod photo_table;
pub mod plot;
pub mod registration_check;
pub mod report;
mod report_views;

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::camera::CameraSet;
use crate::colorize::ColorizeInputs;
use crate::error::{Error, Result};
use crate::fusion::ColorField;
use crate::io::mlp::{MlpMesh, MlpProject};
use crate::io::photo_files::ImageSource;
use crate::io::ply::{self, PlyData};
use crate::io::transform_json::{self, TransformFile};
use crate::preprocess::equalize::{EqualizeParams, equalize_folder};
use crate::projection::ProjectionParams;
use crate::registration::{IcpParams, IcpResult, Stage};
use crate::sfm::{SfmParams, SfmProgress, run_colmap};
use crate::tiling::MemoryBudget;
use crate::tiling::TileInputs;
use crate::tiling::run::{TileEvent, TiledReport, colour_tiled};
use crate::transform::Similarity;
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
}

const TMP_NAME: &str = ".photofuse-run.tmp";

/// The folder in OUT with the undistorted copies of the photos that `project.mlp` shows.
pub const UNDISTORTED_DIR: &str = "undistorted";

/// Runs the pipeline; see the module docs. Returns the summary and the projection's colour
/// field (with the blend before correction; `None` when the scan was coloured tile by tile).
/// Errors name the stage's file or figures.
pub fn run(config: &RunConfig, progress: &(dyn Fn(RunProgress) + Sync)) -> Result<(RunSummary, Option<ColorField>)> {
    let t_all = Instant::now();
    let mut times = StageTimes::default();
    let mut warnings = Vec::new();
    config.projection.validate()?;
    config.sfm.validate()?;
    if !(0.0..=1.0).contains(&config.min_fitness) {
        return Err(Error::invalid_param("min_fitness", format!("must be in [0, 1], got {}", config.min_fitness)));
    }
    if !config.images.is_dir() {
        return Err(Error::io(
            &config.images,
            std::io::Error::new(std::io::ErrorKind::NotFound, "no such photo folder"),
        ));
    }
    let photos = crate::preprocess::list_photos(&config.images)?;
    prepare_out(&config.out)?;
    let work = config.out.join("work");

    // In memory, or (a scan the cap cannot hold) registered on a sample of its vertices and
    // coloured tile by tile.
    let budget = MemoryBudget::new(config.max_memory.unwrap_or_else(MemoryBudget::default_cap));
    let header = ply::PlyStream::open(&config.scan)?.header();
    let mut largest = 0u64;
    for p in &photos {
        let (w, h) = crate::io::image_size::image_size(p)?;
        largest = largest.max(w as u64 * h as u64);
    }
    let correcting = config.projection.correction.mode != crate::correction::CorrectionMode::Off;
    let need = budget.in_memory_need(header.vertices as u64, header.face_records as u64, largest, correcting);
    let tiled = config.tile_points.is_some() || need > budget.cap_bytes;
    if tiled && config.tile_points.is_none() {
        warnings.push(format!(
            "the scan needs about {} in memory, more than the cap of {}: registered on a sample of at most {REGISTRATION_SAMPLE} of its vertices and coloured tile by tile",
            crate::tiling::memory::format_bytes(need),
            crate::tiling::memory::format_bytes(budget.cap_bytes)
        ));
    }

    let t = Instant::now();
    progress(RunProgress { stage: "reading the scan", fraction: 0.0 });
    let scan = if tiled {
        let points = ply::PlyStream::open(&config.scan)?.sample_vertices(REGISTRATION_SAMPLE)?;
        PlyData { cloud: crate::cloud::PointCloud::from_points(points), ..Default::default() }
    } else {
        ply::read_ply(&config.scan)?
    };
    crate::cloud::validate_finite(&scan.cloud.points, &config.scan.display().to_string())?;
    if scan.cloud.points.len() < 3 {
        return Err(Error::TooFewPoints {
            what: config.scan.display().to_string(),
            found: scan.cloud.points.len(),
            required: 3,
        });
    }
    times.read_scan = t.elapsed().as_secs_f64();

    // Cameras: from the user, or SfM on (equalised copies of) the photos.
    let (cameras, cameras_path, cameras_from, colmap_version, unregistered) = match &config.cameras {
        Some(path) => {
            let (set, w) = crate::io::cameras::read_camera_set(path)?;
            warnings.extend(w);
            (set, path.clone(), format!("file {}", path.display()), None, Vec::new())
        }
        None => {
            let sfm_images = if config.equalize {
                let t = Instant::now();
                let dir = work.join("equalized");
                let done = |d: usize, n: usize| {
                    progress(RunProgress { stage: "equalising (for SfM)", fraction: d as f64 / n.max(1) as f64 })
                };
                equalize_folder(&photos, config.masks.as_deref(), &dir, &EqualizeParams::default(), &done)?;
                times.equalize = t.elapsed().as_secs_f64();
                dir
            } else {
                config.images.clone()
            };
            let t = Instant::now();
            let params = SfmParams { masks: config.masks.clone(), ..config.sfm.clone() };
            let mut report = |p: SfmProgress| {
                let f = if p.total > 0 { p.done as f64 / p.total as f64 } else { 0.0 };
                progress(RunProgress { stage: p.step.name(), fraction: f });
            };
            let outcome = run_colmap(&sfm_images, &work.join("sfm"), &params, &mut report)?;
            times.sfm = t.elapsed().as_secs_f64();
            warnings.extend(outcome.warnings.iter().cloned());
            let from = format!(
                "COLMAP SfM: {} of {} photos registered, {} points",
                outcome.registered.len(),
                outcome.photos.len(),
                outcome.points().len()
            );
            (
                outcome.cameras.clone(),
                outcome.model_dir.clone(),
                from,
                Some(outcome.colmap_version),
                outcome.unregistered,
            )
        }
    };
    cameras.validate()?;
    let sfm_points: Vec<[f64; 3]> = cameras.points.as_ref().map(|p| p.cloud.points.clone()).unwrap_or_default();
    // A pose SfM placed from a fraction of the others' observations is named beside the colour
    // check (which decides what is left out).
    let sfm_support = crate::sfm_support::observations_per_camera(&cameras).unwrap_or_default();
    let (weak, median_support) = crate::sfm_support::weakly_supported(&sfm_support);
    for k in weak {
        warnings.push(format!(
            "photo {k} ({}): SfM triangulated {} of its observations, against a median of {median_support} over the photos: its pose is weakly supported",
            cameras.cameras[k].name, sfm_support[k]
        ));
    }

    // The cameras' frame onto the scan's.
    let t = Instant::now();
    let mut fitness_gate = None;
    let mut check = None;
    let (scan_from_cameras, registration, transform_from) = if config.cameras_in_scan_frame {
        (Similarity::identity(), None, "none: the cameras are in the scan's frame".to_string())
    } else if let Some(path) = &config.transform {
        (transform_json::read_transform(path)?, None, format!("file {}", path.display()))
    } else {
        if sfm_points.len() < 3 {
            return Err(Error::invalid_param(
                "cameras",
                format!(
                    "{} has {} 3D points, too few to register onto the scan: give --transform or --cameras-in-scan-frame",
                    cameras_path.display(),
                    sfm_points.len()
                ),
            ));
        }
        let r = crate::registration::register_with_progress(
            &sfm_points,
            &scan.cloud.points,
            &config.icp,
            None,
            &|s, f| {
                let stage = match s {
                    Stage::Index => "SICP: kd-trees",
                    Stage::Coarse => "SICP: coarse alignment",
                    Stage::Refine => "SICP: refining",
                };
                progress(RunProgress { stage, fraction: f })
            },
        )?;
        // SICP's own fitness uses its adaptive inlier distance, which a wrong pose can inflate;
        // the gate counts the SfM points that land within 1 % of the scan's size of its surface.
        let measured = RegistrationCheck::measure(&sfm_points, &scan.cloud.points, &r.target_from_source)?;
        let near = measured.near_fraction();
        check = Some(measured);
        if !(near >= config.min_fitness) {
            return Err(Error::invalid_param(
                "registration",
                format!(
                    "SICP of the {} SfM points onto the scan left {:.1} % of them within 1 % of the scan's size of its \
                     surface (at least {:.1} % required; SICP fitness {:.3}, RMSE {:.4e} in scan units, scale {:.6e}): \
                     the pose is not trustworthy, so nothing was coloured. Give masks (so SfM keeps the object \
                     only), a start pose with --transform, or lower --min-fitness",
                    sfm_points.len(),
                    100.0 * near,
                    100.0 * config.min_fitness,
                    r.fitness,
                    r.rmse,
                    r.target_from_source.scale
                ),
            ));
        }
        fitness_gate = Some(near);
        (r.target_from_source, Some(r), "SICP with automatic coarse alignment".to_string())
    };
    // A given transform is measured the same way, for the report (no gate: the user chose it).
    if check.is_none() && !tiled && !sfm_points.is_empty() {
        check = Some(RegistrationCheck::measure(&sfm_points, &scan.cloud.points, &scan_from_cameras)?);
    }
    times.register = t.elapsed().as_secs_f64();
    let aligned = cameras.transformed(&scan_from_cameras);

    // Colour projection from the original photos.
    let t = Instant::now();
    let images = ImageSource::Folder(config.images.clone());
    let paths = crate::io::photo_files::photo_paths(&aligned, &cameras_path, &images)?;
    let n_cams = aligned.cameras.len();
    let colouring = if tiled {
        // The tile jobs read the cameras as SfM (or the user) gave them and this run's
        // transform, as `colorize --transform` does.
        let transform_path = work.join("scan_from_cameras.json");
        std::fs::create_dir_all(&work).map_err(|e| Error::io(&work, e))?;
        transform_json::write_transform(&transform_path, &TransformFile::from_similarity(&scan_from_cameras))?;
        let inputs = TileInputs {
            scan: config.scan.clone(),
            cameras: cameras_path.clone(),
            images: images.clone(),
            masks: config.masks.clone(),
            transform: Some(transform_path),
        };
        let dir = config.work_dir.clone().unwrap_or_else(|| work.join("tiles"));
        let out = work.join("coloured.tiled.ply");
        let tick = |e: TileEvent| {
            let (stage, fraction) = match e {
                TileEvent::Plan { done, total, .. } => ("tiles: plan", done as f64 / total.max(1) as f64),
                TileEvent::Tile { tile, tiles, photos_done, photos } => {
                    ("tiles: colour", (tile as f64 + photos_done as f64 / photos.max(1) as f64) / tiles.max(1) as f64)
                }
                TileEvent::Resumed { tile, tiles } => ("tiles: colour", (tile + 1) as f64 / tiles.max(1) as f64),
                TileEvent::Merge { done, total } => ("tiles: merge", done as f64 / total.max(1) as f64),
            };
            progress(RunProgress { stage, fraction })
        };
        let report =
            colour_tiled(&inputs, &config.projection, config.depth16, &dir, &out, &budget, config.tile_points, &tick)?;
        warnings.extend(report.merge.warnings.iter().map(|w| w.to_string()));
        warnings.extend(report.fit.iter().flat_map(|f| f.warnings.iter().cloned()));
        warnings.push("report.html: not written for a scan coloured tile by tile (it needs the scan in memory)".into());
        Colouring::Tiled { report, ply: out }
    } else {
        let inputs = ColorizeInputs {
            scan,
            cameras: aligned.clone(),
            cameras_path: cameras_path.clone(),
            images,
            masks: config.masks.clone(),
            scan_from_cameras: None,
        };
        let done = |d: usize, _: usize| {
            progress(RunProgress { stage: "colour projection", fraction: d as f64 / n_cams.max(1) as f64 })
        };
        let (coloured, field, ptimes) =
            crate::colorize::colorize_streaming_timed(&inputs, &config.projection, config.depth16, &done)?;
        times.correction = ptimes.correction;
        warnings.extend(field.warnings.iter().map(|w| w.to_string()));
        Colouring::InMemory { scan: inputs.scan, coloured, field }
    };
    times.colorize = t.elapsed().as_secs_f64() - times.correction;

    // Outputs, staged and moved in at the end.
    let t = Instant::now();
    progress(RunProgress { stage: "writing outputs", fraction: 0.0 });
    let staging = config.out.join(TMP_NAME);
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
    let (mut undistorted_rasters, mut worst_shift) = (0usize, 0.0f64);
    let result = (|| -> Result<Vec<PathBuf>> {
        let mut names = vec![PathBuf::from("coloured.ply")];
        match &colouring {
            Colouring::InMemory { coloured, .. } => ply::write_ply(&staging.join("coloured.ply"), coloured)?,
            Colouring::Tiled { ply: tiled, .. } => {
                std::fs::rename(tiled, staging.join("coloured.ply")).map_err(|e| Error::io(tiled, e))?
            }
        }
        // MeshLab applies no lens distortion: rasters whose camera has it get undistorted copies
        // (result/undistorted/), on pinhole cameras that see the model where the photos do.
        let mut project = MlpProject::from_cameras(&aligned);
        let out_abs = std::path::absolute(&config.out).map_err(|e| Error::io(&config.out, e))?;
        for (raster, path) in project.rasters.iter_mut().zip(&paths) {
            let abs = std::path::absolute(path).map_err(|e| Error::io(path, e))?;
            // Relative to OUT (not to the staging folder, one level deeper).
            raster.filename = crate::io::text::name_relative_to(&abs.to_string_lossy(), &out_abs);
        }
        let masks = match &config.masks {
            Some(dir) => {
                Some(paths.iter().map(|p| crate::io::photo_files::mask_path(dir, p)).collect::<Result<Vec<_>>>()?)
            }
            None => None,
        };
        let undistorted = crate::projection::undistort::undistort_rasters(
            &mut project,
            &paths,
            masks.as_deref(),
            &staging.join(UNDISTORTED_DIR),
        )?;
        for raster in project.rasters.iter_mut() {
            if let Some(copy) = undistorted.files.iter().find(|f| f.to_string_lossy() == raster.filename) {
                let name = copy.file_name().unwrap_or_default().to_string_lossy();
                raster.filename = format!("{UNDISTORTED_DIR}/{name}");
            }
        }
        if !undistorted.files.is_empty() {
            names.push(UNDISTORTED_DIR.into());
        }
        undistorted_rasters = undistorted.files.len();
        worst_shift = undistorted.worst_corner_shift_px;
        project.meshes.push(MlpMesh {
            label: "coloured.ply".into(),
            filename: "coloured.ply".into(),
            matrix: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            visible: true,
        });
        crate::io::mlp::write_mlp(&staging.join("project.mlp"), &project)?;
        names.push("project.mlp".into());
        let cams_dir = staging.join("cameras");
        std::fs::create_dir_all(&cams_dir).map_err(|e| Error::io(&cams_dir, e))?;
        crate::io::colmap::write_colmap(&cams_dir, &aligned, crate::io::colmap::ColmapFormat::Text)?;
        names.push("cameras".into());
        let tf = match &registration {
            Some(r) => TransformFile { maps: "scan_from_cameras".into(), ..r.to_transform_file() },
            None => {
                TransformFile { maps: "scan_from_cameras".into(), ..TransformFile::from_similarity(&scan_from_cameras) }
            }
        };
        transform_json::write_transform(&staging.join("transform.json"), &tf)?;
        names.push("transform.json".into());
        Ok(names)
    })();
    let mut names = match result {
        Ok(n) => n,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    let (seen, mean_displacement_px, scan_points, scan_faces) = match &colouring {
        Colouring::InMemory { scan, field, .. } => {
            (field.coloured(), field.mean_displacement_px(), scan.cloud.points.len(), scan.faces.len())
        }
        Colouring::Tiled { report, .. } => {
            (report.merge.coloured, report.merge.mean_displacement_px, header.vertices, report.merge.triangles)
        }
    };
    // The correction's summary: the in-memory fit's, or the tiled run's global fit.
    let (correction_matches, correction_photos, correction_notes) = match &colouring {
        Colouring::InMemory { field, .. } => match &field.correction {
            Some(c) => (
                c.matches,
                crate::correction::summary::photo_reports(&c.photos, &field.photo_names),
                crate::correction::summary::describe(&c.photos, &field.photo_names, c.sizes.search_px),
            ),
            None => (0, Vec::new(), Vec::new()),
        },
        Colouring::Tiled { report, .. } => match (&report.fit, report.fit.as_ref().and_then(|f| f.sizes)) {
            (Some(f), Some(sizes)) => (
                f.matches,
                crate::correction::summary::photo_reports(&f.photos, &report.photo_names),
                crate::correction::summary::describe(&f.photos, &report.photo_names, sizes.search_px),
            ),
            _ => (0, Vec::new(), Vec::new()),
        },
    };
    let mut summary = RunSummary {
        photofuse_version: env!("CARGO_PKG_VERSION").to_string(),
        colmap_version,
        images: config.images.clone(),
        scan: config.scan.clone(),
        photos: photos.len(),
        registered_photos: aligned.cameras.len(),
        unregistered_photos: unregistered,
        sfm_support,
        sfm_points: sfm_points.len(),
        scan_points,
        scan_faces,
        cameras_from,
        transform_from,
        scale: scan_from_cameras.scale,
        fitness: registration.as_ref().map(|r| r.fitness),
        near_fraction: fitness_gate,
        rmse: registration.as_ref().map(|r| r.rmse),
        coloured_points: seen,
        correction: config.projection.correction.mode.name().to_string(),
        correction_matches,
        mean_displacement_px,
        correction_photos,
        correction_notes,
        undistorted_rasters,
        undistortion_corner_shift_px: worst_shift,
        times,
        outputs: Vec::new(),
        settings: settings_json(config),
        warnings,
    };
    if let Colouring::InMemory { scan, coloured, field } = &colouring {
        let artifacts = RunArtifacts {
            scan,
            coloured,
            field,
            cameras: &aligned,
            photo_paths: &paths,
            registration: registration.as_ref(),
            check: check.as_ref(),
            all_photos: &photos,
            config,
        };
        let report = report::write_report(&staging, &summary, &artifacts, progress);
        match report {
            Ok(mut extra) => names.append(&mut extra),
            Err(e) => {
                let _ = std::fs::remove_dir_all(&staging);
                return Err(e);
            }
        }
    }
    names.push("run.json".into());
    summary.times.write = t.elapsed().as_secs_f64();
    summary.times.total = t_all.elapsed().as_secs_f64();
    summary.outputs = names.iter().map(|n| config.out.join(n)).collect();
    let json = serde_json::to_string_pretty(&summary).map_err(|e| Error::invalid_param("summary", e.to_string()))?;
    crate::io::atomic::write_atomic(&staging.join("run.json"), |w| {
        use std::io::Write;
        w.write_all(json.as_bytes())
    })?;
    move_into_place(&staging, &config.out, &names)?;
    let field = match colouring {
        Colouring::InMemory { field, .. } => Some(field),
        Colouring::Tiled { .. } => None,
    };
    Ok((summary, field))
}

/// The colour projection of a run: in memory, or tile by tile (the coloured PLY on disk).
// One value per run: the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
enum Colouring {
    InMemory { scan: PlyData, coloured: PlyData, field: ColorField },
    Tiled { report: TiledReport, ply: PathBuf },
}

/// The scan vertices SICP registers onto when the scan is coloured tile by tile (every
/// ⌈n / this⌉-th): at the FZ36147 scale (1.9M vertices) SICP uses them all.
pub const REGISTRATION_SAMPLE: usize = 4_000_000;

/// Creates the output folder and checks that it can be written (an error naming it, before any
/// work).
fn prepare_out(out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| {
        Error::io(
            out,
            std::io::Error::new(e.kind(), format!("cannot create the output folder: {e} (nothing was written)")),
        )
    })?;
    let probe = out.join(".photofuse-write-test");
    std::fs::write(&probe, b"").map_err(|e| {
        Error::io(
            out,
            std::io::Error::new(e.kind(), format!("the output folder cannot be written: {e} (nothing was written)")),
        )
    })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Moves the staged outputs over the previous ones, then removes the staging folder.
fn move_into_place(staging: &Path, out: &Path, names: &[PathBuf]) -> Result<()> {
    for name in names {
        let (from, to) = (staging.join(name), out.join(name));
        if to.is_dir() {
            std::fs::remove_dir_all(&to).map_err(|e| Error::io(&to, e))?;
        }
        std::fs::rename(&from, &to).map_err(|e| Error::io(&to, e))?;
    }
    let _ = std::fs::remove_dir_all(staging);
    Ok(())
}

/// The settings that decide the result, for reproducing it.
fn settings_json(c: &RunConfig) -> serde_json::Value {
    let p = &c.projection;
    let k = &p.correction;
    serde_json::json!({
        "masks": c.masks,
        "cameras": c.cameras,
        "transform": c.transform,
        "cameras_in_scan_frame": c.cameras_in_scan_frame,
        "equalize": c.equalize,
        "sfm": {
            "single_camera": c.sfm.single_camera,
            "camera_model": c.sfm.camera_model.colmap_name(),
            "max_image_size": c.sfm.max_image_size,
            "max_num_features": c.sfm.max_num_features,
            "matcher": format!("{:?}", c.sfm.matcher),
            "min_registered_fraction": c.sfm.min_registered_fraction,
            "seed": c.sfm.seed,
        },
        "icp": format!("{:?}", c.icp),
        "min_fitness": c.min_fitness,
        "projection": {
            "depth_tolerance": p.depth_tolerance,
            "angle": [p.use_angle, p.angle_exponent],
            "depth_edges": [p.use_depth_edges, p.depth_edge_ratio, p.depth_edge_ramp],
            "border": [p.use_border, p.border_ramp],
            "mask": [p.use_mask, p.mask_ramp],
            "best_k": p.best_k,
            "exposure_iterations": p.exposure_iterations,
        },
        "correction": {
            "mode": k.mode.name(),
            "block_px": k.block_px,
            "search_px": k.search_px,
            "max_photos": k.max_photos,
            "flat_std": k.flat_std,
            "max_anchors": k.max_anchors,
            "silhouettes": k.silhouettes,
        },
        "depth16": c.depth16,
        "max_memory": c.max_memory,
        "work_dir": c.work_dir,
        "tile_points": c.tile_points,
    })
}
