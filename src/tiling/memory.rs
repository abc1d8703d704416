//! How much memory the colouring needs, and the cap it must stay under.

use crate::error::{Error, Result};

/// Bytes one photo being prepared holds per pixel: the 8-bit image, its depth buffer, mask,
/// depth-edge flags and the distance transforms' work rows (measured at 21 MP: about 10).
pub const PHOTO_BYTES_PER_PIXEL: u64 = 12;
/// In-memory colouring per scan point, blending only: the scan, its normals, the accumulators
/// and the output (measured at the FZ36147 scale: about 170).
pub const IN_MEMORY_BYTES_PER_POINT: u64 = 220;
/// In-memory colouring per scan point with the local correction (observations, compact photo
/// copies amortised, fields; measured at the FZ36147 scale: about 800).
pub const CORRECTION_BYTES_PER_POINT: u64 = 1000;
/// Per triangle held by the in-memory path (indices and the spatially ordered copy).
pub const IN_MEMORY_BYTES_PER_FACE: u64 = 28;
/// The planner's fixed tables and chunks: the Morton cells' counts and tiles (2^21 × 2 × u32),
/// a chunk of 2^18 triangles with their corners (read and decoded) and the buckets' buffers.
pub const PLAN_FIXED_BYTES: u64 = 48 << 20;
/// The planner per vertex whose position it holds (3 × f64).
pub const POSITION_BYTES: u64 = 24;
/// The planner per vertex of the range whose normals are being summed (3 × f64).
pub const NORMAL_SUM_BYTES: u64 = 24;
/// A tile job per tile point: the tile record, the accumulator and the tile's output.
pub const TILE_BYTES_PER_POINT: u64 = 200;
/// A tile job per tile point with the local correction: besides the above, each point's best
/// photos (observations), its blended and corrected colours, and the photos' compact copies of
/// the part the tile covers, amortised.
pub const TILE_CORRECTION_BYTES_PER_POINT: u64 = 700;
/// The correction's global fit per photo pixel, were it to hold whole copies: the 8-bit planes
/// and the coarse level.
pub const FIT_BYTES_PER_PHOTO_PIXEL: u64 = 4;
/// How far, on average, an anchor's window is stretched into another photo's pixels (the map
/// between the two views; the copies hold what the actual maps reach).
const FIT_TYPICAL_STRETCH: f64 = 1.5;
/// The merge per vertex of the range it assembles.
pub const MERGE_BYTES_PER_POINT: u64 = 64;
/// Fixed overhead of a process: code, allocator, buffers.
pub const BASE_BYTES: u64 = 96 << 20;
/// The smallest tile worth a job.
pub const MIN_TILE_POINTS: u64 = 4096;

/// A memory cap in bytes, and how many photos are prepared at once under it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MemoryBudget {
    pub cap_bytes: u64,
    pub photos_in_flight: u64,
}

impl MemoryBudget {
    pub fn new(cap_bytes: u64) -> Self {
        MemoryBudget { cap_bytes, photos_in_flight: rayon::current_num_threads().max(1) as u64 }
    }

    /// The default cap: 60 % of the memory the system reports available (4 GiB when it does
    /// not say).
    pub fn default_cap() -> u64 {
        available_bytes().map_or(4 << 30, |b| b / 10 * 6)
    }

    /// Bytes of the photos prepared at once (the largest photo, times the photos in flight).
    pub fn photo_bytes(&self, largest_photo_pixels: u64) -> u64 {
        largest_photo_pixels * PHOTO_BYTES_PER_PIXEL * self.photos_in_flight
    }

    /// The in-memory colouring's estimate for a scan.
    pub fn in_memory_need(&self, points: u64, faces: u64, largest_photo_pixels: u64, correcting: bool) -> u64 {
        let per_point = if correcting { CORRECTION_BYTES_PER_POINT } else { IN_MEMORY_BYTES_PER_POINT };
        BASE_BYTES + points * per_point + faces * IN_MEMORY_BYTES_PER_FACE + self.photo_bytes(largest_photo_pixels)
    }

    /// In memory or tile by tile, for a scan of `points` vertices and `faces` face records
    /// coloured from photos of at most `largest_photo_pixels` pixels (with the local correction
    /// when `correcting`): tiled when a tile size is given (`tile_points`), or when
    /// [`MemoryBudget::in_memory_need`] is over the cap; a need equal to the cap stays in memory.
    pub fn placement(
        &self,
        points: u64,
        faces: u64,
        largest_photo_pixels: u64,
        correcting: bool,
        tile_points: Option<usize>,
    ) -> Placement {
        if tile_points.is_some() {
            return Placement::TiledOnRequest;
        }
        let need_bytes = self.in_memory_need(points, faces, largest_photo_pixels, correcting);
        if need_bytes > self.cap_bytes {
            Placement::TiledOverCap { need_bytes, cap_bytes: self.cap_bytes }
        } else {
            Placement::InMemory { need_bytes }
        }
    }

    /// The planner's least need: its tables, one photo's depth buffer, and room for a range of
    /// a tile's worth of positions. Independent of the scan's size.
    pub fn plan_need(&self, largest_photo_pixels: u64) -> u64 {
        BASE_BYTES + PLAN_FIXED_BYTES + largest_photo_pixels * 4 + MIN_TILE_POINTS * POSITION_BYTES
    }

    /// Bytes the planner may give the scan's positions (held whole when they fit) or the ranges
    /// of its out-of-core passes: half of what its tables and one depth buffer leave, so that
    /// the depth passes that follow keep room for photos.
    pub fn plan_room(&self, largest_photo_pixels: u64) -> u64 {
        let fixed = BASE_BYTES + PLAN_FIXED_BYTES + largest_photo_pixels * 4;
        (self.cap_bytes.saturating_sub(fixed) / 2).max(MIN_TILE_POINTS * POSITION_BYTES)
    }

    /// The largest tile a tile job can hold under the cap with its photos in flight, or an
    /// error with the figure needed for the smallest tile.
    pub fn tile_points(&self, largest_photo_pixels: u64, correcting: bool) -> Result<u64> {
        let fixed = BASE_BYTES + self.photo_bytes(largest_photo_pixels);
        let per_point = if correcting { TILE_CORRECTION_BYTES_PER_POINT } else { TILE_BYTES_PER_POINT };
        let need = fixed + MIN_TILE_POINTS * per_point;
        if self.cap_bytes < need {
            return Err(too_small(self.cap_bytes, need, "one tile and the photos prepared at once"));
        }
        Ok((self.cap_bytes - fixed) / per_point)
    }

    /// The correction's global fit, made by the planner: the sampled vertices as the in-memory
    /// correction holds them, the photos' blocks around the anchors (`copy_bytes`, from
    /// [`fit_copy_bytes`]) and the photos prepared at once.
    pub fn fit_need(&self, sampled: u64, copy_bytes: u64, largest_photo_pixels: u64) -> u64 {
        BASE_BYTES
            + PLAN_FIXED_BYTES
            + sampled * CORRECTION_BYTES_PER_POINT
            + copy_bytes
            + self.photo_bytes(largest_photo_pixels)
    }

    /// Checks the global fit fits under the cap.
    pub fn check_fit(&self, sampled: u64, copy_bytes: u64, largest_photo_pixels: u64) -> Result<()> {
        let need = self.fit_need(sampled, copy_bytes, largest_photo_pixels);
        if self.cap_bytes < need {
            return Err(too_small(
                self.cap_bytes,
                need,
                &format!(
                    "the correction's global fit ({sampled} sampled vertices and {:.2} GiB of the photos around its anchors; `--correction paper` or `off` need no fit)",
                    copy_bytes as f64 / (1u64 << 30) as f64
                ),
            ));
        }
        Ok(())
    }

    /// Checks the planner fits under the cap.
    pub fn check_plan(&self, largest_photo_pixels: u64) -> Result<()> {
        let need = self.plan_need(largest_photo_pixels);
        if self.cap_bytes < need {
            return Err(too_small(self.cap_bytes, need, "the tile planner"));
        }
        Ok(())
    }

    /// Vertices whose normals the planner sums in one pass over the faces, besides the `held`
    /// bytes of positions and the depth buffer it keeps room for (at least a tile's worth, at
    /// most all).
    pub fn normal_range(&self, points: u64, held: u64, largest_photo_pixels: u64) -> u64 {
        let free = self.cap_bytes.saturating_sub(self.plan_need(largest_photo_pixels) + held);
        (free / NORMAL_SUM_BYTES).max(MIN_TILE_POINTS).min(points.max(1))
    }

    /// Photos whose depth buffers the planner can draw in one pass over the faces, besides the
    /// `held` bytes of positions.
    pub fn depth_batch(&self, held: u64, photo_pixels: u64) -> u64 {
        let free = self.cap_bytes.saturating_sub(BASE_BYTES + PLAN_FIXED_BYTES + held);
        (free / (photo_pixels * 4).max(1)).max(1)
    }

    /// Vertices the merge assembles at once.
    pub fn merge_range(&self) -> u64 {
        (self.cap_bytes.saturating_sub(BASE_BYTES) / MERGE_BYTES_PER_POINT).max(MIN_TILE_POINTS)
    }
}

/// Where a scan is coloured: whole in memory, or tile by tile. The one decision both
/// `photofuse colorize` and `photofuse run` ask ([`MemoryBudget::placement`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Placement {
    /// The in-memory colouring's estimate is within the cap.
    InMemory { need_bytes: u64 },
    /// Tiles were asked for (a tile size given), whatever the memory.
    TiledOnRequest,
    /// The in-memory colouring's estimate is over the cap.
    TiledOverCap { need_bytes: u64, cap_bytes: u64 },
}

impl Placement {
    pub fn is_tiled(&self) -> bool {
        !matches!(self, Placement::InMemory { .. })
    }

    /// Why the scan goes tile by tile when nobody asked for it: `the scan needs about 1.20 GiB
    /// in memory, more than the cap of 1.00 GiB`; `None` otherwise.
    pub fn over_cap_reason(&self) -> Option<String> {
        match *self {
            Placement::TiledOverCap { need_bytes, cap_bytes } => Some(format!(
                "the scan needs about {} in memory, more than the cap of {}",
                format_bytes(need_bytes),
                format_bytes(cap_bytes)
            )),
            Placement::InMemory { .. } | Placement::TiledOnRequest => None,
        }
    }
}

fn too_small(cap: u64, need: u64, what: &str) -> Error {
    Error::invalid_param(
        "max-memory",
        format!("{} is too small for {what}: at least {} is needed", format_bytes(cap), format_bytes(need)),
    )
}

/// `MemAvailable` from /proc/meminfo, in bytes.
fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// This process's peak resident set size so far (`VmHWM` in /proc/self/status), bytes.
pub fn peak_rss_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Parses `6GiB`, `6G`, `512MiB`, `512M`, `2.5GB` or a plain number of bytes (GB = GiB here:
/// memory is counted in powers of two).
pub fn parse_bytes(s: &str) -> Result<u64> {
    let t = s.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let value: f64 = num.parse().map_err(|_| Error::invalid_param("max-memory", format!("`{s}` is not a size")))?;
    let scale: u64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1,
        "k" | "kb" | "kib" => 1 << 10,
        "m" | "mb" | "mib" => 1 << 20,
        "g" | "gb" | "gib" => 1 << 30,
        "t" | "tb" | "tib" => 1 << 40,
        other => return Err(Error::invalid_param("max-memory", format!("`{s}`: unknown unit `{other}`"))),
    };
    let bytes = value * scale as f64;
    if !(1.0..1e18).contains(&bytes) {
        return Err(Error::invalid_param("max-memory", format!("`{s}` is not a usable size")));
    }
    Ok(bytes as u64)
}

/// `1.50 GiB`, `640 MiB`.
pub fn format_bytes(b: u64) -> String {
    if b >= 1 << 30 {
        format!("{:.2} GiB", b as f64 / (1u64 << 30) as f64)
    } else {
        format!("{} MiB", b.div_ceil(1 << 20))
    }
}

/// The global fit's copies of the photos (`photo_pixels` in all): the blocks around each
/// anchor's observations at full resolution and at the coarse level, for `params.max_anchors`
/// anchors seen by `per_point` photos each, windows stretched by a typical map; never more than
/// whole copies. Independent of the scan's size, and of the photos' number once they outnumber
/// what the anchors reach.
pub fn fit_copy_bytes(
    photo_pixels: u64,
    params: &crate::correction::CorrectionParams,
    sizes: crate::correction::ResolvedSizes,
) -> u64 {
    let hb = sizes.half_block as f64;
    let block = 16.0;
    let fine = 2.0 * (FIT_TYPICAL_STRETCH * (hb + 3.0) + sizes.search_px + 3.0) + block;
    let coarse =
        2.0 * (FIT_TYPICAL_STRETCH * (hb + crate::correction::CorrectionParams::TOP_RADIUS as f64) + 2.0) + block;
    let per_observation = 3.0 * (fine * fine + coarse * coarse);
    let observations = (params.max_anchors * params.per_point()) as f64;
    // The block tables: 4 bytes a block of 16 × 16 at full resolution.
    let tables = photo_pixels / 64;
    ((observations * per_observation) as u64).min(photo_pixels * FIT_BYTES_PER_PHOTO_PIXEL) + tables
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_bad_ones_are_refused() {
        assert_eq!(parse_bytes("6GiB").unwrap(), 6 << 30);
        assert_eq!(parse_bytes("512M").unwrap(), 512 << 20);
        assert_eq!(parse_bytes("2.5g").unwrap(), 5 << 29);
        assert_eq!(parse_bytes("1000").unwrap(), 1000);
        for bad in ["", "x", "6 parsecs", "-1G", "0"] {
            let e = parse_bytes(bad).unwrap_err().to_string();
            assert!(e.contains("max-memory"), "{bad}: {e}");
        }
    }

    #[test]
    fn placement_tiles_only_above_the_cap_or_on_request() {
        let budget = MemoryBudget { cap_bytes: 0, photos_in_flight: 2 };
        let (points, faces, pixels) = (100_000u64, 200_000u64, 1_000_000u64);
        let need = budget.in_memory_need(points, faces, pixels, false);
        assert_eq!(
            need,
            BASE_BYTES + points * IN_MEMORY_BYTES_PER_POINT + faces * IN_MEMORY_BYTES_PER_FACE + 2 * pixels * PHOTO_BYTES_PER_PIXEL
        );
        // A need equal to the cap fits; one byte more does not.
        let at = MemoryBudget { cap_bytes: need, ..budget };
        assert_eq!(at.placement(points, faces, pixels, false, None), Placement::InMemory { need_bytes: need });
        assert!(!at.placement(points, faces, pixels, false, None).is_tiled());
        let below = MemoryBudget { cap_bytes: need - 1, ..budget };
        let p = below.placement(points, faces, pixels, false, None);
        assert_eq!(p, Placement::TiledOverCap { need_bytes: need, cap_bytes: need - 1 });
        assert!(p.is_tiled());
        let reason = p.over_cap_reason().unwrap();
        assert!(reason.starts_with("the scan needs about ") && reason.contains("more than the cap of"), "{reason}");
        // The correction's larger need tips the same scan over the same cap.
        assert!(at.placement(points, faces, pixels, true, None).is_tiled());
        let need_corr = budget.in_memory_need(points, faces, pixels, true);
        assert_eq!(need_corr - need, points * (CORRECTION_BYTES_PER_POINT - IN_MEMORY_BYTES_PER_POINT));
        // A tile size given tiles whatever the memory, and says no over-cap reason.
        let huge = MemoryBudget { cap_bytes: u64::MAX, ..budget };
        assert_eq!(huge.placement(points, faces, pixels, true, Some(5000)), Placement::TiledOnRequest);
        assert_eq!(huge.placement(points, faces, pixels, true, Some(5000)).over_cap_reason(), None);
        assert_eq!(huge.placement(points, faces, pixels, true, None).over_cap_reason(), None);
        // An empty scan without photos needs only the process's base.
        let base = MemoryBudget { cap_bytes: BASE_BYTES, ..budget };
        assert_eq!(base.placement(0, 0, 0, true, None), Placement::InMemory { need_bytes: BASE_BYTES });
    }

    #[test]
    fn a_cap_too_small_for_one_tile_names_the_figure() {
        let budget = MemoryBudget { cap_bytes: 200 << 20, photos_in_flight: 2 };
        // Two 20 MP photos in flight need about 480 MB.
        let e = budget.tile_points(20_000_000, false).unwrap_err().to_string();
        assert!(e.contains("at least") && e.contains("MiB"), "{e}");
        let budget = MemoryBudget { cap_bytes: 6 << 30, photos_in_flight: 2 };
        let t = budget.tile_points(20_000_000, false).unwrap();
        assert!(t > 10_000_000 && t < 40_000_000, "{t}");
        // The planner's need does not grow with the scan: a billion vertices are planned under
        // 6 GiB, in ranges of positions (24 bytes a vertex) of at most half the room.
        assert!(budget.check_plan(20_000_000).is_ok());
        assert!(budget.plan_room(20_000_000) < 3 << 30);
        assert!(MemoryBudget { cap_bytes: 200 << 20, photos_in_flight: 2 }.check_plan(20_000_000).is_err());
        // Scans smaller than the smallest tile (a regression: this panicked).
        assert_eq!(budget.normal_range(3721, 0, 20_000), 3721);
        assert_eq!(MemoryBudget { cap_bytes: 1, photos_in_flight: 1 }.normal_range(3721, 0, 20_000), 3721);
        let one = MemoryBudget { cap_bytes: 1, photos_in_flight: 1 };
        assert_eq!(one.normal_range(100_000, 0, 20_000), MIN_TILE_POINTS);
    }
}
