//! The report's texture section (`run --texture`): the atlases as downscaled PNG copies (at most
//! [`ATLAS_PREVIEW`] pixels a side) and the textured mesh rendered from orbit views by
//! `crate::render`. The renderer draws per-vertex colour, so each vertex of the texture mesh
//! takes the atlas colour at its corners' UVs (the nearest texel, averaged over the faces round
//! it): what a viewer shows where a texel is no smaller than a face; finer detail inside a face
//! is not drawn.

use std::fmt::Write as _;
use std::path::Path;

use image::RgbImage;

use crate::camera::Camera;
use crate::error::Result;
use crate::io::textured_mesh::{AtlasPixels, TexturedMesh};
use crate::render::compose::{side_by_side, thumbnail};
use crate::render::views::{self, OrbitParams};
use crate::render::{Model, RenderParams, render_each};

/// Largest side of an atlas preview, pixels.
pub const ATLAS_PREVIEW: u32 = 1024;

/// Orbit views of the textured mesh.
pub const TEXTURE_VIEWS: usize = 2;

/// Writes `texture_atlas_<k>.png` and `render_texture.png` into `dir` and returns the HTML
/// section (image paths `report/<file>`).
pub(crate) fn write_texture_section(dir: &Path, mesh: &TexturedMesh, cameras: &[Camera]) -> Result<String> {
    let mut html = String::from("<h2>Texture</h2>\n");
    let _ = writeln!(
        html,
        "<p>The textured mesh ({} faces, {} vertices, {} atlas(es); the files are in <code>texture/</code>).</p>",
        mesh.faces.len(),
        mesh.positions.len(),
        mesh.atlases.len()
    );
    for (k, atlas) in mesh.atlases.iter().enumerate() {
        let full = atlas_rgb8(mesh, k);
        let scale = (ATLAS_PREVIEW as f64 / atlas.width.max(atlas.height) as f64).min(1.0);
        let (w, h) = ((atlas.width as f64 * scale).round() as u32, (atlas.height as f64 * scale).round() as u32);
        let file = format!("texture_atlas_{k}.png");
        save(dir, &file, &thumbnail(&full, w, h))?;
        let _ = writeln!(
            html,
            "<p>Atlas {k} ({} × {} texels, shown at {w} × {h})<br><a href=\"report/{file}\"><img src=\"report/{file}\"></a></p>",
            atlas.width, atlas.height
        );
    }
    let colours = vertex_colours_from_atlas(mesh);
    let normals = (mesh.normals.len() == mesh.positions.len()).then(|| mesh.normals.clone());
    let model = Model::new("texture", mesh.positions.clone(), mesh.faces.clone(), Some(colours), normals)?;
    let (centre, radius) = model.bounding_sphere();
    let up = views::up_from_cameras(cameras).unwrap_or([0.0, 0.0, 1.0]);
    let width = super::report_views::VIEW_WIDTH;
    let orbit = OrbitParams { views: TEXTURE_VIEWS, width, height: width * 3 / 4, up, ..Default::default() };
    let params = RenderParams { samples_per_side: 2, ..RenderParams::default() };
    let mut panels = Vec::new();
    for cam in &views::orbit_cameras(centre, radius, &orbit)? {
        let renders = render_each(&model, cam, &params, &[model.colors()])?;
        panels.extend(renders.iter().map(|r| r.rgb()));
    }
    save(dir, "render_texture.png", &side_by_side(&panels.iter().collect::<Vec<_>>(), 8, [255, 255, 255]))?;
    let _ = writeln!(
        html,
        "<p>The textured mesh from {TEXTURE_VIEWS} opposite views (photofuse's CPU renderer, unlit; per-vertex colour \
         taken from the atlas at each vertex's texture coordinates, so detail finer than a face is not drawn).</p>\n\
         <p><a href=\"report/render_texture.png\"><img src=\"report/render_texture.png\"></a></p>"
    );
    Ok(html)
}

/// Atlas `k` as 8-bit RGB.
fn atlas_rgb8(mesh: &TexturedMesh, k: usize) -> RgbImage {
    let a = &mesh.atlases[k];
    let bytes = match &a.pixels {
        AtlasPixels::Rgb8(v) => v.clone(),
        AtlasPixels::Rgb16(v) => v.iter().map(|&x| ((x as u32 + 128) / 257) as u8).collect(),
    };
    RgbImage::from_raw(a.width, a.height, bytes).unwrap_or_else(|| RgbImage::new(a.width, a.height))
}

/// Per vertex, the mean over its face corners of the nearest atlas texel at the corner's UV, in
/// 0..1 (a vertex on no face is mid grey).
fn vertex_colours_from_atlas(mesh: &TexturedMesh) -> Vec<[f32; 3]> {
    let mut sum = vec![[0.0f64; 3]; mesh.positions.len()];
    let mut count = vec![0u32; mesh.positions.len()];
    for ((face, uvs), &a) in mesh.faces.iter().zip(&mesh.face_uvs).zip(&mesh.face_atlas) {
        let atlas = &mesh.atlases[a as usize];
        let (w, h) = (atlas.width as usize, atlas.height as usize);
        for (&v, uv) in face.iter().zip(uvs) {
            let x = ((uv[0] as f64 * w as f64).floor().max(0.0) as usize).min(w - 1);
            let y = ((uv[1] as f64 * h as f64).floor().max(0.0) as usize).min(h - 1);
            let i = 3 * (y * w + x);
            let c: [f64; 3] = match &atlas.pixels {
                AtlasPixels::Rgb8(p) => [0, 1, 2].map(|j| p[i + j] as f64 / 255.0),
                AtlasPixels::Rgb16(p) => [0, 1, 2].map(|j| p[i + j] as f64 / 65535.0),
            };
            for j in 0..3 {
                sum[v as usize][j] += c[j];
            }
            count[v as usize] += 1;
        }
    }
    sum.iter().zip(&count).map(|(s, &n)| if n == 0 { [0.5; 3] } else { s.map(|x| (x / n as f64) as f32) }).collect()
}

fn save(dir: &Path, file: &str, img: &RgbImage) -> Result<()> {
    crate::io::atomic::save_png_atomic(&dir.join(file), &image::DynamicImage::ImageRgb8(img.clone()))
}
