//! The CPU renderer (`photofuse::render`) against ground truth made here: triangles of known
//! vertex colours seen by known cameras (ray-plane intersections give the true barycentric
//! weights), occlusion, the headlight's Lambert law, orbit views that frame the model, a
//! distorted camera that puts every vertex where `Camera::project` does, splatted clouds, the
//! points overlay, bad inputs, and the `render` subcommand.

mod common;

use common::{photofuse, s};
use photofuse::camera::{Camera, Distortion, Intrinsics, Pose};
use photofuse::cloud::{Colors, PointCloud};
use photofuse::io::ply::{PlyData, write_ply};
use photofuse::projection::DepthBuffer;
use photofuse::render::overlay::{OverlayParams, draw_points};
use photofuse::render::raster::Coverage;
use photofuse::render::shade::{ALBEDO, AMBIENT};
use photofuse::render::views::{ELEVATIONS_DEG, OrbitParams, fit_width, orbit_cameras, up_from_cameras};
use photofuse::render::{Model, RenderParams, Shading, render, render_each};

const W: u32 = 200;
const H: u32 = 150;
const F: f64 = 150.0;

/// A camera at the origin looking down +Z (Y down), no distortion.
fn front_camera() -> Camera {
    Camera::new("front", W, H, Intrinsics::centred(F, W, H), Distortion::None, Pose::default()).unwrap()
}

/// The ray through the centre of pixel (col, row) of [`front_camera`] meets the plane of
/// triangle `t` at this point.
fn hit(t: &[[f64; 3]; 3], col: u32, row: u32) -> [f64; 3] {
    let d = [(col as f64 + 0.5 - W as f64 / 2.0) / F, (row as f64 + 0.5 - H as f64 / 2.0) / F, 1.0];
    let n = normal(t);
    let s = dot(n, t[0]) / dot(n, d);
    d.map(|v| v * s)
}

/// Barycentric weights of `p` (in the triangle's plane) in triangle `t`.
fn barycentric3(t: &[[f64; 3]; 3], p: [f64; 3]) -> [f64; 3] {
    let n = normal(t);
    let area = dot(n, cross(sub(t[1], t[0]), sub(t[2], t[0])));
    let a = dot(n, cross(sub(t[1], p), sub(t[2], p))) / area;
    let b = dot(n, cross(sub(t[2], p), sub(t[0], p))) / area;
    [a, b, 1.0 - a - b]
}

fn normal(t: &[[f64; 3]; 3]) -> [f64; 3] {
    cross(sub(t[1], t[0]), sub(t[2], t[0]))
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn exact() -> RenderParams {
    RenderParams { samples_per_side: 1, ..RenderParams::default() }
}

#[test]
fn vertex_colours_are_interpolated_perspective_correctly() {
    // A strongly slanted triangle (depths 4 to 8): interpolation affine in the image would be off
    // by tens of code values.
    let tri = [[-1.0, -1.0, 4.0], [1.5, -0.8, 8.0], [0.0, 1.2, 5.0]];
    let colours = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let model = Model::new("triangle", tri.to_vec(), vec![[0, 1, 2]], Some(colours.to_vec()), None).unwrap();
    let r = render(&model, &front_camera(), &exact()).unwrap();
    let (mut inside, mut outside, mut worst) = (0, 0, 0i32);
    for row in 0..H {
        for col in 0..W {
            let l = barycentric3(&tri, hit(&tri, col, row));
            let px = r.image.get_pixel(col, row).0;
            if l.iter().all(|&v| v > 0.02) {
                assert_eq!(px[3], 255, "({col}, {row}) inside is covered");
                for ch in 0..3 {
                    let truth = 255.0 * (0..3).map(|k| l[k] * colours[k][ch] as f64).sum::<f64>();
                    worst = worst.max((px[ch] as i32 - truth.round() as i32).abs());
                }
                inside += 1;
            } else if l.iter().any(|&v| v < -0.02) {
                assert_eq!(px, [255, 255, 255, 255], "({col}, {row}) outside is background");
                outside += 1;
            }
        }
    }
    assert!(inside > 1000 && outside > 10000, "{inside} inside, {outside} outside");
    assert!(worst <= 1, "largest error {worst} code values");
}

#[test]
fn the_nearer_face_hides_the_farther_in_any_order() {
    let quad = |z: f64, h: f64| vec![[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]];
    let mut points = quad(10.0, 4.0);
    points.extend(quad(5.0, 0.5));
    let mut colours = vec![[0.0, 0.0, 1.0]; 4];
    colours.extend([[1.0, 0.0, 0.0]; 4]);
    let far_first = vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
    let near_first = vec![[4, 5, 6], [4, 6, 7], [0, 1, 2], [0, 2, 3]];
    let cam = front_camera();
    let images: Vec<_> = [far_first, near_first]
        .into_iter()
        .map(|faces| {
            let model = Model::new("quads", points.clone(), faces, Some(colours.clone()), None).unwrap();
            render(&model, &cam, &exact()).unwrap().image
        })
        .collect();
    assert_eq!(images[0], images[1]);
    // The near square spans ±0.5 / 5 · 150 = ±15 px around the centre.
    assert_eq!(images[0].get_pixel(100, 75).0, [255, 0, 0, 255]);
    assert_eq!(images[0].get_pixel(110, 80).0, [255, 0, 0, 255]);
    assert_eq!(images[0].get_pixel(120, 75).0, [0, 0, 255, 255]);
    assert_eq!(images[0].get_pixel(50, 30).0, [0, 0, 255, 255]);
    assert_eq!(images[0].get_pixel(10, 10).0, [255, 255, 255, 255]);
}

#[test]
fn the_coverage_depth_is_the_projections_depth_buffer() {
    let (mut points, faces) = photofuse::synthetic::textured::vase_mesh(90, 40);
    photofuse::synthetic::textured::add_relief(&mut points, 3, 0.1, 4);
    let cam = &photofuse::synthetic::textured::ring_cameras(4, 320, 240)[1];
    let model = Model::new("vase", points.clone(), faces.clone(), None, None).unwrap();
    let cover = Coverage::new(&model, cam, 1.0);
    assert_eq!(cover.depth, DepthBuffer::rasterise_mesh(cam, &points, &faces));
    assert!(cover.covered() > 5000);
    assert_eq!(cover.covered(), cover.depth.covered());
    // A cloud: the projection's oriented splats.
    let cloud = Model::new("cloud", points.clone(), Vec::new(), None, None).unwrap();
    let cover = Coverage::new(&cloud, cam, 1.0);
    let spacing = photofuse::projection::visibility::local_spacing(&points, 8).unwrap();
    assert_eq!(cover.depth, DepthBuffer::splat_points(cam, &points, Some(cloud.normals()), &spacing, 1.0));
}

#[test]
fn shaded_geometry_follows_lamberts_law_under_a_headlight() {
    // The plane z = 5 + 0.8 x, seen from the origin.
    let points = vec![[-1.0, -1.0, 4.2], [1.0, -1.0, 5.8], [1.0, 1.0, 5.8], [-1.0, 1.0, 4.2]];
    let faces = vec![[0, 1, 2], [0, 2, 3]];
    let model = Model::new("plane", points.clone(), faces, Some(vec![[1.0; 3]; 4]), None).unwrap();
    let cam = front_camera();
    let shaded =
        render(&model, &cam, &RenderParams { shading: Shading::Geometry, background: [0; 4], ..exact() }).unwrap();
    let unlit = render(&model, &cam, &exact()).unwrap();
    let tri = [points[0], points[1], points[2]];
    let n = normal(&tri);
    let n_len = dot(n, n).sqrt();
    let mut checked = 0;
    let mut worst = 0i32;
    for row in 0..H {
        for col in 0..W {
            if shaded.image.get_pixel(col, row).0[3] == 0 {
                continue;
            }
            let x = hit(&tri, col, row);
            let cos = (dot(n, x) / (n_len * dot(x, x).sqrt())).abs();
            let truth = 255.0 * ALBEDO as f64 * (AMBIENT as f64 + (1.0 - AMBIENT as f64) * cos);
            let px = shaded.image.get_pixel(col, row).0;
            assert!(px[0] == px[1] && px[1] == px[2], "grey");
            worst = worst.max((px[0] as i32 - truth.round() as i32).abs());
            checked += 1;
        }
    }
    assert!(checked > 3000, "{checked}");
    assert!(worst <= 1, "largest error {worst} code values");
    assert_ne!(shaded.image, unlit.image);
}

/// Points, faces and vertex colours.
type ColouredMesh = (Vec<[f64; 3]>, Vec<[u32; 3]>, Vec<[f32; 3]>);

/// A vase whose vertex colours encode their positions (smoothly, 0..1).
fn position_coloured_vase() -> ColouredMesh {
    let (mut points, faces) = photofuse::synthetic::textured::vase_mesh(240, 120);
    photofuse::synthetic::textured::add_relief(&mut points, 3, 0.1, 4);
    let b = photofuse::cloud::bounds_of(&points).unwrap();
    let colours =
        points.iter().map(|p| [0, 1, 2].map(|k| ((p[k] - b.min[k]) / (b.max[k] - b.min[k])) as f32)).collect();
    (points, faces, colours)
}

#[test]
fn a_distorted_cameras_rendering_puts_each_vertex_where_camera_project_does() {
    let (points, faces, colours) = position_coloured_vase();
    let model = Model::new("vase", points.clone(), faces, Some(colours.clone()), None).unwrap();
    let base = photofuse::synthetic::textured::ring_cameras(4, 640, 480)[0].clone();
    // Strong barrel distortion: vertices move by up to about 15 px.
    let cam = base.with_distortion(Distortion::Radial { k1: -1.0, k2: 0.3 });
    let r = render(&model, &cam, &exact()).unwrap();
    let colour_error = |uv: [f64; 2], c: &[f32; 3]| {
        let px = r.image.get_pixel(uv[0] as u32, uv[1] as u32).0;
        (0..3).map(|k| (px[k] as f64 - 255.0 * c[k] as f64).abs()).fold(0.0, f64::max)
    };
    let (mut checked, mut moved, mut at_distorted, mut at_pinhole) = (0, 0, 0.0, 0.0);
    for (p, c) in points.iter().zip(&colours) {
        let z = cam.to_camera(*p)[2];
        let Some(uv) = cam.project(*p) else { continue };
        let Some(d) = r.depth.depth_at(uv) else { continue };
        // Visible vertices only (not hidden behind the vase's near side).
        if (d as f64 - z).abs() >= 1e-3 * z {
            continue;
        }
        let err = colour_error(uv, c);
        // Neighbouring vertices differ by about 3 code values in the fastest channel.
        assert!(err <= 4.0, "vertex at {uv:?}: error {err} for {c:?}");
        checked += 1;
        // Where the pinhole part alone would put it, the rendering shows another part of the vase.
        let flat = base.project(*p).unwrap();
        if (flat[0] - uv[0]).hypot(flat[1] - uv[1]) > 8.0 {
            moved += 1;
            at_distorted += err;
            at_pinhole += colour_error(flat, c);
        }
    }
    assert!(checked > 5000, "{checked} visible vertices checked");
    assert!(moved > 500, "{moved} vertices moved by the distortion");
    assert!(
        at_pinhole > 3.0 * at_distorted,
        "mean error {} at the pinhole pixel vs {}",
        at_pinhole / moved as f64,
        at_distorted / moved as f64
    );
}

#[test]
fn orbit_views_frame_the_whole_model_and_see_its_top() {
    let (points, faces, colours) = position_coloured_vase();
    let model = Model::new("vase", points.clone(), faces, Some(colours), None).unwrap();
    let (centre, radius) = model.bounding_sphere();
    for views in [1, 6, 8] {
        let params = OrbitParams { views, width: 400, height: 300, up: [0.0, 0.0, 2.0], ..Default::default() };
        let cams = orbit_cameras(centre, radius, &params).unwrap();
        assert_eq!(cams.len(), views);
        assert_eq!(cams, orbit_cameras(centre, radius, &params).unwrap(), "deterministic");
        for (k, cam) in cams.iter().enumerate() {
            // Every vertex lands inside the frame, clear of the border.
            for p in &points {
                let uv = cam.project(*p).expect("in front");
                assert!(uv[0] > 5.0 && uv[1] > 5.0 && uv[0] < 395.0 && uv[1] < 295.0, "view {k}: {uv:?}");
            }
            // Looking at the centre from the planned elevation.
            let c = cam.centre();
            let to = sub(c, centre);
            let el = (to[2] / dot(to, to).sqrt()).asin().to_degrees();
            assert!((el - ELEVATIONS_DEG[k % 3]).abs() < 1e-9, "view {k}: elevation {el}");
            let look = cam.project(centre).unwrap();
            assert!((look[0] - 200.0).abs() < 1e-6 && (look[1] - 150.0).abs() < 1e-6);
            let r = render(&model, cam, &exact()).unwrap();
            let covered = r.image.pixels().filter(|p| p.0[3] == 255 && p.0 != [255; 4]).count();
            assert!(covered > 400 * 300 / 10, "view {k}: {covered} pixels of the model");
        }
        if views >= 6 {
            assert!(cams.iter().any(
                |c| sub(c.centre(), centre)[2] > 0.8 * dot(sub(c.centre(), centre), sub(c.centre(), centre)).sqrt()
            ));
        }
    }
    // Image up follows `up`: the vase's top (high z) is drawn above its foot.
    let cams = orbit_cameras(centre, radius, &OrbitParams { views: 3, ..Default::default() }).unwrap();
    for cam in &cams {
        let top = cam.project([centre[0], centre[1], centre[2] + 0.5 * radius]).unwrap();
        let foot = cam.project([centre[0], centre[1], centre[2] - 0.5 * radius]).unwrap();
        assert!(top[1] < foot[1]);
    }
    // The photographers' up: cameras of a ring around the vase hold +Z up.
    let ring = photofuse::synthetic::textured::ring_cameras(8, 320, 240);
    let up = up_from_cameras(&ring).unwrap();
    assert!(up[2] > 0.95, "{up:?}");
    assert_eq!(up_from_cameras(&[]), None);
}

#[test]
fn a_photos_camera_scaled_to_a_thumbnail_sees_the_same() {
    let (points, faces, colours) = position_coloured_vase();
    let model = Model::new("vase", points.clone(), faces, Some(colours), None).unwrap();
    let cam = photofuse::synthetic::textured::ring_cameras(4, 1600, 1200)[2].with_distortion(Distortion::OpenCv {
        k1: -0.1,
        k2: 0.01,
        p1: 0.001,
        p2: -0.002,
    });
    let thumb = fit_width(&cam, 400);
    assert_eq!((thumb.width, thumb.height), (400, 300));
    assert_eq!(fit_width(&thumb, 800), thumb, "never enlarged");
    for p in points.iter().step_by(97) {
        let (a, b) = (cam.project(*p).unwrap(), thumb.project(*p).unwrap());
        assert!((a[0] / 4.0 - b[0]).abs() < 1e-9 && (a[1] / 4.0 - b[1]).abs() < 1e-9);
    }
    let r = render(&model, &thumb, &RenderParams::default()).unwrap();
    assert_eq!(r.image.dimensions(), (400, 300));
}

#[test]
fn clouds_without_faces_are_splatted_in_their_colours() {
    // A 60 × 60 grid on z = 5, coloured by column.
    let mut points = Vec::new();
    let mut colours = Vec::new();
    for j in 0..60 {
        for i in 0..60 {
            points.push([-1.0 + 2.0 * i as f64 / 59.0, -1.0 + 2.0 * j as f64 / 59.0, 5.0]);
            colours.push(if i < 30 { [1.0, 0.0, 0.0] } else { [0.0, 0.0, 1.0] });
        }
    }
    let model = Model::new("grid", points, Vec::new(), Some(colours), None).unwrap();
    let r = render(&model, &front_camera(), &exact()).unwrap();
    // The grid spans ±30 px around the centre: holes-free, red on the left, blue on the right.
    for row in 50..100 {
        for col in 72..128 {
            let px = r.image.get_pixel(col, row).0;
            let expect = if col < 99 {
                [255, 0, 0, 255]
            } else if col > 101 {
                [0, 0, 255, 255]
            } else {
                continue;
            };
            assert_eq!(px, expect, "({col}, {row})");
        }
    }
    assert_eq!(r.image.get_pixel(20, 20).0, [255, 255, 255, 255]);
    let shaded = render(&model, &front_camera(), &RenderParams { shading: Shading::Geometry, ..exact() }).unwrap();
    // PCA normals of the plane face the camera: near full light at the centre.
    let px = shaded.image.get_pixel(100, 75).0;
    assert!((px[0] as f64 - 255.0 * ALBEDO as f64).abs() <= 2.0, "{px:?}");
}

#[test]
fn supersampling_smooths_edges_and_a_transparent_background_is_transparent() {
    let tri = vec![[-1.0, -1.0, 5.0], [1.0, -0.9, 5.0], [0.1, 1.0, 5.0]];
    let model = Model::new("t", tri, vec![[0, 1, 2]], Some(vec![[0.0, 0.5, 1.0]; 3]), None).unwrap();
    let params = RenderParams { samples_per_side: 4, background: [0, 0, 0, 0], ..RenderParams::default() };
    let r = render(&model, &front_camera(), &params).unwrap();
    let alphas: std::collections::BTreeSet<u8> = r.image.pixels().map(|p| p.0[3]).collect();
    assert!(alphas.contains(&0) && alphas.contains(&255) && alphas.len() > 5, "partial coverage at edges");
    // Colour is not darkened by the transparent background at the edges.
    for p in r.image.pixels().filter(|p| p.0[3] > 0) {
        assert!((p.0[1] as i32 - 128).abs() <= 1 && p.0[2] == 255, "{:?}", p.0);
    }
    assert_eq!(r.image.get_pixel(0, 0).0, [0, 0, 0, 0]);
    assert_eq!(r.depth.width, W);
}

#[test]
fn the_overlay_draws_the_points_the_surface_does_not_hide() {
    let points = vec![[-1.0, -1.0, 5.0], [1.0, -1.0, 5.0], [1.0, 1.0, 5.0], [-1.0, 1.0, 5.0]];
    let model = Model::new("quad", points, vec![[0, 1, 2], [0, 2, 3]], Some(vec![[0.5; 3]; 4]), None).unwrap();
    let cam = front_camera();
    let base = render(&model, &cam, &exact()).unwrap();
    let sfm = [[0.1, 0.1, 4.9], [-0.2, 0.1, 7.0], [40.0, 0.0, 5.0], [0.0, 0.0, -3.0]];
    let mut a = base.clone();
    let occluding = OverlayParams { occlusion_tolerance: Some(0.2), outline: None, ..OverlayParams::default() };
    assert_eq!(draw_points(&mut a, &cam, &sfm, &occluding).unwrap(), 1);
    let uv = cam.project(sfm[0]).unwrap();
    assert_eq!(a.image.get_pixel(uv[0] as u32, uv[1] as u32).0, occluding.colour);
    let hidden = cam.project(sfm[1]).unwrap();
    assert_eq!(a.image.get_pixel(hidden[0] as u32, hidden[1] as u32).0, [128, 128, 128, 255]);
    let mut b = base.clone();
    assert_eq!(
        draw_points(&mut b, &cam, &sfm, &OverlayParams { outline: None, ..OverlayParams::default() }).unwrap(),
        2
    );
    assert_eq!(b.image.get_pixel(hidden[0] as u32, hidden[1] as u32).0, occluding.colour);
    // Only pixels near the two dots changed.
    let changed = base.image.pixels().zip(b.image.pixels()).filter(|(x, y)| x != y).count();
    assert!(changed > 10 && changed < 60, "{changed}");
    let wrong = fit_width(&photofuse::synthetic::textured::ring_cameras(1, 400, 300)[0], 100);
    assert!(draw_points(&mut b, &wrong, &sfm, &occluding).unwrap_err().to_string().contains("camera"));
}

#[test]
fn several_colourings_from_one_rasterisation_equal_separate_renderings() {
    let (points, faces, colours) = position_coloured_vase();
    let model = Model::new("vase", points, faces, Some(colours.clone()), None).unwrap();
    let other: Vec<[f32; 3]> = colours.iter().map(|c| [c[2], c[0], c[1]]).collect();
    let cam = &photofuse::synthetic::textured::ring_cameras(3, 400, 300)[1];
    let params = RenderParams::default();
    let each = render_each(&model, cam, &params, &[Some(&colours), None, Some(&other)]).unwrap();
    let one = |m: &Model, shading| render(m, cam, &RenderParams { shading, ..params }).unwrap().image;
    assert_eq!(each[0].image, one(&model, Shading::Colour));
    assert_eq!(each[1].image, one(&model, Shading::Geometry));
    assert_eq!(each[2].image, one(&model.with_colors(other.clone()).unwrap(), Shading::Colour));
    assert_ne!(each[0].image, each[2].image);
    let e = render_each(&model, cam, &params, &[None, Some(&other[1..])]).unwrap_err().to_string();
    assert!(e.contains("colourings[1]"), "{e}");
}

#[test]
fn bad_inputs_are_refused_naming_what_is_wrong() {
    let tri = vec![[0.0, 0.0, 5.0], [1.0, 0.0, 5.0], [0.0, 1.0, 5.0]];
    let e = Model::new("empty.ply", Vec::new(), Vec::new(), None, None).unwrap_err().to_string();
    assert!(e.contains("empty.ply") && e.contains("0 points"), "{e}");
    let mut nan = tri.clone();
    nan[2][1] = f64::NAN;
    let e = Model::new("nan.ply", nan, vec![[0, 1, 2]], None, None).unwrap_err().to_string();
    assert!(e.contains("nan.ply") && e.contains("point 2"), "{e}");
    let e = Model::new("faces.ply", tri.clone(), vec![[0, 1, 3]], None, None).unwrap_err().to_string();
    assert!(e.contains("faces.ply") && e.contains("face 0"), "{e}");
    let e = Model::new("c.ply", tri.clone(), vec![[0, 1, 2]], Some(vec![[0.0; 3]; 2]), None).unwrap_err().to_string();
    assert!(e.contains("2 colours for 3 points"), "{e}");
    let bare = Model::new("bare.ply", tri.clone(), vec![[0, 1, 2]], None, None).unwrap();
    let e = render(&bare, &front_camera(), &RenderParams::default()).unwrap_err().to_string();
    assert!(e.contains("shading") && e.contains("no colours"), "{e}");
    let e = render(
        &bare,
        &front_camera(),
        &RenderParams { samples_per_side: 9, shading: Shading::Geometry, ..RenderParams::default() },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("samples_per_side"), "{e}");
    let e = orbit_cameras([0.0; 3], 1.0, &OrbitParams { views: 0, ..Default::default() }).unwrap_err().to_string();
    assert!(e.contains("views"), "{e}");
    let e = orbit_cameras([0.0; 3], 1.0, &OrbitParams { up: [0.0; 3], ..Default::default() }).unwrap_err().to_string();
    assert!(e.contains("up"), "{e}");
    let e = orbit_cameras([0.0; 3], 0.0, &OrbitParams::default()).unwrap_err().to_string();
    assert!(e.contains("model"), "{e}");
}

/// Writes a coloured vase PLY (and, without `colours`, a bare one) into `dir`.
fn write_vase(dir: &std::path::Path, name: &str, colours: bool) -> std::path::PathBuf {
    let (points, faces, c) = position_coloured_vase();
    let colors = colours.then(|| Colors::Rgb8(c.iter().map(|v| v.map(|x| (x * 255.0).round() as u8)).collect()));
    let path = dir.join(name);
    write_ply(&path, &PlyData { cloud: PointCloud { points, normals: None, colors }, faces, ..Default::default() })
        .unwrap();
    path
}

#[test]
fn the_render_subcommand_writes_one_png_per_view_and_camera() {
    let dir = tempfile::tempdir().unwrap();
    let scan = write_vase(dir.path(), "coloured.ply", true);
    let cams = photofuse::synthetic::textured::ring_cameras(3, 1200, 900);
    let model_dir = dir.path().join("model");
    photofuse::io::cameras::write_camera_set(&model_dir, &photofuse::camera::CameraSet { cameras: cams, points: None })
        .unwrap();
    let out = dir.path().join("out");
    let (ok, stdout, stderr) = photofuse(&[
        "render",
        "--scan",
        s(&scan),
        "--out",
        s(&out),
        "--views",
        "4",
        "--camera",
        s(&model_dir),
        "--width",
        "800",
    ]);
    assert!(ok, "{stderr}");
    let mut names: Vec<String> =
        std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names.len(), 7, "{names:?}");
    assert_eq!(&names[..3], ["camera_00_view00.png", "camera_01_view01.png", "camera_02_view02.png"]);
    assert_eq!(&names[3..], ["view_00.png", "view_01.png", "view_02.png", "view_03.png"]);
    assert_eq!(stdout.matches("wrote ").count(), 7, "{stdout}");
    assert_eq!(image::image_dimensions(out.join("view_00.png")).unwrap(), (800, 600));
    assert_eq!(image::image_dimensions(out.join("camera_01_view01.png")).unwrap(), (800, 600));

    // The same bytes on one thread and on four.
    let mut bytes = Vec::new();
    for threads in ["1", "4"] {
        let o = dir.path().join(format!("t{threads}"));
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_photofuse"))
            .args(["render", "--scan", s(&scan), "--out", s(&o), "--views", "2", "--width", "400", "--shaded"])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(status.status.success());
        bytes.push((std::fs::read(o.join("view_00.png")).unwrap(), std::fs::read(o.join("view_01.png")).unwrap()));
    }
    assert_eq!(bytes[0], bytes[1]);

    // A PLY without colours is rendered shaded, with a note.
    let bare = write_vase(dir.path(), "bare.ply", false);
    let (ok, _, stderr) =
        photofuse(&["render", "--scan", s(&bare), "--out", s(&out), "--views", "1", "--width", "200"]);
    assert!(ok && stderr.contains("no vertex colours") && stderr.contains("shaded"), "{stderr}");
}

#[test]
fn the_render_subcommand_names_the_bad_argument() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let missing = dir.path().join("missing.ply");
    let (ok, _, stderr) = photofuse(&["render", "--scan", s(&missing), "--out", s(&out)]);
    assert!(!ok && stderr.contains("missing.ply"), "{stderr}");
    let scan = write_vase(dir.path(), "v.ply", true);
    let (ok, _, stderr) = photofuse(&["render", "--scan", s(&scan), "--out", s(&out), "--views", "0"]);
    assert!(!ok && stderr.contains("--views"), "{stderr}");
    let (ok, _, stderr) = photofuse(&["render", "--scan", s(&scan), "--out", s(&out), "--up", "0,0,0"]);
    assert!(!ok && stderr.contains("--up"), "{stderr}");
    let (ok, _, stderr) = photofuse(&["render", "--scan", s(&scan), "--out", s(&out), "--camera", s(&missing)]);
    assert!(!ok && stderr.contains("missing.ply"), "{stderr}");
    let empty = dir.path().join("empty.ply");
    write_ply(&empty, &PlyData::default()).unwrap();
    let (ok, _, stderr) = photofuse(&["render", "--scan", s(&empty), "--out", s(&out)]);
    assert!(!ok && stderr.contains("empty.ply") && stderr.contains("0 points"), "{stderr}");
    let nan = dir.path().join("nan.ply");
    let cloud = PointCloud::from_points(vec![[0.0; 3], [1.0, f64::NAN, 0.0], [0.0, 1.0, 0.0]]);
    write_ply(&nan, &PlyData { cloud, faces: vec![[0, 1, 2]], ..Default::default() }).unwrap();
    let (ok, _, stderr) = photofuse(&["render", "--scan", s(&nan), "--out", s(&out)]);
    assert!(!ok && stderr.contains("nan.ply") && stderr.contains("point 1"), "{stderr}");
    assert!(!out.join("view_00.png").exists(), "nothing written on errors");
}
