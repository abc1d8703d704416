//! Colour calibration from an X-Rite ColorChecker Classic (24 patches) in a photo.
//!
//! 1. The patches are located by a JSON file (pixel coordinates, top-left origin, X-Rite order
//!    1–24: row by row from the brown "dark skin" patch, chart upright), in one of two forms:
//!    ```json
//!    {"patches": [[x, y, w, h], ... 24 boxes]}
//!    {"centres": [[x, y], ... 24 centres], "radius": r}
//!    ```
//!    A box takes the pixels whose centre lies in [x, x + w) × [y, y + h); a disc those whose
//!    centre is within r of (x, y). Either must lie inside the photo. An optional
//!    `"reference_lab_d50": [[L, a, b], ... 24]` replaces the shipped reference values (for a chart
//!    measured with a spectrophotometer).
//! 2. Each patch's colour is the interquartile mean, per channel, of its pixels in linear RGB
//!    (the photo's code values decoded with the sRGB curve): robust to dust, specks and glare.
//!    Patches with more than half their pixels clipped are left out of the fit.
//! 3. A 3x3 matrix (or 3x4, with an offset) maps measured to reference linear sRGB (the reference
//!    L*a*b* D50 values adapted to D65 by Bradford), fitted by least squares.
//! 4. CIEDE2000 between each patch and its reference, before (the photo as sRGB) and after (the
//!    corrected value, clipped to the sRGB gamut as the written photo is), in L*a*b* D50.
//!
//! The correction is then applied to every photo of the set ([`correct_folder`]).

use std::path::{Path, PathBuf};

use image::{DynamicImage, ImageBuffer, Rgb, Rgba};
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::batch::{BatchOutput, run_batch};
use super::ciede2000::{DeltaEStats, delta_e_2000};
use super::color_space::{LabD50, decode_table, linear_to_srgb};
use super::colorchecker::{self, N_PATCHES};
use super::{PhotoMetadata, RgbCodes, decode_photo, decode_photo_with_metadata};
use crate::error::{Error, Result};

/// A patch's region in the photo (pixel coordinates, top-left origin).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum PatchRegion {
    /// The pixels whose centre lies in [x, x + w) × [y, y + h).
    Box { x: f64, y: f64, w: f64, h: f64 },
    /// The pixels whose centre lies within `r` of (x, y).
    Disc { x: f64, y: f64, r: f64 },
}

impl PatchRegion {
    /// The bounding box [x0, y0, x1, y1].
    fn bounds(&self) -> [f64; 4] {
        match *self {
            PatchRegion::Box { x, y, w, h } => [x, y, x + w, y + h],
            PatchRegion::Disc { x, y, r } => [x - r, y - r, x + r, y + r],
        }
    }

    fn contains(&self, px: f64, py: f64) -> bool {
        match *self {
            PatchRegion::Box { x, y, w, h } => px >= x && px < x + w && py >= y && py < y + h,
            PatchRegion::Disc { x, y, r } => (px - x).powi(2) + (py - y).powi(2) <= r * r,
        }
    }

    fn describe(&self) -> String {
        match *self {
            PatchRegion::Box { x, y, w, h } => format!("box [{x}, {y}, {w}, {h}]"),
            PatchRegion::Disc { x, y, r } => format!("disc at ({x}, {y}) radius {r}"),
        }
    }
}

/// Where the 24 patches are, and the reference colours they should have.
#[derive(Debug, Clone, PartialEq)]
pub struct ChartLayout {
    /// The patch regions, in X-Rite order.
    pub regions: Vec<PatchRegion>,
    /// Reference L*a*b* D50 per patch (the shipped values unless the file gives its own).
    pub reference_lab: Vec<[f64; 3]>,
    /// The file the layout came from (named in errors).
    pub source: PathBuf,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PatchFile {
    patches: Option<Vec<Vec<f64>>>,
    centres: Option<Vec<Vec<f64>>>,
    radius: Option<f64>,
    reference_lab_d50: Option<Vec<Vec<f64>>>,
}

/// Reads a patch file (see the module notes). Errors name the file and the patch.
pub fn read_layout(path: &Path) -> Result<ChartLayout> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_layout(&text, path)
}

/// Parses the text of a patch file; `path` is named in errors.
pub fn parse_layout(text: &str, path: &Path) -> Result<ChartLayout> {
    let bad = |msg: String| Error::parse(path, msg);
    let file: PatchFile = serde_json::from_str(text).map_err(|e| bad(format!("not a patch file: {e}")))?;
    let check_count = |n: usize, what: &str| {
        if n == N_PATCHES {
            Ok(())
        } else {
            Err(bad(format!("{n} {what} given; the ColorChecker Classic has {N_PATCHES} patches")))
        }
    };
    let check_finite = |i: usize, v: &[f64], want: usize, what: &str| {
        if v.len() != want {
            return Err(bad(format!(
                "patch {}: {what} has {} numbers, expected {want}",
                colorchecker::describe(i),
                v.len()
            )));
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(bad(format!("patch {}: {what} has a non-finite number", colorchecker::describe(i))));
        }
        Ok(())
    };
    let regions = match (&file.patches, &file.centres) {
        (Some(_), Some(_)) => return Err(bad("give either \"patches\" (boxes) or \"centres\", not both".into())),
        (None, None) => return Err(bad("no \"patches\" (boxes [x, y, w, h]) or \"centres\" ([x, y]) given".into())),
        (Some(boxes), None) => {
            if file.radius.is_some() {
                return Err(bad("\"radius\" goes with \"centres\", not with boxes".into()));
            }
            check_count(boxes.len(), "patches")?;
            boxes
                .iter()
                .enumerate()
                .map(|(i, b)| {
                    check_finite(i, b, 4, "box [x, y, w, h]")?;
                    if !(b[2] > 0.0 && b[3] > 0.0) {
                        return Err(bad(format!(
                            "patch {}: box width and height must be positive, got {} x {}",
                            colorchecker::describe(i),
                            b[2],
                            b[3]
                        )));
                    }
                    Ok(PatchRegion::Box { x: b[0], y: b[1], w: b[2], h: b[3] })
                })
                .collect::<Result<Vec<_>>>()?
        }
        (None, Some(centres)) => {
            let r = file.radius.ok_or_else(|| bad("\"centres\" need a \"radius\" (pixels)".into()))?;
            if !(r > 0.0 && r.is_finite()) {
                return Err(bad(format!("radius must be positive, got {r}")));
            }
            check_count(centres.len(), "centres")?;
            centres
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    check_finite(i, c, 2, "centre [x, y]")?;
                    Ok(PatchRegion::Disc { x: c[0], y: c[1], r })
                })
                .collect::<Result<Vec<_>>>()?
        }
    };
    let reference_lab = match &file.reference_lab_d50 {
        None => colorchecker::LAB_D50.to_vec(),
        Some(labs) => {
            check_count(labs.len(), "reference colours")?;
            labs.iter()
                .enumerate()
                .map(|(i, v)| {
                    check_finite(i, v, 3, "reference [L, a, b]")?;
                    Ok([v[0], v[1], v[2]])
                })
                .collect::<Result<Vec<_>>>()?
        }
    };
    Ok(ChartLayout { regions, reference_lab, source: path.to_path_buf() })
}

/// One patch as measured in the photo.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PatchMeasurement {
    /// Interquartile mean per channel, linear RGB 0..1.
    pub linear_rgb: [f64; 3],
    /// Pixels in the region.
    pub pixels: usize,
    /// Fraction of those with a channel at the largest code value.
    pub clipped_fraction: f64,
}

/// Measures the 24 patches of `layout` in `img`. A region that is not inside the image, or holds
/// no pixel centre, is an error naming the layout file and the patch.
pub fn measure_patches(img: &DynamicImage, layout: &ChartLayout) -> Result<Vec<PatchMeasurement>> {
    let (w, h) = (img.width() as f64, img.height() as f64);
    let codes = RgbCodes::of(img);
    let table = decode_table(codes.bits());
    let max_code = codes.max_code();
    layout
        .regions
        .iter()
        .enumerate()
        .map(|(i, region)| {
            let [x0, y0, x1, y1] = region.bounds();
            if x0 < 0.0 || y0 < 0.0 || x1 > w || y1 > h {
                return Err(Error::parse(
                    &layout.source,
                    format!(
                        "patch {}: {} reaches outside the {}x{} photo",
                        colorchecker::describe(i),
                        region.describe(),
                        img.width(),
                        img.height()
                    ),
                ));
            }
            let (c0, c1) = ((x0.floor() as usize), (x1.ceil() as usize).min(img.width() as usize));
            let (r0, r1) = ((y0.floor() as usize), (y1.ceil() as usize).min(img.height() as usize));
            let mut channels: [Vec<f64>; 3] = Default::default();
            let mut clipped = 0usize;
            for r in r0..r1 {
                for c in c0..c1 {
                    if !region.contains(c as f64 + 0.5, r as f64 + 0.5) {
                        continue;
                    }
                    let px = codes.get(r * img.width() as usize + c);
                    clipped += usize::from(px.contains(&max_code));
                    for k in 0..3 {
                        channels[k].push(table[px[k] as usize] as f64);
                    }
                }
            }
            let n = channels[0].len();
            if n == 0 {
                return Err(Error::parse(
                    &layout.source,
                    format!("patch {}: {} holds no pixel centre", colorchecker::describe(i), region.describe()),
                ));
            }
            Ok(PatchMeasurement {
                linear_rgb: channels.map(interquartile_mean),
                pixels: n,
                clipped_fraction: clipped as f64 / n as f64,
            })
        })
        .collect()
}

/// The mean of the middle half of the values (all of them when there are fewer than 4).
fn interquartile_mean(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let (lo, hi) = if n >= 4 { (n / 4, n - n / 4) } else { (0, n) };
    v[lo..hi].iter().sum::<f64>() / (hi - lo) as f64
}

/// The form of the correction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ColorModel {
    /// corrected = M · rgb (3x3): keeps black black.
    #[default]
    Matrix3x3,
    /// corrected = M · rgb + t (3x4): also removes an offset (flare, a raised black).
    Affine3x4,
}

impl ColorModel {
    fn unknowns(self) -> usize {
        match self {
            ColorModel::Matrix3x3 => 3,
            ColorModel::Affine3x4 => 4,
        }
    }
}

/// A colour correction in linear sRGB: `corrected = matrix · [r, g, b, 1]` (the last column is 0
/// for a 3x3 model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ColorCorrection {
    pub model: ColorModel,
    /// Row-major 3x4.
    pub matrix: [[f64; 4]; 3],
}

impl ColorCorrection {
    /// The identity.
    pub fn identity() -> Self {
        ColorCorrection {
            model: ColorModel::Matrix3x3,
            matrix: [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]],
        }
    }

    /// Applies the correction to a linear RGB colour (not clipped).
    #[inline]
    pub fn apply(&self, rgb: [f64; 3]) -> [f64; 3] {
        self.matrix.map(|row| row[0] * rgb[0] + row[1] * rgb[1] + row[2] * rgb[2] + row[3])
    }
}

/// The result of a chart fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChartFit {
    pub correction: ColorCorrection,
    pub measured: Vec<PatchMeasurement>,
    /// Reference L*a*b* D50 per patch.
    pub reference_lab: Vec<[f64; 3]>,
    /// Whether each patch took part in the fit (clipped patches do not).
    pub used_in_fit: Vec<bool>,
    /// CIEDE2000 per patch, before and after the correction.
    pub delta_e_before: Vec<f64>,
    pub delta_e_after: Vec<f64>,
    /// Over all 24 patches.
    pub before: DeltaEStats,
    pub after: DeltaEStats,
    /// Things the user should look at (clipped patches, a chart that seems upside down).
    pub warnings: Vec<String>,
}

/// Fits `model` to measured patches (in X-Rite order) against `reference_lab` (L*a*b* D50) and
/// reports CIEDE2000 before and after.
pub fn fit_chart(measured: &[PatchMeasurement], reference_lab: &[[f64; 3]], model: ColorModel) -> Result<ChartFit> {
    if measured.len() != N_PATCHES || reference_lab.len() != N_PATCHES {
        return Err(Error::invalid_param(
            "patches",
            format!(
                "{} measured and {} reference patches; the chart has {N_PATCHES}",
                measured.len(),
                reference_lab.len()
            ),
        ));
    }
    let conv = LabD50::new();
    let reference_rgb: Vec<[f64; 3]> = reference_lab.iter().map(|&lab| conv.to_linear_srgb(lab)).collect();
    let mut warnings = Vec::new();
    let used_in_fit: Vec<bool> = measured.iter().map(|m| m.clipped_fraction <= 0.5).collect();
    for (i, m) in measured.iter().enumerate() {
        if m.clipped_fraction > 0.5 {
            warnings.push(format!(
                "patch {} is clipped ({:.0} % of its pixels at full scale) and was left out of the fit",
                colorchecker::describe(i),
                100.0 * m.clipped_fraction
            ));
        } else if m.clipped_fraction > 0.02 {
            warnings.push(format!(
                "patch {} is partly clipped ({:.0} % of its pixels at full scale)",
                colorchecker::describe(i),
                100.0 * m.clipped_fraction
            ));
        }
    }
    let rows: Vec<usize> = (0..N_PATCHES).filter(|&i| used_in_fit[i]).collect();
    let pairs: Vec<([f64; 3], [f64; 3])> = rows.iter().map(|&i| (measured[i].linear_rgb, reference_rgb[i])).collect();
    let correction = least_squares(&pairs, model)?;

    let delta = |rgb: [f64; 3], i: usize| delta_e_2000(conv.from_linear_srgb(rgb), reference_lab[i]);
    let clip = |rgb: [f64; 3]| rgb.map(|c| c.clamp(0.0, 1.0));
    let delta_e_before: Vec<f64> = (0..N_PATCHES).map(|i| delta(measured[i].linear_rgb, i)).collect();
    let delta_e_after: Vec<f64> =
        (0..N_PATCHES).map(|i| delta(clip(correction.apply(measured[i].linear_rgb)), i)).collect();
    let after = DeltaEStats::of(&delta_e_after);

    // A chart photographed upside down gives the patches in reverse order: a fit of that order
    // that is much better than the given one points to it.
    let reversed: Vec<([f64; 3], [f64; 3])> =
        rows.iter().map(|&i| (measured[i].linear_rgb, reference_rgb[N_PATCHES - 1 - i])).collect();
    if let Ok(rev) = least_squares(&reversed, model) {
        let rev_mean =
            rows.iter().map(|&i| delta(clip(rev.apply(measured[i].linear_rgb)), N_PATCHES - 1 - i)).sum::<f64>()
                / rows.len() as f64;
        if rev_mean < 0.5 * after.mean {
            warnings.push(format!(
                "the patches fit much better in reverse order (mean ΔE00 {rev_mean:.2} against {:.2}): is the chart \
                 upside down? Patch 1 (dark skin) must be first",
                after.mean
            ));
        }
    }
    Ok(ChartFit {
        correction,
        measured: measured.to_vec(),
        reference_lab: reference_lab.to_vec(),
        used_in_fit,
        before: DeltaEStats::of(&delta_e_before),
        after,
        delta_e_before,
        delta_e_after,
        warnings,
    })
}

/// Least squares `reference ≈ M · [measured (, 1)]`.
fn least_squares(pairs: &[([f64; 3], [f64; 3])], model: ColorModel) -> Result<ColorCorrection> {
    let p = model.unknowns();
    if pairs.len() < p + 2 {
        return Err(Error::invalid_param(
            "patches",
            format!("only {} usable (unclipped) patches; the fit needs at least {}", pairs.len(), p + 2),
        ));
    }
    let a = DMatrix::from_fn(pairs.len(), p, |r, c| if c < 3 { pairs[r].0[c] } else { 1.0 });
    let b = DMatrix::from_fn(pairs.len(), 3, |r, c| pairs[r].1[c]);
    let svd = a.svd(true, true);
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if !(smin > 1e-9 * smax) {
        return Err(Error::invalid_param(
            "patches",
            "the measured patch colours are degenerate (all alike, or one channel constant): check the patch \
             positions",
        ));
    }
    let x = svd.solve(&b, 0.0).map_err(|e| Error::invalid_param("patches", e.to_string()))?; // p x 3
    let mut matrix = [[0.0; 4]; 3];
    for (out, row) in matrix.iter_mut().enumerate() {
        for c in 0..p {
            row[c] = x[(c, out)];
        }
    }
    Ok(ColorCorrection { model, matrix })
}

/// Reads the chart photo and the patch file, measures and fits.
pub fn calibrate(photo: &Path, patches: &Path, model: ColorModel) -> Result<ChartFit> {
    let layout = read_layout(patches)?;
    let img = decode_photo(photo)?;
    let measured = measure_patches(&img, &layout)?;
    fit_chart(&measured, &layout.reference_lab, model)
}

/// Bit depth of the corrected photos.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OutputDepth {
    /// 8-bit photos stay 8-bit, 16-bit (and float) become 16-bit.
    #[default]
    SameAsInput,
    /// Always 16-bit.
    Sixteen,
}

/// Applies `correction` to a photo: sRGB decode, the matrix, clipping to 0..1, sRGB encode, at
/// 8 or 16 bits (see [`OutputDepth`]). Alpha is kept; a grey photo becomes RGB.
pub fn correct_image(img: &DynamicImage, correction: &ColorCorrection, depth: OutputDepth) -> DynamicImage {
    let codes = RgbCodes::of(img);
    let table = decode_table(codes.bits());
    let (w, h) = (img.width(), img.height());
    let sixteen = depth == OutputDepth::Sixteen || codes.bits() == 16;
    let alpha = img.color().has_alpha().then(|| img.to_rgba16().pixels().map(|p| p[3]).collect::<Vec<u16>>());
    let corrected = |i: usize| {
        let c = codes.get(i);
        let lin = [table[c[0] as usize] as f64, table[c[1] as usize] as f64, table[c[2] as usize] as f64];
        correction.apply(lin).map(|v| linear_to_srgb(v.clamp(0.0, 1.0)))
    };
    let n = w as usize * h as usize;
    macro_rules! build {
        ($t:ty, $max:expr, $px:ident, $ch:expr, $variant:ident) => {{
            let mut data = vec![0 as $t; n * $ch];
            data.par_chunks_mut($ch * (w as usize).max(1)).enumerate().for_each(|(row, out)| {
                for (c, px) in out.chunks_exact_mut($ch).enumerate() {
                    let i = row * w as usize + c;
                    let v = corrected(i);
                    for k in 0..3 {
                        px[k] = (v[k] * $max).round() as $t;
                    }
                    if $ch == 4 {
                        let a = alpha.as_ref().map_or(65535, |a| a[i]);
                        px[$ch - 1] = if $max == 255.0 { (a as f64 / 257.0).round() as $t } else { a as $t };
                    }
                }
            });
            DynamicImage::$variant(ImageBuffer::<$px<$t>, Vec<$t>>::from_raw(w, h, data).expect("sized above"))
        }};
    }
    match (sixteen, alpha.is_some()) {
        (false, false) => build!(u8, 255.0, Rgb, 3, ImageRgb8),
        (false, true) => build!(u8, 255.0, Rgba, 4, ImageRgba8),
        (true, false) => build!(u16, 65535.0, Rgb, 3, ImageRgb16),
        (true, true) => build!(u16, 65535.0, Rgba, 4, ImageRgba16),
    }
}

/// The output file name of a corrected photo: its own name, except a JPEG written at 16 bits,
/// which becomes `<stem>.png` (JPEG has no 16-bit form).
pub fn corrected_name(photo: &Path, sixteen_bit: bool) -> PathBuf {
    let name = PathBuf::from(photo.file_name().unwrap_or_default());
    let is_jpeg = photo
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("jpg") || e.eq_ignore_ascii_case("jpeg"));
    if sixteen_bit && is_jpeg { name.with_extension("png") } else { name }
}

/// Applies `correction` to every photo into `out_dir` (names from [`corrected_name`]; EXIF carried
/// over for JPEG and PNG; the ICC profile is not, the output being sRGB). Returns the written
/// paths in input order; all or nothing (no output file is left after an error).
pub fn correct_folder(
    photos: &[PathBuf],
    correction: &ColorCorrection,
    out_dir: &Path,
    depth: OutputDepth,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<PathBuf>> {
    if correction.matrix.iter().flatten().any(|v| !v.is_finite()) {
        return Err(Error::invalid_param("correction", "the matrix has a non-finite entry"));
    }
    // 16-bit when asked for, or when the photo is 16-bit (read from its header).
    let sixteen: Vec<bool> = photos
        .iter()
        .map(|p| {
            Ok(depth == OutputDepth::Sixteen || {
                let reader = image::ImageReader::open(p).map_err(|e| Error::io(p, e))?;
                let reader = reader.with_guessed_format().map_err(|e| Error::io(p, e))?;
                let decoder =
                    reader.into_decoder().map_err(|e| Error::parse(p, format!("cannot decode image: {e}")))?;
                let ct = image::ImageDecoder::color_type(&decoder);
                ct.bytes_per_pixel() / ct.channel_count() > 1
            })
        })
        .collect::<Result<_>>()?;
    let index: std::collections::HashMap<&Path, usize> =
        photos.iter().enumerate().map(|(i, p)| (p.as_path(), i)).collect();
    let name = |p: &Path| corrected_name(p, index.get(p).is_some_and(|&i| sixteen[i]));
    let work = |i: usize, photo: &Path| -> Result<BatchOutput> {
        let (img, metadata) = decode_photo_with_metadata(photo)?;
        let depth = if sixteen[i] { OutputDepth::Sixteen } else { OutputDepth::SameAsInput };
        let image = correct_image(&img, correction, depth);
        Ok(BatchOutput { image, metadata: PhotoMetadata { exif: metadata.exif, icc: None } })
    };
    run_batch(photos, out_dir, &name, &work, progress)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(text: &str) -> Result<ChartLayout> {
        parse_layout(text, Path::new("chart.json"))
    }

    #[test]
    fn patch_files_are_checked() {
        let boxes: Vec<String> = (0..24).map(|i| format!("[{}, 0, 5, 5]", i * 6)).collect();
        let ok = layout(&format!("{{\"patches\": [{}]}}", boxes.join(","))).unwrap();
        assert_eq!(ok.regions.len(), 24);
        assert_eq!(ok.reference_lab[0], colorchecker::LAB_D50[0]);
        let err = layout(&format!("{{\"patches\": [{}]}}", boxes[..23].join(","))).unwrap_err().to_string();
        assert!(err.contains("chart.json") && err.contains("23 patches"), "{err}");
        let mut bad = boxes.clone();
        bad[6] = "[1, 2, 3]".into();
        let err = layout(&format!("{{\"patches\": [{}]}}", bad.join(","))).unwrap_err().to_string();
        assert!(err.contains("patch 7 (orange)"), "{err}");
        let centres: Vec<String> = (0..24).map(|i| format!("[{}, 10]", i * 6 + 3)).collect();
        let err = layout(&format!("{{\"centres\": [{}]}}", centres.join(","))).unwrap_err().to_string();
        assert!(err.contains("radius"), "{err}");
        let ok = layout(&format!("{{\"centres\": [{}], \"radius\": 2}}", centres.join(","))).unwrap();
        assert_eq!(ok.regions[1], PatchRegion::Disc { x: 9.0, y: 10.0, r: 2.0 });
        assert!(layout("{\"boxes\": []}").unwrap_err().to_string().contains("chart.json"));
    }

    #[test]
    fn the_identity_is_recovered_from_the_references_themselves() {
        let refs = colorchecker::linear_srgb();
        let measured: Vec<PatchMeasurement> =
            refs.iter().map(|&rgb| PatchMeasurement { linear_rgb: rgb, pixels: 1, clipped_fraction: 0.0 }).collect();
        let fit = fit_chart(&measured, &colorchecker::LAB_D50, ColorModel::Affine3x4).unwrap();
        let id = ColorCorrection::identity();
        for r in 0..3 {
            for c in 0..4 {
                assert!((fit.correction.matrix[r][c] - id.matrix[r][c]).abs() < 1e-9, "{:?}", fit.correction);
            }
        }
        assert!(fit.before.max < 1e-6, "{:?}", fit.before);
        // Only the cyan patch, outside the sRGB gamut, moves when clipped.
        assert!(fit.delta_e_after.iter().enumerate().all(|(i, &d)| i == 17 || d < 1e-6));
        assert!(fit.warnings.is_empty(), "{:?}", fit.warnings);
    }
}
