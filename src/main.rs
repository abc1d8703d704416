//! The `photofuse` command-line tool: parses arguments, shows progress, calls the library.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use photofuse::io::cameras;
use photofuse::io::ply::{self, PlyData};
use photofuse::io::transform_json::{self, TransformFile};
use photofuse::registration::{self, IcpParams, IcpResult, Stage};
use photofuse::synthetic::{self, RegistrationSceneSpec};
use photofuse::{Error, Result};

#[derive(Parser)]
#[command(name = "photofuse", version, about = "Colours 3D scans of heritage objects from ordinary photographs")]
struct Cli {
    /// No progress bars.
    #[arg(long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Register an SfM cloud (source) onto a scan (target) with scale ICP (SICP).
    Register(RegisterArgs),
    /// Read, convert and move camera sets (Bundler .out + list.txt, COLMAP folders, MeshLab .mlp).
    #[command(subcommand)]
    Cameras(CamerasCommand),
    /// Colour a scan from photos: visibility, quality weights (angle, depth edges, border,
    /// mask) and weighted blending; writes a coloured PLY with per-point weight and photo count.
    Colorize(ColorizeArgs),
    /// Generate an SfM-like cloud and a scan with a known similarity between them, register
    /// them, and print the recovered transform and its error against the truth.
    Demo(DemoArgs),
}

#[derive(Subcommand)]
enum CamerasCommand {
    /// Convert a camera set between formats, chosen from each path: `X.out` is Bundler (with
    /// its list.txt beside it), `X.mlp` a MeshLab project, anything else a COLMAP model folder
    /// (binary when its name ends in `_bin`, text otherwise).
    Convert {
        /// The camera set to read.
        input: PathBuf,
        /// Where to write it.
        output: PathBuf,
    },
    /// Move a camera set (and its SfM points) by a transform JSON, e.g. the result of
    /// `photofuse register`, so that the cameras see the scan as they saw the SfM cloud.
    Transform {
        /// The camera set to read.
        input: PathBuf,
        /// The transform (scale, rotation, translation: target_from_source).
        #[arg(long)]
        transform: PathBuf,
        /// Where to write the moved set (format from the path, as for convert).
        output: PathBuf,
    },
}

#[derive(clap::Args)]
struct RegisterArgs {
    /// The cloud to move (PLY), e.g. the SfM points.
    #[arg(long)]
    source: PathBuf,
    /// The fixed cloud (PLY), e.g. the scan.
    #[arg(long)]
    target: PathBuf,
    /// Start from this transform (JSON with scale, rotation, translation); skips the coarse search.
    #[arg(long)]
    init: Option<PathBuf>,
    /// Without --init: start from the identity instead of searching for the start pose.
    #[arg(long)]
    no_coarse: bool,
    /// Absolute scale bounds MIN,MAX (default: the start scale divided and multiplied by 4).
    #[arg(long, value_parser = parse_bounds)]
    scale_bounds: Option<(f64, f64)>,
    /// Keep the scale fixed (rigid ICP).
    #[arg(long)]
    rigid: bool,
    /// Iteration cap of the refinement.
    #[arg(long, default_value_t = IcpParams::default().max_iterations)]
    max_iterations: u32,
    /// Write the transform and figures as JSON.
    #[arg(long)]
    out_transform: Option<PathBuf>,
    /// Write the source moved into the target frame as PLY.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(clap::Args)]
struct ColorizeArgs {
    /// The scan: a mesh (PLY with faces) or a point cloud (normals estimated when it has none).
    #[arg(long)]
    scan: PathBuf,
    /// The cameras: Bundler .out (with list.txt), a COLMAP model folder, or a MeshLab .mlp.
    #[arg(long)]
    cameras: PathBuf,
    /// The photos are in this folder (by the file names the camera file gives).
    #[arg(long, conflicts_with = "image_list")]
    images: Option<PathBuf>,
    /// The photos, one path per line in camera order.
    #[arg(long)]
    image_list: Option<PathBuf>,
    /// Background masks, one per photo with the photo's file stem (white = object).
    #[arg(long)]
    masks: Option<PathBuf>,
    /// Move the cameras into the scan's frame with this transform (a `register` result).
    #[arg(long)]
    transform: Option<PathBuf>,
    /// Blend only the K best photos of each point (0: all that see it).
    #[arg(long, default_value_t = 0)]
    best: usize,
    /// Blending only, without the local error correction.
    #[arg(long)]
    no_correction: bool,
    /// Write 16-bit colours (ushort red green blue).
    #[arg(long)]
    depth16: bool,
    /// Write each photo's weight mask as a PNG here.
    #[arg(long)]
    debug_masks: Option<PathBuf>,
    /// The coloured PLY.
    #[arg(long)]
    out: PathBuf,
}

#[derive(clap::Args)]
struct DemoArgs {
    /// Write the generated clouds, the truth and the result here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Scene seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Points in the generated scan.
    #[arg(long, default_value_t = 1_000_000)]
    target_points: usize,
    /// Points in the generated SfM cloud.
    #[arg(long, default_value_t = 20_000)]
    source_points: usize,
}

fn parse_bounds(s: &str) -> std::result::Result<(f64, f64), String> {
    let (a, b) = s.split_once(',').ok_or("expected MIN,MAX")?;
    let lo: f64 = a.trim().parse().map_err(|_| format!("`{a}` is not a number"))?;
    let hi: f64 = b.trim().parse().map_err(|_| format!("`{b}` is not a number"))?;
    if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
        return Err(format!("need 0 < MIN <= MAX, got {lo},{hi}"));
    }
    Ok((lo, hi))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Register(args) => run_register(&args, cli.quiet),
        Command::Cameras(command) => run_cameras(&command),
        Command::Colorize(args) => run_colorize(&args, cli.quiet),
        Command::Demo(args) => run_demo(&args, cli.quiet),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("photofuse: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run_colorize(args: &ColorizeArgs, quiet: bool) -> Result<()> {
    use photofuse::colorize::{self, ColorizeInputs, ImageSource};
    let start = Instant::now();
    if !args.no_correction {
        eprintln!(
            "photofuse: warning: local error correction is not built yet; blending only (as with --no-correction)"
        );
    }
    let scan = load_points(&args.scan, quiet)?;
    let (cameras, warnings) = cameras::read_camera_set(&args.cameras)?;
    for w in &warnings {
        eprintln!("photofuse: warning: {w}");
    }
    let images = match (&args.images, &args.image_list) {
        (Some(dir), _) => ImageSource::Folder(dir.clone()),
        (None, Some(list)) => ImageSource::List(list.clone()),
        (None, None) => ImageSource::FromCameras,
    };
    let scan_from_cameras = args.transform.as_deref().map(transform_json::read_transform).transpose()?;
    let inputs = ColorizeInputs {
        scan,
        cameras,
        cameras_path: args.cameras.clone(),
        images,
        masks: args.masks.clone(),
        scan_from_cameras,
    };
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(inputs.cameras.cameras.len() as u64) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg:24} [{bar:30}] {pos}/{len} {elapsed}").expect("template"),
    );
    let params = photofuse::projection::ProjectionParams { best_k: args.best, ..Default::default() };
    let progress = |done: usize, _: usize| bar.set_position(done as u64);
    bar.set_message("decoding and projecting");
    let (ply_out, field, n_photos) = match &args.debug_masks {
        // Streaming: each photo is decoded when the projection needs it and dropped after.
        None => {
            let (ply_out, field) = colorize::colorize_streaming(&inputs, &params, args.depth16, &progress)?;
            (ply_out, field, inputs.cameras.cameras.len())
        }
        // The weight masks need the photos again, so this path keeps them all in memory.
        Some(dir) => {
            let photos = colorize::load_photos(&inputs, &progress)?;
            let (ply_out, field) = colorize::colorize(&inputs, &photos, &params, args.depth16)?;
            bar.set_message("writing weight masks");
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            let faces = (!inputs.scan.faces.is_empty()).then_some(inputs.scan.faces.as_slice());
            let normals = ply_out.cloud.normals.clone().unwrap_or_default();
            let maps = photofuse::projection::photo_maps(&inputs.scan.cloud.points, &normals, faces, &photos, &params)?;
            for (photo, map) in photos.iter().zip(&maps) {
                let stem = Path::new(&photo.camera.name).file_stem().unwrap_or_default().to_string_lossy().into_owned();
                let path = dir.join(format!("{stem}_weights.png"));
                photofuse::projection::weights::write_weight_mask(&path, photo, map, &params)?;
            }
            (ply_out, field, photos.len())
        }
    };
    bar.set_message("writing PLY");
    ply::write_ply(&args.out, &ply_out)?;
    bar.finish_and_clear();
    for w in &field.warnings {
        eprintln!("photofuse: warning: {w}");
    }
    println!(
        "coloured {} of {} points from {} photos into {} ({:.2} s)",
        field.coloured(),
        field.len(),
        n_photos,
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

fn run_cameras(command: &CamerasCommand) -> Result<()> {
    let (input, output, transform) = match command {
        CamerasCommand::Convert { input, output } => (input, output, None),
        CamerasCommand::Transform { input, transform, output } => (input, output, Some(transform)),
    };
    let target_from_source = transform.map(|t| transform_json::read_transform(t)).transpose()?;
    let (set, warnings) = cameras::read_camera_set(input)?;
    for w in &warnings {
        eprintln!("photofuse: warning: {w}");
    }
    let set = match &target_from_source {
        Some(t) => set.transformed(t),
        None => set,
    };
    cameras::write_camera_set(output, &set)?;
    let points = set.points.as_ref().map_or(0, |p| p.cloud.len());
    println!(
        "{} {} cameras and {} points from {} to {}",
        if target_from_source.is_some() { "moved" } else { "converted" },
        set.cameras.len(),
        points,
        input.display(),
        output.display()
    );
    Ok(())
}

/// A progress bar on stderr for the registration stages (hidden when quiet or not a terminal).
struct StageProgress {
    bar: ProgressBar,
}

impl StageProgress {
    fn new(quiet: bool) -> Self {
        let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(1000) };
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg:24} [{bar:30}] {percent:>3}% {elapsed}").expect("template"),
        );
        bar.enable_steady_tick(Duration::from_millis(120));
        StageProgress { bar }
    }

    fn update(&self, stage: Stage, fraction: f64) {
        let name = match stage {
            Stage::Index => "building kd-trees",
            Stage::Coarse => "coarse alignment",
            Stage::Refine => "refining (SICP)",
        };
        self.bar.set_message(name);
        self.bar.set_position((fraction * 1000.0) as u64);
    }
}

fn load_points(path: &Path, quiet: bool) -> Result<PlyData> {
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new_spinner() };
    bar.set_message(format!("reading {}", path.display()));
    bar.enable_steady_tick(Duration::from_millis(120));
    let data = ply::read_ply(path);
    bar.finish_and_clear();
    data
}

fn run_register(args: &RegisterArgs, quiet: bool) -> Result<()> {
    let source = load_points(&args.source, quiet)?;
    let target = load_points(&args.target, quiet)?;
    if args.init.is_some() && args.no_coarse {
        return Err(Error::invalid_param(
            "--no-coarse",
            "has no effect with --init (which already skips the coarse search)",
        ));
    }
    let initial = args.init.as_deref().map(transform_json::read_transform).transpose()?;
    let params = IcpParams {
        max_iterations: args.max_iterations,
        scale_bounds: args.scale_bounds,
        estimate_scale: !args.rigid,
        coarse_alignment: !args.no_coarse,
        ..IcpParams::default()
    };
    let start = Instant::now();
    let progress = StageProgress::new(quiet);
    let result = registration::register_with_progress(
        &source.cloud.points,
        &target.cloud.points,
        &params,
        initial.as_ref(),
        &|stage, f| progress.update(stage, f),
    )
    .map_err(|e| name_clouds(e, &args.source, &args.target))?;
    progress.bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();

    if let Some(path) = &args.out_transform {
        transform_json::write_transform(path, &TransformFile::from_result(&result))?;
    }
    if let Some(path) = &args.out {
        let moved = PlyData { cloud: source.cloud.transformed(&result.target_from_source), ..source.clone() };
        ply::write_ply(path, &moved)?;
    }
    println!("{}", summary(&result, seconds));
    Ok(())
}

/// Registration errors say "source"/"target"; the user knows the files.
fn name_clouds(e: Error, source: &Path, target: &Path) -> Error {
    let name = |what: &str| match what {
        "source" => format!("source {}", source.display()),
        "target" => format!("target {}", target.display()),
        other => other.to_string(),
    };
    match e {
        Error::NonFinitePoint { what, index, x, y, z } => Error::NonFinitePoint { what: name(&what), index, x, y, z },
        Error::TooFewPoints { what, found, required } => Error::TooFewPoints { what: name(&what), found, required },
        Error::DegenerateCloud { what, reason } => Error::DegenerateCloud { what: name(&what), reason },
        other => other,
    }
}

fn summary(r: &IcpResult, seconds: f64) -> String {
    let t = &r.target_from_source;
    let axis_angle = photofuse::transform::rotation_angle(&t.rotation).to_degrees();
    format!(
        "registered: scale {:.6e}, rotation {:.3} deg, translation ({:.6e}, {:.6e}, {:.6e}); rmse {:.4e}, fitness {:.3}, {} iterations ({}){}, {:.2} s",
        t.scale,
        axis_angle,
        t.translation.x,
        t.translation.y,
        t.translation.z,
        r.rmse,
        r.fitness,
        r.iterations,
        r.stop_reason.as_str(),
        if r.scale_at_bound { ", scale at its bound: widen --scale-bounds" } else { "" },
        seconds
    )
}

fn run_demo(args: &DemoArgs, quiet: bool) -> Result<()> {
    let spec = RegistrationSceneSpec {
        seed: args.seed,
        target_points: args.target_points,
        source_points: args.source_points,
        ..Default::default()
    };
    println!(
        "demo: generating a scan of {} points and an SfM-like cloud of {} points ({:.0} % overlap, {:.1} % noise, {:.0} % outliers)",
        spec.target_points,
        spec.source_points,
        100.0 * spec.overlap,
        100.0 * spec.source_noise,
        100.0 * spec.outlier_fraction
    );
    let scene = synthetic::registration_scene(&spec);
    let start = Instant::now();
    let progress = StageProgress::new(quiet);
    let result =
        registration::register_with_progress(&scene.source, &scene.target, &IcpParams::default(), None, &|s, f| {
            progress.update(s, f)
        })?;
    progress.bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    println!("{}", summary(&result, seconds));
    let truth = &scene.target_from_source;
    println!(
        "truth:      scale {:.6e}, rotation {:.3} deg, translation ({:.6e}, {:.6e}, {:.6e})",
        truth.scale,
        photofuse::transform::rotation_angle(&truth.rotation).to_degrees(),
        truth.translation.x,
        truth.translation.y,
        truth.translation.z
    );
    let e = synthetic::transform_error(&result.target_from_source, truth, &scene.source, scene.target_diagonal);
    println!(
        "error:      rotation {:.4} deg, scale {:.4} %, translation {:.4} % of the scan diagonal",
        e.rotation_deg,
        100.0 * e.scale_rel,
        100.0 * e.translation_rel
    );
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).map_err(|err| Error::io(dir, err))?;
        let cloud = |pts: &[[f64; 3]]| PlyData {
            cloud: photofuse::PointCloud::from_points(pts.to_vec()),
            ..Default::default()
        };
        ply::write_ply(&dir.join("scan.ply"), &cloud(&scene.target))?;
        ply::write_ply(&dir.join("sfm.ply"), &cloud(&scene.source))?;
        let aligned: Vec<[f64; 3]> = scene.source.iter().map(|p| result.target_from_source.apply(p)).collect();
        ply::write_ply(&dir.join("sfm_aligned.ply"), &cloud(&aligned))?;
        transform_json::write_transform(&dir.join("truth.json"), &TransformFile::from_similarity(truth))?;
        transform_json::write_transform(&dir.join("transform.json"), &TransformFile::from_result(&result))?;
        println!("files:      {} (scan.ply, sfm.ply, sfm_aligned.ply, truth.json, transform.json)", dir.display());
    }
    Ok(())
}
