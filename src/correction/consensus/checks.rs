//! Checks on what the fit did not see: held-out matches and silhouette samples, capped
//! residuals, and each photo's verdict (its field kept only where it helps).

use super::super::photo_field::{FIELD_PARAMS, FieldEquation, PhotoField};
use super::*;

/// Held-out residuals are capped here (pixels) before averaging: a wrong match costs no more.
pub(super) const CHECK_CAP_PX: f64 = 3.0;
/// Fewer held-out equations than this cannot vouch for a photo's field.
pub(super) const MIN_CHECKS: usize = 12;

/// A held-out match's residual (pixels) under `shift` (each photo's field plus local grid),
/// capped at [`CHECK_CAP_PX`]: a wrong match costs no more.
pub(super) fn match_check(m: &MatchRecord, shift: &dyn Fn(usize, [f64; 2]) -> [f64; 2]) -> f64 {
    let l = m.left(shift);
    l[0].hypot(l[1]).min(CHECK_CAP_PX)
}

/// A held-out silhouette sample's residual |n · shift(u) − offset| (pixels) in photo `k`, capped
/// at [`CHECK_CAP_PX`].
pub(super) fn outline_check(
    smp: &crate::correction::SilhouetteSample,
    k: usize,
    shift: &dyn Fn(usize, [f64; 2]) -> [f64; 2],
) -> f64 {
    let e = shift(k, [smp.pixel[0] as f64, smp.pixel[1] as f64]);
    (smp.normal[0] as f64 * e[0] + smp.normal[1] as f64 * e[1] - smp.offset as f64).abs().min(CHECK_CAP_PX)
}

/// A photo's verdict from the held-out check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Verdict {
    pub(super) accepted: bool,
    pub(super) checks: usize,
    /// Mean capped held-out residual (pixels) with its field and without it.
    pub(super) cost: [f64; 2],
}

/// Keeps a photo's field only where it explains the held-out equations better than no field:
/// photo by photo (in order, twice), the mean capped residual of the equations that involve it,
/// with the current fields and with its own set to zero; a field that does not lower it by at
/// least 5 % and 0.02 px is set to zero. Fewer than [`MIN_CHECKS`] equations reject it.
pub(super) fn check_fields(n_photos: usize, fitted: &[PhotoField], checks: &[FieldEquation]) -> Vec<Verdict> {
    let mut by_photo: Vec<Vec<usize>> = vec![Vec::new(); n_photos];
    for (e, eq) in checks.iter().enumerate() {
        for &p in &eq.photos {
            if p != u32::MAX {
                by_photo[p as usize].push(e);
            }
        }
    }
    let mut current: Vec<[f64; FIELD_PARAMS]> = fitted.iter().map(|f| f.params).collect();
    let mut verdicts = vec![Verdict { accepted: true, checks: 0, cost: [0.0; 2] }; n_photos];
    let cost = |params: &[[f64; FIELD_PARAMS]], list: &[usize]| {
        list.iter().map(|&e| checks[e].residual(params).abs().min(CHECK_CAP_PX)).sum::<f64>() / list.len().max(1) as f64
    };
    for _round in 0..2 {
        for k in 0..n_photos {
            if !verdicts[k].accepted {
                continue;
            }
            let list = &by_photo[k];
            let with = cost(&current, list);
            let kept = current[k];
            current[k] = [0.0; FIELD_PARAMS];
            let without = cost(&current, list);
            let helps = list.len() >= MIN_CHECKS && with < 0.95 * without - 0.02;
            if helps {
                current[k] = kept;
            }
            verdicts[k] = Verdict { accepted: helps, checks: list.len(), cost: [with, without] };
        }
    }
    verdicts
}

#[cfg(test)]
#[path = "checks_tests.rs"]
mod tests;
