//! Camera files through the public API: every format written and read back with projections
//! compared to 1e-9 px, unproject ∘ project, `transformed()`, the format dispatch of
//! `read_camera_set` / `write_camera_set`, and every error case naming its file and line or index.

use std::path::Path;

use nalgebra::Vector3;
use photofuse::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose, SfmPoints};
use photofuse::io::bundler::{read_bundler, write_bundler};
use photofuse::io::cameras::{bundler_list_path, read_camera_set, write_camera_set};
use photofuse::io::colmap::{ColmapFormat, read_colmap, write_colmap};
use photofuse::io::mlp::{MlpMesh, MlpProject, read_mlp, write_mlp};
use photofuse::synthetic::Rng;
use photofuse::{Colors, Error, PointCloud, Similarity};

// ---------------------------------------------------------------------------------------------
// Scenes
// ---------------------------------------------------------------------------------------------

const SIZES: [(u32, u32); 3] = [(640, 480), (4008, 5344), (1920, 1080)];

/// Which cameras a format can hold.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    /// Square pixels, centred principal point, radial distortion.
    Bundler,
    /// Anything.
    Colmap,
    /// No distortion.
    Mlp,
}

fn random_camera(rng: &mut Rng, i: usize, kind: Kind) -> Camera {
    let (w, h) = SIZES[i % SIZES.len()];
    let f = rng.range(0.8, 1.3) * w.max(h) as f64;
    let centre: [f64; 3] = (rng.direction() * rng.range(3.0, 6.0)).into();
    let target = [rng.range(-0.2, 0.2), rng.range(-0.2, 0.2), rng.range(-0.2, 0.2)];
    let pose = Pose::look_at(centre, target, rng.direction().into());
    let (intrinsics, distortion) = match kind {
        Kind::Bundler => {
            let d = if i == 0 {
                Distortion::None
            } else {
                Distortion::Bundler { k1: rng.range(-0.1, 0.1), k2: rng.range(-0.01, 0.01) }
            };
            (Intrinsics::centred(f, w, h), d)
        }
        Kind::Colmap | Kind::Mlp => {
            let k = Intrinsics {
                fx: f,
                fy: f * rng.range(0.98, 1.02),
                cx: w as f64 / 2.0 + rng.range(-20.0, 20.0),
                cy: h as f64 / 2.0 + rng.range(-20.0, 20.0),
            };
            let sq = Intrinsics { fy: k.fx, ..k };
            match (kind, i % 5) {
                (Kind::Mlp, _) | (_, 0) => (k, Distortion::None),
                (_, 1) => (sq, Distortion::SimpleRadial { k: rng.range(-0.1, 0.1) }),
                (_, 2) => (sq, Distortion::Radial { k1: rng.range(-0.1, 0.1), k2: rng.range(-0.01, 0.01) }),
                (_, 3) => (
                    k,
                    Distortion::OpenCv {
                        k1: rng.range(-0.1, 0.1),
                        k2: rng.range(-0.01, 0.01),
                        p1: rng.range(-1e-3, 1e-3),
                        p2: rng.range(-1e-3, 1e-3),
                    },
                ),
                _ => (sq, Distortion::Bundler { k1: rng.range(-0.1, 0.1), k2: rng.range(-0.01, 0.01) }),
            }
        }
    };
    Camera::new(format!("images/img_{i:03}.png"), w, h, intrinsics, distortion, pose).unwrap()
}

/// ~5 cameras around the origin and an SfM cloud they see, with noisy observations.
fn scene(seed: u64, kind: Kind, n_cameras: usize, n_points: usize) -> CameraSet {
    let mut rng = Rng::new(seed);
    let cameras: Vec<Camera> = (0..n_cameras).map(|i| random_camera(&mut rng, i, kind)).collect();
    let mut points = Vec::new();
    let mut colors = Vec::new();
    let mut tracks = Vec::new();
    for j in 0..n_points {
        let x = [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
        let mut track = Vec::new();
        for (c, cam) in cameras.iter().enumerate() {
            if let Some(p) = cam.project(x)
                && p[0] >= 0.0
                && p[1] >= 0.0
                && p[0] < cam.width as f64
                && p[1] < cam.height as f64
            {
                track.push((c as u32, [p[0] + rng.range(-0.5, 0.5), p[1] + rng.range(-0.5, 0.5)]));
            }
        }
        points.push(x);
        colors.push([(j * 37 % 256) as u8, (j * 91 % 256) as u8, (j * 13 % 256) as u8]);
        tracks.push(track);
    }
    let cloud = PointCloud { points, normals: None, colors: Some(Colors::Rgb8(colors)) };
    CameraSet { cameras, points: Some(SfmPoints { cloud, tracks }) }
}

fn grid() -> Vec<[f64; 3]> {
    let mut g = Vec::new();
    let n = 7;
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let t = |v: usize| -1.2 + 2.4 * v as f64 / (n - 1) as f64;
                g.push([t(i), t(j), t(k)]);
            }
        }
    }
    g
}

/// Largest pixel difference between two cameras over the grid; both must agree on visibility.
fn max_projection_difference(a: &Camera, b: &Camera) -> f64 {
    let mut worst: f64 = 0.0;
    let mut seen = 0;
    for x in grid() {
        match (a.project(x), b.project(x)) {
            (Some(p), Some(q)) => {
                worst = worst.max((p[0] - q[0]).abs()).max((p[1] - q[1]).abs());
                seen += 1;
            }
            (None, None) => {}
            (p, q) => panic!("visibility differs for {x:?}: {p:?} vs {q:?}"),
        }
    }
    assert!(seen > 100, "only {seen} grid points in front of camera {}", a.name);
    worst
}

fn assert_same_cameras(a: &CameraSet, b: &CameraSet, tol: f64) {
    assert_eq!(a.cameras.len(), b.cameras.len());
    for (ca, cb) in a.cameras.iter().zip(&b.cameras) {
        assert_eq!(ca.name, cb.name);
        assert_eq!((ca.width, ca.height), (cb.width, cb.height));
        let d = max_projection_difference(ca, cb);
        assert!(d < tol, "camera {}: projections differ by {d} px", ca.name);
    }
}

fn assert_same_points(a: &CameraSet, b: &CameraSet, tol: f64) {
    let (pa, pb) = (a.points.as_ref().unwrap(), b.points.as_ref().unwrap());
    assert_eq!(pa.cloud.points.len(), pb.cloud.points.len());
    for (x, y) in pa.cloud.points.iter().zip(&pb.cloud.points) {
        assert_eq!(x, y, "point coordinates must round-trip exactly");
    }
    assert_eq!(pa.cloud.colors, pb.cloud.colors);
    assert_eq!(pa.tracks.len(), pb.tracks.len());
    for (ta, tb) in pa.tracks.iter().zip(&pb.tracks) {
        assert_eq!(ta.len(), tb.len());
        for (oa, ob) in ta.iter().zip(tb) {
            assert_eq!(oa.0, ob.0);
            assert!((oa.1[0] - ob.1[0]).abs() <= tol && (oa.1[1] - ob.1[1]).abs() <= tol, "{oa:?} vs {ob:?}");
        }
    }
}

fn sizes_of(set: &CameraSet) -> Vec<(u32, u32)> {
    set.cameras.iter().map(|c| (c.width, c.height)).collect()
}

/// A PNG signature and IHDR chunk: enough for the size sniffer (not a decodable image).
fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut b = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
    b.extend(w.to_be_bytes());
    b.extend(h.to_be_bytes());
    b.extend([8, 2, 0, 0, 0, 0, 0, 0, 0]);
    b
}

/// SOI, an APP0 segment and a baseline SOF0 header.
fn jpeg_header(w: u32, h: u32) -> Vec<u8> {
    let mut b = vec![0xFF, 0xD8, 0xFF, 0xE0, 0, 16, b'J', b'F', b'I', b'F', 0, 1, 1, 0, 0, 1, 0, 1, 0, 0];
    b.extend([0xFF, 0xC0, 0, 17, 8]);
    b.extend((h as u16).to_be_bytes());
    b.extend((w as u16).to_be_bytes());
    b.extend([3, 1, 0x22, 0, 2, 0x11, 1, 3, 0x11, 1]);
    b
}

/// Writes an image-header stub for every camera under `dir` (JPEG for `.jpg` names).
fn write_image_stubs(dir: &Path, set: &CameraSet) {
    for c in &set.cameras {
        let p = dir.join(&c.name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        let bytes =
            if c.name.ends_with(".jpg") { jpeg_header(c.width, c.height) } else { png_header(c.width, c.height) };
        std::fs::write(p, bytes).unwrap();
    }
}

fn assert_contains(s: &str, parts: &[&str]) {
    for p in parts {
        assert!(s.contains(p), "`{s}` does not contain `{p}`");
    }
}

// ---------------------------------------------------------------------------------------------
// Round trips
// ---------------------------------------------------------------------------------------------

#[test]
fn bundler_round_trip_with_given_sizes() {
    let set = scene(1, Kind::Bundler, 5, 300);
    let dir = tempfile::tempdir().unwrap();
    let (out, list) = (dir.path().join("bundle.out"), dir.path().join("list.txt"));
    write_bundler(&out, &list, &set).unwrap();
    let (back, warnings) = read_bundler(&out, &list, Some(&sizes_of(&set))).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_same_cameras(&set, &back, 1e-9);
    assert_same_points(&set, &back, 1e-9);
    for c in &back.cameras[1..] {
        assert!(matches!(c.distortion, Distortion::Bundler { .. }));
    }
}

#[test]
fn bundler_round_trip_with_sniffed_sizes() {
    let mut set = scene(2, Kind::Bundler, 5, 100);
    set.cameras[1].name = "images/photo_1.jpg".into();
    let dir = tempfile::tempdir().unwrap();
    write_image_stubs(dir.path(), &set);
    let out = dir.path().join("bundle.out");
    write_camera_set(&out, &set).unwrap();
    assert!(dir.path().join("list.txt").is_file());
    let (back, warnings) = read_camera_set(&out).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_same_cameras(&set, &back, 1e-9);
    assert_same_points(&set, &back, 1e-9);
}

#[test]
fn bundler_accepts_equivalent_radial_models_and_absolute_names() {
    let mut set = scene(3, Kind::Bundler, 4, 20);
    set.cameras[1].distortion = Distortion::SimpleRadial { k: 0.05 };
    set.cameras[2].distortion = Distortion::OpenCv { k1: 0.05, k2: 0.01, p1: 0.0, p2: 0.0 };
    let dir = tempfile::tempdir().unwrap();
    set.cameras[3].name = dir.path().join("images/abs.png").to_string_lossy().into_owned();
    let (out, list) = (dir.path().join("x.out"), dir.path().join("x.list.txt"));
    write_bundler(&out, &list, &set).unwrap();
    let (back, _) = read_bundler(&out, &list, Some(&sizes_of(&set))).unwrap();
    assert_eq!(back.cameras[3].name, "images/abs.png", "absolute names are written relative to the list");
    set.cameras[3].name = "images/abs.png".into();
    assert_same_cameras(&set, &back, 1e-9);
}

#[test]
fn colmap_text_and_binary_round_trip() {
    let set = scene(4, Kind::Colmap, 6, 300);
    for format in [ColmapFormat::Text, ColmapFormat::Binary] {
        let dir = tempfile::tempdir().unwrap();
        let model = dir.path().join("sparse");
        write_colmap(&model, &set, format).unwrap();
        let ext = if format == ColmapFormat::Text { "txt" } else { "bin" };
        for f in ["cameras", "images", "points3D"] {
            assert!(model.join(format!("{f}.{ext}")).is_file());
        }
        let (back, warnings) = read_colmap(&model).unwrap();
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_same_cameras(&set, &back, 1e-9);
        assert_same_points(&set, &back, 0.0);
    }
}

#[test]
fn colmap_model_names_and_shared_cameras() {
    // A hand-written model: two images share camera 7, image ids out of order, a points2D line
    // that is empty, rigs.txt and frames.txt that the reader ignores.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("cameras.txt"),
        "# comment\n7 SIMPLE_PINHOLE 640 480 500 320 240\n8 RADIAL 100 50 80 50 25 0.1 -0.01\n",
    )
    .unwrap();
    std::fs::write(
        d.join("images.txt"),
        "# comment\n5 1 0 0 0 0 0 1 7 b.jpg\n\n2 2 0 0 0 0 0 1 7 a.jpg\n320 240 11 10 10 -1\n9 1 0 0 0 0 0 2 8 c.jpg\n25 12.5 11\n",
    )
    .unwrap();
    std::fs::write(d.join("points3D.txt"), "11 0 0 1 10 20 30 0.5 2 0 9 0\n").unwrap();
    std::fs::write(d.join("rigs.txt"), "# not read\nnonsense\n").unwrap();
    std::fs::write(d.join("frames.txt"), "# not read\nnonsense\n").unwrap();
    let (set, _) = read_camera_set(d).unwrap();
    let names: Vec<&str> = set.cameras.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["a.jpg", "b.jpg", "c.jpg"], "cameras in image-id order");
    assert_eq!(set.cameras[0].intrinsics, set.cameras[1].intrinsics);
    assert_eq!(set.cameras[2].distortion, Distortion::Radial { k1: 0.1, k2: -0.01 });
    // The quaternion (2, 0, 0, 0) is normalised to the identity.
    assert!((set.cameras[0].camera_from_world.rotation - nalgebra::Matrix3::identity()).abs().max() < 1e-15);
    let pts = set.points.unwrap();
    assert_eq!(pts.tracks[0], vec![(0, [320.0, 240.0]), (2, [25.0, 12.5])]);
    assert_eq!(pts.cloud.colors, Some(Colors::Rgb8(vec![[10, 20, 30]])));
    // The point at (0, 0, 1) projects onto its observation in a.jpg.
    let p = set.cameras[0].project([0.0, 0.0, 1.0]).unwrap();
    assert!((p[0] - 320.0).abs() < 1e-12 && (p[1] - 240.0).abs() < 1e-12, "{p:?}");
}

#[test]
fn colmap_prefers_binary() {
    let a = scene(5, Kind::Colmap, 3, 10);
    let b = scene(6, Kind::Colmap, 4, 12);
    let dir = tempfile::tempdir().unwrap();
    let (ta, tb) = (dir.path().join("a"), dir.path().join("b_bin"));
    write_colmap(&ta, &a, ColmapFormat::Text).unwrap();
    write_camera_set(&tb, &b).unwrap();
    assert!(tb.join("cameras.bin").is_file() && !tb.join("cameras.txt").exists(), "`_bin` folders are binary");
    for f in ["cameras", "images", "points3D"] {
        std::fs::copy(tb.join(format!("{f}.bin")), ta.join(format!("{f}.bin"))).unwrap();
    }
    let (back, _) = read_camera_set(&ta).unwrap();
    assert_same_cameras(&b, &back, 1e-9);
    // Writing text again removes the binary files that would shadow it.
    write_camera_set(&ta, &a).unwrap();
    assert!(!ta.join("cameras.bin").exists());
    let (back, _) = read_camera_set(&ta).unwrap();
    assert_same_cameras(&a, &back, 1e-9);
}

#[test]
fn colmap_without_points() {
    let mut set = scene(7, Kind::Colmap, 3, 0);
    set.points = None;
    let dir = tempfile::tempdir().unwrap();
    write_colmap(dir.path(), &set, ColmapFormat::Binary).unwrap();
    let (back, _) = read_colmap(dir.path()).unwrap();
    assert_same_cameras(&set, &back, 1e-9);
    assert!(back.points.unwrap().cloud.points.is_empty());
    std::fs::remove_file(dir.path().join("points3D.bin")).unwrap();
    let (back, warnings) = read_colmap(dir.path()).unwrap();
    assert!(back.points.is_none());
    assert_contains(&warnings[0], &["points3D.bin"]);
}

#[test]
fn mlp_round_trip() {
    let set = scene(8, Kind::Mlp, 5, 0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("project.mlp");
    let mut project = MlpProject::from_cameras(&set);
    let sim = Similarity::new(1.5, Rng::new(1).rotation(), Vector3::new(0.25, -3.0, 1e-7));
    project.meshes.push(MlpMesh {
        label: "scan & <more>".into(),
        filename: "meshes/scan \"1\".ply".into(),
        matrix: sim.to_row_major_4x4(),
        visible: false,
    });
    write_mlp(&path, &project).unwrap();
    let (back, warnings) = read_mlp(&path).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(back.meshes, project.meshes);
    assert_eq!(back.rasters.len(), 5);
    for (a, b) in project.rasters.iter().zip(&back.rasters) {
        assert_eq!((&a.label, &a.filename), (&b.label, &b.filename));
        assert_eq!(b.label, a.filename.rsplit('/').next().unwrap());
    }
    let back_set = CameraSet { cameras: back.rasters.into_iter().map(|r| r.camera).collect(), points: None };
    assert_same_cameras(&set, &back_set, 1e-9);
    // And through the dispatch.
    let p2 = dir.path().join("again.mlp");
    write_camera_set(&p2, &set).unwrap();
    let (back, _) = read_camera_set(&p2).unwrap();
    assert_same_cameras(&set, &back, 1e-9);
}

#[test]
fn dispatch_finds_colmap_style_bundler_lists() {
    let set = scene(9, Kind::Bundler, 3, 10);
    let dir = tempfile::tempdir().unwrap();
    write_image_stubs(dir.path(), &set);
    let out = dir.path().join("model.bundle.out");
    assert_eq!(bundler_list_path(&out), dir.path().join("model.list.txt"));
    write_camera_set(&out, &set).unwrap();
    let (back, _) = read_camera_set(&out).unwrap();
    assert_same_cameras(&set, &back, 1e-9);
    let e = write_camera_set(&dir.path().join("cams.json"), &set).unwrap_err();
    assert!(matches!(e, Error::Unsupported { .. }), "{e}");
    let e = read_camera_set(&dir.path().join("missing.out")).unwrap_err();
    assert_contains(&e.to_string(), &["missing.out"]);
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let e = read_camera_set(&empty).unwrap_err();
    assert_contains(&e.to_string(), &["empty", "cameras.txt"]);
}

// ---------------------------------------------------------------------------------------------
// Camera model
// ---------------------------------------------------------------------------------------------

#[test]
fn unproject_inverts_project_for_every_model() {
    for (seed, kind) in [(10, Kind::Bundler), (11, Kind::Colmap), (12, Kind::Mlp)] {
        let set = scene(seed, kind, 5, 0);
        for c in &set.cameras {
            let mut n = 0;
            for x in grid() {
                let z = c.to_camera(x)[2];
                let Some(p) = c.project(x) else { continue };
                let back = c.unproject(p, z);
                for k in 0..3 {
                    assert!((back[k] - x[k]).abs() < 1e-9, "{}: {back:?} vs {x:?} ({:?})", c.name, c.distortion);
                }
                n += 1;
            }
            assert!(n > 100);
        }
    }
}

#[test]
fn transformed_projects_identically() {
    let set = scene(13, Kind::Colmap, 5, 200);
    let mut rng = Rng::new(99);
    let sim = Similarity::new(3.7, rng.rotation(), Vector3::new(10.0, -2.0, 5.5));
    let moved = set.transformed(&sim);
    moved.validate().unwrap();
    for (a, b) in set.cameras.iter().zip(&moved.cameras) {
        let (ca, cb) = (sim.apply(&a.centre()), b.centre());
        for k in 0..3 {
            assert!((ca[k] - cb[k]).abs() < 1e-9 * ca[k].abs().max(1.0));
        }
        assert_eq!(a.intrinsics, b.intrinsics);
        for x in grid() {
            match (a.project(x), b.project(sim.apply(&x))) {
                (Some(p), Some(q)) => {
                    for k in 0..2 {
                        assert!((p[k] - q[k]).abs() <= 1e-9 * p[k].abs().max(1.0), "{p:?} vs {q:?}");
                    }
                }
                (None, None) => {}
                (p, q) => panic!("{p:?} vs {q:?}"),
            }
        }
    }
    // The points moved with them: each still projects where it did, so tracks are unchanged.
    let (p0, p1) = (set.points.as_ref().unwrap(), moved.points.as_ref().unwrap());
    assert_eq!(p0.tracks, p1.tracks);
    for (x, y) in p0.cloud.points.iter().zip(&p1.cloud.points) {
        let e = sim.apply(x);
        for k in 0..3 {
            assert!((e[k] - y[k]).abs() < 1e-12 * e[k].abs().max(1.0));
        }
    }
    for (i, track) in p1.tracks.iter().enumerate() {
        for &(c, _) in track {
            let a = set.cameras[c as usize].project(p0.cloud.points[i]).unwrap();
            let b = moved.cameras[c as usize].project(p1.cloud.points[i]).unwrap();
            assert!(
                (a[0] - b[0]).abs() < 1e-9 * a[0].abs().max(1.0) && (a[1] - b[1]).abs() < 1e-9 * a[1].abs().max(1.0)
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Bad input
// ---------------------------------------------------------------------------------------------

const ONE_CAMERA: &str = "1 0 0\n1 0 0\n0 1 0\n0 0 1\n0 0 0\n";

/// Writes a Bundler file and list, reads them with 640x480 images, returns the error text.
fn bundler_error(out: &str, list: &str) -> (Error, String) {
    let dir = tempfile::tempdir().unwrap();
    let (o, l) = (dir.path().join("bundle.out"), dir.path().join("list.txt"));
    std::fs::write(&o, out).unwrap();
    std::fs::write(&l, list).unwrap();
    let n = list.lines().filter(|l| !l.trim().is_empty()).count();
    let e = read_bundler(&o, &l, Some(&vec![(640, 480); n])).expect_err("expected an error");
    let s = e.to_string();
    (e, s)
}

#[test]
fn bundler_errors_name_file_and_line() {
    let (_, s) = bundler_error(&format!("# Bundle file v0.3\n2 0\n{ONE_CAMERA}{ONE_CAMERA}"), "a.png\n");
    assert_contains(&s, &["bundle.out", "line 2", "2 cameras", "list.txt", "1 images"]);

    let (_, s) = bundler_error("# Bundle file v0.3\n1 0\n1 0 0\n1 0 0\n0 x 0\n0 0 1\n0 0 0\n", "a.png\n");
    assert_contains(&s, &["bundle.out", "line 5", "`x`", "camera 0 (a.png)"]);

    let (_, s) = bundler_error("# Bundle file v0.3\n1 0\n1 0 0\n1 0 0\n0 1 0\n0 0.5 1\n0 0 0\n", "a.png\n");
    assert_contains(&s, &["bundle.out", "lines 4-6", "camera 0 (a.png)", "orthonormal"]);

    let (_, s) = bundler_error("# Bundle file v0.3\n1 0\n1 0 0\n1 0 0\n0 1 0\n", "a.png\n");
    assert_contains(&s, &["bundle.out", "truncated", "after line 5"]);

    let (_, s) =
        bundler_error(&format!("# Bundle file v0.3\n1 1\n{ONE_CAMERA}0 0 -1\n1 2 3\n2 0 0 0 0 0 0 0 0\n"), "a.png\n");
    assert_contains(&s, &["bundle.out", "line 10", "point 0 is seen 2 times"]);

    let (_, s) = bundler_error(&format!("# Bundle file v0.3\n1 1\n{ONE_CAMERA}0 0 -1\n1 2 3\n1 3 0 0 0\n"), "a.png\n");
    assert_contains(&s, &["bundle.out", "line 10", "camera index 3"]);

    let (_, s) = bundler_error(&format!("# Bundle file v0.3\n1 1\n{ONE_CAMERA}0 0 -1\n1 256 3\n0\n"), "a.png\n");
    assert_contains(&s, &["bundle.out", "line 9", "256"]);

    let (e, s) = bundler_error("# Bundle file v0.4\n", "a.png\n");
    assert!(matches!(e, Error::Unsupported { .. }));
    assert_contains(&s, &["bundle.out", "line 1", "v0.3"]);

    let (_, s) = bundler_error("ply\n", "a.png\n");
    assert_contains(&s, &["bundle.out", "line 1"]);
}

#[test]
fn bundler_skips_unregistered_cameras() {
    let dir = tempfile::tempdir().unwrap();
    let (o, l) = (dir.path().join("bundle.out"), dir.path().join("list.txt"));
    let zero = "0 0 0\n0 0 0\n0 0 0\n0 0 0\n0 0 0\n";
    std::fs::write(
        &o,
        format!("# Bundle file v0.3\n3 1\n{ONE_CAMERA}{zero}{ONE_CAMERA}0 0 -1\n1 2 3\n2 0 0 0 0 2 1 10 5\n"),
    )
    .unwrap();
    std::fs::write(&l, "a.png 0 1000\n\nnot_registered.jpg\nc.png\n").unwrap();
    // No size for the skipped image is needed: it does not exist.
    std::fs::write(dir.path().join("a.png"), png_header(640, 480)).unwrap();
    std::fs::write(dir.path().join("c.png"), png_header(100, 60)).unwrap();
    let (set, warnings) = read_bundler(&o, &l, None).unwrap();
    assert_eq!(set.cameras.len(), 2);
    assert_eq!(set.cameras[1].name, "c.png");
    assert_eq!((set.cameras[1].width, set.cameras[1].height), (100, 60));
    assert_contains(&warnings[0], &["camera 1", "not_registered.jpg", "line 3", "f = 0", "skipped"]);
    assert_eq!(set.points.unwrap().tracks[0], vec![(0, [320.0, 240.0]), (1, [60.0, 25.0])]);
}

#[test]
fn bundler_missing_image_names_image_and_list_line() {
    let dir = tempfile::tempdir().unwrap();
    let (o, l) = (dir.path().join("bundle.out"), dir.path().join("list.txt"));
    std::fs::write(&o, format!("# Bundle file v0.3\n2 0\n{ONE_CAMERA}{ONE_CAMERA}")).unwrap();
    std::fs::write(&l, "a.png\nsub/gone.jpg\n").unwrap();
    std::fs::write(dir.path().join("a.png"), png_header(640, 480)).unwrap();
    let s = read_bundler(&o, &l, None).unwrap_err().to_string();
    assert_contains(&s, &["sub/gone.jpg", "line 2", "list.txt"]);
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    std::fs::write(dir.path().join("sub/gone.jpg"), b"GIF89a").unwrap();
    let e = read_bundler(&o, &l, None).unwrap_err();
    assert!(matches!(e, Error::Unsupported { .. }), "{e}");
    assert_contains(&e.to_string(), &["sub/gone.jpg", "line 2", "list.txt"]);
    let e = read_bundler(&o, &l, Some(&[(1, 1)])).unwrap_err();
    assert_contains(&e.to_string(), &["image_sizes", "1 sizes", "2 images"]);
}

#[test]
fn bundler_writer_refuses_what_it_cannot_hold() {
    let base = scene(14, Kind::Bundler, 3, 0);
    let dir = tempfile::tempdir().unwrap();
    let (o, l) = (dir.path().join("bundle.out"), dir.path().join("list.txt"));
    type Edit = fn(&mut Camera);
    let cases: [(&str, Edit); 4] = [
        ("tangential", |c| c.distortion = Distortion::OpenCv { k1: 0.0, k2: 0.0, p1: 1e-3, p2: 0.0 }),
        ("square pixels", |c| c.intrinsics.fy *= 1.01),
        ("image centre", |c| c.intrinsics.cx += 0.5),
        ("whitespace", |c| c.name = "my photo.png".into()),
    ];
    for (why, edit) in cases {
        let mut set = base.clone();
        edit(&mut set.cameras[2]);
        let e = write_bundler(&o, &l, &set).unwrap_err();
        assert!(matches!(e, Error::Unsupported { .. }), "{e}");
        assert_contains(&e.to_string(), &["bundle.out", "camera 2", why]);
        assert!(!o.exists() && !l.exists(), "nothing is written");
    }
}

fn colmap_dir(files: &[(&str, &[u8])]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes) in files {
        std::fs::write(dir.path().join(name), bytes).unwrap();
    }
    dir
}

const CAMS: &[u8] = b"1 PINHOLE 640 480 500 500 320 240\n";
const IMGS: &[u8] = b"1 1 0 0 0 0 0 0 1 a.jpg\n10 20 1\n";

#[test]
fn colmap_text_errors_name_file_and_line() {
    let check = |files: &[(&str, &[u8])], parts: &[&str]| -> Error {
        let dir = colmap_dir(files);
        let e = read_colmap(dir.path()).expect_err("expected an error");
        assert_contains(&e.to_string(), parts);
        e
    };
    let e = check(
        &[
            ("cameras.txt", b"1 PINHOLE 640 480 1 1 1 1\n\n3 FULL_OPENCV 640 480 1 1 1 1 0 0 0 0 0 0 0 0\n"),
            ("images.txt", IMGS),
        ],
        &["cameras.txt", "line 3", "camera 3 uses FULL_OPENCV"],
    );
    assert!(matches!(e, Error::Unsupported { .. }));
    check(&[("cameras.txt", b"1 MY_MODEL 640 480 1\n"), ("images.txt", IMGS)], &["cameras.txt", "line 1", "MY_MODEL"]);
    check(
        &[("cameras.txt", b"1 PINHOLE 640 480 1 1 1\n"), ("images.txt", IMGS)],
        &["cameras.txt", "line 1", "3 parameters, 4 expected"],
    );
    check(
        &[("cameras.txt", b"1 PINHOLE 640 480 1 1 1 abc\n"), ("images.txt", IMGS)],
        &["cameras.txt", "line 1", "`abc`"],
    );
    check(
        &[("cameras.txt", CAMS), ("images.txt", b"# c\n1 1 0 0 0 0 0 0 1 a.jpg\n\n7 0 0 0 0 0 0 0 1 b.jpg\n\n")],
        &["images.txt", "line 4", "image 7", "zero-length quaternion"],
    );
    check(&[("cameras.txt", CAMS), ("images.txt", b"1 1 0 0 0 0 zz 0 1 a.jpg\n\n")], &["images.txt", "line 1", "`zz`"]);
    check(
        &[("cameras.txt", CAMS), ("images.txt", b"1 1 0 0 0 0 0 0 2 a.jpg\n\n")],
        &["images.txt", "line 1", "camera 2"],
    );
    check(
        &[("cameras.txt", CAMS), ("images.txt", b"1 1 0 0 0 0 0 0 1 a.jpg\n1 2\n")],
        &["images.txt", "line 2", "missing"],
    );
    check(
        &[
            ("cameras.txt", CAMS),
            ("images.txt", IMGS),
            ("points3D.txt", b"# x\n1 0 0 0 1 2 3 0 1 0\n2 0 0 0 1 2 3 0 1 5\n"),
        ],
        &["points3D.txt", "line 3", "point 2", "point2D 5 of image 1"],
    );
    check(
        &[("cameras.txt", CAMS), ("images.txt", IMGS), ("points3D.txt", b"1 0 0 0 1 2 3 0 4 0\n")],
        &["points3D.txt", "line 1", "image 4"],
    );
    check(
        &[("cameras.txt", CAMS), ("images.txt", IMGS), ("points3D.txt", b"1 0 0 0 1 2 300 0\n")],
        &["points3D.txt", "line 1", "`300`"],
    );
    check(&[("cameras.txt", CAMS)], &["images.txt"]);
}

#[test]
fn colmap_binary_errors_name_file_and_index() {
    let set = scene(15, Kind::Colmap, 3, 20);
    let dir = tempfile::tempdir().unwrap();
    write_colmap(dir.path(), &set, ColmapFormat::Binary).unwrap();
    let read_err = |name: &str, bytes: &[u8]| -> String {
        let d = tempfile::tempdir().unwrap();
        for f in ["cameras.bin", "images.bin", "points3D.bin"] {
            std::fs::copy(dir.path().join(f), d.path().join(f)).unwrap();
        }
        std::fs::write(d.path().join(name), bytes).unwrap();
        read_colmap(d.path()).expect_err("expected an error").to_string()
    };
    let images = std::fs::read(dir.path().join("images.bin")).unwrap();
    let s = read_err("images.bin", &images[..images.len() - 5]);
    assert_contains(&s, &["images.bin", "truncated", "image index 2"]);
    let mut zero_q = images.clone();
    zero_q[12..44].fill(0); // the first image's qw qx qy qz
    let s = read_err("images.bin", &zero_q);
    assert_contains(&s, &["images.bin", "image index 0", "image 1", "zero-length quaternion"]);
    let mut huge = images.clone();
    huge[..8].copy_from_slice(&u64::MAX.to_le_bytes());
    let s = read_err("images.bin", &huge);
    assert_contains(&s, &["images.bin", "the image count"]);

    // cameras.bin with a FULL_OPENCV camera (model id 6) as the second camera.
    let mut cams = Vec::new();
    cams.extend(2u64.to_le_bytes());
    for (id, model, n) in [(1i32, 1i32, 4usize), (3, 6, 12)] {
        cams.extend(id.to_le_bytes());
        cams.extend(model.to_le_bytes());
        cams.extend(640u64.to_le_bytes());
        cams.extend(480u64.to_le_bytes());
        for _ in 0..n {
            cams.extend(100f64.to_le_bytes());
        }
    }
    let s = read_err("cameras.bin", &cams);
    assert_contains(&s, &["cameras.bin", "camera index 1", "camera 3 uses FULL_OPENCV"]);
    let s = read_err("cameras.bin", &cams[..cams.len() - 1]);
    assert_contains(&s, &["cameras.bin"]);

    let pts = std::fs::read(dir.path().join("points3D.bin")).unwrap();
    let mut extra = pts.clone();
    extra.push(0);
    let s = read_err("points3D.bin", &extra);
    assert_contains(&s, &["points3D.bin", "unexpected bytes", "byte"]);
}

fn mlp_error(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.mlp");
    std::fs::write(&p, text).unwrap();
    read_mlp(&p).expect_err("expected an error").to_string()
}

fn mlp_with_camera(attrs: &str) -> String {
    format!(
        "<!DOCTYPE MeshLabDocument>\n<MeshLabProject>\n <MeshGroup/>\n <RasterGroup>\n  <MLRaster label=\"r0\">\n   \
         <VCGCamera {attrs}/>\n   <Plane semantic=\"1\" fileName=\"a.png\"/>\n  </MLRaster>\n </RasterGroup>\n</MeshLabProject>\n"
    )
}

const GOOD: &str = "TranslationVector=\"-1 -2 -3 1\" RotationMatrix=\"1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 \" CameraType=\"0\" \
                    FocalMm=\"500\" LensDistortion=\"0 0\" PixelSizeMm=\"1 1\" ViewportPx=\"640 480\" CenterPx=\"320 240\"";

#[test]
fn mlp_errors_name_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("good.mlp");
    std::fs::write(&p, mlp_with_camera(GOOD)).unwrap();
    let (good, w) = read_mlp(&p).unwrap();
    assert!(w.is_empty());
    let c = &good.rasters[0].camera;
    assert_eq!(c.centre(), [1.0, 2.0, 3.0]);
    assert_eq!(c.intrinsics, Intrinsics { fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0 });
    // vcg looks down −Z: the point 1 unit down −Z of the centre projects to the principal point.
    assert_eq!(c.project([1.0, 2.0, 2.0]), Some([320.0, 240.0]));
    // vcg's +Y is up: a point above the axis has a smaller row.
    assert!(c.project([1.0, 2.1, 2.0]).unwrap()[1] < 240.0);

    let s = mlp_error(&mlp_with_camera(&GOOD.replace("FocalMm=\"500\" ", "")));
    assert_contains(&s, &["bad.mlp", "line 6", "raster 0 (`r0`)", "FocalMm"]);
    let s = mlp_error(&mlp_with_camera(&GOOD.replace("PixelSizeMm=\"1 1\"", "PixelSizeMm=\"1 q\"")));
    assert_contains(&s, &["bad.mlp", "line 6", "PixelSizeMm", "`q`"]);
    let s = mlp_error(&mlp_with_camera(&GOOD.replace("0 1 0 0 0 0 1 0", "0 1 0 0 0 0 2 0")));
    assert_contains(&s, &["bad.mlp", "line 6", "raster 0", "RotationMatrix is not a rotation"]);
    let s = mlp_error(&mlp_with_camera(&GOOD.replace("ViewportPx=\"640 480\"", "ViewportPx=\"0 480\"")));
    assert_contains(&s, &["bad.mlp", "line 6", "ViewportPx"]);
    let s = mlp_error(&mlp_with_camera(&GOOD.replace("CameraType=\"0\"", "CameraType=\"1\"")));
    assert_contains(&s, &["bad.mlp", "line 6", "CameraType 1"]);
    let s = mlp_error(&mlp_with_camera(GOOD).replace("</MLRaster>", "</MLRastr>"));
    assert_contains(&s, &["bad.mlp", "line 8", "malformed XML"]);
    let s = mlp_error("<Other/>\n");
    assert_contains(&s, &["bad.mlp", "MeshLabProject"]);
    let s = mlp_error(&mlp_with_camera(GOOD).replace("<VCGCamera", "<VCGCameraX"));
    assert_contains(&s, &["bad.mlp", "line 5", "raster 0", "no VCGCamera"]);

    std::fs::write(&p, mlp_with_camera(&GOOD.replace("LensDistortion=\"0 0\"", "LensDistortion=\"0.01 0\""))).unwrap();
    let (proj, w) = read_mlp(&p).unwrap();
    assert_eq!(proj.rasters[0].lens_distortion, [0.01, 0.0]);
    assert_eq!(proj.rasters[0].camera.distortion, Distortion::None);
    assert_contains(&w[0], &["good.mlp", "line 6", "LensDistortion"]);
}

#[test]
fn mlp_writer_refuses_distortion() {
    let mut set = scene(16, Kind::Mlp, 2, 0);
    set.cameras[1].distortion = Distortion::Radial { k1: 0.1, k2: 0.0 };
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.mlp");
    let e = write_mlp(&p, &MlpProject::from_cameras(&set)).unwrap_err();
    assert!(matches!(e, Error::Unsupported { .. }));
    assert_contains(&e.to_string(), &["x.mlp", "raster 1", "img_001.png"]);
    assert!(!p.exists());
    set.cameras[1] = set.cameras[1].with_distortion(Distortion::None);
    write_mlp(&p, &MlpProject::from_cameras(&set)).unwrap();
}

#[test]
fn invalid_sets_are_refused_before_writing() {
    let mut set = scene(17, Kind::Colmap, 2, 5);
    set.points.as_mut().unwrap().tracks[0].push((9, [1.0, 1.0]));
    let dir = tempfile::tempdir().unwrap();
    let e = write_colmap(dir.path(), &set, ColmapFormat::Text).unwrap_err();
    assert_contains(&e.to_string(), &["point 0", "camera 9"]);
    assert!(!dir.path().join("cameras.txt").exists());
    let mut set = scene(17, Kind::Colmap, 2, 5);
    set.cameras[0].camera_from_world.rotation[(0, 1)] += 1e-3;
    let e = write_colmap(dir.path(), &set, ColmapFormat::Text).unwrap_err();
    assert_contains(&e.to_string(), &["img_000.png", "orthonormal"]);
}

// ---------------------------------------------------------------------------------------------
// Rotations written with limited precision (one rule for every format)
// ---------------------------------------------------------------------------------------------

/// `x` with 6 significant digits, as C's `%g` writes it (plain notation from 1e-4 to 1e6).
fn g6(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let e = x.abs().log10().floor() as i32;
    if !(-4..6).contains(&e) {
        return format!("{x:.5e}");
    }
    let s = format!("{:.*}", (5 - e).max(0) as usize, x);
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

/// The orthonormality defect, computed here independently of the library: the larger of
/// max-abs(MᵀM − I) and |det M − 1|.
fn defect(m: &nalgebra::Matrix3<f64>) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| m[(k, i)] * m[(k, j)]).sum();
            worst = worst.max((dot - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    worst.max((m.determinant() - 1.0).abs())
}

fn parse_matrix(rows: &[[String; 3]; 3]) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::from_fn(|i, j| rows[i][j].parse().unwrap())
}

/// Poses of four cameras around the origin, with translations of a few units.
fn exact_poses() -> Vec<Pose> {
    [[3.1, -1.7, 2.3], [-2.9, 2.2, 1.4], [0.7, 3.6, -2.1], [-1.3, -3.3, -0.8]]
        .iter()
        .map(|&c| Pose::look_at(c, [0.11, -0.07, 0.05], [0.0, 0.0, 1.0]))
        .collect()
}

fn assert_rotation_close(a: &nalgebra::Matrix3<f64>, b: &nalgebra::Matrix3<f64>, tol: f64, what: &str) {
    let d = (a - b).abs().max();
    assert!(d <= tol, "{what}: rotation differs by {d:e} (> {tol:e})");
}

/// The 6-digit Bundler rotation rows (diag(1, −1, −1)·R) of a pose.
fn bundler_rows(p: &Pose) -> [[String; 3]; 3] {
    let s = [1.0, -1.0, -1.0];
    std::array::from_fn(|i| std::array::from_fn(|j| g6(s[i] * p.rotation[(i, j)])))
}

fn bundler_camera_text(rows: &[[String; 3]; 3], p: &Pose) -> String {
    let t = [p.translation.x, -p.translation.y, -p.translation.z];
    let mut s = "812.5 0 0\n".to_string();
    for r in rows {
        s += &format!("{} {} {}\n", r[0], r[1], r[2]);
    }
    s + &format!("{} {} {}\n", g6(t[0]), g6(t[1]), g6(t[2]))
}

#[test]
fn bundler_six_digit_rotations_load_with_one_warning() {
    let poses = exact_poses();
    let rows: Vec<_> = poses.iter().map(bundler_rows).collect();
    let defects: Vec<f64> = rows.iter().map(parse_matrix).map(|m| defect(&m)).collect();
    let (worst_i, worst) = defects.iter().copied().enumerate().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    // The premise: 6 digits put these rotations outside the old 1e-6 check.
    assert!(worst > 1e-6 && worst < 1e-4, "defects {defects:?}");

    let dir = tempfile::tempdir().unwrap();
    let (o, l) = (dir.path().join("bundle.out"), dir.path().join("list.txt"));
    let mut text = format!("# Bundle file v0.3\n{} 0\n", poses.len());
    for (r, p) in rows.iter().zip(&poses) {
        text += &bundler_camera_text(r, p);
    }
    std::fs::write(&o, text).unwrap();
    std::fs::write(&l, "a.png\nb.png\nc.png\nd.png\n").unwrap();
    let (set, warnings) = read_bundler(&o, &l, Some(&[(640, 480); 4])).unwrap();
    assert_eq!(set.cameras.len(), 4);
    for (i, (c, p)) in set.cameras.iter().zip(&poses).enumerate() {
        let got = &c.camera_from_world;
        assert_rotation_close(&got.rotation, &p.rotation, 1e-5, &format!("camera {i}"));
        assert!(defect(&got.rotation) < 1e-14, "camera {i}: the rotation read is a rotation");
        assert!((got.translation - p.translation).abs().max() < 1e-5, "camera {i}: translation");
    }
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    // Lines: header, counts, then 5 lines per camera; the rotation is lines 2-4 of its block.
    let first = 4 + 5 * worst_i;
    assert_contains(
        &warnings[0],
        &[
            "bundle.out",
            "nearest rotation",
            &format!("{worst:.1e}"),
            &format!("camera {worst_i} ("),
            &format!("lines {first}-{}", first + 2),
        ],
    );
}

#[test]
fn bundler_rotation_off_by_5e_2_is_refused_with_the_figure() {
    let poses = exact_poses();
    let mut bad = bundler_rows(&poses[1]);
    let v: f64 = bad[1][2].parse().unwrap();
    bad[1][2] = g6(v + 5e-2);
    let figure = format!("{:.1e}", defect(&parse_matrix(&bad)));
    let text = format!(
        "# Bundle file v0.3\n2 0\n{}{}",
        bundler_camera_text(&bundler_rows(&poses[0]), &poses[0]),
        bundler_camera_text(&bad, &poses[1])
    );
    let (e, s) = bundler_error(&text, "a.png\nb.png\n");
    assert!(matches!(e, Error::Parse { .. }), "{e:?}");
    assert_contains(&s, &["bundle.out", "lines 9-11", "camera 1 (b.png)", "orthonormal", &figure, "1e-2"]);
}

/// A MeshLab project with one raster per pose, its numbers written with 6 significant digits
/// (as MeshLab's `QString::number` writes them).
fn mlp_six_digits(poses: &[Pose], edit: impl Fn(usize, &mut [String; 16])) -> String {
    let mut s = "<!DOCTYPE MeshLabDocument>\n<MeshLabProject>\n <MeshGroup/>\n <RasterGroup>\n".to_string();
    for (i, p) in poses.iter().enumerate() {
        let c = p.centre();
        let sign = [1.0, -1.0, -1.0];
        let mut rot: [String; 16] = std::array::from_fn(|k| {
            let (r, col) = (k / 4, k % 4);
            if r < 3 && col < 3 { g6(sign[r] * p.rotation[(r, col)]) } else { (if k == 15 { "1" } else { "0" }).into() }
        });
        edit(i, &mut rot);
        s += &format!(
            "  <MLRaster label=\"r{i}.jpg\">\n   <VCGCamera TranslationVector=\"{} {} {} 1\" LensDistortion=\"0 0\" \
             ViewportPx=\"640 480\" PixelSizeMm=\"0.0369161 0.0369161\" CenterPx=\"320 240\" FocalMm=\"29.995\" \
             RotationMatrix=\"{} \" CameraType=\"0\"/>\n   <Plane semantic=\"1\" fileName=\"r{i}.jpg\"/>\n  </MLRaster>\n",
            g6(-c[0]),
            g6(-c[1]),
            g6(-c[2]),
            rot.join(" ")
        );
    }
    s + " </RasterGroup>\n</MeshLabProject>\n"
}

#[test]
fn mlp_six_digit_rotations_load_with_one_warning_and_large_errors_are_refused() {
    let poses = exact_poses();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("six.mlp");
    std::fs::write(&p, mlp_six_digits(&poses, |_, _| {})).unwrap();
    let defects: Vec<f64> = poses
        .iter()
        .map(|q| {
            let s = [1.0, -1.0, -1.0];
            defect(&nalgebra::Matrix3::from_fn(|i, j| g6(s[i] * q.rotation[(i, j)]).parse::<f64>().unwrap()))
        })
        .collect();
    let (worst_i, worst) = defects.iter().copied().enumerate().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    assert!(worst > 1e-6, "defects {defects:?}");
    let (project, warnings) = read_mlp(&p).unwrap();
    for (i, (r, q)) in project.rasters.iter().zip(&poses).enumerate() {
        assert_rotation_close(&r.camera.camera_from_world.rotation, &q.rotation, 1e-5, &format!("raster {i}"));
        let (a, b) = (r.camera.centre(), q.centre());
        assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-5), "raster {i}: centre {a:?} vs {b:?}");
        assert!((r.camera.intrinsics.fx - 29.995 / 0.0369161).abs() < 1e-9);
    }
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    // Each raster takes 4 lines after the 4 of the preamble; its VCGCamera is the second.
    assert_contains(
        &warnings[0],
        &[
            "six.mlp",
            "nearest rotation",
            &format!("{worst:.1e}"),
            &format!("raster {worst_i} ("),
            &format!("line {}", 6 + 4 * worst_i),
        ],
    );

    // One entry 5e-2 off: refused, naming the raster, its line and the figure.
    let text = mlp_six_digits(&poses, |i, rot| {
        if i == 2 {
            rot[5] = g6(rot[5].parse::<f64>().unwrap() + 5e-2);
        }
    });
    let mut bad = nalgebra::Matrix3::zeros();
    let s = [1.0, -1.0, -1.0];
    for i in 0..3 {
        for j in 0..3 {
            bad[(i, j)] = g6(s[i] * poses[2].rotation[(i, j)]).parse().unwrap();
        }
    }
    bad[(1, 1)] = g6(bad[(1, 1)] + 5e-2).parse().unwrap();
    let figure = format!("{:.1e}", defect(&bad));
    let e = mlp_error(&text);
    assert_contains(&e, &["bad.mlp", "line 14", "raster 2 (`r2.jpg`)", "RotationMatrix", &figure, "1e-2"]);
}

#[test]
fn colmap_quaternions_off_unit_length_are_normalised_with_a_warning() {
    let (w, x, y, z) = (0.8_f64, 0.36, -0.48, 0.0);
    // A quaternion of norm 1 + 3e-5 (a tool writing 5 digits), one of norm 1.05, and an exact one.
    let imgs = |n: f64| {
        format!("1 {} {} {} {} 0.5 -1 2 1 a.jpg\n\n2 {w} {x} {y} {z} 0 0 1 1 b.jpg\n\n", w * n, x * n, y * n, z * n)
    };
    for (n, figure) in [(1.0 + 3e-5, "3.0e-5"), (1.05, "5.0e-2")] {
        let dir = colmap_dir(&[("cameras.txt", CAMS), ("images.txt", imgs(n).as_bytes())]);
        let (set, warnings) = read_colmap(dir.path()).unwrap();
        assert_rotation_close(
            &set.cameras[0].camera_from_world.rotation,
            &set.cameras[1].camera_from_world.rotation,
            1e-12,
            "normalised quaternion",
        );
        let rot: Vec<_> = warnings.iter().filter(|w| w.contains("rotation")).collect();
        assert_eq!(rot.len(), 1, "{warnings:?}");
        assert_contains(rot[0], &["images.txt", "1 rotation(s)", figure, "image 1", "line 1"]);
    }
    // Exact quaternions: no warning.
    let dir = colmap_dir(&[("cameras.txt", CAMS), ("images.txt", imgs(1.0).as_bytes())]);
    let (_, warnings) = read_colmap(dir.path()).unwrap();
    assert!(warnings.iter().all(|w| !w.contains("rotation")), "{warnings:?}");
}
