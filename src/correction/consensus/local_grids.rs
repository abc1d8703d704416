//! Local grids: per photo a smooth residual grid on top of its parametric field, fitted
//! jointly to a pass's matches and the silhouettes, with a gauge as weak as the held-out
//! matches confirm.

use super::super::CorrectionInput;
use super::super::local_field::{LocalField, ResidualSample};
use super::super::photo_field::PhotoField;
use super::super::sparse_lsq::SparseRows;
use super::*;

/// Weight of a gauge row in the local fit at first: as much as a match row, so the local grids
/// mend what the photos disagree on without moving the mean of a point's photos. Weaker only
/// where the held-out matches confirm it ([`weaker_local_gauge`]): on the FZ36147-scale scene
/// a weaker gauge fits the held-out matches worse (0.234 -> 0.237 px at 0.01) and loses 1.7 dB;
/// on views warped by a smooth field it fits them better (0.352 -> 0.324 px) and gains 2.6 dB.
pub(super) const LOCAL_GAUGE_WEIGHT: f64 = 1.0;
/// The weakest local gauge tried, and the factor between the weights tried.
pub(super) const WEAKEST_LOCAL_GAUGE: f64 = 0.001;
pub(super) const GAUGE_STEP: f64 = 0.316_227_766;
/// A weaker local gauge is kept when it lowers the held-out matches' residual by this fraction.
pub(super) const GAUGE_STEP_GAIN: f64 = 0.001;

/// A photo's local field and its check.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct LocalVerdict {
    pub(super) nodes: usize,
    pub(super) spacing_px: f64,
    pub(super) accepted: bool,
    pub(super) check_px: [f64; 2],
}

/// Fits every photo's local grid jointly to a pass's fitted matches (what each leaves after the
/// parametric fields: L_k(u_k) − A L_ref(u_ref) = left), the fitted silhouette samples
/// (n · L_k(u) = offset − n · field_k(u)), each grid's smoothness and a weak gauge per anchor
/// (the weighted mean of its matched photos' grids, in the reference's frame, is zero, weight
/// `gauge_weight`); Huber
/// weights on matches and silhouettes, three rounds. A photo keeps the grid it had (or gets
/// one spanning its samples); one with too few samples has none.
pub(super) fn fit_locals(
    pass: &AnchorMatches,
    held_out: &[bool],
    fields: &[PhotoField],
    old: &[LocalField],
    silhouettes: &[crate::correction::Silhouette],
    block: f64,
    gauge_weight: f64,
) -> Vec<LocalField> {
    let n_photos = fields.len();
    let param = |k: usize, u: [f64; 2]| fields[k].eval(u);
    let fitted: Vec<&[Option<MatchRecord>]> =
        pass.anchors().zip(held_out).filter(|(_, h)| !**h).map(|(c, _)| c).collect();
    // The grids: where each photo has samples.
    let mut pixels: Vec<Vec<ResidualSample>> = vec![Vec::new(); n_photos];
    let at = |u: [f64; 2]| ResidualSample { pixel: u, residual: [0.0; 2], weight: 1.0, normal: None };
    for m in fitted.iter().flat_map(|c| c.iter().flatten()) {
        pixels[m.photo as usize].push(at(m.pixel));
        pixels[m.reference as usize].push(at(m.ref_pixel));
    }
    let fit_silhouettes = |k: usize| {
        silhouettes
            .get(k)
            .into_iter()
            .flat_map(|s| s.samples.iter().enumerate().filter(|(j, _)| j % HOLD_OUT != HOLD_OUT - 1))
    };
    for (k, list) in pixels.iter_mut().enumerate() {
        list.extend(fit_silhouettes(k).map(|(_, s)| at([s.pixel[0] as f64, s.pixel[1] as f64])));
    }
    let mut grids: Vec<LocalField> = (0..n_photos)
        .map(|k| {
            if old[k].nx > 0 {
                old[k].clone()
            } else {
                LocalField::grid_for(&pixels[k], block).unwrap_or_else(LocalField::zero)
            }
        })
        .collect();
    let mut offsets = vec![0usize; n_photos + 1];
    for k in 0..n_photos {
        offsets[k + 1] = offsets[k] + 2 * grids[k].nx * grids[k].ny;
    }
    let dim = offsets[n_photos];
    if dim == 0 {
        return grids;
    }
    // A term of photo k's grid at u along direction d: Σ stencil · (d_x x_i + d_y y_i).
    let term = |k: usize, u: [f64; 2], d: [f64; 2], scale: f64| -> Vec<(usize, f64)> {
        let Some(st) = grids[k].stencil(u) else { return Vec::new() };
        st.iter()
            .flat_map(|&(i, w)| [(offsets[k] + 2 * i, scale * w * d[0]), (offsets[k] + 2 * i + 1, scale * w * d[1])])
            .collect()
    };
    let mut rows = SparseRows::new();
    let mut robust = Vec::new();
    for anchor in &fitted {
        let matched: Vec<&MatchRecord> = anchor.iter().flatten().collect();
        for m in &matched {
            let (k, r) = (m.photo as usize, m.reference as usize);
            if grids[k].nx == 0 || grids[r].nx == 0 {
                continue;
            }
            let left = m.left(&param);
            let a = m.map;
            for row in 0..2 {
                let mut e = term(k, m.pixel, if row == 0 { [1.0, 0.0] } else { [0.0, 1.0] }, 1.0);
                e.extend(term(r, m.ref_pixel, a[row], -1.0));
                robust.push(rows.len());
                rows.push(e, left[row], 1.0);
            }
        }
        // The gauge over the anchor's matched photos and its reference.
        let Some(first) = matched.first() else { continue };
        let r = first.reference as usize;
        if grids[r].nx == 0 {
            continue;
        }
        let wsum: f64 = first.ref_weight as f64 + matched.iter().map(|m| m.weight as f64).sum::<f64>();
        for row in 0..2 {
            let unit = if row == 0 { [1.0, 0.0] } else { [0.0, 1.0] };
            let mut e = term(r, first.ref_pixel, unit, first.ref_weight as f64 / wsum);
            for m in &matched {
                let k = m.photo as usize;
                let Some(inv) = inverse(m.map).filter(|_| grids[k].nx > 0) else { continue };
                // Row `row` of A⁻¹ applied to photo k's grid.
                e.extend(term(k, m.pixel, inv[row], m.weight as f64 / wsum));
            }
            rows.push(e, 0.0, gauge_weight);
        }
    }
    for k in 0..n_photos {
        if grids[k].nx == 0 {
            continue;
        }
        for (_, s) in fit_silhouettes(k) {
            let u = [s.pixel[0] as f64, s.pixel[1] as f64];
            let n = [s.normal[0] as f64, s.normal[1] as f64];
            let e = param(k, u);
            robust.push(rows.len());
            rows.push(term(k, u, n, 1.0), s.offset as f64 - (n[0] * e[0] + n[1] * e[1]), 1.0);
        }
        grids[k].smoothness_rows(offsets[k], pixels[k].len(), &mut rows);
    }
    let mut x = vec![0.0; dim];
    for k in 0..n_photos {
        for (i, v) in grids[k].values.iter().enumerate() {
            x[offsets[k] + 2 * i] = v[0];
            x[offsets[k] + 2 * i + 1] = v[1];
        }
    }
    let is_robust = {
        let mut flags = vec![false; rows.len()];
        for &i in &robust {
            flags[i] = true;
        }
        flags
    };
    let mut base_weights = None;
    for round in 0..3 {
        if round > 0 {
            let base: &Vec<f64> = base_weights.get_or_insert_with(|| rows.weights());
            let base = base.clone();
            rows.reweight(
                &x,
                |i, r| {
                    if is_robust[i] && r.abs() > HUBER_PX { base[i] * HUBER_PX / r.abs() } else { base[i] }
                },
            );
        }
        x = rows.solve(dim, &x, 1e-6, 400, 1e-6);
    }
    for k in 0..n_photos {
        for (i, v) in grids[k].values.iter_mut().enumerate() {
            *v = [x[offsets[k] + 2 * i], x[offsets[k] + 2 * i + 1]];
        }
    }
    grids
}

/// The local grids refitted to `pass` (the last matching pass) with the gauge weaker and weaker,
/// from [`LOCAL_GAUGE_WEIGHT`] down to [`WEAKEST_LOCAL_GAUGE`], while each step lowers the mean
/// capped residual of the held-out matches by [`GAUGE_STEP_GAIN`] and does not raise that of
/// the held-out silhouette samples: a strong gauge keeps the grids from drifting where nothing
/// observes them, but also holds back a residual that every photo of a point has (a lens or
/// rolling-shutter warp: the mean of the photos' warps is not zero). Returns the grids and the
/// weight chosen.
pub(super) fn weaker_local_gauge(
    input: &CorrectionInput<'_>,
    pass: &AnchorMatches,
    held_out: &[bool],
    held: &[&MatchRecord],
    fields: &[PhotoField],
    locals: Vec<LocalField>,
    block: f64,
) -> (Vec<LocalField>, f64) {
    let held_sil: Vec<(usize, &crate::correction::SilhouetteSample)> = input
        .silhouettes
        .iter()
        .enumerate()
        .flat_map(|(k, s)| s.samples.iter().skip(HOLD_OUT - 1).step_by(HOLD_OUT).map(move |smp| (k, smp)))
        .collect();
    // (held-out matches, held-out silhouettes): mean capped residuals, pixels.
    let cost = |locals: &[LocalField]| {
        let shift = |j: usize, u: [f64; 2]| {
            let (a, b) = (fields[j].eval(u), locals[j].eval(u));
            [a[0] + b[0], a[1] + b[1]]
        };
        let matches: f64 = held.iter().map(|m| match_check(m, &shift)).sum();
        let outline: f64 = held_sil.iter().map(|&(k, smp)| outline_check(smp, k, &shift)).sum();
        [matches / held.len().max(1) as f64, outline / held_sil.len().max(1) as f64]
    };
    let mut best = (cost(&locals), LOCAL_GAUGE_WEIGHT, locals);
    if held.len() < MIN_CHECKS {
        return (best.2, best.1);
    }
    let mut weight = LOCAL_GAUGE_WEIGHT;
    while weight * GAUGE_STEP > WEAKEST_LOCAL_GAUGE * 0.999 {
        weight *= GAUGE_STEP;
        let candidate = fit_locals(pass, held_out, fields, &best.2, input.silhouettes, block, weight);
        let c = cost(&candidate);
        if !(c[0] < (1.0 - GAUGE_STEP_GAIN) * best.0[0] && c[1] <= best.0[1]) {
            break;
        }
        best = (c, weight, candidate);
    }
    (best.2, best.1)
}

/// Keeps a photo's local grid only where it explains the held-out matches (`held`, of the last
/// pass) and the held-out silhouette samples better than no grid: photo by photo, in order, the
/// mean capped residual of those involving it with its grid and without it; a grid that does not
/// lower it by 5 % and 0.02 px, or has fewer than [`MIN_CHECKS`] checks, is dropped. Returns the
/// grids applied and each photo's verdict.
pub(super) fn check_locals(
    input: &CorrectionInput<'_>,
    held: &[&MatchRecord],
    fields: &[PhotoField],
    locals: Vec<LocalField>,
) -> (Vec<LocalField>, Vec<LocalVerdict>) {
    let n_photos = fields.len();
    let total_with = |locals: &[LocalField], k: usize, u: [f64; 2]| {
        let (a, b) = (fields[k].eval(u), locals[k].eval(u));
        [a[0] + b[0], a[1] + b[1]]
    };
    let mut verdicts_local = vec![LocalVerdict::default(); n_photos];
    let mut applied = locals.clone();
    for k in 0..n_photos {
        if locals[k].nx == 0 {
            continue;
        }
        let involved: Vec<&&MatchRecord> =
            held.iter().filter(|m| m.photo as usize == k || m.reference as usize == k).collect();
        let held_sil: Vec<_> = input
            .silhouettes
            .get(k)
            .map(|s| s.samples.iter().skip(HOLD_OUT - 1).step_by(HOLD_OUT).collect())
            .unwrap_or_default();
        let cost = |locals: &[LocalField]| {
            let shift = |j: usize, u: [f64; 2]| total_with(locals, j, u);
            let sum = involved.iter().map(|m| match_check(m, &shift)).sum::<f64>()
                + held_sil.iter().map(|smp| outline_check(smp, k, &shift)).sum::<f64>();
            let count = involved.len() + held_sil.len();
            (sum / count.max(1) as f64, count)
        };
        let (with, count) = cost(&applied);
        let kept = std::mem::replace(&mut applied[k], LocalField::zero());
        let (without, _) = cost(&applied);
        let accepted = count >= MIN_CHECKS && with < 0.95 * without - 0.02;
        verdicts_local[k] =
            LocalVerdict { nodes: kept.nx * kept.ny, spacing_px: kept.spacing, accepted, check_px: [with, without] };
        if accepted {
            applied[k] = kept;
        }
    }
    (applied, verdicts_local)
}

#[cfg(test)]
#[path = "local_grids_tests.rs"]
mod tests;
