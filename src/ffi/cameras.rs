//! `pf_camera_set`: camera files (COLMAP, Bundler, MeshLab) through the C ABI: load, inspect,
//! project points, move into another frame, write.

use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use rayon::prelude::*;

use super::handles::{borrow_handle, borrow_handle_mut, free_handle, into_handle};
use super::points::{pf_points, read_points};
use super::registration::pf_similarity;
use super::status::pf_status;
use super::{FfiError, boundary, non_null};
use crate::camera::{Camera, CameraSet, Distortion};
use crate::error::Error;
use crate::io::cameras::{read_camera_set, write_camera_set};
use crate::io::photo_files::{ImageSource, photo_paths};
use crate::projection::undistort::write_undistorted_mlp;
use crate::transform::{Similarity, orthonormalize};

/// Which lens distortion a `pf_camera` carries (`docs/conventions.md` has the formulas).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum pf_distortion_model {
    /// No distortion; `distortion` is all zeros.
    None = 0,
    /// Bundler's k1, k2 (radial; the same formula as `RADIAL`): `distortion` = {k1, k2, 0, 0}.
    Bundler = 1,
    /// COLMAP's SIMPLE_RADIAL: `distortion` = {k, 0, 0, 0}.
    SimpleRadial = 2,
    /// COLMAP's RADIAL: `distortion` = {k1, k2, 0, 0}.
    Radial = 3,
    /// COLMAP's OPENCV: `distortion` = {k1, k2, p1, p2}.
    Opencv = 4,
}

/// One camera of a set, in photofuse's internal convention (COLMAP's): camera X right, Y down,
/// Z forward; pixels from the image's top-left corner, pixel centres at +0.5.
/// x_cam = rotation * x_world + translation; the centre is -rotationᵀ * translation.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct pf_camera {
    /// Image size in pixels.
    pub width: u32,
    pub height: u32,
    /// Focal lengths and principal point, in pixels.
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// The lens model of `distortion` (a `uint32_t` in C before C23, as `pf_status` is).
    pub distortion_model: pf_distortion_model,
    /// k1, k2, p1, p2 (OPENCV), k1, k2, 0, 0 (RADIAL, BUNDLER), k, 0, 0, 0 (SIMPLE_RADIAL) or
    /// zeros (NONE).
    pub distortion: [f64; 4],
    /// camera_from_world rotation, row-major: rotation[3*r + c] = R(r, c).
    pub rotation: [f64; 9],
    /// camera_from_world translation.
    pub translation: [f64; 3],
}

impl From<&Camera> for pf_camera {
    fn from(c: &Camera) -> Self {
        let model = match c.distortion {
            Distortion::None => pf_distortion_model::None,
            Distortion::Bundler { .. } => pf_distortion_model::Bundler,
            Distortion::SimpleRadial { .. } => pf_distortion_model::SimpleRadial,
            Distortion::Radial { .. } => pf_distortion_model::Radial,
            Distortion::OpenCv { .. } => pf_distortion_model::Opencv,
        };
        let r = &c.camera_from_world.rotation;
        let t = &c.camera_from_world.translation;
        pf_camera {
            width: c.width,
            height: c.height,
            fx: c.intrinsics.fx,
            fy: c.intrinsics.fy,
            cx: c.intrinsics.cx,
            cy: c.intrinsics.cy,
            distortion_model: model,
            distortion: c.distortion.as_opencv(),
            rotation: std::array::from_fn(|i| r[(i / 3, i % 3)]),
            translation: [t.x, t.y, t.z],
        }
    }
}

/// An opaque set of cameras (and the SfM points of the file, where it has them), with the
/// reader's warnings. Made by `pf_camera_set_new_from_file`, freed by `pf_camera_set_free`.
pub struct pf_camera_set {
    set: CameraSet,
    /// The reader's warnings (interior NULs dropped).
    warnings: Vec<CString>,
    /// `set.cameras[i].name`, for `pf_camera_set_image_path`.
    names: Vec<CString>,
    /// The file or folder the set was read from, against which relative photo names resolve.
    source: std::path::PathBuf,
    /// Per camera, its SfM support (`sfm_support::observations_per_camera` of `set`, counted
    /// once here, not per photo added); `None` when the set has no SfM points.
    support: Option<Vec<usize>>,
}

impl pf_camera_set {
    fn new(set: CameraSet, warnings: Vec<String>, path: &Path) -> Result<Self, FfiError> {
        let names = set
            .cameras
            .iter()
            .enumerate()
            .map(|(i, c)| {
                CString::new(c.name.as_bytes())
                    .map_err(|_| Error::parse(path, format!("camera {i}: its image name holds a NUL byte")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let warnings = warnings
            .into_iter()
            .map(|w| CString::new(w.into_bytes().into_iter().filter(|&b| b != 0).collect::<Vec<u8>>()))
            .collect::<Result<Vec<_>, _>>()
            .expect("NUL bytes were removed");
        let support = crate::sfm_support::observations_per_camera(&set);
        Ok(pf_camera_set { set, warnings, names, source: path.to_path_buf(), support })
    }

    /// The cameras, for other parts of the ABI that take a camera set.
    pub(crate) fn camera_set(&self) -> &CameraSet {
        &self.set
    }

    /// The file or folder the set was read from (relative photo names resolve against it).
    pub(crate) fn source(&self) -> &Path {
        &self.source
    }

    /// The SfM support of camera `index` (the observations of triangulated points it has);
    /// `None` when the set has no SfM points or `index` is out of range.
    pub(crate) fn sfm_support(&self, index: usize) -> Option<usize> {
        self.support.as_ref()?.get(index).copied()
    }

    fn camera(&self, index: usize) -> Result<&Camera, FfiError> {
        self.set.cameras.get(index).ok_or_else(|| {
            FfiError::Invalid(format!(
                "`index` {index} is out of range: the camera set has {} cameras",
                self.set.cameras.len()
            ))
        })
    }
}

/// A path argument: NUL-terminated, non-empty UTF-8.
///
/// # Safety
/// `path` is NULL or points to a NUL-terminated string valid for the call.
pub(crate) unsafe fn path_arg<'a>(path: *const c_char, name: &'static str) -> Result<&'a Path, FfiError> {
    // SAFETY: the caller's contract.
    let c = unsafe { non_null(path, name).map(|p| CStr::from_ptr(p)) }?;
    let s = c.to_str().map_err(|e| {
        FfiError::Invalid(format!("`{name}` is not valid UTF-8 (invalid byte at offset {})", e.valid_up_to()))
    })?;
    if s.is_empty() {
        return Err(FfiError::Invalid(format!("`{name}` is empty")));
    }
    Ok(Path::new(s))
}

/// Runs an entry point that returns no status: a panic gives `fallback` (and never crosses the
/// boundary); this thread's last-error message is left as it was.
pub(crate) fn quiet<R>(fallback: R, body: impl FnOnce() -> R) -> R {
    catch_unwind(AssertUnwindSafe(body)).unwrap_or(fallback)
}

/// Reads the cameras of the file or folder at `path`, the format chosen from the path: a
/// folder holding `cameras.txt` or `cameras.bin` is a COLMAP model, `*.out` a Bundler file
/// (its image list beside it, image sizes read from the images), `*.mlp` / `*.mlb` a MeshLab
/// project. `path` is NUL-terminated UTF-8 (else PF_STATUS_INVALID_ARGUMENT). On success
/// `*out` is a new handle, to be freed with `pf_camera_set_free`; on any failure `*out` is
/// set to NULL (when `out` is not NULL) and the message names the file and, for malformed
/// contents, the line: PF_STATUS_IO (missing or unreadable), PF_STATUS_PARSE,
/// PF_STATUS_UNSUPPORTED (a camera model or format photofuse does not read).
///
/// # Safety
/// `path` is NULL or a NUL-terminated string; `out` is NULL or valid for writing a pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_camera_set_new_from_file(path: *const c_char, out: *mut *mut pf_camera_set) -> pf_status {
    if !out.is_null() {
        // SAFETY: the caller's contract; NULL until a handle exists.
        unsafe { out.write(std::ptr::null_mut()) };
    }
    boundary(|| {
        // SAFETY: the caller's contract.
        let path = unsafe { path_arg(path, "path")? };
        if out.is_null() {
            return Err(FfiError::Null("out"));
        }
        // A missing path is IO whatever its name says (the Bundler reader would otherwise
        // report the missing image list beside it first).
        std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
        let (set, warnings) = read_camera_set(path)?;
        let handle = into_handle(pf_camera_set::new(set, warnings, path)?);
        // SAFETY: checked non-NULL above.
        unsafe { out.write(handle) };
        Ok(())
    })
}

/// Frees a camera set and everything its accessors returned. NULL is a no-op.
///
/// # Safety
/// `set` is NULL or a handle from `pf_camera_set_new_from_file` not freed before (freeing twice, or
/// using the handle after this call, is undefined behaviour: it is not detected).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_camera_set_free(set: *mut pf_camera_set) {
    // SAFETY: the caller's contract.
    unsafe { free_handle(set) }
}

/// Copies a camera set (cameras, SfM points, warnings) into a new handle, so that one copy can
/// be moved with `pf_camera_set_transform` while the other stays as it was. On success `*out`
/// is a new handle, to be freed with `pf_camera_set_free`; on failure `*out` is NULL (when
/// `out` is not NULL).
///
/// # Safety
/// `set` is NULL or a live handle no other call is mutating; `out` is NULL or valid for
/// writing a pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_camera_set_clone(set: *const pf_camera_set, out: *mut *mut pf_camera_set) -> pf_status {
    if !out.is_null() {
        // SAFETY: the caller's contract; NULL until a handle exists.
        unsafe { out.write(std::ptr::null_mut()) };
    }
    boundary(|| {
        // SAFETY: the caller's contract.
        let set = unsafe { borrow_handle(set, "set")? };
        if out.is_null() {
            return Err(FfiError::Null("out"));
        }
        let copy = pf_camera_set {
            set: set.set.clone(),
            warnings: set.warnings.clone(),
            names: set.names.clone(),
            source: set.source.clone(),
            support: set.support.clone(),
        };
        // SAFETY: checked non-NULL above.
        unsafe { out.write(into_handle(copy)) };
        Ok(())
    })
}

/// The number of cameras; 0 for NULL.
///
/// # Safety
/// `set` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_camera_set_len(set: *const pf_camera_set) -> usize {
    // SAFETY: the caller's contract.
    quiet(0, || unsafe { set.as_ref() }.map_or(0, |s| s.set.cameras.len()))
}

/// The number of warnings the reader gave (skipped cameras, ignored attributes, rotations written
/// with limited precision and replaced by the nearest rotation, with the largest deviation); 0
/// for NULL.
///
/// # Safety
/// `set` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_camera_set_warning_count(set: *const pf_camera_set) -> usize {
    // SAFETY: the caller's contract.
    quiet(0, || unsafe { set.as_ref() }.map_or(0, |s| s.warnings.len()))
}

/// Warning `index` as NUL-terminated UTF-8, borrowed from the set (valid until
/// `pf_camera_set_free`); NULL when `set` is NULL or `index` is out of range.
///
/// # Safety
/// `set` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_camera_set_warning(set: *const pf_camera_set, index: usize) -> *const c_char {
    quiet(std::ptr::null(), || {
        // SAFETY: the caller's contract.
        unsafe { set.as_ref() }.and_then(|s| s.warnings.get(index)).map_or(std::ptr::null(), |w| w.as_ptr())
    })
}

/// Writes camera `index` to `*out` (only on success). An index out of range is
/// PF_STATUS_INVALID_ARGUMENT, the message naming the index and the number of cameras.
///
/// # Safety
/// `set` is NULL or a live handle; `out` is NULL or valid for writing a `pf_camera`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_camera_set_get_camera(
    set: *const pf_camera_set,
    index: usize,
    out: *mut pf_camera,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract.
        let set = unsafe { borrow_handle(set, "set")? };
        if out.is_null() {
            return Err(FfiError::Null("out"));
        }
        let camera = pf_camera::from(set.camera(index)?);
        // SAFETY: checked non-NULL above; written only on success.
        unsafe { out.write(camera) };
        Ok(())
    })
}

/// The image of camera `index` as the file names it (NUL-terminated UTF-8, borrowed from the
/// set, valid until `pf_camera_set_free`): relative to the image list's folder (Bundler), the
/// project's folder (MeshLab) or COLMAP's image folder, or absolute; it is not resolved.
/// NULL when `set` is NULL or `index` is out of range.
///
/// # Safety
/// `set` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_camera_set_image_path(set: *const pf_camera_set, index: usize) -> *const c_char {
    quiet(std::ptr::null(), || {
        // SAFETY: the caller's contract.
        unsafe { set.as_ref() }.and_then(|s| s.names.get(index)).map_or(std::ptr::null(), |n| n.as_ptr())
    })
}

/// Projects every point of `points` (world coordinates) through camera `index` into
/// `out_pixels`: point i's pixel is (out_pixels[2i], out_pixels[2i+1]) in the internal
/// convention (top-left origin, pixel centres at +0.5), lens distortion applied. A point not
/// in front of the camera (camera-space z <= 0) gives NaN, NaN. `capacity_pixels` counts
/// doubles; 2 * points->count are needed: with less, nothing is projected, `*written` is set
/// to the number needed and the status is PF_STATUS_BUFFER_TOO_SMALL (pass capacity 0 and
/// NULL `out_pixels` to ask). On success `*written` = 2 * points->count. A NaN or infinite
/// coordinate is PF_STATUS_NON_FINITE_INPUT naming the point's index; a bad camera index is
/// PF_STATUS_INVALID_ARGUMENT.
///
/// # Safety
/// `set` is NULL or a live handle; point data as `pf_points` states; `out_pixels` is NULL or
/// valid for writing `capacity_pixels` doubles; `written` is NULL or valid for writing.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_camera_set_project(
    set: *const pf_camera_set,
    index: usize,
    points: *const pf_points,
    out_pixels: *mut f64,
    capacity_pixels: usize,
    written: *mut usize,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let set = unsafe { borrow_handle(set, "set")? };
        let view = unsafe { non_null(points, "points")? };
        if written.is_null() {
            return Err(FfiError::Null("written"));
        }
        let camera = set.camera(index)?;
        // SAFETY: the caller's contract for the point data.
        let world = unsafe { read_points(view, "points")? };
        crate::cloud::validate_finite(&world, "points")?;
        let needed = world
            .len()
            .checked_mul(2)
            .ok_or_else(|| FfiError::Invalid(format!("`points`: count {} overflows the pixel count", world.len())))?;
        if capacity_pixels < needed {
            // SAFETY: checked non-NULL above; the needed size is the one write on this failure.
            unsafe { written.write(needed) };
            return Err(FfiError::BufferTooSmall(format!(
                "`out_pixels`: capacity {capacity_pixels} doubles, {needed} needed (2 per point, {} points)",
                world.len()
            )));
        }
        if needed > 0 {
            if out_pixels.is_null() {
                return Err(FfiError::Null("out_pixels"));
            }
            if !out_pixels.is_aligned() {
                return Err(FfiError::Invalid("`out_pixels` is not aligned for double".into()));
            }
            // SAFETY: non-NULL, aligned, and valid for `capacity_pixels >= needed` doubles by the
            // caller's contract; the points were copied out, so no input aliases it.
            let out = unsafe { std::slice::from_raw_parts_mut(out_pixels, needed) };
            out.par_chunks_mut(2).zip(world.par_iter()).with_min_len(4096).for_each(|(px, p)| {
                let uv = camera.project(*p).unwrap_or([f64::NAN; 2]);
                px.copy_from_slice(&uv);
            });
        }
        // SAFETY: checked non-NULL above.
        unsafe { written.write(needed) };
        Ok(())
    })
}

/// Moves every camera, and the SfM points, into the frame `target_from_source` maps the
/// set's world into (x' = scale * R * x + t): each transformed point projects where the
/// original did. Intrinsics, distortion, names and observed pixels are unchanged. The
/// similarity needs a finite scale > 0, a rotation orthonormal with det +1 to 1e-6 (it is
/// re-orthonormalised before use) and a finite translation, else
/// PF_STATUS_INVALID_ARGUMENT; on failure the set is unchanged.
///
/// # Safety
/// `set` is NULL or a live handle not used by another call at the same time;
/// `target_from_source` is NULL or valid for reads.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_camera_set_transform(
    set: *mut pf_camera_set,
    target_from_source: *const pf_similarity,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let set = unsafe { borrow_handle_mut(set, "set")? };
        let s = unsafe { non_null(target_from_source, "target_from_source")? };
        let r = &s.rotation;
        let rows = [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]];
        let mut similarity = Similarity::from_parts_row_major(s.scale, &rows, &s.translation).ok_or_else(|| {
            FfiError::Invalid(
                "`target_from_source`: scale must be finite and > 0, rotation orthonormal with det +1 (1e-6), \
                 translation finite"
                    .into(),
            )
        })?;
        similarity.rotation = orthonormalize(&similarity.rotation);
        let moved = set.set.transformed(&similarity);
        moved
            .validate()
            .map_err(|e| FfiError::Invalid(format!("`target_from_source` moves the set out of range: {e}")))?;
        // `support` holds: the tracks move with their points (`CameraSet::transformed`).
        set.set = moved;
        Ok(())
    })
}

/// Writes the set to `path` in the format the path names: `*.out` Bundler (with its image
/// list beside it), `*.mlp` a MeshLab project, any other path a COLMAP model folder (created
/// if missing; binary when its name ends with `_bin`, text otherwise). Cameras a format cannot
/// hold (Bundler: square pixels, centred principal point, radial distortion only; MeshLab: no
/// distortion: see `pf_camera_set_write_mlp_undistorted`) are PF_STATUS_UNSUPPORTED naming the
/// camera, and nothing is written.
///
/// # Safety
/// `set` is NULL or a live handle; `path` is NULL or a NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_camera_set_write(set: *const pf_camera_set, path: *const c_char) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let set = unsafe { borrow_handle(set, "set")? };
        let path = unsafe { path_arg(path, "path")? };
        write_camera_set(path, &set.set)?;
        Ok(())
    })
}

/// Writes the set as a MeshLab project at `path` (which must end in `.mlp`), one raster per
/// camera. MeshLab applies no lens distortion, so each camera with distortion gets an
/// undistorted copy of its photo, written into the folder `undistort_to` (created if missing)
/// as `<photo stem>.png` (RGBA, 8 or 16 bits as the photo; alpha 0 where the copy sees no
/// photo pixel), and its raster shows the copy through the pinhole camera with the same pose
/// and focal lengths, principal point at the copy's centre, so that every point lands where
/// the distorted camera saw it. Cameras without distortion are written as
/// `pf_camera_set_write` writes them (no copies). The photos are read from the folder `images`
/// by the file names the camera file gives, or, when `images` is NULL, as the camera file names
/// them, relative to its folder (the model folder for COLMAP). Errors: PF_STATUS_INVALID_ARGUMENT
/// (a path that is not UTF-8 or empty, `path` not ending in `.mlp`, a lens model that folds
/// over inside the frame, naming the camera), PF_STATUS_IO (a photo that is missing, naming the
/// camera and file; a folder or file that cannot be written), PF_STATUS_IMAGE_DECODE /
/// PF_STATUS_PARSE (a photo that cannot be read or whose size is not its camera's). The project
/// is written last, so on failure no project is written (copies written before the failure stay).
///
/// # Safety
/// `set` is NULL or a live handle; `path`, `undistort_to` are NULL or NUL-terminated strings;
/// `images` is NULL or a NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_camera_set_write_mlp_undistorted(
    set: *const pf_camera_set,
    path: *const c_char,
    images: *const c_char,
    undistort_to: *const c_char,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let set = unsafe { borrow_handle(set, "set")? };
        let path = unsafe { path_arg(path, "path")? };
        let undistort_to = unsafe { path_arg(undistort_to, "undistort_to")? };
        let images = if images.is_null() { None } else { Some(unsafe { path_arg(images, "images")? }) };
        if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("mlp")) {
            return Err(FfiError::Invalid(format!("`path` {} must end in .mlp", path.display())));
        }
        let source = match images {
            Some(dir) => ImageSource::Folder(dir.to_path_buf()),
            None => ImageSource::FromCameras,
        };
        let photos = photo_paths(&set.set, &set.source, &source)?;
        write_undistorted_mlp(path, &set.set, &photos, None, undistort_to)?;
        Ok(())
    })
}
