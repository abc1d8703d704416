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
//! `PF_SCALE_PHOTOS`, `PF_SCALE_GRID`, `PF_SCALE_WIDTH` and `PF_SCALE_HEIGHT` shrink the scene;
//! `PF_SCALE_SHUFFLE=1` makes `colorize` rasterise the faces in a random order, `PF_SCALE_CLOSE=1`
//! caps the vase (a closed mesh).
//!
//! Local error correction at the same scale (issue 5): `generate_textured` renders the
//! Voronoi-textured vase of `synthetic::textured` (same 1390 × 1390 grid) from 35 true cameras,
//! writes the JPEGs (quality 90), their masks (`masks/`, PNG), the true albedo per vertex
//! (`truth.ply`, 16-bit colours) and a COLMAP model of *disturbed* cameras (`sparse/`, up to
//! ~10 px of misregistration; the true ones in `sparse_true/`); `colorize_corrected` runs the
//! streaming colorize with masks and the correction of `PF_SCALE_MODE` (`consensus`, the
//! default, `off` or `paper`), writes the PLY and prints the timings and the PSNR against the
//! albedo. `PF_SCALE_ZBAND=lo,hi` keeps only the vertices (and faces) with z in [lo, hi], for
//! the slow paper mode.
//!
//! ```text
//! PF_SCALE_DIR=/tmp/pf_scale_tex cargo test --release --test projection_scale -- --ignored --exact generate_textured
//! PF_SCALE_DIR=/tmp/pf_scale_tex /usr/bin/time -v target/release/deps/projection_scale-* --ignored --exact colorize_corrected
//! ```

//! Scans larger than memory (issue 14): `generate_frieze` writes a relief frieze of
//! `PF_FRIEZE_NX` × `PF_FRIEZE_NY` vertices (50 000 × 2 000 = 100M by default, 25 × 1 units, an
//! open scan: no back, no ends), photographed by `PF_FRIEZE_COLUMNS` × 2 cameras (200; the
//! frieze is 0.25 units a column long) of 5472 × 3648 along it, 1.5 units away (each frame 1 unit wide; a point is seen by 4 to 8),
//! with a planar Voronoi albedo, masks, `truth.ply` (vertices and their true albedo) and the
//! cameras disturbed as above (`sparse/`) and true (`sparse_true/`). Then the tiled colorize
//! from the CLI:
//!
//! ```text
//! PF_SCALE_DIR=/tmp/pf_frieze cargo test --release --test projection_scale -- --ignored --exact generate_frieze
//! /usr/bin/time -v photofuse colorize --scan $D/scan.ply --cameras $D/sparse --images $D/photos \
//!     --masks $D/masks --max-memory 6GiB --work-dir w --out frieze.ply
//! ```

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
    let mut scan = read_ply(&dir.join("scan.ply")).unwrap();
    let (cameras, _) = read_camera_set(&dir.join("sparse")).unwrap();
    let t_read = t0.elapsed().as_secs_f64();
    // PF_SCALE_SHUFFLE=1: faces in a seeded random order, as a scan whose face order does not
    // follow the surface would have (the rasteriser's memory access then has no locality).
    if std::env::var_os("PF_SCALE_SHUFFLE").is_some() {
        let mut rng = photofuse::synthetic::Rng::new(11);
        for i in (1..scan.faces.len()).rev() {
            let j = (rng.uniform() * (i + 1) as f64) as usize;
            scan.faces.swap(i, j.min(i));
        }
    }
    // PF_SCALE_CLOSE=1: caps on both ends make the vase a closed, outward-oriented mesh, whose
    // back faces the projection skips for cameras outside it.
    if std::env::var_os("PF_SCALE_CLOSE").is_some() {
        let grid = (scan.cloud.points.len() as f64).sqrt().round() as usize;
        assert_eq!(grid * grid, scan.cloud.points.len(), "the `generate` grid");
        let (bottom, top) = (scan.cloud.points.len() as u32, scan.cloud.points.len() as u32 + 1);
        let z_top = scan.cloud.points[grid * grid - 1][2];
        scan.cloud.points.push([0.0, 0.0, 0.0]);
        scan.cloud.points.push([0.0, 0.0, z_top]);
        let ring = |i: usize, j: usize| (j * grid + i % grid) as u32;
        for i in 0..grid {
            scan.faces.push([bottom, ring(i + 1, 0), ring(i, 0)]);
            scan.faces.push([top, ring(i, grid - 1), ring(i + 1, grid - 1)]);
        }
        assert!(photofuse::projection::mesh::is_closed_outward(&scan.cloud.points, &scan.faces));
    }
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

fn env_f64(name: &str, default: f64) -> f64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

/// Seed of the textured scene (texture, noise streams); the camera errors have their own.
const TEXTURED_SEED: u64 = 36147;

#[test]
#[ignore = "renders 35 × 21 MP photos (minutes, ~200 MB); run by hand for the issue-5 benchmark"]
fn generate_textured() {
    use photofuse::camera::CameraSet;
    use photofuse::cloud::Colors;
    use photofuse::synthetic::Rng;
    use photofuse::synthetic::textured::{
        CameraErrors, VoronoiTexture, disturb_cameras, misregistration_px, render, ring_cameras, vase_mesh,
    };
    let t0 = Instant::now();
    let dir = dir();
    let grid = env_usize("PF_SCALE_GRID", 1390);
    let n_photos = env_usize("PF_SCALE_PHOTOS", 35);
    let (w, h) = (env_usize("PF_SCALE_WIDTH", 4008) as u32, env_usize("PF_SCALE_HEIGHT", 5344) as u32);
    // Cells of ~0.025 units: about 37 px in these photos (the vase, 2 units tall, spans ~3000 px).
    let cell = env_f64("PF_SCALE_CELL", 0.025);
    let noise = env_f64("PF_SCALE_NOISE", 0.005);
    let errors = CameraErrors {
        seed: 11,
        rotation_deg: env_f64("PF_SCALE_ROT", 0.015),
        focal_rel: env_f64("PF_SCALE_FOCAL", 0.0005),
        rig_scale: env_f64("PF_SCALE_RIG", 0.002),
        rig_centre: [0.0, 0.0, 0.95],
        ..Default::default()
    };
    let mut rng = Rng::new(TEXTURED_SEED);
    let texture = VoronoiTexture::new(cell, &mut rng);
    let (points, faces) = vase_mesh(grid, grid);
    let truth: Vec<Camera> = ring_cameras(n_photos, w, h)
        .into_iter()
        .enumerate()
        .map(|(k, mut c)| {
            c.name = format!("IMG_{k:04}.jpg");
            c
        })
        .collect();
    let disturbed = disturb_cameras(&truth, &errors);
    let (mean, max) = misregistration_px(&truth, &disturbed, &points);
    eprintln!(
        "misregistration {mean:.2} px mean, {max:.2} px max (rotation σ {}°, focal σ {}, rig scale {})",
        errors.rotation_deg, errors.focal_rel, errors.rig_scale
    );
    if std::env::var_os("PF_SCALE_CAMERAS_ONLY").is_some() {
        return;
    }
    for sub in ["photos", "masks", "sparse", "sparse_true"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    write_camera_set(&dir.join("sparse"), &CameraSet { cameras: disturbed, points: None }).unwrap();
    write_camera_set(&dir.join("sparse_true"), &CameraSet { cameras: truth.clone(), points: None }).unwrap();
    let scan = PlyData {
        cloud: PointCloud { points: points.clone(), normals: None, colors: None },
        alpha: None,
        faces: faces.clone(),
        scalars: Vec::new(),
    };
    write_ply(&dir.join("scan.ply"), &scan).unwrap();
    let albedo: Vec<[u16; 3]> =
        points.par_iter().map(|&p| texture.albedo(p).map(|v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16)).collect();
    let truth_ply = PlyData {
        cloud: PointCloud { points: points.clone(), normals: None, colors: Some(Colors::Rgb16(albedo)) },
        ..scan
    };
    write_ply(&dir.join("truth.ply"), &truth_ply).unwrap();
    drop(truth_ply);
    // Photos: one noise stream per photo, so the files do not depend on the thread count.
    truth.par_iter().enumerate().for_each(|(k, cam)| {
        let t = Instant::now();
        let mut r = Rng::new(TEXTURED_SEED.wrapping_mul(1_000_003).wrapping_add(k as u64));
        let img = render(cam, (&points, &faces), &texture, 1, 1.0, noise, &mut r);
        let buf = img.to_rgb8().into_raw();
        let file = std::fs::File::create(dir.join("photos").join(&cam.name)).unwrap();
        let mut enc = JpegEncoder::new_with_quality(std::io::BufWriter::new(file), 90);
        enc.encode(&buf, w, h, image::ExtendedColorType::Rgb8).unwrap();
        let mask = img.mask.clone().unwrap();
        image::GrayImage::from_raw(w, h, mask)
            .unwrap()
            .save(dir.join("masks").join(format!("IMG_{k:04}.png")))
            .unwrap();
        eprintln!("photo {k} in {:.1} s", t.elapsed().as_secs_f64());
    });
    eprintln!(
        "generated {} points, {} textured photos of {w}x{h} in {:.1} s",
        points.len(),
        n_photos,
        t0.elapsed().as_secs_f64()
    );
}

/// Keeps the vertices with z in [lo, hi] and the faces among them; `keep` maps old to new.
fn crop_z(scan: &mut PlyData, truth: &mut Vec<[f32; 3]>, lo: f64, hi: f64) {
    let keep: Vec<Option<u32>> = {
        let mut next = 0u32;
        scan.cloud
            .points
            .iter()
            .map(|p| {
                (lo..=hi).contains(&p[2]).then(|| {
                    next += 1;
                    next - 1
                })
            })
            .collect()
    };
    let mut i = 0;
    scan.cloud.points.retain(|_| {
        i += 1;
        keep[i - 1].is_some()
    });
    let mut i = 0;
    truth.retain(|_| {
        i += 1;
        keep[i - 1].is_some()
    });
    scan.faces = scan
        .faces
        .iter()
        .filter_map(|f| Some([keep[f[0] as usize]?, keep[f[1] as usize]?, keep[f[2] as usize]?]))
        .collect();
}

/// PSNR (dB) of `colors` against `truth` over the points with `n_photos` > 0.
fn psnr(colors: &[[f32; 3]], truth: &[[f32; 3]], n_photos: &[u16]) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for ((c, a), &k) in colors.iter().zip(truth).zip(n_photos) {
        if k > 0 {
            sum += (0..3).map(|ch| ((c[ch] - a[ch]) as f64).powi(2)).sum::<f64>();
            n += 3;
        }
    }
    10.0 * (sum / n.max(1) as f64).recip().log10()
}

#[test]
#[ignore = "needs the `generate_textured` scene; run by hand for the issue-5 benchmark"]
fn colorize_corrected() {
    use photofuse::cloud::Colors;
    use photofuse::correction::{CorrectionMode, CorrectionParams};
    let dir = dir();
    let mode = CorrectionMode::parse(&std::env::var("PF_SCALE_MODE").unwrap_or_else(|_| "consensus".into())).unwrap();
    eprintln!("load average before: {}", load_average());
    let t0 = Instant::now();
    let mut scan = read_ply(&dir.join("scan.ply")).unwrap();
    let (cameras, _) = read_camera_set(&dir.join("sparse")).unwrap();
    let t_read = t0.elapsed().as_secs_f64();
    // The truth is read outside the timed part (it is not part of a colorize job).
    let t_truth = Instant::now();
    let mut truth: Vec<[f32; 3]> = match read_ply(&dir.join("truth.ply")).unwrap().cloud.colors {
        Some(Colors::Rgb16(c)) => c.iter().map(|c| c.map(|v| v as f32 / 65535.0)).collect(),
        other => panic!("truth.ply without 16-bit colours: {other:?}"),
    };
    if let Ok(band) = std::env::var("PF_SCALE_ZBAND") {
        let (lo, hi) = band.split_once(',').expect("PF_SCALE_ZBAND=lo,hi");
        crop_z(&mut scan, &mut truth, lo.trim().parse().unwrap(), hi.trim().parse().unwrap());
        eprintln!("cropped to {} points, {} faces (z in {band})", scan.cloud.points.len(), scan.faces.len());
    }
    let t_truth = t_truth.elapsed().as_secs_f64();
    let inputs = ColorizeInputs {
        scan,
        cameras,
        cameras_path: dir.join("sparse"),
        images: ImageSource::Folder(dir.join("photos")),
        masks: Some(dir.join("masks")),
        scan_from_cameras: None,
    };
    let params = ProjectionParams { correction: CorrectionParams { mode, ..Default::default() }, ..Default::default() };
    let t1 = Instant::now();
    let (out, field, t) = colorize_streaming_timed(&inputs, &params, false, &|_, _| {}).unwrap();
    let t_colorize = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    write_ply(&dir.join(format!("coloured_{}.ply", mode.name())), &out).unwrap();
    let t_write = t2.elapsed().as_secs_f64();
    let wall = t_read + t_colorize + t_write;
    eprintln!(
        "mode {} points {} coloured {} photos {} threads {}: wall {wall:.2} s (read {t_read:.2} s, colorize \
         {t_colorize:.2} s, write {t_write:.2} s; truth read/crop {t_truth:.2} s, not counted)",
        mode.name(),
        field.len(),
        field.coloured(),
        field.photo_points.len(),
        rayon::current_num_threads()
    );
    eprintln!(
        "  normals+setup {:.2} s; projection {:.2} s: load {:.2} thread-s, visibility {:.2} thread-s, weights {:.2} \
         thread-s, blend+copies {:.2} s, correction {:.2} s",
        t_colorize - t.total,
        t.total,
        t.load,
        t.visibility,
        t.weights,
        t.blend,
        t.correction
    );
    let p_out = psnr(&field.colors, &truth, &field.n_photos);
    match &field.correction {
        Some(c) => {
            let seen: Vec<f32> =
                field.displacement_px.iter().zip(&field.n_photos).filter(|(_, k)| **k > 0).map(|(d, _)| *d).collect();
            let mean_d = seen.iter().sum::<f32>() / seen.len().max(1) as f32;
            eprintln!(
                "  correction: matching {:.2} s, fitting {:.2} s, re-blend {:.2} s; matches {}, silhouette samples {}, \
                 block {} px, search {} px, top level {}; mean displacement {mean_d:.2} px",
                c.timings.matching,
                c.timings.fitting,
                c.timings.blending,
                c.matches,
                c.silhouette_samples,
                2 * c.sizes.half_block + 1,
                c.sizes.search_px,
                c.sizes.top_level
            );
            // PF_SCALE_PHOTOS_REPORT=1: what the correction did with each photo (its checks).
            if std::env::var_os("PF_SCALE_PHOTOS_REPORT").is_some() {
                let (acc, loc) = (
                    c.photos.iter().filter(|p| p.accepted).count(),
                    c.photos.iter().filter(|p| p.local_accepted).count(),
                );
                let wrong: Vec<usize> = (0..c.photos.len()).filter(|&i| c.photos[i].wrong_pose).collect();
                eprintln!(
                    "  photos: {} fields accepted of {}, {} local fields accepted (gauge weight {}), wrong pose {:?}",
                    acc,
                    c.photos.len(),
                    loc,
                    c.photos.first().map_or(0.0, |p| p.local_gauge),
                    wrong
                );
                for (i, p) in c.photos.iter().enumerate() {
                    eprintln!(
                        "    photo {i:2}: field {} (checks {}, {:.2} px with / {:.2} px without), matches {}, searches \
                         {} ({} saturated), silhouettes {} used / {} open border / {} inconsistent, local {} nodes \
                         at {:.0} px {} ({:.2} / {:.2} px), disagreement {:.4}{}",
                        if p.accepted { "kept" } else { "rejected" },
                        p.checks,
                        p.check_px[0],
                        p.check_px[1],
                        p.matches,
                        p.attempted,
                        p.saturated,
                        p.silhouette_used,
                        p.silhouette_open_border,
                        p.silhouette_inconsistent,
                        p.local_nodes,
                        p.local_spacing_px,
                        if p.local_accepted { "kept" } else { "rejected" },
                        p.local_check_px[0],
                        p.local_check_px[1],
                        p.disagreement,
                        if p.wrong_pose { ", WRONG POSE (left out)" } else { "" }
                    );
                }
            }
            let p_blend = psnr(&c.blended, &truth, &field.n_photos);
            eprintln!("  PSNR against the albedo: blend {p_blend:.2} dB, corrected {p_out:.2} dB");
            eprintln!(
                "  per point: {:.3} µs wall, {:.3} µs correction",
                wall / field.len() as f64 * 1e6,
                t.correction / field.len() as f64 * 1e6
            );
        }
        None => eprintln!("  PSNR against the albedo: {p_out:.2} dB"),
    }
    eprintln!("load average after: {}", load_average());
    assert!(field.coloured() * 2 > field.len());
}

/// The frieze's relief (units) at (x, y): gentle bumps, a few hundredths deep.
fn frieze_relief(x: f64, y: f64) -> f64 {
    use std::f64::consts::TAU;
    0.03 * (TAU * x / 0.7).sin() * (TAU * y / 0.5).sin() + 0.02 * (TAU * x / 3.1 + 1.0).sin()
}

/// A planar Voronoi mosaic over (x, y): one jittered seed and colour per `cell` square, from a
/// hash of the cell (no table: the frieze is 25 units long).
fn frieze_albedo(p: [f64; 3], cell: f64) -> [f32; 3] {
    let hash = |c: i64, r: i64, k: u64| -> f64 {
        let mut h = (c as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (r as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F) ^ k;
        h ^= h >> 31;
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h ^= h >> 29;
        (h >> 11) as f64 / (1u64 << 53) as f64
    };
    let (u, v) = (p[0] / cell, p[1] / cell);
    let (c0, r0) = (u.floor() as i64, v.floor() as i64);
    let (mut best, mut at) = (f64::INFINITY, (0, 0));
    for r in r0 - 1..=r0 + 1 {
        for c in c0 - 1..=c0 + 1 {
            let sx = c as f64 + 0.1 + 0.8 * hash(c, r, 1);
            let sy = r as f64 + 0.1 + 0.8 * hash(c, r, 2);
            let d = (u - sx).powi(2) + (v - sy).powi(2);
            if d < best {
                (best, at) = (d, (c, r));
            }
        }
    }
    [3, 4, 5].map(|k| (0.08 + 0.84 * hash(at.0, at.1, k)) as f32)
}

#[test]
#[ignore]
fn generate_frieze() {
    use photofuse::cloud::Colors;
    use photofuse::synthetic::Rng;
    use photofuse::synthetic::textured::{
        CameraErrors, RenderEffects, disturb_cameras, misregistration_px, render_albedo,
    };
    let t0 = Instant::now();
    let dir = dir();
    let (nx, ny) = (env_usize("PF_FRIEZE_NX", 50_000), env_usize("PF_FRIEZE_NY", 2_000));
    let columns = env_usize("PF_FRIEZE_COLUMNS", 100);
    let (w, h) = (env_usize("PF_SCALE_WIDTH", 5472) as u32, env_usize("PF_SCALE_HEIGHT", 3648) as u32);
    // Columns 0.25 units apart, each frame 1 unit wide: a point is in 4 columns' photos.
    let (length, height, distance) = (0.25 * columns as f64, 1.0, 1.5);
    let cell = env_f64("PF_SCALE_CELL", 0.02);
    let noise = env_f64("PF_SCALE_NOISE", 0.005);
    // Vertex ix · ny + iy: the faces of a range of x are one run of the face list.
    let points: Vec<[f64; 3]> = (0..nx * ny)
        .into_par_iter()
        .map(|i| {
            let (x, y) = ((i / ny) as f64 * length / (nx - 1) as f64, (i % ny) as f64 * height / (ny - 1) as f64);
            [x, y, frieze_relief(x, y)]
        })
        .collect();
    let faces: Vec<[u32; 3]> = (0..(nx - 1) * (ny - 1))
        .into_par_iter()
        .flat_map_iter(|q| {
            let (ix, iy) = (q / (ny - 1), q % (ny - 1));
            let v = |a: usize, b: usize| (a * ny + b) as u32;
            // Counter-clockwise seen from +z, where the cameras are.
            [[v(ix, iy), v(ix + 1, iy), v(ix + 1, iy + 1)], [v(ix, iy), v(ix + 1, iy + 1), v(ix, iy + 1)]]
        })
        .collect();
    eprintln!("mesh: {} vertices, {} faces in {:.1} s", points.len(), faces.len(), t0.elapsed().as_secs_f64());
    let focal = w as f64 * distance / 1.0;
    let truth: Vec<Camera> = (0..2 * columns)
        .map(|k| {
            let (col, row) = (k / 2, k % 2);
            let x = (col as f64 + 0.5) * length / columns as f64;
            let y = [0.3, 0.7][row];
            Camera::new(
                format!("IMG_{k:04}.jpg"),
                w,
                h,
                Intrinsics::centred(focal, w, h),
                Distortion::None,
                Pose::look_at([x, y, distance], [x, y, 0.0], [0.0, 1.0, 0.0]),
            )
            .unwrap()
        })
        .collect();
    let errors = CameraErrors {
        seed: 11,
        rotation_deg: env_f64("PF_SCALE_ROT", 0.015),
        focal_rel: env_f64("PF_SCALE_FOCAL", 0.0005),
        rig_scale: env_f64("PF_SCALE_RIG", 0.0001),
        rig_centre: [length / 2.0, height / 2.0, 0.0],
        ..Default::default()
    };
    let disturbed = disturb_cameras(&truth, &errors);
    let sample: Vec<[f64; 3]> = points.iter().step_by(997).copied().collect();
    let (mean, max) = misregistration_px(&truth, &disturbed, &sample);
    eprintln!("misregistration {mean:.2} px mean, {max:.2} px max");
    for sub in ["photos", "masks", "sparse", "sparse_true"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    write_camera_set(&dir.join("sparse"), &CameraSet { cameras: disturbed, points: None }).unwrap();
    write_camera_set(&dir.join("sparse_true"), &CameraSet { cameras: truth.clone(), points: None }).unwrap();
    // Photos first (the mesh is needed whole), then the files; one noise stream per photo.
    let rendered = std::sync::atomic::AtomicUsize::new(0);
    truth.par_iter().enumerate().for_each(|(k, cam)| {
        let x = cam.centre()[0];
        let ix = |x: f64| ((x / length * (nx - 1) as f64).max(0.0) as usize).min(nx - 1);
        let (lo, hi) = (ix(x - 0.7), ix(x + 0.7));
        let seen = &faces[2 * lo * (ny - 1)..2 * hi * (ny - 1)];
        let mut r = Rng::new(TEXTURED_SEED.wrapping_mul(1_000_003).wrapping_add(k as u64));
        let effects = RenderEffects { gain: [1.0; 3], warp: None };
        let img = render_albedo(cam, (&points, seen), &|p| frieze_albedo(p, cell), 1, &effects, noise, &mut r);
        let buf = img.to_rgb8().into_raw();
        let file = std::fs::File::create(dir.join("photos").join(&cam.name)).unwrap();
        let mut enc = JpegEncoder::new_with_quality(std::io::BufWriter::new(file), 90);
        enc.encode(&buf, w, h, image::ExtendedColorType::Rgb8).unwrap();
        image::GrayImage::from_raw(w, h, img.mask.clone().unwrap())
            .unwrap()
            .save(dir.join("masks").join(format!("IMG_{k:04}.png")))
            .unwrap();
        let n = rendered.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        if n.is_multiple_of(10) {
            eprintln!("{n} photos at {:.0} s", t0.elapsed().as_secs_f64());
        }
    });
    let albedo: Vec<[u16; 3]> = points
        .par_iter()
        .map(|&p| frieze_albedo(p, cell).map(|v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16))
        .collect();
    let scan =
        PlyData { cloud: PointCloud { points, normals: None, colors: None }, alpha: None, faces, scalars: Vec::new() };
    write_ply(&dir.join("scan.ply"), &scan).unwrap();
    let truth_ply = PlyData {
        cloud: PointCloud { points: scan.cloud.points, normals: None, colors: Some(Colors::Rgb16(albedo)) },
        alpha: None,
        faces: Vec::new(),
        scalars: Vec::new(),
    };
    write_ply(&dir.join("truth.ply"), &truth_ply).unwrap();
    eprintln!(
        "generated {} points, {} photos of {w}x{h} in {:.1} s",
        truth_ply.cloud.points.len(),
        truth.len(),
        t0.elapsed().as_secs_f64()
    );
}
