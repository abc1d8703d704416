//! Photo and mask discovery: where each camera's photo is (as the camera file names it, in a
//! folder, or in a list) and the mask file of a photo.

use std::path::{Path, PathBuf};

use crate::camera::CameraSet;
use crate::error::{Error, Result};

/// Where each camera's photo is.
#[derive(Debug, Clone)]
pub enum ImageSource {
    /// As the camera file names it, relative to the camera file's folder.
    FromCameras,
    /// In this folder, by the file name the camera file gives.
    Folder(PathBuf),
    /// One path per line, in camera order (relative to the list's folder).
    List(PathBuf),
}

/// The photo path of each camera.
pub fn photo_paths(cameras: &CameraSet, cameras_path: &Path, images: &ImageSource) -> Result<Vec<PathBuf>> {
    let camera_dir = if cameras_path.is_dir() { cameras_path.to_path_buf() } else { parent(cameras_path) };
    match images {
        ImageSource::FromCameras => {
            Ok(cameras.cameras.iter().map(|c| crate::io::text::resolve_image_path(&camera_dir, &c.name)).collect())
        }
        ImageSource::Folder(dir) => {
            Ok(cameras.cameras.iter().map(|c| dir.join(Path::new(&c.name).file_name().unwrap_or_default())).collect())
        }
        ImageSource::List(list) => {
            let text = std::fs::read_to_string(list).map_err(|e| Error::io(list, e))?;
            let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
            if lines.len() != cameras.cameras.len() {
                return Err(Error::parse(
                    list,
                    format!("{} images listed for {} cameras", lines.len(), cameras.cameras.len()),
                ));
            }
            let dir = parent(list);
            Ok(lines.iter().map(|l| dir.join(l.split_whitespace().next().unwrap_or(l))).collect())
        }
    }
}

fn parent(p: &Path) -> PathBuf {
    p.parent().map(Path::to_path_buf).unwrap_or_default()
}

/// The mask file for a photo: the first file in `dir` whose stem is the photo's stem.
pub fn mask_path(dir: &Path, photo: &Path) -> Result<PathBuf> {
    let stem = photo.file_stem().unwrap_or_default();
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut hits: Vec<PathBuf> = entries.flatten().map(|e| e.path()).filter(|p| p.file_stem() == Some(stem)).collect();
    hits.sort();
    hits.into_iter().next().ok_or_else(|| {
        Error::parse(
            dir,
            format!("no mask for photo {} (expected a file named {}.*)", photo.display(), stem.to_string_lossy()),
        )
    })
}
