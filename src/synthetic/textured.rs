//! A textured heritage-like object photographed by known cameras, for colour projection and
//! correction tests, benchmarks and the demo.
//!
//! The object is a vase (a solid of revolution with a wide body, a narrow neck and a flared
//! lip, so it hides parts of itself). Its albedo is a Voronoi mosaic of random colours over
//! (arc length, height): sharp edges in every direction, corners for feature matching, and an
//! analytic distance to the nearest edge. Photos are rendered by rasterising the mesh at
//! `supersample`× resolution, colouring each sub-pixel's surface point by the albedo function
//! and box-filtering, then applying a per-photo exposure gain and Gaussian noise. Background
//! pixels are a plain grey and the mask (white = object) marks pixels the object covers.

use nalgebra::{Rotation3, Vector3};

use super::Rng;
use crate::camera::{Camera, Distortion, Intrinsics, Pose};
use crate::projection::mesh::vertex_normals;
use crate::projection::visibility::DepthBuffer;
use crate::projection::{Photo, PhotoImage};

/// What to generate.
#[derive(Debug, Clone, PartialEq)]
pub struct TexturedSceneSpec {
    pub seed: u64,
    /// Mesh grid: vertices around and along the vase.
    pub n_theta: usize,
    pub n_z: usize,
    /// Photos on two rings (alternating elevations) around the vase.
    pub photos: usize,
    pub width: u32,
    pub height: u32,
    /// Sub-pixels per pixel side when rendering.
    pub supersample: u32,
    /// Mean Voronoi cell size, in world units (the vase is 2 units tall, 1.6 wide).
    pub cell_size: f64,
    /// Exposure gains drawn uniformly in [1 − spread, 1 + spread].
    pub gain_spread: f64,
    /// Gaussian pixel noise σ (code values 0..1).
    pub noise: f64,
    /// A colour cast per photo: each channel's gain is further scaled by a factor drawn
    /// uniformly in [1 − cast, 1 + cast].
    pub cast_spread: f64,
    /// Radial bulges of relief (see [`add_relief`]) breaking the rotational symmetry: count and
    /// amplitude (fraction of the radius); 0 bumps keeps the solid of revolution.
    pub relief: (usize, f64),
    /// Photos (and their masks) show the vase closed by flat caps at its foot and mouth, while
    /// the scan stays an open tube: a scan with no underside and an open mouth, masks of the
    /// whole object.
    pub closed_photos: bool,
    /// Each photo is warped by a smooth displacement field of about this many pixels that no
    /// camera model holds (lens residuals, rolling shutter): the pixel u shows what the camera
    /// sees at u + w(u).
    pub warp_px: f64,
    /// A band of repetitive ornament (a meander of this period in texture units, black on
    /// cream) around the body, between heights 1.0 and 1.3; 0 for none.
    pub meander_period: f64,
    /// The cameras' lens distortion (known to the projection, as SfM fits it).
    pub distortion: Distortion,
}

impl Default for TexturedSceneSpec {
    fn default() -> Self {
        TexturedSceneSpec {
            seed: 1,
            n_theta: 512,
            n_z: 384,
            photos: 16,
            width: 800,
            height: 600,
            supersample: 2,
            cell_size: 0.12,
            gain_spread: 0.0,
            noise: 0.005,
            cast_spread: 0.0,
            relief: (0, 0.0),
            closed_photos: false,
            warp_px: 0.0,
            meander_period: 0.0,
            distortion: Distortion::None,
        }
    }
}

/// The generated scene: the scan (mesh), the true albedo per vertex, the true cameras and the
/// rendered photos (with masks).
#[derive(Debug, Clone)]
pub struct TexturedScene {
    pub points: Vec<[f64; 3]>,
    pub faces: Vec<[u32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub albedo: Vec<[f32; 3]>,
    /// Per vertex, the distance (world units, in the texture's parametrisation) to the nearest
    /// Voronoi edge.
    pub edge_distance: Vec<f64>,
    pub texture: VoronoiTexture,
    pub photos: Vec<Photo>,
    pub gains: Vec<f32>,
    /// Per photo, the warp it was rendered with (`warp_px` > 0).
    pub warps: Vec<Option<SmoothWarp>>,
}

/// Height of the vase.
pub const VASE_HEIGHT: f64 = 2.0;

/// Radius of the vase at height z.
pub fn vase_radius(z: f64) -> f64 {
    0.3 + 0.5 * (-((z - 0.6) / 0.45).powi(2)).exp() + 0.3 * (-((z - VASE_HEIGHT) / 0.25).powi(2)).exp()
}

/// Radius used to turn angle into arc length for the texture, so cells are about as wide as
/// they are tall on the body.
const TEXTURE_RADIUS: f64 = 0.6;

/// A Voronoi mosaic over (θ·R, z), periodic in θ, one jittered seed per grid cell.
#[derive(Debug, Clone)]
pub struct VoronoiTexture {
    cols: usize,
    rows: usize,
    cell_w: f64,
    cell_h: f64,
    seeds: Vec<([f64; 2], [f32; 3])>,
    /// Period of the meander band (0: none).
    meander_period: f64,
}

/// Heights of the meander band.
const MEANDER_BAND: [f64; 2] = [1.0, 1.3];

/// The meander's dark strokes, as rectangles [x0, x1, y0, y1] of one period's unit square.
const MEANDER_STROKES: [[f64; 4]; 5] = [
    [0.0, 1.0, 0.0, 0.1],
    [0.0, 1.0, 0.9, 1.0],
    [0.0, 0.15, 0.1, 0.75],
    [0.0, 0.6, 0.6, 0.75],
    [0.45, 0.6, 0.25, 0.75],
];

impl VoronoiTexture {
    pub fn new(cell_size: f64, rng: &mut Rng) -> Self {
        let circumference = std::f64::consts::TAU * TEXTURE_RADIUS;
        let cols = ((circumference / cell_size).round() as usize).max(3);
        let rows = (((VASE_HEIGHT + 0.4) / cell_size).round() as usize).max(3);
        let (cell_w, cell_h) = (circumference / cols as f64, (VASE_HEIGHT + 0.4) / rows as f64);
        let mut seeds = Vec::with_capacity(cols * rows);
        for r in 0..rows {
            for c in 0..cols {
                let x = (c as f64 + rng.range(0.1, 0.9)) * cell_w;
                let y = (r as f64 + rng.range(0.1, 0.9)) * cell_h - 0.2;
                // Saturated, varied colours with a spread of luminance.
                let colour = [rng.range(0.08, 0.92) as f32, rng.range(0.08, 0.92) as f32, rng.range(0.08, 0.92) as f32];
                seeds.push(([x, y], colour));
            }
        }
        VoronoiTexture { cols, rows, cell_w, cell_h, seeds, meander_period: 0.0 }
    }

    /// The same mosaic with a meander band of `period` (texture units) around the body.
    pub fn with_meander(mut self, period: f64) -> Self {
        self.meander_period = period.max(0.0);
        self
    }

    /// (colour, edge distance) inside the meander band, `None` outside it.
    fn meander(&self, q: [f64; 2]) -> Option<([f32; 3], f64)> {
        let period = self.meander_period;
        if !(period > 0.0) || q[1] < MEANDER_BAND[0] || q[1] >= MEANDER_BAND[1] {
            return None;
        }
        let height = MEANDER_BAND[1] - MEANDER_BAND[0];
        let x = q[0].rem_euclid(period) / period;
        let y = (q[1] - MEANDER_BAND[0]) / height;
        let mut dark = false;
        let mut edge = f64::INFINITY;
        for [x0, x1, y0, y1] in MEANDER_STROKES {
            let inside = x >= x0 && x < x1 && y >= y0 && y < y1;
            dark |= inside;
            // Distance to this rectangle's outline, in texture units.
            let dx = if inside { (x - x0).min(x1 - x) } else { (x0 - x).max(x - x1).max(0.0) } * period;
            let dy = if inside { (y - y0).min(y1 - y) } else { (y0 - y).max(y - y1).max(0.0) } * height;
            let d = if inside { dx.min(dy) } else { dx.hypot(dy) };
            edge = edge.min(d);
        }
        Some((if dark { [0.08, 0.06, 0.05] } else { [0.85, 0.75, 0.55] }, edge))
    }

    fn coords(&self, p: [f64; 3]) -> [f64; 2] {
        let theta = p[1].atan2(p[0]).rem_euclid(std::f64::consts::TAU);
        [theta * TEXTURE_RADIUS, p[2]]
    }

    /// (colour, distance to the nearest cell edge) at texture coordinates.
    fn lookup(&self, q: [f64; 2]) -> ([f32; 3], f64) {
        if let Some(m) = self.meander(q) {
            return m;
        }
        let width = self.cols as f64 * self.cell_w;
        let c0 = (q[0] / self.cell_w).floor() as i64;
        let r0 = ((q[1] + 0.2) / self.cell_h).floor() as i64;
        let mut best = [(f64::INFINITY, [0.0f64; 2], 0usize); 2];
        for dr in -2..=2 {
            let r = r0 + dr;
            if r < 0 || r >= self.rows as i64 {
                continue;
            }
            for dc in -2..=2 {
                let c = c0 + dc;
                let wrapped = c.rem_euclid(self.cols as i64) as usize;
                let idx = r as usize * self.cols + wrapped;
                let mut s = self.seeds[idx].0;
                s[0] += (c - wrapped as i64) as f64 / self.cols as f64 * width;
                let d2 = (s[0] - q[0]).powi(2) + (s[1] - q[1]).powi(2);
                if d2 < best[0].0 {
                    best[1] = best[0];
                    best[0] = (d2, s, idx);
                } else if d2 < best[1].0 {
                    best[1] = (d2, s, idx);
                }
            }
        }
        let (a, b) = (best[0].1, best[1].1);
        // Distance from q to the bisector of the two nearest seeds.
        let m = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
        let n = [b[0] - a[0], b[1] - a[1]];
        let len = (n[0] * n[0] + n[1] * n[1]).sqrt().max(1e-12);
        let edge = ((m[0] - q[0]) * n[0] + (m[1] - q[1]) * n[1]) / len;
        (self.seeds[best[0].2].1, edge.abs())
    }

    /// The albedo at a surface point.
    pub fn albedo(&self, p: [f64; 3]) -> [f32; 3] {
        self.lookup(self.coords(p)).0
    }

    /// Distance (texture units ≈ world units on the body) to the nearest colour edge.
    pub fn edge_distance(&self, p: [f64; 3]) -> f64 {
        self.lookup(self.coords(p)).1
    }
}

/// The vase as a mesh grid with a half-cell offset in θ.
pub fn vase_mesh(n_theta: usize, n_z: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut points = Vec::with_capacity(n_theta * n_z);
    for j in 0..n_z {
        let z = VASE_HEIGHT * j as f64 / (n_z - 1) as f64;
        let r = vase_radius(z);
        for i in 0..n_theta {
            let t = std::f64::consts::TAU * (i as f64 + 0.5) / n_theta as f64;
            points.push([r * t.cos(), r * t.sin(), z]);
        }
    }
    let id = |i: usize, j: usize| (j * n_theta + i % n_theta) as u32;
    let mut faces = Vec::with_capacity(2 * n_theta * (n_z - 1));
    for j in 0..n_z - 1 {
        for i in 0..n_theta {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i, j + 1), id(i + 1, j + 1));
            faces.push([a, b, c]);
            faces.push([b, d, c]);
        }
    }
    (points, faces)
}

/// Breaks the vase's rotational symmetry the way handles or relief do, so that its pose about
/// its axis is defined by the geometry alone (SICP cannot fix the turn of a perfect solid of
/// revolution): `bumps` smooth radial bulges of `amplitude` (a fraction of the radius) at
/// seeded places on the body, each about a quarter of the height across.
pub fn add_relief(points: &mut [[f64; 3]], bumps: usize, amplitude: f64, seed: u64) {
    let mut rng = Rng::new(seed);
    let centres: Vec<(f64, f64, f64)> = (0..bumps)
        .map(|_| (rng.range(0.0, std::f64::consts::TAU), rng.range(0.3, 1.5), amplitude * rng.range(0.5, 1.0)))
        .collect();
    for p in points.iter_mut() {
        let (theta, z) = (p[1].atan2(p[0]), p[2]);
        let mut k = 1.0;
        for &(t0, z0, a) in &centres {
            let dt = (theta - t0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            let d2 = (dt * 0.8).powi(2) + (z - z0).powi(2);
            k += a * (-d2 / (2.0 * 0.12f64.powi(2))).exp();
        }
        p[0] *= k;
        p[1] *= k;
    }
}

/// The true cameras: `n` views around the vase, alternating between 30° above and 10° below
/// its middle, framing it with a margin.
pub fn ring_cameras(n: usize, width: u32, height: u32) -> Vec<Camera> {
    ring(n, (width, height), 7.0, [30.0, -10.0], "view")
}

/// Cameras SfM can chain: `n` views evenly around the vase (15° apart for 24), alternately 12°
/// and 32° above its middle, named `photoNN.png`. (The 30° steps of [`ring_cameras`] leave
/// COLMAP too few matches between neighbours.)
pub fn sfm_ring_cameras(n: usize, width: u32, height: u32) -> Vec<Camera> {
    ring(n, (width, height), 0.0, [12.0, 32.0], "photo")
}

/// `n` cameras evenly around the vase from azimuth `start_deg`, 4.5 units from its middle,
/// alternating between the two elevations (degrees), framing the vase (about 2.2 units) in 85 %
/// of the shorter side; named `<prefix>NN.png`.
fn ring(n: usize, (width, height): (u32, u32), start_deg: f64, elevations: [f64; 2], prefix: &str) -> Vec<Camera> {
    let target = [0.0, 0.0, 0.95];
    let distance = 4.5;
    let focal = 0.85 * width.min(height) as f64 * distance / 2.3;
    (0..n)
        .map(|k| {
            let az = (k as f64 * 360.0 / n.max(1) as f64 + start_deg).to_radians();
            let el = elevations[k % 2].to_radians();
            let c = [distance * el.cos() * az.cos(), distance * el.cos() * az.sin(), target[2] + distance * el.sin()];
            Camera::new(
                format!("{prefix}{k:02}.png"),
                width,
                height,
                Intrinsics::centred(focal, width, height),
                Distortion::None,
                Pose::look_at(c, target, [0.0, 0.0, 1.0]),
            )
            .expect("valid synthetic camera")
        })
        .collect()
}

/// Renders what `camera` sees: albedo × gain + noise on a grey background, with the coverage
/// mask (white where at least half the sub-pixels hit the object).
pub fn render(
    camera: &Camera,
    mesh: (&[[f64; 3]], &[[u32; 3]]),
    texture: &VoronoiTexture,
    supersample: u32,
    gain: f32,
    noise: f64,
    rng: &mut Rng,
) -> PhotoImage {
    render_with(camera, mesh, texture, supersample, &RenderEffects { gain: [gain; 3], warp: None }, noise, rng)
}

/// What a render adds to the ideal image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderEffects {
    /// Per-channel exposure gain (a colour cast where the channels differ).
    pub gain: [f32; 3],
    /// A smooth displacement of the image no camera model holds.
    pub warp: Option<SmoothWarp>,
}

/// w(u) = a (sin(2π (f·q) + φ)) per axis, q = u / (width, height): one or two slow waves across
/// the frame, seeded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothWarp {
    /// Per axis: amplitude (pixels), two frequencies (cycles across the frame) and a phase.
    pub waves: [[f64; 4]; 2],
}

impl SmoothWarp {
    /// A warp of amplitude about `px` pixels per axis.
    pub fn random(px: f64, rng: &mut Rng) -> Self {
        let mut wave = || [px * rng.range(0.7, 1.0), rng.range(0.4, 1.2), rng.range(0.4, 1.2), rng.range(0.0, 6.3)];
        SmoothWarp { waves: [wave(), wave()] }
    }

    /// The displacement (pixels) at pixel `u` of a `size` image.
    pub fn at(&self, u: [f64; 2], size: [f64; 2]) -> [f64; 2] {
        let q = [u[0] / size[0], u[1] / size[1]];
        self.waves.map(|[a, fx, fy, phase]| a * (std::f64::consts::TAU * (fx * q[0] + fy * q[1]) + phase).sin())
    }
}

/// [`render`] with a colour cast and a warp.
pub fn render_with(
    camera: &Camera,
    mesh: (&[[f64; 3]], &[[u32; 3]]),
    texture: &VoronoiTexture,
    supersample: u32,
    effects: &RenderEffects,
    noise: f64,
    rng: &mut Rng,
) -> PhotoImage {
    render_albedo(camera, mesh, &|p| texture.albedo(p), supersample, effects, noise, rng)
}

/// [`render_with`] for any albedo (0..1 per channel at a surface point); only `faces` are drawn
/// (a part of a large mesh the camera sees is enough).
pub fn render_albedo(
    camera: &Camera,
    (points, faces): (&[[f64; 3]], &[[u32; 3]]),
    albedo: &dyn Fn([f64; 3]) -> [f32; 3],
    supersample: u32,
    effects: &RenderEffects,
    noise: f64,
    rng: &mut Rng,
) -> PhotoImage {
    let s = supersample.max(1);
    let mut big = camera.clone();
    big.width *= s;
    big.height *= s;
    let k = s as f64;
    big.intrinsics = Intrinsics {
        fx: camera.intrinsics.fx * k,
        fy: camera.intrinsics.fy * k,
        cx: camera.intrinsics.cx * k,
        cy: camera.intrinsics.cy * k,
    };
    let depth = DepthBuffer::rasterise_mesh(&big, points, faces);
    let (w, h) = (camera.width, camera.height);
    let size = [w as f64, h as f64];
    let mut img = PhotoImage::new(w, h);
    let mut mask = vec![0u8; (w * h) as usize];
    let inv = 1.0 / (s * s) as f32;
    for row in 0..h {
        for col in 0..w {
            // The warp moves the whole pixel: its sub-pixels look at u + w(u).
            let shift = effects.warp.map_or([0.0; 2], |wp| wp.at([col as f64 + 0.5, row as f64 + 0.5], size));
            let mut sum = [0.0f32; 3];
            let mut hits = 0;
            for dr in 0..s {
                for dc in 0..s {
                    let x = (col * s + dc) as f64 + 0.5 + shift[0] * k;
                    let y = (row * s + dr) as f64 + 0.5 + shift[1] * k;
                    let d = if x >= 0.0 && y >= 0.0 && x < big.width as f64 && y < big.height as f64 {
                        depth.at(x as u32, y as u32)
                    } else {
                        f32::INFINITY
                    };
                    let rgb = if d.is_finite() {
                        hits += 1;
                        albedo(big.unproject([x, y], d as f64))
                    } else {
                        [0.5; 3]
                    };
                    for c in 0..3 {
                        sum[c] += rgb[c] * inv;
                    }
                }
            }
            let px: [f32; 3] =
                std::array::from_fn(|c| (sum[c] * effects.gain[c] + (noise * rng.normal()) as f32).clamp(0.0, 1.0));
            img.set(col, row, px);
            mask[(row * w + col) as usize] = if 2 * hits >= s * s { 255 } else { 0 };
        }
    }
    img.mask = Some(mask);
    img
}

/// The vase closed by flat caps at its foot and mouth (a fan about each end's centre): what
/// the photos of a whole object show, around a scan that is an open tube.
pub fn closed_vase(points: &[[f64; 3]], faces: &[[u32; 3]], n_theta: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut p = points.to_vec();
    let mut f = faces.to_vec();
    let n_z = points.len() / n_theta.max(1);
    for (ring, outward_up) in [(0usize, false), (n_z - 1, true)] {
        let base = ring * n_theta;
        let centre = p.len() as u32;
        let z = points[base][2];
        p.push([0.0, 0.0, z]);
        for i in 0..n_theta {
            let (a, b) = ((base + i) as u32, (base + (i + 1) % n_theta) as u32);
            f.push(if outward_up { [centre, a, b] } else { [centre, b, a] });
        }
    }
    (p, f)
}

/// Generates the scene: mesh, albedo, cameras and photos (rendered in parallel, each from its
/// own seeded noise stream, so the result does not depend on the thread count).
pub fn textured_scene(spec: &TexturedSceneSpec) -> TexturedScene {
    use rayon::prelude::*;
    let mut rng = Rng::new(spec.seed);
    let texture = VoronoiTexture::new(spec.cell_size, &mut rng).with_meander(spec.meander_period);
    let (mut points, faces) = vase_mesh(spec.n_theta, spec.n_z);
    if spec.relief.0 > 0 {
        add_relief(&mut points, spec.relief.0, spec.relief.1, spec.seed.wrapping_add(17));
    }
    let normals = vertex_normals(&points, &faces);
    let (albedo, edge_distance): (Vec<_>, Vec<_>) =
        points.par_iter().map(|&p| texture.lookup(texture.coords(p))).unzip();
    let mut cameras = ring_cameras(spec.photos, spec.width, spec.height);
    for c in &mut cameras {
        c.distortion = spec.distortion;
    }
    let gains: Vec<f32> =
        (0..spec.photos).map(|_| rng.range(1.0 - spec.gain_spread, 1.0 + spec.gain_spread) as f32).collect();
    let seeds: Vec<u64> = (0..spec.photos).map(|k| spec.seed.wrapping_mul(1_000_003).wrapping_add(k as u64)).collect();
    let shown =
        if spec.closed_photos { closed_vase(&points, &faces, spec.n_theta) } else { (points.clone(), faces.clone()) };
    let (photos, warps) = cameras
        .par_iter()
        .zip(&gains)
        .zip(&seeds)
        .map(|((camera, &gain), &seed)| {
            let mut r = Rng::new(seed);
            let cast = spec.cast_spread;
            // Extra draws only for the effects asked for: the noise of plain scenes stays as it was.
            let gain = if cast > 0.0 {
                std::array::from_fn(|_| gain * r.range(1.0 - cast, 1.0 + cast) as f32)
            } else {
                [gain; 3]
            };
            let warp = (spec.warp_px > 0.0).then(|| SmoothWarp::random(spec.warp_px, &mut r));
            let effects = RenderEffects { gain, warp };
            let img =
                render_with(camera, (&shown.0, &shown.1), &texture, spec.supersample, &effects, spec.noise, &mut r);
            (Photo::new(camera.clone(), img).expect("rendered photo matches its camera"), warp)
        })
        .unzip();
    TexturedScene { points, faces, normals, albedo, edge_distance, texture, photos, gains, warps }
}

/// How to disturb cameras the way SfM plus SICP leave them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraErrors {
    pub seed: u64,
    /// Each camera turns about its centre by a rotation vector with independent Gaussian
    /// components of this σ (degrees).
    pub rotation_deg: f64,
    /// Each camera's focal length is scaled by 1 + u, u Gaussian with this σ.
    pub focal_rel: f64,
    /// All camera centres are scaled by 1 + rig_scale about `rig_centre` (a common SICP scale
    /// error).
    pub rig_scale: f64,
    pub rig_centre: [f64; 3],
    /// Each camera's centre further moves by a Gaussian vector of this σ per axis (world units;
    /// the vase is 2 tall, the cameras 4.5 away), its orientation kept: parallax, which no
    /// homography of the image holds exactly.
    pub centre_shift: f64,
    /// Each camera's principal point moves by Gaussian offsets of this σ (pixels) per axis.
    pub principal_px: f64,
    /// The given distortion's k1 is off the true one by a Gaussian of this σ (the cameras are
    /// given the OpenCV model with the true coefficients plus the error).
    pub k1_misfit: f64,
}

impl Default for CameraErrors {
    /// About 0.2° of rotation, 0.2 % of focal length and a common 0.4 % scale of the rig; no
    /// centre shift, principal-point error or distortion misfit.
    fn default() -> Self {
        CameraErrors {
            seed: 11,
            rotation_deg: 0.2,
            focal_rel: 0.002,
            rig_scale: 0.004,
            rig_centre: [0.0, 0.0, 0.95],
            centre_shift: 0.0,
            principal_px: 0.0,
            k1_misfit: 0.0,
        }
    }
}

/// The cameras with the errors applied (deterministic for a seed).
pub fn disturb_cameras(cameras: &[Camera], errors: &CameraErrors) -> Vec<Camera> {
    let mut rng = Rng::new(errors.seed);
    cameras
        .iter()
        .map(|c| {
            let sigma = errors.rotation_deg.to_radians();
            let v = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * sigma;
            let turn = Rotation3::new(v).into_inner();
            let f = 1.0 + errors.focal_rel * rng.normal();
            let centre = Vector3::from(c.centre());
            let rig = Vector3::from(errors.rig_centre);
            let moved = rig + (centre - rig) * (1.0 + errors.rig_scale);
            let rotation = turn * c.camera_from_world.rotation;
            // Draws for the optional errors only when asked for: the default cameras stay as they were.
            let mut gaussian = |sigma: f64| if sigma > 0.0 { sigma * rng.normal() } else { 0.0 };
            let shift = Vector3::new(
                gaussian(errors.centre_shift),
                gaussian(errors.centre_shift),
                gaussian(errors.centre_shift),
            );
            let principal = [gaussian(errors.principal_px), gaussian(errors.principal_px)];
            let k1 = gaussian(errors.k1_misfit);
            let moved = moved + shift;
            let mut out = c.clone();
            out.camera_from_world = Pose::from_centre(rotation, [moved.x, moved.y, moved.z]);
            out.intrinsics.fx *= f;
            out.intrinsics.fy *= f;
            out.intrinsics.cx += principal[0];
            out.intrinsics.cy += principal[1];
            if errors.k1_misfit > 0.0 {
                let [d1, d2, p1, p2] = c.distortion.as_opencv();
                out.distortion = Distortion::OpenCv { k1: d1 + k1, k2: d2, p1, p2 };
            }
            out
        })
        .collect()
}

/// Mean and maximum reprojection difference (pixels) of `points` between two camera sets,
/// over the points each true camera sees in its frame (a measure of the misregistration).
pub fn misregistration_px(truth: &[Camera], disturbed: &[Camera], points: &[[f64; 3]]) -> (f64, f64) {
    let (mut sum, mut max, mut n) = (0.0, 0.0f64, 0usize);
    for (a, b) in truth.iter().zip(disturbed) {
        for p in points.iter().step_by(7) {
            let (Some(u), Some(v)) = (a.project(*p), b.project(*p)) else { continue };
            if u[0] < 0.0 || u[1] < 0.0 || u[0] >= a.width as f64 || u[1] >= a.height as f64 {
                continue;
            }
            let d = ((u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2)).sqrt();
            sum += d;
            max = max.max(d);
            n += 1;
        }
    }
    (sum / n.max(1) as f64, max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texture_edges_and_colours() {
        let mut rng = Rng::new(3);
        let t = VoronoiTexture::new(0.1, &mut rng);
        // Far from an edge, small moves keep the colour; the edge distance is a distance.
        let mut same = 0;
        for k in 0..200 {
            let z = 0.2 + 1.6 * k as f64 / 200.0;
            let p = [0.6 * (k as f64).cos(), 0.6 * (k as f64).sin(), z];
            let d = t.edge_distance(p);
            assert!((0.0..0.2).contains(&d));
            if d > 0.01 {
                let q = [p[0], p[1], p[2] + 0.5 * d];
                assert_eq!(t.albedo(p), t.albedo(q));
                same += 1;
            }
        }
        assert!(same > 100);
    }

    #[test]
    fn disturbed_cameras_misregister_by_pixels() {
        let cams = ring_cameras(8, 800, 600);
        let (points, _) = vase_mesh(128, 96);
        let moved = disturb_cameras(&cams, &CameraErrors::default());
        let (mean, max) = misregistration_px(&cams, &moved, &points);
        assert!(mean > 2.0 && max < 25.0, "mean {mean} max {max}");
        let (zero, _) = misregistration_px(&cams, &cams, &points);
        assert_eq!(zero, 0.0);
    }
}
