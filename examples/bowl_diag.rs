//! What each cue gives on one scene of the correction suite with its EXACT cameras, where every
//! measured offset should be zero: per photo, the silhouette samples from the mask and from the
//! image's own edges (offsets: 5th percentile / median / 95th, and how many are over 1 px, by
//! the outline normal's direction), then the correction with masks, without, and without
//! silhouettes (matches alone), with each photo's applied field (median / 95th percentile px)
//! and verdicts.
//!
//! `cargo run --release --all-features --example bowl_diag -- SEED [LABEL]` (LABEL: `masks`,
//! `no masks` or `no masks, no silhouettes` to run only that correction).
use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::fusion::project_colors;
use photofuse::projection::{DepthBuffer, Photo, ProjectionParams};
use photofuse::synthetic::field_error::field_errors;
use photofuse::synthetic::suite::{SuiteSpec, suite_scene};

fn stats(s: &[photofuse::correction::SilhouetteSample]) -> String {
    if s.is_empty() {
        return "none".into();
    }
    let mut o: Vec<f64> = s.iter().map(|s| s.offset as f64).collect();
    o.sort_unstable_by(f64::total_cmp);
    let bad = s.iter().filter(|s| s.offset.abs() > 1.0).count();
    let (mut up, mut down, mut side) = (0, 0, 0);
    for x in s.iter().filter(|s| s.offset.abs() > 1.0) {
        if x.normal[1] < -0.5 {
            up += 1
        } else if x.normal[1] > 0.5 {
            down += 1
        } else {
            side += 1
        }
    }
    let mean: f64 = o.iter().sum::<f64>() / o.len() as f64;
    format!(
        "n {:4} off p5/med/p95 {:+.2}/{:+.2}/{:+.2} mean {:+.2} |off|>1: {} (up {} down {} side {})",
        o.len(),
        o[o.len() / 20],
        o[o.len() / 2],
        o[o.len() * 19 / 20],
        mean,
        bad,
        up,
        down,
        side
    )
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seed: u64 = args[0].parse().unwrap();
    let scene = suite_scene(&SuiteSpec::draw(seed));
    println!("{}", scene.spec.describe());
    let edges = photofuse::projection::mesh::boundary_edges(&scene.faces);
    let cp = CorrectionParams::default();
    for (k, p) in scene.photos.iter().enumerate() {
        let cam = &p.camera;
        let diag = (cam.width as f64).hypot(cam.height as f64);
        let sizes = cp.sizes(diag);
        let depth = DepthBuffer::rasterise_mesh(cam, &scene.points, &scene.faces);
        let band = (!edges.is_empty())
            .then(|| photofuse::correction::silhouette::open_border_band(cam, &scene.points, &edges, 4.0));
        let m = photofuse::correction::silhouette::silhouette_samples(
            &depth,
            p.image.mask.as_ref().unwrap(),
            sizes.search_px + 2.0,
            4000,
            band.as_deref(),
        );
        let c = photofuse::correction::image_contour::contour_samples(
            &depth,
            &p.image,
            sizes.search_px + 2.0,
            4000,
            band.as_deref(),
        );
        println!("photo {k:2} mask : {}", stats(&m.samples));
        println!("photo {k:2} image: {} (inconsistent {})", stats(&c.samples), c.inconsistent);
    }
    let exact: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let unmasked: Vec<Photo> = scene.photos.iter().map(Photo::without_mask).collect();
    let only: Vec<&str> = args[1..].iter().map(|s| s.as_str()).collect();
    for (label, photos, sil) in
        [("masks", &scene.photos, true), ("no masks", &unmasked, true), ("no masks, no silhouettes", &unmasked, false)]
    {
        if !only.is_empty() && !only.contains(&label) {
            continue;
        }
        let params = ProjectionParams {
            exposure_iterations: 3,
            correction: CorrectionParams { mode: CorrectionMode::Consensus, silhouettes: sil, ..Default::default() },
            ..Default::default()
        };
        let f = project_colors(&scene.points, &scene.normals, Some(&scene.faces), photos, &params).unwrap();
        let (mut sum, mut n) = (0.0f64, 0usize);
        for ((c, a), &kk) in f.colors.iter().zip(&scene.albedo).zip(&f.n_photos) {
            if kk > 0 {
                sum += (0..3).map(|ch| ((c[ch] - a[ch]) as f64).powi(2)).sum::<f64>();
                n += 3;
            }
        }
        println!("exact cameras, {label}: {:.2} dB", 10.0 * (sum / n as f64).recip().log10());
        let ph = &f.correction.as_ref().unwrap().photos;
        let tol = 0.0075 * photofuse::cloud::bounds_of(&scene.points).unwrap().diagonal();
        let e = field_errors((&scene.points, &scene.faces), &exact, &exact, &scene.warps, ph, tol, 2);
        for (k, (fe, p)) in e.iter().zip(ph).enumerate() {
            println!(
                "  {label} photo {k:2}: applied {:.2} / {:.2} px field {} local {} matches {} silhouette {}",
                fe.median_px, fe.p95_px, p.accepted, p.local_accepted, p.matches, p.silhouette_used
            );
        }
    }
}
