//! A subset of the correction suite (`examples/correction_suite.rs`, `synthetic::suite`): random
//! scenes nobody tuned to, with their figures held as bounds a little wider than measured, so
//! that a regression fails. The whole suite (24 scenes) is the benchmark and runs by hand; these
//! are four of its scenes cut to 12 photos of 640 × 480 (the
//! benchmark's figures are for the scenes whole). Figures are PSNR of vertex colour against the true
//! albedo over the points seen, with masks; field errors are the fitted fields' against the true
//! displacement (each photo's median over its points, then the median over the photos).

use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::fusion::ColorField;
use photofuse::projection::Photo;
use photofuse::synthetic::suite::{SuiteScene, SuiteSpec, suite_scene};

fn colour(scene: &SuiteScene, photos: &[Photo], mode: CorrectionMode) -> ColorField {
    colour_with(scene, photos, CorrectionParams { mode, ..Default::default() })
}
#[path = "support/suite_score.rs"]
mod suite_score;
use suite_score::{colour_with, field_median, photo_errors, psnr, small};

/// One scene of the suite and the figures it must reach: the largest gap to the exact-camera
/// blend (dB) and the largest field error median (px), each measured plus a margin.
struct Case {
    seed: u64,
    max_gap_db: f64,
    max_field_px: f64,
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

/// A photo off by more than the search limit keeps all its silhouette samples, not the subset
/// whose offset happens to lie within it (as photo 28 of the suite's box 16664324, 21.9 px off
/// with 2 matches, did: its field stayed 11.5 px from the truth). The near-symmetric body with
/// sparse marks (seed 4349209) cut to 12 photos of 640 x 480, photo 5's given principal point
/// moved by a further (18, -12) px: it is 23 px off, beyond the 16 px search and the
/// silhouettes' first reach (16 + 2 px). It keeps about as many samples as the other photos
/// (measured 1 059 against 1 111-1 140; looked for only within the first reach: 584), widens
/// its search and its field ends within a fifth of its error (0.68 px; before: 0.99 px).
#[test]
fn a_photo_off_beyond_the_search_keeps_all_its_silhouette_samples() {
    let mut scene = suite_scene(&small(4349209));
    let far = 5;
    scene.given[far].intrinsics.cx += 18.0;
    scene.given[far].intrinsics.cy -= 12.0;
    let c = colour(&scene, &scene.given_photos(), CorrectionMode::Consensus);
    let limit =
        CorrectionParams { mode: CorrectionMode::Consensus, ..Default::default() }.sizes(640f64.hypot(480.0)).search_px;
    let errors = photo_errors(&scene, &c);
    let photos = &c.correction.as_ref().expect("a correction summary").photos;
    for (k, (e, p)) in errors.iter().zip(photos).enumerate() {
        println!(
            "photo {k}: field error {:.2} px, truth {:.2} px, search {} px, {} matches, {} silhouette samples",
            e.0, e.1, p.search_px, p.matches, p.silhouette_used
        );
    }
    assert_eq!(errors.len(), 12, "every photo sees 200 points or more");
    let (error, truth) = errors[far];
    assert!(truth > limit + 2.0, "photo {far} is {truth:.2} px off, within the first reach of {limit} + 2 px");
    assert!(error < 0.2 * truth, "photo {far}, {truth:.2} px off, keeps a field {error:.2} px from the truth");
    assert!(photos[far].search_px > limit, "photo {far} did not widen its search ({} px)", photos[far].search_px);
    let mut others: Vec<usize> =
        photos.iter().enumerate().filter(|(k, _)| *k != far).map(|(_, p)| p.silhouette_used).collect();
    others.sort_unstable();
    let typical = others[others.len() / 2];
    let used = photos[far].silhouette_used;
    assert!(10 * used >= 9 * typical, "photo {far} kept {used} silhouette samples, the typical photo {typical}");
}

/// The bowl of seed 11465454 (closed, repetitive bands that the coarse pass finds ambiguous,
/// so that the only distinct texture left there is the outline), cut to 12 photos of 640 x 480:
/// with the exact cameras and no masks the correction gives the blend back (measured: 18.07
/// against 18.07 dB, every field 0.00 px). Coarse blocks across the contour compared whole match
/// the occluding contour, which lies on a different curve of the surface in each view, and pulled
/// the fields a period of the bands away (the whole scene: 17.67 dB against a blend of 18.62);
/// now they are compared on the scan's pixels only.
#[test]
fn bowl_without_masks_with_exact_cameras_keeps_the_blend() {
    // The suite's bowl at full size (15 photos of 720 x 540): cut to 12 of 640 x 480 it kept the
    // blend before the contour rule too; at full size the base (e82dc53) gave 17.67 against 18.62.
    let scene = suite_scene(&SuiteSpec::draw(11465454));
    let unmasked: Vec<Photo> = scene.photos.iter().map(Photo::without_mask).collect();
    let exact = psnr(&scene, &colour(&scene, &unmasked, CorrectionMode::Off));
    let c = colour(&scene, &unmasked, CorrectionMode::Consensus);
    let exact_corr = psnr(&scene, &c);
    // With exact cameras the true displacement is zero: the field error is what was applied.
    let applied: Vec<f64> = suite_score::photo_errors_against(&scene, &c, &scene.photos).iter().map(|e| e.0).collect();
    let worst = applied.iter().copied().fold(0.0, f64::max);
    println!(
        "exact cameras, no masks: blend {exact:.2}, corrected {exact_corr:.2} dB; applied field medians {applied:.2?} px"
    );
    assert!((exact_corr - exact).abs() < 0.3, "exact cameras {exact_corr:.2} vs blend {exact:.2} dB");
    assert!(worst < 0.5, "a field of {worst:.2} px applied with exact cameras");
}
