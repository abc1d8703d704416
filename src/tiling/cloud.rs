//! A cloud's neighbourhoods tile by tile: each point's k nearest neighbours in the whole scan,
//! found from its tile and a halo of the points around the tile, for the splat radii (local
//! spacing, as `visibility::local_spacing`) and, when the file has none, the PCA normals (as
//! `normals::estimate_normals`).
//!
//! Exactness: a tile's points alone give each point an upper bound on its k-th neighbour's
//! distance (more candidates can only bring neighbours nearer), so the halo is every point within
//! a margin of the tile's box, the margin being a high quantile of those bounds. A point whose
//! k-th neighbour in tile ∪ halo lies farther than its distance to the halo's outer boundary
//! (an outlier, or a tile too small for k) might miss a nearer point outside: its neighbours are
//! searched in the whole scan, streamed.
//!
//! Spacing file (`tiles/tile_NNNNNN.pts.spacing`, the planner's own): one f64 per tile point, in
//! tile order, little-endian.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::files::{read_tile, write_tile};
use super::memory::{BASE_BYTES, MemoryBudget, PLAN_FIXED_BYTES};
use super::positions::PositionFile;
use super::types::{Progress, TileEntry};
use crate::error::{Error, Result};
use crate::neighbors::NeighborIndex;

use crate::normals::NORMAL_NEIGHBOURS;
/// Tiles whose halos are gathered in one pass over the positions, at most.
const BATCH: usize = 8;
/// Bytes per point of a tile whose neighbourhoods are being found: its record, its halo set
/// (index and position), the kd-tree and the per-point results.
pub const NEIGHBOURHOOD_BYTES_PER_POINT: u64 = 140;
/// Bytes per point of a tile waiting in a batch: its record and its halo set.
const WAITING_BYTES_PER_POINT: u64 = 70;
/// The quantile of the tile-only bounds that sets the halo's margin (the rest are searched in
/// the whole scan when their bound reaches past the halo).
const MARGIN_QUANTILE: f64 = 0.999;

/// A tile's spacing file.
pub fn spacing_file(dir: &Path, tile: &TileEntry) -> PathBuf {
    dir.join(format!("{}.spacing", tile.file))
}

/// A neighbour: index in the scan, distance, position.
type Neighbour = (u32, f64, [f64; 3]);

/// Keeps the `k` nearest of `list` by (distance, index in the scan), in that order.
fn keep_nearest(list: &mut Vec<Neighbour>, k: usize) {
    list.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    list.truncate(k);
}

/// Spacing from the `splat_neighbors + 1` nearest (the first being the point itself): the median
/// of the others' distances, as `visibility::local_spacing`.
fn spacing_of(hood: &[Neighbour], splat_neighbors: usize) -> f64 {
    let d: Vec<f64> = hood.iter().take(splat_neighbors + 1).skip(1).map(|h| h.1).collect();
    if d.is_empty() { 0.0 } else { d[d.len() / 2] }
}

/// Per point: its spacing and, with `estimate`, its PCA normal.
struct PointResult {
    spacing: f64,
    normal: Option<[f32; 3]>,
}

fn result_of(hood: &[Neighbour], splat_neighbors: usize, estimate: bool) -> PointResult {
    let normal = estimate.then(|| {
        let pts: Vec<[f64; 3]> = hood.iter().take(NORMAL_NEIGHBOURS).map(|h| h.2).collect();
        crate::normals::pca_normal(&pts).map(|c| c as f32)
    });
    PointResult { spacing: spacing_of(hood, splat_neighbors), normal }
}

/// Writes every tile's spacing file and, with `estimate`, rewrites its normals as PCA normals;
/// the neighbours in the scan's `positions` are those of the in-memory colouring. Returns the
/// estimated normals without a usable neighbourhood ((0, 0, 0)).
pub fn tile_neighbourhoods(
    dir: &Path,
    tiles: &[TileEntry],
    positions: &PositionFile,
    splat_neighbors: usize,
    estimate: bool,
    budget: &MemoryBudget,
    progress: Progress,
) -> Result<usize> {
    let k = if estimate { (splat_neighbors + 1).max(NORMAL_NEIGHBOURS) } else { splat_neighbors + 1 };
    let total = positions.len();
    // As many tiles a batch as the cap holds waiting beside the one being worked on.
    let largest = tiles.iter().map(|t| t.points as u64).max().unwrap_or(1).max(1);
    let free = budget.cap_bytes.saturating_sub(BASE_BYTES + PLAN_FIXED_BYTES + largest * NEIGHBOURHOOD_BYTES_PER_POINT);
    let batch_size = ((free / (largest * WAITING_BYTES_PER_POINT)) as usize).clamp(1, BATCH);
    let mut degenerate = 0;
    for batch in (0..tiles.len()).step_by(batch_size) {
        let end = (batch + batch_size).min(tiles.len());
        let mut loaded = Vec::with_capacity(end - batch);
        for entry in &tiles[batch..end] {
            let tile = read_tile(&dir.join(&entry.file))?;
            let margin = tile_margin(&tile.points, k)?;
            let lo: [f64; 3] = std::array::from_fn(|a| entry.min[a] - margin);
            let hi: [f64; 3] = std::array::from_fn(|a| entry.max[a] + margin);
            loaded.push((tile, lo, hi));
        }
        // The halos: every point inside each tile's grown box (its own points included), in
        // scan order.
        let mut locals: Vec<(Vec<u32>, Vec<[f64; 3]>)> = vec![(Vec::new(), Vec::new()); loaded.len()];
        positions.read_chunks(&mut |first, chunk| {
            locals.par_iter_mut().zip(&loaded).for_each(|((ids, pts), (_, lo, hi))| {
                for (j, p) in chunk.iter().enumerate() {
                    if (0..3).all(|a| p[a] >= lo[a] && p[a] <= hi[a]) {
                        ids.push((first + j) as u32);
                        pts.push(*p);
                    }
                }
            });
            Ok(())
        })?;
        // Per tile point, its result where tile ∪ halo surely holds its neighbours.
        let mut firsts: Vec<Vec<Option<PointResult>>> = Vec::with_capacity(loaded.len());
        for ((tile, lo, hi), (ids, pts)) in loaded.iter().zip(locals) {
            let index = NeighborIndex::build(&pts)?;
            let everything = pts.len() == total;
            firsts.push(
                tile.points
                    .par_iter()
                    .with_min_len(256)
                    .map(|p| {
                        let mut hood: Vec<Neighbour> =
                            index.k_nearest(p, k).iter().map(|&(j, d)| (ids[j], d, pts[j])).collect();
                        keep_nearest(&mut hood, k);
                        let inner = (0..3).map(|a| (p[a] - lo[a]).min(hi[a] - p[a])).fold(f64::INFINITY, f64::min);
                        let sure = everything || (hood.len() == k && hood[k - 1].1 <= inner);
                        sure.then(|| result_of(&hood, splat_neighbors, estimate))
                    })
                    .collect(),
            );
        }
        // The others, searched in the whole scan: one pass over the positions for the batch.
        let unsure: Vec<[f64; 3]> = loaded
            .iter()
            .zip(&firsts)
            .flat_map(|((tile, ..), first)| tile.points.iter().zip(first).filter(|(_, r)| r.is_none()).map(|(p, _)| *p))
            .collect();
        let mut searched = search_whole(positions, &unsure, k)?.into_iter();
        for (t, ((mut tile, ..), first)) in loaded.into_iter().zip(firsts).enumerate() {
            let results: Vec<PointResult> = first
                .into_iter()
                .map(|r| {
                    r.unwrap_or_else(|| {
                        let hood = searched.next().expect("one search per unsure point");
                        result_of(&hood, splat_neighbors, estimate)
                    })
                })
                .collect();
            let entry = &tiles[batch + t];
            write_spacing(&spacing_file(dir, entry), &results)?;
            if estimate {
                for (n, r) in tile.normals.iter_mut().zip(&results) {
                    *n = r.normal.unwrap_or([0.0; 3]);
                }
                degenerate += tile.normals.iter().filter(|n| **n == [0.0; 3]).count();
                write_tile(&dir.join(&entry.file), &tile)?;
            }
            progress("cloud neighbourhoods", batch + t + 1, tiles.len());
        }
    }
    Ok(degenerate)
}

/// The halo's margin for a tile: a high quantile of its points' k-th neighbour distance among
/// the tile's points alone (0 when the tile has fewer than k points: they are all searched in
/// the whole scan unless the halo is everything).
fn tile_margin(points: &[[f64; 3]], k: usize) -> Result<f64> {
    if points.len() < k {
        return Ok(0.0);
    }
    let index = NeighborIndex::build(points)?;
    let mut bounds: Vec<f64> = points
        .par_iter()
        .with_min_len(256)
        .map(|p| index.k_nearest(p, k).last().map_or(f64::INFINITY, |h| h.1))
        .collect();
    bounds.sort_unstable_by(f64::total_cmp);
    let at = ((bounds.len() - 1) as f64 * MARGIN_QUANTILE).round() as usize;
    Ok(bounds[at])
}

/// The `k` nearest in the whole scan of each of `queries`, streaming the positions once; in the
/// order given.
fn search_whole(positions: &PositionFile, queries: &[[f64; 3]], k: usize) -> Result<Vec<Vec<Neighbour>>> {
    let mut hoods: Vec<Vec<Neighbour>> = vec![Vec::new(); queries.len()];
    if queries.is_empty() {
        return Ok(hoods);
    }
    positions.read_chunks(&mut |first, chunk| {
        let index = NeighborIndex::build(chunk)?;
        hoods.par_iter_mut().zip(queries).for_each(|(hood, p)| {
            hood.extend(index.k_nearest(p, k).iter().map(|&(j, d)| ((first + j) as u32, d, chunk[j])));
            keep_nearest(hood, k);
        });
        Ok(())
    })?;
    Ok(hoods)
}

fn write_spacing(path: &Path, results: &[PointResult]) -> Result<()> {
    let mut buf = Vec::with_capacity(8 * results.len());
    for r in results {
        buf.extend_from_slice(&r.spacing.to_le_bytes());
    }
    crate::io::atomic::write_atomic(path, |w| w.write_all(&buf))
}

/// Reads a tile's spacing file (`count` values).
pub fn read_spacing(path: &Path, count: usize) -> Result<Vec<f64>> {
    let mut bytes = Vec::new();
    std::fs::File::open(path).and_then(|mut f| f.read_to_end(&mut bytes)).map_err(|e| Error::io(path, e))?;
    if bytes.len() != 8 * count {
        return Err(Error::parse(path, format!("{} bytes for {count} spacings", bytes.len())));
    }
    Ok(bytes.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes"))).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ply::{PlyData, PlyStream, write_ply};

    #[test]
    fn the_whole_scan_search_finds_the_exact_neighbours() {
        let dir = tempfile::tempdir().unwrap();
        let mut rng = crate::synthetic::Rng::new(5);
        let points: Vec<[f64; 3]> = (0..300_000)
            .map(|i| [(i % 600) as f64 * 0.01 + 1e-4 * rng.uniform(), (i / 600) as f64 * 0.01, 1e-4 * rng.uniform()])
            .collect();
        let path = dir.path().join("c.ply");
        write_ply(&path, &PlyData { cloud: crate::cloud::PointCloud::from_points(points), ..Default::default() })
            .unwrap();
        let stored = crate::io::ply::read_ply(&path).unwrap().cloud.points;
        let stream = PlyStream::open(&path).unwrap();
        let v =
            super::super::positions::write_positions(&stream, &path, &dir.path().join("p.tmp"), None, &|_, _, _| {})
                .unwrap();
        let queries: Vec<usize> = vec![0, 17, 599, 150_000, 299_999];
        let points: Vec<[f64; 3]> = queries.iter().map(|&i| stored[i]).collect();
        let found = search_whole(&v.positions, &points, 16).unwrap();
        assert_eq!(found.len(), queries.len());
        let index = NeighborIndex::build(&stored).unwrap();
        for (&i, hood) in queries.iter().zip(found) {
            let want: Vec<(u32, f64)> = index.k_nearest(&stored[i], 16).iter().map(|&(j, d)| (j as u32, d)).collect();
            let got: Vec<(u32, f64)> = hood.iter().map(|h| (h.0, h.1)).collect();
            assert_eq!(got, want, "query {i}");
        }
    }
}
