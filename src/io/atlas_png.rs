//! A texture atlas encoded as PNG, at its own bit depth or reduced to 8 bits: what the OBJ
//! writer puts beside its `.mtl` and the glTF writer embeds.

use crate::error::{Error, Result};
use crate::io::textured_mesh::{Atlas, AtlasPixels};

/// The PNG's bits per channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PngDepth {
    /// The atlas's own depth: 8 bits for `Rgb8`, 16 for `Rgb16`.
    Keep,
    /// 8 bits always (`Rgb16` values are rounded to the nearest 8-bit value, `v / 257`).
    Eight,
}

/// Encodes atlas `index` of a mesh as an RGB PNG; `index` only names it in errors.
pub fn encode_atlas_png(atlas: &Atlas, index: usize, depth: PngDepth) -> Result<Vec<u8>> {
    let bad = |reason: String| Error::invalid_param(format!("atlases[{index}]"), reason);
    let (w, h) = (atlas.width, atlas.height);
    if w == 0 || h == 0 {
        return Err(bad(format!("{w} x {h} texels: an atlas needs at least one texel")));
    }
    let want = w as usize * h as usize * 3;
    let image = match (&atlas.pixels, depth) {
        (AtlasPixels::Rgb8(p), _) if p.len() == want => image::DynamicImage::ImageRgb8(
            image::RgbImage::from_raw(w, h, p.clone()).ok_or_else(|| bad("size".into()))?,
        ),
        (AtlasPixels::Rgb16(p), PngDepth::Keep) if p.len() == want => image::DynamicImage::ImageRgb16(
            image::ImageBuffer::from_raw(w, h, p.clone()).ok_or_else(|| bad("size".into()))?,
        ),
        (AtlasPixels::Rgb16(p), PngDepth::Eight) if p.len() == want => {
            let eight = p.iter().map(|&v| to_eight_bits(v)).collect();
            image::DynamicImage::ImageRgb8(image::RgbImage::from_raw(w, h, eight).ok_or_else(|| bad("size".into()))?)
        }
        (AtlasPixels::Rgb8(p), _) => return Err(bad(format!("{} values for {w} x {h} texels", p.len()))),
        (AtlasPixels::Rgb16(p), _) => return Err(bad(format!("{} values for {w} x {h} texels", p.len()))),
    };
    let mut bytes = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| bad(format!("cannot be encoded as PNG: {e}")))?;
    Ok(bytes)
}

/// The nearest 8-bit value of a 16-bit one (65535 / 255 = 257 exactly).
pub fn to_eight_bits(v: u16) -> u8 {
    ((v as u32 + 128) / 257) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sixteen_bits_round_to_the_nearest_eight_bit_value() {
        for e in 0..=255u16 {
            assert_eq!(to_eight_bits(e * 257), e as u8);
        }
        assert_eq!(to_eight_bits(128), 0);
        assert_eq!(to_eight_bits(129), 1);
        assert_eq!(to_eight_bits(65535 - 128), 255);
    }

    #[test]
    fn png_keeps_or_reduces_the_depth() {
        let a = Atlas { width: 2, height: 1, pixels: AtlasPixels::Rgb16(vec![0, 257, 65535, 1000, 2000, 3000]) };
        let keep = image::load_from_memory(&encode_atlas_png(&a, 0, PngDepth::Keep).unwrap()).unwrap();
        assert_eq!(keep.to_rgb16().into_raw(), vec![0, 257, 65535, 1000, 2000, 3000]);
        assert!(matches!(keep, image::DynamicImage::ImageRgb16(_)));
        let eight = image::load_from_memory(&encode_atlas_png(&a, 0, PngDepth::Eight).unwrap()).unwrap();
        assert!(matches!(eight, image::DynamicImage::ImageRgb8(_)));
        assert_eq!(eight.to_rgb8().into_raw(), vec![0, 1, 255, 4, 8, 12]);
        let short = Atlas { width: 2, height: 2, pixels: AtlasPixels::Rgb8(vec![0; 3]) };
        let e = encode_atlas_png(&short, 3, PngDepth::Keep).unwrap_err().to_string();
        assert!(e.contains("atlases[3]") && e.contains("3 values for 2 x 2"), "{e}");
    }
}
