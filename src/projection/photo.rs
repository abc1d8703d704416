//! Photos for colour projection: a camera and its image, kept as decoded (interleaved R, G, B
//! in 8 or 16 bits, or floats), with an optional 8-bit mask.
//!
//! Values read from an image are the source's code values scaled to 0..1 (8-bit / 255, 16-bit
//! / 65535, float as stored): **no gamma change** is applied, so an sRGB JPEG stays sRGB-encoded
//! and blending averages encoded values, as MeshLab does. Pixel coordinates are the internal
//! convention (top-left origin, pixel (col, row) centred at (col + 0.5, row + 0.5)). Keeping the
//! decoder's 8-bit buffer as it is (a 20-megapixel photo is 64 MB, not 257 MB of `f32` planes)
//! saves the conversion and most of the memory traffic of the streaming projection.

use std::path::Path;

use image::DynamicImage;

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::io::image_decode::{decode_bytes, decode_file};

/// Interleaved R, G, B values, row-major, three per pixel.
#[derive(Debug, Clone, PartialEq)]
pub enum Pixels {
    /// 8-bit code values (0..255).
    U8(Vec<u8>),
    /// 16-bit code values (0..65535).
    U16(Vec<u16>),
    /// Values in 0..1 (rendered or float images).
    F32(Vec<f32>),
}

impl Pixels {
    /// Values held (three per pixel).
    pub fn len(&self) -> usize {
        match self {
            Pixels::U8(v) => v.len(),
            Pixels::U16(v) => v.len(),
            Pixels::F32(v) => v.len(),
        }
    }

    /// True when no value is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A mask value (0..1, white = object) as the 8-bit value masks are kept in; not a number is 0.
#[inline]
pub fn mask_byte(v: f32) -> u8 {
    if v.is_nan() { 0 } else { (v.clamp(0.0, 1.0) * 255.0).round() as u8 }
}

/// A 16-bit value as the nearest 8-bit one (32768 and up → 128 and up, so a mask keeps the same
/// pixels).
#[inline]
fn byte_of_u16(v: u16) -> u8 {
    ((u32::from(v) * 255 + 32767) / 65535) as u8
}

/// Whether an 8-bit mask value keeps its pixel (≥ 128, i.e. ≥ 0.5 of full scale).
#[inline]
pub fn mask_keeps(v: u8) -> bool {
    v >= 128
}

/// An image: R, G, B in the storage it was decoded or rendered in, and an optional mask
/// (0..255, white = object; a pixel is kept at ≥ 128).
#[derive(Debug, Clone, PartialEq)]
pub struct PhotoImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Pixels,
    pub mask: Option<Vec<u8>>,
}

impl PhotoImage {
    /// A black `f32` image without a mask (for rendering).
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        PhotoImage { width, height, pixels: Pixels::F32(vec![0.0; 3 * n]), mask: None }
    }

    /// An image over interleaved 8-bit R, G, B values; an error unless there are 3 · width ·
    /// height of them.
    pub fn from_rgb8(width: u32, height: u32, rgb: Vec<u8>) -> Result<Self> {
        let img = PhotoImage { width, height, pixels: Pixels::U8(rgb), mask: None };
        img.check("image")?;
        Ok(img)
    }

    /// An image over interleaved 16-bit R, G, B values (see [`PhotoImage::from_rgb8`]).
    pub fn from_rgb16(width: u32, height: u32, rgb: Vec<u16>) -> Result<Self> {
        let img = PhotoImage { width, height, pixels: Pixels::U16(rgb), mask: None };
        img.check("image")?;
        Ok(img)
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// True for a 0-pixel image.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bits per channel of the storage: 8, 16 or 32 (float).
    pub fn bits_per_channel(&self) -> u32 {
        match self.pixels {
            Pixels::U8(_) => 8,
            Pixels::U16(_) => 16,
            Pixels::F32(_) => 32,
        }
    }

    /// Sets pixel (col, row) from values in 0..1 (rounded to the nearest code value for 8- and
    /// 16-bit storage).
    #[inline]
    pub fn set(&mut self, col: u32, row: u32, rgb: [f32; 3]) {
        let i = 3 * (row as usize * self.width as usize + col as usize);
        match &mut self.pixels {
            Pixels::U8(p) => {
                for c in 0..3 {
                    p[i + c] = (rgb[c].clamp(0.0, 1.0) * 255.0).round() as u8;
                }
            }
            Pixels::U16(p) => {
                for c in 0..3 {
                    p[i + c] = (rgb[c].clamp(0.0, 1.0) * 65535.0).round() as u16;
                }
            }
            Pixels::F32(p) => p[i..i + 3].copy_from_slice(&rgb),
        }
    }

    /// Pixel (col, row), values in 0..1.
    #[inline]
    pub fn get(&self, col: u32, row: u32) -> [f32; 3] {
        let i = 3 * (row as usize * self.width as usize + col as usize);
        match &self.pixels {
            Pixels::U8(p) => [p[i] as f32 / 255.0, p[i + 1] as f32 / 255.0, p[i + 2] as f32 / 255.0],
            Pixels::U16(p) => [p[i] as f32 / 65535.0, p[i + 1] as f32 / 65535.0, p[i + 2] as f32 / 65535.0],
            Pixels::F32(p) => [p[i], p[i + 1], p[i + 2]],
        }
    }

    /// The image as 8-bit RGB (rounded to the nearest code value), e.g. to save a render.
    pub fn to_rgb8(&self) -> image::RgbImage {
        let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        let raw = match &self.pixels {
            Pixels::U8(p) => p.clone(),
            Pixels::U16(p) => p.iter().map(|&v| byte_of_u16(v)).collect(),
            Pixels::F32(p) => p.iter().map(|&v| q(v)).collect(),
        };
        image::RgbImage::from_raw(self.width, self.height, raw).expect("checked size")
    }

    /// Sets the mask from values in 0..1 (one per pixel; see [`mask_byte`]).
    pub fn set_mask_f32(&mut self, mask: &[f32]) {
        self.mask = Some(mask.iter().map(|&v| mask_byte(v)).collect());
    }

    /// Checks that the pixels (and the mask) hold width × height values.
    pub fn check(&self, what: &str) -> Result<()> {
        let n = self.len();
        if self.pixels.len() != 3 * n {
            return Err(Error::invalid_param(
                what,
                format!(
                    "image holds {} values, {}x{} RGB pixels need {}",
                    self.pixels.len(),
                    self.width,
                    self.height,
                    3 * n
                ),
            ));
        }
        if let Some(m) = &self.mask
            && m.len() != n
        {
            return Err(Error::invalid_param(
                what,
                format!("mask holds {} values, the image is {}x{}", m.len(), self.width, self.height),
            ));
        }
        Ok(())
    }

    /// Bilinear colour (0..1) at the internal pixel coordinates (x, y); `None` outside [0, W] ×
    /// [0, H] (edges are clamped within the image, so the outer half-pixel replicates the
    /// border).
    #[inline]
    pub fn sample(&self, pixel: [f64; 2]) -> Option<[f32; 3]> {
        let (w, h) = (self.width as usize, self.height as usize);
        let s = BilinearTaps::new(w, h, pixel)?;
        Some(match &self.pixels {
            Pixels::U8(p) => [0, 1, 2].map(|c| s.apply_by(|i| p[3 * i + c] as f32) * (1.0 / 255.0)),
            Pixels::U16(p) => [0, 1, 2].map(|c| s.apply_by(|i| p[3 * i + c] as f32) * (1.0 / 65535.0)),
            Pixels::F32(p) => [0, 1, 2].map(|c| s.apply_by(|i| p[3 * i + c])),
        })
    }

    /// A mask with no edge: `Some(true)` when every pixel is object, `Some(false)` when none is;
    /// `None` for a mask with an edge, or no mask.
    pub fn mask_without_edge(&self) -> Option<bool> {
        let mask = self.mask.as_ref()?;
        let (any, all) = mask.iter().fold((false, true), |(a, b), &v| (a || mask_keeps(v), b && mask_keeps(v)));
        (!any || all).then_some(all)
    }

    /// Bilinear mask value (0..1) at (x, y); 1 where there is no mask, `None` outside the image.
    #[inline]
    pub fn sample_mask(&self, pixel: [f64; 2]) -> Option<f32> {
        let s = BilinearTaps::new(self.width as usize, self.height as usize, pixel)?;
        Some(self.mask.as_ref().map_or(1.0, |m| s.apply_by(|i| m[i] as f32) * (1.0 / 255.0)))
    }

    /// Decodes an image file (PNG, JPEG or TIFF; 8 or 16 bit, or float). An alpha channel becomes
    /// the mask. Errors name the file.
    pub fn load(path: &Path) -> Result<PhotoImage> {
        Ok(PhotoImage::from_decoded(decode_file(path)?))
    }

    /// [`PhotoImage::load`] on an image file held in memory; `path` is named in errors.
    pub fn parse(bytes: &[u8], path: &Path) -> Result<PhotoImage> {
        Ok(PhotoImage::from_decoded(decode_bytes(bytes, path)?))
    }

    fn from_decoded(img: DynamicImage) -> PhotoImage {
        let (width, height) = (img.width(), img.height());
        let has_alpha = img.color().has_alpha();
        let bits = img.color().bits_per_pixel() / u16::from(img.color().channel_count());
        let take_alpha = |a: Vec<u8>| has_alpha.then_some(a);
        let (pixels, mask) = match img {
            // The common JPEG case: the decoder's buffer as it is.
            DynamicImage::ImageRgb8(buf) => (Pixels::U8(buf.into_raw()), None),
            DynamicImage::ImageRgb16(buf) => (Pixels::U16(buf.into_raw()), None),
            img if bits == 8 => {
                let buf = img.to_rgba8();
                let rgb = buf.pixels().flat_map(|p| [p[0], p[1], p[2]]).collect();
                (Pixels::U8(rgb), take_alpha(buf.pixels().map(|p| p[3]).collect()))
            }
            img if bits == 16 => {
                let buf = img.to_rgba16();
                let rgb = buf.pixels().flat_map(|p| [p[0], p[1], p[2]]).collect();
                let alpha = buf.pixels().map(|p| byte_of_u16(p[3])).collect();
                (Pixels::U16(rgb), take_alpha(alpha))
            }
            img => {
                let buf = img.to_rgba32f();
                let rgb = buf.pixels().flat_map(|p| [p[0], p[1], p[2]]).collect();
                (Pixels::F32(rgb), take_alpha(buf.pixels().map(|p| mask_byte(p[3])).collect()))
            }
        };
        PhotoImage { width, height, pixels, mask }
    }
}

/// Reads a mask file (any format the image loader reads; its luminance, or alpha when it has
/// one, as 8-bit values, white = object).
pub fn load_mask(path: &Path) -> Result<(u32, u32, Vec<u8>)> {
    Ok(mask_of(decode_file(path)?))
}

/// [`load_mask`] on a mask file held in memory; `path` is named in errors.
pub fn parse_mask(bytes: &[u8], path: &Path) -> Result<(u32, u32, Vec<u8>)> {
    Ok(mask_of(decode_bytes(bytes, path)?))
}

fn mask_of(img: DynamicImage) -> (u32, u32, Vec<u8>) {
    let (w, h) = (img.width(), img.height());
    let vals: Vec<u8> = match img {
        DynamicImage::ImageLuma8(buf) => buf.into_raw(),
        img if img.color().has_alpha() => img.to_luma_alpha32f().pixels().map(|p| mask_byte(p[1])).collect(),
        img => img.to_luma32f().pixels().map(|p| mask_byte(p[0])).collect(),
    };
    (w, h, vals)
}

/// The four taps and weights of a bilinear sample (clamp-to-edge).
#[derive(Debug, Clone, Copy)]
pub(crate) struct BilinearTaps {
    idx: [usize; 4],
    w: [f32; 4],
}

impl BilinearTaps {
    /// `None` outside [0, W] × [0, H] or for a non-finite pixel.
    #[inline]
    pub(crate) fn new(width: usize, height: usize, pixel: [f64; 2]) -> Option<Self> {
        Self::new_mapped(width, height, pixel, |c, r| Some(r * width + c))
    }

    /// Like [`BilinearTaps::new`], with each tap's (column, row) mapped to an index by `index`
    /// (a store of blocks), `None` when a tap is not stored.
    #[inline]
    pub(crate) fn new_mapped(
        width: usize,
        height: usize,
        pixel: [f64; 2],
        index: impl Fn(usize, usize) -> Option<usize>,
    ) -> Option<Self> {
        let [x, y] = pixel;
        if !(x >= 0.0 && y >= 0.0 && x <= width as f64 && y <= height as f64) || width == 0 || height == 0 {
            return None;
        }
        let cx = (x - 0.5).clamp(0.0, (width - 1) as f64);
        let cy = (y - 0.5).clamp(0.0, (height - 1) as f64);
        // cx, cy ≥ 0: truncation is the floor, without a libm call.
        let c0 = (cx as usize).min(width.saturating_sub(2));
        let r0 = (cy as usize).min(height.saturating_sub(2));
        let c1 = (c0 + 1).min(width - 1);
        let r1 = (r0 + 1).min(height - 1);
        let fx = (cx - c0 as f64) as f32;
        let fy = (cy - r0 as f64) as f32;
        Some(BilinearTaps {
            idx: [index(c0, r0)?, index(c1, r0)?, index(c0, r1)?, index(c1, r1)?],
            w: [(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy],
        })
    }

    #[inline]
    pub(crate) fn apply(&self, plane: &[f32]) -> f32 {
        let mut s = 0.0;
        for k in 0..4 {
            s += self.w[k] * plane[self.idx[k]];
        }
        s
    }

    /// The same sample over any plane type, `value(i)` giving the i-th value.
    #[inline]
    pub(crate) fn apply_by(&self, value: impl Fn(usize) -> f32) -> f32 {
        let mut s = 0.0;
        for k in 0..4 {
            s += self.w[k] * value(self.idx[k]);
        }
        s
    }
}

/// A photo: its camera and its image (the image's size must equal the camera's).
#[derive(Debug, Clone, PartialEq)]
pub struct Photo {
    pub camera: Camera,
    pub image: PhotoImage,
}

impl Photo {
    /// Pairs a camera with an image; an error naming both sizes when they differ.
    pub fn new(camera: Camera, image: PhotoImage) -> Result<Photo> {
        let p = Photo { camera, image };
        p.validate()?;
        Ok(p)
    }

    /// The same photo with no mask (for comparing a run with masks against one without).
    pub fn without_mask(&self) -> Photo {
        let mut p = self.clone();
        p.image.mask = None;
        p
    }

    /// Checks the camera, the image's pixels, and that the sizes agree.
    pub fn validate(&self) -> Result<()> {
        self.camera.validate()?;
        let what = format!("photo `{}`", self.camera.name);
        if self.image.width != self.camera.width || self.image.height != self.camera.height {
            return Err(Error::invalid_param(
                &what,
                format!(
                    "image is {}x{} but its camera is {}x{}",
                    self.image.width, self.image.height, self.camera.width, self.camera.height
                ),
            ));
        }
        self.image.check(&what)
    }

    /// Loads the image file at `path` for `camera`. Errors name the file; a size that differs
    /// from the camera's is [`Error::Parse`] naming the file and both sizes.
    pub fn load(camera: Camera, path: &Path) -> Result<Photo> {
        let image = PhotoImage::load(path)?;
        if image.width != camera.width || image.height != camera.height {
            return Err(Error::parse(
                path,
                format!(
                    "image is {}x{} but camera `{}` is {}x{}",
                    image.width, image.height, camera.name, camera.width, camera.height
                ),
            ));
        }
        Photo::new(camera, image)
    }

    /// Replaces the mask with the one in `path` (it overrides any alpha); an error when its size
    /// differs from the photo's.
    pub fn load_mask(&mut self, path: &Path) -> Result<()> {
        let (w, h, m) = load_mask(path)?;
        if w != self.image.width || h != self.image.height {
            return Err(Error::parse(
                path,
                format!(
                    "mask is {w}x{h} but photo `{}` is {}x{}",
                    self.camera.name, self.image.width, self.image.height
                ),
            ));
        }
        self.image.mask = Some(m);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_uses_pixel_centres() {
        let mut im = PhotoImage::new(2, 1);
        im.set(0, 0, [0.0, 0.0, 0.0]);
        im.set(1, 0, [1.0, 1.0, 1.0]);
        assert_eq!(im.sample([0.5, 0.5]).unwrap()[0], 0.0);
        assert_eq!(im.sample([1.5, 0.5]).unwrap()[0], 1.0);
        assert!((im.sample([1.0, 0.5]).unwrap()[0] - 0.5).abs() < 1e-6);
        assert_eq!(im.sample([0.1, 0.9]).unwrap()[0], 0.0);
        assert_eq!(im.sample([2.0, 1.0]).unwrap()[0], 1.0);
        assert!(im.sample([2.01, 0.5]).is_none());
        assert!(im.sample([-0.01, 0.5]).is_none());
    }
}
