//! What the tiled colouring decides once for the whole scan before the tiles: the consensus
//! correction's per-photo fields (parametric field and local grid, which photos were rejected
//! or have a wrong pose) and the exposure gains, fitted on a regular sample of the scan's
//! vertices with depth buffers of the whole mesh, then applied tile by tile (`fit.json`).
//!
//! A scan of at most [`CorrectionParams::fit_points`] vertices is fitted on every vertex: the
//! same anchors, matches and fields as in memory, so the tiled result equals the in-memory one.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::files::read_depth;
use super::memory::MemoryBudget;
use super::positions::PositionFile;
use super::types::{Progress, TileEntry};
use crate::camera::CameraSet;
use crate::correction::{CorrectionMode, PhotoCorrection, ResolvedSizes};
use crate::error::{Error, Result};
use crate::fusion::{FittedColouring, OpenBorder, project_sample_with_depth};
use crate::io::ply::PlyStream;
use crate::projection::{Photo, ProjectionParams};

const FORMAT: &str = "photofuse-fit-1";

/// `fit.json`: the global decisions every tile applies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GlobalFit {
    pub format: String,
    /// Every `stride`-th vertex of the scan was sampled; `points` of them.
    pub stride: usize,
    pub points: usize,
    /// Per photo, its exposure gain (all 1 without compensation).
    pub gains: Vec<f32>,
    /// Consensus: per photo, its fields and verdicts (empty otherwise).
    pub photos: Vec<PhotoCorrection>,
    pub sizes: Option<ResolvedSizes>,
    /// Block matches that fed the fit.
    pub matches: usize,
    /// Silhouette samples used; `None` when the scan's open border was not computed (too
    /// large for the cap), so silhouettes were left out.
    pub silhouette_samples: Option<usize>,
    /// The fit's warnings (wrong poses, masks without an edge), as the in-memory path gives them.
    pub warnings: Vec<String>,
    /// Bytes of the photos' blocks around the anchors it held, and the estimate the cap was
    /// checked with.
    #[serde(default)]
    pub copy_bytes: usize,
    #[serde(default)]
    pub copy_bytes_estimate: u64,
}

impl GlobalFit {
    pub fn path(dir: &Path) -> PathBuf {
        dir.join("fit.json")
    }

    pub fn load(dir: &Path) -> Result<GlobalFit> {
        let path = Self::path(dir);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let fit: GlobalFit = serde_json::from_str(&text).map_err(|e| Error::parse(&path, e.to_string()))?;
        if fit.format != FORMAT {
            return Err(Error::parse(&path, format!("format `{}`, expected `{FORMAT}`", fit.format)));
        }
        Ok(fit)
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(|e| Error::invalid_param("fit", e.to_string()))?;
        crate::io::atomic::write_atomic(&Self::path(dir), |w| std::io::Write::write_all(w, text.as_bytes()))
    }

    /// Photos whose pose the fit found wrong (left out of every tile).
    pub fn wrong_pose(&self, photo: usize) -> bool {
        self.photos.get(photo).is_some_and(|p| p.wrong_pose)
    }

    /// The colouring every tile applies, checked to be one of `n_photos` photos.
    pub fn colouring(&self, n_photos: usize) -> Result<FittedColouring> {
        if self.gains.len() != n_photos || (!self.photos.is_empty() && self.photos.len() != n_photos) {
            return Err(Error::invalid_param("fit", format!("not for this plan's {n_photos} photos")));
        }
        Ok(FittedColouring {
            gains: self.gains.clone(),
            photos: self.photos.clone(),
            sizes: self.sizes,
            excluded: (0..n_photos).map(|k| self.wrong_pose(k)).collect(),
        })
    }
}

/// Whether the parameters need a global fit (the consensus correction, exposure compensation);
/// the paper's correction is per point and runs inside each tile.
pub fn needs_fit(params: &ProjectionParams) -> bool {
    params.correction.mode == CorrectionMode::Consensus || params.exposure_iterations > 0
}

/// What the fit reads, all made by the planner.
pub struct FitInputs<'a> {
    pub stream: &'a PlyStream,
    /// Every vertex of the scan.
    pub positions: &'a PositionFile,
    /// The tiles (their points' normals), in `tile_dir`.
    pub tiles: &'a [TileEntry],
    pub tile_dir: &'a Path,
    pub cameras: &'a CameraSet,
    pub photos: &'a [PathBuf],
    pub masks: Option<&'a [PathBuf]>,
    /// Photo k's stored depth buffer.
    pub depth: &'a (dyn Fn(usize) -> PathBuf + Sync),
    pub tolerance: f64,
}

/// Fits the global decisions on every ⌈n / fit_points⌉-th vertex and writes `fit.json` in `dir`.
pub fn fit_global(
    dir: &Path,
    inputs: &FitInputs<'_>,
    params: &ProjectionParams,
    budget: &MemoryBudget,
    progress: Progress,
) -> Result<GlobalFit> {
    let n = inputs.positions.len();
    let fit_points = params.correction.fit_points().max(1);
    let stride = n.div_ceil(fit_points).max(1);
    let cams = &inputs.cameras.cameras;
    let total_pixels: u64 = cams.iter().map(|c| c.width as u64 * c.height as u64).sum();
    let largest = cams.iter().map(|c| c.width as u64 * c.height as u64).max().unwrap_or(0);
    let sampled: Vec<usize> = (0..n).step_by(stride).collect();
    let correcting = params.correction.mode == CorrectionMode::Consensus;
    let estimate = super::memory::fit_copy_bytes(total_pixels, &params.correction, params.correction.sizes_for(cams));
    if correcting {
        budget.check_fit(sampled.len() as u64, estimate, largest)?;
    }
    let mut points: Vec<[f64; 3]> = Vec::with_capacity(sampled.len());
    inputs.positions.read_chunks(&mut |first, chunk| {
        let skip = (stride - first % stride) % stride;
        points.extend(chunk.iter().skip(skip).step_by(stride));
        Ok(())
    })?;
    let normals = sampled_normals(inputs.tiles, inputs.tile_dir, points.len(), stride)?;
    // The open border, for silhouettes: boundary edges of the whole mesh, found in as many
    // passes over the faces as the cap needs (a cloud has none: no silhouettes, as in memory).
    let mesh = inputs.stream.header().face_records > 0;
    let border = if correcting && params.correction.silhouettes && mesh {
        Some(open_border(inputs.stream, inputs.positions, budget, progress)?)
    } else {
        None
    };
    let border_ref = border.as_ref().map(|(p, e)| OpenBorder { points: p, edges: e });
    let done = std::sync::atomic::AtomicUsize::new(0);
    // The consensus loads each photo twice: to blend the sample, then for the blocks around
    // its anchors (a photo no anchor sees, or a second pass without a wrong pose, adds none).
    let loads = if correcting { 2 * cams.len() } else { cams.len() };
    let load = |k: usize| -> Result<Photo> {
        let mut photo = Photo::load(cams[k].clone(), &inputs.photos[k])?;
        if let Some(masks) = inputs.masks {
            photo.load_mask(&masks[k])?;
        }
        let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress("global fit: photos", d.min(loads), loads);
        Ok(photo)
    };
    let depth = |k: usize| read_depth(&(inputs.depth)(k), cams[k].width, cams[k].height);
    let (field, _) =
        project_sample_with_depth(&points, &normals, inputs.tolerance, cams.len(), &load, &depth, border_ref, params)?;
    let warnings = field
        .warnings
        .iter()
        .filter(|w| !matches!(w, crate::projection::ProjectionWarning::PhotoSeesNoPoint { .. }))
        .map(|w| w.to_string())
        .collect();
    let summary = field.correction.as_ref();
    let fit = GlobalFit {
        format: FORMAT.into(),
        stride,
        points: points.len(),
        gains: field.photo_gains.clone(),
        photos: summary.map(|c| c.photos.clone()).unwrap_or_default(),
        sizes: summary.map(|c| c.sizes),
        matches: summary.map_or(0, |c| c.matches),
        silhouette_samples: summary.filter(|_| border.is_some()).map(|c| c.silhouette_samples),
        warnings,
        copy_bytes: summary.map_or(0, |c| c.copy_bytes),
        copy_bytes_estimate: if correcting { estimate } else { 0 },
    };
    fit.save(dir)?;
    Ok(fit)
}

/// The unit normals of every `stride`-th vertex (`count` of them), gathered from the tiles.
fn sampled_normals(tiles: &[TileEntry], dir: &Path, count: usize, stride: usize) -> Result<Vec<[f32; 3]>> {
    let mut out = vec![[0.0f32; 3]; count];
    for entry in tiles {
        let tile = super::files::read_tile(&dir.join(&entry.file))?;
        for (&i, &normal) in tile.indices.iter().zip(&tile.normals) {
            if (i as usize).is_multiple_of(stride)
                && let Some(slot) = out.get_mut(i as usize / stride)
            {
                *slot = normal;
            }
        }
    }
    Ok(out)
}

/// Boundary edges (indices into the positions) and the positions of their end points.
type BorderEdges = (Vec<[f64; 3]>, Vec<[u32; 2]>);

/// Bytes per vertex of a range whose edges are collected in one pass: about three edges have
/// their smaller end at each vertex, 8 bytes each, and the sort's room.
const EDGE_BYTES_PER_VERTEX: u64 = 48;

/// The mesh's boundary edges (those of one face only, as [`crate::projection::mesh::boundary_edges`]
/// finds them), with their end points renumbered into a compact list of positions. The faces
/// are streamed once per range of smaller end vertex that fits the cap.
fn open_border(
    stream: &PlyStream,
    positions: &PositionFile,
    budget: &MemoryBudget,
    progress: Progress,
) -> Result<BorderEdges> {
    let n = positions.len();
    let free = budget.cap_bytes.saturating_sub(super::memory::BASE_BYTES + super::memory::PLAN_FIXED_BYTES);
    // At least a tile's worth of vertices a pass, at most all (a scan may be smaller than that).
    let range = ((free / EDGE_BYTES_PER_VERTEX) as usize).max(super::memory::MIN_TILE_POINTS as usize).min(n.max(1));
    let mut edges: Vec<[u32; 2]> = Vec::new();
    for start in (0..n).step_by(range) {
        let end = (start + range).min(n);
        let mut keys: Vec<u64> = Vec::new();
        stream.read(
            1 << 16,
            None,
            Some(&mut |faces| {
                for f in faces {
                    for k in 0..3 {
                        let (a, b) = (f[k], f[(k + 1) % 3]);
                        if (start..end).contains(&(a.min(b) as usize)) {
                            keys.push(crate::projection::mesh::undirected_edge_key(a, b));
                        }
                    }
                }
                Ok(())
            }),
        )?;
        keys.sort_unstable();
        crate::projection::mesh::push_single_edges(&keys, &mut edges);
        progress("global fit: open border", end, n);
    }
    // Compact positions of the border's vertices.
    let mut ids: Vec<u32> = edges.iter().flatten().copied().collect();
    ids.sort_unstable();
    ids.dedup();
    let compact = |v: u32| ids.binary_search(&v).expect("collected") as u32;
    let renumbered = edges.iter().map(|e| [compact(e[0]), compact(e[1])]).collect();
    Ok((positions.gather(&ids)?, renumbered))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ply::{PlyData, write_ply};

    /// A w × h grid of vertices, two triangles a cell, with the cells in `holes` left out.
    fn grid(w: usize, h: usize, holes: &[(usize, usize)]) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let points = (0..w * h).map(|i| [(i % w) as f64, (i / w) as f64, 0.0]).collect();
        let mut faces = Vec::new();
        for y in 0..h - 1 {
            for x in 0..w - 1 {
                if holes.contains(&(x, y)) {
                    continue;
                }
                let v = |dx: usize, dy: usize| ((y + dy) * w + x + dx) as u32;
                faces.push([v(0, 0), v(1, 0), v(1, 1)]);
                faces.push([v(0, 0), v(1, 1), v(0, 1)]);
            }
        }
        (points, faces)
    }

    #[test]
    fn the_streamed_open_border_is_the_in_memory_one_in_one_pass_or_many() {
        let dir = tempfile::tempdir().unwrap();
        // Smaller than a pass's minimum (the regression: a clamp with min > max), and larger.
        for (w, h) in [(9, 7), (120, 90)] {
            let (points, faces) = grid(w, h, &[(3, 3), (4, 3), (5, 5)]);
            let path = dir.path().join(format!("grid_{w}.ply"));
            let ply =
                PlyData { cloud: crate::cloud::PointCloud::from_points(points.clone()), faces, ..Default::default() };
            write_ply(&path, &ply).unwrap();
            let want = crate::projection::mesh::boundary_edges(&ply.faces);
            assert!(want.len() > 2 * (w + h), "{} boundary edges", want.len());
            let stream = PlyStream::open(&path).unwrap();
            let vertices = crate::tiling::positions::write_positions(
                &stream,
                &path,
                &dir.path().join(format!("positions_{w}.tmp")),
                None,
                &|_, _, _| {},
            )
            .unwrap();
            // A cap that fits every vertex in one pass, and one that needs several (for the
            // larger grid: 10 800 vertices, passes of 4 096).
            for cap in [1u64 << 32, budget_for_one_pass_of(4096)] {
                let (positions, edges) =
                    open_border(&stream, &vertices.positions, &MemoryBudget::new(cap), &|_, _, _| {}).unwrap();
                let got: Vec<[[f64; 3]; 2]> =
                    edges.iter().map(|e| [positions[e[0] as usize], positions[e[1] as usize]]).collect();
                let expected: Vec<[[f64; 3]; 2]> =
                    want.iter().map(|e| [points[e[0] as usize], points[e[1] as usize]]).collect();
                assert_eq!(got, expected, "grid {w} × {h}, cap {cap}");
            }
        }
    }

    fn budget_for_one_pass_of(vertices: u64) -> u64 {
        crate::tiling::memory::BASE_BYTES + crate::tiling::memory::PLAN_FIXED_BYTES + vertices * EDGE_BYTES_PER_VERTEX
    }
}
