//! The stopping rule as a pure function of two successive iterates.

use super::params::ConvergenceCriteria;
use super::result::{Criterion, StopReason};
use crate::transform::{Similarity, rotation_angle};

/// One accepted iterate: the transform, where it puts the source centroid, and its energy.
#[derive(Debug, Clone, Copy)]
pub struct Iterate {
    pub transform: Similarity,
    pub moved_centroid: [f64; 3],
    pub energy: f64,
}

/// `Some(reason)` when `curr` is close enough to `prev` to stop. `target_diagonal` makes
/// the translation threshold relative to the target's size.
pub fn check(
    prev: &Iterate,
    curr: &Iterate,
    criteria: &ConvergenceCriteria,
    target_diagonal: f64,
) -> Option<StopReason> {
    let dt = crate::neighbors::distance(&prev.moved_centroid, &curr.moved_centroid) / target_diagonal;
    let dr = rotation_angle(&(curr.transform.rotation * prev.transform.rotation.transpose()));
    let ds = (curr.transform.scale - prev.transform.scale).abs() / prev.transform.scale;
    if dt < criteria.translation_delta && dr < criteria.rotation_delta_rad && ds < criteria.scale_delta {
        return Some(StopReason::Converged(Criterion::ParametersStable));
    }
    if prev.energy > 0.0 {
        let de = (prev.energy - curr.energy).abs() / prev.energy;
        if de < criteria.rmse_relative_change {
            return Some(StopReason::Converged(Criterion::RmseRelativeChange));
        }
    } else if curr.energy == 0.0 {
        return Some(StopReason::Converged(Criterion::RmseRelativeChange));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};

    fn it(angle: f64, scale: f64, shift: f64, energy: f64) -> Iterate {
        Iterate {
            transform: Similarity::new(
                scale,
                Rotation3::from_euler_angles(angle, 0.0, 0.0).into_inner(),
                Vector3::zeros(),
            ),
            moved_centroid: [shift, 0.0, 0.0],
            energy,
        }
    }

    #[test]
    fn each_criterion_does_what_its_name_says() {
        let c = ConvergenceCriteria::default();
        let a = it(0.0, 1.0, 0.0, 1.0);
        assert_eq!(
            check(&a, &it(1e-8, 1.0, 0.0, 0.5), &c, 1.0),
            Some(StopReason::Converged(Criterion::ParametersStable))
        );
        assert_eq!(
            check(&a, &it(1e-3, 1.0, 0.0, 1.0 - 1e-9), &c, 1.0),
            Some(StopReason::Converged(Criterion::RmseRelativeChange))
        );
        assert_eq!(check(&a, &it(1e-3, 1.0, 0.0, 0.5), &c, 1.0), None);
        assert_eq!(check(&a, &it(0.0, 1.01, 0.0, 0.5), &c, 1.0), None);
        // Translation is relative to the target diagonal.
        assert_eq!(check(&a, &it(0.0, 1.0, 1e-3, 0.5), &c, 1.0), None);
        assert!(check(&a, &it(0.0, 1.0, 1e-3, 0.5), &c, 1e6).is_some());
    }
}
