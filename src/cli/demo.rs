//! `photofuse demo`: the README's main job on a generated scene.

use std::path::PathBuf;
use std::time::Instant;

use photofuse::io::ply::{self, PlyData};
use photofuse::io::transform_json::{self, TransformFile};
use photofuse::registration::{self, IcpParams};
use photofuse::synthetic::{self, RegistrationSceneSpec};
use photofuse::{Error, Result};

use super::progress::StageProgress;
use super::register::summary;

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Write the generated inputs and the result here (default `demo_out`; with
    /// --registration, nothing is written without it).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Only the registration demo: an SfM-like cloud and a scan with a known similarity,
    /// registered with SICP (no photos, no COLMAP).
    #[arg(long)]
    registration: bool,
    /// Photos of the generated object (full pipeline).
    #[arg(long, default_value_t = 24)]
    photos: usize,
    /// Scene seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// With --registration: points in the generated scan.
    #[arg(long, default_value_t = 1_000_000)]
    target_points: usize,
    /// With --registration: points in the generated SfM cloud.
    #[arg(long, default_value_t = 20_000)]
    source_points: usize,
}

pub fn run_demo(args: &DemoArgs, quiet: bool) -> Result<()> {
    if args.registration { run_registration_demo(args, quiet) } else { run_pipeline_demo(args, quiet) }
}

/// The whole pipeline on a generated textured vase: its photos, masks and scan are written as a
/// user would have them, then `run` colours the scan from the photos alone (SfM, SICP, projection,
/// correction) and the result is compared with the true albedo.
fn run_pipeline_demo(args: &DemoArgs, quiet: bool) -> Result<()> {
    use photofuse::pipeline::demo::{DemoSpec, psnr, write_demo_inputs};
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("demo_out"));
    let spec = DemoSpec { seed: args.seed, photos: args.photos, ..Default::default() };
    println!(
        "demo: rendering a textured vase ({} photos of {}x{}, masks) and its scan into {}",
        spec.photos,
        spec.width,
        spec.height,
        out.join("input").display()
    );
    let inputs = write_demo_inputs(&out.join("input"), &spec)?;
    let mut config =
        photofuse::pipeline::RunConfig::new(inputs.photos.clone(), inputs.scan.clone(), out.join("result"));
    config.masks = Some(inputs.masks.clone());
    config.sfm.seed = args.seed;
    println!(
        "demo: photofuse run --images {} --masks {} --scan {} --out {}",
        inputs.photos.display(),
        inputs.masks.display(),
        inputs.scan.display(),
        config.out.display()
    );
    let bar = super::run::run_bar(quiet);
    let (summary, field) = photofuse::pipeline::run(&config, &|p| super::run::update(&bar, p))?;
    let field = field.ok_or_else(|| {
        photofuse::Error::invalid_param(
            "demo",
            "the demo scene was coloured tile by tile: nothing to compare in memory",
        )
    })?;
    bar.finish_and_clear();
    super::run::print_summary(&summary);
    let truth = &inputs.scene.albedo;
    let after = psnr(&field.colors, truth, &field.n_photos);
    match &field.correction {
        Some(c) => println!(
            "PSNR against the true albedo: {after:.2} dB with local correction, {:.2} dB blended without it",
            psnr(&c.blended, truth, &field.n_photos)
        ),
        None => println!("PSNR against the true albedo: {after:.2} dB"),
    }
    println!(
        "files: {} (coloured.ply, project.mlp, report.html); truth: {}",
        config.out.display(),
        inputs.truth.display()
    );
    Ok(())
}

fn run_registration_demo(args: &DemoArgs, quiet: bool) -> Result<()> {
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
        transform_json::write_transform(&dir.join("transform.json"), &result.to_transform_file())?;
        println!("files:      {} (scan.ply, sfm.ply, sfm_aligned.ply, truth.json, transform.json)", dir.display());
    }
    Ok(())
}
