//! The cameras renderings are made from: orbits around a model's bounding sphere, and photos'
//! cameras at another image size.

use nalgebra::Vector3;

use crate::camera::{Camera, Distortion, Intrinsics, Pose};
use crate::error::{Error, Result};

/// Elevations of the orbit views above the plane normal to `up`, degrees, in turn: view k has
/// `ELEVATIONS_DEG[k % 3]`, so six views see the model twice from each height, from opposite
/// sides (the top from 60°, the lower edge from −10°).
pub const ELEVATIONS_DEG: [f64; 3] = [25.0, 60.0, -10.0];

/// Where the orbit cameras are and what they frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitParams {
    /// Number of views (at least 1), at azimuths 360° / views apart.
    pub views: usize,
    pub width: u32,
    pub height: u32,
    /// The model's up direction (world frame; need not be unit).
    pub up: [f64; 3],
    /// Vertical field of view, degrees (0 to 120).
    pub vertical_fov_deg: f64,
    /// The bounding sphere's image fills this fraction of the smaller image side (0 to 1].
    pub fill: f64,
}

impl Default for OrbitParams {
    fn default() -> Self {
        OrbitParams { views: 6, width: 1024, height: 768, up: [0.0, 0.0, 1.0], vertical_fov_deg: 30.0, fill: 0.92 }
    }
}

/// `params.views` cameras around the sphere (`centre`, `radius`), each looking at its centre with
/// image up as close to `params.up` as possible, at the distance where the sphere's image (its
/// tangent cone) fills `params.fill` of the smaller image side: every point of the model lies
/// inside every frame. No distortion; named `view_00`, `view_01`, … Deterministic. Errors name
/// the parameter: no views, a zero or non-finite up, a size, field of view or fill out of range,
/// a sphere without extent.
pub fn orbit_cameras(centre: [f64; 3], radius: f64, params: &OrbitParams) -> Result<Vec<Camera>> {
    if params.views == 0 {
        return Err(Error::invalid_param("views", "must be at least 1"));
    }
    if params.width == 0 || params.height == 0 {
        return Err(Error::invalid_param(
            "width",
            format!("image size must be positive, got {}x{}", params.width, params.height),
        ));
    }
    if !(params.vertical_fov_deg > 0.0 && params.vertical_fov_deg < 120.0) {
        return Err(Error::invalid_param(
            "vertical_fov_deg",
            format!("must be between 0 and 120 degrees, got {}", params.vertical_fov_deg),
        ));
    }
    if !(params.fill > 0.0 && params.fill <= 1.0) {
        return Err(Error::invalid_param("fill", format!("must be in (0, 1], got {}", params.fill)));
    }
    if !(radius > 0.0 && radius.is_finite()) || centre.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid_param(
            "model",
            format!("has no extent to frame (bounding sphere radius {radius}): all its points coincide"),
        ));
    }
    let up = Vector3::from(params.up);
    let l = up.norm();
    if !(l > 0.0 && l.is_finite()) {
        return Err(Error::invalid_param("up", format!("must be a non-zero finite direction, got {:?}", params.up)));
    }
    let up = up / l;
    // A horizontal basis: the world axis least along `up`, made orthogonal to it.
    let axis = (0..3).min_by(|&a, &b| up[a].abs().total_cmp(&up[b].abs())).unwrap_or(0);
    let mut e1 = Vector3::zeros();
    e1[axis] = 1.0;
    let e1 = (e1 - up * up.dot(&e1)).normalize();
    let e2 = up.cross(&e1);
    let (w, h) = (params.width, params.height);
    let focal = 0.5 * h as f64 / (0.5 * params.vertical_fov_deg.to_radians()).tan();
    // The sphere's image has radius f · tan(asin(r / d)).
    let tan_half = params.fill * 0.5 * w.min(h) as f64 / focal;
    let distance = radius / tan_half.atan().sin();
    let c = Vector3::from(centre);
    (0..params.views)
        .map(|k| {
            let az = std::f64::consts::TAU * k as f64 / params.views as f64;
            let el = ELEVATIONS_DEG[k % ELEVATIONS_DEG.len()].to_radians();
            let dir = (e1 * az.cos() + e2 * az.sin()) * el.cos() + up * el.sin();
            let eye = c + dir * distance;
            let pose = Pose::look_at(eye.into(), centre, up.into());
            Camera::new(format!("view_{k:02}"), w, h, Intrinsics::centred(focal, w, h), Distortion::None, pose)
        })
        .collect()
}

/// The up direction the photographers held: the mean of the cameras' image-up directions (camera
/// −Y) in the world frame, unit; `None` without cameras or when they disagree too much to say (the
/// mean shorter than a third).
pub fn up_from_cameras(cameras: &[Camera]) -> Option<[f64; 3]> {
    let mut sum = Vector3::zeros();
    for c in cameras {
        let r = &c.camera_from_world.rotation;
        sum -= Vector3::new(r[(1, 0)], r[(1, 1)], r[(1, 2)]);
    }
    let l = sum.norm();
    (!cameras.is_empty() && l > cameras.len() as f64 / 3.0).then(|| (sum / l).into())
}

/// The camera with its image resized to `width` × `height` (the same view: focal lengths and
/// principal point scaled per axis; pixel (0, 0)'s corner stays the image's corner, distortion
/// acts on normalised coordinates and is unchanged).
pub fn resized(camera: &Camera, width: u32, height: u32) -> Camera {
    let (sx, sy) = (width as f64 / camera.width as f64, height as f64 / camera.height as f64);
    let k = &camera.intrinsics;
    Camera {
        width,
        height,
        intrinsics: Intrinsics { fx: k.fx * sx, fy: k.fy * sy, cx: k.cx * sx, cy: k.cy * sy },
        ..camera.clone()
    }
}

/// The camera resized to at most `max_width` pixels wide (never enlarged), the height in
/// proportion (rounded, at least 1).
pub fn fit_width(camera: &Camera, max_width: u32) -> Camera {
    if camera.width <= max_width || max_width == 0 {
        return camera.clone();
    }
    let height = ((camera.height as f64 * max_width as f64 / camera.width as f64).round() as u32).max(1);
    resized(camera, max_width, height)
}
