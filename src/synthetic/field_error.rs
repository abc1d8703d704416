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
