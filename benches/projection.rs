//! Criterion benchmark of colour projection on a small vase (200 × 200 grid, 40 000 vertices,
//! 8 photos of 640 × 480): the in-memory `project_colors` and the streaming
//! `project_colors_streaming` (photos built on demand), which run the same code. The issue-4
//! scale run (1.93M points, 35 × 21 MP JPEGs) is `tests/projection_scale.rs`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use photofuse::camera::{Camera, Distortion, Intrinsics, Pose};
use photofuse::fusion::{project_colors, project_colors_streaming};
use photofuse::projection::mesh::vertex_normals;
use photofuse::projection::{Photo, PhotoImage, ProjectionParams};

const GRID: usize = 200;
const N_PHOTOS: usize = 8;
const W: u32 = 640;
const H: u32 = 480;

fn radius(z: f64) -> f64 {
    0.3 + 0.5 * (-((z - 0.6) / 0.45).powi(2)).exp() + 0.3 * (-((z - 2.0) / 0.25).powi(2)).exp()
}

type Scene = (Vec<[f64; 3]>, Vec<[u32; 3]>, Vec<[f32; 3]>);

fn vase() -> Scene {
    let mut points = Vec::with_capacity(GRID * GRID);
    for j in 0..GRID {
        let z = 2.0 * j as f64 / (GRID - 1) as f64;
        for i in 0..GRID {
            let t = std::f64::consts::TAU * (i as f64 + 0.5) / GRID as f64;
            points.push([radius(z) * t.cos(), radius(z) * t.sin(), z]);
        }
    }
    let id = |i: usize, j: usize| (j * GRID + i % GRID) as u32;
    let mut faces = Vec::new();
    for j in 0..GRID - 1 {
        for i in 0..GRID {
            faces.push([id(i, j), id(i + 1, j), id(i, j + 1)]);
            faces.push([id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let normals = vertex_normals(&points, &faces);
    (points, faces, normals)
}

fn photo(k: usize) -> Photo {
    let a = std::f64::consts::TAU * k as f64 / N_PHOTOS as f64;
    let cam = Camera::new(
        format!("p{k}"),
        W,
        H,
        Intrinsics::centred(400.0, W, H),
        Distortion::None,
        Pose::look_at([5.0 * a.cos(), 5.0 * a.sin(), 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]),
    )
    .unwrap();
    let mut img = PhotoImage::new(W, H);
    for row in 0..H {
        for col in 0..W {
            img.set(col, row, [col as f32 / W as f32, row as f32 / H as f32, (k as f32 / N_PHOTOS as f32)]);
        }
    }
    Photo::new(cam, img).unwrap()
}

fn bench_projection(c: &mut Criterion) {
    let (points, faces, normals) = vase();
    let photos: Vec<Photo> = (0..N_PHOTOS).map(photo).collect();
    let params = ProjectionParams::default();
    let mut group = c.benchmark_group("projection");
    group.sample_size(10);
    group.bench_function("in_memory_40k_points_8_photos", |b| {
        b.iter(|| project_colors(black_box(&points), &normals, Some(&faces), &photos, &params).unwrap())
    });
    group.bench_function("streaming_40k_points_8_photos", |b| {
        let load = |i: usize| Ok(photo(i));
        b.iter(|| {
            project_colors_streaming(black_box(&points), &normals, Some(&faces), N_PHOTOS, &load, &params).unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, bench_projection);
criterion_main!(benches);
