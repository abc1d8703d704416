//! Small seeded inputs for the consensus's unit tests (named `_tests` as the layer check expects
//! of test-only files): identical cameras looking straight at a
//! plane, so the local maps between photos are the identity and what a photo's copy of the
//! texture is shifted by is exactly what its field must say.

use nalgebra::{Matrix3, Vector3};

use crate::camera::{Camera, Distortion, Intrinsics, Pose};
use crate::correction::{
    CorrectionInput, CorrectionMode, CorrectionParams, Observation, Observations, ResolvedSizes, StoredPhoto,
    levels_to_keep,
};
use crate::projection::PhotoImage;
use crate::synthetic::Rng;

pub(super) const WIDTH: u32 = 640;
pub(super) const HEIGHT: u32 = 480;
/// Distance of the plane from the cameras (scene units).
const DEPTH: f64 = 4.0;
const FOCAL: f64 = 600.0;

/// A seeded smooth colour texture of the plane's pixel coordinates: a sum of gratings with
/// wavelengths of 16 to 64 px (so it keeps its detail at pyramid level 2) in random directions.
pub(super) struct Texture {
    /// (direction x / wavelength, direction y / wavelength, phase, amplitude per channel)
    gratings: Vec<([f64; 2], f64, [f64; 3])>,
}

impl Texture {
    pub(super) fn new(seed: u64) -> Texture {
        let mut rng = Rng::new(seed);
        let gratings = (0..12)
            .map(|_| {
                let angle = rng.range(0.0, std::f64::consts::PI);
                let wavelength = rng.range(16.0, 64.0);
                let k = [angle.cos() / wavelength, angle.sin() / wavelength];
                let amp = [rng.range(0.0, 0.06), rng.range(0.0, 0.06), rng.range(0.0, 0.06)];
                (k, rng.range(0.0, std::f64::consts::TAU), amp)
            })
            .collect();
        Texture { gratings }
    }

    pub(super) fn at(&self, u: [f64; 2]) -> [f32; 3] {
        let mut c = [0.5f64; 3];
        for (k, phase, amp) in &self.gratings {
            let v = (std::f64::consts::TAU * (k[0] * u[0] + k[1] * u[1]) + phase).cos();
            for ch in 0..3 {
                c[ch] += amp[ch] * v;
            }
        }
        c.map(|v| v.clamp(0.0, 1.0) as f32)
    }
}

/// The test scene: `cameras.len()` identical cameras, points on a grid of the plane, every point
/// seen by every photo at the pixel it projects to (photo 0 the heaviest, so the reference).
pub(super) struct Scene {
    pub(super) points: Vec<[f64; 3]>,
    pub(super) normals: Vec<[f32; 3]>,
    pub(super) cameras: Vec<Camera>,
    pub(super) images: Vec<PhotoImage>,
    pub(super) photos: Vec<StoredPhoto>,
    pub(super) observations: Observations,
    pub(super) gains: Vec<f32>,
    pub(super) blended: Vec<[f32; 3]>,
    pub(super) params: CorrectionParams,
}

impl Scene {
    /// Photo k shows `texture` moved by `shifts[k]` pixels (what the cameras project to pixel u
    /// photo k shows at u + shifts[k]); `image(k, u)` overrides the picture where given.
    pub(super) fn new(shifts: &[[f64; 2]], texture: &dyn Fn(usize, [f64; 2]) -> [f32; 3]) -> Scene {
        let n = shifts.len();
        let intrinsics = Intrinsics::centred(FOCAL, WIDTH, HEIGHT);
        let pose = Pose::new(Matrix3::identity(), Vector3::zeros());
        let cameras: Vec<Camera> = (0..n)
            .map(|k| Camera::new(format!("view{k}"), WIDTH, HEIGHT, intrinsics, Distortion::None, pose).unwrap())
            .collect();
        let images: Vec<PhotoImage> = shifts
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let mut img = PhotoImage::new(WIDTH, HEIGHT);
                for row in 0..HEIGHT {
                    for col in 0..WIDTH {
                        img.set(col, row, texture(k, [col as f64 - s[0], row as f64 - s[1]]));
                    }
                }
                img
            })
            .collect();
        // Points every 12 px, 64 px from the borders.
        let mut pixels = Vec::new();
        for v in (64..HEIGHT as usize - 64).step_by(12) {
            for u in (64..WIDTH as usize - 64).step_by(12) {
                pixels.push([u as f64, v as f64]);
            }
        }
        let points: Vec<[f64; 3]> = pixels
            .iter()
            .map(|u| [(u[0] - intrinsics.cx) / FOCAL * DEPTH, (u[1] - intrinsics.cy) / FOCAL * DEPTH, DEPTH])
            .collect();
        let mut observations = Observations::new(points.len(), n);
        for (slots, u) in observations.slots_mut().zip(&pixels) {
            for (k, slot) in slots.iter_mut().enumerate() {
                *slot = Observation {
                    photo: k as u16,
                    weight: 1.0 - 0.1 * k as f32,
                    pixel: [u[0] as f32, u[1] as f32],
                    edge_px: Observation::FAR,
                };
            }
        }
        observations.finish();
        let params = CorrectionParams { mode: CorrectionMode::Consensus, ..Default::default() };
        let keep = levels_to_keep(&params);
        let photos = images.iter().map(|img| StoredPhoto::new(img, &keep)).collect();
        let m = points.len();
        Scene {
            normals: vec![[0.0, 0.0, -1.0]; m],
            points,
            cameras,
            images,
            photos,
            observations,
            gains: vec![1.0; n],
            blended: vec![[0.0; 3]; m],
            params,
        }
    }

    /// Photo k shows the seeded texture moved by `shifts[k]`.
    pub(super) fn shifted(shifts: &[[f64; 2]], seed: u64) -> Scene {
        let t = Texture::new(seed);
        Scene::new(shifts, &|_, u| t.at(u))
    }

    pub(super) fn input(&self) -> CorrectionInput<'_> {
        CorrectionInput {
            points: &self.points,
            normals: &self.normals,
            cameras: &self.cameras,
            photos: &self.photos,
            observations: &self.observations,
            silhouettes: &[],
            gains: &self.gains,
            blended: &self.blended,
        }
    }

    pub(super) fn sizes(&self) -> ResolvedSizes {
        self.params.sizes_for(&self.cameras)
    }

    /// All anchors of the scene (every point: each is seen by every photo).
    pub(super) fn anchors(&self) -> Vec<u32> {
        (0..self.points.len() as u32).collect()
    }
}

/// A field shifting its whole photo by `d` pixels.
pub(super) fn constant_field(d: [f64; 2]) -> crate::correction::PhotoField {
    let mut f = crate::correction::PhotoField::zero(WIDTH, HEIGHT);
    f.params[0] = d[0];
    f.params[3] = d[1];
    f
}
