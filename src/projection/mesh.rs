//! Mesh helpers for projection: area-weighted vertex normals and face checks.

use nalgebra::Vector3;

use crate::error::{Error, Result};

/// Unit vertex normals: the sum of the incident faces' cross products (area-weighted), oriented
/// by the faces' winding (counter-clockwise seen from outside gives outward normals). A vertex
/// in no face, or whose faces cancel, gets (0, 0, 0).
pub fn vertex_normals(points: &[[f64; 3]], faces: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut acc = vec![Vector3::<f64>::zeros(); points.len()];
    for f in faces {
        let [a, b, c] = f.map(|i| Vector3::from(points[i as usize]));
        let n = (b - a).cross(&(c - a));
        for &i in f {
            acc[i as usize] += n;
        }
    }
    acc.iter()
        .map(|n| {
            let l = n.norm();
            if l > 0.0 { [(n.x / l) as f32, (n.y / l) as f32, (n.z / l) as f32] } else { [0.0; 3] }
        })
        .collect()
}

/// Checks that every face index is below `n_points`; the error names the face.
pub fn check_faces(faces: &[[u32; 3]], n_points: usize) -> Result<()> {
    for (i, f) in faces.iter().enumerate() {
        if f.iter().any(|&v| v as usize >= n_points) {
            return Err(Error::invalid_param(
                "faces",
                format!("face {i} ({}, {}, {}) indexes past the {n_points} points", f[0], f[1], f[2]),
            ));
        }
    }
    Ok(())
}

/// A copy of a mesh with its vertices in Morton (Z-curve) order of their positions and its faces
/// sorted by their first vertex, for rasterisation: faces that follow each other are near each
/// other on the surface, so the projected vertices they read and the depth-buffer pixels they
/// write stay in cache whatever the order of the file (a shuffled 3.9M-face mesh rasterises
/// several times slower than a coherent one). Each face keeps its vertex order (winding and
/// arithmetic unchanged), so a depth buffer of the copy equals that of the original.
#[derive(Debug, Clone)]
pub struct SpatialMesh {
    pub points: Vec<[f64; 3]>,
    pub faces: Vec<[u32; 3]>,
}

impl SpatialMesh {
    /// Whether `faces` are out of spatial order: over up to 4096 evenly spread pairs of
    /// consecutive faces, the median distance between their first vertices exceeds 8 times the
    /// median edge length (consecutive faces of a coherent mesh share vertices or neighbours).
    /// Reordering a coherent mesh gains nothing and costs a copy.
    pub fn is_worthwhile(points: &[[f64; 3]], faces: &[[u32; 3]]) -> bool {
        if faces.len() < 2 {
            return false;
        }
        let dist = |a: u32, b: u32| {
            let (p, q) = (points[a as usize], points[b as usize]);
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        };
        let pairs = (faces.len() - 1).min(4096);
        let stride = (faces.len() - 1) / pairs;
        let (mut steps, mut edges): (Vec<f64>, Vec<f64>) = (0..pairs)
            .map(|k| {
                let (f, g) = (faces[k * stride], faces[k * stride + 1]);
                (dist(f[0], g[0]), dist(f[0], f[1]))
            })
            .unzip();
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        median(&mut steps) > 8.0 * median(&mut edges)
    }

    /// Reorders `points` and `faces` (face indices must be valid; ties keep the input order, so
    /// the result is deterministic).
    pub fn new(points: &[[f64; 3]], faces: &[[u32; 3]]) -> SpatialMesh {
        use rayon::prelude::*;
        let Some(bounds) = crate::cloud::bounds_of(points) else {
            return SpatialMesh { points: Vec::new(), faces: faces.to_vec() };
        };
        let extent = (0..3).map(|k| bounds.max[k] - bounds.min[k]).fold(0.0f64, f64::max);
        let scale = if extent > 0.0 { ((1u64 << 21) - 1) as f64 / extent } else { 0.0 };
        let mut keyed: Vec<(u64, u32)> = points
            .par_iter()
            .enumerate()
            .map(|(i, p)| {
                let q = |k: usize| {
                    let v = ((p[k] - bounds.min[k]) * scale).clamp(0.0, ((1u64 << 21) - 1) as f64);
                    spread_bits(v as u64)
                };
                (q(0) | (q(1) << 1) | (q(2) << 2), i as u32)
            })
            .collect();
        keyed.par_sort_unstable();
        let mut new_index = vec![0u32; points.len()];
        for (k, &(_, old)) in keyed.iter().enumerate() {
            new_index[old as usize] = k as u32;
        }
        let sorted_points = keyed.iter().map(|&(_, old)| points[old as usize]).collect();
        let mut sorted_faces: Vec<[u32; 3]> = faces.par_iter().map(|f| f.map(|v| new_index[v as usize])).collect();
        // Stable, so faces that share a first vertex keep their order.
        sorted_faces.par_sort_by_key(|f| f[0]);
        SpatialMesh { points: sorted_points, faces: sorted_faces }
    }
}

/// The low 21 bits of `v` spread to every third bit (bit i to bit 3i), for Morton codes.
fn spread_bits(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | x << 32) & 0x001f_0000_0000_ffff;
    x = (x | x << 16) & 0x001f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, Distortion, Intrinsics, Pose};
    use crate::projection::visibility::DepthBuffer;

    #[test]
    fn bits_spread_to_every_third() {
        assert_eq!(spread_bits(0b1011), 0b1_000_001_001);
        assert_eq!(spread_bits(0x1f_ffff), 0x1249_2492_4924_9249);
    }

    #[test]
    fn a_spatial_copy_rasterises_like_the_original_and_is_coherent() {
        // A bumpy grid whose vertices and faces are shuffled.
        let m = 80usize;
        let mut rng = crate::synthetic::Rng::new(5);
        let mut perm: Vec<usize> = (0..m * m).collect();
        for i in (1..perm.len()).rev() {
            perm.swap(i, ((rng.uniform() * (i + 1) as f64) as usize).min(i));
        }
        let mut points = vec![[0.0; 3]; m * m];
        for j in 0..m {
            for i in 0..m {
                let (x, y) = (i as f64 / (m - 1) as f64 - 0.5, j as f64 / (m - 1) as f64 - 0.5);
                points[perm[j * m + i]] = [x, y, 0.1 * (9.0 * x).sin() * (7.0 * y).cos()];
            }
        }
        let id = |i: usize, j: usize| perm[j * m + i] as u32;
        let mut faces = Vec::new();
        for j in 0..m - 1 {
            for i in 0..m - 1 {
                faces.push([id(i, j), id(i + 1, j), id(i, j + 1)]);
                faces.push([id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        for i in (1..faces.len()).rev() {
            faces.swap(i, ((rng.uniform() * (i + 1) as f64) as usize).min(i));
        }
        let copy = SpatialMesh::new(&points, &faces);
        assert_eq!(copy.points.len(), points.len());
        assert_eq!(copy.faces.len(), faces.len());
        let mut sorted = copy.points.clone();
        let mut original = points.clone();
        sorted.sort_by(|a, b| a.partial_cmp(b).unwrap());
        original.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(sorted, original, "a permutation of the points");
        let cam = Camera::new(
            "c",
            160,
            120,
            Intrinsics::centred(150.0, 160, 120),
            Distortion::None,
            Pose::look_at([0.3, -0.4, 1.5], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        )
        .unwrap();
        let a = DepthBuffer::rasterise_mesh(&cam, &points, &faces);
        let b = DepthBuffer::rasterise_mesh(&cam, &copy.points, &copy.faces);
        assert!(a.covered() > 5000);
        assert_eq!(a, b, "the same depth buffer");
        // Coherence: consecutive faces' first vertices are close on the surface.
        let step = |ps: &[[f64; 3]], fs: &[[u32; 3]]| {
            fs.windows(2)
                .map(|w| {
                    let (p, q) = (ps[w[0][0] as usize], ps[w[1][0] as usize]);
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()
                })
                .sum::<f64>()
                / (fs.len() - 1) as f64
        };
        let (before, after) = (step(&points, &faces), step(&copy.points, &copy.faces));
        assert!(after < 0.1 * before, "mean step {after:.4} vs {before:.4}");
        assert!(SpatialMesh::is_worthwhile(&points, &faces), "a shuffled mesh is reordered");
        assert!(!SpatialMesh::is_worthwhile(&copy.points, &copy.faces), "a coherent one is not");
    }
}
