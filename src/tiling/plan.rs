//! The tile plan: the scan split into Morton-ordered tiles, every photo's depth buffer drawn from
//! the whole scan, and `plan.json` saying what was made from what.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::cloud::{read_spacing, spacing_file, tile_neighbourhoods};
use super::digest::InputDigest;
use super::files::{TileWriter, read_tile, write_depth};
use super::fit::{FitInputs, GlobalFit, fit_global, needs_fit};
use super::memory::MemoryBudget;
use super::positions::{PositionFile, Triangles, write_positions};
use super::types::{Progress, TileEntry};
use crate::camera::CameraSet;
use crate::correction::CorrectionMode;
use crate::error::{Error, Result};
use crate::io::photo_files::{ImageSource, mask_path, photo_paths};
use crate::io::ply::PlyStream;
use crate::normals::NORMAL_NEIGHBOURS;
use crate::projection::ProjectionParams;
use crate::projection::visibility::DepthBuffer;

/// What a tile folder is made from: files, so that tile jobs on other machines read the same.
#[derive(Debug, Clone)]
pub struct TileInputs {
    /// A mesh (PLY with faces).
    pub scan: PathBuf,
    /// Bundler .out, a COLMAP model folder or a MeshLab .mlp.
    pub cameras: PathBuf,
    pub images: ImageSource,
    /// Masks named by the photo's file stem (white = object).
    pub masks: Option<PathBuf>,
    /// A `register` result that moves the cameras into the scan's frame.
    pub transform: Option<PathBuf>,
}

/// `plan.json`: everything a tile job and the merge need, and the digest of the inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TilePlan {
    pub format: String,
    pub digest: String,
    pub scan: PathBuf,
    pub cameras: PathBuf,
    pub transform: Option<PathBuf>,
    pub photos: Vec<PathBuf>,
    pub masks: Option<Vec<PathBuf>>,
    pub params: ProjectionParams,
    pub depth16: bool,
    pub points: usize,
    /// Triangles after fan triangulation.
    pub triangles: usize,
    /// The visibility test's depth tolerance in scan units (from the whole scan's bounds).
    pub tolerance: f64,
    /// Coordinates are written as `double` (some magnitude above 1e5).
    pub double: bool,
    pub tiles: Vec<TileEntry>,
    /// Per photo, its depth buffer, relative to the tile folder.
    pub depth_files: Vec<String>,
    /// Bytes of the triangles the planner dereferenced out of core, its positions being more
    /// than its room (0: it held them).
    #[serde(default)]
    pub triangle_bytes: u64,
    /// The normals were estimated (a cloud without normals): they have no sign, and the tile
    /// jobs run with [`ProjectionParams::for_normals_without_sign`].
    #[serde(default)]
    pub normals_without_sign: bool,
}

const FORMAT: &str = "photofuse tile plan 1";
/// Morton grid: 2^LEVEL cells per axis.
const LEVEL: u32 = 7;

impl TilePlan {
    pub fn path(dir: &Path) -> PathBuf {
        dir.join("plan.json")
    }

    /// Reads `dir/plan.json`.
    pub fn load(dir: &Path) -> Result<TilePlan> {
        let path = Self::path(dir);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let plan: TilePlan = serde_json::from_str(&text).map_err(|e| Error::parse(&path, e.to_string()))?;
        if plan.format != FORMAT {
            return Err(Error::parse(&path, format!("format `{}`, expected `{FORMAT}`", plan.format)));
        }
        if plan.depth_files.len() != plan.photos.len() {
            return Err(Error::parse(&path, "a depth buffer per photo expected"));
        }
        Ok(plan)
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(|e| Error::invalid_param("plan", e.to_string()))?;
        crate::io::atomic::write_atomic(&Self::path(dir), |w| std::io::Write::write_all(w, text.as_bytes()))
    }

    pub fn tile_file(&self, dir: &Path, tile: usize) -> PathBuf {
        dir.join(&self.tiles[tile].file)
    }

    pub fn depth_file(&self, dir: &Path, photo: usize) -> PathBuf {
        dir.join(&self.depth_files[photo])
    }

    /// A tile's coloured PLY.
    pub fn output_file(dir: &Path, tile: usize) -> PathBuf {
        dir.join("out").join(format!("tile_{tile:06}.ply"))
    }

    /// A tile's record of completion (digest, checksum, counts), written after its PLY.
    pub fn done_file(dir: &Path, tile: usize) -> PathBuf {
        dir.join("out").join(format!("tile_{tile:06}.json"))
    }

    /// The parameters the tile jobs run with: the caller's, two-sided for normals without sign.
    pub fn projection_params(&self) -> ProjectionParams {
        if self.normals_without_sign { self.params.for_normals_without_sign() } else { self.params.clone() }
    }

    /// The cameras in the scan's frame, checked against the plan's photo count.
    pub fn cameras(&self) -> Result<CameraSet> {
        let (cameras, _) = crate::io::cameras::read_camera_set(&self.cameras)?;
        let cameras = match &self.transform {
            Some(t) => cameras.transformed(&crate::io::transform_json::read_transform(t)?),
            None => cameras,
        };
        if cameras.cameras.len() != self.photos.len() {
            return Err(Error::parse(
                &self.cameras,
                format!("{} cameras, the tile plan has {} photos", cameras.cameras.len(), self.photos.len()),
            ));
        }
        Ok(cameras)
    }
}

/// The inputs resolved: cameras in the scan's frame, and absolute photo and mask paths (checked
/// to exist).
pub struct Resolved {
    pub cameras: CameraSet,
    pub photos: Vec<PathBuf>,
    pub masks: Option<Vec<PathBuf>>,
    pub scan: PathBuf,
    pub cameras_path: PathBuf,
    pub transform: Option<PathBuf>,
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::fs::canonicalize(p).map_err(|e| Error::io(p, e))
}

/// Reads the cameras, resolves photos and masks, and checks that every file exists.
pub fn resolve(inputs: &TileInputs) -> Result<Resolved> {
    let (cameras, _) = crate::io::cameras::read_camera_set(&inputs.cameras)?;
    let cameras = match &inputs.transform {
        Some(t) => cameras.transformed(&crate::io::transform_json::read_transform(t)?),
        None => cameras,
    };
    let photos = photo_paths(&cameras, &inputs.cameras, &inputs.images)?
        .iter()
        .map(|p| absolute(p))
        .collect::<Result<Vec<_>>>()?;
    let masks = match &inputs.masks {
        Some(dir) => Some(photos.iter().map(|p| mask_path(dir, p).and_then(|m| absolute(&m))).collect::<Result<_>>()?),
        None => None,
    };
    Ok(Resolved {
        cameras,
        photos,
        masks,
        scan: absolute(&inputs.scan)?,
        cameras_path: absolute(&inputs.cameras)?,
        transform: inputs.transform.as_deref().map(absolute).transpose()?,
    })
}

/// The digest of the resolved inputs and the parameters.
pub fn digest(r: &Resolved, params: &ProjectionParams, depth16: bool) -> Result<String> {
    let mut d = InputDigest::default();
    d.contents("scan", &r.scan)?;
    d.contents("cameras", &r.cameras_path)?;
    if let Some(t) = &r.transform {
        d.contents("transform", t)?;
    }
    for p in &r.photos {
        d.metadata("photo", p)?;
    }
    for m in r.masks.iter().flatten() {
        d.metadata("mask", m)?;
    }
    // The SfM support is left out: it follows from the cameras' file, whose contents are in
    // (and a plan stores it where the caller gave none).
    let mut params = params.clone();
    params.correction.sfm_support.clear();
    d.text("params", &serde_json::to_string(&params).map_err(|e| Error::invalid_param("params", e.to_string()))?);
    d.text("depth16", if depth16 { "16" } else { "8" });
    Ok(d.finish())
}

/// Checks the parameters before any tiled work (the local correction indexes at most
/// `Observation::NONE - 1` photos, as in memory).
pub fn check_tiled_params(params: &ProjectionParams) -> Result<()> {
    params.validate()
}

/// Makes the tile folder `dir` for `inputs`: tiles of at most `tile_points` points (or as many
/// as the budget allows a tile job), depth buffers, `plan.json` last (a folder without it is
/// incomplete). The planner itself stays under the budget whatever the scan's size: it holds the
/// vertices' positions only when they fit its room (otherwise it reads the triangles' corners
/// from a file it dereferenced out of core), the normal sums of as many vertices as fit, and as
/// many depth buffers at once as fit.
pub fn plan_tiles(
    inputs: &TileInputs,
    params: &ProjectionParams,
    depth16: bool,
    dir: &Path,
    budget: &MemoryBudget,
    tile_points: Option<usize>,
    progress: Progress,
) -> Result<TilePlan> {
    check_tiled_params(params)?;
    let resolved = resolve(inputs)?;
    // The wrong-pose check hears of each photo's SfM support (as in memory).
    let with_support =
        ProjectionParams { correction: params.correction.with_support_of(&resolved.cameras), ..params.clone() };
    let params = &with_support;
    let stream = PlyStream::open(&resolved.scan)?;
    let header = stream.header();
    let cloud = header.face_records == 0;
    let estimate_normals = cloud && !header.has_normals;
    if estimate_normals && header.vertices < NORMAL_NEIGHBOURS {
        return Err(Error::TooFewPoints {
            what: format!("{}: a cloud without normals (they are estimated from neighbours)", inputs.scan.display()),
            found: header.vertices,
            required: NORMAL_NEIGHBOURS,
        });
    }
    // A cloud without normals gets PCA normals, which have no sign: the tile jobs and the fit
    // run with the angle factor two-sided, as in memory (the digest keeps the caller's).
    let effective = if estimate_normals { params.for_normals_without_sign() } else { params.clone() };
    let requested = params;
    let params = &effective;
    let largest = resolved.cameras.cameras.iter().map(|c| c.width as u64 * c.height as u64).max().unwrap_or(0);
    budget.check_plan(largest)?;
    // An explicit tile size is the caller's (a cluster's nodes may have more memory than this
    // machine); otherwise the largest tile the cap holds.
    let tile_points = match tile_points {
        Some(t) => t.max(1),
        None => budget.tile_points(largest, params.correction.mode != CorrectionMode::Off)? as usize,
    };
    progress("digest", 0, 1);
    let digest = digest(&resolved, requested, depth16)?;
    std::fs::create_dir_all(dir.join("tiles")).map_err(|e| Error::io(dir, e))?;
    std::fs::create_dir_all(dir.join("depth")).map_err(|e| Error::io(dir, e))?;
    std::fs::create_dir_all(dir.join("out")).map_err(|e| Error::io(dir, e))?;

    // Vertices, to a file: the planner holds their positions only when they fit its room.
    let n = header.vertices;
    // A cloud with normals: the file's, written beside the positions in the same pass.
    let normals_path = dir.join("normals.tmp");
    let file_normals = (cloud && header.has_normals).then_some(normals_path.as_path());
    let vertices = write_positions(&stream, &inputs.scan, &dir.join("positions.tmp"), file_normals, progress)?;
    let bounds = vertices.bounds;
    if !(bounds.diagonal() > 0.0) {
        return Err(Error::DegenerateCloud { what: "projection points".into(), reason: "all points are equal".into() });
    }
    let (tiles, depth_files, triangle_count, triangle_bytes) = if cloud {
        // A cloud: the file's normals, or PCA normals from each point's neighbours, and the
        // splat radii from them, tile by tile with halos; the depth buffers splat every tile.
        let tiles = write_tiles(dir, &vertices.positions, file_normals, &bounds, tile_points, progress)?;
        let degenerate = tile_neighbourhoods(
            dir,
            &tiles,
            &vertices.positions,
            params.splat_neighbors,
            estimate_normals,
            budget,
            progress,
        )?;
        if degenerate * 2 > n {
            return Err(Error::invalid_param(
                "scan",
                format!("{degenerate} of {n} points have no usable neighbourhood for a normal"),
            ));
        }
        let depth_files = write_splat_buffers(dir, &tiles, &resolved.cameras, params, budget, progress)?;
        for t in &tiles {
            std::fs::remove_file(spacing_file(dir, t)).ok();
        }
        (tiles, depth_files, 0, 0)
    } else {
        let triangles = Triangles::prepare(&stream, &vertices, dir, budget.plan_room(largest), progress)?;
        // Normals, on disk: the faces' cross products summed per vertex in file order, as
        // `mesh::vertex_normals` sums them, over as many vertex ranges (one pass over the faces
        // each) as the budget needs.
        let held = triangles.held_bytes();
        let range = budget.normal_range(n as u64, held, largest) as usize;
        let triangle_count = write_normals(&triangles, n, &normals_path, range, header.face_records, progress)?;
        let tiles = write_tiles(dir, &vertices.positions, Some(&normals_path), &bounds, tile_points, progress)?;
        let depth_files = write_depth_buffers(dir, &triangles, &resolved.cameras, budget, held, progress)?;
        let triangle_bytes = triangles.file_bytes();
        triangles.remove();
        (tiles, depth_files, triangle_count, triangle_bytes)
    };
    let tolerance = params.depth_tolerance * bounds.diagonal();
    // The correction's fields and the exposure gains, once for the whole scan.
    std::fs::remove_file(GlobalFit::path(dir)).ok();
    if needs_fit(params) {
        let depth = |k: usize| dir.join(&depth_files[k]);
        let inputs = FitInputs {
            stream: &stream,
            positions: &vertices.positions,
            tiles: &tiles,
            tile_dir: dir,
            cameras: &resolved.cameras,
            photos: &resolved.photos,
            masks: resolved.masks.as_deref(),
            depth: &depth,
            tolerance,
        };
        fit_global(dir, &inputs, params, budget, progress)?;
    }
    std::fs::remove_file(&normals_path).ok();
    let double = vertices.double;
    vertices.positions.remove();
    let plan = TilePlan {
        format: FORMAT.into(),
        digest,
        scan: resolved.scan,
        cameras: resolved.cameras_path,
        transform: resolved.transform,
        photos: resolved.photos,
        masks: resolved.masks,
        params: requested.clone(),
        depth16,
        points: n,
        triangles: triangle_count,
        tolerance,
        double,
        tiles,
        depth_files,
        triangle_bytes,
        normals_without_sign: estimate_normals,
    };
    plan.save(dir)?;
    Ok(plan)
}

/// Writes each vertex's unit normal (3 × f32, little-endian, in vertex order) to `path`,
/// summing the faces' cross products for `range` vertices at a time; returns the triangle count.
fn write_normals(
    triangles: &Triangles,
    n: usize,
    path: &Path,
    range: usize,
    face_records: usize,
    progress: Progress,
) -> Result<usize> {
    let range = range.clamp(1, n.max(1));
    let mut count = 0usize;
    crate::io::atomic::write_atomic(path, |w| {
        let mut failure = None;
        for start in (0..n).step_by(range) {
            let end = (start + range).min(n);
            let mut sums = vec![Vector3::<f64>::zeros(); end - start];
            count = 0;
            let read = triangles.read(&mut |faces, corners| {
                for (f, c) in faces.iter().zip(corners) {
                    if f.iter().all(|&i| (i as usize) < start || (i as usize) >= end) {
                        continue;
                    }
                    let [a, b, c] = c.map(Vector3::from);
                    let cross = (b - a).cross(&(c - a));
                    for &i in f {
                        if let Some(s) = (i as usize).checked_sub(start).and_then(|j| sums.get_mut(j)) {
                            *s += cross;
                        }
                    }
                }
                count += faces.len();
                progress("vertex normals", start + (end - start) * count / face_records.max(count).max(1), n);
                Ok(())
            });
            if let Err(e) = read {
                failure = Some(e);
                break;
            }
            let mut buf = Vec::with_capacity(12 * sums.len());
            for s in &sums {
                let l = s.norm();
                let unit = if l > 0.0 { [(s.x / l) as f32, (s.y / l) as f32, (s.z / l) as f32] } else { [0.0; 3] };
                unit.iter().for_each(|c| buf.extend_from_slice(&c.to_le_bytes()));
            }
            std::io::Write::write_all(w, &buf)?;
        }
        match failure {
            Some(e) => Err(std::io::Error::other(e.to_string())),
            None => Ok(()),
        }
    })?;
    Ok(count)
}

/// [`plan_tiles`], unless `dir` already holds a plan for the same inputs and parameters: then
/// that plan (and `true`). A plan made for other inputs is refused.
pub fn plan_or_reuse(
    inputs: &TileInputs,
    params: &ProjectionParams,
    depth16: bool,
    dir: &Path,
    budget: &MemoryBudget,
    tile_points: Option<usize>,
    progress: Progress,
) -> Result<(TilePlan, bool)> {
    if !TilePlan::path(dir).is_file() {
        return Ok((plan_tiles(inputs, params, depth16, dir, budget, tile_points, progress)?, false));
    }
    let plan = TilePlan::load(dir)?;
    check_tiled_params(params)?;
    progress("digest", 0, 1);
    if digest(&resolve(inputs)?, params, depth16)? != plan.digest {
        return Err(Error::invalid_param(
            "work-dir",
            format!(
                "{} holds tiles of other inputs (scan, cameras, photos or parameters differ); remove it or choose another folder",
                dir.display()
            ),
        ));
    }
    Ok((plan, true))
}

/// The Morton code of a point's cell in the 2^LEVEL grid of cubes over `bounds` (the largest
/// extent split 2^LEVEL times on every axis: per-axis cells would make a frieze's tiles thin
/// slabs of its depth, each as long as the frieze and seen by most photos).
fn morton_cell(p: [f64; 3], bounds: &crate::cloud::Bounds) -> usize {
    let side = (1u32 << LEVEL) as f64;
    let mut code = 0usize;
    let ext = (0..3).map(|k| bounds.max[k] - bounds.min[k]).fold(0.0, f64::max);
    let q: [usize; 3] = std::array::from_fn(|k| {
        let t = if ext > 0.0 { (p[k] - bounds.min[k]) / ext } else { 0.0 };
        ((t * side) as usize).min((1 << LEVEL) - 1)
    });
    for bit in 0..LEVEL {
        for (k, qk) in q.iter().enumerate() {
            code |= ((qk >> bit) & 1) << (3 * bit as usize + k);
        }
    }
    code
}

/// Splits the scan into tiles of consecutive Morton cells, at most `tile_points` points each
/// (a single cell holding more is a tile of its own), and writes them, at most 256 files open
/// at once.
fn write_tiles(
    dir: &Path,
    positions: &PositionFile,
    normals: Option<&Path>,
    bounds: &crate::cloud::Bounds,
    tile_points: usize,
    progress: Progress,
) -> Result<Vec<TileEntry>> {
    let mut counts = vec![0u32; 1 << (3 * LEVEL)];
    positions.read_chunks(&mut |_, chunk| {
        let cells: Vec<u32> = chunk.par_iter().map(|&p| morton_cell(p, bounds) as u32).collect();
        cells.iter().for_each(|&c| counts[c as usize] += 1);
        Ok(())
    })?;
    let mut cell_tile = vec![0u32; counts.len()];
    let mut sizes: Vec<usize> = vec![0];
    for (c, &k) in counts.iter().enumerate() {
        let k = k as usize;
        let last = sizes.len() - 1;
        if k > 0 && sizes[last] > 0 && sizes[last] + k > tile_points {
            sizes.push(0);
        }
        let last = sizes.len() - 1;
        sizes[last] += k;
        cell_tile[c] = last as u32;
    }
    drop(counts);
    let mut entries: Vec<TileEntry> = sizes
        .iter()
        .enumerate()
        .map(|(id, &points)| TileEntry {
            id,
            points,
            file: format!("tiles/tile_{id:06}.pts"),
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
        })
        .collect();
    const OPEN: usize = 256;
    for group in (0..entries.len()).step_by(OPEN) {
        let end = (group + OPEN).min(entries.len());
        let mut writers = (group..end)
            .map(|t| TileWriter::create(&dir.join(&entries[t].file), entries[t].points))
            .collect::<Result<Vec<_>>>()?;
        let mut normals_in = match normals {
            Some(path) => Some((
                std::io::BufReader::with_capacity(1 << 20, std::fs::File::open(path).map_err(|e| Error::io(path, e))?),
                path,
            )),
            None => None,
        };
        // Without a normals file (a cloud whose normals are estimated later): zeros.
        let mut rec = [0u8; 12];
        positions.read_chunks(&mut |first, chunk| {
            let cells: Vec<u32> = chunk.par_iter().map(|&p| morton_cell(p, bounds) as u32).collect();
            for (k, (&c, &p)) in cells.iter().zip(chunk).enumerate() {
                if let Some((r, path)) = normals_in.as_mut() {
                    std::io::Read::read_exact(r, &mut rec).map_err(|e| Error::io(*path, e))?;
                }
                let t = cell_tile[c as usize] as usize;
                if t < group || t >= end {
                    continue;
                }
                let normal: [f32; 3] =
                    std::array::from_fn(|k| f32::from_le_bytes(rec[4 * k..4 * k + 4].try_into().expect("4")));
                writers[t - group].push((first + k) as u32, p, normal)?;
                let e = &mut entries[t];
                for a in 0..3 {
                    e.min[a] = e.min[a].min(p[a]);
                    e.max[a] = e.max[a].max(p[a]);
                }
            }
            Ok(())
        })?;
        for w in writers {
            w.finish()?;
        }
        progress("writing tiles", end, entries.len());
    }
    Ok(entries)
}

/// Draws every photo's depth buffer from every face of the scan, as many photos per pass over
/// the faces as the budget holds besides the `held` bytes of positions, and writes them.
fn write_depth_buffers(
    dir: &Path,
    triangles: &Triangles,
    cameras: &CameraSet,
    budget: &MemoryBudget,
    held: u64,
    progress: Progress,
) -> Result<Vec<String>> {
    draw_in_passes(dir, cameras, |largest| budget.depth_batch(held, largest), progress, &mut |buffers, cams| {
        triangles.read(&mut |_, corners| {
            // Scans list their faces with spatial coherence: a camera that cannot see the
            // chunk's bounding box skips it (its buffer would not change).
            let bounds = corners_bounds(corners);
            buffers.par_iter_mut().zip(cams).for_each(|(b, c)| {
                if bounds.is_some_and(|(lo, hi)| c.may_see_box(lo, hi)) {
                    b.add_triangles(c, corners)
                }
            });
            Ok(())
        })
    })
}

/// Draws a pass's depth buffers (given their cameras).
type DrawPass<'a> = &'a mut dyn FnMut(&mut [DepthBuffer], &[crate::camera::Camera]) -> Result<()>;

/// Every photo's depth buffer, drawn by `draw(buffers, their cameras)` for as many photos at a
/// time as `per_pass(largest photo's pixels)` says (at least one), and written to
/// `depth/photo_NNNNNN.depth`; their names.
fn draw_in_passes(
    dir: &Path,
    cameras: &CameraSet,
    per_pass: impl Fn(u64) -> u64,
    progress: Progress,
    draw: DrawPass,
) -> Result<Vec<String>> {
    let cams = &cameras.cameras;
    let names: Vec<String> = (0..cams.len()).map(|k| format!("depth/photo_{k:06}.depth")).collect();
    let largest = cams.iter().map(|c| c.width as u64 * c.height as u64).max().unwrap_or(1);
    let per_pass = per_pass(largest).max(1) as usize;
    let mut start = 0;
    while start < cams.len() {
        let end = (start + per_pass).min(cams.len());
        let mut buffers: Vec<DepthBuffer> =
            cams[start..end].iter().map(|c| DepthBuffer::new(c.width, c.height)).collect();
        draw(&mut buffers, &cams[start..end])?;
        buffers
            .par_iter()
            .zip(&names[start..end])
            .map(|(b, name)| write_depth(&dir.join(name), b))
            .collect::<Result<Vec<()>>>()?;
        progress("depth buffers", end, cams.len());
        start = end;
    }
    Ok(names)
}

/// Splats every photo's depth buffer from every tile of a cloud (its normals and spacing), as
/// many photos per pass over the tiles as the budget holds, and writes them.
fn write_splat_buffers(
    dir: &Path,
    tiles: &[TileEntry],
    cameras: &CameraSet,
    params: &ProjectionParams,
    budget: &MemoryBudget,
    progress: Progress,
) -> Result<Vec<String>> {
    draw_in_passes(dir, cameras, |largest| budget.depth_batch(0, largest), progress, &mut |buffers, cams| {
        for entry in tiles {
            let tile = read_tile(&dir.join(&entry.file))?;
            let spacing = read_spacing(&spacing_file(dir, entry), tile.len())?;
            // A camera that cannot see the tile's box grown by twice its largest splat radius
            // skips it (a grazing disc is drawn flat, up to twice its radius wide).
            let reach = 2.0 * params.splat_radius_factor * spacing.iter().fold(0.0f64, |m, &s| m.max(s));
            let lo = entry.min.map(|c| c - reach);
            let hi = entry.max.map(|c| c + reach);
            buffers.par_iter_mut().zip(cams).for_each(|(b, c)| {
                if c.may_see_box(lo, hi) {
                    b.add_splats(c, &tile.points, Some(&tile.normals), &spacing, params.splat_radius_factor);
                }
            });
        }
        Ok(())
    })
}

/// The bounding box of the triangles' corners; `None` for no triangles.
fn corners_bounds(corners: &[[[f64; 3]; 3]]) -> Option<([f64; 3], [f64; 3])> {
    corners
        .par_iter()
        .with_min_len(4096)
        .fold(
            || None,
            |acc: Option<([f64; 3], [f64; 3])>, t| {
                let mut b = acc.unwrap_or(([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]));
                for p in t {
                    for a in 0..3 {
                        b.0[a] = b.0[a].min(p[a]);
                        b.1[a] = b.1[a].max(p[a]);
                    }
                }
                Some(b)
            },
        )
        .reduce(
            || None,
            |a, b| match (a, b) {
                (Some(a), Some(b)) => {
                    Some((std::array::from_fn(|k| a.0[k].min(b.0[k])), std::array::from_fn(|k| a.1[k].max(b.1[k]))))
                }
                (a, None) => a,
                (None, b) => b,
            },
        )
}

/// The digest of the files a plan names, as they are now (equal to `plan.digest` when nothing
/// changed since planning).
pub fn digest_of_plan(plan: &TilePlan) -> Result<String> {
    let resolved = Resolved {
        cameras: plan.cameras()?,
        photos: plan.photos.clone(),
        masks: plan.masks.clone(),
        scan: plan.scan.clone(),
        cameras_path: plan.cameras.clone(),
        transform: plan.transform.clone(),
    };
    digest(&resolved, &plan.params, plan.depth16)
}
