//! `pf_colorize_texture_write`: the textured colouring through the C ABI. The scan (a `pf_mesh`
//! with faces) is coloured from the photo files of a `pf_camera_set` as `photofuse colorize
//! --texture DIR` colours it (`texture::colour::colorize_textured`), and the texture folder is
//! written by `texture::output::write_texture_dir`: the same bytes as the command's for the
//! same inputs and parameters.

use std::ffi::c_char;

use super::cameras::{path_arg, pf_camera_set};
use super::handles::borrow_handle;
use super::mesh::pf_mesh;
use super::projection::{ColourOutputs, pf_projection_params};
use super::status::pf_status;
use super::{FfiError, boundary};
use crate::colorize::ColorizeInputs;
use crate::io::gltf::GlbOptions;
use crate::io::photo_files::ImageSource;
use crate::projection::ProjectionParams;
use crate::texture::TextureParams;
use crate::texture::colour::{TexturedOptions, colorize_textured};
use crate::texture::output::write_texture_dir;

/// How `pf_colorize_texture_write` builds the texture (`pf_texture_params_default()` gives the
/// defaults `photofuse colorize --texture` uses). Sizes are in scan units.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct pf_texture_params {
    /// Scan units per texel; 0: the finest photo pixel footprint on the surface.
    pub texel_size: f64,
    /// At most this many texels inside charts (the texel size is raised to fit); 0: no limit.
    pub max_texels: u64,
    /// Largest atlas edge, a power of two from 64 to 32768.
    pub max_texture_size: u32,
    /// Half-angle in degrees (0, 80] of the normal cone a chart's faces keep round its axis.
    pub max_cone_deg: f64,
    /// Simplify the scan's mesh to about this many faces first; 0: the mesh as it is.
    pub simplify_faces: usize,
    /// Metres per scan unit, for the GLB (> 0; 1 for metres).
    pub metres_per_unit: f64,
    /// 16-bit colours (the coloured scan and the atlases) instead of 8-bit.
    pub depth16: bool,
}

/// The figures of a texture build (as the folder's texture.json records them).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct pf_texture_result {
    /// Scan units per texel.
    pub texel_size: f64,
    pub atlas_count: usize,
    /// Fraction of the atlases' texels inside charts.
    pub fill_ratio: f64,
    pub chart_count: usize,
    pub chart_texels: u64,
    /// Worst ratio of a chart's texel spacing on the surface to the texel size.
    pub worst_stretch: f64,
    /// Chart texels no photo saw (filled from their neighbours).
    pub unseen_texels: u64,
    /// Faces and vertices of the textured mesh.
    pub faces: usize,
    pub vertices: usize,
    /// Points of the scan some photo coloured, of `vertex_count`.
    pub coloured_points: usize,
    pub vertex_count: usize,
}

/// The defaults `photofuse colorize --texture` uses (scan units: metres).
#[unsafe(no_mangle)]
pub extern "C" fn pf_texture_params_default() -> pf_texture_params {
    let t = TextureParams::default();
    pf_texture_params {
        texel_size: 0.0,
        max_texels: 0,
        max_texture_size: t.max_texture_size,
        max_cone_deg: t.max_cone_deg,
        simplify_faces: 0,
        metres_per_unit: GlbOptions::default().metres_per_unit,
        depth16: false,
    }
}

impl TryFrom<&pf_texture_params> for (TexturedOptions, GlbOptions) {
    type Error = FfiError;

    fn try_from(p: &pf_texture_params) -> Result<Self, FfiError> {
        if !(p.texel_size.is_finite() && p.texel_size >= 0.0) {
            return Err(FfiError::Invalid(format!(
                "`texture.texel_size` {} is not 0 or a positive size",
                p.texel_size
            )));
        }
        if !(p.metres_per_unit.is_finite() && p.metres_per_unit > 0.0) {
            return Err(FfiError::Invalid(format!("`texture.metres_per_unit` {} is not positive", p.metres_per_unit)));
        }
        let texture = TextureParams {
            texel_size: (p.texel_size > 0.0).then_some(p.texel_size),
            max_texels: (p.max_texels > 0).then_some(p.max_texels),
            max_texture_size: p.max_texture_size,
            max_cone_deg: p.max_cone_deg,
            ..TextureParams::default()
        };
        texture.validate(0).map_err(|e| match e {
            crate::Error::InvalidParam { name, reason } => FfiError::Invalid(format!("`texture.{name}`: {reason}")),
            e => FfiError::Core(e),
        })?;
        let options = TexturedOptions {
            texture,
            simplify_faces: (p.simplify_faces > 0).then_some(p.simplify_faces),
            ..TexturedOptions::default()
        };
        Ok((options, GlbOptions { metres_per_unit: p.metres_per_unit, ..GlbOptions::default() }))
    }
}

/// An optional path argument: NULL for none, else NUL-terminated non-empty UTF-8.
///
/// # Safety
/// `path` is NULL or a NUL-terminated string valid for the call.
unsafe fn optional_path(path: *const c_char, name: &'static str) -> Result<Option<std::path::PathBuf>, FfiError> {
    if path.is_null() {
        return Ok(None);
    }
    // SAFETY: the caller's contract.
    unsafe { path_arg(path, name) }.map(|p| Some(p.to_path_buf()))
}

/// Colours `scan` (a mesh with faces; a cloud is PF_STATUS_INVALID_ARGUMENT) from the photos of
/// `cameras` as `photofuse colorize --texture out_dir` does, and writes the texture folder
/// `out_dir` (created if missing): `model.obj` + `model.mtl` + `model_<k>.png`, `model.glb` and
/// `texture.json`, each through a temporary file and a rename. The photo files are those the
/// camera file names, resolved against its folder, or found by name in `images_dir_or_null`;
/// masks (white = object) by the photo's file stem in `masks_dir_or_null` (NULL: none).
/// `params_or_null`: the projection (NULL: `pf_projection_params_default()`, whose correction is
/// off; `photofuse colorize` uses PF_CORRECTION_MODE_CONSENSUS); `texture_or_null`: NULL for
/// `pf_texture_params_default()`. `out_ply_or_null`: also writes the coloured scan there (as
/// `photofuse colorize --out` does). `out_result_or_null`: the build's figures, written on
/// success only. Errors name the argument or file: PF_STATUS_IO (a missing photo or mask, an
/// unwritable folder), PF_STATUS_INVALID_ARGUMENT (bad parameter values, a scan without
/// faces), PF_STATUS_INVALID_ENUM (`params->correction_mode`). The bytes written do not depend
/// on the number of threads.
///
/// # Safety
/// `scan` and `cameras` are NULL or live handles; each path is NULL or a NUL-terminated string;
/// the params are NULL or valid for a read; `out_result_or_null` NULL or valid for a write.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn pf_colorize_texture_write(
    scan: *const pf_mesh,
    cameras: *const pf_camera_set,
    images_dir_or_null: *const c_char,
    masks_dir_or_null: *const c_char,
    params_or_null: *const pf_projection_params,
    texture_or_null: *const pf_texture_params,
    out_dir: *const c_char,
    out_ply_or_null: *const c_char,
    out_result_or_null: *mut pf_texture_result,
) -> pf_status {
    boundary(|| {
        let args = TextureWriteArgs {
            scan,
            cameras,
            images_dir_or_null,
            masks_dir_or_null,
            params_or_null,
            texture_or_null,
            out_dir,
            out_ply_or_null,
            out_result_or_null,
        };
        // SAFETY: the caller's contract, passed on unchanged.
        unsafe { texture_write(&args, |_| Ok(()), |_| Ok(())) }
    })
}

/// [`pf_colorize_texture_write`] that also hands back the scan's vertex colours of the same
/// colouring (the one the texels are coloured with), as [`pf_project_colors`] gives them: one
/// engine call for the vertex colours and the texture. Outputs (caller buffers, vertex i at
/// 3i..3i+2): `out_rgb` the colour in 0..1 (black where no photo sees the vertex),
/// `capacity_floats` floats; 3 * the scan's vertex count are needed: with less, nothing is
/// computed or written, `*written` is set to the number needed and the status is
/// PF_STATUS_BUFFER_TOO_SMALL. `out_weight_sum`, `out_n_photos`, `out_displacement_px` (each
/// NULL to skip): one value per vertex, as for `pf_project_colors`. On success `*written` = 3 *
/// the vertex count; the outputs are written only on success.
///
/// # Safety
/// As for `pf_colorize_texture_write`; `out_rgb` is valid for `capacity_floats` writes, the
/// nullable outputs for one write per vertex, `written` for one write.
///
/// [`pf_project_colors`]: super::projection::pf_project_colors
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn pf_colorize_texture_write_colors(
    scan: *const pf_mesh,
    cameras: *const pf_camera_set,
    images_dir_or_null: *const c_char,
    masks_dir_or_null: *const c_char,
    params_or_null: *const pf_projection_params,
    texture_or_null: *const pf_texture_params,
    out_dir: *const c_char,
    out_result_or_null: *mut pf_texture_result,
    out_rgb: *mut f32,
    capacity_floats: usize,
    out_weight_sum: *mut f32,
    out_n_photos: *mut u16,
    out_displacement_px: *mut f32,
    written: *mut usize,
) -> pf_status {
    boundary(|| {
        let args = TextureWriteArgs {
            scan,
            cameras,
            images_dir_or_null,
            masks_dir_or_null,
            params_or_null,
            texture_or_null,
            out_dir,
            out_ply_or_null: std::ptr::null(),
            out_result_or_null,
        };
        if written.is_null() {
            return Err(FfiError::Null("written"));
        }
        let outputs =
            ColourOutputs { rgb: out_rgb, capacity_floats, out_weight_sum, out_n_photos, out_displacement_px };
        let check = |n: usize| -> Result<(), FfiError> {
            // SAFETY: `written` checked non-NULL above.
            unsafe { outputs.needed(n, "scan", ["vertex", "vertices"], written)? };
            outputs.check()
        };
        let deliver = |field: &crate::fusion::ColorField| -> Result<(), FfiError> {
            // SAFETY: checked before the colouring (`check` of the field's vertex count), and
            // valid for the counts by the contract.
            unsafe {
                outputs.deliver(field);
                written.write(3 * field.colors.len());
            }
            Ok(())
        };
        // SAFETY: the caller's contract, passed on unchanged.
        unsafe { texture_write(&args, check, deliver) }
    })
}

/// The arguments of [`pf_colorize_texture_write`], as given.
struct TextureWriteArgs {
    scan: *const pf_mesh,
    cameras: *const pf_camera_set,
    images_dir_or_null: *const c_char,
    masks_dir_or_null: *const c_char,
    params_or_null: *const pf_projection_params,
    texture_or_null: *const pf_texture_params,
    out_dir: *const c_char,
    out_ply_or_null: *const c_char,
    out_result_or_null: *mut pf_texture_result,
}

/// The work of [`pf_colorize_texture_write`]: `check(vertex count)` runs once the arguments are
/// read and before any colouring, `deliver(field)` after the folder is written and before the
/// result is.
///
/// # Safety
/// The pointers of `a` as `pf_colorize_texture_write` states.
unsafe fn texture_write(
    a: &TextureWriteArgs,
    check: impl FnOnce(usize) -> Result<(), FfiError>,
    deliver: impl FnOnce(&crate::fusion::ColorField) -> Result<(), FfiError>,
) -> Result<(), FfiError> {
    // SAFETY: the caller's contract for each pointer.
    let scan = unsafe { borrow_handle(a.scan, "scan")? };
    let cameras = unsafe { borrow_handle(a.cameras, "cameras")? };
    let out_dir = unsafe { path_arg(a.out_dir, "out_dir")? }.to_path_buf();
    let images = unsafe { optional_path(a.images_dir_or_null, "images_dir_or_null")? };
    let masks = unsafe { optional_path(a.masks_dir_or_null, "masks_dir_or_null")? };
    let out_ply = unsafe { optional_path(a.out_ply_or_null, "out_ply_or_null")? };
    let params = match unsafe { a.params_or_null.as_ref() } {
        Some(p) => ProjectionParams::try_from(p)?,
        None => ProjectionParams::default(),
    };
    let texture = match unsafe { a.texture_or_null.as_ref() } {
        Some(t) => *t,
        None => pf_texture_params_default(),
    };
    let (options, glb) = <(TexturedOptions, GlbOptions)>::try_from(&texture)?;
    let out_result_or_null = a.out_result_or_null;
    if !out_result_or_null.is_null() && !out_result_or_null.is_aligned() {
        return Err(FfiError::Invalid("`out_result_or_null` is not aligned".into()));
    }
    let data = scan.data();
    if data.faces.is_empty() {
        return Err(FfiError::Invalid(format!(
            "`scan` has {} points and no faces: a texture atlas needs a triangle mesh",
            data.cloud.points.len()
        )));
    }
    check(data.cloud.points.len())?;
    if let Some(p) = &out_ply {
        crate::io::atomic::check_writable(p)?;
    }
    let inputs = ColorizeInputs {
        scan: data.clone(),
        cameras: cameras.camera_set().clone(),
        cameras_path: cameras.source().to_path_buf(),
        images: images.map_or(ImageSource::FromCameras, ImageSource::Folder),
        masks,
        scan_from_cameras: None,
    };
    let out = colorize_textured(&inputs, &params, texture.depth16, &options, &|_, _| {})?;
    if let Some(p) = &out_ply {
        crate::io::ply::write_ply(p, &out.scan)?;
    }
    let files = write_texture_dir(&out_dir, &out, &glb)?;
    let f = &files.figures;
    let result = pf_texture_result {
        texel_size: f.texel_size,
        atlas_count: f.atlas_count,
        fill_ratio: f.fill_ratio,
        chart_count: f.chart_count,
        chart_texels: f.chart_texels,
        worst_stretch: f.worst_stretch,
        unseen_texels: f.unseen_texels,
        faces: f.faces,
        vertices: f.vertices,
        coloured_points: out.field.coloured(),
        vertex_count: out.field.len(),
    };
    deliver(&out.field)?;
    if !out_result_or_null.is_null() {
        // SAFETY: non-NULL and aligned (checked above), valid for a write by the contract.
        unsafe { out_result_or_null.write(result) };
    }
    Ok(())
}

/// The `[width, height]` of each atlas the last build wrote is in texture.json; this reads the
/// sizes of `out_dir`'s atlases `model_<k>.png` into `out_sizes` (pairs, `capacity_pairs` of
/// them): on success `*written` = the atlas count; too small is PF_STATUS_BUFFER_TOO_SMALL with
/// `*written` the count needed.
///
/// # Safety
/// `out_dir` is NULL or a NUL-terminated string; `out_sizes` NULL or valid for
/// 2 * capacity_pairs writes; `written` NULL or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_texture_dir_atlas_sizes(
    out_dir: *const c_char,
    out_sizes: *mut u32,
    capacity_pairs: usize,
    written: *mut usize,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract.
        let dir = unsafe { path_arg(out_dir, "out_dir")? };
        if written.is_null() {
            return Err(FfiError::Null("written"));
        }
        let mut sizes = Vec::new();
        while dir.join(format!("model_{}.png", sizes.len())).is_file() {
            let path = dir.join(format!("model_{}.png", sizes.len()));
            sizes.push(crate::io::image_decode::header_size(&path)?);
        }
        if sizes.is_empty() {
            return Err(FfiError::Core(crate::Error::io(
                dir.join("model_0.png"),
                std::io::Error::new(std::io::ErrorKind::NotFound, "no atlas in the texture folder"),
            )));
        }
        if capacity_pairs < sizes.len() {
            // SAFETY: checked non-NULL above.
            unsafe { written.write(sizes.len()) };
            return Err(FfiError::BufferTooSmall(format!(
                "`out_sizes`: capacity {capacity_pairs} pairs, {} atlases",
                sizes.len()
            )));
        }
        if out_sizes.is_null() {
            return Err(FfiError::Null("out_sizes"));
        }
        if !out_sizes.is_aligned() {
            return Err(FfiError::Invalid("`out_sizes` is not aligned for uint32_t".into()));
        }
        // SAFETY: non-NULL, aligned, valid for 2 * capacity_pairs >= 2 * len writes.
        let out = unsafe { std::slice::from_raw_parts_mut(out_sizes, 2 * sizes.len()) };
        for (dst, (w, h)) in out.chunks_exact_mut(2).zip(&sizes) {
            dst[0] = *w;
            dst[1] = *h;
        }
        // SAFETY: checked non-NULL above.
        unsafe { written.write(sizes.len()) };
        Ok(())
    })
}
