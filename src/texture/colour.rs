//! The textured colouring job: the scan's vertices coloured as `colorize` colours them (its fit
//! made on every vertex), then a texture atlas on the scan's mesh (or a simplification of it)
//! whose texels are coloured by the same engine with that fit: a texel is a surface point like
//! a vertex, so one at a vertex's position gets that vertex's colour.
//!
//! Photos are decoded once per batch of texels that sees them; decoded photos and the texture
//! mesh's depth buffers are kept between batches while they fit their memory budgets
//! ([`TexturedOptions::photo_cache_bytes`], [`TexturedOptions::depth_cache_bytes`]), so with
//! the defaults each photo is decoded once for the vertices and once for the texture and its
//! depth buffer drawn once.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use super::{TextureParams, TextureStats, build, simplify};
use crate::camera::Camera;
use crate::colorize::{ColorizeInputs, PhotoFiles, colorize_streaming, params_for};
use crate::error::{Error, Result};
use crate::fusion::{ColorField, FittedColouring, PhotoSource, SurfaceSamples, colour_points_with_fit};
use crate::io::ply::PlyData;
use crate::io::textured_mesh::TexturedMesh;
use crate::projection::mesh::SpatialMesh;
use crate::projection::photo::Pixels;
use crate::projection::{DepthBuffer, Photo, ProjectionParams};

/// How the textured job builds its texture mesh and what it keeps in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct TexturedOptions {
    pub texture: TextureParams,
    /// Simplify the scan's mesh to about this many faces first (`None`: the mesh as it is).
    pub simplify_faces: Option<usize>,
    /// Decoded photos kept between texel batches, at most this many bytes (beyond it a photo is
    /// decoded again for each batch that sees it).
    pub photo_cache_bytes: u64,
    /// Depth buffers of the texture mesh kept between batches, at most this many bytes (beyond
    /// it a photo's buffer is drawn again for each batch).
    pub depth_cache_bytes: u64,
}

impl Default for TexturedOptions {
    fn default() -> Self {
        TexturedOptions {
            texture: TextureParams::default(),
            simplify_faces: None,
            photo_cache_bytes: 1536 << 20,
            depth_cache_bytes: 1 << 30,
        }
    }
}

/// What the textured job made.
#[derive(Debug, Clone)]
pub struct TexturedColouring {
    /// The coloured scan, as `colorize` writes it.
    pub scan: PlyData,
    /// The scan's colour field (its fit is the texture's).
    pub field: ColorField,
    /// The textured mesh (the scan's mesh, or its simplification).
    pub mesh: TexturedMesh,
    pub stats: TextureStats,
    /// meshoptimizer's relative error when the mesh was simplified.
    pub simplify_error: Option<f32>,
    /// Photo decodes for the texture (the vertex pass decodes each photo once besides).
    pub texture_photo_decodes: usize,
    /// Depth buffers drawn from the texture mesh.
    pub depth_renders: usize,
    /// Wall seconds of the vertex colouring and of the texture (charts to fills).
    pub vertex_seconds: f64,
    pub texture_seconds: f64,
}

/// Colours `inputs`' scan as [`colorize_streaming`] does, then builds its texture: the mesh (or
/// its simplification to `options.simplify_faces`) charted, packed and each texel coloured by
/// [`colour_points_with_fit`] with the scan's fit ([`FittedColouring::of_field`]) and depth
/// buffers drawn from the texture mesh, with the visibility tolerance of the scan. A scan
/// without faces is refused (a texture needs triangles). `progress(done, total)` counts the
/// vertex pass's photos.
pub fn colorize_textured(
    inputs: &ColorizeInputs,
    params: &ProjectionParams,
    depth16: bool,
    options: &TexturedOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<TexturedColouring> {
    if inputs.scan.faces.is_empty() {
        return Err(Error::invalid_param(
            "scan",
            format!(
                "the scan has {} points and no faces: a texture atlas needs a triangle mesh",
                inputs.scan.cloud.points.len()
            ),
        ));
    }
    options.texture.validate(options.simplify_faces.unwrap_or(inputs.scan.faces.len()).min(inputs.scan.faces.len()))?;
    let files = PhotoFiles::resolve(inputs)?;
    let start = Instant::now();
    let (scan, field) = colorize_streaming(inputs, params, depth16, progress)?;
    let vertex_seconds = start.elapsed().as_secs_f64();

    let start = Instant::now();
    let points = &inputs.scan.cloud.points;
    let (positions, faces, simplify_error) = match options.simplify_faces {
        Some(n) => {
            let s = simplify::simplify(points, &inputs.scan.faces, n)?;
            (s.positions, s.faces, Some(s.relative_error))
        }
        None => (points.clone(), inputs.scan.faces.clone(), None),
    };
    let params = params_for(inputs, params);
    let diag = crate::cloud::bounds_of(points).map(|b| b.diagonal()).unwrap_or(0.0);
    let fit = FittedColouring::of_field(&field);
    let cache = Caches::new(&files.cameras, options);
    let raster = SpatialMesh::is_worthwhile(&positions, &faces).then(|| SpatialMesh::new(&positions, &faces));
    let (rp, rf) = match &raster {
        Some(m) => (m.points.as_slice(), m.faces.as_slice()),
        None => (positions.as_slice(), faces.as_slice()),
    };
    let load = |k: usize| cache.photo(k, &files);
    let depth = |k: usize| cache.depth(k, &files.cameras[k], rp, rf);
    let source = PhotoSource {
        cameras: &files.cameras,
        load: &load,
        depth: &depth,
        tolerance: params.depth_tolerance * diag,
        progress: None,
    };
    let mut texture_params = options.texture.clone();
    texture_params.depth16 = depth16;
    let mut colour = |p: &[[f64; 3]], n: &[[f32; 3]]| -> Result<(Vec<[f32; 3]>, Vec<bool>)> {
        let f = colour_points_with_fit(SurfaceSamples { points: p, normals: n }, &source, &fit, &params)?;
        let seen = f.n_photos.iter().map(|&k| k > 0).collect();
        Ok((f.blend.colors, seen))
    };
    let (mesh, stats) = build(&positions, &faces, &files.cameras, &texture_params, &mut colour)?;
    Ok(TexturedColouring {
        scan,
        field,
        mesh,
        stats,
        simplify_error,
        texture_photo_decodes: cache.decodes.load(Ordering::Relaxed),
        depth_renders: cache.renders.load(Ordering::Relaxed),
        vertex_seconds,
        texture_seconds: start.elapsed().as_secs_f64(),
    })
}

/// Decoded photos and depth buffers kept between texel batches within their byte budgets.
struct Caches {
    photos: Vec<OnceLock<Option<Photo>>>,
    depths: Vec<OnceLock<Option<DepthBuffer>>>,
    photo_bytes: AtomicU64,
    depth_bytes: AtomicU64,
    photo_budget: u64,
    depth_budget: u64,
    decodes: AtomicUsize,
    renders: AtomicUsize,
}

impl Caches {
    fn new(cameras: &[Camera], options: &TexturedOptions) -> Caches {
        Caches {
            photos: cameras.iter().map(|_| OnceLock::new()).collect(),
            depths: cameras.iter().map(|_| OnceLock::new()).collect(),
            photo_bytes: AtomicU64::new(0),
            depth_bytes: AtomicU64::new(0),
            photo_budget: options.photo_cache_bytes,
            depth_budget: options.depth_cache_bytes,
            decodes: AtomicUsize::new(0),
            renders: AtomicUsize::new(0),
        }
    }

    /// Whether `bytes` more fit in `used` under `budget` (reserving them when they do).
    fn reserve(used: &AtomicU64, budget: u64, bytes: u64) -> bool {
        used.fetch_update(Ordering::Relaxed, Ordering::Relaxed, |u| (u + bytes <= budget).then_some(u + bytes)).is_ok()
    }

    fn photo(&self, k: usize, files: &PhotoFiles) -> Result<Photo> {
        if let Some(Some(p)) = self.photos[k].get() {
            return Ok(p.clone());
        }
        let photo = files.load(k)?;
        self.decodes.fetch_add(1, Ordering::Relaxed);
        if self.photos[k].get().is_none() {
            let keep = Self::reserve(&self.photo_bytes, self.photo_budget, photo_bytes(&photo));
            let _ = self.photos[k].set(keep.then(|| photo.clone()));
        }
        Ok(photo)
    }

    fn depth(&self, k: usize, camera: &Camera, points: &[[f64; 3]], faces: &[[u32; 3]]) -> Result<DepthBuffer> {
        if let Some(Some(d)) = self.depths[k].get() {
            return Ok(d.clone());
        }
        let d = DepthBuffer::rasterise_mesh(camera, points, faces);
        self.renders.fetch_add(1, Ordering::Relaxed);
        if self.depths[k].get().is_none() {
            let keep = Self::reserve(&self.depth_bytes, self.depth_budget, 4 * d.depth.len() as u64);
            let _ = self.depths[k].set(keep.then(|| d.clone()));
        }
        Ok(d)
    }
}

/// Bytes a decoded photo holds (pixels and mask).
fn photo_bytes(photo: &Photo) -> u64 {
    let pixels = match &photo.image.pixels {
        Pixels::U8(v) => v.len(),
        Pixels::U16(v) => 2 * v.len(),
        Pixels::F32(v) => 4 * v.len(),
    };
    (pixels + photo.image.mask.as_ref().map_or(0, |m| m.len())) as u64
}
