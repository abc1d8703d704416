//! Replays the fuzz corpora on stable, without fuzzing: every file in `fuzz/corpus/<target>/` and
//! `fuzz/regressions/<target>/` through the same function the libFuzzer binary runs
//! (`fuzz/targets.rs`). Errors are fine; a panic or an input taking seconds fails the test,
//! naming the file. `docs/fuzzing.md` says how the corpora were grown.
//!
//! `write_seeds` (ignored: it rewrites the committed seeds) makes the seed files from what the
//! library's writers and the real-world tests write:
//! `cargo test --release --test fuzz_corpus_replay -- --ignored write_seeds`.

mod common;
#[path = "../fuzz/targets.rs"]
mod targets;

use std::path::{Path, PathBuf};

use photofuse::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose, SfmPoints};
use photofuse::io::colmap::{ColmapFormat, write_colmap};
use photofuse::io::mlp::{MlpProject, write_mlp};
use photofuse::io::ply::{PlyData, ScalarField, write_ply_to};
use photofuse::io::transform_json::{TransformFile, transform_text};
use photofuse::synthetic::Rng;
use photofuse::{Colors, PointCloud, Similarity};

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz")
}

fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(entries) => entries.map(|e| e.unwrap().path()).filter(|p| p.is_file()).collect(),
        Err(_) => Vec::new(),
    };
    files.sort();
    files
}

#[test]
fn every_corpus_file_replays_without_a_panic() {
    let mut failures = Vec::new();
    let mut total = 0;
    for &(name, run) in targets::TARGETS {
        let corpus = files_in(&fuzz_dir().join("corpus").join(name));
        assert!(!corpus.is_empty(), "fuzz/corpus/{name}/ is empty: run write_seeds (see the module docs)");
        let regressions = files_in(&fuzz_dir().join("regressions").join(name));
        for file in corpus.iter().chain(&regressions) {
            let data = std::fs::read(file).unwrap();
            let outcome = std::panic::catch_unwind(|| run(&data));
            total += 1;
            let name = file.file_name().unwrap().to_string_lossy();
            match outcome {
                Err(_) => failures.push(format!("{}: panicked", file.display())),
                // The seeds are valid files (but those named bad), so that they reach the data paths.
                Ok(accepted) if name.starts_with("seed_") && accepted == name.starts_with("seed_bad_") => failures
                    .push(format!(
                        "{}: a seed the reader {}",
                        file.display(),
                        if accepted { "accepts" } else { "refuses" }
                    )),
                Ok(_) => {}
            }
        }
    }
    assert!(failures.is_empty(), "{} of {total} inputs failed:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn every_target_has_a_fuzz_binary_and_every_binary_a_target() {
    let manifest = std::fs::read_to_string(fuzz_dir().join("Cargo.toml")).unwrap();
    let binaries: Vec<&str> = manifest
        .lines()
        .filter_map(|l| l.strip_prefix("name = \""))
        .filter_map(|l| l.strip_suffix('"'))
        .filter(|n| *n != "photofuse-fuzz")
        .collect();
    let names: Vec<&str> = targets::TARGETS.iter().map(|t| t.0).collect();
    assert_eq!(binaries, names, "fuzz/Cargo.toml's [[bin]]s and targets::TARGETS differ");
    for name in names {
        let src = std::fs::read_to_string(fuzz_dir().join("fuzz_targets").join(format!("{name}.rs"))).unwrap();
        assert!(
            src.contains(&format!("targets::{name}(data)")),
            "fuzz_targets/{name}.rs does not call targets::{name}"
        );
    }
}

#[test]
fn split_and_join_are_inverse() {
    let files: [&[u8]; 3] = [b"cameras", b"", b"points and more"];
    assert_eq!(targets::split::<3>(&targets::join(&files)), files);
    // Short inputs give empty files, never a panic.
    let empty: &[u8] = &[];
    assert_eq!(targets::split::<3>(&[5]), [empty; 3]);
    assert_eq!(targets::split::<2>(&[9, 0, b'a']), [&b"a"[..], &[][..]]);
}

// ---------------------------------------------------------------------------------------------
// Seeds
// ---------------------------------------------------------------------------------------------

fn write_seed(target: &str, name: &str, bytes: &[u8]) {
    let dir = fuzz_dir().join("corpus").join(target);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(format!("seed_{name}")), bytes).unwrap();
}

fn camera_set(n_cameras: usize, n_points: usize, bundler: bool) -> CameraSet {
    let mut rng = Rng::new(12);
    let cameras: Vec<Camera> = (0..n_cameras)
        .map(|i| {
            let (w, h) = (64, 48);
            let centre: [f64; 3] = (rng.direction() * 4.0).into();
            let pose = Pose::look_at(centre, [0.0; 3], [0.0, 0.0, 1.0]);
            let (k, d) = match (bundler, i % 3) {
                (true, _) => (Intrinsics::centred(70.0, w, h), Distortion::Bundler { k1: 0.01, k2: -0.001 }),
                (false, 0) => (Intrinsics { fx: 70.0, fy: 71.0, cx: 31.0, cy: 25.0 }, Distortion::None),
                (false, 1) => (Intrinsics::centred(70.0, w, h), Distortion::SimpleRadial { k: 0.02 }),
                (false, _) => (
                    Intrinsics { fx: 70.0, fy: 70.5, cx: 32.5, cy: 23.0 },
                    Distortion::OpenCv { k1: 0.01, k2: 0.001, p1: 1e-4, p2: -1e-4 },
                ),
            };
            Camera::new(format!("img_{i}.png"), w, h, k, d, pose).unwrap()
        })
        .collect();
    let mut points = Vec::new();
    let mut tracks = Vec::new();
    for _ in 0..n_points {
        let x = [rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), rng.range(-0.5, 0.5)];
        let track =
            cameras.iter().enumerate().filter_map(|(c, cam)| cam.project(x).map(|p| (c as u32, p))).collect::<Vec<_>>();
        points.push(x);
        tracks.push(track);
    }
    let colors = Some(Colors::Rgb8((0..n_points).map(|j| [j as u8 * 40, 200, 7]).collect()));
    let cloud = PointCloud { points, normals: None, colors };
    CameraSet { cameras, points: Some(SfmPoints { cloud, tracks }) }
}

fn ply_seeds() {
    let points = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.5], [0.0, 1.0, -0.25]];
    let cloud = PointCloud {
        normals: Some(vec![[0.0, 0.0, 1.0]; 4]),
        colors: Some(Colors::Rgb8(vec![[255, 0, 0], [0, 255, 0], [0, 0, 255], [9, 9, 9]])),
        points,
    };
    let data = PlyData {
        cloud,
        alpha: Some(vec![255, 128, 0, 7]),
        faces: vec![[0, 1, 2], [0, 2, 3]],
        scalars: vec![ScalarField { name: "scalar_quality".into(), values: vec![0.5, 1.0, 1.5, 2.0] }],
    };
    let mut bin = Vec::new();
    write_ply_to(&mut bin, &data).unwrap();
    write_seed("ply", "binary_le_mesh.ply", &bin);
    write_seed(
        "ply",
        "ascii_faces_crlf.ply",
        b"ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nelement vertex 4\r\nproperty float x\r\n\
          property float y\r\nproperty float z\r\nproperty uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\n\
          element face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n0 0 0 255 0 0\r\n1 0 0 0 255 0\r\n\
          1 1 0 0 0 255\r\n0 1 0 1 2 3\r\n4 0 1 2 3\r\n",
    );
    let mut be = b"ply\nformat binary_big_endian 1.0\nobj_info is_cyberware_data 1\nelement vertex 2\n\
                   property double x\nproperty double y\nproperty double z\nproperty float nx\nproperty float ny\n\
                   property float nz\nelement range_grid 2\nproperty list uchar int vertex_indices\n\
                   element face 1\nproperty list uint8 uint32 vertex_index\nproperty int flags\nend_header\n"
        .to_vec();
    for v in [[0.5f64, -1.0, 2.0], [3.0, 4.0, 5.0]] {
        v.iter().for_each(|x| be.extend(x.to_be_bytes()));
        [0.0f32, 1.0, 0.0].iter().for_each(|x| be.extend(x.to_be_bytes()));
    }
    be.extend([1, 0, 0, 0, 0, 0]);
    be.extend([3, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 7]);
    write_seed("ply", "binary_be_range_grid.ply", &be);
    let comma = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
                  end_header\n0,5 1 2\n";
    write_seed("ply", "bad_decimal_comma.ply", comma);
    // Structured inputs (see `targets::structured_ply`) that make valid files: 4 float vertices
    // in binary little-endian; 2 double vertices in ascii with obj_info; 3 vertices and one
    // `list uchar int vertex_indices` face in big-endian.
    let mut le = vec![1, 1, 0, 4, 0, 6, 6, 6];
    (0..12).for_each(|i| le.extend((i as f32 * 0.25).to_le_bytes()));
    write_seed("ply_structured", "float_le", &le);
    write_seed(
        "ply_structured",
        "double_ascii",
        &[0, 0, 0, 2, 0, 7, 7, 7, 0x14, 0x25, 0x36, 0x00, 0x47, 0x58, 0x69, 0x00],
    );
    let mut be = vec![2, 1, 1, 3, 0, 6, 6, 6, 1, 1, 1, 4, 1, 1, 0];
    (0..9).for_each(|i| be.extend((i as f32).to_be_bytes()));
    be.push(3);
    [0i32, 1, 2].iter().for_each(|v| be.extend(v.to_be_bytes()));
    write_seed("ply_structured", "face_be", &be);
}

fn camera_seeds() {
    let tmp = tempfile::tempdir().unwrap();
    let set = camera_set(3, 6, true);
    let (out, list) = (tmp.path().join("bundle.out"), tmp.path().join("list.txt"));
    photofuse::io::bundler::write_bundler(&out, &list, &set).unwrap();
    let (out, list) = (std::fs::read(out).unwrap(), std::fs::read(list).unwrap());
    write_seed("bundler", "three_cameras", &targets::join(&[&out, &list]));
    let unregistered = b"# Bundle file v0.3\n2 1\n100 0 0\n1 0 0\n0 1 0\n0 0 1\n0 0 0\n0 0 0\n0 0 0\n0 0 0\n0 0 0\n\
                         0 0 0\n0.5 0.25 -2\n10 20 30\n2 0 7 25 12.5 1 3 0 0\n";
    write_seed("bundler", "unregistered", &targets::join(&[unregistered, b"a.jpg\nb.jpg 0 100\n"]));

    let set = camera_set(4, 8, false);
    for (format, target, ext) in
        [(ColmapFormat::Text, "colmap_text", "txt"), (ColmapFormat::Binary, "colmap_bin", "bin")]
    {
        let dir = tmp.path().join(target);
        write_colmap(&dir, &set, format).unwrap();
        let read = |name: &str| std::fs::read(dir.join(format!("{name}.{ext}"))).unwrap();
        let (c, i, p) = (read("cameras"), read("images"), read("points3D"));
        write_seed(target, "four_cameras", &targets::join(&[&c, &i, &p]));
        write_seed(target, "no_points", &targets::join(&[&c, &i, &[]]));
    }
    let gappy_cams = b"# Camera list\n3 PINHOLE 64 48 70 71 32 24\n7 SIMPLE_RADIAL 64 48 70 32 24 0.01\n";
    let gappy_imgs = b"# Image list\n5 1 0 0 0 0 0 4 3 a.png
10 25 10 30.5 3 -1
9 0.7071067811865476 0.7071067811865476 0 0 1 2 3 7 b.png\n\n";
    let gappy_pts = b"# 3D point list\n10 0.1 0.2 0.3 255 0 0 0.5 5 0\n";
    write_seed("colmap_text", "gappy_ids", &targets::join(&[gappy_cams, gappy_imgs, gappy_pts]));

    let mlp_path = tmp.path().join("p.mlp");
    let mlp_set = CameraSet { cameras: camera_set(2, 0, false).cameras.into_iter().take(1).collect(), points: None };
    write_mlp(&mlp_path, &MlpProject::from_cameras(&mlp_set)).unwrap();
    write_seed("mlp", "one_raster.mlp", &std::fs::read(&mlp_path).unwrap());
    write_seed("mlp", "meshlab_2023_12.mlp", common::MLP_2023_12.as_bytes());
    // BinaryData="1": base64 of little-endian floats (ViewportPx of ints).
    let b64 = |floats: &[f32]| base64_encode(&floats.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>());
    let vp = base64_encode(&[64i32, 48].iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>());
    let ident = [1.0f32, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let binary = format!(
        "<!DOCTYPE MeshLabDocument>\n<MeshLabProject>\n <MeshGroup>\n  <MLMesh label=\"m\" filename=\"m.ply\">\n   \
         <MLMatrix44>{}</MLMatrix44>\n  </MLMesh>\n </MeshGroup>\n <RasterGroup>\n  <MLRaster label=\"a\">\n   \
         <VCGCamera TranslationVector=\"{}\" RotationMatrix=\"{}\" CameraType=\"0\" BinaryData=\"1\" FocalMm=\"{}\" \
         LensDistortion=\"{}\" PixelSizeMm=\"{}\" ViewportPx=\"{vp}\" CenterPx=\"{}\"/>\n   \
         <Plane semantic=\"1\" fileName=\"a.png\"/>\n  </MLRaster>\n </RasterGroup>\n</MeshLabProject>\n",
        b64(&ident),
        b64(&[1.0, 2.0, 3.0]),
        b64(&ident),
        b64(&[35.0]),
        b64(&[0.0, 0.0]),
        b64(&[0.01, 0.01]),
        b64(&[32.0, 24.0]),
    );
    write_seed("mlp", "binary_data.mlb", binary.as_bytes());
}

fn base64_encode(bytes: &[u8]) -> String {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

fn other_seeds() {
    let r = Rng::new(3).rotation();
    let t = Similarity::from_parts_row_major(
        1.5,
        &[[r[(0, 0)], r[(0, 1)], r[(0, 2)]], [r[(1, 0)], r[(1, 1)], r[(1, 2)]], [r[(2, 0)], r[(2, 1)], r[(2, 2)]]],
        &[0.1, -2.0, 30.0],
    )
    .unwrap();
    let file = TransformFile { rmse: Some(0.01), fitness: Some(0.9), ..TransformFile::from_similarity(&t) };
    write_seed("transform_json", "with_figures.json", transform_text(&file).unwrap().as_bytes());
    write_seed(
        "transform_json",
        "identity.json",
        br#"{"scale": 1, "rotation": [[1,0,0],[0,1,0],[0,0,1]], "translation": [0,0,0]}"#,
    );

    let boxes: Vec<String> = (0..24).map(|i| format!("[{}, {}, 3, 3]", (i % 6) * 5 + 1, (i / 6) * 5 + 1)).collect();
    write_seed("chart_layout", "boxes.json", format!("{{\"patches\": [{}]}}", boxes.join(", ")).as_bytes());
    let centres: Vec<String> = (0..24).map(|i| format!("[{}.5, {}.5]", (i % 6) * 5 + 2, (i / 6) * 5 + 2)).collect();
    let lab: Vec<String> = (0..24).map(|i| format!("[{}, 1.5, -2]", 20 + i * 3)).collect();
    write_seed(
        "chart_layout",
        "discs_with_reference.json",
        format!(
            "{{\"centres\": [{}], \"radius\": 1.5, \"reference_lab_d50\": [{}]}}",
            centres.join(", "),
            lab.join(", ")
        )
        .as_bytes(),
    );

    use image::{DynamicImage, ImageBuffer, ImageFormat, Luma, Rgb, Rgba};
    let rgb8 = DynamicImage::ImageRgb8(ImageBuffer::from_fn(8, 6, |x, y| Rgb([(x * 30) as u8, (y * 40) as u8, 99])));
    let rgba16 = DynamicImage::ImageRgba16(ImageBuffer::from_fn(5, 4, |x, y| {
        Rgba([x as u16 * 9000, y as u16 * 9000, 7, 60000])
    }));
    let gray = DynamicImage::ImageLuma8(ImageBuffer::from_fn(6, 6, |x, _| Luma([if x < 3 { 0 } else { 255 }])));
    let encode = |img: &DynamicImage, format: ImageFormat| {
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, format).unwrap();
        out.into_inner()
    };
    write_seed("photo", "rgb8.png", &encode(&rgb8, ImageFormat::Png));
    write_seed("photo", "rgba16.png", &encode(&rgba16, ImageFormat::Png));
    write_seed("photo", "mask.png", &encode(&gray, ImageFormat::Png));
    write_seed("photo", "rgb8.jpg", &encode(&rgb8, ImageFormat::Jpeg));
    write_seed("photo", "rgb8.tif", &encode(&rgb8, ImageFormat::Tiff));
    write_seed("photo", "rgba16.tif", &encode(&rgba16, ImageFormat::Tiff));
}

#[test]
#[ignore = "rewrites the committed seed files in fuzz/corpus/; run by hand when a writer changes"]
fn write_seeds() {
    ply_seeds();
    camera_seeds();
    other_seeds();
}
