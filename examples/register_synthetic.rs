//! Registers a generated SfM-like cloud onto a generated scan and prints the errors and
//! where the time went.
//! `cargo run --release --example register_synthetic -- [seed] [target_points] [source_points]`

use photofuse::registration::{IcpParams, register_with_progress};
use photofuse::synthetic::{RegistrationSceneSpec, registration_scene, transform_error};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: u64| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let spec = RegistrationSceneSpec {
        seed: arg(1, 1),
        target_points: arg(2, 1_000_000) as usize,
        source_points: arg(3, 20_000) as usize,
        ..Default::default()
    };
    let scene = registration_scene(&spec);
    let t0 = std::time::Instant::now();
    let report = |stage, f: f64| {
        if f == 0.0 || f == 1.0 {
            eprintln!(
                "  {stage:?} {} at {:.3} s",
                if f == 0.0 { "starts" } else { "ends" },
                t0.elapsed().as_secs_f64()
            );
        }
    };
    let result = register_with_progress(&scene.source, &scene.target, &IcpParams::default(), None, &report)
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
