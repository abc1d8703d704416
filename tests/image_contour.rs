//! Without masks, the photo's own edges across the projected occluding contours pin the common
//! motion of all photos (`correction::image_contour`). On a vase with repetitive bands (a suite
//! scene, cut to 12 photos of 640 × 480) photo-consistency alone lets the fields land a period off;
//! with the edges they land on the truth. Figures: PSNR of vertex colour against the true albedo
//! over the points seen; field error = the applied field against the true displacement (median
//! over the photos seeing 200 points or more of each photo's median), pixels.

use photofuse::camera::Camera;
use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::fusion::{ColorField, project_colors};
use photofuse::projection::{Photo, ProjectionParams};
use photofuse::synthetic::field_error::field_errors;
use photofuse::synthetic::suite::{SuiteScene, SuiteSpec, suite_scene};

fn colour(scene: &SuiteScene, photos: &[Photo], mode: CorrectionMode, silhouettes: bool) -> ColorField {
    let params = ProjectionParams {
        exposure_iterations: 3,
        correction: CorrectionParams { mode, silhouettes, ..Default::default() },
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

fn field_median(scene: &SuiteScene, f: &ColorField) -> f64 {
    let exact: Vec<Camera> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let photos = &f.correction.as_ref().expect("a correction summary").photos;
    let tol = 0.0075 * photofuse::cloud::bounds_of(&scene.points).unwrap().diagonal();
    let e = field_errors((&scene.points, &scene.faces), &exact, &scene.given, &scene.warps, photos, tol, 2);
    let mut m: Vec<f64> = e.iter().filter(|f| f.points >= 200).map(|f| f.median_px).collect();
    m.sort_unstable_by(f64::total_cmp);
    m[m.len() / 2]
}

fn unmasked(photos: &[Photo]) -> Vec<Photo> {
    photos
        .iter()
        .map(|p| {
            let mut q = p.clone();
            q.image.mask = None;
            q
        })
        .collect()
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
