//! The default correction: every photo's displacement field fitted jointly to block matches
//! between photos and to the silhouettes, checked on matches it did not fit, then colours
//! re-blended at the corrected pixels.
//!
//! 1. Anchors: an even sample (by point index) of the points seen by two or more photos; every
//!    fifth anchor (and every fifth silhouette sample) is held out of the fit to check it.
//! 2. Per anchor, the reference is its best photo; a block around its (currently corrected)
//!    projection is searched in each other photo's window, resampled along the local map
//!    between the two photos (the Jacobians of both projections on the point's tangent plane),
//!    so blocks compare the same patch of surface even under foreshortening. Flat blocks,
//!    ambiguous minima (best cost not well below the runner-up), minima on the window's border
//!    and displacements beyond the search limit are dropped (the last two are counted as
//!    saturated: the error may exceed what was searched).
//! 3. Every kept match says how two photos' fields differ at that point; silhouettes (occluding
//!    contours only) say where a photo's field stands absolutely; a weak gauge holds the
//!    weighted mean of the fields of each anchor's photos at zero, so a motion that neither
//!    matches nor silhouettes observe (a texture sliding round a body of revolution) stays
//!    where the cameras put it. One Huber-weighted least-squares fit over all photos
//!    ([`super::photo_field::fit_fields`]) turns these into fields.
//! 4. Coarse to fine: the first pass searches ±3 pixels at the coarsest pyramid level (covering
//!    the search range), the next at full resolution around the fitted fields, sub-pixel.
//! 5. Check: on the held-out matches and silhouettes, each photo's field must explain them
//!    better than no field does; a photo whose field does not help is left as the cameras put
//!    it, the others are refitted with it fixed, and what was rejected is reported.
//! 6. Colours: a point whose photos all keep their place keeps the blended colour exactly; the
//!    others are re-blended from their best photos at the corrected pixels.

use std::time::Instant;

use rayon::prelude::*;

use super::image_store::Footprint;
use super::local_field::{LocalField, ResidualSample};
use super::matching::{BlockSpec, MatchScratch};
use super::photo_field::{FIELD_PARAMS, FieldEquation, GaugeRow, PhotoField, fit_fields};
use super::pose_check;
use super::sparse_lsq::SparseRows;
use super::{
    Correction, CorrectionInput, CorrectionParams, CorrectionTimings, PhotoCorrection, ResolvedSizes, corrected_blend,
};

/// A match is kept only when its cost is below this fraction of the runner-up minimum's.
const DISTINCT_RATIO: f32 = 0.5;
/// Huber threshold of the fit, pixels.
const HUBER_PX: f64 = 1.0;
/// Ridge of the fit, relative to the mean diagonal of the normal matrix.
const RIDGE: f64 = 1e-6;
/// Weight of a gauge row in the local fit at first: as much as a match row, so the local grids
/// mend what the photos disagree on without moving the mean of a point's photos. Weaker only
/// where the held-out matches confirm it ([`weaker_local_gauge`]): on the FZ36147-scale scene
/// a weaker gauge fits the held-out matches worse (0.234 -> 0.237 px at 0.01) and loses 1.7 dB;
/// on views warped by a smooth field it fits them better (0.352 -> 0.324 px) and gains 2.6 dB.
const LOCAL_GAUGE_WEIGHT: f64 = 1.0;
/// The weakest local gauge tried, and the factor between the weights tried.
const WEAKEST_LOCAL_GAUGE: f64 = 0.001;
const GAUGE_STEP: f64 = 0.316_227_766;
/// A weaker local gauge is kept when it lowers the held-out matches' residual by this fraction.
const GAUGE_STEP_GAIN: f64 = 0.001;
/// One anchor (and one silhouette sample) in this many is held out of the fit, to check it.
const HOLD_OUT: usize = 5;
/// Weight of a gauge row against a match or silhouette row (1): enough to settle what nothing
/// else observes, too little to move what they do.
const GAUGE_WEIGHT: f64 = 0.02;
/// Held-out residuals are capped here (pixels) before averaging: a wrong match costs no more.
const CHECK_CAP_PX: f64 = 3.0;
/// Fewer held-out equations than this cannot vouch for a photo's field.
const MIN_CHECKS: usize = 12;
/// Rounds of the local residual (each a full-resolution matching pass).
const LOCAL_ROUNDS: usize = 2;

pub(crate) fn correct_consensus(
    input: &CorrectionInput<'_>,
    params: &CorrectionParams,
    sizes: ResolvedSizes,
) -> Correction {
    let n_photos = input.photos.len();
    let zero: Vec<PhotoField> = input.cameras.iter().map(|c| PhotoField::zero(c.width, c.height)).collect();
    let mut fields = zero.clone();
    let anchors = pick_anchors(input, params.max_anchors);
    let held_out: Vec<bool> = (0..anchors.len()).map(|j| j % HOLD_OUT == HOLD_OUT - 1).collect();
    let (mut silhouette_fit, mut silhouette_check) = (Vec::new(), Vec::new());
    if params.silhouettes {
        for (k, s) in input.silhouettes.iter().enumerate() {
            for (j, sample) in s.samples.iter().enumerate() {
                let p = [sample.pixel[0] as f64, sample.pixel[1] as f64];
                let normal = [sample.normal[0] as f64, sample.normal[1] as f64];
                let eq = FieldEquation::silhouette(k as u32, &zero[k].basis(p), normal, sample.offset as f64);
                if j % HOLD_OUT == HOLD_OUT - 1 { silhouette_check.push(eq) } else { silhouette_fit.push(eq) }
            }
        }
    }
    let gauge = gauge_rows(input, &anchors, &held_out, &zero);
    // Passes: (level, radius in level pixels). The first covers the search limit, no more (a
    // photo whose searches saturate searches once more, twice as wide, [`coarse_pass`]).
    // The global fit leaves a fraction of a top-level pixel: ±3 pixels at full resolution cover
    // it. (Levels between them would need the tiled fit's partial copies, which hold only the
    // top level and full resolution, to hold them too.)
    let passes = [(sizes.top_level, top_radius(sizes)), (0, FINE_RADIUS)];
    let mut timings = CorrectionTimings::default();
    let mut last = AnchorMatches::default();
    let mut saturated = vec![0usize; n_photos];
    let mut attempted = vec![0usize; n_photos];
    // Each photo's search limit: the automatic one, widened once for a photo whose coarse
    // searches saturate.
    let mut limits = vec![sizes.search_px; n_photos];
    for (pass, &(level, radius)) in passes.iter().enumerate() {
        let spec = BlockSpec { half_block: sizes.half_block, radius };
        let t0 = Instant::now();
        let current = |k: usize, u: [f64; 2]| fields[k].eval(u);
        last = if pass == 0 {
            coarse_pass(input, &anchors, &current, sizes, spec, params.flat_std, &mut limits)
        } else {
            match_anchors(input, &anchors, &current, level, spec, params.flat_std, &limits)
        };
        let t1 = Instant::now();
        if pass == 0 {
            for (k, (s, a)) in last.saturated.iter().zip(&last.attempted).enumerate() {
                saturated[k] = *s;
                attempted[k] = *a;
            }
        }
        let mut eqs = last.fit_equations(&held_out, &zero);
        eqs.extend_from_slice(&silhouette_fit);
        let (fitted, _) = fit_fields(n_photos, &eqs, &gauge, &[], HUBER_PX * (1 << level) as f64, 5, RIDGE);
        for (f, p) in fields.iter_mut().zip(fitted) {
            f.params = p;
        }
        timings.matching += (t1 - t0).as_secs_f64();
        timings.fitting += t1.elapsed().as_secs_f64();
    }
    // The check, on what the fit did not see.
    let t_check = Instant::now();
    let mut checks = last.held_out_equations(&held_out, &zero);
    checks.extend_from_slice(&silhouette_check);
    let fitted: Vec<PhotoField> = fields.clone();
    let verdicts = check_fields(n_photos, &fitted, &checks);
    let rejected: Vec<bool> = verdicts.iter().map(|v| !v.accepted).collect();
    if rejected.iter().any(|&r| r) && !rejected.iter().all(|&r| r) {
        // Refit the others with the rejected photos held where the cameras put them.
        let mut eqs = last.fit_equations(&held_out, &zero);
        eqs.extend_from_slice(&silhouette_fit);
        let (refit, _) = fit_fields(n_photos, &eqs, &gauge, &rejected, HUBER_PX, 5, RIDGE);
        for (f, p) in fields.iter_mut().zip(refit) {
            f.params = p;
        }
    }
    for (f, &r) in fields.iter_mut().zip(&rejected) {
        if r {
            f.params = [0.0; FIELD_PARAMS];
        }
    }
    timings.fitting += t_check.elapsed().as_secs_f64();
    // The local residual: full-resolution passes around the current displacements; per photo
    // a smooth grid, all fitted jointly (matches, silhouettes, smoothness and the gauge, as for
    // the parametric fields); kept only where the held-out matches confirm it.
    let t_local = Instant::now();
    let spec = BlockSpec { half_block: sizes.half_block, radius: FINE_RADIUS };
    let block = (2 * sizes.half_block + 1) as f64;
    let mut locals: Vec<LocalField> = vec![LocalField::zero(); n_photos];
    let mut pass = AnchorMatches::default();
    for _round in 0..LOCAL_ROUNDS {
        let total = |k: usize, u: [f64; 2]| {
            let (a, b) = (fields[k].eval(u), locals[k].eval(u));
            [a[0] + b[0], a[1] + b[1]]
        };
        pass = match_anchors(input, &anchors, &total, 0, spec, params.flat_std, &limits);
        locals = fit_locals(&pass, &held_out, &fields, &locals, input.silhouettes, block, LOCAL_GAUGE_WEIGHT);
    }
    let held: Vec<&MatchRecord> =
        pass.anchors().zip(&held_out).filter(|(_, h)| **h).flat_map(|(c, _)| c.iter().flatten()).collect();
    // How strongly the gauge holds the grids: as weakly as the held-out matches confirm.
    let (chosen, local_gauge) = weaker_local_gauge(input, &pass, &held_out, &held, &fields, locals, block);
    locals = chosen;
    // The check: on the last pass's held-out matches (and held-out silhouettes), photo by
    // photo, with its local grid and without it.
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
    let locals = applied;
    timings.matching += t_local.elapsed().as_secs_f64();
    let t_blend = Instant::now();
    // What is applied: field plus local grid, never beyond the search limit (the fit may
    // extrapolate where no match reached).
    let applied = |o: &super::Observation| {
        let k = o.photo as usize;
        applied_shift(&fields[k], &locals[k], o, limits[k])
    };
    // Photos whose colours no field within the search range reconciles with the others'.
    let consistency = pose_check::disagreements(input, &anchors, applied);
    let weak = pose_check::weakly_supported(&params.sfm_support, n_photos);
    let (wrong, _) = pose_check::wrong_poses(&consistency, &weak);
    timings.blending = t_blend.elapsed().as_secs_f64();
    let photos = (0..n_photos)
        .map(|k| PhotoCorrection {
            field: fields[k],
            fitted: fitted[k],
            accepted: verdicts[k].accepted,
            checks: verdicts[k].checks,
            check_px: verdicts[k].cost,
            matches: last.per_photo[k],
            saturated: saturated[k],
            attempted: attempted[k],
            search_px: limits[k],
            silhouette_used: input.silhouettes.get(k).map_or(0, |s| s.samples.len()),
            silhouette_open_border: input.silhouettes.get(k).map_or(0, |s| s.open_border),
            silhouette_inconsistent: input.silhouettes.get(k).map_or(0, |s| s.inconsistent),
            local_nodes: verdicts_local[k].nodes,
            local: locals[k].clone(),
            local_spacing_px: verdicts_local[k].spacing_px,
            local_accepted: verdicts_local[k].accepted,
            local_check_px: verdicts_local[k].check_px,
            local_gauge,
            disagreement: consistency[k].median,
            wrong_pose: wrong.contains(&k),
            sfm_support: params.sfm_support.get(k).copied(),
            weak_support: weak[k],
        })
        .collect::<Vec<PhotoCorrection>>();
    // The colours: re-blended with the fields as any fitted colouring is applied.
    let t_apply = Instant::now();
    let (colors, displacement_px) = apply_fitted(input, &photos, sizes);
    timings.blending += t_apply.elapsed().as_secs_f64();
    Correction {
        colors,
        displacement_px,
        fields,
        matches: last.kept(),
        silhouette_samples: silhouette_fit.len() + silhouette_check.len(),
        sizes,
        timings,
        photos,
    }
}

/// The coarse pass's search radius, pixels of the top level: it covers the search limit, no more
/// (beyond [`CorrectionParams::TOP_RADIUS`] only at the coarsest level kept).
fn top_radius(sizes: ResolvedSizes) -> usize {
    let top = sizes.top_level;
    if top == 0 {
        sizes.search_px.ceil() as usize
    } else {
        let most = if top >= MAX_LEVEL { usize::MAX } else { CorrectionParams::TOP_RADIUS };
        ((sizes.search_px / (1u32 << top) as f64).ceil() as usize).clamp(1, most)
    }
}

/// The full-resolution passes' search radius, pixels.
const FINE_RADIUS: usize = 3;
/// The coarsest pyramid level kept ([`super::levels_to_keep`]).
const MAX_LEVEL: usize = 5;
/// Per photo, the regions [`correct_consensus`] reads of it on `input` (whose photos need hold
/// nothing yet: only the points, normals, cameras and observations are used): around each
/// anchor's observations, the blocks the coarse pass compares (its fields are still zero) and
/// those the full-resolution passes and the pose check compare, moved by up to the search
/// limit. A copy holding these regions gives the fit the in-memory copy gives it; the tiled
/// colouring's global fit keeps only these of each photo ([`StoredPhoto::new_blocks`]).
///
/// [`StoredPhoto::new_blocks`]: super::StoredPhoto::new_blocks
pub fn anchor_footprints(
    input: &CorrectionInput<'_>,
    params: &CorrectionParams,
    sizes: ResolvedSizes,
) -> Vec<Vec<Footprint>> {
    let anchors = pick_anchors(input, params.max_anchors);
    let (top, hb, search) = (sizes.top_level, sizes.half_block as f64, sizes.search_px);
    let (coarse, fine) = ((hb + top_radius(sizes) as f64), hb + FINE_RADIUS as f64);
    let per_anchor: Vec<Vec<(u16, Footprint)>> = anchors
        .par_iter()
        .with_min_len(64)
        .map(|&i| {
            let i = i as usize;
            let obs = input.observations.of(i);
            let mut out = Vec::with_capacity(2 * obs.len());
            let at = |o: &super::Observation, level: usize, half: [f64; 2]| {
                let s = (1u32 << level) as f64;
                Footprint { level, centre: [o.pixel[0] as f64 / s, o.pixel[1] as f64 / s], half }
            };
            let frame = anchor_frame(input, i);
            for (j, o) in obs.iter().enumerate() {
                let k = o.photo as usize;
                // The pose check samples every observation within the search limit.
                let mut fine_half = [search + 1.0; 2];
                if let Some(frame) = &frame {
                    // The reference block is axis-aligned; another photo's window follows the
                    // map from the reference's pixels into its own.
                    let stretch = if j == 0 {
                        Some([1.0, 1.0])
                    } else {
                        jacobian(&input.cameras[k], input.points[i], frame.tangent, frame.eps)
                            .and_then(|j_k| local_map(frame.j_ref, j_k))
                            .map(|a| [a[0][0].abs() + a[0][1].abs(), a[1][0].abs() + a[1][1].abs()])
                    };
                    if let Some(st) = stretch {
                        let (c, f) = if j == 0 { (hb, hb) } else { (coarse, fine) };
                        out.push((o.photo, at(o, top, [st[0] * c + 1.0, st[1] * c + 1.0])));
                        fine_half = [st[0] * f + search + 2.0, st[1] * f + search + 2.0];
                    }
                }
                out.push((o.photo, at(o, 0, fine_half)));
            }
            out
        })
        .collect();
    let mut result = vec![Vec::new(); input.cameras.len()];
    for (k, f) in per_anchor.into_iter().flatten() {
        result[k as usize].push(f);
    }
    result
}

/// The displacement applied to observation `o` of a photo with `field` and `local`: their sum,
/// never beyond the search limit (the fit may extrapolate where no match reached).
fn applied_shift(field: &PhotoField, local: &LocalField, o: &super::Observation, limit_px: f64) -> [f64; 2] {
    let u = [o.pixel[0] as f64, o.pixel[1] as f64];
    let (a, b) = (field.eval(u), local.eval(u));
    let d = [a[0] + b[0], a[1] + b[1]];
    let norm = d[0].hypot(d[1]);
    if norm > limit_px { d.map(|v| v * limit_px / norm) } else { d }
}

/// Every point of `input` re-blended with fields fitted elsewhere (`photos`, one per photo of
/// `input`: the tiled colouring fits them once on a sample and applies them tile by tile), as
/// [`correct_consensus`] applies its own: (colours, weighted mean displacement applied).
pub fn apply_fitted(
    input: &CorrectionInput<'_>,
    photos: &[PhotoCorrection],
    sizes: ResolvedSizes,
) -> (Vec<[f32; 3]>, Vec<f32>) {
    let applied = |o: &super::Observation| {
        let p = &photos[o.photo as usize];
        applied_shift(&p.field, &p.local, o, p.limit_px(sizes))
    };
    (0..input.points.len()).into_par_iter().with_min_len(1024).map(|i| corrected_blend(input, i, applied)).unzip()
}

/// A photo's local field and its check.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct LocalVerdict {
    nodes: usize,
    spacing_px: f64,
    accepted: bool,
    check_px: [f64; 2],
}

/// Fits every photo's local grid jointly to a pass's fitted matches (what each leaves after the
/// parametric fields: L_k(u_k) − A L_ref(u_ref) = left), the fitted silhouette samples
/// (n · L_k(u) = offset − n · field_k(u)), each grid's smoothness and a weak gauge per anchor
/// (the weighted mean of its matched photos' grids, in the reference's frame, is zero, weight
/// `gauge_weight`); Huber
/// weights on matches and silhouettes, three rounds. A photo keeps the grid it had (or gets
/// one spanning its samples); one with too few samples has none.
fn fit_locals(
    pass: &AnchorMatches,
    held_out: &[bool],
    fields: &[PhotoField],
    old: &[LocalField],
    silhouettes: &[super::Silhouette],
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
fn weaker_local_gauge(
    input: &CorrectionInput<'_>,
    pass: &AnchorMatches,
    held_out: &[bool],
    held: &[&MatchRecord],
    fields: &[PhotoField],
    locals: Vec<LocalField>,
    block: f64,
) -> (Vec<LocalField>, f64) {
    let held_sil: Vec<(usize, &super::SilhouetteSample)> = input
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

/// A held-out match's residual (pixels) under `shift` (each photo's field plus local grid),
/// capped at [`CHECK_CAP_PX`]: a wrong match costs no more.
fn match_check(m: &MatchRecord, shift: &dyn Fn(usize, [f64; 2]) -> [f64; 2]) -> f64 {
    let l = m.left(shift);
    l[0].hypot(l[1]).min(CHECK_CAP_PX)
}

/// A held-out silhouette sample's residual |n · shift(u) − offset| (pixels) in photo `k`, capped
/// at [`CHECK_CAP_PX`].
fn outline_check(smp: &super::SilhouetteSample, k: usize, shift: &dyn Fn(usize, [f64; 2]) -> [f64; 2]) -> f64 {
    let e = shift(k, [smp.pixel[0] as f64, smp.pixel[1] as f64]);
    (smp.normal[0] as f64 * e[0] + smp.normal[1] as f64 * e[1] - smp.offset as f64).abs().min(CHECK_CAP_PX)
}

/// A photo's verdict from the held-out check.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Verdict {
    accepted: bool,
    checks: usize,
    /// Mean capped held-out residual (pixels) with its field and without it.
    cost: [f64; 2],
}

/// Keeps a photo's field only where it explains the held-out equations better than no field:
/// photo by photo (in order, twice), the mean capped residual of the equations that involve it,
/// with the current fields and with its own set to zero; a field that does not lower it by at
/// least 5 % and 0.02 px is set to zero. Fewer than [`MIN_CHECKS`] equations reject it.
fn check_fields(n_photos: usize, fitted: &[PhotoField], checks: &[FieldEquation]) -> Vec<Verdict> {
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

/// Each anchor's geometry: its reference observation, the tangent basis of the surface there,
/// the reference's projection Jacobian on it and the finite-difference step.
struct AnchorFrame {
    tangent: ([f64; 3], [f64; 3]),
    j_ref: [[f64; 2]; 2],
    eps: f64,
}

fn anchor_frame(input: &CorrectionInput<'_>, i: usize) -> Option<AnchorFrame> {
    let r = *input.observations.of(i).first()?;
    let rcam = &input.cameras[r.photo as usize];
    let p = input.points[i];
    let normal = match input.normals.get(i) {
        Some(n) => [n[0] as f64, n[1] as f64, n[2] as f64],
        None => {
            let c = rcam.centre();
            [c[0] - p[0], c[1] - p[1], c[2] - p[2]]
        }
    };
    let tangent = tangent_basis(normal)?;
    let c = rcam.centre();
    let dist = ((c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) + (c[2] - p[2]).powi(2)).sqrt();
    let eps = dist / rcam.intrinsics.fx.abs().max(1e-9);
    let j_ref = jacobian(rcam, p, tangent, eps)?;
    Some(AnchorFrame { tangent, j_ref, eps })
}

/// The gauge: per fitted anchor, two rows (x and y in its reference photo's pixels) saying
/// that the weighted mean of its photos' fields, each mapped into the reference's frame, is
/// zero.
fn gauge_rows(input: &CorrectionInput<'_>, anchors: &[u32], held_out: &[bool], zero: &[PhotoField]) -> Vec<GaugeRow> {
    let rows: Vec<Option<[GaugeRow; 2]>> = anchors
        .par_iter()
        .zip(held_out)
        .with_min_len(64)
        .map(|(&i, &held)| {
            if held {
                return None;
            }
            let i = i as usize;
            let frame = anchor_frame(input, i)?;
            let obs = input.observations.of(i);
            let mut terms: [Vec<(u32, [f64; FIELD_PARAMS])>; 2] = [Vec::new(), Vec::new()];
            let mut wsum = 0.0;
            for (j, o) in obs.iter().enumerate() {
                let k = o.photo as usize;
                let basis = zero[k].basis([o.pixel[0] as f64, o.pixel[1] as f64]);
                // Photo k's pixel offsets in the reference's frame: (J_k J_ref⁻¹)⁻¹.
                let back = if j == 0 {
                    [[1.0, 0.0], [0.0, 1.0]]
                } else {
                    let Some(j_k) = jacobian(&input.cameras[k], input.points[i], frame.tangent, frame.eps) else {
                        continue;
                    };
                    let Some(back) = local_map(frame.j_ref, j_k).and_then(inverse) else { continue };
                    back
                };
                let w = o.weight as f64;
                wsum += w;
                for (row, t) in terms.iter_mut().enumerate() {
                    let c: [f64; FIELD_PARAMS] =
                        std::array::from_fn(|p| w * (back[row][0] * basis[0][p] + back[row][1] * basis[1][p]));
                    t.push((k as u32, c));
                }
            }
            if terms[0].len() < 2 || !(wsum > 0.0) {
                return None;
            }
            Some(terms.map(|t| GaugeRow {
                terms: t.into_iter().map(|(k, c)| (k, c.map(|v| v / wsum))).collect(),
                weight: GAUGE_WEIGHT,
            }))
        })
        .collect();
    rows.into_iter().flatten().flatten().collect()
}

/// Every ⌈m / max⌉-th of the m points seen by two or more photos.
fn pick_anchors(input: &CorrectionInput<'_>, max: usize) -> Vec<u32> {
    let eligible: Vec<u32> =
        (0..input.points.len()).filter(|&i| input.observations.of(i).len() >= 2).map(|i| i as u32).collect();
    let stride = eligible.len().div_ceil(max.max(1)).max(1);
    eligible.into_iter().step_by(stride).collect()
}

/// A unit tangent basis of the surface at a point with normal `n`.
fn tangent_basis(n: [f64; 3]) -> Option<([f64; 3], [f64; 3])> {
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if !(len > 1e-12) {
        return None;
    }
    let n = n.map(|v| v / len);
    let a = if n[0].abs() < 0.6 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let cross =
        |u: [f64; 3], v: [f64; 3]| [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    let t1 = cross(n, a);
    let l1 = (t1[0] * t1[0] + t1[1] * t1[1] + t1[2] * t1[2]).sqrt();
    let t1 = t1.map(|v| v / l1);
    Some((t1, cross(n, t1)))
}

/// The Jacobian (columns: d pixel / d t1, d pixel / d t2) of a camera's projection at `p`.
fn jacobian(cam: &crate::camera::Camera, p: [f64; 3], t: ([f64; 3], [f64; 3]), eps: f64) -> Option<[[f64; 2]; 2]> {
    let u0 = cam.project(p)?;
    let step = |d: [f64; 3]| cam.project([p[0] + eps * d[0], p[1] + eps * d[1], p[2] + eps * d[2]]);
    let (u1, u2) = (step(t.0)?, step(t.1)?);
    Some([[(u1[0] - u0[0]) / eps, (u2[0] - u0[0]) / eps], [(u1[1] - u0[1]) / eps, (u2[1] - u0[1]) / eps]])
}

/// The inverse of a 2 × 2 matrix; `None` when it is (nearly) singular.
fn inverse(a: [[f64; 2]; 2]) -> Option<[[f64; 2]; 2]> {
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    (det.abs() > 1e-12).then(|| [[a[1][1] / det, -a[0][1] / det], [-a[1][0] / det, a[0][0] / det]])
}

/// The map taking the reference's pixel offsets to photo k's: J_k J_ref⁻¹; `None` when either
/// view is grazing or the two scales differ by more than 2×.
fn local_map(j_ref: [[f64; 2]; 2], j_k: [[f64; 2]; 2]) -> Option<[[f64; 2]; 2]> {
    let det = j_ref[0][0] * j_ref[1][1] - j_ref[0][1] * j_ref[1][0];
    let det_k = j_k[0][0] * j_k[1][1] - j_k[0][1] * j_k[1][0];
    if !(det.abs() > 1e-12) || !(det_k.abs() > 1e-12) || det.signum() != det_k.signum() {
        return None;
    }
    let inv = [[j_ref[1][1] / det, -j_ref[0][1] / det], [-j_ref[1][0] / det, j_ref[0][0] / det]];
    let a = std::array::from_fn(|r| std::array::from_fn(|c| j_k[r][0] * inv[0][c] + j_k[r][1] * inv[1][c]));
    let area = (det_k / det).abs();
    (0.25..=4.0).contains(&area).then_some(a)
}

/// A kept match: photo `photo` sees the reference's block around `ref_pixel` (both as the
/// cameras project the anchor) at `pixel` + `target`, relative to the reference's own field
/// mapped by `map` (the reference's pixel offsets into the photo's).
#[derive(Debug, Clone, Copy, PartialEq)]
struct MatchRecord {
    photo: u32,
    reference: u32,
    pixel: [f64; 2],
    ref_pixel: [f64; 2],
    map: [[f64; 2]; 2],
    target: [f64; 2],
    weight: f32,
    ref_weight: f32,
}

impl MatchRecord {
    /// The fit's two rows: e_photo(pixel) − map e_ref(ref_pixel) = target.
    fn equations(&self, zero: &[PhotoField]) -> [FieldEquation; 2] {
        let (k, r) = (self.photo as usize, self.reference as usize);
        FieldEquation::pair(
            self.photo,
            &zero[k].basis(self.pixel),
            self.reference,
            &zero[r].basis(self.ref_pixel),
            self.map,
            self.target,
        )
    }

    /// What the match says is left after the displacements `shift(photo, pixel)`: the photo's displacement relative to the
    /// reference's, in the photo's pixels.
    fn left(&self, shift: &dyn Fn(usize, [f64; 2]) -> [f64; 2]) -> [f64; 2] {
        let e_k = shift(self.photo as usize, self.pixel);
        let e_r = shift(self.reference as usize, self.ref_pixel);
        let a = self.map;
        [
            self.target[0] - e_k[0] + a[0][0] * e_r[0] + a[0][1] * e_r[1],
            self.target[1] - e_k[1] + a[1][0] * e_r[0] + a[1][1] * e_r[1],
        ]
    }
}

/// One pass of matches: per anchor and other photo, the match when it was kept; per photo, the
/// matches tried, those that hit the search limit, and those kept.
#[derive(Debug, Clone, Default)]
struct AnchorMatches {
    others: usize,
    slots: Vec<Option<MatchRecord>>,
    attempted: Vec<usize>,
    saturated: Vec<usize>,
    per_photo: Vec<usize>,
}

impl AnchorMatches {
    fn anchors(&self) -> std::slice::Chunks<'_, Option<MatchRecord>> {
        self.slots.chunks(self.others.max(1))
    }

    fn equations(&self, held_out: &[bool], want_held: bool, zero: &[PhotoField]) -> Vec<FieldEquation> {
        self.anchors()
            .zip(held_out)
            .filter(|(_, h)| **h == want_held)
            .flat_map(|(c, _)| c.iter().flatten().flat_map(|m| m.equations(zero)))
            .collect()
    }

    /// The equations of the anchors the fit uses, in anchor order.
    fn fit_equations(&self, held_out: &[bool], zero: &[PhotoField]) -> Vec<FieldEquation> {
        self.equations(held_out, false, zero)
    }

    /// The equations of the held-out anchors.
    fn held_out_equations(&self, held_out: &[bool], zero: &[PhotoField]) -> Vec<FieldEquation> {
        self.equations(held_out, true, zero)
    }

    fn kept(&self) -> usize {
        self.slots.iter().filter(|s| s.is_some()).count()
    }
}

/// What one anchor's search in one other photo gave.
#[derive(Clone, Copy)]
enum Outcome {
    /// Not tried (no window, flat block, grazing view).
    Skipped,
    /// Not asked for (a search restricted to some photos).
    Unasked,
    /// Tried; not distinct enough.
    Ambiguous,
    /// Tried; a confident minimum (distinct from the runner-up) at or beyond the search limit:
    /// the error may exceed what was searched.
    Saturated,
    Kept(MatchRecord),
}

/// Matches every anchor's reference block in its other photos at pyramid `level`, around the
/// current fields: per anchor and other photo, (photo, outcome). A match whose displacement
/// exceeds the pair's limit (the larger of `limits[photo]` and `limits[reference]`, level-0
/// pixels) or whose minimum lies on the window's border is saturated when it is confident,
/// ambiguous otherwise. With `only`, just the pairs with a photo marked there are searched (the
/// others are [`Outcome::Unasked`]).
#[allow(clippy::too_many_arguments)]
fn match_outcomes(
    input: &CorrectionInput<'_>,
    anchors: &[u32],
    shift: &(dyn Fn(usize, [f64; 2]) -> [f64; 2] + Sync),
    level: usize,
    spec: BlockSpec,
    flat_std: f32,
    limits: &[f64],
    only: Option<&[bool]>,
) -> Vec<(u16, Outcome)> {
    let scale = (1u32 << level) as f64;
    // One slot per anchor and other photo, filled in parallel, read in order: nothing is
    // allocated per anchor and the order does not depend on the threads.
    let others = input.observations.per_point().saturating_sub(1).max(1);
    let initial = if only.is_some() { Outcome::Unasked } else { Outcome::Skipped };
    let asked = |k: usize, r: usize| only.is_none_or(|o| o[k] || o[r]);
    let mut outcomes: Vec<(u16, Outcome)> = vec![(0, initial); anchors.len() * others];
    outcomes.par_chunks_mut(others).zip(anchors.par_iter()).with_min_len(64).for_each_init(
        || MatchScratch::new(spec),
        |scratch, (out, &i)| {
            let i = i as usize;
            let obs = input.observations.of(i);
            let r = obs[0];
            let rp = r.photo as usize;
            for (slot, o) in out.iter_mut().zip(&obs[1..]) {
                slot.0 = o.photo;
            }
            if !obs[1..].iter().any(|o| asked(o.photo as usize, rp)) {
                return;
            }
            let Some(ref_img) = input.photos[rp].level(level) else { return };
            let Some(frame) = anchor_frame(input, i) else { return };
            let p = input.points[i];
            let u_r = [r.pixel[0] as f64, r.pixel[1] as f64];
            let e_r = shift(rp, u_r);
            let centre_r = [(u_r[0] + e_r[0]) / scale, (u_r[1] + e_r[1]) / scale];
            match scratch.load_reference(ref_img, centre_r) {
                Some(tex) if tex >= flat_std => {}
                _ => return,
            }
            for (slot, o) in out.iter_mut().zip(&obs[1..]) {
                let k = o.photo as usize;
                if !asked(k, rp) {
                    continue;
                }
                slot.1 = Outcome::Skipped;
                let Some(img) = input.photos[k].level(level) else { continue };
                let Some(j_k) = jacobian(&input.cameras[k], p, frame.tangent, frame.eps) else { continue };
                let Some(a) = local_map(frame.j_ref, j_k) else { continue };
                let u_k = [o.pixel[0] as f64, o.pixel[1] as f64];
                let e_k = shift(k, u_k);
                if !scratch.load_window(img, [(u_k[0] + e_k[0]) / scale, (u_k[1] + e_k[1]) / scale], a) {
                    continue;
                }
                let m = scratch.search(true, false);
                // Photo k sees the reference's block at u_k + e_k + A m (level 0 pixels).
                let am = [
                    (a[0][0] * m.offset[0] + a[0][1] * m.offset[1]) * scale,
                    (a[1][0] * m.offset[0] + a[1][1] * m.offset[1]) * scale,
                ];
                let target = [
                    e_k[0] + am[0] - (a[0][0] * e_r[0] + a[0][1] * e_r[1]),
                    e_k[1] + am[1] - (a[1][0] * e_r[0] + a[1][1] * e_r[1]),
                ];
                let confident = m.cost < DISTINCT_RATIO * m.second;
                let at_limit = m.on_border || !(target[0].hypot(target[1]) <= limits[k].max(limits[rp]));
                slot.1 = match (confident, at_limit) {
                    (true, true) => Outcome::Saturated,
                    (false, _) => Outcome::Ambiguous,
                    (true, false) => Outcome::Kept(MatchRecord {
                        photo: k as u32,
                        reference: rp as u32,
                        pixel: u_k,
                        ref_pixel: u_r,
                        map: a,
                        target,
                        weight: o.weight,
                        ref_weight: r.weight,
                    }),
                };
            }
        },
    );
    outcomes
}

impl AnchorMatches {
    /// The pass's slots and per-photo counts from its outcomes (in anchor order).
    fn from_outcomes(others: usize, n_photos: usize, outcomes: Vec<(u16, Outcome)>) -> Self {
        let mut result = AnchorMatches {
            others,
            slots: Vec::with_capacity(outcomes.len()),
            attempted: vec![0; n_photos],
            saturated: vec![0; n_photos],
            per_photo: vec![0; n_photos],
        };
        for (k, outcome) in outcomes {
            let k = k as usize;
            match outcome {
                Outcome::Skipped | Outcome::Unasked => {}
                Outcome::Ambiguous => result.attempted[k] += 1,
                Outcome::Saturated => {
                    result.attempted[k] += 1;
                    result.saturated[k] += 1;
                }
                Outcome::Kept(_) => {
                    result.attempted[k] += 1;
                    result.per_photo[k] += 1;
                }
            }
            result.slots.push(match outcome {
                Outcome::Kept(m) => Some(m),
                _ => None,
            });
        }
        result
    }
}

/// [`match_outcomes`] for every pair, counted.
#[allow(clippy::too_many_arguments)]
fn match_anchors(
    input: &CorrectionInput<'_>,
    anchors: &[u32],
    shift: &(dyn Fn(usize, [f64; 2]) -> [f64; 2] + Sync),
    level: usize,
    spec: BlockSpec,
    flat_std: f32,
    limits: &[f64],
) -> AnchorMatches {
    let outcomes = match_outcomes(input, anchors, shift, level, spec, flat_std, limits, None);
    let others = input.observations.per_point().saturating_sub(1).max(1);
    AnchorMatches::from_outcomes(others, input.photos.len(), outcomes)
}

/// The coarse pass, and once more, with the search widened to `sizes.widened_px`, for the pairs
/// of photos whose searches saturated ([`saturates`]): (the merged pass, each photo's limit).
#[allow(clippy::too_many_arguments)]
fn coarse_pass(
    input: &CorrectionInput<'_>,
    anchors: &[u32],
    shift: &(dyn Fn(usize, [f64; 2]) -> [f64; 2] + Sync),
    sizes: ResolvedSizes,
    spec: BlockSpec,
    flat_std: f32,
    limits: &mut [f64],
) -> AnchorMatches {
    let level = sizes.top_level;
    let others = input.observations.per_point().saturating_sub(1).max(1);
    let n_photos = input.photos.len();
    let mut outcomes = match_outcomes(input, anchors, shift, level, spec, flat_std, limits, None);
    let first = AnchorMatches::from_outcomes(others, n_photos, outcomes.clone());
    let widen: Vec<bool> = (0..n_photos).map(|k| saturates(first.attempted[k], first.saturated[k])).collect();
    if !(sizes.widened_px > sizes.search_px) || !widen.iter().any(|&w| w) {
        return first;
    }
    for (l, &w) in limits.iter_mut().zip(&widen) {
        if w {
            *l = sizes.widened_px;
        }
    }
    let radius = ((sizes.widened_px / (1u32 << level) as f64).ceil() as usize).max(spec.radius);
    let wide = BlockSpec { radius, ..spec };
    let again = match_outcomes(input, anchors, shift, level, wide, flat_std, limits, Some(&widen));
    for (slot, new) in outcomes.iter_mut().zip(again) {
        if !matches!(new.1, Outcome::Unasked) {
            *slot = new;
        }
    }
    AnchorMatches::from_outcomes(others, n_photos, outcomes)
}

/// A photo's searches saturate: at least 20 made and more than a fifth of them confident at the
/// limit ([`PhotoCorrection::is_saturated`]).
fn saturates(attempted: usize, saturated: usize) -> bool {
    attempted >= 20 && saturated * 5 > attempted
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

    #[test]
    fn saturation_counts_confident_minima_at_the_limit_and_needs_a_fifth_of_the_searches() {
        assert!(!saturates(19, 19), "fewer than 20 searches say nothing");
        assert!(!saturates(100, 20) && saturates(100, 21));
        let m = MatchRecord {
            photo: 1,
            reference: 0,
            pixel: [10.0, 10.0],
            ref_pixel: [12.0, 10.0],
            map: [[1.0, 0.0], [0.0, 1.0]],
            target: [1.0, 0.0],
            weight: 1.0,
            ref_weight: 1.0,
        };
        let outcomes = vec![
            (1, Outcome::Kept(m)),
            (1, Outcome::Saturated),
            (1, Outcome::Ambiguous),
            (2, Outcome::Skipped),
            (2, Outcome::Unasked),
            (2, Outcome::Kept(m)),
        ];
        let a = AnchorMatches::from_outcomes(3, 3, outcomes);
        assert_eq!(a.attempted, vec![0, 3, 1]);
        assert_eq!(a.saturated, vec![0, 1, 0]);
        assert_eq!(a.per_photo, vec![0, 1, 1]);
        assert_eq!(a.kept(), 2);
        assert_eq!(a.anchors().count(), 2);
    }

    #[test]
    fn the_top_radius_covers_the_search_and_the_widened_limit_doubles_it() {
        let params = CorrectionParams { mode: super::super::CorrectionMode::Consensus, ..Default::default() };
        for diag in [800.0, 1000.0, 2500.0, 6576.0] {
            let s = params.sizes(diag);
            assert!(s.search_px >= 0.02 * diag - 1e-9 && s.search_px >= 12.0, "{s:?}");
            let reach = (top_radius(s) << s.top_level) as f64;
            assert!(reach >= s.search_px, "diag {diag}: reach {reach} for {s:?}");
            assert!(top_radius(s) <= CorrectionParams::TOP_RADIUS || s.top_level == MAX_LEVEL, "{s:?}");
            assert_eq!(s.widened_px, 2.0 * s.search_px);
        }
        // An explicit search is kept as given.
        let explicit = CorrectionParams { search_px: 9.0, ..params }.sizes(800.0);
        assert_eq!((explicit.search_px, explicit.widened_px), (9.0, 0.0));
    }
}
