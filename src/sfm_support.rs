//! How well SfM supports each camera: the triangulated points whose track includes it. A camera
//! COLMAP registered from a fraction of the observations the others have is the one whose pose
//! is most likely wrong (a photo placed 1.3 m and 63° off had 117 against about 1,000); the
//! colour check decides what is left out, this names the weak support beside it.
//! A leaf below `sfm`, the pipeline and the correction (it needs only the camera set), so the
//! correction's wrong-pose check reads it without importing `sfm`.

use crate::camera::CameraSet;

/// A camera is weakly supported below this fraction of the median support.
pub const WEAK_FRACTION: f64 = 0.2;

/// Per camera, the observations of triangulated points it has; `None` when the set carries no
/// SfM points (cameras imported without them).
pub fn observations_per_camera(set: &CameraSet) -> Option<Vec<usize>> {
    let points = set.points.as_ref()?;
    let mut count = vec![0usize; set.cameras.len()];
    for track in &points.tracks {
        for &(camera, _) in track {
            if let Some(c) = count.get_mut(camera as usize) {
                *c += 1;
            }
        }
    }
    Some(count)
}

/// The cameras whose support is below [`WEAK_FRACTION`] of the median over all cameras, with
/// that median; none with fewer than four cameras (no median to speak of).
pub fn weakly_supported(support: &[usize]) -> (Vec<usize>, usize) {
    if support.len() < 4 {
        return (Vec::new(), 0);
    }
    let mut sorted = support.to_vec();
    sorted.sort_unstable();
    let median = sorted[sorted.len() / 2];
    let weak = support
        .iter()
        .enumerate()
        .filter(|(_, s)| (**s as f64) < WEAK_FRACTION * median as f64)
        .map(|(k, _)| k)
        .collect();
    (weak, median)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::SfmPoints;
    use crate::cloud::PointCloud;

    #[test]
    fn counts_track_entries_and_names_only_the_camera_far_below_the_median() {
        let cameras = crate::synthetic::textured::ring_cameras(6, 64, 48);
        // Camera k sees 100 + 10 k points, except camera 4, which sees 15.
        let mut tracks = Vec::new();
        for k in 0..6u32 {
            let n = if k == 4 { 15 } else { 100 + 10 * k as usize };
            for j in 0..n {
                tracks.push(vec![(k, [j as f64, 1.0]), ((k + 1) % 6, [2.0, 3.0])]);
            }
        }
        let n = tracks.len();
        let set = CameraSet {
            cameras,
            points: Some(SfmPoints { cloud: PointCloud::from_points(vec![[0.0, 0.0, 1.0]; n]), tracks }),
        };
        let support = observations_per_camera(&set).unwrap();
        // Own tracks plus the previous camera's (each track also names the next camera).
        assert_eq!(support, vec![100 + 150, 110 + 100, 120 + 110, 130 + 120, 15 + 130, 150 + 15]);
        assert_eq!(weakly_supported(&support).0, Vec::<usize>::new());
        let mut thin = support.clone();
        thin[4] = 20;
        let (weak, median) = weakly_supported(&thin);
        assert_eq!((weak, median), (vec![4], 230));
        assert!(observations_per_camera(&CameraSet { cameras: set.cameras.clone(), points: None }).is_none());
        assert!(weakly_supported(&[1, 500, 500]).0.is_empty());
    }
}
