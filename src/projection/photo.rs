//! Photos for colour projection: a camera and its image as planar `f32` channels.
//!
//! Values are the source's code values scaled to 0..1 (8-bit / 255, 16-bit / 65535, float as
//! stored): **no gamma change** is applied, so an sRGB JPEG stays sRGB-encoded and blending
//! averages encoded values, as MeshLab does. Pixel coordinates are the internal convention
//! (top-left origin, pixel (col, row) centred at (col + 0.5, row + 0.5)).

use std::path::Path;

use image::{DynamicImage, ImageReader};

use crate::camera::Camera;
use crate::error::{Error, Result};

/// An image as planar R, G, B channels in 0..1, row-major, with an optional mask plane
/// (0..1, white = object).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarImage {
    pub width: u32,
    pub height: u32,
    pub r: Vec<f32>,
    pub g: Vec<f32>,
    pub b: Vec<f32>,
    pub mask: Option<Vec<f32>>,
}

impl PlanarImage {
    /// A black image without a mask.
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        PlanarImage { width, height, r: vec![0.0; n], g: vec![0.0; n], b: vec![0.0; n], mask: None }
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// True for a 0-pixel image.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Sets pixel (col, row).
    #[inline]
    pub fn set(&mut self, col: u32, row: u32, rgb: [f32; 3]) {
        let i = row as usize * self.width as usize + col as usize;
        self.r[i] = rgb[0];
        self.g[i] = rgb[1];
        self.b[i] = rgb[2];
    }

    /// Pixel (col, row).
    #[inline]
    pub fn get(&self, col: u32, row: u32) -> [f32; 3] {
        let i = row as usize * self.width as usize + col as usize;
        [self.r[i], self.g[i], self.b[i]]
    }

    /// Checks that the planes (and the mask) have width × height values.
    pub fn check(&self, what: &str) -> Result<()> {
        let n = self.len();
        if self.r.len() != n || self.g.len() != n || self.b.len() != n {
            return Err(Error::invalid_param(
                what,
                format!("image planes do not hold {}x{} values", self.width, self.height),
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

    /// Bilinear colour at the internal pixel coordinates (x, y); `None` outside [0, W] × [0, H]
    /// (edges are clamped within the image, so the outer half-pixel replicates the border).
    #[inline]
    pub fn sample(&self, pixel: [f64; 2]) -> Option<[f32; 3]> {
        let (w, h) = (self.width as usize, self.height as usize);
        let s = BilinearTaps::new(w, h, pixel)?;
        Some([s.apply(&self.r), s.apply(&self.g), s.apply(&self.b)])
    }

    /// Bilinear mask value at (x, y); 1 where there is no mask, `None` outside the image.
    #[inline]
    pub fn sample_mask(&self, pixel: [f64; 2]) -> Option<f32> {
        let s = BilinearTaps::new(self.width as usize, self.height as usize, pixel)?;
        Some(self.mask.as_ref().map_or(1.0, |m| s.apply(m)))
    }

    /// Decodes an image file (PNG, JPEG or TIFF; 8 or 16 bit, or float). An alpha channel becomes
    /// the mask. Errors name the file.
    pub fn load(path: &Path) -> Result<PlanarImage> {
        let img = decode(path)?;
        let (width, height) = (img.width(), img.height());
        let n = width as usize * height as usize;
        let mut out = PlanarImage::new(width, height);
        let has_alpha = img.color().has_alpha();
        let mut mask = if has_alpha { vec![0.0f32; n] } else { Vec::new() };
        let bits = img.color().bits_per_pixel() / u16::from(img.color().channel_count());
        match (bits, &img) {
            // The common JPEG case, without an RGBA copy of the image.
            (_, DynamicImage::ImageRgb8(buf)) => {
                for (i, p) in buf.as_raw().chunks_exact(3).enumerate() {
                    out.r[i] = p[0] as f32 / 255.0;
                    out.g[i] = p[1] as f32 / 255.0;
                    out.b[i] = p[2] as f32 / 255.0;
                }
            }
            (8, _) => {
                let buf = img.to_rgba8();
                for (i, p) in buf.pixels().enumerate() {
                    out.r[i] = p[0] as f32 / 255.0;
                    out.g[i] = p[1] as f32 / 255.0;
                    out.b[i] = p[2] as f32 / 255.0;
                    if has_alpha {
                        mask[i] = p[3] as f32 / 255.0;
                    }
                }
            }
            (16, _) => {
                let buf = img.to_rgba16();
                for (i, p) in buf.pixels().enumerate() {
                    out.r[i] = p[0] as f32 / 65535.0;
                    out.g[i] = p[1] as f32 / 65535.0;
                    out.b[i] = p[2] as f32 / 65535.0;
                    if has_alpha {
                        mask[i] = p[3] as f32 / 65535.0;
                    }
                }
            }
            _ => {
                let buf = img.to_rgba32f();
                for (i, p) in buf.pixels().enumerate() {
                    out.r[i] = p[0];
                    out.g[i] = p[1];
                    out.b[i] = p[2];
                    if has_alpha {
                        mask[i] = p[3].clamp(0.0, 1.0);
                    }
                }
            }
        }
        if has_alpha {
            out.mask = Some(mask);
        }
        Ok(out)
    }
}

/// Reads a mask file (any format the image loader reads; its luminance, or alpha when it has
/// one, scaled to 0..1, white = object).
pub fn load_mask(path: &Path) -> Result<(u32, u32, Vec<f32>)> {
    let img = decode(path)?;
    let (w, h) = (img.width(), img.height());
    let vals: Vec<f32> = if img.color().has_alpha() {
        img.to_luma_alpha32f().pixels().map(|p| p[1].clamp(0.0, 1.0)).collect()
    } else {
        img.to_luma32f().pixels().map(|p| p[0].clamp(0.0, 1.0)).collect()
    };
    Ok((w, h, vals))
}

fn decode(path: &Path) -> Result<DynamicImage> {
    let reader = ImageReader::open(path).map_err(|e| Error::io(path, e))?;
    let reader = reader.with_guessed_format().map_err(|e| Error::io(path, e))?;
    reader.decode().map_err(|e| Error::parse(path, format!("cannot decode image: {e}")))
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
        let [x, y] = pixel;
        if !(x >= 0.0 && y >= 0.0 && x <= width as f64 && y <= height as f64) || width == 0 || height == 0 {
            return None;
        }
        let cx = (x - 0.5).clamp(0.0, (width - 1) as f64);
        let cy = (y - 0.5).clamp(0.0, (height - 1) as f64);
        let c0 = (cx.floor() as usize).min(width.saturating_sub(2));
        let r0 = (cy.floor() as usize).min(height.saturating_sub(2));
        let c1 = (c0 + 1).min(width - 1);
        let r1 = (r0 + 1).min(height - 1);
        let fx = (cx - c0 as f64) as f32;
        let fy = (cy - r0 as f64) as f32;
        Some(BilinearTaps {
            idx: [r0 * width + c0, r0 * width + c1, r1 * width + c0, r1 * width + c1],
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
    pub image: PlanarImage,
}

impl Photo {
    /// Pairs a camera with an image; an error naming both sizes when they differ.
    pub fn new(camera: Camera, image: PlanarImage) -> Result<Photo> {
        let p = Photo { camera, image };
        p.validate()?;
        Ok(p)
    }

    /// Checks the camera, the image planes, and that the sizes agree.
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
        let image = PlanarImage::load(path)?;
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
        let mut im = PlanarImage::new(2, 1);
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
