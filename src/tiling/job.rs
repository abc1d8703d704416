//! One tile job: the tile's points coloured from the photos that see them, written as a tile PLY
//! and a record of completion.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::{Deserialize, Serialize};

use super::digest::file_hash;
use super::files::read_tile;
use super::fit::{GlobalFit, needs_fit};
use super::plan::TilePlan;
use crate::cloud::{Colors, PointCloud};
use crate::error::{Error, Result};
use crate::fusion::{FittedColouring, PhotoSource, SurfaceSamples, colour_points_with_fit};
use crate::io::ply::{PlyData, ScalarField, read_ply, write_ply};
use crate::projection::{Photo, ProjectionWarning};

/// `out/tile_NNNNNN.json`: a tile's output is complete and belongs to this plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TileDone {
    pub digest: String,
    pub tile: usize,
    pub points: usize,
    /// The tile PLY's checksum.
    pub ply_hash: String,
    /// Per photo of the plan, the tile points it contributed to.
    pub photo_points: Vec<usize>,
    /// Photos decoded for this tile.
    pub photos_decoded: usize,
    /// Photos decoded here whose mask has no edge (all background: false, all object: true),
    /// for the merge's warnings.
    #[serde(default)]
    pub masks_without_edge: Vec<(usize, bool)>,
}

/// A tile's output as found on disk.
#[derive(Debug, Clone, PartialEq)]
pub enum TileState {
    Done(TileDone),
    Missing,
    /// Present but not usable (another plan's, damaged, incomplete): why.
    Invalid(String),
}

fn in_tile(plan: &TilePlan, dir: &Path, tile: usize, e: Error) -> Error {
    Error::Tile { tile, file: plan.tile_file(dir, tile), source: Box::new(e) }
}

/// Colours tile `tile` of the plan in `dir` and writes `out/tile_NNNNNN.ply` and its record;
/// `progress(done, total)` counts the photos that see the tile. The tile's points are coloured by
/// [`colour_points_with_fit`] with the plan's depth buffers and its global fit (`fit.json`):
/// the in-memory engine, reading its inputs from the plan's files. An error names the tile and
/// its input file, and leaves no output for the tile.
pub fn colour_tile(
    dir: &Path,
    plan: &TilePlan,
    tile: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<TileDone> {
    let entry = plan
        .tiles
        .get(tile)
        .ok_or_else(|| Error::invalid_param("tile", format!("{tile}: the plan has {} tiles", plan.tiles.len())))?;
    let run = || -> Result<TileDone> {
        let pts = read_tile(&plan.tile_file(dir, tile))?;
        if pts.len() != entry.points {
            return Err(Error::parse(
                plan.tile_file(dir, tile),
                format!("{} points, the plan says {}", pts.len(), entry.points),
            ));
        }
        let cameras = plan.cameras()?;
        let params = &plan.projection_params();
        let n = pts.len();
        let cams = &cameras.cameras;
        let n_photos = cams.len();
        let fit = if needs_fit(params) {
            let fit = GlobalFit::load(dir)?;
            fit.colouring(n_photos).map_err(|e| Error::parse(GlobalFit::path(dir), e.to_string()))?
        } else {
            FittedColouring::none(n_photos)
        };
        let decoded = AtomicUsize::new(0);
        let load = |k: usize| -> Result<Photo> {
            let mut photo = Photo::load(cams[k].clone(), &plan.photos[k])?;
            if let Some(masks) = &plan.masks {
                photo.load_mask(&masks[k])?;
            }
            decoded.fetch_add(1, Ordering::Relaxed);
            Ok(photo)
        };
        let depth = |k: usize| super::files::read_depth(&plan.depth_file(dir, k), cams[k].width, cams[k].height);
        let source = PhotoSource {
            cameras: cams,
            load: &load,
            depth: &depth,
            tolerance: plan.tolerance,
            progress: Some(progress),
        };
        let samples = SurfaceSamples { points: &pts.points, normals: &pts.normals };
        let field = colour_points_with_fit(samples, &source, &fit, params)?;
        let masks_without_edge = field
            .warnings
            .iter()
            .filter_map(|w| match w {
                ProjectionWarning::MaskWithoutEdge { photo, all_object, .. } => Some((*photo, *all_object)),
                _ => None,
            })
            .collect();
        let photo_points = field.photo_points.clone();
        let colors =
            if plan.depth16 { Colors::Rgb16(field.to_rgb16([0; 3])) } else { Colors::Rgb8(field.to_rgb8([0; 3])) };
        let ply = PlyData {
            cloud: PointCloud { points: pts.points, normals: Some(pts.normals), colors: Some(colors) },
            alpha: None,
            faces: Vec::new(),
            scalars: vec![
                ScalarField { name: "quality".into(), values: field.weight_sum.clone() },
                ScalarField { name: "scalar_weight_sum".into(), values: field.blend.weight_sum },
                ScalarField {
                    name: "scalar_n_photos".into(),
                    values: field.blend.n_photos.iter().map(|&k| k as f32).collect(),
                },
            ],
        };
        let mut ply = ply;
        if field.displacement_px.len() == n {
            ply.scalars.push(ScalarField { name: "scalar_displacement_px".into(), values: field.displacement_px });
        }
        let out = TilePlan::output_file(dir, tile);
        write_ply(&out, &ply)?;
        let record = TileDone {
            digest: plan.digest.clone(),
            tile,
            points: n,
            ply_hash: file_hash(&out)?,
            photo_points,
            photos_decoded: decoded.into_inner(),
            masks_without_edge,
        };
        let text = serde_json::to_string_pretty(&record).map_err(|e| Error::invalid_param("tile", e.to_string()))?;
        crate::io::atomic::write_atomic(&TilePlan::done_file(dir, tile), |w| {
            std::io::Write::write_all(w, text.as_bytes())
        })?;
        Ok(record)
    };
    run().map_err(|e| in_tile(plan, dir, tile, e))
}

/// What tile `tile`'s output on disk is: complete and this plan's, missing, or unusable.
pub fn tile_state(dir: &Path, plan: &TilePlan, tile: usize) -> TileState {
    let done = TilePlan::done_file(dir, tile);
    let ply = TilePlan::output_file(dir, tile);
    if !done.is_file() {
        return if ply.is_file() {
            TileState::Invalid("a tile PLY without its record".into())
        } else {
            TileState::Missing
        };
    }
    let record: TileDone = match std::fs::read_to_string(&done).map(|t| serde_json::from_str(&t)) {
        Ok(Ok(r)) => r,
        Ok(Err(e)) => return TileState::Invalid(format!("{}: {e}", done.display())),
        Err(e) => return TileState::Invalid(format!("{}: {e}", done.display())),
    };
    if record.digest != plan.digest {
        return TileState::Invalid(format!(
            "{} was made for other inputs (digest {}…, the plan's is {}…)",
            done.display(),
            &record.digest[..record.digest.len().min(12)],
            &plan.digest[..plan.digest.len().min(12)]
        ));
    }
    if record.tile != tile || record.points != plan.tiles[tile].points || record.photo_points.len() != plan.photos.len()
    {
        return TileState::Invalid(format!("{} is another tile's record", done.display()));
    }
    match file_hash(&ply) {
        Ok(h) if h == record.ply_hash => TileState::Done(record),
        Ok(_) => TileState::Invalid(format!("{}: its checksum does not match its record (damaged)", ply.display())),
        Err(e) => TileState::Invalid(e.to_string()),
    }
}

/// A checked tile output, read back.
pub fn read_tile_output(dir: &Path, tile: usize) -> Result<PlyData> {
    read_ply(&TilePlan::output_file(dir, tile))
}
