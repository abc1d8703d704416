//! The mapper's models: choosing the largest, checking how many photos it registered, its mean
//! reprojection error, and writing it out (COLMAP text for photofuse and COLMAP, PLY for the
//! sparse cloud).

use std::path::{Path, PathBuf};

use crate::camera::CameraSet;
use crate::error::{Error, Result};
use crate::io::colmap::read_colmap;
use crate::io::ply::{PlyData, write_ply};
use crate::sfm::colmap_driver::sfm_error;

/// One model the mapper wrote (`sparse/<n>`), as read.
#[derive(Debug, Clone)]
pub struct MapperModel {
    pub dir: PathBuf,
    pub set: CameraSet,
    pub warnings: Vec<String>,
}

impl MapperModel {
    fn n_points(&self) -> usize {
        self.set.points.as_ref().map_or(0, |p| p.cloud.len())
    }
}

/// Reads every model in `sparse_dir` (its numbered subfolders) and returns them largest first:
/// most registered photos, then most points, then the lower folder number. Empty when the
/// mapper wrote none.
pub fn read_models(sparse_dir: &Path) -> Result<Vec<MapperModel>> {
    let mut dirs: Vec<(u64, PathBuf)> = match std::fs::read_dir(sparse_dir) {
        Ok(entries) => entries
            .flatten()
            .filter_map(|e| {
                let n: u64 = e.file_name().to_str()?.parse().ok()?;
                let p = e.path();
                (p.join("cameras.bin").is_file() || p.join("cameras.txt").is_file()).then_some((n, p))
            })
            .collect(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(Error::io(sparse_dir, e)),
    };
    dirs.sort();
    let mut models = Vec::with_capacity(dirs.len());
    for (_, dir) in dirs {
        let (set, warnings) = read_colmap(&dir)?;
        models.push(MapperModel { dir, set, warnings });
    }
    // Stable sort: equal models keep folder order.
    models.sort_by_key(|m| std::cmp::Reverse((m.set.cameras.len(), m.n_points())));
    Ok(models)
}

/// The photos of `all` that `set` registered and those it left out, both in `all`'s order.
pub fn split_registered(all: &[String], set: &CameraSet) -> (Vec<String>, Vec<String>) {
    let names: std::collections::HashSet<&str> = set.cameras.iter().map(|c| c.name.as_str()).collect();
    all.iter().cloned().partition(|n| names.contains(n.as_str()))
}

/// An error when fewer than `min_fraction` of the `total` photos registered: it says how many,
/// and which were left out.
pub fn check_registered(
    registered: usize,
    unregistered: &[String],
    min_fraction: f64,
    images_dir: &Path,
    log_path: &Path,
) -> Result<()> {
    let total = registered + unregistered.len();
    let required = (min_fraction * total as f64).ceil() as usize;
    if registered >= required.max(2) {
        return Ok(());
    }
    Err(sfm_error(
        images_dir,
        format!(
            "SfM registered only {registered} of {total} photos ({} required: min_registered_fraction {min_fraction}); \
             left out: {}. Photos need texture and overlap (each part of the object in three or more photos); \
             COLMAP's output is in {}",
            required.max(2),
            unregistered.join(", "),
            log_path.display()
        ),
    ))
}

/// The mean distance in pixels between each observation of a point and where its camera
/// projects the point (over every observation of every point); `None` without observations.
pub fn mean_reprojection_error(set: &CameraSet) -> Option<f64> {
    let pts = set.points.as_ref()?;
    let (mut sum, mut n) = (0.0, 0usize);
    for (p, track) in pts.cloud.points.iter().zip(&pts.tracks) {
        for &(cam, px) in track {
            if let Some(uv) = set.cameras[cam as usize].project(*p) {
                sum += ((uv[0] - px[0]).powi(2) + (uv[1] - px[1]).powi(2)).sqrt();
                n += 1;
            }
        }
    }
    (n > 0).then(|| sum / n as f64)
}

/// Writes the sparse points (with their colours) as a binary PLY (atomically).
pub fn write_points_ply(path: &Path, set: &CameraSet) -> Result<()> {
    let cloud = set.points.as_ref().map(|p| p.cloud.clone()).unwrap_or_default();
    write_ply(path, &PlyData { cloud, ..Default::default() })
}

/// Moves `from` to `to`, replacing whatever `to` was (a file or a folder).
pub(crate) fn replace_with(from: &Path, to: &Path) -> Result<()> {
    remove_path(to)?;
    std::fs::rename(from, to).map_err(|e| Error::io(to, e))
}

/// Removes a file or folder if it exists.
pub(crate) fn remove_path(p: &Path) -> Result<()> {
    let r = match std::fs::symlink_metadata(p) {
        Ok(m) if m.is_dir() => std::fs::remove_dir_all(p),
        Ok(_) => std::fs::remove_file(p),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    };
    r.map_err(|e| Error::io(p, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, Distortion, Intrinsics, Pose, SfmPoints};
    use crate::cloud::{Colors, PointCloud};
    use crate::io::colmap::{ColmapFormat, write_colmap};

    fn set(n_cams: usize, n_pts: usize) -> CameraSet {
        let cameras: Vec<Camera> = (0..n_cams)
            .map(|i| {
                let pose = Pose::look_at([i as f64, -5.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
                Camera::new(
                    format!("{i:02}.png"),
                    640,
                    480,
                    Intrinsics::centred(600.0, 640, 480),
                    Distortion::SimpleRadial { k: 0.01 },
                    pose,
                )
                .unwrap()
            })
            .collect();
        let points: Vec<[f64; 3]> = (0..n_pts).map(|j| [j as f64 * 0.1, 0.2, -0.1 * j as f64]).collect();
        let tracks = points
            .iter()
            .map(|p| {
                cameras
                    .iter()
                    .enumerate()
                    .map(|(k, c)| {
                        let uv = c.project(*p).unwrap();
                        (k as u32, [uv[0] + 0.3, uv[1] - 0.4])
                    })
                    .collect()
            })
            .collect();
        let colors = Some(Colors::Rgb8(vec![[10, 20, 30]; n_pts]));
        CameraSet { cameras, points: Some(SfmPoints { cloud: PointCloud { points, normals: None, colors }, tracks }) }
    }

    #[test]
    fn the_largest_model_comes_first() {
        let d = tempfile::tempdir().unwrap();
        let sparse = d.path().join("sparse");
        write_colmap(&sparse.join("0"), &set(2, 5), ColmapFormat::Binary).unwrap();
        write_colmap(&sparse.join("1"), &set(4, 3), ColmapFormat::Binary).unwrap();
        write_colmap(&sparse.join("2"), &set(4, 7), ColmapFormat::Binary).unwrap();
        std::fs::create_dir_all(sparse.join("notes")).unwrap();
        let models = read_models(&sparse).unwrap();
        let order: Vec<&str> = models.iter().map(|m| m.dir.file_name().unwrap().to_str().unwrap()).collect();
        assert_eq!(order, ["2", "1", "0"]);
        assert!(read_models(&d.path().join("none")).unwrap().is_empty());
    }

    #[test]
    fn registered_split_and_check() {
        let all: Vec<String> = ["00.png", "01.png", "x.png", "02.png", "y.png"].map(String::from).into();
        let (reg, unreg) = split_registered(&all, &set(3, 1));
        assert_eq!(reg, ["00.png", "01.png", "02.png"]);
        assert_eq!(unreg, ["x.png", "y.png"]);
        let dir = Path::new("/photos");
        let log = Path::new("/work/colmap.log");
        assert!(check_registered(3, &unreg, 0.6, dir, log).is_ok());
        let e = check_registered(3, &unreg, 0.8, dir, log).unwrap_err().to_string();
        assert!(e.contains("registered only 3 of 5 photos (4 required") && e.contains("left out: x.png, y.png"), "{e}");
        assert!(e.starts_with("/photos") && e.contains("/work/colmap.log"), "{e}");
        // One photo is never a model.
        assert!(check_registered(1, &[], 0.0, dir, log).is_err());
    }

    #[test]
    fn reprojection_error_is_the_mean_pixel_distance() {
        let e = mean_reprojection_error(&set(3, 4)).unwrap();
        assert!((e - 0.5).abs() < 1e-9, "{e}");
        assert!(mean_reprojection_error(&CameraSet::default()).is_none());
    }

    #[test]
    fn outputs_replace_whole_and_points_keep_colours() {
        let d = tempfile::tempdir().unwrap();
        let (dir, new) = (d.path().join("model"), d.path().join("new"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("stale.txt"), "old").unwrap();
        write_colmap(&new, &set(2, 3), ColmapFormat::Text).unwrap();
        replace_with(&new, &dir).unwrap();
        assert!(!dir.join("stale.txt").exists() && !new.exists());
        let (back, _) = read_colmap(&dir).unwrap();
        assert_eq!(back.cameras.len(), 2);
        remove_path(&d.path().join("absent")).unwrap();
        let ply = d.path().join("sparse.ply");
        write_points_ply(&ply, &back).unwrap();
        let data = crate::io::ply::read_ply(&ply).unwrap();
        assert_eq!(data.cloud.len(), 3);
        assert!(matches!(data.cloud.colors, Some(Colors::Rgb8(ref c)) if c[0] == [10, 20, 30]));
    }
}
