//! The cameras' frame onto the scan's: none (already there), a given transform, or SICP with
//! automatic coarse alignment of the SfM points, gated on how many of them land on the scan.

use std::time::Instant;

use super::cameras::Cameras;
use super::registration_check::RegistrationCheck;
use super::state::RunState;
use super::{RunConfig, RunProgress};
use crate::camera::CameraSet;
use crate::error::{Error, Result};
use crate::io::ply::PlyData;
use crate::io::transform_json;
use crate::registration::{IcpResult, Stage};
use crate::transform::Similarity;

/// Where the cameras are in the scan's frame, and how that was found.
pub(super) struct Registered {
    pub scan_from_cameras: Similarity,
    /// SICP's result, when SICP found the transform.
    pub registration: Option<IcpResult>,
    /// `SICP with automatic coarse alignment`, `file X` or `none: ...`.
    pub from: String,
    /// The gate's figure: the fraction of SfM points within 1 % of the scan's size of its
    /// surface (SICP only).
    pub near_fraction: Option<f64>,
    /// The SfM points' distances to the scan in its frame (when the cameras came with points).
    pub check: Option<RegistrationCheck>,
    /// The cameras moved into the scan's frame.
    pub aligned: CameraSet,
}

/// Finds `scan_from_cameras`; a SICP result whose SfM points mostly miss the scan is an error
/// with the figures, so a wrong pose never colours the model.
pub(super) fn register_cameras(
    config: &RunConfig,
    scan: &PlyData,
    cameras: &Cameras,
    state: &mut RunState,
    progress: &(dyn Fn(RunProgress) + Sync),
) -> Result<Registered> {
    let t = Instant::now();
    let sfm_points = &cameras.sfm_points;
    let mut near_fraction = None;
    let mut check = None;
    let (scan_from_cameras, registration, from) = if config.cameras_in_scan_frame {
        (Similarity::identity(), None, "none: the cameras are in the scan's frame".to_string())
    } else if let Some(path) = &config.transform {
        (transform_json::read_transform(path)?, None, format!("file {}", path.display()))
    } else {
        if sfm_points.len() < 3 {
            return Err(Error::invalid_param(
                "cameras",
                format!(
                    "{} has {} 3D points, too few to register onto the scan: give --transform or --cameras-in-scan-frame",
                    cameras.path.display(),
                    sfm_points.len()
                ),
            ));
        }
        let r = crate::registration::register_with_progress(
            sfm_points,
            &scan.cloud.points,
            &config.icp,
            None,
            &|s, f| {
                let stage = match s {
                    Stage::Index => "SICP: kd-trees",
                    Stage::Coarse => "SICP: coarse alignment",
                    Stage::Refine => "SICP: refining",
                };
                progress(RunProgress { stage, fraction: f })
            },
        )?;
        // SICP's own fitness uses its adaptive inlier distance, which a wrong pose can inflate;
        // the gate counts the SfM points that land within 1 % of the scan's size of its surface.
        let measured = RegistrationCheck::measure(sfm_points, &scan.cloud.points, &r.target_from_source)?;
        let near = measured.near_fraction();
        check = Some(measured);
        if !(near >= config.min_fitness) {
            return Err(Error::invalid_param(
                "registration",
                format!(
                    "SICP of the {} SfM points onto the scan left {:.1} % of them within 1 % of the scan's size of its \
                     surface (at least {:.1} % required; SICP fitness {:.3}, RMSE {:.4e} in scan units, scale {:.6e}): \
                     the pose is not trustworthy, so nothing was coloured. Give masks (so SfM keeps the object \
                     only), a start pose with --transform, or lower --min-fitness",
                    sfm_points.len(),
                    100.0 * near,
                    100.0 * config.min_fitness,
                    r.fitness,
                    r.rmse,
                    r.target_from_source.scale
                ),
            ));
        }
        near_fraction = Some(near);
        (r.target_from_source, Some(r), "SICP with automatic coarse alignment".to_string())
    };
    // A given transform is measured the same way, for the report (no gate: the user chose it).
    if check.is_none() && !state.tiled() && !sfm_points.is_empty() {
        check = Some(RegistrationCheck::measure(sfm_points, &scan.cloud.points, &scan_from_cameras)?);
    }
    state.times.register = t.elapsed().as_secs_f64();
    let aligned = cameras.set.transformed(&scan_from_cameras);
    Ok(Registered { scan_from_cameras, registration, from, near_fraction, check, aligned })
}
