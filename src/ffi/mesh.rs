//! `pf_mesh`: a scan (a mesh's vertices and triangles, or a cloud's points) through the C ABI,
//! read and written by the library's own PLY reader and writer (`src/io/ply.rs`): vertices,
//! triangles, normals, 8- or 16-bit colours and named float scalar fields, copied out into
//! caller buffers and set from caller arrays.

use std::ffi::{CString, c_char};
use std::path::Path;

use super::cameras::{path_arg, quiet};
use super::handles::{borrow_handle, borrow_handle_mut, free_handle, into_handle};
use super::points::{pf_points, read_points};
use super::status::pf_status;
use super::{FfiError, boundary, non_null};
use crate::cloud::{Colors, PointCloud, validate_finite};
use crate::error::Error;
use crate::io::ply::{PlyData, ScalarField, check_writable, read_ply, write_ply, write_ply_ascii};

/// An opaque scan: vertices (finite coordinates), optional triangles, normals, colours (8 or 16
/// bits per channel) and float scalar fields, as a PLY file holds them. Made by
/// `pf_mesh_new_from_ply` or `pf_mesh_new`, freed by `pf_mesh_free`.
pub struct pf_mesh {
    data: PlyData,
    /// `data.scalars[i].name`, for `pf_mesh_scalar_field_name`.
    names: Vec<CString>,
}

impl pf_mesh {
    /// A handle over `data`, whose coordinates must be finite (`what` names the source in the
    /// message) and which the writer must accept.
    fn new(data: PlyData, what: &str) -> Result<Self, FfiError> {
        validate_finite(&data.cloud.points, what)?;
        let names = data
            .scalars
            .iter()
            .enumerate()
            .map(|(i, s)| {
                CString::new(s.name.as_bytes())
                    .map_err(|_| FfiError::Invalid(format!("{what}: scalar field {i}: its name holds a NUL byte")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(pf_mesh { data, names })
    }

    /// The scan, for other parts of the ABI that take a mesh.
    pub(crate) fn data(&self) -> &PlyData {
        &self.data
    }

    fn n(&self) -> usize {
        self.data.cloud.points.len()
    }
}

/// A slice of `count` values at `ptr` (NULL only for 0), checked for alignment and size.
///
/// # Safety
/// `ptr` is NULL or valid for reads of `count` values of `T` for the call.
unsafe fn input_slice<'a, T>(ptr: *const T, count: usize, name: &'static str) -> Result<&'a [T], FfiError> {
    if count == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(FfiError::Null(name));
    }
    if !ptr.is_aligned() {
        return Err(FfiError::Invalid(format!("`{name}` is not aligned for its type")));
    }
    if count.checked_mul(size_of::<T>()).is_none_or(|b| b > isize::MAX as usize) {
        return Err(FfiError::Invalid(format!("`{name}`: {count} values overflow")));
    }
    // SAFETY: non-NULL, aligned, and valid for `count` reads by the caller's contract.
    Ok(unsafe { std::slice::from_raw_parts(ptr, count) })
}

/// Copies `values` into the caller buffer `out` of `capacity` values (the project's
/// `(ptr, capacity, written)` rule): too small is PF_STATUS_BUFFER_TOO_SMALL with `*written` the
/// needed count; on success `*written` = `values.len()`.
///
/// # Safety
/// `out` is NULL or valid for writing `capacity` values; `written` is NULL or valid for a write.
unsafe fn copy_out<T: Copy>(
    values: &[T],
    out: *mut T,
    capacity: usize,
    written: *mut usize,
    what: &str,
) -> Result<(), FfiError> {
    if written.is_null() {
        return Err(FfiError::Null("written"));
    }
    let needed = values.len();
    if capacity < needed {
        // SAFETY: checked non-NULL above; the needed size is the one write on this failure.
        unsafe { written.write(needed) };
        return Err(FfiError::BufferTooSmall(format!("`out`: capacity {capacity}, {needed} needed ({what})")));
    }
    if needed > 0 {
        if out.is_null() {
            return Err(FfiError::Null("out"));
        }
        if !out.is_aligned() {
            return Err(FfiError::Invalid("`out` is not aligned for its type".into()));
        }
        // SAFETY: non-NULL, aligned and valid for `capacity >= needed` writes by the caller's
        // contract; the handle's data is the library's own, so it does not alias `out`.
        unsafe { std::slice::from_raw_parts_mut(out, needed) }.copy_from_slice(values);
    }
    // SAFETY: checked non-NULL above.
    unsafe { written.write(needed) };
    Ok(())
}

/// Writes a new handle to `out` (set to NULL first, so it is NULL on any failure) from `make`.
///
/// # Safety
/// `out` is NULL or valid for writing a pointer.
unsafe fn construct(out: *mut *mut pf_mesh, make: impl FnOnce() -> Result<pf_mesh, FfiError>) -> pf_status {
    if !out.is_null() {
        // SAFETY: the caller's contract; NULL until a handle exists.
        unsafe { out.write(std::ptr::null_mut()) };
    }
    boundary(|| {
        if out.is_null() {
            return Err(FfiError::Null("out"));
        }
        let handle = into_handle(make()?);
        // SAFETY: checked non-NULL above.
        unsafe { out.write(handle) };
        Ok(())
    })
}

/// Reads the PLY file at `path` (NUL-terminated UTF-8; ascii, binary little- or big-endian;
/// properties matched by name; polygons fan-triangulated; float and double vertex properties
/// other than coordinates, normals and colours kept as scalar fields, alpha kept for writing,
/// other elements and integer properties skipped). On success `*out` is a new handle, to be freed
/// with `pf_mesh_free`; on any failure `*out` is set to NULL (when `out` is not NULL) and the
/// message names the file: PF_STATUS_IO (missing or unreadable), PF_STATUS_PARSE (malformed or
/// truncated: the element, index and line), PF_STATUS_UNSUPPORTED (a property type or format
/// photofuse does not read), PF_STATUS_NON_FINITE_INPUT (a NaN or infinite coordinate: the
/// vertex's index).
///
/// # Safety
/// `path` is NULL or a NUL-terminated string; `out` is NULL or valid for writing a pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_new_from_ply(path: *const c_char, out: *mut *mut pf_mesh) -> pf_status {
    // SAFETY: the caller's contract for each pointer.
    unsafe {
        construct(out, || {
            let path = path_arg(path, "path")?;
            let data = read_ply(path)?;
            pf_mesh::new(data, &path.display().to_string())
        })
    }
}

/// Makes a mesh from borrowed arrays (copied): `points` the vertices (finite, else
/// PF_STATUS_NON_FINITE_INPUT naming the index); `normals_or_null` one normal per vertex (a
/// `pf_points` view, stored as float; count other than `points->count` is
/// PF_STATUS_INVALID_ARGUMENT) or NULL for none; `faces_or_null` `face_count` triangles of three
/// vertex indices (3 * face_count uint32_t; NULL only with 0 for a cloud; an index out of range
/// is PF_STATUS_INVALID_ARGUMENT naming the face). Colours and scalar fields are added with
/// `pf_mesh_set_rgb8`, `pf_mesh_set_rgb16` and `pf_mesh_add_scalar_field`. On success `*out` is
/// a new handle, to be freed with `pf_mesh_free`; on failure `*out` is NULL (when `out` is not
/// NULL).
///
/// # Safety
/// The point and normal data as `pf_points` states; `faces_or_null` NULL or valid for
/// 3 * face_count reads; `out` NULL or valid for writing a pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_new(
    points: *const pf_points,
    normals_or_null: *const pf_points,
    faces_or_null: *const u32,
    face_count: usize,
    out: *mut *mut pf_mesh,
) -> pf_status {
    // SAFETY: the caller's contract for each pointer.
    unsafe {
        construct(out, || {
            let view = non_null(points, "points")?;
            let world = read_points(view, "points")?;
            validate_finite(&world, "points")?;
            let n = world.len();
            let normals = match normals_or_null.as_ref() {
                Some(nv) => {
                    if nv.count != n {
                        return Err(FfiError::Invalid(format!(
                            "`normals_or_null`: {} normals for {n} points",
                            nv.count
                        )));
                    }
                    let v = read_points(nv, "normals_or_null")?;
                    validate_finite(&v, "normals_or_null")?;
                    Some(v.iter().map(|p| [p[0] as f32, p[1] as f32, p[2] as f32]).collect())
                }
                None => None,
            };
            let len = face_count
                .checked_mul(3)
                .ok_or_else(|| FfiError::Invalid(format!("`face_count` {face_count} overflows")))?;
            let flat = input_slice(faces_or_null, len, "faces_or_null")?;
            let faces: Vec<[u32; 3]> = flat.chunks_exact(3).map(|f| [f[0], f[1], f[2]]).collect();
            crate::projection::mesh::check_faces(&faces, n)?;
            let data =
                PlyData { cloud: PointCloud { points: world, normals, colors: None }, faces, ..PlyData::default() };
            check_writable(&data)?;
            pf_mesh::new(data, "points")
        })
    }
}

/// Frees a mesh and every name its accessors returned. NULL is a no-op.
///
/// # Safety
/// `mesh` is NULL or a handle from `pf_mesh_new_from_ply` / `pf_mesh_new` not freed before
/// (freeing twice, or using the handle after this call, is undefined behaviour: it is not
/// detected).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_free(mesh: *mut pf_mesh) {
    // SAFETY: the caller's contract.
    unsafe { free_handle(mesh) }
}

/// The number of vertices; 0 for NULL.
///
/// # Safety
/// `mesh` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_vertex_count(mesh: *const pf_mesh) -> usize {
    // SAFETY: the caller's contract.
    quiet(0, || unsafe { mesh.as_ref() }.map_or(0, pf_mesh::n))
}

/// The number of triangles (0 for a cloud); 0 for NULL.
///
/// # Safety
/// `mesh` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_face_count(mesh: *const pf_mesh) -> usize {
    // SAFETY: the caller's contract.
    quiet(0, || unsafe { mesh.as_ref() }.map_or(0, |m| m.data.faces.len()))
}

/// Whether the mesh has per-vertex normals; false for NULL.
///
/// # Safety
/// `mesh` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_has_normals(mesh: *const pf_mesh) -> bool {
    // SAFETY: the caller's contract.
    quiet(false, || unsafe { mesh.as_ref() }.is_some_and(|m| m.data.cloud.normals.is_some()))
}

/// The bits per channel of the mesh's colours: 8, 16, or 0 when it has none (and for NULL).
///
/// # Safety
/// `mesh` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_color_depth(mesh: *const pf_mesh) -> u32 {
    // SAFETY: the caller's contract.
    quiet(0, || match unsafe { mesh.as_ref() }.and_then(|m| m.data.cloud.colors.as_ref()) {
        Some(Colors::Rgb8(_)) => 8,
        Some(Colors::Rgb16(_)) => 16,
        None => 0,
    })
}

/// The number of scalar fields; 0 for NULL.
///
/// # Safety
/// `mesh` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_scalar_field_count(mesh: *const pf_mesh) -> usize {
    // SAFETY: the caller's contract.
    quiet(0, || unsafe { mesh.as_ref() }.map_or(0, |m| m.names.len()))
}

/// The name of scalar field `index` (NUL-terminated UTF-8, borrowed from the mesh: valid until
/// it is freed or a field is added); NULL when `mesh` is NULL or `index` is out of range.
///
/// # Safety
/// `mesh` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_scalar_field_name(mesh: *const pf_mesh, index: usize) -> *const c_char {
    quiet(std::ptr::null(), || {
        // SAFETY: the caller's contract.
        unsafe { mesh.as_ref() }.and_then(|m| m.names.get(index)).map_or(std::ptr::null(), |n| n.as_ptr())
    })
}

/// Copies the vertices as doubles, vertex i at out[3i..3i+2]: `capacity` counts doubles;
/// 3 * vertex count are needed, with less nothing is copied, `*written` is set to the number
/// needed and the status is PF_STATUS_BUFFER_TOO_SMALL (pass 0 and NULL to ask). On success
/// `*written` = 3 * vertex count.
///
/// # Safety
/// `mesh` is NULL or a live handle; `out` is NULL or valid for writing `capacity` doubles;
/// `written` is NULL or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_copy_xyz_f64(
    mesh: *const pf_mesh,
    out: *mut f64,
    capacity: usize,
    written: *mut usize,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let m = unsafe { borrow_handle(mesh, "mesh")? };
        let flat = m.data.cloud.points.as_flattened();
        unsafe { copy_out(flat, out, capacity, written, "3 doubles per vertex") }
    })
}

/// As `pf_mesh_copy_xyz_f64`, as floats (each coordinate rounded to the nearest float; a PCL
/// `PointXYZ` cloud needs its own stride, so copy into a packed buffer first).
///
/// # Safety
/// As for `pf_mesh_copy_xyz_f64`, with `capacity` floats.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_copy_xyz_f32(
    mesh: *const pf_mesh,
    out: *mut f32,
    capacity: usize,
    written: *mut usize,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let m = unsafe { borrow_handle(mesh, "mesh")? };
        let flat: Vec<f32> = m.data.cloud.points.as_flattened().iter().map(|&v| v as f32).collect();
        unsafe { copy_out(&flat, out, capacity, written, "3 floats per vertex") }
    })
}

/// Copies the triangles, triangle i's vertex indices at out[3i..3i+2]: `capacity` counts
/// uint32_t values, 3 * face count are needed (0 for a cloud: `out` may then be NULL); too small
/// as for `pf_mesh_copy_xyz_f64`.
///
/// # Safety
/// As for `pf_mesh_copy_xyz_f64`, with `capacity` uint32_t values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_copy_faces(
    mesh: *const pf_mesh,
    out: *mut u32,
    capacity: usize,
    written: *mut usize,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let m = unsafe { borrow_handle(mesh, "mesh")? };
        unsafe { copy_out(m.data.faces.as_flattened(), out, capacity, written, "3 indices per face") }
    })
}

/// Copies the normals as floats, vertex i's at out[3i..3i+2], as the file has them (not
/// normalised); too small as for `pf_mesh_copy_xyz_f64`. A mesh without normals
/// (`pf_mesh_has_normals`) is PF_STATUS_INVALID_ARGUMENT.
///
/// # Safety
/// As for `pf_mesh_copy_xyz_f64`, with `capacity` floats.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_copy_normals(
    mesh: *const pf_mesh,
    out: *mut f32,
    capacity: usize,
    written: *mut usize,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let m = unsafe { borrow_handle(mesh, "mesh")? };
        let normals = m
            .data
            .cloud
            .normals
            .as_ref()
            .ok_or_else(|| FfiError::Invalid("the mesh has no normals (see pf_mesh_has_normals)".into()))?;
        unsafe { copy_out(normals.as_flattened(), out, capacity, written, "3 floats per vertex") }
    })
}

/// The colours of the mesh if they are `depth`-bit, else the error that says what it has.
fn colors_of(m: &pf_mesh, depth: u32) -> Result<&Colors, FfiError> {
    match (&m.data.cloud.colors, depth) {
        (Some(c @ Colors::Rgb8(_)), 8) | (Some(c @ Colors::Rgb16(_)), 16) => Ok(c),
        (None, _) => Err(FfiError::Invalid("the mesh has no colours (see pf_mesh_color_depth)".into())),
        (Some(c), _) => {
            let has = if matches!(c, Colors::Rgb8(_)) { 8 } else { 16 };
            Err(FfiError::Invalid(format!(
                "the mesh's colours are {has}-bit, not {depth}-bit (see pf_mesh_color_depth)"
            )))
        }
    }
}

/// Copies 8-bit colours, vertex i's R, G, B at out[3i..3i+2]; too small as for
/// `pf_mesh_copy_xyz_f64` (`capacity` in bytes). A mesh without 8-bit colours
/// (`pf_mesh_color_depth` other than 8) is PF_STATUS_INVALID_ARGUMENT.
///
/// # Safety
/// As for `pf_mesh_copy_xyz_f64`, with `capacity` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_copy_rgb8(
    mesh: *const pf_mesh,
    out: *mut u8,
    capacity: usize,
    written: *mut usize,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let m = unsafe { borrow_handle(mesh, "mesh")? };
        let Colors::Rgb8(c) = colors_of(m, 8)? else { unreachable!("colors_of checked the depth") };
        unsafe { copy_out(c.as_flattened(), out, capacity, written, "3 bytes per vertex") }
    })
}

/// Copies 16-bit colours (0..65535), as `pf_mesh_copy_rgb8` (`capacity` in uint16_t values); a
/// mesh without 16-bit colours is PF_STATUS_INVALID_ARGUMENT.
///
/// # Safety
/// As for `pf_mesh_copy_xyz_f64`, with `capacity` uint16_t values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_copy_rgb16(
    mesh: *const pf_mesh,
    out: *mut u16,
    capacity: usize,
    written: *mut usize,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let m = unsafe { borrow_handle(mesh, "mesh")? };
        let Colors::Rgb16(c) = colors_of(m, 16)? else { unreachable!("colors_of checked the depth") };
        unsafe { copy_out(c.as_flattened(), out, capacity, written, "3 values per vertex") }
    })
}

/// Copies scalar field `index` (one float per vertex); too small as for `pf_mesh_copy_xyz_f64`
/// (vertex count floats needed). An index out of range is PF_STATUS_INVALID_ARGUMENT.
///
/// # Safety
/// As for `pf_mesh_copy_xyz_f64`, with `capacity` floats.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_copy_scalar_field(
    mesh: *const pf_mesh,
    index: usize,
    out: *mut f32,
    capacity: usize,
    written: *mut usize,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let m = unsafe { borrow_handle(mesh, "mesh")? };
        let field = m.data.scalars.get(index).ok_or_else(|| {
            FfiError::Invalid(format!("`index` {index} is out of range: the mesh has {} scalar fields", m.names.len()))
        })?;
        unsafe { copy_out(&field.values, out, capacity, written, "1 float per vertex") }
    })
}

/// The body of `pf_mesh_set_rgb8` / `pf_mesh_set_rgb16`.
///
/// # Safety
/// `mesh` is NULL or a live handle no other call is using; `rgb` is NULL or valid for
/// 3 * count reads.
unsafe fn set_colors<T: Copy>(
    mesh: *mut pf_mesh,
    rgb: *const T,
    count: usize,
    wrap: fn(Vec<[T; 3]>) -> Colors,
) -> Result<(), FfiError> {
    // SAFETY: the caller's contract for each pointer.
    let m = unsafe { borrow_handle_mut(mesh, "mesh")? };
    if count != m.n() {
        return Err(FfiError::Invalid(format!("`count`: {count} colours for {} vertices", m.n())));
    }
    if rgb.is_null() && count > 0 {
        return Err(FfiError::Null("rgb"));
    }
    let len = count.checked_mul(3).ok_or_else(|| FfiError::Invalid(format!("`count` {count} overflows")))?;
    // SAFETY: the caller's contract: 3 * count values.
    let flat = unsafe { input_slice(rgb, len, "rgb")? };
    m.data.cloud.colors = Some(wrap(flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()));
    m.data.alpha = None;
    Ok(())
}

/// Sets 8-bit colours: `count` R, G, B byte triples (3 * count bytes at `rgb`); `count` must be
/// the vertex count, else PF_STATUS_INVALID_ARGUMENT. Replaces any colours (and drops any alpha
/// the file had). On failure the mesh is unchanged.
///
/// # Safety
/// `mesh` is NULL or a live handle no other call is using; `rgb` is NULL or valid for
/// 3 * count reads.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_set_rgb8(mesh: *mut pf_mesh, rgb: *const u8, count: usize) -> pf_status {
    // SAFETY: the caller's contract, passed on.
    boundary(|| unsafe { set_colors(mesh, rgb, count, Colors::Rgb8) })
}

/// Sets 16-bit colours (0..65535), as `pf_mesh_set_rgb8` with 3 * count uint16_t values.
///
/// # Safety
/// As for `pf_mesh_set_rgb8`, with 3 * count uint16_t values at `rgb`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_set_rgb16(mesh: *mut pf_mesh, rgb: *const u16, count: usize) -> pf_status {
    // SAFETY: the caller's contract, passed on.
    boundary(|| unsafe { set_colors(mesh, rgb, count, Colors::Rgb16) })
}

/// Adds a scalar field (written as `property float <name>`; CloudCompare shows `scalar_*` names,
/// MeshLab `quality`): `name` NUL-terminated UTF-8, non-empty, without whitespace, not a standard
/// property name (x, nx, red, alpha, ...) and not the name of a field the mesh has; `count`
/// floats at `values`, one per vertex. A violation is PF_STATUS_INVALID_ARGUMENT naming it; on
/// failure the mesh is unchanged.
///
/// # Safety
/// `mesh` is NULL or a live handle no other call is using; `name` is NULL or a NUL-terminated
/// string; `values` is NULL or valid for `count` reads.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_add_scalar_field(
    mesh: *mut pf_mesh,
    name: *const c_char,
    values: *const f32,
    count: usize,
) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let m = unsafe { borrow_handle_mut(mesh, "mesh")? };
        // A name is checked as a path argument is: non-NULL, non-empty UTF-8.
        let name = unsafe { path_arg(name, "name")? }.to_string_lossy().into_owned();
        if count != m.n() {
            return Err(FfiError::Invalid(format!("`count`: {count} values for {} vertices", m.n())));
        }
        if values.is_null() && count > 0 {
            return Err(FfiError::Null("values"));
        }
        // SAFETY: the caller's contract: `count` floats.
        let values = unsafe { input_slice(values, count, "values")? }.to_vec();
        // The writer's own rules on the names (checked on the names alone, with no vertices).
        let names = m.data.scalars.iter().map(|s| s.name.clone()).chain([name.clone()]);
        let probe = PlyData {
            scalars: names.map(|name| ScalarField { name, values: Vec::new() }).collect(),
            ..PlyData::default()
        };
        check_writable(&probe).map_err(|e| match e {
            Error::InvalidParam { reason, .. } => FfiError::Invalid(format!("`name`: {reason}")),
            other => FfiError::Core(other),
        })?;
        let c = CString::new(name.as_bytes()).map_err(|_| FfiError::Invalid("`name` holds a NUL byte".into()))?;
        m.data.scalars.push(ScalarField { name, values });
        m.names.push(c);
        Ok(())
    })
}

/// Writes the mesh to `path` as PLY: `binary` true gives binary little-endian (what `photofuse
/// colorize` writes), false ascii with the same header and values (every float as the shortest
/// decimal that reads back as the same value). Float coordinates, double beyond 1e5; normals,
/// colours, alpha, scalar fields and triangles where the mesh has them. Written through a
/// temporary file renamed into place, so a failure never leaves a partial file; PF_STATUS_IO
/// names the path.
///
/// # Safety
/// `mesh` is NULL or a live handle; `path` is NULL or a NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pf_mesh_write_ply(mesh: *const pf_mesh, path: *const c_char, binary: bool) -> pf_status {
    boundary(|| {
        // SAFETY: the caller's contract for each pointer.
        let m = unsafe { borrow_handle(mesh, "mesh")? };
        let path: &Path = unsafe { path_arg(path, "path")? };
        if binary { write_ply(path, &m.data) } else { write_ply_ascii(path, &m.data) }?;
        Ok(())
    })
}
