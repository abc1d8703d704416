//! The merge: every tile's output checked and put back in the scan's vertex order, with the
//! scan's own vertex properties and faces, into one PLY written through a temporary file.

use std::cell::RefCell;
use std::path::Path;

use super::files::read_tile;
use super::job::{TileState, read_tile_output, tile_state};
use super::memory::{MemoryBudget, TILE_BYTES_PER_POINT};
use super::plan::TilePlan;
use crate::cloud::{Colors, PointCloud};
use crate::error::{Error, Result};
use crate::io::ply::{PlyChunkWriter, PlyData, PlyStream, ScalarField};
use crate::projection::ProjectionWarning;

/// What the merge wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeReport {
    pub points: usize,
    pub triangles: usize,
    /// Points at least one photo coloured.
    pub coloured: usize,
    /// Per photo, the points it contributed to (over all tiles).
    pub photo_points: Vec<usize>,
    /// With correction: the mean displacement applied over the coloured points, pixels (0
    /// without), as `ColorField::mean_displacement_px` gives it in memory.
    pub mean_displacement_px: f64,
    pub warnings: Vec<ProjectionWarning>,
}

/// Scan records per streamed chunk (ranges are whole multiples of it).
const CHUNK: usize = 1 << 16;

/// The tile results of scan vertices `[start, start + len)`.
struct Range {
    start: usize,
    normals: Vec<[f32; 3]>,
    rgb8: Vec<[u8; 3]>,
    rgb16: Vec<[u16; 3]>,
    weight: Vec<f32>,
    n_photos: Vec<f32>,
    /// With correction (else empty).
    displacement: Vec<f32>,
}

/// The names of the fields photofuse writes (a scan's own fields of these names are replaced).
const OURS: [&str; 3] = ["quality", "scalar_weight_sum", "scalar_n_photos"];
/// Written (and a scan's own field of the name replaced) with the correction.
const DISPLACEMENT: &str = "scalar_displacement_px";

fn correcting(plan: &TilePlan) -> bool {
    plan.params.correction.mode != crate::correction::CorrectionMode::Off
}

fn load_range(dir: &Path, plan: &TilePlan, start: usize, len: usize) -> Result<Range> {
    let mut r = Range {
        start,
        normals: vec![[0.0; 3]; len],
        rgb8: if plan.depth16 { Vec::new() } else { vec![[0; 3]; len] },
        rgb16: if plan.depth16 { vec![[0; 3]; len] } else { Vec::new() },
        weight: vec![0.0; len],
        n_photos: vec![0.0; len],
        displacement: if correcting(plan) { vec![0.0; len] } else { Vec::new() },
    };
    let mut filled = vec![false; len];
    for t in 0..plan.tiles.len() {
        let tile = read_tile(&plan.tile_file(dir, t))?;
        let out = read_tile_output(dir, t)?;
        let field = |name: &str| {
            out.scalars
                .iter()
                .find(|s| s.name == name)
                .map(|s| &s.values)
                .ok_or_else(|| Error::parse(TilePlan::output_file(dir, t), format!("no `{name}` property")))
        };
        let (weight, n_photos) = (field("scalar_weight_sum")?, field("scalar_n_photos")?);
        let displacement = if correcting(plan) { Some(field(DISPLACEMENT)?) } else { None };
        let normals = out.cloud.normals.as_ref();
        if out.cloud.points.len() != tile.len() || normals.map(Vec::len) != Some(tile.len()) {
            return Err(Error::parse(TilePlan::output_file(dir, t), "its points are not the tile's"));
        }
        for (k, &i) in tile.indices.iter().enumerate() {
            let i = i as usize;
            if i < start || i >= start + len {
                continue;
            }
            let j = i - start;
            if filled[j] {
                return Err(Error::parse(plan.tile_file(dir, t), format!("scan vertex {i} is in two tiles")));
            }
            filled[j] = true;
            r.normals[j] = normals.expect("checked")[k];
            match &out.cloud.colors {
                Some(Colors::Rgb8(c)) if !plan.depth16 => r.rgb8[j] = c[k],
                Some(Colors::Rgb16(c)) if plan.depth16 => r.rgb16[j] = c[k],
                _ => return Err(Error::parse(TilePlan::output_file(dir, t), "colours of another depth")),
            }
            r.weight[j] = weight[k];
            r.n_photos[j] = n_photos[k];
            if let Some(d) = displacement {
                r.displacement[j] = d[k];
            }
        }
    }
    if let Some(j) = filled.iter().position(|f| !f) {
        return Err(Error::invalid_param("tiles", format!("scan vertex {} is in no tile", start + j)));
    }
    Ok(r)
}

/// Checks every tile's output and writes the coloured scan to `out`. A tile that is missing,
/// damaged or made for other inputs stops the merge with its name before anything is written;
/// the inputs' digest is recomputed, so a scan or cameras changed since planning are refused.
pub fn merge_tiles(
    dir: &Path,
    plan: &TilePlan,
    out: &Path,
    budget: &MemoryBudget,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<MergeReport> {
    let mut photo_points = vec![0usize; plan.photos.len()];
    let mut masks_without_edge = std::collections::BTreeMap::new();
    for t in 0..plan.tiles.len() {
        match tile_state(dir, plan, t) {
            TileState::Done(record) => {
                for (a, b) in photo_points.iter_mut().zip(&record.photo_points) {
                    *a += b;
                }
                masks_without_edge.extend(record.masks_without_edge.iter().copied());
            }
            TileState::Missing => {
                return Err(Error::Tile {
                    tile: t,
                    file: plan.tile_file(dir, t),
                    source: Box::new(Error::invalid_param(
                        "tiles",
                        format!("no output yet: run `photofuse tiles colour --dir {} --tile {t}`", dir.display()),
                    )),
                });
            }
            TileState::Invalid(why) => {
                return Err(Error::Tile {
                    tile: t,
                    file: plan.tile_file(dir, t),
                    source: Box::new(Error::invalid_param("tiles", format!("{why}; not merged"))),
                });
            }
        }
    }
    let digest = super::plan::digest_of_plan(plan)?;
    if digest != plan.digest {
        return Err(Error::invalid_param(
            "tiles",
            format!(
                "{}: the scan, cameras, photos or parameters changed since the tiles were made; not merged",
                dir.display()
            ),
        ));
    }
    let stream = PlyStream::open(&plan.scan)?;
    if stream.header().vertices != plan.points {
        return Err(Error::parse(
            &plan.scan,
            format!("{} vertices, the plan has {}", stream.header().vertices, plan.points),
        ));
    }
    let largest_tile = plan.tiles.iter().map(|t| t.points).max().unwrap_or(0) as u64;
    let free = budget.merge_range().saturating_sub(largest_tile * TILE_BYTES_PER_POINT / 64);
    let range_len = ((free as usize) / CHUNK).max(1) * CHUNK;

    // The header's properties: the scan's own scalar fields, then ours.
    let corrected = correcting(plan);
    let ours = |name: &str| OURS.contains(&name) || (corrected && name == DISPLACEMENT);
    let mut names: Vec<String> = stream.scalar_names().into_iter().filter(|n| !ours(n)).collect();
    names.extend(OURS.iter().map(|s| s.to_string()));
    if corrected {
        names.push(DISPLACEMENT.into());
    }
    let template = PlyData {
        cloud: PointCloud {
            points: Vec::new(),
            normals: Some(Vec::new()),
            colors: Some(if plan.depth16 { Colors::Rgb16(Vec::new()) } else { Colors::Rgb8(Vec::new()) }),
        },
        alpha: None,
        faces: Vec::new(),
        scalars: names.into_iter().map(|name| ScalarField { name, values: Vec::new() }).collect(),
    };
    let range: RefCell<Option<Range>> = RefCell::new(None);
    let mut coloured = 0usize;
    let mut displacement_sum = 0.0f64;
    let mut failure: Option<Error> = None;
    let written = crate::io::atomic::write_atomic(out, |w| {
        let writer = match PlyChunkWriter::new(w, &template, plan.points, plan.triangles, plan.double) {
            Ok(wr) => RefCell::new(wr),
            Err(e) => return Err(e),
        };
        let result = stream.read(
            CHUNK,
            Some(&mut |first, chunk: PlyData| {
                let len = chunk.cloud.points.len();
                let mut slot = range.borrow_mut();
                if slot.as_ref().is_none_or(|r| first >= r.start + r.weight.len()) {
                    let start = first / range_len * range_len;
                    *slot = None;
                    *slot = Some(load_range(dir, plan, start, range_len.min(plan.points - start))?);
                }
                let r = slot.as_ref().expect("loaded");
                let at = first - r.start;
                let part = at..at + len;
                coloured += r.n_photos[part.clone()].iter().filter(|&&k| k > 0.0).count();
                if corrected {
                    displacement_sum += r.displacement[part.clone()]
                        .iter()
                        .zip(&r.n_photos[part.clone()])
                        .filter(|(_, k)| **k > 0.0)
                        .map(|(d, _)| *d as f64)
                        .sum::<f64>();
                }
                let mut scalars: Vec<ScalarField> = chunk.scalars.into_iter().filter(|s| !ours(&s.name)).collect();
                scalars.push(ScalarField { name: OURS[0].into(), values: r.weight[part.clone()].to_vec() });
                scalars.push(ScalarField { name: OURS[1].into(), values: r.weight[part.clone()].to_vec() });
                scalars.push(ScalarField { name: OURS[2].into(), values: r.n_photos[part.clone()].to_vec() });
                if corrected {
                    scalars
                        .push(ScalarField { name: DISPLACEMENT.into(), values: r.displacement[part.clone()].to_vec() });
                }
                let colors = if plan.depth16 {
                    Colors::Rgb16(r.rgb16[part.clone()].to_vec())
                } else {
                    Colors::Rgb8(r.rgb8[part.clone()].to_vec())
                };
                let data = PlyData {
                    cloud: PointCloud {
                        points: chunk.cloud.points,
                        normals: Some(r.normals[part].to_vec()),
                        colors: Some(colors),
                    },
                    alpha: None,
                    faces: Vec::new(),
                    scalars,
                };
                writer.borrow_mut().vertices(&data).map_err(|e| Error::io(out, e))?;
                progress(first + len, plan.points);
                Ok(())
            }),
            Some(&mut |faces: &[[u32; 3]]| writer.borrow_mut().faces(faces).map_err(|e| Error::io(out, e))),
        );
        match result.and_then(|()| writer.into_inner().finish().map_err(|e| Error::io(out, e))) {
            Ok(()) => Ok(()),
            Err(e) => {
                failure = Some(e);
                Err(std::io::Error::other("the merge stopped"))
            }
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    written?;
    let cameras = plan.cameras()?;
    // Photos the global fit left out for a wrong pose are named by the fit, not here.
    let fit = if super::fit::needs_fit(&plan.params) { Some(super::fit::GlobalFit::load(dir)?) } else { None };
    let mut warnings: Vec<ProjectionWarning> = photo_points
        .iter()
        .enumerate()
        .filter(|(k, c)| **c == 0 && !fit.as_ref().is_some_and(|f| f.wrong_pose(*k)))
        .map(|(k, _)| ProjectionWarning::PhotoSeesNoPoint { photo: k, name: cameras.cameras[k].name.clone() })
        .collect();
    // Masks without an edge, as the in-memory path names them (a global fit names them itself).
    if fit.is_none() {
        warnings.extend(masks_without_edge.into_iter().filter(|(k, _)| *k < cameras.cameras.len()).map(
            |(k, all_object)| ProjectionWarning::MaskWithoutEdge {
                photo: k,
                name: cameras.cameras[k].name.clone(),
                all_object,
            },
        ));
    }
    let mean_displacement_px = if coloured > 0 { displacement_sum / coloured as f64 } else { 0.0 };
    Ok(MergeReport {
        points: plan.points,
        triangles: plan.triangles,
        coloured,
        photo_points,
        mean_displacement_px,
        warnings,
    })
}
