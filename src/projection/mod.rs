//! Stage 3a: colour projection with masked photo blending (Callieri et al. 2008, with the fixes of
//! `algorithms.md` §2.3 and §6.3–6.4).
//!
//! Per photo: a CPU depth buffer ([`visibility`]) decides which points it sees; per visible point
//! the quality is the product of the enabled factors ([`weights`]); the point's colour is the
//! weighted mean of the photos' bilinear samples ([`blend`]). Photos are prepared in parallel,
//! points are processed in parallel, and each point accumulates its photos in input order, so the
//! result is the same for any thread count.

pub mod blend;
pub mod mesh;
pub mod photo;
pub mod visibility;
pub mod weights;

use rayon::prelude::*;

pub use blend::{ColorField, ProjectionWarning};
pub use photo::{Photo, PlanarImage};
pub use visibility::DepthBuffer;
pub use weights::PhotoMaps;

use crate::error::{Error, Result};

/// Switches and parameters of the projection. Ramp widths are fractions of the image diagonal;
/// the depth tolerance is a fraction of the model's bounding-box diagonal.
#[derive(Debug, Clone, PartialEq)]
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
        }
    }
}

impl ProjectionParams {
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
        Ok(())
    }
}

/// What every photo needs to know about the model.
struct Model<'a> {
    points: &'a [[f64; 3]],
    /// Oriented splats for clouds when there is one normal per point.
    normals: Option<&'a [[f32; 3]]>,
    faces: Option<&'a [[u32; 3]]>,
    spacing: Option<Vec<f64>>,
    tolerance: f64,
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
        let diag = crate::cloud::bounds_of(points).expect("non-empty").diagonal();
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
        Ok(Model { points, normals, faces, spacing, tolerance: params.depth_tolerance * diag })
    }

    fn depth(&self, photo: &Photo, params: &ProjectionParams) -> DepthBuffer {
        match (self.faces, &self.spacing) {
            (Some(f), _) => DepthBuffer::rasterise_mesh(&photo.camera, self.points, f),
            (None, Some(s)) => {
                DepthBuffer::splat_points(&photo.camera, self.points, self.normals, s, params.splat_radius_factor)
            }
            (None, None) => unreachable!("a cloud always has spacings"),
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
/// point are reported in [`ColorField::warnings`].
pub fn project_colors(
    points: &[[f64; 3]],
    normals: &[[f32; 3]],
    faces: Option<&[[u32; 3]]>,
    photos: &[Photo],
    params: &ProjectionParams,
) -> Result<ColorField> {
    params.validate()?;
    if params.use_angle && normals.len() != points.len() {
        return Err(Error::invalid_param(
            "normals",
            format!("{} normals for {} points (the angle factor needs one per point)", normals.len(), points.len()),
        ));
    }
    let model = Model::new(points, normals, faces, params)?;
    for p in photos {
        p.validate()?;
    }
    let n = points.len();
    let mut acc = vec![blend::Accumulator::default(); n];
    let mut photo_points = vec![0usize; photos.len()];
    let compensate = params.exposure_iterations > 0;
    // Per photo, its contributions (point, weight, colour), kept only for exposure compensation.
    let mut kept: Vec<Vec<(u32, f32, [f32; 3])>> = Vec::new();
    // Prepare as many photos at once as there are threads; then add them one by one, in order.
    let chunk = rayon::current_num_threads().max(1);
    for (ci, group) in photos.chunks(chunk).enumerate() {
        let maps: Vec<PhotoMaps> =
            group.par_iter().map(|p| PhotoMaps::new(p, model.depth(p, params), params)).collect();
        for (k, (photo, m)) in group.iter().zip(&maps).enumerate() {
            let centre = photo.camera.centre();
            let contribution = |i: usize| -> Option<(f64, [f32; 3])> {
                let (uv, _z) = visibility::visible(&photo.camera, &m.depth, points[i], model.tolerance)?;
                let mut w = m.image_weight(uv, params.use_border);
                if params.use_angle && w > 0.0 {
                    w *= weights::angle_weight(
                        normals[i],
                        points[i],
                        centre,
                        params.angle_exponent,
                        params.angle_two_sided,
                    );
                }
                if !(w > params.min_weight) || !(w > 0.0) {
                    return None;
                }
                Some((w, photo.image.sample(uv)?))
            };
            let count = if compensate {
                let list: Vec<(u32, f32, [f32; 3])> = (0..n)
                    .into_par_iter()
                    .with_min_len(1024)
                    .filter_map(|i| contribution(i).map(|(w, c)| (i as u32, w as f32, c)))
                    .collect();
                let c = list.len();
                kept.push(list);
                c
            } else {
                acc.par_iter_mut()
                    .with_min_len(1024)
                    .enumerate()
                    .map(|(i, a)| match contribution(i) {
                        Some((w, rgb)) => {
                            a.add(w, rgb, params.best_k);
                            1
                        }
                        None => 0,
                    })
                    .sum()
            };
            photo_points[ci * chunk + k] = count;
        }
    }
    let mut gains = vec![1.0f32; photos.len()];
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
    };
    for a in &acc {
        let (c, w, k) = a.finish();
        field.colors.push(c);
        field.weight_sum.push(w);
        field.n_photos.push(k);
    }
    for (i, (p, &c)) in photos.iter().zip(&field.photo_points).enumerate() {
        if c == 0 {
            field.warnings.push(ProjectionWarning::PhotoSeesNoPoint { photo: i, name: p.camera.name.clone() });
        }
    }
    Ok(field)
}
