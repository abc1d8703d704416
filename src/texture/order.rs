//! The order the charts' texels go to the colour function in: charts that face the same photos
//! together, so that a batch of consecutive charts is one side of the model and each photo is
//! needed by a run of neighbouring batches (a photo facing none of a batch's texels is not
//! loaded for it). Only the order of the colour calls changes: a texel's colour is its own.

use super::charts::{dot, norm, scale};
use super::layout::LaidChart;
use crate::camera::Camera;

/// Chart indices into `laid` in colouring order: grouped by the camera that faces each chart
/// best (its axis against the direction to the camera, among the cameras whose image holds the
/// chart's centroid, else among all), the cameras taken along a chain that goes each time to
/// the nearest viewing direction not yet taken (from the model's centre), starting at camera 0.
/// Ties and charts of one camera keep the layout's order; without cameras, the layout's order.
pub fn colouring_order(
    laid: &[LaidChart],
    positions: &[[f64; 3]],
    faces: &[[u32; 3]],
    cameras: &[Camera],
) -> Vec<usize> {
    let mut order: Vec<usize> = (0..laid.len()).collect();
    if cameras.len() < 2 || laid.is_empty() {
        return order;
    }
    let Some(bounds) = crate::cloud::bounds_of(positions) else { return order };
    let centre = [0, 1, 2].map(|d| 0.5 * (bounds.min[d] + bounds.max[d]));
    let direction = |from: [f64; 3], to: [f64; 3]| {
        let d = [to[0] - from[0], to[1] - from[1], to[2] - from[2]];
        let n = norm(d);
        if n > 0.0 { scale(d, 1.0 / n) } else { [0.0; 3] }
    };
    let centres: Vec<[f64; 3]> = cameras.iter().map(Camera::centre).collect();
    let views: Vec<[f64; 3]> = centres.iter().map(|&c| direction(centre, c)).collect();
    let mut rank = vec![usize::MAX; cameras.len()];
    let mut current = 0;
    for r in 0..cameras.len() {
        rank[current] = r;
        let next = (0..cameras.len())
            .filter(|&k| rank[k] == usize::MAX)
            .max_by(|&a, &b| dot(views[current], views[a]).total_cmp(&dot(views[current], views[b])).then(b.cmp(&a)));
        match next {
            Some(k) => current = k,
            None => break,
        }
    }
    let best: Vec<usize> = laid
        .iter()
        .map(|l| {
            let mut c = [0.0; 3];
            let mut n = 0.0f64;
            for &f in &l.chart.faces {
                for &v in &faces[f as usize] {
                    let p = positions[v as usize];
                    for d in 0..3 {
                        c[d] += p[d];
                    }
                    n += 1.0;
                }
            }
            let c = scale(c, 1.0 / n.max(1.0));
            let in_image = |k: usize| {
                let cam = &cameras[k];
                cam.project(c)
                    .is_some_and(|[u, v]| u >= 0.0 && v >= 0.0 && u < cam.width as f64 && v < cam.height as f64)
            };
            let facing = |k: usize| dot(l.chart.axis, direction(c, centres[k]));
            let pick = |ks: &mut dyn Iterator<Item = usize>| {
                ks.max_by(|&a, &b| facing(a).total_cmp(&facing(b)).then(b.cmp(&a)))
            };
            pick(&mut (0..cameras.len()).filter(|&k| in_image(k)))
                .or_else(|| pick(&mut (0..cameras.len())))
                .unwrap_or(0)
        })
        .collect();
    order.sort_by_key(|&c| rank[best[c]]);
    order
}
