//! Similarity transforms x' = s R x + t, and their row-major forms for the C ABI and JSON.

use nalgebra::{Matrix3, Vector3};

/// A similarity `x_to = scale * rotation * x_from + translation`.
///
/// Named by the frames it maps between at each use (`target_from_source`), so that
/// composition reads right to left: `a_from_c = a_from_b.compose(&b_from_c)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    pub scale: f64,
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Default for Similarity {
    fn default() -> Self {
        Self::identity()
    }
}

impl Similarity {
    /// The identity.
    pub fn identity() -> Self {
        Similarity { scale: 1.0, rotation: Matrix3::identity(), translation: Vector3::zeros() }
    }

    /// From parts.
    pub fn new(scale: f64, rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Similarity { scale, rotation, translation }
    }

    /// Applies the transform to a point.
    #[inline]
    pub fn apply(&self, p: &[f64; 3]) -> [f64; 3] {
        let v = self.scale * (self.rotation * Vector3::new(p[0], p[1], p[2])) + self.translation;
        [v.x, v.y, v.z]
    }

    /// The inverse: x = R^T (x' - t) / s.
    pub fn inverse(&self) -> Self {
        let rt = self.rotation.transpose();
        let inv_s = 1.0 / self.scale;
        Similarity { scale: inv_s, rotation: rt, translation: -(rt * self.translation) * inv_s }
    }

    /// `self ∘ other`: applies `other` first, then `self`.
    pub fn compose(&self, other: &Similarity) -> Self {
        Similarity {
            scale: self.scale * other.scale,
            rotation: self.rotation * other.rotation,
            translation: self.scale * (self.rotation * other.translation) + self.translation,
        }
    }

    /// The 4x4 homogeneous matrix, row-major: the top-left block is s R.
    pub fn to_row_major_4x4(&self) -> [f64; 16] {
        let sr = self.rotation * self.scale;
        let t = self.translation;
        [
            sr[(0, 0)],
            sr[(0, 1)],
            sr[(0, 2)],
            t.x,
            sr[(1, 0)],
            sr[(1, 1)],
            sr[(1, 2)],
            t.y,
            sr[(2, 0)],
            sr[(2, 1)],
            sr[(2, 2)],
            t.z,
            0.0,
            0.0,
            0.0,
            1.0,
        ]
    }

    /// Splits a row-major 4x4 homogeneous matrix into scale, rotation and translation.
    /// Returns `None` when the top-left block is not a positive multiple of a rotation
    /// (to 1e-6 relative) or the last row is not (0, 0, 0, 1).
    pub fn from_row_major_4x4(m: &[f64; 16]) -> Option<Self> {
        if m.iter().any(|v| !v.is_finite()) {
            return None;
        }
        if m[12].abs() > 1e-12 || m[13].abs() > 1e-12 || m[14].abs() > 1e-12 || (m[15] - 1.0).abs() > 1e-12 {
            return None;
        }
        let sr = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
        Self::from_scaled_rotation(&sr, Vector3::new(m[3], m[7], m[11]))
    }

    /// From row-major rotation rows (which must be orthonormal with det +1, to 1e-6).
    pub fn from_parts_row_major(scale: f64, rotation_rows: &[[f64; 3]; 3], translation: &[f64; 3]) -> Option<Self> {
        let r = Matrix3::from_fn(|i, j| rotation_rows[i][j]);
        if !(scale.is_finite() && scale > 0.0 && is_rotation(&r, 1e-6)) || translation.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(Similarity::new(scale, r, Vector3::from(*translation)))
    }

    fn from_scaled_rotation(sr: &Matrix3<f64>, t: Vector3<f64>) -> Option<Self> {
        let det = sr.determinant();
        if !(det > 0.0) {
            return None;
        }
        let s = det.cbrt();
        let r = sr / s;
        if !is_rotation(&r, 1e-6) {
            return None;
        }
        Some(Similarity::new(s, orthonormalize(&r), t))
    }

    /// Rotation as rows, for JSON and the C ABI.
    pub fn rotation_rows(&self) -> [[f64; 3]; 3] {
        let r = &self.rotation;
        [[r[(0, 0)], r[(0, 1)], r[(0, 2)]], [r[(1, 0)], r[(1, 1)], r[(1, 2)]], [r[(2, 0)], r[(2, 1)], r[(2, 2)]]]
    }
}

/// True when `r` is orthonormal with determinant +1, to `tol`.
pub fn is_rotation(r: &Matrix3<f64>, tol: f64) -> bool {
    let e = r.transpose() * r - Matrix3::identity();
    r.iter().all(|v| v.is_finite()) && e.abs().max() <= tol && (r.determinant() - 1.0).abs() <= tol
}

/// The nearest rotation to `m` (polar decomposition by SVD).
pub fn orthonormalize(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v_t"));
    let mut d = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    u * d * vt
}

/// Angle of a rotation matrix in radians, robust near 0 and pi (atan2 of the skew and
/// symmetric parts, where acos of the trace would lose precision or return NaN).
pub fn rotation_angle(r: &Matrix3<f64>) -> f64 {
    let r = orthonormalize(r);
    let skew = Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]);
    (0.5 * skew.norm()).atan2(0.5 * (r.trace() - 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn inverse_and_compose_round_trip() {
        let r = Rotation3::from_euler_angles(0.3, -1.2, 2.0).into_inner();
        let a = Similarity::new(2.5, r, Vector3::new(1.0, -2.0, 3.0));
        let p = [0.3, 0.7, -1.1];
        let q = a.inverse().apply(&a.apply(&p));
        for k in 0..3 {
            assert!((q[k] - p[k]).abs() < 1e-12);
        }
        let id = a.compose(&a.inverse());
        assert!((id.scale - 1.0).abs() < 1e-12 && id.translation.norm() < 1e-12);
        let m = a.to_row_major_4x4();
        let b = Similarity::from_row_major_4x4(&m).unwrap();
        assert!((b.scale - 2.5).abs() < 1e-12);
        assert!((b.rotation - r).abs().max() < 1e-12);
        assert_eq!(m[3], 1.0);
        assert_eq!(m[7], -2.0);
    }

    #[test]
    fn rotation_angle_is_exact_at_the_ends() {
        assert_eq!(rotation_angle(&Matrix3::identity()), 0.0);
        let half = Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI).into_inner();
        assert!((rotation_angle(&half) - std::f64::consts::PI).abs() < 1e-12);
        let small = Rotation3::from_axis_angle(&Vector3::x_axis(), 1e-9).into_inner();
        assert!((rotation_angle(&small) - 1e-9).abs() < 1e-18);
    }

    #[test]
    fn rejects_non_similarity() {
        let mut m = Similarity::identity().to_row_major_4x4();
        m[1] = 0.5; // shear
        assert!(Similarity::from_row_major_4x4(&m).is_none());
        let mut m = Similarity::identity().to_row_major_4x4();
        m[0] = -1.0; // reflection
        assert!(Similarity::from_row_major_4x4(&m).is_none());
    }
}
