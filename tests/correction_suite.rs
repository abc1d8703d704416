//! A subset of the correction suite (`examples/correction_suite.rs`, `synthetic::suite`): random
//! scenes nobody tuned to, with their figures held as bounds a little wider than measured, so
//! that a regression fails. The whole suite (24 scenes) is the benchmark and runs by hand; these
//! are four of its scenes cut to 12 photos of 640 × 480 (the
//! benchmark's figures are for the scenes whole). Figures are PSNR of vertex colour against the true
//! albedo over the points seen, with masks; field errors are the fitted fields' against the true
//! displacement (each photo's median over its points, then the median over the photos).

use photofuse::camera::Camera;
use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::fusion::{ColorField, project_colors};
use photofuse::projection::{Photo, ProjectionParams};
use photofuse::synthetic::field_error::field_errors;
use photofuse::synthetic::suite::{SuiteScene, SuiteSpec, suite_scene};

fn colour(scene: &SuiteScene, photos: &[Photo], mode: CorrectionMode) -> ColorField {
    let params = ProjectionParams {
        exposure_iterations: 3,
        correction: CorrectionParams { mode, ..Default::default() },
        ..Default::default()
    };
    project_colors(&scene.points, &scene.normals, Some(&scene.faces), photos, &params).expect("projection")
}

fn psnr(scene: &SuiteScene, f: &ColorField) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for ((c, a), &k) in f.colors.iter().zip(&scene.albedo).zip(&f.n_photos) {
        if k > 0 {
            sum += (0..3).map(|ch| ((c[ch] - a[ch]) as f64).powi(2)).sum::<f64>();
            n += 3;
        }
    }
    assert!(n > scene.points.len(), "too few points seen");
    10.0 * (sum / n as f64).recip().log10()
}

/// The median over photos (seeing 200 points or more) of each photo's median field error, px.
fn field_median(scene: &SuiteScene, f: &ColorField) -> f64 {
    let exact: Vec<Camera> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let photos = &f.correction.as_ref().expect("a correction summary").photos;
    let tol = 0.0075 * photofuse::cloud::bounds_of(&scene.points).unwrap().diagonal();
    let e = field_errors((&scene.points, &scene.faces), &exact, &scene.given, &scene.warps, photos, tol, 2);
    let mut m: Vec<f64> = e.iter().filter(|f| f.points >= 200).map(|f| f.median_px).collect();
    m.sort_unstable_by(f64::total_cmp);
    m[m.len() / 2]
}

/// Per photo seeing 200 points or more: (the fitted field's median error, the true displacement's
/// median), px.
fn photo_errors(scene: &SuiteScene, f: &ColorField) -> Vec<(f64, f64)> {
    let exact: Vec<Camera> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let photos = &f.correction.as_ref().expect("a correction summary").photos;
    let tol = 0.0075 * photofuse::cloud::bounds_of(&scene.points).unwrap().diagonal();
    let e = field_errors((&scene.points, &scene.faces), &exact, &scene.given, &scene.warps, photos, tol, 2);
    e.iter().filter(|f| f.points >= 200).map(|f| (f.median_px, f.truth_median_px)).collect()
}

/// One scene of the suite and the figures it must reach: the largest gap to the exact-camera
/// blend (dB) and the largest field error median (px), each measured plus a margin.
struct Case {
    seed: u64,
    max_gap_db: f64,
    max_field_px: f64,
}

/// The suite's scene of `seed`, at most 12 photos of at most 640 × 480 so that it runs in
/// seconds (body, texture, scan, error mix and level, casts, distortion as the suite draws them).
fn small(seed: u64) -> SuiteSpec {
    let s = SuiteSpec::draw(seed);
    let (width, height) = if s.width > s.height { (640, 480) } else { (480, 640) };
    SuiteSpec { photos: s.photos.min(12), width, height, ..s }
}

fn check(case: &Case) {
    let scene = suite_scene(&small(case.seed));
    let given = scene.given_photos();
    let exact = psnr(&scene, &colour(&scene, &scene.photos, CorrectionMode::Off));
    let exact_corr = psnr(&scene, &colour(&scene, &scene.photos, CorrectionMode::Consensus));
    let blend = psnr(&scene, &colour(&scene, &given, CorrectionMode::Off));
    let c = colour(&scene, &given, CorrectionMode::Consensus);
    let corr = psnr(&scene, &c);
    let field = field_median(&scene, &c);
    let name = format!("seed {} ({})", case.seed, scene.spec.describe());
    println!(
        "{name}: exact {exact:.2}, blend {blend:.2}, corrected {corr:.2}, exact corrected {exact_corr:.2} dB, \
         field error median {field:.2} px"
    );
    // Exact cameras: the correction gives the blend back.
    assert!((exact_corr - exact).abs() < 0.3, "{name}: exact cameras {exact_corr:.2} vs blend {exact:.2} dB");
    assert!(corr > blend, "{name}: corrected {corr:.2} below the blend {blend:.2} dB");
    assert!(exact - corr < case.max_gap_db, "{name}: corrected {corr:.2} vs exact blend {exact:.2} dB");
    assert!(field < case.max_field_px, "{name}: field error median {field:.2} px");
}

// Measured (see `BENCHMARKS.md`, correction suite); bounds are those figures plus a margin.
#[test]
fn near_symmetric_body_with_sparse_marks() {
    // measured 2.02 dB, 0.34 px
    check(&Case { seed: 4349209, max_gap_db: 2.3, max_field_px: 0.45 });
}

#[test]
fn asymmetric_open_scan_with_large_flat_areas() {
    // measured 0.59 dB, 0.72 px
    check(&Case { seed: 11955665, max_gap_db: 0.9, max_field_px: 0.85 });
}

#[test]
fn asymmetric_open_scan_with_cells_and_small_errors() {
    // measured 0.36 dB, 0.15 px
    check(&Case { seed: 13092804, max_gap_db: 0.65, max_field_px: 0.25 });
}

#[test]
fn relief_panel_with_cells() {
    // measured 6.73 dB, 1.29 px: the relief's gauge is not found, see BENCHMARKS.md
    check(&Case { seed: 334876, max_gap_db: 7.0, max_field_px: 1.45 });
}

/// A bowl seen from above: its outline fixes the field across the rim's long sides, a handful of
/// matches (Bands, fine grooves) the rest. The silhouettes must not outvote the matches: the
/// corrected colours are not below the blend, no field ends further from the truth than no field
/// by more than half a pixel, and the median photo's field error is below its true displacement.
#[test]
fn bowl_with_few_matches_is_not_below_the_blend() {
    let scene = suite_scene(&small(11465454));
    let given = scene.given_photos();
    let exact = psnr(&scene, &colour(&scene, &scene.photos, CorrectionMode::Off));
    let exact_corr = psnr(&scene, &colour(&scene, &scene.photos, CorrectionMode::Consensus));
    let blend = psnr(&scene, &colour(&scene, &given, CorrectionMode::Off));
    let c = colour(&scene, &given, CorrectionMode::Consensus);
    let corr = psnr(&scene, &c);
    let errors = photo_errors(&scene, &c);
    let name = format!("seed 11465454 ({})", scene.spec.describe());
    println!("{name}: exact {exact:.2}, blend {blend:.2}, corrected {corr:.2}, exact corrected {exact_corr:.2} dB");
    for (k, (e, t)) in errors.iter().enumerate() {
        println!("  photo {k}: field error {e:.2} px, truth {t:.2} px");
    }
    assert!((exact_corr - exact).abs() < 0.3, "{name}: exact cameras {exact_corr:.2} vs blend {exact:.2} dB");
    assert!(corr >= blend, "{name}: corrected {corr:.2} below the blend {blend:.2} dB");
    let mut fitted: Vec<f64> = errors.iter().map(|e| e.0).collect();
    let mut truth: Vec<f64> = errors.iter().map(|e| e.1).collect();
    fitted.sort_unstable_by(f64::total_cmp);
    truth.sort_unstable_by(f64::total_cmp);
    assert!(fitted[fitted.len() / 2] < truth[truth.len() / 2], "{name}: fields {fitted:?} against truth {truth:?}");
    for (k, (e, t)) in errors.iter().enumerate() {
        assert!(*e < t + 0.5, "{name}: photo {k}'s field is {e:.2} px off where no field is {t:.2} px off");
    }
}
