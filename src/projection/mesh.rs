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
