//! Stage 3a: colour projection with masked photo blending (Callieri et al. 2008, with the fixes of
//! `algorithms.md` §2.3 and §6.3–6.4).
//!
//! Per photo: a CPU depth buffer ([`visibility`]) decides which points it sees; per visible point
//! the quality is the product of the enabled factors ([`weights`]); the point's colour is the
//! weighted mean of the photos' bilinear samples ([`blend`]). Photos are prepared in parallel,
//! points are processed in parallel, and each point accumulates its photos in input order, so the
//! result is the same for any thread count.

pub mod blend;
pub mod distance_map;
pub mod mesh;
pub mod photo;
pub mod visibility;
pub mod weights;

use std::borrow::Cow;
use std::time::Instant;

use rayon::prelude::*;

pub use blend::{ColorField, CorrectionSummary, ProjectionWarning};
pub use photo::{Photo, PhotoImage};
pub use visibility::DepthBuffer;
pub use weights::PhotoMaps;

use crate::correction::{self, CorrectionMode, CorrectionParams, Observation, Observations, StoredPhoto};
use crate::error::{Error, Result};

/// Switches and parameters of the projection. Ramp widths are fractions of the image diagonal;
/// the depth tolerance is a fraction of the model's bounding-box diagonal.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProjectionParams {
    /// Visibility: |z − z_buf| < depth_tolerance · bbox diagonal.
    pub depth_tolerance: f64,
    /// Angle factor clamp(n̂ · v̂, 0, 1)^angle_exponent.
    pub use_angle: bool,
    pub angle_exponent: f64,
    /// Use |n̂ · v̂| (for unoriented normals, e.g. PCA normals of a cloud).
    pub angle_two_sided: bool,
    /// Depth-discontinuity factor: a jump where |Δz| / min(z) > depth_edge_ratio between
    /// 4-neighbours (or a background neighbour); ramp min(1, d / (depth_edge_ramp · diagonal)).
    pub use_depth_edges: bool,
    pub depth_edge_ratio: f64,
    pub depth_edge_ramp: f64,
    /// Image-border factor: min(1, d_border / (border_ramp · diagonal)).
    pub use_border: bool,
    pub border_ramp: f64,
    /// Mask factor (photos with a mask only): 0 outside, min(1, d / (mask_ramp · diagonal)) inside.
    pub use_mask: bool,
    pub mask_ramp: f64,
    /// Clouds (no faces): splat radius = splat_radius_factor · median distance to the
    /// splat_neighbors nearest points.
    pub splat_neighbors: usize,
    pub splat_radius_factor: f64,
    /// Blend only the best K photos of each point by weight; 0 blends all.
    pub best_k: usize,
    /// Contributions with weight ≤ min_weight are dropped.
    pub min_weight: f64,
    /// Exposure compensation: rounds of per-photo gain estimation against the blend (0 = off).
    /// Each round fits every photo's gain to the current blend on the points it shares with
    /// other photos (weighted least squares), normalises the gains to a geometric mean of 1, and
    /// re-blends. Keeps every photo's contributions in memory (about 20 bytes per visible point
    /// and photo).
    pub exposure_iterations: usize,
    /// Local error correction after blending (off by default in the library; the CLI turns the
    /// consensus mode on). Keeps a compact copy of every photo (3 bytes per pixel for 8-bit
    /// photos, 6 for 16-bit) and each point's best photos.
    pub correction: CorrectionParams,
}

impl Default for ProjectionParams {
    fn default() -> Self {
        ProjectionParams {
            depth_tolerance: 0.005,
            use_angle: true,
            angle_exponent: 1.0,
            angle_two_sided: false,
            use_depth_edges: true,
            depth_edge_ratio: 0.02,
            depth_edge_ramp: 0.02,
            use_border: true,
            border_ramp: 0.02,
            use_mask: true,
            mask_ramp: 0.01,
            splat_neighbors: 8,
            splat_radius_factor: 1.0,
            best_k: 0,
            min_weight: 0.0,
            exposure_iterations: 0,
            correction: CorrectionParams::default(),
        }
    }
}

impl ProjectionParams {
    /// These parameters for normals without a sign (PCA normals of a cloud that has none): the
    /// angle factor two-sided, |n̂ · v̂|, or about half the points would face away from every
    /// photo (the depth test still hides the far side).
    pub fn for_normals_without_sign(&self) -> ProjectionParams {
        ProjectionParams { angle_two_sided: true, ..self.clone() }
    }

    /// Checks every parameter; the error names the field.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(Error::invalid_param(name, format!("must be positive and finite, got {v}")))
            }
        };
        let non_negative = |name: &str, v: f64| {
            if v >= 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(Error::invalid_param(name, format!("must be ≥ 0 and finite, got {v}")))
            }
        };
        positive("depth_tolerance", self.depth_tolerance)?;
        positive("angle_exponent", self.angle_exponent)?;
        positive("depth_edge_ratio", self.depth_edge_ratio)?;
        non_negative("depth_edge_ramp", self.depth_edge_ramp)?;
        non_negative("border_ramp", self.border_ramp)?;
        non_negative("mask_ramp", self.mask_ramp)?;
        positive("splat_radius_factor", self.splat_radius_factor)?;
        non_negative("min_weight", self.min_weight)?;
        if self.splat_neighbors == 0 {
            return Err(Error::invalid_param("splat_neighbors", "must be at least 1"));
        }
        self.correction.validate()
    }
}

/// What every photo needs to know about the model.
struct Model<'a> {
    points: &'a [[f64; 3]],
    /// Oriented splats for clouds when there is one normal per point.
    normals: Option<&'a [[f32; 3]]>,
    faces: Option<&'a [[u32; 3]]>,
    /// Meshes whose faces are out of spatial order: the copy that is rasterised instead (same
    /// depth buffers, cache-friendly order).
    raster: Option<mesh::SpatialMesh>,
    /// Meshes that are closed and outward-oriented: cameras outside `bounds` (hence outside the
    /// solid) rasterise only the faces turned towards them (the same depth buffers).
    closed: bool,
    bounds: crate::cloud::Bounds,
    spacing: Option<Vec<f64>>,
    tolerance: f64,
    /// Depth buffers drawn elsewhere (the tiled path's, from the whole mesh), by photo index:
    /// used instead of drawing them from `points`.
    stored_depth: Option<&'a (dyn Fn(usize) -> Result<DepthBuffer> + Sync)>,
    /// The scan's open border when `points` are not the mesh's vertices (a sample of them).
    border: Option<OpenBorder<'a>>,
    /// The consensus correction keeps only the blocks of each photo around its anchors (loaded
    /// again once they are known) instead of the whole covered window: the tiled colouring's
    /// global fit, which needs the fit, not the sample's colours.
    partial_copies: bool,
}

/// The boundary edges of a mesh (edges of one face only) with the positions they index.
#[derive(Debug, Clone, Copy)]
pub struct OpenBorder<'a> {
    pub points: &'a [[f64; 3]],
    pub edges: &'a [[u32; 2]],
}

impl<'a> Model<'a> {
    fn new(
        points: &'a [[f64; 3]],
        normals: &'a [[f32; 3]],
        faces: Option<&'a [[u32; 3]]>,
        params: &ProjectionParams,
    ) -> Result<Self> {
        if points.is_empty() {
            return Err(Error::TooFewPoints { what: "projection".into(), found: 0, required: 1 });
        }
        crate::cloud::validate_finite(points, "projection points")?;
        if let Some(f) = faces {
            mesh::check_faces(f, points.len())?;
        }
        let bounds = crate::cloud::bounds_of(points).expect("non-empty");
        let diag = bounds.diagonal();
        if !(diag > 0.0) {
            return Err(Error::DegenerateCloud {
                what: "projection points".into(),
                reason: "all points are equal".into(),
            });
        }
        let spacing = match faces {
            Some(_) => None,
            None => Some(visibility::local_spacing(points, params.splat_neighbors)?),
        };
        let normals = (normals.len() == points.len()).then_some(normals);
        let raster =
            faces.filter(|f| mesh::SpatialMesh::is_worthwhile(points, f)).map(|f| mesh::SpatialMesh::new(points, f));
        let closed = faces.is_some_and(|f| mesh::is_closed_outward(points, f));
        Ok(Model {
            points,
            normals,
            faces,
            raster,
            closed,
            bounds,
            spacing,
            tolerance: params.depth_tolerance * diag,
            stored_depth: None,
            partial_copies: false,
            border: None,
        })
    }

    /// Photo `i`'s depth buffer: the stored one, or drawn from the model.
    fn depth_of(&self, i: usize, photo: &Photo, params: &ProjectionParams) -> Result<DepthBuffer> {
        match self.stored_depth {
            Some(stored) => stored(i),
            None => Ok(self.depth(photo, params)),
        }
    }

    fn depth(&self, photo: &Photo, params: &ProjectionParams) -> DepthBuffer {
        let centre = photo.camera.centre();
        let outside = (0..3).any(|k| !(centre[k] >= self.bounds.min[k] && centre[k] <= self.bounds.max[k]));
        let raster =
            if self.closed && outside { DepthBuffer::rasterise_front_faces } else { DepthBuffer::rasterise_mesh };
        match (&self.raster, self.faces, &self.spacing) {
            (Some(m), _, _) => raster(&photo.camera, &m.points, &m.faces),
            (None, Some(f), _) => raster(&photo.camera, self.points, f),
            (None, None, Some(s)) => {
                DepthBuffer::splat_points(&photo.camera, self.points, self.normals, s, params.splat_radius_factor)
            }
            (None, None, None) => unreachable!("a cloud always has spacings"),
        }
    }
}

/// The per-pixel maps (depth buffer, depth-edge and mask distances) of each photo (`normals` as
/// for [`project_colors`]: clouds with one normal per point are splatted as oriented discs), for
/// [`weights::write_weight_mask`] (`--debug-masks`) and inspection.
pub fn photo_maps(
    points: &[[f64; 3]],
    normals: &[[f32; 3]],
    faces: Option<&[[u32; 3]]>,
    photos: &[Photo],
    params: &ProjectionParams,
) -> Result<Vec<PhotoMaps>> {
    params.validate()?;
    let model = Model::new(points, normals, faces, params)?;
    for p in photos {
        p.validate()?;
    }
    Ok(photos.par_iter().map(|p| PhotoMaps::new(p, model.depth(p, params), params)).collect())
}

/// Colours `points` (a mesh's vertices with `faces`, or a cloud without) from `photos`.
///
/// `normals` must hold one normal per point when the angle factor is on (it may be empty
/// otherwise); mesh normals can come from [`mesh::vertex_normals`]. Photos that contribute to no
/// point are reported in [`ColorField::warnings`]. Runs the same code as
/// [`project_colors_streaming`] (bit-identical results); use that one when the photos do not all
/// fit in memory.
pub fn project_colors(
    points: &[[f64; 3]],
    normals: &[[f32; 3]],
    faces: Option<&[[u32; 3]]>,
    photos: &[Photo],
    params: &ProjectionParams,
) -> Result<ColorField> {
    check_inputs(points, normals, params)?;
    let model = Model::new(points, normals, faces, params)?;
    for p in photos {
        p.validate()?;
    }
    project_impl(&model, normals, photos.len(), &|i| Ok(Cow::Borrowed(&photos[i])), params).map(|(f, _)| f)
}

/// Like [`project_colors`], but photo `i` of `n_photos` comes from `get(i)` when the projection
/// reaches it: borrowed (kept by the caller) or owned (decoded for the call and dropped after,
/// as in [`project_colors_streaming`]); `get` validates what it gives. The same results.
pub fn project_colors_from<'p>(
    points: &[[f64; 3]],
    normals: &[[f32; 3]],
    faces: Option<&[[u32; 3]]>,
    n_photos: usize,
    get: &(dyn Fn(usize) -> Result<Cow<'p, Photo>> + Sync),
    params: &ProjectionParams,
) -> Result<ColorField> {
    check_inputs(points, normals, params)?;
    let model = Model::new(points, normals, faces, params)?;
    project_impl(&model, normals, n_photos, get, params).map(|(f, _)| f)
}

/// Wall and thread time of a streaming projection's stages, in seconds.
///
/// `load`, `visibility` and `weights` are summed over the threads that ran them (thread-seconds:
/// photos are prepared in parallel); `blend` and `total` are wall time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProjectionTimings {
    /// Photo loading (decoding, mask), thread-seconds.
    pub load: f64,
    /// Depth buffers (rasterisation or splatting), thread-seconds.
    pub visibility: f64,
    /// Per-pixel weight maps (depth edges, distance transforms), thread-seconds.
    pub weights: f64,
    /// Per-point visibility test, weights, sampling and accumulation (and exposure
    /// compensation), wall seconds.
    pub blend: f64,
    /// With correction: the photos' compact copies and silhouette samples, wall seconds.
    pub copies: f64,
    /// Local correction (matching, fitting, re-blending), wall seconds; 0 when off.
    pub correction: f64,
    /// The whole call, wall seconds.
    pub total: f64,
}

/// Like [`project_colors`], but the photos come one at a time from `load(i)` for i in
/// 0..`n_photos`: as many as there are rayon threads are loaded and prepared at once, added to
/// the blend in photo order, and dropped before the next ones are loaded, so peak memory holds a
/// few photos, not all of them. The result is bit-identical to [`project_colors`] on the same
/// photos, for any thread count. With exposure compensation every photo's contributions (about
/// 20 bytes per visible point) are kept, not its image. The first error (in photo order) of
/// `load` or of a photo's validation is returned.
pub fn project_colors_streaming(
    points: &[[f64; 3]],
    normals: &[[f32; 3]],
    faces: Option<&[[u32; 3]]>,
    n_photos: usize,
    load: &(dyn Fn(usize) -> Result<Photo> + Sync),
    params: &ProjectionParams,
) -> Result<ColorField> {
    project_colors_streaming_timed(points, normals, faces, n_photos, load, params).map(|(f, _)| f)
}

/// [`project_colors_streaming`] that also says where the time went.
pub fn project_colors_streaming_timed(
    points: &[[f64; 3]],
    normals: &[[f32; 3]],
    faces: Option<&[[u32; 3]]>,
    n_photos: usize,
    load: &(dyn Fn(usize) -> Result<Photo> + Sync),
    params: &ProjectionParams,
) -> Result<(ColorField, ProjectionTimings)> {
    check_inputs(points, normals, params)?;
    let model = Model::new(points, normals, faces, params)?;
    let get = |i: usize| {
        let p = load(i)?;
        p.validate()?;
        Ok(Cow::Owned(p))
    };
    project_impl(&model, normals, n_photos, &get, params)
}

/// [`project_colors_streaming_timed`] on a sample of a mesh's vertices (`points`, `normals`)
/// whose depth buffers were drawn from the whole mesh: `depth(i)` gives photo `i`'s, `tolerance`
/// is the whole mesh's depth tolerance (model units) and `border` its open border (silhouettes
/// are left out without it). The tiled colouring fits the correction's fields and the exposure
/// gains this way, on every vertex or a regular sample of them.
#[allow(clippy::too_many_arguments)]
pub fn project_sample_with_depth(
    points: &[[f64; 3]],
    normals: &[[f32; 3]],
    tolerance: f64,
    n_photos: usize,
    load: &(dyn Fn(usize) -> Result<Photo> + Sync),
    depth: &(dyn Fn(usize) -> Result<DepthBuffer> + Sync),
    border: Option<OpenBorder<'_>>,
    params: &ProjectionParams,
) -> Result<(ColorField, ProjectionTimings)> {
    check_inputs(points, normals, params)?;
    if points.is_empty() {
        return Err(Error::TooFewPoints { what: "projection".into(), found: 0, required: 1 });
    }
    crate::cloud::validate_finite(points, "projection points")?;
    let model = Model {
        points,
        normals: (normals.len() == points.len()).then_some(normals),
        faces: None,
        raster: None,
        closed: false,
        bounds: crate::cloud::bounds_of(points).expect("non-empty"),
        spacing: None,
        tolerance,
        stored_depth: Some(depth),
        border,
        partial_copies: params.correction.mode == CorrectionMode::Consensus,
    };
    let get = |i: usize| {
        let p = load(i)?;
        p.validate()?;
        Ok(Cow::Owned(p))
    };
    project_impl(&model, normals, n_photos, &get, params)
}

/// Each photo's blocks around the consensus correction's anchors in `input` (whose photos hold
/// nothing yet), inside its covered `windows`, the photos loaded again as many at once as there
/// are threads; a photo no anchor sees is not loaded.
fn partial_copies<'p>(
    input: &correction::CorrectionInput<'_>,
    windows: &[[u32; 4]],
    get: &(dyn Fn(usize) -> Result<Cow<'p, Photo>> + Sync),
    params: &CorrectionParams,
) -> Result<Vec<StoredPhoto>> {
    let sizes = params.sizes_for(input.cameras);
    let footprints = correction::consensus::anchor_footprints(input, params, sizes);
    let chunk = rayon::current_num_threads().max(1);
    let mut out = Vec::with_capacity(footprints.len());
    for start in (0..footprints.len()).step_by(chunk) {
        let end = (start + chunk).min(footprints.len());
        let copies: Vec<Result<StoredPhoto>> = (start..end)
            .into_par_iter()
            .map(|k| {
                if footprints[k].is_empty() {
                    return Ok(StoredPhoto::empty());
                }
                let photo = get(k)?;
                Ok(StoredPhoto::new_blocks(&photo.image, windows[k], sizes.top_level, &footprints[k]))
            })
            .collect();
        for c in copies {
            out.push(c?);
        }
    }
    Ok(out)
}

/// Outline pixels this close (pixels) to the projection of the scan's border are not contours.
const OPEN_BORDER_PX: f64 = 4.0;

/// The bounding box `[x0, y0, x1, y1)` of the pixels `depth` covers, grown by `margin` and
/// clamped to the image (empty when nothing is covered).
fn coverage_window(depth: &DepthBuffer, margin: u32) -> [u32; 4] {
    weights::bounding_box(&depth.depth, depth.width as usize, margin as usize, |d: f32| d.is_finite())
        .map_or([0, 0, 0, 0], |b| b.map(|v| v as u32))
}

fn check_inputs(points: &[[f64; 3]], normals: &[[f32; 3]], params: &ProjectionParams) -> Result<()> {
    params.validate()?;
    if params.use_angle && normals.len() != points.len() {
        return Err(Error::invalid_param(
            "normals",
            format!("{} normals for {} points (the angle factor needs one per point)", normals.len(), points.len()),
        ));
    }
    Ok(())
}

/// A prepared photo: the photo (borrowed or loaded), its maps, and the thread time spent.
type Prepared<'p> = (Cow<'p, Photo>, PhotoMaps, [f64; 3]);

/// The one code path of [`project_colors`] and [`project_colors_streaming`].
fn project_impl<'p>(
    model: &Model<'_>,
    normals: &[[f32; 3]],
    n_photos: usize,
    get: &(dyn Fn(usize) -> Result<Cow<'p, Photo>> + Sync),
    params: &ProjectionParams,
) -> Result<(ColorField, ProjectionTimings)> {
    let none = vec![false; n_photos];
    let (mut field, mut timings) = project_pass(model, normals, n_photos, get, params, &none)?;
    // A photo whose pose the correction found wrong is left out of blending and correction:
    // one more pass without it.
    let wrong: Vec<(usize, f64)> = field
        .correction
        .as_ref()
        .map(|c| c.photos.iter().enumerate().filter(|(_, p)| p.wrong_pose).map(|(k, p)| (k, p.disagreement)).collect())
        .unwrap_or_default();
    if wrong.is_empty() {
        return Ok((field, timings));
    }
    let mut typical: Vec<f64> =
        field.correction.as_ref().map(|c| c.photos.iter().map(|p| p.disagreement).collect()).unwrap_or_default();
    typical.sort_unstable_by(f64::total_cmp);
    let typical = typical[typical.len() / 2];
    let names: Vec<String> = (0..n_photos).map(|k| field_name(&field, k)).collect();
    let mut excluded = none;
    for &(k, _) in &wrong {
        excluded[k] = true;
    }
    let (second, t2) = project_pass(model, normals, n_photos, get, params, &excluded)?;
    field = second;
    field.warnings.retain(|w| !matches!(w, ProjectionWarning::PhotoSeesNoPoint { photo, .. } if excluded[*photo]));
    for &(k, d) in &wrong {
        field.warnings.push(ProjectionWarning::WrongPose {
            photo: k,
            name: names[k].clone(),
            disagreement: d,
            typical,
        });
        if let Some(p) = field.correction.as_mut().and_then(|c| c.photos.get_mut(k)) {
            p.wrong_pose = true;
            p.disagreement = d;
        }
    }
    timings.load += t2.load;
    timings.visibility += t2.visibility;
    timings.weights += t2.weights;
    timings.blend += t2.blend;
    timings.copies += t2.copies;
    timings.correction += t2.correction;
    timings.total += t2.total;
    Ok((field, timings))
}

/// The name of photo `k` in a projection (its camera's), or its index.
fn field_name(field: &ColorField, k: usize) -> String {
    field.photo_names.get(k).cloned().unwrap_or_else(|| format!("photo {k}"))
}

/// What `photo` (with its `maps`, camera centre `centre`) gives a point at `point` with
/// `normal` (unused without the angle factor): its weight, colour and pixel, or `None` when the
/// point faces away, is hidden or outside, or its weight is not above `params.min_weight`.
/// `tolerance` is the visibility test's depth tolerance in model units.
#[inline]
pub fn point_contribution(
    photo: &Photo,
    maps: &PhotoMaps,
    centre: [f64; 3],
    point: [f64; 3],
    normal: [f32; 3],
    tolerance: f64,
    params: &ProjectionParams,
) -> Option<(f64, [f32; 3], [f64; 2])> {
    // The angle factor first: it is cheap, and a point that faces away (about half of them)
    // then needs no projection, depth test or map lookups.
    let angle = if params.use_angle {
        let a = weights::angle_weight(normal, point, centre, params.angle_exponent, params.angle_two_sided);
        if !(a > 0.0) {
            return None;
        }
        Some(a)
    } else {
        None
    };
    let (uv, _z) = visibility::visible(&photo.camera, &maps.depth, point, tolerance)?;
    let mut w = maps.image_weight(uv, params.use_border);
    if let Some(a) = angle
        && w > 0.0
    {
        w *= a;
    }
    if !(w > params.min_weight) || !(w > 0.0) {
        return None;
    }
    Some((w, photo.image.sample(uv)?, uv))
}

/// One projection over the photos not `excluded` (those are loaded but see nothing).
fn project_pass<'p>(
    model: &Model<'_>,
    normals: &[[f32; 3]],
    n_photos: usize,
    get: &(dyn Fn(usize) -> Result<Cow<'p, Photo>> + Sync),
    params: &ProjectionParams,
    excluded: &[bool],
) -> Result<(ColorField, ProjectionTimings)> {
    let t_all = Instant::now();
    let mut timings = ProjectionTimings::default();
    let points = model.points;
    let n = points.len();
    let mut acc = vec![blend::Accumulator::default(); n];
    let mut photo_points = vec![0usize; n_photos];
    let mut names = Vec::with_capacity(n_photos);
    let compensate = params.exposure_iterations > 0;
    // Per photo, its contributions (point, weight, colour), kept only for exposure compensation.
    let mut kept: Vec<Vec<(u32, f32, [f32; 3])>> = Vec::new();
    // With correction: each point's best photos, compact copies of the photos, their cameras
    // and silhouette samples.
    let correcting = params.correction.mode != CorrectionMode::Off;
    if correcting && n_photos >= Observation::NONE as usize {
        return Err(Error::invalid_param(
            "correction",
            format!("{n_photos} photos: the local correction indexes at most {} photos", Observation::NONE - 1),
        ));
    }
    let mut observations = Observations::new(if correcting { n } else { 0 }, params.correction.per_point());
    let mut mask_warnings = Vec::new();
    let mut stored: Vec<StoredPhoto> = Vec::new();
    let mut cameras = Vec::new();
    let mut silhouettes = Vec::new();
    let mut windows = Vec::new();
    let keep_levels = correction::levels_to_keep(&params.correction);
    // Silhouettes need a mesh: its boundary edges say where the projected outline is the open
    // scan's border rather than a contour (a cloud has no such border: no silhouettes).
    let owned_edges: Vec<[u32; 2]>;
    let border = match (correcting && params.correction.silhouettes, model.border, model.faces) {
        (false, _, _) => None,
        (true, Some(b), _) => Some(b),
        (true, None, Some(f)) => {
            owned_edges = mesh::boundary_edges(f);
            Some(OpenBorder { points, edges: &owned_edges })
        }
        (true, None, None) => None,
    };
    // Prepare as many photos at once as there are threads; then add them one by one, in order,
    // and drop them before the next group is loaded.
    let chunk = rayon::current_num_threads().max(1);
    let mut start = 0;
    while start < n_photos {
        let end = (start + chunk).min(n_photos);
        let prepared: Vec<Result<Prepared<'p>>> = (start..end)
            .into_par_iter()
            .map(|i| {
                let t0 = Instant::now();
                let photo = get(i)?;
                let t1 = Instant::now();
                let depth = if excluded[i] {
                    DepthBuffer::new(photo.camera.width, photo.camera.height)
                } else {
                    model.depth_of(i, &photo, params)?
                };
                let t2 = Instant::now();
                let maps = PhotoMaps::new(&photo, depth, params);
                let t3 = Instant::now();
                let secs = [(t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64(), (t3 - t2).as_secs_f64()];
                Ok((photo, maps, secs))
            })
            .collect();
        let mut group = Vec::with_capacity(prepared.len());
        for r in prepared {
            let (photo, maps, secs) = r?;
            timings.load += secs[0];
            timings.visibility += secs[1];
            timings.weights += secs[2];
            if let Some(all_object) = photo.image.mask_without_edge() {
                mask_warnings.push(ProjectionWarning::MaskWithoutEdge {
                    photo: start + group.len(),
                    name: photo.camera.name.clone(),
                    all_object,
                });
            }
            group.push((photo, maps));
        }
        let t_blend = Instant::now();
        for (k, (photo, m)) in group.iter().enumerate() {
            let photo: &Photo = photo;
            let centre = photo.camera.centre();
            let contribution = |i: usize| {
                let normal = if params.use_angle { normals[i] } else { [0.0; 3] };
                point_contribution(photo, m, centre, points[i], normal, model.tolerance, params)
            };
            let photo_index = (start + k) as u16;
            let observation = |w: f64, uv: [f64; 2]| Observation {
                photo: photo_index,
                weight: w as f32,
                pixel: [uv[0] as f32, uv[1] as f32],
            };
            let count = if compensate {
                let list: Vec<(u32, f32, [f32; 3])> = (0..n)
                    .into_par_iter()
                    .with_min_len(1024)
                    .filter_map(|i| contribution(i).map(|(w, c, _)| (i as u32, w as f32, c)))
                    .collect();
                if correcting {
                    observations.par_slots_mut().enumerate().for_each(|(i, slots)| {
                        if let Some((w, _, uv)) = contribution(i) {
                            correction::observations::insert(slots, observation(w, uv));
                        }
                    });
                }
                let c = list.len();
                kept.push(list);
                c
            } else if correcting {
                acc.par_iter_mut()
                    .zip(observations.par_slots_mut())
                    .with_min_len(1024)
                    .enumerate()
                    .map(|(i, (a, slots))| match contribution(i) {
                        Some((w, rgb, uv)) => {
                            a.add(w, rgb, params.best_k);
                            correction::observations::insert(slots, observation(w, uv));
                            1
                        }
                        None => 0,
                    })
                    .sum()
            } else {
                acc.par_iter_mut()
                    .with_min_len(1024)
                    .enumerate()
                    .map(|(i, a)| match contribution(i) {
                        Some((w, rgb, _)) => {
                            a.add(w, rgb, params.best_k);
                            1
                        }
                        None => 0,
                    })
                    .sum()
            };
            photo_points[start + k] = count;
            names.push(photo.camera.name.clone());
        }
        timings.blend += t_blend.elapsed().as_secs_f64();
        let t_copies = Instant::now();
        if correcting {
            let copies: Vec<_> = group
                .par_iter()
                .map(|(photo, m)| {
                    let diag = (photo.image.width as f64).hypot(photo.image.height as f64);
                    let sizes = params.correction.sizes(diag);
                    let outline = match (&photo.image.mask, border) {
                        (Some(mask), Some(b)) => {
                            let band = (!b.edges.is_empty()).then(|| {
                                correction::silhouette::open_border_band(
                                    &photo.camera,
                                    b.points,
                                    b.edges,
                                    OPEN_BORDER_PX,
                                )
                            });
                            correction::silhouette::silhouette_samples(
                                &m.depth,
                                mask,
                                sizes.search_px + 2.0,
                                4000,
                                band.as_deref(),
                            )
                        }
                        _ => Default::default(),
                    };
                    // Only the part the model covers (and the correction's reach around it).
                    let reach = sizes
                        .search_px
                        .max(((sizes.half_block + CorrectionParams::TOP_RADIUS) << sizes.top_level) as f64)
                        + sizes.half_block as f64
                        + 8.0;
                    let window = coverage_window(&m.depth, reach.ceil() as u32);
                    let copy = if model.partial_copies {
                        StoredPhoto::empty()
                    } else {
                        StoredPhoto::new_window(&photo.image, &keep_levels, window)
                    };
                    (copy, outline, window)
                })
                .collect();
            for ((photo, _), (copy, outline, window)) in group.iter().zip(copies) {
                stored.push(copy);
                silhouettes.push(outline);
                cameras.push(photo.camera.clone());
                windows.push(window);
            }
        }
        timings.copies += t_copies.elapsed().as_secs_f64();
        // `group` (images and maps) is dropped here, before the next photos are loaded.
        drop(group);
        start = end;
    }
    let t_blend = Instant::now();
    let mut gains = vec![1.0f32; n_photos];
    if compensate {
        gains = blend::exposure_gains(&kept, n, params.exposure_iterations);
        for (list, &g) in kept.iter().zip(&gains) {
            for &(i, w, c) in list {
                acc[i as usize].add(w as f64, c.map(|v| v * g), params.best_k);
            }
        }
    }
    let mut field = ColorField {
        colors: Vec::with_capacity(n),
        weight_sum: Vec::with_capacity(n),
        n_photos: Vec::with_capacity(n),
        photo_points,
        photo_gains: gains,
        warnings: Vec::new(),
        displacement_px: Vec::new(),
        correction: None,
        photo_names: Vec::new(),
    };
    for a in &acc {
        let (c, w, k) = a.finish();
        field.colors.push(c);
        field.weight_sum.push(w);
        field.n_photos.push(k);
    }
    for (i, (name, &c)) in names.iter().zip(&field.photo_points).enumerate() {
        if c == 0 {
            field.warnings.push(ProjectionWarning::PhotoSeesNoPoint { photo: i, name: name.clone() });
        }
    }
    field.photo_names = names;
    field.warnings.extend(mask_warnings);
    timings.blend += t_blend.elapsed().as_secs_f64();
    if correcting {
        let t_corr = Instant::now();
        observations.finish();
        let normals = if normals.len() == n { normals } else { &[] };
        let mut input = correction::CorrectionInput {
            points,
            normals,
            cameras: &cameras,
            photos: &stored,
            observations: &observations,
            silhouettes: &silhouettes,
            gains: &field.photo_gains,
            blended: &field.colors,
        };
        let partial: Vec<StoredPhoto>;
        if model.partial_copies {
            partial = partial_copies(&input, &windows, get, &params.correction)?;
            input.photos = &partial;
        }
        let copy_bytes = input.photos.iter().map(StoredPhoto::bytes).sum();
        let c = correction::correct(&input, &params.correction)?;
        let blended = std::mem::take(&mut field.colors);
        field.colors = blended
            .iter()
            .zip(&c.colors)
            .zip(&field.n_photos)
            .map(|((b, c), &k)| if k > 0 { *c } else { *b })
            .collect();
        field.displacement_px = c.displacement_px;
        field.correction = Some(CorrectionSummary {
            mode: params.correction.mode,
            fields: c.fields,
            matches: c.matches,
            silhouette_samples: c.silhouette_samples,
            sizes: c.sizes,
            blended,
            timings: c.timings,
            photos: c.photos,
            copy_bytes,
        });
        timings.correction = t_corr.elapsed().as_secs_f64();
    }
    timings.total = t_all.elapsed().as_secs_f64();
    Ok((field, timings))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, Distortion, Intrinsics, Pose};

    /// A bumpy 60 × 60 grid in z ≈ 0 and `n` cameras above it with noisy images.
    type Scene = (Vec<[f64; 3]>, Vec<[u32; 3]>, Vec<[f32; 3]>, Vec<Photo>);

    fn scene(n: usize) -> Scene {
        let m = 60;
        let mut points = Vec::new();
        for j in 0..m {
            for i in 0..m {
                let (x, y) = (i as f64 / (m - 1) as f64 - 0.5, j as f64 / (m - 1) as f64 - 0.5);
                points.push([x, y, 0.05 * (7.0 * x).sin() * (5.0 * y).cos()]);
            }
        }
        let mut faces = Vec::new();
        for j in 0..m - 1 {
            for i in 0..m - 1 {
                let id = |a: usize, b: usize| (b * m + a) as u32;
                faces.push([id(i, j), id(i + 1, j), id(i, j + 1)]);
                faces.push([id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let normals = mesh::vertex_normals(&points, &faces);
        let mut rng = crate::synthetic::Rng::new(7);
        let photos = (0..n)
            .map(|k| {
                let a = k as f64 * 1.3;
                let centre = [0.6 * a.cos(), 0.6 * a.sin(), 1.2];
                let (w, h) = (80, 60);
                let cam = Camera::new(
                    format!("p{k}"),
                    w,
                    h,
                    Intrinsics::centred(70.0, w, h),
                    Distortion::None,
                    Pose::look_at(centre, [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
                )
                .unwrap();
                let mut img = PhotoImage::new(w, h);
                let photo::Pixels::F32(values) = &mut img.pixels else { unreachable!("a new image is f32") };
                for v in values.iter_mut() {
                    *v = rng.uniform() as f32;
                }
                if k % 2 == 1 {
                    img.mask = Some((0..w * h).map(|i| if i % w < w - 10 { 255 } else { 0 }).collect());
                }
                Photo::new(cam, img).unwrap()
            })
            .collect();
        (points, faces, normals, photos)
    }

    #[test]
    fn streaming_is_bit_identical_for_any_thread_count() {
        let (points, faces, normals, photos) = scene(5);
        for params in [
            ProjectionParams::default(),
            ProjectionParams { best_k: 2, ..Default::default() },
            ProjectionParams { exposure_iterations: 2, ..Default::default() },
        ] {
            let reference = project_colors(&points, &normals, Some(&faces), &photos, &params).unwrap();
            assert!(reference.coloured() > 1000);
            for threads in [1, 2, 3] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let (a, b) = pool.install(|| {
                    let a = project_colors(&points, &normals, Some(&faces), &photos, &params).unwrap();
                    let load = |i: usize| Ok(photos[i].clone());
                    let b = project_colors_streaming(&points, &normals, Some(&faces), photos.len(), &load, &params)
                        .unwrap();
                    (a, b)
                });
                assert_eq!(a, reference, "{threads} threads");
                assert_eq!(b, reference, "{threads} threads, streaming");
            }
        }
    }

    #[test]
    fn closed_meshes_cull_back_faces_only_from_outside() {
        // A cube of side 2, faces counter-clockwise seen from outside.
        let points: Vec<[f64; 3]> = (0..8)
            .map(|i| {
                [
                    if i & 1 == 1 { 1.0 } else { -1.0 },
                    if i & 2 == 2 { 1.0 } else { -1.0 },
                    if i & 4 == 4 { 1.0 } else { -1.0 },
                ]
            })
            .collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let faces: Vec<[u32; 3]> = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        assert!(mesh::is_closed_outward(&points, &faces));
        let params = ProjectionParams { use_angle: false, ..Default::default() };
        let photo = |centre: [f64; 3], target: [f64; 3]| {
            let cam = Camera::new(
                "c",
                64,
                48,
                Intrinsics::centred(30.0, 64, 48),
                Distortion::None,
                Pose::look_at(centre, target, [0.0, 0.0, 1.0]),
            )
            .unwrap();
            Photo::new(cam, PhotoImage::new(64, 48)).unwrap()
        };
        // Inside the cube every face is turned away; without the bounds check nothing would be
        // drawn and the walls would look transparent.
        let inside = photo([0.2, 0.1, 0.0], [1.0, 0.1, 0.0]);
        let maps = photo_maps(&points, &[], Some(&faces), std::slice::from_ref(&inside), &params).unwrap();
        assert_eq!(maps[0].depth.covered(), 64 * 48);
        assert_eq!(maps[0].depth, DepthBuffer::rasterise_mesh(&inside.camera, &points, &faces));
        let outside = photo([4.0, 3.0, 2.0], [0.0, 0.0, 0.0]);
        let maps = photo_maps(&points, &[], Some(&faces), std::slice::from_ref(&outside), &params).unwrap();
        assert!(maps[0].depth.covered() > 200);
        assert_eq!(maps[0].depth, DepthBuffer::rasterise_mesh(&outside.camera, &points, &faces));
    }

    #[test]
    fn streaming_reports_the_first_failing_photo() {
        let (points, faces, normals, photos) = scene(4);
        let load = |i: usize| {
            if i >= 2 { Err(Error::invalid_param("photo", format!("cannot load {i}"))) } else { Ok(photos[i].clone()) }
        };
        let params = ProjectionParams::default();
        let err = project_colors_streaming(&points, &normals, Some(&faces), 4, &load, &params).unwrap_err();
        assert!(err.to_string().contains("cannot load 2"), "{err}");
        let bad = |i: usize| {
            let mut p = photos[i].clone();
            if let photo::Pixels::F32(values) = &mut p.image.pixels {
                values.pop();
            }
            Ok(p)
        };
        assert!(project_colors_streaming(&points, &normals, Some(&faces), 4, &bad, &params).is_err());
    }
}
