//! The kd-tree agrees with brute force, for nearest and k-nearest queries.

use photofuse::neighbors::{NeighborIndex, distance};
use photofuse::synthetic::Rng;

#[test]
fn nearest_matches_brute_force() {
    let mut rng = Rng::new(11);
    // Far from the origin, to exercise the tree's local f32 frame.
    let points: Vec<[f64; 3]> = (0..5000)
        .map(|_| [1e5 + rng.range(-10.0, 10.0), -3e4 + rng.range(-10.0, 10.0), rng.range(-1.0, 1.0)])
        .collect();
    let index = NeighborIndex::build(&points).unwrap();
    for _ in 0..500 {
        let q = [1e5 + rng.range(-12.0, 12.0), -3e4 + rng.range(-12.0, 12.0), rng.range(-2.0, 2.0)];
        let (_, d) = index.nearest(&q);
        let best = points.iter().map(|p| distance(p, &q)).fold(f64::INFINITY, f64::min);
        // The tree searches in f32; the distance returned is exact for the point it found.
        assert!(d - best <= 1e-5 * (1.0 + best), "tree {d} brute {best}");
        let knn = index.k_nearest(&q, 8);
        let mut all: Vec<f64> = points.iter().map(|p| distance(p, &q)).collect();
        all.sort_by(f64::total_cmp);
        for (k, (_, dk)) in knn.iter().enumerate() {
            assert!((dk - all[k]).abs() <= 1e-5 * (1.0 + all[k]), "k={k}: {dk} vs {}", all[k]);
        }
    }
}

#[test]
fn empty_input_is_an_error() {
    assert!(NeighborIndex::build(&[]).is_err());
}
