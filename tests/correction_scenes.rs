//! The local correction against ground truth on scenes built to break its assumptions: an open
//! scan (no underside, an open mouth) with masks of the whole object, a repetitive meander band,
//! a nearly symmetric body, exposure and colour casts, radial distortion, views warped by a
//! smooth field no camera model holds, and one photo whose pose is far off. Every scene is
//! seeded; figures are PSNR of vertex colours against the true albedo over the points seen.

#[path = "support/suite_score.rs"]
mod suite_score;
use photofuse::camera::{Camera, Distortion, Pose};
use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::fusion::{ColorField, project_colors};
use photofuse::projection::{Photo, ProjectionParams};
use photofuse::synthetic::field_error::{FieldError, field_errors};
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

/// PSNR (dB) of the colours against the albedo over the points some photo sees.
fn psnr(scene: &TexturedScene, f: &ColorField) -> f64 {
    suite_score::albedo_psnr(f, &scene.albedo)
}

fn disturbed(scene: &TexturedScene, e: &CameraErrors) -> Vec<Photo> {
    let truth: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let cams = disturb_cameras(&truth, e);
    let (mean, max) = misregistration_px(&truth, &cams, &scene.points);
    assert!(mean > 2.0 && max > 6.0 && max < 16.0, "misregistration {mean:.1} px mean, {max:.1} px max");
    scene.photos.iter().zip(cams).map(|(p, c)| Photo { camera: c, ..p.clone() }).collect()
}

fn without_masks(photos: &[Photo]) -> Vec<Photo> {
    photos.iter().map(Photo::without_mask).collect()
}

/// (exact-camera blend, disturbed blend, disturbed corrected, exact corrected), dB, and the
/// disturbed run's fields against the truth (printed per photo as `name`). Asserts what the
/// truth decides of the verdicts: with exact cameras no photo's field or grid is kept (the true
/// displacement is zero) and the blend comes back byte for byte; with the disturbed ones every
/// photo whose true displacement is 1.5 px or more keeps its field; no photo is flagged as a
/// wrong pose.
fn figures(
    name: &str,
    scene: &TexturedScene,
    photos_exact: &[Photo],
    photos_disturbed: &[Photo],
) -> ([f64; 4], Vec<FieldError>) {
    let exact_blend = colour(scene, photos_exact, CorrectionMode::Off);
    let exact = psnr(scene, &exact_blend);
    let blur = psnr(scene, &colour(scene, photos_disturbed, CorrectionMode::Off));
    let corrected = colour(scene, photos_disturbed, CorrectionMode::Consensus);
    let corr = psnr(scene, &corrected);
    let fields = field_report(name, scene, photos_disturbed, &corrected);
    let exact_corrected = colour(scene, photos_exact, CorrectionMode::Consensus);
    let exact_corr = psnr(scene, &exact_corrected);
    assert_unchanged(name, &exact_blend, &exact_corrected);
    let photos = &corrected.correction.as_ref().unwrap().photos;
    for (k, (e, p)) in fields.iter().zip(photos).enumerate() {
        assert!(
            e.truth_median_px < 1.5 || p.accepted,
            "{name} photo {k}: truth {:.2} px, field rejected",
            e.truth_median_px
        );
        assert!(!p.wrong_pose, "{name} photo {k} flagged as a wrong pose at ordinary errors: {:?}", p.pose);
    }
    ([exact, blur, corr, exact_corr], fields)
}

/// Exact cameras: every photo's field and local grid rejected, and the blend's colours back
/// bit for bit.
fn assert_unchanged(name: &str, blend: &ColorField, corrected: &ColorField) {
    let photos = &corrected.correction.as_ref().expect("a correction summary").photos;
    for (k, p) in photos.iter().enumerate() {
        assert!(!p.accepted && !p.local_accepted && !p.wrong_pose, "{name}, exact cameras, photo {k}: {p:?}");
    }
    let moved =
        blend.colors.iter().zip(&corrected.colors).filter(|(a, b)| a.map(f32::to_bits) != b.map(f32::to_bits)).count();
    assert_eq!(moved, 0, "{name}, exact cameras: {moved} of {} colours differ from the blend's", blend.colors.len());
}

/// Per photo, the correction's applied field (parametric plus local grid) against the true
/// displacement (exact camera, and the render's warp, against the camera the correction was
/// given), over the points the photo sees; printed one line per photo with its verdicts.
fn field_report(name: &str, scene: &TexturedScene, given: &[Photo], f: &ColorField) -> Vec<FieldError> {
    let exact: Vec<Camera> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let given: Vec<Camera> = given.iter().map(|p| p.camera.clone()).collect();
    let photos = &f.correction.as_ref().expect("a correction summary").photos;
    let errors = field_errors((&scene.points, &scene.faces), &exact, &given, &scene.warps, photos, 0.015, 2);
    for (k, (e, p)) in errors.iter().zip(photos).enumerate() {
        println!(
            "{name} photo {k:2}: field error median {:.2} p95 {:.2} px (truth {:.2} / {:.2} px, {} points); \
             field {} local {} saturated {}/{} matches {}",
            e.median_px,
            e.p95_px,
            e.truth_median_px,
            e.truth_p95_px,
            e.points,
            p.accepted,
            p.local_accepted,
            p.saturated,
            p.attempted,
            p.matches
        );
    }
    let mut medians: Vec<f64> = errors.iter().map(|e| e.median_px).collect();
    medians.sort_unstable_by(f64::total_cmp);
    println!(
        "{name}: field error median over photos {:.2} px, worst photo median {:.2} px, worst p95 {:.2} px",
        medians[medians.len() / 2],
        medians[medians.len() - 1],
        errors.iter().map(|e| e.p95_px).fold(0.0, f64::max)
    );
    errors
}

/// Bounds on every photo's field error (median, 95th percentile) where the cameras are
/// disturbed by 2-13 px: measured at most 0.39 / 0.71 px on these scenes (BENCHMARKS.md).
const FIELD_MEDIAN_PX: f64 = 0.5;
const FIELD_P95_PX: f64 = 1.0;
/// With parallax, principal-point errors and a distortion misfit: measured 0.48 / 3.19 px (the
/// 95th percentile is where the 8-parameter field cannot hold the displacement).
const PARALLAX_MEDIAN_PX: f64 = 0.6;
const PARALLAX_P95_PX: f64 = 4.0;
/// On views warped by a smooth 3 px field (exact cameras): measured 0.55 / 3.77 px.
const WARP_MEDIAN_PX: f64 = 0.7;
const WARP_P95_PX: f64 = 5.0;

/// The worst photo's median and 95th percentile, pixels.
fn worst(errors: &[FieldError]) -> (f64, f64) {
    errors.iter().fold((0.0f64, 0.0f64), |(m, p), e| (m.max(e.median_px), p.max(e.p95_px)))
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
            let label = format!("open scan seed {seed} masks {masks}");
            let ([exact, blur, corr, exact_corr], fields) = figures(&label, &scene, &ex, &di);
            println!(
                "open scan seed {seed} masks {masks}: exact blend {exact:.2}, disturbed blend {blur:.2}, corrected {corr:.2}, exact corrected {exact_corr:.2} dB"
            );
            assert_eq!(exact_corr, exact, "exact cameras leave the blend unchanged");
            // README: within 0.4 dB of the exact-camera blend with masks (measured 0.06 and 0.30
            // on seeds 1 and 2), 0.8 dB without (0.71 and 0.27).
            let claim = if masks { 0.4 } else { 0.8 };
            assert!(corr > exact - claim, "{label}: corrected {corr:.2} dB vs exact blend {exact:.2} dB");
            let (median, p95) = worst(&fields);
            assert!(median < FIELD_MEDIAN_PX && p95 < FIELD_P95_PX, "{label}: field error {median:.2} / {p95:.2} px");
        }
    }
}

#[test]
fn meander_band_and_near_symmetric_body() {
    for (name, s, e) in [
        ("meander", TexturedSceneSpec { meander_period: 0.07, ..spec(3) }, 21),
        ("meander", TexturedSceneSpec { meander_period: 0.05, ..spec(13) }, 22),
        ("near-symmetric", TexturedSceneSpec { relief: (3, 0.03), ..spec(4) }, 23),
        ("near-symmetric", TexturedSceneSpec { relief: (2, 0.02), ..spec(14) }, 24),
    ] {
        let scene = textured_scene(&s);
        let d = disturbed(&scene, &errors(e));
        let ([exact, blur, corr, exact_corr], fields) = figures(name, &scene, &scene.photos, &d);
        println!(
            "{name}: exact blend {exact:.2}, disturbed blend {blur:.2}, corrected {corr:.2}, exact corrected {exact_corr:.2} dB"
        );
        assert_eq!(exact_corr, exact, "{name}: exact cameras leave the blend unchanged");
        // README: within 0.1-0.3 dB of the exact-camera blend.
        assert!(corr > exact - 0.3, "{name}: corrected {corr:.2} dB vs exact blend {exact:.2} dB");
        let (median, p95) = worst(&fields);
        assert!(median < FIELD_MEDIAN_PX && p95 < FIELD_P95_PX, "{name}: field error {median:.2} / {p95:.2} px");
    }
}

#[test]
fn colour_casts_and_radial_distortion() {
    // Barrel and pincushion distortion, each with exposure and a colour cast per view.
    for (seed, k1, k2, e) in [(5, -0.12, 0.02, 31), (15, 0.08, -0.01, 32)] {
        let scene = textured_scene(&TexturedSceneSpec {
            gain_spread: 0.15,
            cast_spread: 0.06,
            distortion: Distortion::Radial { k1, k2 },
            ..spec(seed)
        });
        let d = disturbed(&scene, &errors(e));
        let params = |mode| ProjectionParams {
            exposure_iterations: 3,
            correction: CorrectionParams { mode, ..Default::default() },
            ..Default::default()
        };
        let field = |photos: &[Photo], mode| {
            project_colors(&scene.points, &scene.normals, Some(&scene.faces), photos, &params(mode)).unwrap()
        };
        let run = |photos: &[Photo], mode| psnr(&scene, &field(photos, mode));
        let exact_blend = field(&scene.photos, CorrectionMode::Off);
        let (exact, blur) = (psnr(&scene, &exact_blend), run(&d, CorrectionMode::Off));
        let corrected = field(&d, CorrectionMode::Consensus);
        let corr = psnr(&scene, &corrected);
        let fields = field_report(&format!("distortion k1 {k1}"), &scene, &d, &corrected);
        let exact_corrected = field(&scene.photos, CorrectionMode::Consensus);
        let exact_corr = psnr(&scene, &exact_corrected);
        assert_unchanged(&format!("k1 {k1}"), &exact_blend, &exact_corrected);
        println!(
            "colour casts + distortion k1 {k1}: exact blend {exact:.2}, disturbed blend {blur:.2}, corrected {corr:.2}, exact corrected {exact_corr:.2} dB"
        );
        assert_eq!(exact_corr, exact, "k1 {k1}: exact cameras leave the blend unchanged");
        assert!(corr > exact - 1.5, "k1 {k1}: corrected {corr:.2} dB vs exact blend {exact:.2} dB");
        let (median, p95) = worst(&fields);
        assert!(median < FIELD_MEDIAN_PX && p95 < FIELD_P95_PX, "k1 {k1}: field error {median:.2} / {p95:.2} px");
    }
}

#[test]
fn views_warped_by_a_smooth_field_no_camera_holds() {
    for seed in [6, 7] {
        let scene = textured_scene(&TexturedSceneSpec { warp_px: 3.0, ..spec(seed) });
        let blend = psnr(&scene, &colour(&scene, &scene.photos, CorrectionMode::Off));
        let corr = colour(&scene, &scene.photos, CorrectionMode::Consensus);
        let p = psnr(&scene, &corr);
        let gauge = corr.correction.as_ref().unwrap().photos[0].local_gauge;
        println!("warped seed {seed}: blend {blend:.2} dB, corrected {p:.2} dB, local gauge {gauge:.4}");
        // Exact cameras: the true displacement is the warp's (undone).
        let fields = field_report(&format!("warped seed {seed}"), &scene, &scene.photos, &corr);
        // The mean of a point's photos' warps is not zero: the held-out matches ask for a gauge
        // weaker than a match row, which lets the silhouettes and the grids' smoothness place it.
        assert!(gauge < 0.1, "local gauge {gauge}");
        assert!(p > blend + 6.0, "warped views: corrected {p:.2} dB vs blend {blend:.2} dB");
        let (median, p95) = worst(&fields);
        assert!(
            median < WARP_MEDIAN_PX && p95 < WARP_P95_PX,
            "warped seed {seed}: field error {median:.2} / {p95:.2} px"
        );
    }
}

#[test]
fn a_photo_with_a_pose_20_degrees_off_is_left_out_and_named() {
    // Photo 5 placed 20° further round the vase than where it was taken, as SfM sometimes does;
    // in another scene photo 11, 20° back.
    for (seed, wrong, degrees) in [(8u64, 5usize, 20f64), (18, 11, -20.0)] {
        let scene = textured_scene(&spec(seed));
        let exact = psnr(&scene, &colour(&scene, &scene.photos, CorrectionMode::Off));
        let mut photos = scene.photos.clone();
        let c = photos[wrong].camera.centre();
        let t = degrees.to_radians();
        let moved = [c[0] * t.cos() - c[1] * t.sin(), c[0] * t.sin() + c[1] * t.cos(), c[2]];
        photos[wrong].camera.camera_from_world = Pose::look_at(moved, [0.0, 0.0, 0.95], [0.0, 0.0, 1.0]);
        let blend = psnr(&scene, &colour(&scene, &photos, CorrectionMode::Off));
        let f = colour(&scene, &photos, CorrectionMode::Consensus);
        let corr = psnr(&scene, &f);
        println!(
            "wrong pose (seed {seed}, photo {wrong}): exact blend {exact:.2}, blend with the wrong photo {blend:.2}, corrected {corr:.2} dB"
        );
        let summary = f.correction.as_ref().expect("summary");
        let left_out: Vec<usize> =
            summary.photos.iter().enumerate().filter(|(_, p)| p.wrong_pose).map(|(k, _)| k).collect();
        assert_eq!(
            left_out,
            vec![wrong],
            "disagreements {:?}",
            summary.photos.iter().map(|p| p.disagreement).collect::<Vec<_>>()
        );
        assert_eq!(f.photo_points[wrong], 0, "the photo is not blended");
        let named = f.warnings.iter().map(|w| w.to_string()).find(|w| w.contains("left out")).expect("a warning");
        assert!(named.contains(&photos[wrong].camera.name), "{named}");
        assert!(corr > blend + 1.0 && corr > exact - 1.0, "corrected {corr:.2} dB, blend {blend:.2}, exact {exact:.2}");
        // With every pose right, no photo is left out.
        let fine = colour(&scene, &scene.photos, CorrectionMode::Consensus);
        assert!(fine.correction.as_ref().unwrap().photos.iter().all(|p| !p.wrong_pose));
    }
}

#[test]
fn leave_one_out_consistency_improves_where_the_held_out_pose_is_exact() {
    let scene = textured_scene(&spec(9));
    let d = disturbed(&scene, &errors(41));
    for held in [3usize, 10] {
        // Colour from the other (misregistered) photos; compare with what the held-out photo,
        // at its exact pose, shows of the same points.
        let others: Vec<Photo> = d.iter().enumerate().filter(|(k, _)| *k != held).map(|(_, p)| p.clone()).collect();
        let view = colour(&scene, &scene.photos[held..held + 1], CorrectionMode::Off);
        let score = |f: &ColorField| {
            let (mut sum, mut n) = (0.0f64, 0usize);
            for i in 0..f.len() {
                if view.n_photos[i] > 0 && f.n_photos[i] > 0 {
                    sum += (0..3).map(|c| ((f.colors[i][c] - view.colors[i][c]) as f64).powi(2)).sum::<f64>();
                    n += 3;
                }
            }
            assert!(n > 30_000, "{n} samples");
            10.0 * (sum / n as f64).recip().log10()
        };
        let blend = score(&colour(&scene, &others, CorrectionMode::Off));
        let corr = score(&colour(&scene, &others, CorrectionMode::Consensus));
        println!("held-out photo {held}: blend {blend:.2} dB, corrected {corr:.2} dB against it");
        assert!(corr > blend + 3.0, "held-out {held}: corrected {corr:.2} dB vs blend {blend:.2} dB");
    }
}

#[test]
fn an_explicit_search_is_honoured_and_saturation_reported() {
    let scene = textured_scene(&spec(10));
    let d = disturbed(&scene, &errors(51));
    let run = |search_px: f64| {
        let params = ProjectionParams {
            correction: CorrectionParams { mode: CorrectionMode::Consensus, search_px, ..Default::default() },
            ..Default::default()
        };
        project_colors(&scene.points, &scene.normals, Some(&scene.faces), &d, &params).unwrap()
    };
    let narrow = run(4.0);
    let c = narrow.correction.as_ref().unwrap();
    assert_eq!(c.sizes.search_px, 4.0);
    // No photo is moved further than was searched.
    let worst = narrow.displacement_px.iter().cloned().fold(0.0f32, f32::max);
    assert!(worst <= 4.0 + 1e-3, "displacement {worst:.2} px with a 4 px search");
    let saturated: Vec<usize> = c.photos.iter().enumerate().filter(|(_, p)| p.is_saturated()).map(|(k, _)| k).collect();
    assert!(!saturated.is_empty(), "errors up to 12 px saturate a 4 px search");
    let notes = photofuse::correction::summary::describe(&c.photos, &narrow.photo_names, 4.0);
    assert!(notes.iter().any(|l| l.contains("saturated") && l.contains("4 px")), "{notes:?}");
    let wide = run(16.0);
    println!(
        "search 4 px: {:.2} dB, {} saturated; 16 px: {:.2} dB",
        psnr(&scene, &narrow),
        saturated.len(),
        psnr(&scene, &wide)
    );
    assert!(wide.correction.as_ref().unwrap().photos.iter().filter(|p| p.is_saturated()).count() < saturated.len());
}

#[test]
fn masks_without_an_edge_are_named_and_used_safely() {
    let scene = textured_scene(&TexturedSceneSpec {
        n_theta: 128,
        n_z: 96,
        photos: 6,
        width: 320,
        height: 240,
        ..Default::default()
    });
    let mut photos = scene.photos.clone();
    photos[0].image.mask = Some(vec![0; 320 * 240]);
    photos[1].image.mask = Some(vec![255; 320 * 240]);
    let f = colour(&scene, &photos, CorrectionMode::Consensus);
    let text: Vec<String> = f.warnings.iter().map(|w| w.to_string()).collect();
    assert!(text.iter().any(|w| w.contains("view00.png") && w.contains("all background")), "{text:?}");
    assert!(text.iter().any(|w| w.contains("view01.png") && w.contains("all object")), "{text:?}");
    assert_eq!(f.photo_points[0], 0);
    assert!(f.colors.iter().all(|c| c.iter().all(|v| v.is_finite())));
    // A mask of another size is refused, naming the photo.
    photos[2].image.mask = Some(vec![255; 100]);
    let err = project_colors(&scene.points, &scene.normals, Some(&scene.faces), &photos, &ProjectionParams::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("mask") && err.contains("view02.png"), "{err}");
}

#[test]
fn a_photo_sfm_supports_weakly_is_left_out_at_a_lower_disagreement() {
    use photofuse::camera::{CameraSet, SfmPoints};
    use photofuse::cloud::PointCloud;
    use photofuse::colorize::{ColorizeInputs, ImageSource, colorize};
    use photofuse::io::ply::PlyData;
    let scene = textured_scene(&spec(8));
    let mut photos = scene.photos.clone();
    // Photo 5 placed 6.25° round the vase from where it was taken (6° until fc5cbd9's disc outline
    // normal mended it to 1.49 times; 6.5° is left out by colour alone): the correction half mends it,
    // and its colours disagree with the others' by 1.6 times the typical photo's, below the
    // bar for colour alone (2.5 times).
    let c = photos[5].camera.centre();
    let t = 6.25f64.to_radians();
    let moved = [c[0] * t.cos() - c[1] * t.sin(), c[0] * t.sin() + c[1] * t.cos(), c[2]];
    photos[5].camera.camera_from_world = Pose::look_at(moved, [0.0, 0.0, 0.95], [0.0, 0.0, 1.0]);
    // SfM triangulated 117 of photo 5's observations, about 1,000 of every other's.
    let tracks: Vec<Vec<(u32, [f64; 2])>> = (0..photos.len() as u32)
        .flat_map(|k| {
            let n = if k == 5 { 117 } else { 1000 + 7 * k as usize };
            (0..n).map(move |j| vec![(k, [j as f64, 10.0])])
        })
        .collect();
    let cameras = CameraSet {
        cameras: photos.iter().map(|p| p.camera.clone()).collect(),
        points: Some(SfmPoints { cloud: PointCloud::from_points(vec![[0.0, 0.0, 1.0]; tracks.len()]), tracks }),
    };
    let inputs = |cameras: CameraSet| ColorizeInputs {
        scan: PlyData {
            cloud: PointCloud::from_points(scene.points.clone()),
            faces: scene.faces.clone(),
            ..Default::default()
        },
        cameras,
        cameras_path: "cameras.out".into(),
        images: ImageSource::FromCameras,
        masks: None,
        scan_from_cameras: None,
    };
    let params = ProjectionParams {
        correction: CorrectionParams { mode: CorrectionMode::Consensus, ..Default::default() },
        ..Default::default()
    };
    // Without SfM points, colour alone: the photo stays.
    let plain = CameraSet { points: None, ..cameras.clone() };
    let (_, alone) = colorize(&inputs(plain), &photos, &params, false).unwrap();
    let s = alone.correction.as_ref().unwrap();
    assert!(s.photos.iter().all(|p| !p.wrong_pose && !p.weak_support));
    let mut d: Vec<f64> = s.photos.iter().map(|p| p.disagreement).collect();
    let d5 = d[5];
    d.sort_unstable_by(f64::total_cmp);
    let ratio = d5 / d[d.len() / 2];
    println!("photo 5 disagrees {ratio:.2} times the typical photo");
    assert!(ratio > 1.5 && ratio < 2.5, "photo 5 disagrees {ratio:.2} times the typical photo");
    // With them: left out, named with both figures.
    let (_, f) = colorize(&inputs(cameras.clone()), &photos, &params, false).unwrap();
    let s = f.correction.as_ref().unwrap();
    let left_out: Vec<usize> = s.photos.iter().enumerate().filter(|(_, p)| p.wrong_pose).map(|(k, _)| k).collect();
    assert_eq!(left_out, vec![5]);
    assert!(s.photos[5].weak_support && s.photos[5].sfm_support == Some(117));
    assert_eq!(f.photo_points[5], 0, "the photo is not blended");
    let named = f.warnings.iter().map(|w| w.to_string()).find(|w| w.contains("left out")).expect("a warning");
    assert!(
        named.contains(&photos[5].camera.name) && named.contains("117") && named.contains("median of 1"),
        "{named}"
    );
    let notes = photofuse::correction::summary::describe(&s.photos, &f.photo_names, s.sizes.search_px);
    assert!(notes.iter().any(|l| l.contains("weak SfM support")), "{notes:?}");
    let (before, after) = (psnr(&scene, &alone), psnr(&scene, &f));
    println!("6° off, weak SfM support: {before:.2} dB with the photo, {after:.2} dB without it");
    assert!(after > before + 0.5, "{after:.2} dB left out vs {before:.2} dB kept");
    // Counts that do not match the photos are refused, naming the parameter.
    let bad = ProjectionParams {
        correction: CorrectionParams { sfm_support: vec![5; 3], ..params.correction.clone() },
        ..params.clone()
    };
    let err = project_colors(&scene.points, &scene.normals, Some(&scene.faces), &photos, &bad).unwrap_err();
    assert!(err.to_string().contains("sfm_support"), "{err}");
}

/// Photos with `errors` applied to their cameras (no bound on the misregistration asserted):
/// (photos, mean and largest misregistration, px).
fn with_errors(scene: &TexturedScene, e: &CameraErrors) -> (Vec<Photo>, f64, f64) {
    let truth: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let cams = disturb_cameras(&truth, e);
    let (mean, max) = misregistration_px(&truth, &cams, &scene.points);
    (scene.photos.iter().zip(cams).map(|(p, c)| Photo { camera: c, ..p.clone() }).collect(), mean, max)
}

#[test]
fn parallax_principal_point_and_distortion_misfit() {
    // What SfM leaves besides a turn about each centre: centres off by a few hundredths of the
    // vase (parallax), principal points off by 2 px, the distortion's k1 off by 0.03; radial
    // distortion in the true lenses.
    for (seed, e) in [(19u64, 61u64), (20, 62)] {
        let scene =
            textured_scene(&TexturedSceneSpec { distortion: Distortion::Radial { k1: -0.08, k2: 0.0 }, ..spec(seed) });
        let errors = CameraErrors { centre_shift: 0.02, principal_px: 2.0, k1_misfit: 0.03, ..errors(e) };
        let (d, mean, max) = with_errors(&scene, &errors);
        let label = format!("parallax seed {seed}");
        println!("{label}: misregistration {mean:.1} px mean, {max:.1} px max");
        assert!(mean > 2.0 && max < 20.0, "misregistration {mean:.1} / {max:.1} px");
        let ([exact, blur, corr, _], fields) = figures(&label, &scene, &scene.photos, &d);
        println!("{label}: exact blend {exact:.2}, disturbed blend {blur:.2}, corrected {corr:.2} dB");
        assert!(corr > exact - 1.5, "{label}: corrected {corr:.2} dB vs exact blend {exact:.2} dB");
        let (median, p95) = worst(&fields);
        assert!(median < PARALLAX_MEDIAN_PX && p95 < PARALLAX_P95_PX, "{label}: field error {median:.2} / {p95:.2} px");
    }
}

#[test]
fn a_photo_off_by_two_percent_of_the_diagonal_is_reached_and_ordinary_errors_do_not_saturate() {
    for (seed, e, off) in [(21u64, 71u64, 4usize), (22, 72, 9)] {
        let scene = textured_scene(&spec(seed));
        let mut d = disturbed(&scene, &errors(e));
        // With ordinary 2-13 px errors no photo is reported saturated, and none is flagged as a
        // wrong pose.
        let ordinary = colour(&scene, &d, CorrectionMode::Consensus);
        let photos = &ordinary.correction.as_ref().unwrap().photos;
        let counts: Vec<(usize, usize, f64)> = photos.iter().map(|p| (p.saturated, p.attempted, p.search_px)).collect();
        println!("seed {seed}, ordinary errors: (saturated, searched, limit px) per photo {counts:?}");
        assert!(photos.iter().all(|p| !p.is_saturated()), "saturated at ordinary errors: {counts:?}");
        assert!(photos.iter().all(|p| !p.wrong_pose), "a wrong pose flagged at ordinary errors");
        // Photo `off` given its true camera turned about its vertical axis by 2 % of the
        // diagonal (16 px), the others as disturbed.
        d[off].camera = scene.photos[off].camera.clone();
        let cam = &mut d[off].camera;
        let theta = (0.02 * 800.0 / cam.intrinsics.fx).atan();
        let turn = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), theta).into_inner();
        let centre = cam.centre();
        cam.camera_from_world = Pose::from_centre(turn * cam.camera_from_world.rotation, centre);
        let exact = psnr(&scene, &colour(&scene, &scene.photos, CorrectionMode::Off));
        let f = colour(&scene, &d, CorrectionMode::Consensus);
        let corr = psnr(&scene, &f);
        let label = format!("2 % off seed {seed}");
        let fields = field_report(&label, &scene, &d, &f);
        let p = &f.correction.as_ref().unwrap().photos[off];
        println!(
            "{label}: photo {off} truth {:.1} px, field error {:.2} px, search {:.0} px, saturated {}/{}; corrected {corr:.2} dB, exact blend {exact:.2} dB",
            fields[off].truth_median_px, fields[off].median_px, p.search_px, p.saturated, p.attempted
        );
        // The same search given explicitly is kept as given (never widened).
        let search = f.correction.as_ref().unwrap().sizes.search_px;
        let fixed = ProjectionParams {
            correction: CorrectionParams { mode: CorrectionMode::Consensus, search_px: search, ..Default::default() },
            ..Default::default()
        };
        let g = project_colors(&scene.points, &scene.normals, Some(&scene.faces), &d, &fixed).unwrap();
        let unwidened = field_report(&format!("{label}, explicit {search} px"), &scene, &d, &g);
        let q = &g.correction.as_ref().unwrap().photos[off];
        println!(
            "{label}, explicit {search} px: photo {off} field error {:.2} px, saturated {}/{}, wrong pose {}; corrected {:.2} dB",
            unwidened[off].median_px,
            q.saturated,
            q.attempted,
            q.wrong_pose,
            psnr(&scene, &g)
        );
        assert!(q.search_px == search || q.wrong_pose, "{q:?}");
        assert!(fields[off].truth_median_px > 14.0, "the photo is off by {:.1} px", fields[off].truth_median_px);
        assert!(!p.is_saturated() && !p.wrong_pose, "{p:?}");
        assert!(fields[off].median_px < 1.0, "photo {off}: field error {:.2} px", fields[off].median_px);
        assert!(corr > exact - 1.5, "{label}: corrected {corr:.2} dB vs exact blend {exact:.2} dB");
    }
}
