//! Same input, same bytes: `photofuse register`, `colorize` (every correction mode) and `run`
//! (with `--cameras` and `--transform`) write byte-identical files with `RAYON_NUM_THREADS` 1, 2
//! and 4. Each command writes to the same path every time (moved aside after each run), so that
//! outputs that name their own folder compare too; only the wall-clock seconds (`run.json`'s
//! `times`, `report.html`'s stage times table) may differ, and everything else in them must not.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{Rotation3, Vector3};
use photofuse::camera::CameraSet;
use photofuse::io::cameras::write_camera_set;
use photofuse::io::ply::{PlyData, write_ply};
use photofuse::io::transform_json::{TransformFile, write_transform};
use photofuse::synthetic::textured::{CameraErrors, TexturedSceneSpec, disturb_cameras, textured_scene};
use photofuse::transform::Similarity;
use photofuse::{Colors, PointCloud};

mod common;
use common::write_masked_photos;

const THREADS: [&str; 3] = ["1", "2", "4"];

/// Runs the binary with `RAYON_NUM_THREADS=threads`; panics with its stderr on failure.
fn photofuse_with_threads(threads: &str, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_photofuse"))
        .env("RAYON_NUM_THREADS", threads)
        .args(args)
        .output()
        .expect("run photofuse");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "photofuse {args:?} with {threads} threads failed: {stderr}");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// Every file under `root`, by relative path, with its bytes.
fn files_under(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(root).unwrap().to_path_buf(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// `report.html` without its table of stage times (wall-clock seconds).
fn without_stage_times(bytes: &[u8]) -> String {
    let html = String::from_utf8(bytes.to_vec()).expect("report.html is UTF-8");
    let start = html.find("<h2>Stage times</h2>").expect("report.html has its stage times");
    let end = start + html[start..].find("</table>").expect("the stage times table ends");
    format!("{}{}", &html[..start], &html[end..])
}

/// `run.json` without its wall-clock `times`.
fn without_times(bytes: &[u8]) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(bytes).expect("run.json is JSON");
    let times = v.as_object_mut().expect("an object").remove("times");
    assert!(times.is_some(), "run.json has `times`");
    v
}

fn assert_same_trees(a: &BTreeMap<PathBuf, Vec<u8>>, b: &BTreeMap<PathBuf, Vec<u8>>, what: &str) {
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>(), "{what}: different files");
    for (path, bytes) in a {
        let other = &b[path];
        if path == Path::new("run.json") {
            assert_eq!(without_times(bytes), without_times(other), "{what}: run.json differs (beyond `times`)");
        } else if path == Path::new("report.html") {
            assert_eq!(without_stage_times(bytes), without_stage_times(other), "{what}: report.html differs");
        } else {
            assert!(bytes == other, "{what}: {} differs ({} vs {} bytes)", path.display(), bytes.len(), other.len());
        }
    }
}

#[test]
fn register_colorize_and_run_write_the_same_bytes_on_1_2_and_4_threads() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A small textured vase: 96 x 72 vertices, 6 photos of 240 x 180.
    let scene = textured_scene(&TexturedSceneSpec {
        n_theta: 96,
        n_z: 72,
        photos: 6,
        width: 240,
        height: 180,
        supersample: 1,
        cell_size: 0.2,
        ..Default::default()
    });
    let truth: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    // Cameras off by a few pixels, so that the correction has something to do; and the same
    // cameras in another frame (an SfM-like one) for `run --transform`.
    let cameras = disturb_cameras(&truth, &CameraErrors::default());
    let scan_from_sfm =
        Similarity::new(2.5, Rotation3::from_euler_angles(0.4, -0.3, 1.2).into_inner(), Vector3::new(0.75, -1.5, 0.25));
    let sfm_from_scan = scan_from_sfm.inverse();
    let set = CameraSet { cameras, points: None };
    let model = d.join("model");
    std::fs::create_dir_all(&model).unwrap();
    write_camera_set(&model, &set).unwrap();
    let sfm_model = d.join("sfm_model");
    std::fs::create_dir_all(&sfm_model).unwrap();
    write_camera_set(&sfm_model, &set.transformed(&sfm_from_scan)).unwrap();
    let transform = d.join("scan_from_sfm.json");
    write_transform(&transform, &TransformFile::from_similarity(&scan_from_sfm)).unwrap();

    let photos = d.join("photos");
    write_masked_photos(&photos, &scene.photos);
    let mut cloud = PointCloud::from_points(scene.points.clone());
    cloud.normals = Some(scene.normals.clone());
    let scan = d.join("scan.ply");
    write_ply(&scan, &PlyData { cloud, faces: scene.faces.clone(), ..Default::default() }).unwrap();
    // An SfM-like cloud for `register`: every 5th scan vertex, in the SfM frame.
    let sfm_points: Vec<[f64; 3]> = scene.points.iter().step_by(5).map(|p| sfm_from_scan.apply(p)).collect();
    let sfm = d.join("sfm.ply");
    write_ply(&sfm, &PlyData { cloud: PointCloud::from_points(sfm_points), ..Default::default() }).unwrap();

    // register
    let mut first: Option<BTreeMap<PathBuf, Vec<u8>>> = None;
    let out = d.join("register_out");
    for t in THREADS {
        std::fs::create_dir_all(&out).unwrap();
        let (json, moved) = (out.join("t.json"), out.join("moved.ply"));
        let args = [
            "register",
            "--quiet",
            "--source",
            s(&sfm),
            "--target",
            s(&scan),
            "--out-transform",
            s(&json),
            "--out",
            s(&moved),
        ];
        photofuse_with_threads(t, &args);
        let files = files_under(&out);
        assert_eq!(files.len(), 2);
        std::fs::rename(&out, d.join(format!("register_{t}"))).unwrap();
        match &first {
            None => first = Some(files),
            Some(f) => assert_same_trees(f, &files, &format!("register, {t} threads")),
        }
    }
    // The registration found the map (so the comparison is of real work).
    let found = photofuse::io::transform_json::read_transform(&d.join("register_1/t.json")).unwrap();
    assert!((found.scale / scan_from_sfm.scale - 1.0).abs() < 0.01, "scale {}", found.scale);

    // colorize, every correction mode
    for mode in ["off", "paper", "consensus"] {
        let mut first: Option<Vec<u8>> = None;
        let out = d.join("coloured.ply");
        for t in THREADS {
            let args = [
                "colorize",
                "--quiet",
                "--scan",
                s(&scan),
                "--cameras",
                s(&model),
                "--images",
                s(&photos),
                "--correction",
                mode,
                "--out",
                s(&out),
            ];
            photofuse_with_threads(t, &args);
            let bytes = std::fs::read(&out).unwrap();
            std::fs::rename(&out, d.join(format!("coloured_{mode}_{t}.ply"))).unwrap();
            match &first {
                None => first = Some(bytes),
                Some(f) => assert!(f == &bytes, "colorize --correction {mode}: {t} threads differ from 1"),
            }
        }
        // Something was coloured.
        let ply = photofuse::io::ply::read_ply(&d.join(format!("coloured_{mode}_1.ply"))).unwrap();
        let Some(Colors::Rgb8(c)) = &ply.cloud.colors else { panic!("no colours") };
        assert!(c.iter().filter(|v| **v != [0, 0, 0]).count() > c.len() / 3, "{mode}: too few points coloured");
        if mode != "off" {
            let moved = ply.scalars.iter().find(|f| f.name == "scalar_displacement_px").expect("a displacement field");
            // The correction moves pixels here (the comparison pins the correction, not an idle one).
            let mean = moved.values.iter().map(|&d| d as f64).sum::<f64>() / moved.values.len() as f64;
            assert!(mean > 0.3, "{mode}: mean displacement {mean} px");
        }
    }
    // colorize tile by tile with the consensus: the fit sees every vertex, so on any thread
    // count the merged PLY is the in-memory one, byte for byte.
    let memory = std::fs::read(d.join("coloured_consensus_1.ply")).unwrap();
    for t in THREADS {
        let out = d.join(format!("tiled_{t}.ply"));
        let work = d.join(format!("tiles_{t}"));
        let args = [
            "colorize",
            "--quiet",
            "--scan",
            s(&scan),
            "--cameras",
            s(&model),
            "--images",
            s(&photos),
            "--tile-points",
            "3000",
            "--work-dir",
            s(&work),
            "--out",
            s(&out),
        ];
        photofuse_with_threads(t, &args);
        assert!(work.join("fit.json").is_file(), "{t} threads: not tiled");
        assert!(std::fs::read(&out).unwrap() == memory, "colorize tiled, {t} threads: not the in-memory bytes");
    }

    // run, with the cameras in the SfM frame and the transform onto the scan
    let mut first: Option<BTreeMap<PathBuf, Vec<u8>>> = None;
    let out = d.join("result");
    for t in THREADS {
        let args = [
            "run",
            "--quiet",
            "--images",
            s(&photos),
            "--scan",
            s(&scan),
            "--cameras",
            s(&sfm_model),
            "--transform",
            s(&transform),
            "--out",
            s(&out),
        ];
        photofuse_with_threads(t, &args);
        let files = files_under(&out);
        assert!(files.contains_key(Path::new("coloured.ply")) && files.contains_key(Path::new("project.mlp")));
        std::fs::rename(&out, d.join(format!("result_{t}"))).unwrap();
        match &first {
            None => first = Some(files),
            Some(f) => assert_same_trees(f, &files, &format!("run, {t} threads")),
        }
    }
}
