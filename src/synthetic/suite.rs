//! Random scenes from wide ranges, for judging the correction on objects nobody tuned it to.
//!
//! One seed draws a whole scene ([`SuiteSpec::draw`]): a body (asymmetric, near-symmetric,
//! vase, bowl, box-like or a relief panel), an open or closed scan, a texture (fine incised
//! lines, repetitive ornament bands, large flat areas, sparse marks or cells), 8-40 photos of
//! 640 × 480 to 800 × 600 on uneven rings, an exposure and colour cast per view, the lens's true
//! distortion, optionally a smooth 3 px warp per view, and camera errors that mix rotation,
//! centre translation (parallax), focal length, principal point and a distortion misfit, scaled
//! so that the mean misregistration is a drawn 2-12 px (no photo beyond 24 px). Photos are
//! rendered by [`super::textured::render_albedo`] with the exact cameras; the scene carries the
//! disturbed ("given") cameras next to them.

use rayon::prelude::*;

use super::Rng;
use super::textured::{CameraErrors, RenderEffects, SmoothWarp, disturb_cameras, misregistration_px, render_albedo};
use crate::camera::{Camera, Distortion, Intrinsics, Pose};
use crate::projection::Photo;
use crate::projection::mesh::vertex_normals;

/// The body's shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Body {
    /// A vase profile on an elliptic, leaning section with strong relief bulges.
    Asymmetric,
    /// A vase profile with faint relief: nearly a solid of revolution.
    NearSymmetric,
    /// A solid of revolution with a drawn profile (body, neck, lip).
    Vase,
    /// A wide, shallow bowl, open at the top.
    Bowl,
    /// A rounded box (superellipse section), slightly tapered.
    Box,
    /// A relief panel (a height field) photographed from the front only.
    Relief,
}

/// The albedo's kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pattern {
    /// Thin dark incisions (wavy and slanted lines) on a plain ground.
    IncisedLines,
    /// Bands of repetitive ornament (meander, zigzag, dots) between plain bands.
    Bands,
    /// A few large, nearly flat regions.
    FlatAreas,
    /// Small dark marks scattered sparsely on a plain ground.
    SparseMarks,
    /// A mosaic of jittered cells of random colours.
    Cells,
}

const BODIES: [Body; 6] = [Body::Asymmetric, Body::NearSymmetric, Body::Vase, Body::Bowl, Body::Box, Body::Relief];
const PATTERNS: [Pattern; 5] =
    [Pattern::IncisedLines, Pattern::Bands, Pattern::FlatAreas, Pattern::SparseMarks, Pattern::Cells];

/// Everything one seed decides.
#[derive(Debug, Clone, PartialEq)]
pub struct SuiteSpec {
    pub seed: u64,
    pub body: Body,
    pub pattern: Pattern,
    /// The scan is an open tube (no underside, an open mouth) while the photos show the closed
    /// object (bowls and reliefs: the photos show what was scanned).
    pub open_scan: bool,
    pub photos: usize,
    pub width: u32,
    pub height: u32,
    /// Scan mesh grid (around / along, or across / up for a relief).
    pub grid: (usize, usize),
    /// Mean misregistration aimed at, pixels.
    pub error_px: f64,
    /// Relative weights of rotation, centre shift, focal, principal point and k1 misfit.
    pub error_mix: [f64; 5],
    pub gain_spread: f64,
    pub cast_spread: f64,
    pub distortion: Distortion,
    /// Smooth warp per view, pixels (0: none).
    pub warp_px: f64,
}

impl SuiteSpec {
    /// Draws a scene description from `seed`.
    pub fn draw(seed: u64) -> SuiteSpec {
        let mut rng = Rng::new(seed ^ 0x5017_E5CE_7E50_17E5);
        let pick = |rng: &mut Rng, n: usize| ((rng.uniform() * n as f64) as usize).min(n - 1);
        let body = BODIES[pick(&mut rng, BODIES.len())];
        let pattern = PATTERNS[pick(&mut rng, PATTERNS.len())];
        let open_scan = rng.uniform() < 0.5;
        let photos = 8 + pick(&mut rng, 33);
        let (width, height) = [(640, 480), (800, 600), (720, 540), (480, 640)][pick(&mut rng, 4)];
        let grid = match body {
            Body::Relief => (256, 192),
            Body::Bowl => (320, 128),
            _ => (288, 208),
        };
        let error_px = 2.0 * 6f64.powf(rng.uniform());
        let mut error_mix = [0.0; 5];
        for (k, w) in error_mix.iter_mut().enumerate() {
            // Rotation always; each other kind present with probability 0.7.
            *w = if k == 0 || rng.uniform() < 0.7 { rng.range(0.2, 1.0) } else { 0.0 };
        }
        let gain_spread = rng.range(0.0, 0.2);
        let cast_spread = rng.range(0.0, 0.08);
        let distortion = if rng.uniform() < 0.5 {
            Distortion::Radial { k1: rng.range(-0.12, 0.08), k2: rng.range(-0.02, 0.02) }
        } else {
            Distortion::None
        };
        let warp_px = if rng.uniform() < 0.25 { 3.0 } else { 0.0 };
        SuiteSpec {
            seed,
            body,
            pattern,
            open_scan,
            photos,
            width,
            height,
            grid,
            error_px,
            error_mix,
            gain_spread,
            cast_spread,
            distortion,
            warp_px,
        }
    }

    /// One line: what the scene is.
    pub fn describe(&self) -> String {
        format!(
            "{:?}/{:?}{} {}x{}x{} {:.1}px{}{}",
            self.body,
            self.pattern,
            if self.open_scan { "/open" } else { "" },
            self.photos,
            self.width,
            self.height,
            self.error_px,
            if self.distortion.is_identity() { "" } else { " dist" },
            if self.warp_px > 0.0 { " warp" } else { "" },
        )
    }
}

/// A generated scene: the scan, its true albedo, the photos rendered with the exact cameras,
/// the disturbed cameras the correction is given, and each view's warp.
#[derive(Debug, Clone)]
pub struct SuiteScene {
    pub spec: SuiteSpec,
    pub points: Vec<[f64; 3]>,
    pub faces: Vec<[u32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub albedo: Vec<[f32; 3]>,
    /// Photos with their exact cameras (and masks).
    pub photos: Vec<Photo>,
    /// The cameras as SfM + SICP leave them, one per photo.
    pub given: Vec<Camera>,
    pub warps: Vec<Option<SmoothWarp>>,
    /// Mean and largest misregistration of the given cameras, pixels.
    pub misregistration_px: (f64, f64),
}

impl SuiteScene {
    /// The photos with the given cameras.
    pub fn given_photos(&self) -> Vec<Photo> {
        self.photos.iter().zip(&self.given).map(|(p, c)| Photo { camera: c.clone(), ..p.clone() }).collect()
    }
}

/// Generates the scene `spec` describes (same spec, same scene, whatever the thread count).
pub fn suite_scene(spec: &SuiteSpec) -> SuiteScene {
    let mut rng = Rng::new(spec.seed.wrapping_mul(0x9E37_79B9).wrapping_add(7));
    let shape = Shape::draw(spec.body, &mut rng);
    let (points, faces, closed) = shape.mesh(spec.grid);
    let (points, faces) = if spec.open_scan || !shape.revolves() { (points, faces) } else { closed.clone() };
    let shown = if shape.revolves() && shape.body != Body::Bowl { closed } else { (points.clone(), faces.clone()) };
    let normals = vertex_normals(&points, &faces);
    let texture = Texture::draw(spec.pattern, &mut rng);
    let albedo_at = |p: [f64; 3]| texture.albedo(shape.coords(p));
    let albedo: Vec<[f32; 3]> = points.par_iter().map(|&p| albedo_at(p)).collect();

    // The bounding sphere of what the photos show, about where the cameras look.
    let c = shape.centre;
    let radius = shown.0.iter().map(|p| (p[0] - c[0]).hypot(p[1] - c[1]).hypot(p[2] - c[2])).fold(0.0, f64::max);
    let mut cameras = shape.cameras(spec, radius, &mut rng);
    for c in &mut cameras {
        c.distortion = spec.distortion;
    }
    let seeds: Vec<u64> = (0..spec.photos).map(|k| spec.seed.wrapping_mul(1_000_003).wrapping_add(k as u64)).collect();
    let (photos, warps): (Vec<Photo>, Vec<Option<SmoothWarp>>) = cameras
        .par_iter()
        .zip(&seeds)
        .map(|(camera, &seed)| {
            let mut r = Rng::new(seed);
            let g = r.range(1.0 - spec.gain_spread, 1.0 + spec.gain_spread);
            let gain = std::array::from_fn(|_| (g * r.range(1.0 - spec.cast_spread, 1.0 + spec.cast_spread)) as f32);
            let warp = (spec.warp_px > 0.0).then(|| SmoothWarp::random(spec.warp_px, &mut r));
            let effects = RenderEffects { gain, warp };
            let img = render_albedo(camera, (&shown.0, &shown.1), &albedo_at, 2, &effects, 0.005, &mut r);
            (Photo::new(camera.clone(), img).expect("rendered photo matches its camera"), warp)
        })
        .unzip();

    let (given, misregistration_px) = given_cameras(spec, &cameras, &points, shape.centre, rng.uniform());
    SuiteScene { spec: spec.clone(), points, faces, normals, albedo, photos, given, warps, misregistration_px }
}

/// The cameras disturbed by the spec's mix, scaled to its mean error (at most 24 px anywhere).
fn given_cameras(
    spec: &SuiteSpec,
    truth: &[Camera],
    points: &[[f64; 3]],
    centre: [f64; 3],
    sign: f64,
) -> (Vec<Camera>, (f64, f64)) {
    let [rot, shift, focal, principal, k1] = spec.error_mix;
    let errors = |scale: f64| CameraErrors {
        seed: spec.seed.wrapping_add(4242),
        rotation_deg: 0.1 * rot * scale,
        focal_rel: 0.0015 * focal * scale,
        rig_scale: if sign < 0.5 { -0.001 } else { 0.001 } * scale,
        rig_centre: centre,
        centre_shift: 0.012 * shift * scale,
        principal_px: 1.0 * principal * scale,
        k1_misfit: 0.008 * k1 * scale,
    };
    let mut scale = 1.0;
    for _ in 0..3 {
        let (mean, max) = misregistration_px(truth, &disturb_cameras(truth, &errors(scale)), points);
        scale *= (spec.error_px / mean.max(1e-9)).min(24.0 / max.max(1e-9));
    }
    let given = disturb_cameras(truth, &errors(scale));
    let m = misregistration_px(truth, &given, points);
    (given, m)
}

/// A drawn body: its kind and shape parameters.
#[derive(Debug, Clone)]
struct Shape {
    body: Body,
    height: f64,
    /// Profile: base radius, body bulge (amplitude, height, width), lip (amplitude, width).
    profile: [f64; 6],
    /// Section: x and y scale, superellipse exponent (2: ellipse), lean per unit height.
    section: [f64; 4],
    /// Radial bulges: (angle, height, amplitude, width).
    bumps: Vec<[f64; 4]>,
    /// Where the cameras look.
    centre: [f64; 3],
}

impl Shape {
    fn draw(body: Body, rng: &mut Rng) -> Shape {
        let height = match body {
            Body::Bowl => rng.range(0.7, 1.1),
            Body::Relief => rng.range(1.2, 1.6),
            _ => rng.range(1.6, 2.2),
        };
        let profile = [
            rng.range(0.25, 0.4),
            rng.range(0.25, 0.55),
            rng.range(0.3, 0.5) * height,
            rng.range(0.2, 0.35) * height,
            rng.range(0.0, 0.3),
            rng.range(0.1, 0.2) * height,
        ];
        let (n_bumps, amp) = match body {
            Body::Asymmetric => (4 + (rng.uniform() * 5.0) as usize, rng.range(0.08, 0.2)),
            Body::NearSymmetric => (2 + (rng.uniform() * 2.0) as usize, rng.range(0.015, 0.03)),
            Body::Relief => (6 + (rng.uniform() * 8.0) as usize, rng.range(0.05, 0.12)),
            Body::Box => (1 + (rng.uniform() * 2.0) as usize, rng.range(0.02, 0.05)),
            _ => (0, 0.0),
        };
        let bumps = (0..n_bumps)
            .map(|_| {
                [
                    rng.range(0.0, std::f64::consts::TAU),
                    rng.range(0.15, 0.85) * height,
                    amp * rng.range(0.5, 1.0),
                    rng.range(0.08, 0.2),
                ]
            })
            .collect();
        let section = match body {
            Body::Asymmetric => [rng.range(0.85, 1.15), rng.range(0.7, 0.95), 2.0, rng.range(-0.08, 0.08)],
            Body::Box => [rng.range(0.8, 1.2), rng.range(0.6, 1.0), rng.range(3.0, 8.0), 0.0],
            Body::Bowl => [1.0, rng.range(0.9, 1.0), 2.0, 0.0],
            _ => [1.0, 1.0, 2.0, 0.0],
        };
        Shape { body, height, profile, section, bumps, centre: [0.0, 0.0, height / 2.0] }
    }

    fn revolves(&self) -> bool {
        self.body != Body::Relief
    }

    /// Radius of the profile at height z (bodies about the z axis).
    fn radius(&self, z: f64) -> f64 {
        let [base, bulge, at, width, lip, lip_width] = self.profile;
        match self.body {
            Body::Bowl => {
                let t = (z / self.height).clamp(0.0, 1.0);
                0.35 + (0.55 + bulge) * t.sqrt()
            }
            Body::Box => 0.55 * (1.0 - 0.12 * z / self.height),
            _ => {
                base + bulge * (-((z - at) / width).powi(2)).exp()
                    + lip * (-((z - self.height) / lip_width).powi(2)).exp()
            }
        }
    }

    /// The surface point at (angle, height) (across, height for a relief).
    fn point(&self, a: f64, z: f64) -> [f64; 3] {
        let bump = |t: f64, zz: f64| -> f64 {
            self.bumps
                .iter()
                .map(|&[t0, z0, amp, w]| {
                    let dt = if self.revolves() {
                        ((t - t0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI) * 0.7
                    } else {
                        t - (t0 / std::f64::consts::PI - 1.0)
                    };
                    amp * (-(dt * dt + (zz - z0).powi(2)) / (2.0 * w * w)).exp()
                })
                .sum()
        };
        if !self.revolves() {
            // A panel in the x-z plane, relief towards −y (where the cameras are).
            return [a, -bump(a, z), z];
        }
        let [sx, sy, n, lean] = self.section;
        let (c, s) = (a.cos(), a.sin());
        let r = self.radius(z) * (c.abs().powf(n) + s.abs().powf(n)).powf(-1.0 / n) * (1.0 + bump(a, z));
        [sx * r * c + lean * z, sy * r * s, z]
    }

    /// Scan mesh grid and the closed version (caps at both ends) of a revolving body.
    #[allow(clippy::type_complexity)]
    fn mesh(&self, (nu, nv): (usize, usize)) -> (Vec<[f64; 3]>, Vec<[u32; 3]>, (Vec<[f64; 3]>, Vec<[u32; 3]>)) {
        let mut points = Vec::with_capacity(nu * nv);
        for j in 0..nv {
            let z = self.height * j as f64 / (nv - 1) as f64;
            for i in 0..nu {
                let a = if self.revolves() {
                    std::f64::consts::TAU * (i as f64 + 0.5) / nu as f64
                } else {
                    -1.0 + 2.0 * i as f64 / (nu - 1) as f64
                };
                points.push(self.point(a, z));
            }
        }
        let wrap = self.revolves();
        let id = |i: usize, j: usize| (j * nu + i % nu) as u32;
        let mut faces = Vec::with_capacity(2 * nu * nv);
        for j in 0..nv - 1 {
            for i in 0..(if wrap { nu } else { nu - 1 }) {
                let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i, j + 1), id(i + 1, j + 1));
                faces.push([a, b, c]);
                faces.push([b, d, c]);
            }
        }
        let closed = if wrap { super::textured::closed_vase(&points, &faces, nu) } else { (Vec::new(), Vec::new()) };
        (points, faces, closed)
    }

    /// Texture coordinates (about world units) of a surface point: arc length at a mean radius
    /// and height, or across and height on a relief.
    fn coords(&self, p: [f64; 3]) -> [f64; 2] {
        if self.revolves() {
            let theta = p[1].atan2(p[0] - self.section[3] * p[2]).rem_euclid(std::f64::consts::TAU);
            [theta * TEXTURE_RADIUS, p[2]]
        } else {
            [p[0] + 1.0, p[2]]
        }
    }

    /// The exact cameras: rings (two or three elevations) around the body, uneven in azimuth,
    /// or an arc in front of a relief; 1.75-2.75 diameters of its bounding sphere (`radius`)
    /// away, framing that sphere in 70-90 % of the shorter side.
    fn cameras(&self, spec: &SuiteSpec, radius: f64, rng: &mut Rng) -> Vec<Camera> {
        let n = spec.photos;
        let rings = if rng.uniform() < 0.5 { 2 } else { 3 };
        let elevations: Vec<f64> = (0..rings)
            .map(|_| match self.body {
                Body::Bowl => rng.range(10.0, 45.0),
                Body::Relief => rng.range(-15.0, 30.0),
                _ => rng.range(-15.0, 40.0),
            })
            .collect();
        let (start, span) = if self.revolves() {
            (rng.range(0.0, 360.0), 360.0)
        } else {
            let span = rng.range(80.0, 130.0);
            (-90.0 - span / 2.0, span)
        };
        let extent = 2.0 * radius;
        let distance = rng.range(1.75, 2.75) * extent;
        let zoom = rng.range(0.7, 0.9);
        let step = span / if self.revolves() { n as f64 } else { (n - 1).max(1) as f64 };
        (0..n)
            .map(|k| {
                let az = (start + step * (k as f64 + rng.range(-0.2, 0.2))).to_radians();
                let el = elevations[k % rings].to_radians();
                let t = self.centre;
                let c = [
                    t[0] + distance * el.cos() * az.cos(),
                    t[1] + distance * el.cos() * az.sin(),
                    t[2] + distance * el.sin(),
                ];
                let focal = zoom * spec.width.min(spec.height) as f64 * distance / extent;
                Camera::new(
                    format!("suite{k:02}.png"),
                    spec.width,
                    spec.height,
                    Intrinsics::centred(focal, spec.width, spec.height),
                    Distortion::None,
                    Pose::look_at(c, t, [0.0, 0.0, 1.0]),
                )
                .expect("valid synthetic camera")
            })
            .collect()
    }
}

/// Radius that turns angle into arc length for the texture.
const TEXTURE_RADIUS: f64 = 0.6;
/// Period of the texture around a revolving body, texture units.
const PERIOD: f64 = std::f64::consts::TAU * TEXTURE_RADIUS;

/// A drawn albedo over texture coordinates.
#[derive(Debug, Clone)]
struct Texture {
    pattern: Pattern,
    seed: u64,
    ground: [f32; 3],
    ink: [f32; 3],
    /// Pattern scale (cell size, line spacing, ornament period), texture units.
    scale: f64,
    /// Line width or mark radius, texture units.
    width: f64,
    /// Bands: (bottom, top, style) of each ornament band.
    bands: Vec<(f64, f64, u32)>,
    /// Incised lines: (height, amplitude, waves around, phase) of each wavy line, and the
    /// slant of the straight ones.
    lines: Vec<[f64; 4]>,
    slant: f64,
}

impl Texture {
    fn draw(pattern: Pattern, rng: &mut Rng) -> Texture {
        let seed = (rng.uniform() * 1e15) as u64;
        let ground = [rng.range(0.55, 0.85) as f32, rng.range(0.4, 0.7) as f32, rng.range(0.25, 0.55) as f32];
        let ink = [rng.range(0.03, 0.2) as f32, rng.range(0.03, 0.15) as f32, rng.range(0.03, 0.15) as f32];
        let (scale, width) = match pattern {
            Pattern::IncisedLines => (rng.range(0.06, 0.15), rng.range(0.005, 0.012)),
            Pattern::Bands => (rng.range(0.04, 0.1), 0.0),
            Pattern::FlatAreas => (rng.range(0.4, 0.8), 0.0),
            Pattern::SparseMarks => (rng.range(0.15, 0.3), rng.range(0.01, 0.03)),
            Pattern::Cells => (rng.range(0.06, 0.16), 0.0),
        };
        let mut bands = Vec::new();
        let mut z = rng.range(0.0, 0.3);
        while z < 2.2 {
            let h = rng.range(0.1, 0.3);
            bands.push((z, z + h, (rng.uniform() * 3.0) as u32));
            z += h + rng.range(0.1, 0.4);
        }
        let lines = (0..(4 + (rng.uniform() * 8.0) as usize))
            .map(|_| {
                [
                    rng.range(0.0, 2.2),
                    rng.range(0.0, 0.08),
                    (1 + (rng.uniform() * 6.0) as u32) as f64,
                    rng.range(0.0, 6.3),
                ]
            })
            .collect();
        Texture { pattern, seed, ground, ink, scale, width, bands, lines, slant: rng.range(0.3, 1.2) }
    }

    /// A hash of a lattice cell, uniform in [0, 1).
    fn hash(&self, i: i64, j: i64, k: u64) -> f64 {
        let mut x =
            self.seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
        x = x.wrapping_add(k.wrapping_mul(0x1656_67B1_9E37_79F9));
        x ^= x >> 30;
        x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x ^= x >> 27;
        x = x.wrapping_mul(0x94D0_49BB_1331_11EB);
        x ^= x >> 31;
        (x >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The nearest jittered lattice seed of cell size `size` (periodic around a revolving body):
    /// its cell indices.
    fn nearest_seed(&self, q: [f64; 2], size: f64) -> (i64, i64) {
        let cols = ((PERIOD / size).round() as i64).max(3);
        let w = PERIOD / cols as f64;
        let (c0, r0) = ((q[0] / w).floor() as i64, (q[1] / size).floor() as i64);
        let mut best = (f64::INFINITY, (0, 0));
        for dr in -1..=1 {
            for dc in -1..=1 {
                let (c, r) = (c0 + dc, r0 + dr);
                let wrapped = c.rem_euclid(cols);
                let s = [
                    (c as f64 + 0.1 + 0.8 * self.hash(wrapped, r, 1)) * w,
                    (r as f64 + 0.1 + 0.8 * self.hash(wrapped, r, 2)) * size,
                ];
                let d = (s[0] - q[0]).powi(2) + (s[1] - q[1]).powi(2);
                if d < best.0 {
                    best = (d, (wrapped, r));
                }
            }
        }
        best.1
    }

    fn colour_of(&self, cell: (i64, i64), lo: f64, hi: f64) -> [f32; 3] {
        std::array::from_fn(|c| (lo + (hi - lo) * self.hash(cell.0, cell.1, 10 + c as u64)) as f32)
    }

    fn albedo(&self, q: [f64; 2]) -> [f32; 3] {
        match self.pattern {
            Pattern::Cells => self.colour_of(self.nearest_seed(q, self.scale), 0.08, 0.92),
            Pattern::FlatAreas => {
                let c = self.colour_of(self.nearest_seed(q, self.scale), 0.3, 0.75);
                // A faint slow shading inside each region.
                let s = 1.0 + 0.03 * ((q[0] * 3.0).sin() * (q[1] * 2.0).cos()) as f32;
                c.map(|v| v * s)
            }
            Pattern::SparseMarks => {
                let cols = ((PERIOD / self.scale).round() as i64).max(3);
                let w = PERIOD / cols as f64;
                let (c0, r0) = ((q[0] / w).floor() as i64, (q[1] / self.scale).floor() as i64);
                for dr in -1..=1 {
                    for dc in -1..=1 {
                        let (c, r) = ((c0 + dc).rem_euclid(cols), r0 + dr);
                        if self.hash(c, r, 3) > 0.45 {
                            continue;
                        }
                        let s =
                            [((c0 + dc) as f64 + self.hash(c, r, 1)) * w, (r as f64 + self.hash(c, r, 2)) * self.scale];
                        let radius = self.width * (0.5 + self.hash(c, r, 4));
                        if (s[0] - q[0]).hypot(s[1] - q[1]) < radius {
                            return self.ink;
                        }
                    }
                }
                self.ground
            }
            Pattern::IncisedLines => {
                let half = self.width / 2.0;
                let theta = q[0] / TEXTURE_RADIUS;
                for &[z0, amp, waves, phase] in &self.lines {
                    if (q[1] - z0 - amp * (waves * theta + phase).sin()).abs() < half {
                        return self.ink;
                    }
                }
                // Slanted hatching in a few height ranges.
                let band = (q[1] / (3.0 * self.scale)).floor() as i64;
                if self.hash(band, 0, 5) < 0.4 {
                    let t = q[0] * self.slant.cos() + q[1] * self.slant.sin();
                    let m = t.rem_euclid(self.scale);
                    if m < self.width {
                        return self.ink;
                    }
                }
                self.ground
            }
            Pattern::Bands => {
                for &(lo, hi, style) in &self.bands {
                    if q[1] < lo || q[1] >= hi {
                        continue;
                    }
                    // An integer number of periods around the body.
                    let period = PERIOD / (PERIOD / self.scale).round().max(3.0);
                    let x = q[0].rem_euclid(period) / period;
                    let y = (q[1] - lo) / (hi - lo);
                    let dark = match style {
                        0 => MEANDER.iter().any(|&[x0, x1, y0, y1]| x >= x0 && x < x1 && y >= y0 && y < y1),
                        1 => {
                            let zig = (2.0 * x - 1.0).abs();
                            (y - (0.2 + 0.6 * zig)).abs() < 0.12 || !(0.08..0.92).contains(&y)
                        }
                        _ => (x - 0.5).hypot((y - 0.5) * (hi - lo) / period) < 0.3,
                    };
                    return if dark { self.ink } else { self.ground };
                }
                // Between the bands: the ground with a light tint.
                self.ground.map(|v| (v * 1.08).min(1.0))
            }
        }
    }
}

/// The meander's dark strokes, as rectangles [x0, x1, y0, y1] of one period's unit square.
const MEANDER: [[f64; 4]; 5] = [
    [0.0, 1.0, 0.0, 0.1],
    [0.0, 1.0, 0.9, 1.0],
    [0.0, 0.15, 0.1, 0.75],
    [0.0, 0.6, 0.6, 0.75],
    [0.45, 0.6, 0.25, 0.75],
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_draw_varied_scenes_and_the_same_seed_the_same_scene() {
        let specs: Vec<SuiteSpec> = (0..40).map(SuiteSpec::draw).collect();
        for b in BODIES {
            assert!(specs.iter().any(|s| s.body == b), "{b:?} never drawn");
        }
        for p in PATTERNS {
            assert!(specs.iter().any(|s| s.pattern == p), "{p:?} never drawn");
        }
        assert!(specs.iter().all(|s| (8..=40).contains(&s.photos) && (2.0..=12.0).contains(&s.error_px)));
        assert_eq!(SuiteSpec::draw(7), SuiteSpec::draw(7));
    }

    #[test]
    fn a_small_scene_has_the_misregistration_it_asked_for() {
        let spec = SuiteSpec { photos: 6, width: 320, height: 240, grid: (96, 64), ..SuiteSpec::draw(3) };
        let scene = suite_scene(&spec);
        assert_eq!(scene.photos.len(), 6);
        assert_eq!(scene.albedo.len(), scene.points.len());
        let (mean, max) = scene.misregistration_px;
        assert!((mean - spec.error_px).abs() < 0.25 * spec.error_px || max > 23.0, "{mean:.2} / {max:.2} px");
        // Every photo sees the object (mask pixels) and the exact cameras are not the given ones.
        for (p, g) in scene.photos.iter().zip(&scene.given) {
            let covered = p.image.mask.as_ref().unwrap().iter().filter(|&&m| m > 0).count();
            assert!(covered > 320 * 240 / 10, "{covered} object pixels");
            assert_ne!(p.camera.camera_from_world.rotation, g.camera_from_world.rotation);
        }
        let again = suite_scene(&spec);
        assert_eq!(again.albedo, scene.albedo);
        assert_eq!(again.photos[2].image.pixels, scene.photos[2].image.pixels);
    }
}
