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
    let anchors = pick_anchors(input, params, sizes);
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

/// The anchors: of the points seen by two or more photos, at most `params.max_anchors`, in
/// index order. More eligible points than that are placed by `params.anchor_placement`:
/// every ⌈m / max⌉-th ([`stride_anchors`], the default), [`texture_anchors`] or
/// [`moved_anchors`].
pub(super) fn pick_anchors(input: &CorrectionInput<'_>, params: &CorrectionParams, sizes: ResolvedSizes) -> Vec<u32> {
    let max = params.max_anchors.max(1);
    let eligible: Vec<u32> =
        (0..input.points.len()).filter(|&i| input.observations.of(i).len() >= 2).map(|i| i as u32).collect();
    use crate::correction::AnchorPlacement;
    if eligible.len() <= max {
        return stride_anchors(eligible, max);
    }
    match params.anchor_placement {
        AnchorPlacement::Stride => stride_anchors(eligible, max),
        AnchorPlacement::Texture => texture_anchors(input, eligible, max, sizes),
        AnchorPlacement::Moved => moved_anchors(input, eligible, max, sizes),
    }
}

/// `take` of `items`, evenly spaced (the j-th at ⌊j m / take⌋).
fn stride_exact(items: Vec<u32>, take: usize) -> Vec<u32> {
    let m = items.len();
    (0..take.min(m)).map(|j| items[j * m / take.max(1)]).collect()
}

/// Every ⌈m / max⌉-th of the m `eligible` points.
fn stride_anchors(eligible: Vec<u32>, max: usize) -> Vec<u32> {
    let stride = eligible.len().div_ceil(max.max(1)).max(1);
    eligible.into_iter().step_by(stride).collect()
}

/// A candidate's texture score below this fraction of the 90th percentile of the scores counts
/// as flat: a block there is placed only when the textured ones do not fill the budget.
const TEXTURED_FRACTION: f64 = 0.1;

/// Below this, a texture score counts as flat: [`TEXTURED_FRACTION`] of the positive scores'
/// 90th percentile; `None` when no score is positive.
fn textured_threshold(scores: &[f64]) -> Option<f64> {
    let mut positive: Vec<f64> = scores.iter().copied().filter(|&s| s > 0.0).collect();
    if positive.is_empty() {
        return None;
    }
    positive.sort_unstable_by(f64::total_cmp);
    Some(TEXTURED_FRACTION * positive[((positive.len() - 1) as f64 * 0.9).round() as usize])
}

/// How far [`moved_anchors`] moves a flat anchor, in block-sized cells of its reference photo
/// (each cell one full-resolution block wide: about 8 % of the photo's diagonal).
const MOVE_CELLS: i64 = 8;

/// The uniform stride ([`stride_anchors`]), each anchor whose block is flat in the blend moved
/// to the nearest place of its reference photo where the blend's colours vary.
///
/// The scores and the threshold are [`texture_anchors`']: the smaller eigenvalue of the blend's
/// luma structure tensor over the coarse and the fine block, flat below [`TEXTURED_FRACTION`] of
/// the scores' 90th percentile. The eligible points at or above it are binned by their reference
/// photo's pixel into cells one full-resolution block wide. The stride's textured anchors stay
/// where they are; then, in index order, each flat one goes to the best point that no anchor
/// holds of the nearest cell (by the distance from its own pixel to that point's) of the same
/// reference photo, within [`MOVE_CELLS`] cells; with none in reach it stays. So the decision
/// is per stride anchor and from the blend alone: on a scan textured where the stride lands
/// nothing moves, every photo references as many anchors as on the stride, and the anchors of
/// a flat region move to its edges and corners, where the photos can be matched.
fn moved_anchors(input: &CorrectionInput<'_>, eligible: Vec<u32>, max: usize, sizes: ResolvedSizes) -> Vec<u32> {
    let stride = eligible.len().div_ceil(max.max(1)).max(1);
    let Some(scores) = texture_scores(input, &eligible, sizes) else { return stride_anchors(eligible, max) };
    let Some(threshold) = textured_threshold(&scores) else { return stride_anchors(eligible, max) };
    let textured = |j: usize| scores[j] >= threshold && scores[j] > 0.0;
    let size = (2 * sizes.half_block + 1) as f64;
    let reference = |j: usize| input.observations.of(eligible[j] as usize)[0];
    let cell_of = |j: usize| {
        let r = reference(j);
        (r.photo, (r.pixel[0] as f64 / size).floor() as i64, (r.pixel[1] as f64 / size).floor() as i64)
    };
    // Each textured cell's points, best first (ties: the lower index).
    let mut cells: std::collections::HashMap<(u16, i64, i64), Vec<usize>> = std::collections::HashMap::new();
    for j in (0..eligible.len()).filter(|&j| textured(j)) {
        cells.entry(cell_of(j)).or_default().push(j);
    }
    for points in cells.values_mut() {
        points.sort_unstable_by(|a, b| scores[*b].total_cmp(&scores[*a]).then(a.cmp(b)));
    }
    let picks: Vec<usize> = (0..eligible.len()).step_by(stride).collect();
    let mut used: std::collections::HashSet<usize> = picks.iter().copied().filter(|&j| textured(j)).collect();
    // A cell's best point no anchor holds.
    let next =
        |points: &[usize], used: &std::collections::HashSet<usize>| points.iter().copied().find(|j| !used.contains(j));
    let mut chosen: Vec<u32> = Vec::with_capacity(picks.len());
    for &j in &picks {
        if textured(j) {
            chosen.push(eligible[j]);
            continue;
        }
        let (photo, cx, cy) = cell_of(j);
        let at = reference(j).pixel;
        // Ring by ring (Chebyshev radius r in cells), the nearest cell's best free point; the
        // search stops once no point of a further ring can be nearer.
        let mut found: Option<(f64, usize)> = None;
        for r in 0..=MOVE_CELLS {
            if found.is_some_and(|(d, _)| d <= ((r - 1) as f64 * size).powi(2)) {
                break;
            }
            for dy in -r..=r {
                for dx in -r..=r {
                    if dx.abs().max(dy.abs()) != r {
                        continue;
                    }
                    let Some(b) = cells.get(&(photo, cx + dx, cy + dy)).and_then(|p| next(p, &used)) else { continue };
                    let p = reference(b).pixel;
                    let d = ((p[0] - at[0]) as f64).powi(2) + ((p[1] - at[1]) as f64).powi(2);
                    if found.is_none_or(|(fd, fb)| d < fd || (d == fd && b < fb)) {
                        found = Some((d, b));
                    }
                }
            }
        }
        match found {
            Some((_, b)) => {
                used.insert(b);
                chosen.push(eligible[b]);
            }
            None => chosen.push(eligible[j]),
        }
    }
    chosen.sort_unstable();
    chosen.dedup();
    chosen
}

/// Anchors where the blend's colours vary in two directions, spread over the surface.
///
/// Each candidate's score is the smaller eigenvalue of the structure tensor of the blend's
/// luma, as its reference photo sees it, over the blocks the coarse and the fine passes compare
/// (the lesser of the two): the blend's
/// colours are averaged into a grid of that level's pixels per photo (from every observation),
/// differentiated where the neighbours are covered, and the tensor is the mean of g gᵀ over the
/// block. An edge in one direction scores near zero (a block there slides along it), as does a
/// flat region. The candidates are binned by their reference photo's pixel into cells one
/// full-resolution block wide; those scoring at least [`TEXTURED_FRACTION`] of the scores' 90th
/// percentile come first, every cell's best before any cell's second (a round that does not fit
/// whole is taken on a stride over its cells: on a scan textured everywhere the anchors are
/// spread as on the uniform stride, each on its cell's best point), then the rest by stride
/// until `max` are placed. No threshold depends on
/// one scene: the score follows the blend's own contrast, the cells the block size.
fn texture_anchors(input: &CorrectionInput<'_>, eligible: Vec<u32>, max: usize, sizes: ResolvedSizes) -> Vec<u32> {
    let scores = texture_scores(input, &eligible, sizes);
    let Some(scores) = scores else { return stride_anchors(eligible, max) };
    let Some(threshold) = textured_threshold(&scores) else { return stride_anchors(eligible, max) };
    // Cells one full-resolution block wide, per reference photo.
    let cell = (2 * sizes.half_block + 1) as f64;
    let mut textured: Vec<(u64, usize)> = Vec::new();
    let mut flat: Vec<u32> = Vec::new();
    for (j, (&i, &s)) in eligible.iter().zip(&scores).enumerate() {
        if s >= threshold && s > 0.0 {
            let r = input.observations.of(i as usize)[0];
            let (cx, cy) = ((r.pixel[0] as f64 / cell).floor().max(0.0), (r.pixel[1] as f64 / cell).floor().max(0.0));
            let key = ((r.photo as u64) << 40) | ((cy as u64 & 0xf_ffff) << 20) | (cx as u64 & 0xf_ffff);
            textured.push((key, j));
        } else {
            flat.push(i);
        }
    }
    // Rank within each cell by score (ties: the lower index); then round by round, every
    // cell's best before any cell's second, each round in cell order (photo, row, column).
    let by_score = |a: &usize, b: &usize| scores[*b].total_cmp(&scores[*a]).then(a.cmp(b));
    textured.sort_unstable_by(|a, b| a.0.cmp(&b.0).then_with(|| by_score(&a.1, &b.1)));
    let mut ranked: Vec<(usize, u64, usize)> = Vec::with_capacity(textured.len());
    let mut rank = 0;
    for (n, &(key, j)) in textured.iter().enumerate() {
        rank = if n > 0 && textured[n - 1].0 == key { rank + 1 } else { 0 };
        ranked.push((rank, key, j));
    }
    ranked.sort_unstable();
    let mut chosen: Vec<u32> = Vec::with_capacity(max);
    for round in ranked.chunk_by(|a, b| a.0 == b.0) {
        let left = max - chosen.len();
        if left == 0 {
            break;
        }
        // The round that does not fit whole is taken on a stride over its cells, so that the
        // anchors stay spread over every photo and not on its most contrasted part.
        let picked: Vec<u32> = round.iter().map(|&(_, _, j)| eligible[j]).collect();
        chosen.extend(if picked.len() <= left { picked } else { stride_exact(picked, left) });
    }
    if chosen.len() < max {
        let left = max - chosen.len();
        chosen.extend(stride_exact(flat, left));
    }
    chosen.sort_unstable();
    chosen
}

/// Per eligible point, the smaller eigenvalue of the blend's luma structure tensor (luma per
/// coarse pixel, squared) around its reference observation, the lesser of the coarse pass's
/// block and the full-resolution block's; 0 where fewer than a quarter of a block's gradients
/// are covered. `None` without the blend.
fn texture_scores(input: &CorrectionInput<'_>, eligible: &[u32], sizes: ResolvedSizes) -> Option<Vec<f64>> {
    let n = input.points.len();
    if input.blended.len() != n || input.cameras.is_empty() {
        return None;
    }
    let cell = (1u32 << sizes.top_level) as f64;
    let dims: Vec<(usize, usize)> = input
        .cameras
        .iter()
        .map(|c| ((c.width as f64 / cell).ceil() as usize, (c.height as f64 / cell).ceil() as usize))
        .collect();
    // The blend's mean luma per coarse pixel of every photo, from every observation (in point
    // order: the sums do not depend on the threads).
    let mut sums: Vec<Vec<(f32, u32)>> = dims.iter().map(|&(w, h)| vec![(0.0, 0); w * h]).collect();
    for i in 0..n {
        let c = input.blended[i];
        let luma = 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2];
        if !luma.is_finite() {
            continue;
        }
        for o in input.observations.of(i) {
            let k = o.photo as usize;
            let Some(&(w, h)) = dims.get(k) else { continue };
            let (x, y) = ((o.pixel[0] as f64 / cell).floor(), (o.pixel[1] as f64 / cell).floor());
            if x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h {
                let s = &mut sums[k][y as usize * w + x as usize];
                s.0 += luma;
                s.1 += 1;
            }
        }
    }
    // Per photo, summed-area tables of gx², gy², gx gy and the count of covered gradients.
    let tables: Vec<Vec<[f64; 4]>> = sums
        .into_par_iter()
        .zip(&dims)
        .map(|(grid, &(w, h))| {
            let at = |x: usize, y: usize| {
                let (s, c) = grid[y * w + x];
                (c > 0).then(|| s as f64 / c as f64)
            };
            let mut t = vec![[0.0f64; 4]; (w + 1) * (h + 1)];
            for y in 0..h {
                let mut row = [0.0f64; 4];
                for x in 0..w {
                    let g = (x > 0 && y > 0 && x + 1 < w && y + 1 < h)
                        .then(|| {
                            let gx = (at(x + 1, y)? - at(x - 1, y)?) / 2.0;
                            let gy = (at(x, y + 1)? - at(x, y - 1)?) / 2.0;
                            Some([gx * gx, gy * gy, gx * gy, 1.0])
                        })
                        .flatten()
                        .unwrap_or([0.0; 4]);
                    for (r, v) in row.iter_mut().zip(g) {
                        *r += v;
                    }
                    let (above, here) = ((y * (w + 1) + x + 1), ((y + 1) * (w + 1) + x + 1));
                    t[here] = std::array::from_fn(|q| t[above][q] + row[q]);
                }
            }
            t
        })
        .collect();
    // The coarse pass's block (half_block coarse pixels each side) and the full-resolution
    // block, as near as the coarse grid tells it (at least one coarse pixel each side).
    let coarse_half = sizes.half_block as i64;
    let fine_half = ((sizes.half_block as f64 / cell).round() as i64).max(1);
    let scores = eligible
        .par_iter()
        .with_min_len(1024)
        .map(|&i| {
            let r = input.observations.of(i as usize)[0];
            let k = r.photo as usize;
            let (Some(&(w, h)), Some(t)) = (dims.get(k), tables.get(k)) else { return 0.0 };
            let (cx, cy) = ((r.pixel[0] as f64 / cell).floor() as i64, (r.pixel[1] as f64 / cell).floor() as i64);
            let smallest = |half: i64| {
                let side = (2 * half + 1) as f64;
                let (x0, x1) = ((cx - half).clamp(0, w as i64) as usize, (cx + half + 1).clamp(0, w as i64) as usize);
                let (y0, y1) = ((cy - half).clamp(0, h as i64) as usize, (cy + half + 1).clamp(0, h as i64) as usize);
                if x0 >= x1 || y0 >= y1 {
                    return 0.0;
                }
                let s: [f64; 4] = std::array::from_fn(|q| {
                    t[y1 * (w + 1) + x1][q] - t[y0 * (w + 1) + x1][q] - t[y1 * (w + 1) + x0][q]
                        + t[y0 * (w + 1) + x0][q]
                });
                if s[3] < 0.25 * side * side {
                    return 0.0;
                }
                let (a, c, b) = (s[0] / s[3], s[1] / s[3], s[2] / s[3]);
                (0.5 * (a + c) - (0.25 * (a - c) * (a - c) + b * b).sqrt()).max(0.0)
            };
            // Both passes must find something to match.
            smallest(coarse_half).min(smallest(fine_half))
        })
        .collect();
    Some(scores)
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
