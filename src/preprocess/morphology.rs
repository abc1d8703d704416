//! Binary-image operations for the automatic masks: exact Euclidean distance transforms,
//! morphological opening and closing with a disc, connected components and hole filling.
//!
//! Discs are exact (through the squared Euclidean distance transform of Felzenszwalb and
//! Huttenlocher, "Distance Transforms of Sampled Functions", Theory of Computing 8, 2012), so the
//! cost does not grow with the radius. Pixels outside the image count as neither object nor
//! background: erosion does not eat in from the image border, and dilation does not grow from it.
//! Every operation gives the same result whatever the number of threads (rows and columns are
//! independent).

use rayon::prelude::*;

/// A binary image, row-major, `true` = object.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BinaryImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<bool>,
}

impl BinaryImage {
    /// An all-background image.
    pub fn new(width: usize, height: usize) -> Self {
        BinaryImage { width, height, data: vec![false; width * height] }
    }

    /// The pixel at (col, row).
    #[inline]
    pub fn get(&self, col: usize, row: usize) -> bool {
        self.data[row * self.width + col]
    }

    /// Number of object pixels.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&b| b).count()
    }
}

/// Stands in for "no seed pixel in reach" (finite, so the lower-envelope arithmetic stays exact).
const FAR: f64 = 1e20;

/// Squared Euclidean distance from every pixel to the nearest pixel whose value is `to`
/// (in pixels²; [`f64::INFINITY`] when the image has no such pixel).
pub fn squared_distance_to(img: &BinaryImage, to: bool) -> Vec<f64> {
    let (w, h) = (img.width, img.height);
    let mut d: Vec<f64> = img.data.iter().map(|&b| if b == to { 0.0 } else { FAR }).collect();
    if w == 0 || h == 0 {
        return d;
    }
    // Rows, then columns (through a transpose, so both passes run over contiguous slices).
    d.par_chunks_mut(w).for_each(distance_1d_in_place);
    let mut t = transpose(&d, w, h);
    t.par_chunks_mut(h).for_each(distance_1d_in_place);
    let mut out = transpose(&t, h, w);
    for v in &mut out {
        if *v >= FAR * 0.5 {
            *v = f64::INFINITY;
        }
    }
    out
}

fn transpose(src: &[f64], w: usize, h: usize) -> Vec<f64> {
    let mut out = vec![0.0; w * h];
    out.par_chunks_mut(h).enumerate().for_each(|(c, col)| {
        for (r, v) in col.iter_mut().enumerate() {
            *v = src[r * w + c];
        }
    });
    out
}

/// The 1-D squared distance transform of a sampled function (lower envelope of parabolas).
fn distance_1d_in_place(f: &mut [f64]) {
    let n = f.len();
    let src = f.to_vec();
    let mut v = vec![0usize; n];
    let mut z = vec![0.0f64; n + 1];
    let mut k = 0usize;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    let intersect = |q: usize, p: usize| {
        let (qf, pf) = (q as f64, p as f64);
        ((src[q] + qf * qf) - (src[p] + pf * pf)) / (2.0 * qf - 2.0 * pf)
    };
    for q in 1..n {
        let mut s = intersect(q, v[k]);
        while s <= z[k] {
            k -= 1;
            s = intersect(q, v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, out) in f.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let dq = q as f64 - v[k] as f64;
        *out = dq * dq + src[v[k]];
    }
}

/// Erosion by a disc of `radius` pixels: keeps the object pixels with no background pixel within
/// the radius.
pub fn erode(img: &BinaryImage, radius: f64) -> BinaryImage {
    let r2 = radius * radius;
    let d = squared_distance_to(img, false);
    BinaryImage { width: img.width, height: img.height, data: d.iter().map(|&v| v > r2).collect() }
}

/// Dilation by a disc of `radius` pixels: every pixel within the radius of an object pixel.
pub fn dilate(img: &BinaryImage, radius: f64) -> BinaryImage {
    let r2 = radius * radius;
    let d = squared_distance_to(img, true);
    BinaryImage { width: img.width, height: img.height, data: d.iter().map(|&v| v <= r2).collect() }
}

/// Opening (erosion, then dilation): removes specks and thin spurs narrower than the disc.
pub fn open(img: &BinaryImage, radius: f64) -> BinaryImage {
    dilate(&erode(img, radius), radius)
}

/// Closing (dilation, then erosion): closes gaps and cracks narrower than the disc.
pub fn close(img: &BinaryImage, radius: f64) -> BinaryImage {
    erode(&dilate(img, radius), radius)
}

/// Labels the 8-connected object components: a label per pixel (0 = background, components
/// numbered from 1 in scan order) and each component's size (index 0 unused).
pub fn label_components(img: &BinaryImage) -> (Vec<u32>, Vec<usize>) {
    let (w, h) = (img.width, img.height);
    let mut labels = vec![0u32; w * h];
    let mut sizes = vec![0usize];
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !img.data[start] || labels[start] != 0 {
            continue;
        }
        let label = sizes.len() as u32;
        let mut size = 0usize;
        labels[start] = label;
        stack.push(start);
        while let Some(i) = stack.pop() {
            size += 1;
            let (c, r) = ((i % w) as isize, (i / w) as isize);
            for dr in -1..=1isize {
                for dc in -1..=1isize {
                    let (nc, nr) = (c + dc, r + dr);
                    if nc < 0 || nr < 0 || nc >= w as isize || nr >= h as isize {
                        continue;
                    }
                    let j = nr as usize * w + nc as usize;
                    if img.data[j] && labels[j] == 0 {
                        labels[j] = label;
                        stack.push(j);
                    }
                }
            }
        }
        sizes.push(size);
    }
    (labels, sizes)
}

/// Only the largest 8-connected object component (the first in scan order on a tie); an empty
/// image stays empty.
pub fn keep_largest_component(img: &BinaryImage) -> BinaryImage {
    let (labels, sizes) = label_components(img);
    let Some((best, _)) = sizes.iter().enumerate().skip(1).max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0))) else {
        return img.clone();
    };
    let best = best as u32;
    BinaryImage { width: img.width, height: img.height, data: labels.iter().map(|&l| l == best).collect() }
}

/// Fills holes: background regions (4-connected, the dual of 8-connected objects) that do not
/// reach the image border become object.
pub fn fill_holes(img: &BinaryImage) -> BinaryImage {
    let (w, h) = (img.width, img.height);
    let mut outside = vec![false; w * h];
    let mut stack = Vec::new();
    let seed = |i: usize, outside: &mut Vec<bool>, stack: &mut Vec<usize>| {
        if !img.data[i] && !outside[i] {
            outside[i] = true;
            stack.push(i);
        }
    };
    for c in 0..w {
        seed(c, &mut outside, &mut stack);
        if h > 0 {
            seed((h - 1) * w + c, &mut outside, &mut stack);
        }
    }
    for r in 0..h {
        seed(r * w, &mut outside, &mut stack);
        if w > 0 {
            seed(r * w + w - 1, &mut outside, &mut stack);
        }
    }
    while let Some(i) = stack.pop() {
        let (c, r) = (i % w, i / w);
        let mut push = |j: usize| {
            if !img.data[j] && !outside[j] {
                outside[j] = true;
                stack.push(j);
            }
        };
        if c > 0 {
            push(i - 1);
        }
        if c + 1 < w {
            push(i + 1);
        }
        if r > 0 {
            push(i - w);
        }
        if r + 1 < h {
            push(i + w);
        }
    }
    BinaryImage { width: w, height: h, data: outside.iter().map(|&o| !o).collect() }
}

/// Intersection over union of two masks of the same size (1 when both are empty).
pub fn iou(a: &BinaryImage, b: &BinaryImage) -> f64 {
    let (mut inter, mut union) = (0usize, 0usize);
    for (&x, &y) in a.data.iter().zip(&b.data) {
        inter += usize::from(x && y);
        union += usize::from(x || y);
    }
    if union == 0 { 1.0 } else { inter as f64 / union as f64 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn from_rows(rows: &[&str]) -> BinaryImage {
        let h = rows.len();
        let w = rows[0].len();
        BinaryImage { width: w, height: h, data: rows.iter().flat_map(|r| r.bytes().map(|b| b == b'#')).collect() }
    }

    #[test]
    fn distance_transform_matches_brute_force() {
        let mut state = 12345u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let (w, h) = (23, 17);
        let img = BinaryImage { width: w, height: h, data: (0..w * h).map(|_| next() % 9 == 0).collect() };
        let d = squared_distance_to(&img, true);
        for r in 0..h {
            for c in 0..w {
                let mut best = f64::INFINITY;
                for rr in 0..h {
                    for cc in 0..w {
                        if img.get(cc, rr) {
                            let (dx, dy) = (c as f64 - cc as f64, r as f64 - rr as f64);
                            best = best.min(dx * dx + dy * dy);
                        }
                    }
                }
                assert_eq!(d[r * w + c], best, "({c}, {r})");
            }
        }
        assert!(squared_distance_to(&BinaryImage::new(4, 3), true).iter().all(|v| v.is_infinite()));
    }

    #[test]
    fn opening_removes_specks_and_closing_fills_cracks() {
        let img = from_rows(&[
            "..........", //
            ".#........",
            "....####..",
            "....####..",
            "....####..",
            "....####..",
            "..........",
        ]);
        let opened = open(&img, 1.0);
        assert!(!opened.get(1, 1), "speck survives");
        assert_eq!(opened.count(), 16 - 4, "a 4x4 square opened by a radius-1 disc loses its corners");
        let cracked = from_rows(&["#####", "#####", "##.##", "#####", "#####"]);
        assert!(close(&cracked, 1.0).get(2, 2));
    }

    #[test]
    fn largest_component_and_holes() {
        let img = from_rows(&[
            "##.......", //
            "##..####.",
            "....#..#.",
            "....####.",
            ".........",
        ]);
        let (_, sizes) = label_components(&img);
        assert_eq!(sizes[1..], [4, 10]);
        let largest = keep_largest_component(&img);
        assert_eq!(largest.count(), 10);
        assert!(!largest.get(0, 0));
        let filled = fill_holes(&largest);
        assert_eq!(filled.count(), 12);
        assert!(filled.get(5, 2) && filled.get(6, 2));
        // A background region touching the border is not a hole.
        let open_ring = from_rows(&["####", "#..#", "#..."]);
        assert_eq!(fill_holes(&open_ring), open_ring);
        assert_eq!(iou(&largest, &filled), 10.0 / 12.0);
    }
}
