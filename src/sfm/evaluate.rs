//! How close recovered cameras are to ground truth: the similarity that best maps the recovered
//! camera centres onto the true ones (closed form, Umeyama with scale), then per camera the
//! rotation error (degrees) and the position error (in ground-truth units, and as a percentage
//! of the rig size: the largest distance between two true camera centres).
//!
//! When the centres lie nearly on a line (a photographer walking past a façade), the centres fix
//! the alignment's rotation about that line poorly, and a common tilt of every camera is then
//! the alignment's, not the SfM's. [`CameraError::orientation_deg`] is free of it: the rotation
//! error after the world rotation that best maps the recovered orientations onto the true ones
//! (the chordal mean of R_recᵀ R_true). [`Evaluation::centre_spread`] says how line-like the
//! centres are.

use std::collections::HashMap;

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::registration::estimate::PairSums;
use crate::transform::{Similarity, orthonormalize, rotation_angle};
use nalgebra::{Matrix3, Vector3};

/// The errors of one recovered camera after the alignment.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraError {
    pub name: String,
    /// Angle of R_aligned · R_trueᵀ (world → camera rotations) after the centre alignment,
    /// degrees.
    pub rotation_deg: f64,
    /// The same angle after aligning the orientations instead (see the module docs), degrees.
    pub orientation_deg: f64,
    /// Distance between the aligned and the true centre, ground-truth units.
    pub position: f64,
    /// [`CameraError::position`] as a percentage of [`Evaluation::rig_size`].
    pub position_pct: f64,
    /// Relative error of the mean focal length (fx + fy)/2, percent (signed).
    pub focal_pct: f64,
}

/// The comparison of a recovered camera set with the truth.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// Maps the recovered frame into the ground truth's (x_truth = s R x_recovered + t).
    pub truth_from_recovered: Similarity,
    /// One entry per true camera that was recovered, in the truth's order.
    pub cameras: Vec<CameraError>,
    /// True cameras with no recovered camera of the same name.
    pub missing: Vec<String>,
    /// The largest distance between two true centres of the matched cameras.
    pub rig_size: f64,
    /// Standard deviations of the true centres along their principal axes, largest first
    /// (the third near 0: the centres lie in a plane; the second too: on a line).
    pub centre_spread: [f64; 3],
    /// The angle between the centre alignment's rotation and the orientation alignment's,
    /// degrees: the part of [`CameraError::rotation_deg`] common to every camera.
    pub alignment_disagreement_deg: f64,
}

/// Summary figures over the cameras.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSummary {
    pub mean: f64,
    pub median: f64,
    pub max: f64,
}

fn summary(mut v: Vec<f64>) -> ErrorSummary {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) };
    ErrorSummary { mean: v.iter().sum::<f64>() / n as f64, median, max: v[n - 1] }
}

impl Evaluation {
    pub fn rotation_deg(&self) -> ErrorSummary {
        summary(self.cameras.iter().map(|c| c.rotation_deg).collect())
    }

    pub fn orientation_deg(&self) -> ErrorSummary {
        summary(self.cameras.iter().map(|c| c.orientation_deg).collect())
    }

    pub fn position(&self) -> ErrorSummary {
        summary(self.cameras.iter().map(|c| c.position).collect())
    }

    pub fn position_pct(&self) -> ErrorSummary {
        summary(self.cameras.iter().map(|c| c.position_pct).collect())
    }

    pub fn focal_pct(&self) -> ErrorSummary {
        summary(self.cameras.iter().map(|c| c.focal_pct.abs()).collect())
    }

    /// A plain-text report: one line per camera, then the summaries (`unit` names the
    /// ground truth's length unit, e.g. "m").
    pub fn report(&self, unit: &str) -> String {
        let mut out = format!(
            "{:<24} {:>10} {:>10} {:>14} {:>10} {:>10}\n",
            "camera", "rot (deg)", "orient (deg)", "pos", "pos (%)", "f (%)"
        );
        for c in &self.cameras {
            out += &format!(
                "{:<24} {:>10.4} {:>10.4} {:>12.4} {unit:<1} {:>10.3} {:>+10.3}\n",
                c.name, c.rotation_deg, c.orientation_deg, c.position, c.position_pct, c.focal_pct
            );
        }
        let (r, p, q, f) = (self.rotation_deg(), self.position(), self.position_pct(), self.focal_pct());
        out += &format!(
            "{} of {} cameras matched{}; rig size {:.4} {unit} (largest distance between true centres), \
             scale truth/recovered {:.6}\n",
            self.cameras.len(),
            self.cameras.len() + self.missing.len(),
            if self.missing.is_empty() { String::new() } else { format!(" (missing: {})", self.missing.join(", ")) },
            self.rig_size,
            self.truth_from_recovered.scale
        );
        let o = self.orientation_deg();
        let sp = self.centre_spread;
        out += &format!(
            "true centres spread (principal std devs) {:.4}, {:.4}, {:.4} {unit}; the centre and orientation \
             alignments differ by {:.4} deg\n",
            sp[0], sp[1], sp[2], self.alignment_disagreement_deg
        );
        out += &format!(
            "rotation error (centre alignment): mean {:.4} deg, median {:.4}, max {:.4}\n",
            r.mean, r.median, r.max
        );
        out += &format!(
            "rotation error (orientation alignment): mean {:.4} deg, median {:.4}, max {:.4}\n",
            o.mean, o.median, o.max
        );
        out += &format!(
            "position error: mean {:.4} {unit} ({:.3} %), median {:.4} {unit} ({:.3} %), max {:.4} {unit} ({:.3} %)\n",
            p.mean, q.mean, p.median, q.median, p.max, q.max
        );
        out += &format!("focal length error: mean |{:.3}| %, max |{:.3}| %\n", f.mean, f.max);
        out
    }
}

/// Matches `recovered` to `truth` by camera name, aligns the recovered centres to the true ones
/// by a similarity, and measures each camera. Needs at least three matched cameras whose true
/// centres are not all on one line; errors say how many matched.
pub fn evaluate_cameras(recovered: &[Camera], truth: &[Camera]) -> Result<Evaluation> {
    let by_name: HashMap<&str, &Camera> = recovered.iter().map(|c| (c.name.as_str(), c)).collect();
    let mut pairs = Vec::new();
    let mut missing = Vec::new();
    for t in truth {
        match by_name.get(t.name.as_str()) {
            Some(r) => pairs.push((*r, t)),
            None => missing.push(t.name.clone()),
        }
    }
    if pairs.len() < 3 {
        return Err(Error::invalid_param(
            "recovered",
            format!(
                "{} of the {} true cameras have a recovered camera of the same name; at least 3 needed",
                pairs.len(),
                truth.len()
            ),
        ));
    }
    let centroid = |cs: Vec<[f64; 3]>| crate::cloud::centroid_of(&cs).expect("non-empty");
    let rec_c: Vec<[f64; 3]> = pairs.iter().map(|(r, _)| r.centre()).collect();
    let true_c: Vec<[f64; 3]> = pairs.iter().map(|(_, t)| t.centre()).collect();
    crate::cloud::validate_spread(&true_c, "true camera centres")?;
    let mut sums = PairSums::with_origins(centroid(rec_c.clone()), centroid(true_c.clone()));
    for (p, q) in rec_c.iter().zip(&true_c) {
        sums.add(p, q, 1.0);
    }
    let truth_from_recovered = sums.solve(Some((0.0, f64::INFINITY))).ok_or_else(|| Error::DegenerateCloud {
        what: "recovered camera centres".into(),
        reason: "all at one place".into(),
    })?;
    let mut rig_size = 0.0f64;
    for (i, a) in true_c.iter().enumerate() {
        for b in &true_c[i + 1..] {
            rig_size = rig_size.max(dist(a, b));
        }
    }
    // Aligned orientations are R_rec Xᵀ (Camera::transformed); the best X: R_rec Xᵀ ≈ R_true.
    let mut sum = Matrix3::zeros();
    for (r, t) in &pairs {
        sum += r.camera_from_world.rotation.transpose() * t.camera_from_world.rotation;
    }
    let x_t = orthonormalize(&sum);
    let alignment_disagreement_deg = rotation_angle(&(truth_from_recovered.rotation * x_t)).to_degrees();
    let cameras = pairs
        .iter()
        .map(|(r, t)| {
            let aligned = r.transformed(&truth_from_recovered);
            let d = aligned.camera_from_world.rotation * t.camera_from_world.rotation.transpose();
            let o = r.camera_from_world.rotation * x_t * t.camera_from_world.rotation.transpose();
            let position = dist(&aligned.centre(), &t.centre());
            let f = |c: &Camera| 0.5 * (c.intrinsics.fx + c.intrinsics.fy);
            CameraError {
                name: t.name.clone(),
                rotation_deg: rotation_angle(&d).to_degrees(),
                orientation_deg: rotation_angle(&o).to_degrees(),
                position,
                position_pct: 100.0 * position / rig_size,
                focal_pct: 100.0 * (f(r) / f(t) - 1.0),
            }
        })
        .collect();
    Ok(Evaluation {
        truth_from_recovered,
        cameras,
        missing,
        rig_size,
        centre_spread: principal_spread(&true_c),
        alignment_disagreement_deg,
    })
}

fn principal_spread(points: &[[f64; 3]]) -> [f64; 3] {
    let c = crate::cloud::centroid_of(points).unwrap_or([0.0; 3]);
    let mut cov = Matrix3::<f64>::zeros();
    for p in points {
        let d = Vector3::new(p[0] - c[0], p[1] - c[1], p[2] - c[2]);
        cov += d * d.transpose();
    }
    cov /= points.len().max(1) as f64;
    let mut ev: Vec<f64> = cov.symmetric_eigenvalues().iter().map(|v| v.max(0.0).sqrt()).collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    [ev[0], ev[1], ev[2]]
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Distortion, Intrinsics, Pose};
    use nalgebra::{Rotation3, Vector3};

    fn rig() -> Vec<Camera> {
        (0..6)
            .map(|i| {
                let a = i as f64 * 0.4;
                let pose =
                    Pose::look_at([5.0 * a.cos(), 5.0 * a.sin(), 1.0 + 0.1 * i as f64], [0.0; 3], [0.0, 0.0, 1.0]);
                Camera::new(format!("{i}.jpg"), 640, 480, Intrinsics::centred(500.0, 640, 480), Distortion::None, pose)
                    .unwrap()
            })
            .collect()
    }

    #[test]
    fn a_similar_copy_has_no_error() {
        let truth = rig();
        let moved =
            Similarity::new(0.37, Rotation3::from_euler_angles(0.3, -2.0, 1.1).into(), Vector3::new(4.0, 2.0, -9.0));
        let recovered: Vec<Camera> = truth.iter().rev().map(|c| c.transformed(&moved)).collect();
        let e = evaluate_cameras(&recovered, &truth).unwrap();
        assert!(e.missing.is_empty());
        assert!(e.rotation_deg().max < 1e-9 && e.position().max < 1e-9, "{:?}", e.cameras);
        assert!(e.orientation_deg().max < 1e-9 && e.alignment_disagreement_deg < 1e-9);
        let sp = e.centre_spread;
        assert!(sp[0] >= sp[1] && sp[1] >= sp[2] && sp[1] > 0.5, "{sp:?}");
        assert!(e.report("m").contains("6 of 6 cameras matched"), "{}", e.report("m"));
        assert!((e.truth_from_recovered.scale - 1.0 / 0.37).abs() < 1e-9);
        assert_eq!(e.cameras[0].name, "0.jpg");
    }

    #[test]
    fn errors_are_measured() {
        let truth = rig();
        let mut recovered = truth.clone();
        // Turn one camera by 2 degrees about its own centre and drop another.
        let c = recovered[2].centre();
        let turn = Rotation3::from_axis_angle(&Vector3::y_axis(), 2f64.to_radians()).into_inner();
        recovered[2].camera_from_world = Pose::from_centre(turn * recovered[2].camera_from_world.rotation, c);
        recovered[3].intrinsics.fx = 510.0;
        recovered[3].intrinsics.fy = 510.0;
        recovered.remove(5);
        let e = evaluate_cameras(&recovered, &truth).unwrap();
        assert_eq!(e.missing, ["5.jpg"]);
        assert!((e.cameras[2].rotation_deg - 2.0).abs() < 1e-9);
        // One turned camera pulls the orientation alignment by about a fifth of its turn.
        assert!(e.cameras[2].orientation_deg > 1.5 && e.cameras[2].orientation_deg < 2.0);
        assert!(e.cameras[1].rotation_deg < 1e-9 && e.position().max < 1e-9);
        assert!((e.cameras[3].focal_pct - 2.0).abs() < 1e-9);
        let far = truth[0].centre();
        let near = truth[4].centre();
        assert!((e.rig_size - dist(&far, &near)).abs() < 1e-9, "{}", e.rig_size);
    }

    #[test]
    fn too_few_matches_is_an_error() {
        let truth = rig();
        let e = evaluate_cameras(&truth[..2], &truth).unwrap_err().to_string();
        assert!(e.contains("2 of the 6 true cameras") && e.contains("at least 3"), "{e}");
    }
}
