//! `photofuse cameras`: convert and move camera sets.

use std::path::PathBuf;

use clap::Subcommand;

use photofuse::Result;
use photofuse::io::cameras;
use photofuse::io::transform_json;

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
    },
}

pub fn run_cameras(command: &CamerasCommand) -> Result<()> {
    let (input, output, transform) = match command {
        CamerasCommand::Convert { input, output } => (input, output, None),
        CamerasCommand::Transform { input, transform, output } => (input, output, Some(transform)),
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
    cameras::write_camera_set(output, &set)?;
    let points = set.points.as_ref().map_or(0, |p| p.cloud.len());
    println!(
        "{} {} cameras and {} points from {} to {}",
        if target_from_source.is_some() { "moved" } else { "converted" },
        set.cameras.len(),
        points,
        input.display(),
        output.display()
    );
    Ok(())
}
