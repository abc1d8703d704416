//! The textured colouring job: the scan's vertices coloured as `colorize` colours them (its fit
//! made on every vertex), then a texture atlas on the scan's mesh (or a simplification of it)
//! whose texels are coloured by the same engine with that fit: a texel is a surface point like
//! a vertex, so one at a vertex's position gets that vertex's colour.
//!
//! The texels are coloured in a few large batches, each of one side of the model (the charts
//! facing the same photos together): a batch is one streaming pass of the engine over its
//! texels, each photo that faces some of them decoded and its depth buffer drawn once for it.
//! The batch size follows a memory budget ([`TexturedOptions::batch_bytes`]) over what the
//! engine holds per texel, so a photo is decoded for the texture at most once per batch (a
//! handful of batches at 25 M texels), not once per million texels.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use super::{TextureParams, TextureStats, build, simplify};
use crate::colorize::{ColorizeInputs, PhotoFiles, colorize_streaming, params_for};
use crate::correction::CorrectionMode;
use crate::error::{Error, Result};
use crate::fusion::{ColorField, FittedColouring, PhotoSource, SurfaceSamples, colour_points_with_fit};
use crate::io::ply::PlyData;
use crate::io::textured_mesh::TexturedMesh;
use crate::projection::blend::Accumulator;
use crate::projection::mesh::SpatialMesh;
use crate::projection::{DepthBuffer, Observation, ProjectionParams};

/// How the textured job builds its texture mesh and what it keeps in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct TexturedOptions {
    pub texture: TextureParams,
    /// Simplify the scan's mesh to about this many faces first (`None`: the mesh as it is).
    pub simplify_faces: Option<usize>,
    /// Memory for the texels of one colour batch: their samples and the engine's per-point
    /// state (accumulator, best photos) and colours. The texels per batch are this over what a
    /// texel holds (replacing `texture.batch_texels`); each batch decodes the photos that face
    /// its texels once and draws their depth buffers once.
    pub batch_bytes: u64,
}

impl Default for TexturedOptions {
    fn default() -> Self {
        TexturedOptions { texture: TextureParams::default(), simplify_faces: None, batch_bytes: 1536 << 20 }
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
    let raster = SpatialMesh::is_worthwhile(&positions, &faces).then(|| SpatialMesh::new(&positions, &faces));
    let (rp, rf) = match &raster {
        Some(m) => (m.points.as_slice(), m.faces.as_slice()),
        None => (positions.as_slice(), faces.as_slice()),
    };
    let (decodes, renders) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let load = |k: usize| {
        decodes.fetch_add(1, Ordering::Relaxed);
        files.load(k)
    };
    let depth = |k: usize| {
        renders.fetch_add(1, Ordering::Relaxed);
        Ok(DepthBuffer::rasterise_mesh(&files.cameras[k], rp, rf))
    };
    let source = PhotoSource {
        cameras: &files.cameras,
        load: &load,
        depth: &depth,
        tolerance: params.depth_tolerance * diag,
        progress: None,
    };
    let mut texture_params = options.texture.clone();
    texture_params.depth16 = depth16;
    texture_params.batch_texels = (options.batch_bytes / texel_bytes(&params)).clamp(1, usize::MAX as u64) as usize;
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
        texture_photo_decodes: decodes.into_inner(),
        depth_renders: renders.into_inner(),
        vertex_seconds,
        texture_seconds: start.elapsed().as_secs_f64(),
    })
}

/// Bytes a texel holds while its batch is coloured: its target, position and normal, the blend's
/// accumulator (with its best `best_k` contributions), the correction's best-photo slots, the
/// colour field out (colour, weight, count) and the corrected colour and displacement.
fn texel_bytes(params: &ProjectionParams) -> u64 {
    let sample = 8 + 24 + 12;
    let accumulator = std::mem::size_of::<Accumulator>() + params.best_k * 16;
    let slots = match params.correction.mode {
        CorrectionMode::Off => 0,
        _ => params.correction.per_point() * std::mem::size_of::<Observation>(),
    };
    let out = 12 + 4 + 2 + 12 + 4 + 1;
    (sample + accumulator + slots + out) as u64
}
