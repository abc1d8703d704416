//! `--report`: before/after crops of the regions the correction changed most, so a user sees
//! what it did. Each crop is a tile of one photo's view of the model, the points splatted with
//! a depth test (nearest point wins), once with the blended colours and once with the corrected
//! ones, side by side and enlarged.

use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};

use crate::camera::Camera;
use crate::error::{Error, Result};

/// One written crop.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportCrop {
    pub path: PathBuf,
    /// The photo the region is seen from, and the tile's top-left pixel and side.
    pub photo: usize,
    pub origin: [u32; 2],
    pub side: u32,
    /// Mean colour change (L1, 0..3) of the points in the tile.
    pub mean_change: f32,
}

/// Writes up to `count` crops `crop_NN_<photo stem>.png` into `dir` (created if needed): the
/// tiles of side ≈ 1/6 of the smaller image side with the largest summed colour change between
/// `before` and `after`, at most one per photo. Points with `seen[i] == 0` are skipped.
pub fn write_report(
    dir: &Path,
    (points, faces): (&[[f64; 3]], Option<&[[u32; 3]]>),
    cameras: &[Camera],
    before: &[[f32; 3]],
    after: &[[f32; 3]],
    seen: &[u16],
    count: usize,
) -> Result<Vec<ReportCrop>> {
    if before.len() != points.len() || after.len() != points.len() || seen.len() != points.len() {
        return Err(Error::invalid_param("report", "colour arrays and points differ in length"));
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let change: Vec<f32> = before
        .iter()
        .zip(after)
        .zip(seen)
        .map(|((b, a), &k)| if k > 0 { (0..3).map(|c| (a[c] - b[c]).abs()).sum() } else { 0.0 })
        .collect();
    // Per photo, its best tile.
    let mut candidates: Vec<(f32, usize, [u32; 2], u32, usize)> = Vec::new();
    for (k, cam) in cameras.iter().enumerate() {
        let side = (cam.width.min(cam.height) / 6).max(16);
        let (tx, ty) = (cam.width.div_ceil(side), cam.height.div_ceil(side));
        let mut sums = vec![(0.0f32, 0usize); (tx * ty) as usize];
        for (p, &c) in points.iter().zip(&change) {
            if c <= 0.0 {
                continue;
            }
            let Some(u) = cam.project(*p) else { continue };
            if u[0] < 0.0 || u[1] < 0.0 || u[0] >= cam.width as f64 || u[1] >= cam.height as f64 {
                continue;
            }
            let t = (u[1] as u32 / side * tx + u[0] as u32 / side) as usize;
            sums[t].0 += c;
            sums[t].1 += 1;
        }
        if let Some((t, s)) = sums.iter().enumerate().max_by(|a, b| a.1.0.total_cmp(&b.1.0))
            && s.0 > 0.0
        {
            let t = t as u32;
            candidates.push((s.0, k, [(t % tx) * side, (t / tx) * side], side, s.1));
        }
    }
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut out = Vec::new();
    for (n, &(sum, k, origin, side, npts)) in candidates.iter().take(count).enumerate() {
        let cam = &cameras[k];
        let img = render_pair(points, faces, cam, origin, side, before, after, seen);
        let stem = Path::new(&cam.name).file_stem().unwrap_or_default().to_string_lossy().into_owned();
        let path = dir.join(format!("crop_{n:02}_{stem}.png"));
        crate::io::atomic::save_png_atomic(&path, &image::DynamicImage::ImageRgb8(img))?;
        out.push(ReportCrop { path, photo: k, origin, side, mean_change: sum / npts.max(1) as f32 });
    }
    Ok(out)
}

/// The tile rendered twice (before | after), each pixel the nearest point's colour, enlarged so
/// the result is about 512 pixels wide per half.
#[allow(clippy::too_many_arguments)]
fn render_pair(
    points: &[[f64; 3]],
    faces: Option<&[[u32; 3]]>,
    cam: &Camera,
    origin: [u32; 2],
    side: u32,
    before: &[[f32; 3]],
    after: &[[f32; 3]],
    seen: &[u16],
) -> RgbImage {
    let zoom = (512 / side).clamp(1, 8);
    let s = (side * zoom) as usize;
    let mut depth = vec![f64::INFINITY; s * s];
    let mut owner = vec![u32::MAX; s * s];
    // The tile as a camera of its own, enlarged; with faces, a depth buffer keeps the points
    // of the far side from showing through the gaps between near ones.
    let mut tile = cam.clone();
    (tile.width, tile.height) = (s as u32, s as u32);
    let z = zoom as f64;
    tile.intrinsics.fx *= z;
    tile.intrinsics.fy *= z;
    tile.intrinsics.cx = (tile.intrinsics.cx - origin[0] as f64) * z;
    tile.intrinsics.cy = (tile.intrinsics.cy - origin[1] as f64) * z;
    let buffer = faces.map(|f| crate::projection::DepthBuffer::rasterise_mesh(&tile, points, f));
    let tolerance = 0.005 * crate::cloud::bounds_of(points).map_or(1.0, |b| b.diagonal());
    // Each point covers a disc of about one and a half photo pixels, so neighbours leave no holes.
    let radius = (3 * zoom as i64).div_euclid(2).max(1);
    for (i, p) in points.iter().enumerate() {
        if seen[i] == 0 {
            continue;
        }
        if let Some(b) = &buffer
            && crate::projection::visibility::visible(&tile, b, *p, tolerance).is_none()
        {
            continue;
        }
        let z = cam.to_camera(*p)[2];
        let Some(u) = cam.project(*p) else { continue };
        let (x, y) = ((u[0] - origin[0] as f64) * zoom as f64, (u[1] - origin[1] as f64) * zoom as f64);
        if x < -(radius as f64)
            || y < -(radius as f64)
            || x >= (s as i64 + radius) as f64
            || y >= (s as i64 + radius) as f64
        {
            continue;
        }
        let (cx, cy) = (x.floor() as i64, y.floor() as i64);
        for dy in -radius..=radius {
            for dx in -radius..=radius {
                let (px, py) = (cx + dx, cy + dy);
                if px < 0 || py < 0 || px >= s as i64 || py >= s as i64 || dx * dx + dy * dy > radius * radius {
                    continue;
                }
                let j = py as usize * s + px as usize;
                if z < depth[j] {
                    depth[j] = z;
                    owner[j] = i as u32;
                }
            }
        }
    }
    let gap = 8;
    let mut img = RgbImage::from_pixel((2 * s + gap) as u32, s as u32, Rgb([255, 255, 255]));
    let byte = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    for j in 0..s * s {
        let (x, y) = ((j % s) as u32, (j / s) as u32);
        let (b, a) = match owner[j] {
            u32::MAX => ([64u8; 3], [64u8; 3]),
            i => (before[i as usize].map(byte), after[i as usize].map(byte)),
        };
        img.put_pixel(x, y, Rgb(b));
        img.put_pixel(x + (s + gap) as u32, y, Rgb(a));
    }
    img
}
