//! Photos whose pose is wrong: SfM now and then places a photo far from where it was taken
//! (a repeated pattern, too few matches), and every figure of the registration still looks
//! fine. Such a photo paints the scan with colours from elsewhere. It shows as a photo whose
//! colours, at the points it sees, disagree with the other photos of those points far more
//! than any other photo's do, and no displacement field within the search range mends that.

use super::{CorrectionInput, Observation};

/// One photo's disagreement with the others over the points it shares with them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disagreement {
    /// Median over its shared points of the L1 colour difference (0..3) between the photo and
    /// the per-channel median of the point's other photos, after the correction's shifts and
    /// exposure gains.
    pub median: f64,
    /// Points it was measured on.
    pub points: usize,
}

/// Each photo's disagreement, measured at `anchors` (points seen by three or more photos), each
/// observation sampled at its pixel moved by `shift(obs)`.
pub fn disagreements(
    input: &CorrectionInput<'_>,
    anchors: &[u32],
    shift: impl Fn(&Observation) -> [f64; 2] + Sync,
) -> Vec<Disagreement> {
    use rayon::prelude::*;
    let n_photos = input.photos.len();
    // Per anchor, (photo, difference) for each observation, gathered in anchor order.
    let per_anchor: Vec<Vec<(u16, f32)>> = anchors
        .par_iter()
        .with_min_len(64)
        .map(|&i| {
            let obs = input.observations.of(i as usize);
            let colours: Vec<(u16, [f32; 3])> = obs
                .iter()
                .filter_map(|o| {
                    let img = input.photos[o.photo as usize].level(0)?;
                    let d = shift(o);
                    let c = img.sample([o.pixel[0] as f64 + d[0], o.pixel[1] as f64 + d[1]])?;
                    let g = input.gains[o.photo as usize];
                    Some((o.photo, c.map(|v| v * g)))
                })
                .collect();
            if colours.len() < 3 {
                return Vec::new();
            }
            let mut out = Vec::with_capacity(colours.len());
            let mut others = Vec::with_capacity(colours.len());
            for (j, (p, c)) in colours.iter().enumerate() {
                let mut diff = 0.0f32;
                for ch in 0..3 {
                    others.clear();
                    others.extend(colours.iter().enumerate().filter(|(t, _)| *t != j).map(|(_, o)| o.1[ch]));
                    others.sort_unstable_by(f32::total_cmp);
                    let m = others.len();
                    let median = if m % 2 == 1 { others[m / 2] } else { 0.5 * (others[m / 2 - 1] + others[m / 2]) };
                    diff += (c[ch] - median).abs();
                }
                out.push((*p, diff));
            }
            out
        })
        .collect();
    let mut lists: Vec<Vec<f32>> = vec![Vec::new(); n_photos];
    for (p, d) in per_anchor.into_iter().flatten() {
        lists[p as usize].push(d);
    }
    lists
        .into_iter()
        .map(|mut l| {
            l.sort_unstable_by(f32::total_cmp);
            let median = if l.is_empty() { 0.0 } else { l[l.len() / 2] as f64 };
            Disagreement { median, points: l.len() }
        })
        .collect()
}

/// Photos to leave out: measured on at least `MIN_POINTS` points, with a disagreement above
/// both 2.5 times the typical photo's (the median over photos) and the typical plus six robust
/// standard deviations (1.4826 × the median absolute deviation over photos). A photo SfM
/// supports weakly (`weak`, from [`weakly_supported`]; empty: none) has two pieces of evidence
/// against it, so a lower bar: 1.5 times the typical and the typical plus three robust standard
/// deviations. Needs at least four measured photos; returns (indices, typical disagreement).
pub fn wrong_poses(d: &[Disagreement], weak: &[bool]) -> (Vec<usize>, f64) {
    const MIN_POINTS: usize = 50;
    let mut measured: Vec<f64> = d.iter().filter(|x| x.points >= MIN_POINTS).map(|x| x.median).collect();
    if measured.len() < 4 {
        return (Vec::new(), 0.0);
    }
    measured.sort_unstable_by(f64::total_cmp);
    let typical = measured[measured.len() / 2];
    let mut dev: Vec<f64> = measured.iter().map(|v| (v - typical).abs()).collect();
    dev.sort_unstable_by(f64::total_cmp);
    let sigma = 1.4826 * dev[dev.len() / 2];
    let limit = (2.5 * typical).max(typical + 6.0 * sigma);
    let weak_limit = (1.5 * typical).max(typical + 3.0 * sigma);
    let is_weak = |k: usize| weak.get(k).copied().unwrap_or(false);
    let out = d
        .iter()
        .enumerate()
        .filter(|(k, x)| x.points >= MIN_POINTS && x.median > if is_weak(*k) { weak_limit } else { limit })
        .map(|(k, _)| k)
        .collect();
    (out, typical)
}

/// Per photo of `n`, whether `support` (per photo, its observations of triangulated points, or
/// empty) names it weakly supported: below [`crate::sfm_support::WEAK_FRACTION`] of the median.
pub fn weakly_supported(support: &[usize], n: usize) -> Vec<bool> {
    let mut weak = vec![false; n];
    if support.len() == n {
        for k in crate::sfm_support::weakly_supported(support).0 {
            weak[k] = true;
        }
    }
    weak
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_only_the_photo_far_above_the_others() {
        let mut d: Vec<Disagreement> =
            (0..12).map(|k| Disagreement { median: 0.05 + 0.002 * k as f64, points: 500 }).collect();
        assert!(wrong_poses(&d, &[]).0.is_empty());
        d[7].median = 0.4;
        let (out, typical) = wrong_poses(&d, &[]);
        assert_eq!(out, vec![7]);
        assert!((typical - 0.062).abs() < 0.01);
        // Too few points to judge: never flagged.
        d[7].points = 10;
        assert!(wrong_poses(&d, &[]).0.is_empty());
    }

    #[test]
    fn weak_sfm_support_lowers_the_bar_for_that_photo_only() {
        let mut d: Vec<Disagreement> =
            (0..12).map(|k| Disagreement { median: 0.05 + 0.002 * k as f64, points: 500 }).collect();
        // Twice the typical photo's: not enough on colour alone.
        d[3].median = 0.125;
        d[9].median = 0.125;
        let mut support = vec![1000usize; 12];
        assert!(wrong_poses(&d, &weakly_supported(&support, 12)).0.is_empty());
        // Photo 3 triangulated 117 observations against a median of 1000: left out; photo 9,
        // as far off in colour but well supported, stays; so does a weak photo whose colours agree.
        support[3] = 117;
        support[5] = 90;
        assert_eq!(wrong_poses(&d, &weakly_supported(&support, 12)).0, vec![3]);
        // Support of the wrong length (or none) is not used.
        assert!(wrong_poses(&d, &weakly_supported(&support[..11], 12)).0.is_empty());
        assert_eq!(weakly_supported(&support, 12).iter().filter(|w| **w).count(), 2);
        assert_eq!(weakly_supported(&[], 12), vec![false; 12]);
    }
}
