//! photofuse's own CPU renderer: pictures of a scan for reports and users' figures, headless (no
//! OpenGL, no window).
//!
//! - Cameras are the project's [`Camera`] (pinhole, lens distortion, `camera_from_world`); a
//!   rendering from a photo's camera lines up with the photo. [`views`] places cameras around a
//!   model, [`views::fit_width`] scales a photo's camera to a thumbnail.
//! - Meshes are rasterised with the depth buffer the projection uses
//!   ([`crate::projection::DepthBuffer`]: the same coverage rule and depths, vertices projected
//!   with the full lens model, straight edges, triangles with a vertex behind the camera
//!   skipped); clouds without faces are splatted as the projection splats them (discs sized by
//!   the local point spacing). [`raster`] records which face or point each pixel shows.
//! - [`shade`] colours each pixel: [`Shading::Colour`] interpolates the vertex colours over the
//!   face (perspective-correct barycentric weights), unlit, so colour is colour;
//!   [`Shading::Geometry`] shows the bare surface in grey, Lambert with a headlight (a light at
//!   the camera) on the interpolated vertex normals, two-sided.
//! - [`overlay`] draws 3D points (the SfM points in the scan's frame) as dots over a rendering,
//!   optionally only where the rendered surface does not hide them; [`compose`] puts renderings
//!   side by side.
//!
//! Deterministic: faces and points are drawn in order on one thread (of two at the same depth,
//! the first keeps the pixel), pixels are coloured independently (in parallel by rows), so the
//! bytes do not depend on the thread count.

pub mod compose;
pub mod overlay;
pub mod raster;
pub mod shade;
pub mod views;

use image::RgbaImage;

use crate::camera::Camera;
use crate::cloud::Colors;
use crate::error::{Error, Result};
use crate::projection::DepthBuffer;

/// How pixels are coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Shading {
    /// The vertex colours interpolated over each face, unlit.
    #[default]
    Colour,
    /// The bare geometry in grey: Lambert with a headlight, two-sided.
    Geometry,
}

/// What a rendering looks like besides the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderParams {
    pub shading: Shading,
    /// RGBA of the pixels the model does not cover (alpha 0: transparent in a PNG).
    pub background: [u8; 4],
    /// Supersampling: each pixel is the mean of `samples_per_side`² samples (1: none, at most
    /// [`MAX_SAMPLES_PER_SIDE`]), for smooth edges in figures.
    pub samples_per_side: u32,
    /// Clouds: splat radius = this × the median distance to the 8 nearest points (the
    /// projection's default is 1).
    pub splat_radius_factor: f64,
}

/// The largest [`RenderParams::samples_per_side`].
pub const MAX_SAMPLES_PER_SIDE: u32 = 4;

/// Neighbours of the local spacing that sizes a cloud's splats (as the projection's default).
pub const SPLAT_NEIGHBOURS: usize = 8;

impl Default for RenderParams {
    fn default() -> Self {
        RenderParams {
            shading: Shading::Colour,
            background: [255, 255, 255, 255],
            samples_per_side: 1,
            splat_radius_factor: 1.0,
        }
    }
}

impl RenderParams {
    /// Checks the supersampling and the splat factor.
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_SAMPLES_PER_SIDE).contains(&self.samples_per_side) {
            return Err(Error::invalid_param(
                "samples_per_side",
                format!("must be 1 to {MAX_SAMPLES_PER_SIDE}, got {}", self.samples_per_side),
            ));
        }
        if !(self.splat_radius_factor > 0.0 && self.splat_radius_factor.is_finite()) {
            return Err(Error::invalid_param(
                "splat_radius_factor",
                format!("must be positive and finite, got {}", self.splat_radius_factor),
            ));
        }
        Ok(())
    }
}

/// A model ready to render from any number of cameras: points, faces (empty for a cloud), colours
/// (0..1 per channel, optional), and what every view needs computed once (unit normals; a cloud's
/// local spacing).
#[derive(Debug, Clone)]
pub struct Model {
    points: Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
    colors: Option<Vec<[f32; 3]>>,
    normals: Vec<[f32; 3]>,
    spacing: Vec<f64>,
}

impl Model {
    /// Checks and prepares a model; `what` names it in errors (the file or the argument). Errors:
    /// no points, a non-finite coordinate (with its index), a face indexing past the points, a
    /// colour or normal count that differs from the point count. Without `normals` (one per point),
    /// a mesh gets area-weighted vertex normals and a cloud PCA normals of its 16 nearest points.
    pub fn new(
        what: &str,
        points: Vec<[f64; 3]>,
        faces: Vec<[u32; 3]>,
        colors: Option<Vec<[f32; 3]>>,
        normals: Option<Vec<[f32; 3]>>,
    ) -> Result<Model> {
        if points.is_empty() {
            return Err(Error::TooFewPoints { what: what.to_string(), found: 0, required: 1 });
        }
        crate::cloud::validate_finite(&points, what)?;
        if let Some((i, f)) = faces.iter().enumerate().find(|(_, f)| f.iter().any(|&v| v as usize >= points.len())) {
            return Err(Error::invalid_param(
                what,
                format!("face {i} ({}, {}, {}) indexes past the {} points", f[0], f[1], f[2], points.len()),
            ));
        }
        if let Some(c) = &colors
            && c.len() != points.len()
        {
            return Err(Error::invalid_param(what, format!("{} colours for {} points", c.len(), points.len())));
        }
        let normals = match normals {
            Some(n) if n.len() != points.len() => {
                return Err(Error::invalid_param(what, format!("{} normals for {} points", n.len(), points.len())));
            }
            Some(n) => n,
            None if !faces.is_empty() => crate::projection::mesh::vertex_normals(&points, &faces),
            None => {
                let index = crate::neighbors::NeighborIndex::build(&points)?;
                crate::normals::estimate_normals(&index, &points, crate::normals::NORMAL_NEIGHBOURS)
                    .iter()
                    .map(|n| n.map(|v| v as f32))
                    .collect()
            }
        };
        let spacing = if faces.is_empty() {
            crate::projection::visibility::local_spacing(&points, SPLAT_NEIGHBOURS)?
        } else {
            Vec::new()
        };
        Ok(Model { points, faces, colors, normals, spacing })
    }

    /// A model from a PLY file's contents: its points, faces, normals and colours (8 or 16 bits,
    /// scaled to 0..1).
    pub fn from_ply(what: &str, ply: &crate::io::ply::PlyData) -> Result<Model> {
        let colors = ply.cloud.colors.as_ref().map(colors_to_unit);
        Model::new(what, ply.cloud.points.clone(), ply.faces.clone(), colors, ply.cloud.normals.clone())
    }

    /// The same geometry with other colours (one per point, 0..1), e.g. before and after a
    /// correction.
    pub fn with_colors(&self, colors: Vec<[f32; 3]>) -> Result<Model> {
        if colors.len() != self.points.len() {
            return Err(Error::invalid_param(
                "colors",
                format!("{} colours for {} points", colors.len(), self.points.len()),
            ));
        }
        Ok(Model { colors: Some(colors), ..self.clone() })
    }

    pub fn points(&self) -> &[[f64; 3]] {
        &self.points
    }

    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    pub fn colors(&self) -> Option<&[[f32; 3]]> {
        self.colors.as_deref()
    }

    /// Unit normals, one per point ((0, 0, 0) where none is defined).
    pub fn normals(&self) -> &[[f32; 3]] {
        &self.normals
    }

    /// The centre and radius of a sphere holding every point (centred on the bounding box).
    pub fn bounding_sphere(&self) -> ([f64; 3], f64) {
        let b = crate::cloud::bounds_of(&self.points).expect("a model has points");
        let c = [0.5 * (b.min[0] + b.max[0]), 0.5 * (b.min[1] + b.max[1]), 0.5 * (b.min[2] + b.max[2])];
        let r2 = self.points.iter().map(|p| (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>()).fold(0.0, f64::max);
        (c, r2.sqrt())
    }
}

/// Colours as 0..1 per channel.
pub fn colors_to_unit(colors: &Colors) -> Vec<[f32; 3]> {
    match colors {
        Colors::Rgb8(c) => c.iter().map(|v| v.map(|x| x as f32 / 255.0)).collect(),
        Colors::Rgb16(c) => c.iter().map(|v| v.map(|x| x as f32 / 65535.0)).collect(),
    }
}

/// A rendering: the picture and the depth buffer behind it (camera-space z at each pixel, at the
/// picture's size; with supersampling, the nearest of a pixel's samples).
#[derive(Debug, Clone)]
pub struct Rendering {
    pub image: RgbaImage,
    pub depth: DepthBuffer,
}

impl Rendering {
    /// The picture without alpha (pixels the model does not cover keep the background's RGB).
    pub fn rgb(&self) -> image::RgbImage {
        image::DynamicImage::ImageRgba8(self.image.clone()).to_rgb8()
    }
}

/// Renders `model` as `camera` sees it, at the camera's image size. [`Shading::Colour`] needs
/// colours (an error naming `shading` otherwise: render a model without colours with
/// [`Shading::Geometry`]).
pub fn render(model: &Model, camera: &Camera, params: &RenderParams) -> Result<Rendering> {
    let colours = match params.shading {
        Shading::Colour => Some(model.colors.as_deref().ok_or_else(|| {
            Error::invalid_param("shading", "the model has no colours: render it with the geometry shading")
        })?),
        Shading::Geometry => None,
    };
    Ok(render_each(model, camera, params, &[colours])?.remove(0))
}

/// Renders `model` from `camera` once per entry of `colourings`: `Some(colours)` (one per point,
/// 0..1) unlit as [`Shading::Colour`], `None` the shaded geometry; `params.shading` is not used.
/// The model is rasterised once for all of them, and each image has the bytes [`render`] gives
/// for the same colours. Errors name the camera, the parameter or the colouring at fault.
pub fn render_each(
    model: &Model,
    camera: &Camera,
    params: &RenderParams,
    colourings: &[Option<&[[f32; 3]]>],
) -> Result<Vec<Rendering>> {
    params.validate()?;
    camera.validate()?;
    for (k, c) in colourings.iter().enumerate() {
        if let Some(c) = c
            && c.len() != model.points.len()
        {
            return Err(Error::invalid_param(
                format!("colourings[{k}]"),
                format!("{} colours for {} points", c.len(), model.points.len()),
            ));
        }
    }
    let s = params.samples_per_side;
    let sampled = if s == 1 { camera.clone() } else { views::resized(camera, camera.width * s, camera.height * s) };
    let cover = raster::Coverage::new(model, &sampled, params.splat_radius_factor);
    Ok(colourings
        .iter()
        .map(|colours| {
            let samples = shade::shade(model, *colours, &sampled, &cover, params.background);
            shade::downsample(&samples, &cover.depth, camera.width, camera.height, s)
        })
        .collect())
}
