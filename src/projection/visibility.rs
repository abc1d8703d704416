//! CPU depth buffers (camera-space z per pixel, top-left origin) and the visibility test.
//!
//! Meshes are rasterised triangle by triangle: vertices are projected with the camera's full
//! model (distortion included), edges are straight in the image (right for small triangles), and
//! depth is interpolated as 1/z, which is perspective-correct. A triangle with a vertex behind the
//! camera (z ≤ 0) is skipped, not clipped. Clouds are splatted: each point is a disc of constant
//! depth with radius r_px = f · factor · spacing / z (at least 1 px, at most [`MAX_SPLAT_PX`]),
//! spacing being the median distance to its k nearest neighbours.

use rayon::prelude::*;

use crate::camera::Camera;
use crate::error::Result;
use crate::neighbors::NeighborIndex;

/// Largest splat radius in pixels (a point very near the camera would otherwise cover the image).
pub const MAX_SPLAT_PX: f64 = 64.0;

/// Camera-space depth per pixel; `f32::INFINITY` where the model covers nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthBuffer {
    pub width: u32,
    pub height: u32,
    pub depth: Vec<f32>,
}

impl DepthBuffer {
    /// An empty buffer.
    pub fn new(width: u32, height: u32) -> Self {
        DepthBuffer { width, height, depth: vec![f32::INFINITY; width as usize * height as usize] }
    }

    /// Depth at pixel (col, row).
    #[inline]
    pub fn at(&self, col: u32, row: u32) -> f32 {
        self.depth[row as usize * self.width as usize + col as usize]
    }

    /// Depth of the pixel that contains the internal pixel coordinates `pixel`; `None` outside the
    /// image.
    #[inline]
    pub fn depth_at(&self, pixel: [f64; 2]) -> Option<f32> {
        let [x, y] = pixel;
        if !(x >= 0.0 && y >= 0.0 && x < self.width as f64 && y < self.height as f64) {
            return None;
        }
        Some(self.at(x as u32, y as u32))
    }

    /// Pixels the model covers.
    pub fn covered(&self) -> usize {
        self.depth.iter().filter(|d| d.is_finite()).count()
    }

    /// Rasterises a triangle mesh as seen by `camera`.
    pub fn rasterise_mesh(camera: &Camera, points: &[[f64; 3]], faces: &[[u32; 3]]) -> DepthBuffer {
        Self::rasterise(camera, points, faces, false)
    }

    /// Rasterises only the faces turned towards `camera` (counter-clockwise in the image as seen
    /// from the camera, i.e. outward normals towards it). The same depth buffer as
    /// [`DepthBuffer::rasterise_mesh`] for a closed, outward-oriented mesh
    /// ([`super::mesh::is_closed_outward`]) seen from outside it, at about half the work; wrong
    /// otherwise (an open mesh's back faces can hide what lies behind them).
    pub fn rasterise_front_faces(camera: &Camera, points: &[[f64; 3]], faces: &[[u32; 3]]) -> DepthBuffer {
        Self::rasterise(camera, points, faces, true)
    }

    fn rasterise(camera: &Camera, points: &[[f64; 3]], faces: &[[u32; 3]], front_only: bool) -> DepthBuffer {
        let proj = project_all(camera, points);
        let mut buf = DepthBuffer::new(camera.width, camera.height);
        for f in faces {
            let (Some(a), Some(b), Some(c)) = (proj[f[0] as usize], proj[f[1] as usize], proj[f[2] as usize]) else {
                continue;
            };
            // With y down in the image, a face whose outward normal points at the camera has a
            // negative signed area.
            if front_only && edge(a, b, c) > 0.0 {
                continue;
            }
            buf.triangle(a, b, c, |_| {});
        }
        buf
    }

    /// Draws `faces` into the buffer as [`DepthBuffer::rasterise_mesh`] does (same coverage,
    /// same depths), given the vertices' projections `proj` (from [`project_all`] with this
    /// buffer's camera), and calls `on_nearer(pixel, face)` each time face number `face` becomes
    /// the nearest at `pixel` (row · width + col): after the call the last face named for a pixel
    /// is the one it shows (the renderer's visibility buffer, `crate::render`). Faces are drawn in
    /// order, so of two at exactly the same depth the first keeps the pixel.
    pub fn add_faces_with(
        &mut self,
        proj: &[Option<[f64; 3]>],
        faces: &[[u32; 3]],
        mut on_nearer: impl FnMut(usize, u32),
    ) {
        for (k, f) in faces.iter().enumerate() {
            let (Some(a), Some(b), Some(c)) = (proj[f[0] as usize], proj[f[1] as usize], proj[f[2] as usize]) else {
                continue;
            };
            self.triangle(a, b, c, |pixel| on_nearer(pixel, k as u32));
        }
    }

    /// Draws triangles given by their corners' positions into the buffer as
    /// [`DepthBuffer::rasterise_mesh`] draws them: a mesh drawn in parts, in any order, gives the
    /// same buffer as drawn at once (each pixel keeps the nearest depth), so scans larger than
    /// memory can be drawn a chunk of triangles at a time.
    pub fn add_triangles(&mut self, camera: &Camera, corners: &[[[f64; 3]; 3]]) {
        for t in corners {
            let [a, b, c] = t.map(|p| project_one(camera, p));
            if let (Some(a), Some(b), Some(c)) = (a, b, c) {
                self.triangle(a, b, c, |_| {});
            }
        }
    }

    /// Splats a point cloud as seen by `camera`; `spacing[i]` is point i's local spacing (see
    /// [`local_spacing`]) and `radius_factor` scales it into the disc radius r. With `normals`
    /// (one per point; a zero normal falls back), each point is a disc of world radius r in its
    /// tangent plane and each pixel gets the depth where its ray meets that plane, so slanted
    /// surfaces do not occlude themselves; otherwise a screen-space disc of constant depth.
    pub fn splat_points(
        camera: &Camera,
        points: &[[f64; 3]],
        normals: Option<&[[f32; 3]]>,
        spacing: &[f64],
        radius_factor: f64,
    ) -> DepthBuffer {
        let mut buf = DepthBuffer::new(camera.width, camera.height);
        buf.add_splats(camera, points, normals, spacing, radius_factor);
        buf
    }

    /// Splats `points` into the buffer as [`DepthBuffer::splat_points`] does: a cloud splatted
    /// in parts, in any order, gives the same buffer as splatted at once (each pixel keeps the
    /// nearest depth), so clouds larger than memory can be splatted a tile at a time.
    pub fn add_splats(
        &mut self,
        camera: &Camera,
        points: &[[f64; 3]],
        normals: Option<&[[f32; 3]]>,
        spacing: &[f64],
        radius_factor: f64,
    ) {
        self.add_splats_with(camera, points, normals, spacing, radius_factor, |_, _| {});
    }

    /// Splats `points` as [`DepthBuffer::add_splats`] does (same discs, same depths) and calls
    /// `on_nearer(pixel, point)` each time point number `point` becomes the nearest at `pixel`
    /// (row · width + col): the last point named for a pixel is the one it shows. Points are
    /// splatted in order, so of two at exactly the same depth the first keeps the pixel.
    pub fn add_splats_with(
        &mut self,
        camera: &Camera,
        points: &[[f64; 3]],
        normals: Option<&[[f32; 3]]>,
        spacing: &[f64],
        radius_factor: f64,
        mut on_nearer: impl FnMut(usize, usize),
    ) {
        let proj = project_all(camera, points);
        let k = &camera.intrinsics;
        let f = 0.5 * (k.fx + k.fy);
        let rot = &camera.camera_from_world.rotation;
        let buf = self;
        let (w, h) = (camera.width as f64, camera.height as f64);
        for (i, p) in proj.iter().enumerate() {
            let Some([u, v, z]) = *p else { continue };
            let r_world = radius_factor * spacing[i];
            // Oriented disc: the normal in the camera frame and the point's camera coordinates.
            let plane = normals.and_then(|ns| {
                let n = ns[i];
                let n = rot * nalgebra::Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64);
                let l = n.norm();
                (l > 0.0 && l.is_finite()).then(|| (n / l, camera.to_camera(points[i])))
            });
            let r = match plane {
                // The disc's projection lies within f r / (z − r) of its centre.
                Some(_) => f * r_world / (z - r_world).max(0.5 * z),
                None => f * r_world / z,
            }
            .clamp(1.0, MAX_SPLAT_PX);
            if u + r < 0.0 || v + r < 0.0 || u - r > w || v - r > h {
                continue;
            }
            let c0 = (u - r - 0.5).floor().max(0.0) as u32;
            let c1 = ((u + r - 0.5).ceil().min(w - 1.0)).max(0.0) as u32;
            let r0 = (v - r - 0.5).floor().max(0.0) as u32;
            let r1 = ((v + r - 0.5).ceil().min(h - 1.0)).max(0.0) as u32;
            let r_px_flat = (f * r_world / z).max(1.0);
            for row in r0..=r1 {
                let dy = row as f64 + 0.5 - v;
                for col in c0..=c1 {
                    let dx = col as f64 + 0.5 - u;
                    let depth = match &plane {
                        Some((n, pc)) => {
                            // Ray through the pixel, linearised around the point's projection
                            // (exact without distortion).
                            let d = nalgebra::Vector3::new(pc[0] / z + dx / k.fx, pc[1] / z + dy / k.fy, 1.0);
                            let pcv = nalgebra::Vector3::new(pc[0], pc[1], pc[2]);
                            let denom = n.dot(&d);
                            let t = n.dot(&pcv) / denom;
                            let hit = d * t;
                            let inside = t > 0.0 && (hit - pcv).norm() <= r_world;
                            // Grazing discs (or a sub-pixel radius) fall back to the flat test.
                            if inside && denom.abs() > 0.05 {
                                t
                            } else if dx * dx + dy * dy <= 1.0 || (denom.abs() <= 0.05 && dx * dx + dy * dy <= r * r) {
                                z
                            } else {
                                continue;
                            }
                        }
                        None if dx * dx + dy * dy <= r_px_flat * r_px_flat => z,
                        None => continue,
                    };
                    let zf = depth as f32;
                    let pixel = row as usize * camera.width as usize + col as usize;
                    let cell = &mut buf.depth[pixel];
                    if zf < *cell {
                        *cell = zf;
                        on_nearer(pixel, i);
                    }
                }
            }
        }
    }

    /// Rasterises one triangle given as projected (u, v, z), calling `on_nearer(pixel)` where it
    /// becomes the nearest.
    fn triangle(&mut self, a: [f64; 3], b: [f64; 3], c: [f64; 3], mut on_nearer: impl FnMut(usize)) {
        let (w, h) = (self.width as f64, self.height as f64);
        let minx = a[0].min(b[0]).min(c[0]);
        let maxx = a[0].max(b[0]).max(c[0]);
        let miny = a[1].min(b[1]).min(c[1]);
        let maxy = a[1].max(b[1]).max(c[1]);
        if !(maxx >= 0.0 && maxy >= 0.0 && minx <= w && miny <= h) {
            return;
        }
        // The pixel centres (col + 0.5, row + 0.5) inside the bounding box; most triangles of a
        // dense scan cover a few pixels, so this is checked before anything else is computed.
        let c0 = ceil_to_i64(minx - 0.5).max(0);
        let c1 = floor_to_i64(maxx - 0.5).min(self.width as i64 - 1);
        let r0 = ceil_to_i64(miny - 0.5).max(0);
        let r1 = floor_to_i64(maxy - 0.5).min(self.height as i64 - 1);
        if c0 > c1 || r0 > r1 {
            return;
        }
        let area = edge(a, b, c);
        if !(area.abs() > 1e-12) {
            return;
        }
        let inv = 1.0 / area;
        let (iza, izb, izc) = (1.0 / a[2], 1.0 / b[2], 1.0 / c[2]);
        let width = self.width as usize;
        // A wide, well-shaped triangle covers about half its box: each row then tests only the
        // columns within a pixel of its span (the exact test below still decides each pixel,
        // so the buffer is the same; a small box, or a triangle with a sub-pixel edge or corners
        // far off the image, where rounding could move an edge's crossing, tests the box row).
        let len2 = |u: [f64; 3], v: [f64; 3]| (v[0] - u[0]).powi(2) + (v[1] - u[1]).powi(2);
        let spans = c1 - c0 >= 8
            && area.abs() >= 1.0
            && len2(a, b).min(len2(b, c)).min(len2(c, a)) >= 0.25
            && minx.abs().max(maxx.abs()).max(miny.abs()).max(maxy.abs()) <= 1e6;
        for row in r0 as usize..=r1 as usize {
            let py = row as f64 + 0.5;
            let (lo, hi) = if spans { row_span(a, b, c, area, py, c0, c1) } else { (c0, c1) };
            if lo > hi {
                continue;
            }
            let line = &mut self.depth[row * width..(row + 1) * width];
            for col in lo as usize..=hi as usize {
                let p = [col as f64 + 0.5, py, 0.0];
                let wa = edge(b, c, p) * inv;
                let wb = edge(c, a, p) * inv;
                let wc = 1.0 - wa - wb;
                if wa >= 0.0 && wb >= 0.0 && wc >= -1e-12 {
                    // 1/z is linear in the image; the division waits until the depth test
                    // passes (z < d ⇔ (1/z) · d > 1 for positive depths, d = ∞ included).
                    let iz = wa * iza + wb * izb + wc * izc;
                    let d = &mut line[col];
                    if iz * (*d as f64) > 1.0 {
                        let z = (1.0 / iz) as f32;
                        if z < *d {
                            *d = z;
                            on_nearer(row * width + col);
                        }
                    }
                }
            }
        }
    }
}

/// The columns `[lo, hi]` of `[c0, c1]` whose pixel centres on the line y = `py` lie within a
/// pixel of the triangle (a, b, c) of twice the signed area `area`: on each edge's inner side
/// (x = the edge's crossing of the line, ± 1 px), so every pixel the triangle covers is kept.
/// An edge along the line, or a crossing that is not finite, does not narrow the span.
#[inline]
fn row_span(a: [f64; 3], b: [f64; 3], c: [f64; 3], area: f64, py: f64, c0: i64, c1: i64) -> (i64, i64) {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for (u, v) in [(b, c), (c, a), (a, b)] {
        // edge(u, v, p) = k - d (x - u_x) keeps the sign of `area` inside.
        let d = v[1] - u[1];
        if d == 0.0 {
            continue;
        }
        let x = u[0] + (v[0] - u[0]) * (py - u[1]) / d;
        if !x.is_finite() {
            continue;
        }
        if (area > 0.0) == (d > 0.0) {
            hi = hi.min(x + 1.0);
        } else {
            lo = lo.max(x - 1.0);
        }
    }
    let lo = if lo.is_finite() { ceil_to_i64(lo - 0.5).max(c0) } else { c0 };
    let hi = if hi.is_finite() { floor_to_i64(hi - 0.5).min(c1) } else { c1 };
    (lo, hi)
}

/// ⌊x⌋ as an integer without a libm call (x finite or saturating; NaN gives 0).
#[inline]
fn floor_to_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x { t - 1 } else { t }
}

/// ⌈x⌉ as an integer without a libm call (as [`floor_to_i64`]).
#[inline]
fn ceil_to_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) < x { t + 1 } else { t }
}

/// Twice the signed area of the image triangle (a, b, p), from the x and y of each.
#[inline]
pub(crate) fn edge(a: [f64; 3], b: [f64; 3], p: [f64; 3]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// (u, v, z) of each point, `None` behind the camera.
pub fn project_all(camera: &Camera, points: &[[f64; 3]]) -> Vec<Option<[f64; 3]>> {
    points.par_iter().with_min_len(4096).map(|p| project_one(camera, *p)).collect()
}

/// `p`'s pixel and camera-space depth, `[u, v, z]` (`None` behind the camera).
#[inline]
fn project_one(camera: &Camera, p: [f64; 3]) -> Option<[f64; 3]> {
    let c = camera.to_camera(p);
    camera.project_camera_point(c).map(|uv| [uv[0], uv[1], c[2]])
}

/// Each point's local spacing: the median distance to its `k` nearest other points (0 for a
/// lone point).
pub fn local_spacing(points: &[[f64; 3]], k: usize) -> Result<Vec<f64>> {
    let index = NeighborIndex::build(points)?;
    Ok(points
        .par_iter()
        .with_min_len(1024)
        .map(|p| {
            let hood = index.k_nearest(p, k + 1);
            let d: Vec<f64> = hood.iter().skip(1).map(|h| h.1).collect();
            if d.is_empty() { 0.0 } else { d[d.len() / 2] }
        })
        .collect())
}

/// Where a world point is visible in a photo: it projects inside the image, is in front, and its
/// depth is within `tolerance` (world units) of the buffer's at the pixel that contains it.
/// Returns the pixel and the camera-space depth.
#[inline]
pub fn visible(camera: &Camera, buffer: &DepthBuffer, world: [f64; 3], tolerance: f64) -> Option<([f64; 2], f64)> {
    let c = camera.to_camera(world);
    let uv = camera.project_camera_point(c)?;
    let zb = buffer.depth_at(uv)?;
    ((c[2] - zb as f64).abs() < tolerance).then_some((uv, c[2]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Distortion, Intrinsics, Pose};

    fn cam() -> Camera {
        Camera::new("c", 64, 48, Intrinsics::centred(50.0, 64, 48), Distortion::None, Pose::default()).unwrap()
    }

    #[test]
    fn triangle_depth_is_perspective_correct() {
        // A slanted plane z = 2 + x; a big square of two triangles.
        let pts = [[-1.0, -1.0, 1.0], [1.0, -1.0, 3.0], [1.0, 1.0, 3.0], [-1.0, 1.0, 1.0]];
        let buf = DepthBuffer::rasterise_mesh(&cam(), &pts, &[[0, 1, 2], [0, 2, 3]]);
        let c = cam();
        for row in 0..48 {
            for col in 0..64 {
                let d = buf.at(col, row);
                if d.is_finite() {
                    let n = c.pixel_to_normalised([col as f64 + 0.5, row as f64 + 0.5]).unwrap();
                    // Ray (n x, n y, 1) t meets z = 2 + x at t = 2 / (1 - n_x).
                    let truth = 2.0 / (1.0 - n[0]);
                    assert!((d as f64 - truth).abs() < 1e-5, "{d} vs {truth}");
                }
            }
        }
        assert!(buf.covered() > 500);
    }

    #[test]
    fn row_spans_cover_every_pixel_of_the_box_scan() {
        // Seeded triangles of every shape (wide, slivers, large, partly off the image) drawn
        // with the per-row spans against every pixel centre of each box tested the same way.
        let (w, h) = (160u32, 120u32);
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut fast = DepthBuffer::new(w, h);
        let mut slow = DepthBuffer::new(w, h);
        for t in 0..3000 {
            let scale = [4.0, 40.0, 400.0][t % 3];
            let centre = [next() * 200.0 - 20.0, next() * 160.0 - 20.0];
            let mut corner = || [centre[0] + (next() - 0.5) * scale, centre[1] + (next() - 0.5) * scale, 1.0 + next()];
            let (a, b, mut c) = (corner(), corner(), corner());
            if t % 7 == 0 {
                // A sliver: c nearly on the line ab.
                let s = next();
                c = [a[0] + s * (b[0] - a[0]) + 0.01, a[1] + s * (b[1] - a[1]), c[2]];
            }
            fast.triangle(a, b, c, |_| {});
            let area = edge(a, b, c);
            if !(area.abs() > 1e-12) {
                continue;
            }
            let inv = 1.0 / area;
            let (iza, izb, izc) = (1.0 / a[2], 1.0 / b[2], 1.0 / c[2]);
            for row in 0..h {
                for col in 0..w {
                    let p = [col as f64 + 0.5, row as f64 + 0.5, 0.0];
                    let wa = edge(b, c, p) * inv;
                    let wb = edge(c, a, p) * inv;
                    let wc = 1.0 - wa - wb;
                    if wa >= 0.0 && wb >= 0.0 && wc >= -1e-12 {
                        let iz = wa * iza + wb * izb + wc * izc;
                        let d = &mut slow.depth[(row * w + col) as usize];
                        if iz * (*d as f64) > 1.0 {
                            let z = (1.0 / iz) as f32;
                            if z < *d {
                                *d = z;
                            }
                        }
                    }
                }
            }
        }
        assert!(slow.covered() > 1000);
        assert!(fast.depth.iter().zip(&slow.depth).all(|(x, y)| x.to_bits() == y.to_bits()));
    }

    #[test]
    fn nearer_triangle_wins() {
        let far = [[-5.0, -5.0, 10.0], [5.0, -5.0, 10.0], [0.0, 5.0, 10.0]];
        let near = [[-0.5, -0.5, 2.0], [0.5, -0.5, 2.0], [0.0, 0.5, 2.0]];
        let pts: Vec<[f64; 3]> = far.iter().chain(near.iter()).copied().collect();
        let buf = DepthBuffer::rasterise_mesh(&cam(), &pts, &[[3, 4, 5], [0, 1, 2]]);
        assert_eq!(buf.at(32, 24), 2.0);
        assert_eq!(buf.at(1, 47), f32::INFINITY);
        assert!(visible(&cam(), &buf, [0.0, 0.0, 2.0], 0.01).is_some());
        assert!(visible(&cam(), &buf, [0.0, 0.0, 10.0], 0.01).is_none());
    }
}
