//! SICP on seeded synthetic ground truth: random similarities (scale 1e-2..1e2, any
//! rotation), source noise 0.5 % of the target diagonal (RMS length of the 3D noise vector),
//! 5 % outliers, 60-80 % overlap, 20k source points against a 1M-point target. Coarse
//! alignment is automatic in every case.

use nalgebra::{Rotation3, Vector3};
use photofuse::Error;
use photofuse::registration::{IcpParams, register};
use photofuse::synthetic::{RegistrationSceneSpec, registration_scene, transform_error};
use photofuse::transform::Similarity;

const MAX_ROTATION_DEG: f64 = 0.2;
const MAX_SCALE_REL: f64 = 0.002;
const MAX_TRANSLATION_REL: f64 = 0.002;

fn check_case(spec: &RegistrationSceneSpec) {
    let scene = registration_scene(spec);
    let result = register(&scene.source, &scene.target, &IcpParams::default(), None).expect("registration");
    let e =
        transform_error(&result.target_from_source, &scene.target_from_source, &scene.source, scene.target_diagonal);
    eprintln!(
        "seed {} overlap {:.2} scale {:.3e}: rotation {:.4} deg, scale {:.4} %, translation {:.4} %, fitness {:.3}, {} iterations",
        spec.seed,
        spec.overlap,
        scene.target_from_source.scale,
        e.rotation_deg,
        100.0 * e.scale_rel,
        100.0 * e.translation_rel,
        result.fitness,
        result.iterations
    );
    assert!(e.rotation_deg < MAX_ROTATION_DEG, "seed {}: rotation error {} deg", spec.seed, e.rotation_deg);
    assert!(e.scale_rel < MAX_SCALE_REL, "seed {}: scale error {}", spec.seed, e.scale_rel);
    assert!(e.translation_rel < MAX_TRANSLATION_REL, "seed {}: translation error {}", spec.seed, e.translation_rel);
    // About 95 % of the source is inlier (5 % outliers).
    assert!(result.fitness > 0.85 && result.fitness < 0.99, "fitness {}", result.fitness);
}

#[test]
fn recovers_random_similarities_with_partial_overlap_noise_and_outliers() {
    for (seed, overlap) in [(101, 0.6), (102, 0.7), (103, 0.8), (104, 0.65), (105, 0.75), (106, 0.6)] {
        check_case(&RegistrationSceneSpec { seed, overlap, ..Default::default() });
    }
}

#[test]
fn recovers_extreme_scale_ratios() {
    for (seed, scale) in [(201, 1e-3), (202, 1e3)] {
        check_case(&RegistrationSceneSpec { seed, scale: Some(scale), ..Default::default() });
    }
}

#[test]
fn recovers_a_half_turn() {
    // 180 degrees: the farthest a start can be from the answer.
    let rotation = Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI).into_inner();
    check_case(&RegistrationSceneSpec { seed: 301, rotation: Some(rotation), ..Default::default() });
}

fn small_scene(seed: u64) -> photofuse::synthetic::RegistrationScene {
    registration_scene(&RegistrationSceneSpec {
        seed,
        target_points: 50_000,
        source_points: 5_000,
        ..Default::default()
    })
}

#[test]
fn same_result_whatever_the_thread_count() {
    let scene = small_scene(401);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| register(&scene.source, &scene.target, &IcpParams::default(), None).unwrap())
    };
    let one = run(1);
    let three = run(3);
    assert_eq!(one.target_from_source, three.target_from_source);
    assert_eq!(one.rmse.to_bits(), three.rmse.to_bits());
    assert_eq!(one.iterations, three.iterations);
}

#[test]
fn initial_transform_skips_the_coarse_search() {
    let scene = small_scene(402);
    // A start 5 degrees and 3 % of scale off the truth.
    let nudge = Similarity::new(
        1.03,
        Rotation3::from_axis_angle(&Vector3::x_axis(), 5f64.to_radians()).into_inner(),
        Vector3::zeros(),
    );
    let start = nudge.compose(&scene.target_from_source);
    let params = IcpParams { coarse_alignment: false, ..Default::default() };
    let result = register(&scene.source, &scene.target, &params, Some(&start)).unwrap();
    let e =
        transform_error(&result.target_from_source, &scene.target_from_source, &scene.source, scene.target_diagonal);
    assert!(e.rotation_deg < 0.5 && e.scale_rel < 0.005, "{e:?}");
    assert!(result.coarse_candidates.is_empty(), "no coarse search ran");
}

#[test]
fn the_result_records_the_coarse_candidates_and_each_iteration() {
    let scene = small_scene(403);
    let r = register(&scene.source, &scene.target, &IcpParams::default(), None).unwrap();
    let c = &r.coarse_candidates;
    assert!(!c.is_empty());
    assert!(c[0].chosen && c.iter().filter(|k| k.chosen).count() == 1, "the chosen one first, alone");
    // The chosen start is near the truth (the refinement only polishes it).
    let truth = scene.target_from_source;
    let off = photofuse::transform::rotation_angle(&(c[0].target_from_source.rotation * truth.rotation.transpose()));
    assert!(off.to_degrees() < 5.0, "chosen start {:.2} deg off", off.to_degrees());
    // Then the other finalists by final score, then the rest by coarse score.
    let finalists: Vec<f64> = c[1..].iter().map_while(|k| k.final_score).collect();
    assert!(finalists.windows(2).all(|w| w[0] <= w[1]), "{c:?}");
    if let Some(best) = c[0].final_score {
        assert!(finalists.iter().all(|&f| best <= f), "the chosen one has the best final score");
    }
    let rest = &c[1 + finalists.len()..];
    assert!(rest.iter().all(|k| k.final_score.is_none()));
    assert!(rest.windows(2).all(|w| w[0].coarse_score <= w[1].coarse_score));
    let best_coarse = c.iter().map(|k| k.coarse_score).fold(f64::INFINITY, f64::min);
    assert!(rest.iter().all(|k| k.coarse_score > best_coarse), "finalists hold the best coarse scores");
    // One entry at the start and one after each iteration; the last scale is the result's.
    let n = r.iterations as usize + 1;
    assert_eq!((r.rmse_history.len(), r.scale_history.len()), (n, n));
    assert_eq!(*r.scale_history.last().unwrap(), r.target_from_source.scale);
    let last_rmse = *r.rmse_history.last().unwrap();
    assert!(last_rmse.is_finite() && last_rmse > 0.0 && last_rmse < 0.01 * scene.target_diagonal);
    assert!(r.rmse_history.iter().all(|v| v.is_finite()), "{:?}", r.rmse_history);
}

#[test]
fn scale_is_recovered_away_from_its_bounds() {
    // The default bounds are wide (start scale ÷/× 4): the scale is found inside them, and
    // the flag that warns of a scale sitting on a bound stays off.
    let scene = small_scene(403);
    let result = register(&scene.source, &scene.target, &IcpParams::default(), None).unwrap();
    assert!(!result.scale_at_bound);
    assert!((result.target_from_source.scale / scene.target_from_source.scale - 1.0).abs() < 0.01);
}

#[test]
fn bad_inputs_are_errors_never_identity() {
    let scene = small_scene(404);
    let p = IcpParams::default();
    let mut nan = scene.source.clone();
    nan[17][1] = f64::NAN;
    match register(&nan, &scene.target, &p, None) {
        Err(Error::NonFinitePoint { what, index: 17, .. }) => assert_eq!(what, "source"),
        other => panic!("{other:?}"),
    }
    let mut inf = scene.target.clone();
    inf[3][0] = f64::INFINITY;
    assert!(matches!(register(&scene.source, &inf, &p, None), Err(Error::NonFinitePoint { index: 3, .. })));
    assert!(matches!(register(&[], &scene.target, &p, None), Err(Error::TooFewPoints { found: 0, .. })));
    assert!(matches!(register(&scene.source[..2], &scene.target, &p, None), Err(Error::TooFewPoints { found: 2, .. })));
    let equal = vec![[1.0, 2.0, 3.0]; 100];
    assert!(matches!(register(&equal, &scene.target, &p, None), Err(Error::DegenerateCloud { .. })));
    let line: Vec<[f64; 3]> = (0..100).map(|i| [i as f64, 0.5 * i as f64, -(i as f64)]).collect();
    let e = register(&scene.source, &line, &p, None).unwrap_err();
    assert!(e.to_string().contains("target") && e.to_string().contains("line"), "{e}");

    // Parameters are checked by name.
    let bad = IcpParams { scale_bounds: Some((2.0, 1.0)), ..Default::default() };
    assert!(register(&scene.source, &scene.target, &bad, None).unwrap_err().to_string().contains("scale_bounds"));
    let bad = IcpParams { max_iterations: 0, ..Default::default() };
    assert!(register(&scene.source, &scene.target, &bad, None).unwrap_err().to_string().contains("max_iterations"));
    let bad_init = Similarity::new(-1.0, nalgebra::Matrix3::identity(), Vector3::zeros());
    assert!(
        register(&scene.source, &scene.target, &p, Some(&bad_init)).unwrap_err().to_string().contains("initial.scale")
    );

    // Clouds that never come within the user's correspondence distance: an error, not identity.
    let far: Vec<[f64; 3]> = scene.target.iter().map(|q| [q[0] + 1e6, q[1], q[2]]).collect();
    let rigid_tight = IcpParams {
        coarse_alignment: false,
        estimate_scale: false,
        max_correspondence_distance: Some(1e-3),
        ..Default::default()
    };
    let e = register(&far[..5000], &scene.target, &rigid_tight, None).unwrap_err();
    assert!(matches!(e, Error::TooFewCorrespondences { .. }), "{e:?}");
}

#[test]
fn exact_copies_register_exactly() {
    // Zero residuals, then f32-quantised ones: the cut-off must not fall below the data's precision.
    let scene = small_scene(405);
    let target = &scene.target[..20_000];
    let same = register(target, target, &IcpParams::default(), None).unwrap();
    let e = transform_error(&same.target_from_source, &Similarity::identity(), target, scene.target_diagonal);
    assert!(e.rotation_deg < 1e-6 && e.scale_rel < 1e-9 && e.translation_rel < 1e-9, "{e:?}");
    assert!(same.rmse < 1e-9 * scene.target_diagonal && same.fitness > 0.999);

    let truth = Similarity::new(
        0.37,
        Rotation3::from_euler_angles(0.4, 0.7, -0.2).into_inner(),
        Vector3::new(12.5, -7.25, 30.0),
    );
    let moved: Vec<[f64; 3]> = target
        .iter()
        .map(|p| {
            let q = truth.inverse().apply(p);
            [q[0] as f32 as f64, q[1] as f32 as f64, q[2] as f32 as f64]
        })
        .collect();
    let r = register(&moved, target, &IcpParams::default(), None).unwrap();
    let e = transform_error(&r.target_from_source, &truth, &moved, scene.target_diagonal);
    assert!(e.rotation_deg < 1e-3 && e.scale_rel < 1e-5 && e.translation_rel < 1e-5, "{e:?}");
}
