//! The local correction and exposure compensation tile by tile, against the in-memory path on
//! a misregistered textured vase (an open tube, masks of the whole object): the consensus's
//! fields fitted once by the plan and applied per tile give the in-memory PLY when the fit
//! sees every vertex, and stay close to it (and well above the plain blend) on a sample; the
//! paper's per-point correction and the exposure gains likewise.

use std::path::{Path, PathBuf};

use photofuse::camera::CameraSet;
use photofuse::io::cameras::write_camera_set;
use photofuse::io::ply::{PlyData, read_ply, write_ply};
use photofuse::synthetic::textured::{CameraErrors, TexturedScene, TexturedSceneSpec, disturb_cameras, textured_scene};
use photofuse::{Colors, PointCloud};

mod common;
use common::{photofuse, s, write_masked_photos};

/// The vase (160 × 120 vertices), 10 photos of 400 × 300 with masks and exposure differences,
/// the cameras disturbed (about 0.2°, 0.2 % focal, 0.4 % rig scale).
fn write_scene(dir: &Path) -> (TexturedScene, [PathBuf; 3]) {
    let scene = textured_scene(&TexturedSceneSpec {
        seed: 7,
        n_theta: 160,
        n_z: 120,
        photos: 10,
        width: 400,
        height: 300,
        supersample: 1,
        ..Default::default()
    });
    let truth: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let cameras = disturb_cameras(&truth, &CameraErrors::default());
    let model = dir.join("model");
    std::fs::create_dir_all(&model).unwrap();
    write_camera_set(&model, &CameraSet { cameras, points: None }).unwrap();
    let photos = dir.join("photos");
    write_masked_photos(&photos, &scene.photos);
    let scan = dir.join("scan.ply");
    write_ply(
        &scan,
        &PlyData {
            cloud: PointCloud::from_points(scene.points.clone()),
            faces: scene.faces.clone(),
            ..Default::default()
        },
    )
    .unwrap();
    (scene, [scan, model, photos])
}

fn colorize(paths: &[PathBuf; 3], out: &Path, extra: &[&str]) -> (bool, String, String) {
    let [scan, model, photos] = paths;
    let mut args =
        vec!["colorize", "--quiet", "--scan", s(scan), "--cameras", s(model), "--images", s(photos), "--out", s(out)];
    args.extend_from_slice(extra);
    photofuse(&args)
}

fn run(paths: &[PathBuf; 3], out: &Path, extra: &[&str]) -> (PlyData, String) {
    let (ok, stdout, err) = colorize(paths, out, extra);
    assert!(ok, "{extra:?}: {err}");
    (read_ply(out).unwrap(), stdout)
}

fn field<'a>(ply: &'a PlyData, name: &str) -> &'a [f32] {
    &ply.scalars.iter().find(|f| f.name == name).unwrap_or_else(|| panic!("no {name}")).values
}

fn rgb8(ply: &PlyData) -> &[[u8; 3]] {
    match &ply.cloud.colors {
        Some(Colors::Rgb8(c)) => c,
        _ => panic!("8-bit colours expected"),
    }
}

/// PSNR (dB) of the coloured points against the true albedo.
fn psnr(scene: &TexturedScene, ply: &PlyData) -> f64 {
    let seen = field(ply, "scalar_n_photos");
    let (mut sum, mut n) = (0.0, 0);
    for ((c, a), &k) in rgb8(ply).iter().zip(&scene.albedo).zip(seen) {
        if k > 0.0 {
            sum += (0..3).map(|ch| (c[ch] as f64 / 255.0 - a[ch] as f64).powi(2)).sum::<f64>();
            n += 3;
        }
    }
    10.0 * (n as f64 / sum).log10()
}

/// The same bytes: the same points, faces, colours, and every field with the same values (bit
/// for bit) in the same order.
fn assert_same(tiled: &PlyData, memory: &PlyData) {
    assert_eq!(tiled.cloud.points, memory.cloud.points);
    assert_eq!(tiled.faces, memory.faces);
    let names: Vec<_> = tiled.scalars.iter().map(|f| f.name.as_str()).collect();
    let want: Vec<_> = memory.scalars.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, want);
    let differ = rgb8(tiled).iter().zip(rgb8(memory)).filter(|(x, y)| x != y).count();
    assert_eq!(differ, 0, "{differ} colours differ");
    for f in &memory.scalars {
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let differ = bits(field(tiled, &f.name)).iter().zip(bits(&f.values)).filter(|(x, y)| **x != *y).count();
        assert_eq!(differ, 0, "{}: {differ} values differ", f.name);
    }
}

#[test]
fn consensus_tiles_apply_one_global_fit_and_equal_the_in_memory_correction() {
    let dir = tempfile::tempdir().unwrap();
    let (scene, paths) = write_scene(dir.path());
    let n = scene.points.len();
    let (blend, _) = run(&paths, &dir.path().join("blend.ply"), &["--no-correction"]);
    let (memory, _) = run(&paths, &dir.path().join("memory.ply"), &[]);
    let (p_blend, p_memory) = (psnr(&scene, &blend), psnr(&scene, &memory));
    // The correction has real work to do here, so the equality below is not trivial.
    assert!(p_memory > p_blend + 1.0, "blend {p_blend:.2} dB, corrected {p_memory:.2} dB");
    let moved = field(&memory, "scalar_displacement_px").iter().filter(|&&d| d > 0.3).count();
    assert!(moved > n / 4, "{moved} of {n} points moved");

    // Every vertex fitted (the scan is below the fit's sample size): the in-memory PLY.
    let work = dir.path().join("work");
    let (tiled, stdout) =
        run(&paths, &dir.path().join("tiled.ply"), &["--tile-points", "4000", "--work-dir", s(&work)]);
    let plan = photofuse::tiling::TilePlan::load(&work).unwrap();
    assert!(plan.tiles.len() >= 5, "{} tiles", plan.tiles.len());
    assert!(stdout.contains(&format!("fitted once on {n} of {n} vertices")), "{stdout}");
    assert_same(&tiled, &memory);
    let fit = photofuse::tiling::fit::GlobalFit::load(&work).unwrap();
    assert_eq!((fit.stride, fit.points, fit.photos.len()), (1, n, 10));
    assert!(fit.silhouette_samples.is_some_and(|s| s > 0), "{:?}", fit.silhouette_samples);
    // It held only the photos' blocks its anchors read, within the estimate the cap was checked with.
    assert!(
        fit.copy_bytes > 0 && fit.copy_bytes as u64 <= fit.copy_bytes_estimate,
        "{} of {}",
        fit.copy_bytes,
        fit.copy_bytes_estimate
    );

    // The fit on a quarter of the vertices: not the same fields, but as good within a fraction
    // of a decibel, and a tile job run alone on the cluster side applies them the same way.
    let sampled = dir.path().join("sampled");
    let quarter = (n / 4).to_string();
    let (ok, stdout, err) = photofuse(&[
        "tiles",
        "plan",
        "--quiet",
        "--scan",
        s(&paths[0]),
        "--cameras",
        s(&paths[1]),
        "--images",
        s(&paths[2]),
        "--tile-points",
        "4000",
        "--fit-points",
        &quarter,
        "--dir",
        s(&sampled),
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("planned"), "{stdout}");
    let fit = photofuse::tiling::fit::GlobalFit::load(&sampled).unwrap();
    assert_eq!(fit.stride, 4);
    let out = dir.path().join("sampled.ply");
    let (subsampled, _) =
        run(&paths, &out, &["--tile-points", "4000", "--fit-points", &quarter, "--work-dir", s(&sampled)]);
    let p_sampled = psnr(&scene, &subsampled);
    eprintln!("blend {p_blend:.2} dB, in memory {p_memory:.2} dB, fitted on a quarter {p_sampled:.2} dB");
    assert!(
        p_sampled > p_memory - 0.5 && p_sampled > p_blend + 1.0,
        "blend {p_blend:.2}, in memory {p_memory:.2}, fitted on a quarter {p_sampled:.2} dB"
    );
}

#[test]
fn paper_correction_and_exposure_gains_tiled_equal_them_in_memory() {
    let dir = tempfile::tempdir().unwrap();
    let (_, paths) = write_scene(dir.path());
    let (memory, _) = run(&paths, &dir.path().join("memory.ply"), &["--correction", "paper"]);
    let (tiled, _) = run(
        &paths,
        &dir.path().join("tiled.ply"),
        &["--correction", "paper", "--tile-points", "3000", "--work-dir", s(&dir.path().join("w"))],
    );
    assert_same(&tiled, &memory);
    // The paper's mode needs no global fit.
    assert!(!dir.path().join("w/fit.json").exists());

    // Exposure compensation (library only): gains fitted once, applied per tile.
    use photofuse::colorize::{ColorizeInputs, ImageSource, colorize_streaming};
    use photofuse::projection::ProjectionParams;
    use photofuse::tiling::{MemoryBudget, TileInputs, run::colour_tiled};
    let params = ProjectionParams { exposure_iterations: 2, ..Default::default() };
    let [scan, model, photos] = &paths;
    let (cameras, _) = photofuse::io::cameras::read_camera_set(model).unwrap();
    let inputs = ColorizeInputs {
        scan: read_ply(scan).unwrap(),
        cameras,
        cameras_path: model.clone(),
        images: ImageSource::Folder(photos.clone()),
        masks: None,
        scan_from_cameras: None,
    };
    let (memory, field) = colorize_streaming(&inputs, &params, false, &|_, _| {}).unwrap();
    let spread = field.photo_gains.iter().fold((f32::MAX, f32::MIN), |(a, b), &g| (a.min(g), b.max(g)));
    assert!(spread.1 - spread.0 > 0.02, "gains {:?}", field.photo_gains);
    let tile_inputs = TileInputs {
        scan: scan.clone(),
        cameras: model.clone(),
        images: ImageSource::Folder(photos.clone()),
        masks: None,
        transform: None,
    };
    let out = dir.path().join("exposure.ply");
    let report = colour_tiled(
        &tile_inputs,
        &params,
        false,
        &dir.path().join("we"),
        &out,
        &MemoryBudget::new(1 << 30),
        Some(3000),
        &|_| {},
    )
    .unwrap();
    assert!(report.tiles >= 5);
    assert_eq!(report.fit.as_ref().unwrap().gains, field.photo_gains);
    let tiled = read_ply(&out).unwrap();
    assert_eq!(rgb8(&tiled), rgb8(&memory), "exposure-compensated colours tiled and in memory");
}

/// `photofuse run` tile by tile (`--tile-points`): the same coloured PLY and correction
/// summary as the in-memory run, the outputs MeshLab opens, and no report (said in run.json).
#[test]
fn run_colours_tile_by_tile_as_in_memory() {
    let dir = tempfile::tempdir().unwrap();
    let (_, [scan, model, photos]) = write_scene(dir.path());
    let run = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "run",
            "--quiet",
            "--images",
            s(&photos),
            "--scan",
            s(&scan),
            "--cameras",
            s(&model),
            "--cameras-in-scan-frame",
            "--out",
            s(out),
        ];
        args.extend_from_slice(extra);
        let (ok, stdout, err) = photofuse(&args);
        assert!(ok, "{extra:?}: {err}");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
        (read_ply(&out.join("coloured.ply")).unwrap(), summary, stdout)
    };
    let (memory, m, _) = run(&dir.path().join("mem"), &[]);
    let (tiled, t, _) = run(&dir.path().join("tiled"), &["--tile-points", "4000"]);
    assert!(dir.path().join("tiled/work/tiles/plan.json").is_file());
    assert!(dir.path().join("tiled/work/tiles/fit.json").is_file());
    assert_same(&tiled, &memory);
    for key in ["coloured_points", "correction_matches", "scan_points", "scan_faces", "correction_photos"] {
        assert_eq!(t[key], m[key], "{key}");
    }
    let (a, b) = (t["mean_displacement_px"].as_f64().unwrap(), m["mean_displacement_px"].as_f64().unwrap());
    assert!(b > 0.3 && a == b, "mean displacement {a} vs {b}");
    for name in ["project.mlp", "cameras", "transform.json"] {
        assert!(dir.path().join("tiled").join(name).exists(), "{name}");
    }
    assert!(dir.path().join("mem/report.html").is_file());
    assert!(!dir.path().join("tiled/report.html").exists());
    let warnings = t["warnings"].to_string();
    assert!(warnings.contains("report.html"), "{warnings}");
}
