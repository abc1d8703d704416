//! The texel size from the data: the footprint of a photo pixel on the surface, `depth / focal`
//! in model units, at the finest camera for each point, taken at a low percentile over the
//! points so that one vertex close to a lens does not set it; raised when a texel budget asks.

use crate::camera::Camera;
use crate::error::{Error, Result};

/// At most this many vertices (evenly strided) are measured.
const MAX_SAMPLES: usize = 50_000;

/// The `percentile` (0..1) over the sampled vertices of each vertex's finest pixel footprint
/// (camera-space depth over the larger focal length, over the cameras that have the vertex in
/// front, inside the image, and facing them when its normal is known). `None` when no camera
/// sees any vertex.
pub fn finest_footprint(
    positions: &[[f64; 3]],
    normals: &[[f32; 3]],
    cameras: &[Camera],
    percentile: f64,
) -> Option<f64> {
    let stride = positions.len().div_ceil(MAX_SAMPLES).max(1);
    let mut footprints: Vec<f64> = (0..positions.len())
        .step_by(stride)
        .filter_map(|i| {
            let p = positions[i];
            let n = normals.get(i).copied().unwrap_or([0.0; 3]);
            cameras
                .iter()
                .filter_map(|cam| {
                    let c = cam.to_camera(p);
                    let px = cam.project_camera_point(c)?;
                    if !(px[0] >= 0.0 && px[1] >= 0.0 && px[0] < cam.width as f64 && px[1] < cam.height as f64) {
                        return None;
                    }
                    let centre = cam.camera_from_world.centre();
                    let to_cam = [centre[0] - p[0], centre[1] - p[1], centre[2] - p[2]];
                    let facing = n[0] as f64 * to_cam[0] + n[1] as f64 * to_cam[1] + n[2] as f64 * to_cam[2];
                    if facing < 0.0 {
                        return None;
                    }
                    Some(c[2] / cam.intrinsics.fx.max(cam.intrinsics.fy))
                })
                .min_by(f64::total_cmp)
        })
        .filter(|f| f.is_finite() && *f > 0.0)
        .collect();
    if footprints.is_empty() {
        return None;
    }
    footprints.sort_by(f64::total_cmp);
    let k = ((footprints.len() - 1) as f64 * percentile.clamp(0.0, 1.0)).floor() as usize;
    Some(footprints[k])
}

/// The texel size to use: `explicit` when given, else the finest footprint; then, when
/// `max_texels` is given, raised so that the charts' flattened area (`chart_area`, model units
/// squared) holds at most that many texels. The error names what is missing.
pub fn choose(explicit: Option<f64>, footprint: Option<f64>, chart_area: f64, max_texels: Option<u64>) -> Result<f64> {
    let base = match explicit {
        Some(t) => t,
        None => footprint.ok_or_else(|| {
            Error::invalid_param(
                "texel_size",
                "no camera sees the mesh (no vertex in front of a camera, inside its image and facing it), so the \
                 texel size cannot come from the photos; give it explicitly",
            )
        })?,
    };
    Ok(match max_texels {
        Some(budget) if chart_area / (base * base) > budget as f64 => (chart_area / budget as f64).sqrt(),
        _ => base,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Distortion, Intrinsics, Pose};

    #[test]
    fn the_footprint_is_depth_over_focal_at_the_nearest_camera() {
        // A plane z = 0 of points seen by two cameras straight above at 2 and 4 units.
        let positions: Vec<[f64; 3]> =
            (0..400).map(|i| [((i % 20) as f64 - 10.0) * 0.05, ((i / 20) as f64 - 10.0) * 0.05, 0.0]).collect();
        let normals = vec![[0.0f32, 0.0, 1.0]; positions.len()];
        let cam = |h: f64| {
            let pose = Pose::look_at([0.0, 0.0, h], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
            Camera::new("c", 1000, 1000, Intrinsics::centred(800.0, 1000, 1000), Distortion::None, pose).unwrap()
        };
        let f = finest_footprint(&positions, &normals, &[cam(4.0), cam(2.0)], 0.05).unwrap();
        assert!((f - 2.0 / 800.0).abs() < 1e-9, "{f}");
        // Seen from behind (normals away from the cameras): nothing.
        let away = vec![[0.0f32, 0.0, -1.0]; positions.len()];
        assert!(finest_footprint(&positions, &away, &[cam(2.0)], 0.05).is_none());
        // A budget raises it; an explicit size wins over the footprint.
        assert_eq!(choose(Some(0.1), Some(0.01), 1.0, None).unwrap(), 0.1);
        assert!((choose(None, Some(0.001), 1.0, Some(10_000)).unwrap() - 0.01).abs() < 1e-12);
        assert!(choose(None, None, 1.0, None).is_err());
    }
}
