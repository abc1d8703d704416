//! `photofuse run` end to end: a textured vase with relief rendered in the test (photos, masks,
//! scan), then the binary's whole pipeline (equalise, COLMAP SfM, SICP, projection with
//! correction) from the files alone; the coloured PLY is compared with the true albedo. Also the
//! run's bad inputs. Needs Debian's `colmap` (CI installs it; under CI=true its absence fails).

use std::path::Path;

use photofuse::camera::{CameraSet, SfmPoints};
use photofuse::io::cameras::write_camera_set;
use photofuse::io::ply::{PlyData, read_ply};
use photofuse::pipeline::demo::{DemoSpec, psnr, write_demo_inputs};
use photofuse::{Colors, PointCloud};

mod common;
use common::{photofuse, s};

fn colmap_or_skip(test: &str) -> bool {
    let found = std::process::Command::new("colmap").arg("help").output().is_ok();
    if !found && std::env::var("CI").as_deref() == Ok("true") {
        panic!("{test}: COLMAP is required under CI=true (.ci/run installs it)");
    }
    if !found {
        eprintln!("skipping {test}: colmap is not installed");
    }
    found
}

fn colours(ply: &PlyData) -> (Vec<[f32; 3]>, Vec<u16>) {
    let Some(Colors::Rgb8(c)) = &ply.cloud.colors else { panic!("no 8-bit colours") };
    let seen = &ply.scalars.iter().find(|f| f.name == "scalar_n_photos").expect("scalar_n_photos").values;
    (c.iter().map(|v| v.map(|x| x as f32 / 255.0)).collect(), seen.iter().map(|&k| k as u16).collect())
}

#[test]
fn run_colours_a_scan_from_uncalibrated_photos() {
    if !colmap_or_skip("run_colours_a_scan_from_uncalibrated_photos") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let inputs =
        write_demo_inputs(&dir.path().join("input"), &DemoSpec { width: 640, height: 480, ..Default::default() })
            .unwrap();
    let out = dir.path().join("result");
    let (ok, stdout, stderr) = photofuse(&[
        "run",
        "--quiet",
        "--images",
        s(&inputs.photos),
        "--masks",
        s(&inputs.masks),
        "--scan",
        s(&inputs.scan),
        "--out",
        s(&out),
        "--json",
    ]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).expect("--json prints the summary");
    assert_eq!(summary["registered_photos"], 24, "{stdout}");
    // Each camera's SfM support: the triangulated observations COLMAP gave it.
    let support: Vec<u64> = summary["sfm_support"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(support.len(), 24, "{stdout}");
    assert!(support.iter().all(|&k| k > 0), "{support:?}");
    assert!(summary["near_fraction"].as_f64().unwrap() > 0.9, "{stdout}");
    for f in ["coloured.ply", "project.mlp", "report.html", "run.json", "transform.json", "cameras/images.txt"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    for f in ["registration_distances.png", "coarse_candidates.png", "sicp_iterations.png", "thumbs/photo_0000.png"] {
        assert!(out.join("report").join(f).exists(), "report/{f} missing");
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("crop_00_") && html.contains("Settings") && html.contains("COLMAP"), "{html}");
    let ply = read_ply(&out.join("coloured.ply")).unwrap();
    let (c, seen) = colours(&ply);
    let p = psnr(&c, &inputs.scene.albedo, &seen);
    println!("run: PSNR {p:.2} dB against the true albedo");
    // SfM cameras carry sub-pixel to pixel errors; the blend with the true cameras reaches about
    // 26 dB on this finer texture.
    assert!(p > 22.0, "PSNR {p:.2} dB");
    assert!(seen.iter().filter(|&&k| k > 0).count() > ply.cloud.points.len() * 9 / 10);
}

#[test]
fn bad_inputs_stop_the_run_with_a_clear_message_and_no_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let inputs = write_demo_inputs(
        &dir.path().join("input"),
        &DemoSpec { photos: 4, width: 320, height: 240, ..Default::default() },
    )
    .unwrap();
    let run = |extra: &[&str], out: &Path| {
        let mut args = vec!["run", "--quiet", "--scan", s(&inputs.scan), "--out", s(out)];
        args.extend_from_slice(extra);
        photofuse(&args)
    };
    // A folder with no photos.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = dir.path().join("out1");
    let (ok, _, err) = run(&["--images", s(&empty)], &out);
    assert!(!ok && err.contains("empty") && err.to_lowercase().contains("photo"), "{err}");
    assert!(!out.join("coloured.ply").exists());

    // An output folder that cannot be made (a file is in the way).
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, b"x").unwrap();
    let (ok, _, err) = run(&["--images", s(&inputs.photos)], &blocker.join("out"));
    assert!(!ok && err.contains("file/out") && err.contains("nothing was written"), "{err}");
    assert_eq!(std::fs::read(&blocker).unwrap(), b"x");

    // Cameras whose points are another object (a solid block of points, not a surface): too few
    // land on the scan after SICP to trust the pose, so the run stops with the figures and
    // colours nothing.
    let mut rng = photofuse::synthetic::Rng::new(5);
    let blob: Vec<[f64; 3]> =
        (0..3000).map(|_| [rng.range(-9.0, 9.0), rng.range(-9.0, 9.0), rng.range(-9.0, 9.0)]).collect();
    let points = SfmPoints { tracks: vec![Vec::new(); blob.len()], cloud: PointCloud::from_points(blob) };
    let model = dir.path().join("model");
    std::fs::create_dir_all(&model).unwrap();
    write_camera_set(&model, &CameraSet { cameras: inputs.cameras.clone(), points: Some(points) }).unwrap();
    let out = dir.path().join("out2");
    let (ok, _, err) = run(&["--images", s(&inputs.photos), "--cameras", s(&model)], &out);
    assert!(!ok && err.contains("within 1 %") && err.contains("nothing was coloured"), "{err}");
    assert!(!out.join("coloured.ply").exists() && !out.join("report.html").exists());

    // The same cameras with the right transform given: the run goes through without SfM/SICP.
    let out = dir.path().join("out3");
    let (ok, stdout, err) =
        run(&["--images", s(&inputs.photos), "--cameras", s(&model), "--cameras-in-scan-frame"], &out);
    assert!(ok, "{err}");
    assert!(stdout.contains("coloured"), "{stdout}");
    let (c, seen) = colours(&read_ply(&out.join("coloured.ply")).unwrap());
    assert!(psnr(&c, &inputs.scene.albedo, &seen) > 15.0);
}
