//! `photofuse colorize` with local correction, files in and PLY out: the textured vase of
//! `synthetic::textured`, its photos written as PNG with alpha masks, the cameras disturbed and
//! written as a COLMAP model. The corrected PLY must be closer to the true albedo than the
//! plain blend, carry the displacement field, and `--report` must write its crops.

use std::path::Path;

use photofuse::camera::CameraSet;
use photofuse::io::cameras::write_camera_set;
use photofuse::io::ply::{PlyData, read_ply, write_ply};
use photofuse::synthetic::textured::{CameraErrors, TexturedScene, TexturedSceneSpec, disturb_cameras, textured_scene};
use photofuse::{Colors, PointCloud};

mod common;
use common::{photofuse, s, write_masked_photos};

fn write_scene(dir: &Path) -> TexturedScene {
    let scene = textured_scene(&TexturedSceneSpec { n_theta: 256, n_z: 192, photos: 12, ..Default::default() });
    let truth: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let cameras = disturb_cameras(&truth, &CameraErrors::default());
    std::fs::create_dir_all(dir.join("model")).unwrap();
    write_camera_set(&dir.join("model"), &CameraSet { cameras, points: None }).unwrap();
    write_masked_photos(&dir.join("photos"), &scene.photos);
    let mut cloud = PointCloud::from_points(scene.points.clone());
    cloud.normals = Some(scene.normals.clone());
    write_ply(&dir.join("scan.ply"), &PlyData { cloud, faces: scene.faces.clone(), ..Default::default() }).unwrap();
    scene
}

fn psnr(scene: &TexturedScene, ply: &PlyData) -> f64 {
    let Some(Colors::Rgb8(colors)) = &ply.cloud.colors else { panic!("no 8-bit colours") };
    let seen = &ply.scalars.iter().find(|f| f.name == "scalar_n_photos").unwrap().values;
    let (mut sum, mut n) = (0.0, 0);
    for ((c, a), &k) in colors.iter().zip(&scene.albedo).zip(seen) {
        if k > 0.0 {
            sum += (0..3).map(|ch| (c[ch] as f64 / 255.0 - a[ch] as f64).powi(2)).sum::<f64>();
            n += 3;
        }
    }
    10.0 * (n as f64 / sum).log10()
}

#[test]
fn consensus_correction_from_files_beats_the_blend_and_reports() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path());
    let base = |out: &Path| {
        vec![
            "colorize".to_string(),
            "--quiet".into(),
            "--scan".into(),
            s(&dir.path().join("scan.ply")).into(),
            "--cameras".into(),
            s(&dir.path().join("model")).into(),
            "--images".into(),
            s(&dir.path().join("photos")).into(),
            "--out".into(),
            s(out).into(),
        ]
    };
    let run = |args: Vec<String>| {
        let refs: Vec<&str> = args.iter().map(|a| a.as_str()).collect();
        photofuse(&refs)
    };
    let plain = dir.path().join("plain.ply");
    let mut args = base(&plain);
    args.push("--no-correction".into());
    let (ok, _, stderr) = run(args);
    assert!(ok, "{stderr}");
    let corrected = dir.path().join("corrected.ply");
    let report = dir.path().join("report");
    let mut args = base(&corrected);
    args.extend(["--report".to_string(), s(&report).to_string()]);
    let (ok, stdout, stderr) = run(args);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("correction consensus:") && stdout.contains("report: 4"), "{stdout}");
    let (a, b) = (read_ply(&plain).unwrap(), read_ply(&corrected).unwrap());
    let (pa, pb) = (psnr(&scene, &a), psnr(&scene, &b));
    println!("blend {pa:.2} dB, corrected {pb:.2} dB");
    assert!(pb > pa + 6.0, "blend {pa:.2} dB, corrected {pb:.2} dB");
    let d = &b.scalars.iter().find(|f| f.name == "scalar_displacement_px").expect("displacement field").values;
    let mean = d.iter().sum::<f32>() / d.len() as f32;
    assert!(mean > 1.0, "mean displacement {mean}");
    assert!(a.scalars.iter().all(|f| f.name != "scalar_displacement_px"));
    let crops: Vec<_> = std::fs::read_dir(&report).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(crops.len(), 4, "{crops:?}");
    for c in &crops {
        let img = image::open(c).unwrap();
        assert!(img.width() > 2 * img.height() && img.height() >= 256, "{c:?}: {}x{}", img.width(), img.height());
    }
    // A mode that does not exist, and a block that cannot be centred, are named.
    for (flag, value, needle) in [("--correction", "sharpen", "sharpen"), ("--block", "8", "block_px")] {
        let out = dir.path().join("never.ply");
        let mut args = base(&out);
        args.extend([flag.to_string(), value.to_string()]);
        let (ok, _, stderr) = run(args);
        assert!(!ok && stderr.contains(needle), "{stderr}");
        assert!(!out.exists());
    }
}
