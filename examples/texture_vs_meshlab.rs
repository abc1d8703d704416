//! photofuse's texture against MeshLab's "Parameterization + texturing from registered rasters"
//! back to back on the same inputs, at the same texel count, scored by the same scorer
//! (`tests/support/texture_score.rs`: PSNR against the true albedo at 150,000 seeded points of
//! each tool's mesh, texture looked up bilinearly by UV), for BENCHMARKS.md.
//!
//! Run: `cargo run --release --example texture_vs_meshlab [OUT_DIR] [SEEDS...] [fine|open|holes...]`
//! (default seeds 1 2 3, all scenes). Needs python3
//! with pymeshlab, xvfb-run and Debian's Qt platform plugins (see docs on the environment).
//!
//! Scenes (seeded vases of `synthetic::textured`, 256 x 192 grid: 49,152 vertices, 97,792 faces;
//! 12 photos of 800 x 600 with masks as alpha), each simplified by photofuse (meshoptimizer) to
//! 60 times fewer vertices than the scan uses (the face target lowered until the vertex count is
//! at most 1/60; locked open borders keep more vertices per face; where they keep more than
//! 1/60 at any target, 60 times fewer faces), and that coarse mesh is the one both tools
//! texture:
//! - `fine`: a finely textured object (Voronoi cells of 0.06 units, half the default);
//! - `open`: an open scan (the photos show the vase closed by caps, the scan has no underside
//!   and an open mouth);
//! - `holes`: a scan with holes (faces cut in 6 seeded discs of radius 0.08).
//!
//! Cameras exact (photofuse without correction) or disturbed by `CameraErrors::default()` with
//! its seed offset by the scene's (photofuse with the consensus correction; MeshLab has none). MeshLab's texture is square,
//! its side the square root of photofuse's atlas texels rounded (the same texel count).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use photofuse::PointCloud;
use photofuse::camera::{Camera, CameraSet};
use photofuse::colorize::{ColorizeInputs, ImageSource};
use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::io::cameras::write_camera_set;
use photofuse::io::mlp::{MlpMesh, MlpProject, write_mlp};
use photofuse::io::ply::{PlyData, write_ply};
use photofuse::io::textured_mesh::{Atlas, AtlasPixels, TexturedMesh};
use photofuse::projection::ProjectionParams;
use photofuse::synthetic::textured::{
    CameraErrors, TexturedScene, TexturedSceneSpec, disturb_cameras, misregistration_px, textured_scene,
};
use photofuse::texture::colour::{TexturedOptions, colorize_textured};

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

#[path = "../tests/support/texture_score.rs"]
mod texture_score;
use texture_score::{texture_psnr, vertex_psnr};

const SAMPLES: usize = 150_000;
/// The coarse mesh has this many times fewer vertices than the scan.
const COARSER: usize = 60;

/// The face target at which meshoptimizer leaves at most 1/`COARSER` of the vertices `faces`
/// uses, and that count: from 1/`COARSER` of the faces, lowered in proportion to the excess
/// until it fits; where locked borders keep more at any target, 1/`COARSER` of the faces.
fn face_target(points: &[[f64; 3]], faces: &[[u32; 3]]) -> Result<(usize, usize)> {
    let mut used = vec![false; points.len()];
    for f in faces {
        for &v in f {
            used[v as usize] = true;
        }
    }
    let used = used.iter().filter(|&&u| u).count();
    let want = used / COARSER;
    let mut target = faces.len() / COARSER;
    let mut tried = Vec::new();
    for _ in 0..16 {
        let got = photofuse::texture::simplify::simplify(points, faces, target)?.positions.len();
        tried.push((target, got));
        if got <= want {
            return Ok((target, used));
        }
        let next = (target as f64 * want as f64 / got as f64 * 0.98).floor().max(1.0) as usize;
        target = if next < target { next } else { target - 1 };
        if target == 0 {
            break;
        }
    }
    // Locked borders (rims, holes) can keep more than 1/COARSER of the vertices at any target;
    // at the plateau the interior is gone (rim-to-rim slivers off the surface, which neither
    // tool can colour). Then 1/COARSER of the faces, and the table shows the vertex count.
    let target = faces.len() / COARSER;
    eprintln!("  {want} vertices unreachable (locked borders; (target, vertices) {tried:?}): {target} faces instead");
    Ok((target, used))
}

#[derive(Clone, Copy)]
enum Kind {
    Fine,
    Open,
    Holes,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Fine => "fine",
            Kind::Open => "open",
            Kind::Holes => "holes",
        }
    }

    fn spec(self, seed: u64) -> TexturedSceneSpec {
        let base = TexturedSceneSpec { seed, n_theta: 256, n_z: 192, photos: 12, ..Default::default() };
        match self {
            Kind::Fine => TexturedSceneSpec { cell_size: 0.06, ..base },
            Kind::Open => TexturedSceneSpec { closed_photos: true, ..base },
            Kind::Holes => base,
        }
    }
}

/// The scan's faces less those whose centroid lies within `radius` of one of `n` seeded vertices.
fn cut_holes(points: &[[f64; 3]], faces: &[[u32; 3]], n: usize, radius: f64, seed: u64) -> Vec<[u32; 3]> {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(3);
    let centres: Vec<[f64; 3]> = (0..n)
        .map(|_| {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            // Away from the rims (rows 10% .. 90%), so each is a hole, not a notch.
            let rows = points.len() as u64;
            points[(rows / 10 + (state >> 20) % (rows * 8 / 10)) as usize]
        })
        .collect();
    faces
        .iter()
        .copied()
        .filter(|f| {
            let c = [0, 1, 2].map(|d| f.iter().map(|&v| points[v as usize][d]).sum::<f64>() / 3.0);
            centres.iter().all(|h| (0..3).map(|d| (c[d] - h[d]).powi(2)).sum::<f64>() > radius * radius)
        })
        .collect()
}

fn write_masked_photos(dir: &Path, scene: &TexturedScene) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    for p in &scene.photos {
        let img = &p.image;
        let mask = img.mask.as_ref().expect("a masked photo");
        let out = image::RgbaImage::from_fn(img.width, img.height, |c, r| {
            let [a, b, cc] = img.get(c, r).map(|v| (v * 255.0).round() as u8);
            image::Rgba([a, b, cc, mask[(r * img.width + c) as usize]])
        });
        out.save(dir.join(&p.camera.name))?;
    }
    Ok(())
}

/// Reads the OBJ MeshLab saved (`v`, `vt`, `f v/vt ...`, one `map_Kd` in its MTL) as a textured
/// mesh in photofuse's conventions (v down).
fn read_meshlab_obj(obj: &Path) -> Result<TexturedMesh> {
    let text = std::fs::read_to_string(obj)?;
    let dir = obj.parent().unwrap();
    let (mut positions, mut uvs, mut faces, mut face_uvs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut mtl = None;
    let bad =
        |line: &str| -> Box<dyn std::error::Error> { format!("{}: cannot read line `{line}`", obj.display()).into() };
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let v: Vec<f64> = it.take(3).map(|t| t.parse().map_err(|_| bad(line))).collect::<Result<_>>()?;
                positions.push([v[0], v[1], v[2]]);
            }
            Some("vt") => {
                let v: Vec<f32> = it.take(2).map(|t| t.parse().map_err(|_| bad(line))).collect::<Result<_>>()?;
                uvs.push([v[0], 1.0 - v[1]]);
            }
            Some("f") => {
                let corners: Vec<(u32, usize)> = it
                    .map(|t| {
                        let mut p = t.split('/');
                        let v: u32 = p.next().and_then(|x| x.parse().ok()).ok_or_else(|| bad(line))?;
                        let vt: usize = p.next().and_then(|x| x.parse().ok()).ok_or_else(|| bad(line))?;
                        Ok((v - 1, vt - 1))
                    })
                    .collect::<Result<_>>()?;
                if corners.len() != 3 {
                    return Err(bad(line));
                }
                faces.push([corners[0].0, corners[1].0, corners[2].0]);
                face_uvs.push([uvs[corners[0].1], uvs[corners[1].1], uvs[corners[2].1]]);
            }
            Some("mtllib") => mtl = it.next().map(|m| dir.join(m)),
            _ => {}
        }
    }
    let mtl = mtl.ok_or_else(|| format!("{}: no mtllib", obj.display()))?;
    let map = std::fs::read_to_string(&mtl)?
        .lines()
        .find_map(|l| l.trim().strip_prefix("map_Kd ").map(|m| dir.join(m.trim())))
        .ok_or_else(|| format!("{}: no map_Kd", mtl.display()))?;
    let png = image::open(&map)?.to_rgb8();
    let atlas = Atlas { width: png.width(), height: png.height(), pixels: AtlasPixels::Rgb8(png.into_raw()) };
    let n = faces.len();
    Ok(TexturedMesh { positions, normals: Vec::new(), faces, face_uvs, face_atlas: vec![0; n], atlases: vec![atlas] })
}

struct Row {
    scene: String,
    seed: u64,
    disturbed: bool,
    misregistration: (f64, f64),
    coarse_faces: usize,
    /// meshoptimizer's error of the coarse mesh, relative to the scan's extent.
    simplify_error: f32,
    coarse_vertices: usize,
    scan_vertices: usize,
    atlas_texels: u64,
    atlases: String,
    meshlab_side: u32,
    full_vertex: f64,
    ours: f64,
    meshlab: f64,
    ours_seconds: (f64, f64),
    meshlab_seconds: f64,
}

fn one(out: &Path, kind: Kind, seed: u64, disturbed: bool) -> Result<Row> {
    let dir = out.join(format!("{}_{seed}_{}", kind.name(), if disturbed { "disturbed" } else { "exact" }));
    std::fs::create_dir_all(&dir)?;
    let scene = textured_scene(&kind.spec(seed));
    let faces = match kind {
        Kind::Holes => cut_holes(&scene.points, &scene.faces, 6, 0.08, seed),
        _ => scene.faces.clone(),
    };
    let truth: Vec<Camera> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    // The default errors, drawn with a seed of the scene's (so seeds differ in their errors too).
    let errors = CameraErrors { seed: CameraErrors::default().seed + seed, ..CameraErrors::default() };
    let cameras = if disturbed { disturb_cameras(&truth, &errors) } else { truth.clone() };
    let misregistration = misregistration_px(&truth, &cameras, &scene.points);
    let photos = dir.join("photos");
    write_masked_photos(&photos, &scene)?;
    std::fs::create_dir_all(dir.join("model"))?;
    write_camera_set(&dir.join("model"), &CameraSet { cameras: cameras.clone(), points: None })?;
    let mut cloud = PointCloud::from_points(scene.points.clone());
    cloud.normals = Some(scene.normals.clone());
    let scan = PlyData { cloud, faces, ..Default::default() };
    write_ply(&dir.join("scan.ply"), &scan)?;

    let params = ProjectionParams {
        correction: CorrectionParams {
            mode: if disturbed { CorrectionMode::Consensus } else { CorrectionMode::Off },
            ..Default::default()
        },
        ..Default::default()
    };
    let inputs = ColorizeInputs {
        scan,
        cameras: CameraSet { cameras: cameras.clone(), points: None },
        cameras_path: dir.join("model"),
        images: ImageSource::Folder(photos.clone()),
        masks: None,
        scan_from_cameras: None,
    };
    let (target, scan_vertices) = face_target(&inputs.scan.cloud.points, &inputs.scan.faces)?;
    let options = TexturedOptions { simplify_faces: Some(target), ..Default::default() };
    let t = colorize_textured(&inputs, &params, false, &options, &|_, _| ())?;
    let full_vertex = vertex_psnr(&scene.texture, &t.scan, SAMPLES);
    let ours = texture_psnr(&scene.texture, &t.mesh, SAMPLES);
    let atlas_texels: u64 = t.stats.atlas_sizes.iter().map(|&(w, h)| w as u64 * h as u64).sum();
    let meshlab_side = (atlas_texels as f64).sqrt().round() as u32;

    // The same coarse mesh and the same photos and cameras, as a MeshLab project.
    let coarse = dir.join("coarse.ply");
    let coarse_ply = PlyData {
        cloud: PointCloud::from_points(t.mesh.positions.clone()),
        faces: t.mesh.faces.clone(),
        ..Default::default()
    };
    write_ply(&coarse, &coarse_ply)?;
    let mut project = MlpProject::from_cameras(&CameraSet { cameras, points: None });
    for r in &mut project.rasters {
        r.filename = photos.join(&r.filename).display().to_string();
    }
    let mut identity = [0.0; 16];
    for i in 0..4 {
        identity[i * 5] = 1.0;
    }
    project.meshes.push(MlpMesh {
        label: "coarse.ply".into(),
        filename: coarse.display().to_string(),
        matrix: identity,
        visible: true,
    });
    let mlp = dir.join("project.mlp");
    write_mlp(&mlp, &project)?;
    let meshlab_dir = dir.join("meshlab");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/texture_vs_meshlab.py");
    let start = Instant::now();
    let run = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1280x1024x24", "python3"])
        .arg(&script)
        .arg(&mlp)
        .arg(&meshlab_dir)
        .arg(meshlab_side.to_string())
        .env("QT_PLUGIN_PATH", "/usr/lib/x86_64-linux-gnu/qt5/plugins")
        .env("QT_QPA_PLATFORM", "xcb")
        .output()?;
    let wall = start.elapsed().as_secs_f64();
    let stdout = String::from_utf8_lossy(&run.stdout);
    if !run.status.success() {
        return Err(format!(
            "{} failed ({}): {stdout}\n{}",
            script.display(),
            run.status,
            String::from_utf8_lossy(&run.stderr)
        )
        .into());
    }
    let report: serde_json::Value = stdout
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .ok_or_else(|| format!("meshlab: no JSON line in `{stdout}`"))?;
    let meshlab_mesh = read_meshlab_obj(&meshlab_dir.join("meshlab.obj"))?;
    let meshlab = texture_psnr(&scene.texture, &meshlab_mesh, SAMPLES);
    let seconds = report["seconds"].as_f64().unwrap_or(f64::NAN);
    eprintln!("  meshlab {seconds:.2} s filter, {wall:.2} s with start-up and load");
    Ok(Row {
        scene: kind.name().into(),
        seed,
        disturbed,
        misregistration,
        coarse_faces: t.mesh.faces.len(),
        simplify_error: t.simplify_error.unwrap_or(0.0),
        coarse_vertices: t.mesh.positions.len(),
        scan_vertices,
        atlas_texels,
        atlases: t.stats.atlas_sizes.iter().map(|(w, h)| format!("{w}x{h}")).collect::<Vec<_>>().join("+"),
        meshlab_side,
        full_vertex,
        ours,
        meshlab,
        ours_seconds: (t.vertex_seconds, t.texture_seconds),
        meshlab_seconds: seconds,
    })
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(args.next().unwrap_or_else(|| "/tmp/pf_vs_meshlab".into()));
    let rest: Vec<String> = args.collect();
    let seeds: Vec<u64> = rest.iter().filter_map(|a| a.parse().ok()).collect();
    let named: Vec<&str> = rest.iter().filter(|a| a.parse::<u64>().is_err()).map(|a| a.as_str()).collect();
    for n in &named {
        if !["fine", "open", "holes"].contains(n) {
            return Err(format!("unknown scene `{n}` (fine, open, holes)").into());
        }
    }
    let seeds = if seeds.is_empty() { vec![1, 2, 3] } else { seeds };
    println!(
        "| scene | seed | cameras (error mean / max px) | scan -> coarse vertices | simplification error | photofuse atlas (texels) | MeshLab side | \
         per-vertex full scan | photofuse texture | MeshLab texture | photofuse s (vertex + texture) | MeshLab filter s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for kind in [Kind::Fine, Kind::Open, Kind::Holes] {
        if !named.is_empty() && !named.contains(&kind.name()) {
            continue;
        }
        for &seed in &seeds {
            for disturbed in [false, true] {
                let r = one(&out, kind, seed, disturbed)?;
                println!(
                    "| {} | {} | {} ({:.1} / {:.1}) | {} -> {} ({} faces) | {:.2} % | {} ({:.2}M) | {} | {:.2} dB | {:.2} dB | {:.2} dB | {:.2} + {:.2} | {:.2} |",
                    r.scene,
                    r.seed,
                    if r.disturbed { "disturbed, consensus" } else { "exact" },
                    r.misregistration.0,
                    r.misregistration.1,
                    r.scan_vertices,
                    r.coarse_vertices,
                    r.coarse_faces,
                    r.simplify_error * 100.0,
                    r.atlases,
                    r.atlas_texels as f64 / 1e6,
                    r.meshlab_side,
                    r.full_vertex,
                    r.ours,
                    r.meshlab,
                    r.ours_seconds.0,
                    r.ours_seconds.1,
                    r.meshlab_seconds
                );
            }
        }
    }
    Ok(())
}
