//! Point clouds (optionally with normals and colours), their validation, bounds and centroid.

use crate::error::{Error, Result};

/// Per-point colours, 8 or 16 bits per channel.
#[derive(Debug, Clone, PartialEq)]
pub enum Colors {
    Rgb8(Vec<[u8; 3]>),
    Rgb16(Vec<[u16; 3]>),
}

impl Colors {
    /// Number of colours.
    pub fn len(&self) -> usize {
        match self {
            Colors::Rgb8(c) => c.len(),
            Colors::Rgb16(c) => c.len(),
        }
    }

    /// True when there are no colours.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A set of 3D points with optional per-point normals and colours.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    pub points: Vec<[f64; 3]>,
    pub normals: Option<Vec<[f32; 3]>>,
    pub colors: Option<Colors>,
}

/// Axis-aligned bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Bounds {
    /// Length of the diagonal.
    pub fn diagonal(&self) -> f64 {
        let d: f64 = (0..3).map(|k| (self.max[k] - self.min[k]).powi(2)).sum();
        d.sqrt()
    }
}

impl PointCloud {
    /// A cloud of bare points.
    pub fn from_points(points: Vec<[f64; 3]>) -> Self {
        PointCloud { points, normals: None, colors: None }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Bounds of the points; `None` for an empty cloud.
    pub fn bounds(&self) -> Option<Bounds> {
        bounds_of(&self.points)
    }

    /// Mean of the points; `None` for an empty cloud.
    pub fn centroid(&self) -> Option<[f64; 3]> {
        centroid_of(&self.points)
    }

    /// The cloud mapped by `t`: points transformed, normals rotated, colours kept.
    pub fn transformed(&self, t: &crate::transform::Similarity) -> PointCloud {
        let normals = self.normals.as_ref().map(|ns| {
            ns.iter()
                .map(|n| {
                    let v = t.rotation * nalgebra::Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64);
                    [v.x as f32, v.y as f32, v.z as f32]
                })
                .collect()
        });
        PointCloud { points: self.points.iter().map(|p| t.apply(p)).collect(), normals, colors: self.colors.clone() }
    }
}

/// Bounds of a point slice; `None` when empty.
pub fn bounds_of(points: &[[f64; 3]]) -> Option<Bounds> {
    let first = *points.first()?;
    let mut b = Bounds { min: first, max: first };
    for p in points {
        for k in 0..3 {
            b.min[k] = b.min[k].min(p[k]);
            b.max[k] = b.max[k].max(p[k]);
        }
    }
    Some(b)
}

/// Mean of a point slice; `None` when empty.
pub fn centroid_of(points: &[[f64; 3]]) -> Option<[f64; 3]> {
    if points.is_empty() {
        return None;
    }
    let mut c = [0.0; 3];
    for p in points {
        for k in 0..3 {
            c[k] += p[k];
        }
    }
    let n = points.len() as f64;
    Some([c[0] / n, c[1] / n, c[2] / n])
}

/// Checks that every coordinate is finite; the error names `what` and the first bad index.
pub fn validate_finite(points: &[[f64; 3]], what: &str) -> Result<()> {
    match points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        None => Ok(()),
        Some(index) => {
            let p = points[index];
            Err(Error::NonFinitePoint { what: what.to_string(), index, x: p[0], y: p[1], z: p[2] })
        }
    }
}

/// Checks that a cloud spans at least a plane: not empty, not all equal, not all on one line.
/// Registration of a similarity needs three non-collinear points.
pub fn validate_spread(points: &[[f64; 3]], what: &str) -> Result<()> {
    const REQUIRED: usize = 3;
    if points.len() < REQUIRED {
        return Err(Error::TooFewPoints { what: what.to_string(), found: points.len(), required: REQUIRED });
    }
    let c = centroid_of(points).expect("non-empty");
    let mut cov = nalgebra::Matrix3::<f64>::zeros();
    for p in points {
        let d = nalgebra::Vector3::new(p[0] - c[0], p[1] - c[1], p[2] - c[2]);
        cov += d * d.transpose();
    }
    cov /= points.len() as f64;
    let mut ev: Vec<f64> = cov.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    let scale = bounds_of(points).expect("non-empty").diagonal().max(c.iter().fold(0.0f64, |m, v| m.max(v.abs())));
    // Variances below (1e-9 of the extent)^2 are rounding noise, not spread.
    let tiny = (1e-9 * scale).powi(2);
    if ev[0] <= tiny {
        return Err(Error::DegenerateCloud { what: what.to_string(), reason: "all points are equal".into() });
    }
    if ev[1] <= 1e-12 * ev[0] || ev[1] <= tiny {
        return Err(Error::DegenerateCloud { what: what.to_string(), reason: "all points lie on one line".into() });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_rejects_equal_and_collinear() {
        let equal = vec![[1.0, 2.0, 3.0]; 10];
        assert!(matches!(validate_spread(&equal, "s"), Err(Error::DegenerateCloud { .. })));
        let line: Vec<_> = (0..10).map(|i| [i as f64, 2.0 * i as f64, 1.0]).collect();
        let e = validate_spread(&line, "source").unwrap_err();
        assert!(e.to_string().contains("one line"), "{e}");
        assert!(e.to_string().contains("source"));
        let plane: Vec<_> = (0..10).map(|i| [i as f64, (i * i) as f64, 1.0]).collect();
        assert!(validate_spread(&plane, "s").is_ok());
        assert!(matches!(validate_spread(&plane[..2], "s"), Err(Error::TooFewPoints { found: 2, .. })));
    }

    #[test]
    fn finite_names_index() {
        let pts = vec![[0.0, 0.0, 0.0], [1.0, f64::NAN, 0.0]];
        let e = validate_finite(&pts, "target").unwrap_err();
        assert!(matches!(e, Error::NonFinitePoint { index: 1, .. }));
        assert!(e.to_string().contains("target"));
    }
}
