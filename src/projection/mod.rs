//! Stage 3a: colour projection with masked photo blending (Callieri et al. 2008, with the fixes of
//! `algorithms.md` §2.3 and §6.3–6.4).
//!
//! Per photo: a CPU depth buffer ([`visibility`]) decides which points it sees; per visible point
//! the quality is the product of the enabled factors ([`weights`]); the point's colour is the
//! weighted mean of the photos' bilinear samples ([`blend`]). Photos are prepared in parallel,
//! points are processed in parallel, and each point accumulates its photos in input order, so the
//! result is the same for any thread count.

pub mod best_photos;
pub mod blend;
pub mod distance_map;
pub mod facing;
pub mod mesh;
pub mod photo;
pub mod undistort;
pub mod visibility;
pub mod weights;

use std::borrow::Cow;
use std::time::Instant;

use rayon::prelude::*;

pub use best_photos::{Observation, Observations};
pub use blend::{Blend, ProjectionWarning};
pub use photo::{Photo, PhotoImage};
pub use visibility::DepthBuffer;
pub use weights::PhotoMaps;

use crate::correction_params::CorrectionParams;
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

/// What every photo needs to know about the model: its points, how to draw a photo's depth
/// buffer of it, and the visibility test's tolerance.
pub struct Scene<'a> {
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
}

impl<'a> Scene<'a> {
    /// The scene of a mesh (`faces`) or a cloud (none), checked: points finite, faces in range,
    /// not all points equal.
    pub fn new(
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
        Ok(Scene {
            points,
            normals,
            faces,
            raster,
            closed,
            bounds,
            spacing,
            tolerance: params.depth_tolerance * diag,
            stored_depth: None,
        })
    }

    /// A sample of a mesh's vertices whose depth buffers were drawn from the whole mesh:
    /// `depth(i)` gives photo `i`'s, `tolerance` is the whole mesh's (model units).
    pub fn with_stored_depth(
        points: &'a [[f64; 3]],
        normals: &'a [[f32; 3]],
        tolerance: f64,
        depth: &'a (dyn Fn(usize) -> Result<DepthBuffer> + Sync),
    ) -> Result<Self> {
        if points.is_empty() {
            return Err(Error::TooFewPoints { what: "projection".into(), found: 0, required: 1 });
        }
        crate::cloud::validate_finite(points, "projection points")?;
        Ok(Scene {
            points,
            normals: (normals.len() == points.len()).then_some(normals),
            faces: None,
            raster: None,
            closed: false,
            bounds: crate::cloud::bounds_of(points).expect("non-empty"),
            spacing: None,
            tolerance,
            stored_depth: Some(depth),
        })
    }

    /// The points being coloured.
    pub fn points(&self) -> &'a [[f64; 3]] {
        self.points
    }

    /// The mesh's faces (`None` for a cloud, or a sample with stored depth buffers).
    pub fn faces(&self) -> Option<&'a [[u32; 3]]> {
        self.faces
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
    let scene = Scene::new(points, normals, faces, params)?;
    for p in photos {
        p.validate()?;
    }
    Ok(photos.par_iter().map(|p| PhotoMaps::new(p, scene.depth(p, params), params)).collect())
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
    /// What the caller keeps of each photo ([`PassExtras::on_photo`]: with correction, the
    /// photos' compact copies and silhouette samples), wall seconds.
    pub copies: f64,
    /// Local correction (matching, fitting, re-blending), wall seconds; 0 when off.
    pub correction: f64,
    /// The whole call, wall seconds.
    pub total: f64,
}

impl ProjectionTimings {
    /// Adds another pass's times (a second pass of the same call).
    pub fn add(&mut self, other: &ProjectionTimings) {
        self.load += other.load;
        self.visibility += other.visibility;
        self.weights += other.weights;
        self.blend += other.blend;
        self.copies += other.copies;
        self.correction += other.correction;
        self.total += other.total;
    }
}

/// Checks the parameters, and that the angle factor has a normal per point.
pub fn check_inputs(points: &[[f64; 3]], normals: &[[f32; 3]], params: &ProjectionParams) -> Result<()> {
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

/// What a stage above the blend takes from a pass besides the colours.
#[derive(Default)]
pub struct PassExtras<'a> {
    /// Keep each point's best `best_photos` photos by weight, with their pixels (0: none).
    pub best_photos: usize,
    /// Called with each photo (its index, image, maps, and with [`PassExtras::pixel_boxes`]
    /// the box of the pixels it contributed at) while the pass holds it, every photo loaded
    /// once, in parallel over the photos prepared together; its wall time is
    /// [`ProjectionTimings::copies`].
    #[allow(clippy::type_complexity)]
    pub on_photo: Option<&'a (dyn Fn(usize, &Photo, &PhotoMaps, Option<PixelBox>) -> Result<()> + Sync)>,
    /// Give [`PassExtras::on_photo`] the box of each photo's contributing pixels (with
    /// `best_photos` > 0 only).
    pub pixel_boxes: bool,
    /// Exposure gains fitted before (one per photo): each contribution is added times its
    /// photo's gain, its weight rounded to `f32` as the compensation does, and no gain is
    /// estimated. Used only with `exposure_iterations` > 0.
    pub gains: Option<&'a [f32]>,
    /// Photos not to load at all (they see nothing, get no [`PassExtras::on_photo`] call, and
    /// are named after their camera in `cameras`): `(skip, cameras)`, one of each per photo.
    pub skip: Option<(&'a [bool], &'a [crate::camera::Camera])>,
    /// Called with (photos added, photos to add) as each loaded photo is added.
    pub progress: Option<&'a (dyn Fn(usize, usize) + Sync)>,
    /// Facing bounds of the scene's points in tiles ([`facing::FacingTiles`], of these very
    /// points): a tile turned away from a photo is not tested point by point (its points would
    /// get no weight from it), the same results.
    pub facing: Option<&'a facing::FacingTiles>,
}

/// The pixels `[x0, y0, x1, y1]` (inclusive, sub-pixel) at which a photo contributed.
pub type PixelBox = [f64; 4];

/// The box of no pixel (x0 > x1).
const EMPTY_BOX: PixelBox = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];

fn union(a: PixelBox, b: PixelBox) -> PixelBox {
    [a[0].min(b[0]), a[1].min(b[1]), a[2].max(b[2]), a[3].max(b[3])]
}

/// One blend of the photos not `excluded` (those are loaded but see nothing) nor skipped
/// ([`PassExtras::skip`]: not loaded): the colours, each point's best photos when `extras` asks
/// (finished: ordered by weight), and the timings. Each point adds its photos in photo order,
/// so the result does not depend on the thread count nor on which photos were skipped as
/// seeing nothing.
pub fn blend_pass<'p>(
    scene: &Scene<'_>,
    normals: &[[f32; 3]],
    n_photos: usize,
    get: &(dyn Fn(usize) -> Result<Cow<'p, Photo>> + Sync),
    params: &ProjectionParams,
    excluded: &[bool],
    extras: &PassExtras<'_>,
) -> Result<(Blend, Observations, ProjectionTimings)> {
    let t_all = Instant::now();
    let mut timings = ProjectionTimings::default();
    let points = scene.points;
    let n = points.len();
    let mut acc = vec![blend::Accumulator::default(); n];
    let mut photo_points = vec![0usize; n_photos];
    let mut names = vec![String::new(); n_photos];
    // Gains fitted before are applied as the photos are added; otherwise, with compensation,
    // every photo's contributions (point, weight, colour) are kept to fit them.
    let fixed_gains = extras.gains.filter(|_| params.exposure_iterations > 0);
    if let Some(g) = fixed_gains
        && g.len() != n_photos
    {
        return Err(Error::invalid_param("gains", format!("{} gains for {n_photos} photos", g.len())));
    }
    let compensate = params.exposure_iterations > 0 && fixed_gains.is_none();
    let mut kept: Vec<Vec<(u32, f32, [f32; 3])>> = vec![Vec::new(); if compensate { n_photos } else { 0 }];
    let best = extras.best_photos > 0;
    if best && n_photos >= Observation::NONE as usize {
        return Err(Error::invalid_param(
            "correction",
            format!("{n_photos} photos: the local correction indexes at most {} photos", Observation::NONE - 1),
        ));
    }
    let order: Vec<usize> = match extras.skip {
        Some((skip, cameras)) => {
            if skip.len() != n_photos || cameras.len() != n_photos {
                return Err(Error::invalid_param("skip", format!("not one per photo of {n_photos}")));
            }
            for (k, c) in cameras.iter().enumerate().filter(|(k, _)| skip[*k]) {
                names[k] = c.name.clone();
            }
            (0..n_photos).filter(|&k| !skip[k]).collect()
        }
        None => (0..n_photos).collect(),
    };
    if let Some(f) = extras.facing
        && f.len() != n.div_ceil(facing::FacingTiles::TILE)
    {
        return Err(Error::invalid_param("facing", format!("{} tiles for {n} points", f.len())));
    }
    let mut observations = Observations::new(if best { n } else { 0 }, extras.best_photos.max(1));
    let mut mask_warnings = Vec::new();
    let mut added = 0;
    if let Some(progress) = extras.progress {
        progress(0, order.len());
    }
    // Prepare as many photos at once as there are threads; then add them one by one, in order,
    // and drop them before the next group is loaded.
    let chunk = rayon::current_num_threads().max(1);
    for group_ids in order.chunks(chunk) {
        let prepared: Vec<Result<Prepared<'p>>> = group_ids
            .par_iter()
            .map(|&i| {
                let t0 = Instant::now();
                let photo = get(i)?;
                let t1 = Instant::now();
                let depth = if excluded[i] {
                    DepthBuffer::new(photo.camera.width, photo.camera.height)
                } else {
                    scene.depth_of(i, &photo, params)?
                };
                let t2 = Instant::now();
                let maps = PhotoMaps::new(&photo, depth, params);
                let t3 = Instant::now();
                let secs = [(t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64(), (t3 - t2).as_secs_f64()];
                Ok((photo, maps, secs))
            })
            .collect();
        let mut group = Vec::with_capacity(prepared.len());
        for (&i, r) in group_ids.iter().zip(prepared) {
            let (photo, maps, secs) = r?;
            timings.load += secs[0];
            timings.visibility += secs[1];
            timings.weights += secs[2];
            if let Some(all_object) = photo.image.mask_without_edge() {
                mask_warnings.push(ProjectionWarning::MaskWithoutEdge {
                    photo: i,
                    name: photo.camera.name.clone(),
                    all_object,
                });
            }
            group.push((photo, maps, None));
        }
        let t_blend = Instant::now();
        for (&photo_index, (photo, m, pixel_box)) in group_ids.iter().zip(group.iter_mut()) {
            let photo: &Photo = photo;
            let centre = photo.camera.centre();
            let facing = extras.facing.map(|f| (f, f.facing(centre)));
            let contribution = |i: usize| {
                if let Some((f, tiles)) = &facing
                    && !tiles[f.tile_of(i)]
                {
                    return None;
                }
                let normal = if params.use_angle { normals[i] } else { [0.0; 3] };
                point_contribution(photo, m, centre, points[i], normal, scene.tolerance, params)
            };
            let observation = |w: f64, uv: [f64; 2]| Observation {
                photo: photo_index as u16,
                weight: w as f32,
                pixel: [uv[0] as f32, uv[1] as f32],
                edge_px: Observation::edge_px_of(m.edge_distance.as_ref().map(|e| e.sample(uv))),
            };
            let gain = fixed_gains.map(|g| g[photo_index]);
            // With gains the weight is kept as f32 and the colour multiplied by the gain, as
            // the compensation adds its kept contributions.
            let add = |a: &mut blend::Accumulator, w: f64, rgb: [f32; 3]| match gain {
                None => a.add(w, rgb, params.best_k),
                Some(g) => a.add(w as f32 as f64, rgb.map(|v| v * g), params.best_k),
            };
            let count = if compensate {
                let list: Vec<(u32, f32, [f32; 3])> = (0..n)
                    .into_par_iter()
                    .with_min_len(1024)
                    .filter_map(|i| contribution(i).map(|(w, c, _)| (i as u32, w as f32, c)))
                    .collect();
                if best {
                    observations.par_slots_mut().enumerate().for_each(|(i, slots)| {
                        if let Some((w, _, uv)) = contribution(i) {
                            best_photos::insert(slots, observation(w, uv));
                        }
                    });
                }
                let c = list.len();
                kept[photo_index] = list;
                c
            } else if best && extras.pixel_boxes {
                let (count, bbox) = acc
                    .par_iter_mut()
                    .zip(observations.par_slots_mut())
                    .with_min_len(1024)
                    .enumerate()
                    .map(|(i, (a, slots))| match contribution(i) {
                        Some((w, rgb, uv)) => {
                            add(a, w, rgb);
                            best_photos::insert(slots, observation(w, uv));
                            (1, [uv[0], uv[1], uv[0], uv[1]])
                        }
                        None => (0, EMPTY_BOX),
                    })
                    .reduce(|| (0, EMPTY_BOX), |x, y| (x.0 + y.0, union(x.1, y.1)));
                *pixel_box = Some(bbox);
                count
            } else if best {
                acc.par_iter_mut()
                    .zip(observations.par_slots_mut())
                    .with_min_len(1024)
                    .enumerate()
                    .map(|(i, (a, slots))| match contribution(i) {
                        Some((w, rgb, uv)) => {
                            add(a, w, rgb);
                            best_photos::insert(slots, observation(w, uv));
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
                            add(a, w, rgb);
                            1
                        }
                        None => 0,
                    })
                    .sum()
            };
            photo_points[photo_index] = count;
            names[photo_index] = photo.camera.name.clone();
            added += 1;
            if let Some(progress) = extras.progress {
                progress(added, order.len());
            }
        }
        timings.blend += t_blend.elapsed().as_secs_f64();
        if let Some(on_photo) = extras.on_photo {
            let t_copies = Instant::now();
            group_ids
                .par_iter()
                .zip(group.par_iter())
                .map(|(&k, (photo, m, pixel_box))| on_photo(k, photo, m, *pixel_box))
                .collect::<Vec<Result<()>>>()
                .into_iter()
                .collect::<Result<Vec<()>>>()?;
            timings.copies += t_copies.elapsed().as_secs_f64();
        }
        // `group` (images and maps) is dropped here, before the next photos are loaded.
        drop(group);
    }
    let t_blend = Instant::now();
    let mut gains = fixed_gains.map_or_else(|| vec![1.0f32; n_photos], <[f32]>::to_vec);
    if compensate {
        gains = blend::exposure_gains(&kept, n, params.exposure_iterations);
        for (list, &g) in kept.iter().zip(&gains) {
            for &(i, w, c) in list {
                acc[i as usize].add(w as f64, c.map(|v| v * g), params.best_k);
            }
        }
    }
    let mut field = Blend {
        colors: Vec::with_capacity(n),
        weight_sum: Vec::with_capacity(n),
        n_photos: Vec::with_capacity(n),
        photo_points,
        photo_gains: gains,
        warnings: Vec::new(),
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
    if best {
        observations.finish();
    }
    timings.blend += t_blend.elapsed().as_secs_f64();
    timings.total = t_all.elapsed().as_secs_f64();
    Ok((field, observations, timings))
}
