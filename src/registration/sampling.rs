//! Deterministic subsampling and robust frames (centre, spread, principal axes) of clouds.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// SplitMix64: a tiny seeded generator, so sampling is the same on every run and machine.
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, n).
    pub fn below(&mut self, n: u64) -> u64 {
        ((self.next_u64() as u128 * n as u128) >> 64) as u64
    }
}

/// `k` distinct indices of `0..n` chosen uniformly with a fixed seed, sorted (all of them
/// when k ≥ n).
pub fn sample_indices(n: usize, k: usize, seed: u64) -> Vec<u32> {
    if k >= n {
        return (0..n as u32).collect();
    }
    let mut rng = SplitMix64(seed);
    let mut pool: Vec<u32> = (0..n as u32).collect();
    for i in 0..k {
        let j = i + rng.below((n - i) as u64) as usize;
        pool.swap(i, j);
    }
    pool.truncate(k);
    pool.sort_unstable();
    pool
}

/// Where a cloud is, how big it is and how it is oriented, robust to a few outliers.
#[derive(Debug, Clone, Copy)]
pub struct RobustFrame {
    pub centre: [f64; 3],
    /// RMS distance from the centre over the kept points.
    pub spread: f64,
    /// Principal axes as columns (largest variance first), det +1.
    pub axes: Matrix3<f64>,
}

/// Drops the `trim` fraction of points farthest from the mean, then measures the rest.
pub fn robust_frame(points: &[[f64; 3]], trim: f64) -> RobustFrame {
    let mean = crate::cloud::centroid_of(points).unwrap_or([0.0; 3]);
    let mut d: Vec<(f64, usize)> =
        points.iter().enumerate().map(|(i, p)| (crate::neighbors::distance(p, &mean), i)).collect();
    let keep = ((points.len() as f64 * (1.0 - trim)).ceil() as usize).clamp(1, points.len().max(1));
    if keep < d.len() {
        d.select_nth_unstable_by(keep - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        d.truncate(keep);
    }
    d.sort_unstable_by_key(|e| e.1);
    let kept: Vec<[f64; 3]> = d.iter().map(|&(_, i)| points[i]).collect();
    let centre = crate::cloud::centroid_of(&kept).unwrap_or(mean);
    let c = Vector3::from(centre);
    let mut cov = Matrix3::zeros();
    let mut sq = 0.0;
    for p in &kept {
        let v = Vector3::from(*p) - c;
        cov += v * v.transpose();
        sq += v.norm_squared();
    }
    let n = kept.len().max(1) as f64;
    cov /= n;
    let eig = SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let mut axes = Matrix3::from_columns(&[
        eig.eigenvectors.column(order[0]).into_owned(),
        eig.eigenvectors.column(order[1]).into_owned(),
        eig.eigenvectors.column(order[2]).into_owned(),
    ]);
    if axes.determinant() < 0.0 {
        axes.set_column(2, &(-axes.column(2)));
    }
    RobustFrame { centre, spread: (sq / n).sqrt(), axes }
}

/// `n` rotations spread evenly over SO(3): super-Fibonacci spirals (Alexa, CVPR 2022).
pub fn uniform_rotations(n: usize) -> Vec<Matrix3<f64>> {
    let phi = std::f64::consts::SQRT_2;
    let psi = 1.533_751_168_755_204_3_f64;
    (0..n)
        .map(|i| {
            let s = i as f64 + 0.5;
            let r = (s / n as f64).sqrt();
            let big_r = (1.0 - s / n as f64).sqrt();
            let alpha = std::f64::consts::TAU * s / phi;
            let beta = std::f64::consts::TAU * s / psi;
            let q = nalgebra::Quaternion::new(r * alpha.sin(), r * alpha.cos(), big_r * beta.sin(), big_r * beta.cos());
            nalgebra::UnitQuaternion::from_quaternion(q).to_rotation_matrix().into_inner()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_is_deterministic_and_distinct() {
        let a = sample_indices(1000, 100, 7);
        assert_eq!(a, sample_indices(1000, 100, 7));
        let mut b = a.clone();
        b.dedup();
        assert_eq!(b.len(), 100);
        assert_eq!(sample_indices(5, 10, 1), vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn uniform_rotations_cover_so3() {
        let rs = uniform_rotations(72);
        // Every probe rotation is within 50 degrees of some sample.
        for probe in uniform_rotations(500).iter().step_by(7) {
            let best = rs
                .iter()
                .map(|r| crate::transform::rotation_angle(&(r * probe.transpose())))
                .fold(f64::INFINITY, f64::min);
            assert!(best < 50f64.to_radians(), "{}", best.to_degrees());
        }
    }
}
