//! Local error correction on ground truth made here: the Voronoi-textured vase of
//! `synthetic::textured` rendered from 16 known cameras, then the cameras disturbed the way SfM
//! plus SICP leave them (0.2° rotations, 0.2 % focal errors, a common 0.4 % scale of the rig:
//! 2-13 px of misregistration). Colours are compared with the true albedo (PSNR) and across
//! the texture's edges (sharpness).

#[path = "support/suite_score.rs"]
mod suite_score;
use std::sync::OnceLock;

use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::fusion::{ColorField, project_colors};
use photofuse::projection::{Photo, ProjectionParams};
use photofuse::synthetic::field_error::field_errors;
use photofuse::synthetic::textured::{
    CameraErrors, TexturedScene, TexturedSceneSpec, disturb_cameras, misregistration_px, textured_scene,
};

struct Fixture {
    scene: TexturedScene,
    disturbed: Vec<Photo>,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| build(&TexturedSceneSpec::default()))
}

fn build(spec: &TexturedSceneSpec) -> Fixture {
    let scene = textured_scene(spec);
    let truth: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let cameras = disturb_cameras(&truth, &CameraErrors::default());
    let (mean, max) = misregistration_px(&truth, &cameras, &scene.points);
    assert!(mean > 2.0 && max > 8.0 && max < 16.0, "misregistration {mean:.1} px mean, {max:.1} px max");
    let disturbed = scene.photos.iter().zip(cameras).map(|(p, c)| Photo { camera: c, ..p.clone() }).collect();
    Fixture { scene, disturbed }
}

fn colour(scene: &TexturedScene, photos: &[Photo], correction: CorrectionParams) -> ColorField {
    let params = ProjectionParams { correction, ..Default::default() };
    project_colors(&scene.points, &scene.normals, Some(&scene.faces), photos, &params).expect("projection")
}

fn mode(mode: CorrectionMode) -> CorrectionParams {
    CorrectionParams { mode, ..Default::default() }
}

/// PSNR (dB) of the colours against the albedo over the points some photo sees.
fn psnr(scene: &TexturedScene, f: &ColorField) -> f64 {
    suite_score::albedo_psnr(f, &scene.albedo)
}

/// Mean colour difference across the texture's edges: over mesh edges whose two vertices have
/// clearly different albedos (L1 > 0.2), the mean L1 difference of their colours.
fn sharpness(scene: &TexturedScene, f: &ColorField) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for t in &scene.faces {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            let (a, b) = (a as usize, b as usize);
            let d: f32 = (0..3).map(|c| (scene.albedo[a][c] - scene.albedo[b][c]).abs()).sum();
            if d > 0.2 && f.n_photos[a] > 0 && f.n_photos[b] > 0 {
                sum += (0..3).map(|c| (f.colors[a][c] - f.colors[b][c]).abs() as f64).sum::<f64>();
                n += 1;
            }
        }
    }
    sum / n.max(1) as f64
}

#[test]
fn consensus_brings_disturbed_cameras_within_1_5_db_of_exact_ones_and_keeps_edges_sharp() {
    let fx = fixture();
    let exact = colour(&fx.scene, &fx.scene.photos, mode(CorrectionMode::Off));
    let blurred = colour(&fx.scene, &fx.disturbed, mode(CorrectionMode::Off));
    let corrected = colour(&fx.scene, &fx.disturbed, mode(CorrectionMode::Consensus));
    let (p_exact, p_blur, p_corr) = (psnr(&fx.scene, &exact), psnr(&fx.scene, &blurred), psnr(&fx.scene, &corrected));
    let (s_exact, s_blur, s_corr) =
        (sharpness(&fx.scene, &exact), sharpness(&fx.scene, &blurred), sharpness(&fx.scene, &corrected));
    println!("PSNR exact {p_exact:.2} dB, disturbed {p_blur:.2} dB, consensus {p_corr:.2} dB");
    println!("sharpness exact {s_exact:.3}, disturbed {s_blur:.3}, consensus {s_corr:.3}");
    assert!(p_exact > 27.0 && p_blur < 20.0, "scene out of its regime: {p_exact:.2} / {p_blur:.2} dB");
    assert!(p_corr > p_exact - 1.5, "consensus {p_corr:.2} dB, exact cameras {p_exact:.2} dB");
    assert!(s_corr > 0.9 * s_exact, "sharpness {s_corr:.3} vs exact {s_exact:.3}");
    // The displacement field says what was moved: the misregistration, a few pixels.
    let summary = corrected.correction.as_ref().expect("correction summary");
    assert!(summary.matches > 1000 && summary.silhouette_samples > 1000, "{} matches", summary.matches);
    let seen: Vec<f32> =
        corrected.displacement_px.iter().zip(&corrected.n_photos).filter(|(_, k)| **k > 0).map(|(d, _)| *d).collect();
    let mean = seen.iter().sum::<f32>() / seen.len() as f32;
    assert!((3.0..10.0).contains(&mean), "mean displacement {mean:.2} px");
    // Each photo's applied field against the true displacement (exact minus given projection)
    // over the points it sees.
    let exact: Vec<_> = fx.scene.photos.iter().map(|p| p.camera.clone()).collect();
    let given: Vec<_> = fx.disturbed.iter().map(|p| p.camera.clone()).collect();
    let errors = field_errors((&fx.scene.points, &fx.scene.faces), &exact, &given, &[], &summary.photos, 0.015, 2);
    for (k, e) in errors.iter().enumerate() {
        println!(
            "photo {k:2}: field error median {:.2} p95 {:.2} px (truth {:.2} / {:.2} px, {} points)",
            e.median_px, e.p95_px, e.truth_median_px, e.truth_p95_px, e.points
        );
        assert!(e.points > 10_000, "photo {k} sees {} points", e.points);
        // Measured at most 0.31 / 1.20 px (BENCHMARKS.md).
        assert!(e.median_px < 0.5 && e.p95_px < 1.6, "photo {k}: field error {e:?}");
    }
}

#[test]
fn consensus_gives_the_blend_back_bit_for_bit_with_exact_cameras() {
    let fx = fixture();
    let exact = colour(&fx.scene, &fx.scene.photos, mode(CorrectionMode::Off));
    let corrected = colour(&fx.scene, &fx.scene.photos, mode(CorrectionMode::Consensus));
    let (a, b) = (psnr(&fx.scene, &exact), psnr(&fx.scene, &corrected));
    println!("exact cameras: blend {a:.2} dB, consensus {b:.2} dB");
    // The truth (no displacement) decides every verdict: no field, no grid, no wrong pose.
    let photos = &corrected.correction.as_ref().expect("correction summary").photos;
    for (k, p) in photos.iter().enumerate() {
        assert!(!p.accepted && !p.local_accepted && !p.wrong_pose, "photo {k}: {p:?}");
    }
    // So no point moves, and every colour is the blend's, bit for bit.
    assert!(corrected.displacement_px.iter().all(|d| *d == 0.0));
    let differ = exact.colors.iter().zip(&corrected.colors).filter(|(x, y)| x.map(f32::to_bits) != y.map(f32::to_bits));
    assert_eq!(differ.count(), 0, "colours that differ from the blend's");
}

#[test]
fn consensus_is_identical_for_any_thread_count() {
    let fx = fixture();
    let params = mode(CorrectionMode::Consensus);
    let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
    let a = pool(1).install(|| colour(&fx.scene, &fx.disturbed, params.clone()));
    let b = pool(3).install(|| colour(&fx.scene, &fx.disturbed, params.clone()));
    assert_eq!(a.colors, b.colors);
    assert_eq!(a.displacement_px, b.displacement_px);
}

#[test]
fn paper_mode_sharpens_the_edges_that_the_blend_smears() {
    // The paper's exhaustive per-point search is slow: a coarser mesh of the same vase.
    let fx = build(&TexturedSceneSpec { n_theta: 256, n_z: 192, ..Default::default() });
    let blurred = colour(&fx.scene, &fx.disturbed, mode(CorrectionMode::Off));
    let paper = colour(&fx.scene, &fx.disturbed, mode(CorrectionMode::Paper));
    let (s_blur, s_paper) = (sharpness(&fx.scene, &blurred), sharpness(&fx.scene, &paper));
    println!(
        "paper: sharpness {s_paper:.3} vs blend {s_blur:.3}; PSNR {:.2} vs {:.2} dB",
        psnr(&fx.scene, &paper),
        psnr(&fx.scene, &blurred)
    );
    assert!(s_paper > 1.5 * s_blur, "paper {s_paper:.3} vs blend {s_blur:.3}");
    // It blends three photos per point, each moved by what its block match found.
    let moved = paper.displacement_px.iter().filter(|&&d| d > 1.0).count();
    assert!(moved > paper.len() / 4, "{moved} of {} points moved", paper.len());
}

#[test]
fn bad_correction_parameters_are_named() {
    let fx = fixture();
    for (params, name) in [
        (CorrectionParams { block_px: 8, ..mode(CorrectionMode::Consensus) }, "block_px"),
        (CorrectionParams { search_px: f64::NAN, ..mode(CorrectionMode::Paper) }, "search_px"),
        (CorrectionParams { max_photos: 1, ..mode(CorrectionMode::Consensus) }, "max_photos"),
        (CorrectionParams { max_anchors: 0, ..mode(CorrectionMode::Consensus) }, "max_anchors"),
    ] {
        let p = ProjectionParams { correction: params, ..Default::default() };
        let err = project_colors(&fx.scene.points, &fx.scene.normals, Some(&fx.scene.faces), &fx.disturbed[..2], &p)
            .unwrap_err();
        assert!(err.to_string().contains(name), "{err}");
    }
    assert!(CorrectionMode::parse("sharpen").unwrap_err().to_string().contains("sharpen"));
}
