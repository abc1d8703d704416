//! Anchors: which points the consensus matches, their surface frames (tangent plane, the
//! projection Jacobians and the local maps between photos), the regions of each photo they read
//! and the weak gauge written at them.

use rayon::prelude::*;

use super::super::image_store::Footprint;
use super::super::photo_field::{FIELD_PARAMS, GaugeRow, PhotoField};
use super::super::{CorrectionInput, CorrectionParams, ResolvedSizes};
use super::*;

/// Weight of a gauge row against a match or silhouette row (1): enough to settle what nothing
/// else observes, too little to move what they do.
pub(super) const GAUGE_WEIGHT: f64 = 0.02;

/// Per photo, the regions [`correct_consensus`] reads of it on `input` (whose photos need hold
/// nothing yet: only the points, normals, cameras and observations are used): around each
/// anchor's observations, the blocks the coarse pass compares (its fields are still zero) and
/// those the full-resolution passes and the pose check compare, moved by up to the search
/// limit. A copy holding these regions gives the fit the in-memory copy gives it; the tiled
/// colouring's global fit keeps only these of each photo ([`StoredPhoto::new_blocks`]).
///
/// [`StoredPhoto::new_blocks`]: crate::correction::StoredPhoto::new_blocks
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
            let at = |o: &crate::correction::Observation, level: usize, half: [f64; 2]| {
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

/// Each anchor's geometry: its reference observation, the tangent basis of the surface there,
/// the reference's projection Jacobian on it and the finite-difference step.
pub(super) struct AnchorFrame {
    pub(super) tangent: ([f64; 3], [f64; 3]),
    pub(super) j_ref: [[f64; 2]; 2],
    pub(super) eps: f64,
}

pub(super) fn anchor_frame(input: &CorrectionInput<'_>, i: usize) -> Option<AnchorFrame> {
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
pub(super) fn gauge_rows(
    input: &CorrectionInput<'_>,
    anchors: &[u32],
    held_out: &[bool],
    zero: &[PhotoField],
) -> Vec<GaugeRow> {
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
pub(super) fn pick_anchors(input: &CorrectionInput<'_>, max: usize) -> Vec<u32> {
    let eligible: Vec<u32> =
        (0..input.points.len()).filter(|&i| input.observations.of(i).len() >= 2).map(|i| i as u32).collect();
    let stride = eligible.len().div_ceil(max.max(1)).max(1);
    eligible.into_iter().step_by(stride).collect()
}

/// A unit tangent basis of the surface at a point with normal `n`.
pub(super) fn tangent_basis(n: [f64; 3]) -> Option<([f64; 3], [f64; 3])> {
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
pub(super) fn jacobian(
    cam: &crate::camera::Camera,
    p: [f64; 3],
    t: ([f64; 3], [f64; 3]),
    eps: f64,
) -> Option<[[f64; 2]; 2]> {
    let u0 = cam.project(p)?;
    let step = |d: [f64; 3]| cam.project([p[0] + eps * d[0], p[1] + eps * d[1], p[2] + eps * d[2]]);
    let (u1, u2) = (step(t.0)?, step(t.1)?);
    Some([[(u1[0] - u0[0]) / eps, (u2[0] - u0[0]) / eps], [(u1[1] - u0[1]) / eps, (u2[1] - u0[1]) / eps]])
}

/// The inverse of a 2 × 2 matrix; `None` when it is (nearly) singular.
pub(super) fn inverse(a: [[f64; 2]; 2]) -> Option<[[f64; 2]; 2]> {
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    (det.abs() > 1e-12).then(|| [[a[1][1] / det, -a[0][1] / det], [-a[1][0] / det, a[0][0] / det]])
}

/// The map taking the reference's pixel offsets to photo k's: J_k J_ref⁻¹; `None` when either
/// view is grazing or the two scales differ by more than 2×.
pub(super) fn local_map(j_ref: [[f64; 2]; 2], j_k: [[f64; 2]; 2]) -> Option<[[f64; 2]; 2]> {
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

#[cfg(test)]
#[path = "anchors_tests.rs"]
mod tests;
