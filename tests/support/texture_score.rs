//! The scorer of textured and per-vertex colour against the true albedo of a
//! `synthetic::textured` scene, shared by `tests/texture_cli.rs` and
//! `examples/texture_vs_meshlab.rs` so photofuse's and MeshLab's outputs are scored alike.
//!
//! PSNR at seeded, area-weighted points of the scored mesh's own faces: a texture is looked up
//! bilinearly by the point's interpolated UV, per-vertex colour is interpolated over the face (as a
//! viewer shows it); the truth is the albedo at the point's angle and height.

#![allow(dead_code)]

use photofuse::Colors;
use photofuse::io::ply::PlyData;
use photofuse::io::textured_mesh::{AtlasPixels, TexturedMesh};
use photofuse::synthetic::textured::VoronoiTexture;

/// Seeded barycentric points on `faces`, area-weighted: (face, barycentrics), `n` of them.
pub fn surface_samples(positions: &[[f64; 3]], faces: &[[u32; 3]], n: usize, seed: u64) -> Vec<(usize, [f64; 3])> {
    let area = |f: &[u32; 3]| {
        let [a, b, c] = f.map(|v| positions[v as usize]);
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let w = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let x = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]];
        (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt() / 2.0
    };
    let mut cumulative = Vec::with_capacity(faces.len());
    let mut total = 0.0;
    for f in faces {
        total += area(f);
        cumulative.push(total);
    }
    let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut next = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            let t = next() * total;
            let f = cumulative.partition_point(|&c| c < t).min(faces.len() - 1);
            let (mut a, mut b) = (next(), next());
            if a + b > 1.0 {
                (a, b) = (1.0 - a, 1.0 - b);
            }
            (f, [1.0 - a - b, a, b])
        })
        .collect()
}

pub fn point_at(positions: &[[f64; 3]], face: [u32; 3], w: [f64; 3]) -> [f64; 3] {
    let mut p = [0.0; 3];
    for k in 0..3 {
        for d in 0..3 {
            p[d] += w[k] * positions[face[k] as usize][d];
        }
    }
    p
}

/// Bilinear lookup of atlas `a` at `uv` (v down, texel centres at +0.5), 0..1.
pub fn atlas_at(mesh: &TexturedMesh, a: usize, uv: [f64; 2]) -> [f64; 3] {
    let atlas = &mesh.atlases[a];
    let (w, h) = (atlas.width as i64, atlas.height as i64);
    let x = uv[0] * w as f64 - 0.5;
    let y = uv[1] * h as f64 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let get = |xi: i64, yi: i64| -> [f64; 3] {
        let i = (yi.clamp(0, h - 1) * w + xi.clamp(0, w - 1)) as usize * 3;
        match &atlas.pixels {
            AtlasPixels::Rgb8(p) => [0, 1, 2].map(|k| p[i + k] as f64 / 255.0),
            AtlasPixels::Rgb16(p) => [0, 1, 2].map(|k| p[i + k] as f64 / 65535.0),
        }
    };
    let (x0, y0) = (x0 as i64, y0 as i64);
    let (c00, c10, c01, c11) = (get(x0, y0), get(x0 + 1, y0), get(x0, y0 + 1), get(x0 + 1, y0 + 1));
    [0, 1, 2].map(|k| (c00[k] * (1.0 - fx) + c10[k] * fx) * (1.0 - fy) + (c01[k] * (1.0 - fx) + c11[k] * fx) * fy)
}

pub fn psnr(pairs: impl Iterator<Item = ([f64; 3], [f32; 3])>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for (c, t) in pairs {
        sum += (0..3).map(|k| (c[k] - t[k] as f64).powi(2)).sum::<f64>();
        n += 3;
    }
    10.0 * (n as f64 / sum).log10()
}

/// PSNR of a texture at `n` seeded points of its mesh.
pub fn texture_psnr(truth: &VoronoiTexture, mesh: &TexturedMesh, n: usize) -> f64 {
    let samples = surface_samples(&mesh.positions, &mesh.faces, n, 7);
    psnr(samples.into_iter().map(|(f, w)| {
        let uv = mesh.face_uvs[f];
        let at = [0, 1].map(|d| (0..3).map(|k| w[k] * uv[k][d] as f64).sum::<f64>());
        let p = point_at(&mesh.positions, mesh.faces[f], w);
        (atlas_at(mesh, mesh.face_atlas[f] as usize, at), truth.albedo(p))
    }))
}

/// PSNR of per-vertex colours interpolated over the faces at `n` seeded points.
pub fn vertex_psnr(truth: &VoronoiTexture, ply: &PlyData, n: usize) -> f64 {
    let Some(Colors::Rgb8(colors)) = &ply.cloud.colors else { panic!("no 8-bit colours") };
    let points = &ply.cloud.points;
    let samples = surface_samples(points, &ply.faces, n, 7);
    psnr(samples.into_iter().map(|(f, w)| {
        let face = ply.faces[f];
        let c = [0, 1, 2].map(|d| (0..3).map(|k| w[k] * colors[face[k] as usize][d] as f64 / 255.0).sum::<f64>());
        (c, truth.albedo(point_at(points, face, w)))
    }))
}
