//! Textured colouring, library and `colorize --texture`: the seeded vase of
//! `synthetic::textured` (photos rendered from the textured geometry, true albedo known), its
//! photos written as PNG with alpha masks and its cameras as a COLMAP model.
//!
//! Scores are PSNR against the true albedo at seeded surface points: a texture is sampled
//! bilinearly by UV at points of its mesh's faces, per-vertex colour is interpolated over the
//! faces (as a viewer shows it); the truth is the albedo of the solid of revolution at the
//! point's angle and height (the nearest true-surface point).

use std::path::{Path, PathBuf};

use photofuse::camera::CameraSet;
use photofuse::colorize::{ColorizeInputs, ImageSource, colorize_streaming};
use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::io::cameras::write_camera_set;
use photofuse::io::ply::{PlyData, read_ply, write_ply};
use photofuse::projection::ProjectionParams;
use photofuse::synthetic::textured::{CameraErrors, TexturedScene, TexturedSceneSpec, disturb_cameras, textured_scene};
use photofuse::texture::colour::{TexturedOptions, colorize_textured};
use photofuse::{Colors, PointCloud};

mod common;
use common::{photofuse, s, write_masked_photos};

fn spec() -> TexturedSceneSpec {
    TexturedSceneSpec { n_theta: 256, n_z: 192, photos: 12, ..Default::default() }
}

/// Writes the scene's scan, photos (masks as alpha) and the cameras (`disturbed` or true) into
/// `dir`; returns the scan's path.
fn write_scene(dir: &Path, scene: &TexturedScene, disturbed: bool) -> PathBuf {
    let truth: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let cameras = if disturbed { disturb_cameras(&truth, &CameraErrors::default()) } else { truth };
    std::fs::create_dir_all(dir.join("model")).unwrap();
    write_camera_set(&dir.join("model"), &CameraSet { cameras, points: None }).unwrap();
    write_masked_photos(&dir.join("photos"), &scene.photos);
    let mut cloud = PointCloud::from_points(scene.points.clone());
    cloud.normals = Some(scene.normals.clone());
    let scan = dir.join("scan.ply");
    write_ply(&scan, &PlyData { cloud, faces: scene.faces.clone(), ..Default::default() }).unwrap();
    scan
}

fn inputs(dir: &Path, scan: PlyData) -> ColorizeInputs {
    let (cameras, _) = photofuse::io::cameras::read_camera_set(&dir.join("model")).unwrap();
    ColorizeInputs {
        scan,
        cameras,
        cameras_path: dir.join("model"),
        images: ImageSource::Folder(dir.join("photos")),
        masks: None,
        scan_from_cameras: None,
    }
}

#[path = "support/texture_score.rs"]
mod texture_score;
use texture_score::{atlas_at, texture_psnr, vertex_psnr};

fn consensus() -> ProjectionParams {
    ProjectionParams {
        correction: CorrectionParams { mode: CorrectionMode::Consensus, ..Default::default() },
        ..Default::default()
    }
}

fn no_correction() -> ProjectionParams {
    ProjectionParams {
        correction: CorrectionParams { mode: CorrectionMode::Off, ..Default::default() },
        ..Default::default()
    }
}

const SAMPLES: usize = 150_000;

/// A texture on the full scan, looked up at the scan's vertices, gives the vertex colours: a
/// texel is coloured as a vertex at that point is. Away from the albedo's edges (where the
/// bilinear lookup mixes neighbours across an edge) within 1/255 on average.
#[test]
fn a_texture_on_the_full_mesh_at_the_vertices_is_the_vertex_colour() {
    let dir = tempfile::tempdir().unwrap();
    let scene = textured_scene(&TexturedSceneSpec { n_theta: 128, n_z: 96, photos: 8, ..Default::default() });
    let scan = write_scene(dir.path(), &scene, false);
    let inputs = inputs(dir.path(), read_ply(&scan).unwrap());
    let params = no_correction();
    let t = colorize_textured(&inputs, &params, false, &TexturedOptions::default(), &|_, _| ()).unwrap();
    let Some(Colors::Rgb8(colors)) = &t.scan.cloud.colors else { panic!() };
    // The same mesh, the same vertices.
    assert_eq!(t.mesh.positions, inputs.scan.cloud.points);
    let texel = t.stats.texel_size;
    let mut diffs = Vec::new();
    for (f, face) in t.mesh.faces.iter().enumerate() {
        for (k, &v) in face.iter().enumerate() {
            let v = v as usize;
            if t.field.n_photos[v] == 0 || scene.edge_distance[v] < 3.0 * texel {
                continue;
            }
            let uv = t.mesh.face_uvs[f][k].map(|c| c as f64);
            let c = atlas_at(&t.mesh, t.mesh.face_atlas[f] as usize, uv);
            diffs.push((0..3).map(|d| (c[d] - colors[v][d] as f64 / 255.0).abs()).fold(0.0, f64::max));
        }
    }
    diffs.sort_by(f64::total_cmp);
    let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
    let p95 = diffs[diffs.len() * 95 / 100];
    println!("{} corners: mean {:.3}/255, p95 {:.3}/255, texel {texel:.4}", diffs.len(), mean * 255.0, p95 * 255.0);
    assert!(diffs.len() > 10_000, "{}", diffs.len());
    assert!(mean * 255.0 <= 1.0, "mean {:.3}/255", mean * 255.0);
    // Photos decoded once for the texture, depth buffers drawn once.
    assert_eq!(t.texture_photo_decodes, 8, "decodes");
    assert_eq!(t.depth_renders, 8, "renders");
}

/// The texels coloured in many small batches (a small memory budget) give the atlas of one
/// batch, byte for byte, with disturbed cameras and the consensus correction: a texel's colour
/// is its own. Each batch decodes a photo at most once, and only the photos facing its texels.
#[test]
fn the_atlas_does_not_depend_on_the_colour_batches() {
    let dir = tempfile::tempdir().unwrap();
    let scene = textured_scene(&TexturedSceneSpec { n_theta: 128, n_z: 96, photos: 8, ..Default::default() });
    let scan = write_scene(dir.path(), &scene, true);
    let inputs = inputs(dir.path(), read_ply(&scan).unwrap());
    let params = consensus();
    let options = TexturedOptions { simplify_faces: Some(scene.faces.len() / 10), ..Default::default() };
    let one = colorize_textured(&inputs, &params, false, &options, &|_, _| ()).unwrap();
    assert_eq!(one.stats.colour_batches, 1);
    assert!(one.texture_photo_decodes <= 8, "{}", one.texture_photo_decodes);
    let texels = one.stats.chart_texels;
    let small = TexturedOptions { batch_bytes: texels * 400 / 7, ..options.clone() };
    let many = colorize_textured(&inputs, &params, false, &small, &|_, _| ()).unwrap();
    let batches = many.stats.colour_batches;
    println!(
        "{texels} texels, {batches} batches, {} decodes ({} for one)",
        many.texture_photo_decodes, one.texture_photo_decodes
    );
    assert!((4..=12).contains(&batches), "{batches} batches");
    assert_eq!(many.mesh.atlases, one.mesh.atlases);
    assert_eq!(many.mesh.face_uvs, one.mesh.face_uvs);
    assert!(many.texture_photo_decodes <= 8 * batches, "{} decodes", many.texture_photo_decodes);
    // Batches of one side of the vase: photos behind all of a batch's texels are not decoded.
    assert!(many.texture_photo_decodes < 8 * batches, "{} decodes", many.texture_photo_decodes);
    assert_eq!(many.depth_renders, many.texture_photo_decodes);
}

/// A 40x coarser mesh with a texture scores within 1 dB of per-vertex colour on the full scan
/// and clearly above per-vertex colour on the coarse mesh (exact cameras); with misregistered
/// cameras and the consensus correction the texture keeps the correction's gain.
#[test]
fn a_coarse_textured_mesh_scores_as_the_full_scan() {
    let scene = textured_scene(&spec());
    let target = scene.faces.len() / 40;
    for disturbed in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let scan = write_scene(dir.path(), &scene, disturbed);
        let full = inputs(dir.path(), read_ply(&scan).unwrap());
        let params = if disturbed { consensus() } else { no_correction() };
        let options = TexturedOptions { simplify_faces: Some(target), ..Default::default() };
        let t = colorize_textured(&full, &params, false, &options, &|_, _| ()).unwrap();
        let full_vertex = vertex_psnr(&scene.texture, &t.scan, SAMPLES);
        let textured = texture_psnr(&scene.texture, &t.mesh, SAMPLES);
        // Per-vertex colour of the coarse mesh itself.
        let coarse_scan = PlyData {
            cloud: PointCloud::from_points(t.mesh.positions.clone()),
            faces: t.mesh.faces.clone(),
            ..Default::default()
        };
        let coarse = inputs(dir.path(), coarse_scan);
        let (coarse_ply, _) = colorize_streaming(&coarse, &params, false, &|_, _| ()).unwrap();
        let coarse_vertex = vertex_psnr(&scene.texture, &coarse_ply, SAMPLES);
        println!(
            "disturbed {disturbed}: {} -> {} faces, texel {:.4}, {} charts, {} atlases; full per-vertex {full_vertex:.2} dB, \
             coarse textured {textured:.2} dB, coarse per-vertex {coarse_vertex:.2} dB; texture {:.2} s, vertices {:.2} s, {} decodes",
            scene.faces.len(),
            t.mesh.faces.len(),
            t.stats.texel_size,
            t.stats.chart_count,
            t.stats.atlas_count(),
            t.texture_seconds,
            t.vertex_seconds,
            t.texture_photo_decodes
        );
        assert!(t.mesh.faces.len() * 20 <= scene.faces.len(), "{} faces", t.mesh.faces.len());
        assert!(textured > full_vertex - 1.0, "disturbed {disturbed}: textured {textured:.2}, full {full_vertex:.2}");
        assert!(
            textured > coarse_vertex + 3.0,
            "disturbed {disturbed}: textured {textured:.2}, coarse {coarse_vertex:.2}"
        );
    }
}

fn base_args(dir: &Path) -> Vec<String> {
    [
        "colorize",
        "--quiet",
        "--scan",
        s(&dir.join("scan.ply")),
        "--cameras",
        s(&dir.join("model")),
        "--images",
        s(&dir.join("photos")),
        "--no-correction",
        "--out",
        s(&dir.join("out.ply")),
    ]
    .map(String::from)
    .to_vec()
}

fn run(args: &[String]) -> (bool, String, String) {
    let refs: Vec<&str> = args.iter().map(|a| a.as_str()).collect();
    photofuse(&refs)
}

/// `colorize --texture` writes the OBJ set, the GLB and texture.json beside the PLY, prints the
/// figures, and the GLB passes the Khronos validator.
#[test]
fn colorize_texture_writes_obj_glb_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let scene = textured_scene(&TexturedSceneSpec { n_theta: 96, n_z: 72, photos: 6, ..Default::default() });
    write_scene(dir.path(), &scene, false);
    let tex = dir.path().join("tex");
    let mut args = base_args(dir.path());
    args.extend(["--texture", s(&tex), "--simplify", "2000", "--scan-units", "mm"].map(String::from));
    let (ok, stdout, stderr) = run(&args);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("texture: ") && stdout.contains("charts") && stdout.contains("worst stretch"), "{stdout}");
    for f in ["model.obj", "model.mtl", "model_0.png", "model.glb", "texture.json"] {
        assert!(tex.join(f).is_file(), "{f} missing");
    }
    assert!(dir.path().join("out.ply").is_file());
    let figures: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tex.join("texture.json")).unwrap()).unwrap();
    assert!(figures["faces"].as_u64().unwrap() <= 2100, "{figures}");
    assert!(figures["atlas_count"].as_u64().unwrap() >= 1);
    assert!(figures["fill_ratio"].as_f64().unwrap() > 0.1);
    assert!(figures["worst_stretch"].as_f64().unwrap() >= 1.0);
    let png = image::open(tex.join("model_0.png")).unwrap();
    let size =
        figures["atlas_sizes"][0].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u32).collect::<Vec<_>>();
    assert_eq!([png.width(), png.height()], [size[0], size[1]]);
    // A texel size given in mm: 0.1 mm on a scan in cm is 0.01 units.
    let tex2 = dir.path().join("tex2");
    let mut args = base_args(dir.path());
    args.extend(["--texture", s(&tex2), "--texel-size", "0.1", "--scan-units", "cm"].map(String::from));
    let (ok, _, stderr) = run(&args);
    assert!(ok, "{stderr}");
    let figures: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tex2.join("texture.json")).unwrap()).unwrap();
    assert!((figures["texel_size"].as_f64().unwrap() - 0.01).abs() < 1e-12, "{figures}");
    if let Some(reports) = gltf_validator::validate(&[tex.join("model.glb")]) {
        for r in reports {
            assert_eq!(r["issues"]["numErrors"], 0, "{r}");
            assert_eq!(r["issues"]["numWarnings"], 0, "{r}");
        }
    }
}

/// `colorize --texture --depth16` writes 16-bit PNG atlases for the OBJ (and a 16-bit PLY) whose
/// colours are the 8-bit run's within 1/255 at every texel: the same build, quantised finer.
#[test]
fn colorize_texture_depth16_writes_16_bit_atlases_matching_the_8_bit_run() {
    let dir = tempfile::tempdir().unwrap();
    let scene = textured_scene(&TexturedSceneSpec { n_theta: 96, n_z: 72, photos: 6, ..Default::default() });
    write_scene(dir.path(), &scene, false);
    let (tex8, tex16) = (dir.path().join("tex8"), dir.path().join("tex16"));
    let mut args = base_args(dir.path());
    args.extend(["--texture", s(&tex8), "--simplify", "2000"].map(String::from));
    let (ok, _, stderr) = run(&args);
    assert!(ok, "{stderr}");
    let mut args = base_args(dir.path());
    let out16 = dir.path().join("out16.ply");
    let last = args.len() - 1;
    args[last] = s(&out16).to_string();
    args.extend(["--texture", s(&tex16), "--simplify", "2000", "--depth16"].map(String::from));
    let (ok, _, stderr) = run(&args);
    assert!(ok, "{stderr}");
    assert!(matches!(read_ply(&out16).unwrap().cloud.colors, Some(Colors::Rgb16(_))), "the PLY is not 16-bit");
    let figures = |d: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("texture.json")).unwrap()).unwrap()
    };
    let (f8, f16) = (figures(&tex8), figures(&tex16));
    assert_eq!(f8["atlas_sizes"], f16["atlas_sizes"]);
    assert_eq!(f8["chart_texels"], f16["chart_texels"]);
    let atlases = f16["atlas_count"].as_u64().unwrap() as usize;
    assert!(atlases >= 1);
    let mtl = std::fs::read_to_string(tex16.join("model.mtl")).unwrap();
    let (mut worst, mut texels) = (0.0f64, 0usize);
    for k in 0..atlases {
        let name = format!("model_{k}.png");
        assert!(mtl.contains(&format!("map_Kd {name}")), "model.mtl does not name {name}:\n{mtl}");
        let a16 = image::open(tex16.join(&name)).unwrap();
        let a8 = image::open(tex8.join(&name)).unwrap();
        assert_eq!(a16.color(), image::ColorType::Rgb16, "{name}");
        assert_eq!(a8.color(), image::ColorType::Rgb8, "{name}");
        let (a16, a8) = (a16.to_rgb16(), a8.to_rgb8());
        assert_eq!(a16.dimensions(), a8.dimensions());
        // The 16-bit atlas carries more than 8 bits: some texel is not a multiple of 257.
        assert!(a16.as_raw().iter().any(|&v| v % 257 != 0), "{name} holds only 8-bit values");
        for (p16, p8) in a16.pixels().zip(a8.pixels()) {
            for c in 0..3 {
                worst = worst.max((p16[c] as f64 / 65535.0 - p8[c] as f64 / 255.0).abs());
            }
            texels += 1;
        }
    }
    assert!(texels > 0 && worst <= 1.0 / 255.0, "worst difference {:.3}/255 over {texels} texels", worst * 255.0);
}

#[path = "support/gltf_validator.rs"]
mod gltf_validator;

/// Bad input is refused with the file or option named, before any output.
#[test]
fn bad_texture_input_is_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let scene = textured_scene(&TexturedSceneSpec { n_theta: 48, n_z: 36, photos: 4, ..Default::default() });
    write_scene(dir.path(), &scene, false);
    let tex = dir.path().join("tex");
    let with = |extra: &[&str]| {
        let mut args = base_args(dir.path());
        args.extend(["--texture", s(&tex)].map(String::from));
        args.extend(extra.iter().map(|a| a.to_string()));
        run(&args)
    };
    let (ok, _, err) = with(&["--max-texture-size", "1000"]);
    assert!(!ok && err.contains("max-texture-size") && err.contains("power of two"), "{err}");
    // A power of two below the smallest atlas edge (64).
    let (ok, _, err) = with(&["--max-texture-size", "32"]);
    assert!(!ok && err.contains("max-texture-size") && err.contains("32"), "{err}");
    let (ok, _, err) = with(&["--max-texels", "10"]);
    assert!(!ok && err.contains("max_texels") && err.contains("less than one texel"), "{err}");
    let (ok, _, err) = with(&["--tile-points", "1000"]);
    assert!(!ok && err.contains("--texture") && err.contains("tile by tile"), "{err}");
    let (ok, _, err) = with(&["--scan-units", "furlong"]);
    assert!(!ok && err.contains("scan-units"), "{err}");
    // A cloud: no faces.
    let cloud = dir.path().join("cloud.ply");
    write_ply(&cloud, &PlyData { cloud: PointCloud::from_points(scene.points.clone()), ..Default::default() }).unwrap();
    let mut args = base_args(dir.path());
    args[3] = s(&cloud).to_string();
    args.extend(["--texture", s(&tex)].map(String::from));
    let (ok, _, err) = run(&args);
    assert!(!ok && err.contains("cloud.ply") && err.contains("no faces"), "{err}");
    // Texture options without --texture.
    let mut args = base_args(dir.path());
    args.extend(["--simplify", "100"].map(String::from));
    let (ok, _, err) = run(&args);
    assert!(!ok && err.contains("--simplify") && err.contains("--texture"), "{err}");
    assert!(!tex.exists(), "a refused run wrote the texture folder");
    assert!(!dir.path().join("out.ply").exists(), "a refused run wrote the PLY");
}

/// A scan whose file has NaN normals, faces without area (a repeated index; three collinear
/// vertices), a patch of duplicated vertices (same positions, new indices) and a non-manifold fin
/// (a third face on an edge) is textured, not refused or blackened: with faces the normals come
/// from the faces (the file's are not used), faces without area are counted and join a
/// neighbour's chart, non-manifold edges are counted and cut; the texture scores as the clean
/// mesh's does.
#[test]
fn a_damaged_mesh_is_textured_as_well_as_the_clean_one() {
    let dir = tempfile::tempdir().unwrap();
    let scene = textured_scene(&TexturedSceneSpec { n_theta: 96, n_z: 72, photos: 6, ..Default::default() });
    let clean_path = write_scene(dir.path(), &scene, false);
    let (mut points, mut faces, mut normals) = (scene.points.clone(), scene.faces.clone(), scene.normals.clone());
    for t in faces.iter_mut().skip(2000).take(60) {
        for v in t.iter_mut() {
            points.push(points[*v as usize]);
            normals.push(normals[*v as usize]);
            *v = points.len() as u32 - 1;
        }
    }
    let [a, b, _] = faces[3000];
    let (pa, pb) = (points[a as usize], points[b as usize]);
    let mid = [0, 1, 2].map(|d| (pa[d] + pb[d]) / 2.0);
    let out = [mid[0] * 1.02, mid[1] * 1.02, mid[2]];
    points.extend([out, mid]);
    normals.extend([[1.0, 0.0, 0.0]; 2]);
    let (tip, on_edge) = (points.len() as u32 - 2, points.len() as u32 - 1);
    faces.extend([[a, b, tip], [a, a, b], [a, b, on_edge]]);
    for n in normals.iter_mut().step_by(97) {
        *n = [f32::NAN; 3];
    }
    let mut cloud = PointCloud::from_points(points);
    cloud.normals = Some(normals);
    let damaged_path = dir.path().join("damaged.ply");
    write_ply(&damaged_path, &PlyData { cloud, faces, ..Default::default() }).unwrap();

    let tex = dir.path().join("tex");
    let mut args = base_args(dir.path());
    args[3] = s(&damaged_path).to_string();
    args.extend(["--texture", s(&tex)].map(String::from));
    let (ok, _, stderr) = run(&args);
    assert!(ok, "{stderr}");
    let figures: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tex.join("texture.json")).unwrap()).unwrap();
    // The repeated index at least (the collinear face's area is a rounding error, not zero).
    assert!(figures["degenerate_faces"].as_u64().unwrap() >= 1, "{figures}");
    assert!(figures["non_manifold_edges"].as_u64().unwrap() >= 1, "{figures}");
    // The near-collinear face (a rounding error's area) keeps the cone's bound: the stretch is
    // measured on the layout, not on its f32 UVs.
    let worst = figures["worst_stretch"].as_f64().unwrap();
    assert!(worst >= 1.0 && worst <= 1.0 / 45f64.to_radians().cos() + 1e-3, "{figures}");
    assert!(figures["uv_rounding_texels"].as_f64().unwrap() < 0.01, "{figures}");

    let score = |path: &Path| {
        let t = colorize_textured(
            &inputs(dir.path(), read_ply(path).unwrap()),
            &no_correction(),
            false,
            &TexturedOptions::default(),
            &|_, _| (),
        )
        .unwrap();
        assert!(t.mesh.normals.iter().flatten().all(|v| v.is_finite()), "a non-finite normal in the textured mesh");
        println!("worst stretch {:.2}, {} degenerate faces", t.stats.worst_stretch, t.stats.degenerate_faces);
        (texture_psnr(&scene.texture, &t.mesh, 50_000), t.stats.unseen_texels as f64 / t.stats.chart_texels as f64)
    };
    let (clean, clean_unseen) = score(&clean_path);
    let (damaged, damaged_unseen) = score(&damaged_path);
    println!("clean {clean:.2} dB ({clean_unseen:.4} unseen), damaged {damaged:.2} dB ({damaged_unseen:.4} unseen)");
    assert!(clean > 20.0 && damaged > clean - 0.3, "clean {clean:.2} dB, damaged {damaged:.2} dB");
    assert!(
        damaged_unseen < clean_unseen + 0.01,
        "unseen texels: clean {clean_unseen:.4}, damaged {damaged_unseen:.4}"
    );
}

/// `run --texture` writes `result/texture/` and records the figures in `run.json`.
#[test]
fn run_texture_writes_the_texture_folder_and_its_figures() {
    let dir = tempfile::tempdir().unwrap();
    let scene = textured_scene(&TexturedSceneSpec { n_theta: 96, n_z: 72, photos: 6, ..Default::default() });
    write_scene(dir.path(), &scene, false);
    let out = dir.path().join("result");
    let (photos, scan, model) = (dir.path().join("photos"), dir.path().join("scan.ply"), dir.path().join("model"));
    let args = [
        "run",
        "--quiet",
        "--images",
        s(&photos),
        "--scan",
        s(&scan),
        "--cameras",
        s(&model),
        "--cameras-in-scan-frame",
        "--correction",
        "off",
        "--texture",
        "--simplify",
        "2000",
        "--out",
        s(&out),
    ];
    let (ok, stdout, stderr) = photofuse(&args);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("texture: "), "{stdout}");
    for f in ["model.obj", "model.mtl", "model_0.png", "model.glb", "texture.json"] {
        assert!(out.join("texture").join(f).is_file(), "{f} missing");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    let t = &summary["texture"];
    assert!(t["atlas_count"].as_u64().unwrap() >= 1 && t["chart_count"].as_u64().unwrap() >= 1, "{t}");
    assert!(t["faces"].as_u64().unwrap() <= 2100, "{t}");
    // The report shows each atlas (a copy at most 1024 px a side, the atlas's aspect) and the
    // textured mesh rendered from two views.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<h2>Texture</h2>"), "no texture section");
    for k in 0..t["atlas_count"].as_u64().unwrap() as usize {
        let file = format!("texture_atlas_{k}.png");
        assert!(html.contains(&format!("src=\"report/{file}\"")), "{file} not referenced");
        let preview = image::open(out.join("report").join(&file)).unwrap();
        let size = &t["atlas_sizes"][k];
        let (w, h) = (size[0].as_u64().unwrap() as f64, size[1].as_u64().unwrap() as f64);
        let scale = (1024.0 / w.max(h)).min(1.0);
        assert_eq!([preview.width(), preview.height()], [(w * scale).round() as u32, (h * scale).round() as u32]);
    }
    assert!(html.contains("src=\"report/render_texture.png\""), "render_texture.png not referenced");
    let render = image::open(out.join("report/render_texture.png")).unwrap().to_rgb8();
    let drawn = render.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(drawn as f64 > 0.05 * (render.width() * render.height()) as f64, "{drawn} pixels drawn");
    // Colour, not grey: the vase's albedo has hue.
    let coloured = render.pixels().filter(|p| {
        let [r, g, b] = p.0.map(|c| c as i32);
        r.max(g).max(b) - r.min(g).min(b) > 30
    });
    assert!(coloured.count() > drawn / 10, "the rendering is grey");
}
