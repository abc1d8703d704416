//! Matching passes: every anchor's reference block searched in its other photos at one
//! pyramid level around the current fields; what each search gave, counted per photo, and the
//! coarse pass that widens a saturating photo's search once.

use rayon::prelude::*;

use super::super::matching::{BlockSpec, MatchScratch};
use super::super::photo_field::{FieldEquation, PhotoField};
use super::super::silhouette::{Silhouette, SilhouetteSample};
use super::super::{CorrectionInput, ResolvedSizes};
use super::*;

/// A match is kept only when its cost is below this fraction of the runner-up minimum's.
pub(super) const DISTINCT_RATIO: f32 = 0.5;

/// A kept match: photo `photo` sees the reference's block around `ref_pixel` (both as the
/// cameras project the anchor) at `pixel` + `target`, relative to the reference's own field
/// mapped by `map` (the reference's pixel offsets into the photo's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct MatchRecord {
    pub(super) photo: u32,
    pub(super) reference: u32,
    pub(super) pixel: [f64; 2],
    pub(super) ref_pixel: [f64; 2],
    pub(super) map: [[f64; 2]; 2],
    pub(super) target: [f64; 2],
    pub(super) weight: f32,
    pub(super) ref_weight: f32,
}

impl MatchRecord {
    /// The fit's two rows: e_photo(pixel) − map e_ref(ref_pixel) = target.
    pub(super) fn equations(&self, zero: &[PhotoField]) -> [FieldEquation; 2] {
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
    pub(super) fn left(&self, shift: &dyn Fn(usize, [f64; 2]) -> [f64; 2]) -> [f64; 2] {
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
pub(super) struct AnchorMatches {
    pub(super) others: usize,
    pub(super) slots: Vec<Option<MatchRecord>>,
    pub(super) attempted: Vec<usize>,
    pub(super) saturated: Vec<usize>,
    pub(super) per_photo: Vec<usize>,
}

impl AnchorMatches {
    pub(super) fn anchors(&self) -> std::slice::Chunks<'_, Option<MatchRecord>> {
        self.slots.chunks(self.others.max(1))
    }

    pub(super) fn equations(&self, held_out: &[bool], want_held: bool, zero: &[PhotoField]) -> Vec<FieldEquation> {
        self.anchors()
            .zip(held_out)
            .filter(|(_, h)| **h == want_held)
            .flat_map(|(c, _)| c.iter().flatten().flat_map(|m| m.equations(zero)))
            .collect()
    }

    /// The equations of the anchors the fit uses, in anchor order.
    pub(super) fn fit_equations(&self, held_out: &[bool], zero: &[PhotoField]) -> Vec<FieldEquation> {
        self.equations(held_out, false, zero)
    }

    /// The equations of the held-out anchors.
    pub(super) fn held_out_equations(&self, held_out: &[bool], zero: &[PhotoField]) -> Vec<FieldEquation> {
        self.equations(held_out, true, zero)
    }

    pub(super) fn kept(&self) -> usize {
        self.slots.iter().filter(|s| s.is_some()).count()
    }
}

/// What one anchor's search in one other photo gave.
#[derive(Clone, Copy)]
pub(super) enum Outcome {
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
pub(super) fn match_outcomes(
    input: &CorrectionInput<'_>,
    anchors: &[u32],
    shift: &(dyn Fn(usize, [f64; 2]) -> [f64; 2] + Sync),
    level: usize,
    spec: BlockSpec,
    flat_std: f32,
    limits: &[f64],
    only: Option<&[bool]>,
) -> Vec<(u16, Outcome)> {
    match_outcomes_across(input, anchors, shift, level, spec, flat_std, limits, only, None)
}

/// [`match_outcomes`], leaving out the pairs of the anchors marked in `across` (one flag per
/// anchor) whose block reaches across the outline (or a depth jump) in either photo
/// ([`clear_of_edges`]): such a block compares where the occluding contour lies, a different
/// curve of the surface in each view.
#[allow(clippy::too_many_arguments)]
pub(super) fn match_outcomes_across(
    input: &CorrectionInput<'_>,
    anchors: &[u32],
    shift: &(dyn Fn(usize, [f64; 2]) -> [f64; 2] + Sync),
    level: usize,
    spec: BlockSpec,
    flat_std: f32,
    limits: &[f64],
    only: Option<&[bool]>,
    across: Option<&ContourCells>,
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
            // A block across the outline or a depth jump compares where the occluding contour
            // lies, a different curve on the surface in each view, not the texture the two
            // photos share: left out for the anchors `across` marks.
            let half = (spec.half_block as f64 + 0.5) * scale;
            // Blocks across the contour are compared on their pixels surely on the scan only.
            let contours = across.filter(|c| c.level == level);
            let across_contour = |o: &crate::correction::Observation, map: [[f64; 2]; 2]| {
                contours.is_some_and(|c| c.near(o.photo as usize, o.pixel)) && !clear_of_edges(*o, half, map)
            };
            let ref_across = across_contour(&r, [[1.0, 0.0], [0.0, 1.0]]);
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
                let m = match contours {
                    Some(c) if ref_across || across_contour(o, a) => {
                        let mask = c.block_mask(spec, rp, u_r, k, u_k, a);
                        let Some(m) = scratch.search_masked(&mask, true, flat_std) else { continue };
                        m
                    }
                    _ => scratch.search(true, false),
                };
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

/// Per photo, the coarse pixels (of the top level) near its occluding contour: within
/// [`CONTOUR_REACH`] blocks of one of its silhouette samples (the outline pixels that are
/// contours, not the open scan's border). A block there that reaches across the outline compares
/// where the contour lies, which is a different curve of the surface in each view.
#[derive(Debug, Clone)]
pub(super) struct ContourCells {
    level: usize,
    cell: f64,
    dims: Vec<(usize, usize)>,
    near: Vec<Vec<bool>>,
    /// Per photo, the coarse pixels surely on the scan: every coarse pixel within `erode` of
    /// them holds an observation.
    inside: Vec<Vec<bool>>,
}

/// How far from a silhouette sample (in coarse blocks) a depth edge counts as the contour.
pub(super) const CONTOUR_REACH: f64 = 2.0;

impl ContourCells {
    /// From each photo's silhouette samples (`silhouettes`, one per photo or none), for blocks of
    /// `half_block` pixels at pyramid level `level`, in photos of the `cameras`' sizes. `None`
    /// where no photo has a sample.
    pub(super) fn new(input: &CorrectionInput<'_>, level: usize, half_block: usize, search_px: f64) -> Option<Self> {
        let (cameras, silhouettes) = (input.cameras, input.silhouettes);
        if silhouettes.iter().all(|s| s.samples.is_empty()) {
            return None;
        }
        let cell = (1u32 << level) as f64;
        let dims: Vec<(usize, usize)> = cameras
            .iter()
            .map(|c| ((c.width as f64 / cell).ceil() as usize, (c.height as f64 / cell).ceil() as usize))
            .collect();
        let r = (CONTOUR_REACH * (half_block as f64 + 0.5)).ceil() as i64;
        let near = dims
            .iter()
            .enumerate()
            .map(|(k, &(w, h))| {
                let mut grid = vec![false; w * h];
                for smp in silhouettes.get(k).map_or(&[][..], |s| &s.samples[..]) {
                    let (cx, cy) =
                        ((smp.pixel[0] as f64 / cell).floor() as i64, (smp.pixel[1] as f64 / cell).floor() as i64);
                    for y in (cy - r).max(0)..=(cy + r).min(h as i64 - 1) {
                        for x in (cx - r).max(0)..=(cx + r).min(w as i64 - 1) {
                            grid[y as usize * w + x as usize] = true;
                        }
                    }
                }
                grid
            })
            .collect();
        // Covered coarse pixels (from every observation), then eroded by the search limit and
        // one pixel more: the cameras may put the scan that far from where the photo shows it.
        let mut covered: Vec<Vec<bool>> = dims.iter().map(|&(w, h)| vec![false; w * h]).collect();
        for i in 0..input.points.len() {
            for o in input.observations.of(i) {
                let k = o.photo as usize;
                let Some(&(w, h)) = dims.get(k) else { continue };
                let (x, y) = ((o.pixel[0] as f64 / cell).floor(), (o.pixel[1] as f64 / cell).floor());
                if x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h {
                    covered[k][y as usize * w + x as usize] = true;
                }
            }
        }
        let erode = 1 + (search_px / cell).ceil() as usize;
        let inside = covered
            .iter()
            .zip(&dims)
            .map(|(cov, &(w, h))| {
                let mut t = vec![0u32; (w + 1) * (h + 1)];
                for y in 0..h {
                    let mut row = 0u32;
                    for x in 0..w {
                        row += cov[y * w + x] as u32;
                        t[(y + 1) * (w + 1) + x + 1] = t[y * (w + 1) + x + 1] + row;
                    }
                }
                (0..w * h)
                    .map(|q| {
                        let (x, y) = (q % w, q / w);
                        if x < erode || y < erode || x + erode >= w || y + erode >= h {
                            return false;
                        }
                        let (x0, x1, y0, y1) = (x - erode, x + erode + 1, y - erode, y + erode + 1);
                        let n =
                            t[y1 * (w + 1) + x1] + t[y0 * (w + 1) + x0] - t[y0 * (w + 1) + x1] - t[y1 * (w + 1) + x0];
                        n as usize == (2 * erode + 1) * (2 * erode + 1)
                    })
                    .collect()
            })
            .collect();
        Some(ContourCells { level, cell, dims, near, inside })
    }

    /// Whether photo `k`'s point at `pixel` (level-0 pixels) lies surely on the scan.
    fn inside(&self, k: usize, pixel: [f64; 2]) -> bool {
        let Some(&(w, h)) = self.dims.get(k) else { return false };
        let (x, y) = ((pixel[0] / self.cell).floor(), (pixel[1] / self.cell).floor());
        x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h && self.inside[k][y as usize * w + x as usize]
    }

    /// The reference block's pixels (row order, `spec` at this level) that lie surely on the
    /// scan in the reference photo `rp` around `u_r` and, through `map`, in photo `k` around
    /// `u_k` (level-0 pixels, as the cameras project the anchor).
    fn block_mask(
        &self,
        spec: BlockSpec,
        rp: usize,
        u_r: [f64; 2],
        k: usize,
        u_k: [f64; 2],
        map: [[f64; 2]; 2],
    ) -> Vec<bool> {
        let h = spec.half_block as isize;
        let mut mask = Vec::with_capacity((2 * spec.half_block + 1).pow(2));
        for j in -h..=h {
            for i in -h..=h {
                let (x, y) = (i as f64 * self.cell, j as f64 * self.cell);
                let on_ref = self.inside(rp, [u_r[0] + x, u_r[1] + y]);
                let p = [u_k[0] + map[0][0] * x + map[0][1] * y, u_k[1] + map[1][0] * x + map[1][1] * y];
                mask.push(on_ref && self.inside(k, p));
            }
        }
        mask
    }

    /// Whether photo `k`'s pixel lies near its contour.
    pub(super) fn near(&self, k: usize, pixel: [f32; 2]) -> bool {
        let Some(&(w, h)) = self.dims.get(k) else { return false };
        let (x, y) = ((pixel[0] as f64 / self.cell).floor(), (pixel[1] as f64 / self.cell).floor());
        x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h && self.near[k][y as usize * w + x as usize]
    }
}

/// Whether the block of half-width `half` (level-0 pixels, in the reference's frame) mapped by
/// `map` into the photo of `o` lies on the scan's surface there: the farthest point of the
/// mapped square no farther from `o`'s pixel than its nearest depth edge (the outline, or a
/// jump in depth).
pub(super) fn clear_of_edges(o: crate::correction::Observation, half: f64, map: [[f64; 2]; 2]) -> bool {
    let reach = half * (map[0][0].abs() + map[0][1].abs()).hypot(map[1][0].abs() + map[1][1].abs());
    o.edge_px == crate::correction::Observation::FAR || o.edge_px as f64 >= reach
}

impl AnchorMatches {
    /// The pass's slots and per-photo counts from its outcomes (in anchor order).
    pub(super) fn from_outcomes(others: usize, n_photos: usize, outcomes: Vec<(u16, Outcome)>) -> Self {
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
pub(super) fn match_anchors(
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
/// of photos whose searches saturated ([`saturates`]) or whose outline lies beyond the limit
/// (`silhouettes`, one per photo or none: [`outline_beyond`]): (the merged pass, each photo's
/// limit).
#[allow(clippy::too_many_arguments)]
pub(super) fn coarse_pass(
    input: &CorrectionInput<'_>,
    anchors: &[u32],
    shift: &(dyn Fn(usize, [f64; 2]) -> [f64; 2] + Sync),
    sizes: ResolvedSizes,
    spec: BlockSpec,
    flat_std: f32,
    silhouettes: &[Silhouette],
    limits: &mut [f64],
    across: Option<&ContourCells>,
) -> AnchorMatches {
    let level = sizes.top_level;
    let others = input.observations.per_point().saturating_sub(1).max(1);
    let n_photos = input.photos.len();
    let mut outcomes = match_outcomes_across(input, anchors, shift, level, spec, flat_std, limits, None, across);
    let first = AnchorMatches::from_outcomes(others, n_photos, outcomes.clone());
    let widen: Vec<bool> = (0..n_photos)
        .map(|k| {
            saturates(first.attempted[k], first.saturated[k])
                || silhouettes.get(k).is_some_and(|s| outline_beyond(&s.samples, limits[k]))
        })
        .collect();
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
    let again = match_outcomes_across(input, anchors, shift, level, wide, flat_std, limits, Some(&widen), across);
    for (slot, new) in outcomes.iter_mut().zip(again) {
        if !matches!(new.1, Outcome::Unasked) {
            *slot = new;
        }
    }
    AnchorMatches::from_outcomes(others, n_photos, outcomes)
}

/// A photo's outline lies beyond its search limit `limit_px`: at least 20 silhouette samples
/// and more than a fifth of them farther than that from the mask's edge (an offset is the
/// displacement's component along the outline's normal: it never exceeds the displacement).
pub(super) fn outline_beyond(samples: &[SilhouetteSample], limit_px: f64) -> bool {
    samples.len() >= 20 && samples.iter().filter(|s| s.offset.abs() as f64 > limit_px).count() * 5 > samples.len()
}

/// A photo's searches saturate: at least 20 made and more than a fifth of them confident at the
/// limit ([`PhotoCorrection::is_saturated`]).
pub(super) fn saturates(attempted: usize, saturated: usize) -> bool {
    attempted >= 20 && saturated * 5 > attempted
}

#[cfg(test)]
#[path = "passes_tests.rs"]
mod tests;
