//! Which face (or, for a cloud, which point) each pixel shows: the projection's depth buffer
//! ([`DepthBuffer::add_faces_with`], [`DepthBuffer::add_splats_with`]) with the nearest
//! primitive recorded per pixel.

use crate::camera::Camera;
use crate::projection::DepthBuffer;
use crate::projection::visibility::project_all;

use super::Model;

/// No face or point at this pixel.
pub const NONE: u32 = u32::MAX;

/// A model's coverage of one camera's image.
#[derive(Debug, Clone)]
pub struct Coverage {
    /// Camera-space depth per pixel (`f32::INFINITY` where nothing is drawn).
    pub depth: DepthBuffer,
    /// Per pixel (row · width + col): the face (mesh) or point (cloud) it shows, or [`NONE`].
    pub primitive: Vec<u32>,
    /// Each vertex's (u, v, z) in the camera (`None` behind it).
    pub projected: Vec<Option<[f64; 3]>>,
}

impl Coverage {
    /// Rasterises the model's faces, or splats its points when it has none (radius
    /// `splat_radius_factor` × the local spacing, oriented by the model's normals).
    pub fn new(model: &Model, camera: &Camera, splat_radius_factor: f64) -> Coverage {
        let mut depth = DepthBuffer::new(camera.width, camera.height);
        let mut primitive = vec![NONE; camera.width as usize * camera.height as usize];
        let projected = project_all(camera, model.points());
        if model.faces().is_empty() {
            depth.add_splats_with(
                camera,
                model.points(),
                Some(model.normals()),
                &model.spacing,
                splat_radius_factor,
                |pixel, point| primitive[pixel] = point as u32,
            );
        } else {
            depth.add_faces_with(&projected, model.faces(), |pixel, face| primitive[pixel] = face);
        }
        Coverage { depth, primitive, projected }
    }

    /// Pixels the model covers.
    pub fn covered(&self) -> usize {
        self.primitive.iter().filter(|&&p| p != NONE).count()
    }
}
