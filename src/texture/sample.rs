//! Texel samples: which texels of a chart's rectangle its faces cover, and where on the surface
//! each one lies.
//!
//! A texel whose centre lies in a face belongs to that face (barycentrics of the centre). Then,
//! so that bilinear lookups at a chart's edge find surface colour, every texel a bilinear lookup
//! inside a face can read (centre within `CONSERVATIVE_RADIUS` texels of a face) is taken too, at
//! the nearest point of the nearest face (clamped barycentrics). The same pass finds overlaps: a texel
//! centre strictly inside one face and inside another of the same chart.

/// Texel centres within this distance of a face (in texels) are covered: a texel's diagonal,
/// so every texel a bilinear lookup at a point of the face reads (and every texel it touches).
pub const CONSERVATIVE_RADIUS: f64 = 1.4143;

/// A barycentric coordinate above this is strictly inside.
const STRICT: f64 = 1e-4;

/// One covered texel of a chart: its index in the rectangle (row-major), the face (position in
/// the chart's face list) and the barycentrics of its surface point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TexelSample {
    pub texel: u32,
    pub face: u32,
    pub bary: [f32; 3],
}

/// Two faces of a chart cover the same texel centre.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Overlap {
    pub faces: (u32, u32),
}

/// Rasterises a chart's faces, given per face its corners in texel coordinates of a `width` x
/// `height` rectangle (column, row; a texel's centre at `(x + 0.5, y + 0.5)`). Returns the covered
/// texels in row-major order, or the first overlap found.
pub fn rasterise(corners: &[[[f64; 2]; 3]], width: u32, height: u32) -> Result<Vec<TexelSample>, Overlap> {
    let n = width as usize * height as usize;
    const NONE: u32 = u32::MAX;
    let mut owner = vec![NONE; n];
    let mut strict = vec![false; n];
    let mut bary = vec![[0f32; 3]; n];
    // Exact pass: texel centres inside faces.
    for (k, q) in corners.iter().enumerate() {
        let area = signed_area(q);
        if !(area.abs() > 1e-12) {
            continue;
        }
        let (x0, x1, y0, y1) = bbox(q, 0.0, width, height);
        for y in y0..y1 {
            for x in x0..x1 {
                let c = [x as f64 + 0.5, y as f64 + 0.5];
                let w = barycentric(q, c, area);
                let inside = w.iter().all(|&v| v >= -1e-9);
                if !inside {
                    continue;
                }
                let i = y as usize * width as usize + x as usize;
                let is_strict = w.iter().all(|&v| v > STRICT);
                if owner[i] != NONE {
                    if is_strict || strict[i] {
                        return Err(Overlap { faces: (owner[i], k as u32) });
                    }
                    continue;
                }
                owner[i] = k as u32;
                strict[i] = is_strict;
                bary[i] = w.map(|v| v.clamp(0.0, 1.0) as f32);
            }
        }
    }
    // Conservative pass: uncovered texels near a face take its nearest point.
    let mut best = vec![f64::INFINITY; n];
    for (k, q) in corners.iter().enumerate() {
        let (x0, x1, y0, y1) = bbox(q, CONSERVATIVE_RADIUS + 0.5, width, height);
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y as usize * width as usize + x as usize;
                if owner[i] != NONE && best[i].is_infinite() {
                    continue;
                }
                let c = [x as f64 + 0.5, y as f64 + 0.5];
                let (d, w) = nearest_point(q, c);
                if d <= CONSERVATIVE_RADIUS && d < best[i] {
                    best[i] = d;
                    owner[i] = k as u32;
                    bary[i] = w.map(|v| v as f32);
                }
            }
        }
    }
    Ok((0..n)
        .filter(|&i| owner[i] != NONE)
        .map(|i| TexelSample { texel: i as u32, face: owner[i], bary: bary[i] })
        .collect())
}

fn signed_area(q: &[[f64; 2]; 3]) -> f64 {
    (q[1][0] - q[0][0]) * (q[2][1] - q[0][1]) - (q[1][1] - q[0][1]) * (q[2][0] - q[0][0])
}

/// The texel range a triangle (grown by `margin`) can touch, clipped to the rectangle.
fn bbox(q: &[[f64; 2]; 3], margin: f64, width: u32, height: u32) -> (u32, u32, u32, u32) {
    let lo = |k: usize| q.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min) - margin;
    let hi = |k: usize| q.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max) + margin;
    let clip = |v: f64, m: u32| v.clamp(0.0, m as f64) as u32;
    (
        clip(lo(0).floor(), width),
        clip(hi(0).ceil() + 1.0, width),
        clip(lo(1).floor(), height),
        clip(hi(1).ceil() + 1.0, height),
    )
}

fn barycentric(q: &[[f64; 2]; 3], c: [f64; 2], area: f64) -> [f64; 3] {
    let e = |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    [e(q[1], q[2]) / area, e(q[2], q[0]) / area, e(q[0], q[1]) / area]
}

/// The distance from `c` to the triangle and the barycentrics of the nearest point (inside:
/// distance 0). Works for triangles with no area (the nearest point of its edges).
fn nearest_point(q: &[[f64; 2]; 3], c: [f64; 2]) -> (f64, [f64; 3]) {
    let area = signed_area(q);
    if area.abs() > 1e-12 {
        let w = barycentric(q, c, area);
        if w.iter().all(|&v| v >= 0.0) {
            return (0.0, w);
        }
    }
    let mut best = (f64::INFINITY, [1.0, 0.0, 0.0]);
    for k in 0..3 {
        let (a, b) = (q[k], q[(k + 1) % 3]);
        let ab = [b[0] - a[0], b[1] - a[1]];
        let len2 = ab[0] * ab[0] + ab[1] * ab[1];
        let t = if len2 > 0.0 { (((c[0] - a[0]) * ab[0] + (c[1] - a[1]) * ab[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
        let p = [a[0] + t * ab[0], a[1] + t * ab[1]];
        let d = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt();
        if d < best.0 {
            let mut w = [0.0; 3];
            w[k] = 1.0 - t;
            w[(k + 1) % 3] = t;
            best = (d, w);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_of_two_faces_covers_its_texels_once_and_its_edge_texels_conservatively() {
        // Square from (2, 2) to (6, 6) in an 8 x 8 rectangle, split on its diagonal.
        let a = [[2.0, 2.0], [6.0, 2.0], [6.0, 6.0]];
        let b = [[2.0, 2.0], [6.0, 6.0], [2.0, 6.0]];
        let s = rasterise(&[a, b], 8, 8).unwrap();
        // Centres inside: 4 x 4; within a diagonal of the square: 6 x 6 (the next ring out is
        // 1.5 texels away).
        let exact = s.iter().filter(|t| {
            let (x, y) = (t.texel % 8, t.texel / 8);
            (2..6).contains(&x) && (2..6).contains(&y)
        });
        assert_eq!(exact.count(), 16);
        assert_eq!(s.len(), 36, "{}", s.len());
        for t in &s {
            assert!((t.bary.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        }
        // The same square twice overlaps.
        assert!(rasterise(&[a, b, a], 8, 8).is_err());
    }
}
