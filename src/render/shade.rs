//! The colour of each pixel from the face or point it shows ([`super::raster::Coverage`]), and
//! the box filter that turns supersamples into pixels.
//!
//! A mesh pixel's barycentric weights are those of its centre in the projected triangle,
//! corrected for perspective (each divided by its vertex's depth, then normalised): exact for a
//! pinhole camera, and what the straight image edges of a distorted one give. With them,
//! [`Shading::Colour`](super::Shading::Colour) interpolates the vertex colours and [`Shading::Geometry`](super::Shading::Geometry) the vertex
//! normals and the surface point, lit by a headlight: grey = [`ALBEDO`] · ([`AMBIENT`] + (1 −
//! [`AMBIENT`]) · |n̂ · v̂|), v̂ the direction from the point to the camera centre.

use image::RgbaImage;
use rayon::prelude::*;

use super::raster::{Coverage, NONE};
use super::{Model, Rendering};
use crate::camera::Camera;
use crate::projection::DepthBuffer;
use crate::projection::visibility::edge;

/// The bare geometry's grey at full light.
pub const ALBEDO: f32 = 0.9;

/// The share of light that reaches a surface seen edge-on.
pub const AMBIENT: f32 = 0.12;

/// Each sample (pixel of `camera`) as linear RGBA, 0..1: where the model covers it, alpha 1 and
/// the colour interpolated from `colours` (one per point; [`Shading::Colour`](super::Shading::Colour)) or, with `None`,
/// the shaded geometry ([`Shading::Geometry`](super::Shading::Geometry)); `background` (RGBA) elsewhere.
pub fn shade(
    model: &Model,
    colours: Option<&[[f32; 3]]>,
    camera: &Camera,
    cover: &Coverage,
    background: [u8; 4],
) -> Vec<[f32; 4]> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let bg = background.map(|v| v as f32 / 255.0);
    let centre = camera.centre();
    let mut out = vec![bg; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(row, line)| {
        for (col, px) in line.iter_mut().enumerate() {
            let prim = cover.primitive[row * w + col];
            if prim == NONE {
                continue;
            }
            let rgb = if model.faces().is_empty() {
                point_colour(model, colours, prim as usize, centre)
            } else {
                let p = [col as f64 + 0.5, row as f64 + 0.5, 0.0];
                face_colour(model, colours, cover, prim as usize, p, centre)
            };
            *px = [rgb[0], rgb[1], rgb[2], 1.0];
        }
    });
    out
}

/// The perspective-correct barycentric weights of the image point `p` in face `face`.
pub fn barycentric(model: &Model, cover: &Coverage, face: usize, p: [f64; 3]) -> [f64; 3] {
    let f = model.faces()[face];
    // A face is drawn only when all three vertices are in front of the camera.
    let [a, b, c] = f.map(|v| cover.projected[v as usize].unwrap_or([0.0, 0.0, 1.0]));
    let area = edge(a, b, c);
    let wa = (edge(b, c, p) / area).max(0.0);
    let wb = (edge(c, a, p) / area).max(0.0);
    let wc = (1.0 - wa - wb).max(0.0);
    let l = [wa / a[2], wb / b[2], wc / c[2]];
    let sum = l[0] + l[1] + l[2];
    if !(sum > 0.0) {
        return [1.0 / 3.0; 3];
    }
    l.map(|v| v / sum)
}

fn face_colour(
    model: &Model,
    colours: Option<&[[f32; 3]]>,
    cover: &Coverage,
    face: usize,
    p: [f64; 3],
    centre: [f64; 3],
) -> [f32; 3] {
    let f = model.faces()[face];
    let l = barycentric(model, cover, face, p);
    match colours {
        Some(colors) => {
            let mut rgb = [0.0f32; 3];
            for k in 0..3 {
                let c = colors[f[k] as usize];
                for ch in 0..3 {
                    rgb[ch] += l[k] as f32 * c[ch];
                }
            }
            rgb
        }
        None => {
            let (points, normals) = (model.points(), model.normals());
            let mut n = [0.0f64; 3];
            let mut x = [0.0f64; 3];
            for k in 0..3 {
                let (nv, pv) = (normals[f[k] as usize], points[f[k] as usize]);
                for a in 0..3 {
                    n[a] += l[k] * nv[a] as f64;
                    x[a] += l[k] * pv[a];
                }
            }
            if norm(n) < 1e-6 {
                // Vertex normals that cancel: the face's own.
                let [p0, p1, p2] = f.map(|v| points[v as usize]);
                let (e1, e2) = (sub(p1, p0), sub(p2, p0));
                n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
            }
            [lambert(n, sub(centre, x)); 3]
        }
    }
}

fn point_colour(model: &Model, colours: Option<&[[f32; 3]]>, point: usize, centre: [f64; 3]) -> [f32; 3] {
    match colours {
        Some(c) => c[point],
        None => {
            let n = model.normals()[point].map(|v| v as f64);
            [lambert(n, sub(centre, model.points()[point])); 3]
        }
    }
}

/// The headlight's grey for normal `n` and direction to the camera `v` (neither need be unit; a
/// zero normal is lit as if it faced the camera).
fn lambert(n: [f64; 3], v: [f64; 3]) -> f32 {
    let (ln, lv) = (norm(n), norm(v));
    let cos =
        if ln > 0.0 && lv > 0.0 { ((n[0] * v[0] + n[1] * v[1] + n[2] * v[2]) / (ln * lv)).abs().min(1.0) } else { 1.0 };
    ALBEDO * (AMBIENT + (1.0 - AMBIENT) * cos as f32)
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Averages `s` × `s` blocks of samples (`width · s` × `height · s`, linear RGBA) into pixels:
/// the colour weighted by coverage (so a transparent background does not darken edges), the
/// alpha the mean; the depth the nearest of each block.
pub fn downsample(samples: &[[f32; 4]], depth: &DepthBuffer, width: u32, height: u32, s: u32) -> Rendering {
    let (w, s_us) = (width as usize, s as usize);
    let sw = w * s_us;
    let mut image = RgbaImage::new(width, height);
    let mut out_depth = DepthBuffer::new(width, height);
    image.as_mut().par_chunks_mut(w * 4).zip(out_depth.depth.par_chunks_mut(w)).enumerate().for_each(
        |(row, (line, dline))| {
            for col in 0..w {
                let (mut acc, mut plain, mut alpha, mut z) = ([0.0f64; 3], [0.0f64; 3], 0.0f64, f32::INFINITY);
                for dy in 0..s_us {
                    let base = (row * s_us + dy) * sw + col * s_us;
                    for dx in 0..s_us {
                        let v = samples[base + dx];
                        for ch in 0..3 {
                            acc[ch] += (v[ch] * v[3]) as f64;
                            plain[ch] += v[ch] as f64;
                        }
                        alpha += v[3] as f64;
                        z = z.min(depth.depth[base + dx]);
                    }
                }
                let n = (s_us * s_us) as f64;
                // All transparent: the background's RGB, unweighted.
                let rgb = if alpha > 0.0 { acc.map(|c| c / alpha) } else { plain.map(|c| c / n) };
                let px = &mut line[col * 4..col * 4 + 4];
                for ch in 0..3 {
                    px[ch] = to_byte(rgb[ch]);
                }
                px[3] = to_byte(alpha / n);
                dline[col] = z;
            }
        },
    );
    Rendering { image, depth: out_depth }
}

fn to_byte(v: f64) -> u8 {
    (v * 255.0).round().clamp(0.0, 255.0) as u8
}
