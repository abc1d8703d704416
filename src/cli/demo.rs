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

pub fn run_demo(args: &DemoArgs, quiet: bool) -> Result<()> {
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
