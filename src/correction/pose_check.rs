//! Photos whose pose is wrong: SfM now and then places a photo far from where it was taken
//! (a repeated pattern, too few matches), and every figure of the registration still looks
//! fine. Such a photo paints the scan with colours from elsewhere. It shows as a photo whose
//! colours, at the points it sees, disagree with the other photos of those points far more
//! than any other photo's do, and no displacement field within the search range mends that.

use super::{CorrectionInput, Observation};

/// One photo's disagreement with the others over the points it shares with them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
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

/// Fewer shared points than this cannot vouch for (or against) a photo's colours.
const MIN_POINTS: usize = 50;
/// Colour evidence rises from 0 to 1 as the disagreement goes from the first to the second of
/// these multiples of the typical photo's ...
const COLOUR_RATIO: (f64, f64) = (1.5, 2.25);
/// ... and from the first to the second of these robust standard deviations above it (the
/// photos' spread: where every photo's colours vary widely, a raised one says less).
const COLOUR_SIGMAS: (f64, f64) = (2.0, 4.0);
/// Support evidence rises from 0 to 1 as the photo's SfM support falls from the first to the
/// second of these fractions of the median photo's (geometrically; 0.2 is
/// [`crate::sfm_support::WEAK_FRACTION`]).
const SUPPORT_FRACTION: (f64, f64) = (0.5, crate::sfm_support::WEAK_FRACTION);
/// Search evidence rises from 0 to 1 as the photo's fraction of saturated searches goes from the
/// first to the second of these multiples of the median photo's (at least [`SATURATION_FLOOR`]):
/// on 14 real photos the right ones had 76-478 saturated searches, the wrong one 1,537; on
/// seeded scenes with 2-13 px errors right photos have up to 15 % (median 2-4 %) ...
const SATURATION_RATIO: (f64, f64) = (3.0, 6.0);
const SATURATION_FLOOR: f64 = 0.05;
/// Searches fewer than this say nothing about saturation.
const MIN_SEARCHES: usize = 20;
/// ... or as the fraction of its points whose applied displacement sits at the search limit
/// goes from the first to the second of these.
const AT_LIMIT_FRACTION: (f64, f64) = (0.05, 0.25);
/// Saturation and a field at the limit both say "the error exceeds the search", which a photo
/// whose error is large but ordinary shows too: together they weigh half a cue.
const SEARCH_WEIGHT: f64 = 0.5;
/// A photo whose colours are raised (colour evidence above 0) is left out when its evidence
/// sums to this.
const LEAVE_OUT: f64 = 1.0;

/// What the correction knows of one photo that bears on its pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PoseCues {
    pub disagreement: Disagreement,
    /// SfM's observations of triangulated points in the photo, when known.
    pub sfm_support: Option<usize>,
    /// Its coarse searches, and those whose confident minimum lay at the search limit.
    pub saturated: usize,
    pub attempted: usize,
    /// The fraction of its observations at the anchors whose applied displacement reached the
    /// search limit ([`at_limit`]).
    pub at_limit: f64,
}

/// How the cues of one photo weigh against its pose, and the decision.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct PoseEvidence {
    /// Its disagreement over the typical photo's (the median over photos), and in robust
    /// standard deviations (1.4826 × the median absolute deviation over photos) above it.
    pub colour_ratio: f64,
    pub colour_sigmas: f64,
    /// Its SfM support over the median photo's (0 where unknown).
    pub support_ratio: f64,
    /// Its fraction of saturated searches over the median photo's (at least 5 %).
    pub saturation_ratio: f64,
    /// The fraction of its points moved to the search limit.
    pub at_limit: f64,
    /// Evidence per cue, 0..1 (search: 0..0.5), and their sum.
    pub colour: f64,
    pub support: f64,
    pub search: f64,
    pub score: f64,
    /// Left out: colour evidence above 0 and a score of at least 1.
    pub wrong: bool,
}

/// Linear from 0 at `from` to 1 at `to` (either order), clamped to 0..1.
fn ramp(x: f64, from: f64, to: f64) -> f64 {
    ((x - from) / (to - from)).clamp(0.0, 1.0)
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_unstable_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// Each photo's evidence of a wrong pose, one decision from every cue that flags one: colour
/// disagreement with the others (relative to the typical photo and to the photos' spread), SfM
/// support, saturated searches and a field at the search limit (relative to the other photos).
/// Colour is needed (a photo whose colours agree with the others' is never left out); the other
/// cues lower the bar, so a wrong pose several of them flag is left out with margin, not on the
/// edge of one threshold. Colour alone leaves a photo out at 2.25 times the typical
/// disagreement and 4 robust standard deviations above it (right photos under 2-13 px errors
/// reach 1.7 times, real ones 1.75); weak support (a fifth of the median) with any raised colour
/// (above 1.5 times and 2 deviations). No photo is judged with fewer than four measured photos or fewer
/// than 50 shared points.
pub fn judge(cues: &[PoseCues]) -> Vec<PoseEvidence> {
    let measured: Vec<f64> =
        cues.iter().filter(|c| c.disagreement.points >= MIN_POINTS).map(|c| c.disagreement.median).collect();
    if measured.len() < 4 {
        return vec![PoseEvidence::default(); cues.len()];
    }
    let typical = median(measured.clone()).unwrap_or(0.0);
    let sigma = 1.4826 * median(measured.iter().map(|v| (v - typical).abs()).collect()).unwrap_or(0.0);
    let supports: Vec<f64> = cues.iter().filter_map(|c| c.sfm_support).map(|s| s as f64).collect();
    let median_support = if supports.len() == cues.len() { median(supports) } else { None };
    let fraction = |c: &PoseCues| (c.attempted >= MIN_SEARCHES).then(|| c.saturated as f64 / c.attempted as f64);
    let median_saturation = median(cues.iter().filter_map(fraction).collect()).unwrap_or(0.0).max(SATURATION_FLOOR);
    cues.iter()
        .map(|c| {
            if c.disagreement.points < MIN_POINTS {
                return PoseEvidence::default();
            }
            let d = c.disagreement.median;
            let colour_ratio = if typical > 0.0 { d / typical } else { 0.0 };
            // Finite (it is written to run.json), however narrow the spread.
            let colour_sigmas = ((d - typical) / sigma.max(1e-9)).clamp(-1e6, 1e6);
            let colour = ramp(colour_ratio, COLOUR_RATIO.0, COLOUR_RATIO.1).min(ramp(
                colour_sigmas,
                COLOUR_SIGMAS.0,
                COLOUR_SIGMAS.1,
            ));
            let known = match (c.sfm_support, median_support) {
                (Some(s), Some(m)) if m > 0.0 => Some(s as f64 / m),
                _ => None,
            };
            let support_ratio = known.unwrap_or(0.0);
            let support =
                known.map_or(0.0, |r| ramp(r.max(1e-9).ln(), SUPPORT_FRACTION.0.ln(), SUPPORT_FRACTION.1.ln()));
            let saturation_ratio = fraction(c).map_or(0.0, |f| f / median_saturation);
            let search = SEARCH_WEIGHT
                * ramp(saturation_ratio, SATURATION_RATIO.0, SATURATION_RATIO.1).max(ramp(
                    c.at_limit,
                    AT_LIMIT_FRACTION.0,
                    AT_LIMIT_FRACTION.1,
                ));
            let score = colour + support + search;
            PoseEvidence {
                colour_ratio,
                colour_sigmas,
                support_ratio,
                saturation_ratio,
                at_limit: c.at_limit,
                colour,
                support,
                search,
                score,
                wrong: colour > 0.0 && score >= LEAVE_OUT,
            }
        })
        .collect()
}

/// Every photo's disagreement and evidence of a wrong pose ([`judge`]), the observations at
/// `anchors` sampled at their pixels moved by `shift(obs)` (clamped to each photo's search
/// limit, `limits`); `saturated` and `attempted` per photo, `sfm_support` per photo or empty.
pub fn evidence(
    input: &CorrectionInput<'_>,
    anchors: &[u32],
    shift: impl Fn(&Observation) -> [f64; 2] + Sync + Copy,
    limits: &[f64],
    searches: (&[usize], &[usize]),
    sfm_support: &[usize],
) -> (Vec<Disagreement>, Vec<PoseEvidence>) {
    let d = disagreements(input, anchors, shift);
    let reached = at_limit(input, anchors, shift, limits);
    let (saturated, attempted) = searches;
    let cues: Vec<PoseCues> = (0..d.len())
        .map(|k| PoseCues {
            disagreement: d[k],
            sfm_support: sfm_support.get(k).copied(),
            saturated: saturated.get(k).copied().unwrap_or(0),
            attempted: attempted.get(k).copied().unwrap_or(0),
            at_limit: reached[k],
        })
        .collect();
    let judged = judge(&cues);
    (d, judged)
}

/// Per photo of `n_photos`, the fraction of its observations at `anchors` whose displacement
/// `shift(obs)` reaches its search limit (`limits`, pixels; the applied shift is clamped there).
pub fn at_limit(
    input: &CorrectionInput<'_>,
    anchors: &[u32],
    shift: impl Fn(&Observation) -> [f64; 2],
    limits: &[f64],
) -> Vec<f64> {
    let n_photos = input.photos.len();
    let (mut hit, mut seen) = (vec![0usize; n_photos], vec![0usize; n_photos]);
    for &i in anchors {
        for o in input.observations.of(i as usize) {
            let k = o.photo as usize;
            let d = shift(o);
            seen[k] += 1;
            if limits.get(k).is_some_and(|&l| l > 0.0 && d[0].hypot(d[1]) >= 0.99 * l) {
                hit[k] += 1;
            }
        }
    }
    hit.iter().zip(&seen).map(|(&h, &s)| if s == 0 { 0.0 } else { h as f64 / s as f64 }).collect()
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

    fn cues(medians: &[f64]) -> Vec<PoseCues> {
        medians
            .iter()
            .map(|&m| PoseCues {
                disagreement: Disagreement { median: m, points: 500 },
                attempted: 2000,
                saturated: 100,
                ..Default::default()
            })
            .collect()
    }

    fn wrong(e: &[PoseEvidence]) -> Vec<usize> {
        e.iter().enumerate().filter(|(_, e)| e.wrong).map(|(k, _)| k).collect()
    }

    #[test]
    fn flags_only_the_photo_far_above_the_others() {
        let mut m: Vec<f64> = (0..12).map(|k| 0.05 + 0.002 * k as f64).collect();
        assert!(wrong(&judge(&cues(&m))).is_empty());
        m[7] = 0.4;
        let mut c = cues(&m);
        let e = judge(&c);
        assert_eq!(wrong(&e), vec![7]);
        assert!((e[7].colour_ratio - 0.4 / 0.062).abs() < 0.2 && e[7].colour == 1.0, "{:?}", e[7]);
        assert!(e.iter().enumerate().all(|(k, e)| k == 7 || e.score == 0.0));
        // Too few points to judge: never flagged.
        c[7].disagreement.points = 10;
        assert!(wrong(&judge(&c)).is_empty());
        // Fewer than four measured photos: nothing judged.
        assert!(judge(&c[..3]).iter().all(|e| *e == PoseEvidence::default()));
    }

    /// Fourteen photos as COLMAP left a printed cushion, twice: one photo 1.3 m / 60° off, its
    /// disagreement 0.433 in one run and 0.404 in the other against about 0.12 for the typical
    /// photo, the others spread widely (0.07-0.21); SfM support 111 against a median of 450;
    /// 1,537 saturated searches where the others have 76-478.
    fn cushion(wrong_disagreement: f64) -> Vec<PoseCues> {
        let others = [0.07, 0.08, 0.09, 0.10, 0.11, 0.115, 0.12, 0.125, 0.13, 0.15, 0.17, 0.19, 0.21];
        let support = [300, 330, 360, 400, 420, 440, 450, 460, 480, 520, 560, 600, 650];
        let saturated = [76, 90, 120, 150, 180, 200, 230, 260, 300, 340, 380, 420, 478];
        let mut out: Vec<PoseCues> = (0..13)
            .map(|k| PoseCues {
                disagreement: Disagreement { median: others[k], points: 3000 },
                sfm_support: Some(support[k]),
                saturated: saturated[k],
                attempted: 2400,
                at_limit: 0.0,
            })
            .collect();
        out.insert(
            5,
            PoseCues {
                disagreement: Disagreement { median: wrong_disagreement, points: 3000 },
                sfm_support: Some(111),
                saturated: 1537,
                attempted: 2400,
                at_limit: 0.02,
            },
        );
        out
    }

    fn plain_at(d: f64) -> Vec<PoseCues> {
        let mut plain = cushion(d);
        for c in &mut plain {
            c.sfm_support = None;
            c.saturated = 200;
        }
        plain
    }

    #[test]
    fn the_cushion_s_wrong_photo_is_left_out_in_both_runs_with_margin() {
        for d in [0.433, 0.404, 0.30] {
            let e = judge(&cushion(d));
            assert_eq!(wrong(&e), vec![5], "disagreement {d}: {e:?}");
            // Every cue flags it: far past the bar, not on its edge; the right photos far below it.
            assert!(e[5].score >= 1.5, "{d}: {:?}", e[5]);
            assert!(e[5].support > 0.5 && e[5].search > 0.4, "{:?}", e[5]);
            let rest = e.iter().enumerate().filter(|(k, _)| *k != 5).map(|(_, e)| e.score).fold(0.0, f64::max);
            assert!(rest < 0.5, "{d}: the right photos score up to {rest:.2}");
        }
        // With the others' spread this wide, 0.404 sits 5.4 deviations above the typical photo:
        // the old bar (6) left it in. At 0.30 (2.4 times, 3.4 deviations) colour alone is not
        // enough: its support and saturation decide it (above).
        let e = judge(&plain_at(0.30));
        assert!(e[5].colour > 0.5 && e[5].colour < 0.8 && !e[5].wrong, "{:?}", e[5]);
        assert!(judge(&plain_at(0.404))[5].wrong);
    }

    #[test]
    fn weak_sfm_support_lowers_the_bar_for_that_photo_only() {
        let mut m: Vec<f64> = (0..12).map(|k| 0.05 + 0.002 * k as f64).collect();
        // Twice the typical photo's: not enough on colour alone (evidence 0.6).
        m[3] = 0.125;
        m[9] = 0.125;
        let mut c = cues(&m);
        for (k, c) in c.iter_mut().enumerate() {
            c.sfm_support = Some(1000 + k);
        }
        assert!(wrong(&judge(&c)).is_empty());
        // Photo 3 triangulated 117 observations against a median of 1000: left out; photo 9,
        // as far off in colour but well supported, stays; so does a weak photo whose colours agree.
        c[3].sfm_support = Some(117);
        c[5].sfm_support = Some(90);
        let e = judge(&c);
        assert_eq!(wrong(&e), vec![3]);
        assert_eq!((e[3].support, e[5].support), (1.0, 1.0));
        assert!(e[5].colour == 0.0 && !e[5].wrong);
        // Support known for some photos only is not used.
        c[0].sfm_support = None;
        assert!(wrong(&judge(&c)).is_empty());
        let support: Vec<usize> = (0..12)
            .map(|k| {
                if k == 3 {
                    117
                } else if k == 5 {
                    90
                } else {
                    1000
                }
            })
            .collect();
        assert_eq!(weakly_supported(&support, 12).iter().filter(|w| **w).count(), 2);
        assert_eq!(weakly_supported(&support[..11], 12), vec![false; 12]);
        assert_eq!(weakly_supported(&[], 12), vec![false; 12]);
    }

    #[test]
    fn saturation_and_a_field_at_the_limit_weigh_half_a_cue_together() {
        let mut m: Vec<f64> = (0..12).map(|k| 0.05 + 0.002 * k as f64).collect();
        m[4] = 0.115; // 1.8 times the typical photo's: colour evidence under a half
        let mut c = cues(&m);
        let base = judge(&c)[4];
        assert!(base.colour > 0.3 && base.colour < 0.5 && !base.wrong, "{base:?}");
        // Saturated everywhere and its field at the limit: still under the bar on its own ...
        c[4].saturated = 1900;
        c[4].at_limit = 0.9;
        let e = judge(&c)[4];
        assert_eq!(e.search, SEARCH_WEIGHT);
        assert!(!e.wrong && (e.score - base.colour - SEARCH_WEIGHT).abs() < 1e-12, "{e:?}");
        // ... so a photo whose error is large but ordinary stays; a saturated photo whose
        // colours agree gets no evidence at all.
        c[4].disagreement.median = 0.06;
        let e = judge(&c)[4];
        assert!(e.colour == 0.0 && !e.wrong, "{e:?}");
        // Few searches say nothing.
        c[4].attempted = 10;
        c[4].saturated = 10;
        c[4].at_limit = 0.0;
        assert_eq!(judge(&c)[4].search, 0.0);
    }

    #[test]
    fn ramps_are_clamped_either_way() {
        assert_eq!(ramp(1.0, 1.5, 3.0), 0.0);
        assert_eq!(ramp(2.25, 1.5, 3.0), 0.5);
        assert_eq!(ramp(9.0, 1.5, 3.0), 1.0);
        assert_eq!(ramp(0.1, 0.5, 0.2), 1.0);
        assert_eq!(ramp(0.8, 0.5, 0.2), 0.0);
    }
}
