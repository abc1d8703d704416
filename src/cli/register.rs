//! `photofuse register`: SICP of an SfM cloud onto a scan.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use photofuse::io::atomic::Staged;
use photofuse::io::ply::{self, PlyData};
use photofuse::io::transform_json;
use photofuse::registration::{self, IcpParams, IcpResult};
use photofuse::{Error, Result};

use super::progress::{StageProgress, load_points};

#[derive(clap::Args)]
pub struct RegisterArgs {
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

pub fn parse_bounds(s: &str) -> std::result::Result<(f64, f64), String> {
    let (a, b) = s.split_once(',').ok_or("expected MIN,MAX")?;
    let lo: f64 = a.trim().parse().map_err(|_| format!("`{a}` is not a number"))?;
    let hi: f64 = b.trim().parse().map_err(|_| format!("`{b}` is not a number"))?;
    if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
        return Err(format!("need 0 < MIN <= MAX, got {lo},{hi}"));
    }
    Ok((lo, hi))
}

pub fn run_register(args: &RegisterArgs, quiet: bool) -> Result<()> {
    // Outputs that cannot be written fail now, before the work and before either is written.
    for path in [&args.out_transform, &args.out].into_iter().flatten() {
        photofuse::io::atomic::check_writable(path)?;
    }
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

    // The two outputs go in together: when either cannot be written, neither changes.
    let mut staged = Staged::default();
    if let Some(path) = &args.out_transform {
        let text = transform_json::transform_text(&result.to_transform_file())?;
        staged.write(path, |w| w.write_all(text.as_bytes()))?;
    }
    if let Some(path) = &args.out {
        let moved = PlyData { cloud: source.cloud.transformed(&result.target_from_source), ..source.clone() };
        staged.write(path, |w| ply::write_ply_to(w, &moved))?;
    }
    staged.commit()?;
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

pub fn summary(r: &IcpResult, seconds: f64) -> String {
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
