//! `photofuse sfm`: Structure from Motion on a photo folder with COLMAP (CPU), imported as
//! cameras and a coloured sparse cloud.

use std::path::PathBuf;

use photofuse::Result;
use photofuse::sfm::{self, CameraModel, Matcher, SfmOutcome, SfmParams, SfmProgress, SfmStep};

use super::progress::StageProgress;

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MatcherArg {
    /// Every pair of photos.
    Exhaustive,
    /// Each photo with the next ones in file-name order (see --overlap).
    Sequential,
}

#[derive(clap::Args)]
pub struct SfmArgs {
    /// The photo folder (the .jpg, .jpeg, .png, .tif and .tiff files directly inside it).
    #[arg(long)]
    images: PathBuf,
    /// The work folder: colmap.log, database.db, sparse/<n>/ (COLMAP binary), model/ (COLMAP
    /// text, the largest model), sparse.ply. Created if missing.
    #[arg(long)]
    out: PathBuf,
    /// Background masks, one per photo, found by the photo's file stem (white = object);
    /// features are taken on the object only.
    #[arg(long)]
    masks: Option<PathBuf>,
    /// Give each photo its own intrinsics (default: one camera shared by every photo, which then
    /// must all be the same size).
    #[arg(long)]
    separate_cameras: bool,
    /// Which photo pairs are matched.
    #[arg(long, value_enum, default_value_t = MatcherArg::Exhaustive)]
    matcher: MatcherArg,
    /// With --matcher sequential: how many following photos each photo is matched with.
    #[arg(long, default_value_t = 10)]
    overlap: u32,
    /// COLMAP camera model: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV.
    #[arg(long, default_value = "SIMPLE_RADIAL", value_parser = parse_model)]
    camera_model: CameraModel,
    /// Downscale photos whose longer side exceeds this for feature extraction (COLMAP default
    /// 3200); the model stays in full-resolution pixels.
    #[arg(long)]
    max_image_size: Option<u32>,
    /// At most this many SIFT features per photo (COLMAP default 8192).
    #[arg(long)]
    max_features: Option<u32>,
    /// Threads for COLMAP (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Fail unless the model registers at least this fraction of the photos.
    #[arg(long, default_value_t = SfmParams::default().min_registered_fraction)]
    min_registered: f64,
    /// COLMAP's random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The colmap executable (default: $PHOTOFUSE_COLMAP, else `colmap` on the PATH).
    #[arg(long)]
    colmap: Option<PathBuf>,
}

fn parse_model(s: &str) -> std::result::Result<CameraModel, String> {
    CameraModel::from_colmap_name(s).map_err(|e| e.to_string())
}

pub fn run_sfm(args: &SfmArgs, quiet: bool) -> Result<()> {
    let params = SfmParams {
        colmap: args.colmap.clone(),
        single_camera: !args.separate_cameras,
        camera_model: args.camera_model,
        max_image_size: args.max_image_size,
        max_num_features: args.max_features,
        matcher: match args.matcher {
            MatcherArg::Exhaustive => Matcher::Exhaustive,
            MatcherArg::Sequential => Matcher::Sequential { overlap: args.overlap },
        },
        threads: args.threads,
        min_registered_fraction: args.min_registered,
        masks: args.masks.clone(),
        seed: args.seed,
    };
    let bar = StageProgress::new(quiet);
    let mut show = |p: SfmProgress| {
        let unit = match p.step {
            SfmStep::FeatureExtraction | SfmStep::Mapping => " photos",
            SfmStep::Matching | SfmStep::Import => "",
        };
        bar.bar.set_message(format!("{} {}/{}{unit}", p.step.name(), p.done, p.total));
        bar.bar.set_position(overall(p));
    };
    let outcome = sfm::run_colmap(&args.images, &args.out, &params, &mut show);
    bar.bar.finish_and_clear();
    let outcome = outcome?;
    for w in &outcome.warnings {
        eprintln!("photofuse: warning: {w}");
    }
    println!("{}", summary(&outcome));
    Ok(())
}

/// Position of the bar (0..1000): the steps take about 25 %, 45 %, 25 % and 5 % of the time.
fn overall(p: SfmProgress) -> u64 {
    let (start, span) = match p.step {
        SfmStep::FeatureExtraction => (0.0, 0.25),
        SfmStep::Matching => (0.25, 0.45),
        SfmStep::Mapping => (0.70, 0.25),
        SfmStep::Import => (0.95, 0.05),
    };
    let f = if p.total == 0 { 0.0 } else { p.done as f64 / p.total as f64 };
    ((start + span * f.clamp(0.0, 1.0)) * 1000.0) as u64
}

fn summary(o: &SfmOutcome) -> String {
    let t = &o.timings;
    let left_out =
        if o.unregistered.is_empty() { String::new() } else { format!(" (left out: {})", o.unregistered.join(", ")) };
    let reprojection = o.mean_reprojection_error_px.map_or("no observations".to_string(), |e| format!("{e:.3} px"));
    format!(
        "registered {} of {} photos{left_out}; {} sparse points, mean reprojection error {reprojection}\n\
         times: feature extraction {:.1} s, matching {:.1} s, mapping {:.1} s, import {:.1} s, total {:.1} s ({})\n\
         wrote {} (COLMAP text), {} (coloured points), {} (COLMAP binary), log {}",
        o.registered.len(),
        o.photos.len(),
        o.points().len(),
        t.feature_extraction.as_secs_f64(),
        t.matching.as_secs_f64(),
        t.mapping.as_secs_f64(),
        t.import.as_secs_f64(),
        t.total().as_secs_f64(),
        o.colmap_version,
        o.model_dir.display(),
        o.points_ply.display(),
        o.colmap_model_dir.display(),
        o.log.display()
    )
}
