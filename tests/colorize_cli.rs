//! `photofuse colorize` end to end on a generated scene: a square mesh seen from above by one
//! camera whose photo is red on the left half and blue on the right, plus the job's errors.

use std::path::Path;

use photofuse::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose};
use photofuse::io::cameras::write_camera_set;
use photofuse::io::ply::{PlyData, read_ply, write_ply};
use photofuse::{Colors, PointCloud};

mod common;
use common::{photofuse, s};

/// A 41 x 41 grid on z = 0 over [-1, 1]², two triangles per cell.
fn square() -> PlyData {
    let n = 41;
    let points: Vec<[f64; 3]> = (0..n * n)
        .map(|i| [-1.0 + 2.0 * (i % n) as f64 / (n - 1) as f64, -1.0 + 2.0 * (i / n) as f64 / (n - 1) as f64, 0.0])
        .collect();
    let mut faces = Vec::new();
    for r in 0..n - 1 {
        for c in 0..n - 1 {
            let i = (r * n + c) as u32;
            faces.push([i, i + 1, i + n as u32]);
            faces.push([i + 1, i + n as u32 + 1, i + n as u32]);
        }
    }
    PlyData { cloud: PointCloud::from_points(points), faces, ..Default::default() }
}

fn scene(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let (w, h) = (320u32, 240u32);
    // Looking straight down from z = 3; image x grows with world x.
    let pose = Pose::look_at([0.0, 0.0, 3.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    let camera = Camera::new("top.png", w, h, Intrinsics::centred(200.0, w, h), Distortion::None, pose).unwrap();
    let model = dir.join("model");
    std::fs::create_dir_all(&model).unwrap();
    write_camera_set(&model, &CameraSet { cameras: vec![camera.clone()], points: None }).unwrap();
    let images = dir.join("photos");
    std::fs::create_dir_all(&images).unwrap();
    // Red where the world x (projected) is negative, blue where positive.
    let x0 = camera.project([0.0, 0.0, 0.0]).unwrap()[0];
    let left_is_negative_x = camera.project([-0.5, 0.0, 0.0]).unwrap()[0] < x0;
    let img = image::RgbImage::from_fn(w, h, |col, _| {
        let left = (col as f64 + 0.5) < x0;
        if left == left_is_negative_x { image::Rgb([220, 20, 20]) } else { image::Rgb([20, 20, 220]) }
    });
    img.save(images.join("top.png")).unwrap();
    let scan = dir.join("scan.ply");
    write_ply(&scan, &square()).unwrap();
    (model, scan)
}

#[test]
fn colours_come_from_the_photo_and_the_flags_say_who_saw_what() {
    let dir = tempfile::tempdir().unwrap();
    let (model, scan) = scene(dir.path());
    let out = dir.path().join("coloured.ply");
    let masks = dir.path().join("weights");
    let (ok, stdout, stderr) = photofuse(&[
        "colorize",
        "--quiet",
        "--scan",
        s(&scan),
        "--cameras",
        s(&model),
        "--images",
        s(&dir.path().join("photos")),
        "--no-correction",
        "--debug-masks",
        s(&masks),
        "--out",
        s(&out),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("coloured"), "{stdout}");
    assert!(masks.join("top_weights.png").exists());
    let ply = read_ply(&out).unwrap();
    let Some(Colors::Rgb8(colors)) = &ply.cloud.colors else { panic!("no 8-bit colours") };
    let n_photos = &ply.scalars.iter().find(|f| f.name == "scalar_n_photos").expect("scalar_n_photos").values;
    assert_eq!(ply.faces.len(), square().faces.len());
    let (mut red, mut blue) = (0, 0);
    for ((p, c), n) in ply.cloud.points.iter().zip(colors).zip(n_photos) {
        // Away from the colour edge and the image border, every point is seen and takes the right colour.
        if p[0].abs() > 0.2 && p[0].abs() < 0.9 && p[1].abs() < 0.9 {
            assert_eq!(*n, 1.0, "point {p:?} unseen");
            if p[0] < 0.0 {
                assert!(c[0] > 180 && c[2] < 60, "{p:?}: {c:?}");
                red += 1;
            } else {
                assert!(c[2] > 180 && c[0] < 60, "{p:?}: {c:?}");
                blue += 1;
            }
        }
    }
    assert!(red > 300 && blue > 300);

    // 16-bit output.
    let out16 = dir.path().join("coloured16.ply");
    let (ok, _, stderr) = photofuse(&[
        "colorize",
        "--quiet",
        "--scan",
        s(&scan),
        "--cameras",
        s(&model),
        "--images",
        s(&dir.path().join("photos")),
        "--no-correction",
        "--depth16",
        "--out",
        s(&out16),
    ]);
    assert!(ok, "{stderr}");
    assert!(matches!(read_ply(&out16).unwrap().cloud.colors, Some(Colors::Rgb16(_))));
}

#[test]
fn bad_inputs_are_named_and_leave_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let (model, scan) = scene(dir.path());
    let out = dir.path().join("never.ply");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "colorize",
            "--quiet",
            "--scan",
            s(&scan),
            "--cameras",
            s(&model),
            "--no-correction",
            "--out",
            s(&out),
        ];
        args.extend_from_slice(extra);
        photofuse(&args)
    };
    // A missing photo: named.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let (ok, _, stderr) = run(&["--images", s(&empty)]);
    assert!(!ok && stderr.contains("top.png"), "{stderr}");
    // A list with the wrong count: named, with both counts.
    let list = dir.path().join("list.txt");
    std::fs::write(&list, "photos/top.png\nphotos/top.png\n").unwrap();
    let (ok, _, stderr) = run(&["--image-list", s(&list)]);
    assert!(!ok && stderr.contains("list.txt") && stderr.contains("2 images listed for 1 cameras"), "{stderr}");
    // A photo that cannot be decoded.
    let broken = dir.path().join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("top.png"), b"not a png").unwrap();
    let (ok, _, stderr) = run(&["--images", s(&broken)]);
    assert!(!ok && stderr.contains("top.png"), "{stderr}");
    // A mask of the wrong size.
    let masks = dir.path().join("masks");
    std::fs::create_dir_all(&masks).unwrap();
    image::GrayImage::from_pixel(10, 10, image::Luma([255])).save(masks.join("top.png")).unwrap();
    let (ok, _, stderr) = run(&["--images", s(&dir.path().join("photos")), "--masks", s(&masks)]);
    assert!(!ok && stderr.contains("10"), "{stderr}");
    assert!(!out.exists());
}
