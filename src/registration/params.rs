//! Registration parameters, their defaults and validation.

use crate::error::{Error, Result};

/// When refinement stops (besides the iteration cap). A criterion is met when the change
/// between two successive accepted iterates falls below its threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergenceCriteria {
    /// ||Δt|| of the transformed source centroid, as a fraction of the target's bounding-box diagonal.
    pub translation_delta: f64,
    /// Angle of R_k R_{k-1}ᵀ, in radians.
    pub rotation_delta_rad: f64,
    /// |s_k − s_{k−1}| / s_{k−1}.
    pub scale_delta: f64,
    /// |E_{k−1} − E_k| / E_{k−1} of the robust bidirectional energy.
    pub rmse_relative_change: f64,
}

impl Default for ConvergenceCriteria {
    fn default() -> Self {
        ConvergenceCriteria {
            translation_delta: 1e-6,
            rotation_delta_rad: 1e-6,
            scale_delta: 1e-6,
            rmse_relative_change: 1e-7,
        }
    }
}

/// Parameters of [`super::register`]. Distances are in target units, never squared.
#[derive(Debug, Clone, PartialEq)]
pub struct IcpParams {
    /// Iteration cap of the final refinement.
    pub max_iterations: u32,
    /// Upper bound on the correspondence distance. `None`: automatic, starting from the
    /// clouds' extent and shrinking with the residuals (coarse to fine).
    pub max_correspondence_distance: Option<f64>,
    /// Multiple of the median source-to-target residual beyond which a pair gets no weight
    /// (the Tukey biweight cut-off). Shrinks the correspondence distance as the fit improves.
    pub inlier_multiplier: f64,
    /// Estimate a scale (similarity) or keep it at 1 (rigid).
    pub estimate_scale: bool,
    /// Absolute bounds on the scale. `None`: the start scale divided and multiplied by 4.
    pub scale_bounds: Option<(f64, f64)>,
    /// Add the target-to-source term (Zhu et al.); without it the scale can collapse.
    pub bidirectional: bool,
    /// Finish with point-to-plane Gauss–Newton steps on the target's normals (estimated
    /// from its neighbourhoods); off: closed-form point-to-point SICP throughout.
    pub point_to_plane: bool,
    /// Find the start pose automatically when no initial transform is given.
    pub coarse_alignment: bool,
    /// Points sampled from each cloud per refinement iteration (all when smaller).
    pub max_samples: usize,
    /// Anderson acceleration history length; 0 switches it off.
    pub anderson_depth: usize,
    /// Stopping thresholds.
    pub criteria: ConvergenceCriteria,
}

impl Default for IcpParams {
    fn default() -> Self {
        IcpParams {
            max_iterations: 100,
            max_correspondence_distance: None,
            inlier_multiplier: 3.0,
            estimate_scale: true,
            scale_bounds: None,
            bidirectional: true,
            point_to_plane: true,
            coarse_alignment: true,
            max_samples: 30_000,
            anderson_depth: 5,
            criteria: ConvergenceCriteria::default(),
        }
    }
}

impl IcpParams {
    /// Checks every field; the error names the field.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid_param(name, format!("must be finite and > 0, got {v}")))
            }
        };
        let non_negative = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Error::invalid_param(name, format!("must be finite and >= 0, got {v}")))
            }
        };
        if self.max_iterations == 0 {
            return Err(Error::invalid_param("max_iterations", "must be at least 1"));
        }
        if let Some(d) = self.max_correspondence_distance {
            positive("max_correspondence_distance", d)?;
        }
        positive("inlier_multiplier", self.inlier_multiplier)?;
        if let Some((lo, hi)) = self.scale_bounds {
            positive("scale_bounds.min", lo)?;
            positive("scale_bounds.max", hi)?;
            if lo > hi {
                return Err(Error::invalid_param("scale_bounds", format!("min {lo} exceeds max {hi}")));
            }
        }
        if self.max_samples < 3 {
            return Err(Error::invalid_param("max_samples", format!("must be at least 3, got {}", self.max_samples)));
        }
        if self.anderson_depth > 20 {
            return Err(Error::invalid_param(
                "anderson_depth",
                format!("must be at most 20, got {}", self.anderson_depth),
            ));
        }
        let c = &self.criteria;
        non_negative("criteria.translation_delta", c.translation_delta)?;
        non_negative("criteria.rotation_delta_rad", c.rotation_delta_rad)?;
        non_negative("criteria.scale_delta", c.scale_delta)?;
        non_negative("criteria.rmse_relative_change", c.rmse_relative_change)?;
        Ok(())
    }
}
