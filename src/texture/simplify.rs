//! Simplification before texturing: quadric edge collapse by meshoptimizer (through the
//! `meshopt` crate) to a target face count; border vertices collapse only along the border,
//! so open scans keep their outline. Vertices are not moved (meshoptimizer collapses onto existing vertices), so the kept
//! ones keep their exact positions.

use crate::error::{Error, Result};

/// A simplified mesh: the vertices still used (in order of first use by the faces) and the faces.
#[derive(Debug, Clone, PartialEq)]
pub struct SimplifiedMesh {
    pub positions: Vec<[f64; 3]>,
    pub faces: Vec<[u32; 3]>,
    /// meshoptimizer's error estimate, relative to the mesh's extent.
    pub relative_error: f32,
}

/// Reduces `faces` to at most about `target_faces` (meshoptimizer may stop above it where
/// the outlines leave nothing to collapse). A target at or above the face count returns the
/// mesh unchanged (unused vertices dropped).
pub fn simplify(positions: &[[f64; 3]], faces: &[[u32; 3]], target_faces: usize) -> Result<SimplifiedMesh> {
    if faces.is_empty() {
        return Err(Error::invalid_param("faces", "the mesh has no faces: nothing to simplify"));
    }
    if target_faces == 0 {
        return Err(Error::invalid_param("target_faces", "must be at least 1"));
    }
    super::check_face_vertices(positions, faces)?;
    let indices: Vec<u32> = faces.iter().flatten().copied().collect();
    let (kept, relative_error) = if target_faces >= faces.len() {
        (indices, 0.0)
    } else {
        // meshoptimizer reads f32 positions: centre them first so large coordinates keep precision.
        let n = positions.len().max(1) as f64;
        let centre = positions.iter().fold([0.0; 3], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n, a[2] + p[2] / n]);
        let bytes: Vec<u8> = positions
            .iter()
            .flat_map(|p| (0..3).flat_map(move |k| ((p[k] - centre[k]) as f32).to_le_bytes()))
            .collect();
        let adapter = meshopt::VertexDataAdapter::new(&bytes, 12, 0)
            .map_err(|e| Error::invalid_param("positions", format!("meshoptimizer refused the vertices: {e}")))?;
        let mut error = 0f32;
        let out = meshopt::simplify(
            &indices,
            &adapter,
            target_faces * 3,
            f32::MAX,
            // Border vertices may move along the border (meshoptimizer collapses them only onto
            // their border neighbours): locked, a scan's rims and hole outlines hold more vertices
            // than a 60x coarser mesh may have, and the inside collapses into slivers off the surface.
            meshopt::SimplifyOptions::None,
            Some(&mut error),
        );
        (out, error)
    };
    let mut remap = vec![u32::MAX; positions.len()];
    let mut out_positions = Vec::new();
    let mut out_faces = Vec::with_capacity(kept.len() / 3);
    for tri in kept.chunks_exact(3) {
        let f = [0, 1, 2].map(|k| {
            let v = tri[k] as usize;
            if remap[v] == u32::MAX {
                remap[v] = out_positions.len() as u32;
                out_positions.push(positions[v]);
            }
            remap[v]
        });
        out_faces.push(f);
    }
    Ok(SimplifiedMesh { positions: out_positions, faces: out_faces, relative_error })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A w x h grid of quads on z = 0 (an open sheet with a border), two faces a quad.
    fn grid(w: u32, h: u32) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let p = (0..=h).flat_map(|y| (0..=w).map(move |x| [x as f64, y as f64, 0.0])).collect();
        let id = |x: u32, y: u32| y * (w + 1) + x;
        let f = (0..h)
            .flat_map(|y| {
                (0..w).flat_map(move |x| {
                    [[id(x, y), id(x + 1, y), id(x + 1, y + 1)], [id(x, y), id(x + 1, y + 1), id(x, y + 1)]]
                })
            })
            .collect();
        (p, f)
    }

    #[test]
    fn a_flat_sheet_reduces_to_the_target_and_keeps_its_outline() {
        let (p, f) = grid(40, 40);
        let s = simplify(&p, &f, 400).unwrap();
        assert!(s.faces.len() <= 400 && s.faces.len() > 100, "{}", s.faces.len());
        // The outline is kept: the four corners stay, and border vertices only slide along it.
        for q in [[0.0, 0.0, 0.0], [40.0, 0.0, 0.0], [0.0, 40.0, 0.0], [40.0, 40.0, 0.0]] {
            assert!(s.positions.contains(&q), "corner {q:?} lost");
        }
        // The area is kept (a flat sheet simplifies without error).
        let area: f64 = s
            .faces
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| s.positions[v as usize]);
                ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])).abs() / 2.0
            })
            .sum();
        assert!((area - 1600.0).abs() < 1e-6, "{area}");
        assert!(simplify(&p, &[], 10).is_err());
        assert_eq!(simplify(&p, &f, 10_000).unwrap().faces.len(), f.len());
    }
}
