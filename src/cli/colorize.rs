//! `photofuse colorize`: colour projection of photos onto a scan.

use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use photofuse::io::cameras;
use photofuse::io::ply;
use photofuse::io::transform_json;
use photofuse::{Error, Result};

use super::progress::load_points;

#[derive(clap::Args)]
pub struct ColorizeArgs {
    /// The scan: a mesh (PLY with faces) or a point cloud (normals estimated when it has none).
    #[arg(long)]
    scan: PathBuf,
    /// The cameras: Bundler .out (with list.txt), a COLMAP model folder, or a MeshLab .mlp.
    #[arg(long)]
    cameras: PathBuf,
    /// The photos are in this folder (by the file names the camera file gives).
    #[arg(long, conflicts_with = "image_list")]
    images: Option<PathBuf>,
    /// The photos, one path per line in camera order.
    #[arg(long)]
    image_list: Option<PathBuf>,
    /// Background masks, one per photo with the photo's file stem (white = object).
    #[arg(long)]
    masks: Option<PathBuf>,
    /// Move the cameras into the scan's frame with this transform (a `register` result).
    #[arg(long)]
    transform: Option<PathBuf>,
    /// Blend only the K best photos of each point (0: all that see it).
    #[arg(long, default_value_t = 0)]
    best: usize,
    /// Blending only, without the local error correction.
    #[arg(long)]
    no_correction: bool,
    /// Write 16-bit colours (ushort red green blue).
    #[arg(long)]
    depth16: bool,
    /// Write each photo's weight mask as a PNG here.
    #[arg(long)]
    debug_masks: Option<PathBuf>,
    /// The coloured PLY.
    #[arg(long)]
    out: PathBuf,
}

pub fn run_colorize(args: &ColorizeArgs, quiet: bool) -> Result<()> {
    use photofuse::colorize::{self, ColorizeInputs, ImageSource};
    let start = Instant::now();
    if !args.no_correction {
        eprintln!(
            "photofuse: warning: local error correction is not built yet; blending only (as with --no-correction)"
        );
    }
    let scan = load_points(&args.scan, quiet)?;
    let (cameras, warnings) = cameras::read_camera_set(&args.cameras)?;
    for w in &warnings {
        eprintln!("photofuse: warning: {w}");
    }
    let images = match (&args.images, &args.image_list) {
        (Some(dir), _) => ImageSource::Folder(dir.clone()),
        (None, Some(list)) => ImageSource::List(list.clone()),
        (None, None) => ImageSource::FromCameras,
    };
    let scan_from_cameras = args.transform.as_deref().map(transform_json::read_transform).transpose()?;
    let inputs = ColorizeInputs {
        scan,
        cameras,
        cameras_path: args.cameras.clone(),
        images,
        masks: args.masks.clone(),
        scan_from_cameras,
    };
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(inputs.cameras.cameras.len() as u64) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg:24} [{bar:30}] {pos}/{len} {elapsed}").expect("template"),
    );
    let params = photofuse::projection::ProjectionParams { best_k: args.best, ..Default::default() };
    let progress = |done: usize, _: usize| bar.set_position(done as u64);
    bar.set_message("decoding and projecting");
    let (ply_out, field, n_photos) = match &args.debug_masks {
        // Streaming: each photo is decoded when the projection needs it and dropped after.
        None => {
            let (ply_out, field) = colorize::colorize_streaming(&inputs, &params, args.depth16, &progress)?;
            (ply_out, field, inputs.cameras.cameras.len())
        }
        // The weight masks need the photos again, so this path keeps them all in memory.
        Some(dir) => {
            let photos = colorize::load_photos(&inputs, &progress)?;
            let (ply_out, field) = colorize::colorize(&inputs, &photos, &params, args.depth16)?;
            bar.set_message("writing weight masks");
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            let faces = (!inputs.scan.faces.is_empty()).then_some(inputs.scan.faces.as_slice());
            let normals = ply_out.cloud.normals.clone().unwrap_or_default();
            let maps = photofuse::projection::photo_maps(&inputs.scan.cloud.points, &normals, faces, &photos, &params)?;
            for (photo, map) in photos.iter().zip(&maps) {
                let stem = Path::new(&photo.camera.name).file_stem().unwrap_or_default().to_string_lossy().into_owned();
                let path = dir.join(format!("{stem}_weights.png"));
                photofuse::projection::weights::write_weight_mask(&path, photo, map, &params)?;
            }
            (ply_out, field, photos.len())
        }
    };
    bar.set_message("writing PLY");
    ply::write_ply(&args.out, &ply_out)?;
    bar.finish_and_clear();
    for w in &field.warnings {
        eprintln!("photofuse: warning: {w}");
    }
    println!(
        "coloured {} of {} points from {} photos into {} ({:.2} s)",
        field.coloured(),
        field.len(),
        n_photos,
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
