//! The colouring job: blend the photos ([`crate::projection`]), correct what misregistration
//! left ([`crate::correction`]), re-blend, and leave out a photo whose pose the correction found
//! wrong. The stages below know nothing of the correction: the blend keeps each point's best
//! photos when asked and hands each prepared photo to this job, which keeps what the correction
//! reads of it (its covered window, its silhouette samples).

mod fitted;

pub use fitted::{FittedColouring, PhotoSource, SurfaceSamples, colour_points_with_fit};

use std::borrow::Cow;
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;

use crate::camera::Camera;
use crate::correction::{self, CorrectionMode, CorrectionParams, CorrectionSummary, Silhouette, StoredPhoto};
use crate::error::{Error, Result};
use crate::projection::blend::Blend;
use crate::projection::{
    DepthBuffer, PassExtras, Photo, PhotoMaps, PixelBox, ProjectionParams, ProjectionTimings, ProjectionWarning, Scene,
    blend_pass, check_inputs, weights,
};

/// Per-point colours of the whole job: the blend's, corrected when the correction ran.
///
/// It holds the [`Blend`] (colours, weights, photo counts, per-photo figures, warnings) and adds
/// what the correction did; the blend's fields read through it (`field.colors`, `field.n_photos`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ColorField {
    /// The blend, its colours replaced by the corrected ones where the correction ran and some
    /// photo saw the point.
    pub blend: Blend,
    /// With local correction: per point, the weighted mean displacement applied (pixels);
    /// empty without.
    pub displacement_px: Vec<f32>,
    /// With local correction: what it did (fields per photo, matches); `None` without.
    pub correction: Option<CorrectionSummary>,
}

impl From<Blend> for ColorField {
    fn from(blend: Blend) -> Self {
        ColorField { blend, displacement_px: Vec::new(), correction: None }
    }
}

impl std::ops::Deref for ColorField {
    type Target = Blend;

    fn deref(&self) -> &Blend {
        &self.blend
    }
}

impl std::ops::DerefMut for ColorField {
    fn deref_mut(&mut self) -> &mut Blend {
        &mut self.blend
    }
}

impl ColorField {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.colors.len()
    }

    /// True for no points.
    pub fn is_empty(&self) -> bool {
        self.colors.is_empty()
    }

    /// Number of points at least one photo coloured.
    pub fn coloured(&self) -> usize {
        self.n_photos.iter().filter(|&&n| n > 0).count()
    }

    /// The mean displacement the local correction applied over the points some photo sees,
    /// pixels (0 without correction).
    pub fn mean_displacement_px(&self) -> f64 {
        let seen = self.coloured();
        if self.displacement_px.len() != self.len() || seen == 0 {
            return 0.0;
        }
        let sum: f64 =
            self.displacement_px.iter().zip(&self.n_photos).filter(|(_, k)| **k > 0).map(|(d, _)| *d as f64).sum();
        sum / seen as f64
    }

    /// Replaces the blend's colours by the correction's `corrected` where some photo saw the
    /// point (keeping the blend's elsewhere) and records the `displacement_px` applied; returns
    /// the blend's colours.
    fn apply_corrected(&mut self, corrected: Vec<[f32; 3]>, displacement_px: Vec<f32>) -> Vec<[f32; 3]> {
        let blended = std::mem::take(&mut self.colors);
        self.colors =
            blended.iter().zip(corrected).zip(&self.n_photos).map(|((b, c), &k)| if k > 0 { c } else { *b }).collect();
        self.displacement_px = displacement_px;
        blended
    }

    /// Colours as 8-bit (rounded, clamped); `fallback` where no photo contributed.
    pub fn to_rgb8(&self, fallback: [u8; 3]) -> Vec<[u8; 3]> {
        crate::projection::blend::to_rgb8(&self.colors, &self.n_photos, fallback)
    }

    /// Colours as 16-bit (rounded, clamped); `fallback` where no photo contributed.
    pub fn to_rgb16(&self, fallback: [u16; 3]) -> Vec<[u16; 3]> {
        crate::projection::blend::to_rgb16(&self.colors, &self.n_photos, fallback)
    }
}

/// The boundary edges of a mesh (edges of one face only) with the positions they index.
#[derive(Debug, Clone, Copy)]
pub struct OpenBorder<'a> {
    pub points: &'a [[f64; 3]],
    pub edges: &'a [[u32; 2]],
}

/// Colours `points` (a mesh's vertices with `faces`, or a cloud without) from `photos`.
///
/// `normals` must hold one normal per point when the angle factor is on (it may be empty
/// otherwise); mesh normals can come from [`crate::projection::mesh::vertex_normals`]. Photos
/// that contribute to no point are reported in [`ColorField::warnings`]. Runs the same code as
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
    let scene = Scene::new(points, normals, faces, params)?;
    for p in photos {
        p.validate()?;
    }
    let job = Job { scene: &scene, border: None, partial_copies: false };
    job.run(normals, photos.len(), &|i| Ok(Cow::Borrowed(&photos[i])), params).map(|(f, _)| f)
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
    let scene = Scene::new(points, normals, faces, params)?;
    let job = Job { scene: &scene, border: None, partial_copies: false };
    job.run(normals, n_photos, get, params).map(|(f, _)| f)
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
    let scene = Scene::new(points, normals, faces, params)?;
    let get = |i: usize| validated(load, i);
    Job { scene: &scene, border: None, partial_copies: false }.run(normals, n_photos, &get, params)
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
    let scene = Scene::with_stored_depth(points, normals, tolerance, depth)?;
    let get = |i: usize| validated(load, i);
    // The fit needs the fields, not the sample's colours: the consensus keeps only the blocks
    // of each photo around its anchors (loaded again once they are known).
    let job = Job { scene: &scene, border, partial_copies: params.correction.mode == CorrectionMode::Consensus };
    job.run(normals, n_photos, &get, params)
}

/// Photo `i` from `load`, validated, owned for the pass.
fn validated(load: &(dyn Fn(usize) -> Result<Photo> + Sync), i: usize) -> Result<Cow<'static, Photo>> {
    let p = load(i)?;
    p.validate()?;
    Ok(Cow::Owned(p))
}

/// One colouring: the scene, and what the correction needs besides it.
struct Job<'s, 'a> {
    scene: &'s Scene<'a>,
    /// The scan's open border when the scene's points are a sample of a mesh's vertices.
    border: Option<OpenBorder<'a>>,
    /// Keep only the blocks around the consensus correction's anchors (see
    /// [`project_sample_with_depth`]).
    partial_copies: bool,
}

/// What the correction keeps of a photo while the blend holds it.
struct PhotoKeep {
    copy: StoredPhoto,
    silhouette: Silhouette,
    window: [u32; 4],
    camera: Camera,
}

/// Outline pixels this close (pixels) to the projection of the scan's border are not contours.
const OPEN_BORDER_PX: f64 = 4.0;

impl Job<'_, '_> {
    /// Blend (and correct); a photo whose pose the correction found wrong is left out of
    /// blending and correction: one more pass without it.
    fn run<'p>(
        &self,
        normals: &[[f32; 3]],
        n_photos: usize,
        get: &(dyn Fn(usize) -> Result<Cow<'p, Photo>> + Sync),
        params: &ProjectionParams,
    ) -> Result<(ColorField, ProjectionTimings)> {
        params.correction.check_support(n_photos)?;
        let none = vec![false; n_photos];
        let (mut field, mut timings) = self.pass(normals, n_photos, get, params, &none)?;
        let wrong: Vec<(usize, f64, bool, correction::pose_check::PoseEvidence)> = field
            .correction
            .as_ref()
            .map(|c| {
                let wrong = c.photos.iter().enumerate().filter(|(_, p)| p.wrong_pose);
                wrong.map(|(k, p)| (k, p.disagreement, p.weak_support, p.pose)).collect()
            })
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
        for &(k, ..) in &wrong {
            excluded[k] = true;
        }
        let support = &params.correction.sfm_support;
        let (_, median_support) = crate::sfm_support::weakly_supported(support);
        let (second, t2) = self.pass(normals, n_photos, get, params, &excluded)?;
        field = second;
        field.warnings.retain(|w| !matches!(w, ProjectionWarning::PhotoSeesNoPoint { photo, .. } if excluded[*photo]));
        for &(k, d, weak, pose) in &wrong {
            field.warnings.push(ProjectionWarning::WrongPose {
                photo: k,
                name: names[k].clone(),
                disagreement: d,
                typical,
                weak_support: weak.then(|| [support[k], median_support]),
            });
            if let Some(p) = field.correction.as_mut().and_then(|c| c.photos.get_mut(k)) {
                p.wrong_pose = true;
                p.disagreement = d;
                p.weak_support = weak;
                // The cues that left it out (the second pass never judged it).
                p.pose = pose;
            }
        }
        timings.add(&t2);
        Ok((field, timings))
    }

    /// One blend over the photos not `excluded`, then the correction when the parameters ask.
    fn pass<'p>(
        &self,
        normals: &[[f32; 3]],
        n_photos: usize,
        get: &(dyn Fn(usize) -> Result<Cow<'p, Photo>> + Sync),
        params: &ProjectionParams,
        excluded: &[bool],
    ) -> Result<(ColorField, ProjectionTimings)> {
        if params.correction.mode == CorrectionMode::Off {
            let (blend, _, timings) =
                blend_pass(self.scene, normals, n_photos, get, params, excluded, &PassExtras::default())?;
            return Ok((blend.into(), timings));
        }
        let points = self.scene.points();
        // Silhouettes need a mesh: its boundary edges say where the projected outline is the
        // open scan's border rather than a contour (a cloud has no such border: no silhouettes).
        let owned_edges: Vec<[u32; 2]>;
        let border = match (params.correction.silhouettes, self.border, self.scene.faces()) {
            (false, _, _) => None,
            (true, Some(b), _) => Some(b),
            (true, None, Some(f)) => {
                owned_edges = crate::projection::mesh::boundary_edges(f);
                Some(OpenBorder { points, edges: &owned_edges })
            }
            (true, None, None) => None,
        };
        let keep_levels = correction::levels_to_keep(&params.correction);
        let kept: Vec<Mutex<Option<PhotoKeep>>> = (0..n_photos).map(|_| Mutex::new(None)).collect();
        let on_photo = |k: usize, photo: &Photo, maps: &PhotoMaps, _: Option<PixelBox>| -> Result<()> {
            let keep = self.keep(photo, maps, border, &keep_levels, &params.correction);
            *kept[k].lock().unwrap_or_else(|e| e.into_inner()) = Some(keep);
            Ok(())
        };
        let extras =
            PassExtras { best_photos: params.correction.per_point(), on_photo: Some(&on_photo), ..Default::default() };
        let (blend, observations, mut timings) =
            blend_pass(self.scene, normals, n_photos, get, params, excluded, &extras)?;
        let mut field: ColorField = blend.into();
        let t_corr = Instant::now();
        let mut stored = Vec::with_capacity(n_photos);
        let mut silhouettes = Vec::with_capacity(n_photos);
        let mut windows = Vec::with_capacity(n_photos);
        let mut cameras = Vec::with_capacity(n_photos);
        for (k, slot) in kept.into_iter().enumerate() {
            let keep = slot.into_inner().unwrap_or_else(|e| e.into_inner()).ok_or_else(|| {
                Error::invalid_param("correction", format!("photo {k} was not prepared by the blend"))
            })?;
            stored.push(keep.copy);
            silhouettes.push(keep.silhouette);
            windows.push(keep.window);
            cameras.push(keep.camera);
        }
        let normals = if normals.len() == points.len() { normals } else { &[] };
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
        if self.partial_copies {
            partial = partial_copies(&input, &windows, get, &params.correction)?;
            input.photos = &partial;
        }
        let copy_bytes = input.photos.iter().map(StoredPhoto::bytes).sum();
        let c = correction::correct(&input, &params.correction)?;
        let blended = field.apply_corrected(c.colors, c.displacement_px);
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
        timings.total += timings.correction;
        Ok((field, timings))
    }

    /// What the correction keeps of `photo` (with its `maps`): its silhouette samples (with a
    /// mask and a mesh), the part of it the model covers and the correction's reach around that,
    /// and its camera.
    fn keep(
        &self,
        photo: &Photo,
        maps: &PhotoMaps,
        border: Option<OpenBorder<'_>>,
        keep_levels: &[usize],
        params: &CorrectionParams,
    ) -> PhotoKeep {
        let diag = (photo.image.width as f64).hypot(photo.image.height as f64);
        let sizes = params.sizes(diag);
        let band = |b: OpenBorder<'_>| {
            (!b.edges.is_empty())
                .then(|| correction::silhouette::open_border_band(&photo.camera, b.points, b.edges, OPEN_BORDER_PX))
        };
        let silhouette = match (&photo.image.mask, border) {
            // Looked for as far as the widest search the photo may get: a photo whose search
            // widens keeps all its samples, not only those within the first limit.
            (Some(mask), Some(b)) => correction::silhouette::silhouette_samples_reaching(
                &maps.depth,
                mask,
                sizes.search_px + 2.0,
                sizes.widened_px.max(sizes.search_px) + 2.0,
                4000,
                band(b).as_deref(),
            ),
            // Without a mask, the photo's own edges across the occluding contours.
            (None, Some(b)) if params.mode == CorrectionMode::Consensus => correction::image_contour::contour_samples(
                &maps.depth,
                &photo.image,
                sizes.search_px + 2.0,
                4000,
                band(b).as_deref(),
            ),
            _ => Default::default(),
        };
        let reach = sizes.search_px.max(((sizes.half_block + CorrectionParams::TOP_RADIUS) << sizes.top_level) as f64)
            + sizes.half_block as f64
            + 8.0;
        let window = coverage_window(&maps.depth, reach.ceil() as u32);
        let copy = if self.partial_copies {
            StoredPhoto::empty()
        } else {
            StoredPhoto::new_window(&photo.image, keep_levels, window)
        };
        PhotoKeep { copy, silhouette, window, camera: photo.camera.clone() }
    }
}

/// The name of photo `k` in a projection (its camera's), or its index.
fn field_name(field: &ColorField, k: usize) -> String {
    field.photo_names.get(k).cloned().unwrap_or_else(|| format!("photo {k}"))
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

/// The bounding box `[x0, y0, x1, y1)` of the pixels `depth` covers, grown by `margin` and
/// clamped to the image (empty when nothing is covered).
fn coverage_window(depth: &DepthBuffer, margin: u32) -> [u32; 4] {
    weights::bounding_box(&depth.depth, depth.width as usize, margin as usize, |d: f32| d.is_finite())
        .map_or([0, 0, 0, 0], |b| b.map(|v| v as u32))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, Distortion, Intrinsics, Pose};
    use crate::projection::{PhotoImage, mesh, photo, photo_maps};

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
    fn fitted_colouring_of_any_batches_is_the_in_memory_colouring() {
        let (points, faces, normals, photos) = scene(5);
        let cameras: Vec<Camera> = photos.iter().map(|p| p.camera.clone()).collect();
        let diag = crate::cloud::bounds_of(&points).unwrap().diagonal();
        let consensus = CorrectionParams { mode: CorrectionMode::Consensus, ..Default::default() };
        let paper = CorrectionParams { mode: CorrectionMode::Paper, ..Default::default() };
        for params in [
            ProjectionParams::default(),
            ProjectionParams { exposure_iterations: 2, best_k: 3, ..Default::default() },
            ProjectionParams { correction: consensus, exposure_iterations: 1, ..Default::default() },
            ProjectionParams { correction: paper, ..Default::default() },
        ] {
            let memory = project_colors(&points, &normals, Some(&faces), &photos, &params).unwrap();
            let fit = FittedColouring::of_field(&memory);
            let load = |k: usize| Ok(photos[k].clone());
            let depth = |k: usize| Ok(DepthBuffer::rasterise_mesh(&cameras[k], &points, &faces));
            let source = PhotoSource {
                cameras: &cameras,
                load: &load,
                depth: &depth,
                tolerance: params.depth_tolerance * diag,
                progress: None,
            };
            // Batches of any size, in any order: each point's colour is its own.
            let mut colours = vec![[0.0f32; 3]; points.len()];
            let (mut weights, mut counts) = (vec![0.0f32; points.len()], vec![0u16; points.len()]);
            for range in [1700..points.len(), 0..1, 1..1700] {
                let samples = SurfaceSamples { points: &points[range.clone()], normals: &normals[range.clone()] };
                let part = colour_points_with_fit(samples, &source, &fit, &params).unwrap();
                colours[range.clone()].copy_from_slice(&part.colors);
                weights[range.clone()].copy_from_slice(&part.weight_sum);
                counts[range].copy_from_slice(&part.n_photos);
            }
            let mode = params.correction.mode;
            assert!(memory.coloured() > 1000, "{mode:?}");
            assert_eq!(colours, memory.colors, "{mode:?}, exposure {}", params.exposure_iterations);
            assert_eq!(weights, memory.weight_sum, "{mode:?}");
            assert_eq!(counts, memory.n_photos, "{mode:?}");
        }
    }

    #[test]
    fn fitted_colouring_refuses_a_fit_of_other_photos() {
        let (points, faces, normals, photos) = scene(3);
        let cameras: Vec<Camera> = photos.iter().map(|p| p.camera.clone()).collect();
        let load = |k: usize| Ok(photos[k].clone());
        let depth = |k: usize| Ok(DepthBuffer::rasterise_mesh(&cameras[k], &points, &faces));
        let source = PhotoSource { cameras: &cameras, load: &load, depth: &depth, tolerance: 0.01, progress: None };
        let samples = SurfaceSamples { points: &points, normals: &normals };
        let params = ProjectionParams::default();
        let err = colour_points_with_fit(samples, &source, &FittedColouring::none(2), &params).unwrap_err();
        assert!(err.to_string().contains("for 3 photos"), "{err}");
        let consensus = ProjectionParams {
            correction: CorrectionParams { mode: CorrectionMode::Consensus, ..Default::default() },
            ..Default::default()
        };
        let err = colour_points_with_fit(samples, &source, &FittedColouring::none(3), &consensus).unwrap_err();
        assert!(err.to_string().contains("fitted fields"), "{err}");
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
