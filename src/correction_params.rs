//! The local correction's parameters: plain data, below both the projection (whose
//! `ProjectionParams` carries them to the job and validates them) and the correction (which
//! runs them), so that neither module imports the other for them. Re-exported by
//! [`crate::correction`].

use crate::camera::Camera;
use crate::error::{Error, Result};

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

/// Where the consensus places its anchors (the points whose blocks it matches) when the scan
/// has more of them than `max_anchors`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum AnchorPlacement {
    /// Every ⌈m / max⌉-th of the m eligible points, texture or not (default).
    #[default]
    Stride,
    /// Where the blend's colours vary in two directions (the structure tensor's smaller
    /// eigenvalue over the coarse and the fine block), one per block-sized cell of each
    /// reference photo before any cell gets a second. It matches 1.2-2.9 times as many blocks
    /// on the suite's flat and banded scenes, but is not the default: on a relief with cells
    /// (suite seed 334876) the photos at the ends of the arc lose their partner blocks and
    /// three fields are refused (-0.47 dB), and on a bowl (11465454) the exact cameras move
    /// 1.2 dB from their blend (see `BENCHMARKS.md`, issue 23 part 6).
    Texture,
    /// The uniform stride, each stride anchor whose block is flat in the blend (its texture
    /// score, as for `Texture`, below a tenth of the scores' 90th percentile) moved to the
    /// best point no anchor holds in the nearest block-sized cell of its reference photo where
    /// the blend's colours vary, within 8 block widths; where the stride lands on texture
    /// nothing moves, and every photo keeps as many anchors as it references on the stride.
    /// Not the default: on the 24-seed suite it is a wash (median +0.03 dB with masks, -1.60
    /// to +0.63 dB), the bowl 11465454's exact cameras come back 0.54 dB (masks) and 1.80 dB
    /// (none) below their blend, and the relief with flat areas it was aimed at (10422477)
    /// does not gain (see `BENCHMARKS.md`, issue 23 part 6).
    Moved,
}

/// Parameters of the correction. Sizes of 0 follow the photos' resolution.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CorrectionParams {
    pub mode: CorrectionMode,
    /// Block side in pixels (odd); 0: about 1 % of the photo diagonal, 7 to 15.
    pub block_px: usize,
    /// Largest displacement searched, pixels; 0: max(12, 2 % of the diagonal), reached coarse to
    /// fine, and a photo whose searches saturate widens its own once
    /// ([`ResolvedSizes::widened_px`]); the paper's mode: max(12, 0.3 % of the diagonal).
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
    /// for a wrong pose at a lower colour disagreement ([`crate::correction::pose_check::judge`]).
    #[serde(default)]
    pub sfm_support: Vec<usize>,
    /// Consensus: where the anchors go ([`AnchorPlacement`]).
    #[serde(default)]
    pub anchor_placement: AnchorPlacement,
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
            anchor_placement: AnchorPlacement::Stride,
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
    /// Consensus, automatic search: the limit a photo whose coarse searches saturate widens its
    /// own search to, once, before it is reported (twice `search_px`); 0 with an explicit
    /// search, which is kept as given.
    #[serde(default)]
    pub widened_px: f64,
}

impl CorrectionParams {
    /// The consensus search radius at the coarsest level, pixels of that level (at most; beyond
    /// it only at level 5, the coarsest kept).
    pub const TOP_RADIUS: usize = 4;
    /// The automatic search reaches this fraction of the photo's diagonal: two photos' errors
    /// together (the search is between photos) of a few hundredths of a degree at 20 MP, or
    /// 16 px at 640 × 480.
    pub const SEARCH_DIAGONAL: f64 = 0.02;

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
            out.sfm_support = crate::sfm_support::observations_per_camera(cameras).unwrap_or_default();
        }
        out
    }

    /// The same parameters with `sfm_support` taken from each photo's own count (the SfM
    /// support of the camera it was given, from [`crate::sfm_support::observations_per_camera`]
    /// of that camera's set) when it is empty and every photo has one; a photo without (a
    /// camera set without SfM points) leaves it empty for all, as [`Self::with_support_of`]
    /// does for such a camera set, since a median over some of the photos would be no other
    /// run's.
    pub fn with_photo_support(&self, per_photo: &[Option<usize>]) -> CorrectionParams {
        let mut out = self.clone();
        if out.sfm_support.is_empty() {
            out.sfm_support = per_photo.iter().copied().collect::<Option<Vec<usize>>>().unwrap_or_default();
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

    /// The automatic search's fraction of the diagonal: [`Self::SEARCH_DIAGONAL`] for the
    /// consensus (coarse to fine), 0.3 % for the paper's exhaustive full-resolution search.
    fn search_diagonal(&self) -> f64 {
        match self.mode {
            CorrectionMode::Consensus => Self::SEARCH_DIAGONAL,
            _ => 0.003,
        }
    }

    /// Block and search sizes for photos with diagonal `diag` pixels.
    pub fn sizes(&self, diag: f64) -> ResolvedSizes {
        let block = if self.block_px > 0 { self.block_px } else { ((diag / 100.0).round() as usize | 1).clamp(7, 15) };
        let search = if self.search_px > 0.0 { self.search_px } else { (self.search_diagonal() * diag).max(12.0) };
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
        let widened_px = match self.mode {
            CorrectionMode::Consensus if self.search_px == 0.0 => 2.0 * search,
            _ => 0.0,
        };
        ResolvedSizes { half_block: block / 2, search_px: search, top_level, widened_px }
    }
}
