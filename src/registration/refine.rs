//! The SICP loop: match both directions, solve for the similarity, accelerate, repeat.

use super::anderson::{Anderson, Chart};
use super::convergence::{self, Iterate};
use super::correspondence::{Matches, Problem};
use super::estimate::PlaneSums;
use super::params::ConvergenceCriteria;
use super::result::StopReason;
use crate::error::{Error, Result};
use crate::transform::Similarity;

/// How each iteration turns pairs into a transform.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Estimator {
    /// Closed-form weighted similarity on point pairs (Zhu et al.), Anderson-accelerated.
    PointToPoint,
    /// One Gauss–Newton step on point-to-plane residuals with scale, using the target's
    /// normals; converges in few iterations where point-to-point slides slowly.
    PointToPlane,
}

/// How one refinement runs.
#[derive(Debug, Clone)]
pub struct RefineSettings {
    pub estimator: Estimator,
    pub max_iterations: u32,
    pub anderson_depth: usize,
    pub criteria: ConvergenceCriteria,
    /// Scale bounds for the solve; equal bounds hold the scale fixed.
    pub scale_bounds: (f64, f64),
    /// Inlier cut-off as a multiple of the median forward residual.
    pub inlier_multiplier: f64,
    /// The cut-off starts at, and never exceeds, this (target units).
    pub max_distance: f64,
    /// The cut-off never falls below this (target units), so exact data cannot reach 0.
    pub min_distance: f64,
    /// For the relative translation criterion and the parameter chart.
    pub target_diagonal: f64,
}

/// What a refinement ends with.
#[derive(Debug, Clone)]
pub struct RefineOutcome {
    pub transform: Similarity,
    pub iterations: u32,
    pub stop_reason: StopReason,
    /// The final inlier cut-off.
    pub inlier_distance: f64,
    pub energy_history: Vec<f64>,
    /// At the start and after each iteration: the RMS distance of the source-to-target pairs
    /// within that iteration's inlier distance (NaN when none is), and the scale.
    pub rmse_history: Vec<f64>,
    pub scale_history: Vec<f64>,
}

/// The inlier cut-off's floor, as a fraction of the target's diagonal. Exact data (a cloud
/// registered onto a copy of itself) has zero residuals, and data stored as `f32` (PLY, PCL)
/// is quantised to about 6e-8 of its extent: the floor sits above both.
pub const MIN_INLIER_DISTANCE: f64 = 1e-6;

/// The smallest number of weighted pairs that determine a similarity.
const MIN_PAIRS: usize = 3;

/// Runs SICP from `start`. The cut-off starts at `inlier_multiplier` times the median
/// residual (capped by `max_distance`) and only shrinks: coarse to fine.
pub fn refine(problem: &Problem<'_>, start: Similarity, settings: &RefineSettings) -> Result<RefineOutcome> {
    let source = problem.source_index.points();
    let target = problem.target_index.points();
    let source_centroid = centroid_of_samples(source, problem.source_samples);
    let target_origin = crate::cloud::centroid_of(target).unwrap_or([0.0; 3]);
    let origins = (source_centroid, target_origin);
    let normals = match settings.estimator {
        Estimator::PointToPoint => None,
        Estimator::PointToPlane => Some(
            problem
                .target_normals
                .ok_or_else(|| Error::invalid_param("estimator", "point-to-plane needs target normals"))?,
        ),
    };
    let mut chart = Chart::new(&start, source_centroid, settings.target_diagonal);
    let mut anderson = Anderson::new(if normals.is_some() { 0 } else { settings.anderson_depth });

    let mut current = start;
    let mut matches = problem.find_matches(&current);
    let mut tau = next_cutoff(settings.max_distance, &matches, settings, true);
    let mut accepted =
        Iterate { transform: current, moved_centroid: current.apply(&source_centroid), energy: matches.energy(tau) };
    let mut history = vec![accepted.energy];
    let mut rmse_history = vec![matches.inlier_rmse(tau).unwrap_or(f64::NAN)];
    let mut scale_history = vec![current.scale];
    let mut stop_reason = StopReason::MaxIterations;
    let mut iterations = 0;

    while iterations < settings.max_iterations {
        iterations += 1;
        let stepped = match normals {
            None => {
                let sums = matches.pair_sums(source, target, tau, origins);
                sums.solve(Some(settings.scale_bounds))
                    .filter(|_| sums.count() >= MIN_PAIRS)
                    .ok_or_else(|| too_few(sums.count(), tau))?
            }
            Some(normals) => plane_step(&matches, &current, source, target, normals, tau, source_centroid, settings)?,
        };

        // Anderson proposal, checked against the plain step: keep it only if the energy drops.
        let x = chart.to_params(&current);
        let proposal =
            clamp_scale(chart.to_similarity(&anderson.propose(&x, &chart.to_params(&stepped))), settings.scale_bounds);
        let mut next = proposal;
        let mut next_matches = problem.find_matches(&next);
        let mut energy = next_matches.energy(tau);
        if energy > accepted.energy && proposal != stepped {
            anderson.reset();
            next = stepped;
            next_matches = problem.find_matches(&next);
            energy = next_matches.energy(tau);
        }

        // Shrink the cut-off when the residuals have; the energy changes meaning, so the
        // acceleration history and the energy criterion restart.
        let new_tau = next_cutoff(tau, &next_matches, settings, false);
        let tau_changed = new_tau < tau;
        if tau_changed {
            tau = new_tau;
            energy = next_matches.energy(tau);
            anderson.reset();
        }

        let candidate = Iterate { transform: next, moved_centroid: next.apply(&source_centroid), energy };
        let stop = if tau_changed {
            None
        } else {
            convergence::check(&accepted, &candidate, &settings.criteria, settings.target_diagonal)
        };
        accepted = candidate;
        history.push(energy);
        rmse_history.push(next_matches.inlier_rmse(tau).unwrap_or(f64::NAN));
        scale_history.push(next.scale);
        current = next;
        matches = next_matches;
        if let Some(reason) = stop {
            stop_reason = reason;
            break;
        }
        // Keep the chart's rotation vector small, where its log map is smooth.
        if Chart::rotation_offset(&chart.to_params(&current)) > 1.0 {
            chart = Chart::new(&current, source_centroid, settings.target_diagonal);
            anderson.reset();
        }
    }

    Ok(RefineOutcome {
        transform: current,
        iterations,
        stop_reason,
        inlier_distance: tau,
        energy_history: history,
        rmse_history,
        scale_history,
    })
}

/// One Gauss–Newton point-to-plane step from `current`, both directions weighted 1/N and
/// by the Tukey weight of the pair's Euclidean distance.
#[allow(clippy::too_many_arguments)]
fn plane_step(
    matches: &Matches,
    current: &Similarity,
    source: &[[f64; 3]],
    target: &[[f64; 3]],
    normals: &[[f64; 3]],
    tau: f64,
    source_centroid: [f64; 3],
    settings: &RefineSettings,
) -> Result<Similarity> {
    let mut sums = PlaneSums::new(current.apply(&source_centroid));
    matches.for_each_weighted(tau, |p, w| {
        let n = &normals[p.target as usize];
        if n != &[0.0; 3] {
            sums.add(&current.apply(&source[p.source as usize]), &target[p.target as usize], n, w);
        }
    });
    let fixed = settings.scale_bounds.0 == settings.scale_bounds.1;
    let step = sums.solve(fixed).filter(|_| sums.count() >= 7).ok_or_else(|| too_few(sums.count(), tau))?;
    Ok(clamp_scale(step.compose(current), settings.scale_bounds))
}

/// The cut-off after matching: `multiplier` × median residual, never above the previous
/// one (after the first, it shrinks only by 5 % or more, so jitter does not restart the history).
fn next_cutoff(previous: f64, matches: &Matches, settings: &RefineSettings, first: bool) -> f64 {
    let proposed = (settings.inlier_multiplier * matches.median_forward_distance())
        .min(settings.max_distance)
        .max(settings.min_distance);
    if first || proposed < 0.95 * previous { proposed.min(previous) } else { previous }
}

fn clamp_scale(mut t: Similarity, (lo, hi): (f64, f64)) -> Similarity {
    t.scale = t.scale.clamp(lo, hi);
    t
}

fn centroid_of_samples(points: &[[f64; 3]], samples: &[u32]) -> [f64; 3] {
    let mut c = [0.0; 3];
    for &i in samples {
        for k in 0..3 {
            c[k] += points[i as usize][k];
        }
    }
    let n = samples.len().max(1) as f64;
    [c[0] / n, c[1] / n, c[2] / n]
}

fn too_few(found: usize, tau: f64) -> Error {
    Error::TooFewCorrespondences {
        found,
        required: MIN_PAIRS,
        context: format!("no non-degenerate set of pairs within the inlier distance {tau:.6e}"),
    }
}
