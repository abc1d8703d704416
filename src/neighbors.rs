//! Nearest-neighbour search: the only file that imports kiddo.
//!
//! The tree holds the points in `f32`, offset by their centroid so that georeferenced
//! coordinates keep their precision; distances returned are recomputed in `f64` from the
//! caller's points, and are plain (not squared).

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use std::num::NonZero;

use crate::error::{Error, Result};

/// A kd-tree over a borrowed point slice, built once and queried from many threads.
pub struct NeighborIndex<'a> {
    tree: ImmutableKdTree<f32, 3>,
    origin: [f64; 3],
    points: &'a [[f64; 3]],
}

impl<'a> NeighborIndex<'a> {
    /// Builds the tree. The points must be finite (validate them first) and fewer than 2^32.
    pub fn build(points: &'a [[f64; 3]]) -> Result<Self> {
        if points.is_empty() {
            return Err(Error::TooFewPoints { what: "kd-tree".into(), found: 0, required: 1 });
        }
        if points.len() > u32::MAX as usize {
            return Err(Error::invalid_param("points", format!("{} points exceed the 2^32 limit", points.len())));
        }
        let origin = crate::cloud::centroid_of(points).expect("non-empty");
        let local: Vec<[f32; 3]> = points.iter().map(|p| to_local(p, &origin)).collect();
        let tree = ImmutableKdTree::new_from_slice(&local)
            .map_err(|e| Error::invalid_param("points", format!("kd-tree construction failed: {e:?}")))?;
        Ok(NeighborIndex { tree, origin, points })
    }

    /// The indexed points.
    pub fn points(&self) -> &'a [[f64; 3]] {
        self.points
    }

    /// The nearest indexed point to `q`: its index and plain distance.
    #[inline]
    pub fn nearest(&self, q: &[f64; 3]) -> (usize, f64) {
        let local = to_local(q, &self.origin);
        let hit = self.tree.query(&local).nearest_one::<SquaredEuclidean<f32>>().execute();
        let i = hit.item as usize;
        (i, distance(q, &self.points[i]))
    }

    /// The `k` nearest indexed points to `q`, nearest first, as (index, plain distance), by the
    /// f64 distance: the f32 tree gives a few more candidates than asked, so that two points
    /// whose distances differ below f32 precision are still ordered right (the same neighbours
    /// whatever the tree's origin, as the tiled colouring's halos need).
    pub fn k_nearest(&self, q: &[f64; 3], k: usize) -> Vec<(usize, f64)> {
        let k = k.min(self.points.len());
        let Some(wanted) = NonZero::new((k + K_SLACK).min(self.points.len())) else { return Vec::new() };
        let local = to_local(q, &self.origin);
        let hits = self.tree.query(&local).nearest_n::<SquaredEuclidean<f32>>(wanted).execute();
        let mut out: Vec<(usize, f64)> =
            hits.iter().map(|h| (h.item as usize, distance(q, &self.points[h.item as usize]))).collect();
        out.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        out.truncate(k);
        out
    }
}

/// Candidates beyond the `k` asked for, re-ranked by their f64 distance.
const K_SLACK: usize = 4;

#[inline]
fn to_local(p: &[f64; 3], origin: &[f64; 3]) -> [f32; 3] {
    [(p[0] - origin[0]) as f32, (p[1] - origin[1]) as f32, (p[2] - origin[2]) as f32]
}

/// Euclidean distance.
#[inline]
pub fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
