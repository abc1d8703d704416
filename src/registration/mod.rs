//! Stage 2: scale ICP with bidirectional distance (SICP, Zhu et al. 2010) maps the SfM cloud,
//! and with it every camera, into the scan's frame and units.
//!
//! [`register`] validates both clouds, finds a start pose automatically (unless given one),
//! and refines it with trimmed, robustly weighted, Anderson-accelerated SICP on samples of
//! both clouds, against kd-trees built once on the full clouds.

pub mod anderson;
pub mod coarse;
pub mod convergence;
pub mod correspondence;
pub mod estimate;
pub mod params;
pub mod refine;
pub mod result;
pub mod sampling;

pub use params::{ConvergenceCriteria, IcpParams};
pub use result::{CoarseCandidate, Criterion, IcpResult, StopReason};

use rayon::prelude::*;

use crate::cloud::{validate_finite, validate_spread};
use crate::error::{Error, Result};
use crate::neighbors::NeighborIndex;
use crate::transform::Similarity;
use correspondence::Problem;
use refine::{Estimator, MIN_INLIER_DISTANCE, RefineSettings};

/// A long step of registration, for progress reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Building the kd-trees.
    Index,
    /// Searching rotation hypotheses.
    Coarse,
    /// Refining on the full clouds.
    Refine,
}

/// Without a user bound, the scale may move this factor either way from its start.
const DEFAULT_SCALE_RANGE: f64 = 4.0;
/// Closed-form iterations before the point-to-plane stage takes over.
const WARM_UP_ITERATIONS: u32 = 30;
/// Neighbours for target normals.
const NORMAL_NEIGHBOURS: usize = 16;
/// Coarse finalists within this factor of the best coarse score are compared on the full samples.
const FINALIST_RATIO: f64 = 1.5;

/// Registers `source` onto `target`: returns `target_from_source`, the similarity with
/// x_target = s R x_source + t. With `initial`, refinement starts there and the coarse
/// search is skipped; otherwise the coarse search runs if `params.coarse_alignment`, and
/// refinement starts from the identity if not.
pub fn register(
    source: &[[f64; 3]],
    target: &[[f64; 3]],
    params: &IcpParams,
    initial: Option<&Similarity>,
) -> Result<IcpResult> {
    register_with_progress(source, target, params, initial, &|_, _| {})
}

/// [`register`] with a progress callback (stage, fraction done in 0..=1), called from the
/// calling thread or from rayon workers.
pub fn register_with_progress(
    source: &[[f64; 3]],
    target: &[[f64; 3]],
    params: &IcpParams,
    initial: Option<&Similarity>,
    progress: &(dyn Fn(Stage, f64) + Sync),
) -> Result<IcpResult> {
    params.validate()?;
    validate_finite(source, "source")?;
    validate_finite(target, "target")?;
    validate_spread(source, "source")?;
    validate_spread(target, "target")?;
    if let Some(t) = initial {
        validate_initial(t)?;
    }
    let diagonal = crate::cloud::bounds_of(target).expect("validated").diagonal();

    // The scale the search starts from sets the default bounds.
    let start_scale = match initial {
        Some(t) => t.scale,
        None if params.estimate_scale => coarse::spread_ratio(source, target),
        None => 1.0,
    };
    let scale_bounds = if !params.estimate_scale {
        (start_scale, start_scale)
    } else {
        params.scale_bounds.unwrap_or((start_scale / DEFAULT_SCALE_RANGE, start_scale * DEFAULT_SCALE_RANGE))
    };
    let start_scale = start_scale.clamp(scale_bounds.0, scale_bounds.1);

    progress(Stage::Index, 0.0);
    let (source_index, target_index) = rayon::join(|| NeighborIndex::build(source), || NeighborIndex::build(target));
    let (source_index, target_index) = (source_index?, target_index?);
    progress(Stage::Index, 1.0);

    // The coarse search's survivors (best first); those whose coarse score is close to the best
    // are the finalists, decided below on more points.
    let coarse_list = match initial {
        None if params.coarse_alignment => {
            coarse::coarse_align(source, target, start_scale, scale_bounds, params.inlier_multiplier, &|f| {
                progress(Stage::Coarse, f)
            })?
        }
        _ => Vec::new(),
    };
    let finalists: Vec<Similarity> = match initial {
        Some(t) => vec![*t],
        None if params.coarse_alignment => {
            let best = coarse_list[0].1;
            coarse_list.iter().filter(|(_, s)| *s <= FINALIST_RATIO * best).map(|(t, _)| *t).collect()
        }
        None => vec![Similarity::identity()],
    };

    // Per-iteration matching runs on samples: against a target sample with normals (the
    // full target only supplies those normals and the final figures), from a source sample.
    let source_samples = sampling::sample_indices(source.len(), params.max_samples, 0x5eed_0003);
    let target_sample: Vec<[f64; 3]> = sampling::sample_indices(target.len(), params.max_samples, 0x5eed_0004)
        .into_iter()
        .map(|j| target[j as usize])
        .collect();
    let sample_index = NeighborIndex::build(&target_sample)?;
    let normals = params
        .point_to_plane
        .then(|| crate::normals::estimate_normals(&sample_index, &target_sample, NORMAL_NEIGHBOURS));
    let all_target_samples: Vec<u32> =
        if params.bidirectional { (0..target_sample.len() as u32).collect() } else { Vec::new() };
    let problem = Problem {
        source_index: &source_index,
        target_index: &sample_index,
        source_samples: &source_samples,
        target_samples: &all_target_samples,
        target_normals: normals.as_deref(),
    };
    let mut settings = RefineSettings {
        estimator: Estimator::PointToPoint,
        max_iterations: params.max_iterations,
        anderson_depth: params.anderson_depth,
        criteria: params.criteria,
        scale_bounds,
        inlier_multiplier: params.inlier_multiplier,
        max_distance: params.max_correspondence_distance.unwrap_or(f64::INFINITY),
        min_distance: MIN_INLIER_DISTANCE * diagonal,
        target_diagonal: diagonal,
    };
    progress(Stage::Refine, 0.0);
    // Close finalists are scored again on the full samples, with most of the source kept (see
    // `coarse::final_score`); the best starts the refinement. A clear coarse winner is alone.
    let final_scores: Vec<f64> = if finalists.len() > 1 {
        finalists.iter().map(|t| coarse::final_score(&problem, t)).collect()
    } else {
        Vec::new()
    };
    // The first of equal scores wins (finalists are in coarse order): deterministic.
    let chosen = (1..final_scores.len()).fold(0, |b, i| if final_scores[i] < final_scores[b] { i } else { b });
    let start = finalists[chosen];
    let coarse_candidates = coarse::ranked_candidates(&coarse_list, &final_scores, chosen);
    let mut outcome = if params.point_to_plane {
        // Closed-form SICP brings the clouds into the plane step's basin; the plane step
        // then converges in a few iterations where point-to-point would slide for hundreds.
        settings.max_iterations = params.max_iterations.min(WARM_UP_ITERATIONS);
        settings.criteria = ConvergenceCriteria { rmse_relative_change: 1e-4, ..params.criteria };
        let warm = refine::refine(&problem, start, &settings)?;
        progress(Stage::Refine, 0.5);
        settings.estimator = Estimator::PointToPlane;
        settings.max_iterations = (params.max_iterations - warm.iterations).max(1);
        settings.criteria = params.criteria;
        settings.max_distance = warm.inlier_distance;
        let mut fine = refine::refine(&problem, warm.transform, &settings)?;
        fine.iterations += warm.iterations;
        let mut history = warm.energy_history;
        history.extend(fine.energy_history);
        fine.energy_history = history;
        // The plane stage starts where the warm-up ended: its first entry repeats that pose.
        for (w, f) in [(warm.rmse_history, &mut fine.rmse_history), (warm.scale_history, &mut fine.scale_history)] {
            let mut series = w;
            series.extend(f.iter().skip(1));
            *f = series;
        }
        fine
    } else {
        refine::refine(&problem, start, &settings)?
    };
    progress(Stage::Refine, 1.0);
    outcome.energy_history.shrink_to_fit();

    // Figures against the full target, over the source sample (up to `max_samples` points:
    // the fitness of a 30k sample is within a few tenths of a percent of the whole cloud's).
    let t = outcome.transform;
    let tau = outcome.inlier_distance;
    let inlier_sq: Vec<Option<f64>> = source_samples
        .par_iter()
        .map(|&i| &source[i as usize])
        .with_min_len(1024)
        .map(|p| {
            let (_, d) = target_index.nearest(&t.apply(p));
            (d < tau).then_some(d * d)
        })
        .collect();
    let n_correspondences = inlier_sq.iter().flatten().count();
    if n_correspondences < 3 {
        return Err(Error::TooFewCorrespondences {
            found: n_correspondences,
            required: 3,
            context: format!("source points within {tau:.6e} of the target after refinement"),
        });
    }
    let rmse = (inlier_sq.iter().flatten().sum::<f64>() / n_correspondences as f64).sqrt();
    Ok(IcpResult {
        target_from_source: t,
        rmse,
        fitness: n_correspondences as f64 / source_samples.len() as f64,
        n_correspondences,
        iterations: outcome.iterations,
        stop_reason: outcome.stop_reason,
        inlier_distance: tau,
        scale_at_bound: t.scale <= scale_bounds.0 || t.scale >= scale_bounds.1,
        energy_history: outcome.energy_history,
        rmse_history: outcome.rmse_history,
        scale_history: outcome.scale_history,
        coarse_candidates,
    })
}

fn validate_initial(t: &Similarity) -> Result<()> {
    if !(t.scale.is_finite() && t.scale > 0.0) {
        return Err(Error::invalid_param("initial.scale", format!("must be finite and > 0, got {}", t.scale)));
    }
    if !crate::transform::is_rotation(&t.rotation, 1e-6) {
        return Err(Error::invalid_param("initial.rotation", "is not orthonormal with determinant +1"));
    }
    if !t.translation.iter().all(|v| v.is_finite()) {
        return Err(Error::invalid_param("initial.translation", "has a non-finite component"));
    }
    Ok(())
}
