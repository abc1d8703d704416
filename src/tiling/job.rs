//! One tile job: the tile's points coloured from the photos that see them, written as a tile PLY
//! and a record of completion.

use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::digest::file_hash;
use super::files::read_tile;
use super::plan::TilePlan;
use crate::camera::Camera;
use crate::cloud::{Colors, PointCloud};
use crate::error::{Error, Result};
use crate::io::ply::{PlyData, ScalarField, read_ply, write_ply};
use crate::projection::blend::{Accumulator, ColorField};
use crate::projection::weights::PhotoMaps;
use crate::projection::{Photo, point_contribution};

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

/// Whether any of `points` projects into the camera's image.
fn sees(camera: &Camera, points: &[[f64; 3]]) -> bool {
    let (w, h) = (camera.width as f64, camera.height as f64);
    points
        .par_iter()
        .with_min_len(4096)
        .any(|&p| camera.project(p).is_some_and(|[u, v]| u >= 0.0 && v >= 0.0 && u < w && v < h))
}

/// Colours tile `tile` of the plan in `dir` and writes `out/tile_NNNNNN.ply` and its record;
/// `progress(done, total)` counts the photos that see the tile. The arithmetic and its order
/// are the in-memory projection's: each point's photos are added in photo order. An error names
/// the tile and its input file, and leaves no output for the tile.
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
        let params = &plan.params;
        let n = pts.len();
        let seen: Vec<usize> = (0..cameras.cameras.len()).filter(|&k| sees(&cameras.cameras[k], &pts.points)).collect();
        let mut acc = vec![Accumulator::default(); n];
        let mut photo_points = vec![0usize; cameras.cameras.len()];
        let in_flight = rayon::current_num_threads().max(1);
        let mut done = 0;
        progress(0, seen.len());
        for group in seen.chunks(in_flight) {
            let prepared: Vec<Result<(Photo, PhotoMaps)>> = group
                .par_iter()
                .map(|&k| {
                    let camera = cameras.cameras[k].clone();
                    let mut photo = Photo::load(camera, &plan.photos[k])?;
                    if let Some(masks) = &plan.masks {
                        photo.load_mask(&masks[k])?;
                    }
                    photo.validate()?;
                    let (w, h) = (photo.camera.width, photo.camera.height);
                    let depth = super::files::read_depth(&plan.depth_file(dir, k), w, h)?;
                    let maps = PhotoMaps::new(&photo, depth, params);
                    Ok((photo, maps))
                })
                .collect();
            for (&k, r) in group.iter().zip(prepared) {
                let (photo, maps) = r?;
                let centre = photo.camera.centre();
                photo_points[k] = acc
                    .par_iter_mut()
                    .with_min_len(1024)
                    .enumerate()
                    .map(|(i, a)| {
                        let normal = if params.use_angle { pts.normals[i] } else { [0.0; 3] };
                        match point_contribution(&photo, &maps, centre, pts.points[i], normal, plan.tolerance, params) {
                            Some((w, rgb, _)) => {
                                a.add(w, rgb, params.best_k);
                                1
                            }
                            None => 0,
                        }
                    })
                    .sum();
                done += 1;
                progress(done, seen.len());
            }
        }
        let mut field = ColorField::default();
        for a in &acc {
            let (c, w, k) = a.finish();
            field.colors.push(c);
            field.weight_sum.push(w);
            field.n_photos.push(k);
        }
        drop(acc);
        let colors =
            if plan.depth16 { Colors::Rgb16(field.to_rgb16([0; 3])) } else { Colors::Rgb8(field.to_rgb8([0; 3])) };
        let ply = PlyData {
            cloud: PointCloud { points: pts.points, normals: Some(pts.normals), colors: Some(colors) },
            alpha: None,
            faces: Vec::new(),
            scalars: vec![
                ScalarField { name: "quality".into(), values: field.weight_sum.clone() },
                ScalarField { name: "scalar_weight_sum".into(), values: field.weight_sum },
                ScalarField {
                    name: "scalar_n_photos".into(),
                    values: field.n_photos.iter().map(|&k| k as f32).collect(),
                },
            ],
        };
        let out = TilePlan::output_file(dir, tile);
        write_ply(&out, &ply)?;
        let record = TileDone {
            digest: plan.digest.clone(),
            tile,
            points: n,
            ply_hash: file_hash(&out)?,
            photo_points,
            photos_decoded: seen.len(),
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
