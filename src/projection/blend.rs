//! The blended colour per point: the weighted mean of the bilinearly sampled colours of the photos
//! that see it (or of its best K photos by weight), accumulated in photo order so the result does
//! not depend on the thread count.

/// Per-point blended colours: what one pass over the photos gives.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Blend {
    /// Weighted mean colour, 0..1 (the photos' code values: no gamma change). (0, 0, 0) where no
    /// photo contributed: check `n_photos` / `weight_sum`, there is no sentinel colour.
    pub colors: Vec<[f32; 3]>,
    /// Sum of the contributing weights (0 where no photo contributed).
    pub weight_sum: Vec<f32>,
    /// Number of photos that contributed with a positive weight.
    pub n_photos: Vec<u16>,
    /// Per photo (in input order), the number of points it contributed to.
    pub photo_points: Vec<usize>,
    /// Per photo, the exposure gain its colours were multiplied by (1 without compensation).
    pub photo_gains: Vec<f32>,
    /// Warnings, e.g. a photo that sees no point.
    pub warnings: Vec<ProjectionWarning>,
    /// The photos' names (their cameras'), in input order.
    pub photo_names: Vec<String>,
}

/// Something the caller should hear about; the projection still succeeded.
#[derive(Debug, Clone, PartialEq)]
pub enum ProjectionWarning {
    /// The photo contributed to no point (the model is outside its view, hidden, or all weights
    /// are 0 there).
    PhotoSeesNoPoint { photo: usize, name: String },
    /// The photo's colours disagree with the other photos of its points far beyond any other
    /// photo's (median L1 difference `disagreement` against the typical photo's `typical`):
    /// its pose is wrong; it was left out of blending and correction. `weak_support`: SfM
    /// triangulated this many of its observations against this median over the photos, when
    /// that was weak (and lowered the bar).
    WrongPose { photo: usize, name: String, disagreement: f64, typical: f64, weak_support: Option<[usize; 2]> },
    /// The photo's mask marks every pixel as object (`all_object`) or none: it gives the
    /// correction no outline, and an all-background mask takes the photo out of the blend.
    MaskWithoutEdge { photo: usize, name: String, all_object: bool },
}

impl std::fmt::Display for ProjectionWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ProjectionWarning::PhotoSeesNoPoint { photo, name } => {
                write!(f, "photo {photo} `{name}` sees no point of the model")
            }
            ProjectionWarning::MaskWithoutEdge { photo, name, all_object } => write!(
                f,
                "photo {photo} `{name}`: its mask is all {} (no outline for the correction{})",
                if *all_object { "object" } else { "background" },
                if *all_object { "" } else { "; the photo colours nothing" }
            ),
            ProjectionWarning::WrongPose { photo, name, disagreement, typical, weak_support } => {
                write!(
                    f,
                    "photo {photo} `{name}` left out: its pose is wrong (its colours differ from the other photos of \
                     its points by {disagreement:.3} against {typical:.3} for the typical photo; no correction \
                     within the search range reconciles them"
                )?;
                if let Some([own, median]) = weak_support {
                    write!(f, "; SfM triangulated {own} of its observations against a median of {median}")?;
                }
                write!(f, ")")
            }
        }
    }
}

/// Colours as 8-bit (rounded, clamped); `fallback` where no photo contributed (`n_photos` 0).
pub fn to_rgb8(colors: &[[f32; 3]], n_photos: &[u16], fallback: [u8; 3]) -> Vec<[u8; 3]> {
    colors
        .iter()
        .zip(n_photos)
        .map(|(c, &n)| if n == 0 { fallback } else { c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8) })
        .collect()
}

/// Colours as 16-bit (rounded, clamped); `fallback` where no photo contributed.
pub fn to_rgb16(colors: &[[f32; 3]], n_photos: &[u16], fallback: [u16; 3]) -> Vec<[u16; 3]> {
    colors
        .iter()
        .zip(n_photos)
        .map(|(c, &n)| if n == 0 { fallback } else { c.map(|v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16) })
        .collect()
}

/// One point's running blend. With `best_k` = 0 every contribution is summed; otherwise the K
/// heaviest are kept (ties keep the earlier photo) and summed at the end.
#[derive(Debug, Clone, Default)]
pub struct Accumulator {
    sum: [f64; 3],
    weight: f64,
    n: u32,
    best: Vec<(f32, [f32; 3])>,
}

impl Accumulator {
    /// Adds photo's contribution `rgb` with weight `w` > 0.
    #[inline]
    pub fn add(&mut self, w: f64, rgb: [f32; 3], best_k: usize) {
        if best_k == 0 {
            for k in 0..3 {
                self.sum[k] += w * rgb[k] as f64;
            }
            self.weight += w;
            self.n += 1;
        } else if self.best.len() < best_k {
            self.best.push((w as f32, rgb));
        } else {
            let (imin, wmin) =
                self.best.iter().enumerate().fold((0, f32::INFINITY), |b, (i, e)| if e.0 < b.1 { (i, e.0) } else { b });
            if (w as f32) > wmin {
                self.best.remove(imin);
                self.best.push((w as f32, rgb));
            }
        }
    }

    /// (mean colour, weight sum, number of photos).
    pub fn finish(&self) -> ([f32; 3], f32, u16) {
        let (mut sum, mut weight, mut n) = (self.sum, self.weight, self.n);
        for (w, c) in &self.best {
            for k in 0..3 {
                sum[k] += *w as f64 * c[k] as f64;
            }
            weight += *w as f64;
            n += 1;
        }
        if !(weight > 0.0) {
            return ([0.0; 3], 0.0, 0);
        }
        (sum.map(|s| (s / weight) as f32), weight as f32, n.min(u16::MAX as u32) as u16)
    }
}

/// Per-photo gains g_i that make the photos agree: `rounds` times, blend with the current gains,
/// set g_i = Σ w (g_i c_i · b) / Σ w (c_i · c_i) over the points photo i shares with another
/// photo (b the blend), then divide by the gains' geometric mean. A photo that shares no point
/// keeps gain 1.
pub fn exposure_gains(contributions: &[Vec<(u32, f32, [f32; 3])>], n_points: usize, rounds: usize) -> Vec<f32> {
    let mut gains = vec![1.0f64; contributions.len()];
    let mut count = vec![0u16; n_points];
    for list in contributions {
        for &(i, _, _) in list {
            count[i as usize] = count[i as usize].saturating_add(1);
        }
    }
    for _ in 0..rounds {
        let mut sum = vec![[0.0f64; 3]; n_points];
        let mut wsum = vec![0.0f64; n_points];
        for (list, &g) in contributions.iter().zip(&gains) {
            for &(i, w, c) in list {
                for k in 0..3 {
                    sum[i as usize][k] += w as f64 * g * c[k] as f64;
                }
                wsum[i as usize] += w as f64;
            }
        }
        let mut next = gains.clone();
        for (j, list) in contributions.iter().enumerate() {
            let (mut num, mut den) = (0.0, 0.0);
            for &(i, w, c) in list {
                let i = i as usize;
                if count[i] < 2 || !(wsum[i] > 0.0) {
                    continue;
                }
                for k in 0..3 {
                    let b = sum[i][k] / wsum[i];
                    num += w as f64 * c[k] as f64 * b;
                    den += w as f64 * (c[k] as f64).powi(2);
                }
            }
            if den > 0.0 && num > 0.0 {
                next[j] = num / den;
            }
        }
        let logmean = next.iter().map(|g| g.ln()).sum::<f64>() / next.len().max(1) as f64;
        gains = next.iter().map(|g| g / logmean.exp()).collect();
    }
    gains.iter().map(|&g| g as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weighted_mean_and_best_k() {
        let mut a = Accumulator::default();
        a.add(1.0, [1.0, 0.0, 0.0], 0);
        a.add(3.0, [0.0, 1.0, 0.0], 0);
        let (c, w, n) = a.finish();
        assert_eq!((w, n), (4.0, 2));
        assert!((c[0] - 0.25).abs() < 1e-7 && (c[1] - 0.75).abs() < 1e-7);

        let mut b = Accumulator::default();
        for (w, v) in [(1.0, 0.1), (3.0, 0.3), (2.0, 0.2), (0.5, 0.9)] {
            b.add(w, [v; 3], 2);
        }
        let (c, w, n) = b.finish();
        assert_eq!((w, n), (5.0, 2));
        assert!((c[0] - (3.0 * 0.3 + 2.0 * 0.2) / 5.0).abs() < 1e-6);
        assert_eq!(Accumulator::default().finish(), ([0.0; 3], 0.0, 0));
    }
}
