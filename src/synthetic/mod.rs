//! Seeded synthetic scenes with known answers, for tests, benchmarks and the demo.
//!
//! The object is an asymmetric blob (an ellipsoid with Gaussian bumps), so every rotation
//! is identifiable. The "scan" samples its whole surface densely and precisely; the
//! "SfM cloud" sees part of it, noisily, with outliers, in a frame of its own.

pub mod field_error;
pub mod suite;
pub mod textured;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::registration::sampling::SplitMix64;
use crate::transform::Similarity;

/// A seeded random source with the draws scenes need.
#[derive(Debug, Clone)]
pub struct Rng(SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(SplitMix64(seed ^ 0xA076_1D64_78BD_642F))
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Uniform direction on the unit sphere.
    pub fn direction(&mut self) -> Vector3<f64> {
        loop {
            let v = Vector3::new(self.normal(), self.normal(), self.normal());
            let n = v.norm();
            if n > 1e-9 {
                return v / n;
            }
        }
    }

    /// Uniform rotation (a normalised Gaussian quaternion).
    pub fn rotation(&mut self) -> Matrix3<f64> {
        let q = nalgebra::Quaternion::new(self.normal(), self.normal(), self.normal(), self.normal());
        UnitQuaternion::from_quaternion(q).to_rotation_matrix().into_inner()
    }
}

/// An asymmetric closed surface: r(u) along each direction u.
#[derive(Debug, Clone)]
pub struct Blob {
    axes: Vector3<f64>,
    bumps: Vec<(Vector3<f64>, f64, f64)>,
}

impl Blob {
    /// A blob of size about 1 with `n_bumps` random bumps.
    pub fn new(rng: &mut Rng, n_bumps: usize) -> Self {
        let axes = Vector3::new(1.0, 0.72, 0.5);
        let bumps = (0..n_bumps).map(|_| (rng.direction(), rng.range(0.08, 0.25), rng.range(0.25, 0.6))).collect();
        Blob { axes, bumps }
    }

    /// The surface point in direction `u` (unit).
    pub fn point(&self, u: &Vector3<f64>) -> Vector3<f64> {
        let bump: f64 = self.bumps.iter().map(|(c, h, w)| h * (-(u - c).norm_squared() / (w * w)).exp()).sum();
        u.component_mul(&self.axes) * (1.0 + bump)
    }
}

/// What to generate.
#[derive(Debug, Clone)]
pub struct RegistrationSceneSpec {
    pub seed: u64,
    pub target_points: usize,
    pub source_points: usize,
    /// Fraction of the surface the source sees (a spherical cap of directions).
    pub overlap: f64,
    /// Source noise: the RMS length of the 3D noise vector (σ √3 for per-axis σ), as a
    /// fraction of the target's bounding-box diagonal.
    pub source_noise: f64,
    /// Target (scanner) noise σ, same units.
    pub target_noise: f64,
    /// Fraction of source points replaced by uniform outliers in the expanded bounds.
    pub outlier_fraction: f64,
    /// `target_from_source` scale; `None` draws it log-uniformly in [1e-2, 1e2].
    pub scale: Option<f64>,
    /// `target_from_source` rotation; `None` draws it uniformly.
    pub rotation: Option<Matrix3<f64>>,
}

impl Default for RegistrationSceneSpec {
    fn default() -> Self {
        RegistrationSceneSpec {
            seed: 1,
            target_points: 1_000_000,
            source_points: 20_000,
            overlap: 0.7,
            source_noise: 0.005,
            target_noise: 0.0005,
            outlier_fraction: 0.05,
            scale: None,
            rotation: None,
        }
    }
}

/// A generated registration problem with its answer.
#[derive(Debug, Clone)]
pub struct RegistrationScene {
    pub source: Vec<[f64; 3]>,
    pub target: Vec<[f64; 3]>,
    /// The truth: maps source points onto the target.
    pub target_from_source: Similarity,
    pub target_diagonal: f64,
}

/// Generates a scene. Same spec, same scene.
pub fn registration_scene(spec: &RegistrationSceneSpec) -> RegistrationScene {
    let mut rng = Rng::new(spec.seed);
    let blob = Blob::new(&mut rng, 7);
    // The target lives in its own frame: placed and scaled arbitrarily (a scan in millimetres).
    let target_frame = Similarity::new(
        rng.range(50.0, 200.0),
        rng.rotation(),
        Vector3::new(rng.range(-1e3, 1e3), rng.range(-1e3, 1e3), rng.range(-1e3, 1e3)),
    );
    let surface: Vec<Vector3<f64>> =
        (0..spec.target_points.max(spec.source_points) * 2).map(|_| blob.point(&rng.direction())).collect();
    let diagonal = 2.0 * Vector3::new(1.3, 1.0, 0.8).norm() * target_frame.scale; // close to the true bound; refined below
    let target: Vec<[f64; 3]> = surface[..spec.target_points]
        .iter()
        .map(|p| {
            let q = target_frame.apply(&[p.x, p.y, p.z]);
            let n = spec.target_noise * diagonal / 3f64.sqrt();
            [q[0] + n * rng.normal(), q[1] + n * rng.normal(), q[2] + n * rng.normal()]
        })
        .collect();
    let bounds = crate::cloud::bounds_of(&target).expect("non-empty");
    let target_diagonal = bounds.diagonal();

    // The source sees a cap of directions: P(u·v > c) = (1 − c)/2 for uniform u.
    let view = rng.direction();
    let cap = 1.0 - 2.0 * spec.overlap;
    let mut source_in_target = Vec::with_capacity(spec.source_points);
    while source_in_target.len() < spec.source_points {
        let u = rng.direction();
        if u.dot(&view) < cap {
            continue;
        }
        let p = target_frame.apply(&blob.point(&u).into());
        let n = spec.source_noise * target_diagonal / 3f64.sqrt();
        source_in_target.push([p[0] + n * rng.normal(), p[1] + n * rng.normal(), p[2] + n * rng.normal()]);
    }
    let n_outliers = (spec.outlier_fraction * spec.source_points as f64).round() as usize;
    for p in source_in_target.iter_mut().take(n_outliers) {
        for k in 0..3 {
            let span = bounds.max[k] - bounds.min[k];
            p[k] = rng.range(bounds.min[k] - 0.1 * span, bounds.max[k] + 0.1 * span);
        }
    }
    let scale = spec.scale.unwrap_or_else(|| 10f64.powf(rng.range(-2.0, 2.0)));
    let rotation = spec.rotation.unwrap_or_else(|| rng.rotation());
    let translation = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * target_diagonal * 5.0;
    let target_from_source = Similarity::new(scale, rotation, translation);
    let source_from_target = target_from_source.inverse();
    let source = source_in_target.iter().map(|p| source_from_target.apply(p)).collect();
    RegistrationScene { source, target, target_from_source, target_diagonal }
}

/// Errors of an estimate against the truth: rotation (degrees), relative scale, translation
/// as a fraction of the target diagonal (measured where the source centroid lands).
#[derive(Debug, Clone, Copy)]
pub struct TransformError {
    pub rotation_deg: f64,
    pub scale_rel: f64,
    pub translation_rel: f64,
}

/// Compares `estimate` with `truth` (both `target_from_source`).
pub fn transform_error(
    estimate: &Similarity,
    truth: &Similarity,
    source: &[[f64; 3]],
    target_diagonal: f64,
) -> TransformError {
    let c = crate::cloud::centroid_of(source).unwrap_or([0.0; 3]);
    let (a, b) = (estimate.apply(&c), truth.apply(&c));
    TransformError {
        rotation_deg: crate::transform::rotation_angle(&(estimate.rotation * truth.rotation.transpose())).to_degrees(),
        scale_rel: (estimate.scale / truth.scale - 1.0).abs(),
        translation_rel: crate::neighbors::distance(&a, &b) / target_diagonal,
    }
}
