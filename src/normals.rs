//! Surface normals from neighbourhoods (PCA of the k nearest points).

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use rayon::prelude::*;

use crate::neighbors::NeighborIndex;

/// Neighbours of a PCA normal when a scan has neither faces nor normals.
pub const NORMAL_NEIGHBOURS: usize = 16;

/// Unit normal at each query point: the least-variance axis of its `k` nearest indexed
/// points. The sign is arbitrary (plane distances do not need it). A neighbourhood with no
/// spread gives (0, 0, 0).
pub fn estimate_normals(index: &NeighborIndex<'_>, queries: &[[f64; 3]], k: usize) -> Vec<[f64; 3]> {
    let points = index.points();
    queries
        .par_iter()
        .with_min_len(256)
        .map(|q| {
            let hood: Vec<[f64; 3]> = index.k_nearest(q, k).iter().map(|&(i, _)| points[i]).collect();
            pca_normal(&hood)
        })
        .collect()
}

/// The least-variance axis of `hood` (the points in this order: the sums follow it); (0, 0, 0)
/// for fewer than 3 points or no spread.
pub fn pca_normal(hood: &[[f64; 3]]) -> [f64; 3] {
    if hood.len() < 3 {
        return [0.0; 3];
    }
    let mut mean = Vector3::zeros();
    for &p in hood {
        mean += Vector3::from(p);
    }
    mean /= hood.len() as f64;
    let mut cov = Matrix3::zeros();
    for &p in hood {
        let d = Vector3::from(p) - mean;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov);
    let (imin, _) =
        eig.eigenvalues.iter().enumerate().fold((0, f64::INFINITY), |b, (i, &v)| if v < b.1 { (i, v) } else { b });
    let n = eig.eigenvectors.column(imin);
    if eig.eigenvalues.max() <= 0.0 { [0.0; 3] } else { [n[0], n[1], n[2]] }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_normals_are_the_plane_normal() {
        let pts: Vec<[f64; 3]> = (0..400).map(|i| [(i % 20) as f64, (i / 20) as f64, 0.5 * (i % 20) as f64]).collect();
        let index = NeighborIndex::build(&pts).unwrap();
        let n = estimate_normals(&index, &pts[100..105], 10);
        let truth = Vector3::new(-0.5, 0.0, 1.0).normalize();
        for v in n {
            assert!((Vector3::from(v).dot(&truth).abs() - 1.0).abs() < 1e-9);
        }
    }
}
