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

mod anchors;
mod checks;
mod local_grids;
mod passes;

pub use anchors::anchor_footprints;
use anchors::*;
use checks::*;
use local_grids::*;
use passes::*;

use super::local_field::LocalField;
use super::matching::BlockSpec;
use super::photo_field::{FIELD_PARAMS, FieldEquation, PhotoField, fit_fields};
use super::pose_check;
use super::{
    Correction, CorrectionInput, CorrectionParams, CorrectionTimings, PhotoCorrection, ResolvedSizes, corrected_blend,
};

/// Huber threshold of the fit, pixels.
const HUBER_PX: f64 = 1.0;
/// Ridge of the fit, relative to the mean diagonal of the normal matrix.
const RIDGE: f64 = 1e-6;
/// One anchor (and one silhouette sample) in this many is held out of the fit, to check it.
const HOLD_OUT: usize = 5;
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
    let anchors = pick_anchors(input, params, sizes);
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
    // Near each photo's contour (its silhouette samples), the coarse pass compares blocks across
    // the outline on their pixels surely on the scan only ([`ContourCells`]).
    let across = if params.silhouettes {
        ContourCells::new(input, sizes.top_level, sizes.half_block, sizes.search_px)
    } else {
        None
    };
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
    // searches saturate or whose outline lies beyond it.
    let mut limits = vec![sizes.search_px; n_photos];
    for (pass, &(level, radius)) in passes.iter().enumerate() {
        let spec = BlockSpec { half_block: sizes.half_block, radius };
        let t0 = Instant::now();
        let current = |k: usize, u: [f64; 2]| fields[k].eval(u);
        last = if pass == 0 {
            let outlines = if params.silhouettes { input.silhouettes } else { &[] };
            coarse_pass(input, &anchors, &current, sizes, spec, params.flat_std, outlines, &mut limits, across.as_ref())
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
    let (locals, verdicts_local) = check_locals(input, &held, &fields, locals);
    timings.matching += t_local.elapsed().as_secs_f64();
    let t_blend = Instant::now();
    // What is applied: field plus local grid, never beyond the search limit (the fit may
    // extrapolate where no match reached).
    let applied = |o: &super::Observation| {
        let k = o.photo as usize;
        applied_shift(&fields[k], &locals[k], o, limits[k])
    };
    // Photos whose colours no field within the search range reconciles with the others'.
    let searches = (&saturated[..], &attempted[..]);
    let (consistency, pose) = pose_check::evidence(input, &anchors, applied, &limits, searches, &params.sfm_support);
    let weak = pose_check::weakly_supported(&params.sfm_support, n_photos);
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
            wrong_pose: pose[k].wrong,
            pose: pose[k],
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

#[cfg(test)]
#[path = "scene_tests.rs"]
mod test_scene;
#[cfg(test)]
#[path = "mod_tests.rs"]
mod tests;
