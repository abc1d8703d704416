//! The default correction: every photo's displacement field fitted jointly to block matches
//! between photos and to the silhouettes, then colours re-blended at the corrected pixels.
//!
//! 1. Anchors: an even sample (by point index) of the points seen by two or more photos.
//! 2. Per anchor, the reference is its best photo; a block around its (currently corrected)
//!    projection is searched in each other photo's window, resampled along the local map
//!    between the two photos (the Jacobians of both projections on the point's tangent plane),
//!    so blocks compare the same patch of surface even under foreshortening. Flat blocks,
//!    ambiguous minima (best cost not well below the runner-up) and minima on the window's
//!    border are dropped.
//! 3. Every kept match says how two photos' fields differ at that point; silhouettes say where a
//!    photo's field stands absolutely. One Huber-weighted least-squares fit over all photos
//!    ([`super::photo_field::fit_fields`]) turns these into fields: a photo's error is then
//!    estimated from all its matches against all others, so the result follows the consensus of
//!    the photos and the scan's outline, not the best photo of each point.
//! 4. Coarse to fine: the first pass searches ±3 pixels at the coarsest pyramid level (covering
//!    the whole search range), the next passes search small windows at full resolution around
//!    the fitted fields, with sub-pixel refinement.

use std::time::Instant;

use rayon::prelude::*;

use super::matching::{BlockSpec, MatchScratch};
use super::photo_field::{FieldEquation, PhotoField, fit_fields};
use super::{Correction, CorrectionInput, CorrectionParams, CorrectionTimings, ResolvedSizes, blend_shifted};

/// A match is kept only when its cost is below this fraction of the runner-up minimum's.
const DISTINCT_RATIO: f32 = 0.5;
/// Huber threshold of the fit, pixels.
const HUBER_PX: f64 = 1.0;
/// Ridge of the fit, relative to the mean diagonal of the normal matrix.
const RIDGE: f64 = 1e-6;

pub(crate) fn correct_consensus(
    input: &CorrectionInput<'_>,
    params: &CorrectionParams,
    sizes: ResolvedSizes,
) -> Correction {
    let n = input.points.len();
    let n_photos = input.photos.len();
    let mut fields: Vec<PhotoField> = input.cameras.iter().map(|c| PhotoField::zero(c.width, c.height)).collect();
    let anchors = pick_anchors(input, params.max_anchors);
    let silhouette_eqs: Vec<FieldEquation> = if params.silhouettes {
        input
            .silhouettes
            .iter()
            .enumerate()
            .flat_map(|(k, list)| {
                let f = fields[k];
                list.iter().map(move |s| {
                    let p = [s.pixel[0] as f64, s.pixel[1] as f64];
                    FieldEquation::silhouette(
                        k as u32,
                        &f.basis(p),
                        [s.normal[0] as f64, s.normal[1] as f64],
                        s.offset as f64,
                    )
                })
            })
            .collect()
    } else {
        Vec::new()
    };
    // Passes: (level, radius in level pixels).
    let top = sizes.top_level;
    let mut passes =
        vec![(top, CorrectionParams::TOP_RADIUS.max(if top == 0 { sizes.search_px.ceil() as usize } else { 0 }))];
    // The global fit leaves a fraction of a top-level pixel: ±3 pixels at full resolution cover it.
    passes.push((0, 3));
    let mut kept = 0;
    let mut timings = CorrectionTimings::default();
    for &(level, radius) in &passes {
        let spec = BlockSpec { half_block: sizes.half_block, radius };
        let t0 = Instant::now();
        let mut eqs = match_anchors(input, &anchors, &fields, level, spec, params.flat_std);
        let t1 = Instant::now();
        kept = eqs.len() / 2;
        eqs.extend_from_slice(&silhouette_eqs);
        let (fitted, _) = fit_fields(n_photos, &eqs, HUBER_PX * (1 << level) as f64, 5, RIDGE);
        for (f, p) in fields.iter_mut().zip(fitted) {
            f.params = p;
        }
        timings.matching += (t1 - t0).as_secs_f64();
        timings.fitting += t1.elapsed().as_secs_f64();
    }
    let t_blend = Instant::now();
    let results: Vec<([f32; 3], f32)> = (0..n)
        .into_par_iter()
        .with_min_len(1024)
        .map(|i| blend_shifted(input, i, |_, o| fields[o.photo as usize].eval([o.pixel[0] as f64, o.pixel[1] as f64])))
        .collect();
    let (colors, displacement_px) = results.into_iter().unzip();
    timings.blending = t_blend.elapsed().as_secs_f64();
    Correction {
        colors,
        displacement_px,
        fields,
        matches: kept,
        silhouette_samples: silhouette_eqs.len(),
        sizes,
        timings,
    }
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

/// Matches every anchor's reference block in its other photos at pyramid `level`, around the
/// current fields, and returns the fit's equations (two per kept match), in anchor order.
fn match_anchors(
    input: &CorrectionInput<'_>,
    anchors: &[u32],
    fields: &[PhotoField],
    level: usize,
    spec: BlockSpec,
    flat_std: f32,
) -> Vec<FieldEquation> {
    let scale = (1u32 << level) as f64;
    // One slot per anchor and other photo, filled in parallel, read in order: nothing is
    // allocated per anchor and the order does not depend on the threads.
    let others = input.observations.per_point().saturating_sub(1).max(1);
    let mut slots: Vec<Option<[FieldEquation; 2]>> = vec![None; anchors.len() * others];
    slots.par_chunks_mut(others).zip(anchors.par_iter()).with_min_len(64).for_each_init(
        || MatchScratch::new(spec),
        |scratch, (out, &i)| {
            let i = i as usize;
            let obs = input.observations.of(i);
            let r = obs[0];
            let (rp, rcam) = (r.photo as usize, &input.cameras[r.photo as usize]);
            let Some(ref_img) = input.photos[rp].level(level) else { return };
            let p = input.points[i];
            let normal = match input.normals.get(i) {
                Some(n) => [n[0] as f64, n[1] as f64, n[2] as f64],
                None => {
                    let c = rcam.centre();
                    [c[0] - p[0], c[1] - p[1], c[2] - p[2]]
                }
            };
            let Some(tangent) = tangent_basis(normal) else { return };
            let c = rcam.centre();
            let dist = ((c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) + (c[2] - p[2]).powi(2)).sqrt();
            let eps = dist / rcam.intrinsics.fx.abs().max(1e-9);
            let Some(j_ref) = jacobian(rcam, p, tangent, eps) else { return };
            let u_r = [r.pixel[0] as f64, r.pixel[1] as f64];
            let e_r = fields[rp].eval(u_r);
            let centre_r = [(u_r[0] + e_r[0]) / scale, (u_r[1] + e_r[1]) / scale];
            match scratch.load_reference(ref_img, centre_r) {
                Some(tex) if tex >= flat_std => {}
                _ => return,
            }
            let basis_r = fields[rp].basis(u_r);
            for (slot, o) in out.iter_mut().zip(&obs[1..]) {
                let k = o.photo as usize;
                let Some(img) = input.photos[k].level(level) else { continue };
                let Some(j_k) = jacobian(&input.cameras[k], p, tangent, eps) else { continue };
                let Some(a) = local_map(j_ref, j_k) else { continue };
                let u_k = [o.pixel[0] as f64, o.pixel[1] as f64];
                let e_k = fields[k].eval(u_k);
                if !scratch.load_window(img, [(u_k[0] + e_k[0]) / scale, (u_k[1] + e_k[1]) / scale], a) {
                    continue;
                }
                let m = scratch.search(true, false);
                if m.on_border || !(m.cost < DISTINCT_RATIO * m.second) {
                    continue;
                }
                // Photo k sees the reference's block at u_k + e_k + A m (level 0 pixels).
                let am = [
                    (a[0][0] * m.offset[0] + a[0][1] * m.offset[1]) * scale,
                    (a[1][0] * m.offset[0] + a[1][1] * m.offset[1]) * scale,
                ];
                let target = [
                    e_k[0] + am[0] - (a[0][0] * e_r[0] + a[0][1] * e_r[1]),
                    e_k[1] + am[1] - (a[1][0] * e_r[0] + a[1][1] * e_r[1]),
                ];
                *slot = Some(FieldEquation::pair(k as u32, &fields[k].basis(u_k), rp as u32, &basis_r, a, target));
            }
        },
    );
    slots.into_iter().flatten().flatten().collect()
}
