//! The `photofuse` binary end to end: register, cameras convert / transform, and its errors.

use nalgebra::{Rotation3, Vector3};
use photofuse::PointCloud;
use photofuse::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose};
use photofuse::io::cameras::{read_camera_set, write_camera_set};
use photofuse::io::ply::{PlyData, write_ply};
use photofuse::io::transform_json::{TransformFile, read_transform, write_transform};
use photofuse::synthetic::{RegistrationSceneSpec, registration_scene, transform_error};
use photofuse::transform::Similarity;

mod common;
use common::{photofuse, s};

#[test]
fn register_writes_the_transform_and_the_moved_cloud() {
    let dir = tempfile::tempdir().unwrap();
    let scene = registration_scene(&RegistrationSceneSpec {
        seed: 21,
        target_points: 60_000,
        source_points: 6_000,
        ..Default::default()
    });
    let ply = |pts: &[[f64; 3]]| PlyData { cloud: PointCloud::from_points(pts.to_vec()), ..Default::default() };
    let (src, tgt) = (dir.path().join("sfm.ply"), dir.path().join("scan.ply"));
    write_ply(&src, &ply(&scene.source)).unwrap();
    write_ply(&tgt, &ply(&scene.target)).unwrap();
    let (json, moved) = (dir.path().join("t.json"), dir.path().join("moved.ply"));
    let (ok, stdout, stderr) = photofuse(&[
        "register",
        "--quiet",
        "--source",
        s(&src),
        "--target",
        s(&tgt),
        "--out-transform",
        s(&json),
        "--out",
        s(&moved),
    ]);
    assert!(ok, "{stderr}");
    assert_eq!(stdout.lines().count(), 1, "one summary line: {stdout}");
    assert!(stdout.starts_with("registered: scale"), "{stdout}");
    let t = read_transform(&json).unwrap();
    let e = transform_error(&t, &scene.target_from_source, &scene.source, scene.target_diagonal);
    assert!(e.rotation_deg < 0.5 && e.scale_rel < 0.005 && e.translation_rel < 0.005, "{e:?}");
    let text = std::fs::read_to_string(&json).unwrap();
    for key in
        ["\"scale\"", "\"rotation\"", "\"translation\"", "\"rmse\"", "\"fitness\"", "\"iterations\"", "\"stop_reason\""]
    {
        assert!(text.contains(key), "{key} missing from {text}");
    }
    let moved = photofuse::io::ply::read_ply(&moved).unwrap();
    let expect = t.apply(&scene.source[10]);
    let got = moved.cloud.points[10];
    assert!((0..3).all(|k| (got[k] - expect[k]).abs() < 1e-3 * scene.target_diagonal));

    // Bad input: a missing file, named; a truncated PLY, named; no output file left behind.
    let (ok, _, stderr) = photofuse(&["register", "--source", "/nonexistent/a.ply", "--target", s(&tgt)]);
    assert!(!ok && stderr.contains("/nonexistent/a.ply"), "{stderr}");
    let bytes = std::fs::read(&src).unwrap();
    let cut = dir.path().join("cut.ply");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out2 = dir.path().join("never.json");
    let (ok, _, stderr) =
        photofuse(&["register", "--source", s(&cut), "--target", s(&tgt), "--out-transform", s(&out2)]);
    assert!(!ok && stderr.contains("cut.ply") && stderr.contains("truncated"), "{stderr}");
    assert!(!out2.exists());
}

fn camera_set() -> CameraSet {
    let cameras = (0..4)
        .map(|i| {
            let a = i as f64 * 1.3;
            let pose = Pose::look_at([4.0 * a.cos(), 4.0 * a.sin(), 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
            Camera::new(format!("img_{i}.jpg"), 640, 480, Intrinsics::centred(600.0, 640, 480), Distortion::None, pose)
                .unwrap()
        })
        .collect();
    CameraSet { cameras, points: None }
}

#[test]
fn cameras_convert_and_transform() {
    let dir = tempfile::tempdir().unwrap();
    let set = camera_set();
    let colmap = dir.path().join("model");
    std::fs::create_dir_all(&colmap).unwrap();
    write_camera_set(&colmap, &set).unwrap();

    let mlp = dir.path().join("project.mlp");
    let (ok, stdout, stderr) = photofuse(&["cameras", "convert", s(&colmap), s(&mlp)]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("converted 4 cameras"), "{stdout}");
    let (back, _) = read_camera_set(&mlp).unwrap();
    let x = [0.1, -0.2, 0.3];
    for (a, b) in set.cameras.iter().zip(&back.cameras) {
        let (pa, pb) = (a.project(x).unwrap(), b.project(x).unwrap());
        // MeshLab stores cameras in single precision.
        assert!((pa[0] - pb[0]).abs() < 1e-3 && (pa[1] - pb[1]).abs() < 1e-3, "{pa:?} vs {pb:?}");
    }

    // Transform: each camera sees the moved point where it saw the original.
    let t =
        Similarity::new(2.5, Rotation3::from_euler_angles(0.3, -0.2, 1.1).into_inner(), Vector3::new(10.0, -4.0, 2.0));
    let tj = dir.path().join("t.json");
    write_transform(&tj, &TransformFile::from_similarity(&t)).unwrap();
    let moved_dir = dir.path().join("moved");
    std::fs::create_dir_all(&moved_dir).unwrap();
    let (ok, stdout, stderr) = photofuse(&["cameras", "transform", s(&colmap), "--transform", s(&tj), s(&moved_dir)]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("moved 4 cameras"), "{stdout}");
    let (moved, _) = read_camera_set(&moved_dir).unwrap();
    for (a, b) in set.cameras.iter().zip(&moved.cameras) {
        let (pa, pb) = (a.project(x).unwrap(), b.project(t.apply(&x)).unwrap());
        assert!((pa[0] - pb[0]).abs() < 1e-6 && (pa[1] - pb[1]).abs() < 1e-6, "{pa:?} vs {pb:?}");
    }

    // Errors name the file.
    let (ok, _, stderr) = photofuse(&["cameras", "convert", s(&dir.path().join("nothing_here")), s(&mlp)]);
    assert!(!ok && stderr.contains("nothing_here"), "{stderr}");
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"scale\": 0}").unwrap();
    let (ok, _, stderr) = photofuse(&["cameras", "transform", s(&colmap), "--transform", s(&bad), s(&moved_dir)]);
    assert!(!ok && stderr.contains("bad.json"), "{stderr}");
}
