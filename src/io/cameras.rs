//! Camera files of every supported format behind one pair of functions.
//!
//! [`read_camera_set`] chooses the format from the path:
//! - a folder holding `cameras.bin` or `cameras.txt`: a COLMAP model ([`crate::io::colmap`]);
//! - a file ending in `.out`: a Bundler v0.3 file ([`crate::io::bundler`]); the image list is
//!   the first of these that exists, in the same folder: `<prefix>.list.txt` when the file is
//!   named `<prefix>.bundle.out` (what `colmap model_converter --output_type Bundler` writes),
//!   `<stem>.list.txt` (for `bundle.rd.out`: `bundle.rd.list.txt`), then `list.txt`; image
//!   sizes are read from the images' headers;
//! - a file ending in `.mlp` or `.mlb`: a MeshLab project ([`crate::io::mlp`]); its rasters become
//!   the cameras, its meshes are ignored.
//!
//! [`write_camera_set`] uses the same rules: `.out` writes Bundler, with the list at
//! [`bundler_list_path`]; `.mlp` writes a MeshLab project with one raster per camera and no
//! meshes; any other path is a COLMAP model folder (created if missing), written as binary
//! when the folder's name ends with `_bin` and as text otherwise ([`crate::io::colmap::write_colmap`]
//! takes the format explicitly).

use std::path::{Path, PathBuf};

use crate::camera::CameraSet;
use crate::error::{Error, Result};
use crate::io::bundler::{read_bundler, write_bundler};
use crate::io::colmap::{ColmapFormat, read_colmap, write_colmap};
use crate::io::mlp::{MlpProject, read_mlp, write_mlp};

/// Reads cameras (and SfM points, where the format has them) from `path`, choosing the format
/// as the module docs say. Returns the set and warnings (skipped cameras, ignored attributes).
pub fn read_camera_set(path: &Path) -> Result<(CameraSet, Vec<String>)> {
    if path.is_dir() {
        if !path.join("cameras.bin").is_file() && !path.join("cameras.txt").is_file() {
            return Err(Error::Unsupported {
                path: path.to_path_buf(),
                message: "folder holds neither cameras.bin nor cameras.txt (not a COLMAP model)".into(),
            });
        }
        return read_colmap(path);
    }
    match extension(path).as_deref() {
        Some("out") => {
            let list = find_bundler_list(path)?;
            read_bundler(path, &list, None)
        }
        Some("mlp") | Some("mlb") => {
            let (project, warnings) = read_mlp(path)?;
            Ok((CameraSet { cameras: project.rasters.into_iter().map(|r| r.camera).collect(), points: None }, warnings))
        }
        _ if !path.exists() => Err(Error::io(path, std::io::Error::from(std::io::ErrorKind::NotFound))),
        _ => Err(Error::Unsupported {
            path: path.to_path_buf(),
            message: "not a camera file: expected a COLMAP model folder, a Bundler .out or a MeshLab .mlp".into(),
        }),
    }
}

/// Writes `set` to `path` in the format the path names (see the module docs).
pub fn write_camera_set(path: &Path, set: &CameraSet) -> Result<()> {
    match extension(path).as_deref() {
        Some("out") => write_bundler(path, &bundler_list_path(path), set),
        Some("mlp") => write_mlp(path, &MlpProject::from_cameras(set)),
        Some("mlb") => Err(Error::Unsupported {
            path: path.to_path_buf(),
            message: "photofuse writes MeshLab projects as text (.mlp), not binary (.mlb)".into(),
        }),
        Some(ext) if !path.is_dir() => Err(Error::Unsupported {
            path: path.to_path_buf(),
            message: format!(
                "unknown camera file extension `.{ext}`: use .out (Bundler), .mlp (MeshLab) or a folder (COLMAP)"
            ),
        }),
        _ => {
            let binary = path.file_name().is_some_and(|n| n.to_string_lossy().ends_with("_bin"));
            write_colmap(path, set, if binary { ColmapFormat::Binary } else { ColmapFormat::Text })
        }
    }
}

/// The image list [`write_camera_set`] writes beside a Bundler file: `list.txt` for
/// `bundle.out`, `<prefix>.list.txt` for `<prefix>.bundle.out`, `<stem>.list.txt` otherwise.
pub fn bundler_list_path(out_path: &Path) -> PathBuf {
    let name = out_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let list = if name == "bundle.out" {
        "list.txt".to_string()
    } else if let Some(prefix) = name.strip_suffix(".bundle.out") {
        format!("{prefix}.list.txt")
    } else {
        let stem = name.strip_suffix(".out").unwrap_or(&name);
        format!("{stem}.list.txt")
    };
    out_path.with_file_name(list)
}

/// The image list for a Bundler file: the first existing of `<prefix>.list.txt` (for
/// `<prefix>.bundle.out`), `<stem>.list.txt`, `list.txt`, all in the file's folder.
pub fn find_bundler_list(out_path: &Path) -> Result<PathBuf> {
    let name = out_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut candidates = Vec::new();
    if let Some(prefix) = name.strip_suffix(".bundle.out") {
        candidates.push(format!("{prefix}.list.txt"));
    }
    candidates.push(format!("{}.list.txt", name.strip_suffix(".out").unwrap_or(&name)));
    candidates.push("list.txt".to_string());
    for c in &candidates {
        let p = out_path.with_file_name(c);
        if p.is_file() {
            return Ok(p);
        }
    }
    Err(Error::parse(out_path, format!("no image list found beside it (looked for {})", candidates.join(", "))))
}

fn extension(path: &Path) -> Option<String> {
    path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_paths() {
        assert_eq!(bundler_list_path(Path::new("/d/bundle.out")), Path::new("/d/list.txt"));
        assert_eq!(bundler_list_path(Path::new("/d/m.bundle.out")), Path::new("/d/m.list.txt"));
        assert_eq!(bundler_list_path(Path::new("/d/bundle.rd.out")), Path::new("/d/bundle.rd.list.txt"));
    }
}
