//! The SfM stage: the real `colmap` on 12 rendered views of a textured vase (every photo
//! registered; cameras within 1° and 1.5 % of the rig after a similarity alignment of the
//! centres; the sparse points on the surface with the surface's colours; the binary model COLMAP
//! wrote, COLMAP's own text conversion of it and photofuse's text export read as the same
//! model), and, with fake `colmap` scripts, the driver's flow and its errors.
//!
//! Without COLMAP the real-COLMAP test fails under `CI=true` and prints a skip message
//! elsewhere; the other tests need no COLMAP.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use rayon::prelude::*;

use photofuse::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose, SfmPoints};
use photofuse::cloud::{Colors, PointCloud};
use photofuse::io::colmap::{ColmapFormat, read_colmap, write_colmap};
use photofuse::projection::PhotoImage;
use photofuse::sfm::evaluate::evaluate_cameras;
use photofuse::sfm::{SfmParams, SfmProgress, SfmStep, colmap_driver, run_colmap};
use photofuse::synthetic::Rng;
use photofuse::synthetic::textured::{TexturedSceneSpec, render, textured_scene, vase_radius};

use common::s;

fn save_png(img: &PhotoImage, path: &Path) {
    img.to_rgb8().save(path).unwrap();
}

/// True when the default `colmap` runs. Under `CI=true` a missing COLMAP is a failure.
fn colmap_or_skip(test: &str) -> bool {
    match colmap_driver::probe(&SfmParams::default().colmap_executable()) {
        Ok(_) => true,
        Err(e) if std::env::var("CI").as_deref() == Ok("true") => {
            panic!("{test}: COLMAP is required under CI=true (.ci/run installs it): {e}")
        }
        Err(e) => {
            eprintln!("skipping {test}: COLMAP is not available ({e})");
            false
        }
    }
}

/// `n` views of the vase `step_deg` apart in azimuth on a half ring, alternately 12° and 32°
/// above its middle (a photographer walking around one side of an object), 4.5 units away.
fn half_ring(n: usize, step_deg: f64, width: u32, height: u32) -> Vec<Camera> {
    let target = [0.0, 0.0, 0.95];
    let (distance, focal) = (4.5, 0.85 * width.min(height) as f64 * 4.5 / 2.3);
    (0..n)
        .map(|k| {
            let az = (k as f64 * step_deg).to_radians();
            let el = if k % 2 == 0 { 12f64 } else { 32f64 }.to_radians();
            let c = [distance * el.cos() * az.cos(), distance * el.cos() * az.sin(), target[2] + distance * el.sin()];
            let pose = Pose::look_at(c, target, [0.0, 0.0, 1.0]);
            let intrinsics = Intrinsics::centred(focal, width, height);
            Camera::new(format!("photo{k:02}.png"), width, height, intrinsics, Distortion::None, pose).unwrap()
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn real_colmap_recovers_the_rendered_views() {
    if !colmap_or_skip("real_colmap_recovers_the_rendered_views") {
        return;
    }
    // Cells half the default size: about 900 SIFT features per 640x480 view.
    let spec = TexturedSceneSpec { seed: 7, photos: 0, cell_size: 0.06, ..Default::default() };
    let scene = textured_scene(&spec);
    let truth = half_ring(12, 15.0, 640, 480);
    let d = tempfile::tempdir().unwrap();
    let (images, work) = (d.path().join("images"), d.path().join("work"));
    std::fs::create_dir_all(&images).unwrap();
    truth.par_iter().enumerate().for_each(|(k, camera)| {
        let mut rng = Rng::new(100 + k as u64);
        let img = render(camera, (&scene.points, &scene.faces), &scene.texture, 2, 1.0, 0.005, &mut rng);
        save_png(&img, &images.join(&camera.name));
    });

    // COLMAP's results vary a little between runs even with a seed (its thread pools); over
    // five runs: rotation max 0.32-0.50°, position max 0.28-0.35 % of the rig, focal 2.9-3.9 %
    // short (the object fills the middle of the frames, where focal length and distance trade).
    let params = SfmParams { seed: 1, ..Default::default() };
    let mut seen: Vec<SfmProgress> = Vec::new();
    let outcome = run_colmap(&images, &work, &params, &mut |p| seen.push(p)).unwrap();

    // Every photo registered, in one model.
    assert_eq!(outcome.registered.len(), truth.len(), "left out: {:?}", outcome.unregistered);
    assert!(outcome.unregistered.is_empty());
    assert_eq!(outcome.cameras.cameras.len(), truth.len());
    assert!(outcome.colmap_version.contains("COLMAP"), "{}", outcome.colmap_version);

    // Cameras against the truth after a similarity alignment of the centres.
    let e = evaluate_cameras(&outcome.cameras.cameras, &truth).unwrap();
    let (rot, pos, focal) = (e.rotation_deg(), e.position_pct(), e.focal_pct());
    eprintln!(
        "rendered half ring, 12 views 640x480: rotation error mean {:.4} max {:.4} deg; position error mean {:.4} max {:.4} % \
         of the rig ({:.3} units); focal error max {:.3} %; {} points, reprojection {:.3} px; times {:?}",
        rot.mean,
        rot.max,
        pos.mean,
        pos.max,
        e.rig_size,
        focal.max,
        outcome.points().len(),
        outcome.mean_reprojection_error_px.unwrap_or(f64::NAN),
        outcome.timings
    );
    assert!(rot.max < 1.0, "rotation errors {:?}", e.cameras);
    assert!(pos.max < 1.5, "position errors {:?}", e.cameras);
    assert!(focal.max < 5.0, "focal errors {:?}", e.cameras);
    assert!(outcome.mean_reprojection_error_px.unwrap() < 1.5);

    // The sparse points, moved into the truth's frame, lie on the vase and carry its colours.
    let pts = outcome.cameras.points.as_ref().unwrap();
    assert!(pts.cloud.len() > 500, "{} points", pts.cloud.len());
    let colors = outcome.colors();
    assert_eq!(colors.len(), pts.cloud.len());
    let t = &e.truth_from_recovered;
    let aligned: Vec<[f64; 3]> = pts.cloud.points.iter().map(|p| t.apply(p)).collect();
    let surface: Vec<f64> =
        aligned.iter().map(|p| (p[0].hypot(p[1]) - vase_radius(p[2].clamp(0.0, 2.0))).abs()).collect();
    let colour: Vec<f64> = aligned
        .iter()
        .zip(&colors)
        .map(|(p, c)| {
            let a = scene.texture.albedo(*p);
            (0..3).map(|k| (c[k] as f64 / 255.0 - a[k] as f64).abs()).fold(0.0, f64::max)
        })
        .collect();
    eprintln!(
        "sparse points: median distance to the surface {:.5}, median colour error {:.4}",
        median(surface.clone()),
        median(colour.clone())
    );
    // 0.025 is 1.25 % of the vase's height (the cameras' centres are within about 0.3 % of the rig).
    assert!(median(surface) < 0.025, "points off the surface");
    assert!(median(colour) < 0.05, "point colours are not the surface's");

    // Progress: the four steps in order, each ending done.
    let steps: Vec<SfmStep> = seen.iter().map(|p| p.step).collect();
    let order = [SfmStep::FeatureExtraction, SfmStep::Matching, SfmStep::Mapping, SfmStep::Import];
    let mut firsts = steps.clone();
    firsts.dedup();
    assert_eq!(firsts, order);
    for step in order {
        let last = seen.iter().rev().find(|p| p.step == step).unwrap();
        assert_eq!(last.done, last.total, "{step:?}");
        assert!(seen.iter().filter(|p| p.step == step).all(|p| p.done <= p.total));
    }

    // The work folder: COLMAP's binary model, our text model and PLY, the log; no temporary.
    for f in ["colmap.log", "database.db", "image_list.txt", "model/cameras.txt", "model/images.txt", "sparse.ply"] {
        assert!(work.join(f).is_file(), "{f}");
    }
    assert!(!work.join("masks").exists());
    let names: Vec<String> =
        std::fs::read_dir(&work).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");

    // The import: the binary model COLMAP wrote, the text COLMAP converts it to, and the text
    // photofuse wrote all read as the same cameras and points.
    let (binary, _) = read_colmap(&outcome.colmap_model_dir).unwrap();
    assert_eq!(binary, outcome.cameras);
    let txt = d.path().join("colmap_txt");
    std::fs::create_dir_all(&txt).unwrap();
    let status = Command::new(SfmParams::default().colmap_executable())
        .env("QT_QPA_PLATFORM", "offscreen")
        .args(["model_converter", "--input_path", s(&outcome.colmap_model_dir), "--output_path", s(&txt)])
        .args(["--output_type", "TXT"])
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    for (what, dir) in [("COLMAP's text", txt.as_path()), ("photofuse's text", outcome.model_dir.as_path())] {
        let (set, _) = read_colmap(dir).unwrap();
        assert_same_model(&set, &outcome.cameras, what);
    }
    let ply = photofuse::io::ply::read_ply(&outcome.points_ply).unwrap();
    assert_eq!(ply.cloud.points.len(), pts.cloud.len());
    assert_eq!(ply.cloud.colors, pts.cloud.colors);
    assert!(matches!(ply.cloud.colors, Some(Colors::Rgb8(_))));
}

/// Same cameras (names, sizes, intrinsics, poses) and points (positions, colours, track lengths)
/// to text precision.
fn assert_same_model(a: &CameraSet, b: &CameraSet, what: &str) {
    assert_eq!(a.cameras.len(), b.cameras.len(), "{what}");
    for (x, y) in a.cameras.iter().zip(&b.cameras) {
        assert_eq!((&x.name, x.width, x.height), (&y.name, y.width, y.height), "{what}");
        assert_eq!(x.distortion.radial_coefficients().is_some(), y.distortion.radial_coefficients().is_some());
        assert!((x.intrinsics.fx - y.intrinsics.fx).abs() < 1e-6 * y.intrinsics.fx, "{what}");
        let dr = (x.camera_from_world.rotation - y.camera_from_world.rotation).abs().max();
        let dt = (x.camera_from_world.translation - y.camera_from_world.translation).abs().max();
        assert!(dr < 1e-9 && dt < 1e-6, "{what}: {} differs by {dr} {dt}", x.name);
    }
    let (p, q) = (a.points.as_ref().unwrap(), b.points.as_ref().unwrap());
    assert_eq!(p.cloud.len(), q.cloud.len(), "{what}");
    assert_eq!(p.cloud.colors, q.cloud.colors, "{what}");
    for (u, v) in p.cloud.points.iter().zip(&q.cloud.points) {
        assert!((0..3).all(|k| (u[k] - v[k]).abs() < 1e-6 * (1.0 + v[k].abs())), "{what}: {u:?} {v:?}");
    }
    let lens = |s: &SfmPoints| s.tracks.iter().map(Vec::len).collect::<Vec<_>>();
    assert_eq!(lens(p), lens(q), "{what}");
}

// ---- The driver with fake COLMAPs: no COLMAP needed. ----

/// Writes `n` small grey PNGs `a.png`, `b.png`, ... (the first `odd` of them 40x30, the rest
/// 32x24).
fn photos(dir: &Path, n: usize, odd: usize) -> Vec<String> {
    std::fs::create_dir_all(dir).unwrap();
    (0..n)
        .map(|i| {
            let name = format!("{}.png", (b'a' + i as u8) as char);
            let (w, h) = if i < odd { (40, 30) } else { (32, 24) };
            image::RgbImage::from_pixel(w, h, image::Rgb([100, 110, 120])).save(dir.join(&name)).unwrap();
            name
        })
        .collect()
}

/// A shell script `dir/name` that answers `help` like COLMAP and runs `body` (sh `case` arms on "$cmd")
/// for the steps; `$out` is the value of `--output_path`.
fn fake_colmap(dir: &Path, name: &str, body: &str) -> PathBuf {
    let path = dir.join(name);
    let script = format!(
        "#!/bin/sh\ncmd=$1; shift\nout=\nwhile [ $# -gt 0 ]; do [ \"$1\" = --output_path ] && out=$2; shift; done\n\
         case \"$cmd\" in\n  help) echo 'COLMAP 3.8 -- fake for photofuse tests';;\n{body}\n  *) echo \"fake $cmd\";;\nesac\n"
    );
    common::write_executable(&path, &script);
    path
}

/// The fake tools run even while other threads fork children without pause: 200 scripts
/// written by `write_executable` and run at once, beside 8 threads spawning `true` in a loop,
/// never meet ETXTBSY. (Written with `std::fs::write` and `set_permissions` instead, 20 of
/// 1000 such runs failed with "Text file busy" on a shared two-core machine.)
#[test]
fn scripts_written_while_other_threads_spawn_always_run() {
    let d = tempfile::tempdir().unwrap();
    let stop = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|scope| {
        for _ in 0..8 {
            scope.spawn(|| {
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    Command::new("true").status().unwrap();
                }
            });
        }
        let mut failures = Vec::new();
        for k in 0..200 {
            let path = d.path().join(format!("tool{k}"));
            common::write_executable(&path, "#!/bin/sh\nexit 0\n");
            match Command::new(&path).status() {
                Ok(status) if status.success() => {}
                other => failures.push(format!("{}: {other:?}", path.display())),
            }
        }
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        assert!(failures.is_empty(), "{} of 200 runs failed:\n{}", failures.len(), failures.join("\n"));
    });
}

/// A model of the photos `names` (ring cameras renamed), with three coloured points.
fn model_of(names: &[String], dir: &Path) {
    let cameras: Vec<Camera> = photofuse::synthetic::textured::ring_cameras(names.len(), 32, 24)
        .into_iter()
        .zip(names)
        .map(|(mut c, n)| {
            c.name = n.clone();
            c
        })
        .collect();
    let points = vec![[0.0, 0.0, 0.5], [0.1, 0.2, 1.0], [-0.2, 0.1, 1.5]];
    let tracks = points
        .iter()
        .map(|p| cameras.iter().enumerate().filter_map(|(k, c)| Some((k as u32, c.project(*p)?))).collect())
        .collect();
    let cloud = PointCloud {
        points,
        normals: None,
        colors: Some(Colors::Rgb8(vec![[200, 10, 10], [10, 200, 10], [10, 10, 200]])),
    };
    let set = CameraSet { cameras, points: Some(SfmPoints { cloud, tracks }) };
    write_colmap(dir, &set, ColmapFormat::Binary).unwrap();
}

fn params_with(colmap: &Path) -> SfmParams {
    SfmParams { colmap: Some(colmap.to_path_buf()), ..Default::default() }
}

#[test]
fn fake_colmap_flow_imports_the_model_and_replaces_outputs_whole() {
    let d = tempfile::tempdir().unwrap();
    let (images, work, model) = (d.path().join("images"), d.path().join("work"), d.path().join("model_src"));
    let names = photos(&images, 4, 0);
    model_of(&names, &model);
    let exe = fake_colmap(
        d.path(),
        "colmap-ok",
        &format!("  mapper) mkdir -p \"$out/0\" && cp {}/* \"$out/0/\";;", s(&model)),
    );
    let mut steps = Vec::new();
    let o = run_colmap(&images, &work, &params_with(&exe), &mut |p| steps.push(p.step)).unwrap();
    assert_eq!(o.registered, names);
    assert_eq!(o.points().len(), 3);
    assert_eq!(o.colors()[1], [10, 200, 10]);
    assert!(steps.contains(&SfmStep::Import));
    let log = std::fs::read_to_string(work.join("colmap.log")).unwrap();
    for arg in ["feature_extractor", "--SiftExtraction.use_gpu 0", "--ImageReader.single_camera 1", "SIMPLE_RADIAL"] {
        assert!(log.contains(arg), "{arg} not in the log:\n{log}");
    }
    assert!(log.contains("exhaustive_matcher") && log.contains("--SiftMatching.use_gpu 0") && log.contains("mapper"));
    assert_eq!(std::fs::read_to_string(work.join("image_list.txt")).unwrap(), "a.png\nb.png\nc.png\nd.png\n");

    // A later run that fails leaves the earlier outputs as they were and no temporary folder.
    let before = std::fs::read(work.join("model/images.txt")).unwrap();
    let failing = fake_colmap(d.path(), "colmap-fails", "  mapper) echo 'mapper broke' >&2; exit 2;;");
    let e = run_colmap(&images, &work, &params_with(&failing), &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("colmap mapper` failed") && e.contains("mapper broke") && e.contains("colmap.log"), "{e}");
    assert_eq!(std::fs::read(work.join("model/images.txt")).unwrap(), before);
    assert!(work.join("sparse.ply").is_file() && work.join("sparse/0/cameras.bin").is_file());
    assert!(!work.join(".photofuse-sfm.tmp").exists());

    // With --separate-cameras the extractor is told so.
    let p = SfmParams { single_camera: false, ..params_with(&exe) };
    run_colmap(&images, &work, &p, &mut |_| {}).unwrap();
    let log = std::fs::read_to_string(work.join("colmap.log")).unwrap();
    assert!(log.contains("--ImageReader.single_camera 0"), "{log}");
}

#[test]
fn too_few_registered_photos_are_named() {
    let d = tempfile::tempdir().unwrap();
    let (images, work, model) = (d.path().join("images"), d.path().join("work"), d.path().join("model_src"));
    let names = photos(&images, 6, 0);
    model_of(&names[1..3], &model);
    let exe = fake_colmap(
        d.path(),
        "colmap-ok",
        &format!("  mapper) mkdir -p \"$out/0\" && cp {}/* \"$out/0/\";;", s(&model)),
    );
    let e = run_colmap(&images, &work, &params_with(&exe), &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("registered only 2 of 6 photos"), "{e}");
    assert!(e.contains("left out: a.png, d.png, e.png, f.png"), "{e}");
    assert!(!work.join("model").exists() && !work.join("sparse.ply").exists(), "nothing is half-written");
    // A mapper that builds no model at all.
    let none = fake_colmap(d.path(), "colmap-no-model", "  mapper) echo 'No good initial image pair found.';;");
    let e = run_colmap(&images, &work, &params_with(&none), &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("registered 0 of 6 photos") && e.contains("No good initial image pair"), "{e}");
}

// ---- The CLI's errors on bad input. ----

fn photofuse_with_colmap(colmap: &str, args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_photofuse"))
        .env("PHOTOFUSE_COLMAP", colmap)
        .arg("--quiet")
        .args(args)
        .output()
        .unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn missing_colmap_says_how_to_install_it() {
    let d = tempfile::tempdir().unwrap();
    let images = d.path().join("images");
    photos(&images, 3, 0);
    let work = d.path().join("work");
    let (ok, err) =
        photofuse_with_colmap("/nonexistent/bin/colmap", &["sfm", "--images", s(&images), "--out", s(&work)]);
    assert!(!ok);
    assert!(err.contains("/nonexistent/bin/colmap") && err.contains("apt-get install -y colmap"), "{err}");
    assert!(!work.exists(), "no work folder is made before COLMAP is found");
}

#[test]
fn bad_photo_folders_are_named() {
    let d = tempfile::tempdir().unwrap();
    let exe = fake_colmap(d.path(), "colmap", "");
    let work = d.path().join("work");
    let empty = d.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    std::fs::write(empty.join("notes.txt"), "not a photo").unwrap();
    let (ok, err) = photofuse_with_colmap(s(&exe), &["sfm", "--images", s(&empty), "--out", s(&work)]);
    assert!(!ok && err.contains("no photos") && err.contains(s(&empty)), "{err}");

    let mixed = d.path().join("mixed");
    photos(&mixed, 4, 1);
    let (ok, err) = photofuse_with_colmap(s(&exe), &["sfm", "--images", s(&mixed), "--out", s(&work)]);
    assert!(!ok && err.contains("b.png is 32x24 but a.png is 40x30"), "{err}");
    assert!(err.contains("--separate-cameras"), "{err}");

    let missing = d.path().join("no-such-folder");
    let (ok, err) = photofuse_with_colmap(s(&exe), &["sfm", "--images", s(&missing), "--out", s(&work)]);
    assert!(!ok && err.contains("no-such-folder"), "{err}");

    // A work folder that cannot be made (its parent is a file).
    let file = d.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let good = d.path().join("good");
    photos(&good, 3, 0);
    let (ok, err) = photofuse_with_colmap(s(&exe), &["sfm", "--images", s(&good), "--out", s(&file.join("work"))]);
    assert!(!ok && err.contains("cannot write the work folder") && err.contains("a-file"), "{err}");
}
