//! The `colorize` job: a scan, a camera set and its photos in, a coloured PLY out.
//! Resolves photo and mask files, chooses the normals, runs the projection and builds the
//! output with its per-point scalar fields.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::camera::CameraSet;
use crate::cloud::Colors;
use crate::error::{Error, Result};
use crate::fusion::{ColorField, project_colors, project_colors_streaming_timed};
// `ColorizeInputs::images` is one: the colorize API offers it beside the struct.
pub use crate::io::photo_files::ImageSource;
use crate::io::photo_files::{mask_path, photo_paths};
use crate::io::ply::{PlyData, ScalarField};
use crate::neighbors::NeighborIndex;
use crate::normals::NORMAL_NEIGHBOURS;
use crate::projection::{Photo, ProjectionParams, ProjectionTimings, mesh};
use crate::transform::Similarity;

/// The job's inputs besides the projection parameters.
#[derive(Debug, Clone)]
pub struct ColorizeInputs {
    pub scan: PlyData,
    pub cameras: CameraSet,
    /// The camera file, for resolving relative photo names.
    pub cameras_path: PathBuf,
    pub images: ImageSource,
    /// Masks named by the photo's file stem (`IMG_0012.png` for `IMG_0012.JPG`), white = object.
    pub masks: Option<PathBuf>,
    /// Moves the cameras into the scan's frame (a `register` result).
    pub scan_from_cameras: Option<Similarity>,
}

/// Loads every photo (and its mask), in camera order.
pub fn load_photos(inputs: &ColorizeInputs, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<Vec<Photo>> {
    let cameras = match &inputs.scan_from_cameras {
        Some(t) => inputs.cameras.transformed(t),
        None => inputs.cameras.clone(),
    };
    let paths = photo_paths(&cameras, &inputs.cameras_path, &inputs.images)?;
    let mut photos = Vec::with_capacity(paths.len());
    for (i, (camera, path)) in cameras.cameras.into_iter().zip(&paths).enumerate() {
        let mut photo = Photo::load(camera, path)?;
        if let Some(dir) = &inputs.masks {
            photo.load_mask(&mask_path(dir, path)?)?;
        }
        photos.push(photo);
        progress(i + 1, paths.len());
    }
    Ok(photos)
}

/// Whether [`scan_normals`] estimates the normals (a cloud without normals): they have no sign,
/// so the projection then uses [`ProjectionParams::for_normals_without_sign`].
pub fn normals_estimated(scan: &PlyData) -> bool {
    scan.faces.is_empty() && scan.cloud.normals.is_none()
}

/// The photo (and mask) files of a job, resolved and checked to exist, with the cameras in the
/// scan's frame: what [`colorize_streaming`] decodes photo by photo, and the texture after it.
#[derive(Debug, Clone)]
pub struct PhotoFiles {
    /// One per photo, moved into the scan's frame by `scan_from_cameras`.
    pub cameras: Vec<crate::camera::Camera>,
    pub paths: Vec<PathBuf>,
    /// One per photo, when masks were given.
    pub masks: Option<Vec<PathBuf>>,
}

impl PhotoFiles {
    /// Resolves every photo and mask path of `inputs`; a missing photo is an error naming it.
    pub fn resolve(inputs: &ColorizeInputs) -> Result<PhotoFiles> {
        let cameras = match &inputs.scan_from_cameras {
            Some(t) => inputs.cameras.transformed(t),
            None => inputs.cameras.clone(),
        };
        let paths = photo_paths(&cameras, &inputs.cameras_path, &inputs.images)?;
        for path in &paths {
            if !path.is_file() {
                return Err(Error::io(path, std::io::Error::new(std::io::ErrorKind::NotFound, "photo not found")));
            }
        }
        let masks: Option<Vec<PathBuf>> = match &inputs.masks {
            Some(dir) => Some(paths.iter().map(|p| mask_path(dir, p)).collect::<Result<_>>()?),
            None => None,
        };
        Ok(PhotoFiles { cameras: cameras.cameras, paths, masks })
    }

    /// Number of photos.
    pub fn len(&self) -> usize {
        self.paths.len()
    }

    /// True without photos.
    pub fn is_empty(&self) -> bool {
        self.paths.is_empty()
    }

    /// Decodes photo `i` and its mask.
    pub fn load(&self, i: usize) -> Result<Photo> {
        let mut photo = Photo::load(self.cameras[i].clone(), &self.paths[i])?;
        if let Some(m) = &self.masks {
            photo.load_mask(&m[i])?;
        }
        Ok(photo)
    }
}

/// The parameters for `inputs`: the angle factor two-sided where normals are estimated, and
/// the wrong-pose check told of each photo's SfM support when the cameras carry SfM points.
pub fn params_for(inputs: &ColorizeInputs, params: &ProjectionParams) -> ProjectionParams {
    let mut p = if normals_estimated(&inputs.scan) { params.for_normals_without_sign() } else { params.clone() };
    p.correction = p.correction.with_support_of(&inputs.cameras);
    p
}

/// Normals for the projection: the mesh's (from its faces), else the file's, else estimated
/// from neighbours; a cloud too small or too sparse for that is an error.
pub fn scan_normals(scan: &PlyData) -> Result<Vec<[f32; 3]>> {
    if scan.faces.is_empty()
        && let Some(n) = &scan.cloud.normals
    {
        return Ok(n.clone());
    }
    geometry_normals(&scan.cloud.points, &scan.faces, "scan")
}

/// The normals of `points` (a mesh's vertices with `faces`, a cloud with none) and the
/// parameters to project them with, for a caller that has no normals (the C ABI): the mesh's
/// from its faces, else estimated from each point's neighbours, as [`scan_normals`] makes them
/// (the same errors, naming `what`); estimated normals have no sign, so the parameters become
/// [`ProjectionParams::for_normals_without_sign`]. A cloud too small to estimate normals goes
/// without when the angle factor is off (the projection needs them for nothing else).
pub fn normals_of_geometry(
    points: &[[f64; 3]],
    faces: &[[u32; 3]],
    params: &ProjectionParams,
    what: &str,
) -> Result<(Vec<[f32; 3]>, ProjectionParams)> {
    if faces.is_empty() && points.len() < NORMAL_NEIGHBOURS && !params.use_angle {
        return Ok((Vec::new(), params.clone()));
    }
    let normals = geometry_normals(points, faces, what)?;
    let params = if faces.is_empty() { params.for_normals_without_sign() } else { params.clone() };
    Ok((normals, params))
}

/// The mesh's normals (from its faces), else normals estimated from neighbours; a cloud too
/// small or too sparse for that is an error naming `what`.
fn geometry_normals(points: &[[f64; 3]], faces: &[[u32; 3]], what: &str) -> Result<Vec<[f32; 3]>> {
    if !faces.is_empty() {
        mesh::check_faces(faces, points.len())?;
        return Ok(mesh::vertex_normals(points, faces));
    }
    if points.len() < NORMAL_NEIGHBOURS {
        return Err(Error::TooFewPoints {
            what: format!("{what} without faces or normals (normals are estimated from neighbours)"),
            found: points.len(),
            required: NORMAL_NEIGHBOURS,
        });
    }
    let index = NeighborIndex::build(points)?;
    let normals = crate::normals::estimate_normals(&index, points, NORMAL_NEIGHBOURS);
    let degenerate = normals.iter().filter(|n| **n == [0.0; 3]).count();
    if degenerate * 2 > normals.len() {
        return Err(Error::invalid_param(
            what,
            format!("{degenerate} of {} points have no usable neighbourhood for a normal", normals.len()),
        ));
    }
    Ok(normals.iter().map(|n| [n[0] as f32, n[1] as f32, n[2] as f32]).collect())
}

/// Runs the projection and returns the coloured scan: colours (8 or 16 bit), normals, faces,
/// and the scalar fields `quality` and `scalar_weight_sum` (the weight sum; MeshLab shows the
/// first, CloudCompare the second) and `scalar_n_photos`. Points no photo sees keep
/// `scalar_n_photos` = 0 and a black colour (not a sentinel: the flag says it).
pub fn colorize(
    inputs: &ColorizeInputs,
    photos: &[Photo],
    params: &ProjectionParams,
    depth16: bool,
) -> Result<(PlyData, ColorField)> {
    crate::cloud::validate_finite(&inputs.scan.cloud.points, "scan")?;
    let normals = scan_normals(&inputs.scan)?;
    let faces = (!inputs.scan.faces.is_empty()).then_some(inputs.scan.faces.as_slice());
    let params = &params_for(inputs, params);
    let field = project_colors(&inputs.scan.cloud.points, &normals, faces, photos, params)?;
    let out = coloured_output(inputs, normals, &field, depth16);
    Ok((out, field))
}

/// Like [`load_photos`] followed by [`colorize`], but each photo (and its mask) is decoded only
/// when the projection needs it and dropped after it was blended, so memory holds a few photos
/// (as many as rayon threads), not all of them. Same result as [`colorize`]. Photo and mask
/// paths are resolved and checked before any work; `progress(done, total)` counts decoded photos.
pub fn colorize_streaming(
    inputs: &ColorizeInputs,
    params: &ProjectionParams,
    depth16: bool,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(PlyData, ColorField)> {
    colorize_streaming_timed(inputs, params, depth16, progress).map(|(ply, field, _)| (ply, field))
}

/// [`colorize_streaming`] that also returns where the projection's time went.
pub fn colorize_streaming_timed(
    inputs: &ColorizeInputs,
    params: &ProjectionParams,
    depth16: bool,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(PlyData, ColorField, ProjectionTimings)> {
    let files = PhotoFiles::resolve(inputs)?;
    crate::cloud::validate_finite(&inputs.scan.cloud.points, "scan")?;
    let normals = scan_normals(&inputs.scan)?;
    let faces = (!inputs.scan.faces.is_empty()).then_some(inputs.scan.faces.as_slice());
    let params = &params_for(inputs, params);
    let done = AtomicUsize::new(0);
    let total = files.len();
    let load = |i: usize| -> Result<Photo> {
        let photo = files.load(i)?;
        progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
        Ok(photo)
    };
    let (field, timings) =
        project_colors_streaming_timed(&inputs.scan.cloud.points, &normals, faces, total, &load, params)?;
    let out = coloured_output(inputs, normals, &field, depth16);
    Ok((out, field, timings))
}

/// The scan with the projection's colours, normals and scalar fields.
fn coloured_output(inputs: &ColorizeInputs, normals: Vec<[f32; 3]>, field: &ColorField, depth16: bool) -> PlyData {
    let colors = if depth16 { Colors::Rgb16(field.to_rgb16([0; 3])) } else { Colors::Rgb8(field.to_rgb8([0; 3])) };
    let mut out = inputs.scan.clone();
    out.cloud.colors = Some(colors);
    out.cloud.normals = Some(normals);
    out.alpha = None;
    out.scalars.retain(|s| !matches!(s.name.as_str(), "quality" | "scalar_weight_sum" | "scalar_n_photos"));
    out.scalars.push(ScalarField { name: "quality".into(), values: field.weight_sum.clone() });
    out.scalars.push(ScalarField { name: "scalar_weight_sum".into(), values: field.weight_sum.clone() });
    out.scalars.push(ScalarField {
        name: "scalar_n_photos".into(),
        values: field.n_photos.iter().map(|&n| n as f32).collect(),
    });
    if field.displacement_px.len() == field.len() {
        out.scalars.retain(|s| s.name != "scalar_displacement_px");
        out.scalars.push(ScalarField { name: "scalar_displacement_px".into(), values: field.displacement_px.clone() });
    }
    out
}
