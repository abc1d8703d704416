//! Filling texels no photo coloured: ring-by-ring averaging from known neighbours (within a
//! chart for its unseen texels, across the atlas for gutters), then push-pull for what is left,
//! so every texel holds a colour from the model and mipmaps never average in a background.
//! Every pass reads the previous ring's state only, so the result does not depend on order or
//! thread count.

/// A texel's state in an atlas being filled.
pub const EMPTY: u8 = 0;
/// Coloured by a photo (or filled, below): a source for its neighbours.
pub const KNOWN: u8 = 1;
/// Inside a chart but seen by no photo: to be filled from the chart.
pub const UNSEEN: u8 = 2;

/// Fills texels of state `target` inside the rectangle `(x0, y0, w, h)` of a `width`-wide atlas
/// from their `KNOWN` 8-neighbours, ring by ring, at most `max_rings` rings; filled texels become
/// `KNOWN`. Returns how many were filled.
pub fn flood(
    colour: &mut [[f32; 3]],
    state: &mut [u8],
    width: u32,
    rect: (u32, u32, u32, u32),
    target: u8,
    max_rings: usize,
) -> usize {
    let (x0, y0, w, h) = rect;
    let (x1, y1) = (x0 + w, y0 + h);
    let idx = |x: u32, y: u32| y as usize * width as usize + x as usize;
    let neighbours = move |x: u32, y: u32| {
        let mut out = [(0u32, 0u32); 8];
        let mut n = 0;
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if (dx, dy) != (0, 0) && nx >= x0 as i64 && ny >= y0 as i64 && nx < x1 as i64 && ny < y1 as i64 {
                    out[n] = (nx as u32, ny as u32);
                    n += 1;
                }
            }
        }
        (out, n)
    };
    // First frontier: targets with a known neighbour.
    let mut frontier: Vec<(u32, u32)> = Vec::new();
    for y in y0..y1 {
        for x in x0..x1 {
            if state[idx(x, y)] == target {
                let (nb, n) = neighbours(x, y);
                if nb[..n].iter().any(|&(a, b)| state[idx(a, b)] == KNOWN) {
                    frontier.push((x, y));
                }
            }
        }
    }
    let mut filled = 0;
    let mut queued = vec![false; 0];
    for _ in 0..max_rings {
        if frontier.is_empty() {
            break;
        }
        let updates: Vec<[f32; 3]> = frontier
            .iter()
            .map(|&(x, y)| {
                let (nb, n) = neighbours(x, y);
                let mut sum = [0f32; 3];
                let mut count = 0f32;
                for &(a, b) in &nb[..n] {
                    if state[idx(a, b)] == KNOWN {
                        let c = colour[idx(a, b)];
                        sum = [sum[0] + c[0], sum[1] + c[1], sum[2] + c[2]];
                        count += 1.0;
                    }
                }
                sum.map(|s| s / count)
            })
            .collect();
        for (&(x, y), c) in frontier.iter().zip(updates) {
            colour[idx(x, y)] = c;
            state[idx(x, y)] = KNOWN;
        }
        filled += frontier.len();
        // Next ring: targets next to the ring just filled, once each, in scan order.
        if queued.is_empty() {
            queued = vec![false; w as usize * h as usize];
        }
        let mut next = Vec::new();
        for &(x, y) in &frontier {
            let (nb, n) = neighbours(x, y);
            for &(a, b) in &nb[..n] {
                let q = (b - y0) as usize * w as usize + (a - x0) as usize;
                if state[idx(a, b)] == target && !queued[q] {
                    queued[q] = true;
                    next.push((a, b));
                }
            }
        }
        next.sort_unstable_by_key(|&(x, y)| (y, x));
        frontier = next;
    }
    filled
}

/// Push-pull: every texel not `KNOWN` gets the average of the known texels of its block at the
/// finest pyramid level where that block holds any. `fallback` is used when none is known.
pub fn push_pull(colour: &mut [[f32; 3]], state: &[u8], width: u32, height: u32, fallback: [f32; 3]) {
    // Pull: weighted averages up a pyramid.
    let mut levels: Vec<(Vec<[f32; 3]>, Vec<f32>, u32, u32)> = Vec::new();
    let base_w: Vec<f32> = state.iter().map(|&s| if s == KNOWN { 1.0 } else { 0.0 }).collect();
    let base_c: Vec<[f32; 3]> = colour.iter().zip(&base_w).map(|(c, &w)| c.map(|v| v * w)).collect();
    levels.push((base_c, base_w, width, height));
    while {
        let (_, _, w, h) = levels.last().unwrap();
        *w > 1 || *h > 1
    } {
        let (c, wt, w, h) = levels.last().unwrap();
        let (nw, nh) = (w.div_ceil(2), h.div_ceil(2));
        let mut pc = vec![[0f32; 3]; nw as usize * nh as usize];
        let mut pw = vec![0f32; nw as usize * nh as usize];
        for y in 0..*h {
            for x in 0..*w {
                let i = y as usize * *w as usize + x as usize;
                let j = (y / 2) as usize * nw as usize + (x / 2) as usize;
                pw[j] += wt[i];
                for k in 0..3 {
                    pc[j][k] += c[i][k];
                }
            }
        }
        levels.push((pc, pw, nw, nh));
    }
    // Push: from the top down, an empty block takes its parent's average.
    let top = levels.len() - 1;
    let mut parent: Vec<[f32; 3]> = {
        let (c, w, _, _) = &levels[top];
        vec![if w[0] > 0.0 { c[0].map(|v| v / w[0]) } else { fallback }]
    };
    for l in (0..top).rev() {
        let (c, w, lw, lh) = &levels[l];
        let pw = levels[l + 1].2;
        let mut here = vec![[0f32; 3]; *lw as usize * *lh as usize];
        for y in 0..*lh {
            for x in 0..*lw {
                let i = y as usize * *lw as usize + x as usize;
                here[i] = if w[i] > 0.0 {
                    c[i].map(|v| v / w[i])
                } else {
                    parent[(y / 2) as usize * pw as usize + (x / 2) as usize]
                };
            }
        }
        parent = here;
    }
    for (i, c) in colour.iter_mut().enumerate() {
        if state[i] != KNOWN {
            *c = parent[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flooding_spreads_ring_by_ring_and_push_pull_fills_the_rest() {
        let (w, h) = (16u32, 8u32);
        let mut colour = vec![[0f32; 3]; 128];
        let mut state = vec![EMPTY; 128];
        colour[3 * 16 + 3] = [1.0, 0.5, 0.25];
        state[3 * 16 + 3] = KNOWN;
        let filled = flood(&mut colour, &mut state, w, (0, 0, 8, 8), EMPTY, 2);
        assert_eq!(filled, 24); // two rings of 8 and 16 texels round (3, 3)
        assert_eq!(colour[5 * 16 + 5], [1.0, 0.5, 0.25]);
        assert_eq!(state[6 * 16 + 6], EMPTY);
        push_pull(&mut colour, &state, w, h, [0.0; 3]);
        assert!(colour.iter().all(|c| *c == [1.0, 0.5, 0.25]));
    }
}
