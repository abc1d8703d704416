//! `photofuse preprocess`: photos in, photos or masks out, before SfM and colour projection.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

use photofuse::preprocess::color_chart::{self, ColorModel, OutputDepth};
use photofuse::preprocess::equalize::{self, Background, EqualizeParams};
use photofuse::preprocess::masks::{self, AutoMaskParams, MaskSource};
use photofuse::preprocess::{colorchecker, list_photos};
use photofuse::{Error, Result};

#[derive(clap::Subcommand)]
pub enum PreprocessCommand {
    /// HSV V-channel histogram equalisation (MATLAB rgb2hsv, histeq, hsv2rgb) of every photo,
    /// written as copies for SfM only (colour projection uses the originals).
    Equalize(EqualizeArgs),
    /// Colour calibration from an X-Rite ColorChecker Classic in a photo: prints CIEDE2000 before
    /// and after, and optionally corrects a photo set.
    Chart(ChartArgs),
    /// Background masks (white = object) named by photo stem: the user's, checked, or automatic
    /// ones for photos on a plain backdrop.
    Masks(MasksArgs),
}

#[derive(clap::Args)]
pub struct EqualizeArgs {
    /// The photos (.png, .jpg, .tif).
    #[arg(long)]
    images: PathBuf,
    /// Background masks with the photos' file stems: the histogram counts the object only.
    #[arg(long)]
    masks: Option<PathBuf>,
    /// With --masks: leave background pixels as they are (default: the object's tone curve is
    /// applied to the whole photo).
    #[arg(long, requires = "masks")]
    keep_background: bool,
    /// Output levels of V (MATLAB's histeq default: 64).
    #[arg(long, default_value_t = EqualizeParams::default().levels)]
    levels: usize,
    /// Output folder (same file names and formats; must not be the input folder).
    #[arg(long)]
    out: PathBuf,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum ModelArg {
    /// corrected = M · rgb
    #[value(name = "3x3")]
    M3x3,
    /// corrected = M · rgb + t
    #[value(name = "3x4")]
    M3x4,
}

#[derive(clap::Args)]
pub struct ChartArgs {
    /// The photo with the chart in it.
    #[arg(long)]
    photo: PathBuf,
    /// The patch positions, JSON: {"patches": [[x, y, w, h], ...24]} or
    /// {"centres": [[x, y], ...24], "radius": r}, in pixels, X-Rite order (dark skin first).
    #[arg(long)]
    patches: PathBuf,
    /// The correction's form.
    #[arg(long, value_enum, default_value = "3x3")]
    model: ModelArg,
    /// Correct the photos in this folder (needs --out).
    #[arg(long, requires = "out")]
    apply_to: Option<PathBuf>,
    /// Output folder of the corrected photos.
    #[arg(long, requires = "apply_to")]
    out: Option<PathBuf>,
    /// Write the corrected photos at 16 bits (JPEGs become PNGs).
    #[arg(long, requires = "apply_to")]
    depth16: bool,
    /// Write the fit (matrix, per-patch measurements and ΔE00) as JSON.
    #[arg(long)]
    report: Option<PathBuf>,
}

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["auto", "from"])))]
pub struct MasksArgs {
    /// The photos.
    #[arg(long)]
    images: PathBuf,
    /// Output folder: one 8-bit PNG per photo, `<photo stem>.png`.
    #[arg(long)]
    out: PathBuf,
    /// Automatic masks (photos on a plain backdrop).
    #[arg(long)]
    auto: bool,
    /// The user's masks, matched by file stem: checked against the photos' sizes and rewritten.
    #[arg(long)]
    from: Option<PathBuf>,
    /// With --auto: a fixed colour-distance threshold (ΔE) instead of the automatic one.
    #[arg(long, requires = "auto")]
    threshold: Option<f64>,
    /// Print each written mask's IoU against the mask of the same stem in this folder.
    #[arg(long)]
    compare: Option<PathBuf>,
}

pub fn run_preprocess(command: &PreprocessCommand, quiet: bool) -> Result<()> {
    match command {
        PreprocessCommand::Equalize(args) => run_equalize(args, quiet),
        PreprocessCommand::Chart(args) => run_chart(args, quiet),
        PreprocessCommand::Masks(args) => run_masks(args, quiet),
    }
}

fn photo_bar(quiet: bool, n: usize, message: &'static str) -> ProgressBar {
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(n as u64) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg:24} [{bar:30}] {pos}/{len} {elapsed}").expect("template"),
    );
    bar.set_message(message);
    bar.enable_steady_tick(Duration::from_millis(120));
    bar
}

fn run_equalize(args: &EqualizeArgs, quiet: bool) -> Result<()> {
    let start = Instant::now();
    let photos = list_photos(&args.images)?;
    let background = if args.keep_background { Background::Keep } else { Background::SameMapping };
    let params = EqualizeParams { levels: args.levels, background, ..Default::default() };
    let bar = photo_bar(quiet, photos.len(), "equalising");
    let written = equalize::equalize_folder(&photos, args.masks.as_deref(), &args.out, &params, &|done, _| {
        bar.set_position(done as u64)
    });
    bar.finish_and_clear();
    let written = written?;
    println!(
        "equalised {} photos into {} ({:.2} s); use them for SfM only",
        written.len(),
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

fn run_chart(args: &ChartArgs, quiet: bool) -> Result<()> {
    let model = match args.model {
        ModelArg::M3x3 => ColorModel::Matrix3x3,
        ModelArg::M3x4 => ColorModel::Affine3x4,
    };
    let fit = color_chart::calibrate(&args.photo, &args.patches, model)?;
    println!("patch                    ΔE00 before  after");
    for i in 0..fit.delta_e_before.len() {
        println!(
            "{:24} {:>11.2} {:>6.2}{}",
            colorchecker::describe(i),
            fit.delta_e_before[i],
            fit.delta_e_after[i],
            if fit.used_in_fit[i] { "" } else { "  (not fitted: clipped)" }
        );
    }
    println!(
        "ΔE00 mean {:.2} max {:.2} before; mean {:.2} max {:.2} after",
        fit.before.mean, fit.before.max, fit.after.mean, fit.after.max
    );
    println!("correction (linear sRGB, rows R G B; columns r g b offset):");
    for row in &fit.correction.matrix {
        println!("  {:>9.5} {:>9.5} {:>9.5} {:>9.5}", row[0], row[1], row[2], row[3]);
    }
    for w in &fit.warnings {
        eprintln!("photofuse: warning: {w}");
    }
    if let Some(path) = &args.report {
        let text = serde_json::to_string_pretty(&fit).map_err(|e| Error::parse(path, e.to_string()))?;
        photofuse::io::atomic::write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    }
    if let (Some(dir), Some(out)) = (&args.apply_to, &args.out) {
        let start = Instant::now();
        let photos = list_photos(dir)?;
        let depth = if args.depth16 { OutputDepth::Sixteen } else { OutputDepth::SameAsInput };
        let bar = photo_bar(quiet, photos.len(), "correcting colour");
        let written =
            color_chart::correct_folder(&photos, &fit.correction, out, depth, &|done, _| bar.set_position(done as u64));
        bar.finish_and_clear();
        let written = written?;
        println!("corrected {} photos into {} ({:.2} s)", written.len(), out.display(), start.elapsed().as_secs_f64());
    }
    Ok(())
}

fn run_masks(args: &MasksArgs, quiet: bool) -> Result<()> {
    let start = Instant::now();
    let photos = list_photos(&args.images)?;
    let source = match &args.from {
        Some(dir) => MaskSource::User(dir.clone()),
        None => MaskSource::Auto(AutoMaskParams { threshold: args.threshold, ..Default::default() }),
    };
    let bar = photo_bar(quiet, photos.len(), "masking");
    let written = masks::masks_folder(&photos, &source, &args.out, &|done, _| bar.set_position(done as u64));
    bar.finish_and_clear();
    let written = written?;
    println!("wrote {} masks into {} ({:.2} s)", written.len(), args.out.display(), start.elapsed().as_secs_f64());
    if let Some(truth) = &args.compare {
        let ious = masks::iou_against(&written, truth)?;
        for (path, iou) in written.iter().zip(&ious) {
            println!("{}  IoU {iou:.4}", path.display());
        }
        let mean = ious.iter().sum::<f64>() / ious.len() as f64;
        let min = ious.iter().cloned().fold(f64::INFINITY, f64::min);
        println!("IoU mean {mean:.4} min {min:.4} over {} masks", ious.len());
    }
    Ok(())
}
