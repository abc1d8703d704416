//! The local correction against ground truth on scenes built to break its assumptions: an open
//! scan (no underside, an open mouth) with masks of the whole object, a repetitive meander band,
//! a nearly symmetric body, exposure and colour casts, radial distortion, views warped by a
//! smooth field no camera model holds, and one photo whose pose is far off. Every scene is
//! seeded; figures are PSNR of vertex colours against the true albedo over the points seen.

use photofuse::camera::{Distortion, Pose};
use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::projection::{ColorField, Photo, ProjectionParams, project_colors};
use photofuse::synthetic::textured::{
    CameraErrors, TexturedScene, TexturedSceneSpec, disturb_cameras, misregistration_px, textured_scene,
};

fn spec(seed: u64) -> TexturedSceneSpec {
    // An asymmetric body (relief), photos of 640 × 480: quick enough for several scenes.
    TexturedSceneSpec {
        seed,
        n_theta: 384,
        n_z: 288,
        photos: 16,
        width: 640,
        height: 480,
        relief: (6, 0.12),
        ..Default::default()
    }
}

fn errors(seed: u64) -> CameraErrors {
    CameraErrors { seed, ..Default::default() }
}

fn colour(scene: &TexturedScene, photos: &[Photo], mode: CorrectionMode) -> ColorField {
    let params = ProjectionParams { correction: CorrectionParams { mode, ..Default::default() }, ..Default::default() };
    project_colors(&scene.points, &scene.normals, Some(&scene.faces), photos, &params).expect("projection")
}

fn psnr(scene: &TexturedScene, f: &ColorField) -> f64 {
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

fn disturbed(scene: &TexturedScene, e: &CameraErrors) -> Vec<Photo> {
    let truth: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let cams = disturb_cameras(&truth, e);
    let (mean, max) = misregistration_px(&truth, &cams, &scene.points);
    assert!(mean > 2.0 && max > 6.0 && max < 16.0, "misregistration {mean:.1} px mean, {max:.1} px max");
    scene.photos.iter().zip(cams).map(|(p, c)| Photo { camera: c, ..p.clone() }).collect()
}

fn without_masks(photos: &[Photo]) -> Vec<Photo> {
    photos
        .iter()
        .map(|p| {
            let mut q = p.clone();
            q.image.mask = None;
            q
        })
        .collect()
}

/// (exact-camera blend, disturbed blend, disturbed corrected, exact corrected), dB.
fn figures(scene: &TexturedScene, photos_exact: &[Photo], photos_disturbed: &[Photo]) -> [f64; 4] {
    let exact = psnr(scene, &colour(scene, photos_exact, CorrectionMode::Off));
    let blur = psnr(scene, &colour(scene, photos_disturbed, CorrectionMode::Off));
    let corr = psnr(scene, &colour(scene, photos_disturbed, CorrectionMode::Consensus));
    let exact_corr = psnr(scene, &colour(scene, photos_exact, CorrectionMode::Consensus));
    [exact, blur, corr, exact_corr]
}

#[test]
fn open_scan_with_masks_of_the_closed_object() {
    for seed in [1, 2] {
        let scene = textured_scene(&TexturedSceneSpec { closed_photos: true, ..spec(seed) });
        let d = disturbed(&scene, &errors(seed + 10));
        for masks in [true, false] {
            let (ex, di) = if masks {
                (scene.photos.clone(), d.clone())
            } else {
                (without_masks(&scene.photos), without_masks(&d))
            };
            let [exact, blur, corr, exact_corr] = figures(&scene, &ex, &di);
            println!(
                "open scan seed {seed} masks {masks}: exact blend {exact:.2}, disturbed blend {blur:.2}, corrected {corr:.2}, exact corrected {exact_corr:.2} dB"
            );
            assert!((exact_corr - exact).abs() < 0.3, "exact cameras: {exact_corr:.2} vs blend {exact:.2} dB");
            assert!(corr > exact - 1.5, "corrected {corr:.2} dB vs exact blend {exact:.2} dB");
        }
    }
}

#[test]
fn meander_band_and_near_symmetric_body() {
    for (name, s) in [
        ("meander", TexturedSceneSpec { meander_period: 0.07, ..spec(3) }),
        ("near-symmetric", TexturedSceneSpec { relief: (3, 0.03), ..spec(4) }),
    ] {
        let scene = textured_scene(&s);
        let d = disturbed(&scene, &errors(21));
        let [exact, blur, corr, exact_corr] = figures(&scene, &scene.photos, &d);
        println!(
            "{name}: exact blend {exact:.2}, disturbed blend {blur:.2}, corrected {corr:.2}, exact corrected {exact_corr:.2} dB"
        );
        assert!((exact_corr - exact).abs() < 0.3, "{name} exact cameras: {exact_corr:.2} vs {exact:.2} dB");
        assert!(corr > exact - 1.5, "{name}: corrected {corr:.2} dB vs exact blend {exact:.2} dB");
    }
}

#[test]
fn colour_casts_and_radial_distortion() {
    let scene = textured_scene(&TexturedSceneSpec {
        gain_spread: 0.15,
        cast_spread: 0.06,
        distortion: Distortion::Radial { k1: -0.12, k2: 0.02 },
        ..spec(5)
    });
    let d = disturbed(&scene, &errors(31));
    let params = |mode| ProjectionParams {
        exposure_iterations: 3,
        correction: CorrectionParams { mode, ..Default::default() },
        ..Default::default()
    };
    let run = |photos: &[Photo], mode| {
        psnr(&scene, &project_colors(&scene.points, &scene.normals, Some(&scene.faces), photos, &params(mode)).unwrap())
    };
    let (exact, blur) = (run(&scene.photos, CorrectionMode::Off), run(&d, CorrectionMode::Off));
    let (corr, exact_corr) = (run(&d, CorrectionMode::Consensus), run(&scene.photos, CorrectionMode::Consensus));
    println!(
        "colour casts + distortion: exact blend {exact:.2}, disturbed blend {blur:.2}, corrected {corr:.2}, exact corrected {exact_corr:.2} dB"
    );
    assert!((exact_corr - exact).abs() < 0.3, "exact cameras: {exact_corr:.2} vs {exact:.2} dB");
    assert!(corr > exact - 1.5, "corrected {corr:.2} dB vs exact blend {exact:.2} dB");
}

#[test]
fn views_warped_by_a_smooth_field_no_camera_holds() {
    for seed in [6, 7] {
        let scene = textured_scene(&TexturedSceneSpec { warp_px: 3.0, ..spec(seed) });
        let blend = psnr(&scene, &colour(&scene, &scene.photos, CorrectionMode::Off));
        let corr = colour(&scene, &scene.photos, CorrectionMode::Consensus);
        let p = psnr(&scene, &corr);
        println!("warped seed {seed}: blend {blend:.2} dB, corrected {p:.2} dB");
        assert!(p > blend + 6.0, "warped views: corrected {p:.2} dB vs blend {blend:.2} dB");
    }
}

#[test]
fn a_photo_with_a_pose_20_degrees_off_is_left_out_and_named() {
    let scene = textured_scene(&spec(8));
    let exact = psnr(&scene, &colour(&scene, &scene.photos, CorrectionMode::Off));
    let mut photos = scene.photos.clone();
    // Photo 5 placed 20° further round the vase than where it was taken, as SfM sometimes does.
    let c = photos[5].camera.centre();
    let t = 20f64.to_radians();
    let moved = [c[0] * t.cos() - c[1] * t.sin(), c[0] * t.sin() + c[1] * t.cos(), c[2]];
    photos[5].camera.camera_from_world = Pose::look_at(moved, [0.0, 0.0, 0.95], [0.0, 0.0, 1.0]);
    let blend = psnr(&scene, &colour(&scene, &photos, CorrectionMode::Off));
    let f = colour(&scene, &photos, CorrectionMode::Consensus);
    let corr = psnr(&scene, &f);
    println!("wrong pose: exact blend {exact:.2}, blend with the wrong photo {blend:.2}, corrected {corr:.2} dB");
    let summary = f.correction.as_ref().expect("summary");
    let left_out: Vec<usize> =
        summary.photos.iter().enumerate().filter(|(_, p)| p.wrong_pose).map(|(k, _)| k).collect();
    assert_eq!(
        left_out,
        vec![5],
        "disagreements {:?}",
        summary.photos.iter().map(|p| p.disagreement).collect::<Vec<_>>()
    );
    assert_eq!(f.photo_points[5], 0, "the photo is not blended");
    let named = f.warnings.iter().map(|w| w.to_string()).find(|w| w.contains("left out")).expect("a warning");
    assert!(named.contains(&photos[5].camera.name), "{named}");
    assert!(corr > blend + 1.0 && corr > exact - 1.0, "corrected {corr:.2} dB, blend {blend:.2}, exact {exact:.2}");
    // With every pose right, no photo is left out.
    let fine = colour(&scene, &scene.photos, CorrectionMode::Consensus);
    assert!(fine.correction.as_ref().unwrap().photos.iter().all(|p| !p.wrong_pose));
}

#[test]
#[ignore]
fn scratch_no_masks_common_mode() {
    let scene = textured_scene(&TexturedSceneSpec { closed_photos: true, ..spec(2) });
    for rig in [0.004, 0.0] {
        let e = CameraErrors { rig_scale: rig, ..errors(12) };
        let truth: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
        let cams = disturb_cameras(&truth, &e);
        let d: Vec<Photo> =
            scene.photos.iter().zip(cams.clone()).map(|(p, c)| Photo { camera: c, ..p.clone() }).collect();
        for masks in [false, true] {
            let dd = if masks { d.clone() } else { without_masks(&d) };
            let f = colour(&scene, &dd, CorrectionMode::Consensus);
            let summary = f.correction.as_ref().unwrap();
            let (mut abs, mut n) = (0.0, 0);
            for (k, pc) in summary.photos.iter().enumerate() {
                let (mut sum, mut sabs, mut m) = ([0.0; 2], 0.0, 0);
                for p in scene.points.iter().step_by(97) {
                    let (Some(t), Some(u)) = (truth[k].project(*p), cams[k].project(*p)) else { continue };
                    if u[0] < 0.0 || u[1] < 0.0 || u[0] > 640.0 || u[1] > 480.0 {
                        continue;
                    }
                    let ev = pc.field.eval(u);
                    let r = [t[0] - u[0] - ev[0], t[1] - u[1] - ev[1]];
                    sum[0] += r[0];
                    sum[1] += r[1];
                    sabs += r[0].hypot(r[1]);
                    m += 1;
                }
                abs += sabs;
                n += m;
                println!(
                    "  photo {k}: accepted {} checks {} cost {:.2}/{:.2} mean residual ({:.2}, {:.2}) |r| {:.2} sat {}/{} sil {}/{}/{}",
                    pc.accepted,
                    pc.checks,
                    pc.check_px[0],
                    pc.check_px[1],
                    sum[0] / m as f64,
                    sum[1] / m as f64,
                    sabs / m as f64,
                    pc.saturated,
                    pc.attempted,
                    pc.silhouette_used,
                    pc.silhouette_open_border,
                    pc.silhouette_inconsistent
                );
            }
            println!("rig {rig} masks {masks}: PSNR {:.2}, mean |residual| {:.2} px", psnr(&scene, &f), abs / n as f64);
        }
    }
}

#[test]
#[ignore]
fn scratch_warp() {
    let scene = textured_scene(&TexturedSceneSpec { warp_px: 3.0, ..spec(6) });
    for masks in [true, false] {
        let photos = if masks { scene.photos.clone() } else { without_masks(&scene.photos) };
        let f = colour(&scene, &photos, CorrectionMode::Consensus);
        let summary = f.correction.as_ref().unwrap();
        let (mut tot, mut n) = (0.0, 0);
        for (k, pc) in summary.photos.iter().enumerate() {
            let cam = &scene.photos[k].camera;
            let w = scene.warps[k].unwrap();
            let (mut sum, mut sabs, mut m) = ([0.0; 2], 0.0, 0);
            for p in scene.points.iter().step_by(97) {
                let Some(u) = cam.project(*p) else { continue };
                if u[0] < 0.0 || u[1] < 0.0 || u[0] > 640.0 || u[1] > 480.0 {
                    continue;
                }
                let t = w.at(u, [640.0, 480.0]);
                let (a, b) = (pc.field.eval(u), pc.local.eval(u));
                let r = [-t[0] - a[0] - b[0], -t[1] - a[1] - b[1]];
                sum[0] += r[0];
                sum[1] += r[1];
                sabs += r[0].hypot(r[1]);
                m += 1;
            }
            tot += sabs;
            n += m;
            println!(
                "photo {k}: param {} local {} {:.2}/{:.2}: residual mean ({:.2}, {:.2}) |r| {:.2}",
                pc.accepted,
                pc.local_accepted,
                pc.local_check_px[0],
                pc.local_check_px[1],
                sum[0] / m as f64,
                sum[1] / m as f64,
                sabs / m as f64
            );
        }
        println!("masks {masks}: PSNR {:.2}, |residual| {:.2}", psnr(&scene, &f), tot / n as f64);
    }
}
