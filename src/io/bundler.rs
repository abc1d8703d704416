//! Bundler v0.3 `bundle.out` files and their `list.txt` image lists.
//!
//! The Bundler camera looks down −Z with +Y up; its keypoints are centred on the image with +y
//! up. On reading, each camera becomes a [`Camera`] in the internal convention:
//! R = diag(1, −1, −1)·R_bundler, t = diag(1, −1, −1)·t_bundler, fx = fy = f, (cx, cy) = (W/2, H/2),
//! [`Distortion::Bundler`] { k1, k2 }; a keypoint (x, y) becomes the pixel (x + W/2, H/2 − y).
//! Bundler files do not store image sizes: they are given by the caller or read from the image
//! headers (PNG, JPEG, TIFF), the images being found relative to the list file's folder.
//! Cameras with f = 0 (images Bundler did not register) are skipped with a warning, and their
//! observations dropped. Rotations follow [`RotationRepairs`]: those written with limited
//! precision are replaced by the nearest rotation, with one warning giving the largest deviation;
//! beyond 1e-2 they are refused. `docs/conventions.md` has the full mapping.
//!
//! Every error names the file and the line (and the camera or point) at fault.

use std::io::Write;
use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use crate::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose, RotationRepairs, SfmPoints};
use crate::cloud::{Colors, PointCloud};
use crate::error::{Error, Result};
use crate::io::atomic::Staged;
use crate::io::image_size::image_size;
use crate::io::text::{Tokens, fmt_f64, name_relative_to, resolve_image_path, text_of};

/// The first line of every Bundler file (vcglib checks its first 18 characters).
const HEADER: &str = "# Bundle file v0.3";

/// Reads a Bundler file and its image list. `image_sizes`, when given, has one (width, height)
/// per camera of the file (registered or not), in order; when `None`, each registered camera's
/// size is read from its image's header. Returns the cameras (in file order, less the skipped
/// ones), the SfM points (`None` when the file has none) and warnings.
pub fn read_bundler(
    out_path: &Path,
    list_path: &Path,
    image_sizes: Option<&[(u32, u32)]>,
) -> Result<(CameraSet, Vec<String>)> {
    let out_bytes = std::fs::read(out_path).map_err(|e| Error::io(out_path, e))?;
    let list_bytes = std::fs::read(list_path).map_err(|e| Error::io(list_path, e))?;
    parse_bundler(&out_bytes, out_path, &list_bytes, list_path, image_sizes)
}

/// [`read_bundler`] on the bytes of the two files; `out_path` and `list_path` are named in
/// errors, and registered cameras' image sizes are read from the images beside `list_path` when
/// `image_sizes` is `None`.
pub fn parse_bundler(
    out_bytes: &[u8],
    out_path: &Path,
    list_bytes: &[u8],
    list_path: &Path,
    image_sizes: Option<&[(u32, u32)]>,
) -> Result<(CameraSet, Vec<String>)> {
    let out_text = text_of(out_bytes, out_path)?;
    let list_text = text_of(list_bytes, list_path)?;
    let list = parse_list(list_text);
    let list_dir = list_path.parent().unwrap_or(Path::new(""));
    let sizes = |i: usize, line: usize, name: &str| -> Result<(u32, u32)> {
        match image_sizes {
            Some(s) => Ok(s[i]),
            None => image_size(&resolve_image_path(list_dir, name)).map_err(|e| listed_at(e, list_path, line)),
        }
    };
    if let Some(s) = image_sizes
        && s.len() != list.len()
    {
        return Err(Error::invalid_param(
            "image_sizes",
            format!("{} sizes given, but {} lists {} images", s.len(), list_path.display(), list.len()),
        ));
    }
    parse_bundler_text(out_text, out_path, &list, list_path, &sizes)
}

/// The number of images a Bundler image list names (its non-empty lines): the length
/// [`parse_bundler`]'s `image_sizes` must have.
pub fn list_len(list_text: &str) -> usize {
    parse_list(list_text).len()
}

/// Writes `set` as a Bundler v0.3 file and its image list. Each camera must be one Bundler can
/// hold: square pixels (fx = fy), the principal point at the image centre (W/2, H/2) and a
/// radial distortion without tangential terms ([`Distortion::None`], `Bundler`, `SimpleRadial`,
/// `Radial`, or `OpenCv` with p1 = p2 = 0, all written as k1, k2); image names must be free of
/// whitespace. Anything else is [`Error::Unsupported`] naming the camera, and then nothing is
/// written. Absolute image paths are written relative to the list file's folder. The two files
/// are written together ([`Staged`]): when either cannot be written, neither changes.
pub fn write_bundler(out_path: &Path, list_path: &Path, set: &CameraSet) -> Result<()> {
    set.validate()?;
    let mut params = Vec::with_capacity(set.cameras.len());
    for (i, c) in set.cameras.iter().enumerate() {
        params.push(bundler_params(c, i, out_path)?);
    }
    let list_dir = list_path.parent().unwrap_or(Path::new(""));
    let names: Vec<String> = set.cameras.iter().map(|c| name_relative_to(&c.name, list_dir)).collect();
    // The two files go in together: a failure on either leaves both as they were.
    let mut staged = Staged::default();
    staged.write(out_path, |w| write_out(w, set, &params))?;
    staged.write(list_path, |w| {
        for n in &names {
            writeln!(w, "{n}")?;
        }
        Ok(())
    })?;
    staged.commit()
}

/// f, k1, k2 of a camera Bundler can hold.
fn bundler_params(c: &Camera, i: usize, out_path: &Path) -> Result<[f64; 3]> {
    let unsupported = |why: String| Error::Unsupported {
        path: out_path.to_path_buf(),
        message: format!("camera {i} (`{}`): {why}", c.name),
    };
    let Some((k1, k2)) = c.distortion.radial_coefficients() else {
        return Err(unsupported(format!("Bundler cannot hold tangential distortion ({:?})", c.distortion)));
    };
    let k = &c.intrinsics;
    if (k.fx - k.fy).abs() > 1e-12 * k.fx {
        return Err(unsupported(format!("Bundler needs square pixels, but fx = {} and fy = {}", k.fx, k.fy)));
    }
    let (w2, h2) = (c.width as f64 / 2.0, c.height as f64 / 2.0);
    if (k.cx - w2).abs() > 1e-9 || (k.cy - h2).abs() > 1e-9 {
        return Err(unsupported(format!(
            "Bundler needs the principal point at the image centre ({w2}, {h2}), but it is ({}, {})",
            k.cx, k.cy
        )));
    }
    if c.name.is_empty() || c.name.chars().any(char::is_whitespace) {
        return Err(unsupported("the image name is empty or holds whitespace, which list.txt cannot hold".into()));
    }
    Ok([k.fx, k1, k2])
}

fn write_out(w: &mut impl Write, set: &CameraSet, params: &[[f64; 3]]) -> std::io::Result<()> {
    let n_points = set.points.as_ref().map_or(0, |p| p.cloud.points.len());
    writeln!(w, "{HEADER}")?;
    writeln!(w, "{} {}", set.cameras.len(), n_points)?;
    for (c, p) in set.cameras.iter().zip(params) {
        let (r, t) = to_bundler(&c.camera_from_world);
        writeln!(w, "{} {} {}", fmt_f64(p[0]), fmt_f64(p[1]), fmt_f64(p[2]))?;
        for i in 0..3 {
            writeln!(w, "{} {} {}", fmt_f64(r[(i, 0)]), fmt_f64(r[(i, 1)]), fmt_f64(r[(i, 2)]))?;
        }
        writeln!(w, "{} {} {}", fmt_f64(t.x), fmt_f64(t.y), fmt_f64(t.z))?;
    }
    if let Some(pts) = &set.points {
        let mut next_key = vec![0u64; set.cameras.len()];
        for (i, x) in pts.cloud.points.iter().enumerate() {
            writeln!(w, "{} {} {}", fmt_f64(x[0]), fmt_f64(x[1]), fmt_f64(x[2]))?;
            let c = pts.rgb8(i);
            writeln!(w, "{} {} {}", c[0], c[1], c[2])?;
            let track = &pts.tracks[i];
            write!(w, "{}", track.len())?;
            for &(cam, px) in track {
                let k = &set.cameras[cam as usize].intrinsics;
                let key = next_key[cam as usize];
                next_key[cam as usize] += 1;
                write!(w, " {cam} {key} {} {}", fmt_f64(px[0] - k.cx), fmt_f64(k.cy - px[1]))?;
            }
            writeln!(w)?;
        }
    }
    Ok(())
}

/// diag(1, −1, −1) applied to the rotation's rows and the translation (its own inverse).
fn flip_yz(r: &Matrix3<f64>, t: &Vector3<f64>) -> (Matrix3<f64>, Vector3<f64>) {
    let mut r = *r;
    for j in 0..3 {
        r[(1, j)] = -r[(1, j)];
        r[(2, j)] = -r[(2, j)];
    }
    (r, Vector3::new(t.x, -t.y, -t.z))
}

fn to_bundler(pose: &Pose) -> (Matrix3<f64>, Vector3<f64>) {
    flip_yz(&pose.rotation, &pose.translation)
}

/// (1-based line, first token) of every non-empty line.
fn parse_list(text: &str) -> Vec<(usize, String)> {
    text.lines().enumerate().filter_map(|(i, l)| l.split_whitespace().next().map(|t| (i + 1, t.to_string()))).collect()
}

/// Adds "listed on line N of list.txt" to an error about an image.
fn listed_at(e: Error, list_path: &Path, line: usize) -> Error {
    let ctx = format!("image listed on line {line} of {}", list_path.display());
    match e {
        Error::Io { path, source } => {
            Error::Io { path, source: std::io::Error::new(source.kind(), format!("{source} ({ctx})")) }
        }
        Error::Parse { path, message } => Error::Parse { path, message: format!("{message} ({ctx})") },
        Error::Unsupported { path, message } => Error::Unsupported {
            path,
            message: format!("{message} ({ctx}; pass the image sizes explicitly to read_bundler)"),
        },
        other => other,
    }
}

type SizeOf<'a> = dyn Fn(usize, usize, &str) -> Result<(u32, u32)> + 'a;

fn parse_bundler_text(
    text: &str,
    path: &Path,
    list: &[(usize, String)],
    list_path: &Path,
    size_of: &SizeOf<'_>,
) -> Result<(CameraSet, Vec<String>)> {
    let first = text.lines().next().unwrap_or("");
    if !first.starts_with(HEADER) {
        if first.starts_with("# Bundle file v") {
            return Err(Error::Unsupported {
                path: path.to_path_buf(),
                message: format!("line 1: `{}`: only Bundler v0.3 is supported", first.trim()),
            });
        }
        return Err(Error::parse(path, format!("line 1: expected `{HEADER}`, found `{}`", first.trim())));
    }
    let mut tok = Tokens::new(text, path, 1);
    let n_cams = tok.u64(&"the camera count")?;
    let counts_line = tok.line();
    let n_points = tok.u64(&"the point count")?;
    if n_cams != list.len() as u64 {
        return Err(Error::parse(
            path,
            format!(
                "line {counts_line}: the file has {n_cams} cameras, but {} lists {} images",
                list_path.display(),
                list.len()
            ),
        ));
    }
    let mut warnings = Vec::new();
    let mut rotations = RotationRepairs::default();
    let mut cameras = Vec::new();
    // Index in `cameras` of each camera of the file; None for skipped ones.
    let mut kept: Vec<Option<u32>> = Vec::with_capacity(list.len());
    for (i, (list_line, name)) in list.iter().enumerate() {
        let what = |part: &str| format!("camera {i} ({name}) {part}");
        let f = tok.f64(&what("focal length f"))?;
        let cam_line = tok.line();
        let k1 = tok.f64(&what("k1"))?;
        let k2 = tok.f64(&what("k2"))?;
        let mut r = Matrix3::zeros();
        let mut r_line = 0;
        for row in 0..3 {
            for col in 0..3 {
                r[(row, col)] = tok.f64(&what(&format!("rotation row {row}")))?;
                if row == 0 && col == 0 {
                    r_line = tok.line();
                }
            }
        }
        let mut t = Vector3::zeros();
        for k in 0..3 {
            t[k] = tok.f64(&what("translation"))?;
        }
        if f == 0.0 {
            warnings.push(format!(
                "{}: camera {i} ({name}, line {list_line} of {}) has f = 0 (not registered): skipped",
                path.display(),
                list_path.display()
            ));
            kept.push(None);
            continue;
        }
        if !(f > 0.0) {
            return Err(Error::parse(
                path,
                format!("line {cam_line}: camera {i} ({name}): focal length {f} is negative"),
            ));
        }
        let r_lines = format!("lines {r_line}-{}", r_line + 2);
        let r = rotations
            .matrix(&r, || format!("camera {i} ({name}), {r_lines}"))
            .map_err(|why| Error::parse(path, format!("{r_lines}: camera {i} ({name}): {why}")))?;
        let (w, h) = size_of(i, *list_line, name)?;
        let (r_int, t_int) = flip_yz(&r, &t);
        let cam = Camera::new(
            name.clone(),
            w,
            h,
            Intrinsics::centred(f, w, h),
            Distortion::Bundler { k1, k2 },
            Pose::new(r_int, t_int),
        )
        .map_err(|e| Error::parse(path, format!("line {cam_line}: camera {i} ({name}): {e}")))?;
        kept.push(Some(cameras.len() as u32));
        cameras.push(cam);
    }
    warnings.extend(rotations.warning(path));

    // Every point takes at least 7 tokens; do not let a corrupt count drive the allocation.
    let cap = (n_points as usize).min(text.len() / 14);
    let mut points = Vec::with_capacity(cap);
    let mut colors = Vec::with_capacity(cap);
    let mut tracks = Vec::with_capacity(cap);
    let mut dropped = 0usize;
    for j in 0..n_points {
        let mut x = [0.0; 3];
        for k in 0..3 {
            x[k] = tok.f64(&format!("point {j} position"))?;
        }
        let mut rgb = [0u8; 3];
        for k in 0..3 {
            let v = tok.u64(&format!("point {j} colour"))?;
            rgb[k] = u8::try_from(v).map_err(|_| {
                Error::parse(path, format!("line {}: point {j}: colour component {v} is above 255", tok.line()))
            })?;
        }
        let n = tok.u64(&format!("point {j} view count"))?;
        let n_line = tok.line();
        if n > n_cams {
            return Err(Error::parse(
                path,
                format!("line {n_line}: point {j} is seen {n} times, but there are {n_cams} cameras"),
            ));
        }
        let mut track = Vec::with_capacity(n as usize);
        for v in 0..n {
            let what = format!("point {j} view {v}");
            let cam = tok.u64(&what)?;
            let cam_line = tok.line();
            let _key = tok.i64(&what)?;
            let xb = tok.f64(&what)?;
            let yb = tok.f64(&what)?;
            if cam >= n_cams {
                return Err(Error::parse(
                    path,
                    format!(
                        "line {cam_line}: point {j} view {v}: camera index {cam} is out of range ({n_cams} cameras)"
                    ),
                ));
            }
            match kept[cam as usize] {
                Some(ci) => {
                    let k = &cameras[ci as usize].intrinsics;
                    track.push((ci, [xb + k.cx, k.cy - yb]));
                }
                None => dropped += 1,
            }
        }
        points.push(x);
        colors.push(rgb);
        tracks.push(track);
    }
    if dropped > 0 {
        warnings.push(format!("{}: dropped {dropped} observations in skipped cameras", path.display()));
    }
    if tok.next_token().is_some() {
        warnings.push(format!("{}: line {}: ignored data after the last point", path.display(), tok.line()));
    }
    let points = (n_points > 0).then_some(SfmPoints {
        cloud: PointCloud { points, normals: None, colors: Some(Colors::Rgb8(colors)) },
        tracks,
    });
    Ok((CameraSet { cameras, points }, warnings))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_a_hand_written_file() {
        // One camera at the origin looking down Bundler's −Z (internal +Z), one unregistered.
        let out = "# Bundle file v0.3\n2 1\n\
                   100 0 0\n1 0 0\n0 1 0\n0 0 1\n0 0 0\n\
                   0 0 0\n0 0 0\n0 0 0\n0 0 0\n0 0 0\n\
                   0.5 0.25 -2\n10 20 30\n2 0 7 25 12.5 1 3 0 0\n";
        let list = [(1, "a.jpg".to_string()), (2, "b.jpg".to_string())];
        let sizes = |_: usize, _: usize, _: &str| Ok((640, 480));
        let (set, warnings) =
            parse_bundler_text(out, Path::new("b.out"), &list, Path::new("list.txt"), &sizes).unwrap();
        assert_eq!(set.cameras.len(), 1);
        assert_eq!(warnings.len(), 2, "{warnings:?}");
        assert!(warnings[0].contains("b.jpg") && warnings[0].contains("f = 0"));
        let c = &set.cameras[0];
        // Bundler: p = −P/P.z = (0.25, 0.125), pixel (25, 12.5) centred, y up.
        let px = c.project([0.5, 0.25, -2.0]).unwrap();
        assert!((px[0] - (320.0 + 25.0)).abs() < 1e-12 && (px[1] - (240.0 - 12.5)).abs() < 1e-12, "{px:?}");
        let pts = set.points.unwrap();
        assert_eq!(pts.tracks[0], vec![(0, [345.0, 227.5])]);
    }
}
