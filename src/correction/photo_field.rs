//! Per-photo displacement fields and their joint least-squares fit.
//!
//! A photo's misregistration, over the few degrees an object spans, is what a small camera
//! error does to the image: a shift, a rotation, a magnification and a slight perspective
//! tilt. [`PhotoField`] models it as the linearised homography
//!
//! ```text
//! e_x = p0 + p1 q_x + p2 q_y + q_x (p6 q_x + p7 q_y)
//! e_y = p3 + p4 q_x + p5 q_y + q_y (p6 q_x + p7 q_y),   q = (u − c) / s,
//! ```
//!
//! in pixels, over the photo's pixels u as projected with the given camera. [`FieldSystem`]
//! fits every photo's eight parameters at once from two kinds of equations: block matches
//! between two photos (their fields must differ by what the match measured) and silhouette
//! samples (a photo's field against its mask's outline), with Huber weights and a small ridge
//! that settles what neither equation sees.

use nalgebra::{DMatrix, DVector};

/// Parameters of one photo's field.
pub const FIELD_PARAMS: usize = 8;

/// One photo's displacement field (pixels).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhotoField {
    pub centre: [f64; 2],
    pub scale: f64,
    pub params: [f64; FIELD_PARAMS],
}

/// The derivatives of (e_x, e_y) with respect to the parameters at one pixel.
pub type FieldBasis = [[f64; FIELD_PARAMS]; 2];

impl PhotoField {
    /// The zero field of a `width` × `height` photo, normalised about its centre.
    pub fn zero(width: u32, height: u32) -> Self {
        let (w, h) = (width as f64, height as f64);
        PhotoField { centre: [w / 2.0, h / 2.0], scale: 0.5 * w.hypot(h), params: [0.0; FIELD_PARAMS] }
    }

    #[inline]
    pub fn basis(&self, pixel: [f64; 2]) -> FieldBasis {
        let qx = (pixel[0] - self.centre[0]) / self.scale;
        let qy = (pixel[1] - self.centre[1]) / self.scale;
        [[1.0, qx, qy, 0.0, 0.0, 0.0, qx * qx, qx * qy], [0.0, 0.0, 0.0, 1.0, qx, qy, qx * qy, qy * qy]]
    }

    /// The displacement at `pixel`.
    #[inline]
    pub fn eval(&self, pixel: [f64; 2]) -> [f64; 2] {
        let b = self.basis(pixel);
        let dot = |row: &[f64; FIELD_PARAMS]| row.iter().zip(&self.params).map(|(a, p)| a * p).sum::<f64>();
        [dot(&b[0]), dot(&b[1])]
    }
}

/// One scalar equation Σ coef · params = rhs over one or two photos.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldEquation {
    /// The photos whose parameters appear; the second is `u32::MAX` for one photo.
    pub photos: [u32; 2],
    pub coef: [[f64; FIELD_PARAMS]; 2],
    pub rhs: f64,
}

impl FieldEquation {
    /// The two rows of e_a(u_a) − A e_b(u_b) = target, where A maps photo b's pixel offsets
    /// into photo a's.
    pub fn pair(
        a: u32,
        basis_a: &FieldBasis,
        b: u32,
        basis_b: &FieldBasis,
        map: [[f64; 2]; 2],
        target: [f64; 2],
    ) -> [Self; 2] {
        std::array::from_fn(|row| {
            let mut cb = [0.0; FIELD_PARAMS];
            for (p, c) in cb.iter_mut().enumerate() {
                *c = -(map[row][0] * basis_b[0][p] + map[row][1] * basis_b[1][p]);
            }
            FieldEquation { photos: [a, b], coef: [basis_a[row], cb], rhs: target[row] }
        })
    }

    /// normal · e(u) = offset.
    pub fn silhouette(photo: u32, basis: &FieldBasis, normal: [f64; 2], offset: f64) -> Self {
        let mut c = [0.0; FIELD_PARAMS];
        for (p, v) in c.iter_mut().enumerate() {
            *v = normal[0] * basis[0][p] + normal[1] * basis[1][p];
        }
        FieldEquation { photos: [photo, u32::MAX], coef: [c, [0.0; FIELD_PARAMS]], rhs: offset }
    }

    /// The residual under `params` (pixels).
    pub fn residual(&self, params: &[[f64; FIELD_PARAMS]]) -> f64 {
        let mut s = -self.rhs;
        for k in 0..2 {
            if self.photos[k] != u32::MAX {
                let p = &params[self.photos[k] as usize];
                s += self.coef[k].iter().zip(p).map(|(a, b)| a * b).sum::<f64>();
            }
        }
        s
    }
}

/// A gauge row: Σ_t coef_t · params_{photo_t} = 0 with a fixed weight. At a surface point seen
/// by several photos, the weighted mean of their fields (each mapped into one common pixel
/// frame) is held at zero: photo-consistency cannot see a motion that every photo of a point
/// shares, so where no silhouette observes it the texture stays where the cameras put it on
/// average instead of sliding.
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeRow {
    pub terms: Vec<(u32, [f64; FIELD_PARAMS])>,
    pub weight: f64,
}

impl GaugeRow {
    /// The residual under `params` (pixels).
    pub fn residual(&self, params: &[[f64; FIELD_PARAMS]]) -> f64 {
        self.terms.iter().map(|(k, c)| c.iter().zip(&params[*k as usize]).map(|(a, b)| a * b).sum::<f64>()).sum()
    }
}

/// Fits the parameters of `n_photos` fields to `equations` by iteratively reweighted least
/// squares (Huber, threshold `huber_px`), starting from equal weights, with the `gauge` rows at
/// their fixed weights and a ridge of `ridge` times the mean diagonal of the normal matrix.
/// Photos marked in `fixed` (empty: none) keep a zero field; equations still tie the others
/// to them.
/// Equations are summed in order, so the result is deterministic. Returns the parameters and
/// the number of equations whose final residual is within the Huber threshold.
pub fn fit_fields(
    n_photos: usize,
    equations: &[FieldEquation],
    gauge: &[GaugeRow],
    fixed: &[bool],
    huber_px: f64,
    rounds: usize,
    ridge: f64,
) -> (Vec<[f64; FIELD_PARAMS]>, usize) {
    let dim = n_photos * FIELD_PARAMS;
    let mut params = vec![[0.0; FIELD_PARAMS]; n_photos];
    let mut weights = vec![1.0f64; equations.len()];
    if equations.is_empty() || dim == 0 {
        return (params, 0);
    }
    let free = |photo: u32| photo != u32::MAX && !fixed.get(photo as usize).copied().unwrap_or(false);
    let mut gauge_ata = DMatrix::<f64>::zeros(dim, dim);
    for row in gauge {
        for (a, ca) in row.terms.iter().filter(|t| free(t.0)) {
            for (b, cb) in row.terms.iter().filter(|t| free(t.0)) {
                let (oa, ob) = (*a as usize * FIELD_PARAMS, *b as usize * FIELD_PARAMS);
                for i in 0..FIELD_PARAMS {
                    for j in 0..FIELD_PARAMS {
                        gauge_ata[(oa + i, ob + j)] += row.weight * ca[i] * cb[j];
                    }
                }
            }
        }
    }
    for round in 0..rounds.max(1) {
        let mut ata = gauge_ata.clone();
        let mut atb = DVector::<f64>::zeros(dim);
        for (eq, &w) in equations.iter().zip(&weights) {
            for a in 0..2 {
                if !free(eq.photos[a]) {
                    continue;
                }
                let oa = eq.photos[a] as usize * FIELD_PARAMS;
                for i in 0..FIELD_PARAMS {
                    let ci = w * eq.coef[a][i];
                    if ci == 0.0 {
                        continue;
                    }
                    atb[oa + i] += ci * eq.rhs;
                    for b in 0..2 {
                        if !free(eq.photos[b]) {
                            continue;
                        }
                        let ob = eq.photos[b] as usize * FIELD_PARAMS;
                        for j in 0..FIELD_PARAMS {
                            ata[(oa + i, ob + j)] += ci * eq.coef[b][j];
                        }
                    }
                }
            }
        }
        let mean_diag = (0..dim).map(|i| ata[(i, i)]).sum::<f64>() / dim as f64;
        let lambda = ridge * mean_diag.max(1e-12);
        for i in 0..dim {
            ata[(i, i)] += lambda;
        }
        let Some(chol) = ata.cholesky() else { break };
        let x = chol.solve(&atb);
        for (k, p) in params.iter_mut().enumerate() {
            p.copy_from_slice(&x.as_slice()[k * FIELD_PARAMS..(k + 1) * FIELD_PARAMS]);
        }
        if round + 1 < rounds {
            for (eq, w) in equations.iter().zip(weights.iter_mut()) {
                let r = eq.residual(&params).abs();
                *w = if r <= huber_px { 1.0 } else { huber_px / r };
            }
        }
    }
    let inliers = equations.iter().filter(|e| e.residual(&params).abs() <= huber_px).count();
    (params, inliers)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::Rng;

    #[test]
    fn recovers_known_fields_from_pairs_and_silhouettes_despite_outliers() {
        let mut rng = Rng::new(3);
        let n = 4;
        let fields: Vec<PhotoField> = (0..n)
            .map(|_| {
                let mut f = PhotoField::zero(800, 600);
                for p in f.params.iter_mut() {
                    *p = rng.range(-4.0, 4.0);
                }
                f
            })
            .collect();
        let mut eqs = Vec::new();
        for i in 0..4000 {
            let (a, b) = (i % n, (i / n + 1 + i) % n);
            if a == b {
                continue;
            }
            let ua = [rng.range(50.0, 750.0), rng.range(50.0, 550.0)];
            let ub = [rng.range(50.0, 750.0), rng.range(50.0, 550.0)];
            let map = [[1.0 + rng.range(-0.3, 0.3), rng.range(-0.2, 0.2)], [rng.range(-0.2, 0.2), 1.0]];
            let (ea, eb) = (fields[a].eval(ua), fields[b].eval(ub));
            let mut t = [ea[0] - map[0][0] * eb[0] - map[0][1] * eb[1], ea[1] - map[1][0] * eb[0] - map[1][1] * eb[1]];
            if i % 10 == 0 {
                t[0] += 30.0; // a wrong match
            }
            eqs.extend(FieldEquation::pair(a as u32, &fields[a].basis(ua), b as u32, &fields[b].basis(ub), map, t));
        }
        for k in 0..n {
            for j in 0..300 {
                let a = j as f64 * 0.021;
                let u = [400.0 + 300.0 * a.cos(), 300.0 + 250.0 * a.sin()];
                let nrm = [a.cos(), a.sin()];
                let e = fields[k].eval(u);
                eqs.push(FieldEquation::silhouette(k as u32, &fields[k].basis(u), nrm, nrm[0] * e[0] + nrm[1] * e[1]));
            }
        }
        let (params, inliers) = fit_fields(n, &eqs, &[], &[], 1.0, 6, 1e-9);
        assert!(inliers > eqs.len() * 8 / 10);
        for (k, f) in fields.iter().enumerate() {
            let got = PhotoField { params: params[k], ..*f };
            for u in [[100.0, 100.0], [400.0, 300.0], [700.0, 500.0]] {
                let (a, b) = (f.eval(u), got.eval(u));
                assert!((a[0] - b[0]).abs() < 0.1 && (a[1] - b[1]).abs() < 0.1, "photo {k} at {u:?}: {a:?} vs {b:?}");
            }
        }
    }
}
