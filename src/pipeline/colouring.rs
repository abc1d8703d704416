//! The colour projection of a run from the original photos, with local correction: in memory,
//! or tile by tile (the tile jobs read the cameras as given and this run's transform).

use std::path::PathBuf;
use std::time::Instant;

use super::cameras::Cameras;
use super::register::Registered;
use super::state::RunState;
use super::{RunConfig, RunProgress};
use crate::colorize::ColorizeInputs;
use crate::error::{Error, Result};
use crate::fusion::ColorField;
use crate::io::photo_files::ImageSource;
use crate::io::ply::PlyData;
use crate::io::transform_json::{self, TransformFile};
use crate::texture::colour::{TexturedColouring, colorize_textured};
use crate::tiling::TileInputs;
use crate::tiling::run::{TileEvent, TiledReport, colour_tiled};

/// The colour projection of a run: in memory, or tile by tile (the coloured PLY on disk).
// One value per run: the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
pub(super) enum Colouring {
    InMemory { scan: PlyData, coloured: PlyData, field: ColorField },
    Tiled { report: TiledReport, ply: PathBuf },
}

/// The colouring and the photo files it read, one per aligned camera.
pub(super) struct Coloured {
    pub colouring: Colouring,
    pub photo_paths: Vec<PathBuf>,
    /// With `config.texture`: the textured mesh and its figures (its `scan` and `field` moved
    /// into `colouring`).
    pub texture: Option<TexturedColouring>,
}

/// Colours the scan (taken whole when the run is in memory; the tile jobs read it again).
pub(super) fn colour_scan(
    config: &RunConfig,
    scan: PlyData,
    cameras: &Cameras,
    registered: &Registered,
    state: &mut RunState,
    progress: &(dyn Fn(RunProgress) + Sync),
) -> Result<Coloured> {
    let t = Instant::now();
    let work = &state.work;
    let aligned = &registered.aligned;
    let images = ImageSource::Folder(config.images.clone());
    let photo_paths = crate::io::photo_files::photo_paths(aligned, &cameras.path, &images)?;
    let n_cams = aligned.cameras.len();
    let mut texture = None;
    if state.tiled() && config.texture.is_some() {
        return Err(Error::invalid_param(
            "--texture",
            "the texture needs the scan in memory and this scan is coloured tile by tile (beyond --max-memory, or --tile-points)",
        ));
    }
    let colouring = if state.tiled() {
        // The tile jobs read the cameras as SfM (or the user) gave them and this run's
        // transform, as `colorize --transform` does.
        let transform_path = work.join("scan_from_cameras.json");
        std::fs::create_dir_all(work).map_err(|e| Error::io(work, e))?;
        transform_json::write_transform(
            &transform_path,
            &TransformFile::from_similarity(&registered.scan_from_cameras),
        )?;
        let inputs = TileInputs {
            scan: config.scan.clone(),
            cameras: cameras.path.clone(),
            images: images.clone(),
            masks: config.masks.clone(),
            transform: Some(transform_path),
        };
        let dir = config.work_dir.clone().unwrap_or_else(|| work.join("tiles"));
        let out = work.join("coloured.tiled.ply");
        let tick = |e: TileEvent| {
            let (stage, fraction) = match e {
                TileEvent::Plan { done, total, .. } => ("tiles: plan", done as f64 / total.max(1) as f64),
                TileEvent::Tile { tile, tiles, photos_done, photos } => {
                    ("tiles: colour", (tile as f64 + photos_done as f64 / photos.max(1) as f64) / tiles.max(1) as f64)
                }
                TileEvent::Resumed { tile, tiles } => ("tiles: colour", (tile + 1) as f64 / tiles.max(1) as f64),
                TileEvent::Merge { done, total } => ("tiles: merge", done as f64 / total.max(1) as f64),
            };
            progress(RunProgress { stage, fraction })
        };
        let report = colour_tiled(
            &inputs,
            &config.projection,
            config.depth16,
            &dir,
            &out,
            &state.budget,
            config.tile_points,
            &tick,
        )?;
        state.warnings.extend(report.merge.warnings.iter().map(|w| w.to_string()));
        state.warnings.extend(report.fit.iter().flat_map(|f| f.warnings.iter().cloned()));
        state
            .warnings
            .push("report.html: not written for a scan coloured tile by tile (it needs the scan in memory)".into());
        Colouring::Tiled { report, ply: out }
    } else {
        let inputs = ColorizeInputs {
            scan,
            cameras: aligned.clone(),
            cameras_path: cameras.path.clone(),
            images,
            masks: config.masks.clone(),
            scan_from_cameras: None,
        };
        let done = |d: usize, _: usize| {
            progress(RunProgress { stage: "colour projection", fraction: d as f64 / n_cams.max(1) as f64 })
        };
        let (coloured, field) = match &config.texture {
            Some((options, _)) => {
                let mut t = colorize_textured(&inputs, &config.projection, config.depth16, options, &done)?;
                let coloured = std::mem::take(&mut t.scan);
                let field = std::mem::take(&mut t.field);
                texture = Some(t);
                (coloured, field)
            }
            None => {
                let (coloured, field, ptimes) =
                    crate::colorize::colorize_streaming_timed(&inputs, &config.projection, config.depth16, &done)?;
                state.times.correction = ptimes.correction;
                (coloured, field)
            }
        };
        state.warnings.extend(field.warnings.iter().map(|w| w.to_string()));
        Colouring::InMemory { scan: inputs.scan, coloured, field }
    };
    state.times.colorize = t.elapsed().as_secs_f64() - state.times.correction;
    Ok(Coloured { colouring, photo_paths, texture })
}
