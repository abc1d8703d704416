//! How well the SfM points sit on the scan once they are in its frame: the distances `run`
//! gates on (the fraction within 1 % of the scan's size of its surface), and the figures the
//! report draws from the same numbers (the histogram of those distances, the coarse search's
//! candidates, the refinement's per-iteration RMSE and scale relative to their final values).

use rayon::prelude::*;

use crate::error::Result;
use crate::neighbors::NeighborIndex;
use crate::registration::IcpResult;
use crate::transform::Similarity;

/// The gate's distance as a fraction of the scan's bounding-box diagonal.
pub const NEAR_RELATIVE: f64 = 0.01;

/// Histogram bins between 0 and [`HISTOGRAM_RANGE`] × the threshold.
pub const HISTOGRAM_BINS: usize = 60;
/// The histogram spans this many thresholds; farther points go in its overflow count.
pub const HISTOGRAM_RANGE: f64 = 3.0;

/// Every SfM point's distance to the nearest scan vertex after `scan_from_cameras`, and the
/// threshold the gate counts them against.
#[derive(Debug, Clone, PartialEq)]
pub struct RegistrationCheck {
    /// Per SfM point, in scan units (the order of the points).
    pub distances: Vec<f64>,
    /// [`NEAR_RELATIVE`] × the scan's bounding-box diagonal, scan units.
    pub threshold: f64,
}

impl RegistrationCheck {
    /// Measures `source` (SfM points) against `target` (scan vertices) under `target_from_source`.
    pub fn measure(source: &[[f64; 3]], target: &[[f64; 3]], target_from_source: &Similarity) -> Result<Self> {
        let index = NeighborIndex::build(target)?;
        let threshold = NEAR_RELATIVE * crate::cloud::bounds_of(target).map_or(0.0, |b| b.diagonal());
        let distances = source.par_iter().map(|p| index.nearest(&target_from_source.apply(p)).1).collect();
        Ok(RegistrationCheck { distances, threshold })
    }

    /// The fraction of the points within the threshold (0 without points).
    pub fn near_fraction(&self) -> f64 {
        let near = self.distances.iter().filter(|&&d| d <= self.threshold).count();
        near as f64 / self.distances.len().max(1) as f64
    }

    /// The distances binned evenly over [0, [`HISTOGRAM_RANGE`] × threshold).
    pub fn histogram(&self) -> DistanceHistogram {
        let max = HISTOGRAM_RANGE * self.threshold;
        let width = max / HISTOGRAM_BINS as f64;
        let mut counts = vec![0usize; HISTOGRAM_BINS];
        let mut overflow = 0;
        for &d in &self.distances {
            if width > 0.0 && d < max {
                counts[((d / width) as usize).min(HISTOGRAM_BINS - 1)] += 1;
            } else {
                overflow += 1;
            }
        }
        DistanceHistogram { bin_width: width, counts, overflow, threshold: self.threshold }
    }
}

/// Point counts per distance bin.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceHistogram {
    /// Bin k holds the distances in [k × width, (k + 1) × width), scan units.
    pub bin_width: f64,
    pub counts: Vec<usize>,
    /// Points at or beyond the last bin's end.
    pub overflow: usize,
    /// The gate's threshold (scan units), drawn as a line.
    pub threshold: f64,
}

/// A series divided by its last finite, non-zero value (so that value reads 1.0); empty when
/// there is none. Non-finite entries stay NaN.
pub fn relative_to_final(series: &[f64]) -> Vec<f64> {
    match series.iter().rev().find(|v| v.is_finite() && **v != 0.0) {
        Some(&last) => series.iter().map(|v| if v.is_finite() { v / last } else { f64::NAN }).collect(),
        None => Vec::new(),
    }
}

/// One row of the report's coarse-candidate table.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateRow {
    pub coarse_score: f64,
    pub final_score: Option<f64>,
    pub chosen: bool,
    /// The rotation between this candidate's pose and the chosen one's, degrees.
    pub rotation_from_chosen_deg: f64,
    /// Its scale over the chosen one's.
    pub scale_ratio: f64,
}

/// The coarse candidates in the result's order (the chosen one first), each compared with the
/// chosen pose.
pub fn candidate_rows(r: &IcpResult) -> Vec<CandidateRow> {
    let Some(chosen) = r.coarse_candidates.iter().find(|c| c.chosen) else { return Vec::new() };
    let c0 = chosen.target_from_source;
    r.coarse_candidates
        .iter()
        .map(|c| {
            let t = c.target_from_source;
            CandidateRow {
                coarse_score: c.coarse_score,
                final_score: c.final_score,
                chosen: c.chosen,
                rotation_from_chosen_deg: crate::transform::rotation_angle(&(t.rotation * c0.rotation.transpose()))
                    .to_degrees(),
                scale_ratio: t.scale / c0.scale,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_histogram_holds_every_point_and_the_gate_uses_its_threshold() {
        // A unit cube's corners as the scan (diagonal sqrt 3), points at known distances above
        // the corner at the origin.
        let target: Vec<[f64; 3]> =
            (0..8).map(|k| [(k & 1) as f64, ((k >> 1) & 1) as f64, ((k >> 2) & 1) as f64]).collect();
        let threshold = 0.01 * 3f64.sqrt();
        let heights = [0.0, 0.1 * threshold, 0.5 * threshold, 0.99 * threshold, 1.5 * threshold, 2.9 * threshold, 0.3];
        let source: Vec<[f64; 3]> = heights.iter().map(|&h| [0.0, 0.0, -h]).collect();
        let check = RegistrationCheck::measure(&source, &target, &Similarity::identity()).unwrap();
        assert!((check.threshold - threshold).abs() < 1e-15);
        for (d, h) in check.distances.iter().zip(heights) {
            assert!((d - h).abs() < 1e-12, "{d} vs {h}");
        }
        assert!((check.near_fraction() - 4.0 / 7.0).abs() < 1e-12);
        let h = check.histogram();
        assert_eq!(h.counts.iter().sum::<usize>() + h.overflow, source.len());
        assert_eq!(h.overflow, 1, "0.3 is beyond 3 thresholds");
        assert_eq!(h.threshold, check.threshold);
        assert!((h.bin_width * HISTOGRAM_BINS as f64 - HISTOGRAM_RANGE * threshold).abs() < 1e-15);
        // 1.5 thresholds falls in bin 30 of 60 over 3 thresholds.
        assert_eq!(h.counts[30], 1);
        assert_eq!(h.counts[0], 1, "the zero distance");
    }

    #[test]
    fn series_relative_to_their_final_value_end_at_one() {
        let r = relative_to_final(&[4.0, 2.0, f64::NAN, 0.5]);
        assert_eq!(r[3], 1.0);
        assert_eq!(r[0], 8.0);
        assert!(r[2].is_nan());
        // A trailing NaN: the last finite value is the reference.
        let r = relative_to_final(&[3.0, 1.5, f64::NAN]);
        assert_eq!(r[1], 1.0);
        assert!(relative_to_final(&[f64::NAN, 0.0]).is_empty());
    }
}
