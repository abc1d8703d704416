//! What registration returns.

use crate::io::transform_json::TransformFile;
use crate::transform::Similarity;

/// Which convergence criterion stopped the refinement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Criterion {
    /// Every parameter change (translation, rotation, scale) fell below its threshold.
    ParametersStable,
    /// The relative change of the robust energy fell below its threshold.
    RmseRelativeChange,
}

/// Why refinement stopped. Reaching the cap is not an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    Converged(Criterion),
    MaxIterations,
}

impl StopReason {
    /// The name written to JSON and shown to users.
    pub fn as_str(&self) -> &'static str {
        match self {
            StopReason::Converged(Criterion::ParametersStable) => "converged_parameters",
            StopReason::Converged(Criterion::RmseRelativeChange) => "converged_rmse",
            StopReason::MaxIterations => "max_iterations",
        }
    }
}

/// The outcome of [`super::register`].
#[derive(Debug, Clone, PartialEq)]
pub struct IcpResult {
    /// Maps source points into the target frame: x_target = s R x_source + t.
    pub target_from_source: Similarity,
    /// RMS source-to-target distance over inlier source points, in target units (measured
    /// on the source sample of up to `max_samples` points, against the full target).
    pub rmse: f64,
    /// Fraction of source points with an inlier partner in the target (same sample).
    pub fitness: f64,
    /// Sampled source points with an inlier partner.
    pub n_correspondences: usize,
    /// Refinement iterations run (coarse-search iterations not counted).
    pub iterations: u32,
    pub stop_reason: StopReason,
    /// The inlier distance at the end, in target units.
    pub inlier_distance: f64,
    /// The scale ended on one of its bounds (a sign that the bounds are too tight).
    pub scale_at_bound: bool,
    /// Robust energy after each refinement iteration (for convergence plots).
    pub energy_history: Vec<f64>,
    /// At the start of refinement (index 0) and after each of its iterations: the RMS distance
    /// of the sampled source points to the target sample within that iteration's inlier
    /// distance (target units; NaN where none was within), and the scale. The inlier distance
    /// shrinks as the fit improves, so the RMSE falls for both reasons.
    pub rmse_history: Vec<f64>,
    pub scale_history: Vec<f64>,
    /// The start poses the coarse search ended with, the one refinement started from first,
    /// then the other finalists by their final score, then the rest by their coarse score.
    /// Empty when the coarse search did not run (a start pose given, or it was turned off).
    pub coarse_candidates: Vec<CoarseCandidate>,
}

/// A start pose the coarse search kept, and how it scored.
#[derive(Debug, Clone, PartialEq)]
pub struct CoarseCandidate {
    pub target_from_source: Similarity,
    /// The coarse search's trimmed bidirectional mean distance on its subsamples (target units;
    /// lower is better).
    pub coarse_score: f64,
    /// The finalists' tie-break on the full samples (target units), for the candidates within
    /// the finalist ratio of the best coarse score when there was more than one; `None` otherwise.
    pub final_score: Option<f64>,
    /// Refinement started from this pose.
    pub chosen: bool,
}

impl IcpResult {
    /// The file for a registration result.
    pub fn to_transform_file(&self) -> TransformFile {
        TransformFile {
            rmse: Some(self.rmse),
            fitness: Some(self.fitness),
            iterations: Some(self.iterations),
            stop_reason: Some(self.stop_reason.as_str().to_string()),
            ..TransformFile::from_similarity(&self.target_from_source)
        }
    }
}
