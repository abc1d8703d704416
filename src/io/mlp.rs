//! MeshLab projects (`.mlp`, XML): meshes with their placement matrices, and rasters (images)
//! with their cameras, as MeshLab's `save_project.cpp` / `load_project.cpp` and vcglib's
//! `wrap/qt/shot_qt.h` write and read them.
//!
//! A raster's `<VCGCamera>` holds a vcg shot: the camera looks down −Z with +Y up, rows of
//! `RotationMatrix` are the camera axes in world coordinates (a world → camera rotation),
//! `TranslationVector` is the **negated camera centre**, the focal length in pixels is
//! `FocalMm / PixelSizeMm`, and `CenterPx` is the principal point in viewport pixels, whose
//! rows count from the **bottom** of the image. The conversion to the internal convention is
//!
//! - R = diag(1, −1, −1)·R_vcg, centre C = −TranslationVector, t = −R·C;
//! - fx = FocalMm / PixelSizeMm.x, fy = FocalMm / PixelSizeMm.y;
//! - cx = CenterPx.x, cy = ViewportPx.y − CenterPx.y; width, height = ViewportPx.
//!
//! `LensDistortion` is vcg's one-parameter radial model in millimetres around a distortion centre
//! that the file does not store; photofuse does not convert it: [`MlpRaster::lens_distortion`]
//! keeps the numbers, the camera gets [`Distortion::None`], and a warning says so when they are
//! not zero. MeshLab's own Bundler importer sets them to zero. The writer writes `0 0`, and
//! refuses cameras with distortion: [`crate::projection::undistort`] writes undistorted copies of
//! their photos and the pinhole cameras that show them.
//!
//! `BinaryData="1"` cameras (written into `.mlb` projects) hold each attribute as base64 of raw
//! little-endian values: `ViewportPx` two `i32`, the others `f32` or `f64` (the MeshLab build's
//! scalar type), told apart by the length of `RotationMatrix` (64 or 128 bytes). A binary
//! `MLMatrix44` is read the same way; an empty one (MeshLab's `.mlb` writer leaves it empty) is
//! the identity, with a warning.
//!
//! File names (`MLMesh filename`, `Plane fileName`) are kept as the file writes them, relative
//! to the project's folder; the writer writes absolute names relative to the project's folder.
//! MeshLab writes numbers with 6 significant digits, so its rotations are a few 1e-6 from
//! orthonormal: the reader applies [`RotationRepairs`] (the nearest rotation, one warning per
//! project with the largest deviation, refused beyond 1e-2), as every camera reader does.

use std::io::Write;
use std::path::Path;

use base64::Engine;
use nalgebra::{Matrix3, Vector3};
use quick_xml::XmlVersion;
use quick_xml::events::{BytesStart, Event};

use crate::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose, RotationRepairs};
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::io::text::{fmt_f64, name_relative_to, parse_f64};

/// A mesh layer of a project.
#[derive(Debug, Clone, PartialEq)]
pub struct MlpMesh {
    pub label: String,
    /// As written: relative to the project's folder, or absolute.
    pub filename: String,
    /// Row-major 4x4, x_world = matrix · x_file (column vectors).
    pub matrix: [f64; 16],
    pub visible: bool,
}

/// A raster layer: an image and its camera.
#[derive(Debug, Clone, PartialEq)]
pub struct MlpRaster {
    pub label: String,
    /// The image (`<Plane fileName>`), as written; also the camera's name.
    pub filename: String,
    pub camera: Camera,
    /// vcg's `LensDistortion` `k[0]`, `k[1]`, kept but not applied (see the module docs).
    pub lens_distortion: [f64; 2],
}

/// What photofuse reads from and writes to a MeshLab project.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MlpProject {
    pub meshes: Vec<MlpMesh>,
    pub rasters: Vec<MlpRaster>,
}

impl MlpProject {
    /// A project with one raster per camera (labelled with the image's file name) and no meshes.
    pub fn from_cameras(set: &CameraSet) -> MlpProject {
        let rasters = set
            .cameras
            .iter()
            .map(|c| MlpRaster {
                label: c.name.rsplit(['/', '\\']).next().unwrap_or(&c.name).to_string(),
                filename: c.name.clone(),
                camera: c.clone(),
                lens_distortion: [0.0; 2],
            })
            .collect();
        MlpProject { meshes: Vec::new(), rasters }
    }
}

/// A vcg shot's attributes as numbers (`<VCGCamera>`), in vcg's own conventions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VcgCamera {
    /// The negated camera centre, −C.
    pub translation: [f64; 3],
    /// Row-major 4x4 rotation (world → camera, −Z viewing, +Y up).
    pub rotation: [f64; 16],
    pub focal_mm: f64,
    pub pixel_size_mm: [f64; 2],
    pub viewport_px: [i64; 2],
    /// Principal point in viewport pixels (rows from the bottom).
    pub center_px: [f64; 2],
    pub lens_distortion: [f64; 2],
    /// 0 perspective, 1 ortho, 2 isometric, 3 cavalieri.
    pub camera_type: i64,
}

impl VcgCamera {
    /// The vcg shot of a camera (lens distortion not included).
    pub fn from_camera(c: &Camera) -> VcgCamera {
        let r = &c.camera_from_world.rotation;
        let ctr = c.centre();
        let mut rot = [0.0; 16];
        for i in 0..3 {
            let s = if i == 0 { 1.0 } else { -1.0 };
            for j in 0..3 {
                rot[i * 4 + j] = s * r[(i, j)];
            }
        }
        rot[15] = 1.0;
        let k = &c.intrinsics;
        VcgCamera {
            translation: [-ctr[0], -ctr[1], -ctr[2]],
            rotation: rot,
            focal_mm: k.fx,
            pixel_size_mm: [1.0, k.fx / k.fy],
            viewport_px: [c.width as i64, c.height as i64],
            center_px: [k.cx, c.height as f64 - k.cy],
            lens_distortion: [0.0; 2],
            camera_type: 0,
        }
    }

    /// The camera in the internal convention, named `name`. Errors ([`Error::InvalidParam`])
    /// for non-perspective cameras, non-positive sizes, and rotations that `rotations` refuses
    /// (see [`RotationRepairs`]: those a few 1e-6 off are replaced by the nearest rotation, and
    /// `rotations` records it for the warning).
    pub fn to_camera(&self, name: &str, rotations: &mut RotationRepairs) -> Result<Camera> {
        self.camera_read_at(name, &format!("camera `{name}`"), rotations)
    }

    /// [`VcgCamera::to_camera`], with `at` naming the camera (and where it was read) in the
    /// warning `rotations` gives.
    fn camera_read_at(&self, name: &str, at: &str, rotations: &mut RotationRepairs) -> Result<Camera> {
        let what = format!("camera `{name}`");
        if self.camera_type != 0 {
            return Err(Error::invalid_param(&what, format!("CameraType {} is not perspective (0)", self.camera_type)));
        }
        let (w, h) = (self.viewport_px[0], self.viewport_px[1]);
        let size = |v: i64| u32::try_from(v).ok().filter(|&v| v > 0);
        let (Some(width), Some(height)) = (size(w), size(h)) else {
            return Err(Error::invalid_param(&what, format!("ViewportPx {w} {h} is not a positive size")));
        };
        let [px, py] = self.pixel_size_mm;
        if !(px > 0.0 && py > 0.0 && self.focal_mm > 0.0) {
            return Err(Error::invalid_param(
                &what,
                format!("FocalMm {} and PixelSizeMm {px} {py} must be positive", self.focal_mm),
            ));
        }
        let m = &self.rotation;
        let r_vcg = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
        let mut r = rotations
            .matrix(&r_vcg, || at.to_string())
            .map_err(|why| Error::invalid_param(&what, format!("RotationMatrix is not a rotation: {why}")))?;
        for j in 0..3 {
            r[(1, j)] = -r[(1, j)];
            r[(2, j)] = -r[(2, j)];
        }
        let centre = -Vector3::from(self.translation);
        let intrinsics = Intrinsics {
            fx: self.focal_mm / px,
            fy: self.focal_mm / py,
            cx: self.center_px[0],
            cy: height as f64 - self.center_px[1],
        };
        Camera::new(name, width, height, intrinsics, Distortion::None, Pose::from_centre(r, centre.into()))
    }
}

/// Reads a MeshLab project (`.mlp`, or `.mlb` with binary attributes). Returns the project and
/// warnings (ignored lens distortion, empty matrices, rasters without an image).
pub fn read_mlp(path: &Path) -> Result<(MlpProject, Vec<String>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_mlp(&bytes, path)
}

/// [`read_mlp`] on the bytes of the file; `path` is named in errors, and relative raster and
/// mesh names stay relative to its folder.
pub fn parse_mlp(bytes: &[u8], path: &Path) -> Result<(MlpProject, Vec<String>)> {
    let text = std::str::from_utf8(bytes).map_err(|_| Error::parse(path, "not UTF-8 text"))?;
    parse_mlp_text(text, path)
}

/// Writes a MeshLab project: `<MLMesh>` entries with their matrices, and one `<MLRaster>` per
/// raster with a text `<VCGCamera>` and a `<Plane semantic="1">`. Rasters whose camera has
/// distortion are [`Error::Unsupported`] (see the module docs), and then nothing is written.
pub fn write_mlp(path: &Path, project: &MlpProject) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new(""));
    for (i, r) in project.rasters.iter().enumerate() {
        r.camera.validate()?;
        if !r.camera.distortion.is_identity() {
            return Err(Error::Unsupported {
                path: path.to_path_buf(),
                message: format!(
                    "raster {i} (`{}`): MeshLab's LensDistortion is not {:?}; write undistorted copies of the photos \
                     with their pinhole cameras instead (photofuse::projection::undistort::write_undistorted_mlp; \
                     `photofuse cameras convert` and Python's CameraSet.save(path, undistort_to=DIR) do it)",
                    r.label, r.camera.distortion
                ),
            });
        }
    }
    for m in &project.meshes {
        if m.matrix.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid_param(format!("mesh `{}`", m.label), "matrix must be finite"));
        }
    }
    write_atomic(path, |w| {
        writeln!(w, "<!DOCTYPE MeshLabDocument>")?;
        writeln!(w, "<MeshLabProject>")?;
        writeln!(w, " <MeshGroup>")?;
        for m in &project.meshes {
            writeln!(
                w,
                "  <MLMesh label=\"{}\" filename=\"{}\" visible=\"{}\" idInFile=\"-1\">",
                escape(&m.label),
                escape(&name_relative_to(&m.filename, dir)),
                m.visible as i32
            )?;
            writeln!(w, "   <MLMatrix44>")?;
            for row in m.matrix.chunks(4) {
                writeln!(w, "{} {} {} {} ", fmt_f64(row[0]), fmt_f64(row[1]), fmt_f64(row[2]), fmt_f64(row[3]))?;
            }
            writeln!(w, "</MLMatrix44>")?;
            writeln!(w, "  </MLMesh>")?;
        }
        writeln!(w, " </MeshGroup>")?;
        writeln!(w, " <RasterGroup>")?;
        for r in &project.rasters {
            let v = VcgCamera::from_camera(&r.camera);
            let nums = |xs: &[f64]| xs.iter().map(|x| fmt_f64(*x)).collect::<Vec<_>>().join(" ");
            writeln!(w, "  <MLRaster label=\"{}\">", escape(&r.label))?;
            writeln!(
                w,
                "   <VCGCamera TranslationVector=\"{} 1\" RotationMatrix=\"{} \" CameraType=\"0\" BinaryData=\"0\" \
                 FocalMm=\"{}\" LensDistortion=\"0 0\" PixelSizeMm=\"{}\" ViewportPx=\"{} {}\" CenterPx=\"{}\"/>",
                nums(&v.translation),
                nums(&v.rotation),
                fmt_f64(v.focal_mm),
                nums(&v.pixel_size_mm),
                v.viewport_px[0],
                v.viewport_px[1],
                nums(&v.center_px),
            )?;
            writeln!(w, "   <Plane semantic=\"1\" fileName=\"{}\"/>", escape(&name_relative_to(&r.filename, dir)))?;
            writeln!(w, "  </MLRaster>")?;
        }
        writeln!(w, " </RasterGroup>")?;
        writeln!(w, "</MeshLabProject>")
    })
}

fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            c => out.push(c),
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------------------------

/// Attributes of one element, with the line it starts on.
struct Element {
    name: String,
    attrs: Vec<(String, String)>,
    line: usize,
}

impl Element {
    fn get(&self, key: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }
}

fn line_at(text: &str, pos: usize) -> usize {
    1 + text.as_bytes()[..pos.min(text.len())].iter().filter(|&&b| b == b'\n').count()
}

fn element(e: &BytesStart<'_>, text: &str, end: usize, path: &Path) -> Result<Element> {
    // `end` is a byte offset from the XML reader and may fall inside a multi-byte character
    // (a BOM, a name in UTF-8): search the bytes, never slice the str.
    let start = text.as_bytes()[..end.min(text.len())].iter().rposition(|&b| b == b'<').unwrap_or(0);
    let line = line_at(text, start);
    let name = e.name().into_inner().to_string();
    let mut attrs = Vec::new();
    for a in e.attributes() {
        let a = a.map_err(|err| Error::parse(path, format!("line {line}: <{name}>: bad attribute: {err}")))?;
        let v = a
            .normalized_value(XmlVersion::Implicit1_0)
            .map_err(|err| Error::parse(path, format!("line {line}: <{name}>: bad attribute value: {err}")))?;
        attrs.push((a.key.into_inner().to_string(), v.into_owned()));
    }
    Ok(Element { name, attrs, line })
}

struct RasterBuilder {
    label: String,
    line: usize,
    camera: Option<Element>,
    plane: Option<String>,
}

fn parse_mlp_text(text: &str, path: &Path) -> Result<(MlpProject, Vec<String>)> {
    let mut reader = quick_xml::Reader::from_str(text);
    reader.config_mut().trim_text(true);
    let mut project = MlpProject::default();
    let mut warnings = Vec::new();
    let mut rotations = RotationRepairs::default();
    let mut seen_root = false;
    let mut mesh: Option<(Element, Option<String>)> = None;
    let mut in_matrix: Option<String> = None;
    let mut raster: Option<RasterBuilder> = None;
    loop {
        let ev = reader.read_event().map_err(|e| {
            let line = line_at(text, reader.error_position() as usize);
            Error::parse(path, format!("line {line}: malformed XML: {e}"))
        })?;
        let end = reader.buffer_position() as usize;
        match ev {
            Event::Start(ref e) | Event::Empty(ref e) => {
                let is_empty = matches!(ev, Event::Empty(_));
                let el = element(e, text, end, path)?;
                match el.name.as_str() {
                    "MeshLabProject" => seen_root = true,
                    "MLMesh" => {
                        if is_empty {
                            project.meshes.push(finish_mesh(el, None, path, &mut warnings)?);
                        } else {
                            mesh = Some((el, None));
                        }
                    }
                    "MLMatrix44" if mesh.is_some() => {
                        if is_empty {
                            if let Some(m) = mesh.as_mut() {
                                m.1 = Some(String::new());
                            }
                        } else {
                            in_matrix = Some(String::new());
                        }
                    }
                    "MLRaster" => {
                        let b = RasterBuilder {
                            label: el.get("label").unwrap_or("").to_string(),
                            line: el.line,
                            camera: None,
                            plane: None,
                        };
                        if is_empty {
                            return Err(Error::parse(
                                path,
                                format!(
                                    "line {}: raster {} (`{}`) has no VCGCamera",
                                    el.line,
                                    project.rasters.len(),
                                    b.label
                                ),
                            ));
                        }
                        raster = Some(b);
                    }
                    "VCGCamera" => {
                        if let Some(r) = raster.as_mut()
                            && r.camera.is_none()
                        {
                            r.camera = Some(el);
                        }
                    }
                    "Plane" => {
                        if let Some(r) = raster.as_mut()
                            && r.plane.is_none()
                        {
                            r.plane = el.get("fileName").map(str::to_string);
                        }
                    }
                    _ => {}
                }
            }
            Event::Text(t) => {
                if let Some(m) = in_matrix.as_mut() {
                    m.push_str(&t.xml10_content());
                }
            }
            Event::End(e) => match e.name().into_inner() {
                "MLMatrix44" => {
                    if let (Some(m), Some(mesh)) = (in_matrix.take(), mesh.as_mut()) {
                        mesh.1 = Some(m);
                    }
                }
                "MLMesh" => {
                    if let Some((el, matrix)) = mesh.take() {
                        project.meshes.push(finish_mesh(el, matrix, path, &mut warnings)?);
                    }
                }
                "MLRaster" => {
                    if let Some(b) = raster.take() {
                        let r = finish_raster(b, project.rasters.len(), path, &mut warnings, &mut rotations)?;
                        project.rasters.push(r);
                    }
                }
                _ => {}
            },
            Event::Eof => break,
            _ => {}
        }
    }
    if !seen_root {
        return Err(Error::parse(path, "no <MeshLabProject> element: not a MeshLab project"));
    }
    warnings.extend(rotations.warning(path));
    Ok((project, warnings))
}

fn finish_mesh(el: Element, matrix: Option<String>, path: &Path, warnings: &mut Vec<String>) -> Result<MlpMesh> {
    let label = el.get("label").unwrap_or("").to_string();
    let filename = el.get("filename").unwrap_or("").to_string();
    let visible = el.get("visible").is_none_or(|v| v.trim() != "0");
    let at = format!("line {}: mesh `{label}`", el.line);
    let mut m = [0.0; 16];
    m[0] = 1.0;
    m[5] = 1.0;
    m[10] = 1.0;
    m[15] = 1.0;
    match matrix.as_deref().map(str::trim) {
        None | Some("") => {
            if matrix.is_some() {
                warnings.push(format!("{}: {at}: empty MLMatrix44, taken as the identity", path.display()));
            }
        }
        Some(s) => {
            let toks: Vec<&str> = s.split_whitespace().collect();
            if toks.len() == 16 && toks.iter().all(|t| parse_f64(t).is_some()) {
                for (k, t) in toks.iter().enumerate() {
                    m[k] = parse_f64(t).unwrap();
                }
            } else {
                let v = decode_scalars(s, 16, path, &format!("{at}: MLMatrix44"))?;
                m.copy_from_slice(&v);
            }
        }
    }
    Ok(MlpMesh { label, filename, matrix: m, visible })
}

fn finish_raster(
    b: RasterBuilder,
    index: usize,
    path: &Path,
    warnings: &mut Vec<String>,
    rotations: &mut RotationRepairs,
) -> Result<MlpRaster> {
    let at = format!("line {}: raster {index} (`{}`)", b.line, b.label);
    let Some(cam) = b.camera else {
        return Err(Error::parse(path, format!("{at} has no VCGCamera")));
    };
    let at_cam = format!("line {}: raster {index} (`{}`)", cam.line, b.label);
    let vcg = parse_vcg_camera(&cam, path, &at_cam)?;
    let filename = match b.plane {
        Some(f) => f,
        None => {
            warnings.push(format!("{}: {at} has no <Plane fileName>; its label names the camera", path.display()));
            b.label.clone()
        }
    };
    let camera =
        vcg.camera_read_at(&filename, &at_cam, rotations).map_err(|e| Error::parse(path, format!("{at_cam}: {e}")))?;
    if vcg.lens_distortion != [0.0, 0.0] {
        warnings.push(format!(
            "{}: {at_cam}: LensDistortion {} {} (vcg's model) is not applied",
            path.display(),
            vcg.lens_distortion[0],
            vcg.lens_distortion[1]
        ));
    }
    Ok(MlpRaster { label: b.label, filename, camera, lens_distortion: vcg.lens_distortion })
}

fn parse_vcg_camera(el: &Element, path: &Path, at: &str) -> Result<VcgCamera> {
    let get = |key: &str| -> Result<&str> {
        el.get(key).ok_or_else(|| Error::parse(path, format!("{at}: VCGCamera has no {key} attribute")))
    };
    let camera_type = match el.get("CameraType") {
        None => 0,
        Some(t) => t
            .trim()
            .parse::<i64>()
            .map_err(|_| Error::parse(path, format!("{at}: CameraType: expected an integer, found `{t}`")))?,
    };
    let binary = el.get("BinaryData").is_some_and(|v| v.trim() == "1");
    let mut v = VcgCamera {
        translation: [0.0; 3],
        rotation: [0.0; 16],
        focal_mm: 0.0,
        pixel_size_mm: [0.0; 2],
        viewport_px: [0; 2],
        center_px: [0.0; 2],
        lens_distortion: [0.0; 2],
        camera_type,
    };
    if binary {
        let rot_bytes = decode_base64(get("RotationMatrix")?, path, &format!("{at}: RotationMatrix"))?;
        let size = match rot_bytes.len() {
            64 => 4,
            128 => 8,
            n => {
                return Err(Error::parse(
                    path,
                    format!("{at}: binary RotationMatrix has {n} bytes, expected 64 (float) or 128 (double)"),
                ));
            }
        };
        let scalars = |key: &str, n: usize| -> Result<Vec<f64>> {
            let what = format!("{at}: {key}");
            let b = decode_base64(get(key)?, path, &what)?;
            bytes_to_scalars(&b, n, size, path, &what)
        };
        v.rotation.copy_from_slice(&bytes_to_scalars(&rot_bytes, 16, size, path, &format!("{at}: RotationMatrix"))?);
        v.translation.copy_from_slice(&scalars("TranslationVector", 3)?);
        v.focal_mm = scalars("FocalMm", 1)?[0];
        v.pixel_size_mm.copy_from_slice(&scalars("PixelSizeMm", 2)?);
        v.center_px.copy_from_slice(&scalars("CenterPx", 2)?);
        if el.get("LensDistortion").is_some() {
            v.lens_distortion.copy_from_slice(&scalars("LensDistortion", 2)?);
        }
        let what = format!("{at}: ViewportPx");
        let b = decode_base64(get("ViewportPx")?, path, &what)?;
        if b.len() < 8 {
            return Err(Error::parse(path, format!("{what}: binary value has {} bytes, 8 expected", b.len())));
        }
        for k in 0..2 {
            v.viewport_px[k] = i32::from_le_bytes(b[4 * k..4 * k + 4].try_into().unwrap()) as i64;
        }
    } else {
        let nums = |key: &str, n: usize| -> Result<Vec<f64>> {
            let s = get(key)?;
            let toks: Vec<&str> = s.split_whitespace().collect();
            if toks.len() < n {
                return Err(Error::parse(path, format!("{at}: {key} has {} numbers, {n} expected: `{s}`", toks.len())));
            }
            toks[..n]
                .iter()
                .map(|t| {
                    parse_f64(t)
                        .ok_or_else(|| Error::parse(path, format!("{at}: {key}: expected a number, found `{t}`")))
                })
                .collect()
        };
        v.translation.copy_from_slice(&nums("TranslationVector", 3)?);
        v.rotation.copy_from_slice(&nums("RotationMatrix", 16)?);
        v.focal_mm = nums("FocalMm", 1)?[0];
        v.pixel_size_mm.copy_from_slice(&nums("PixelSizeMm", 2)?);
        v.center_px.copy_from_slice(&nums("CenterPx", 2)?);
        if el.get("LensDistortion").is_some() {
            v.lens_distortion.copy_from_slice(&nums("LensDistortion", 2)?);
        }
        let vp = nums("ViewportPx", 2)?;
        for k in 0..2 {
            if vp[k].fract() != 0.0 || vp[k].abs() > i32::MAX as f64 {
                return Err(Error::parse(
                    path,
                    format!("{at}: ViewportPx: expected integers, found {} {}", vp[0], vp[1]),
                ));
            }
            v.viewport_px[k] = vp[k] as i64;
        }
    }
    Ok(v)
}

fn decode_base64(s: &str, path: &Path, what: &str) -> Result<Vec<u8>> {
    let clean: String = s.chars().filter(|c| !c.is_whitespace()).collect();
    base64::engine::general_purpose::STANDARD_PAD_INDIFFERENT
        .decode(clean.as_bytes())
        .map_err(|e| Error::parse(path, format!("{what}: not base64: {e}")))
}

/// `n` little-endian scalars of `size` bytes (4: f32, 8: f64).
fn bytes_to_scalars(b: &[u8], n: usize, size: usize, path: &Path, what: &str) -> Result<Vec<f64>> {
    if b.len() < n * size {
        return Err(Error::parse(path, format!("{what}: binary value has {} bytes, {} expected", b.len(), n * size)));
    }
    let v: Vec<f64> = (0..n)
        .map(|i| {
            let c = &b[i * size..(i + 1) * size];
            if size == 4 {
                f32::from_le_bytes(c.try_into().unwrap()) as f64
            } else {
                f64::from_le_bytes(c.try_into().unwrap())
            }
        })
        .collect();
    if v.iter().any(|x| !x.is_finite()) {
        return Err(Error::parse(path, format!("{what}: non-finite value")));
    }
    Ok(v)
}

/// A binary matrix: base64 of 16 f32 (64 bytes) or f64 (128 bytes).
fn decode_scalars(s: &str, n: usize, path: &Path, what: &str) -> Result<Vec<f64>> {
    let b = decode_base64(s, path, what)?;
    let size = if b.len() == n * 8 {
        8
    } else if b.len() == n * 4 {
        4
    } else {
        return Err(Error::parse(
            path,
            format!("{what}: neither {n} numbers nor base64 of {n} floats or doubles ({} bytes)", b.len()),
        ));
    };
    bytes_to_scalars(&b, n, size, path, what)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::Rng;

    /// MeshLab's projection, as vcg/math/shot.ipp and camera.ipp compute it, returning the
    /// pixel with rows counted from the top (H − v).
    fn vcg_project(v: &VcgCamera, x: [f64; 3]) -> Option<[f64; 2]> {
        let c = [-v.translation[0], -v.translation[1], -v.translation[2]];
        let d = [x[0] - c[0], x[1] - c[1], x[2] - c[2]];
        let r = &v.rotation;
        let pc: Vec<f64> = (0..3).map(|i| r[i * 4] * d[0] + r[i * 4 + 1] * d[1] + r[i * 4 + 2] * d[2]).collect();
        let z = -pc[2];
        if z <= 0.0 {
            return None;
        }
        let xmm = pc[0] * v.focal_mm / z;
        let ymm = pc[1] * v.focal_mm / z;
        let u = xmm / v.pixel_size_mm[0] + v.center_px[0];
        let vv = ymm / v.pixel_size_mm[1] + v.center_px[1];
        Some([u, v.viewport_px[1] as f64 - vv])
    }

    #[test]
    fn conversion_matches_the_vcg_formula() {
        let mut rng = Rng::new(21);
        for _ in 0..20 {
            let centre: [f64; 3] = (rng.direction() * 4.0).into();
            let look = Pose::look_at(centre, [0.0; 3], rng.direction().into());
            let v = VcgCamera {
                translation: centre.map(|c| -c),
                rotation: {
                    // vcg rows: camera X right, Y up, Z backwards.
                    let mut r = look.rotation;
                    for j in 0..3 {
                        r[(1, j)] = -r[(1, j)];
                        r[(2, j)] = -r[(2, j)];
                    }
                    let mut m = [0.0; 16];
                    for i in 0..3 {
                        for j in 0..3 {
                            m[i * 4 + j] = r[(i, j)];
                        }
                    }
                    m[15] = 1.0;
                    m
                },
                focal_mm: rng.range(5.0, 50.0),
                pixel_size_mm: [rng.range(0.004, 0.01), rng.range(0.004, 0.01)],
                viewport_px: [4008, 5344],
                center_px: [rng.range(1900.0, 2100.0), rng.range(2500.0, 2800.0)],
                lens_distortion: [0.0; 2],
                camera_type: 0,
            };
            let cam = v.to_camera("x.jpg", &mut RotationRepairs::default()).unwrap();
            let mut n = 0;
            for _ in 0..200 {
                let x = [rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0)];
                match (vcg_project(&v, x), cam.project(x)) {
                    (Some(a), Some(b)) => {
                        assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9, "{a:?} {b:?}");
                        n += 1;
                    }
                    (None, None) => {}
                    (a, b) => panic!("{a:?} vs {b:?}"),
                }
            }
            assert!(n > 0);
            // And back: the camera's vcg shot projects the same.
            let v2 = VcgCamera::from_camera(&cam);
            let x = cam.unproject([100.0, 200.0], 3.0);
            let a = vcg_project(&v2, x).unwrap();
            assert!((a[0] - 100.0).abs() < 1e-9 && (a[1] - 200.0).abs() < 1e-9, "{a:?}");
        }
    }

    #[test]
    fn a_byte_offset_inside_a_multibyte_character_is_not_a_panic() {
        // Found by fuzzing (fuzz/regressions/mlp/): a BOM, then elements; the reader's byte
        // offset fell inside the BOM and slicing the text there panicked.
        assert!(parse_mlp("\u{feff}<>+<]>a".as_bytes(), Path::new("p.mlp")).is_err());
        let (p, _) =
            parse_mlp("\u{feff}<MeshLabProject><MeshGroup/></MeshLabProject>".as_bytes(), Path::new("p.mlp")).unwrap();
        assert!(p.meshes.is_empty() && p.rasters.is_empty());
        let e = parse_mlp(
            "<MeshLabProject>\n <MLRaster label=\"é\"><VCGCamera x=\"1\"/></MLRaster>\n</MeshLabProject>".as_bytes(),
            Path::new("p.mlp"),
        );
        assert!(e.is_err(), "{e:?}");
    }

    #[test]
    fn binary_camera_attributes() {
        let mut rng = Rng::new(4);
        let r = rng.rotation();
        let b64 = |v: &[u8]| base64::engine::general_purpose::STANDARD.encode(v);
        let f32s = |v: &[f64]| v.iter().flat_map(|x| (*x as f32).to_le_bytes()).collect::<Vec<u8>>();
        let mut rot = vec![0.0; 16];
        for i in 0..3 {
            for j in 0..3 {
                rot[i * 4 + j] = r[(i, j)];
            }
        }
        rot[15] = 1.0;
        let vp: Vec<u8> = [640i32, 480].iter().flat_map(|v| v.to_le_bytes()).collect();
        let xml = format!(
            "<!DOCTYPE MeshLabDocument>\n<MeshLabProject>\n <MeshGroup>\n  <MLMesh label=\"m\" filename=\"m.ply\">\n   \
             <MLMatrix44>{}</MLMatrix44>\n  </MLMesh>\n </MeshGroup>\n <RasterGroup>\n  <MLRaster label=\"a\">\n   \
             <VCGCamera TranslationVector=\"{}\" RotationMatrix=\"{}\" CameraType=\"0\" BinaryData=\"1\" FocalMm=\"{}\" \
             LensDistortion=\"{}\" PixelSizeMm=\"{}\" ViewportPx=\"{}\" CenterPx=\"{}\"/>\n   \
             <Plane semantic=\"1\" fileName=\"a.png\"/>\n  </MLRaster>\n </RasterGroup>\n</MeshLabProject>\n",
            b64(&f32s(&[2.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0])),
            b64(&f32s(&[1.0, 2.0, 3.0])),
            b64(&f32s(&rot)),
            b64(&f32s(&[500.0])),
            b64(&f32s(&[0.0, 0.0])),
            b64(&f32s(&[1.0, 1.0])),
            b64(&vp),
            b64(&f32s(&[320.0, 240.0])),
        );
        let (p, w) = parse_mlp_text(&xml, Path::new("p.mlb")).unwrap();
        assert!(w.is_empty(), "{w:?}");
        assert_eq!(p.meshes[0].matrix[0], 2.0);
        let c = &p.rasters[0].camera;
        assert_eq!((c.width, c.height, c.name.as_str()), (640, 480, "a.png"));
        assert_eq!(c.intrinsics, Intrinsics { fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0 });
        let ctr = c.centre();
        assert!((ctr[0] + 1.0).abs() < 1e-6 && (ctr[1] + 2.0).abs() < 1e-6 && (ctr[2] + 3.0).abs() < 1e-6);
    }
}
