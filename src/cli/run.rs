//! `photofuse run`: photos and a scan in, a coloured model, a MeshLab project and a report out.

use std::path::PathBuf;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};

use photofuse::Result;
use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::pipeline::{RunConfig, RunProgress, RunSummary};

#[derive(clap::Args, Clone)]
pub struct RunArgs {
    /// The photos (PNG, JPEG or TIFF, 8 or 16 bit), uncalibrated.
    #[arg(long)]
    pub images: PathBuf,
    /// The scan: a mesh or a point cloud (PLY).
    #[arg(long)]
    pub scan: PathBuf,
    /// The output folder: coloured.ply, project.mlp, cameras/, transform.json, run.json,
    /// report.html (+ report/), and work/ for the intermediate files.
    #[arg(long)]
    pub out: PathBuf,
    /// Background masks, one per photo with its file stem (white = object).
    #[arg(long)]
    pub masks: Option<PathBuf>,
    /// Start from these cameras instead of SfM (Bundler .out, COLMAP folder, MeshLab .mlp).
    #[arg(long)]
    pub cameras: Option<PathBuf>,
    /// Start from this scan_from_cameras transform (JSON) instead of SICP.
    #[arg(long, conflicts_with = "cameras_in_scan_frame")]
    pub transform: Option<PathBuf>,
    /// The cameras given with --cameras are already in the scan's frame.
    #[arg(long, requires = "cameras")]
    pub cameras_in_scan_frame: bool,
    /// Feed SfM the photos as they are, not HSV-equalised copies.
    #[arg(long)]
    pub no_equalize: bool,
    /// One camera (intrinsics) per photo instead of one shared by all.
    #[arg(long)]
    pub separate_cameras: bool,
    /// Downscale photos to this longer side for SfM features (the model keeps full resolution).
    #[arg(long)]
    pub max_image_size: Option<u32>,
    /// Stop when fewer than this fraction of the SfM points end within 1 % of the scan's size of
    /// its surface after SICP.
    #[arg(long, default_value_t = 0.3)]
    pub min_fitness: f64,
    /// Local correction: consensus, paper or off.
    #[arg(long, default_value = "consensus")]
    pub correction: String,
    /// Correction block side, pixels (0: follows the resolution).
    #[arg(long, default_value_t = 0)]
    pub block: usize,
    /// Largest displacement the correction searches, pixels (0: follows the resolution).
    #[arg(long, default_value_t = 0.0)]
    pub search: f64,
    /// Write 16-bit colours.
    #[arg(long)]
    pub depth16: bool,
    /// Print the run's summary as JSON on stdout (as run.json) instead of text.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub tiling: super::inputs::TilingArgs,
    /// Also write a textured mesh into OUT/texture/ (model.obj, model.glb, texture.json).
    #[arg(long)]
    pub texture: bool,
    #[command(flatten)]
    pub texture_options: super::texture::TextureArgs,
}

impl RunArgs {
    pub fn config(&self) -> Result<RunConfig> {
        let mut c = RunConfig::new(self.images.clone(), self.scan.clone(), self.out.clone());
        c.masks = self.masks.clone();
        c.cameras = self.cameras.clone();
        c.transform = self.transform.clone();
        c.cameras_in_scan_frame = self.cameras_in_scan_frame;
        c.equalize = !self.no_equalize;
        c.sfm.single_camera = !self.separate_cameras;
        c.sfm.max_image_size = self.max_image_size;
        c.min_fitness = self.min_fitness;
        c.projection.correction = CorrectionParams {
            mode: CorrectionMode::parse(&self.correction)?,
            block_px: self.block,
            search_px: self.search,
            ..Default::default()
        };
        c.depth16 = self.depth16;
        c.max_memory = self.tiling.max_memory.as_deref().map(photofuse::tiling::memory::parse_bytes).transpose()?;
        c.work_dir = self.tiling.work_dir.clone();
        c.tile_points = self.tiling.tile_points;
        c.texture = self.texture_options.wanted(self.texture)?;
        Ok(c)
    }
}

/// A progress bar on stderr (hidden when quiet) driven by the pipeline's stages.
pub fn run_bar(quiet: bool) -> ProgressBar {
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(1000) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg:28} [{bar:30}] {percent:>3}% {elapsed}").expect("template"),
    );
    bar.enable_steady_tick(Duration::from_millis(120));
    bar
}

pub fn update(bar: &ProgressBar, p: RunProgress) {
    bar.set_message(p.stage);
    bar.set_position((p.fraction.clamp(0.0, 1.0) * 1000.0) as u64);
}

/// The text summary.
pub fn print_summary(s: &RunSummary) {
    println!("cameras: {}", s.cameras_from);
    println!(
        "registration: {}; scale {:.6e}{}{}",
        s.transform_from,
        s.scale,
        s.near_fraction.map(|f| format!(", {:.1} % of the SfM points on the scan", 100.0 * f)).unwrap_or_default(),
        s.rmse.map(|r| format!(", RMSE {r:.4e}")).unwrap_or_default()
    );
    println!(
        "coloured {} of {} points; correction {}: {} matches, mean displacement {:.2} px",
        s.coloured_points, s.scan_points, s.correction, s.correction_matches, s.mean_displacement_px
    );
    let t = &s.times;
    println!(
        "times: equalise {:.1} s, SfM {:.1} s, SICP {:.1} s, projection {:.1} s, correction {:.1} s, writing {:.1} s; total {:.1} s",
        t.equalize, t.sfm, t.register, t.colorize, t.correction, t.write, t.total
    );
    for w in &s.warnings {
        eprintln!("photofuse: warning: {w}");
    }
    if let Some(first) = s.outputs.first() {
        let dir = first.parent().map(|p| p.display().to_string()).unwrap_or_default();
        println!("outputs in {dir}: coloured.ply, project.mlp (MeshLab), report.html");
    }
    if let Some(t) = &s.texture {
        println!("{}", t.describe());
    }
    if s.undistorted_rasters > 0 {
        println!(
            "project.mlp shows {} photo(s) through undistorted copies in undistorted/ (MeshLab applies no lens \
             distortion; it moves their corners by up to {:.1} px)",
            s.undistorted_rasters, s.undistortion_corner_shift_px
        );
    }
}

pub fn run_run(args: &RunArgs, quiet: bool) -> Result<()> {
    let config = args.config()?;
    let bar = run_bar(quiet || args.json);
    let (summary, _) = photofuse::pipeline::run(&config, &|p| update(&bar, p))?;
    bar.finish_and_clear();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary).unwrap_or_default());
    } else {
        print_summary(&summary);
    }
    Ok(())
}
