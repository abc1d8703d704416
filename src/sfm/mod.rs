//! Stage 1: Structure from Motion with COLMAP on the CPU, and the imported model.
//!
//! [`run_colmap`] drives Debian's `colmap` (3.8) over a folder of photos: `feature_extractor`
//! (SIFT on the CPU, one camera shared by every photo unless [`SfmParams::single_camera`] is
//! off), `exhaustive_matcher` or `sequential_matcher` (CPU), then `mapper`; it picks the largest
//! model the mapper built and imports it with [`crate::io::colmap::read_colmap`]: cameras (image
//! names relative to the photo folder) and the sparse points with their colours and tracks.
//!
//! The work folder, after a successful run:
//!
//! | path | what |
//! |---|---|
//! | `colmap.log` | everything COLMAP printed, each step headed by its command line |
//! | `database.db` | COLMAP's features and matches |
//! | `sparse/<n>/` | the mapper's models, binary, as COLMAP wrote them |
//! | `model/` | the largest model as COLMAP text (`cameras.txt`, `images.txt`, `points3D.txt`): photofuse and COLMAP read it |
//! | `sparse.ply` | its sparse points with colours |
//! | `image_list.txt`, `masks/` | the photos given to COLMAP and, with masks, the masks in COLMAP's naming |
//!
//! Everything but the log is built in a temporary folder inside the work folder and moved into
//! place only when the run succeeds, so a failed run leaves the previous outputs as they were
//! (and the log of the failed run). COLMAP runs headless (`QT_QPA_PLATFORM=offscreen`).
//!
//! [`evaluate`] compares recovered cameras with ground truth after a similarity alignment of
//! the camera centres; [`strecha`] reads the ground-truth cameras of Strecha et al.'s datasets.

pub mod colmap_driver;
pub mod evaluate;
pub mod model;
pub mod params;
pub mod photos;
pub mod strecha;

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::camera::CameraSet;
use crate::error::{Error, Result};
use crate::io::colmap::{ColmapFormat, write_colmap};
use colmap_driver::{LineProgress, Step, parse_progress, run_step, sfm_error};
use photos::PhotoFile;

pub use params::{COLMAP_ENV, CameraModel, Matcher, SfmParams};

/// The steps of [`run_colmap`], in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SfmStep {
    FeatureExtraction,
    Matching,
    Mapping,
    /// Reading the model and writing `model/` and `sparse.ply`.
    Import,
}

impl SfmStep {
    /// A short name for progress bars and reports.
    pub fn name(self) -> &'static str {
        match self {
            SfmStep::FeatureExtraction => "feature extraction",
            SfmStep::Matching => "matching",
            SfmStep::Mapping => "mapping",
            SfmStep::Import => "import",
        }
    }
}

/// Progress of [`run_colmap`]: `done` of `total` units of `step` (photos for extraction and
/// mapping, image pairs or photos for matching). Reported at each step's start and end and
/// whenever COLMAP prints progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SfmProgress {
    pub step: SfmStep,
    pub done: usize,
    pub total: usize,
}

/// Wall time of each step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SfmTimings {
    pub feature_extraction: Duration,
    pub matching: Duration,
    pub mapping: Duration,
    pub import: Duration,
}

impl SfmTimings {
    pub fn total(&self) -> Duration {
        self.feature_extraction + self.matching + self.mapping + self.import
    }
}

/// What [`run_colmap`] found.
#[derive(Debug, Clone)]
pub struct SfmOutcome {
    /// The largest model: one camera per registered photo (named by its file name in the photo
    /// folder, in COLMAP's image order), and the sparse points with colours and tracks
    /// (`cameras.points` is always `Some`).
    pub cameras: CameraSet,
    /// Every photo given to COLMAP, sorted by name.
    pub photos: Vec<String>,
    /// The photos the model registered, and those it left out (both sorted by name).
    pub registered: Vec<String>,
    pub unregistered: Vec<String>,
    /// How many models the mapper built (the others are smaller and ignored).
    pub n_models: usize,
    /// Mean reprojection error of the sparse points over all their observations, pixels.
    pub mean_reprojection_error_px: Option<f64>,
    pub timings: SfmTimings,
    /// The first line `colmap help` prints (its version).
    pub colmap_version: String,
    /// The chosen model as COLMAP wrote it (`WORK/sparse/<n>`, binary).
    pub colmap_model_dir: PathBuf,
    /// The same model as COLMAP text (`WORK/model`).
    pub model_dir: PathBuf,
    /// The sparse points with colours (`WORK/sparse.ply`).
    pub points_ply: PathBuf,
    /// COLMAP's output (`WORK/colmap.log`).
    pub log: PathBuf,
    /// Things worth telling the user (smaller models ignored, import notes).
    pub warnings: Vec<String>,
}

impl SfmOutcome {
    /// The sparse points (world coordinates of the model).
    pub fn points(&self) -> &[[f64; 3]] {
        self.cameras.points.as_ref().map_or(&[], |p| &p.cloud.points)
    }

    /// The sparse points' colours, one per point (8-bit RGB, as COLMAP stores them).
    pub fn colors(&self) -> Vec<[u8; 3]> {
        match &self.cameras.points {
            Some(p) => (0..p.cloud.points.len()).map(|i| p.rgb8(i)).collect(),
            None => Vec::new(),
        }
    }
}

/// The temporary folder a run builds its outputs in, inside the work folder.
const TMP_NAME: &str = ".photofuse-sfm.tmp";

/// What a run leaves in the work folder (besides `colmap.log`), in the order it moves them in.
const OUTPUTS: [&str; 6] = ["database.db", "image_list.txt", "masks", "sparse", "model", "sparse.ply"];

/// Runs COLMAP's SfM on the photos in `images` (the files directly inside it with a photo
/// extension, see [`photos::PHOTO_EXTENSIONS`]), with `work` as the work folder (created if
/// missing; see the module docs for what it holds), and imports the largest model. `progress`
/// is called on the calling thread.
///
/// Errors, each naming the folder, file or photos at fault: invalid `params`; a folder with no
/// photos; photos of mixed sizes with one shared camera; masks missing or of the wrong size;
/// `colmap` not found (with how to install it); a work folder that cannot be written; a COLMAP
/// step that fails (quoting the end of its output); a model that registers fewer than
/// [`SfmParams::min_registered_fraction`] of the photos (how many, and which were left out).
pub fn run_colmap(
    images: &Path,
    work: &Path,
    params: &SfmParams,
    progress: &mut dyn FnMut(SfmProgress),
) -> Result<SfmOutcome> {
    params.validate()?;
    let photos = photos::list_photos(images)?;
    if params.single_camera {
        photos::check_same_size(&photos, images)?;
    }
    if let Some(m) = &params.masks
        && !m.is_dir()
    {
        return Err(Error::invalid_param("masks", format!("{} is not a folder", m.display())));
    }
    let exe = params.colmap_executable();
    let colmap_version = colmap_driver::probe(&exe)?;

    std::fs::create_dir_all(work).map_err(|e| unwritable(work, e))?;
    let tmp = work.join(TMP_NAME);
    model::remove_path(&tmp)?;
    std::fs::create_dir(&tmp).map_err(|e| unwritable(work, e))?;
    let mut reporter = Reporter { f: progress };
    let outcome = run_in(images, work, &tmp, &photos, params, &exe, colmap_version, &mut reporter);
    // On success the outputs have been moved out; on failure nothing of this run is kept.
    let _ = std::fs::remove_dir_all(&tmp);
    outcome
}

fn unwritable(work: &Path, e: std::io::Error) -> Error {
    Error::io(work, std::io::Error::new(e.kind(), format!("cannot write the work folder: {e}")))
}

/// The caller's progress callback.
struct Reporter<'a> {
    f: &'a mut dyn FnMut(SfmProgress),
}

impl Reporter<'_> {
    fn report(&mut self, step: SfmStep, done: usize, total: usize) {
        (self.f)(SfmProgress { step, done, total });
    }
}

/// The log and where it is.
struct Log<'a> {
    file: &'a Arc<Mutex<File>>,
    path: &'a Path,
}

/// Runs one COLMAP `command` as `step`: reports 0 of `total`, then what `read` makes of its
/// output lines (done, total), then `total` of `total`; returns its wall time.
fn run_reported(
    exe: &Path,
    command: &Step,
    log: &Log,
    step: SfmStep,
    total: usize,
    reporter: &mut Reporter,
    read: impl Fn(LineProgress) -> Option<(usize, usize)>,
) -> Result<Duration> {
    reporter.report(step, 0, total);
    let start = Instant::now();
    run_step(exe, command, log.file, log.path, &mut |line| {
        if let Some((done, of)) = parse_progress(line).and_then(&read) {
            reporter.report(step, done.min(of), of);
        }
    })?;
    reporter.report(step, total, total);
    Ok(start.elapsed())
}

#[allow(clippy::too_many_arguments)]
fn run_in(
    images: &Path,
    work: &Path,
    tmp: &Path,
    photos: &[PhotoFile],
    params: &SfmParams,
    exe: &Path,
    colmap_version: String,
    reporter: &mut Reporter,
) -> Result<SfmOutcome> {
    let n = photos.len();
    let names: Vec<String> = photos.iter().map(|p| p.name.clone()).collect();
    let log_path = work.join("colmap.log");
    let log_file = colmap_driver::open_log(&log_path)?;
    let log = Log { file: &log_file, path: &log_path };
    let database = tmp.join("database.db");
    let image_list = tmp.join("image_list.txt");
    crate::io::atomic::write_atomic(&image_list, |w| {
        use std::io::Write;
        names.iter().try_for_each(|name| writeln!(w, "{name}"))
    })?;
    let masks = tmp.join("masks");
    if let Some(m) = &params.masks {
        photos::convert_masks(photos, images, m, &masks)?;
    }
    let threads = params.threads.map_or("-1".to_string(), |t| t.to_string());
    let seed = params.seed.to_string();
    let mut timings = SfmTimings::default();

    // 1. Features.
    let mut extract = Step::new("feature_extractor")
        .opt("log_to_stderr", "1")
        .opt("random_seed", &*seed)
        .opt("database_path", &database)
        .opt("image_path", images)
        .opt("image_list_path", &image_list)
        .opt("ImageReader.camera_model", params.camera_model.colmap_name())
        .opt("ImageReader.single_camera", if params.single_camera { "1" } else { "0" })
        .opt("SiftExtraction.use_gpu", "0")
        .opt("SiftExtraction.num_threads", &*threads);
    if let Some(s) = params.max_image_size {
        extract = extract.opt("SiftExtraction.max_image_size", s.to_string());
    }
    if let Some(f) = params.max_num_features {
        extract = extract.opt("SiftExtraction.max_num_features", f.to_string());
    }
    if params.masks.is_some() {
        extract = extract.opt("ImageReader.mask_path", &masks);
    }
    timings.feature_extraction =
        run_reported(exe, &extract, &log, SfmStep::FeatureExtraction, n, reporter, |p| match p {
            LineProgress::Extracted { done, total } => Some((done, total)),
            _ => None,
        })?;

    // 2. Matches.
    let matcher = match params.matcher {
        Matcher::Exhaustive => Step::new("exhaustive_matcher"),
        Matcher::Sequential { overlap } => {
            Step::new("sequential_matcher").opt("SequentialMatching.overlap", overlap.to_string())
        }
    };
    let matcher = matcher
        .opt("log_to_stderr", "1")
        .opt("random_seed", &*seed)
        .opt("database_path", &database)
        .opt("SiftMatching.use_gpu", "0")
        .opt("SiftMatching.num_threads", &*threads);
    timings.matching = run_reported(exe, &matcher, &log, SfmStep::Matching, 1, reporter, |p| match p {
        LineProgress::Matched { done, total } => Some((done, total)),
        _ => None,
    })?;

    // 3. The mapper. Small partial models are kept (COLMAP drops models under 10 photos by
    // default), so that "registered 4 of 9" can be reported instead of "no model".
    let sparse = tmp.join("sparse");
    std::fs::create_dir_all(&sparse).map_err(|e| Error::io(&sparse, e))?;
    let mapper = Step::new("mapper")
        .opt("log_to_stderr", "1")
        .opt("random_seed", &*seed)
        .opt("database_path", &database)
        .opt("image_path", images)
        .opt("image_list_path", &image_list)
        .opt("output_path", &sparse)
        .opt("Mapper.num_threads", &*threads)
        .opt("Mapper.min_model_size", "3");
    timings.mapping = run_reported(exe, &mapper, &log, SfmStep::Mapping, n, reporter, |p| match p {
        LineProgress::Initialized => Some((2, n)),
        LineProgress::Registering { count } => Some((count, n)),
        _ => None,
    })?;

    // 4. Import the largest model, check it, write the exports, move everything into place.
    let start = Instant::now();
    reporter.report(SfmStep::Import, 0, 1);
    let mut models = model::read_models(&sparse)?;
    if models.is_empty() {
        return Err(sfm_error(
            images,
            format!(
                "SfM registered 0 of {n} photos: COLMAP's mapper built no model (too few matches between the \
                 photos, or no pair with enough parallax to start from); the end of {}:\n{}",
                log_path.display(),
                colmap_driver::log_tail(&log_path, colmap_driver::ERROR_TAIL_LINES)
            ),
        ));
    }
    let n_models = models.len();
    let mut best = models.remove(0);
    let (registered, unregistered) = model::split_registered(&names, &best.set);
    model::check_registered(registered.len(), &unregistered, params.min_registered_fraction, images, &log_path)?;
    let mut warnings = std::mem::take(&mut best.warnings);
    if n_models > 1 {
        let others: Vec<String> = models.iter().map(|m| format!("{} photos", m.set.cameras.len())).collect();
        warnings.push(format!(
            "the mapper built {n_models} separate models; kept the largest ({} photos), ignored the others ({})",
            best.set.cameras.len(),
            others.join(", ")
        ));
    }
    if best.set.points.is_none() {
        best.set.points = Some(Default::default());
    }
    let mean_reprojection_error_px = model::mean_reprojection_error(&best.set);
    write_colmap(&tmp.join("model"), &best.set, ColmapFormat::Text)?;
    model::write_points_ply(&tmp.join("sparse.ply"), &best.set)?;

    let model_name = best.dir.file_name().map(|n| n.to_owned()).unwrap_or_default();
    for name in OUTPUTS {
        let (from, to) = (tmp.join(name), work.join(name));
        if from.exists() {
            model::replace_with(&from, &to)?;
        } else {
            // No masks this time: masks of an earlier run would mislead.
            model::remove_path(&to)?;
        }
    }
    timings.import = start.elapsed();
    reporter.report(SfmStep::Import, 1, 1);
    Ok(SfmOutcome {
        cameras: best.set,
        photos: names,
        registered,
        unregistered,
        n_models,
        mean_reprojection_error_px,
        timings,
        colmap_version,
        colmap_model_dir: work.join("sparse").join(model_name),
        model_dir: work.join("model"),
        points_ply: work.join("sparse.ply"),
        log: log_path,
        warnings,
    })
}
