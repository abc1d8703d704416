//! Background masks: the user's own (matched to photos by file stem) and automatic ones for
//! photos taken on a plain backdrop. White (255) = object, black (0) = background.
//!
//! The automatic mask, every parameter taken from the photo itself:
//! 1. The backdrop, in CIE L*a*b* (D65), is a quadratic surface per channel over the image (light
//!    falling off towards the corners), fitted by least squares to a ring of pixels along the
//!    image border ([`AutoMaskParams::border_fraction`] of the shorter side wide), then refitted
//!    without the ring pixels that stand out (an object running off the image).
//! 2. Each pixel's distance to the backdrop under it: Euclidean L*a*b*, with ΔL* weighted by
//!    [`AutoMaskParams::shadow_lightness_weight`] (0.5) where the pixel is darker than the
//!    backdrop, since shadows darken a backdrop but keep its chromaticity.
//! 3. The threshold is Otsu's on the histogram of log distances, ln(1 + d / d0) with d0 the
//!    border ring's median distance (at least 1 ΔE): the backdrop's distances form a narrow,
//!    noise-scale cluster while the object's spread over decades, and on a linear scale Otsu
//!    drags the threshold into the object. It is never below the backdrop's own spread: the
//!    ring's median distance plus [`AutoMaskParams::noise_sigmas`] robust standard deviations
//!    (1.4826 · MAD). [`AutoMaskParams::threshold`] overrides both.
//! 4. Opening, then closing, with a disc of [`AutoMaskParams::radius_fraction`] of the image
//!    diagonal (at least [`AutoMaskParams::min_radius_px`]); the largest 8-connected component is
//!    kept and its holes are filled.
//!
//! Measured on rendered vases (a glazed object with a band close to the backdrop, a lighting
//! gradient, a soft shadow, sensor noise, anti-aliased edges) on white, black and blue backdrops
//! at 640x480 and 480x360, as PNG and as JPEG at quality 90 and 75: IoU mean 0.981, min 0.963
//! (`tests/preprocess.rs`). Edges cost the most: at this size one pixel along the outline is about
//! 1 % of IoU, and JPEG's chroma blocks bleed a pixel or two.

use std::path::{Path, PathBuf};

use image::{DynamicImage, GenericImageView, GrayImage};
use rayon::prelude::*;

use super::batch::{BatchOutput, run_batch};
use super::color_space::{LabD65, decode_table};
use super::morphology::{self, BinaryImage};
use super::{PhotoMetadata, RgbCodes, decode_photo, photo_size};
use crate::error::{Error, Result};

/// The mask file of every photo in `masks_dir`, matched by file stem (`IMG_0012.png` for
/// `IMG_0012.JPG`), as colour projection matches them. An error names the first photo without one.
pub fn find_masks(photos: &[PathBuf], masks_dir: &Path) -> Result<Vec<PathBuf>> {
    if !masks_dir.is_dir() {
        return Err(Error::io(masks_dir, std::io::Error::new(std::io::ErrorKind::NotFound, "no such mask folder")));
    }
    photos.iter().map(|p| crate::io::photo_files::mask_path(masks_dir, p)).collect()
}

/// Reads a mask (its alpha when it has one, else its luminance; 8-bit, 255 = object) and checks
/// that it is `size` (the size of `photo`); errors name the mask file.
pub fn load_mask(path: &Path, size: (u32, u32), photo: &Path) -> Result<GrayImage> {
    let img = decode_photo(path)?;
    if img.dimensions() != size {
        return Err(Error::parse(
            path,
            format!("mask is {}x{} but photo {} is {}x{}", img.width(), img.height(), photo.display(), size.0, size.1),
        ));
    }
    Ok(if img.color().has_alpha() {
        let la = img.to_luma_alpha8();
        GrayImage::from_raw(la.width(), la.height(), la.pixels().map(|p| p[1]).collect()).expect("one value per pixel")
    } else {
        img.to_luma8()
    })
}

/// Parameters of the automatic mask.
#[derive(Debug, Clone, PartialEq)]
pub struct AutoMaskParams {
    /// Width of the border ring that samples the backdrop, as a fraction of the shorter side
    /// (at least one pixel).
    pub border_fraction: f64,
    /// Weight of ΔL* for pixels darker than the backdrop (1: plain ΔE76; below 1 forgives
    /// shadows, which darken the backdrop but keep its chromaticity).
    pub shadow_lightness_weight: f64,
    /// The threshold is at least the border's median distance plus this many robust σ.
    pub noise_sigmas: f64,
    /// A fixed distance threshold (ΔE) instead of the automatic one.
    pub threshold: Option<f64>,
    /// Radius of the opening/closing disc, as a fraction of the image diagonal (0: no opening or
    /// closing).
    pub radius_fraction: f64,
    /// The smallest radius in pixels (sensor noise and JPEG blocks are pixel-scale, whatever the
    /// image size).
    pub min_radius_px: f64,
    /// Keep only the largest connected component.
    pub keep_largest: bool,
    /// Fill holes in the object.
    pub fill_holes: bool,
}

impl Default for AutoMaskParams {
    fn default() -> Self {
        AutoMaskParams {
            border_fraction: 0.02,
            shadow_lightness_weight: 0.5,
            noise_sigmas: 5.0,
            threshold: None,
            radius_fraction: 0.002,
            min_radius_px: 2.0,
            keep_largest: true,
            fill_holes: true,
        }
    }
}

impl AutoMaskParams {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<()> {
        if !(self.border_fraction > 0.0 && self.border_fraction < 0.5) {
            return Err(Error::invalid_param(
                "border_fraction",
                format!("{} is not in (0, 0.5)", self.border_fraction),
            ));
        }
        if !(self.shadow_lightness_weight >= 0.0 && self.shadow_lightness_weight <= 1.0) {
            return Err(Error::invalid_param(
                "shadow_lightness_weight",
                format!("{} is not in [0, 1]", self.shadow_lightness_weight),
            ));
        }
        if !(self.noise_sigmas >= 0.0 && self.noise_sigmas.is_finite()) {
            return Err(Error::invalid_param("noise_sigmas", format!("{} is not ≥ 0", self.noise_sigmas)));
        }
        if let Some(t) = self.threshold
            && !(t > 0.0 && t.is_finite())
        {
            return Err(Error::invalid_param("threshold", format!("{t} is not > 0")));
        }
        if !(self.min_radius_px >= 0.0 && self.min_radius_px.is_finite()) {
            return Err(Error::invalid_param("min_radius_px", format!("{} is not ≥ 0", self.min_radius_px)));
        }
        if !(self.radius_fraction >= 0.0 && self.radius_fraction < 0.5) {
            return Err(Error::invalid_param(
                "radius_fraction",
                format!("{} is not in [0, 0.5)", self.radius_fraction),
            ));
        }
        Ok(())
    }
}

/// An automatic mask and the figures it was made from.
#[derive(Debug, Clone)]
pub struct AutoMask {
    /// 255 = object.
    pub mask: GrayImage,
    /// The backdrop colour at the image centre, L*a*b* D65.
    pub backdrop_lab: [f64; 3],
    /// The threshold used (ΔE).
    pub threshold: f64,
    /// Otsu's threshold and the backdrop-noise floor it was compared with.
    pub otsu_threshold: f64,
    pub noise_threshold: f64,
    /// The fraction of the border ring farther than the threshold from the backdrop (large when
    /// the object runs off the image or the backdrop is not plain).
    pub border_object_fraction: f64,
    /// The fraction of the image marked object.
    pub object_fraction: f64,
}

/// The automatic mask of a photo on a plain backdrop (see the module notes). An empty mask (the
/// photo has nothing that stands out from the backdrop) is returned as such, with
/// `object_fraction` 0.
pub fn auto_mask(img: &DynamicImage, params: &AutoMaskParams) -> Result<AutoMask> {
    params.validate()?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Err(Error::invalid_param("image", "the image is empty"));
    }
    let codes = RgbCodes::of(img);
    let table = decode_table(codes.bits());
    let lab = LabD65::new();
    let lab_of = |i: usize| {
        let c = codes.get(i);
        lab.from_linear_srgb([table[c[0] as usize] as f64, table[c[1] as usize] as f64, table[c[2] as usize] as f64])
    };
    let band = ((params.border_fraction * w.min(h) as f64).round() as usize).clamp(1, w.min(h).div_ceil(2));
    let in_border = |i: usize| {
        let (c, r) = (i % w, i / w);
        c < band || r < band || c + band >= w || r + band >= h
    };

    // 1. The backdrop: per L*a*b* channel, a quadratic surface over the image (even lighting
    //    falls off smoothly towards the corners), fitted by least squares to the border ring, then
    //    refitted without the ring pixels that stand out (an object touching the border).
    let border: Vec<usize> = (0..w * h).filter(|&i| in_border(i)).collect();
    let border_lab: Vec<[f64; 3]> = border.par_iter().map(|&i| lab_of(i)).collect();
    let basis = |i: usize| {
        let x = 2.0 * ((i % w) as f64 + 0.5) / w as f64 - 1.0;
        let y = 2.0 * ((i / w) as f64 + 0.5) / h as f64 - 1.0;
        [1.0, x, y, x * x, x * y, y * y]
    };
    let sl = params.shadow_lightness_weight;
    let residual_distance = |p: [f64; 3], model: [f64; 3]| {
        let dl = p[0] - model[0];
        let dl = if dl < 0.0 { sl * dl } else { dl };
        (dl * dl + (p[1] - model[1]).powi(2) + (p[2] - model[2]).powi(2)).sqrt()
    };
    let constant = [0, 1, 2].map(|k| median(border_lab.iter().map(|p| p[k]).collect()));
    let mut surface = Surface::constant(constant);
    let mut keep = vec![true; border.len()];
    for _ in 0..2 {
        if let Some(fit) = Surface::fit(&border, &border_lab, &keep, &basis) {
            surface = fit;
        }
        let d: Vec<f64> =
            border.iter().zip(&border_lab).map(|(&i, &p)| residual_distance(p, surface.at(basis(i)))).collect();
        let med = median(d.clone());
        let mad = median(d.iter().map(|x| (x - med).abs()).collect());
        let cut = med + 5.0 * 1.4826 * mad.max(0.1);
        keep = d.iter().map(|&x| x <= cut).collect();
    }
    let backdrop_lab = surface.at([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);

    // 2. Distances to the backdrop surface.
    let distances: Vec<f32> =
        (0..w * h).into_par_iter().map(|i| residual_distance(lab_of(i), surface.at(basis(i))) as f32).collect();

    // 3. The threshold.
    let border_d: Vec<f64> = border.iter().map(|&i| f64::from(distances[i])).collect();
    let med = median(border_d.clone());
    let mad = median(border_d.iter().map(|d| (d - med).abs()).collect());
    let noise_threshold = med + params.noise_sigmas * 1.4826 * mad;
    // Otsu on log distances: the backdrop's distances are a narrow, noise-scale cluster and the
    // object's spread over decades, which on a linear scale drags the threshold into the object.
    // The scale is the backdrop's own median distance (at least 1, a just-noticeable difference).
    let scale = med.max(1.0);
    let logs: Vec<f32> = distances.par_iter().map(|&d| (f64::from(d) / scale).ln_1p() as f32).collect();
    let otsu_threshold = scale * otsu(&logs).exp_m1();
    let threshold = params.threshold.unwrap_or(otsu_threshold.max(noise_threshold));
    let border_object_fraction =
        border_d.iter().filter(|&&d| d > threshold).count() as f64 / border_d.len().max(1) as f64;

    // 4. Clean-up.
    let mut bin =
        BinaryImage { width: w, height: h, data: distances.iter().map(|&d| f64::from(d) > threshold).collect() };
    let radius = (params.radius_fraction * ((w * w + h * h) as f64).sqrt()).max(params.min_radius_px);
    if params.radius_fraction > 0.0 && radius >= 1.0 {
        bin = morphology::close(&morphology::open(&bin, radius), radius);
    }
    if params.keep_largest {
        bin = morphology::keep_largest_component(&bin);
    }
    if params.fill_holes {
        bin = morphology::fill_holes(&bin);
    }
    let object_fraction = bin.count() as f64 / (w * h) as f64;
    let mask = to_gray(&bin);
    Ok(AutoMask {
        mask,
        backdrop_lab,
        threshold,
        otsu_threshold,
        noise_threshold,
        border_object_fraction,
        object_fraction,
    })
}

/// A binary image as an 8-bit mask (255 = object).
pub fn to_gray(bin: &BinaryImage) -> GrayImage {
    GrayImage::from_raw(
        bin.width as u32,
        bin.height as u32,
        bin.data.iter().map(|&b| if b { 255 } else { 0 }).collect(),
    )
    .expect("one value per pixel")
}

/// An 8-bit mask as a binary image (≥ 128 = object).
pub fn to_binary(mask: &GrayImage) -> BinaryImage {
    BinaryImage {
        width: mask.width() as usize,
        height: mask.height() as usize,
        data: mask.as_raw().iter().map(|&v| v >= 128).collect(),
    }
}

/// Intersection over union of two masks (≥ 128 = object); an error when the sizes differ.
pub fn mask_iou(a: &GrayImage, b: &GrayImage) -> Result<f64> {
    if a.dimensions() != b.dimensions() {
        return Err(Error::invalid_param(
            "mask",
            format!("masks of different sizes: {}x{} and {}x{}", a.width(), a.height(), b.width(), b.height()),
        ));
    }
    Ok(morphology::iou(&to_binary(a), &to_binary(b)))
}

/// A quadratic surface per L*a*b* channel: coefficients of 1, x, y, x², xy, y² (x, y in -1..1
/// across the image).
struct Surface([[f64; 6]; 3]);

impl Surface {
    fn constant(lab: [f64; 3]) -> Self {
        Surface(lab.map(|v| [v, 0.0, 0.0, 0.0, 0.0, 0.0]))
    }

    fn at(&self, b: [f64; 6]) -> [f64; 3] {
        self.0.map(|c| c.iter().zip(&b).map(|(c, b)| c * b).sum())
    }

    /// Least squares over the kept samples; `None` when they do not determine a quadratic.
    /// The normal equations are summed in fixed-size chunks, in order, so the result does not
    /// depend on the number of threads.
    fn fit(
        pixels: &[usize],
        lab: &[[f64; 3]],
        keep: &[bool],
        basis: &(dyn Fn(usize) -> [f64; 6] + Sync),
    ) -> Option<Self> {
        use nalgebra::{Matrix6, Matrix6x3};
        let partial: Vec<(Matrix6<f64>, Matrix6x3<f64>, usize)> = pixels
            .par_chunks(1 << 14)
            .zip(lab.par_chunks(1 << 14))
            .zip(keep.par_chunks(1 << 14))
            .map(|((px, lab), keep)| {
                let (mut ata, mut atb, mut n) = (Matrix6::zeros(), Matrix6x3::zeros(), 0usize);
                for ((&i, p), _) in px.iter().zip(lab).zip(keep).filter(|(_, k)| **k) {
                    let b = basis(i);
                    for r in 0..6 {
                        for c in 0..6 {
                            ata[(r, c)] += b[r] * b[c];
                        }
                        for k in 0..3 {
                            atb[(r, k)] += b[r] * p[k];
                        }
                    }
                    n += 1;
                }
                (ata, atb, n)
            })
            .collect();
        let (mut ata, mut atb, mut n) = (Matrix6::zeros(), Matrix6x3::zeros(), 0usize);
        for (a, b, m) in partial {
            ata += a;
            atb += b;
            n += m;
        }
        if n < 12 {
            return None;
        }
        let x = ata.cholesky()?.solve(&atb);
        if x.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(Surface([0, 1, 2].map(|k| [0, 1, 2, 3, 4, 5].map(|r| x[(r, k)]))))
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// Otsu's threshold of a set of non-negative values, over 1024 bins from 0 to the largest value
/// (0 when all values are equal).
pub fn otsu(values: &[f32]) -> f64 {
    const BINS: usize = 1024;
    let max = values.iter().cloned().fold(0.0f32, f32::max) as f64;
    if !(max > 0.0) {
        return 0.0;
    }
    let scale = BINS as f64 / max;
    let hist = values
        .par_chunks(1 << 16)
        .map(|chunk| {
            let mut h = vec![0u64; BINS];
            for &v in chunk {
                h[((v as f64 * scale) as usize).min(BINS - 1)] += 1;
            }
            h
        })
        .reduce(
            || vec![0u64; BINS],
            |mut a, b| {
                a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
                a
            },
        );
    let total: u64 = hist.iter().sum();
    let sum_all: f64 = hist.iter().enumerate().map(|(k, &c)| (k as f64 + 0.5) * c as f64).sum();
    let (mut w0, mut sum0) = (0u64, 0.0f64);
    let (mut best, mut best_k) = (-1.0f64, 0usize);
    for (k, &c) in hist.iter().enumerate() {
        w0 += c;
        sum0 += (k as f64 + 0.5) * c as f64;
        let w1 = total - w0;
        if w0 == 0 || w1 == 0 {
            continue;
        }
        let (m0, m1) = (sum0 / w0 as f64, (sum_all - sum0) / w1 as f64);
        let between = w0 as f64 * w1 as f64 * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            best_k = k;
        }
    }
    (best_k + 1) as f64 / scale
}

/// Where the masks come from.
#[derive(Debug, Clone)]
pub enum MaskSource {
    /// The user's masks in this folder, matched by file stem: checked (size) and rewritten as
    /// 8-bit PNG (alpha or luminance ≥ 50 % = object).
    User(PathBuf),
    /// Automatic masks for photos on a plain backdrop.
    Auto(AutoMaskParams),
}

/// Writes one mask per photo to `out_dir / <photo stem>.png` (8-bit grey, 255 = object), the
/// names colour projection looks for. Returns the written paths in input order. All or nothing:
/// on any error (no mask for a photo, a mask of the wrong size, an automatic mask that finds no
/// object) no output file is left; errors name the file.
pub fn masks_folder(
    photos: &[PathBuf],
    source: &MaskSource,
    out_dir: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<PathBuf>> {
    if photos.is_empty() {
        return Err(Error::invalid_param("photos", "no photos given"));
    }
    // The user's masks are all found before any work starts (none for automatic masks).
    let user = match source {
        MaskSource::User(dir) => find_masks(photos, dir)?,
        MaskSource::Auto(params) => {
            params.validate()?;
            Vec::new()
        }
    };
    let work = |i: usize, photo: &Path| -> Result<BatchOutput> {
        let mask = match source {
            MaskSource::User(_) => {
                let m = load_mask(&user[i], photo_size(photo)?, photo)?;
                to_gray(&to_binary(&m))
            }
            MaskSource::Auto(params) => {
                let auto = auto_mask(&decode_photo(photo)?, params)?;
                if auto.object_fraction == 0.0 {
                    return Err(Error::parse(
                        photo,
                        format!(
                            "automatic mask found no object: nothing differs from the backdrop (L*a*b* {:.1}, {:.1}, \
                             {:.1}) by more than ΔE {:.2}",
                            auto.backdrop_lab[0], auto.backdrop_lab[1], auto.backdrop_lab[2], auto.threshold
                        ),
                    ));
                }
                auto.mask
            }
        };
        Ok(BatchOutput { image: DynamicImage::ImageLuma8(mask), metadata: PhotoMetadata::default() })
    };
    let png_name = |p: &Path| {
        let stem = p.file_stem().unwrap_or_default().to_string_lossy().into_owned();
        PathBuf::from(format!("{stem}.png"))
    };
    run_batch(photos, out_dir, &png_name, &work, progress)
}

/// The IoU of each mask in `masks` against the mask with the same file stem in `truth_dir`
/// (sizes must agree); errors name the files.
pub fn iou_against(masks: &[PathBuf], truth_dir: &Path) -> Result<Vec<f64>> {
    let truths = find_masks(masks, truth_dir)?;
    masks
        .par_iter()
        .zip(&truths)
        .map(|(m, t)| {
            let ours = load_mask(m, photo_size(m)?, m)?;
            let truth = load_mask(t, ours.dimensions(), m)?;
            mask_iou(&ours, &truth)
        })
        .collect()
}
