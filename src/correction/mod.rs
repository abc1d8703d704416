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
//!   ([`silhouette`]) and a ridge pin what the photos alone cannot see (a shift common to all).
//!   Colours are then re-blended at the corrected pixels. Because each photo's field is fitted
//!   from all its matches against every other photo, a single wrong match changes nothing, and
//!   the result is aligned to the geometry, not to one photo.

pub mod consensus;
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
use crate::error::{Error, Result};
pub use crate::projection::best_photos::{Observation, Observations};
pub use image_store::{Footprint, StoredImage, StoredPhoto};
pub use photo_field::PhotoField;
pub use silhouette::{Silhouette, SilhouetteSample};
pub use summary::CorrectionSummary;

/// Which correction runs after blending.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum CorrectionMode {
    /// Blending only.
    #[default]
    Off,
    /// The paper's per-point block matching in the best three photos.
    Paper,
    /// Joint per-photo displacement fields from block matches and silhouettes (default).
    Consensus,
}

impl CorrectionMode {
    /// Parses `off`, `paper` or `consensus`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "off" | "none" => Ok(CorrectionMode::Off),
            "paper" => Ok(CorrectionMode::Paper),
            "consensus" => Ok(CorrectionMode::Consensus),
            other => Err(Error::invalid_param("correction", format!("`{other}`: expected off, paper or consensus"))),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            CorrectionMode::Off => "off",
            CorrectionMode::Paper => "paper",
            CorrectionMode::Consensus => "consensus",
        }
    }
}

/// Parameters of the correction. Sizes of 0 follow the photos' resolution.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CorrectionParams {
    pub mode: CorrectionMode,
    /// Block side in pixels (odd); 0: about 1 % of the photo diagonal, 7 to 15.
    pub block_px: usize,
    /// Largest displacement searched, pixels; 0: max(12, 0.3 % of the diagonal).
    pub search_px: f64,
    /// Photos kept per point for matching and the corrected blend; 0: 3 for the paper's mode,
    /// 6 for consensus.
    pub max_photos: usize,
    /// Blocks whose luma standard deviation (0..1 code values) is below this are not matched.
    pub flat_std: f32,
    /// Consensus: points sampled for matching, at most.
    pub max_anchors: usize,
    /// Consensus: use the masks' outlines against the scan's projected outline.
    pub silhouettes: bool,
    /// Consensus, tiled colouring: the scan's vertices the global fit samples, at most
    /// (every ⌈n / fit_points⌉-th); 0: 16 × `max_anchors`. Scans this small are fitted on every
    /// vertex, as in memory.
    #[serde(default)]
    pub fit_points: usize,
    /// Consensus: per camera, the observations of triangulated SfM points it has (empty:
    /// unknown). A photo SfM placed from a fraction of the others' observations is left out
    /// for a wrong pose at a lower colour disagreement ([`pose_check::wrong_poses`]).
    #[serde(default)]
    pub sfm_support: Vec<usize>,
}

impl Default for CorrectionParams {
    fn default() -> Self {
        CorrectionParams {
            mode: CorrectionMode::Off,
            block_px: 0,
            search_px: 0.0,
            max_photos: 0,
            flat_std: 0.01,
            max_anchors: 12_000,
            silhouettes: true,
            fit_points: 0,
            sfm_support: Vec::new(),
        }
    }
}

/// The sizes in use for photos of a given diagonal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ResolvedSizes {
    pub half_block: usize,
    pub search_px: f64,
    /// Consensus: the coarsest pyramid level searched (0 for the paper's mode).
    pub top_level: usize,
}

impl CorrectionParams {
    /// The consensus search radius at the coarsest level, pixels of that level.
    pub const TOP_RADIUS: usize = 3;

    /// Checks the parameters; errors name the field.
    pub fn validate(&self) -> Result<()> {
        if self.block_px != 0 && (self.block_px < 3 || self.block_px.is_multiple_of(2) || self.block_px > 63) {
            return Err(Error::invalid_param(
                "block_px",
                format!("must be 0 (auto) or odd in 3..=63, got {}", self.block_px),
            ));
        }
        if !(self.search_px >= 0.0 && self.search_px <= 256.0) {
            return Err(Error::invalid_param(
                "search_px",
                format!("must be in 0..=256 (0 = auto), got {}", self.search_px),
            ));
        }
        if self.max_photos == 1 || self.max_photos > 64 {
            return Err(Error::invalid_param(
                "max_photos",
                format!("must be 0 (auto) or 2..=64, got {}", self.max_photos),
            ));
        }
        if !(self.flat_std >= 0.0 && self.flat_std.is_finite()) {
            return Err(Error::invalid_param("flat_std", format!("must be ≥ 0, got {}", self.flat_std)));
        }
        if self.max_anchors == 0 {
            return Err(Error::invalid_param("max_anchors", "must be at least 1"));
        }
        Ok(())
    }

    /// `sfm_support` is empty or holds one count per photo of `n_photos`.
    pub fn check_support(&self, n_photos: usize) -> Result<()> {
        if !self.sfm_support.is_empty() && self.sfm_support.len() != n_photos {
            return Err(Error::invalid_param(
                "sfm_support",
                format!("{} counts for {n_photos} photos (one per photo, or none)", self.sfm_support.len()),
            ));
        }
        Ok(())
    }

    /// The same parameters with `sfm_support` taken from the SfM points of `cameras` when it
    /// is empty and they have any (cameras imported without points leave it empty).
    pub fn with_support_of(&self, cameras: &crate::camera::CameraSet) -> CorrectionParams {
        let mut out = self.clone();
        if out.sfm_support.is_empty() {
            out.sfm_support = crate::sfm::support::observations_per_camera(cameras).unwrap_or_default();
        }
        out
    }

    /// The vertices the tiled colouring's global fit samples, at most.
    pub fn fit_points(&self) -> usize {
        if self.fit_points > 0 { self.fit_points } else { 16 * self.max_anchors }
    }

    /// Photos kept per point.
    pub fn per_point(&self) -> usize {
        match (self.max_photos, self.mode) {
            (0, CorrectionMode::Paper) => 3,
            (0, _) => 6,
            (k, _) => k,
        }
    }

    /// The sizes in use for a set of photos: those of the largest one's diagonal.
    pub fn sizes_for(&self, cameras: &[Camera]) -> ResolvedSizes {
        self.sizes(cameras.iter().map(|c| (c.width as f64).hypot(c.height as f64)).fold(0.0, f64::max))
    }

    /// Block and search sizes for photos with diagonal `diag` pixels.
    pub fn sizes(&self, diag: f64) -> ResolvedSizes {
        let block = if self.block_px > 0 { self.block_px } else { ((diag / 100.0).round() as usize | 1).clamp(7, 15) };
        let search = if self.search_px > 0.0 { self.search_px } else { (0.003 * diag).max(12.0) };
        let top_level = match self.mode {
            CorrectionMode::Consensus => {
                let mut l = 0;
                while (Self::TOP_RADIUS << l) as f64 + 0.5 < search && l < 5 {
                    l += 1;
                }
                // Level 1 is not stored (it would cost a quarter of the photo's memory).
                if l == 1 { 2 } else { l }
            }
            _ => 0,
        };
        ResolvedSizes { half_block: block / 2, search_px: search, top_level }
    }
}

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
    /// Its disagreement is far above every other photo's: its pose is wrong, and the projection
    /// leaves it out.
    pub wrong_pose: bool,
    /// The observations of triangulated SfM points the photo has, when known, and whether that
    /// is weak (below a fifth of the median over the photos): weak support lowers the bar of
    /// disagreement at which the photo is left out.
    #[serde(default)]
    pub sfm_support: Option<usize>,
    #[serde(default)]
    pub weak_support: bool,
}

impl PhotoCorrection {
    /// More than a fifth of the coarse searches hit the search limit.
    pub fn is_saturated(&self) -> bool {
        self.attempted >= 20 && self.saturated * 5 > self.attempted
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
