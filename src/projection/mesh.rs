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

/// Whether the mesh is closed and oriented outward: every directed edge a → b has its reverse
/// b → a as often (a closed, consistently wound surface; two faces sewn back to back also pass),
/// and the enclosed signed volume is positive (counter-clockwise seen from outside). A ray
/// through such a surface crosses it an even number of times, entering through a face turned
/// towards it, so seen from a camera outside the mesh's bounds the faces turned away are never
/// what hides a point: the depth buffer may skip them
/// ([`super::visibility::DepthBuffer::rasterise_front_faces`]). The edge check compares the sums
/// of a 64-bit hash over a → b and over b → a (one pass, no table; a false match has odds of
/// about 2⁻⁶⁴); wrapping sums do not depend on the thread count.
pub fn is_closed_outward(points: &[[f64; 3]], faces: &[[u32; 3]]) -> bool {
    use rayon::prelude::*;
    if faces.is_empty() {
        return false;
    }
    let (forward, backward) = faces
        .par_iter()
        .with_min_len(4096)
        .map(|f| {
            let mut sums = (0u64, 0u64);
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                sums.0 = sums.0.wrapping_add(edge_hash(a, b));
                sums.1 = sums.1.wrapping_add(edge_hash(b, a));
            }
            sums
        })
        .reduce(|| (0, 0), |x, y| (x.0.wrapping_add(y.0), x.1.wrapping_add(y.1)));
    if forward != backward {
        return false;
    }
    // In face order, so the sum (and its sign) does not depend on the thread count.
    let volume: f64 = faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| Vector3::from(points[i as usize]));
            a.dot(&b.cross(&c))
        })
        .sum();
    volume > 0.0
}

/// The mesh's boundary edges (used by one face only, either direction): the border of an open
/// scan, its holes and the rims of missing parts, where the scan's projected outline is not an
/// occluding contour of the object. Sorted, so the list does not depend on the thread count.
pub fn boundary_edges(faces: &[[u32; 3]]) -> Vec<[u32; 2]> {
    use rayon::prelude::*;
    let mut keys: Vec<u64> = faces
        .par_iter()
        .with_min_len(4096)
        .flat_map_iter(|f| (0..3).map(move |k| undirected_edge_key(f[k], f[(k + 1) % 3])))
        .collect();
    keys.par_sort_unstable();
    let mut out = Vec::new();
    push_single_edges(&keys, &mut out);
    out
}

/// The key of the undirected edge {a, b}: `min << 32 | max` (sorting keys sorts by the smaller end).
#[inline]
pub fn undirected_edge_key(a: u32, b: u32) -> u64 {
    u64::from(a.min(b)) << 32 | u64::from(a.max(b))
}

/// Appends to `out` the edges that occur once in `sorted` (keys `min << 32 | max`, sorted):
/// the boundary edges among them, in key order.
pub fn push_single_edges(sorted: &[u64], out: &mut Vec<[u32; 2]>) {
    let mut i = 0;
    while i < sorted.len() {
        let mut j = i + 1;
        while j < sorted.len() && sorted[j] == sorted[i] {
            j += 1;
        }
        if j - i == 1 {
            out.push([(sorted[i] >> 32) as u32, sorted[i] as u32]);
        }
        i = j;
    }
}

/// A well-mixed 64-bit hash of the directed edge a → b (SplitMix64's finaliser).
fn edge_hash(a: u32, b: u32) -> u64 {
    let mut x = (u64::from(a) << 32 | u64::from(b)).wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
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

    /// A UV sphere of radius 1 at `centre` (poles as single vertices), faces counter-clockwise
    /// seen from outside, with a bump so that it is not symmetric.
    fn sphere(n_lat: usize, n_lon: usize, centre: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let mut points = vec![[centre[0], centre[1], centre[2] + 1.0]];
        for i in 1..n_lat {
            let t = std::f64::consts::PI * i as f64 / n_lat as f64;
            for j in 0..n_lon {
                let p = 2.0 * std::f64::consts::PI * j as f64 / n_lon as f64;
                let r = 1.0 + 0.3 * (-((t - 1.2).powi(2) + (p - 2.0).powi(2)) / 0.05).exp();
                points.push([
                    centre[0] + r * t.sin() * p.cos(),
                    centre[1] + r * t.sin() * p.sin(),
                    centre[2] + r * t.cos(),
                ]);
            }
        }
        points.push([centre[0], centre[1], centre[2] - 1.0]);
        let ring = |i: usize, j: usize| (1 + (i - 1) * n_lon + j % n_lon) as u32;
        let south = (points.len() - 1) as u32;
        let mut faces = Vec::new();
        for j in 0..n_lon {
            faces.push([0, ring(1, j), ring(1, j + 1)]);
            faces.push([south, ring(n_lat - 1, j + 1), ring(n_lat - 1, j)]);
        }
        for i in 1..n_lat - 1 {
            for j in 0..n_lon {
                faces.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
                faces.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
            }
        }
        (points, faces)
    }

    #[test]
    fn edge_hashes_differ_by_direction() {
        assert_ne!(edge_hash(1, 2), edge_hash(2, 1));
        assert_ne!(edge_hash(0, 1), edge_hash(1, 0));
    }

    #[test]
    fn closed_outward_meshes_are_recognised() {
        let (points, faces) = sphere(24, 32, [0.0; 3]);
        assert!(is_closed_outward(&points, &faces));
        let flipped: Vec<[u32; 3]> = faces.iter().map(|f| [f[0], f[2], f[1]]).collect();
        assert!(!is_closed_outward(&points, &flipped), "inward normals");
        assert!(!is_closed_outward(&points, &faces[1..]), "a hole");
        let mut one_flipped = faces.clone();
        one_flipped[7] = [faces[7][0], faces[7][2], faces[7][1]];
        assert!(!is_closed_outward(&points, &one_flipped), "inconsistent winding");
        // A face sewn back to back with its reverse on the surface keeps it closed (either copy
        // faces any camera), a face added on its own does not.
        let mut doubled = faces.clone();
        doubled.push(faces[3]);
        doubled.push([faces[3][0], faces[3][2], faces[3][1]]);
        assert!(is_closed_outward(&points, &doubled));
        let mut extra = faces.clone();
        extra.push([4, 9, 5]);
        assert!(!is_closed_outward(&points, &extra), "a dangling face");
        assert!(!is_closed_outward(&points, &[]));
        // Two spheres, one inside out: the volume decides only with consistent winding.
        let (p2, f2) = sphere(12, 16, [5.0, 0.0, 0.0]);
        let mut both = points.clone();
        both.extend(p2);
        let offset = points.len() as u32;
        let mut both_faces = faces.clone();
        both_faces.extend(f2.iter().map(|f| f.map(|v| v + offset)));
        assert!(is_closed_outward(&both, &both_faces));
    }

    #[test]
    fn front_faces_of_a_closed_mesh_give_the_same_depth_buffer() {
        let (points, faces) = sphere(60, 80, [0.2, -0.1, 0.0]);
        assert!(is_closed_outward(&points, &faces));
        let mut culled_any = false;
        for (k, centre) in [[0.0, 0.0, 5.0], [4.0, 1.0, -2.0], [-3.0, -3.5, 1.0], [0.5, 6.0, 0.3]].iter().enumerate() {
            let cam = Camera::new(
                format!("c{k}"),
                200,
                150,
                Intrinsics::centred(160.0, 200, 150),
                Distortion::None,
                Pose::look_at(*centre, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            )
            .unwrap();
            let all = DepthBuffer::rasterise_mesh(&cam, &points, &faces);
            let front = DepthBuffer::rasterise_front_faces(&cam, &points, &faces);
            assert!(all.covered() > 1500, "camera {k}: {}", all.covered());
            assert_eq!(all, front, "camera {k}");
            // And the back faces alone would have drawn something: the cull did skip faces.
            let flipped: Vec<[u32; 3]> = faces.iter().map(|f| [f[0], f[2], f[1]]).collect();
            culled_any |= DepthBuffer::rasterise_front_faces(&cam, &points, &flipped).covered() > 1000;
        }
        assert!(culled_any);
    }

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
