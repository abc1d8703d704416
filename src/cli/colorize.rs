//! `photofuse colorize`: colour projection of photos onto a scan.

use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use photofuse::correction::CorrectionMode;
use photofuse::io::cameras;
use photofuse::io::ply;
use photofuse::io::transform_json;
use photofuse::{Error, Result};

use super::progress::load_points;

#[derive(clap::Args)]
pub struct ColorizeArgs {
    #[command(flatten)]
    input: super::inputs::ScanInputArgs,
    /// Blend only the K best photos of each point (0: all that see it).
    #[arg(long, default_value_t = 0)]
    best: usize,
    #[command(flatten)]
    correction: super::inputs::CorrectionArgs,
    /// Write before/after crops of the most corrected regions here (PNG).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Write 16-bit colours (ushort red green blue).
    #[arg(long)]
    depth16: bool,
    /// Write each photo's weight mask as a PNG here.
    #[arg(long)]
    debug_masks: Option<PathBuf>,
    /// The coloured PLY.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    tiling: super::inputs::TilingArgs,
    /// Also write a textured mesh here: model.obj + model.mtl + model_<k>.png, model.glb and
    /// texture.json (the figures).
    #[arg(long)]
    texture: Option<PathBuf>,
    #[command(flatten)]
    texture_options: super::texture::TextureArgs,
}

pub fn run_colorize(args: &ColorizeArgs, quiet: bool) -> Result<()> {
    use photofuse::colorize::{self, ColorizeInputs};
    let start = Instant::now();
    let correction = args.correction.params()?;
    let mode = correction.mode;
    // An output that cannot be written fails now, not after the projection.
    photofuse::io::atomic::check_writable(&args.out)?;
    let texture = args.texture_options.wanted(args.texture.is_some())?;
    if texture.is_some() && args.debug_masks.is_some() {
        return Err(Error::invalid_param("--debug-masks", "not available with --texture"));
    }
    let (cameras, warnings) = cameras::read_camera_set(&args.input.cameras)?;
    for w in &warnings {
        eprintln!("photofuse: warning: {w}");
    }
    // A scan that does not fit the memory cap is coloured tile by tile.
    let budget = args.tiling.budget()?;
    let header = ply::PlyStream::open(&args.input.scan)?.header();
    let largest = cameras.cameras.iter().map(|c| c.width as u64 * c.height as u64).max().unwrap_or(0);
    let placement = budget.placement(
        header.vertices as u64,
        header.face_records as u64,
        largest,
        mode != CorrectionMode::Off,
        args.tiling.tile_points,
    );
    if placement.is_tiled() {
        if texture.is_some() {
            let why = placement.over_cap_reason().unwrap_or_else(|| "--tile-points asks for tiles".into());
            return Err(Error::invalid_param(
                "--texture",
                format!("the texture needs the scan in memory and this scan is coloured tile by tile ({why})"),
            ));
        }
        if args.debug_masks.is_some() || args.report.is_some() {
            return Err(Error::invalid_param(
                "debug-masks",
                "--debug-masks and --report need the scan in memory; not available tile by tile",
            ));
        }
        if let Some(reason) = placement.over_cap_reason() {
            eprintln!("photofuse: {reason}: colouring it tile by tile");
        }
        let inputs = args.input.tile_inputs();
        let params = photofuse::projection::ProjectionParams { best_k: args.best, correction, ..Default::default() };
        return super::tiles::colorize_tiled(&inputs, &params, args.depth16, &args.out, &args.tiling, &budget, quiet);
    }
    let scan = load_points(&args.input.scan, quiet)?;
    let images = args.input.image_source();
    let scan_from_cameras = args.input.transform.as_deref().map(transform_json::read_transform).transpose()?;
    let inputs = ColorizeInputs {
        scan,
        cameras,
        cameras_path: args.input.cameras.clone(),
        images,
        masks: args.input.masks.clone(),
        scan_from_cameras,
    };
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(inputs.cameras.cameras.len() as u64) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg:24} [{bar:30}] {pos}/{len} {elapsed}").expect("template"),
    );
    let params = photofuse::projection::ProjectionParams { best_k: args.best, correction, ..Default::default() };
    let progress = |done: usize, _: usize| bar.set_position(done as u64);
    bar.set_message("decoding and projecting");
    if let Some((options, glb)) = &texture {
        if inputs.scan.faces.is_empty() {
            return Err(Error::invalid_param(
                "--texture",
                format!("{}: the scan has no faces; a texture atlas needs a triangle mesh", args.input.scan.display()),
            ));
        }
        let dir = args.texture.as_deref().expect("texture wanted");
        let out = photofuse::texture::colour::colorize_textured(&inputs, &params, args.depth16, options, &progress)?;
        bar.set_message("writing PLY and texture");
        ply::write_ply(&args.out, &out.scan)?;
        let files = photofuse::texture::output::write_texture_dir(dir, &out, glb)?;
        bar.finish_and_clear();
        for w in &out.field.warnings {
            eprintln!("photofuse: warning: {w}");
        }
        println!("{}", files.figures.describe());
        println!(
            "coloured {} of {} points from {} photos into {} and {} ({:.2} s{})",
            out.field.coloured(),
            out.field.len(),
            inputs.cameras.cameras.len(),
            args.out.display(),
            dir.display(),
            start.elapsed().as_secs_f64(),
            super::tiles::peak_memory()
        );
        return Ok(());
    }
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
    if let Some(c) = &field.correction {
        let mean = field.mean_displacement_px();
        println!(
            "correction {}: {} matches, {} silhouette samples, block {} px, search {:.0} px; mean displacement {:.2} px",
            mode.name(),
            c.matches,
            c.silhouette_samples,
            2 * c.sizes.half_block + 1,
            c.sizes.search_px,
            mean
        );
        for line in photofuse::correction::summary::describe(&c.photos, &field.photo_names, c.sizes.search_px) {
            println!("  {line}");
        }
        if let Some(dir) = &args.report {
            let cameras = match &inputs.scan_from_cameras {
                Some(t) => inputs.cameras.transformed(t),
                None => inputs.cameras.clone(),
            };
            let crops = photofuse::correction::report::write_report(
                dir,
                (&inputs.scan.cloud.points, (!inputs.scan.faces.is_empty()).then_some(inputs.scan.faces.as_slice())),
                &cameras.cameras,
                &c.blended,
                &field.colors,
                &field.n_photos,
                4,
            )?;
            println!("report: {} before/after crops in {}", crops.len(), dir.display());
        }
    } else if args.report.is_some() {
        eprintln!("photofuse: warning: --report has nothing to show without correction");
    }
    for w in &field.warnings {
        eprintln!("photofuse: warning: {w}");
    }
    println!(
        "coloured {} of {} points from {} photos into {} ({:.2} s{})",
        field.coloured(),
        field.len(),
        n_photos,
        args.out.display(),
        start.elapsed().as_secs_f64(),
        super::tiles::peak_memory()
    );
    Ok(())
}
