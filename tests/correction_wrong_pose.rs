//! The wrong-pose decision on seeded scenes whose photos disagree as widely as real ones: each
//! photo carries its own noise (σ drawn per photo up to 0.1), so the typical photo's
//! disagreement (0.07-0.14) and the photos' robust spread (a quarter to a half of it) are those
//! of 14 real photos of a printed cushion (0.12, the others 0.07-0.21), and one photo sits 2.5-4
//! times the typical photo's disagreement because its pose is turned 8-9° round the vase. It is
//! left out and named every time, over several seeds and angles, with and without SfM support;
//! under ordinary 2-13 px misregistration no photo is, and none comes near the bar.

use photofuse::camera::Pose;
use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::fusion::{ColorField, project_colors};
use photofuse::projection::photo::Pixels;
use photofuse::projection::{Photo, ProjectionParams};
use photofuse::synthetic::Rng;
use photofuse::synthetic::textured::{
    CameraErrors, TexturedScene, TexturedSceneSpec, disturb_cameras, misregistration_px, textured_scene,
};

/// The largest per-photo noise σ: the typical photo's disagreement about 0.08, the photos'
/// robust spread about a quarter to a third of it.
const NOISE: f64 = 0.10;

fn spec(seed: u64) -> TexturedSceneSpec {
    TexturedSceneSpec {
        seed,
        n_theta: 384,
        n_z: 288,
        photos: 14,
        width: 640,
        height: 480,
        relief: (6, 0.12),
        ..Default::default()
    }
}

/// The scene's photos with ordinary 2-13 px camera errors and per-photo noise of σ drawn
/// uniformly in [0.005, `max_noise`] (from `seed`).
fn photos(scene: &TexturedScene, seed: u64, max_noise: f64) -> Vec<Photo> {
    let truth: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let cams = disturb_cameras(&truth, &CameraErrors { seed, ..Default::default() });
    let (mean, max) = misregistration_px(&truth, &cams, &scene.points);
    assert!(mean > 2.0 && max > 6.0 && max < 16.0, "misregistration {mean:.1} px mean, {max:.1} px max");
    let mut rng = Rng::new(seed ^ 0x5eed);
    scene
        .photos
        .iter()
        .zip(cams)
        .map(|(p, c)| {
            let mut q = Photo { camera: c, ..p.clone() };
            let sigma = rng.range(0.005, max_noise) as f32;
            let Pixels::F32(px) = &mut q.image.pixels else { panic!("rendered photos are f32") };
            for v in px.iter_mut() {
                *v = (*v + sigma * rng.normal() as f32).clamp(0.0, 1.0);
            }
            q
        })
        .collect()
}

/// Photo `k` placed `degrees` further round the vase than where it was taken.
fn turn_round_the_vase(photos: &mut [Photo], k: usize, degrees: f64) {
    let c = photos[k].camera.centre();
    let t = degrees.to_radians();
    let moved = [c[0] * t.cos() - c[1] * t.sin(), c[0] * t.sin() + c[1] * t.cos(), c[2]];
    photos[k].camera.camera_from_world = Pose::look_at(moved, [0.0, 0.0, 0.95], [0.0, 0.0, 1.0]);
}

fn corrected(scene: &TexturedScene, photos: &[Photo], sfm_support: Vec<usize>) -> ColorField {
    let params = ProjectionParams {
        correction: CorrectionParams { mode: CorrectionMode::Consensus, sfm_support, ..Default::default() },
        ..Default::default()
    };
    project_colors(&scene.points, &scene.normals, Some(&scene.faces), photos, &params).expect("projection")
}

/// (typical disagreement, robust σ of the photos' disagreements), over every photo.
fn spread(f: &ColorField) -> (f64, f64) {
    let mut d: Vec<f64> = f.correction.as_ref().unwrap().photos.iter().map(|p| p.disagreement).collect();
    d.sort_unstable_by(f64::total_cmp);
    let typical = d[d.len() / 2];
    let mut dev: Vec<f64> = d.iter().map(|v| (v - typical).abs()).collect();
    dev.sort_unstable_by(f64::total_cmp);
    (typical, 1.4826 * dev[dev.len() / 2])
}

fn left_out(f: &ColorField) -> Vec<usize> {
    f.correction.as_ref().unwrap().photos.iter().enumerate().filter(|(_, p)| p.wrong_pose).map(|(k, _)| k).collect()
}

/// SfM support as COLMAP gave it on the cushion: about 450 per photo, spread 300-650; the wrong
/// photo 111 (a quarter of the median, above the fifth that marks support as weak).
fn support(n: usize, wrong: usize) -> Vec<usize> {
    (0..n).map(|k| if k == wrong { 111 } else { 300 + (k * 7919) % 350 }).collect()
}

#[test]
fn ordinary_misregistration_with_widely_spread_photos_flags_no_photo() {
    for seed in [51u64, 52, 53] {
        let scene = textured_scene(&spec(seed));
        let given = photos(&scene, seed + 100, NOISE);
        let f = corrected(&scene, &given, support(given.len(), usize::MAX));
        let c = f.correction.as_ref().unwrap();
        let (typical, sigma) = spread(&f);
        let scores: Vec<f64> = c.photos.iter().map(|p| p.pose.score).collect();
        println!("seed {seed}, ordinary errors: typical {typical:.3}, σ {sigma:.3}; scores {scores:.2?}");
        assert!(left_out(&f).is_empty(), "flagged at ordinary errors: {:?}", left_out(&f));
        // Not on the edge: every photo's evidence is under half the bar.
        for (k, p) in c.photos.iter().enumerate().filter(|(_, p)| p.pose.score > 0.0) {
            println!("  photo {k}: {:?} saturated {}/{}", p.pose, p.saturated, p.attempted);
        }
        let worst = scores.iter().cloned().fold(0.0, f64::max);
        assert!(worst < 0.5, "seed {seed}: a right photo scores {worst:.2}");
        assert!(f.warnings.iter().all(|w| !w.to_string().contains("left out")));
    }
}

#[test]
fn a_wrong_pose_at_two_and_a_half_to_four_times_the_typical_disagreement_is_left_out_every_time() {
    // Turned 8-9° round the vase: the correction mends what is within its reach (the photo's
    // disagreement then stays near the typical one), and beyond it the disagreement climbs
    // steeply (7.5° put one photo at 1.8 times, 9° at 4.3, 12° at 15).
    let mut landed = Vec::new();
    for (seed, wrong, sign) in [(61u64, 11usize, 1.0f64), (62, 4, -1.0), (63, 8, 1.0)] {
        let scene = textured_scene(&spec(seed));
        for degrees in [8.0, 8.5, 9.0] {
            let mut given = photos(&scene, seed + 100, NOISE);
            turn_round_the_vase(&mut given, wrong, sign * degrees);
            // Colour and the searches alone first, then with SfM support as COLMAP gave it.
            for with_support in [false, true] {
                let sfm = if with_support { support(given.len(), wrong) } else { Vec::new() };
                let f = corrected(&scene, &given, sfm);
                let c = f.correction.as_ref().unwrap();
                let (typical, sigma) = spread(&f);
                let ratio = c.photos[wrong].disagreement / typical;
                println!(
                    "seed {seed}, photo {wrong} {:.1}° off, support {with_support}: disagreement {ratio:.2} × typical {typical:.3} (σ {sigma:.3}); left out {:?}; others' evidence up to {:.2}",
                    sign * degrees,
                    left_out(&f),
                    c.photos
                        .iter()
                        .enumerate()
                        .filter(|(k, _)| *k != wrong)
                        .map(|(_, p)| p.pose.score)
                        .fold(0.0, f64::max)
                );
                if ratio < 2.5 {
                    break; // mended below the range this test is about
                }
                if ratio <= 4.0 && !with_support {
                    landed.push((seed, degrees, ratio));
                }
                // The others are spread widely (σ at least a fifth of the typical disagreement).
                assert!(sigma > 0.2 * typical, "σ {sigma:.3} against typical {typical:.3}");
                assert_eq!(left_out(&f), vec![wrong], "seed {seed}, {degrees}°, support {with_support}");
                assert_eq!(f.photo_points[wrong], 0, "the photo is not blended");
                let named =
                    f.warnings.iter().map(|w| w.to_string()).find(|w| w.contains("left out")).expect("a warning");
                assert!(named.contains(&given[wrong].camera.name), "{named}");
                let notes = photofuse::correction::summary::describe(&c.photos, &f.photo_names, c.sizes.search_px);
                let line = notes.iter().find(|l| l.contains("wrong pose")).expect("a note");
                assert!(line.contains(&given[wrong].camera.name), "{notes:?}");
            }
        }
    }
    println!("in 2.5-4 times the typical disagreement: (seed, degrees, ratio) {landed:.2?}");
    assert!(landed.len() >= 3, "too few cases at 2.5-4 times the typical disagreement: {landed:?}");
}
