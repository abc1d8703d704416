//! Ground-truth cameras in the format of Strecha et al., "On benchmarking camera calibration and
//! multi-view stereo for high resolution imagery" (CVPR 2008): one `<image>.camera` text file per
//! photo with 9 numbers K (row-major), 3 radial distortion coefficients, 9 numbers R (row-major,
//! camera → world), 3 numbers t (the camera centre in world coordinates) and the image width
//! and height. A world point X is at x_cam = Rᵀ (X − t), so photofuse's `camera_from_world` is
//! (Rᵀ, −Rᵀ t). K's principal point is taken as written.
//!
//! This is an evaluation format (the datasets' ground truth), not a pipeline input; it lives
//! beside the SfM evaluation that uses it.

use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use crate::camera::{Camera, Distortion, Intrinsics, Pose};
use crate::error::{Error, Result};
use crate::io::text::parse_f64;
use crate::transform::{is_rotation, orthonormalize};

/// The suffix of a Strecha camera file: `0000.jpg.camera` belongs to the photo `0000.jpg`.
pub const CAMERA_SUFFIX: &str = ".camera";

/// Reads one `.camera` file. The camera is named after the file without `.camera`. R is
/// re-orthonormalised when it is a rotation to 1e-4 (the files print 6 digits); errors name the
/// file.
pub fn read_strecha_camera(path: &Path) -> Result<Camera> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut values = Vec::with_capacity(26);
    for tok in text.split_whitespace() {
        values.push(parse_f64(tok).ok_or_else(|| Error::parse(path, format!("expected a number, found `{tok}`")))?);
    }
    if values.len() != 26 {
        return Err(Error::parse(
            path,
            format!("{} numbers, 26 expected (K 9, distortion 3, R 9, t 3, width, height)", values.len()),
        ));
    }
    let k = &values[0..9];
    if k[1].abs() > 1e-9 * k[0].abs() || k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
        return Err(Error::Unsupported {
            path: path.to_path_buf(),
            message: format!("K is not [fx 0 cx; 0 fy cy; 0 0 1] (skew or scaling): {k:?}"),
        });
    }
    if values[9..12].iter().any(|&d| d != 0.0) {
        return Err(Error::Unsupported {
            path: path.to_path_buf(),
            message: format!("non-zero radial distortion {:?} (the published images are undistorted)", &values[9..12]),
        });
    }
    let world_from_camera = Matrix3::from_row_slice(&values[12..21]);
    if !is_rotation(&world_from_camera, 1e-4) {
        return Err(Error::parse(path, "R is not a rotation (orthonormal with determinant +1, to 1e-4)"));
    }
    // Exact rotations are kept as they are; rounded ones are snapped to the nearest rotation.
    let rotation = match is_rotation(&world_from_camera, 1e-12) {
        true => world_from_camera.transpose(),
        false => orthonormalize(&world_from_camera).transpose(),
    };
    let centre = Vector3::new(values[21], values[22], values[23]);
    let (w, h) = (values[24], values[25]);
    if !(w >= 1.0 && h >= 1.0 && w.fract() == 0.0 && h.fract() == 0.0 && w <= u32::MAX as f64 && h <= u32::MAX as f64) {
        return Err(Error::parse(path, format!("image size {w} x {h} is not two positive integers")));
    }
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let name = name.strip_suffix(CAMERA_SUFFIX).unwrap_or(&name).to_string();
    Camera::new(
        name,
        w as u32,
        h as u32,
        Intrinsics { fx: k[0], fy: k[4], cx: k[2], cy: k[5] },
        Distortion::None,
        Pose::from_centre(rotation, centre.into()),
    )
    .map_err(|e| Error::parse(path, e.to_string()))
}

/// Reads every `*.camera` file in `dir`, sorted by name.
pub fn read_strecha_folder(dir: &Path) -> Result<Vec<Camera>> {
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.to_string_lossy().ends_with(CAMERA_SUFFIX))
        .collect();
    if paths.is_empty() {
        return Err(Error::parse(dir, "holds no *.camera files"));
    }
    paths.sort();
    paths.iter().map(|p| read_strecha_camera(p)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    // The layout of fountain-P11's 0000.jpg.camera, with made-up numbers.
    const SAMPLE: &str = "2759.48 0 1520.69 \n0 2764.16 1006.81 \n0 0 1 \n0 0 0\n\
                          0 0 1 \n-1 0 0 \n0 -1 0 \n-7.5 2.25 0.5 \n3072 2048\n";

    #[test]
    fn reads_the_format() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("0000.jpg.camera");
        std::fs::write(&p, SAMPLE).unwrap();
        let c = read_strecha_camera(&p).unwrap();
        assert_eq!(c.name, "0000.jpg");
        assert_eq!((c.width, c.height), (3072, 2048));
        assert_eq!(c.intrinsics, Intrinsics { fx: 2759.48, fy: 2764.16, cx: 1520.69, cy: 1006.81 });
        let centre = c.centre();
        assert!((0..3).all(|k| (centre[k] - [-7.5, 2.25, 0.5][k]).abs() < 1e-12), "{centre:?}");
        // R's columns are the camera axes in the world: camera +Z (forward) is world +X here.
        assert_eq!(c.view_direction(), [1.0, 0.0, 0.0]);
        let p_world = [10.0, 2.25, 0.5];
        let uv = c.project(p_world).unwrap();
        assert!((uv[0] - 1520.69).abs() < 1e-9 && (uv[1] - 1006.81).abs() < 1e-9);
        assert_eq!(read_strecha_folder(d.path()).unwrap().len(), 1);
    }

    #[test]
    fn errors_name_the_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.jpg.camera");
        std::fs::write(&p, "1 2 3").unwrap();
        let e = read_strecha_camera(&p).unwrap_err().to_string();
        assert!(e.contains("x.jpg.camera") && e.contains("3 numbers"), "{e}");
        std::fs::write(&p, SAMPLE.replace("0 0 1 \n-1", "0 0 2 \n-1")).unwrap();
        assert!(read_strecha_camera(&p).unwrap_err().to_string().contains("not a rotation"));
        assert!(read_strecha_folder(&d.path().join("none")).is_err());
    }
}
