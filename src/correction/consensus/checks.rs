//! Checks on what the fit did not see: held-out matches and silhouette samples, capped
//! residuals, and each photo's verdict (its field kept only where it helps).

use super::super::photo_field::{FIELD_PARAMS, FieldEquation, PhotoField};
use nalgebra::{SMatrix, SVector, SymmetricEigen};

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

/// An 8 × 8 matrix over one photo's field parameters.
pub(super) type FieldMatrix = SMatrix<f64, FIELD_PARAMS, FIELD_PARAMS>;

/// A direction of a photo's field counts as seen by its silhouettes when their information in
/// it, per sample, is at least this share of one unit-RMS displacement: an outline spread
/// evenly round the object gives about 0.5 to each shift; samples whose normals all point one
/// way give the shift along the outline nothing, however many they are.
pub(super) const SEEN_SHARE: f64 = 0.05;

/// Per photo, the displacement metric of its field: the mean of Bᵀ B over the pixels where it
/// sees the anchors (B the field's basis), so that a parameter vector's norm under it is the RMS
/// displacement over what the photo sees. Photos that see no anchor get the identity.
pub(super) fn field_metrics(
    input: &crate::correction::CorrectionInput<'_>,
    anchors: &[u32],
    zero: &[PhotoField],
) -> Vec<FieldMatrix> {
    let mut sums = vec![(FieldMatrix::zeros(), 0usize); zero.len()];
    for &i in anchors {
        for o in input.observations.of(i as usize) {
            let k = o.photo as usize;
            let b = zero[k].basis([o.pixel[0] as f64, o.pixel[1] as f64]);
            let (r0, r1) = (SVector::<f64, FIELD_PARAMS>::from(b[0]), SVector::<f64, FIELD_PARAMS>::from(b[1]));
            sums[k].0 += r0 * r0.transpose() + r1 * r1.transpose();
            sums[k].1 += 1;
        }
    }
    sums.into_iter().map(|(m, n)| if n == 0 { FieldMatrix::identity() } else { m / n as f64 }).collect()
}

/// Information in one direction (unit RMS displacement) that block-match rows must give to
/// hold it: as many rows as one photo needs to vouch for a field.
pub(super) const MATCH_SEEN: f64 = MIN_CHECKS as f64;

/// The projection (G-orthogonal, `metric` = G) onto the directions of a photo's field that
/// its fitted equations observe: its silhouette rows `outline` (coefficients n · B(u)) and its
/// block-match rows `matches` (its own coefficients). Each cue's information is counted in
/// what it needs to hold a direction, W = S / ([`SEEN_SHARE`] × its rows) + M / [`MATCH_SEEN`],
/// and a direction (generalised eigenvector of (W, G)) is seen where its eigenvalue is at least
/// one: N silhouette samples whose normals span one direction add to one eigenvalue, not to N
/// independent ones. `None` with fewer than [`MIN_CHECKS`] silhouette rows (silhouettes are
/// not what holds this photo: the check's matches judge all of it) or when every direction is
/// seen (nothing to take away).
pub(super) fn seen_projection(
    outline: &[[f64; FIELD_PARAMS]],
    matches: &[[f64; FIELD_PARAMS]],
    metric: &FieldMatrix,
) -> Option<FieldMatrix> {
    if outline.len() < MIN_CHECKS {
        return None;
    }
    let info = |rows: &[[f64; FIELD_PARAMS]]| {
        let mut m = FieldMatrix::zeros();
        for c in rows {
            let c = SVector::<f64, FIELD_PARAMS>::from(*c);
            m += c * c.transpose();
        }
        m
    };
    let weighted = info(outline) / (SEEN_SHARE * outline.len() as f64) + info(matches) / MATCH_SEEN;
    let ridge = 1e-9 * metric.trace().max(1e-12);
    let l = (metric + FieldMatrix::identity() * ridge).cholesky()?.l();
    let l_inv = l.try_inverse()?;
    let whitened = l_inv * weighted * l_inv.transpose();
    let eig = SymmetricEigen::new(0.5 * (whitened + whitened.transpose()));
    let seen: Vec<usize> = (0..FIELD_PARAMS).filter(|&i| eig.eigenvalues[i] >= 1.0).collect();
    if seen.len() == FIELD_PARAMS {
        return None;
    }
    // v_i = L⁻ᵀ u_i are G-orthonormal; P = Σ v_i v_iᵀ G.
    let mut p = FieldMatrix::zeros();
    for i in seen {
        let v = l_inv.transpose() * eig.eigenvectors.column(i);
        p += v * v.transpose();
    }
    Some(p * metric)
}

fn project(p: &FieldMatrix, params: &[f64; FIELD_PARAMS]) -> [f64; FIELD_PARAMS] {
    (p * SVector::<f64, FIELD_PARAMS>::from(*params)).into()
}

/// A kind of held-out evidence (matches, silhouette samples) with this many checks vouches on
/// its own: it must not be made worse by a field that is kept.
pub(super) const KIND_TOLERANCE_PX: f64 = 0.02;

/// Keeps a photo's field only where it explains the held-out equations better than no field:
/// photo by photo (in order, twice), the mean capped residual of the equations that involve it,
/// with the current fields and with its own set to zero; a field that does not lower it by at
/// least 5 % and 0.02 px is set to zero, and so is one that makes either kind of held-out
/// evidence (matches, silhouettes) with [`MIN_CHECKS`] or more equations worse by more than
/// [`KIND_TOLERANCE_PX`]: both must vouch. Fewer than [`MIN_CHECKS`] equations reject it.
/// Where the fit's equations (`fit`: its silhouettes and its matches) observe only some
/// directions of a photo's field ([`seen_projection`], under `metrics`, one per photo), the rest
/// must be vouched for by held-out matches: with fewer than [`MIN_CHECKS`] of them, or where they
/// are not explained better with it than with its projection onto what the fit saw, the field
/// is not kept (the cameras' place is the weaker claim where nothing holds the field).
pub(super) fn check_fields(
    n_photos: usize,
    fitted: &[PhotoField],
    checks: &[FieldEquation],
    fit: &[FieldEquation],
    metrics: &[FieldMatrix],
) -> Vec<Verdict> {
    let mut by_photo: Vec<Vec<usize>> = vec![Vec::new(); n_photos];
    for (e, eq) in checks.iter().enumerate() {
        for &p in &eq.photos {
            if p != u32::MAX {
                by_photo[p as usize].push(e);
            }
        }
    }
    let is_outline = |e: usize| checks[e].photos[1] == u32::MAX;
    let (mut outline_rows, mut match_rows) = (vec![Vec::new(); n_photos], vec![Vec::new(); n_photos]);
    for eq in fit {
        for (slot, &p) in eq.photos.iter().enumerate() {
            if p == u32::MAX {
                continue;
            }
            let rows = if eq.photos[1] == u32::MAX { &mut outline_rows } else { &mut match_rows };
            rows[p as usize].push(eq.coef[slot]);
        }
    }
    let projections: Vec<Option<FieldMatrix>> = (0..n_photos)
        .map(|k| metrics.get(k).and_then(|m| seen_projection(&outline_rows[k], &match_rows[k], m)))
        .collect();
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
            let (matches, outline): (Vec<usize>, Vec<usize>) = list.iter().partition(|&&e| !is_outline(e));
            // Directions the fit did not see: the field is kept only where held-out matches
            // vouch for its part there (explained better with it than with what the fit saw).
            let mut unseen = false;
            if let Some(p) = &projections[k] {
                let full = cost(&current, &matches);
                let kept = std::mem::replace(&mut current[k], project(p, &fitted[k].params));
                let seen = cost(&current, &matches);
                current[k] = kept;
                unseen = !(matches.len() >= MIN_CHECKS && full < 0.95 * seen - 0.02);
            }
            let with = cost(&current, list);
            let with_kind = [cost(&current, &matches), cost(&current, &outline)];
            let kept = current[k];
            current[k] = [0.0; FIELD_PARAMS];
            let without = cost(&current, list);
            let without_kind = [cost(&current, &matches), cost(&current, &outline)];
            let vouched = [matches.len(), outline.len()]
                .iter()
                .zip(with_kind.iter().zip(&without_kind))
                .all(|(&n, (w, wo))| n < MIN_CHECKS || *w <= wo + KIND_TOLERANCE_PX);
            let helps = list.len() >= MIN_CHECKS && with < 0.95 * without - 0.02 && vouched && !unseen;
            if helps {
                current[k] = kept;
            }
            verdicts[k] = Verdict { accepted: helps, checks: list.len(), cost: [with, without] };
        }
    }
    verdicts
}

/// The last safety, on what no fit saw: per photo whose field or local grid is kept, the held-out
/// matches of the last pass (`held`) and its held-out silhouette samples, each residual under
/// `shift` as applied (field, grid, the search limit) and under no shift for that photo. The photo
/// keeps its displacement only where the mean capped residual is lower with it and neither kind
/// (with [`MIN_CHECKS`] or more checks) is worse by more than [`KIND_TOLERANCE_PX`]. A local
/// grid, free in every direction, also needs [`MIN_CHECKS`] held-out matches to vouch for it.
/// Returns per photo (keep the field, keep the grid).
pub(super) fn final_safety(
    input: &crate::correction::CorrectionInput<'_>,
    held: &[&MatchRecord],
    shift: &dyn Fn(usize, [f64; 2], bool) -> [f64; 2],
    has_field: &[bool],
    has_local: &[bool],
) -> Vec<(bool, bool)> {
    let n_photos = has_field.len();
    let mut keep: Vec<(bool, bool)> = has_field.iter().zip(has_local).map(|(&f, &l)| (f, l)).collect();
    for k in 0..n_photos {
        if !(has_field[k] || has_local[k]) {
            continue;
        }
        let involved: Vec<&&MatchRecord> =
            held.iter().filter(|m| m.photo as usize == k || m.reference as usize == k).collect();
        let held_sil: Vec<_> = input
            .silhouettes
            .get(k)
            .map(|s| s.samples.iter().skip(HOLD_OUT - 1).step_by(HOLD_OUT).collect())
            .unwrap_or_default();
        if involved.len() < MIN_CHECKS {
            keep[k].1 = false;
        }
        if keep[k] == (false, false) {
            continue;
        }
        let costs = |keep: &[(bool, bool)]| {
            let s = |j: usize, u: [f64; 2]| {
                let (f, l) = keep[j];
                if f || l { shift(j, u, l) } else { [0.0; 2] }
            };
            let m = involved.iter().map(|m| match_check(m, &s)).sum::<f64>();
            let o = held_sil.iter().map(|smp| outline_check(smp, k, &s)).sum::<f64>();
            let mean = |v: f64, n: usize| v / n.max(1) as f64;
            [mean(m + o, involved.len() + held_sil.len()), mean(m, involved.len()), mean(o, held_sil.len())]
        };
        let with = costs(&keep);
        let kept = keep[k];
        keep[k] = (false, false);
        let without = costs(&keep);
        let vouched = [involved.len(), held_sil.len()]
            .iter()
            .enumerate()
            .all(|(i, &n)| n < MIN_CHECKS || with[i + 1] <= without[i + 1] + KIND_TOLERANCE_PX);
        if with[0] < without[0] && vouched {
            keep[k] = kept;
        }
    }
    keep
}

#[cfg(test)]
#[path = "checks_tests.rs"]
mod tests;
