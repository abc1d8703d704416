//! The texture folder `colorize --texture DIR` and `run` write: `model.obj` + `model.mtl` +
//! `model_<k>.png`, `model.glb`, and `texture.json` with the build's figures.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::colour::TexturedColouring;
use crate::error::{Error, Result};
use crate::io::gltf::{GlbOptions, write_glb};
use crate::io::obj::{ObjOptions, write_obj};

/// The figures of a texture build, as `texture.json` and `run.json` record them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TextureFigures {
    /// Scan units per texel.
    pub texel_size: f64,
    /// The finest photo pixel footprint (scan units) when the texel size came from the photos.
    pub footprint: Option<f64>,
    pub atlas_count: usize,
    /// `[width, height]` of each atlas.
    pub atlas_sizes: Vec<[u32; 2]>,
    pub fill_ratio: f64,
    pub chart_count: usize,
    pub chart_texels: u64,
    pub worst_stretch: f64,
    pub uv_rounding_texels: f64,
    pub unseen_texels: u64,
    pub unseen_filled_from_chart: u64,
    pub faces: usize,
    pub vertices: usize,
    pub simplify_error: Option<f32>,
    pub degenerate_faces: usize,
    pub non_manifold_edges: usize,
    pub border_edges: usize,
    pub colour_batches: usize,
    pub texture_photo_decodes: usize,
    pub depth_renders: usize,
    pub vertex_seconds: f64,
    pub texture_seconds: f64,
}

impl TextureFigures {
    pub fn of(t: &TexturedColouring) -> TextureFigures {
        let s = &t.stats;
        TextureFigures {
            texel_size: s.texel_size,
            footprint: s.footprint,
            atlas_count: s.atlas_count(),
            atlas_sizes: s.atlas_sizes.iter().map(|&(w, h)| [w, h]).collect(),
            fill_ratio: s.fill_ratio,
            chart_count: s.chart_count,
            chart_texels: s.chart_texels,
            worst_stretch: s.worst_stretch,
            uv_rounding_texels: s.uv_rounding_texels,
            unseen_texels: s.unseen_texels,
            unseen_filled_from_chart: s.unseen_filled_from_chart,
            faces: t.mesh.faces.len(),
            vertices: t.mesh.positions.len(),
            simplify_error: t.simplify_error,
            degenerate_faces: s.degenerate_faces,
            non_manifold_edges: s.non_manifold_edges,
            border_edges: s.border_edges,
            colour_batches: s.colour_batches,
            texture_photo_decodes: t.texture_photo_decodes,
            depth_renders: t.depth_renders,
            vertex_seconds: t.vertex_seconds,
            texture_seconds: t.texture_seconds,
        }
    }

    /// One line for a terminal.
    pub fn describe(&self) -> String {
        let sizes: Vec<String> = self.atlas_sizes.iter().map(|[w, h]| format!("{w}x{h}")).collect();
        format!(
            "texture: {} faces, texel {:.4e} units, {} atlas(es) {}, fill {:.1} %, {} charts, worst stretch {:.2}, {} unseen texels",
            self.faces,
            self.texel_size,
            self.atlas_count,
            sizes.join(" "),
            100.0 * self.fill_ratio,
            self.chart_count,
            self.worst_stretch,
            self.unseen_texels
        )
    }
}

/// The files [`write_texture_dir`] wrote.
#[derive(Debug, Clone)]
pub struct TextureFiles {
    pub obj: PathBuf,
    pub pngs: Vec<PathBuf>,
    pub glb: PathBuf,
    pub json: PathBuf,
    pub figures: TextureFigures,
}

/// Writes `dir/model.obj` (+ `.mtl`, `model_<k>.png`), `dir/model.glb` and `dir/texture.json`
/// (the figures), creating `dir`; each file through a temporary sibling and a rename.
pub fn write_texture_dir(dir: &Path, t: &TexturedColouring, glb: &GlbOptions) -> Result<TextureFiles> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let units = format!("positions in scan units ({} m per unit)", glb.metres_per_unit);
    let obj = write_obj(dir, "model", &t.mesh, &ObjOptions { omit_normals: false, comment: Some(units) })?;
    let glb_path = dir.join("model.glb");
    write_glb(&glb_path, &t.mesh, glb)?;
    let figures = TextureFigures::of(t);
    let json = dir.join("texture.json");
    crate::io::atomic::write_atomic(&json, |w| {
        serde_json::to_writer_pretty(&mut *w, &figures).map_err(std::io::Error::other)?;
        std::io::Write::write_all(w, b"\n")
    })?;
    Ok(TextureFiles { obj: obj.obj, pngs: obj.pngs, glb: glb_path, json, figures })
}
