//! `pf_register`: SICP through the C ABI.

use super::points::{pf_points, read_points};
use super::status::pf_status;
use super::{FfiError, boundary, non_null};
use crate::registration::{ConvergenceCriteria, Criterion, IcpParams, IcpResult, StopReason, register};
use crate::transform::Similarity;

/// Why refinement stopped.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum pf_stop_reason {
    /// Every parameter change fell below its threshold.
    ConvergedParameters = 1,
    /// The relative energy change fell below its threshold.
    ConvergedRmse = 2,
    /// The iteration cap was reached (not an error).
    MaxIterations = 3,
}

/// A similarity x' = scale * rotation * x + translation; `rotation` is row-major.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct pf_similarity {
    pub scale: f64,
    pub rotation: [f64; 9],
    pub translation: [f64; 3],
}

/// Registration parameters; start from `pf_icp_params_default()`. Distances are in target
/// units and not squared; 0 means automatic where noted.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct pf_icp_params {
    /// Iteration cap of the refinement (≥ 1).
    pub max_iterations: u32,
    /// Upper bound on the correspondence distance; 0: automatic (coarse to fine).
    pub max_correspondence_distance: f64,
    /// Inlier cut-off as a multiple of the median residual (> 0).
    pub inlier_multiplier: f64,
    /// Estimate a scale (true) or keep the start scale (false).
    pub estimate_scale: bool,
    /// Both 0: automatic bounds (start scale ÷ and × 4); otherwise 0 < min ≤ max.
    pub scale_min: f64,
    pub scale_max: f64,
    /// Add the target-to-source term (Zhu et al.).
    pub bidirectional: bool,
    /// Finish with point-to-plane steps on the target's normals.
    pub point_to_plane: bool,
    /// Search the start pose when no initial transform is given.
    pub coarse_alignment: bool,
    /// Points sampled from each cloud per iteration (≥ 3).
    pub max_samples: usize,
    /// Anderson acceleration history (0 = off, ≤ 20).
    pub anderson_depth: u32,
    /// Convergence: translation change as a fraction of the target's diagonal.
    pub translation_delta: f64,
    /// Convergence: rotation change in radians.
    pub rotation_delta_rad: f64,
    /// Convergence: relative scale change.
    pub scale_delta: f64,
    /// Convergence: relative change of the robust energy.
    pub rmse_relative_change: f64,
}

/// The outcome of `pf_register`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct pf_icp_result {
    /// Maps source points into the target frame.
    pub target_from_source: pf_similarity,
    /// The same as a row-major 4x4 homogeneous matrix (top-left block scale * rotation).
    pub matrix: [f64; 16],
    /// RMS distance of inlier source points to the target, in target units.
    pub rmse: f64,
    /// Fraction of source points with an inlier partner.
    pub fitness: f64,
    pub n_correspondences: usize,
    pub iterations: u32,
    /// A `pf_stop_reason` value.
    pub stop_reason: u32,
    /// The final inlier distance, in target units.
    pub inlier_distance: f64,
    /// The scale ended on one of its bounds.
    pub scale_at_bound: bool,
}

impl From<&IcpParams> for pf_icp_params {
    fn from(p: &IcpParams) -> Self {
        let (scale_min, scale_max) = p.scale_bounds.unwrap_or((0.0, 0.0));
        pf_icp_params {
            max_iterations: p.max_iterations,
            max_correspondence_distance: p.max_correspondence_distance.unwrap_or(0.0),
            inlier_multiplier: p.inlier_multiplier,
            estimate_scale: p.estimate_scale,
            scale_min,
            scale_max,
            bidirectional: p.bidirectional,
            point_to_plane: p.point_to_plane,
            coarse_alignment: p.coarse_alignment,
            max_samples: p.max_samples,
            anderson_depth: p.anderson_depth as u32,
            translation_delta: p.criteria.translation_delta,
            rotation_delta_rad: p.criteria.rotation_delta_rad,
            scale_delta: p.criteria.scale_delta,
            rmse_relative_change: p.criteria.rmse_relative_change,
        }
    }
}

impl TryFrom<&pf_icp_params> for IcpParams {
    type Error = FfiError;
    fn try_from(p: &pf_icp_params) -> Result<Self, FfiError> {
        let scale_bounds = match (p.scale_min, p.scale_max) {
            (lo, hi) if lo == 0.0 && hi == 0.0 => None,
            (lo, hi) => Some((lo, hi)),
        };
        let max_correspondence_distance =
            (p.max_correspondence_distance != 0.0).then_some(p.max_correspondence_distance);
        let params = IcpParams {
            max_iterations: p.max_iterations,
            max_correspondence_distance,
            inlier_multiplier: p.inlier_multiplier,
            estimate_scale: p.estimate_scale,
            scale_bounds,
            bidirectional: p.bidirectional,
            point_to_plane: p.point_to_plane,
            coarse_alignment: p.coarse_alignment,
            max_samples: p.max_samples,
            anderson_depth: p.anderson_depth as usize,
            criteria: ConvergenceCriteria {
                translation_delta: p.translation_delta,
                rotation_delta_rad: p.rotation_delta_rad,
                scale_delta: p.scale_delta,
                rmse_relative_change: p.rmse_relative_change,
            },
        };
        params.validate()?;
        Ok(params)
    }
}

impl From<&Similarity> for pf_similarity {
    fn from(t: &Similarity) -> Self {
        let r = t.rotation_rows();
        pf_similarity {
            scale: t.scale,
            rotation: [r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2]],
            translation: [t.translation.x, t.translation.y, t.translation.z],
        }
    }
}

impl TryFrom<&pf_similarity> for Similarity {
    type Error = FfiError;
    fn try_from(s: &pf_similarity) -> Result<Self, FfiError> {
        let r = &s.rotation;
        Similarity::from_parts_row_major(
            s.scale,
            &[[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]],
            &s.translation,
        )
        .ok_or_else(|| {
            FfiError::Invalid(
                "`initial`: scale must be finite and > 0, rotation orthonormal with det +1 (1e-6), translation finite"
                    .into(),
            )
        })
    }
}

impl From<&IcpResult> for pf_icp_result {
    fn from(r: &IcpResult) -> Self {
        pf_icp_result {
            target_from_source: (&r.target_from_source).into(),
            matrix: r.target_from_source.to_row_major_4x4(),
            rmse: r.rmse,
            fitness: r.fitness,
            n_correspondences: r.n_correspondences,
            iterations: r.iterations,
            stop_reason: match r.stop_reason {
                StopReason::Converged(Criterion::ParametersStable) => pf_stop_reason::ConvergedParameters as u32,
                StopReason::Converged(Criterion::RmseRelativeChange) => pf_stop_reason::ConvergedRmse as u32,
                StopReason::MaxIterations => pf_stop_reason::MaxIterations as u32,
            },
            inlier_distance: r.inlier_distance,
            scale_at_bound: r.scale_at_bound,
        }
    }
}

/// The default parameters (automatic distances, scale bounds and coarse alignment).
#[unsafe(no_mangle)]
pub extern "C" fn pf_icp_params_default() -> pf_icp_params {
    (&IcpParams::default()).into()
}

/// Registers `source` onto `target` and writes `target_from_source` and its figures to
/// `out_result` (only on success). `params` may be NULL for the defaults. `initial` may be
/// NULL; when given, refinement starts there and the coarse search is skipped.
///
/// # Safety
/// Every non-NULL pointer must be valid for the call; point data as `pf_points` states.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_register(
    source: *const pf_points,
    target: *const pf_points,
    params: *const pf_icp_params,
    initial: *const pf_similarity,
    out_result: *mut pf_icp_result,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let (source, target) = unsafe { (non_null(source, "source")?, non_null(target, "target")?) };
        if out_result.is_null() {
            return Err(FfiError::Null("out_result"));
        }
        let params = match unsafe { params.as_ref() } {
            Some(p) => IcpParams::try_from(p)?,
            None => IcpParams::default(),
        };
        let initial = match unsafe { initial.as_ref() } {
            Some(s) => Some(Similarity::try_from(s)?),
            None => None,
        };
        let source = unsafe { read_points(source, "source")? };
        let target = unsafe { read_points(target, "target")? };
        let result = register(&source, &target, &params, initial.as_ref())?;
        // SAFETY: checked non-NULL above; written only on success.
        unsafe { out_result.write((&result).into()) };
        Ok(())
    })
}
