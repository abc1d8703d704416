//! 3D points drawn as dots over a rendering, e.g. the SfM points in the scan's frame over the
//! scan: where they land on it shows how well the registration placed them.

use image::RgbaImage;

use super::Rendering;
use crate::camera::Camera;
use crate::error::{Error, Result};

/// How the dots look and which are drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverlayParams {
    /// Dot radius, pixels.
    pub radius_px: f64,
    /// The dot's RGBA.
    pub colour: [u8; 4],
    /// A one-pixel ring around each dot (for contrast on any colour), or none.
    pub outline: Option<[u8; 4]>,
    /// Occlusion: a point whose camera-space depth is more than this (world units) behind the
    /// rendered surface at its pixel is hidden by it and not drawn; `None` draws every point in
    /// the frame.
    pub occlusion_tolerance: Option<f64>,
}

impl Default for OverlayParams {
    fn default() -> Self {
        OverlayParams {
            radius_px: 2.5,
            colour: [230, 30, 30, 255],
            outline: Some([0, 0, 0, 255]),
            occlusion_tolerance: None,
        }
    }
}

/// Draws `points` (world frame) over `rendering`, which `camera` made (same image size), in point
/// order; returns how many were drawn (in front of the camera, inside the frame and, with
/// occlusion, not hidden). Errors name the parameter: a camera of another size than the
/// rendering, a radius or tolerance that is not positive and finite.
pub fn draw_points(
    rendering: &mut Rendering,
    camera: &Camera,
    points: &[[f64; 3]],
    params: &OverlayParams,
) -> Result<usize> {
    let (w, h) = rendering.image.dimensions();
    if (camera.width, camera.height) != (w, h) {
        return Err(Error::invalid_param(
            "camera",
            format!("camera `{}` is {}x{}, the rendering {w}x{h}", camera.name, camera.width, camera.height),
        ));
    }
    if !(params.radius_px > 0.0 && params.radius_px.is_finite()) {
        return Err(Error::invalid_param(
            "radius_px",
            format!("must be positive and finite, got {}", params.radius_px),
        ));
    }
    if let Some(t) = params.occlusion_tolerance
        && !(t >= 0.0 && t.is_finite())
    {
        return Err(Error::invalid_param("occlusion_tolerance", format!("must be non-negative and finite, got {t}")));
    }
    let mut drawn = 0;
    for p in points {
        let c = camera.to_camera(*p);
        let Some(uv) = camera.project_camera_point(c) else { continue };
        let Some(zb) = rendering.depth.depth_at(uv) else { continue };
        if let Some(t) = params.occlusion_tolerance
            && c[2] > zb as f64 + t
        {
            continue;
        }
        disc(&mut rendering.image, uv, params.radius_px, params.colour, params.outline);
        drawn += 1;
    }
    Ok(drawn)
}

/// A filled disc of radius `r` at `centre` (pixel centres within r), ringed by `outline` (centres
/// within r + 1).
fn disc(image: &mut RgbaImage, centre: [f64; 2], r: f64, colour: [u8; 4], outline: Option<[u8; 4]>) {
    let (w, h) = (image.width() as i64, image.height() as i64);
    let reach = r + if outline.is_some() { 1.0 } else { 0.0 };
    let c0 = ((centre[0] - reach - 0.5).floor() as i64).max(0);
    let c1 = ((centre[0] + reach - 0.5).ceil() as i64).min(w - 1);
    let r0 = ((centre[1] - reach - 0.5).floor() as i64).max(0);
    let r1 = ((centre[1] + reach - 0.5).ceil() as i64).min(h - 1);
    for row in r0..=r1 {
        for col in c0..=c1 {
            let (dx, dy) = (col as f64 + 0.5 - centre[0], row as f64 + 0.5 - centre[1]);
            let d2 = dx * dx + dy * dy;
            let value = if d2 <= r * r {
                colour
            } else if d2 <= reach * reach {
                match outline {
                    Some(o) => o,
                    None => continue,
                }
            } else {
                continue;
            };
            blend(image.get_pixel_mut(col as u32, row as u32), value);
        }
    }
}

/// `over` composited over the pixel (straight alpha).
fn blend(px: &mut image::Rgba<u8>, over: [u8; 4]) {
    let a = over[3] as f32 / 255.0;
    let b = px.0[3] as f32 / 255.0;
    let out_a = a + b * (1.0 - a);
    for ch in 0..3 {
        let v = if out_a > 0.0 { (over[ch] as f32 * a + px.0[ch] as f32 * b * (1.0 - a)) / out_a } else { 0.0 };
        px.0[ch] = v.round().clamp(0.0, 255.0) as u8;
    }
    px.0[3] = (out_a * 255.0).round().clamp(0.0, 255.0) as u8;
}
