//! Criterion benchmarks of the local error correction (issue 5).
//!
//! - `matching/*`: the block-matching kernel (`correction::matching`) on 8-bit stored images
//!   (as from a JPEG): `load_reference` (the block in YCbCr), `load_window` (the search window
//!   resampled along a slightly sheared local map, as the consensus does), `search` (the cost
//!   at every offset) and the three together, for the consensus's block 11 and 15 at radius 3
//!   and the paper's block 11 at radius 12.
//! - `correction/*`: the whole projection on a small Voronoi-textured vase (`synthetic::textured`,
//!   256 × 192 grid, 12 photos of 640 × 480, disturbed cameras) with the correction off, in
//!   consensus mode and in the paper's mode.
//!
//! The FZ36147-scale run (1.93M points, 35 × 21 MP JPEGs) is `tests/projection_scale.rs`
//! (`generate_textured`, `colorize_corrected`).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use photofuse::correction::image_store::StoredImage;
use photofuse::correction::matching::{BlockSpec, MatchScratch};
use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::fusion::project_colors;
use photofuse::projection::{Photo, PhotoImage, ProjectionParams};
use photofuse::synthetic::textured::{CameraErrors, TexturedSceneSpec, disturb_cameras, textured_scene};

/// A textured 8-bit image (sums of sinusoids), shifted by `shift` pixels.
fn texture(w: u32, h: u32, shift: [f64; 2]) -> StoredImage {
    let mut img = PhotoImage::new(w, h);
    for r in 0..h {
        for c in 0..w {
            let (x, y) = (c as f64 + 0.5 - shift[0], r as f64 + 0.5 - shift[1]);
            let v = |a: f64, b: f64, p: f64| {
                let v = 0.5 + 0.2 * (a * x + b * y + p).sin() + 0.15 * (b * x - a * y).cos();
                ((v * 255.0).round() / 255.0) as f32
            };
            img.set(c, r, [v(0.31, 0.17, 0.0), v(0.23, -0.29, 1.0), v(-0.13, 0.37, 2.0)]);
        }
    }
    let stored = StoredImage::from_image(&img);
    assert!(stored.is_8bit());
    stored
}

/// A mild shear and scale, as between two neighbouring photos of a curved surface.
const AXES: [[f64; 2]; 2] = [[1.03, 0.04], [-0.02, 0.98]];

fn bench_matching(c: &mut Criterion) {
    let a = texture(256, 256, [0.0, 0.0]);
    let b = texture(256, 256, [1.7, -2.2]);
    let centre = [128.0, 128.0];
    let mut group = c.benchmark_group("matching");
    group.sample_size(10);
    for (block, radius, paper) in [(11usize, 3usize, false), (15, 3, false), (11, 12, true)] {
        let spec = BlockSpec { half_block: block / 2, radius };
        let name = format!("block{block}_radius{radius}");
        // Consensus: sub-pixel, no ties; the paper: integer offsets, ties by centre colour.
        let (subpixel, ties) = if paper { (false, true) } else { (true, false) };
        let mut s = MatchScratch::new(spec);
        group.bench_function(format!("{name}/load_reference"), |bch| {
            bch.iter(|| s.load_reference(black_box(&a), black_box(centre)).unwrap())
        });
        group.bench_function(format!("{name}/load_window"), |bch| {
            bch.iter(|| assert!(s.load_window(black_box(&b), black_box(centre), AXES)))
        });
        s.load_reference(&a, centre).unwrap();
        assert!(s.load_window(&b, centre, AXES));
        group.bench_function(format!("{name}/search"), |bch| bch.iter(|| s.search(black_box(subpixel), ties)));
        group.bench_function(format!("{name}/all"), |bch| {
            bch.iter(|| {
                s.load_reference(black_box(&a), centre).unwrap();
                assert!(s.load_window(black_box(&b), centre, AXES));
                s.search(subpixel, ties)
            })
        });
    }
    group.finish();
}

fn bench_correction(c: &mut Criterion) {
    let spec = TexturedSceneSpec {
        n_theta: 256,
        n_z: 192,
        photos: 12,
        width: 640,
        height: 480,
        supersample: 1,
        ..Default::default()
    };
    let scene = textured_scene(&spec);
    let truth: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let photos: Vec<Photo> = scene
        .photos
        .iter()
        .zip(disturb_cameras(&truth, &CameraErrors::default()))
        .map(|(p, camera)| Photo { camera, ..p.clone() })
        .collect();
    let mut group = c.benchmark_group("correction");
    group.sample_size(10);
    for mode in [CorrectionMode::Off, CorrectionMode::Consensus, CorrectionMode::Paper] {
        let params =
            ProjectionParams { correction: CorrectionParams { mode, ..Default::default() }, ..Default::default() };
        group.bench_function(format!("vase_49k_points_12_photos_640x480/{}", mode.name()), |b| {
            b.iter(|| {
                project_colors(black_box(&scene.points), &scene.normals, Some(&scene.faces), &photos, &params).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_matching, bench_correction);
criterion_main!(benches);
