//! MATLAB's `rgb2ycbcr` (ITU-R BT.601 studio swing) for floating-point RGB in 0..1, the colour
//! space in which the paper compares blocks (`algorithms.md` §5.1).
//!
//! The offsets (16, 128, 128)/255 are dropped: every cost subtracts the block means, so only the
//! matrix (and with it the channels' relative scaling, Y 219 versus Cb and Cr 224) matters.

/// Rows Y, Cb, Cr; columns R, G, B; divided by 255 as MATLAB does for double input.
pub const YCBCR_FROM_RGB: [[f32; 3]; 3] = [
    [65.481 / 255.0, 128.553 / 255.0, 24.966 / 255.0],
    [-37.797 / 255.0, -74.203 / 255.0, 112.0 / 255.0],
    [112.0 / 255.0, -93.786 / 255.0, -18.214 / 255.0],
];

/// (Y, Cb, Cr) without the offsets of `rgb` in 0..1.
#[inline]
pub fn ycbcr(rgb: [f32; 3]) -> [f32; 3] {
    let m = &YCBCR_FROM_RGB;
    [
        m[0][0] * rgb[0] + m[0][1] * rgb[1] + m[0][2] * rgb[2],
        m[1][0] * rgb[0] + m[1][1] * rgb[1] + m[1][2] * rgb[2],
        m[2][0] * rgb[0] + m[2][1] * rgb[1] + m[2][2] * rgb[2],
    ]
}

/// MATLAB's full `rgb2ycbcr` for double input (with the offsets), for checks against its tables.
pub fn rgb2ycbcr_matlab(rgb: [f32; 3]) -> [f32; 3] {
    let y = ycbcr(rgb);
    [y[0] + 16.0 / 255.0, y[1] + 128.0 / 255.0, y[2] + 128.0 / 255.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_matlab_for_black_white_and_primaries() {
        let to8 = |c: [f32; 3]| rgb2ycbcr_matlab(c).map(|v| (v * 255.0).round() as i32);
        assert_eq!(to8([0.0; 3]), [16, 128, 128]);
        assert_eq!(to8([1.0; 3]), [235, 128, 128]);
        // MATLAB: rgb2ycbcr(uint8([255 0 0])) = [81 90 240]; green [145 54 34]; blue [41 240 110].
        assert_eq!(to8([1.0, 0.0, 0.0]), [81, 90, 240]);
        assert_eq!(to8([0.0, 1.0, 0.0]), [145, 54, 34]);
        assert_eq!(to8([0.0, 0.0, 1.0]), [41, 240, 110]);
    }
}
