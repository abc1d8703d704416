//! Parametrisation: each chart projected onto the plane normal to its axis, in model units, and
//! the stretch of the resulting 3D -> UV map per face.
//!
//! Within a chart every face normal is within the cone of the axis, so no face flips; whether
//! two faces of one chart land on each other is checked by rasterising (`sample.rs`), and a chart
//! that overlaps is split.

use super::charts::{Chart, cross, dot, norm, scale, sub};

/// A chart flattened: per face (in the chart's order), per corner, plane coordinates in model
/// units, and their bounds.
#[derive(Debug, Clone)]
pub struct ChartUv {
    pub corners: Vec<[[f64; 2]; 3]>,
    pub min: [f64; 2],
    pub max: [f64; 2],
}

/// A right-handed orthonormal basis `(tangent, bitangent)` of the plane normal to `axis`
/// (`tangent x bitangent = axis`), chosen from the axis alone.
pub fn plane_basis(axis: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let helper = if axis[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let t = cross(helper, axis);
    let t = scale(t, 1.0 / norm(t));
    let b = cross(axis, t);
    (t, b)
}

/// Projects the chart's faces onto the plane normal to its axis. The second plane coordinate is
/// negated so that, with rows counted down the atlas, the atlas shows the surface as seen from
/// outside (not mirrored). A collapsed chart maps every corner to (0, 0).
pub fn project_chart(positions: &[[f64; 3]], faces: &[[u32; 3]], chart: &Chart) -> ChartUv {
    if chart.collapsed {
        return ChartUv { corners: vec![[[0.0; 2]; 3]; chart.faces.len()], min: [0.0; 2], max: [0.0; 2] };
    }
    let (t, b) = plane_basis(chart.axis);
    let mut min = [f64::INFINITY; 2];
    let mut max = [f64::NEG_INFINITY; 2];
    let corners = chart
        .faces
        .iter()
        .map(|&f| {
            faces[f as usize].map(|v| {
                let p = positions[v as usize];
                let uv = [dot(p, t), -dot(p, b)];
                for k in 0..2 {
                    min[k] = min[k].min(uv[k]);
                    max[k] = max[k].max(uv[k]);
                }
                uv
            })
        })
        .collect();
    ChartUv { corners, min, max }
}

/// The singular values `(largest, smallest)` of the linear map from a triangle in 3D to its
/// image in the plane (plane units per model unit); `None` for a triangle with no area in 3D.
pub fn singular_values(p: [[f64; 3]; 3], uv: [[f64; 2]; 3]) -> Option<(f64, f64)> {
    let e1 = sub(p[1], p[0]);
    let e2 = sub(p[2], p[0]);
    let l1 = norm(e1);
    let n = cross(e1, e2);
    let ln = norm(n);
    if !(l1 > 0.0 && ln > 1e-12 * dot(e1, e1).max(dot(e2, e2))) || !ln.is_finite() {
        return None;
    }
    let x = scale(e1, 1.0 / l1);
    let y = cross(scale(n, 1.0 / ln), x);
    // Local 2D coordinates of the corners: (0,0), (l1,0), (cx,cy).
    let (cx, cy) = (dot(e2, x), dot(e2, y));
    let du = [uv[1][0] - uv[0][0], uv[2][0] - uv[0][0]];
    let dv = [uv[1][1] - uv[0][1], uv[2][1] - uv[0][1]];
    // J * [[l1, cx], [0, cy]] = [[du0, du1], [dv0, dv1]]
    let inv = [[1.0 / l1, -cx / (l1 * cy)], [0.0, 1.0 / cy]];
    let j = [
        [du[0] * inv[0][0], du[0] * inv[0][1] + du[1] * inv[1][1]],
        [dv[0] * inv[0][0], dv[0] * inv[0][1] + dv[1] * inv[1][1]],
    ];
    let (a, b, c, d) = (j[0][0], j[0][1], j[1][0], j[1][1]);
    let s1 = a * a + b * b + c * c + d * d;
    let det = a * d - b * c;
    let disc = (s1 * s1 - 4.0 * det * det).max(0.0).sqrt();
    let big = ((s1 + disc) / 2.0).sqrt();
    let small = ((s1 - disc) / 2.0).max(0.0).sqrt();
    Some((big, small))
}

/// The worst stretch of a face against a target of one plane unit per model unit: how far the
/// map departs from an isometry in its worst direction, `max(largest, 1 / smallest)` (1 for an
/// isometry, infinite for a face flattened to a line). `None` for a face with no area.
pub fn face_stretch(p: [[f64; 3]; 3], uv: [[f64; 2]; 3]) -> Option<f64> {
    singular_values(p, uv).map(|(big, small)| if small > 0.0 { big.max(1.0 / small) } else { f64::INFINITY })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_basis_is_orthonormal_and_right_handed() {
        for axis in [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.6, 0.0, 0.8], [-0.48, 0.6, 0.64]] {
            let (t, b) = plane_basis(axis);
            assert!((norm(t) - 1.0).abs() < 1e-12 && (norm(b) - 1.0).abs() < 1e-12);
            assert!(dot(t, axis).abs() < 1e-12 && dot(b, t).abs() < 1e-12);
            let c = cross(t, b);
            assert!(dot(c, axis) > 1.0 - 1e-12);
        }
    }

    #[test]
    fn a_tilted_face_stretches_by_one_over_the_cosine() {
        let angle = 40f64.to_radians();
        // A face in a plane tilted by `angle` about x, projected along z.
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, angle.cos(), angle.sin()]];
        let chart = Chart { faces: vec![0], axis: [0.0, 0.0, 1.0], collapsed: false };
        let uv = project_chart(&p, &[[0, 1, 2]], &chart);
        let (big, small) = singular_values(p, uv.corners[0]).unwrap();
        assert!((big - 1.0).abs() < 1e-9 && (small - angle.cos()).abs() < 1e-9, "{big} {small}");
        assert!((face_stretch(p, uv.corners[0]).unwrap() - 1.0 / angle.cos()).abs() < 1e-9);
        // Counter-clockwise seen from +z stays counter-clockwise on screen (rows down): a
        // negative signed area in (column, row).
        let c = uv.corners[0];
        let area = (c[1][0] - c[0][0]) * (c[2][1] - c[0][1]) - (c[1][1] - c[0][1]) * (c[2][0] - c[0][0]);
        assert!(area < 0.0);
        assert!(singular_values([[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]], c).is_none());
    }
}
