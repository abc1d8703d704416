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
mod tests {
    use super::*;
    use crate::synthetic::Rng;

    /// Held-out pair equations between photos whose true fields are `truth`, at seeded pixels.
    fn held_out_pairs(truth: &[PhotoField], rng: &mut Rng, count: usize) -> Vec<FieldEquation> {
        let n = truth.len();
        let mut eqs = Vec::new();
        for i in 0..count {
            let (a, b) = (i % n, (i + 1 + i / n) % n);
            if a == b {
                continue;
            }
            let ua = [rng.range(40.0, 600.0), rng.range(40.0, 440.0)];
            let ub = [rng.range(40.0, 600.0), rng.range(40.0, 440.0)];
            let map = [[1.0 + rng.range(-0.2, 0.2), rng.range(-0.1, 0.1)], [rng.range(-0.1, 0.1), 1.0]];
            let (ea, eb) = (truth[a].eval(ua), truth[b].eval(ub));
            let t = [ea[0] - map[0][0] * eb[0] - map[0][1] * eb[1], ea[1] - map[1][0] * eb[0] - map[1][1] * eb[1]];
            eqs.extend(FieldEquation::pair(a as u32, &truth[a].basis(ua), b as u32, &truth[b].basis(ub), map, t));
        }
        eqs
    }

    #[test]
    fn the_check_keeps_true_fields_and_rejects_a_wrong_one_and_zero_ones() {
        let mut rng = Rng::new(7);
        let truth: Vec<PhotoField> = (0..4)
            .map(|_| {
                let mut f = PhotoField::zero(640, 480);
                let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
                f.params[0] = sign * rng.range(3.0, 8.0);
                f.params[3] = rng.range(-8.0, 8.0);
                f.params[1] = rng.range(-2.0, 2.0);
                f
            })
            .collect();
        let checks = held_out_pairs(&truth, &mut rng, 400);
        // Photo 2's fitted field has the wrong sign: the held-out matches say so.
        let mut fitted = truth.clone();
        fitted[2].params = truth[2].params.map(|v| -v);
        let v = check_fields(4, &fitted, &checks);
        assert!(v[0].accepted && v[1].accepted && v[3].accepted, "{v:?}");
        assert!(!v[2].accepted, "{:?}", v[2]);
        assert!(v[2].cost[0] > v[2].cost[1], "{:?}", v[2]);
        // Exact cameras: every true field is zero, and a zero field helps nothing.
        let zero = vec![PhotoField::zero(640, 480); 4];
        let checks = held_out_pairs(&zero, &mut rng, 400);
        assert!(check_fields(4, &zero, &checks).iter().all(|v| !v.accepted && v.checks > MIN_CHECKS));
        // Too few held-out equations cannot vouch for a field.
        assert!(check_fields(4, &truth, &checks[..6]).iter().all(|v| !v.accepted));
    }
}
