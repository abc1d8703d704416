//! Stage 3b: local error correction of the colour projection (`algorithms.md` §3).
//!
//! Small camera errors make blending average colours from slightly different places (blur and
//! ghosts). Two modes:
//!
//! - [`CorrectionMode::Paper`] ([`paper`]): Gamez Serna et al.'s method. Per point, its best three
//!   photos by weight; a block around the point in the best one; an exhaustive integer search of
//!   ±r pixels in the two others with the mean-subtracted MSE in YCbCr ([`matching`]), ties by the
//!   centre colour; the colour is the weighted mean of the matched colours. The best photo's own
//!   error stays in the result.
//! - [`CorrectionMode::Consensus`] ([`consensus`], the default): block matches at a sample of
//!   textured points between each point's best photo and its others, coarse to fine over an image
//!   pyramid with sub-pixel refinement, feed one joint least-squares fit of every photo's smooth
//!   displacement field ([`photo_field`]); silhouettes of the scan against the photos' masks
//!   ([`silhouette`]), or against the photos' own edges without masks ([`image_contour`]), and a ridge pin what the photos alone cannot see (a shift common to all).
//!   Colours are then re-blended at the corrected pixels. Because each photo's field is fitted
//!   from all its matches against every other photo, a single wrong match changes nothing, and
//!   the result is aligned to the geometry, not to one photo.

pub mod consensus;
pub mod image_contour;
pub mod image_store;
pub mod local_field;
pub mod matching;
pub mod paper;
pub mod photo_field;
pub mod pose_check;
pub mod report;
pub mod silhouette;
pub mod sparse_lsq;
pub mod summary;
pub mod ycbcr;

use crate::camera::Camera;
pub use crate::correction_params::{AnchorPlacement, CorrectionMode, CorrectionParams, ResolvedSizes};
use crate::error::{Error, Result};
pub use crate::projection::best_photos::{Observation, Observations};
pub use image_store::{Footprint, StoredImage, StoredPhoto};
pub use photo_field::PhotoField;
pub use silhouette::{Silhouette, SilhouetteSample};
pub use summary::CorrectionSummary;

/// What the correction reads: the model, each point's best photos (from the projection), the
/// photos' compact copies and cameras, their silhouette samples and exposure gains.
#[derive(Debug, Clone, Copy)]
pub struct CorrectionInput<'a> {
    pub points: &'a [[f64; 3]],
    /// One per point, or empty (the tangent frame then follows the best photo).
    pub normals: &'a [[f32; 3]],
    pub cameras: &'a [Camera],
    pub photos: &'a [StoredPhoto],
    pub observations: &'a Observations,
    /// Per photo (empty without a mask).
    pub silhouettes: &'a [Silhouette],
    pub gains: &'a [f32],
    /// The plain blend's colours, one per point: what the consensus keeps where nothing moves.
    pub blended: &'a [[f32; 3]],
}

/// The corrected colours and what the correction did.
#[derive(Debug, Clone, PartialEq)]
pub struct Correction {
    /// Per point, 0..1; (0, 0, 0) where the point has no observation.
    pub colors: Vec<[f32; 3]>,
    /// Per point, the weighted mean displacement applied, pixels.
    pub displacement_px: Vec<f32>,
    /// Consensus: each photo's fitted field (zero fields for the paper's mode).
    pub fields: Vec<PhotoField>,
    /// Block matches made and kept (consensus: those that fed the fit).
    pub matches: usize,
    /// Silhouette samples used (fitted and held out).
    pub silhouette_samples: usize,
    pub sizes: ResolvedSizes,
    pub timings: CorrectionTimings,
    /// Consensus: what happened to each photo (empty for the paper's mode).
    pub photos: Vec<PhotoCorrection>,
}

/// One photo's part in the consensus correction.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhotoCorrection {
    /// The field applied: the fitted one, or zero when the check rejected it.
    pub field: PhotoField,
    /// The field the joint fit gave before the check.
    pub fitted: PhotoField,
    /// The field explained the held-out matches and silhouettes better than no field.
    pub accepted: bool,
    /// Held-out equations that involve the photo.
    pub checks: usize,
    /// Their mean capped residual (pixels) with the fitted field and without it.
    pub check_px: [f64; 2],
    /// Full-resolution matches kept where the photo was searched.
    pub matches: usize,
    /// Coarse-pass searches in the photo, and those whose minimum lay at or beyond the search
    /// limit (the error may exceed what was searched).
    pub attempted: usize,
    pub saturated: usize,
    /// The search limit the photo was matched and moved within, pixels: the automatic one, or
    /// the widened one ([`ResolvedSizes::widened_px`]) when its first coarse searches saturated
    /// (`attempted` and `saturated` are then the widened search's). 0 in fits written before it
    /// was recorded: the common limit.
    #[serde(default)]
    pub search_px: f64,
    /// Silhouette samples used, outline pixels left out as the scan's open border, samples
    /// dropped as disagreeing with the photo's consensus.
    pub silhouette_used: usize,
    pub silhouette_open_border: usize,
    pub silhouette_inconsistent: usize,
    /// The local residual field: grid nodes and spacing (0 when too few matches), whether the
    /// held-out anchors confirmed it, and their mean capped residual with it and without it.
    pub local_nodes: usize,
    /// The local field applied (zero when rejected); the photo's displacement at a pixel u is
    /// `field.eval(u) + local.eval(u)`.
    pub local: local_field::LocalField,
    pub local_spacing_px: f64,
    pub local_accepted: bool,
    pub local_check_px: [f64; 2],
    /// The weight the local grids' gauge was fitted with (the same for every photo): as weak
    /// as the held-out matches confirmed, from 1 (a gauge row weighs as much as a match row)
    /// down to 0.001.
    #[serde(default)]
    pub local_gauge: f64,
    /// The photo's colour disagreement with the other photos of its points (median L1, 0..3).
    pub disagreement: f64,
    /// Its pose is wrong ([`pose_check::judge`]: its colours disagree with the others' beyond
    /// what the other cues allow), and the projection leaves it out.
    pub wrong_pose: bool,
    /// The cues behind that decision (all zero in fits written before they were recorded, and
    /// for a photo left out of the pass that made this correction).
    #[serde(default)]
    pub pose: pose_check::PoseEvidence,
    /// The observations of triangulated SfM points the photo has, when known, and whether that
    /// is weak (below a fifth of the median over the photos): weak support lowers the bar of
    /// disagreement at which the photo is left out.
    #[serde(default)]
    pub sfm_support: Option<usize>,
    #[serde(default)]
    pub weak_support: bool,
}

impl PhotoCorrection {
    /// More than a fifth of the coarse searches found a confident minimum at the search limit
    /// (after the photo's search was widened, where it was).
    pub fn is_saturated(&self) -> bool {
        self.attempted >= 20 && self.saturated * 5 > self.attempted
    }

    /// The photo's search limit, pixels (`sizes.search_px` where none was recorded).
    pub fn limit_px(&self, sizes: ResolvedSizes) -> f64 {
        if self.search_px > 0.0 { self.search_px } else { sizes.search_px }
    }

    /// Its search was widened beyond the common limit.
    pub fn widened(&self, sizes: ResolvedSizes) -> bool {
        self.limit_px(sizes) > sizes.search_px
    }
}

/// Where the correction's time went, wall seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CorrectionTimings {
    /// Block matching (all passes).
    pub matching: f64,
    /// Field fitting (consensus).
    pub fitting: f64,
    /// Re-blending the colours at the corrected pixels.
    pub blending: f64,
}

/// Runs the correction `params.mode` (not `Off`).
pub fn correct(input: &CorrectionInput<'_>, params: &CorrectionParams) -> Result<Correction> {
    params.validate()?;
    let n = input.points.len();
    if input.observations.len() != n
        || input.cameras.len() != input.photos.len()
        || input.gains.len() != input.photos.len()
    {
        return Err(Error::invalid_param("correction", "inputs of different lengths"));
    }
    if input.blended.len() != n {
        return Err(Error::invalid_param("correction", "blend of a different length"));
    }
    params.check_support(input.cameras.len())?;
    if !input.normals.is_empty() && input.normals.len() != n {
        return Err(Error::invalid_param("normals", format!("{} normals for {n} points", input.normals.len())));
    }
    let sizes = params.sizes_for(input.cameras);
    match params.mode {
        CorrectionMode::Off => Err(Error::invalid_param("correction", "mode is off")),
        CorrectionMode::Paper => Ok(paper::correct_paper(input, params, sizes)),
        CorrectionMode::Consensus => Ok(consensus::correct_consensus(input, params, sizes)),
    }
}

/// The pyramid levels the photos keep besides level 0: those the consensus can start from
/// (about 8 % more memory), whatever each photo's size.
pub fn levels_to_keep(params: &CorrectionParams) -> Vec<usize> {
    match params.mode {
        CorrectionMode::Consensus => vec![2, 3, 4, 5],
        _ => Vec::new(),
    }
}

/// Point `i`'s colour after the correction: where none of its photos moves (`shift(obs)` zero
/// for all), the blend as it was, exactly; otherwise re-blended from its best photos, each
/// sampled at its moved pixel (photos beyond the best few, which the correction did not move, are
/// left out rather than kept at their old pixels: at 30+ photos a point a dozen see would keep
/// their ghosts). Returns (colour, weighted mean |shift| applied).
pub(crate) fn corrected_blend(
    input: &CorrectionInput<'_>,
    i: usize,
    shift: impl Fn(&Observation) -> [f64; 2],
) -> ([f32; 3], f32) {
    if input.observations.of(i).iter().all(|o| shift(o) == [0.0, 0.0]) {
        return (input.blended[i], 0.0);
    }
    blend_shifted(input, i, |_, o| shift(o))
}

/// The colour of point `i` blended from its observations (the k-th one sampled at its pixel
/// moved by `shift(k, obs)`): (colour, weighted mean |shift| applied).
pub(crate) fn blend_shifted(
    input: &CorrectionInput<'_>,
    i: usize,
    shift: impl Fn(usize, &Observation) -> [f64; 2],
) -> ([f32; 3], f32) {
    let (mut sum, mut wsum, mut dsum) = ([0.0f64; 3], 0.0f64, 0.0f64);
    for (k, o) in input.observations.of(i).iter().enumerate() {
        let p = o.photo as usize;
        let img = input.photos[p].level(0).expect("level 0 is always kept");
        let base = [o.pixel[0] as f64, o.pixel[1] as f64];
        let d = shift(k, o);
        let (c, moved) = match img.sample([base[0] + d[0], base[1] + d[1]]) {
            Some(c) => (c, d[0].hypot(d[1])),
            None => match img.sample(base) {
                Some(c) => (c, 0.0),
                None => continue,
            },
        };
        let w = o.weight as f64;
        let g = input.gains[p] as f64;
        for ch in 0..3 {
            sum[ch] += w * g * c[ch] as f64;
        }
        wsum += w;
        dsum += w * moved;
    }
    if !(wsum > 0.0) {
        return ([0.0; 3], 0.0);
    }
    (sum.map(|v| (v / wsum) as f32), (dsum / wsum) as f32)
}
