//! A minimal line plot as a PNG (no fonts: captions go in the HTML around it), for the run
//! report's SICP convergence figure.

use image::{Rgb, RgbImage};

/// `values` against their index, on a log10 y axis when every value is positive, in a
/// `width` × `height` image with a light grid (one line per decade or per tenth of the range).
pub fn line_plot(values: &[f64], width: u32, height: u32) -> RgbImage {
    let mut img = RgbImage::from_pixel(width, height, Rgb([255, 255, 255]));
    let (l, r, t, b) = (40i64, width as i64 - 10, 10i64, height as i64 - 30);
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if finite.is_empty() || r <= l || b <= t {
        return img;
    }
    let log = finite.iter().all(|&v| v > 0.0);
    let f = |v: f64| if log { v.log10() } else { v };
    let (mut lo, mut hi) =
        finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(f(v)), b.max(f(v))));
    if log {
        lo = lo.floor();
        hi = hi.ceil().max(lo + 1.0);
    } else if hi - lo < 1e-12 {
        hi = lo + 1.0;
    }
    let grey = Rgb([220, 220, 220]);
    let grid_lines = if log { (hi - lo).round() as i64 } else { 10 };
    for k in 0..=grid_lines {
        let y = b - ((b - t) as f64 * k as f64 / grid_lines.max(1) as f64).round() as i64;
        for x in l..=r {
            img.put_pixel(x as u32, y as u32, grey);
        }
    }
    for y in t..=b {
        img.put_pixel(l as u32, y as u32, Rgb([0, 0, 0]));
    }
    for x in l..=r {
        img.put_pixel(x as u32, b as u32, Rgb([0, 0, 0]));
    }
    let n = values.len().max(2) - 1;
    let px = |i: usize| l + ((r - l) as f64 * i as f64 / n as f64).round() as i64;
    let py = |v: f64| b - ((b - t) as f64 * (f(v) - lo) / (hi - lo)).round() as i64;
    let mut prev: Option<(i64, i64)> = None;
    for (i, &v) in values.iter().enumerate() {
        if !v.is_finite() || (log && v <= 0.0) {
            prev = None;
            continue;
        }
        let p = (px(i), py(v));
        if let Some(q) = prev {
            draw_line(&mut img, q, p, Rgb([200, 40, 30]));
        }
        for dy in -1..=1 {
            for dx in -1..=1 {
                put(&mut img, p.0 + dx, p.1 + dy, Rgb([200, 40, 30]));
            }
        }
        prev = Some(p);
    }
    img
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn draw_line(img: &mut RgbImage, a: (i64, i64), b: (i64, i64), c: Rgb<u8>) {
    let steps = (b.0 - a.0).abs().max((b.1 - a.1).abs()).max(1);
    for s in 0..=steps {
        let x = a.0 + (b.0 - a.0) * s / steps;
        let y = a.1 + (b.1 - a.1) * s / steps;
        put(img, x, y, c);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_falling_curve_goes_from_top_left_to_bottom_right() {
        let img = line_plot(&[100.0, 10.0, 1.0, 0.1], 200, 120);
        let red = |x: u32, y: u32| img.get_pixel(x, y)[0] == 200;
        // First point at the left edge near the top, last at the right edge near the bottom.
        assert!((8..14).any(|y| red(40, y)), "start");
        assert!((86..92).any(|y| red(190, y)), "end");
    }
}
