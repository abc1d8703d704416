//! Undistorted copies of photos, for viewers that apply no lens distortion (MeshLab's rasters):
//! each photo whose camera has distortion is resampled onto the pinhole camera with the same
//! focal lengths and pose, its principal point at the centre of a canvas grown (or shrunk) to
//! hold every source pixel, so that the pinhole camera on the copy sees every point where the
//! distorted camera saw it on the original.
//!
//! - The canvas: the source frame's border, sampled at most 1 px apart, is undistorted
//!   ([`Camera::pixel_to_normalised`]); the canvas half-width is the largest |fx · xₙ| over it
//!   (likewise the height), rounded up to an even size so the principal point sits on a pixel
//!   corner. A border that cannot be undistorted (the lens model folds over inside the frame)
//!   or a canvas more than [`MAX_GROWTH`] times the photo's size is an error naming the camera.
//! - The resampling: for each canvas pixel centre, its normalised coordinate is distorted and
//!   the source is sampled there, bilinearly (pixel-centre convention, clamped edges as
//!   [`PhotoImage::sample`]). Canvas pixels that see no source pixel are black with alpha 0;
//!   elsewhere the alpha is 255 times the source's mask where it has one (its alpha, or a mask
//!   file), so a reader that takes alpha as a mask (photofuse does, MeshLab with `usealpha`)
//!   skips them. Rows are resampled in parallel; each pixel depends only on its own inputs, so
//!   the bytes do not depend on the thread count.
//! - The files: PNG (lossless), RGBA, 8 bits per channel for 8-bit photos and 16 for 16-bit
//!   (and float) ones, named after the photo's file stem, each written atomically.

use std::path::{Path, PathBuf};

use image::{DynamicImage, ImageBuffer, Rgba};
use rayon::prelude::*;

use crate::camera::{Camera, CameraSet, Distortion, Intrinsics};
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::io::mlp::{MlpProject, write_mlp};
use crate::projection::photo::{Photo, PhotoImage, Pixels};

/// The largest canvas side, relative to the photo's larger side, that undistortion makes (a
/// lens model that stretches the frame further is not a photo's lens).
pub const MAX_GROWTH: f64 = 4.0;

/// A distorted camera and the pinhole camera of its undistorted copy.
#[derive(Debug, Clone, PartialEq)]
pub struct Undistortion {
    /// The camera of the photo, with its distortion.
    pub source: Camera,
    /// The same pose and focal lengths, no distortion, principal point at the canvas centre.
    pub target: Camera,
    /// The largest squared normalised radius of the source frame's border: canvas pixels
    /// beyond it see no source pixel (and are not distorted, where a lens model folds back).
    max_radius2: f64,
}

impl Undistortion {
    /// The canvas and pinhole camera for `source` (see the module docs); a camera without
    /// distortion gets the same camera back (same size and principal point).
    pub fn new(source: &Camera) -> Result<Undistortion> {
        source.validate()?;
        if source.distortion.is_identity() {
            let target = source.with_distortion(Distortion::None);
            return Ok(Undistortion { source: source.clone(), target, max_radius2: f64::INFINITY });
        }
        let what = format!("camera `{}`", source.name);
        let k = source.intrinsics;
        let (mut half_w, mut half_h, mut max_r2) = (0.0f64, 0.0f64, 0.0f64);
        for px in border_pixels(source.width, source.height) {
            let n = source.pixel_to_normalised(px).ok_or_else(|| {
                Error::invalid_param(
                    &what,
                    format!(
                        "its distortion {:?} cannot be inverted at pixel ({:.1}, {:.1}) of its {}x{} frame (the lens \
                         model folds over inside the frame), so its photo cannot be undistorted",
                        source.distortion, px[0], px[1], source.width, source.height
                    ),
                )
            })?;
            half_w = half_w.max((n[0] * k.fx).abs());
            half_h = half_h.max((n[1] * k.fy).abs());
            max_r2 = max_r2.max(n[0] * n[0] + n[1] * n[1]);
        }
        if let Some((k1, k2)) = source.distortion.radial_coefficients() {
            // Radially the model must grow all the way to the border, or two radii inside the
            // frame would show the same pixel.
            let steps = 1000;
            if let Some(r2) = (1..=steps).map(|i| max_r2 * i as f64 / steps as f64).find(|&r2| {
                // d/dr [r (1 + k1 r² + k2 r⁴)] = 1 + 3 k1 r² + 5 k2 r⁴
                1.0 + 3.0 * k1 * r2 + 5.0 * k2 * r2 * r2 <= 0.0
            }) {
                return Err(Error::invalid_param(
                    &what,
                    format!(
                        "its distortion {:?} folds over at normalised radius {:.3}, inside its frame (radius {:.3}), \
                         so its photo cannot be undistorted",
                        source.distortion,
                        r2.sqrt(),
                        max_r2.sqrt()
                    ),
                ));
            }
        }
        let even = |v: f64| 2.0 * (v / 2.0 - 1e-9).ceil().max(1.0);
        let (width, height) = (even(2.0 * half_w), even(2.0 * half_h));
        let limit = MAX_GROWTH * source.width.max(source.height) as f64;
        if !(width <= limit && height <= limit) {
            return Err(Error::invalid_param(
                &what,
                format!(
                    "its distortion {:?} would stretch its {}x{} photo to {width}x{height} when undistorted, more \
                     than {MAX_GROWTH} times its size",
                    source.distortion, source.width, source.height
                ),
            ));
        }
        let intrinsics = Intrinsics { fx: k.fx, fy: k.fy, cx: width / 2.0, cy: height / 2.0 };
        let target = Camera::new(
            source.name.clone(),
            width as u32,
            height as u32,
            intrinsics,
            Distortion::None,
            source.camera_from_world,
        )?;
        Ok(Undistortion { source: source.clone(), target, max_radius2: max_r2 })
    }

    /// Where the target pixel `pixel` comes from in the source photo, `None` when it sees no
    /// point of the source frame.
    #[inline]
    pub fn source_pixel(&self, pixel: [f64; 2]) -> Option<[f64; 2]> {
        let k = &self.target.intrinsics;
        let n = [(pixel[0] - k.cx) / k.fx, (pixel[1] - k.cy) / k.fy];
        if n[0] * n[0] + n[1] * n[1] > self.max_radius2 * (1.0 + 1e-9) {
            return None;
        }
        let px = self.source.project_camera_point([n[0], n[1], 1.0])?;
        let (w, h) = (self.source.width as f64, self.source.height as f64);
        (px[0] >= 0.0 && px[1] >= 0.0 && px[0] <= w && px[1] <= h).then_some(px)
    }

    /// Where the source pixel `pixel` lands on the canvas; `None` where the distortion cannot
    /// be inverted.
    pub fn target_pixel(&self, pixel: [f64; 2]) -> Option<[f64; 2]> {
        let n = self.source.pixel_to_normalised(pixel)?;
        self.target.project_camera_point([n[0], n[1], 1.0])
    }

    /// The source image resampled onto the target camera's canvas (see the module docs): the
    /// same storage (8-bit, 16-bit or float), with a mask that is 0 where no source pixel is
    /// seen and the source's mask (or 255) elsewhere. An error when the image's size is not the
    /// source camera's.
    pub fn resample(&self, image: &PhotoImage) -> Result<PhotoImage> {
        if (image.width, image.height) != (self.source.width, self.source.height) {
            return Err(Error::invalid_param(
                format!("photo `{}`", self.source.name),
                format!(
                    "image is {}x{} but its camera is {}x{}",
                    image.width, image.height, self.source.width, self.source.height
                ),
            ));
        }
        image.check(&format!("photo `{}`", self.source.name))?;
        let (w, h) = (self.target.width as usize, self.target.height as usize);
        let sample = |col: usize, row: usize| -> Option<([f32; 3], u8)> {
            let px = self.source_pixel([col as f64 + 0.5, row as f64 + 0.5])?;
            let rgb = image.sample(px)?;
            let alpha = image.sample_mask(px).map_or(0, |m| (m.clamp(0.0, 1.0) * 255.0).round() as u8);
            Some((rgb, alpha))
        };
        let mut mask = vec![0u8; w * h];
        let pixels = match &image.pixels {
            Pixels::U8(_) => Pixels::U8(fill(w, h, &mut mask, &sample, |v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)),
            Pixels::U16(_) => {
                Pixels::U16(fill(w, h, &mut mask, &sample, |v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16))
            }
            Pixels::F32(_) => Pixels::F32(fill(w, h, &mut mask, &sample, |v| v)),
        };
        Ok(PhotoImage { width: w as u32, height: h as u32, pixels, mask: Some(mask) })
    }
}

/// Resamples rows in parallel into a fresh RGB buffer (black where `sample` gives nothing),
/// writing each pixel's alpha into `mask`.
fn fill<T: Copy + Default + Send>(
    w: usize,
    h: usize,
    mask: &mut [u8],
    sample: &(impl Fn(usize, usize) -> Option<([f32; 3], u8)> + Sync),
    store: impl Fn(f32) -> T + Sync,
) -> Vec<T> {
    let mut rgb = vec![T::default(); 3 * w * h];
    if w == 0 {
        return rgb;
    }
    rgb.par_chunks_mut(3 * w).zip(mask.par_chunks_mut(w)).enumerate().for_each(|(row, (out, alpha))| {
        for col in 0..w {
            if let Some((c, a)) = sample(col, row) {
                for ch in 0..3 {
                    out[3 * col + ch] = store(c[ch]);
                }
                alpha[col] = a;
            }
        }
    });
    rgb
}

/// Points along the frame's border [0, W] × [0, H], at most 1 px apart, corners included.
fn border_pixels(width: u32, height: u32) -> Vec<[f64; 2]> {
    let (w, h) = (width as f64, height as f64);
    let (nw, nh) = (width.max(1) as usize, height.max(1) as usize);
    let mut out = Vec::with_capacity(2 * (nw + nh) + 4);
    for i in 0..=nw {
        let x = w * i as f64 / nw as f64;
        out.push([x, 0.0]);
        out.push([x, h]);
    }
    for j in 1..nh {
        let y = h * j as f64 / nh as f64;
        out.push([0.0, y]);
        out.push([w, y]);
    }
    out
}

/// Writes `image` as a PNG (RGBA: 8 bits per channel for 8-bit storage, 16 otherwise; alpha
/// from the mask, 255 without one), atomically.
pub fn write_png(path: &Path, image: &PhotoImage) -> Result<()> {
    image.check(&format!("image for {}", path.display()))?;
    let (w, h) = (image.width, image.height);
    let n = image.len();
    let alpha = |i: usize| image.mask.as_ref().map_or(255u8, |m| m[i]);
    let dynamic = match &image.pixels {
        Pixels::U8(p) => {
            let raw: Vec<u8> = (0..n).flat_map(|i| [p[3 * i], p[3 * i + 1], p[3 * i + 2], alpha(i)]).collect();
            DynamicImage::ImageRgba8(ImageBuffer::<Rgba<u8>, _>::from_raw(w, h, raw).expect("checked size"))
        }
        Pixels::U16(p) => {
            let raw: Vec<u16> =
                (0..n).flat_map(|i| [p[3 * i], p[3 * i + 1], p[3 * i + 2], alpha(i) as u16 * 257]).collect();
            DynamicImage::ImageRgba16(ImageBuffer::<Rgba<u16>, _>::from_raw(w, h, raw).expect("checked size"))
        }
        Pixels::F32(p) => {
            let q = |v: f32| (v.clamp(0.0, 1.0) * 65535.0).round() as u16;
            let raw: Vec<u16> =
                (0..n).flat_map(|i| [q(p[3 * i]), q(p[3 * i + 1]), q(p[3 * i + 2]), alpha(i) as u16 * 257]).collect();
            DynamicImage::ImageRgba16(ImageBuffer::<Rgba<u16>, _>::from_raw(w, h, raw).expect("checked size"))
        }
    };
    write_atomic(path, |out| {
        let encoder = image::codecs::png::PngEncoder::new_with_quality(
            out,
            image::codecs::png::CompressionType::Fast,
            image::codecs::png::FilterType::Adaptive,
        );
        dynamic.write_with_encoder(encoder).map_err(std::io::Error::other)
    })
}

/// What [`undistort_rasters`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UndistortReport {
    /// The undistorted copies written, one per raster whose camera had distortion.
    pub files: Vec<PathBuf>,
    /// The largest shift the distortion made at a frame corner of those cameras, pixels (how
    /// far MeshLab's rasters would have been off without the copies).
    pub worst_corner_shift_px: f64,
}

/// For every raster of `project` whose camera has distortion: loads its photo
/// (`photo_paths[i]`, with the mask `mask_paths[i]` when given), writes its
/// undistorted copy into `out_dir` (created if missing) as `<photo stem>.png` (`<stem>_<i>.png`
/// when two photos share a stem), and points the raster at the copy (its `filename` the copy's
/// path, its camera the pinhole one, named after the copy). Rasters without distortion are left
/// as they are. Errors name the camera or file; a copy that would overwrite its own photo is
/// refused.
pub fn undistort_rasters(
    project: &mut MlpProject,
    photo_paths: &[PathBuf],
    mask_paths: Option<&[PathBuf]>,
    out_dir: &Path,
) -> Result<UndistortReport> {
    if photo_paths.len() != project.rasters.len() {
        return Err(Error::invalid_param(
            "photo_paths",
            format!("{} photos for {} rasters", photo_paths.len(), project.rasters.len()),
        ));
    }
    if let Some(m) = mask_paths
        && m.len() != photo_paths.len()
    {
        return Err(Error::invalid_param("mask_paths", format!("{} masks for {} photos", m.len(), photo_paths.len())));
    }
    let mut report = UndistortReport::default();
    let mut used: Vec<String> = Vec::new();
    for (i, (raster, path)) in project.rasters.iter_mut().zip(photo_paths).enumerate() {
        if raster.camera.distortion.is_identity() {
            continue;
        }
        let u = Undistortion::new(&raster.camera)?;
        if !path.is_file() {
            return Err(Error::io(
                path,
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    format!(
                        "photo of camera {i} (`{}`) not found: it is needed to write its undistorted copy (MeshLab \
                         applies no lens distortion); name the photos' folder (`--images DIR`)",
                        raster.camera.name
                    ),
                ),
            ));
        }
        let mut photo = Photo::load(raster.camera.clone(), path)?;
        if let Some(m) = mask_paths {
            photo.load_mask(&m[i])?;
        }
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| format!("photo_{i}"));
        let name = if used.contains(&stem) { format!("{stem}_{i}") } else { stem };
        used.push(name.clone());
        std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
        let file = out_dir.join(format!("{name}.png"));
        if file.exists() && same_file(&file, path) {
            return Err(Error::invalid_param(
                "out_dir",
                format!("the undistorted copy of camera {i} would overwrite its photo {}", path.display()),
            ));
        }
        let copy = u.resample(&photo.image)?;
        drop(photo);
        write_png(&file, &copy)?;
        report.worst_corner_shift_px = report.worst_corner_shift_px.max(corner_shift_px(&raster.camera));
        let filename = file.to_string_lossy().into_owned();
        raster.camera = Camera { name: filename.clone(), ..u.target };
        raster.filename = filename;
        report.files.push(file);
    }
    Ok(report)
}

/// Writes `set` as a MeshLab project at `mlp_path` (one raster per camera, as
/// [`MlpProject::from_cameras`]), with undistorted copies of the photos of cameras that have
/// distortion in `out_dir` (see [`undistort_rasters`]). `photo_paths[i]` is camera i's photo
/// (only read for cameras with distortion, but named by every raster); raster names are written
/// relative to the project's folder.
pub fn write_undistorted_mlp(
    mlp_path: &Path,
    set: &CameraSet,
    photo_paths: &[PathBuf],
    mask_paths: Option<&[PathBuf]>,
    out_dir: &Path,
) -> Result<UndistortReport> {
    let mut project = MlpProject::from_cameras(set);
    for (raster, photo) in project.rasters.iter_mut().zip(photo_paths) {
        // Absolute here, written relative to the project's folder.
        raster.filename = std::path::absolute(photo).map_err(|e| Error::io(photo, e))?.to_string_lossy().into_owned();
    }
    let out_dir = std::path::absolute(out_dir).map_err(|e| Error::io(out_dir, e))?;
    let report = undistort_rasters(&mut project, photo_paths, mask_paths, &out_dir)?;
    write_mlp(mlp_path, &project)?;
    Ok(report)
}

/// How far the camera's distortion moves the frame's corners, pixels (0 without distortion).
pub fn corner_shift_px(c: &Camera) -> f64 {
    let k = &c.intrinsics;
    let mut worst = 0.0f64;
    for (x, y) in [(0.0, 0.0), (c.width as f64, 0.0), (0.0, c.height as f64), (c.width as f64, c.height as f64)] {
        let n = [(x - k.cx) / k.fx, (y - k.cy) / k.fy];
        let d = c.distortion.distort(n);
        worst = worst.max(((d[0] - n[0]) * k.fx).hypot((d[1] - n[1]) * k.fy));
    }
    worst
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Pose;
    use crate::synthetic::Rng;

    fn camera(distortion: Distortion, w: u32, h: u32) -> Camera {
        let k =
            Intrinsics { fx: 0.9 * w as f64, fy: 0.92 * w as f64, cx: w as f64 / 2.0 + 7.5, cy: h as f64 / 2.0 - 4.0 };
        Camera::new("a.jpg", w, h, k, distortion, Pose::look_at([0.0, 0.0, 5.0], [0.0; 3], [0.0, 1.0, 0.0])).unwrap()
    }

    fn models() -> Vec<Distortion> {
        vec![
            Distortion::Bundler { k1: -0.12, k2: 0.03 },
            Distortion::SimpleRadial { k: 0.08 },
            Distortion::Radial { k1: 0.1, k2: -0.02 },
            Distortion::OpenCv { k1: -0.1, k2: 0.01, p1: 0.002, p2: -0.001 },
        ]
    }

    #[test]
    fn undistort_after_distort_maps_pixels_back() {
        let mut rng = Rng::new(17);
        for d in models() {
            let u = Undistortion::new(&camera(d, 640, 480)).unwrap();
            let mut worst = 0.0f64;
            for _ in 0..2000 {
                let px = [rng.range(0.0, 640.0), rng.range(0.0, 480.0)];
                let t = u.target_pixel(px).unwrap();
                let back = u.source_pixel(t).unwrap();
                worst = worst.max((back[0] - px[0]).abs()).max((back[1] - px[1]).abs());
            }
            assert!(worst < 0.05, "{d:?}: {worst} px");
            assert!(worst < 1e-6, "{d:?}: {worst} px");
        }
    }

    #[test]
    fn the_canvas_keeps_every_source_pixel_and_centres_the_principal_point() {
        let mut rng = Rng::new(5);
        for d in models() {
            let src = camera(d, 641, 479);
            let u = Undistortion::new(&src).unwrap();
            let t = &u.target;
            assert_eq!((t.intrinsics.cx, t.intrinsics.cy), (t.width as f64 / 2.0, t.height as f64 / 2.0));
            assert_eq!((t.intrinsics.fx, t.intrinsics.fy), (src.intrinsics.fx, src.intrinsics.fy));
            assert!(t.width.is_multiple_of(2) && t.height.is_multiple_of(2));
            let mut probes: Vec<[f64; 2]> = border_pixels(641, 479);
            probes.extend((0..2000).map(|_| [rng.range(0.0, 641.0), rng.range(0.0, 479.0)]));
            let (mut min_margin, mut reach) = (f64::INFINITY, [0.0f64; 2]);
            for px in probes {
                let q = u.target_pixel(px).unwrap();
                let margin = q[0].min(q[1]).min(t.width as f64 - q[0]).min(t.height as f64 - q[1]);
                min_margin = min_margin.min(margin);
                reach[0] = reach[0].max((q[0] - t.intrinsics.cx).abs());
                reach[1] = reach[1].max((q[1] - t.intrinsics.cy).abs());
            }
            assert!(min_margin >= 0.0, "{d:?}: a source pixel lands {min_margin} px outside");
            // Not larger than it needs to be: the even size adds at most 2 px.
            assert!(t.width as f64 - 2.0 * reach[0] <= 2.0 + 1e-6, "{d:?}: {} vs {}", t.width, 2.0 * reach[0]);
            assert!(t.height as f64 - 2.0 * reach[1] <= 2.0 + 1e-6, "{d:?}");
        }
        // No distortion: the camera as it was.
        let c = camera(Distortion::None, 64, 48);
        assert_eq!(Undistortion::new(&c).unwrap().target, c);
    }

    /// A dot pattern rendered through a distorted camera becomes a pattern whose dots are where
    /// the pinhole camera projects them.
    #[test]
    fn rendered_dots_land_where_the_pinhole_camera_projects_them() {
        for d in
            [Distortion::Radial { k1: -0.2, k2: 0.05 }, Distortion::OpenCv { k1: 0.12, k2: 0.0, p1: 0.003, p2: -0.002 }]
        {
            let (w, h) = (400u32, 300u32);
            let src = camera(d, w, h);
            // Dots on the plane z = 0 (the camera looks at it from z = 5), radius 0.03 units.
            let dots: Vec<[f64; 3]> =
                (-4..=4).flat_map(|i| (-3..=3).map(move |j| [i as f64 * 0.6, j as f64 * 0.6, 0.0])).collect();
            let radius = 0.03;
            // Render with 4x4 supersampling: each pixel's sub-samples are unprojected to the plane.
            let mut img = PhotoImage::new(w, h);
            for row in 0..h {
                for col in 0..w {
                    let mut v = 0.0;
                    for s in 0..16 {
                        let px = [col as f64 + (s % 4) as f64 / 4.0 + 0.125, row as f64 + (s / 4) as f64 / 4.0 + 0.125];
                        // The ray through the sub-sample, intersected with the plane z = 0.
                        let p = src.unproject(px, 1.0);
                        let c = src.centre();
                        let t = c[2] / (c[2] - p[2]);
                        let hit = [c[0] + t * (p[0] - c[0]), c[1] + t * (p[1] - c[1])];
                        if dots.iter().any(|q| (hit[0] - q[0]).hypot(hit[1] - q[1]) < radius) {
                            v += 1.0 / 16.0;
                        }
                    }
                    img.set(col, row, [v, v, v]);
                }
            }
            let u = Undistortion::new(&src).unwrap();
            let out = u.resample(&img).unwrap();
            let (tw, th) = (out.width as usize, out.height as usize);
            let mut worst = 0.0f64;
            let mut n = 0;
            for q in &dots {
                let Some(p) = u.target.project(*q) else { continue };
                // The dot's centroid in the undistorted image, in a window around the projection.
                let r = 12i64;
                let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
                for y in (p[1] as i64 - r).max(0)..(p[1] as i64 + r).min(th as i64) {
                    for x in (p[0] as i64 - r).max(0)..(p[0] as i64 + r).min(tw as i64) {
                        let v = out.get(x as u32, y as u32)[0] as f64;
                        sx += v * (x as f64 + 0.5);
                        sy += v * (y as f64 + 0.5);
                        sw += v;
                    }
                }
                // Only dots wholly inside the source frame.
                let in_source = u
                    .source_pixel(p)
                    .is_some_and(|s| s[0] > 15.0 && s[1] > 15.0 && s[0] < w as f64 - 15.0 && s[1] < h as f64 - 15.0);
                if !in_source || sw < 1.0 {
                    continue;
                }
                worst = worst.max((sx / sw - p[0]).abs()).max((sy / sw - p[1]).abs());
                n += 1;
            }
            assert!(n >= 40, "{d:?}: {n} dots measured");
            assert!(worst < 0.5, "{d:?}: a dot is {worst} px from its pinhole projection");
            // And the same dots in the distorted photo are well off the pinhole projection of the
            // source camera without its distortion (the test can tell).
            let pinhole = src.with_distortion(Distortion::None);
            let off = dots
                .iter()
                .filter_map(|q| Some((src.project(*q)?, pinhole.project(*q)?)))
                .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
                .fold(0.0f64, f64::max);
            assert!(off > 3.0, "{d:?}: the distortion moves dots only {off} px");
        }
    }

    #[test]
    fn outside_the_source_is_transparent_and_the_mask_follows() {
        let src = camera(Distortion::Bundler { k1: -0.15, k2: 0.0 }, 200, 150);
        let u = Undistortion::new(&src).unwrap();
        let mut img = PhotoImage::from_rgb16(200, 150, vec![40000; 200 * 150 * 3]).unwrap();
        // The mask keeps the left half.
        img.mask = Some((0..200 * 150).map(|i| if i % 200 < 100 { 255 } else { 0 }).collect());
        let out = u.resample(&img).unwrap();
        assert_eq!(out.bits_per_channel(), 16);
        let m = out.mask.as_ref().unwrap();
        let (w, h) = (out.width, out.height);
        // Barrel distortion: the canvas corners see the source's corners, the middle of the
        // top edge sees nothing.
        assert_eq!(m[(w / 2) as usize], 0);
        assert_eq!(out.get(w / 2, 0), [0.0; 3]);
        let centre_left = (h / 2 * w + w / 4) as usize;
        let centre_right = (h / 2 * w + 3 * w / 4) as usize;
        assert_eq!((m[centre_left], m[centre_right]), (255, 0));
        assert!((out.get(w / 4, h / 2)[0] - 40000.0 / 65535.0).abs() < 1e-6);
    }

    #[test]
    fn folding_and_stretching_lenses_are_refused_with_the_camera_named() {
        let c = camera(Distortion::SimpleRadial { k: -0.9 }, 640, 480);
        let e = Undistortion::new(&c).unwrap_err().to_string();
        assert!(e.contains("camera `a.jpg`") && e.contains("cannot be undistorted"), "{e}");
        let mut c = camera(Distortion::None, 640, 480);
        c.intrinsics.fx = 60.0;
        c.intrinsics.fy = 60.0;
        c.distortion = Distortion::Radial { k1: -0.02, k2: 0.0 };
        let e = Undistortion::new(&c).unwrap_err().to_string();
        assert!(e.contains("camera `a.jpg`"), "{e}");
    }

    #[test]
    fn the_copy_is_the_same_bytes_for_any_thread_count() {
        let src = camera(Distortion::OpenCv { k1: -0.1, k2: 0.01, p1: 0.002, p2: -0.001 }, 160, 120);
        let mut rng = Rng::new(9);
        let rgb: Vec<u8> = (0..160 * 120 * 3).map(|_| (rng.uniform() * 255.0) as u8).collect();
        let img = PhotoImage::from_rgb8(160, 120, rgb).unwrap();
        let u = Undistortion::new(&src).unwrap();
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(|| u.resample(&img).unwrap());
        let many =
            rayon::ThreadPoolBuilder::new().num_threads(4).build().unwrap().install(|| u.resample(&img).unwrap());
        assert_eq!(one, many);
        let dir = tempfile::tempdir().unwrap();
        write_png(&dir.path().join("a.png"), &one).unwrap();
        let back = PhotoImage::load(&dir.path().join("a.png")).unwrap();
        assert_eq!(back, one, "the PNG holds the copy and its alpha exactly");
    }
}
