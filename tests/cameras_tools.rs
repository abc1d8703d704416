//! Cross-checks of the camera formats against the real tools: COLMAP's `model_converter` and
//! PyMeshLab's project loader and saver. Each test runs only when its tool is installed
//! (`colmap` on the PATH; `python3 -c "import pymeshlab"` succeeding) and otherwise prints
//! "skipped: ... not installed" and passes. CI installs both (apt `colmap`; pip `pymeshlab`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use photofuse::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose, SfmPoints};
use photofuse::io::bundler::{read_bundler, write_bundler};
use photofuse::io::colmap::{ColmapFormat, read_colmap, write_colmap};
use photofuse::io::mlp::{MlpProject, read_mlp, write_mlp};
use photofuse::synthetic::Rng;
use photofuse::{Colors, PointCloud};

// ---------------------------------------------------------------------------------------------
// Tool detection and running
// ---------------------------------------------------------------------------------------------

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join(program).is_file()))
}

fn have_pymeshlab() -> bool {
    Command::new("python3").args(["-c", "import pymeshlab"]).output().is_ok_and(|o| o.status.success())
}

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{cmd:?} failed ({}):\n{text}", out.status);
    text
}

fn colmap_convert(input: &Path, output: &Path, output_type: &str) {
    run(Command::new("colmap")
        .args(["model_converter", "--input_path"])
        .arg(input)
        .arg("--output_path")
        .arg(output)
        .args(["--output_type", output_type]));
}

// ---------------------------------------------------------------------------------------------
// Scenes
// ---------------------------------------------------------------------------------------------

/// Cameras around the origin. `general`: PINHOLE with fx ≠ fy and an off-centre principal point,
/// SIMPLE_RADIAL, RADIAL and OPENCV; otherwise Bundler-compatible cameras (fx = fy, centred), with
/// SIMPLE_RADIAL distortion on odd cameras unless `undistorted`.
fn scene(seed: u64, sizes: &[(u32, u32)], general: bool, undistorted: bool, n_points: usize) -> CameraSet {
    let mut rng = Rng::new(seed);
    let mut cameras = Vec::new();
    for (i, &(w, h)) in sizes.iter().enumerate() {
        let f = rng.range(0.8, 1.3) * w.max(h) as f64;
        let centre: [f64; 3] = (rng.direction() * rng.range(3.0, 6.0)).into();
        let pose = Pose::look_at(centre, [rng.range(-0.2, 0.2), 0.0, rng.range(-0.2, 0.2)], rng.direction().into());
        let centred = Intrinsics::centred(f, w, h);
        let off = Intrinsics { fy: f * 1.01, cx: centred.cx + 7.25, cy: centred.cy - 3.5, ..centred };
        let (k, d) = match (general, undistorted, i % 4) {
            (true, _, 0) => (off, Distortion::None),
            (true, _, 1) => (Intrinsics { fy: f, ..off }, Distortion::SimpleRadial { k: rng.range(-0.1, 0.1) }),
            (true, _, 2) => (Intrinsics { fy: f, ..off }, Distortion::Radial { k1: 0.05, k2: -0.01 }),
            (true, _, _) => (off, Distortion::OpenCv { k1: -0.05, k2: 0.01, p1: 1e-3, p2: -5e-4 }),
            (false, false, i) if i % 2 == 1 => (centred, Distortion::SimpleRadial { k: rng.range(-0.1, 0.1) }),
            _ => (centred, Distortion::None),
        };
        cameras.push(Camera::new(format!("img_{i:02}.png"), w, h, k, d, pose).unwrap());
    }
    let mut points = Vec::new();
    let mut tracks = Vec::new();
    for _ in 0..n_points {
        let x = [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
        let track: Vec<(u32, [f64; 2])> = cameras
            .iter()
            .enumerate()
            .filter_map(|(c, cam)| {
                let p = cam.project(x)?;
                let inside = p[0] >= 0.0 && p[1] >= 0.0 && p[0] < cam.width as f64 && p[1] < cam.height as f64;
                inside.then(|| (c as u32, [p[0] + rng.range(-0.3, 0.3), p[1] + rng.range(-0.3, 0.3)]))
            })
            .collect();
        if track.len() >= 2 {
            points.push(x);
            tracks.push(track);
        }
    }
    let colors = (0..points.len()).map(|j| [(j % 256) as u8, 100, 200]).collect();
    let cloud = PointCloud { points, normals: None, colors: Some(Colors::Rgb8(colors)) };
    CameraSet { cameras, points: Some(SfmPoints { cloud, tracks }) }
}

fn grid() -> Vec<[f64; 3]> {
    let n = 9;
    let t = |v: usize| -1.0 + 2.0 * v as f64 / (n - 1) as f64;
    (0..n * n * n).map(|i| [t(i / (n * n)), t(i / n % n), t(i % n)]).collect()
}

/// Largest pixel difference, over the grid points inside `a`'s image, between `a` and `b`.
fn max_difference(a: &Camera, b: &Camera) -> f64 {
    let mut worst: f64 = 0.0;
    let mut n = 0;
    for x in grid() {
        let Some(p) = a.project(x) else { continue };
        if p[0] < 0.0 || p[1] < 0.0 || p[0] > a.width as f64 || p[1] > a.height as f64 {
            continue;
        }
        let q = b.project(x).unwrap_or_else(|| panic!("{}: {x:?} is behind the other camera", a.name));
        worst = worst.max((p[0] - q[0]).abs()).max((p[1] - q[1]).abs());
        n += 1;
    }
    assert!(n > 20, "camera {} sees only {n} grid points", a.name);
    worst
}

/// Compares cameras matched by name; returns the largest difference.
fn compare_by_name(ours: &CameraSet, theirs: &[Camera], tol: f64, what: &str) -> f64 {
    assert_eq!(ours.cameras.len(), theirs.len(), "{what}: camera count");
    let mut worst: f64 = 0.0;
    for c in &ours.cameras {
        let other = theirs.iter().find(|o| o.name == c.name).unwrap_or_else(|| panic!("{what}: no camera {}", c.name));
        assert_eq!((c.width, c.height), (other.width, other.height), "{what}: {}", c.name);
        let d = max_difference(c, other);
        assert!(d < tol, "{what}: camera {} differs by {d} px", c.name);
        worst = worst.max(d);
    }
    worst
}

/// Compares points and tracks (camera indices mapped by name), returning the largest track pixel
/// difference.
fn compare_points(ours: &CameraSet, theirs: &CameraSet, tol: f64, what: &str) -> f64 {
    let (a, b) = (ours.points.as_ref().unwrap(), theirs.points.as_ref().unwrap());
    assert_eq!(a.cloud.points.len(), b.cloud.points.len(), "{what}: point count");
    let mut worst: f64 = 0.0;
    // Points may come back in another order: match them by position.
    for (i, x) in a.cloud.points.iter().enumerate() {
        let j = b
            .cloud
            .points
            .iter()
            .position(|y| (0..3).all(|k| (x[k] - y[k]).abs() < 1e-9))
            .unwrap_or_else(|| panic!("{what}: point {i} {x:?} is missing"));
        let mut ta: Vec<(String, [f64; 2])> =
            a.tracks[i].iter().map(|&(c, p)| (ours.cameras[c as usize].name.clone(), p)).collect();
        let mut tb: Vec<(String, [f64; 2])> =
            b.tracks[j].iter().map(|&(c, p)| (theirs.cameras[c as usize].name.clone(), p)).collect();
        ta.sort_by(|x, y| x.0.cmp(&y.0));
        tb.sort_by(|x, y| x.0.cmp(&y.0));
        assert_eq!(ta.len(), tb.len(), "{what}: track of point {i}");
        for (oa, ob) in ta.iter().zip(&tb) {
            assert_eq!(oa.0, ob.0);
            let d = (oa.1[0] - ob.1[0]).abs().max((oa.1[1] - ob.1[1]).abs());
            assert!(d < tol, "{what}: point {i} in {}: {:?} vs {:?}", oa.0, oa.1, ob.1);
            worst = worst.max(d);
        }
    }
    worst
}

// ---------------------------------------------------------------------------------------------
// A minimal PNG encoder (stored deflate blocks), so MeshLab has real images to open
// ---------------------------------------------------------------------------------------------

fn crc32(data: &[u8]) -> u32 {
    let mut table = [0u32; 256];
    for (n, e) in table.iter_mut().enumerate() {
        let mut c = n as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
        *e = c;
    }
    !data.iter().fold(!0u32, |c, &b| table[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8))
}

fn png(w: u32, h: u32) -> Vec<u8> {
    let mut raw = Vec::with_capacity((h * (3 * w + 1)) as usize);
    for y in 0..h {
        raw.push(0); // filter: none
        for x in 0..w {
            raw.extend([(x % 256) as u8, (y % 256) as u8, 128]);
        }
    }
    let mut z = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = raw.chunks(65535).collect();
    for (i, b) in blocks.iter().enumerate() {
        z.push((i + 1 == blocks.len()) as u8);
        z.extend((b.len() as u16).to_le_bytes());
        z.extend((!(b.len() as u16)).to_le_bytes());
        z.extend_from_slice(b);
    }
    let (mut a, mut s) = (1u32, 0u32);
    for &byte in &raw {
        a = (a + byte as u32) % 65521;
        s = (s + a) % 65521;
    }
    z.extend(((s << 16) | a).to_be_bytes());
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8], data: &[u8]| {
        out.extend((data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        out.extend_from_slice(&body);
        out.extend(crc32(&body).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &z);
    chunk(b"IEND", &[]);
    out
}

fn pymeshlab(script: &str, dir: &Path) -> String {
    let path = dir.join("script.py");
    std::fs::write(&path, script).unwrap();
    run(Command::new("python3").arg(&path).current_dir(dir).env("QT_QPA_PLATFORM", "offscreen"))
}

fn py_str(p: &Path) -> String {
    format!("{:?}", p.to_string_lossy())
}

// ---------------------------------------------------------------------------------------------
// COLMAP
// ---------------------------------------------------------------------------------------------

#[test]
fn colmap_model_converter_agrees() {
    if !on_path("colmap") {
        assert!(
            std::env::var_os("CI").is_none(),
            "colmap is not installed, and CI must run this cross-check (.ci/run installs it)"
        );
        println!("skipped: colmap not installed");
        return;
    }
    let start = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sizes = [(640, 480), (4008, 5344), (1920, 1080), (480, 640), (800, 600)];
    let general = scene(1, &sizes, true, false, 400);
    let sub = |name: &str| -> PathBuf {
        let p = d.join(name);
        std::fs::create_dir_all(&p).unwrap();
        p
    };

    // photofuse text → COLMAP binary → photofuse.
    write_colmap(&sub("ours_txt"), &general, ColmapFormat::Text).unwrap();
    colmap_convert(&d.join("ours_txt"), &sub("colmap_bin"), "BIN");
    let (back, _) = read_colmap(&d.join("colmap_bin")).unwrap();
    let m1 = compare_by_name(&general, &back.cameras, 0.01, "text → COLMAP BIN");
    let p1 = compare_points(&general, &back, 1e-9, "text → COLMAP BIN");

    // photofuse binary → COLMAP text → photofuse.
    write_colmap(&sub("ours_bin"), &general, ColmapFormat::Binary).unwrap();
    colmap_convert(&d.join("ours_bin"), &sub("colmap_txt"), "TXT");
    let (back, _) = read_colmap(&d.join("colmap_txt")).unwrap();
    let m2 = compare_by_name(&general, &back.cameras, 0.01, "binary → COLMAP TXT");
    let p2 = compare_points(&general, &back, 1e-9, "binary → COLMAP TXT");

    // photofuse text (PINHOLE / SIMPLE_RADIAL, centred) → COLMAP's Bundler export → photofuse.
    let bundler_like = scene(2, &sizes, false, false, 400);
    write_colmap(&sub("ours_b"), &bundler_like, ColmapFormat::Text).unwrap();
    let prefix = sub("exported").join("model");
    colmap_convert(&d.join("ours_b"), &prefix, "Bundler");
    let (out, list) = (d.join("exported/model.bundle.out"), d.join("exported/model.list.txt"));
    let names: Vec<String> = std::fs::read_to_string(&list).unwrap().lines().map(|l| l.trim().to_string()).collect();
    let sizes_in_list: Vec<(u32, u32)> = names
        .iter()
        .map(|n| {
            let c = bundler_like.cameras.iter().find(|c| &c.name == n).unwrap();
            (c.width, c.height)
        })
        .collect();
    let (back, warnings) = read_bundler(&out, &list, Some(&sizes_in_list)).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    let m3 = compare_by_name(&bundler_like, &back.cameras, 0.01, "COLMAP Bundler export");
    // COLMAP 3.8 writes the keypoints with the stream's default 6 significant digits.
    let p3 = compare_points(&bundler_like, &back, 0.01, "COLMAP Bundler export");
    println!(
        "colmap model_converter: max projection difference {m1:.3e} px (TXT→BIN), {m2:.3e} px (BIN→TXT), \
         {m3:.3e} px (Bundler export); max track difference {p1:.3e} / {p2:.3e} / {p3:.3e} px; {:.2} s",
        start.elapsed().as_secs_f64()
    );
}

// ---------------------------------------------------------------------------------------------
// PyMeshLab
// ---------------------------------------------------------------------------------------------

#[test]
fn pymeshlab_bundler_import_agrees() {
    if !have_pymeshlab() {
        assert!(
            std::env::var_os("CI").is_none(),
            "pymeshlab is not installed, and CI must run this cross-check (.ci/run installs it)"
        );
        println!("skipped: pymeshlab not installed");
        return;
    }
    let start = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Even sizes: MeshLab truncates CenterPx to (int)(W/2), (int)(H/2); the odd one is checked
    // separately below.
    let sizes = [(640, 480), (480, 640), (800, 600), (320, 240), (321, 241)];
    let set = scene(3, &sizes, false, true, 200);
    for c in &set.cameras {
        std::fs::write(d.join(&c.name), png(c.width, c.height)).unwrap();
    }
    let (out, list, mlp) = (d.join("bundle.out"), d.join("list.txt"), d.join("from_bundler.mlp"));
    write_bundler(&out, &list, &set).unwrap();
    let (ours, _) = read_bundler(&out, &list, None).unwrap();
    pymeshlab(
        &format!(
            "import pymeshlab\nms = pymeshlab.MeshSet()\nms.load_project([{}, {}])\nms.save_project({})\n",
            py_str(&out),
            py_str(&list),
            py_str(&mlp)
        ),
        d,
    );
    let (project, warnings) = read_mlp(&mlp).unwrap();
    // MeshLab writes rotations with 6 significant digits: at most the one warning that some were
    // replaced by the nearest rotation, with a deviation that 6 digits explain.
    assert!(warnings.len() <= 1, "{warnings:?}");
    for w in &warnings {
        let figure = w.split("largest deviation ").nth(1).and_then(|r| r.split(' ').next()).unwrap_or("");
        let dev: f64 = figure.parse().unwrap_or_else(|_| panic!("no deviation in `{w}`"));
        assert!(w.contains("nearest rotation") && dev < 1e-5, "{w}");
    }
    let theirs: Vec<Camera> = project.rasters.iter().map(|r| r.camera.clone()).collect();
    let even = CameraSet { cameras: ours.cameras[..4].to_vec(), points: None };
    let odd = &ours.cameras[4];
    let theirs_even: Vec<Camera> = theirs.iter().filter(|c| c.name != odd.name).cloned().collect();
    let worst = compare_by_name(&even, &theirs_even, 0.5, "PyMeshLab Bundler import");

    // The odd-sized image: MeshLab's principal point is half a pixel left of and below ours.
    let theirs_odd = theirs.iter().find(|c| c.name == odd.name).unwrap();
    assert_eq!((theirs_odd.intrinsics.cx, theirs_odd.intrinsics.cy), (160.0, 241.0 - 120.0));
    let shift = max_difference(odd, theirs_odd);
    assert!((shift - 0.5).abs() < 1e-3, "odd image: expected the 0.5 px CenterPx truncation, got {shift}");

    // MeshLab opens photofuse's .mlp: load it, save it again, compare.
    let ours_mlp = d.join("photofuse.mlp");
    write_mlp(&ours_mlp, &MlpProject::from_cameras(&even)).unwrap();
    let resaved = d.join("resaved.mlp");
    pymeshlab(
        &format!(
            "import pymeshlab\nms = pymeshlab.MeshSet()\nms.load_project({})\nassert ms.raster_number() == 4\n\
             ms.save_project({})\n",
            py_str(&ours_mlp),
            py_str(&resaved)
        ),
        d,
    );
    let (again, _) = read_mlp(&resaved).unwrap();
    let again: Vec<Camera> = again.rasters.into_iter().map(|r| r.camera).collect();
    let worst2 = compare_by_name(&even, &again, 0.5, "photofuse .mlp through PyMeshLab");
    println!(
        "pymeshlab: max projection difference {worst:.3e} px (Bundler import), {worst2:.3e} px (photofuse .mlp \
         reloaded), odd-size CenterPx shift {shift:.4} px; {:.2} s",
        start.elapsed().as_secs_f64()
    );
}
