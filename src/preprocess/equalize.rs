//! HSV V-channel histogram equalisation, as MATLAB's `rgb2hsv` → `histeq(V)` → `hsv2rgb`.
//!
//! - V = max(R, G, B); hue and saturation are kept. For the hexcone model, `hsv2rgb(H, S, V')` is
//!   `V'/V · (R, G, B)` exactly, so the colour is rescaled rather than sent through a round trip
//!   (a black pixel, V = 0, has S = 0 and becomes the grey V').
//! - `histeq` without a target count uses a flat target of [`EqualizeParams::levels`] = 64 bins
//!   over an input histogram of [`EqualizeParams::bins`] = 256 bins (bin = round(V · 255), for 8-
//!   and 16-bit photos alike, as MATLAB bins the double V of `rgb2hsv`). Each input bin k goes to
//!   the first output level j whose target cumulative count reaches the input cumulative count
//!   less half of bin k's own count (MATLAB's tolerance; none for the first and last bins). The
//!   output V therefore takes at most 64 values, j / 63.
//! - With a mask the histogram counts object pixels only (mask ≥ 50 %), so a large backdrop does
//!   not decide the tone curve. The same mapping is then applied to the **whole** image by default
//!   ([`Background::SameMapping`]): one tone curve per photo, no seam along the silhouette for
//!   the feature detector to find. [`Background::Keep`] leaves background pixels as they were.
//! - 8-bit photos stay 8-bit, 16-bit stay 16-bit (the colour keeps its 16-bit precision; only V
//!   is quantised), float stays float; alpha is kept.
//!
//! The copies feed SfM only: a tone curve per photo breaks colour consistency between photos, so
//! colour projection uses the (calibrated) originals.

use std::path::{Path, PathBuf};

use image::{DynamicImage, GenericImageView, GrayImage, ImageBuffer, Pixel, Primitive};
use rayon::prelude::*;

use super::batch::{BatchOutput, run_batch};
use super::{decode_photo_with_metadata, masks};
use crate::error::{Error, Result};

/// What happens to the pixels outside the mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Background {
    /// The object's tone curve is applied to every pixel.
    #[default]
    SameMapping,
    /// Background pixels are copied unchanged.
    Keep,
}

/// Parameters of the equalisation (the defaults are MATLAB's `histeq(I)`).
#[derive(Debug, Clone, PartialEq)]
pub struct EqualizeParams {
    /// Output levels of V (the flat target histogram's bins); MATLAB: 64.
    pub levels: usize,
    /// Bins of the input histogram of V; MATLAB: 256.
    pub bins: usize,
    /// Pixels outside the mask (without a mask every pixel is object).
    pub background: Background,
}

impl Default for EqualizeParams {
    fn default() -> Self {
        EqualizeParams { levels: 64, bins: 256, background: Background::SameMapping }
    }
}

impl EqualizeParams {
    /// Checks the level and bin counts.
    pub fn validate(&self) -> Result<()> {
        if !(2..=65536).contains(&self.levels) {
            return Err(Error::invalid_param("levels", format!("{} is not in 2..=65536", self.levels)));
        }
        if !(2..=65536).contains(&self.bins) {
            return Err(Error::invalid_param("bins", format!("{} is not in 2..=65536", self.bins)));
        }
        Ok(())
    }
}

/// The histeq transformation: for every input bin, the output V in 0..1.
///
/// `hist[k]` counts the pixels in input bin k. `None` when the histogram is empty.
pub fn histeq_mapping(hist: &[u64], levels: usize) -> Option<Vec<f64>> {
    let total: u64 = hist.iter().sum();
    if total == 0 || levels < 2 {
        return None;
    }
    let n = hist.len();
    let total_f = total as f64;
    // MATLAB rejects a level when cumd - cum + tol < -numel·sqrt(eps).
    let slack = total_f * f64::EPSILON.sqrt();
    let mut cum = 0u64;
    let mut mapping = Vec::with_capacity(n);
    let mut j = 1usize; // 1-based output level; monotone in k, so the search resumes.
    for (k, &count) in hist.iter().enumerate() {
        cum += count;
        let tol = if k == 0 || k == n - 1 { 0.0 } else { count as f64 / 2.0 };
        let need = cum as f64 - tol - slack;
        while j < levels && (j as f64) * total_f / (levels as f64) < need {
            j += 1;
        }
        mapping.push((j - 1) as f64 / (levels - 1) as f64);
    }
    Some(mapping)
}

/// Equalises V with the default parameters; see [`equalize_v_with`].
pub fn equalize_v(img: &DynamicImage, mask: Option<&GrayImage>) -> Result<DynamicImage> {
    equalize_v_with(img, mask, &EqualizeParams::default())
}

/// Equalises the V channel of `img` (the histogram over the pixels where `mask` ≥ 128 when a mask
/// is given). The result has the input's pixel type. Errors: a mask of another size than the
/// image, a mask with no object pixel, invalid parameters.
pub fn equalize_v_with(img: &DynamicImage, mask: Option<&GrayImage>, params: &EqualizeParams) -> Result<DynamicImage> {
    params.validate()?;
    if let Some(m) = mask
        && m.dimensions() != img.dimensions()
    {
        return Err(Error::invalid_param(
            "mask",
            format!("mask is {}x{} but the image is {}x{}", m.width(), m.height(), img.width(), img.height()),
        ));
    }
    let mask = mask.map(|m| m.as_raw().as_slice());
    let out = match img {
        DynamicImage::ImageLuma8(b) => DynamicImage::ImageLuma8(equalize_buffer(b, mask, params)?),
        DynamicImage::ImageLumaA8(b) => DynamicImage::ImageLumaA8(equalize_buffer(b, mask, params)?),
        DynamicImage::ImageRgb8(b) => DynamicImage::ImageRgb8(equalize_buffer(b, mask, params)?),
        DynamicImage::ImageRgba8(b) => DynamicImage::ImageRgba8(equalize_buffer(b, mask, params)?),
        DynamicImage::ImageLuma16(b) => DynamicImage::ImageLuma16(equalize_buffer(b, mask, params)?),
        DynamicImage::ImageLumaA16(b) => DynamicImage::ImageLumaA16(equalize_buffer(b, mask, params)?),
        DynamicImage::ImageRgb16(b) => DynamicImage::ImageRgb16(equalize_buffer(b, mask, params)?),
        DynamicImage::ImageRgba16(b) => DynamicImage::ImageRgba16(equalize_buffer(b, mask, params)?),
        DynamicImage::ImageRgb32F(b) => DynamicImage::ImageRgb32F(equalize_buffer(b, mask, params)?),
        DynamicImage::ImageRgba32F(b) => DynamicImage::ImageRgba32F(equalize_buffer(b, mask, params)?),
        other => DynamicImage::ImageRgba32F(equalize_buffer(&other.to_rgba32f(), mask, params)?),
    };
    Ok(out)
}

/// A channel type: its value scaled to 0..1 and back.
trait Channel: Primitive + Send + Sync {
    fn unit(self) -> f64;
    fn from_unit(v: f64) -> Self;
}

impl Channel for u8 {
    fn unit(self) -> f64 {
        self as f64 / 255.0
    }
    fn from_unit(v: f64) -> Self {
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    }
}

impl Channel for u16 {
    fn unit(self) -> f64 {
        self as f64 / 65535.0
    }
    fn from_unit(v: f64) -> Self {
        (v.clamp(0.0, 1.0) * 65535.0).round() as u16
    }
}

impl Channel for f32 {
    fn unit(self) -> f64 {
        (self as f64).clamp(0.0, 1.0)
    }
    fn from_unit(v: f64) -> Self {
        v as f32
    }
}

fn equalize_buffer<P>(
    img: &ImageBuffer<P, Vec<P::Subpixel>>,
    mask: Option<&[u8]>,
    params: &EqualizeParams,
) -> Result<ImageBuffer<P, Vec<P::Subpixel>>>
where
    P: Pixel + Send + Sync,
    P::Subpixel: Channel,
{
    let colour = P::CHANNEL_COUNT.min(3) as usize; // grey: 1, RGB(A): 3
    let stride = P::CHANNEL_COUNT as usize;
    let bin_of = |v: f64| ((v * (params.bins - 1) as f64).round() as usize).min(params.bins - 1);
    let value = |px: &[P::Subpixel]| px[..colour].iter().fold(0.0f64, |m, &c| m.max(c.unit()));
    let raw = img.as_raw();
    let is_object = |i: usize| mask.is_none_or(|m| m[i] >= 128);

    // The histogram, in row chunks summed in order (integer counts: thread-independent anyway).
    let width = img.width() as usize;
    let row_len = width * stride;
    let hist = raw
        .par_chunks(row_len.max(1))
        .enumerate()
        .map(|(row, px_row)| {
            let mut h = vec![0u64; params.bins];
            for (c, px) in px_row.chunks_exact(stride).enumerate() {
                if is_object(row * width + c) {
                    h[bin_of(value(px))] += 1;
                }
            }
            h
        })
        .reduce(
            || vec![0u64; params.bins],
            |mut a, b| {
                a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
                a
            },
        );
    let mapping = histeq_mapping(&hist, params.levels).ok_or_else(|| {
        Error::invalid_param("mask", "the mask has no object pixel (nothing to build a histogram of)")
    })?;

    let mut out = img.clone();
    out.par_chunks_mut(row_len.max(1)).enumerate().for_each(|(row, px_row)| {
        for (c, px) in px_row.chunks_exact_mut(stride).enumerate() {
            if params.background == Background::Keep && !is_object(row * width + c) {
                continue;
            }
            let v = value(px);
            let v_new = mapping[bin_of(v)];
            if v > 0.0 {
                let scale = v_new / v;
                for ch in &mut px[..colour] {
                    *ch = P::Subpixel::from_unit(ch.unit() * scale);
                }
            } else {
                for ch in &mut px[..colour] {
                    *ch = P::Subpixel::from_unit(v_new);
                }
            }
        }
    });
    Ok(out)
}

/// Equalises every photo into `out_dir` under its own file name and format (a JPEG stays a JPEG,
/// at quality 95; a 16-bit PNG or TIFF stays 16-bit), EXIF and ICC carried over for JPEG and PNG
/// (SfM reads the focal length from EXIF). With `masks_dir`, each photo's mask is the file there
/// with the photo's stem, and the histogram counts the object only.
///
/// Returns the written paths in input order. All or nothing: on any error (a missing or
/// wrongly-sized mask, an undecodable photo) no output file is left. `progress(done, total)` is
/// called from worker threads.
pub fn equalize_folder(
    photos: &[PathBuf],
    masks_dir: Option<&Path>,
    out_dir: &Path,
    params: &EqualizeParams,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<PathBuf>> {
    params.validate()?;
    if photos.is_empty() {
        return Err(Error::invalid_param("photos", "no photos given"));
    }
    // Every mask is found before any work starts, so a missing one fails fast.
    let mask_paths = match masks_dir {
        Some(dir) => Some(masks::find_masks(photos, dir)?),
        None => None,
    };
    let work = |i: usize, photo: &Path| -> Result<BatchOutput> {
        let (img, metadata) = decode_photo_with_metadata(photo)?;
        let mask = match &mask_paths {
            Some(paths) => Some(masks::load_mask(&paths[i], (img.width(), img.height()), photo)?),
            None => None,
        };
        let image = equalize_v_with(&img, mask.as_ref(), params).map_err(|e| match (&e, &mask_paths) {
            (Error::InvalidParam { reason, .. }, Some(paths)) => Error::parse(&paths[i], reason.clone()),
            _ => e,
        })?;
        Ok(BatchOutput { image, metadata })
    };
    let same_name = |p: &Path| PathBuf::from(p.file_name().unwrap_or_default());
    run_batch(photos, out_dir, &same_name, &work, progress)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{Rgb, RgbImage};

    #[test]
    fn uniform_levels_map_to_uniform_levels() {
        // 64 equally filled bins spread over 0, 1/63, ..., 1.
        let mut hist = vec![0u64; 256];
        for i in 0..64 {
            hist[i * 4] = 10;
        }
        let m = histeq_mapping(&hist, 64).unwrap();
        for i in 0..64 {
            assert!((m[i * 4] - i as f64 / 63.0).abs() < 1e-12, "bin {}: {}", i * 4, m[i * 4]);
        }
        // The mapping is monotone over every bin, used or not.
        assert!(m.windows(2).all(|w| w[0] <= w[1]));
        assert!(histeq_mapping(&[0; 256], 64).is_none());
    }

    #[test]
    fn black_becomes_the_grey_of_its_new_value_and_hue_is_kept() {
        let mut img = RgbImage::new(4, 1);
        img.put_pixel(0, 0, Rgb([0, 0, 0]));
        img.put_pixel(1, 0, Rgb([100, 50, 25]));
        img.put_pixel(2, 0, Rgb([200, 100, 50]));
        img.put_pixel(3, 0, Rgb([250, 250, 250]));
        let out = equalize_v(&DynamicImage::ImageRgb8(img), None).unwrap().to_rgb8();
        let p = out.get_pixel(0, 0);
        assert!(p[0] == p[1] && p[1] == p[2]);
        let q = out.get_pixel(2, 0);
        // Ratios kept (to rounding): 4:2:1.
        assert!((q[0] as f64 / q[2] as f64 - 4.0).abs() < 0.2, "{q:?}");
    }

    #[test]
    fn a_mask_of_the_wrong_size_is_an_error() {
        let img = DynamicImage::ImageRgb8(RgbImage::new(4, 3));
        let err = equalize_v(&img, Some(&GrayImage::new(3, 4))).unwrap_err();
        assert!(err.to_string().contains("3x4"), "{err}");
        let err = equalize_v(&img, Some(&GrayImage::new(4, 3))).unwrap_err();
        assert!(err.to_string().contains("no object pixel"), "{err}");
    }
}
