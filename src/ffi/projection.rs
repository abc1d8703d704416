//! `pf_photo_set` and `pf_project_colors`: colour projection through the C ABI. Photos are a
//! camera of a `pf_camera_set` (copied) and an image: a file, whose header is checked when it is
//! added and which is decoded only while `pf_project_colors` needs it (the set holds paths, so
//! memory holds the photos in flight, as `photofuse colorize` does), or pixels copied from a
//! borrowed `pf_image_view` (a `cv::Mat` passes as it is: data, cols, rows, step, BGR8).

use std::borrow::Cow;
use std::ffi::{CStr, c_char};
use std::path::{Path, PathBuf};

use super::cameras::pf_camera_set;
use super::handles::{borrow_handle, borrow_handle_mut, free_handle, into_handle};
use super::points::{pf_points, read_points};
use super::status::pf_status;
use super::{FfiError, boundary, non_null};
use crate::camera::Camera;
use crate::colorize::normals_of_geometry;
use crate::correction::{CorrectionMode, CorrectionParams};
use crate::fusion::{ColorField, project_colors_from};
use crate::projection::{Photo, PhotoImage, ProjectionParams};

/// Pixel layout of a `pf_image_view`: 8 bits per channel unless named otherwise.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum pf_pixel_format {
    /// B, G, R bytes (OpenCV's CV_8UC3).
    Bgr8 = 1,
    /// R, G, B bytes.
    Rgb8 = 2,
    /// R, G, B native-endian uint16 values (0..65535).
    Rgb16 = 3,
    /// B, G, R, A bytes (CV_8UC4); alpha becomes the photo's mask (white = object).
    Bgra8 = 4,
    /// R, G, B, A bytes; alpha becomes the photo's mask.
    Rgba8 = 5,
}

/// A borrowed image: row `y` starts at `data + y * row_stride_bytes`, pixel `x` of it at
/// `x * bytes-per-pixel` from there. `pixel_format` is a `pf_pixel_format` value. The stride
/// must hold a row (`width` pixels); rows may be padded. A `cv::Mat` passes as
/// `{mat.data, mat.cols, mat.rows, mat.step[0], PF_PIXEL_FORMAT_BGR8}`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct pf_image_view {
    pub data: *const u8,
    pub width: u32,
    pub height: u32,
    pub row_stride_bytes: usize,
    pub pixel_format: u32,
}

/// The projection's switches and parameters (`pf_projection_params_default()` gives the
/// library's defaults). Ramp widths are fractions of the image diagonal; the depth tolerance
/// a fraction of the model's bounding-box diagonal.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct pf_projection_params {
    /// Visibility: |z - z_buffer| < depth_tolerance * bbox diagonal (> 0).
    pub depth_tolerance: f64,
    /// Angle factor clamp(n . v, 0, 1)^angle_exponent.
    pub use_angle: bool,
    pub angle_exponent: f64,
    /// Use |n . v| (unoriented normals).
    pub angle_two_sided: bool,
    /// Depth-discontinuity factor: a jump where |dz| / min(z) > depth_edge_ratio, ramp width
    /// depth_edge_ramp.
    pub use_depth_edges: bool,
    pub depth_edge_ratio: f64,
    pub depth_edge_ramp: f64,
    /// Image-border factor, ramp width border_ramp.
    pub use_border: bool,
    pub border_ramp: f64,
    /// Mask factor (photos with a mask only), ramp width mask_ramp.
    pub use_mask: bool,
    pub mask_ramp: f64,
    /// Clouds (no faces): splat radius = splat_radius_factor * median distance to the
    /// splat_neighbors nearest points.
    pub splat_neighbors: usize,
    pub splat_radius_factor: f64,
    /// Blend only the best K photos of each point; 0 blends all.
    pub best_k: usize,
    /// Contributions with weight <= min_weight are dropped.
    pub min_weight: f64,
    /// Rounds of per-photo exposure compensation (0 = off).
    pub exposure_iterations: usize,
    /// Local error correction after blending: a `pf_correction_mode` value (the default is
    /// PF_CORRECTION_MODE_OFF; `photofuse colorize` uses PF_CORRECTION_MODE_CONSENSUS).
    pub correction_mode: u32,
    /// Block side in pixels, odd; 0 follows the photos' resolution (1 % of the diagonal, 7 to 15).
    pub correction_block_px: usize,
    /// Largest displacement searched, pixels; 0 follows the resolution (max(12, 2 % of the diagonal); a photo whose searches saturate widens its own once).
    pub correction_search_px: f64,
    /// Photos per point for matching and the corrected blend; 0: 3 (paper) or 6 (consensus).
    pub correction_max_photos: usize,
    /// Blocks whose luma standard deviation (0..1) is below this are not matched.
    pub correction_flat_std: f64,
    /// Consensus: points sampled for matching, at most (>= 1).
    pub correction_max_anchors: usize,
    /// Consensus: fit the photos' mask outlines to the scan's projected outline.
    pub correction_silhouettes: bool,
}

/// Local error correction modes for `pf_projection_params.correction_mode`.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum pf_correction_mode {
    /// Blending only.
    Off = 0,
    /// The paper's per-point block matching in the best three photos.
    Paper = 1,
    /// Joint per-photo displacement fields from block matches and silhouettes.
    Consensus = 2,
}

/// The one list of the fields `pf_projection_params` and `ProjectionParams` share: those of the
/// same name and type, and the correction's flat `correction_<name>` ones with the
/// `CorrectionParams` field each is (`correction_mode` and `correction_flat_std`, whose types
/// differ, are converted beside it). `$make` gets both lists.
macro_rules! shared_projection_fields {
    ($make:ident ! ($($args:tt)*)) => {
        $make!(
            $($args)*;
            depth_tolerance, use_angle, angle_exponent, angle_two_sided, use_depth_edges, depth_edge_ratio,
            depth_edge_ramp, use_border, border_ramp, use_mask, mask_ramp, splat_neighbors, splat_radius_factor,
            best_k, min_weight, exposure_iterations;
            correction_block_px: block_px, correction_search_px: search_px, correction_max_photos: max_photos,
            correction_max_anchors: max_anchors, correction_silhouettes: silhouettes
        )
    };
}

/// `pf_projection_params` from `$p`, a `&ProjectionParams`.
macro_rules! to_c_params {
    ($p:ident, $mode:expr, $flat_std:expr; $($plain:ident),*; $($c:ident: $r:ident),*) => {
        pf_projection_params {
            $($plain: $p.$plain,)*
            $($c: $p.correction.$r,)*
            correction_mode: $mode,
            correction_flat_std: $flat_std,
        }
    };
}

/// `ProjectionParams` from `$p`, a `&pf_projection_params`.
macro_rules! from_c_params {
    ($p:ident, $mode:expr, $flat_std:expr; $($plain:ident),*; $($c:ident: $r:ident),*) => {
        ProjectionParams {
            $($plain: $p.$plain,)*
            correction: CorrectionParams {
                $($r: $p.$c,)*
                mode: $mode,
                flat_std: $flat_std,
                ..CorrectionParams::default()
            },
        }
    };
}

impl From<&ProjectionParams> for pf_projection_params {
    fn from(p: &ProjectionParams) -> Self {
        let mode = match p.correction.mode {
            CorrectionMode::Off => pf_correction_mode::Off,
            CorrectionMode::Paper => pf_correction_mode::Paper,
            CorrectionMode::Consensus => pf_correction_mode::Consensus,
        } as u32;
        shared_projection_fields!(to_c_params!(p, mode, p.correction.flat_std as f64))
    }
}

impl TryFrom<&pf_projection_params> for ProjectionParams {
    type Error = FfiError;

    fn try_from(p: &pf_projection_params) -> Result<Self, FfiError> {
        let mode = match p.correction_mode {
            0 => CorrectionMode::Off,
            1 => CorrectionMode::Paper,
            2 => CorrectionMode::Consensus,
            other => return Err(FfiError::InvalidEnum { name: "params.correction_mode", value: other }),
        };
        Ok(shared_projection_fields!(from_c_params!(p, mode, p.correction_flat_std as f32)))
    }
}

/// The library's default projection parameters.
#[unsafe(no_mangle)]
pub extern "C" fn pf_projection_params_default() -> pf_projection_params {
    pf_projection_params::from(&ProjectionParams::default())
}

/// An opaque, ordered set of photos (camera + image) for `pf_project_colors`. Made by
/// `pf_photo_set_new`, freed by `pf_photo_set_free`.
pub struct pf_photo_set {
    photos: Vec<PhotoEntry>,
    /// Per photo, the SfM support of its camera in the camera set it came from (`None`: that
    /// set had no SfM points), for the correction's wrong-pose check, as `photofuse colorize`
    /// gives it.
    support: Vec<Option<usize>>,
}

impl pf_photo_set {
    /// Appends a photo with the SfM support of camera `camera_index` of `cameras`.
    fn push(&mut self, photo: PhotoEntry, cameras: &pf_camera_set, camera_index: usize) {
        self.photos.push(photo);
        self.support.push(cameras.sfm_support(camera_index));
    }
}

/// One photo of a set: pixels the caller gave (copied in), or a file decoded only while a
/// projection needs it (as `photofuse colorize` does: peak memory holds the photos in flight,
/// not the set).
enum PhotoEntry {
    Decoded(Photo),
    File { camera: Camera, path: PathBuf, mask: Option<MaskSource> },
}

/// A mask given for a photo file, applied when the photo is decoded.
enum MaskSource {
    File(PathBuf),
    Bytes(Vec<u8>),
}

impl PhotoEntry {
    fn camera(&self) -> &Camera {
        match self {
            PhotoEntry::Decoded(p) => &p.camera,
            PhotoEntry::File { camera, .. } => camera,
        }
    }

    /// The photo with its mask, decoding a file (checked as `Photo::load` checks it).
    fn photo(&self) -> crate::error::Result<Cow<'_, Photo>> {
        match self {
            PhotoEntry::Decoded(p) => Ok(Cow::Borrowed(p)),
            PhotoEntry::File { camera, path, mask } => {
                let mut photo = Photo::load(camera.clone(), path)?;
                match mask {
                    Some(MaskSource::File(m)) => photo.load_mask(m)?,
                    Some(MaskSource::Bytes(b)) => photo.image.mask = Some(b.clone()),
                    None => {}
                }
                Ok(Cow::Owned(photo))
            }
        }
    }
}

/// Makes an empty photo set. On success `*out` is a new handle, to be freed with
/// `pf_photo_set_free`; on failure `*out` is NULL (when `out` is not NULL).
///
/// # Safety
/// `out` is NULL or valid for writing a pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_photo_set_new(out: *mut *mut pf_photo_set) -> pf_status {
    if !out.is_null() {
        // SAFETY: the caller's contract; NULL until a handle exists.
        unsafe { out.write(std::ptr::null_mut()) };
    }
    boundary(|| {
        if out.is_null() {
            return Err(FfiError::Null("out"));
        }
        let handle = into_handle(pf_photo_set { photos: Vec::new(), support: Vec::new() });
        // SAFETY: checked non-NULL above.
        unsafe { out.write(handle) };
        Ok(())
    })
}

/// Frees a photo set. NULL is a no-op.
///
/// # Safety
/// `set` is NULL or a handle from `pf_photo_set_new` not freed before (freeing twice, or
/// using the handle after this call, is undefined behaviour: it is not detected).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_photo_set_free(set: *mut pf_photo_set) {
    // SAFETY: the caller's contract.
    unsafe { free_handle(set) }
}

/// The number of photos; 0 for NULL.
///
/// # Safety
/// `set` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_photo_set_len(set: *const pf_photo_set) -> usize {
    // SAFETY: the caller's contract.
    std::panic::catch_unwind(|| unsafe { set.as_ref() }.map_or(0, |s| s.photos.len())).unwrap_or(0)
}

/// Camera `index` of `cameras`, copied.
fn camera_of(cameras: &pf_camera_set, index: usize) -> Result<Camera, FfiError> {
    let all = &cameras.camera_set().cameras;
    all.get(index).cloned().ok_or_else(|| {
        FfiError::Invalid(format!("`camera_index` {index} is out of range: the camera set has {} cameras", all.len()))
    })
}

/// Appends a photo: camera `camera_index` of `cameras` (copied) and the image file at
/// `image_path` (NUL-terminated UTF-8; PNG, JPEG or TIFF, 8 or 16 bit; an alpha channel
/// becomes the mask). The image's size must equal the camera's. Only the header is read now;
/// the pixels are decoded by `pf_project_colors` when it reaches the photo and dropped after, so
/// the file must stay in place until then (an error there names it). Errors: PF_STATUS_IO
/// (missing or unreadable file), PF_STATUS_PARSE (an undecodable header, a size over the decode
/// limit, or a size other than the camera's: the message names the file and both sizes),
/// PF_STATUS_INVALID_ARGUMENT (bad index). On failure the set is unchanged. The photo also
/// takes the camera's SfM support (its observations of the set's triangulated points) where
/// the camera set has SfM points, for the correction's wrong-pose check (see
/// `pf_project_colors`).
///
/// # Safety
/// `set` is NULL or a live handle no other call is using; `cameras` is NULL or a live handle;
/// `image_path` is NULL or a NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_photo_set_add_file(
    set: *mut pf_photo_set,
    cameras: *const pf_camera_set,
    camera_index: usize,
    image_path: *const c_char,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let set = unsafe { borrow_handle_mut(set, "set")? };
        let cameras_ref = unsafe { borrow_handle(cameras, "cameras")? };
        let path = unsafe { non_null(image_path, "image_path").map(|p| CStr::from_ptr(p)) }?;
        let path = path.to_str().map_err(|e| {
            FfiError::Invalid(format!("`image_path` is not valid UTF-8 (invalid byte at offset {})", e.valid_up_to()))
        })?;
        if path.is_empty() {
            return Err(FfiError::Invalid("`image_path` is empty".into()));
        }
        // SAFETY: a live handle (borrowed above).
        let camera = camera_of(cameras_ref, camera_index)?;
        // Checked now from the header (missing, undecodable header, too large, another size
        // than the camera's); decoded when a projection needs it.
        let path = Path::new(path);
        let (w, h) = crate::io::image_decode::header_size(path)?;
        if (w, h) != (camera.width, camera.height) {
            return Err(crate::error::Error::parse(
                path,
                format!("image is {w}x{h} but camera `{}` is {}x{}", camera.name, camera.width, camera.height),
            )
            .into());
        }
        set.push(PhotoEntry::File { camera, path: path.to_path_buf(), mask: None }, cameras_ref, camera_index);
        Ok(())
    })
}

/// Copies a view into an image (8 or 16 bits as given, R, G, B order; alpha → mask).
///
/// # Safety
/// `view.data` is valid for reads of `height` rows of `row_stride_bytes` (the last row: at
/// least `width` pixels).
unsafe fn read_image(view: &pf_image_view) -> Result<PhotoImage, FfiError> {
    let format = match view.pixel_format {
        1 => pf_pixel_format::Bgr8,
        2 => pf_pixel_format::Rgb8,
        3 => pf_pixel_format::Rgb16,
        4 => pf_pixel_format::Bgra8,
        5 => pf_pixel_format::Rgba8,
        v => return Err(FfiError::InvalidEnum { name: "pixel_format", value: v }),
    };
    let (bpp, order, alpha): (usize, [usize; 3], bool) = match format {
        pf_pixel_format::Bgr8 => (3, [2, 1, 0], false),
        pf_pixel_format::Rgb8 => (3, [0, 1, 2], false),
        pf_pixel_format::Rgb16 => (6, [0, 1, 2], false),
        pf_pixel_format::Bgra8 => (4, [2, 1, 0], true),
        pf_pixel_format::Rgba8 => (4, [0, 1, 2], true),
    };
    let (w, h) = (view.width as usize, view.height as usize);
    if w == 0 || h == 0 {
        return Err(FfiError::Invalid(format!("`image`: size {}x{} is empty", view.width, view.height)));
    }
    if view.data.is_null() {
        return Err(FfiError::Null("image->data"));
    }
    let row_bytes =
        w.checked_mul(bpp).ok_or_else(|| FfiError::Invalid(format!("`image`: width {w} overflows the row size")))?;
    if view.row_stride_bytes < row_bytes {
        return Err(FfiError::Invalid(format!(
            "`image`: row_stride_bytes {} is smaller than a row ({w} pixels of {bpp} bytes = {row_bytes})",
            view.row_stride_bytes
        )));
    }
    if view.row_stride_bytes.checked_mul(h).is_none_or(|n| n > isize::MAX as usize) {
        return Err(FfiError::Invalid(format!("`image`: {h} rows of stride {} overflow", view.row_stride_bytes)));
    }
    let mut mask = if alpha { Vec::with_capacity(w * h) } else { Vec::new() };
    let rows = (0..h).map(|y| {
        // SAFETY: row y lies within the caller's buffer by the contract and the checks above.
        unsafe { std::slice::from_raw_parts(view.data.add(y * view.row_stride_bytes), row_bytes) }
    });
    let mut out = if format == pf_pixel_format::Rgb16 {
        let mut rgb = Vec::with_capacity(3 * w * h);
        for row in rows {
            rgb.extend(row.chunks_exact(2).map(|b| u16::from_ne_bytes([b[0], b[1]])));
        }
        PhotoImage::from_rgb16(view.width, view.height, rgb)?
    } else {
        let mut rgb = Vec::with_capacity(3 * w * h);
        for row in rows {
            for px in row.chunks_exact(bpp) {
                rgb.extend_from_slice(&[px[order[0]], px[order[1]], px[order[2]]]);
                if alpha {
                    mask.push(px[3]);
                }
            }
        }
        PhotoImage::from_rgb8(view.width, view.height, rgb)?
    };
    if alpha {
        out.mask = Some(mask);
    }
    Ok(out)
}

/// Appends a photo: camera `camera_index` of `cameras` (copied) and the pixels of `image`
/// (copied, honouring its row stride; values scaled to 0..1 with no gamma change; alpha
/// becomes the mask). The image's size must equal the camera's, else
/// PF_STATUS_INVALID_ARGUMENT naming both sizes; an unknown `pixel_format` is
/// PF_STATUS_INVALID_ENUM; a stride shorter than a row PF_STATUS_INVALID_ARGUMENT. On failure
/// the set is unchanged. As with `pf_photo_set_add_file`, the photo takes the camera's SfM
/// support where the camera set has SfM points.
///
/// # Safety
/// `set` is NULL or a live handle no other call is using; `cameras` is NULL or a live handle;
/// `image` is NULL or valid for reads, its data as `pf_image_view` states.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_photo_set_add_image(
    set: *mut pf_photo_set,
    cameras: *const pf_camera_set,
    camera_index: usize,
    image: *const pf_image_view,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let set = unsafe { borrow_handle_mut(set, "set")? };
        let cameras_ref = unsafe { borrow_handle(cameras, "cameras")? };
        let view = unsafe { non_null(image, "image")? };
        // SAFETY: a live handle (borrowed above).
        let camera = camera_of(cameras_ref, camera_index)?;
        if view.pixel_format == 0 || view.pixel_format > 5 {
            return Err(FfiError::InvalidEnum { name: "pixel_format", value: view.pixel_format });
        }
        if view.width != camera.width || view.height != camera.height {
            return Err(FfiError::Invalid(format!(
                "`image` is {}x{} but camera {camera_index} (`{}`) is {}x{}",
                view.width, view.height, camera.name, camera.width, camera.height
            )));
        }
        // SAFETY: the caller's contract for the pixel data.
        let image = unsafe { read_image(view)? };
        let photo = Photo::new(camera, image)?;
        set.push(PhotoEntry::Decoded(photo), cameras_ref, camera_index);
        Ok(())
    })
}

/// Photo `photo_index` of the set, for the mask setters.
fn photo_mut(set: &mut pf_photo_set, photo_index: usize) -> Result<&mut PhotoEntry, FfiError> {
    let n = set.photos.len();
    set.photos.get_mut(photo_index).ok_or_else(|| {
        FfiError::Invalid(format!("`photo_index` {photo_index} is out of range: the photo set has {n} photos"))
    })
}

/// Gives photo `photo_index` (in the order added) the mask in the image file at `mask_path`
/// (NUL-terminated UTF-8; white = object, a pixel counting as object at >= 50 % of full
/// scale; grey, RGB or an alpha channel, 8 or 16 bit), replacing any mask it had, as
/// `photofuse colorize --masks` does. The mask's size must equal the photo's, else
/// PF_STATUS_PARSE naming both sizes; PF_STATUS_IO for a missing or unreadable file;
/// PF_STATUS_INVALID_ARGUMENT for a bad index. For a photo added from a file the mask's header is
/// checked now and its pixels read when the photo is decoded. On failure the set is unchanged.
///
/// # Safety
/// `set` is NULL or a live handle no other call is using; `mask_path` is NULL or a
/// NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_photo_set_set_mask_file(
    set: *mut pf_photo_set,
    photo_index: usize,
    mask_path: *const c_char,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let set = unsafe { borrow_handle_mut(set, "set")? };
        let path = unsafe { non_null(mask_path, "mask_path").map(|p| CStr::from_ptr(p)) }?;
        let path = path.to_str().map_err(|e| {
            FfiError::Invalid(format!("`mask_path` is not valid UTF-8 (invalid byte at offset {})", e.valid_up_to()))
        })?;
        if path.is_empty() {
            return Err(FfiError::Invalid("`mask_path` is empty".into()));
        }
        match photo_mut(set, photo_index)? {
            PhotoEntry::Decoded(photo) => photo.load_mask(Path::new(path))?,
            PhotoEntry::File { camera, mask, .. } => {
                // Checked now from the header, read when the photo is decoded.
                let path = Path::new(path);
                let (w, h) = crate::io::image_decode::header_size(path)?;
                if (w, h) != (camera.width, camera.height) {
                    return Err(crate::error::Error::parse(
                        path,
                        format!("mask is {w}x{h} but photo `{}` is {}x{}", camera.name, camera.width, camera.height),
                    )
                    .into());
                }
                *mask = Some(MaskSource::File(path.to_path_buf()));
            }
        }
        Ok(())
    })
}

/// Gives photo `photo_index` (in the order added) a mask of one byte per pixel (white = object:
/// a pixel counts as object at >= 128), row `y` at `data + y * row_stride_bytes`, copied,
/// replacing any mask it had. `width` x `height` must equal the photo's size, else
/// PF_STATUS_INVALID_ARGUMENT naming both sizes, as for a stride shorter than `width` or a bad
/// index. On failure the set is unchanged.
///
/// # Safety
/// `set` is NULL or a live handle no other call is using; `data` is NULL or valid for reads of
/// `height` rows of `row_stride_bytes` (the last row: at least `width` bytes).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_photo_set_set_mask(
    set: *mut pf_photo_set,
    photo_index: usize,
    data: *const u8,
    width: u32,
    height: u32,
    row_stride_bytes: usize,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract.
        let set = unsafe { borrow_handle_mut(set, "set")? };
        let photo = photo_mut(set, photo_index)?;
        let camera = photo.camera();
        if width != camera.width || height != camera.height {
            return Err(FfiError::Invalid(format!(
                "the mask is {width}x{height} but photo {photo_index} (`{}`) is {}x{}",
                camera.name, camera.width, camera.height
            )));
        }
        if data.is_null() {
            return Err(FfiError::Null("data"));
        }
        let (w, h) = (width as usize, height as usize);
        if row_stride_bytes < w {
            return Err(FfiError::Invalid(format!(
                "`row_stride_bytes` {row_stride_bytes} is smaller than a row of {w} mask bytes"
            )));
        }
        if row_stride_bytes.checked_mul(h).is_none_or(|n| n > isize::MAX as usize) {
            return Err(FfiError::Invalid(format!("{h} mask rows of stride {row_stride_bytes} overflow")));
        }
        let mut mask = Vec::with_capacity(w * h);
        for y in 0..h {
            // SAFETY: row y lies within the caller's buffer by the contract and the checks above.
            mask.extend_from_slice(unsafe { std::slice::from_raw_parts(data.add(y * row_stride_bytes), w) });
        }
        match photo {
            PhotoEntry::Decoded(p) => p.image.mask = Some(mask),
            PhotoEntry::File { mask: m, .. } => *m = Some(MaskSource::Bytes(mask)),
        }
        Ok(())
    })
}

/// Colours `points` (world coordinates; a mesh's vertices with `faces_or_null`, a cloud
/// without) from the photos of `photos`, with per-photo depth-buffer visibility and weighted
/// blending. `normals_or_null`: one normal per point (3 scalars each; count must equal
/// `points->count`), or NULL: estimated (area-weighted mesh normals when faces are given, else
/// from the 16 nearest neighbours, as `photofuse colorize` estimates them: a cloud of fewer
/// points needs normals or use_angle = false, else PF_STATUS_TOO_FEW_POINTS; one where most
/// points have no usable neighbourhood is PF_STATUS_INVALID_ARGUMENT). `faces_or_null`: `face_count` triangles of three vertex
/// indices (3 * face_count uint32_t), NULL only when face_count is 0; an index out of range is
/// PF_STATUS_INVALID_ARGUMENT naming the face. `params_or_null`: NULL for the defaults.
///
/// Outputs (caller buffers, point i at 3i..3i+2): `out_rgb` the colour in 0..1 (black where
/// no photo sees the point), `capacity_floats` floats; 3 * points->count are needed: with
/// less, nothing is computed, `*written` is set to the number needed and the status is
/// PF_STATUS_BUFFER_TOO_SMALL (pass 0 and NULL to ask). `out_weight_sum` (NULL to skip):
/// points->count floats, the sum of the blending weights; `out_n_photos` (NULL to skip):
/// points->count values, how many photos contributed (0: unseen); `out_displacement_px` (NULL
/// to skip): points->count floats, the mean displacement the local correction applied, in
/// pixels (0 without correction). `params->correction_mode` other than 0, 1, 2 is
/// PF_STATUS_INVALID_ENUM. When every photo came from a camera set with SfM points, the
/// correction's wrong-pose check weighs each photo's SfM support against the median of the
/// set's photos, as `photofuse colorize` does with such a camera file; when any photo's set
/// had none, no photo's support is used (colour alone, as for a camera file without points).
/// On success `*written` = 3 * points->count. The result does not depend on the number of
/// threads.
///
/// # Safety
/// Every pointer is NULL or valid as described: the point data as `pf_points` states, faces
/// for 3 * face_count reads, `out_rgb` for `capacity_floats` writes, the nullable outputs for
/// points->count writes, `written` for one write; `photos` a live handle.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn pf_project_colors(
    points: *const pf_points,
    normals_or_null: *const pf_points,
    faces_or_null: *const u32,
    face_count: usize,
    photos: *const pf_photo_set,
    params_or_null: *const pf_projection_params,
    out_rgb: *mut f32,
    capacity_floats: usize,
    out_weight_sum: *mut f32,
    out_n_photos: *mut u16,
    out_displacement_px: *mut f32,
    written: *mut usize,
) -> pf_status {
    // SAFETY: the caller's contract, passed on unchanged; no progress.
    unsafe {
        pf_project_colors_with_progress(
            points,
            normals_or_null,
            faces_or_null,
            face_count,
            photos,
            params_or_null,
            out_rgb,
            capacity_floats,
            out_weight_sum,
            out_n_photos,
            out_displacement_px,
            written,
            None,
            std::ptr::null_mut(),
        )
    }
}

/// Progress of a long call: `stage` (NUL-terminated UTF-8, valid during the call only), `done`
/// of `total` steps, and the `user_data` given with it. Returns 0 to go on; any other value
/// cancels the call, which then returns PF_STATUS_CANCELLED at its next step (nothing is
/// written to its outputs). Called from the library's worker threads, one call at a time
/// (never two at once), in increasing order of `done` within a stage; it must return normally
/// (no exception or longjmp through the library).
pub type pf_progress_fn = Option<
    unsafe extern "C" fn(user_data: *mut std::ffi::c_void, stage: *const c_char, done: usize, total: usize) -> i32,
>;

/// A progress callback and its user data, callable from any thread, one call at a time.
struct ProgressSink {
    callback: pf_progress_fn,
    user_data: *mut std::ffi::c_void,
    /// Calls made; `None` once the callback cancelled.
    calls: std::sync::Mutex<Option<usize>>,
}

// SAFETY: the callback's contract (pf_progress_fn) lets it run on any thread; calls are
// serialised by the mutex, and `user_data` is only handed back to it.
unsafe impl Sync for ProgressSink {}

impl ProgressSink {
    /// One more photo reached: stage "photos" for the first pass over the `n` photos, "photos
    /// (second pass)" for the pass without photos of a wrong pose.
    /// `Error::Cancelled` once the callback asked to stop.
    fn photo(&self, n: usize) -> crate::error::Result<()> {
        let Some(cb) = self.callback else { return Ok(()) };
        let mut calls = self.calls.lock().unwrap_or_else(|e| e.into_inner());
        let Some(made) = *calls else { return Err(crate::error::Error::Cancelled) };
        let (pass, done) = (made / n.max(1), made % n.max(1) + 1);
        let stage: &std::ffi::CStr = if pass == 0 { c"photos" } else { c"photos (second pass)" };
        // SAFETY: the callback's contract; `stage` outlives the call.
        let answer = unsafe { cb(self.user_data, stage.as_ptr(), done, n) };
        *calls = (answer == 0).then_some(made + 1);
        if answer == 0 { Ok(()) } else { Err(crate::error::Error::Cancelled) }
    }
}

/// [`pf_project_colors`] that reports progress: `progress_or_null(user_data, "photos", k, n)`
/// as the k-th of the n photos is reached (decoded, for photo files), and with the stage
/// "photos (second pass)" when the correction leaves out a photo of a wrong pose and the
/// projection runs again; a non-zero answer cancels the call (PF_STATUS_CANCELLED, outputs
/// untouched). NULL: no progress (exactly `pf_project_colors`).
///
/// # Safety
/// As for `pf_project_colors`; `progress_or_null` is NULL or a function as `pf_progress_fn`
/// states, and `user_data` is whatever it expects.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn pf_project_colors_with_progress(
    points: *const pf_points,
    normals_or_null: *const pf_points,
    faces_or_null: *const u32,
    face_count: usize,
    photos: *const pf_photo_set,
    params_or_null: *const pf_projection_params,
    out_rgb: *mut f32,
    capacity_floats: usize,
    out_weight_sum: *mut f32,
    out_n_photos: *mut u16,
    out_displacement_px: *mut f32,
    written: *mut usize,
    progress_or_null: pf_progress_fn,
    user_data: *mut std::ffi::c_void,
) -> pf_status {
    let sink = ProgressSink { callback: progress_or_null, user_data, calls: std::sync::Mutex::new(Some(0)) };
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let view = unsafe { non_null(points, "points")? };
        let photos = unsafe { borrow_handle(photos, "photos")? };
        if written.is_null() {
            return Err(FfiError::Null("written"));
        }
        let mut params = match unsafe { params_or_null.as_ref() } {
            Some(p) => ProjectionParams::try_from(p)?,
            None => ProjectionParams::default(),
        };
        let n = view.count;
        let outputs =
            ColourOutputs { rgb: out_rgb, capacity_floats, out_weight_sum, out_n_photos, out_displacement_px };
        // SAFETY: `written` checked non-NULL above.
        let needed = unsafe { outputs.needed(n, "points", ["point", "points"], written)? };
        // SAFETY: the caller's contract for the point data.
        let world = unsafe { read_points(view, "points")? };
        crate::cloud::validate_finite(&world, "points")?;
        let faces: Option<Vec<[u32; 3]>> = if face_count == 0 {
            None
        } else {
            if faces_or_null.is_null() {
                return Err(FfiError::Null("faces_or_null"));
            }
            if !faces_or_null.is_aligned() {
                return Err(FfiError::Invalid("`faces_or_null` is not aligned for uint32_t".into()));
            }
            let len = face_count
                .checked_mul(3)
                .filter(|&l| l <= isize::MAX as usize / 4)
                .ok_or_else(|| FfiError::Invalid(format!("`face_count` {face_count} overflows")))?;
            // SAFETY: the caller's contract: 3 * face_count readable indices.
            let flat = unsafe { std::slice::from_raw_parts(faces_or_null, len) };
            let faces: Vec<[u32; 3]> = flat.chunks_exact(3).map(|f| [f[0], f[1], f[2]]).collect();
            for (i, f) in faces.iter().enumerate() {
                if f.iter().any(|&v| v as usize >= n) {
                    return Err(FfiError::Invalid(format!(
                        "`faces_or_null`: face {i} ({}, {}, {}) indexes past the {n} points",
                        f[0], f[1], f[2]
                    )));
                }
            }
            Some(faces)
        };
        let normals: Vec<[f32; 3]> = match unsafe { normals_or_null.as_ref() } {
            Some(nv) => {
                if nv.count != n {
                    return Err(FfiError::Invalid(format!("`normals_or_null`: {} normals for {n} points", nv.count)));
                }
                // SAFETY: the caller's contract for the normal data.
                let v = unsafe { read_points(nv, "normals_or_null")? };
                crate::cloud::validate_finite(&v, "normals_or_null")?;
                v.iter().map(|p| [p[0] as f32, p[1] as f32, p[2] as f32]).collect()
            }
            None => {
                // The library's choice for points without normals: the mesh's, else estimated
                // (checked for degenerate neighbourhoods), with the angle factor two-sided then.
                let (normals, with_normals) =
                    normals_of_geometry(&world, faces.as_deref().unwrap_or(&[]), &params, "points")?;
                params = with_normals;
                normals
            }
        };
        // The wrong-pose check hears each photo's SfM support, as `photofuse colorize` tells it.
        params.correction = params.correction.with_photo_support(&photos.support);
        // Photo files are decoded as the projection reaches them and dropped after.
        let field = project_colors_from(
            &world,
            &normals,
            faces.as_deref(),
            photos.photos.len(),
            &|i| {
                let p = photos.photos[i].photo()?;
                p.validate()?;
                sink.photo(photos.photos.len())?;
                Ok(p)
            },
            &params,
        )?;
        if needed > 0 {
            outputs.check()?;
            // SAFETY: checked, and valid for the counts by the caller's contract.
            unsafe { outputs.deliver(&field) };
        }
        // SAFETY: checked non-NULL above.
        unsafe { written.write(needed) };
        Ok(())
    })
}

/// The per-point colour outputs of [`pf_project_colors`] and its twins, caller buffers: point i
/// at 3i..3i+2 of `rgb` (`capacity_floats` floats), one value per point in each nullable one.
pub(super) struct ColourOutputs {
    pub rgb: *mut f32,
    pub capacity_floats: usize,
    pub out_weight_sum: *mut f32,
    pub out_n_photos: *mut u16,
    pub out_displacement_px: *mut f32,
}

impl ColourOutputs {
    /// The floats `n` points need (`arg` holds them, `names` says what they are, one and many);
    /// a capacity below it is PF_STATUS_BUFFER_TOO_SMALL with `*written` = the floats needed.
    ///
    /// # Safety
    /// `written` is not NULL and valid for a write.
    pub(super) unsafe fn needed(
        &self,
        n: usize,
        arg: &str,
        names: [&str; 2],
        written: *mut usize,
    ) -> Result<usize, FfiError> {
        let needed = n
            .checked_mul(3)
            .ok_or_else(|| FfiError::Invalid(format!("`{arg}`: {n} {} overflow the colour count", names[1])))?;
        if self.capacity_floats < needed {
            // SAFETY: the caller's contract; the needed size is the one write on this failure.
            unsafe { written.write(needed) };
            return Err(FfiError::BufferTooSmall(format!(
                "`out_rgb`: capacity {} floats, {needed} needed (3 per {}, {n} {})",
                self.capacity_floats, names[0], names[1]
            )));
        }
        Ok(needed)
    }

    /// `rgb` is not NULL and every buffer is aligned for its type.
    pub(super) fn check(&self) -> Result<(), FfiError> {
        if self.rgb.is_null() {
            return Err(FfiError::Null("out_rgb"));
        }
        // NULL is aligned: the nullable outputs pass when left out.
        let aligned = self.rgb.is_aligned()
            && self.out_weight_sum.is_aligned()
            && self.out_n_photos.is_aligned()
            && self.out_displacement_px.is_aligned();
        if !aligned {
            return Err(FfiError::Invalid("an output buffer is not aligned for its type".into()));
        }
        Ok(())
    }

    /// Writes `field`'s colours, weights, photo counts and displacements (zeros without the
    /// local correction) into the buffers given.
    ///
    /// # Safety
    /// [`ColourOutputs::check`] passed, the capacity holds the field's points (checked by
    /// [`ColourOutputs::needed`]), and each nullable output is valid for one write per point.
    pub(super) unsafe fn deliver(&self, field: &ColorField) {
        let n = field.colors.len();
        // SAFETY: non-NULL and aligned (checked), valid for 3n floats and each nullable output
        // for n values by the contract.
        unsafe {
            std::slice::from_raw_parts_mut(self.rgb, 3 * n).copy_from_slice(field.colors.as_flattened());
            if !self.out_weight_sum.is_null() {
                std::slice::from_raw_parts_mut(self.out_weight_sum, n).copy_from_slice(&field.weight_sum);
            }
            if !self.out_n_photos.is_null() {
                std::slice::from_raw_parts_mut(self.out_n_photos, n).copy_from_slice(&field.n_photos);
            }
            if !self.out_displacement_px.is_null() {
                let d = std::slice::from_raw_parts_mut(self.out_displacement_px, n);
                if field.displacement_px.len() == n {
                    d.copy_from_slice(&field.displacement_px);
                } else {
                    d.fill(0.0);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_params_round_trip_through_the_c_struct_field_by_field() {
        let p = ProjectionParams {
            depth_tolerance: 0.007,
            use_angle: false,
            angle_exponent: 2.5,
            angle_two_sided: true,
            use_depth_edges: false,
            depth_edge_ratio: 0.03,
            depth_edge_ramp: 0.04,
            use_border: false,
            border_ramp: 0.05,
            use_mask: false,
            mask_ramp: 0.06,
            splat_neighbors: 11,
            splat_radius_factor: 1.5,
            best_k: 4,
            min_weight: 0.125,
            exposure_iterations: 3,
            correction: CorrectionParams {
                mode: CorrectionMode::Paper,
                block_px: 9,
                search_px: 17.0,
                max_photos: 5,
                flat_std: 0.25,
                max_anchors: 1234,
                silhouettes: false,
                ..CorrectionParams::default()
            },
        };
        let c = pf_projection_params::from(&p);
        assert_eq!(c.correction_mode, pf_correction_mode::Paper as u32);
        assert_eq!(ProjectionParams::try_from(&c).unwrap(), p);
        let d = ProjectionParams::default();
        assert_eq!(ProjectionParams::try_from(&pf_projection_params::from(&d)).unwrap(), d);
        let bad = pf_projection_params { correction_mode: 7, ..c };
        assert!(matches!(ProjectionParams::try_from(&bad), Err(FfiError::InvalidEnum { value: 7, .. })));
    }
}
