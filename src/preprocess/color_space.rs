//! Colour spaces for the chart fit and the automatic masks: the sRGB transfer curve, linear sRGB
//! ↔ CIE XYZ, Bradford chromatic adaptation between D65 and D50, and CIE L*a*b*.
//!
//! Conventions: RGB and XYZ are in 0..1 (Y = 1 for the reference white); L* is 0..100.
//! The sRGB primaries and white are those of IEC 61966-2-1 (x, y: R 0.64 0.33, G 0.30 0.60,
//! B 0.15 0.06, D65 0.3127 0.3290); the RGB → XYZ matrix is derived from them here rather than
//! typed in, so that white (1, 1, 1) maps to the D65 white exactly. D50 is the ICC profile
//! connection space white (0.96422, 1, 0.82521), the white X-Rite's L*a*b* values refer to.

use nalgebra::{Matrix3, Vector3};

/// The D50 white (ICC PCS), XYZ with Y = 1.
pub const D50_WHITE: [f64; 3] = [0.96422, 1.0, 0.82521];

/// The D65 white from its IEC 61966-2-1 chromaticity (0.3127, 0.3290), XYZ with Y = 1.
pub fn d65_white() -> [f64; 3] {
    xy_to_xyz(0.3127, 0.3290)
}

fn xy_to_xyz(x: f64, y: f64) -> [f64; 3] {
    [x / y, 1.0, (1.0 - x - y) / y]
}

/// The sRGB decoding curve (IEC 61966-2-1): encoded value in 0..1 to linear light.
#[inline]
pub fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

/// The sRGB encoding curve: linear light to the encoded value (not clamped; negative in,
/// negative out, mirrored).
#[inline]
pub fn linear_to_srgb(l: f64) -> f64 {
    if l.abs() <= 0.0031308 { 12.92 * l } else { l.signum() * (1.055 * l.abs().powf(1.0 / 2.4) - 0.055) }
}

/// Linear sRGB → XYZ (D65), derived from the IEC 61966-2-1 primaries and white.
pub fn linear_srgb_to_xyz_d65() -> Matrix3<f64> {
    let p = [xy_to_xyz(0.64, 0.33), xy_to_xyz(0.30, 0.60), xy_to_xyz(0.15, 0.06)];
    let primaries = Matrix3::from_columns(&[Vector3::from(p[0]), Vector3::from(p[1]), Vector3::from(p[2])]);
    let white = Vector3::from(d65_white());
    let s = primaries.try_inverse().expect("sRGB primaries are independent") * white;
    primaries * Matrix3::from_diagonal(&s)
}

/// The Bradford cone-response matrix (Lam 1985, as used by ICC and Lindbloom).
fn bradford() -> Matrix3<f64> {
    Matrix3::new(0.8951, 0.2664, -0.1614, -0.7502, 1.7135, 0.0367, 0.0389, -0.0685, 1.0296)
}

/// Bradford chromatic adaptation from the white `from` to the white `to` (both XYZ).
pub fn bradford_adaptation(from: [f64; 3], to: [f64; 3]) -> Matrix3<f64> {
    let m = bradford();
    let s = m * Vector3::from(from);
    let d = m * Vector3::from(to);
    let scale = Matrix3::from_diagonal(&Vector3::new(d[0] / s[0], d[1] / s[1], d[2] / s[2]));
    m.try_inverse().expect("Bradford is invertible") * scale * m
}

/// XYZ → CIE L*a*b* relative to `white`.
pub fn xyz_to_lab(xyz: [f64; 3], white: [f64; 3]) -> [f64; 3] {
    let f = |t: f64| {
        const D: f64 = 6.0 / 29.0;
        if t > D * D * D { t.cbrt() } else { t / (3.0 * D * D) + 4.0 / 29.0 }
    };
    let (fx, fy, fz) = (f(xyz[0] / white[0]), f(xyz[1] / white[1]), f(xyz[2] / white[2]));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// CIE L*a*b* relative to `white` → XYZ.
pub fn lab_to_xyz(lab: [f64; 3], white: [f64; 3]) -> [f64; 3] {
    let finv = |u: f64| {
        const D: f64 = 6.0 / 29.0;
        if u > D { u * u * u } else { 3.0 * D * D * (u - 4.0 / 29.0) }
    };
    let fy = (lab[0] + 16.0) / 116.0;
    let fx = fy + lab[1] / 500.0;
    let fz = fy - lab[2] / 200.0;
    [white[0] * finv(fx), white[1] * finv(fy), white[2] * finv(fz)]
}

/// Conversions between linear sRGB and L*a*b* D50 (Bradford), precomputed.
#[derive(Debug, Clone)]
pub struct LabD50 {
    rgb_to_xyz_d50: Matrix3<f64>,
    xyz_d50_to_rgb: Matrix3<f64>,
}

impl Default for LabD50 {
    fn default() -> Self {
        Self::new()
    }
}

impl LabD50 {
    pub fn new() -> Self {
        let rgb_to_xyz_d50 = bradford_adaptation(d65_white(), D50_WHITE) * linear_srgb_to_xyz_d65();
        let xyz_d50_to_rgb = rgb_to_xyz_d50.try_inverse().expect("invertible");
        LabD50 { rgb_to_xyz_d50, xyz_d50_to_rgb }
    }

    /// Linear sRGB (D65) → L*a*b* D50.
    pub fn from_linear_srgb(&self, rgb: [f64; 3]) -> [f64; 3] {
        let xyz = self.rgb_to_xyz_d50 * Vector3::from(rgb);
        xyz_to_lab([xyz[0], xyz[1], xyz[2]], D50_WHITE)
    }

    /// L*a*b* D50 → linear sRGB (D65), not clamped: a colour outside the sRGB gamut has a
    /// component below 0 or above 1.
    pub fn to_linear_srgb(&self, lab: [f64; 3]) -> [f64; 3] {
        let rgb = self.xyz_d50_to_rgb * Vector3::from(lab_to_xyz(lab, D50_WHITE));
        [rgb[0], rgb[1], rgb[2]]
    }
}

/// Linear sRGB → L*a*b* relative to D65 (no adaptation), for colour distances inside one photo.
#[derive(Debug, Clone)]
pub struct LabD65 {
    rgb_to_xyz: Matrix3<f64>,
    white: [f64; 3],
}

impl Default for LabD65 {
    fn default() -> Self {
        Self::new()
    }
}

impl LabD65 {
    pub fn new() -> Self {
        LabD65 { rgb_to_xyz: linear_srgb_to_xyz_d65(), white: d65_white() }
    }

    /// Linear sRGB → L*a*b* D65.
    pub fn from_linear_srgb(&self, rgb: [f64; 3]) -> [f64; 3] {
        let xyz = self.rgb_to_xyz * Vector3::from(rgb);
        xyz_to_lab([xyz[0], xyz[1], xyz[2]], self.white)
    }
}

/// A table of `srgb_to_linear` for every code value of a `bits`-bit channel (8 or 16).
pub fn decode_table(bits: u32) -> Vec<f32> {
    let max = ((1u32 << bits) - 1) as f64;
    (0..=(1u32 << bits) - 1).map(|v| srgb_to_linear(v as f64 / max) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_matrix_matches_the_published_one() {
        // IEC 61966-2-1 (rounded to 4 decimals there).
        let m = linear_srgb_to_xyz_d65();
        let published = Matrix3::new(0.4124, 0.3576, 0.1805, 0.2126, 0.7152, 0.0722, 0.0193, 0.1192, 0.9505);
        assert!((m - published).abs().max() < 1e-4, "{m}");
    }

    #[test]
    fn white_is_white_in_both_labs() {
        let lab = LabD50::new().from_linear_srgb([1.0, 1.0, 1.0]);
        assert!((lab[0] - 100.0).abs() < 1e-9 && lab[1].abs() < 1e-9 && lab[2].abs() < 1e-9, "{lab:?}");
        let lab = LabD65::new().from_linear_srgb([1.0, 1.0, 1.0]);
        assert!((lab[0] - 100.0).abs() < 1e-9 && lab[1].abs() < 1e-9 && lab[2].abs() < 1e-9, "{lab:?}");
    }

    #[test]
    fn bradford_d65_to_d50_matches_lindbloom() {
        // Lindbloom's Bradford D65 → D50 matrix (his D65 white is 0.95047, 1, 1.08883).
        let m = bradford_adaptation([0.95047, 1.0, 1.08883], D50_WHITE);
        let published = Matrix3::new(
            1.0478112, 0.0228866, -0.0501270, 0.0295424, 0.9904844, -0.0170491, -0.0092345, 0.0150436, 0.7521316,
        );
        assert!((m - published).abs().max() < 1e-6, "{m}");
    }

    #[test]
    fn lab_round_trips() {
        let conv = LabD50::new();
        for rgb in [[0.2, 0.5, 0.9], [0.001, 0.0005, 0.002], [1.0, 0.0, 0.0], [0.5, 0.5, 0.5]] {
            let back = conv.to_linear_srgb(conv.from_linear_srgb(rgb));
            for k in 0..3 {
                assert!((back[k] - rgb[k]).abs() < 1e-12, "{rgb:?} -> {back:?}");
            }
        }
        for c in [0.0, 0.02, 0.3, 1.0] {
            assert!((linear_to_srgb(srgb_to_linear(c)) - c).abs() < 1e-12);
        }
        // The IEC curve's two pieces meet only to about 1e-7 at the break point.
        assert!((linear_to_srgb(srgb_to_linear(0.04045)) - 0.04045).abs() < 1e-6);
    }

    #[test]
    fn mid_grey_has_the_known_lightness() {
        // sRGB 119/255 is close to L* = 50 (a well-known figure: 18 % grey is L* 49.5 at 118).
        let l = LabD65::new().from_linear_srgb([srgb_to_linear(119.0 / 255.0); 3])[0];
        assert!((l - 50.0).abs() < 0.5, "{l}");
    }
}
