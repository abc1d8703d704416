//! The camera model: pinhole intrinsics, lens distortion and a rigid world → camera pose, in
//! photofuse's internal convention (the same as COLMAP's and OpenCV's).
//!
//! - Camera frame: X right, Y **down**, Z **forward**; a point is in front of the camera when its
//!   camera-space z is positive.
//! - Pixels: the origin is the top-left corner of the image, +x right, +y down; the centre of pixel
//!   (col, row) is (col + 0.5, row + 0.5), the bottom-right corner is (width, height).
//! - Projection: (x, y, z) = R·X + t, then (xₙ, yₙ) = (x/z, y/z), distortion on the normalised
//!   coordinates, then u = fx·x_d + cx and v = fy·y_d + cy.
//!
//! `docs/conventions.md` gives the exact mapping from Bundler, COLMAP and MeshLab files. A
//! [`CameraSet`] is what the readers in [`crate::io`] return: cameras plus, optionally, the SfM
//! points with their tracks.

use std::path::Path;

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

use crate::cloud::{Colors, PointCloud};
use crate::error::{Error, Result};
use crate::transform::{Similarity, orthonormalize};

/// Tolerance of the orthonormality check on rotations (`RᵀR − I` and `det R − 1`, max-abs):
/// [`Camera::validate`] accepts rotations within it, and the camera readers repair rotations
/// within it without a warning.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// Rotations read from files within this of orthonormal (what a full-precision writer leaves)
/// are kept bit for bit; see [`RotationRepairs`].
const ROTATION_EXACT: f64 = 1e-12;

/// The largest [`rotation_deviation`] the camera readers repair (see [`RotationRepairs`]); a
/// rotation further from one is refused.
pub const ROTATION_REPAIR_LIMIT: f64 = 1e-2;

/// How far `m` is from a rotation: the larger of max-abs(`mᵀm − I`) and `|det m − 1|` (the
/// measure of [`ROTATION_TOLERANCE`]); infinite when `m` is not finite.
pub fn rotation_deviation(m: &Matrix3<f64>) -> f64 {
    if m.iter().any(|v| !v.is_finite()) {
        return f64::INFINITY;
    }
    let e = (m.transpose() * m - Matrix3::identity()).abs().max();
    e.max((m.determinant() - 1.0).abs())
}

/// The one rule every camera reader applies to the rotations it reads (Bundler matrices, COLMAP
/// quaternions, MeshLab `RotationMatrix`), since files written with limited precision (6
/// significant digits, as MeshLab and many tools write them) hold rotations that are a few 1e-6
/// from orthonormal:
///
/// - the nearest rotation is used (SVD, determinant +1); a matrix within 1e-12 of orthonormal, as
///   full-precision writers leave them, is kept bit for bit;
/// - above [`ROTATION_TOLERANCE`], [`RotationRepairs::warning`] gives one warning per file with
///   the count, the largest deviation and where it was;
/// - beyond [`ROTATION_REPAIR_LIMIT`], the matrix is refused with its deviation.
///
/// The deviation of a matrix is [`rotation_deviation`]. A quaternion's is `|‖q‖ − 1|`: it is
/// normalised (its nearest rotation), with the same warning above [`ROTATION_TOLERANCE`], and,
/// as COLMAP itself reads them, a quaternion of any other non-zero length is normalised too (its
/// length carries no rotation, so nothing is ambiguous); only zero and non-finite ones are refused.
#[derive(Debug, Clone, Default)]
pub struct RotationRepairs {
    repaired: usize,
    worst: Option<(f64, String)>,
}

impl RotationRepairs {
    /// The rotation to use for the matrix `m` read at `at` (the camera and line, for the warning),
    /// or why it is refused (without the place, which the caller adds to its error).
    pub fn matrix(
        &mut self,
        m: &Matrix3<f64>,
        at: impl FnOnce() -> String,
    ) -> std::result::Result<Matrix3<f64>, String> {
        let deviation = rotation_deviation(m);
        if deviation <= ROTATION_EXACT {
            return Ok(*m);
        }
        if !(deviation <= ROTATION_REPAIR_LIMIT) {
            return Err(format!(
                "the rotation is not orthonormal with determinant +1: it deviates by {deviation:.1e}, more than \
                 the {ROTATION_REPAIR_LIMIT:.0e} that limited precision explains"
            ));
        }
        self.note(deviation, at);
        Ok(orthonormalize(m))
    }

    /// The rotation of the quaternion (w, x, y, z) read at `at`, normalised, or why it is
    /// refused (a zero-length or non-finite quaternion).
    pub fn quaternion(
        &mut self,
        q: [f64; 4],
        at: impl FnOnce() -> String,
    ) -> std::result::Result<Matrix3<f64>, String> {
        let quat = Quaternion::new(q[0], q[1], q[2], q[3]);
        let n = quat.norm();
        if !n.is_finite() {
            return Err(format!("non-finite quaternion ({}, {}, {}, {})", q[0], q[1], q[2], q[3]));
        }
        if !(n > 1e-12) {
            return Err(format!("zero-length quaternion ({}, {}, {}, {})", q[0], q[1], q[2], q[3]));
        }
        self.note((n - 1.0).abs(), at);
        Ok(UnitQuaternion::from_quaternion(quat).to_rotation_matrix().into_inner())
    }

    /// Records a repaired rotation for the warning when its deviation is above the tolerance.
    fn note(&mut self, deviation: f64, at: impl FnOnce() -> String) {
        if deviation <= ROTATION_TOLERANCE {
            return;
        }
        self.repaired += 1;
        if self.worst.as_ref().is_none_or(|(w, _)| deviation > *w) {
            self.worst = Some((deviation, at()));
        }
    }

    /// How many rotations deviating by more than [`ROTATION_TOLERANCE`] were repaired.
    pub fn repaired(&self) -> usize {
        self.repaired
    }

    /// The largest deviation repaired and where it was read.
    pub fn worst(&self) -> Option<(f64, &str)> {
        self.worst.as_ref().map(|(d, at)| (*d, at.as_str()))
    }

    /// The warning for the file at `path` when any rotation was repaired: how many, the largest
    /// deviation and where.
    pub fn warning(&self, path: &Path) -> Option<String> {
        let (d, at) = self.worst()?;
        Some(format!(
            "{}: {} rotation(s) off by more than {ROTATION_TOLERANCE:.0e} (numbers written with limited precision, \
             or quaternions not of unit length) replaced by the nearest rotation; largest deviation {d:.1e} ({at})",
            path.display(),
            self.repaired
        ))
    }
}

/// Pinhole intrinsics in pixels, internal convention (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// Square pixels, principal point at the image centre (W/2, H/2).
    pub fn centred(focal: f64, width: u32, height: u32) -> Self {
        Intrinsics { fx: focal, fy: focal, cx: width as f64 / 2.0, cy: height as f64 / 2.0 }
    }
}

/// Lens distortion, applied to normalised coordinates (xₙ, yₙ) = (x/z, y/z), with r² = xₙ² + yₙ².
///
/// The formulas are COLMAP's (`src/colmap/sensor/models.h`):
/// - `Bundler`, `Radial`: x_d = xₙ (1 + k1 r² + k2 r⁴) (the two are the same model; the variant
///   records where the camera came from);
/// - `SimpleRadial`: x_d = xₙ (1 + k r²);
/// - `OpenCv`: x_d = xₙ (1 + k1 r² + k2 r⁴) + 2 p1 xₙ yₙ + p2 (r² + 2 xₙ²),
///   y_d = yₙ (1 + k1 r² + k2 r⁴) + 2 p2 xₙ yₙ + p1 (r² + 2 yₙ²).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Distortion {
    #[default]
    None,
    Bundler {
        k1: f64,
        k2: f64,
    },
    SimpleRadial {
        k: f64,
    },
    Radial {
        k1: f64,
        k2: f64,
    },
    OpenCv {
        k1: f64,
        k2: f64,
        p1: f64,
        p2: f64,
    },
}

impl Distortion {
    /// The coefficients as the general OpenCV model (k1, k2, p1, p2).
    pub fn as_opencv(&self) -> [f64; 4] {
        match *self {
            Distortion::None => [0.0; 4],
            Distortion::Bundler { k1, k2 } | Distortion::Radial { k1, k2 } => [k1, k2, 0.0, 0.0],
            Distortion::SimpleRadial { k } => [k, 0.0, 0.0, 0.0],
            Distortion::OpenCv { k1, k2, p1, p2 } => [k1, k2, p1, p2],
        }
    }

    /// True when every coefficient is zero (the identity, whatever the variant).
    pub fn is_identity(&self) -> bool {
        self.as_opencv().iter().all(|&c| c == 0.0)
    }

    /// The radial part (k1, k2) when the model has no tangential terms.
    pub fn radial_coefficients(&self) -> Option<(f64, f64)> {
        let [k1, k2, p1, p2] = self.as_opencv();
        (p1 == 0.0 && p2 == 0.0).then_some((k1, k2))
    }

    /// Distorts normalised coordinates.
    #[inline]
    pub fn distort(&self, p: [f64; 2]) -> [f64; 2] {
        if matches!(self, Distortion::None) {
            return p;
        }
        let [k1, k2, p1, p2] = self.as_opencv();
        let [x, y] = p;
        let (xx, yy, xy) = (x * x, y * y, x * y);
        let r2 = xx + yy;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
        [x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * xx), y * radial + 2.0 * p2 * xy + p1 * (r2 + 2.0 * yy)]
    }

    /// The Jacobian of [`Distortion::distort`], row-major [[dxd/dx, dxd/dy], [dyd/dx, dyd/dy]].
    fn jacobian(&self, p: [f64; 2]) -> [[f64; 2]; 2] {
        let [k1, k2, p1, p2] = self.as_opencv();
        let [x, y] = p;
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
        // d(radial)/dx = (k1 + 2 k2 r²) · 2x
        let dr = k1 + 2.0 * k2 * r2;
        let (drx, dry) = (2.0 * x * dr, 2.0 * y * dr);
        [
            [radial + x * drx + 2.0 * p1 * y + 6.0 * p2 * x, x * dry + 2.0 * p1 * x + 2.0 * p2 * y],
            [y * drx + 2.0 * p2 * y + 2.0 * p1 * x, radial + y * dry + 2.0 * p2 * x + 6.0 * p1 * y],
        ]
    }

    /// Inverts [`Distortion::distort`] by Newton's method, started at the distorted point.
    /// Returns `None` when the iteration does not converge, or converges to a root where the
    /// model has folded over (a radial factor ≤ 0 or a Jacobian with determinant ≤ 0), as beyond
    /// the radius where a negative k1 turns the image back; otherwise the residual is below
    /// 1e-12 (relative to the point's magnitude, or absolute near the centre).
    pub fn undistort(&self, d: [f64; 2]) -> Option<[f64; 2]> {
        if self.is_identity() {
            return Some(d);
        }
        if !(d[0].is_finite() && d[1].is_finite()) {
            return None;
        }
        let tol = 1e-12 * (1.0 + d[0].abs().max(d[1].abs()));
        let mut u = d;
        for _ in 0..100 {
            let f = self.distort(u);
            let (ex, ey) = (f[0] - d[0], f[1] - d[1]);
            if ex.abs().max(ey.abs()) <= tol * 1e-3 {
                break;
            }
            let j = self.jacobian(u);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if !(det.abs() > 1e-300) || !det.is_finite() {
                return None;
            }
            let sx = (j[1][1] * ex - j[0][1] * ey) / det;
            let sy = (j[0][0] * ey - j[1][0] * ex) / det;
            u = [u[0] - sx, u[1] - sy];
            if !(u[0].is_finite() && u[1].is_finite()) {
                return None;
            }
            if sx.abs().max(sy.abs()) <= 1e-16 * (1.0 + u[0].abs().max(u[1].abs())) {
                break;
            }
        }
        let f = self.distort(u);
        let err = (f[0] - d[0]).abs().max((f[1] - d[1]).abs());
        // A root where the model has folded over (negative radial factor, or a Jacobian that
        // flips orientation) is not the undistorted point.
        let [k1, k2, _, _] = self.as_opencv();
        let r2 = u[0] * u[0] + u[1] * u[1];
        let j = self.jacobian(u);
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        (err <= tol && 1.0 + k1 * r2 + k2 * r2 * r2 > 0.0 && det > 0.0).then_some(u)
    }

    fn check(&self, what: &str) -> Result<()> {
        if self.as_opencv().iter().any(|c| !c.is_finite()) {
            return Err(Error::invalid_param(what, format!("distortion coefficients must be finite: {self:?}")));
        }
        Ok(())
    }
}

/// A rigid world → camera transform: x_cam = rotation · x_world + translation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Pose { rotation: Matrix3::identity(), translation: Vector3::zeros() }
    }
}

impl Pose {
    /// From a rotation and translation (camera_from_world).
    pub fn new(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Pose { rotation, translation }
    }

    /// The pose of a camera at `centre` with world → camera rotation `rotation`: t = −R C.
    pub fn from_centre(rotation: Matrix3<f64>, centre: [f64; 3]) -> Self {
        let t = -(rotation * Vector3::from(centre));
        Pose { rotation, translation: t }
    }

    /// A camera at `centre` looking at `target`, image "up" (−Y of the camera) as close to `up`
    /// as possible (when `up` is parallel to the viewing direction, world +X is used instead).
    /// `centre` and `target` must differ, or the rotation is not finite.
    pub fn look_at(centre: [f64; 3], target: [f64; 3], up: [f64; 3]) -> Self {
        let c = Vector3::from(centre);
        let z = (Vector3::from(target) - c).normalize();
        let x = z.cross(&Vector3::from(up)).normalize();
        let x = if x.iter().all(|v| v.is_finite()) { x } else { z.cross(&Vector3::x()).normalize() };
        let y = z.cross(&x);
        let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        Pose::from_centre(r, centre)
    }

    /// Maps a world point into the camera frame.
    #[inline]
    pub fn apply(&self, p: &[f64; 3]) -> [f64; 3] {
        let v = self.rotation * Vector3::new(p[0], p[1], p[2]) + self.translation;
        [v.x, v.y, v.z]
    }

    /// The camera centre in world coordinates, C = −Rᵀ t.
    pub fn centre(&self) -> [f64; 3] {
        let c = -(self.rotation.transpose() * self.translation);
        [c.x, c.y, c.z]
    }
}

/// One camera: an image's name and size, intrinsics, distortion and pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// The image, as the file it was read from names it (a path relative to that file's folder
    /// for Bundler and MeshLab, relative to the image folder for COLMAP).
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub intrinsics: Intrinsics,
    pub distortion: Distortion,
    pub camera_from_world: Pose,
}

impl Camera {
    /// A validated camera; see [`Camera::validate`].
    pub fn new(
        name: impl Into<String>,
        width: u32,
        height: u32,
        intrinsics: Intrinsics,
        distortion: Distortion,
        camera_from_world: Pose,
    ) -> Result<Camera> {
        let c = Camera { name: name.into(), width, height, intrinsics, distortion, camera_from_world };
        c.validate()?;
        Ok(c)
    }

    /// Checks the camera: positive image size, positive finite focal lengths, finite principal
    /// point, distortion and translation, and a rotation orthonormal with determinant +1 to
    /// [`ROTATION_TOLERANCE`]. Errors are [`Error::InvalidParam`] naming the camera.
    pub fn validate(&self) -> Result<()> {
        let what = format!("camera `{}`", self.name);
        if self.width == 0 || self.height == 0 {
            return Err(Error::invalid_param(
                &what,
                format!("image size must be positive, got {}x{}", self.width, self.height),
            ));
        }
        let k = &self.intrinsics;
        if !(k.fx > 0.0 && k.fy > 0.0 && k.fx.is_finite() && k.fy.is_finite()) {
            return Err(Error::invalid_param(
                &what,
                format!("focal lengths must be positive and finite, got fx = {}, fy = {}", k.fx, k.fy),
            ));
        }
        if !(k.cx.is_finite() && k.cy.is_finite()) {
            return Err(Error::invalid_param(
                &what,
                format!("principal point must be finite, got ({}, {})", k.cx, k.cy),
            ));
        }
        self.distortion.check(&what)?;
        let pose = &self.camera_from_world;
        let deviation = rotation_deviation(&pose.rotation);
        if !(deviation <= ROTATION_TOLERANCE) {
            return Err(Error::invalid_param(
                &what,
                format!(
                    "rotation is not orthonormal with determinant +1 (to {ROTATION_TOLERANCE:.0e}): it deviates by \
                     {deviation:.1e}"
                ),
            ));
        }
        if pose.translation.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid_param(&what, "translation must be finite"));
        }
        Ok(())
    }

    /// The same camera with another distortion (for example [`Distortion::None`] to drop it).
    pub fn with_distortion(&self, distortion: Distortion) -> Camera {
        Camera { distortion, ..self.clone() }
    }

    /// Maps a world point into the camera frame (X right, Y down, Z forward).
    #[inline]
    pub fn to_camera(&self, world: [f64; 3]) -> [f64; 3] {
        self.camera_from_world.apply(&world)
    }

    /// Projects a world point to pixel coordinates (internal convention). `None` when the point
    /// is not in front of the camera (camera-space z ≤ 0) or not finite.
    #[inline]
    pub fn project(&self, world: [f64; 3]) -> Option<[f64; 2]> {
        self.project_camera_point(self.to_camera(world))
    }

    /// Projects a point given in the camera frame.
    #[inline]
    pub fn project_camera_point(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        if !(p[2] > 0.0) || !p[2].is_finite() {
            return None;
        }
        let d = self.distortion.distort([p[0] / p[2], p[1] / p[2]]);
        let k = &self.intrinsics;
        let uv = [k.fx * d[0] + k.cx, k.fy * d[1] + k.cy];
        (uv[0].is_finite() && uv[1].is_finite()).then_some(uv)
    }

    /// The undistorted normalised coordinates (x/z, y/z) of the ray through `pixel`; `None` when
    /// the distortion cannot be inverted there.
    pub fn pixel_to_normalised(&self, pixel: [f64; 2]) -> Option<[f64; 2]> {
        let k = &self.intrinsics;
        self.distortion.undistort([(pixel[0] - k.cx) / k.fx, (pixel[1] - k.cy) / k.fy])
    }

    /// The world point seen at `pixel` at camera-space depth `depth` (its z in the camera frame,
    /// not its distance). Undistortion is iterative (Newton, to 1e-12); where it does not converge
    /// (beyond the radius where the distortion model folds over) every coordinate is NaN.
    pub fn unproject(&self, pixel: [f64; 2], depth: f64) -> [f64; 3] {
        let Some(n) = self.pixel_to_normalised(pixel) else {
            return [f64::NAN; 3];
        };
        let p = Vector3::new(n[0] * depth, n[1] * depth, depth);
        let pose = &self.camera_from_world;
        let w = pose.rotation.transpose() * (p - pose.translation);
        [w.x, w.y, w.z]
    }

    /// The camera centre in world coordinates.
    pub fn centre(&self) -> [f64; 3] {
        self.camera_from_world.centre()
    }

    /// Whether any point of the axis-aligned box `[min, max]` may land in the frame: `false` only
    /// when the whole box lies behind the camera or beyond one of the frustum's side planes.
    /// Without distortion the planes pass through the frame's edges (one pixel out); with it,
    /// through the undistorted frame's extent grown by a quarter (points beyond it land outside
    /// unless the lens model folds over there). A box whose eight corners are all outside one
    /// plane is outside it whole (the half-space is convex).
    pub fn may_see_box(&self, min: [f64; 3], max: [f64; 3]) -> bool {
        let (w, h) = (self.width as f64, self.height as f64);
        let k = &self.intrinsics;
        let extent = if self.distortion.is_identity() {
            Some([(-1.0 - k.cx) / k.fx, (w + 1.0 - k.cx) / k.fx, (-1.0 - k.cy) / k.fy, (h + 1.0 - k.cy) / k.fy])
        } else {
            let border =
                [[0.0, 0.0], [w / 2.0, 0.0], [w, 0.0], [w, h / 2.0], [w, h], [w / 2.0, h], [0.0, h], [0.0, h / 2.0]];
            border
                .iter()
                .try_fold([f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY], |e, &px| {
                    let n = self.pixel_to_normalised(px)?;
                    Some([e[0].min(n[0]), e[1].max(n[0]), e[2].min(n[1]), e[3].max(n[1])])
                })
                .map(|[x0, x1, y0, y1]| {
                    let (gx, gy) = (0.25 * (x1 - x0), 0.25 * (y1 - y0));
                    [x0 - gx, x1 + gx, y0 - gy, y1 + gy]
                })
        };
        let Some([x0, x1, y0, y1]) = extent else { return true };
        // Per plane: every corner outside it so far.
        let mut outside = [true; 5];
        for corner in 0..8 {
            let pick = |axis: usize| if corner >> axis & 1 == 0 { min[axis] } else { max[axis] };
            let [x, y, z] = self.to_camera([pick(0), pick(1), pick(2)]);
            let tests = [z <= 0.0, x < x0 * z, x > x1 * z, y < y0 * z, y > y1 * z];
            for (o, t) in outside.iter_mut().zip(tests) {
                *o &= t;
            }
        }
        !outside.iter().any(|&o| o)
    }

    /// The unit viewing direction (camera +Z) in world coordinates.
    pub fn view_direction(&self) -> [f64; 3] {
        let r = &self.camera_from_world.rotation;
        [r[(2, 0)], r[(2, 1)], r[(2, 2)]]
    }

    /// The camera moved into the frame that `target_from_source` maps the world into
    /// (x' = s R x + t): centre C' = s R C + t, rotation R_cw' = R_cw Rᵀ, translation
    /// t_cw' = s t_cw − R_cw' t, intrinsics and distortion unchanged. Every transformed world
    /// point projects exactly where the original did; camera-space depths scale by s.
    pub fn transformed(&self, target_from_source: &Similarity) -> Camera {
        let s = target_from_source;
        let r = self.camera_from_world.rotation * s.rotation.transpose();
        let t = s.scale * self.camera_from_world.translation - r * s.translation;
        Camera { camera_from_world: Pose { rotation: r, translation: t }, ..self.clone() }
    }
}

/// The SfM points: a cloud (with [`Colors::Rgb8`] colours as the SfM files store them) and, per
/// point, the observations: (index into [`CameraSet::cameras`], pixel in internal convention).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SfmPoints {
    pub cloud: PointCloud,
    pub tracks: Vec<Vec<(u32, [f64; 2])>>,
}

impl SfmPoints {
    /// The colour of point `i` as 8-bit RGB (16-bit colours are rounded to 8 bits; no colours
    /// read as black, as COLMAP writes them).
    pub fn rgb8(&self, i: usize) -> [u8; 3] {
        match &self.cloud.colors {
            Some(Colors::Rgb8(c)) => c[i],
            Some(Colors::Rgb16(c)) => c[i].map(|v| ((v as u32 + 128) / 257) as u8),
            None => [0, 0, 0],
        }
    }
}

/// Cameras and, optionally, the SfM points seen by them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CameraSet {
    pub cameras: Vec<Camera>,
    pub points: Option<SfmPoints>,
}

impl CameraSet {
    /// Checks every camera and the points: one track per point, colours (if any) one per point,
    /// finite coordinates, track camera indices in range and finite pixels.
    pub fn validate(&self) -> Result<()> {
        for c in &self.cameras {
            c.validate()?;
        }
        if let Some(pts) = &self.points {
            let n = pts.cloud.points.len();
            if pts.tracks.len() != n {
                return Err(Error::invalid_param(
                    "points.tracks",
                    format!("{} tracks for {n} points", pts.tracks.len()),
                ));
            }
            if let Some(c) = &pts.cloud.colors
                && c.len() != n
            {
                return Err(Error::invalid_param("points.cloud.colors", format!("{} colours for {n} points", c.len())));
            }
            crate::cloud::validate_finite(&pts.cloud.points, "SfM points")?;
            for (i, track) in pts.tracks.iter().enumerate() {
                for &(cam, px) in track {
                    if cam as usize >= self.cameras.len() {
                        return Err(Error::invalid_param(
                            "points.tracks",
                            format!("point {i} is seen by camera {cam}, but there are {} cameras", self.cameras.len()),
                        ));
                    }
                    if !(px[0].is_finite() && px[1].is_finite()) {
                        return Err(Error::invalid_param(
                            "points.tracks",
                            format!("point {i} has a non-finite observation in camera {cam}"),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// Cameras and points moved by `target_from_source` (see [`Camera::transformed`]); track
    /// pixels are unchanged, since every point still projects where it did.
    pub fn transformed(&self, target_from_source: &Similarity) -> CameraSet {
        CameraSet {
            cameras: self.cameras.iter().map(|c| c.transformed(target_from_source)).collect(),
            points: self
                .points
                .as_ref()
                .map(|p| SfmPoints { cloud: p.cloud.transformed(target_from_source), tracks: p.tracks.clone() }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::Rng;

    fn camera(distortion: Distortion, rng: &mut Rng) -> Camera {
        let centre = (rng.direction() * rng.range(3.0, 6.0)).into();
        let pose = Pose::look_at(centre, [0.1, -0.2, 0.05], [0.0, 0.0, 1.0]);
        Camera::new("a.jpg", 640, 480, Intrinsics { fx: 700.0, fy: 690.0, cx: 322.5, cy: 237.25 }, distortion, pose)
            .unwrap()
    }

    #[test]
    fn project_unproject_all_models() {
        let mut rng = Rng::new(7);
        for d in [
            Distortion::None,
            Distortion::Bundler { k1: -0.12, k2: 0.03 },
            Distortion::SimpleRadial { k: 0.08 },
            Distortion::Radial { k1: 0.1, k2: -0.02 },
            Distortion::OpenCv { k1: -0.1, k2: 0.01, p1: 0.002, p2: -0.001 },
        ] {
            let c = camera(d, &mut rng);
            for _ in 0..200 {
                let x = [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
                let p = c.to_camera(x);
                let px = c.project(x).unwrap();
                let back = c.unproject(px, p[2]);
                for k in 0..3 {
                    assert!((back[k] - x[k]).abs() < 1e-9, "{d:?}: {back:?} vs {x:?}");
                }
            }
        }
    }

    #[test]
    fn behind_camera_is_none() {
        let mut rng = Rng::new(1);
        let c = camera(Distortion::None, &mut rng);
        let ctr = c.centre();
        let v = c.view_direction();
        assert!(c.project([ctr[0] - v[0], ctr[1] - v[1], ctr[2] - v[2]]).is_none());
        assert!(c.project(ctr).is_none());
        let front = c.project([ctr[0] + v[0], ctr[1] + v[1], ctr[2] + v[2]]).unwrap();
        assert!((front[0] - 322.5).abs() < 1e-9 && (front[1] - 237.25).abs() < 1e-9);
    }

    #[test]
    fn transformed_projects_identically() {
        let mut rng = Rng::new(3);
        let c = camera(Distortion::OpenCv { k1: -0.1, k2: 0.01, p1: 0.002, p2: -0.001 }, &mut rng);
        let s = Similarity::new(2.7, rng.rotation(), Vector3::new(1.0, -4.0, 2.5));
        let c2 = c.transformed(&s);
        c2.validate().unwrap();
        let ctr = s.apply(&c.centre());
        let ctr2 = c2.centre();
        for k in 0..3 {
            assert!((ctr[k] - ctr2[k]).abs() < 1e-9);
        }
        for _ in 0..100 {
            let x = [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
            let a = c.project(x).unwrap();
            let b = c2.project(s.apply(&x)).unwrap();
            assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9);
        }
    }

    #[test]
    fn validation_rejects_bad_cameras() {
        let mut rng = Rng::new(5);
        let good = camera(Distortion::None, &mut rng);
        let mut c = good.clone();
        c.intrinsics.fx = 0.0;
        assert!(c.validate().unwrap_err().to_string().contains("focal"));
        let mut c = good.clone();
        c.width = 0;
        assert!(c.validate().unwrap_err().to_string().contains("size"));
        let mut c = good.clone();
        c.camera_from_world.rotation[(0, 0)] += 1e-4;
        assert!(c.validate().unwrap_err().to_string().contains("orthonormal"));
        let mut c = good;
        c.camera_from_world.rotation = -c.camera_from_world.rotation;
        assert!(c.validate().is_err(), "a reflection is not a rotation");
    }

    #[test]
    fn rotation_repairs_keep_exact_snap_rounded_and_refuse_the_rest() {
        let mut rng = Rng::new(11);
        let r = rng.rotation();
        let mut repairs = RotationRepairs::default();
        // Exact to double rounding: kept bit for bit, nothing to report.
        assert_eq!(repairs.matrix(&r, || "a".into()).unwrap(), r);
        // Rounded to 6 decimals and more: the nearest rotation, reported with the largest figure.
        let rounded = r.map(|v| (v * 1e4).round() / 1e4);
        let dev = rotation_deviation(&rounded);
        assert!(dev > 1e-6 && dev < 1e-2, "{dev}");
        let fixed = repairs.matrix(&rounded, || "camera 3, line 9".into()).unwrap();
        assert!(rotation_deviation(&fixed) < 1e-14 && (fixed - r).abs().max() < 1e-3);
        let slight = r.map(|v| (v * 1e9).round() / 1e9);
        repairs.matrix(&slight, || "b".into()).unwrap();
        assert_eq!((repairs.repaired(), repairs.worst().unwrap().1), (1, "camera 3, line 9"));
        let w = repairs.warning(Path::new("x.out")).unwrap();
        assert!(w.contains("x.out") && w.contains(&format!("{dev:.1e}")) && w.contains("camera 3, line 9"), "{w}");
        // Too far, or not finite: refused with the figure.
        let mut bad = r;
        bad[(0, 1)] += 0.05;
        let e = repairs.matrix(&bad, || "c".into()).unwrap_err();
        assert!(e.contains(&format!("{:.1e}", rotation_deviation(&bad))) && e.contains("1e-2"), "{e}");
        bad[(0, 0)] = f64::NAN;
        assert!(repairs.matrix(&bad, || "d".into()).is_err());
        // Quaternions: normalised; zero-length refused.
        let q = repairs.quaternion([2.0, 0.0, 0.0, 0.0], || "e".into()).unwrap();
        assert_eq!(q, Matrix3::identity());
        assert!(repairs.quaternion([0.0; 4], || "f".into()).unwrap_err().contains("zero-length"));
        assert_eq!(RotationRepairs::default().warning(Path::new("x")), None);
    }

    #[test]
    fn undistort_fails_beyond_the_fold() {
        // x (1 + k r²) with k < 0 has its maximum at r = 1/sqrt(3|k|); beyond the maximum value
        // there is no preimage.
        let d = Distortion::SimpleRadial { k: -0.5 };
        assert!(d.undistort([2.0, 0.0]).is_none(), "{:?}", d.undistort([2.0, 0.0]));
        let u = d.undistort([0.4, 0.1]).unwrap();
        let back = d.distort(u);
        assert!((back[0] - 0.4).abs() < 1e-12 && (back[1] - 0.1).abs() < 1e-12);
    }

    #[test]
    fn a_box_is_culled_only_when_wholly_behind_or_beyond_one_side_of_the_frustum() {
        for distortion in [Distortion::None, Distortion::Radial { k1: -0.1, k2: 0.01 }] {
            let cam = Camera::new(
                "c.jpg",
                640,
                480,
                Intrinsics::centred(500.0, 640, 480),
                distortion,
                Pose::look_at([0.0, 0.0, 5.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            )
            .unwrap();
            let cube = |c: [f64; 3], r: f64| ([c[0] - r, c[1] - r, c[2] - r], [c[0] + r, c[1] + r, c[2] + r]);
            let sees = |c: [f64; 3], r: f64| {
                let (lo, hi) = cube(c, r);
                cam.may_see_box(lo, hi)
            };
            assert!(sees([0.0, 0.0, 0.0], 0.1), "{distortion:?}");
            // Straddling the camera's plane, or containing the camera: kept.
            assert!(sees([0.0, 0.0, 5.0], 1.0));
            // Behind the camera, and far to each side of the frame: culled.
            assert!(!sees([0.0, 0.0, 8.0], 0.5));
            for side in [[40.0, 0.0, 0.0], [-40.0, 0.0, 0.0], [0.0, 30.0, 0.0], [0.0, -30.0, 0.0]] {
                assert!(!sees(side, 1.0), "{side:?} {distortion:?}");
            }
            // Just past the edge (half-width 3.2 at 5 units) but reaching into the frame: kept.
            assert!(sees([3.5, 0.0, 0.0], 0.5));
            // Every point of a box that is kept or culled agrees with the projection.
            for &(c, r) in &[([3.0, 2.0, 0.0], 0.2), ([20.0, 0.0, 0.0], 0.5), ([0.0, -9.0, 1.0], 0.3)] {
                let (lo, hi) = cube(c, r);
                let any_inside = (0..27).any(|j| {
                    let p = [0, 1, 2].map(|a| lo[a] + (hi[a] - lo[a]) * ((j / 3usize.pow(a as u32)) % 3) as f64 / 2.0);
                    cam.project(p).is_some_and(|u| u[0] >= 0.0 && u[1] >= 0.0 && u[0] <= 640.0 && u[1] <= 480.0)
                });
                assert!(!any_inside || cam.may_see_box(lo, hi), "{c:?}");
            }
        }
    }
}
