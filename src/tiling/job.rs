//! One tile job: the tile's points coloured from the photos that see them, written as a tile PLY
//! and a record of completion.

use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::digest::file_hash;
use super::files::read_tile;
use super::fit::{GlobalFit, needs_fit};
use super::plan::TilePlan;
use crate::camera::Camera;
use crate::cloud::{Colors, PointCloud};
use crate::correction::{CorrectionInput, CorrectionMode, Observation, Observations, StoredPhoto};
use crate::error::{Error, Result};
use crate::fusion::ColorField;
use crate::io::ply::{PlyData, ScalarField, read_ply, write_ply};
use crate::projection::blend::Accumulator;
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

/// A pixel box [x0, y0, x1, y1] (inclusive), empty when x0 > x1.
const EMPTY_BOX: [f64; 4] = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];

fn union(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [a[0].min(b[0]), a[1].min(b[1]), a[2].max(b[2]), a[3].max(b[3])]
}

/// The window `[x0, y0, x1, y1)` of `photo` the correction may read for points seen in `bbox`:
/// the box grown by the search limit, a block and the sampling's margin (as the in-memory
/// path grows the model's coverage).
fn reach_window(photo: &Photo, bbox: [f64; 4], params: &crate::projection::ProjectionParams) -> [u32; 4] {
    let diag = (photo.image.width as f64).hypot(photo.image.height as f64);
    let sizes = params.correction.sizes(diag);
    let reach = sizes.search_px + sizes.half_block as f64 + 8.0;
    let clamp = |v: f64, hi: u32| v.clamp(0.0, hi as f64) as u32;
    let (w, h) = (photo.image.width, photo.image.height);
    [
        clamp((bbox[0] - reach).floor(), w),
        clamp((bbox[1] - reach).floor(), h),
        clamp((bbox[2] + reach).ceil() + 1.0, w),
        clamp((bbox[3] + reach).ceil() + 1.0, h),
    ]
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
        let params = &plan.projection_params();
        let n = pts.len();
        let n_photos = cameras.cameras.len();
        let fit = if needs_fit(params) { Some(GlobalFit::load(dir)?) } else { None };
        if let Some(f) = &fit
            && (f.gains.len() != n_photos || (!f.photos.is_empty() && f.photos.len() != n_photos))
        {
            return Err(Error::parse(GlobalFit::path(dir), format!("not for this plan's {n_photos} photos")));
        }
        let compensate = params.exposure_iterations > 0;
        let gains = fit.as_ref().map_or_else(|| vec![1.0f32; n_photos], |f| f.gains.clone());
        // A photo the global fit found with a wrong pose is left out, as in memory.
        let seen: Vec<usize> = (0..n_photos)
            .filter(|&k| !fit.as_ref().is_some_and(|f| f.wrong_pose(k)) && sees(&cameras.cameras[k], &pts.points))
            .collect();
        let mut acc = vec![Accumulator::default(); n];
        let mut photo_points = vec![0usize; n_photos];
        // With correction: each point's best photos and compact copies of the part of each
        // photo the tile's points reach.
        let correcting = params.correction.mode != CorrectionMode::Off;
        let mut observations = Observations::new(if correcting { n } else { 0 }, params.correction.per_point());
        let mut stored: Vec<StoredPhoto> = Vec::new();
        if correcting {
            stored.resize_with(n_photos, StoredPhoto::empty);
        }
        let in_flight = rayon::current_num_threads().max(1);
        let mut done = 0;
        let mut masks_without_edge = Vec::new();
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
                if let Some(all_object) = photo.image.mask_without_edge() {
                    masks_without_edge.push((k, all_object));
                }
                let centre = photo.camera.centre();
                let contribution = |i: usize| {
                    let normal = if params.use_angle { pts.normals[i] } else { [0.0; 3] };
                    point_contribution(&photo, &maps, centre, pts.points[i], normal, plan.tolerance, params)
                };
                // With exposure compensation the in-memory path keeps weights as f32 and adds
                // colours times the photo's gain: the same here.
                let g = gains[k];
                let add = |a: &mut Accumulator, w: f64, rgb: [f32; 3]| {
                    if compensate {
                        a.add(w as f32 as f64, rgb.map(|v| v * g), params.best_k)
                    } else {
                        a.add(w, rgb, params.best_k)
                    }
                };
                if correcting {
                    let (count, bbox) = acc
                        .par_iter_mut()
                        .zip(observations.par_slots_mut())
                        .with_min_len(1024)
                        .enumerate()
                        .map(|(i, (a, slots))| match contribution(i) {
                            Some((w, rgb, uv)) => {
                                add(a, w, rgb);
                                let o = Observation {
                                    photo: k as u16,
                                    weight: w as f32,
                                    pixel: [uv[0] as f32, uv[1] as f32],
                                };
                                crate::projection::best_photos::insert(slots, o);
                                (1, [uv[0], uv[1], uv[0], uv[1]])
                            }
                            None => (0, EMPTY_BOX),
                        })
                        .reduce(|| (0, EMPTY_BOX), |x, y| (x.0 + y.0, union(x.1, y.1)));
                    photo_points[k] = count;
                    if count > 0 {
                        stored[k] = StoredPhoto::new_window(&photo.image, &[], reach_window(&photo, bbox, params));
                    }
                } else {
                    photo_points[k] = acc
                        .par_iter_mut()
                        .with_min_len(1024)
                        .enumerate()
                        .map(|(i, a)| match contribution(i) {
                            Some((w, rgb, _)) => {
                                add(a, w, rgb);
                                1
                            }
                            None => 0,
                        })
                        .sum();
                }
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
        if correcting {
            observations.finish();
            let input = CorrectionInput {
                points: &pts.points,
                normals: &pts.normals,
                cameras: &cameras.cameras,
                photos: &stored,
                observations: &observations,
                silhouettes: &[],
                gains: &gains,
                blended: &field.colors,
            };
            let (corrected, displacement) = match (&fit, params.correction.mode) {
                (Some(f), CorrectionMode::Consensus) => {
                    let sizes = f.sizes.ok_or_else(|| Error::parse(GlobalFit::path(dir), "no correction sizes"))?;
                    crate::correction::consensus::apply_fitted(&input, &f.photos, sizes)
                }
                _ => {
                    let c = crate::correction::correct(&input, &params.correction)?;
                    (c.colors, c.displacement_px)
                }
            };
            drop(stored);
            field.colors = field
                .colors
                .iter()
                .zip(&corrected)
                .zip(&field.n_photos)
                .map(|((b, c), &k)| if k > 0 { *c } else { *b })
                .collect();
            field.displacement_px = displacement;
        }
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
            photos_decoded: seen.len(),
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
