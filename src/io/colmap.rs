//! COLMAP sparse models, text (`cameras.txt`, `images.txt`, `points3D.txt`) and binary
//! (`cameras.bin`, `images.bin`, `points3D.bin`, little-endian), as COLMAP's `doc/format.rst`
//! describes them.
//!
//! COLMAP's pixel and camera conventions are photofuse's internal ones, so nothing is converted:
//! an image's pose (quaternion w first, normalised on reading by the rule of [`RotationRepairs`],
//! and translation) is its
//! `camera_from_world`, its name is the camera's name, and its camera's model becomes the
//! intrinsics and [`Distortion`]: SIMPLE_PINHOLE and PINHOLE → `None`, SIMPLE_RADIAL →
//! `SimpleRadial`, RADIAL → `Radial`, OPENCV → `OpenCv`. Other models are
//! [`Error::Unsupported`] naming the camera and the model. Cameras shared by several images are
//! copied into each.
//!
//! The reader prefers the binary files when `cameras.bin` exists, and ignores `rigs.*` and
//! `frames.*` (newer COLMAP versions), which single-camera models do not need. Cameras come out
//! in increasing image id, points in increasing point id; each point's track gives, per
//! observation, the camera index and the observed pixel (the image's point2D).
//!
//! The writer gives image i (0-based) image id and camera id i + 1, and point j point id j + 1;
//! each image's points2D are its observations in point order. `None` distortion is written as
//! PINHOLE, `SimpleRadial`/`Radial`/`Bundler` as SIMPLE_RADIAL/RADIAL when fx = fy and as OPENCV
//! otherwise. A point's ERROR is its mean reprojection error through the cameras written.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose, RotationRepairs, SfmPoints};
use crate::cloud::{Colors, PointCloud};
use crate::error::{Error, Result};
use crate::io::atomic::Staged;
use crate::io::text::{fmt_f64, parse_f64, text_of};

/// Which COLMAP files [`write_colmap`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColmapFormat {
    /// `cameras.txt`, `images.txt`, `points3D.txt`.
    Text,
    /// `cameras.bin`, `images.bin`, `points3D.bin`.
    Binary,
}

/// COLMAP's camera model ids (`src/colmap/sensor/models.h`), by name.
const MODEL_NAMES: [&str; 11] = [
    "SIMPLE_PINHOLE",
    "PINHOLE",
    "SIMPLE_RADIAL",
    "RADIAL",
    "OPENCV",
    "OPENCV_FISHEYE",
    "FULL_OPENCV",
    "FOV",
    "SIMPLE_RADIAL_FISHEYE",
    "RADIAL_FISHEYE",
    "THIN_PRISM_FISHEYE",
];

/// Number of parameters of the supported models, by id.
const N_PARAMS: [usize; 5] = [3, 4, 4, 5, 8];

/// Reads the COLMAP model in `dir`: binary when `cameras.bin` exists, text otherwise.
/// `points3D` may be absent (then the set has no points, and a warning says so).
pub fn read_colmap(dir: &Path) -> Result<(CameraSet, Vec<String>)> {
    let binary = dir.join("cameras.bin").is_file();
    let format = if binary { ColmapFormat::Binary } else { ColmapFormat::Text };
    let (cams_path, imgs_path, pts_path) = model_paths(dir, format);
    let read = |path: &Path| std::fs::read(path).map_err(|e| Error::io(path, e));
    let points = match pts_path.is_file() {
        true => Some(read(&pts_path)?),
        false => None,
    };
    parse_colmap(&read(&cams_path)?, &read(&imgs_path)?, points.as_deref(), format, dir)
}

/// The paths of the three files of a model in `dir`: cameras, images, points3D.
fn model_paths(dir: &Path, format: ColmapFormat) -> (PathBuf, PathBuf, PathBuf) {
    let ext = match format {
        ColmapFormat::Binary => "bin",
        ColmapFormat::Text => "txt",
    };
    let file = |name: &str| dir.join(format!("{name}.{ext}"));
    (file("cameras"), file("images"), file("points3D"))
}

/// [`read_colmap`] on the bytes of the three files (`points3D` may be absent); errors name the
/// files as they would be in `dir`.
pub fn parse_colmap(
    cameras: &[u8],
    images: &[u8],
    points3d: Option<&[u8]>,
    format: ColmapFormat,
    dir: &Path,
) -> Result<(CameraSet, Vec<String>)> {
    let (cams_path, imgs_path, pts_path) = model_paths(dir, format);
    let mut warnings = Vec::new();
    let mut rotations = RotationRepairs::default();
    let (cams, images, points) = match format {
        ColmapFormat::Binary => {
            let cams = parse_cameras_bin(cameras, &cams_path)?;
            let images = parse_images_bin(images, &imgs_path, &mut rotations)?;
            let points = points3d.map(|p| parse_points_bin(p, &pts_path)).transpose()?;
            (cams, images, points)
        }
        ColmapFormat::Text => {
            let cams = parse_cameras_txt(text_of(cameras, &cams_path)?, &cams_path)?;
            let images = parse_images_txt(text_of(images, &imgs_path)?, &imgs_path, &mut rotations)?;
            let points = points3d.map(|p| parse_points_txt(text_of(p, &pts_path)?, &pts_path)).transpose()?;
            (cams, images, points)
        }
    };
    warnings.extend(rotations.warning(&imgs_path));
    if points.is_none() {
        warnings.push(format!("{}: missing, so the model has no points", pts_path.display()));
    }
    let set = assemble(cams, images, points, &imgs_path, &pts_path)?;
    Ok((set, warnings))
}

/// Writes `set` as a COLMAP model into `dir` (created if missing). The three files are written
/// together ([`Staged`]): when any cannot be written, none changes. The three files of the other
/// format, if present, are removed afterwards, so that the folder holds one model and
/// [`read_colmap`] reads what was written.
pub fn write_colmap(dir: &Path, set: &CameraSet, format: ColmapFormat) -> Result<()> {
    set.validate()?;
    let cams: Vec<(i32, Vec<f64>)> = set.cameras.iter().map(colmap_params).collect();
    let layout = Layout::new(set);
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let (ext, other) = match format {
        ColmapFormat::Text => ("txt", "bin"),
        ColmapFormat::Binary => ("bin", "txt"),
    };
    let file = |name: &str, ext: &str| dir.join(format!("{name}.{ext}"));
    // The three files go in together: a failure on any leaves the folder as it was.
    let mut staged = Staged::default();
    match format {
        ColmapFormat::Text => {
            staged.write(&file("cameras", ext), |w| write_cameras_txt(w, set, &cams))?;
            staged.write(&file("images", ext), |w| write_images_txt(w, set, &layout))?;
            staged.write(&file("points3D", ext), |w| write_points_txt(w, set, &layout))?;
        }
        ColmapFormat::Binary => {
            staged.write(&file("cameras", ext), |w| write_cameras_bin(w, set, &cams))?;
            staged.write(&file("images", ext), |w| write_images_bin(w, set, &layout))?;
            staged.write(&file("points3D", ext), |w| write_points_bin(w, set, &layout))?;
        }
    }
    staged.commit()?;
    for name in ["cameras", "images", "points3D"] {
        let p = file(name, other);
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The model as read, before it becomes a CameraSet
// ---------------------------------------------------------------------------------------------

struct ColmapCamera {
    width: u64,
    height: u64,
    intrinsics: Intrinsics,
    distortion: Distortion,
    /// Where it was read, for errors: "line 4" or "camera index 2".
    at: String,
}

struct ColmapImage {
    id: i64,
    camera_id: i64,
    name: String,
    pose: Pose,
    points2d: Vec<[f64; 2]>,
    at: String,
}

struct ColmapPoint {
    id: u64,
    xyz: [f64; 3],
    rgb: [u8; 3],
    track: Vec<(i64, u64)>,
    at: String,
}

/// Intrinsics and distortion from a model id and its parameters.
fn camera_from_params(
    model: i64,
    camera_id: i64,
    params: &[f64],
    path: &Path,
    at: &str,
) -> Result<(Intrinsics, Distortion)> {
    if !(0..N_PARAMS.len() as i64).contains(&model) {
        let name = MODEL_NAMES.get(model as usize).map_or(format!("model id {model}"), |n| n.to_string());
        return Err(Error::Unsupported {
            path: path.to_path_buf(),
            message: format!(
                "{at}: camera {camera_id} uses {name}; photofuse reads SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, \
                 RADIAL and OPENCV"
            ),
        });
    }
    let need = N_PARAMS[model as usize];
    if params.len() != need {
        return Err(Error::parse(
            path,
            format!(
                "{at}: camera {camera_id} ({}) has {} parameters, {need} expected",
                MODEL_NAMES[model as usize],
                params.len()
            ),
        ));
    }
    let p = params;
    Ok(match model {
        0 => (Intrinsics { fx: p[0], fy: p[0], cx: p[1], cy: p[2] }, Distortion::None),
        1 => (Intrinsics { fx: p[0], fy: p[1], cx: p[2], cy: p[3] }, Distortion::None),
        2 => (Intrinsics { fx: p[0], fy: p[0], cx: p[1], cy: p[2] }, Distortion::SimpleRadial { k: p[3] }),
        3 => (Intrinsics { fx: p[0], fy: p[0], cx: p[1], cy: p[2] }, Distortion::Radial { k1: p[3], k2: p[4] }),
        _ => (
            Intrinsics { fx: p[0], fy: p[1], cx: p[2], cy: p[3] },
            Distortion::OpenCv { k1: p[4], k2: p[5], p1: p[6], p2: p[7] },
        ),
    })
}

/// World → camera rotation from a quaternion (w, x, y, z), normalised first, by the rule of
/// [`RotationRepairs`] (a norm more than 1e-6 from 1 is noted for the file's warning).
fn rotation_from_quaternion(
    q: [f64; 4],
    path: &Path,
    at: &str,
    image_id: i64,
    rotations: &mut RotationRepairs,
) -> Result<Matrix3<f64>> {
    rotations
        .quaternion(q, || format!("image {image_id}, {at}"))
        .map_err(|why| Error::parse(path, format!("{at}: image {image_id}: {why}")))
}

/// Quaternion (w, x, y, z) with w ≥ 0 of a rotation.
fn quaternion_of(r: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_matrix(r);
    let q = q.quaternion();
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

fn assemble(
    cams: Vec<(i64, ColmapCamera)>,
    mut images: Vec<ColmapImage>,
    points: Option<Vec<ColmapPoint>>,
    imgs_path: &Path,
    pts_path: &Path,
) -> Result<CameraSet> {
    let cams_path_note = |img: &ColmapImage| format!("{}: image {} refers to camera {}", img.at, img.id, img.camera_id);
    let mut cam_by_id = HashMap::new();
    for (id, c) in &cams {
        cam_by_id.insert(*id, c);
    }
    images.sort_by_key(|i| i.id);
    let mut cameras = Vec::with_capacity(images.len());
    let mut index_of = HashMap::new();
    for (k, img) in images.iter().enumerate() {
        if index_of.insert(img.id, k).is_some() {
            return Err(Error::parse(imgs_path, format!("{}: image id {} appears twice", img.at, img.id)));
        }
        let Some(c) = cam_by_id.get(&img.camera_id) else {
            return Err(Error::parse(
                imgs_path,
                format!("{}, which the cameras file does not define", cams_path_note(img)),
            ));
        };
        let size = |v: u64| u32::try_from(v).ok().filter(|&v| v > 0);
        let (Some(w), Some(h)) = (size(c.width), size(c.height)) else {
            return Err(Error::parse(
                imgs_path,
                format!("{}, whose image size {}x{} ({}) is invalid", cams_path_note(img), c.width, c.height, c.at),
            ));
        };
        let cam = Camera::new(img.name.clone(), w, h, c.intrinsics, c.distortion, img.pose)
            .map_err(|e| Error::parse(imgs_path, format!("{}: image {}: {e}", img.at, img.id)))?;
        cameras.push(cam);
    }
    let points = match points {
        None => None,
        Some(mut pts) => {
            pts.sort_by_key(|p| p.id);
            let mut xyz = Vec::with_capacity(pts.len());
            let mut rgb = Vec::with_capacity(pts.len());
            let mut tracks = Vec::with_capacity(pts.len());
            for p in &pts {
                let mut track = Vec::with_capacity(p.track.len());
                for &(image_id, idx) in &p.track {
                    let Some(&k) = index_of.get(&image_id) else {
                        return Err(Error::parse(
                            pts_path,
                            format!(
                                "{}: point {} is seen by image {image_id}, which the images file does not define",
                                p.at, p.id
                            ),
                        ));
                    };
                    let Some(&px) = images[k].points2d.get(idx as usize) else {
                        return Err(Error::parse(
                            pts_path,
                            format!(
                                "{}: point {} refers to point2D {idx} of image {image_id}, which has {}",
                                p.at,
                                p.id,
                                images[k].points2d.len()
                            ),
                        ));
                    };
                    track.push((k as u32, px));
                }
                xyz.push(p.xyz);
                rgb.push(p.rgb);
                tracks.push(track);
            }
            Some(SfmPoints {
                cloud: PointCloud { points: xyz, normals: None, colors: Some(Colors::Rgb8(rgb)) },
                tracks,
            })
        }
    };
    Ok(CameraSet { cameras, points })
}

// ---------------------------------------------------------------------------------------------
// Text
// ---------------------------------------------------------------------------------------------

/// Fields of one line, with errors naming the file and line.
struct Fields<'a> {
    it: std::str::SplitWhitespace<'a>,
    path: &'a Path,
    line: usize,
}

impl<'a> Fields<'a> {
    fn new(text: &'a str, path: &'a Path, line: usize) -> Self {
        Fields { it: text.split_whitespace(), path, line }
    }

    fn next(&mut self, what: &str) -> Result<&'a str> {
        self.it.next().ok_or_else(|| Error::parse(self.path, format!("line {}: missing {what}", self.line)))
    }

    fn f64(&mut self, what: &str) -> Result<f64> {
        let t = self.next(what)?;
        parse_f64(t).ok_or_else(|| {
            Error::parse(self.path, format!("line {}: expected a number for {what}, found `{t}`", self.line))
        })
    }

    fn int<T: std::str::FromStr>(&mut self, what: &str) -> Result<T> {
        let t = self.next(what)?;
        t.parse::<T>().map_err(|_| {
            Error::parse(self.path, format!("line {}: expected an integer for {what}, found `{t}`", self.line))
        })
    }
}

/// (1-based line number, line) of the lines that are neither empty nor comments.
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

fn parse_cameras_txt(text: &str, path: &Path) -> Result<Vec<(i64, ColmapCamera)>> {
    let mut out = Vec::new();
    for (line, l) in data_lines(text) {
        let mut f = Fields::new(l, path, line);
        let id: i64 = f.int("CAMERA_ID")?;
        let model_name = f.next("MODEL")?;
        let width: u64 = f.int("WIDTH")?;
        let height: u64 = f.int("HEIGHT")?;
        let mut params = Vec::new();
        for t in f.it.by_ref() {
            params.push(parse_f64(t).ok_or_else(|| {
                Error::parse(path, format!("line {line}: expected a number for a camera parameter, found `{t}`"))
            })?);
        }
        let at = format!("line {line}");
        let model = match MODEL_NAMES.iter().position(|&n| n == model_name) {
            Some(m) => m as i64,
            None => {
                return Err(Error::Unsupported {
                    path: path.to_path_buf(),
                    message: format!("{at}: camera {id} uses {model_name}, which photofuse does not know"),
                });
            }
        };
        let (intrinsics, distortion) = camera_from_params(model, id, &params, path, &at)?;
        out.push((id, ColmapCamera { width, height, intrinsics, distortion, at }));
    }
    Ok(out)
}

fn parse_images_txt(text: &str, path: &Path, rotations: &mut RotationRepairs) -> Result<Vec<ColmapImage>> {
    let mut out = Vec::new();
    let mut lines = text.lines().enumerate();
    while let Some((i, l)) = lines.next() {
        let line = i + 1;
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let mut f = Fields::new(l, path, line);
        let id: i64 = f.int("IMAGE_ID")?;
        let mut q = [0.0; 4];
        for (k, n) in ["QW", "QX", "QY", "QZ"].iter().enumerate() {
            q[k] = f.f64(n)?;
        }
        let mut t = Vector3::zeros();
        for (k, n) in ["TX", "TY", "TZ"].iter().enumerate() {
            t[k] = f.f64(n)?;
        }
        let camera_id: i64 = f.int("CAMERA_ID")?;
        // The name is the rest of the line (COLMAP itself stops at a space).
        let rest: Vec<&str> = f.it.collect();
        if rest.is_empty() {
            return Err(Error::parse(path, format!("line {line}: image {id}: missing NAME")));
        }
        let name = rest.join(" ");
        let at = format!("line {line}");
        let r = rotation_from_quaternion(q, path, &at, id, rotations)?;
        // The next line, empty or not, holds the points2D.
        let mut points2d = Vec::new();
        if let Some((j, pl)) = lines.next() {
            let mut pf = Fields::new(pl, path, j + 1);
            while let Some(tx) = pf.it.next() {
                let x = parse_f64(tx).ok_or_else(|| {
                    Error::parse(
                        path,
                        format!("line {}: image {id}: expected a number for a point2D X, found `{tx}`", j + 1),
                    )
                })?;
                let y = pf.f64(&format!("image {id} point2D Y"))?;
                let _p3d: i64 = pf.int(&format!("image {id} POINT3D_ID"))?;
                points2d.push([x, y]);
            }
        }
        out.push(ColmapImage { id, camera_id, name, pose: Pose::new(r, t), points2d, at });
    }
    Ok(out)
}

fn parse_points_txt(text: &str, path: &Path) -> Result<Vec<ColmapPoint>> {
    let mut out = Vec::new();
    for (line, l) in data_lines(text) {
        let mut f = Fields::new(l, path, line);
        let id: u64 = f.int("POINT3D_ID")?;
        let xyz = [f.f64("X")?, f.f64("Y")?, f.f64("Z")?];
        let rgb = [f.int("R")?, f.int("G")?, f.int("B")?];
        let _error = f.f64("ERROR")?;
        let mut track = Vec::new();
        while let Some(t) = f.it.next() {
            let image_id: i64 = t.parse().map_err(|_| {
                Error::parse(path, format!("line {line}: point {id}: expected an integer IMAGE_ID, found `{t}`"))
            })?;
            let idx: u64 = f.int("POINT2D_IDX")?;
            track.push((image_id, idx));
        }
        out.push(ColmapPoint { id, xyz, rgb, track, at: format!("line {line}") });
    }
    Ok(out)
}

fn write_cameras_txt(w: &mut impl Write, set: &CameraSet, cams: &[(i32, Vec<f64>)]) -> std::io::Result<()> {
    writeln!(w, "# Camera list with one line of data per camera:")?;
    writeln!(w, "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]")?;
    writeln!(w, "# Number of cameras: {}", set.cameras.len())?;
    for (i, (c, (model, params))) in set.cameras.iter().zip(cams).enumerate() {
        write!(w, "{} {} {} {}", i + 1, MODEL_NAMES[*model as usize], c.width, c.height)?;
        for p in params {
            write!(w, " {}", fmt_f64(*p))?;
        }
        writeln!(w)?;
    }
    Ok(())
}

fn write_images_txt(w: &mut impl Write, set: &CameraSet, layout: &Layout) -> std::io::Result<()> {
    writeln!(w, "# Image list with two lines of data per image:")?;
    writeln!(w, "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME")?;
    writeln!(w, "#   POINTS2D[] as (X, Y, POINT3D_ID)")?;
    writeln!(w, "# Number of images: {}", set.cameras.len())?;
    for (i, c) in set.cameras.iter().enumerate() {
        let q = quaternion_of(&c.camera_from_world.rotation);
        let t = &c.camera_from_world.translation;
        write!(w, "{}", i + 1)?;
        for v in q.iter().chain(t.iter()) {
            write!(w, " {}", fmt_f64(*v))?;
        }
        writeln!(w, " {} {}", i + 1, c.name)?;
        let mut first = true;
        for &(px, pid) in &layout.points2d[i] {
            if !first {
                write!(w, " ")?;
            }
            first = false;
            write!(w, "{} {} {}", fmt_f64(px[0]), fmt_f64(px[1]), pid)?;
        }
        writeln!(w)?;
    }
    Ok(())
}

fn write_points_txt(w: &mut impl Write, set: &CameraSet, layout: &Layout) -> std::io::Result<()> {
    writeln!(w, "# 3D point list with one line of data per point:")?;
    writeln!(w, "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)")?;
    let Some(pts) = &set.points else {
        return writeln!(w, "# Number of points: 0");
    };
    writeln!(w, "# Number of points: {}", pts.cloud.points.len())?;
    for (j, x) in pts.cloud.points.iter().enumerate() {
        let c = pts.rgb8(j);
        write!(
            w,
            "{} {} {} {} {} {} {} {}",
            j + 1,
            fmt_f64(x[0]),
            fmt_f64(x[1]),
            fmt_f64(x[2]),
            c[0],
            c[1],
            c[2],
            fmt_f64(layout.errors[j])
        )?;
        for &(cam, idx) in &layout.tracks[j] {
            write!(w, " {} {}", cam + 1, idx)?;
        }
        writeln!(w)?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Writing: what both formats share
// ---------------------------------------------------------------------------------------------

/// COLMAP model id and parameters of a camera.
fn colmap_params(c: &Camera) -> (i32, Vec<f64>) {
    let k = &c.intrinsics;
    let square = k.fx == k.fy;
    match c.distortion {
        Distortion::None => (1, vec![k.fx, k.fy, k.cx, k.cy]),
        Distortion::SimpleRadial { k: k1 } if square => (2, vec![k.fx, k.cx, k.cy, k1]),
        Distortion::Radial { k1, k2 } | Distortion::Bundler { k1, k2 } if square => (3, vec![k.fx, k.cx, k.cy, k1, k2]),
        d => {
            let [k1, k2, p1, p2] = d.as_opencv();
            (4, vec![k.fx, k.fy, k.cx, k.cy, k1, k2, p1, p2])
        }
    }
}

/// Where each observation goes: per image, its points2D (pixel, point3D id); per point, its
/// track (0-based image index, point2D index); and each point's mean reprojection error.
struct Layout {
    points2d: Vec<Vec<([f64; 2], u64)>>,
    tracks: Vec<Vec<(u32, u64)>>,
    errors: Vec<f64>,
}

impl Layout {
    fn new(set: &CameraSet) -> Layout {
        let mut points2d: Vec<Vec<([f64; 2], u64)>> = vec![Vec::new(); set.cameras.len()];
        let mut tracks = Vec::new();
        let mut errors = Vec::new();
        if let Some(pts) = &set.points {
            for (j, track) in pts.tracks.iter().enumerate() {
                let mut t = Vec::with_capacity(track.len());
                let (mut sum, mut n) = (0.0, 0usize);
                for &(cam, px) in track {
                    let list = &mut points2d[cam as usize];
                    t.push((cam, list.len() as u64));
                    list.push((px, j as u64 + 1));
                    if let Some(p) = set.cameras[cam as usize].project(pts.cloud.points[j]) {
                        sum += ((p[0] - px[0]).powi(2) + (p[1] - px[1]).powi(2)).sqrt();
                        n += 1;
                    }
                }
                tracks.push(t);
                errors.push(if n > 0 { sum / n as f64 } else { 0.0 });
            }
        }
        Layout { points2d, tracks, errors }
    }
}

// ---------------------------------------------------------------------------------------------
// Binary
// ---------------------------------------------------------------------------------------------

/// A bounds-checked little-endian reader; errors name the file, the record and the byte offset.
struct Bin<'a> {
    data: &'a [u8],
    pos: usize,
    path: &'a Path,
}

impl<'a> Bin<'a> {
    fn take(&mut self, n: usize, what: &dyn std::fmt::Display) -> Result<&'a [u8]> {
        if self.data.len() - self.pos < n {
            return Err(Error::parse(
                self.path,
                format!("truncated: {what} needs {n} bytes at byte {}, but the file has {}", self.pos, self.data.len()),
            ));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn u64(&mut self, what: &dyn std::fmt::Display) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8, what)?.try_into().unwrap()))
    }
    fn i64(&mut self, what: &dyn std::fmt::Display) -> Result<i64> {
        Ok(i64::from_le_bytes(self.take(8, what)?.try_into().unwrap()))
    }
    fn i32(&mut self, what: &dyn std::fmt::Display) -> Result<i32> {
        Ok(i32::from_le_bytes(self.take(4, what)?.try_into().unwrap()))
    }
    fn u8(&mut self, what: &dyn std::fmt::Display) -> Result<u8> {
        Ok(self.take(1, what)?[0])
    }
    fn f64(&mut self, what: &dyn std::fmt::Display) -> Result<f64> {
        let at = self.pos;
        let v = f64::from_le_bytes(self.take(8, what)?.try_into().unwrap());
        if !v.is_finite() {
            return Err(Error::parse(self.path, format!("{what}: non-finite value {v} at byte {at}")));
        }
        Ok(v)
    }
    /// A count, checked against the bytes left (each item taking at least `min_size` bytes).
    fn count(&mut self, min_size: usize, what: &dyn std::fmt::Display) -> Result<usize> {
        let at = self.pos;
        let n = self.u64(what)?;
        let left = (self.data.len() - self.pos) as u64;
        if n.checked_mul(min_size as u64).is_none_or(|b| b > left) {
            return Err(Error::parse(
                self.path,
                format!("truncated: {what} is {n} at byte {at}, but only {left} bytes follow"),
            ));
        }
        Ok(n as usize)
    }
    fn finish(&self) -> Result<()> {
        if self.pos != self.data.len() {
            return Err(Error::parse(
                self.path,
                format!("{} unexpected bytes after the last record, at byte {}", self.data.len() - self.pos, self.pos),
            ));
        }
        Ok(())
    }
}

fn parse_cameras_bin(data: &[u8], path: &Path) -> Result<Vec<(i64, ColmapCamera)>> {
    let mut b = Bin { data, pos: 0, path };
    let n = b.count(24, &"the camera count")?;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let what = format!("camera index {i}");
        let id = b.i32(&what)? as i64;
        let model = b.i32(&what)? as i64;
        let width = b.u64(&what)?;
        let height = b.u64(&what)?;
        let at = format!("camera index {i} (byte {})", b.pos);
        if !(0..N_PARAMS.len() as i64).contains(&model) {
            // Reports the model by name; the parameter count of other models is not needed.
            camera_from_params(model, id, &[], path, &at)?;
        }
        let mut params = Vec::with_capacity(N_PARAMS[model as usize]);
        for _ in 0..N_PARAMS[model as usize] {
            params.push(b.f64(&what)?);
        }
        let (intrinsics, distortion) = camera_from_params(model, id, &params, path, &at)?;
        out.push((id, ColmapCamera { width, height, intrinsics, distortion, at: format!("camera index {i}") }));
    }
    b.finish()?;
    Ok(out)
}

fn parse_images_bin(data: &[u8], path: &Path, rotations: &mut RotationRepairs) -> Result<Vec<ColmapImage>> {
    let mut b = Bin { data, pos: 0, path };
    let n = b.count(64 + 4 + 1 + 8, &"the image count")?;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let what = format!("image index {i}");
        let id = b.i32(&what)? as i64;
        let mut q = [0.0; 4];
        for v in q.iter_mut() {
            *v = b.f64(&what)?;
        }
        let mut t = Vector3::zeros();
        for k in 0..3 {
            t[k] = b.f64(&what)?;
        }
        let camera_id = b.i32(&what)? as i64;
        let rest = &data[b.pos..];
        let Some(len) = rest.iter().position(|&c| c == 0) else {
            return Err(Error::parse(
                path,
                format!("truncated: {what}: the name at byte {} has no terminating NUL", b.pos),
            ));
        };
        let name = std::str::from_utf8(&rest[..len])
            .map_err(|_| Error::parse(path, format!("{what}: the name at byte {} is not UTF-8", b.pos)))?
            .to_string();
        b.pos += len + 1;
        let n2 = b.count(24, &format!("{what}: the points2D count"))?;
        let mut points2d = Vec::with_capacity(n2);
        for _ in 0..n2 {
            let x = b.f64(&what)?;
            let y = b.f64(&what)?;
            let _p3d = b.i64(&what)?;
            points2d.push([x, y]);
        }
        let at = format!("image index {i}");
        let r = rotation_from_quaternion(q, path, &at, id, rotations)?;
        out.push(ColmapImage { id, camera_id, name, pose: Pose::new(r, t), points2d, at });
    }
    b.finish()?;
    Ok(out)
}

fn parse_points_bin(data: &[u8], path: &Path) -> Result<Vec<ColmapPoint>> {
    let mut b = Bin { data, pos: 0, path };
    let n = b.count(8 + 24 + 3 + 8 + 8, &"the point count")?;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let what = format!("point index {i}");
        let id = b.u64(&what)?;
        let xyz = [b.f64(&what)?, b.f64(&what)?, b.f64(&what)?];
        let rgb = [b.u8(&what)?, b.u8(&what)?, b.u8(&what)?];
        let _error = b.f64(&what)?;
        let len = b.count(8, &format!("{what}: the track length"))?;
        let mut track = Vec::with_capacity(len);
        for _ in 0..len {
            let image_id = b.i32(&what)? as i64;
            let idx = b.i32(&what)?;
            if idx < 0 {
                return Err(Error::parse(path, format!("{what}: negative point2D index {idx} at byte {}", b.pos - 4)));
            }
            track.push((image_id, idx as u64));
        }
        out.push(ColmapPoint { id, xyz, rgb, track, at: what });
    }
    b.finish()?;
    Ok(out)
}

fn write_cameras_bin(w: &mut impl Write, set: &CameraSet, cams: &[(i32, Vec<f64>)]) -> std::io::Result<()> {
    w.write_all(&(set.cameras.len() as u64).to_le_bytes())?;
    for (i, (c, (model, params))) in set.cameras.iter().zip(cams).enumerate() {
        w.write_all(&(i as i32 + 1).to_le_bytes())?;
        w.write_all(&model.to_le_bytes())?;
        w.write_all(&(c.width as u64).to_le_bytes())?;
        w.write_all(&(c.height as u64).to_le_bytes())?;
        for p in params {
            w.write_all(&p.to_le_bytes())?;
        }
    }
    Ok(())
}

fn write_images_bin(w: &mut impl Write, set: &CameraSet, layout: &Layout) -> std::io::Result<()> {
    w.write_all(&(set.cameras.len() as u64).to_le_bytes())?;
    for (i, c) in set.cameras.iter().enumerate() {
        if c.name.as_bytes().contains(&0) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("image name {:?} holds a NUL", c.name),
            ));
        }
        w.write_all(&(i as i32 + 1).to_le_bytes())?;
        for v in quaternion_of(&c.camera_from_world.rotation).iter().chain(c.camera_from_world.translation.iter()) {
            w.write_all(&v.to_le_bytes())?;
        }
        w.write_all(&(i as i32 + 1).to_le_bytes())?;
        w.write_all(c.name.as_bytes())?;
        w.write_all(&[0])?;
        let p2 = &layout.points2d[i];
        w.write_all(&(p2.len() as u64).to_le_bytes())?;
        for &(px, pid) in p2 {
            w.write_all(&px[0].to_le_bytes())?;
            w.write_all(&px[1].to_le_bytes())?;
            w.write_all(&(pid as i64).to_le_bytes())?;
        }
    }
    Ok(())
}

fn write_points_bin(w: &mut impl Write, set: &CameraSet, layout: &Layout) -> std::io::Result<()> {
    let Some(pts) = &set.points else {
        return w.write_all(&0u64.to_le_bytes());
    };
    w.write_all(&(pts.cloud.points.len() as u64).to_le_bytes())?;
    for (j, x) in pts.cloud.points.iter().enumerate() {
        w.write_all(&(j as u64 + 1).to_le_bytes())?;
        for v in x {
            w.write_all(&v.to_le_bytes())?;
        }
        w.write_all(&pts.rgb8(j))?;
        w.write_all(&layout.errors[j].to_le_bytes())?;
        let t = &layout.tracks[j];
        w.write_all(&(t.len() as u64).to_le_bytes())?;
        for &(cam, idx) in t {
            w.write_all(&(cam as i32 + 1).to_le_bytes())?;
            w.write_all(&(idx as i32).to_le_bytes())?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_round_trip() {
        let mut rng = crate::synthetic::Rng::new(11);
        for _ in 0..100 {
            let r = rng.rotation();
            let q = quaternion_of(&r);
            let r2 = rotation_from_quaternion(q, Path::new("x"), "here", 1, &mut RotationRepairs::default()).unwrap();
            assert!((r - r2).abs().max() < 1e-14);
        }
    }

    #[test]
    fn rotation_formula_matches_the_doc() {
        // R from a unit q as COLMAP's doc/format.rst writes it.
        let q = [0.3f64, -0.5, 0.7, 0.1];
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        let [w, x, y, z] = q.map(|v| v / n);
        let expect = Matrix3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        );
        let r = rotation_from_quaternion(q, Path::new("x"), "here", 1, &mut RotationRepairs::default()).unwrap();
        assert!((r - expect).abs().max() < 1e-15);
    }
}
