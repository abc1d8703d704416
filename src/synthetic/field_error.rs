//! The correction's fitted displacement fields measured against the truth a seeded scene knows.
//!
//! A photo rendered with its exact camera (and, optionally, a smooth warp) and handed to the
//! correction with a disturbed ("given") camera is misregistered by a known field: a surface
//! point the given camera projects to u is shown by the photo at u + t(u), with
//! t(u) = shown(exact camera's pixel) − u. The correction's field for the photo claims
//! f(u) = parametric field + local grid at u (what the re-blend samples). This module computes,
//! per photo and over the points it sees, |f(u) − t(u)| and reports its median and 95th
//! percentile, next to |t(u)| itself (the error with no field at all).

use rayon::prelude::*;

use super::textured::SmoothWarp;
use crate::camera::Camera;
use crate::correction::PhotoCorrection;
use crate::projection::DepthBuffer;
use crate::projection::visibility::visible;

/// One photo's fitted field against the truth, pixels of the photo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldError {
    /// Points the photo sees (and both cameras project inside its frame).
    pub points: usize,
    /// |fitted − true displacement|: median and 95th percentile.
    pub median_px: f64,
    pub p95_px: f64,
    /// |true displacement| (the error with a zero field): median and 95th percentile.
    pub truth_median_px: f64,
    pub truth_p95_px: f64,
}

/// Where the photo shows the point its exact camera projects to `v`: the pixel u with
/// u + w(u) = v (a warped render shows at u what the camera sees at u + w(u)); `v` itself
/// without a warp. Solved by fixed-point iteration (the warp is slow and a few pixels).
pub fn shown_at(v: [f64; 2], warp: Option<&SmoothWarp>, size: [f64; 2]) -> [f64; 2] {
    let Some(w) = warp else { return v };
    let mut u = v;
    for _ in 0..20 {
        let d = w.at(u, size);
        u = [v[0] - d[0], v[1] - d[1]];
    }
    u
}

/// Per photo, the error of the correction's applied field (`corrections[k].field` plus
/// `.local`) against the true displacement, over the points of `points` the exact camera
/// `exact[k]` sees (a depth test against the mesh `faces`, within `tolerance` world units) and
/// both cameras project inside the frame. `warps` holds each photo's render warp (empty: none).
/// Every `step`-th point is used (1: all).
pub fn field_errors(
    (points, faces): (&[[f64; 3]], &[[u32; 3]]),
    exact: &[Camera],
    given: &[Camera],
    warps: &[Option<SmoothWarp>],
    corrections: &[PhotoCorrection],
    tolerance: f64,
    step: usize,
) -> Vec<FieldError> {
    exact
        .par_iter()
        .zip(given)
        .enumerate()
        .map(|(k, (ex, gv))| {
            let depth = DepthBuffer::rasterise_mesh(ex, points, faces);
            let size = [ex.width as f64, ex.height as f64];
            let inside = |u: [f64; 2]| u[0] >= 0.0 && u[1] >= 0.0 && u[0] < size[0] && u[1] < size[1];
            let warp = warps.get(k).and_then(|w| w.as_ref());
            let (mut err, mut truth) = (Vec::new(), Vec::new());
            for p in points.iter().step_by(step.max(1)) {
                let Some((v, _)) = visible(ex, &depth, *p, tolerance) else { continue };
                let Some(u) = gv.project(*p) else { continue };
                let shown = shown_at(v, warp, size);
                if !inside(u) || !inside(shown) {
                    continue;
                }
                let t = [shown[0] - u[0], shown[1] - u[1]];
                let fitted = corrections.get(k).map_or([0.0; 2], |c| {
                    let (a, b) = (c.field.eval(u), c.local.eval(u));
                    [a[0] + b[0], a[1] + b[1]]
                });
                err.push((fitted[0] - t[0]).hypot(fitted[1] - t[1]));
                truth.push(t[0].hypot(t[1]));
            }
            let (median_px, p95_px) = quantiles(&mut err);
            let (truth_median_px, truth_p95_px) = quantiles(&mut truth);
            FieldError { points: err.len(), median_px, p95_px, truth_median_px, truth_p95_px }
        })
        .collect()
}

/// The motion common to all photos: the applied fields' errors (fitted − true displacement) and
/// the true displacements themselves, each fitted over every photo's visible points by one small
/// 3D motion of the object (δ(p) = τ + ω × (p − c) + s (p − c), a similarity; and a general
/// affine δ(p) = τ + A (p − c)) seen through each photo's projection Jacobian. Pixels are RMS
/// over all (photo, point) samples.
///
/// Matches between photos cannot see such a motion; where no absolute cue (an outline) sees it
/// either, the best the correction can do is the cameras' average: the fields' error then is
/// minus the cameras' own common motion, and `from_average_px` (the RMS of the sum of the two
/// fitted motions) is zero. A common error larger than the cameras' own (`error_common_px` above
/// `truth_common_px`) means the gauge sits worse than the average of the given cameras.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommonMotion {
    /// (photo, point) samples.
    pub samples: usize,
    /// RMS of |fitted − true| and of |true|, pixels.
    pub error_rms_px: f64,
    pub truth_rms_px: f64,
    /// RMS of the similarity fitted to the error and to the truth; of their sum (0: the error is
    /// minus the cameras' average), pixels.
    pub error_common_px: f64,
    pub truth_common_px: f64,
    pub from_average_px: f64,
    /// The same with a 3D affine motion.
    pub error_affine_px: f64,
    pub truth_affine_px: f64,
    pub from_average_affine_px: f64,
    /// The similarity's scale fitted to the error and to the truth (relative; 0.001 = 0.1 %).
    pub error_scale: f64,
    pub truth_scale: f64,
    /// RMS of the similarity without its scale (translation and rotation only), fitted to the
    /// error and to the truth, pixels.
    pub error_rigid_px: f64,
    pub truth_rigid_px: f64,
    /// The similarity fitted to the parametric fields' error alone (no local grid), pixels,
    /// and its sum with the truth's.
    pub parametric_common_px: f64,
    pub parametric_from_average_px: f64,
}

/// Samples of [`common_motion`]: per (photo, visible point), the 2 x 3 Jacobian of the given
/// camera's projection, the point, the error and the truth.
struct Sample {
    jac: [[f64; 3]; 2],
    p: [f64; 3],
    err: [f64; 2],
    /// The parametric field's error alone (no local grid).
    param_err: [f64; 2],
    truth: [f64; 2],
}

/// [`CommonMotion`] of the applied fields, over the same points as [`field_errors`].
pub fn common_motion(
    (points, faces): (&[[f64; 3]], &[[u32; 3]]),
    exact: &[Camera],
    given: &[Camera],
    warps: &[Option<SmoothWarp>],
    corrections: &[PhotoCorrection],
    tolerance: f64,
    step: usize,
) -> CommonMotion {
    let n = points.len().max(1) as f64;
    let c = points.iter().fold([0.0; 3], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n, a[2] + p[2] / n]);
    let samples: Vec<Sample> = exact
        .par_iter()
        .zip(given)
        .enumerate()
        .flat_map_iter(|(k, (ex, gv))| {
            let depth = DepthBuffer::rasterise_mesh(ex, points, faces);
            let size = [ex.width as f64, ex.height as f64];
            let inside = |u: [f64; 2]| u[0] >= 0.0 && u[1] >= 0.0 && u[0] < size[0] && u[1] < size[1];
            let warp = warps.get(k).and_then(|w| w.as_ref());
            let mut out = Vec::new();
            for p in points.iter().step_by(step.max(1)) {
                let Some((v, _)) = visible(ex, &depth, *p, tolerance) else { continue };
                let Some(u) = gv.project(*p) else { continue };
                let shown = shown_at(v, warp, size);
                if !inside(u) || !inside(shown) {
                    continue;
                }
                let t = [shown[0] - u[0], shown[1] - u[1]];
                let (param, fitted) = corrections.get(k).map_or(([0.0; 2], [0.0; 2]), |c| {
                    let (a, b) = (c.field.eval(u), c.local.eval(u));
                    (a, [a[0] + b[0], a[1] + b[1]])
                });
                // d(pixel)/d(point) by central differences, a step of about a pixel.
                let dist = gv.centre().iter().zip(p).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
                let eps = dist / gv.intrinsics.fx.abs().max(1e-9);
                let mut jac = [[0.0; 3]; 2];
                let mut ok = true;
                for axis in 0..3 {
                    let (mut a, mut b) = (*p, *p);
                    a[axis] += eps;
                    b[axis] -= eps;
                    match (gv.project(a), gv.project(b)) {
                        (Some(pa), Some(pb)) => {
                            for r in 0..2 {
                                jac[r][axis] = (pa[r] - pb[r]) / (2.0 * eps);
                            }
                        }
                        _ => ok = false,
                    }
                }
                if ok {
                    let (err, param_err) = ([fitted[0] - t[0], fitted[1] - t[1]], [param[0] - t[0], param[1] - t[1]]);
                    out.push(Sample { jac, p: *p, err, param_err, truth: t });
                }
            }
            out
        })
        .collect();
    // The motions' basis at point p: similarity (7) and affine (12) columns, each a 3-vector.
    let basis = |p: [f64; 3], affine: bool| -> Vec<[f64; 3]> {
        let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
        let mut cols = vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        if affine {
            for r in 0..3 {
                for j in 0..3 {
                    let mut v = [0.0; 3];
                    v[r] = d[j];
                    cols.push(v);
                }
            }
        } else {
            // ω × d for the unit axes, then the scale.
            cols.push([0.0, -d[2], d[1]]);
            cols.push([d[2], 0.0, -d[0]]);
            cols.push([-d[1], d[0], 0.0]);
            cols.push(d);
        }
        cols
    };
    // Least squares of the pixel vectors `of` against J · basis; returns the parameters.
    let fit = |of: &dyn Fn(&Sample) -> [f64; 2], affine: bool| -> Vec<f64> {
        let m = if affine { 12 } else { 7 };
        let mut ata = nalgebra::DMatrix::<f64>::zeros(m, m);
        let mut atb = nalgebra::DVector::<f64>::zeros(m);
        for s in &samples {
            let cols = basis(s.p, affine);
            let y = of(s);
            for r in 0..2 {
                let row: Vec<f64> = cols.iter().map(|v| (0..3).map(|a| s.jac[r][a] * v[a]).sum()).collect();
                for i in 0..m {
                    atb[i] += row[i] * y[r];
                    for j in 0..m {
                        ata[(i, j)] += row[i] * row[j];
                    }
                }
            }
        }
        let scale = (0..m).map(|i| ata[(i, i)]).sum::<f64>() / m as f64;
        for i in 0..m {
            ata[(i, i)] += 1e-9 * scale.max(1e-12);
        }
        ata.cholesky().map_or(vec![0.0; m], |ch| ch.solve(&atb).as_slice().to_vec())
    };
    let shown = |s: &Sample, x: &[f64], affine: bool| -> [f64; 2] {
        let cols = basis(s.p, affine);
        let d = cols.iter().zip(x).fold([0.0; 3], |a, (v, w)| [a[0] + w * v[0], a[1] + w * v[1], a[2] + w * v[2]]);
        [0, 1].map(|r| (0..3).map(|a| s.jac[r][a] * d[a]).sum())
    };
    let rms = |f: &dyn Fn(&Sample) -> [f64; 2]| {
        let sum: f64 = samples.iter().map(f).map(|v| v[0] * v[0] + v[1] * v[1]).sum();
        (sum / samples.len().max(1) as f64).sqrt()
    };
    let (err_s, truth_s) = (fit(&|s| s.err, false), fit(&|s| s.truth, false));
    let (err_a, truth_a) = (fit(&|s| s.err, true), fit(&|s| s.truth, true));
    let sum = |a: [f64; 2], b: [f64; 2]| [a[0] + b[0], a[1] + b[1]];
    let param_s = fit(&|s| s.param_err, false);
    let rigid = |x: &[f64]| {
        let mut x = x.to_vec();
        x[6] = 0.0;
        x
    };
    let (err_r, truth_r) = (rigid(&err_s), rigid(&truth_s));
    CommonMotion {
        samples: samples.len(),
        error_rms_px: rms(&|s| s.err),
        truth_rms_px: rms(&|s| s.truth),
        error_common_px: rms(&|s| shown(s, &err_s, false)),
        truth_common_px: rms(&|s| shown(s, &truth_s, false)),
        from_average_px: rms(&|s| sum(shown(s, &err_s, false), shown(s, &truth_s, false))),
        error_affine_px: rms(&|s| shown(s, &err_a, true)),
        truth_affine_px: rms(&|s| shown(s, &truth_a, true)),
        from_average_affine_px: rms(&|s| sum(shown(s, &err_a, true), shown(s, &truth_a, true))),
        error_scale: err_s[6],
        truth_scale: truth_s[6],
        error_rigid_px: rms(&|s| shown(s, &err_r, false)),
        truth_rigid_px: rms(&|s| shown(s, &truth_r, false)),
        parametric_common_px: rms(&|s| shown(s, &param_s, false)),
        parametric_from_average_px: rms(&|s| sum(shown(s, &param_s, false), shown(s, &truth_s, false))),
    }
}

/// (median, 95th percentile) of `v` (NaN when empty).
fn quantiles(v: &mut [f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    v.sort_unstable_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.95))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correction::PhotoField;
    use crate::synthetic::Rng;
    use crate::synthetic::textured::{CameraErrors, disturb_cameras, ring_cameras, vase_mesh};

    #[test]
    fn a_warp_is_inverted_and_a_perfect_field_has_no_error() {
        let mut rng = Rng::new(4);
        let w = SmoothWarp::random(3.0, &mut rng);
        let size = [640.0, 480.0];
        let v = [300.0, 200.0];
        let u = shown_at(v, Some(&w), size);
        let d = w.at(u, size);
        assert!((u[0] + d[0] - v[0]).abs() < 1e-9 && (u[1] + d[1] - v[1]).abs() < 1e-9);
        assert_eq!(shown_at(v, None, size), v);

        // A given camera that only shifts the principal point: the true field is that shift.
        let (points, faces) = vase_mesh(96, 72);
        let exact = ring_cameras(2, 320, 240);
        let mut given = exact.clone();
        for c in &mut given {
            c.intrinsics.cx += 2.5;
            c.intrinsics.cy -= 1.5;
        }
        let fields: Vec<PhotoCorrection> = (0..2)
            .map(|_| {
                let mut f = PhotoField::zero(320, 240);
                f.params[0] = -2.5;
                f.params[3] = 1.5;
                correction_with(f)
            })
            .collect();
        let e = field_errors((&points, &faces), &exact, &given, &[], &fields, 0.01, 1);
        for fe in &e {
            assert!(fe.points > 500, "{fe:?}");
            assert!(fe.median_px < 1e-6 && fe.p95_px < 1e-6, "{fe:?}");
            assert!((fe.truth_median_px - 2.5f64.hypot(1.5)).abs() < 1e-6, "{fe:?}");
        }
        // Zero fields: the error is the misregistration itself.
        let moved = disturb_cameras(&exact, &CameraErrors::default());
        let zero: Vec<PhotoCorrection> = (0..2).map(|_| correction_with(PhotoField::zero(320, 240))).collect();
        for fe in field_errors((&points, &faces), &exact, &moved, &[], &zero, 0.01, 1) {
            assert_eq!(fe.median_px, fe.truth_median_px);
            assert!(fe.truth_median_px > 0.5, "{fe:?}");
        }
    }

    #[test]
    fn a_motion_every_camera_shares_is_common_and_the_zero_field_sits_at_minus_it() {
        // Every given camera sees the world moved by the same small translation: the true
        // displacement is that motion, seen through each photo; zero fields leave minus it.
        let (points, faces) = vase_mesh(96, 72);
        let exact = ring_cameras(6, 320, 240);
        let delta = nalgebra::Vector3::new(0.01, -0.02, 0.015);
        let given: Vec<Camera> = exact
            .iter()
            .map(|c| {
                let mut g = c.clone();
                g.camera_from_world.translation += c.camera_from_world.rotation * delta;
                g
            })
            .collect();
        let zero: Vec<PhotoCorrection> = (0..6).map(|_| correction_with(PhotoField::zero(320, 240))).collect();
        let m = common_motion((&points, &faces), &exact, &given, &[], &zero, 0.01, 2);
        assert!(m.samples > 2000, "{m:?}");
        assert!(m.truth_rms_px > 0.5, "{m:?}");
        // The similarity holds the motion (to the perspective's curvature over a pixel's step).
        assert!((m.truth_common_px - m.truth_rms_px).abs() < 0.02 * m.truth_rms_px, "{m:?}");
        assert!((m.error_common_px - m.truth_common_px).abs() < 1e-9, "{m:?}");
        assert!(m.from_average_px < 1e-9 && m.from_average_affine_px < 1e-9, "{m:?}");
        assert!(m.truth_scale.abs() < 1e-3, "{m:?}");
        // Independent principal-point errors of opposite sign share almost nothing.
        let mut given = exact.clone();
        for (k, c) in given.iter_mut().enumerate() {
            c.intrinsics.cx += if k % 2 == 0 { 2.0 } else { -2.0 };
        }
        let m = common_motion((&points, &faces), &exact, &given, &[], &zero, 0.01, 2);
        assert!((m.truth_rms_px - 2.0).abs() < 1e-6, "{m:?}");
        assert!(m.truth_common_px < 0.5, "{m:?}");
    }

    fn correction_with(field: PhotoField) -> PhotoCorrection {
        PhotoCorrection {
            field,
            fitted: field,
            accepted: true,
            checks: 0,
            check_px: [0.0; 2],
            matches: 0,
            attempted: 0,
            saturated: 0,
            search_px: 0.0,
            silhouette_used: 0,
            silhouette_open_border: 0,
            silhouette_inconsistent: 0,
            local_nodes: 0,
            local: crate::correction::local_field::LocalField::zero(),
            local_spacing_px: 0.0,
            local_accepted: false,
            local_check_px: [0.0; 2],
            local_gauge: 1.0,
            disagreement: 0.0,
            wrong_pose: false,
            pose: crate::correction::pose_check::PoseEvidence::default(),
            sfm_support: None,
            weak_support: false,
        }
    }
}
