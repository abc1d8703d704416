//! Colouring and scoring a scene of the correction suite (`synthetic::suite`), shared by the tests
//! that hold its figures: PSNR of vertex colour against the true albedo over the points seen, and
//! the fitted fields' error against the true displacement.
#![allow(dead_code)] // each test uses its own part of it

use photofuse::camera::Camera;
use photofuse::correction::CorrectionParams;
use photofuse::fusion::{ColorField, project_colors};
use photofuse::projection::{Photo, ProjectionParams};
use photofuse::synthetic::field_error::field_errors;
use photofuse::synthetic::suite::{SuiteScene, SuiteSpec};

/// The scene coloured from `photos` with 3 exposure rounds and the given correction.
pub fn colour_with(scene: &SuiteScene, photos: &[Photo], correction: CorrectionParams) -> ColorField {
    let params = ProjectionParams { exposure_iterations: 3, correction, ..Default::default() };
    project_colors(&scene.points, &scene.normals, Some(&scene.faces), photos, &params).expect("projection")
}

/// PSNR (dB) of the vertex colours against the true albedo over the points seen.
pub fn psnr(scene: &SuiteScene, f: &ColorField) -> f64 {
    albedo_psnr(f, &scene.albedo)
}

/// PSNR (dB) of a colour field against a true albedo (one per point) over the points some photo
/// sees; more than a third of the points must be seen. Any scene kind (suite or textured).
pub fn albedo_psnr(f: &ColorField, albedo: &[[f32; 3]]) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for ((c, a), &k) in f.colors.iter().zip(albedo).zip(&f.n_photos) {
        if k > 0 {
            sum += (0..3).map(|ch| ((c[ch] - a[ch]) as f64).powi(2)).sum::<f64>();
            n += 3;
        }
    }
    assert!(n > albedo.len(), "too few points seen");
    10.0 * (sum / n as f64).recip().log10()
}

/// Per photo seeing 200 points or more: (the fitted field's median error against the true
/// displacement, the true displacement's median), px.
pub fn photo_errors(scene: &SuiteScene, f: &ColorField) -> Vec<(f64, f64)> {
    photo_errors_with(scene, f, &scene.given)
}

/// [`photo_errors`] for a colouring from `photos` (their cameras as given to the correction,
/// e.g. the exact ones, where the true displacement is zero).
pub fn photo_errors_against(scene: &SuiteScene, f: &ColorField, photos: &[Photo]) -> Vec<(f64, f64)> {
    let given: Vec<Camera> = photos.iter().map(|p| p.camera.clone()).collect();
    photo_errors_with(scene, f, &given)
}

fn photo_errors_with(scene: &SuiteScene, f: &ColorField, given: &[Camera]) -> Vec<(f64, f64)> {
    let exact: Vec<Camera> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let photos = &f.correction.as_ref().expect("a correction summary").photos;
    let tol = 0.0075 * photofuse::cloud::bounds_of(&scene.points).unwrap().diagonal();
    let e = field_errors((&scene.points, &scene.faces), &exact, given, &scene.warps, photos, tol, 2);
    e.iter().filter(|f| f.points >= 200).map(|f| (f.median_px, f.truth_median_px)).collect()
}

/// The median (upper middle) of `v`.
pub fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_unstable_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The median over photos (seeing 200 points or more) of each photo's median field error, px.
pub fn field_median(scene: &SuiteScene, f: &ColorField) -> f64 {
    median(&photo_errors(scene, f).iter().map(|e| e.0).collect::<Vec<_>>())
}

/// The suite's scene of `seed`, at most 12 photos of at most 640 × 480 so that it runs in
/// seconds (body, texture, scan, error mix and level, casts, distortion as the suite draws them).
pub fn small(seed: u64) -> SuiteSpec {
    let s = SuiteSpec::draw(seed);
    let (width, height) = if s.width > s.height { (640, 480) } else { (480, 640) };
    SuiteSpec { photos: s.photos.min(12), width, height, ..s }
}
