//! Tiled colouring (`--tile-points`, `photofuse tiles ...`) against the in-memory colouring on
//! the textured vase of `synthetic::textured`: the same PLY, resumption without redoing
//! finished tiles, damaged or foreign tiles never merged, and the refusals.

use std::path::{Path, PathBuf};

use photofuse::camera::CameraSet;
use photofuse::io::cameras::write_camera_set;
use photofuse::io::ply::{PlyData, ScalarField, read_ply, write_ply};
use photofuse::synthetic::textured::{TexturedSceneSpec, textured_scene};
use photofuse::{Colors, PointCloud};

mod common;
use common::{photofuse, s, write_masked_photos};

/// The vase (an open tube, 12 288 vertices) and 8 photos with alpha masks, written to `dir`;
/// `seed` changes the texture. Returns the scan, the cameras and the photo folder.
fn write_scene(dir: &Path, seed: u64) -> (PathBuf, PathBuf, PathBuf) {
    write_scene_with(dir, seed, false)
}

/// As [`write_scene`]; `closed` closes the scan with caps at foot and mouth (a closed,
/// outward-oriented mesh, which the in-memory projection draws with back faces culled).
fn write_scene_with(dir: &Path, seed: u64, closed: bool) -> (PathBuf, PathBuf, PathBuf) {
    let scene = textured_scene(&TexturedSceneSpec {
        seed,
        n_theta: 128,
        n_z: 96,
        photos: 8,
        width: 320,
        height: 240,
        supersample: 1,
        ..Default::default()
    });
    let cameras: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let model = dir.join("model");
    std::fs::create_dir_all(&model).unwrap();
    write_camera_set(&model, &CameraSet { cameras, points: None }).unwrap();
    let photos = dir.join("photos");
    write_masked_photos(&photos, &scene.photos);
    // The scan carries a scalar field of its own, which the output must keep.
    let (points, faces) = if closed {
        photofuse::synthetic::textured::closed_vase(&scene.points, &scene.faces, 128)
    } else {
        (scene.points.clone(), scene.faces.clone())
    };
    let n = points.len();
    let scalars =
        vec![ScalarField { name: "scanner_intensity".into(), values: (0..n).map(|i| i as f32 * 0.5).collect() }];
    let scan = dir.join("scan.ply");
    write_ply(&scan, &PlyData { cloud: PointCloud::from_points(points), faces, scalars, ..Default::default() })
        .unwrap();
    (scan, model, photos)
}

fn colorize(scan: &Path, model: &Path, photos: &Path, out: &Path, extra: &[&str]) -> (bool, String, String) {
    let mut args =
        vec!["colorize", "--quiet", "--scan", s(scan), "--cameras", s(model), "--images", s(photos), "--out", s(out)];
    args.extend_from_slice(extra);
    photofuse(&args)
}

fn field<'a>(ply: &'a PlyData, name: &str) -> &'a [f32] {
    &ply.scalars.iter().find(|f| f.name == name).unwrap_or_else(|| panic!("no {name}")).values
}

/// The tiled output is the in-memory output: colours within 1/255, fields within 1e-6
/// relative, the same uncoloured points, normals, faces and the scan's own field.
fn assert_same(tiled: &PlyData, memory: &PlyData) {
    assert_eq!(tiled.cloud.points, memory.cloud.points);
    assert_eq!(tiled.faces, memory.faces);
    assert_eq!(tiled.cloud.normals, memory.cloud.normals);
    let names: Vec<_> = tiled.scalars.iter().map(|f| f.name.as_str()).collect();
    let want: Vec<_> = memory.scalars.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, want);
    let (Some(Colors::Rgb8(a)), Some(Colors::Rgb8(b))) = (&tiled.cloud.colors, &memory.cloud.colors) else {
        panic!("8-bit colours expected")
    };
    let worst = a.iter().zip(b).flat_map(|(x, y)| (0..3).map(move |k| (x[k] as i32 - y[k] as i32).abs())).max();
    assert!(worst <= Some(1), "colours differ by {worst:?}");
    for f in &memory.scalars {
        for (i, (x, y)) in field(tiled, &f.name).iter().zip(&f.values).enumerate() {
            assert!((x - y).abs() <= 1e-6 * y.abs().max(1e-30), "{} at {i}: {x} vs {y}", f.name);
        }
    }
    let unseen = |p: &PlyData| field(p, "scalar_n_photos").iter().map(|&k| k == 0.0).collect::<Vec<_>>();
    assert_eq!(unseen(tiled), unseen(memory));
}

#[test]
fn tiles_give_the_in_memory_result_and_resume_without_redoing_work() {
    let dir = tempfile::tempdir().unwrap();
    let (scan, model, photos) = write_scene(dir.path(), 3);
    let memory_out = dir.path().join("memory.ply");
    let (ok, _, err) = colorize(&scan, &model, &photos, &memory_out, &["--no-correction"]);
    assert!(ok, "{err}");
    let memory = read_ply(&memory_out).unwrap();
    let coloured = field(&memory, "scalar_n_photos").iter().filter(|&&k| k > 0.0).count();
    assert!(coloured > memory.cloud.points.len() / 2, "{coloured} coloured");

    // Step by step, as a cluster runs it: plan, one tile, then the rest through `colorize`.
    let work = dir.path().join("work");
    let (ok, stdout, err) = photofuse(&[
        "tiles",
        "plan",
        "--quiet",
        "--no-correction",
        "--scan",
        s(&scan),
        "--cameras",
        s(&model),
        "--images",
        s(&photos),
        "--tile-points",
        "1500",
        "--dir",
        s(&work),
    ]);
    assert!(ok, "{err}");
    let plan = photofuse::tiling::TilePlan::load(&work).unwrap();
    assert!(plan.tiles.len() >= 8, "{stdout}: {} tiles", plan.tiles.len());
    assert!(plan.tiles.iter().all(|t| t.points <= 1500));
    assert_eq!(plan.tiles.iter().map(|t| t.points).sum::<usize>(), memory.cloud.points.len());
    let (ok, _, err) = photofuse(&["tiles", "colour", "--quiet", "--dir", s(&work), "--tile", "0"]);
    assert!(ok, "{err}");
    let first = work.join("out/tile_000000.ply");
    let stamp = std::fs::metadata(&first).unwrap().modified().unwrap();
    // Merging now names the first tile without output and writes nothing.
    let merged = dir.path().join("merged.ply");
    let (ok, _, err) = photofuse(&["tiles", "merge", "--quiet", "--dir", s(&work), "--out", s(&merged)]);
    assert!(!ok && err.contains("tile 1") && err.contains("no output"), "{err}");
    assert!(!merged.exists());

    let tiled_out = dir.path().join("tiled.ply");
    let (ok, stdout, err) = colorize(
        &scan,
        &model,
        &photos,
        &tiled_out,
        &["--no-correction", "--tile-points", "1500", "--work-dir", s(&work)],
    );
    assert!(ok, "{err}");
    assert!(stdout.contains("1 kept from an earlier run, plan reused"), "{stdout}");
    assert_eq!(std::fs::metadata(&first).unwrap().modified().unwrap(), stamp, "tile 0 was redone");
    assert_same(&read_ply(&tiled_out).unwrap(), &memory);

    // A damaged tile output is found, never merged, and redone by the next run.
    let second = work.join("out/tile_000001.ply");
    let bytes = std::fs::read(&second).unwrap();
    std::fs::write(&second, &bytes[..bytes.len() / 2]).unwrap();
    let (ok, stdout, _) = photofuse(&["tiles", "status", "--dir", s(&work), "--json"]);
    assert!(ok);
    let status: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert!(status["invalid"]["1"].as_str().unwrap().contains("damaged"), "{stdout}");
    let (ok, _, err) = photofuse(&["tiles", "merge", "--quiet", "--dir", s(&work), "--out", s(&merged)]);
    assert!(!ok && err.contains("tile 1") && err.contains("not merged"), "{err}");
    let (ok, stdout, err) = colorize(
        &scan,
        &model,
        &photos,
        &tiled_out,
        &["--no-correction", "--tile-points", "1500", "--work-dir", s(&work)],
    );
    assert!(ok, "{err}");
    assert!(stdout.contains(&format!("{} kept", plan.tiles.len() - 1)), "{stdout}");
    assert_same(&read_ply(&tiled_out).unwrap(), &memory);

    // The default work folder, and the whole run in one go with a small memory cap.
    let capped = dir.path().join("capped.ply");
    let (ok, _, err) = colorize(&scan, &model, &photos, &capped, &["--no-correction", "--tile-points", "700"]);
    assert!(ok, "{err}");
    assert!(dir.path().join("capped.ply.tiles/plan.json").is_file());
    assert_same(&read_ply(&capped).unwrap(), &memory);
}

#[test]
fn foreign_tiles_and_impossible_requests_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    let (scan_a, model_a, photos_a) = write_scene(&a, 5);
    let (scan_b, model_b, photos_b) = write_scene(&b, 6);
    let work_a = a.join("work");
    let out = dir.path().join("out.ply");
    let tiled = ["--no-correction", "--tile-points", "3000", "--work-dir"];
    let mut args = tiled.to_vec();
    args.push(s(&work_a));
    let (ok, _, err) = colorize(&scan_a, &model_a, &photos_a, &out, &args);
    assert!(ok, "{err}");
    // Another scene's inputs with scene A's tile folder: refused, A's tiles untouched.
    let other = dir.path().join("other.ply");
    let (ok, _, err) = colorize(&scan_b, &model_b, &photos_b, &other, &args);
    assert!(!ok && err.contains("holds tiles of other inputs"), "{err}");
    assert!(!other.exists());
    // Scene B's plan with one of scene A's tile outputs copied in: that tile is never merged.
    let work_b = b.join("work");
    let mut args_b = tiled.to_vec();
    args_b.push(s(&work_b));
    let (ok, _, err) = colorize(&scan_b, &model_b, &photos_b, &other, &args_b);
    assert!(ok, "{err}");
    for ext in ["ply", "json"] {
        std::fs::copy(work_a.join(format!("out/tile_000002.{ext}")), work_b.join(format!("out/tile_000002.{ext}")))
            .unwrap();
    }
    let merged = dir.path().join("merged.ply");
    let (ok, _, err) = photofuse(&["tiles", "merge", "--quiet", "--dir", s(&work_b), "--out", s(&merged)]);
    assert!(!ok && err.contains("tile 2") && err.contains("other inputs"), "{err}");
    assert!(!merged.exists());
    // A cap below one tile and the photos in flight: refused up front with the figure.
    let (ok, _, err) = colorize(&scan_b, &model_b, &photos_b, &other, &["--no-correction", "--max-memory", "20MiB"]);
    assert!(!ok && err.contains("max-memory") && err.contains("at least"), "{err}");
    // A photo changed after planning: the merge recomputes the digest and refuses.
    let (ok, _, err) = photofuse(&["tiles", "colour", "--quiet", "--dir", s(&work_b), "--tile", "2"]);
    assert!(ok, "{err}");
    let first_photo = std::fs::read_dir(&photos_b).unwrap().flatten().map(|e| e.path()).min().unwrap();
    let img = image::open(&first_photo).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(20));
    img.save(&first_photo).unwrap();
    let (ok, _, err) = photofuse(&["tiles", "merge", "--quiet", "--dir", s(&work_b), "--out", s(&merged)]);
    assert!(!ok && err.contains("changed since the tiles were made"), "{err}");
    // A photo missing when a tile job runs: the error names the tile, its file and the photo.
    std::fs::remove_file(&first_photo).unwrap();
    let (ok, _, err) = photofuse(&["tiles", "colour", "--quiet", "--dir", s(&work_a), "--tile", "1"]);
    assert!(ok, "scene A's photos are still there: {err}");
    let name = first_photo.file_name().unwrap().to_str().unwrap();
    std::fs::remove_file(photos_a.join(name)).unwrap();
    std::fs::remove_file(work_a.join("out/tile_000001.json")).unwrap();
    let (ok, _, err) = photofuse(&["tiles", "colour", "--quiet", "--dir", s(&work_a), "--tile", "1"]);
    assert!(!ok && err.contains("tile 1 (") && err.contains("tile_000001.pts") && err.contains(name), "{err}");
}

#[test]
fn a_tight_cap_sums_normals_in_several_passes_and_draws_depth_in_batches() {
    use photofuse::colorize::ImageSource;
    use photofuse::projection::{ProjectionParams, mesh};
    use photofuse::tiling::files::read_tile;
    use photofuse::tiling::memory::{MIN_TILE_POINTS, MemoryBudget, POSITION_BYTES};
    use photofuse::tiling::plan::plan_tiles;

    let dir = tempfile::tempdir().unwrap();
    let (scan, model, photos) = write_scene(dir.path(), 9);
    let inputs = photofuse::tiling::TileInputs {
        scan: scan.clone(),
        cameras: model,
        images: ImageSource::Folder(photos),
        masks: None,
        transform: None,
    };
    let ply = read_ply(&scan).unwrap();
    let n = ply.cloud.points.len() as u64;
    let px = 320 * 240;
    // The planner's least cap: the positions are not held (the triangles' corners are
    // dereferenced out of core, in ranges of 4 096 vertices), three passes over the faces sum
    // the normals, and the depth buffers are drawn one photo a pass (the tile size is given, so
    // the cap need not hold a tile job). Then a cap that holds all.
    let least = MemoryBudget { cap_bytes: 0, photos_in_flight: 1 }.plan_need(px);
    let tight = MemoryBudget { cap_bytes: least, photos_in_flight: 1 };
    assert_eq!(tight.plan_room(px), MIN_TILE_POINTS * POSITION_BYTES);
    assert_eq!(n, 3 * MIN_TILE_POINTS);
    assert_eq!(tight.normal_range(n, 0, px), MIN_TILE_POINTS);
    assert_eq!(tight.depth_batch(0, px), 1);
    let ample = MemoryBudget { cap_bytes: 1 << 40, photos_in_flight: 1 };
    assert!(n * POSITION_BYTES < ample.plan_room(px));
    let expected = mesh::vertex_normals(&ply.cloud.points, &ply.faces);
    let cameras = photofuse::io::cameras::read_camera_set(&inputs.cameras).unwrap().0;
    let whole: Vec<_> = cameras
        .cameras
        .iter()
        .map(|cam| photofuse::projection::visibility::DepthBuffer::rasterise_mesh(cam, &ply.cloud.points, &ply.faces))
        .collect();
    for (name, budget) in [("tight", tight), ("ample", ample)] {
        let work = dir.path().join(name);
        let plan = plan_tiles(&inputs, &ProjectionParams::default(), false, &work, &budget, Some(2000), &|_, _, _| {})
            .unwrap();
        let mut seen = vec![false; n as usize];
        for t in 0..plan.tiles.len() {
            let tile = read_tile(&plan.tile_file(&work, t)).unwrap();
            for (k, &i) in tile.indices.iter().enumerate() {
                assert_eq!(tile.normals[k], expected[i as usize], "{name}: vertex {i}");
                assert_eq!(tile.points[k], ply.cloud.points[i as usize]);
                assert!(!std::mem::replace(&mut seen[i as usize], true), "vertex {i} twice");
            }
        }
        assert!(seen.iter().all(|&v| v));
        assert_eq!(plan.triangles, ply.faces.len());
        // The depth buffers are the whole mesh's, as the in-memory projection draws them.
        for (k, cam) in cameras.cameras.iter().enumerate() {
            let depth =
                photofuse::tiling::files::read_depth(&plan.depth_file(&work, k), cam.width, cam.height).unwrap();
            assert_eq!(depth, whole[k], "{name}: photo {k}");
        }
        // The planner's temporary files are gone.
        let left: Vec<_> = std::fs::read_dir(&work)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|f| f.ends_with(".tmp"))
            .collect();
        assert!(left.is_empty(), "{name}: {left:?}");
    }
}

#[test]
fn a_closed_mesh_tiled_equals_it_in_memory() {
    let dir = tempfile::tempdir().unwrap();
    let (scan, model, photos) = write_scene_with(dir.path(), 4, true);
    let ply = read_ply(&scan).unwrap();
    assert!(photofuse::projection::mesh::is_closed_outward(&ply.cloud.points, &ply.faces));
    let memory = dir.path().join("memory.ply");
    let (ok, _, err) = colorize(&scan, &model, &photos, &memory, &["--no-correction"]);
    assert!(ok, "{err}");
    let tiled = dir.path().join("tiled.ply");
    let (ok, _, err) = colorize(&scan, &model, &photos, &tiled, &["--no-correction", "--tile-points", "2500"]);
    assert!(ok, "{err}");
    assert_same(&read_ply(&tiled).unwrap(), &read_ply(&memory).unwrap());
}

/// A cloud (no faces), with its own normals and without (PCA normals from neighbours), tiled
/// equals it in memory: the splat radii and normals come from each point's neighbours across tile
/// borders (tiles of 1 500 points, halos around them), and the depth buffers splat every tile.
/// The points are jittered (seeded) so that no two neighbours tie in distance. Also with the
/// consensus correction (its fit on every vertex: no silhouettes for a cloud).
#[test]
fn a_cloud_tiled_equals_it_in_memory() {
    let dir = tempfile::tempdir().unwrap();
    let (scan, model, photos) = write_scene(dir.path(), 6);
    let mesh = read_ply(&scan).unwrap();
    let normals = photofuse::projection::mesh::vertex_normals(&mesh.cloud.points, &mesh.faces);
    let mut rng = photofuse::synthetic::Rng::new(61);
    let points: Vec<[f64; 3]> = mesh.cloud.points.iter().map(|p| p.map(|c| c + 2e-4 * (rng.uniform() - 0.5))).collect();
    for (name, with_normals, extra) in [
        ("own_normals", true, &["--no-correction"][..]),
        ("pca_normals", false, &["--no-correction"][..]),
        ("pca_corrected", false, &[][..]),
    ] {
        let cloud = dir.path().join(format!("{name}.ply"));
        let mut c = PointCloud::from_points(points.clone());
        if with_normals {
            c.normals = Some(normals.clone());
        }
        write_ply(&cloud, &PlyData { cloud: c, scalars: mesh.scalars.clone(), ..Default::default() }).unwrap();
        let memory = dir.path().join(format!("{name}_memory.ply"));
        let (ok, _, err) = colorize(&cloud, &model, &photos, &memory, extra);
        assert!(ok, "{name}: {err}");
        let tiled = dir.path().join(format!("{name}_tiled.ply"));
        let mut args = extra.to_vec();
        args.extend(["--tile-points", "1500"]);
        let (ok, stdout, err) = colorize(&cloud, &model, &photos, &tiled, &args);
        assert!(ok, "{name}: {err}");
        let tiles: usize = stdout.split("tiled: ").nth(1).and_then(|r| r.split(' ').next()?.parse().ok()).unwrap();
        assert!(tiles >= 8, "{name}: {stdout}");
        let (tiled, memory) = (read_ply(&tiled).unwrap(), read_ply(&memory).unwrap());
        let coloured = field(&memory, "scalar_n_photos").iter().filter(|&&k| k > 0.0).count();
        assert!(coloured > points.len() / 2, "{name}: {coloured} coloured");
        assert_same(&tiled, &memory);
    }
}

/// Masks without an edge (here all object) are named by the tiled run as in memory.
#[test]
fn masks_without_an_edge_are_named_tiled_as_in_memory() {
    let dir = tempfile::tempdir().unwrap();
    let (scan, model, photos) = write_scene(dir.path(), 5);
    let masks = dir.path().join("masks");
    std::fs::create_dir_all(&masks).unwrap();
    for entry in std::fs::read_dir(&photos).unwrap() {
        let path = entry.unwrap().path();
        let img = image::open(&path).unwrap();
        image::GrayImage::from_pixel(img.width(), img.height(), image::Luma([255]))
            .save(masks.join(path.file_name().unwrap()))
            .unwrap();
    }
    let warned = |err: &str| -> Vec<String> {
        let mut w: Vec<String> =
            err.lines().filter(|l| l.contains("warning") && l.contains("mask")).map(String::from).collect();
        w.sort();
        w
    };
    let m = ["--no-correction", "--masks", s(&masks)];
    let (ok, _, err_memory) = colorize(&scan, &model, &photos, &dir.path().join("memory.ply"), &m);
    assert!(ok, "{err_memory}");
    let tiled = ["--no-correction", "--masks", s(&masks), "--tile-points", "3000"];
    let (ok, _, err_tiled) = colorize(&scan, &model, &photos, &dir.path().join("tiled.ply"), &tiled);
    assert!(ok, "{err_tiled}");
    let want = warned(&err_memory);
    assert_eq!(want.len(), 8, "{err_memory}");
    assert_eq!(warned(&err_tiled), want);
}
