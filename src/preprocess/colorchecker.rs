//! The X-Rite ColorChecker Classic (24 patches): names and reference colours.
//!
//! Source of the values: X-Rite's published CIE L*a*b* (D50 illuminant, 2° observer) data for
//! ColorChecker Classic charts manufactured after November 2014 (the formulation change of that
//! date; the same values appear as "ColorChecker24 - After November 2014" in the colour-science
//! Python package). Charts made earlier differ by up to about 2 ΔE00 on some patches; a lab that
//! measured its own chart with a spectrophotometer can give those values in the chart JSON
//! (`reference_lab_d50`).
//!
//! Patch order is X-Rite's numbering 1–24: row by row from the top-left with the chart upright
//! (the brown "dark skin" patch top-left, the grey row at the bottom, white at its left).

use super::color_space::LabD50;

/// Number of patches.
pub const N_PATCHES: usize = 24;

/// Columns and rows of the chart.
pub const COLUMNS: usize = 6;
pub const ROWS: usize = 4;

/// Patch names in X-Rite order.
pub const NAMES: [&str; N_PATCHES] = [
    "dark skin",
    "light skin",
    "blue sky",
    "foliage",
    "blue flower",
    "bluish green",
    "orange",
    "purplish blue",
    "moderate red",
    "purple",
    "yellow green",
    "orange yellow",
    "blue",
    "green",
    "red",
    "yellow",
    "magenta",
    "cyan",
    "white 9.5",
    "neutral 8",
    "neutral 6.5",
    "neutral 5",
    "neutral 3.5",
    "black 2",
];

/// X-Rite's L*a*b* D50 values (post-November-2014 charts), in patch order.
pub const LAB_D50: [[f64; 3]; N_PATCHES] = [
    [37.54, 14.37, 14.92],
    [64.66, 19.27, 17.50],
    [49.32, -3.82, -22.54],
    [43.46, -12.74, 22.72],
    [54.94, 9.61, -24.79],
    [70.48, -32.26, -0.37],
    [62.73, 35.83, 56.50],
    [39.43, 10.75, -45.17],
    [50.57, 48.64, 16.67],
    [30.10, 22.54, -20.87],
    [71.77, -24.13, 58.19],
    [71.51, 18.24, 67.37],
    [28.37, 15.42, -49.80],
    [54.38, -39.72, 32.27],
    [42.43, 51.05, 28.62],
    [81.80, 2.67, 80.41],
    [50.63, 51.28, -14.12],
    [49.57, -29.71, -28.32],
    [95.19, -1.03, 2.93],
    [81.29, -0.57, 0.44],
    [66.89, -0.75, -0.06],
    [50.76, -0.13, 0.14],
    [35.63, -0.46, -0.48],
    [20.64, 0.07, -0.46],
];

/// The reference values as linear sRGB (Bradford D50 → D65, not clamped: the cyan patch lies
/// just outside the sRGB gamut, so its red is slightly negative).
pub fn linear_srgb() -> [[f64; 3]; N_PATCHES] {
    let conv = LabD50::new();
    LAB_D50.map(|lab| conv.to_linear_srgb(lab))
}

/// "5 (blue flower)": a patch named for messages, from its 0-based index.
pub fn describe(index: usize) -> String {
    match NAMES.get(index) {
        Some(name) => format!("{} ({name})", index + 1),
        None => format!("{}", index + 1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preprocess::color_space::linear_to_srgb;

    #[test]
    fn srgb_values_are_the_familiar_ones() {
        // 8-bit sRGB of the post-2014 values, worked out apart from this code (a plain script:
        // Bradford D50 → D65, the IEC 61966-2-1 matrix and curve). Widely quoted tables such as
        // white (243, 243, 242) are of the pre-2014 charts: the post-2014 white has b* = 2.93 and
        // is visibly yellower (blue 235).
        let rgb = linear_srgb();
        let enc = |i: usize| rgb[i].map(|c| (linear_to_srgb(c.max(0.0)) * 255.0).round());
        for (i, expected) in [
            (0, [116.0, 79.0, 65.0]),
            (14, [178.0, 54.0, 57.0]),
            (18, [241.0, 242.0, 235.0]),
            (21, [121.0, 121.0, 121.0]),
            (23, [50.0, 50.0, 50.0]),
        ] {
            let got = enc(i);
            for k in 0..3 {
                assert!((got[k] - expected[k]).abs() <= 1.0, "patch {}: {got:?} vs {expected:?}", describe(i));
            }
        }
        // Every patch but cyan is inside the sRGB gamut.
        for (i, c) in rgb.iter().enumerate() {
            let inside = c.iter().all(|&v| (0.0..=1.0).contains(&v));
            assert_eq!(inside, i != 17, "patch {}: {c:?}", describe(i));
        }
    }
}
