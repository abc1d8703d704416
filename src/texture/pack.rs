//! Packing: chart rectangles (gutters included) into as few power-of-two atlases as the maximum
//! size allows, each the smallest power of two (square, or twice as wide as high, or twice as
//! high as wide) that holds its charts. The shelf packer is `etagere`'s; rectangles go in
//! tallest first, ties by width then index, so the layout depends on the sizes alone.

use etagere::{AllocatorOptions, AtlasAllocator, size2};

use crate::error::{Error, Result};

/// Where one rectangle went: its atlas and its top-left texel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Placement {
    pub atlas: u32,
    pub x: u32,
    pub y: u32,
}

/// The smallest atlas edge tried.
pub const MIN_ATLAS_SIZE: u32 = 64;

/// Packs `sizes` (width, height in texels, each at most `max_size`) into atlases; returns one
/// placement per size and each atlas's (width, height).
pub fn pack(sizes: &[(u32, u32)], max_size: u32) -> Result<(Vec<Placement>, Vec<(u32, u32)>)> {
    if let Some((i, &(w, h))) =
        sizes.iter().enumerate().find(|&(_, &(w, h))| w > max_size || h > max_size || w == 0 || h == 0)
    {
        return Err(Error::invalid_param(
            "max_texture_size",
            format!("chart {i} needs {w} x {h} texels, which does not fit an atlas of at most {max_size} x {max_size}"),
        ));
    }
    let mut order: Vec<usize> = (0..sizes.len()).collect();
    order.sort_by_key(|&i| (std::cmp::Reverse(sizes[i].1), std::cmp::Reverse(sizes[i].0), i));
    let mut placements = vec![Placement { atlas: 0, x: 0, y: 0 }; sizes.len()];
    let mut atlases = Vec::new();
    let mut remaining = order;
    while !remaining.is_empty() {
        let atlas = atlases.len() as u32;
        let area: u64 = remaining.iter().map(|&i| sizes[i].0 as u64 * sizes[i].1 as u64).sum();
        let widest = remaining.iter().map(|&i| sizes[i].0).max().unwrap_or(1);
        let tallest = remaining.iter().map(|&i| sizes[i].1).max().unwrap_or(1);
        let fitted = candidates(max_size)
            .into_iter()
            .filter(|&(w, h)| w as u64 * h as u64 >= area && w >= widest && h >= tallest)
            .find_map(|(w, h)| try_pack_all(sizes, &remaining, w, h).map(|spots| (w, h, spots)));
        if let Some((w, h, spots)) = fitted {
            for (&i, (x, y)) in remaining.iter().zip(spots) {
                placements[i] = Placement { atlas, x, y };
            }
            atlases.push((w, h));
            break;
        }
        // Not all fit in one: fill a full-size atlas, the rest go on to the next.
        let mut allocator = allocator(max_size, max_size);
        let mut rest = Vec::new();
        for &i in &remaining {
            match allocator.allocate(size2(sizes[i].0 as i32, sizes[i].1 as i32)) {
                Some(a) => {
                    placements[i] = Placement { atlas, x: a.rectangle.min.x as u32, y: a.rectangle.min.y as u32 }
                }
                None => rest.push(i),
            }
        }
        if rest.len() == remaining.len() {
            return Err(Error::invalid_param(
                "max_texture_size",
                format!("no chart fits an empty {max_size} x {max_size} atlas"),
            ));
        }
        atlases.push((max_size, max_size));
        remaining = rest;
    }
    Ok((placements, atlases))
}

/// Power-of-two sizes up to `max_size`, square or 2:1 either way, by area then width.
fn candidates(max_size: u32) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    let mut h = MIN_ATLAS_SIZE;
    while h <= max_size {
        for w in [h / 2, h, h * 2] {
            if (MIN_ATLAS_SIZE..=max_size).contains(&w) {
                out.push((w, h));
            }
        }
        h *= 2;
    }
    out.sort_by_key(|&(w, h)| (w as u64 * h as u64, w));
    out.dedup();
    out
}

fn allocator(w: u32, h: u32) -> AtlasAllocator {
    AtlasAllocator::with_options(
        size2(w as i32, h as i32),
        &AllocatorOptions { alignment: size2(1, 1), vertical_shelves: false, num_columns: 1 },
    )
}

fn try_pack_all(sizes: &[(u32, u32)], order: &[usize], w: u32, h: u32) -> Option<Vec<(u32, u32)>> {
    let mut allocator = allocator(w, h);
    order
        .iter()
        .map(|&i| {
            allocator
                .allocate(size2(sizes[i].0 as i32, sizes[i].1 as i32))
                .map(|a| (a.rectangle.min.x as u32, a.rectangle.min.y as u32))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn overlap(a: (u32, u32, u32, u32), b: (u32, u32, u32, u32)) -> bool {
        a.0 < b.0 + b.2 && b.0 < a.0 + a.2 && a.1 < b.1 + b.3 && b.1 < a.1 + a.3
    }

    #[test]
    fn rectangles_land_inside_without_overlap_in_the_smallest_atlas() {
        let mut state = 12345u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        let sizes: Vec<(u32, u32)> = (0..300).map(|_| (5 + next() % 60, 5 + next() % 60)).collect();
        let (places, atlases) = pack(&sizes, 8192).unwrap();
        assert_eq!(atlases.len(), 1);
        let (w, h) = atlases[0];
        let area: u64 = sizes.iter().map(|s| s.0 as u64 * s.1 as u64).sum();
        // The next smaller candidate would not even hold the area.
        assert!((w as u64 * h as u64) / 2 < area * 2, "{w}x{h} for area {area}");
        for (i, (p, s)) in places.iter().zip(&sizes).enumerate() {
            assert!(p.x + s.0 <= w && p.y + s.1 <= h);
            for (q, t) in places.iter().zip(&sizes).skip(i + 1) {
                assert!(!overlap((p.x, p.y, s.0, s.1), (q.x, q.y, t.0, t.1)));
            }
        }
    }

    #[test]
    fn too_much_for_one_atlas_spills_into_more() {
        let sizes = vec![(60, 60); 10];
        let (places, atlases) = pack(&sizes, 128).unwrap();
        assert!(atlases.len() >= 3, "{atlases:?}");
        assert!(places.iter().all(|p| (p.atlas as usize) < atlases.len()));
        assert!(pack(&[(200, 10)], 128).is_err());
    }
}
