//! The engine's second entry point: colours arbitrary surface samples (a tile's vertices, the
//! texels of a texture atlas) with a colouring already fitted elsewhere (on the whole scan, in
//! memory or by the tile plan): the exposure gains, the consensus correction's per-photo fields
//! and the photos left out for a wrong pose are applied, never estimated again.
//!
//! It runs the one blend of [`crate::projection::blend_pass`] (visibility from given depth
//! buffers, weights, photo order) and the one re-blend at corrected pixels
//! ([`crate::correction::consensus::apply_fitted`]) that the in-memory path runs after its own
//! fit, so a scan whose fit saw every vertex gets the same bytes both ways.

use std::sync::Mutex;

use rayon::prelude::*;

use super::{ColorField, validated};
use crate::camera::Camera;
use crate::correction::{self, CorrectionInput, CorrectionMode, PhotoCorrection, ResolvedSizes, StoredPhoto};
use crate::error::{Error, Result};
use crate::projection::facing::FacingTiles;
use crate::projection::{
    DepthBuffer, PassExtras, Photo, PhotoMaps, PixelBox, ProjectionParams, Scene, blend_pass, check_inputs, weights,
};

/// What a colouring decided once for the whole scan, applied as it is to any batch of its
/// surface samples.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FittedColouring {
    /// Per photo, its exposure gain (all 1 without compensation; used only when the parameters
    /// compensate exposure).
    pub gains: Vec<f32>,
    /// Consensus correction: per photo, its fields and verdicts (empty without).
    pub photos: Vec<PhotoCorrection>,
    /// The correction's sizes (search limit, block) the fields were fitted with.
    pub sizes: Option<ResolvedSizes>,
    /// Per photo, left out of blending and correction (its pose was found wrong).
    pub excluded: Vec<bool>,
}

impl FittedColouring {
    /// Nothing fitted: gains 1, no fields, no photo left out.
    pub fn none(n_photos: usize) -> FittedColouring {
        FittedColouring { gains: vec![1.0; n_photos], photos: Vec::new(), sizes: None, excluded: vec![false; n_photos] }
    }

    /// What a colouring of the whole scan ([`crate::fusion::project_colors`] and its twins)
    /// fitted: its gains, its consensus fields and the photos it left out.
    pub fn of_field(field: &ColorField) -> FittedColouring {
        let consensus = field.correction.as_ref().filter(|c| c.mode == CorrectionMode::Consensus);
        let photos = consensus.map(|c| c.photos.clone()).unwrap_or_default();
        let excluded = (0..field.photo_gains.len()).map(|k| photos.get(k).is_some_and(|p| p.wrong_pose)).collect();
        FittedColouring { gains: field.photo_gains.clone(), photos, sizes: consensus.map(|c| c.sizes), excluded }
    }

    /// Checks it is a fit of `n_photos` photos that `params` can apply.
    fn check(&self, n_photos: usize, params: &ProjectionParams) -> Result<()> {
        if self.gains.len() != n_photos || self.excluded.len() != n_photos {
            return Err(Error::invalid_param(
                "fit",
                format!("{} gains and {} exclusions for {n_photos} photos", self.gains.len(), self.excluded.len()),
            ));
        }
        if let Some((k, g)) = self.gains.iter().enumerate().find(|(_, g)| !(g.is_finite() && **g > 0.0)) {
            return Err(Error::invalid_param("fit", format!("photo {k}: gain {g} is not positive and finite")));
        }
        if params.correction.mode == CorrectionMode::Consensus {
            if self.photos.len() != n_photos {
                return Err(Error::invalid_param(
                    "fit",
                    format!(
                        "the consensus correction needs fitted fields for {n_photos} photos, got {}",
                        self.photos.len()
                    ),
                ));
            }
            if self.sizes.is_none() {
                return Err(Error::invalid_param("fit", "the consensus correction's sizes are missing"));
            }
        }
        Ok(())
    }

    /// The search limit photo `k`'s fields move it within, pixels (the common one without
    /// fields).
    fn limit_px(&self, k: usize, params: &ProjectionParams, camera: &Camera) -> f64 {
        match (self.photos.get(k), self.sizes) {
            (Some(p), Some(sizes)) => p.limit_px(sizes),
            _ => {
                let diag = (camera.width as f64).hypot(camera.height as f64);
                params.correction.sizes(diag).search_px
            }
        }
    }
}

/// Surface samples to colour: positions in the model's frame and their unit normals (one per
/// point; may be empty when the angle factor is off).
#[derive(Debug, Clone, Copy)]
pub struct SurfaceSamples<'a> {
    pub points: &'a [[f64; 3]],
    pub normals: &'a [[f32; 3]],
}

/// Where the photos come from: photo `k`'s camera, its image (loaded when the colouring reaches
/// it, dropped after), and its depth buffer drawn from the *whole* model (so a sample is hidden
/// by the parts of the model not being coloured).
pub struct PhotoSource<'a> {
    /// One per photo, in photo order (the fit's order).
    pub cameras: &'a [Camera],
    /// Photo `k` (its camera `cameras[k]`), loaded; called only for photos that see a sample.
    pub load: &'a (dyn Fn(usize) -> Result<Photo> + Sync),
    /// Photo `k`'s depth buffer of the whole model.
    pub depth: &'a (dyn Fn(usize) -> Result<DepthBuffer> + Sync),
    /// The whole model's visibility tolerance, model units.
    pub tolerance: f64,
    /// Called with (photos added, photos that see a sample).
    pub progress: Option<&'a (dyn Fn(usize, usize) + Sync)>,
}

/// Colours `samples` from the photos of `source` with the colouring `fit` (exposure gains,
/// consensus fields, photos left out), as the in-memory path colours a scan after its own fit:
/// the same blend (each sample's photos added in photo order, with the given depth buffers
/// and tolerance), then, with a correction, each sample re-blended from its best photos at
/// their corrected pixels (the paper's per-point correction runs on the samples as it is).
///
/// Photos stream: as many as there are rayon threads are loaded at once and dropped after
/// they are added; a photo no sample projects into facing it, or one `fit` leaves out, is not
/// loaded (nor its depth buffer asked for).
/// With a correction each photo's window around the pixels the samples reach (the search
/// limit and a block beyond) is kept at full resolution until the end. The result does not
/// depend on the thread count. [`ColorField::correction`] stays `None` (nothing is fitted).
pub fn colour_points_with_fit(
    samples: SurfaceSamples<'_>,
    source: &PhotoSource<'_>,
    fit: &FittedColouring,
    params: &ProjectionParams,
) -> Result<ColorField> {
    let SurfaceSamples { points, normals } = samples;
    check_inputs(points, normals, params)?;
    let cameras = source.cameras;
    let n_photos = cameras.len();
    fit.check(n_photos, params)?;
    let scene = Scene::with_stored_depth(points, normals, source.tolerance, source.depth)?;
    let correcting = params.correction.mode != CorrectionMode::Off;
    let skip: Vec<bool> =
        cameras.par_iter().enumerate().map(|(k, c)| fit.excluded[k] || !sees(c, points, normals, params)).collect();
    // Samples in spatial runs (a texture's charts) skip the runs turned away from a photo.
    let facing = FacingTiles::new(points, normals, params);
    let stored: Vec<Mutex<StoredPhoto>> = (0..n_photos).map(|_| Mutex::new(StoredPhoto::empty())).collect();
    let keep = |k: usize, photo: &Photo, _: &PhotoMaps, pixels: Option<PixelBox>| -> Result<()> {
        if let Some(b) = pixels.filter(|b| b[0] <= b[2]) {
            let window = reach_window(photo, b, fit.limit_px(k, params, &cameras[k]), params);
            *stored[k].lock().unwrap_or_else(|e| e.into_inner()) = StoredPhoto::new_window(&photo.image, &[], window);
        }
        Ok(())
    };
    let extras = PassExtras {
        best_photos: if correcting { params.correction.per_point() } else { 0 },
        on_photo: correcting.then_some(&keep as _),
        pixel_boxes: correcting,
        gains: Some(&fit.gains),
        skip: Some((&skip, cameras)),
        progress: source.progress,
        facing: facing.as_ref(),
    };
    let get = |k: usize| validated(source.load, k);
    let none = vec![false; n_photos];
    let (blend, observations, _) = blend_pass(&scene, normals, n_photos, &get, params, &none, &extras)?;
    let mut field: ColorField = blend.into();
    if !correcting {
        return Ok(field);
    }
    let stored: Vec<StoredPhoto> =
        stored.into_iter().map(|m| m.into_inner().unwrap_or_else(|e| e.into_inner())).collect();
    let normals = if normals.len() == points.len() { normals } else { &[] };
    let input = CorrectionInput {
        points,
        normals,
        cameras,
        photos: &stored,
        observations: &observations,
        silhouettes: &[],
        gains: &field.photo_gains,
        blended: &field.colors,
    };
    let (corrected, displacement) = match (params.correction.mode, fit.sizes) {
        (CorrectionMode::Consensus, Some(sizes)) => correction::consensus::apply_fitted(&input, &fit.photos, sizes),
        _ => {
            let c = correction::correct(&input, &params.correction)?;
            (c.colors, c.displacement_px)
        }
    };
    drop(stored);
    field.apply_corrected(corrected, displacement);
    Ok(field)
}

/// Whether any of `points` can take colour from the camera: it projects into the image and,
/// with the angle factor, faces the camera (a point turned away gets no weight in
/// [`crate::projection::point_contribution`], which tests the same angle first). A photo behind
/// every sample of a batch (a batch of one side of the model) is then not loaded at all.
fn sees(camera: &Camera, points: &[[f64; 3]], normals: &[[f32; 3]], params: &ProjectionParams) -> bool {
    let (w, h) = (camera.width as f64, camera.height as f64);
    let centre = camera.centre();
    let facing = |i: usize| {
        !params.use_angle
            || weights::angle_weight(normals[i], points[i], centre, params.angle_exponent, params.angle_two_sided) > 0.0
    };
    (0..points.len())
        .into_par_iter()
        .with_min_len(4096)
        .any(|i| facing(i) && camera.project(points[i]).is_some_and(|[u, v]| u >= 0.0 && v >= 0.0 && u < w && v < h))
}

/// The window `[x0, y0, x1, y1)` of `photo` the correction may read for samples seen at the
/// pixels `bbox`: the box grown by the photo's search limit `limit_px`, a block and the
/// sampling's margin (as the in-memory path grows the model's coverage).
fn reach_window(photo: &Photo, bbox: PixelBox, limit_px: f64, params: &ProjectionParams) -> [u32; 4] {
    let diag = (photo.image.width as f64).hypot(photo.image.height as f64);
    let sizes = params.correction.sizes(diag);
    let reach = limit_px.max(sizes.search_px) + sizes.half_block as f64 + 8.0;
    let clamp = |v: f64, hi: u32| v.clamp(0.0, hi as f64) as u32;
    let (w, h) = (photo.image.width, photo.image.height);
    [
        clamp((bbox[0] - reach).floor(), w),
        clamp((bbox[1] - reach).floor(), h),
        clamp((bbox[2] + reach).ceil() + 1.0, w),
        clamp((bbox[3] + reach).ceil() + 1.0, h),
    ]
}
