//! Colour projection on a synthetic vase with a known albedo, photographed by known cameras.
//!
//! The vase is a solid of revolution (a wide body, a narrow neck, a flared lip) meshed as a
//! 256 × 196 grid (50 176 vertices). Its albedo is a 4-colour checker in (θ, z). Photos are
//! rendered in the test: the mesh is rasterised at 2× resolution, each pixel's surface point is
//! recovered by unprojection and coloured by the albedo function directly, then box-filtered to
//! 640 × 480, scaled by a per-photo exposure gain in [0.8, 1.2] and given Gaussian noise.

use std::time::Instant;

use nalgebra::Vector3;
use photofuse::camera::{Camera, Distortion, Intrinsics, Pose};
use photofuse::fusion::{ColorField, project_colors};
use photofuse::projection::mesh::vertex_normals;
use photofuse::projection::visibility::DepthBuffer;
use photofuse::projection::weights::{angle_weight, border_weight, depth_edges, distance_transform, ramp};
use photofuse::projection::{Photo, PhotoImage, PhotoMaps, ProjectionParams, ProjectionWarning};
use photofuse::synthetic::Rng;

const N_THETA: usize = 256;
const N_Z: usize = 196;
const HEIGHT: f64 = 2.0;
const W: u32 = 640;
const H: u32 = 480;
const F: f64 = 600.0;

fn radius(z: f64) -> f64 {
    0.3 + 0.5 * (-((z - 0.6) / 0.45).powi(2)).exp() + 0.3 * (-((z - HEIGHT) / 0.25).powi(2)).exp()
}

const PALETTE: [[f32; 3]; 4] = [[0.8, 0.2, 0.2], [0.2, 0.7, 0.3], [0.2, 0.3, 0.8], [0.9, 0.8, 0.3]];

fn albedo(p: [f64; 3]) -> [f32; 3] {
    let theta = p[1].atan2(p[0]).rem_euclid(std::f64::consts::TAU);
    let s = (theta / std::f64::consts::TAU * 12.0).floor() as i64;
    let b = (p[2] / HEIGHT * 8.0).floor() as i64;
    PALETTE[(s.rem_euclid(2) + 2 * b.rem_euclid(2)) as usize]
}

struct Vase {
    points: Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
    normals: Vec<[f32; 3]>,
}

fn vase() -> Vase {
    let mut points = Vec::with_capacity(N_THETA * N_Z);
    for j in 0..N_Z {
        let z = HEIGHT * j as f64 / (N_Z - 1) as f64;
        let r = radius(z);
        for i in 0..N_THETA {
            // Half-cell offset keeps vertices off the checker's sector boundaries.
            let t = std::f64::consts::TAU * (i as f64 + 0.5) / N_THETA as f64;
            points.push([r * t.cos(), r * t.sin(), z]);
        }
    }
    let id = |i: usize, j: usize| (j * N_THETA + i % N_THETA) as u32;
    let mut faces = Vec::new();
    for j in 0..N_Z - 1 {
        for i in 0..N_THETA {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i, j + 1), id(i + 1, j + 1));
            faces.push([a, b, c]);
            faces.push([b, d, c]);
        }
    }
    let normals = vertex_normals(&points, &faces);
    Vase { points, faces, normals }
}

fn camera(name: &str, centre: [f64; 3], target: [f64; 3], scale: u32) -> Camera {
    let (w, h) = (W * scale, H * scale);
    Camera::new(
        name,
        w,
        h,
        Intrinsics::centred(F * scale as f64, w, h),
        Distortion::None,
        Pose::look_at(centre, target, [0.0, 0.0, 1.0]),
    )
    .unwrap()
}

/// Renders the vase as `camera` sees it: albedo × gain + noise, background grey.
fn render(v: &Vase, centre: [f64; 3], target: [f64; 3], name: &str, gain: f32, rng: &mut Rng) -> Photo {
    let big = camera(name, centre, target, 2);
    let depth = DepthBuffer::rasterise_mesh(&big, &v.points, &v.faces);
    let mut img = PhotoImage::new(W, H);
    for row in 0..H {
        for col in 0..W {
            let mut sum = [0.0f32; 3];
            for (dc, dr) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let (c2, r2) = (2 * col + dc, 2 * row + dr);
                let d = depth.at(c2, r2);
                let rgb = if d.is_finite() {
                    let p = big.unproject([c2 as f64 + 0.5, r2 as f64 + 0.5], d as f64);
                    albedo(p)
                } else {
                    [0.5; 3]
                };
                for k in 0..3 {
                    sum[k] += rgb[k] / 4.0;
                }
            }
            let px = sum.map(|s| (s * gain + 0.01 * rng.normal() as f32).clamp(0.0, 1.0));
            img.set(col, row, px);
        }
    }
    Photo::new(camera(name, centre, target, 1), img).unwrap()
}

fn ring_views(v: &Vase, rng: &mut Rng) -> (Vec<Photo>, Vec<f32>) {
    let mut photos = Vec::new();
    let mut gains = Vec::new();
    let target = [0.0, 0.0, 1.0];
    for k in 0..8 {
        let az = (k as f64 * 45.0 + 10.0).to_radians();
        let el = if k % 2 == 0 { 35f64 } else { -15f64 }.to_radians();
        let d = 4.5;
        let c = [d * el.cos() * az.cos(), d * el.cos() * az.sin(), 1.0 + d * el.sin()];
        let gain = rng.range(0.8, 1.2) as f32;
        photos.push(render(v, c, target, &format!("view{k}.png"), gain, rng));
        gains.push(gain);
    }
    (photos, gains)
}

/// Distance (world units, along the surface) from `p` to the nearest checker edge.
fn edge_distance(p: [f64; 3]) -> f64 {
    let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
    let theta = p[1].atan2(p[0]).rem_euclid(std::f64::consts::TAU);
    let sector = std::f64::consts::TAU / 12.0;
    let ds = (theta / sector - (theta / sector).round()).abs() * sector * r;
    let band = HEIGHT / 8.0;
    let dz = (p[2] / band - (p[2] / band).round()).abs() * band;
    ds.min(dz)
}

/// PSNR (dB, peak 1) against the albedo after the least-squares global gain, over the coloured
/// points at least `margin` from a checker edge (0: all coloured points); also the coverage and
/// the gain.
fn psnr_after_gain(v: &Vase, field: &ColorField, margin: f64) -> (f64, f64, f64) {
    let use_point = |i: usize| field.n_photos[i] > 0 && (margin == 0.0 || edge_distance(v.points[i]) > margin);
    let (mut ca, mut cc) = (0.0, 0.0);
    for (i, c) in field.colors.iter().enumerate() {
        if use_point(i) {
            let a = albedo(v.points[i]);
            for k in 0..3 {
                ca += c[k] as f64 * a[k] as f64;
                cc += c[k] as f64 * c[k] as f64;
            }
        }
    }
    let s = ca / cc;
    let (mut se, mut n) = (0.0, 0usize);
    for (i, c) in field.colors.iter().enumerate() {
        if use_point(i) {
            let a = albedo(v.points[i]);
            for k in 0..3 {
                se += (s * c[k] as f64 - a[k] as f64).powi(2);
            }
            n += 3;
        }
    }
    let mse = se / n as f64;
    (10.0 * (1.0 / mse).log10(), field.coloured() as f64 / field.len() as f64, s)
}

/// Photo pixels are ~0.0075 world units at the object, so points within 0.02 of a checker edge
/// see a pixel footprint straddling two colours; "interior" PSNR leaves them out.
const INTERIOR: f64 = 0.02;

fn blend_case(faces: bool, seed: u64) -> Vec<(f64, f64)> {
    let v = vase();
    assert_eq!(v.points.len(), 50_176);
    let mut rng = Rng::new(seed);
    let (photos, gains) = ring_views(&v, &mut rng);
    let faces = faces.then_some(&v.faces[..]);
    let mut out = Vec::new();
    for rounds in [0, 5] {
        let params = ProjectionParams { exposure_iterations: rounds, ..Default::default() };
        let t = Instant::now();
        let field = project_colors(&v.points, &v.normals, faces, &photos, &params).unwrap();
        let secs = t.elapsed().as_secs_f64();
        let (psnr, coverage, s) = psnr_after_gain(&v, &field, 0.0);
        let (interior, _, _) = psnr_after_gain(&v, &field, INTERIOR);
        eprintln!(
            "{} {} points, 8 photos 640x480, exposure rounds {rounds}: {secs:.3} s; PSNR {psnr:.2} dB (interior \
             {interior:.2} dB), coverage {:.1} %, gain fit {s:.3}; true gains {gains:?}, estimated {:?}",
            if faces.is_some() { "mesh" } else { "cloud" },
            v.points.len(),
            100.0 * coverage,
            field.photo_gains
        );
        assert!(field.warnings.is_empty(), "{:?}", field.warnings);
        for (i, &n) in field.n_photos.iter().enumerate() {
            assert_eq!(n == 0, field.weight_sum[i] == 0.0);
            if n == 0 {
                assert_eq!(field.colors[i], [0.0; 3]);
            }
        }
        if rounds > 0 {
            // The estimated gains undo the true ones up to a common factor.
            let ratio: Vec<f64> = gains.iter().zip(&field.photo_gains).map(|(&g, &e)| (g * e) as f64).collect();
            let mean = ratio.iter().sum::<f64>() / ratio.len() as f64;
            for r in &ratio {
                assert!((r / mean - 1.0).abs() < 0.03, "gain ratios {ratio:?}");
            }
        }
        out.push((psnr, interior));
        assert!(coverage > 0.95, "coverage {coverage}");
    }
    out
}

#[test]
fn vase_mesh_blend_matches_albedo() {
    let r = blend_case(true, 7);
    // Measured (seed 7): without exposure compensation 23.67 dB (interior 26.02 dB); with 5
    // rounds 27.14 dB (interior 39.32 dB). With all gains 1 and no compensation: 27.4 dB. What
    // remains is the checker's edges seen through pixels of 0.0075 units.
    assert!(r[0].0 > 22.5 && r[0].1 > 25.0 && r[1].0 > 26.0 && r[1].1 > 37.0, "{r:?}");
}

#[test]
fn vase_cloud_blend_matches_albedo() {
    let r = blend_case(false, 8);
    // Measured (seed 8, oriented splats): without compensation 23.12 dB (interior 25.41 dB); with
    // 5 rounds 26.72 dB (interior 40.41 dB).
    assert!(r[0].0 > 22.0 && r[0].1 > 24.5 && r[1].0 > 25.5 && r[1].1 > 37.0, "{r:?}");
}

#[test]
fn result_does_not_depend_on_thread_count() {
    let v = vase();
    let mut rng = Rng::new(9);
    let (photos, _) = ring_views(&v, &mut rng);
    let params = ProjectionParams { best_k: 3, exposure_iterations: 2, ..Default::default() };
    let run = |threads: usize, faces: Option<&[[u32; 3]]>| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| project_colors(&v.points, &v.normals, faces, &photos[..5], &params).unwrap())
    };
    assert_eq!(run(1, Some(&v.faces)), run(7, Some(&v.faces)));
    assert_eq!(run(1, None), run(3, None));
}

/// True when the segment from `p` towards `c` passes through the solid at least `margin` deep
/// (in radius) before leaving the vase's height range; `None` when it only grazes it.
fn occluded_analytic(p: [f64; 3], c: [f64; 3], margin: f64) -> Option<bool> {
    let (p, c) = (Vector3::from(p), Vector3::from(c));
    let len = (c - p).norm();
    let dir = (c - p) / len;
    let mut deepest: f64 = 0.0;
    let mut t = 0.01;
    while t < len {
        let q = p + dir * t;
        if (0.0..=HEIGHT).contains(&q.z) {
            let f = (q.x * q.x + q.y * q.y).sqrt() - radius(q.z);
            deepest = deepest.min(f);
        }
        t += 0.002;
    }
    if deepest < -margin {
        Some(true)
    } else if deepest < 0.0 {
        None
    } else {
        Some(false)
    }
}

fn occlusion_case(faces: bool) {
    let v = vase();
    let mut rng = Rng::new(11);
    let centre = [1.6, 0.0, 6.0];
    let target = [0.0, 0.0, 1.2];
    let photo = render(&v, centre, target, "above.png", 1.0, &mut rng);
    let cam = photo.camera.clone();
    let params = ProjectionParams::default();
    let faces = faces.then_some(&v.faces[..]);
    let field = project_colors(&v.points, &v.normals, faces, std::slice::from_ref(&photo), &params).unwrap();
    let (mut hidden, mut clear, mut clear_coloured) = (0, 0, 0);
    for (i, p) in v.points.iter().enumerate() {
        let Some(uv) = cam.project(*p) else { continue };
        if !(uv[0] > 20.0 && uv[1] > 20.0 && uv[0] < W as f64 - 20.0 && uv[1] < H as f64 - 20.0) {
            continue;
        }
        let facing = angle_weight(v.normals[i], *p, centre, 1.0, false);
        if facing < 0.2 {
            continue;
        }
        match occluded_analytic(*p, centre, 0.03) {
            Some(true) => {
                hidden += 1;
                assert_eq!(field.n_photos[i], 0, "point {i} {p:?} is hidden but took colour {:?}", field.colors[i]);
            }
            Some(false) if facing > 0.4 => {
                clear += 1;
                clear_coloured += (field.n_photos[i] == 1) as usize;
            }
            _ => {}
        }
    }
    eprintln!(
        "occlusion (faces: {}): {hidden} hidden front-facing points, {clear_coloured}/{clear} clear ones coloured",
        faces.is_some()
    );
    assert!(hidden > 500, "only {hidden} hidden points: the case does not test occlusion");
    assert!(clear_coloured as f64 > 0.9 * clear as f64, "{clear_coloured}/{clear}");
}

#[test]
fn lip_hides_neck_mesh() {
    occlusion_case(true);
}

#[test]
fn lip_hides_neck_cloud() {
    occlusion_case(false);
}

#[test]
fn photo_that_sees_nothing_is_named() {
    let v = vase();
    let away = Photo::new(camera("away.png", [0.0, 0.0, 10.0], [0.0, 0.0, 20.0], 1), PhotoImage::new(W, H)).unwrap();
    let field = project_colors(&v.points, &v.normals, Some(&v.faces), &[away], &ProjectionParams::default()).unwrap();
    assert_eq!(field.coloured(), 0);
    assert_eq!(field.warnings, vec![ProjectionWarning::PhotoSeesNoPoint { photo: 0, name: "away.png".into() }]);
    assert!(field.warnings[0].to_string().contains("away.png"));
}

#[test]
fn size_mismatch_and_bad_params_are_named() {
    let cam = camera("a.png", [0.0, -5.0, 1.0], [0.0, 0.0, 1.0], 1);
    let e = Photo::new(cam.clone(), PhotoImage::new(W, H + 1)).unwrap_err().to_string();
    assert!(e.contains("640x481") && e.contains("640x480") && e.contains("a.png"), "{e}");
    let mut img = PhotoImage::new(W, H);
    img.mask = Some(vec![255; 10]);
    assert!(Photo::new(cam, img).unwrap_err().to_string().contains("mask"));
    let p = ProjectionParams { depth_tolerance: -1.0, ..Default::default() };
    assert!(p.validate().unwrap_err().to_string().contains("depth_tolerance"));
    let p = ProjectionParams { border_ramp: f64::NAN, ..Default::default() };
    assert!(p.validate().unwrap_err().to_string().contains("border_ramp"));
}

#[test]
fn angle_weight_rejects_back_faces() {
    let c = [0.0, 0.0, 10.0];
    assert_eq!(angle_weight([0.0, 0.0, 1.0], [0.0; 3], c, 1.0, false), 1.0);
    assert_eq!(angle_weight([0.0, 0.0, -1.0], [0.0; 3], c, 1.0, false), 0.0);
    assert_eq!(angle_weight([0.0, 0.0, -1.0], [0.0; 3], c, 1.0, true), 1.0);
    assert_eq!(angle_weight([1.0, 0.0, 0.0], [0.0; 3], c, 1.0, false), 0.0);
    let s = std::f64::consts::FRAC_1_SQRT_2 as f32;
    assert!((angle_weight([s, 0.0, s], [0.0; 3], c, 2.0, false) - 0.5).abs() < 1e-6);
}

#[test]
fn border_weight_ramps() {
    // 640 × 480 with a 20-pixel ramp.
    assert_eq!(border_weight([0.0, 240.0], W, H, 20.0), 0.0);
    assert!((border_weight([10.0, 240.0], W, H, 20.0) - 0.5).abs() < 1e-12);
    assert!((border_weight([320.0, 475.0], W, H, 20.0) - 0.25).abs() < 1e-12);
    assert_eq!(border_weight([320.0, 240.0], W, H, 20.0), 1.0);
    assert_eq!(border_weight([30.0, 30.0], W, H, 0.0), 1.0);
    assert_eq!(ramp(3.0, 6.0), 0.5);
}

#[test]
fn depth_edge_distance() {
    // A 40 × 20 buffer: background in columns 0..5, depth 2 in 5..20, depth 4 in 20..40.
    let mut buf = DepthBuffer::new(40, 20);
    for row in 0..20 {
        for col in 5..40 {
            buf.depth[row * 40 + col] = if col < 20 { 2.0 } else { 4.0 };
        }
    }
    let edges = depth_edges(&buf, 0.02);
    for col in 0..40 {
        assert_eq!(edges[5 * 40 + col], col == 5 || col == 19 || col == 20, "column {col}");
    }
    let d = distance_transform(&edges, 40, 20);
    assert_eq!(d[3 * 40 + 12], 7.0);
    assert_eq!(d[3 * 40 + 30], 10.0);
    assert_eq!(d[3 * 40 + 2], 3.0);
    // Through PhotoMaps: the weight ramps with the distance (ramp = 0.02 · diagonal = 0.894 px ...)
    let cam = Camera::new("e", 40, 20, Intrinsics::centred(30.0, 40, 20), Distortion::None, Pose::default()).unwrap();
    let photo = Photo::new(cam, PhotoImage::new(40, 20)).unwrap();
    let params = ProjectionParams { depth_edge_ramp: 0.2, use_border: false, ..Default::default() };
    let maps = PhotoMaps::new(&photo, buf, &params);
    let r = maps.edge_ramp_px;
    assert!((r - 0.2 * (40f64 * 40.0 + 20.0 * 20.0).sqrt()).abs() < 1e-9);
    // Pixel centre (12.5, 3.5) is 7 px from column 5 and 7 from column 19.
    assert!((maps.image_weight([12.5, 3.5], false) - (7.0 / r).min(1.0)).abs() < 1e-6);
    assert_eq!(maps.image_weight([5.5, 3.5], false), 0.0);
    assert!((maps.image_weight([7.5, 3.5], false) - 2.0 / r).abs() < 1e-6);
}

#[test]
fn mask_zeroes_weight_outside_and_ramps_inside() {
    let cam = Camera::new("m", 40, 20, Intrinsics::centred(30.0, 40, 20), Distortion::None, Pose::default()).unwrap();
    let mut img = PhotoImage::new(40, 20);
    img.mask = Some((0..800).map(|i| if i % 40 < 10 { 0 } else { 255 }).collect());
    let photo = Photo::new(cam, img).unwrap();
    let mut buf = DepthBuffer::new(40, 20);
    buf.depth.fill(3.0);
    let params = ProjectionParams { mask_ramp: 0.1, use_border: false, use_depth_edges: false, ..Default::default() };
    let maps = PhotoMaps::new(&photo, buf, &params);
    let r = maps.mask_ramp_px;
    assert_eq!(maps.image_weight([5.5, 10.5], false), 0.0);
    assert!((maps.image_weight([11.5, 10.5], false) - 2.0 / r).abs() < 1e-6);
    assert_eq!(maps.image_weight([39.5, 10.5], false), 1.0);
}

/// A 20-megapixel-class frame (6000 × 4000): the weight maps go to cells (4 px for the depth-edge
/// ramp of 144 px, 2 px for the 72 px mask ramp), and every weight stays within the documented
/// bound (one cell, i.e. ≤ 1/32 of the ramp per factor) of the weights from exact full-resolution
/// distances.
#[test]
fn weights_of_a_large_photo_stay_within_a_cell_of_the_exact_ones() {
    let (w, h) = (6000u32, 4000u32);
    let (wu, hu) = (w as usize, h as usize);
    // A disc at depth 2 with a nearer band at depth 1.5 (an internal depth edge), and a mask that
    // cuts its right part off.
    let mut buf = DepthBuffer::new(w, h);
    for r in 0..hu {
        for c in 0..wu {
            let (x, y) = (c as f64 + 0.5, r as f64 + 0.5);
            if (x - 2900.0).hypot(y - 2000.0) < 1500.0 {
                buf.depth[r * wu + c] = if (y - 0.3 * x - 600.0).abs() < 90.0 { 1.5 } else { 2.0 };
            }
        }
    }
    let mask: Vec<u8> = (0..wu * hu).map(|i| if (i % wu) < 3700 { 255 } else { 0 }).collect();
    let cam = Camera::new("big", w, h, Intrinsics::centred(5000.0, w, h), Distortion::None, Pose::default()).unwrap();
    let mut img = PhotoImage::new(1, 1);
    img.width = w;
    img.height = h;
    img.pixels = photofuse::projection::photo::Pixels::U8(vec![0; 3 * wu * hu]);
    img.mask = Some(mask.clone());
    let photo = Photo::new(cam, img).unwrap();
    let params = ProjectionParams { use_border: false, ..Default::default() };
    let exact_edges = distance_transform(&depth_edges(&buf, params.depth_edge_ratio), wu, hu);
    let exact_mask = distance_transform(&mask.iter().map(|&m| m < 128).collect::<Vec<_>>(), wu, hu);
    let maps = PhotoMaps::new(&photo, buf.clone(), &params);
    assert_eq!(maps.edge_distance.as_ref().unwrap().scale, 4);
    assert_eq!(maps.mask_distance.as_ref().unwrap().scale, 2);
    let (re, rm) = (maps.edge_ramp_px, maps.mask_ramp_px);
    let mut rng = Rng::new(17);
    let (mut worst, mut checked, mut in_ramp) = (0.0f64, 0, 0);
    while checked < 20_000 {
        let (c, r) = ((rng.uniform() * wu as f64) as usize, (rng.uniform() * hu as f64) as usize);
        let (c, r) = (c.min(wu - 1), r.min(hu - 1));
        if !buf.depth[r * wu + c].is_finite() {
            continue;
        }
        checked += 1;
        let i = r * wu + c;
        let exact = if mask[i] < 128 { 0.0 } else { ramp(exact_edges[i] as f64, re) * ramp(exact_mask[i] as f64, rm) };
        let got = maps.image_weight([c as f64 + 0.5, r as f64 + 0.5], false);
        in_ramp += (exact > 0.0 && exact < 1.0) as usize;
        worst = worst.max((got - exact).abs());
    }
    eprintln!("worst weight error {worst:.4} over {checked} pixels ({in_ramp} on a ramp)");
    assert!(in_ramp > 1000, "{in_ramp} samples on a ramp");
    // Each factor is off by at most one cell over its ramp: 4/144 and 2/72 (a product of two).
    assert!(worst <= 4.0 / re + 2.0 / rm + 1e-6, "worst weight error {worst:.4}");
}

#[test]
fn weight_mask_image_covers_the_model() {
    let v = vase();
    let mut rng = Rng::new(3);
    let photo = render(&v, [4.5, 0.0, 2.0], [0.0, 0.0, 1.0], "m.png", 1.0, &mut rng);
    let params = ProjectionParams::default();
    let maps =
        photofuse::projection::photo_maps(&v.points, &v.normals, Some(&v.faces), std::slice::from_ref(&photo), &params)
            .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mask.png");
    photofuse::projection::weights::write_weight_mask(&path, &photo, &maps[0], &params).unwrap();
    let back = PhotoImage::load(&path).unwrap();
    assert_eq!((back.width, back.height), (W, H));
    let lit = (0..W * H).filter(|&i| back.get(i % W, i / W)[0] > 0.5).count();
    assert!(lit > 1000 && lit < maps[0].depth.covered(), "{lit}");
    assert_eq!(back.get(0, 0), [0.0; 3]);
}

#[test]
fn photo_file_round_trip_with_alpha_and_16_bit() {
    let dir = tempfile::tempdir().unwrap();
    let cam = Camera::new("p.png", 4, 3, Intrinsics::centred(5.0, 4, 3), Distortion::None, Pose::default()).unwrap();
    let p8 = dir.path().join("p8.png");
    image::RgbaImage::from_fn(4, 3, |x, y| {
        image::Rgba([x as u8 * 60, y as u8 * 100, 255, if x < 2 { 0 } else { 255 }])
    })
    .save(&p8)
    .unwrap();
    let photo = Photo::load(cam.clone(), &p8).unwrap();
    assert_eq!(photo.image.get(3, 2), [180.0 / 255.0, 200.0 / 255.0, 1.0]);
    assert_eq!(photo.image.bits_per_channel(), 8);
    assert_eq!(photo.image.mask.as_ref().unwrap()[0], 0);
    assert_eq!(photo.image.mask.as_ref().unwrap()[3], 255);
    let p16 = dir.path().join("p16.png");
    image::ImageBuffer::<image::Rgb<u16>, _>::from_fn(4, 3, |x, _| image::Rgb([x as u16 * 1000, 65535, 0]))
        .save(&p16)
        .unwrap();
    let photo = Photo::load(cam.clone(), &p16).unwrap();
    assert_eq!(photo.image.get(1, 0)[0], 1000.0 / 65535.0);
    assert_eq!(photo.image.bits_per_channel(), 16);
    assert!(photo.image.mask.is_none());
    let small = Camera { width: 5, ..cam.clone() };
    let e = Photo::load(small, &p16).unwrap_err().to_string();
    assert!(e.contains("p16.png") && e.contains("4x3") && e.contains("5x3"), "{e}");
    let e = Photo::load(cam.clone(), &dir.path().join("missing.png")).unwrap_err().to_string();
    assert!(e.contains("missing.png"), "{e}");
    let mut photo = Photo::load(cam, &p16).unwrap();
    let m = dir.path().join("m.png");
    image::GrayImage::new(3, 3).save(&m).unwrap();
    let e = photo.load_mask(&m).unwrap_err().to_string();
    assert!(e.contains("m.png") && e.contains("3x3"), "{e}");
}

#[test]
fn photo_loads_jpeg_and_16_bit_tiff() {
    let dir = tempfile::tempdir().unwrap();
    let cam = Camera::new("p", 8, 6, Intrinsics::centred(5.0, 8, 6), Distortion::None, Pose::default()).unwrap();
    let jpg = dir.path().join("p.jpg");
    image::RgbImage::from_pixel(8, 6, image::Rgb([200, 100, 50])).save(&jpg).unwrap();
    let photo = Photo::load(cam.clone(), &jpg).unwrap();
    let c = photo.image.get(4, 3);
    assert!((c[0] - 200.0 / 255.0).abs() < 0.02 && (c[2] - 50.0 / 255.0).abs() < 0.02, "{c:?}");
    assert!(photo.image.mask.is_none());
    let tif = dir.path().join("p.tif");
    image::ImageBuffer::<image::Rgba<u16>, _>::from_pixel(8, 6, image::Rgba([30000, 0, 65535, 32768]))
        .save(&tif)
        .unwrap();
    let photo = Photo::load(cam, &tif).unwrap();
    assert_eq!(photo.image.get(0, 0), [30000.0 / 65535.0, 0.0, 1.0]);
    assert_eq!(photo.image.bits_per_channel(), 16);
    // Alpha 32768 of 65535 rounds to 128 of 255: kept, as ≥ 0.5 of full scale.
    assert_eq!(photo.image.mask.as_ref().unwrap()[5], 128);
}
