//! MeshLab projects of cameras with lens distortion: the undistorted copies of the photos and
//! their pinhole cameras show every point with the colour the distorted camera sees in the
//! original photo (library, `cameras convert`), and MeshLab's own projection from such a
//! project colours a scene with distortion as well as it colours the same scene photographed
//! without distortion, where the distorted photos on their pinhole part score lower (PyMeshLab
//! under `xvfb-run`, when both are installed; with CI set they must be; `PF_PYTHON` names the
//! Python that has pymeshlab, default `python3`).

use std::path::{Path, PathBuf};
use std::process::Command;

use photofuse::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose};
use photofuse::io::bundler::write_bundler;
use photofuse::io::mlp::{MlpMesh, MlpProject, read_mlp, write_mlp};
use photofuse::projection::PhotoImage;
use photofuse::projection::undistort::{undistort_rasters, write_undistorted_mlp};
use photofuse::synthetic::Rng;

/// A smooth image (periods of 17 px and more), 8- or 16-bit.
fn smooth_photo(w: u32, h: u32, seed: u32, sixteen: bool) -> image::DynamicImage {
    let f = |x: f64, y: f64, c: u32| {
        let s = seed as f64 + c as f64;
        0.5 + 0.22 * (x / (17.0 + s) + 0.3 * c as f64).sin() + 0.22 * (y / (23.0 + 2.0 * s) - 0.7 * s).cos()
    };
    if sixteen {
        image::DynamicImage::ImageRgb16(image::ImageBuffer::from_fn(w, h, |x, y| {
            image::Rgb([0, 1, 2].map(|c| (f(x as f64 + 0.5, y as f64 + 0.5, c) * 65535.0).round() as u16))
        }))
    } else {
        image::DynamicImage::ImageRgb8(image::RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([0, 1, 2].map(|c| (f(x as f64 + 0.5, y as f64 + 0.5, c) * 255.0).round() as u8))
        }))
    }
}

fn cameras(distortions: &[Distortion], w: u32, h: u32) -> CameraSet {
    let cameras = distortions
        .iter()
        .enumerate()
        .map(|(i, &d)| {
            let centre = [0.4 * i as f64 - 0.6, -0.3, 4.0];
            let pose = Pose::look_at(centre, [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
            Camera::new(format!("img_{i}.png"), w, h, Intrinsics::centred(0.9 * w as f64, w, h), d, pose).unwrap()
        })
        .collect();
    CameraSet { cameras, points: None }
}

#[test]
fn undistorted_rasters_show_every_point_with_the_photo_colour() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (w, h) = (320, 240);
    let set = cameras(
        &[
            Distortion::Bundler { k1: -0.15, k2: 0.04 },
            Distortion::OpenCv { k1: 0.08, k2: -0.01, p1: 0.002, p2: -0.0015 },
            Distortion::SimpleRadial { k: -0.1 },
            Distortion::None,
        ],
        w,
        h,
    );
    std::fs::create_dir_all(d.join("photos")).unwrap();
    let mut paths = Vec::new();
    for (i, c) in set.cameras.iter().enumerate() {
        let p = d.join("photos").join(&c.name);
        smooth_photo(w, h, i as u32, i == 1).save(&p).unwrap();
        paths.push(p);
    }
    let mlp = d.join("x.mlp");
    let report = write_undistorted_mlp(&mlp, &set, &paths, None, &d.join("x_undistorted")).unwrap();
    assert_eq!(report.files.len(), 3, "one copy per camera with distortion");
    assert!(report.worst_corner_shift_px > 5.0, "{}", report.worst_corner_shift_px);
    let text = std::fs::read_to_string(&mlp).unwrap();
    assert!(text.contains("fileName=\"x_undistorted/img_0.png\""), "names relative to the project: {text}");
    assert!(text.contains("fileName=\"photos/img_3.png\""), "no copy without distortion: {text}");

    let (project, warnings) = read_mlp(&mlp).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    let mut rng = Rng::new(8);
    for (i, (raster, original)) in project.rasters.iter().zip(&set.cameras).enumerate() {
        let copy = PhotoImage::load(&d.join(&raster.filename)).unwrap();
        assert_eq!(copy.bits_per_channel(), if i == 1 { 16 } else { 8 }, "raster {i}: bit depth kept");
        assert_eq!((copy.width, copy.height), (raster.camera.width, raster.camera.height));
        let photo = PhotoImage::load(&paths[i]).unwrap();
        let (mut worst, mut n) = (0.0f32, 0);
        while n < 3000 {
            let x = [rng.range(-1.5, 1.5), rng.range(-1.2, 1.2), rng.range(-0.3, 0.3)];
            let Some(p) = original.project(x) else { continue };
            // Away from the frame's edge, where both images clamp differently.
            if !(p[0] > 2.0 && p[1] > 2.0 && p[0] < w as f64 - 2.0 && p[1] < h as f64 - 2.0) {
                continue;
            }
            let q = raster.camera.project(x).unwrap();
            let (a, b) = (photo.sample(p).unwrap(), copy.sample(q).unwrap());
            for c in 0..3 {
                worst = worst.max((a[c] - b[c]).abs());
            }
            assert!(copy.sample_mask(q).unwrap() > 0.99, "raster {i}: {q:?} is inside the photo");
            n += 1;
        }
        // A bilinear resample of a smooth image: within a few code values.
        assert!(worst < 4.0 / 255.0, "raster {i}: colours differ by {} code values", worst * 255.0);
    }
}

fn photofuse(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_photofuse")).args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn cameras_convert_writes_undistorted_copies_for_bundler_k1_k2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (w, h) = (200, 150);
    let set = cameras(&[Distortion::Bundler { k1: -0.12, k2: 0.02 }, Distortion::Bundler { k1: 0.05, k2: 0.0 }], w, h);
    for (i, c) in set.cameras.iter().enumerate() {
        smooth_photo(w, h, i as u32, false).save(d.join(&c.name)).unwrap();
    }
    let out = d.join("bundle.out");
    write_bundler(&out, &d.join("list.txt"), &set).unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_string();

    let mlp = d.join("meshlab/project.mlp");
    std::fs::create_dir_all(d.join("meshlab")).unwrap();
    let (ok, stdout, stderr) = photofuse(&["cameras", "convert", &s(&out), &s(&mlp)]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("2 photo(s) with lens distortion") && stdout.contains("undistorted"), "{stdout}");
    let (project, _) = read_mlp(&mlp).unwrap();
    for (r, c) in project.rasters.iter().zip(&set.cameras) {
        assert_eq!(r.filename, format!("project_undistorted/{}", c.name));
        assert!(d.join("meshlab").join(&r.filename).is_file());
        assert!(r.camera.distortion.is_identity());
        assert_eq!(
            (r.camera.intrinsics.cx * 2.0, r.camera.intrinsics.cy * 2.0),
            (r.camera.width as f64, r.camera.height as f64)
        );
    }

    // A COLMAP model names the photos relative to its folder, where they are not: refused
    // with the file named, then found with --images (and copied where --undistort-to says).
    let model = d.join("model");
    std::fs::create_dir_all(&model).unwrap();
    photofuse::io::colmap::write_colmap(&model, &set, photofuse::io::colmap::ColmapFormat::Text).unwrap();
    let (ok, _, stderr) = photofuse(&["cameras", "convert", &s(&model), &s(&d.join("b.mlp"))]);
    assert!(!ok && stderr.contains("model/img_0.png") && stderr.contains("--images"), "{stderr}");
    assert!(!d.join("b.mlp").exists(), "a failed convert left a project");
    let (ok, _, stderr) = photofuse(&[
        "cameras",
        "convert",
        &s(&model),
        &s(&d.join("b.mlp")),
        "--images",
        &s(d),
        "--undistort-to",
        &s(&d.join("copies")),
    ]);
    assert!(ok, "{stderr}");
    assert!(d.join("copies/img_0.png").is_file() && d.join("copies/img_1.png").is_file());
}

// ---------------------------------------------------------------------------------------------
// MeshLab's own projection (PyMeshLab)
// ---------------------------------------------------------------------------------------------

/// The Python that has pymeshlab (`PF_PYTHON`, default `python3`).
fn python() -> String {
    std::env::var("PF_PYTHON").unwrap_or_else(|_| "python3".into())
}

fn have_meshlab() -> bool {
    let on_path = |p: &str| {
        std::env::var_os("PATH").is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join(p).is_file()))
    };
    on_path("xvfb-run")
        && Command::new(python()).args(["-c", "import pymeshlab"]).output().is_ok_and(|o| o.status.success())
}

/// Runs MeshLab's `compute_color_from_active_rasters_projection` on `mlp` and returns the
/// vertex colours (0..1).
fn meshlab_colours(mlp: &Path, n: usize, use_alpha: bool) -> Vec<[f32; 3]> {
    let out = mlp.with_extension(format!("colours{}.bin", use_alpha as u8));
    let script = format!(
        "import pymeshlab, numpy as np\nms = pymeshlab.MeshSet()\nms.load_project({mlp:?})\n\
         ms.compute_color_from_active_rasters_projection(usealpha={alpha})\n\
         ms.current_mesh().vertex_color_matrix()[:, :3].astype(np.float32).tofile({out:?})\n",
        mlp = mlp.to_string_lossy(),
        out = out.to_string_lossy(),
        alpha = if use_alpha { "True" } else { "False" }
    );
    let py = mlp.with_extension("py");
    std::fs::write(&py, script).unwrap();
    // Headless MeshLab needs a display for its OpenGL depth maps (docs: environment notes).
    let o = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1280x1024x24"])
        .arg(python())
        .arg(&py)
        .env("QT_QPA_PLATFORM", "xcb")
        .env("QT_PLUGIN_PATH", "/usr/lib/x86_64-linux-gnu/qt5/plugins")
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "MeshLab failed: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(bytes.len(), 12 * n, "MeshLab's vertex count");
    bytes.chunks(12).map(|c| [0, 1, 2].map(|k| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap()))).collect()
}

/// PSNR (dB) of `colours` against `truth` over the vertices `keep` marks.
fn psnr(colours: &[[f32; 3]], truth: &[[f32; 3]], keep: &[bool]) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for ((c, t), _) in colours.iter().zip(truth).zip(keep).filter(|(_, k)| **k) {
        sum += (0..3).map(|k| ((c[k] - t[k]) as f64).powi(2)).sum::<f64>();
        n += 3;
    }
    10.0 * (n.max(1) as f64 / sum).log10()
}

#[test]
fn meshlab_projection_from_the_undistorted_project_scores_as_without_distortion() {
    use photofuse::PointCloud;
    use photofuse::colorize::{ColorizeInputs, ImageSource, colorize};
    use photofuse::io::ply::{PlyData, write_ply};
    use photofuse::projection::ProjectionParams;
    use photofuse::synthetic::textured::{TexturedSceneSpec, textured_scene};

    if !have_meshlab() {
        assert!(std::env::var_os("CI").is_none(), "pymeshlab or xvfb-run is missing, and CI must run this check");
        println!("skipped: pymeshlab or xvfb-run not installed");
        return;
    }
    let spec = TexturedSceneSpec {
        seed: 22,
        n_theta: 256,
        n_z: 192,
        photos: 8,
        width: 640,
        height: 480,
        distortion: Distortion::Bundler { k1: -0.12, k2: 0.02 },
        ..Default::default()
    };
    let scene = textured_scene(&spec);
    // MeshLab's ceiling: the same scene through lenses without distortion.
    let ideal = textured_scene(&TexturedSceneSpec { distortion: Distortion::None, ..spec.clone() });
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scan = PlyData {
        cloud: PointCloud { points: scene.points.clone(), normals: None, colors: None },
        alpha: None,
        faces: scene.faces.clone(),
        scalars: Vec::new(),
    };
    write_ply(&d.join("scan.ply"), &scan).unwrap();
    std::fs::create_dir_all(d.join("photos")).unwrap();
    std::fs::create_dir_all(d.join("ideal")).unwrap();
    let mut paths: Vec<PathBuf> = Vec::new();
    let mut ideal_paths: Vec<PathBuf> = Vec::new();
    for (p, q) in scene.photos.iter().zip(&ideal.photos) {
        let path = d.join("photos").join(&p.camera.name);
        p.image.to_rgb8().save(&path).unwrap();
        paths.push(path);
        let path = d.join("ideal").join(&q.camera.name);
        q.image.to_rgb8().save(&path).unwrap();
        ideal_paths.push(path);
    }
    let set = CameraSet { cameras: scene.photos.iter().map(|p| p.camera.clone()).collect(), points: None };
    let mesh = MlpMesh {
        label: "scan".into(),
        filename: "scan.ply".into(),
        matrix: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        visible: true,
    };
    let with_photos = |set: &CameraSet, paths: &[PathBuf]| {
        let mut p = MlpProject::from_cameras(set);
        for (r, path) in p.rasters.iter_mut().zip(paths) {
            r.filename = path.to_string_lossy().into_owned();
        }
        p.meshes.push(mesh.clone());
        p
    };
    // What MeshLab got before: the photos on the pinhole part of their cameras.
    let pinhole =
        CameraSet { cameras: set.cameras.iter().map(|c| c.with_distortion(Distortion::None)).collect(), points: None };
    write_mlp(&d.join("distorted.mlp"), &with_photos(&pinhole, &paths)).unwrap();
    write_mlp(&d.join("ideal.mlp"), &with_photos(&pinhole, &ideal_paths)).unwrap();
    // Now: the undistorted copies.
    let mut project = with_photos(&set, &paths);
    let report = undistort_rasters(&mut project, &paths, None, &d.join("undistorted")).unwrap();
    write_mlp(&d.join("undistorted.mlp"), &project).unwrap();

    let n = scene.points.len();
    let before = meshlab_colours(&d.join("distorted.mlp"), n, false);
    let after = meshlab_colours(&d.join("undistorted.mlp"), n, false);
    let after_alpha = meshlab_colours(&d.join("undistorted.mlp"), n, true);
    let ceiling = meshlab_colours(&d.join("ideal.mlp"), n, false);
    let inputs = ColorizeInputs {
        scan,
        cameras: set.clone(),
        cameras_path: d.join("photos"),
        images: ImageSource::Folder(d.join("photos")),
        masks: None,
        scan_from_cameras: None,
    };
    let (_, field) = colorize(&inputs, &scene.photos, &ProjectionParams::default(), false).unwrap();
    // The vertices all three colour (MeshLab leaves unseen ones black).
    let seen = |c: &[f32; 3]| c.iter().any(|&v| v > 0.0);
    let keep: Vec<bool> = (0..n)
        .map(|i| field.n_photos[i] > 0 && [&before, &after, &after_alpha, &ceiling].iter().all(|c| seen(&c[i])))
        .collect();
    let count = keep.iter().filter(|&&k| k).count();
    let score = |c: &[[f32; 3]]| psnr(c, &scene.albedo, &keep);
    let (p_before, p_after, p_alpha, p_ceiling, p_photofuse) =
        (score(&before), score(&after), score(&after_alpha), score(&ceiling), score(&field.colors));
    println!(
        "MeshLab projection PSNR against the albedo over {count} vertices: {p_before:.2} dB on the distorted photos \
         (pinhole part), {p_after:.2} dB on the undistorted copies ({p_alpha:.2} dB with usealpha), {p_ceiling:.2} dB \
         on photos taken without distortion; photofuse blend {p_photofuse:.2} dB; the distortion moves the corners \
         {:.1} px",
        report.worst_corner_shift_px
    );
    assert!(count > n / 2, "{count} of {n} vertices compared");
    assert!(p_after > p_before + 0.5, "undistorted {p_after:.2} dB vs distorted {p_before:.2} dB");
    // As well as MeshLab does without distortion at all.
    assert!(p_after > p_ceiling - 0.3, "undistorted {p_after:.2} dB vs no distortion {p_ceiling:.2} dB");
}

#[test]
fn run_writes_undistorted_rasters_into_the_result() {
    use photofuse::PointCloud;
    use photofuse::correction::CorrectionMode;
    use photofuse::io::colmap::{ColmapFormat, write_colmap};
    use photofuse::io::ply::{PlyData, write_ply};
    use photofuse::pipeline::{RunConfig, run};
    use photofuse::synthetic::textured::{TexturedSceneSpec, textured_scene};

    let spec = TexturedSceneSpec {
        seed: 4,
        n_theta: 96,
        n_z: 72,
        photos: 4,
        width: 320,
        height: 240,
        supersample: 1,
        cell_size: 0.05,
        noise: 0.0,
        distortion: Distortion::Radial { k1: -0.3, k2: 0.05 },
        ..Default::default()
    };
    let scene = textured_scene(&spec);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scan = PlyData {
        cloud: PointCloud { points: scene.points.clone(), normals: None, colors: None },
        alpha: None,
        faces: scene.faces.clone(),
        scalars: Vec::new(),
    };
    write_ply(&d.join("scan.ply"), &scan).unwrap();
    std::fs::create_dir_all(d.join("photos")).unwrap();
    for p in &scene.photos {
        p.image.to_rgb8().save(d.join("photos").join(&p.camera.name)).unwrap();
    }
    let set = CameraSet { cameras: scene.photos.iter().map(|p| p.camera.clone()).collect(), points: None };
    std::fs::create_dir_all(d.join("model")).unwrap();
    write_colmap(&d.join("model"), &set, ColmapFormat::Text).unwrap();
    let out = d.join("result");
    let mut config = RunConfig::new(d.join("photos"), d.join("scan.ply"), out.clone());
    config.cameras = Some(d.join("model"));
    config.cameras_in_scan_frame = true;
    config.equalize = false;
    config.projection.correction.mode = CorrectionMode::Off;
    let (summary, _) = run(&config, &|_| {}).unwrap();
    assert_eq!(summary.undistorted_rasters, 4);
    assert!(summary.undistortion_corner_shift_px > 3.0, "{}", summary.undistortion_corner_shift_px);
    assert!(!summary.warnings.iter().any(|w| w.contains("project.mlp")), "{:?}", summary.warnings);
    assert!(!out.join(".photofuse-run.tmp").exists());
    let (project, _) = read_mlp(&out.join("project.mlp")).unwrap();
    assert_eq!(project.rasters.len(), 4);
    let mut rng = Rng::new(2);
    for (r, truth) in project.rasters.iter().zip(&set.cameras) {
        assert_eq!(r.filename, format!("undistorted/{}", truth.name), "relative to result/");
        assert!(r.camera.distortion.is_identity());
        let copy = PhotoImage::load(&out.join(&r.filename)).unwrap();
        let photo = PhotoImage::load(&d.join("photos").join(&truth.name)).unwrap();
        // Scan vertices the camera sees: the same colour in the photo and in the copy.
        let pinhole = truth.with_distortion(Distortion::None);
        let (mut n, mut sum, mut sum_pinhole) = (0, 0.0f64, 0.0f64);
        for _ in 0..200_000 {
            if n == 300 {
                break;
            }
            let x = scene.points[(rng.uniform() * scene.points.len() as f64) as usize % scene.points.len()];
            let Some(p) = truth.project(x) else { continue };
            // Where the distortion moves the point by a pixel or more.
            let moved = pinhole.project(x).is_some_and(|q| (q[0] - p[0]).hypot(q[1] - p[1]) > 1.0);
            if !(p[0] > 2.0 && p[1] > 2.0 && p[0] < 318.0 && p[1] < 238.0 && moved) {
                continue;
            }
            let (a, b) = (photo.sample(p).unwrap(), copy.sample(r.camera.project(x).unwrap()).unwrap());
            sum += (0..3).map(|c| (a[c] - b[c]).abs() as f64).sum::<f64>() / 3.0;
            // What MeshLab showed before: the photo itself on the pinhole part of the camera.
            if let Some(c) = pinhole.project(x).and_then(|q| photo.sample(q)) {
                sum_pinhole += (0..3).map(|k| (a[k] - c[k]).abs() as f64).sum::<f64>() / 3.0;
            }
            n += 1;
        }
        println!(
            "{}: mean difference {:.4} (photo on the pinhole camera: {:.4})",
            truth.name,
            sum / n as f64,
            sum_pinhole / n as f64
        );
        // The texture has sharp cell edges, so a resample blurs a little; the photo on the
        // pinhole camera (what MeshLab showed before) differs about five times as much.
        assert!(n >= 100, "{}: {n} vertices compared", truth.name);
        assert!(sum / (n as f64) < 0.04, "{}: mean difference {}", truth.name, sum / n as f64);
        assert!(sum < 0.3 * sum_pinhole, "{}: the copy is not better placed than the photo", truth.name);
    }
}
