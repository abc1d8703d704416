//! The paper's FZ36147 scale (issue 4): a 1.93M-vertex mesh (a vase, a 1390 × 1390 grid) and 35
//! JPEG photos of 4008 × 5344, written as a PLY, a COLMAP text model and a photo folder; then the
//! streaming colorize (files in, PLY out). Both tests are `#[ignore]`d (minutes, gigabytes of
//! disk); run them one after the other so `/usr/bin/time -v` measures the colorize alone:
//!
//! ```text
//! PF_SCALE_DIR=/tmp/pf_scale cargo test --release --test projection_scale -- --ignored generate
//! PF_SCALE_DIR=/tmp/pf_scale /usr/bin/time -v target/release/deps/projection_scale-* --ignored colorize
//! ```
//!
//! `PF_SCALE_PHOTOS`, `PF_SCALE_GRID`, `PF_SCALE_WIDTH` and `PF_SCALE_HEIGHT` shrink the scene.

use std::path::PathBuf;
use std::time::Instant;

use image::codecs::jpeg::JpegEncoder;
use photofuse::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose};
use photofuse::cloud::PointCloud;
use photofuse::colorize::{ColorizeInputs, ImageSource, colorize_streaming_timed};
use photofuse::io::cameras::{read_camera_set, write_camera_set};
use photofuse::io::ply::{PlyData, read_ply, write_ply};
use photofuse::projection::ProjectionParams;
use rayon::prelude::*;

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn dir() -> PathBuf {
    PathBuf::from(std::env::var("PF_SCALE_DIR").unwrap_or_else(|_| "/tmp/pf_scale".into()))
}

fn radius(z: f64) -> f64 {
    0.3 + 0.5 * (-((z - 0.6) / 0.45).powi(2)).exp() + 0.3 * (-((z - 2.0) / 0.25).powi(2)).exp()
}

#[test]
#[ignore = "writes ~200 MB of photos; run by hand for the issue-4 benchmark"]
fn generate() {
    let t0 = Instant::now();
    let dir = dir();
    std::fs::create_dir_all(dir.join("photos")).unwrap();
    let grid = env_usize("PF_SCALE_GRID", 1390);
    let n_photos = env_usize("PF_SCALE_PHOTOS", 35);
    let (w, h) = (env_usize("PF_SCALE_WIDTH", 4008) as u32, env_usize("PF_SCALE_HEIGHT", 5344) as u32);
    // Vase: `grid` around × `grid` up.
    let mut points = Vec::with_capacity(grid * grid);
    for j in 0..grid {
        let z = 2.0 * j as f64 / (grid - 1) as f64;
        let r = radius(z);
        for i in 0..grid {
            let t = std::f64::consts::TAU * (i as f64 + 0.5) / grid as f64;
            points.push([r * t.cos(), r * t.sin(), z]);
        }
    }
    let id = |i: usize, j: usize| (j * grid + i % grid) as u32;
    let mut faces = Vec::with_capacity(2 * grid * grid);
    for j in 0..grid - 1 {
        for i in 0..grid {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i, j + 1), id(i + 1, j + 1));
            faces.push([a, b, c]);
            faces.push([b, d, c]);
        }
    }
    let scan =
        PlyData { cloud: PointCloud { points, normals: None, colors: None }, alpha: None, faces, scalars: Vec::new() };
    write_ply(&dir.join("scan.ply"), &scan).unwrap();
    // Cameras on two rings around the vase, looking at its middle; the vase fills the frame.
    let f = 1.25 * h as f64;
    let cameras: Vec<Camera> = (0..n_photos)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n_photos as f64;
            let zc = if k % 2 == 0 { 1.0 } else { 2.2 };
            let centre = [4.0 * a.cos(), 4.0 * a.sin(), zc];
            Camera::new(
                format!("IMG_{k:04}.jpg"),
                w,
                h,
                Intrinsics::centred(f, w, h),
                Distortion::None,
                Pose::look_at(centre, [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]),
            )
            .unwrap()
        })
        .collect();
    let set = CameraSet { cameras, points: None };
    let model = dir.join("sparse");
    std::fs::create_dir_all(&model).unwrap();
    write_camera_set(&model, &set).unwrap();
    // Photos: a smooth gradient with a low-amplitude noise, so the JPEGs have a realistic size.
    set.cameras.par_iter().enumerate().for_each(|(k, cam)| {
        let mut s = 0x9E37_79B9_7F4A_7C15u64 ^ k as u64;
        let mut buf = vec![0u8; w as usize * h as usize * 3];
        for (i, px) in buf.chunks_exact_mut(3).enumerate() {
            let (x, y) = ((i % w as usize) as u32, (i / w as usize) as u32);
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let n = (s & 15) as i32 - 8;
            let base =
                [(x * 200 / w) as i32 + 20, (y * 200 / h) as i32 + 20, ((x + y + 37 * k as u32) % 200) as i32 + 20];
            for c in 0..3 {
                px[c] = (base[c] + n).clamp(0, 255) as u8;
            }
        }
        let file = std::fs::File::create(dir.join("photos").join(&cam.name)).unwrap();
        let mut enc = JpegEncoder::new_with_quality(std::io::BufWriter::new(file), 90);
        enc.encode(&buf, w, h, image::ExtendedColorType::Rgb8).unwrap();
    });
    eprintln!("generated {} points, {} photos in {:.1} s", grid * grid, n_photos, t0.elapsed().as_secs_f64());
}

#[test]
#[ignore = "needs the `generate` scene; run by hand for the issue-4 benchmark"]
fn colorize() {
    let dir = dir();
    let t0 = Instant::now();
    let scan = read_ply(&dir.join("scan.ply")).unwrap();
    let (cameras, _) = read_camera_set(&dir.join("sparse")).unwrap();
    let t_read = t0.elapsed().as_secs_f64();
    let inputs = ColorizeInputs {
        scan,
        cameras,
        cameras_path: dir.join("sparse"),
        images: ImageSource::Folder(dir.join("photos")),
        masks: None,
        scan_from_cameras: None,
    };
    let t1 = Instant::now();
    let (out, field, t) = colorize_streaming_timed(&inputs, &ProjectionParams::default(), false, &|_, _| {}).unwrap();
    let t_colorize = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    write_ply(&dir.join("coloured.ply"), &out).unwrap();
    let t_write = t2.elapsed().as_secs_f64();
    eprintln!(
        "points {} coloured {} photos {}: read {t_read:.2} s, colorize {t_colorize:.2} s (normals+setup {:.2} s, \
         projection {:.2} s: load {:.2} thread-s, visibility {:.2} thread-s, weights {:.2} thread-s, blend {:.2} s), \
         write {t_write:.2} s, threads {}",
        field.len(),
        field.coloured(),
        field.photo_points.len(),
        t_colorize - t.total,
        t.total,
        t.load,
        t.visibility,
        t.weights,
        t.blend,
        rayon::current_num_threads()
    );
    assert!(field.coloured() * 2 > field.len());
}

/// Writes `scene.mlp` (the scan and its photos as rasters) beside the `generate` scene, for
/// MeshLab's `compute_color_from_active_rasters_projection` (PyMeshLab) on the same scene.
#[test]
#[ignore = "needs the `generate` scene; run by hand for the MeshLab comparison"]
fn write_meshlab_project() {
    use photofuse::io::mlp::{MlpMesh, MlpProject, write_mlp};
    let dir = dir();
    let (mut cameras, _) = read_camera_set(&dir.join("sparse")).unwrap();
    for c in &mut cameras.cameras {
        c.name = dir.join("photos").join(&c.name).to_string_lossy().into_owned();
    }
    let mut project = MlpProject::from_cameras(&cameras);
    let mut identity = [0.0; 16];
    for k in 0..4 {
        identity[k * 5] = 1.0;
    }
    project.meshes.push(MlpMesh {
        label: "scan".into(),
        filename: dir.join("scan.ply").to_string_lossy().into_owned(),
        matrix: identity,
        visible: true,
    });
    write_mlp(&dir.join("scene.mlp"), &project).unwrap();
}
