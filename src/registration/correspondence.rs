//! Closest-point matching in both directions (rayon), and the robust weights applied to it.

use rayon::prelude::*;

use super::estimate::PairSums;
use crate::neighbors::NeighborIndex;
use crate::transform::Similarity;

/// The fixed inputs of one refinement: both clouds, a kd-tree on each (built once), and
/// which points of each are matched per iteration.
pub struct Problem<'a> {
    pub source_index: &'a NeighborIndex<'a>,
    pub target_index: &'a NeighborIndex<'a>,
    /// Source points matched source → target.
    pub source_samples: &'a [u32],
    /// Target points matched target → source; empty when the reverse term is off.
    pub target_samples: &'a [u32],
    /// Unit normals of the target's indexed points, for the point-to-plane estimator.
    pub target_normals: Option<&'a [[f64; 3]]>,
}

/// One matched pair: a source index, a target index, and their distance in target units.
#[derive(Debug, Clone, Copy)]
pub struct Pair {
    pub source: u32,
    pub target: u32,
    pub distance: f64,
}

/// Pairs found in both directions under one transform.
#[derive(Debug, Clone, Default)]
pub struct Matches {
    pub forward: Vec<Pair>,
    pub reverse: Vec<Pair>,
}

impl Problem<'_> {
    /// Matches under `target_from_source`. The reverse direction queries T⁻¹(d) in the tree
    /// of the untransformed source: nearest neighbours are invariant under a similarity, so
    /// that tree never needs rebuilding (algorithms.md §1.3); its distances scale by s.
    pub fn find_matches(&self, target_from_source: &Similarity) -> Matches {
        let source = self.source_index.points();
        let target = self.target_index.points();
        let forward = self
            .source_samples
            .par_iter()
            .with_min_len(512)
            .map(|&i| {
                let (j, d) = self.target_index.nearest(&target_from_source.apply(&source[i as usize]));
                Pair { source: i, target: j as u32, distance: d }
            })
            .collect();
        let source_from_target = target_from_source.inverse();
        let s = target_from_source.scale;
        let reverse = self
            .target_samples
            .par_iter()
            .with_min_len(512)
            .map(|&j| {
                let (i, d) = self.source_index.nearest(&source_from_target.apply(&target[j as usize]));
                Pair { source: i as u32, target: j, distance: d * s }
            })
            .collect();
        Matches { forward, reverse }
    }
}

/// Tukey biweight on a distance with cut-off `tau`: the IRLS weight ρ'(d)/d, up to a constant.
#[inline]
pub fn tukey_weight(d: f64, tau: f64) -> f64 {
    if d >= tau {
        0.0
    } else {
        let u = 1.0 - (d / tau).powi(2);
        u * u
    }
}

/// Tukey biweight loss ρ(d) with cut-off `tau`; saturates at τ²/6.
#[inline]
pub fn tukey_loss(d: f64, tau: f64) -> f64 {
    let c = tau * tau / 6.0;
    if d >= tau { c } else { c * (1.0 - (1.0 - (d / tau).powi(2)).powi(3)) }
}

impl Matches {
    /// The robust bidirectional energy: each direction's mean loss, summed (Zhu et al.'s
    /// 1/N_m and 1/N_d weighting, with the Tukey loss in place of the square).
    pub fn energy(&self, tau: f64) -> f64 {
        mean_loss(&self.forward, tau) + mean_loss(&self.reverse, tau)
    }

    /// Weighted pairs for the closed-form solve, each direction weighted 1/N.
    pub fn pair_sums(
        &self,
        source: &[[f64; 3]],
        target: &[[f64; 3]],
        tau: f64,
        origins: ([f64; 3], [f64; 3]),
    ) -> PairSums {
        let mut sums = PairSums::with_origins(origins.0, origins.1);
        self.for_each_weighted(tau, |p, w| sums.add(&source[p.source as usize], &target[p.target as usize], w));
        sums
    }

    /// Calls `f` on every pair with a positive weight: its Tukey weight times 1/N of its
    /// direction, in a fixed order (forward, then reverse) so sums are deterministic.
    pub fn for_each_weighted(&self, tau: f64, mut f: impl FnMut(&Pair, f64)) {
        for pairs in [&self.forward, &self.reverse] {
            if pairs.is_empty() {
                continue;
            }
            let per_pair = 1.0 / pairs.len() as f64;
            for p in pairs.iter() {
                let w = tukey_weight(p.distance, tau);
                if w > 0.0 {
                    f(p, w * per_pair);
                }
            }
        }
    }

    /// RMS source-to-target distance of the forward pairs closer than `tau` (target units);
    /// `None` when no pair is.
    pub fn inlier_rmse(&self, tau: f64) -> Option<f64> {
        let (sum, n) = self
            .forward
            .iter()
            .filter(|p| p.distance < tau)
            .fold((0.0, 0usize), |(s, n), p| (s + p.distance * p.distance, n + 1));
        (n > 0).then(|| (sum / n as f64).sqrt())
    }

    /// Median source-to-target distance (the robust residual scale); 0 when empty.
    pub fn median_forward_distance(&self) -> f64 {
        let mut d: Vec<f64> = self.forward.iter().map(|p| p.distance).collect();
        median_in_place(&mut d)
    }
}

fn mean_loss(pairs: &[Pair], tau: f64) -> f64 {
    if pairs.is_empty() {
        return 0.0;
    }
    pairs.iter().map(|p| tukey_loss(p.distance, tau)).sum::<f64>() / pairs.len() as f64
}

/// Median by selection (deterministic); 0 for an empty slice.
pub fn median_in_place(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    *m
}

/// Mean of the smallest `fraction` of the values (a trimmed error); 0 for an empty slice.
pub fn trimmed_mean_in_place(values: &mut [f64], fraction: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let keep = ((values.len() as f64 * fraction).ceil() as usize).clamp(1, values.len());
    values.select_nth_unstable_by(keep - 1, |a, b| a.total_cmp(b));
    values[..keep].iter().sum::<f64>() / keep as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tukey_is_zero_beyond_cutoff_and_one_at_zero() {
        assert_eq!(tukey_weight(0.0, 1.0), 1.0);
        assert_eq!(tukey_weight(1.0, 1.0), 0.0);
        assert!(tukey_weight(0.5, 1.0) > 0.5);
        assert_eq!(tukey_loss(5.0, 1.0), 1.0 / 6.0);
        assert_eq!(tukey_loss(0.0, 1.0), 0.0);
    }

    #[test]
    fn robust_statistics() {
        let mut v = vec![5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(median_in_place(&mut v), 3.0);
        let mut v = vec![10.0, 1.0, 2.0, 100.0];
        assert_eq!(trimmed_mean_in_place(&mut v, 0.5), 1.5);
    }
}
