//! Automatic coarse alignment: no one drags the clouds together by hand.
//!
//! Scale from robust spreads, rotation hypotheses from principal axes (four sign
//! combinations) plus an even cover of SO(3), each refined briefly with SICP on small
//! subsamples, the best kept by a trimmed bidirectional error (successive halving).

use rayon::prelude::*;

use super::correspondence::{Problem, trimmed_mean_in_place};
use super::refine::{Estimator, MIN_INLIER_DISTANCE, RefineSettings, refine};
use super::result::CoarseCandidate;
use super::sampling::{robust_frame, sample_indices, uniform_rotations};
use crate::error::Result;
use crate::neighbors::NeighborIndex;
use crate::transform::Similarity;
use nalgebra::{Matrix3, Vector3};

/// Sizes of the coarse search. Fixed counts: the search costs the same whatever the clouds' size.
const SOURCE_SAMPLES: usize = 1000;
const TARGET_SAMPLES: usize = 2000;
const UNIFORM_ROTATIONS: usize = 128;
/// Stages of successive halving: hypotheses kept, iterations run on each, and how. The
/// point-to-plane stages converge fast, so the true basin stands out by its score.
const STAGES: [(usize, u32, Estimator); 3] =
    [(usize::MAX, 6, Estimator::PointToPlane), (16, 10, Estimator::PointToPlane), (4, 15, Estimator::PointToPlane)];
/// Neighbours for the target subsample's normals.
const NORMAL_NEIGHBOURS: usize = 12;
/// Fraction of each direction's distances kept by the score (overlap may be partial).
const SCORE_KEEP: f64 = 0.5;
/// Fraction of farthest points dropped when measuring each cloud's frame.
const FRAME_TRIM: f64 = 0.1;

/// The robust scale ratio target/source, the start of the scale bounds.
pub fn spread_ratio(source: &[[f64; 3]], target: &[[f64; 3]]) -> f64 {
    let (s, t) = subsamples(source, target);
    robust_frame(&t, FRAME_TRIM).spread / robust_frame(&s, FRAME_TRIM).spread
}

/// Start poses near the global optimum with their scores (a trimmed bidirectional mean distance),
/// best first: the last stage's survivors (up to 4), so the caller can decide between close ones
/// on more points.
pub fn coarse_align(
    source: &[[f64; 3]],
    target: &[[f64; 3]],
    scale: f64,
    scale_bounds: (f64, f64),
    inlier_multiplier: f64,
    progress: &(dyn Fn(f64) + Sync),
) -> Result<Vec<(Similarity, f64)>> {
    let (src, tgt) = subsamples(source, target);
    let fs = robust_frame(&src, FRAME_TRIM);
    let ft = robust_frame(&tgt, FRAME_TRIM);
    let src_index = NeighborIndex::build(&src)?;
    let tgt_index = NeighborIndex::build(&tgt)?;
    let all_src: Vec<u32> = (0..src.len() as u32).collect();
    let all_tgt: Vec<u32> = (0..tgt.len() as u32).collect();
    let normals = crate::normals::estimate_normals(&tgt_index, &tgt, NORMAL_NEIGHBOURS);
    let problem = Problem {
        source_index: &src_index,
        target_index: &tgt_index,
        source_samples: &all_src,
        target_samples: &all_tgt,
        target_normals: Some(&normals),
    };
    let diagonal = crate::cloud::bounds_of(&tgt).map(|b| b.diagonal()).unwrap_or(1.0);

    let flips = [
        Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 1.0)),
        Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0)),
        Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0)),
        Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)),
    ];
    let mut rotations: Vec<Matrix3<f64>> = flips.iter().map(|f| ft.axes * f * fs.axes.transpose()).collect();
    rotations.extend(uniform_rotations(UNIFORM_ROTATIONS));
    let centre_s = Vector3::from(fs.centre);
    let centre_t = Vector3::from(ft.centre);
    let mut candidates: Vec<(Similarity, f64)> = rotations
        .into_iter()
        .map(|r| (Similarity::new(scale, r, centre_t - scale * (r * centre_s)), f64::INFINITY))
        .collect();

    let total_work: f64 = STAGES
        .iter()
        .scan(candidates.len(), |n, &(keep, it, _)| {
            *n = (*n).min(keep);
            Some(*n as f64 * it as f64)
        })
        .sum();
    let mut done = 0.0;
    for &(keep, iterations, estimator) in &STAGES {
        candidates.truncate(keep);
        let settings = RefineSettings {
            estimator,
            max_iterations: iterations,
            anderson_depth: 5,
            criteria: Default::default(),
            scale_bounds,
            inlier_multiplier,
            max_distance: f64::INFINITY,
            min_distance: MIN_INLIER_DISTANCE * diagonal,
            target_diagonal: diagonal,
        };
        let refined: Vec<Option<(Similarity, f64)>> = candidates
            .par_iter()
            .map(|(start, _)| {
                let outcome = refine(&problem, *start, &settings).ok()?;
                Some((outcome.transform, score(&problem, &outcome.transform)))
            })
            .collect();
        candidates = refined.into_iter().flatten().collect();
        // Stable sort: equal scores keep hypothesis order, so the pick is deterministic.
        candidates.sort_by(|a, b| a.1.total_cmp(&b.1));
        done += candidates.len() as f64 * iterations as f64;
        progress((done / total_work).min(1.0));
        if candidates.is_empty() {
            break;
        }
    }
    if candidates.is_empty() {
        return Err(crate::error::Error::TooFewCorrespondences {
            found: 0,
            required: 3,
            context: "no rotation hypothesis of the coarse alignment could be refined".into(),
        });
    }
    Ok(candidates)
}

/// The coarse survivors (`list`, best coarse score first) as the report shows them: the
/// `chosen` finalist first, then the other finalists by `final_scores` (the first `final_scores.len()`
/// entries of `list` are the finalists; none when there was a single one), then the rest in
/// coarse order. Ties keep coarse order.
pub fn ranked_candidates(list: &[(Similarity, f64)], final_scores: &[f64], chosen: usize) -> Vec<CoarseCandidate> {
    let mut out: Vec<(usize, CoarseCandidate)> = list
        .iter()
        .enumerate()
        .map(|(i, (t, s))| {
            let c = CoarseCandidate {
                target_from_source: *t,
                coarse_score: *s,
                final_score: final_scores.get(i).copied(),
                chosen: i == chosen,
            };
            (i, c)
        })
        .collect();
    out.sort_by(|(i, a), (j, b)| {
        let key = |c: &CoarseCandidate| (!c.chosen, c.final_score.is_none());
        key(a).cmp(&key(b)).then_with(|| match (a.final_score, b.final_score) {
            (Some(x), Some(y)) => x.total_cmp(&y).then(i.cmp(j)),
            _ => i.cmp(j),
        })
    });
    out.into_iter().map(|(_, c)| c).collect()
}

/// The finalists' tie-break on the full problem: the mean distance of the 90 % nearest source
/// samples to the target plus that of the 50 % nearest target samples to the source. Small
/// asymmetric features (a handle, relief) that fix the turn of a nearly symmetric object touch
/// few points, so the source side must keep most of them to see them.
pub fn final_score(problem: &Problem<'_>, t: &Similarity) -> f64 {
    let m = problem.find_matches(t);
    let mut fwd: Vec<f64> = m.forward.iter().map(|p| p.distance).collect();
    let mut rev: Vec<f64> = m.reverse.iter().map(|p| p.distance).collect();
    trimmed_mean_in_place(&mut fwd, 0.9) + trimmed_mean_in_place(&mut rev, SCORE_KEEP)
}

/// Trimmed bidirectional mean distance in target units: low when the clouds overlap well,
/// and high for a collapsed source, whose few points cannot explain the target.
pub fn score(problem: &Problem<'_>, t: &Similarity) -> f64 {
    let m = problem.find_matches(t);
    let mut fwd: Vec<f64> = m.forward.iter().map(|p| p.distance).collect();
    let mut rev: Vec<f64> = m.reverse.iter().map(|p| p.distance).collect();
    trimmed_mean_in_place(&mut fwd, SCORE_KEEP) + trimmed_mean_in_place(&mut rev, SCORE_KEEP)
}

fn subsamples(source: &[[f64; 3]], target: &[[f64; 3]]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let pick = |pts: &[[f64; 3]], k: usize, seed: u64| -> Vec<[f64; 3]> {
        sample_indices(pts.len(), k, seed).into_iter().map(|i| pts[i as usize]).collect()
    };
    (pick(source, SOURCE_SAMPLES, 0x5eed_0001), pick(target, TARGET_SAMPLES, 0x5eed_0002))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candidates_rank_the_chosen_finalist_first_then_finalists_then_the_rest() {
        let t = |x: f64| Similarity::new(1.0, Matrix3::identity(), Vector3::new(x, 0.0, 0.0));
        let list = vec![(t(0.0), 1.0), (t(1.0), 1.1), (t(2.0), 1.2), (t(3.0), 5.0), (t(4.0), 6.0)];
        // Three finalists; the second has the best final score, the first and third tie.
        let ranked = ranked_candidates(&list, &[0.5, 0.3, 0.5], 1);
        let xs: Vec<f64> = ranked.iter().map(|c| c.target_from_source.translation.x).collect();
        assert_eq!(xs, [1.0, 0.0, 2.0, 3.0, 4.0]);
        assert!(ranked[0].chosen && ranked.iter().filter(|c| c.chosen).count() == 1);
        assert_eq!(
            ranked.iter().map(|c| c.final_score).collect::<Vec<_>>(),
            [Some(0.3), Some(0.5), Some(0.5), None, None]
        );
        // A single finalist: no final scores, the coarse best is chosen.
        let ranked = ranked_candidates(&list, &[], 0);
        assert!(ranked[0].chosen && ranked[0].coarse_score == 1.0 && ranked.iter().all(|c| c.final_score.is_none()));
        assert!(ranked_candidates(&[], &[], 0).is_empty());
    }
}
