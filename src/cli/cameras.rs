//! `photofuse cameras`: convert and move camera sets.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};

use photofuse::Result;
use photofuse::io::cameras;
use photofuse::io::photo_files::{ImageSource, photo_paths};
use photofuse::io::transform_json;
use photofuse::projection::undistort::write_undistorted_mlp;

#[derive(Subcommand)]
pub enum CamerasCommand {
    /// Convert a camera set between formats, chosen from each path: `X.out` is Bundler (with
    /// its list.txt beside it), `X.mlp` a MeshLab project, anything else a COLMAP model folder
    /// (binary when its name ends in `_bin`, text otherwise).
    Convert {
        /// The camera set to read.
        input: PathBuf,
        /// Where to write it.
        output: PathBuf,
        #[command(flatten)]
        undistort: UndistortArgs,
    },
    /// Move a camera set (and its SfM points) by a transform JSON, e.g. the result of
    /// `photofuse register`, so that the cameras see the scan as they saw the SfM cloud.
    Transform {
        /// The camera set to read.
        input: PathBuf,
        /// The transform (scale, rotation, translation: target_from_source).
        #[arg(long)]
        transform: PathBuf,
        /// Where to write the moved set (format from the path, as for convert).
        output: PathBuf,
        #[command(flatten)]
        undistort: UndistortArgs,
    },
}

/// A MeshLab project of cameras with lens distortion (which MeshLab does not apply) shows
/// undistorted copies of their photos.
#[derive(Args)]
pub struct UndistortArgs {
    /// The folder holding the photos, for an `.mlp` output whose cameras have lens distortion
    /// (default: as the camera file names them, relative to its folder).
    #[arg(long)]
    images: Option<PathBuf>,
    /// Where the undistorted copies (PNG) go, for an `.mlp` output whose cameras have lens
    /// distortion (default: `<output stem>_undistorted/` beside the `.mlp`).
    #[arg(long)]
    undistort_to: Option<PathBuf>,
}

pub fn run_cameras(command: &CamerasCommand) -> Result<()> {
    let (input, output, transform, undistort) = match command {
        CamerasCommand::Convert { input, output, undistort } => (input, output, None, undistort),
        CamerasCommand::Transform { input, transform, output, undistort } => {
            (input, output, Some(transform), undistort)
        }
    };
    let target_from_source = transform.map(|t| transform_json::read_transform(t)).transpose()?;
    let (set, warnings) = cameras::read_camera_set(input)?;
    for w in &warnings {
        eprintln!("photofuse: warning: {w}");
    }
    let set = match &target_from_source {
        Some(t) => set.transformed(t),
        None => set,
    };
    let is_mlp = output.extension().is_some_and(|e| e.eq_ignore_ascii_case("mlp"));
    let mut note = String::new();
    if is_mlp && set.cameras.iter().any(|c| !c.distortion.is_identity()) {
        let source = match &undistort.images {
            Some(dir) => ImageSource::Folder(dir.clone()),
            None => ImageSource::FromCameras,
        };
        let photos = photo_paths(&set, input, &source)?;
        let dir = undistort.undistort_to.clone().unwrap_or_else(|| default_undistort_dir(output));
        let report = write_undistorted_mlp(output, &set, &photos, None, &dir)?;
        note = format!(
            "; {} photo(s) with lens distortion (up to {:.1} px at the corners) undistorted into {}",
            report.files.len(),
            report.worst_corner_shift_px,
            dir.display()
        );
    } else {
        cameras::write_camera_set(output, &set)?;
    }
    let points = set.points.as_ref().map_or(0, |p| p.cloud.len());
    println!(
        "{} {} cameras and {} points from {} to {}{note}",
        if target_from_source.is_some() { "moved" } else { "converted" },
        set.cameras.len(),
        points,
        input.display(),
        output.display()
    );
    Ok(())
}

/// `<stem>_undistorted/` beside the project.
fn default_undistort_dir(mlp: &Path) -> PathBuf {
    let stem = mlp.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "project".into());
    mlp.with_file_name(format!("{stem}_undistorted"))
}
