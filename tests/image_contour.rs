//! Without masks, the photo's own edges across the projected occluding contours pin the common
//! motion of all photos (`correction::image_contour`). On a vase with repetitive bands (a suite
//! scene, cut to 12 photos of 640 × 480) photo-consistency alone lets the fields land a period off;
//! with the edges they land on the truth. Figures: PSNR of vertex colour against the true albedo
//! over the points seen; field error = the applied field against the true displacement (median
//! over the photos seeing 200 points or more of each photo's median), pixels.

use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::fusion::ColorField;
use photofuse::projection::Photo;
use photofuse::synthetic::suite::{SuiteScene, SuiteSpec, suite_scene};

fn colour(scene: &SuiteScene, photos: &[Photo], mode: CorrectionMode, silhouettes: bool) -> ColorField {
    colour_with(scene, photos, CorrectionParams { mode, silhouettes, ..Default::default() })
}
#[path = "support/suite_score.rs"]
mod suite_score;
use suite_score::{colour_with, field_median, psnr};

fn unmasked(photos: &[Photo]) -> Vec<Photo> {
    photos.iter().map(Photo::without_mask).collect()
}

#[test]
fn edges_pin_the_bands_without_masks_and_exact_cameras_keep_the_blend() {
    // Suite seed 7095224: a vase with repetitive bands, 3.6 px mean misregistration, distortion.
    let s = SuiteSpec::draw(7_095_224);
    let spec = SuiteSpec { photos: s.photos.min(12), width: 640, height: 480, ..s };
    let scene = suite_scene(&spec);
    let (exact_photos, given) = (unmasked(&scene.photos), unmasked(&scene.given_photos()));
    let exact = psnr(&scene, &colour(&scene, &exact_photos, CorrectionMode::Off, true));
    let exact_field = colour(&scene, &exact_photos, CorrectionMode::Consensus, true);
    let exact_corr = psnr(&scene, &exact_field);
    let blend = psnr(&scene, &colour(&scene, &given, CorrectionMode::Off, true));
    // Without silhouettes: photo-consistency alone, what the correction did without masks before.
    let plain = colour(&scene, &given, CorrectionMode::Consensus, false);
    let (plain_db, plain_px) = (psnr(&scene, &plain), field_median(&scene, &plain));
    let with = colour(&scene, &given, CorrectionMode::Consensus, true);
    let (with_db, with_px) = (psnr(&scene, &with), field_median(&scene, &with));
    let samples = with.correction.as_ref().unwrap().silhouette_samples;
    println!(
        "{}: exact {exact:.2}, blend {blend:.2}, matches only {plain_db:.2} dB ({plain_px:.2} px), \
         with the edges {with_db:.2} dB ({with_px:.2} px, {samples} samples), exact corrected {exact_corr:.2} dB",
        spec.describe()
    );
    assert!(samples > 12 * 100, "{samples} edge samples");
    // The edges fix the common motion: the fields land on the truth, the colours near the exact blend.
    assert!(with_px < 0.5 && with_px < 0.5 * plain_px, "field error {with_px:.2} px (matches only {plain_px:.2})");
    assert!(with_db > plain_db + 1.0 && with_db > blend + 2.0, "{with_db:.2} dB");
    assert!(exact - with_db < 2.0, "{with_db:.2} dB against the exact blend {exact:.2}");
    // Exact cameras: the edges agree with them, and the blend comes back.
    assert!((exact_corr - exact).abs() < 0.3, "exact cameras {exact_corr:.2} vs their blend {exact:.2} dB");
}
