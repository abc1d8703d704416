//! The report's renderings (`crate::render`): the coloured model from six views around it, the
//! plain blend beside the corrected colours when the correction ran; the bare geometry, shaded;
//! the SfM points over the scan; and, on demand (an HTML `<details>`), a few photos beside the
//! rendering from their own cameras.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use image::RgbImage;

use crate::camera::Camera;
use crate::error::Result;
use crate::render::compose::{side_by_side, thumbnail};
use crate::render::overlay::{OverlayParams, draw_points};
use crate::render::views::{self, OrbitParams};
use crate::render::{Model, RenderParams, Rendering, render_each};

/// Width of each rendering, pixels (height 3/4 of it).
pub const VIEW_WIDTH: u32 = 800;

/// Views around the model.
pub const ORBIT_VIEWS: usize = 6;

/// Photos shown beside the rendering from their cameras, at most (spread over the photo list).
pub const PHOTO_VIEWS: usize = 4;

/// The grey of points no photo saw (figures only; the coloured PLY has no such colour).
pub const UNSEEN_GREY: [f32; 3] = [0.6, 0.6, 0.6];

/// Pixels between the panels of a figure.
const GAP: u32 = 8;

/// Writes the renderings into `figures_dir` and returns the report's HTML section (image paths
/// `report/<file>`).
pub(crate) fn write_rendering_section(figures_dir: &Path, a: &super::RunArtifacts<'_>) -> Result<String> {
    let faces = &a.scan.faces;
    let normals = a.coloured.cloud.normals.clone().filter(|n| n.len() == a.scan.cloud.points.len());
    let inputs = SectionInputs {
        points: &a.scan.cloud.points,
        faces,
        normals,
        before: a.field.correction.as_ref().map(|c| c.blended.as_slice()),
        after: &a.field.colors,
        seen: &a.field.n_photos,
        cameras: &a.cameras.cameras,
        photo_paths: a.photo_paths,
        sfm_points: a.cameras.points.as_ref().map(|p| p.cloud.points.as_slice()),
    };
    write_section(figures_dir, &inputs)
}

/// What the section shows, borrowed from the run.
struct SectionInputs<'a> {
    points: &'a [[f64; 3]],
    faces: &'a [[u32; 3]],
    normals: Option<Vec<[f32; 3]>>,
    /// The blend before correction (when the correction ran).
    before: Option<&'a [[f32; 3]]>,
    /// The colours of the coloured model.
    after: &'a [[f32; 3]],
    /// Photos per point (0: unseen).
    seen: &'a [u16],
    /// The photos' cameras in the scan's frame, and their files.
    cameras: &'a [Camera],
    photo_paths: &'a [PathBuf],
    /// The SfM points in the scan's frame.
    sfm_points: Option<&'a [[f64; 3]]>,
}

fn write_section(dir: &Path, s: &SectionInputs<'_>) -> Result<String> {
    let with_unseen = |c: &[[f32; 3]]| -> Vec<[f32; 3]> {
        c.iter().zip(s.seen).map(|(c, &k)| if k > 0 { *c } else { UNSEEN_GREY }).collect()
    };
    let after = with_unseen(s.after);
    let before = s.before.map(with_unseen);
    let model = Model::new("scan", s.points.to_vec(), s.faces.to_vec(), None, s.normals.clone())?;
    let (centre, radius) = model.bounding_sphere();
    let up = views::up_from_cameras(s.cameras).unwrap_or([0.0, 0.0, 1.0]);
    let orbit =
        OrbitParams { views: ORBIT_VIEWS, width: VIEW_WIDTH, height: VIEW_WIDTH * 3 / 4, up, ..Default::default() };
    let cameras = views::orbit_cameras(centre, radius, &orbit)?;
    let params = RenderParams { samples_per_side: 2, ..RenderParams::default() };
    let white = [255, 255, 255];

    let mut html = String::from("<h2>Renderings</h2>\n");
    let _ = writeln!(
        html,
        "<p>The coloured model from {ORBIT_VIEWS} views around it, rendered by photofuse's CPU renderer ({VIEW_WIDTH} × {} \
         pixels each, unlit: colour is colour; points no photo saw are grey){}. Click a figure for full size.</p>",
        VIEW_WIDTH * 3 / 4,
        if before.is_some() {
            ": the plain blend (before correction) on the left, the corrected colours on the right"
        } else {
            ""
        }
    );
    // Each view rasterised once for the blend, the correction and (two opposite views) the bare
    // geometry.
    let geometry_views = [0, ORBIT_VIEWS / 2];
    let mut geometry: Vec<Rendering> = Vec::new();
    for (k, cam) in cameras.iter().enumerate() {
        let mut looks: Vec<Option<&[[f32; 3]]>> = before.iter().map(|b| Some(b.as_slice())).collect();
        looks.push(Some(after.as_slice()));
        if geometry_views.contains(&k) {
            looks.push(None);
        }
        let mut renders = render_each(&model, cam, &params, &looks)?;
        if geometry_views.contains(&k) {
            geometry.extend(renders.pop());
        }
        let rgb: Vec<RgbImage> = renders.iter().map(|r| r.rgb()).collect();
        let img = side_by_side(&rgb.iter().collect::<Vec<_>>(), GAP, white);
        let file = format!("render_{}.png", cam.name);
        save(dir, &file, &img)?;
        let _ = writeln!(html, "<p><a href=\"report/{file}\"><img src=\"report/{file}\"></a></p>");
    }

    // The bare geometry from two opposite views, and the SfM points over it.
    let pair = geometry_views.map(|k| &cameras[k]);
    let rgb: Vec<RgbImage> = geometry.iter().map(|r| r.rgb()).collect();
    save(dir, "render_geometry.png", &side_by_side(&[&rgb[0], &rgb[1]], GAP, white))?;
    html.push_str(
        "<h3>Bare geometry</h3><p>The scan without colour, lit from the viewpoint (a headlight), from two opposite \
         views.</p>\n<p><a href=\"report/render_geometry.png\"><img src=\"report/render_geometry.png\"></a></p>\n",
    );
    if let Some(sfm) = s.sfm_points.filter(|p| !p.is_empty()) {
        let overlay = OverlayParams { occlusion_tolerance: Some(0.02 * radius), ..OverlayParams::default() };
        let mut drawn = 0;
        let mut panels = Vec::new();
        for (mut r, cam) in geometry.into_iter().zip(pair) {
            drawn += draw_points(&mut r, cam, sfm, &overlay)?;
            panels.push(r.rgb());
        }
        save(dir, "render_sfm_points.png", &side_by_side(&[&panels[0], &panels[1]], GAP, white))?;
        let _ = writeln!(
            html,
            "<h3>SfM points on the scan</h3><p>The {} SfM points, moved into the scan's frame, as red dots over the \
             bare geometry (the same two views; {drawn} dots drawn in all, the points hidden by the scan left \
             out): on a good registration they lie on the surface.</p>\n<p><a href=\"report/render_sfm_points.png\">\
             <img src=\"report/render_sfm_points.png\"></a></p>",
            sfm.len()
        );
    }

    // A few photos beside the model seen from their cameras, on demand.
    let n = s.cameras.len().min(s.photo_paths.len());
    let picks: Vec<usize> =
        if n <= PHOTO_VIEWS { (0..n).collect() } else { (0..PHOTO_VIEWS).map(|k| k * n / PHOTO_VIEWS).collect() };
    if !picks.is_empty() {
        let _ = writeln!(
            html,
            "<details><summary>From the photos' viewpoints ({} of {n} photos): the photo | the coloured model from its \
             camera</summary>",
            picks.len()
        );
        for &k in &picks {
            let cam = views::fit_width(&s.cameras[k], VIEW_WIDTH);
            let photo = crate::io::image_decode::decode_file(&s.photo_paths[k])?.to_rgb8();
            let photo = thumbnail(&photo, cam.width, cam.height);
            let rendering = render_each(&model, &cam, &params, &[Some(after.as_slice())])?.remove(0).rgb();
            let stem = Path::new(&s.cameras[k].name).file_stem().unwrap_or_default().to_string_lossy().into_owned();
            let file = format!("render_photo_{k:02}_{}.png", file_safe(&stem));
            save(dir, &file, &side_by_side(&[&photo, &rendering], GAP, white))?;
            let _ = writeln!(
                html,
                "<p>{}<br><a href=\"report/{file}\"><img src=\"report/{file}\"></a></p>",
                esc(&s.cameras[k].name)
            );
        }
        html.push_str("</details>\n");
    }
    Ok(html)
}

fn save(dir: &Path, file: &str, img: &RgbImage) -> Result<()> {
    crate::io::atomic::save_png_atomic(&dir.join(file), &image::DynamicImage::ImageRgb8(img.clone()))
}

/// `s` with every character but ASCII letters, digits, `-` and `_` replaced by `_` (a file name
/// that needs no escaping in a URL).
fn file_safe(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_section_shows_blend_and_correction_side_by_side_and_the_photos_on_demand() {
        let (mut points, faces) = crate::synthetic::textured::vase_mesh(120, 60);
        crate::synthetic::textured::add_relief(&mut points, 3, 0.1, 4);
        let n = points.len();
        let before: Vec<[f32; 3]> = (0..n).map(|i| [0.8, 0.2, (i % 7) as f32 / 7.0]).collect();
        let after: Vec<[f32; 3]> = (0..n).map(|i| [0.2, 0.8, (i % 5) as f32 / 5.0]).collect();
        let mut seen = vec![2u16; n];
        seen[..n / 10].fill(0);
        let cameras = crate::synthetic::textured::ring_cameras(6, 1600, 1200);
        let dir = tempfile::tempdir().unwrap();
        let photos: Vec<PathBuf> = cameras
            .iter()
            .map(|c| {
                let p = dir.path().join(format!("{}.png", c.name.trim_end_matches(".png")));
                RgbImage::from_pixel(c.width, c.height, image::Rgb([10, 20, 30])).save(&p).unwrap();
                p
            })
            .collect();
        let sfm: Vec<[f64; 3]> = points.iter().step_by(50).copied().collect();
        let figures = dir.path().join("report");
        std::fs::create_dir_all(&figures).unwrap();
        let inputs = SectionInputs {
            points: &points,
            faces: &faces,
            normals: None,
            before: Some(&before),
            after: &after,
            seen: &seen,
            cameras: &cameras,
            photo_paths: &photos,
            sfm_points: Some(&sfm),
        };
        let html = write_section(&figures, &inputs).unwrap();
        for k in 0..ORBIT_VIEWS {
            let file = format!("render_view_{k:02}.png");
            assert!(html.contains(&format!("report/{file}")), "{html}");
            let img = image::open(figures.join(&file)).unwrap().to_rgb8();
            // Two 800-px panels: the blend (red-dominant) on the left, the correction (green) right.
            assert_eq!(img.dimensions(), (2 * VIEW_WIDTH + GAP, VIEW_WIDTH * 3 / 4));
            let dominant = |x0: u32| {
                let (mut r, mut g) = (0u64, 0u64);
                for y in 0..img.height() {
                    for x in x0..x0 + VIEW_WIDTH {
                        let p = img.get_pixel(x, y).0;
                        r += p[0] as u64;
                        g += p[1] as u64;
                    }
                }
                (r, g)
            };
            let (l, r) = (dominant(0), dominant(VIEW_WIDTH + GAP));
            assert!(l.0 > l.1 && r.1 > r.0, "view {k}: {l:?} {r:?}");
        }
        assert!(figures.join("render_geometry.png").exists() && figures.join("render_sfm_points.png").exists());
        assert!(html.contains("<details>") && html.contains("4 of 6 photos"), "{html}");
        // Photos 0, 1, 3 and 4 of six, thumbnails beside the renderings.
        for k in [0, 1, 3, 4] {
            let file = format!("render_photo_{k:02}_view{k:02}.png");
            assert!(html.contains(&file), "{file} in {html}");
            let (w, h) = image::image_dimensions(figures.join(&file)).unwrap();
            assert_eq!((w, h), (2 * VIEW_WIDTH + GAP, 600));
        }
        // The SfM points on the surface are drawn (the near half of them in each view).
        let dots = html.split("dots drawn").next().unwrap().trim_end().rsplit(' ').next().unwrap();
        let dots: usize = dots.parse().unwrap();
        assert!(dots > sfm.len() / 3 && dots < 2 * sfm.len(), "{dots} of {}", sfm.len());
    }
}
