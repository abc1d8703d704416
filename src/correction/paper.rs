//! The paper's correction (Gamez Serna et al., `algorithms.md` §3.2): per point, its best three
//! photos; the best is the reference; an axis-aligned block around the point in the reference;
//! an exhaustive integer search of ±r pixels in each other photo, mean-subtracted MSE over
//! YCbCr, ties broken by the centre colour; the colour is the weighted mean of the matched
//! colours. No flat-block guard, no sub-pixel refinement, no smoothing: the method as published.

use rayon::prelude::*;

use super::matching::{BlockSpec, MatchScratch};
use super::{
    Correction, CorrectionInput, CorrectionParams, CorrectionTimings, PhotoField, ResolvedSizes, blend_shifted,
};

const IDENTITY: [[f64; 2]; 2] = [[1.0, 0.0], [0.0, 1.0]];

pub(crate) fn correct_paper(
    input: &CorrectionInput<'_>,
    params: &CorrectionParams,
    sizes: ResolvedSizes,
) -> Correction {
    let spec = BlockSpec { half_block: sizes.half_block, radius: sizes.search_px.round() as usize };
    let best = params.per_point();
    let n = input.points.len();
    let t0 = std::time::Instant::now();
    let results: Vec<([f32; 3], f32, u32)> = (0..n)
        .into_par_iter()
        .with_min_len(256)
        .map_init(
            || MatchScratch::new(spec),
            |scratch, i| {
                let obs = input.observations.of(i);
                let obs = &obs[..obs.len().min(best)];
                let mut offsets = [[0.0f64; 2]; 64];
                let mut matched = 0;
                if obs.len() >= 2 {
                    let reference = input.photos[obs[0].photo as usize].level(0).expect("level 0");
                    let centre = [obs[0].pixel[0] as f64, obs[0].pixel[1] as f64];
                    if scratch.load_reference(reference, centre).is_some() {
                        for (k, o) in obs.iter().enumerate().skip(1) {
                            let img = input.photos[o.photo as usize].level(0).expect("level 0");
                            if scratch.load_window(img, [o.pixel[0] as f64, o.pixel[1] as f64], IDENTITY) {
                                offsets[k] = scratch.search(false, true).offset;
                                matched += 1;
                            }
                        }
                    }
                }
                let (color, _) = blend_shifted(input, i, |k, _| if k < best { offsets[k] } else { [0.0; 2] });
                // The displacement is that of the matched photos (the reference never moves).
                let w: f32 = obs.iter().skip(1).map(|o| o.weight).sum();
                let d: f32 = obs
                    .iter()
                    .enumerate()
                    .skip(1)
                    .map(|(k, o)| o.weight * offsets[k][0].hypot(offsets[k][1]) as f32)
                    .sum();
                (color, if w > 0.0 { d / w } else { 0.0 }, matched)
            },
        )
        .collect();
    let fields = input.cameras.iter().map(|c| PhotoField::zero(c.width, c.height)).collect();
    let matches = results.iter().map(|r| r.2 as usize).sum();
    let (colors, displacement_px) = results.into_iter().map(|(c, d, _)| (c, d)).unzip();
    // Matching and re-blending are one per-point pass here.
    let timings = CorrectionTimings { matching: t0.elapsed().as_secs_f64(), ..Default::default() };
    Correction { colors, displacement_px, fields, matches, silhouette_samples: 0, sizes, timings, photos: Vec::new() }
}
