//! Registers a generated SfM-like cloud onto a generated scan and prints the errors.
//! `cargo run --release --example register_synthetic -- [seed] [target_points] [source_points]`

use photofuse::registration::IcpParams;
use photofuse::synthetic::{RegistrationSceneSpec, registration_scene, transform_error};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: u64| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let spec = RegistrationSceneSpec {
        seed: arg(1, 1),
        target_points: arg(2, 1_000_000) as usize,
        source_points: arg(3, 20_000) as usize,
        source_noise: std::env::var("NOISE").ok().and_then(|v| v.parse().ok()).unwrap_or(0.005),
        outlier_fraction: std::env::var("OUTLIERS").ok().and_then(|v| v.parse().ok()).unwrap_or(0.05),
        overlap: std::env::var("OVERLAP").ok().and_then(|v| v.parse().ok()).unwrap_or(0.7),
        ..Default::default()
    };
    let params = IcpParams {
        bidirectional: std::env::var_os("UNI").is_none(),
        max_samples: std::env::var("MAXS").ok().and_then(|v| v.parse().ok()).unwrap_or(30000),
        inlier_multiplier: std::env::var("MULT").ok().and_then(|v| v.parse().ok()).unwrap_or(3.0),
        ..Default::default()
    };
    let scene = registration_scene(&spec);
    if std::env::var_os("FROM_TRUTH").is_some() {
        let r =
            photofuse::registration::register(&scene.source, &scene.target, &params, Some(&scene.target_from_source))
                .unwrap();
        let e = transform_error(&r.target_from_source, &scene.target_from_source, &scene.source, scene.target_diagonal);
        println!(
            "from truth: {} it, rot {:.4} scale {:.4}% tr {:.4}%",
            r.iterations,
            e.rotation_deg,
            100.0 * e.scale_rel,
            100.0 * e.translation_rel
        );
    }
    let t0 = std::time::Instant::now();
    let result =
        photofuse::registration::register_with_progress(&scene.source, &scene.target, &params, None, &|st, f| {
            if f == 0.0 || f == 1.0 {
                eprintln!("  {:?} {f} at {:.3}", st, t0.elapsed().as_secs_f64())
            }
        })
        .expect("registration");
    let e =
        transform_error(&result.target_from_source, &scene.target_from_source, &scene.source, scene.target_diagonal);
    println!(
        "seed {} scale {:.4e}: {:.3} s, {} iterations ({}), rotation {:.4} deg, scale {:.4} %, translation {:.4} % of diagonal, rmse {:.4e}, fitness {:.3}",
        spec.seed,
        scene.target_from_source.scale,
        t0.elapsed().as_secs_f64(),
        result.iterations,
        result.stop_reason.as_str(),
        e.rotation_deg,
        100.0 * e.scale_rel,
        100.0 * e.translation_rel,
        result.rmse,
        result.fitness
    );
}
#[allow(dead_code)]
fn unused() {}
