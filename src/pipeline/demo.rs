//! The demo's inputs: a textured vase (known albedo) photographed by cameras SfM can chain,
//! written as a user would have them: a photo folder, a mask folder and a scan PLY.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::io::ply::{self, PlyData};
use crate::projection::PhotoImage;
use crate::synthetic::Rng;
use crate::synthetic::textured::{
    TexturedScene, TexturedSceneSpec, add_relief, render, sfm_ring_cameras, textured_scene,
};

/// What the demo generates.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoSpec {
    pub seed: u64,
    pub photos: usize,
    pub width: u32,
    pub height: u32,
    /// Voronoi cell size (world units; the vase is 2 tall): small enough for SIFT features.
    pub cell_size: f64,
}

impl Default for DemoSpec {
    fn default() -> Self {
        DemoSpec { seed: 1, photos: 24, width: 800, height: 600, cell_size: 0.06 }
    }
}

/// The written inputs and the truth.
pub struct DemoInputs {
    pub photos: PathBuf,
    pub masks: PathBuf,
    pub scan: PathBuf,
    /// The scan with the true albedo as its colours (for viewing beside the result).
    pub truth: PathBuf,
    pub scene: TexturedScene,
    pub cameras: Vec<Camera>,
}

/// Generates the scene and writes `dir/photos/*.png`, `dir/masks/*.png`, `dir/scan.ply` (mesh
/// with normals) and `dir/truth.ply`.
pub fn write_demo_inputs(dir: &Path, spec: &DemoSpec) -> Result<DemoInputs> {
    if spec.photos < 3 {
        return Err(Error::invalid_param("photos", format!("at least 3 needed for SfM, got {}", spec.photos)));
    }
    let mut scene = textured_scene(&TexturedSceneSpec {
        seed: spec.seed,
        photos: 0,
        cell_size: spec.cell_size,
        ..Default::default()
    });
    // An oval body and relief, so the scan's geometry alone fixes the vase's turn about its
    // axis (SICP's coarse search cannot tell the turns of a circular vase with small relief
    // apart reliably: 3 of 12 random poses went wrong in a trial; 0 of 12 with the oval).
    for p in scene.points.iter_mut() {
        p[1] *= 0.8;
    }
    add_relief(&mut scene.points, 6, 0.12, spec.seed.wrapping_add(17));
    scene.normals = crate::projection::mesh::vertex_normals(&scene.points, &scene.faces);
    scene.albedo = scene.points.par_iter().map(|&p| scene.texture.albedo(p)).collect();
    scene.edge_distance = scene.points.par_iter().map(|&p| scene.texture.edge_distance(p)).collect();
    let cameras = sfm_ring_cameras(spec.photos, spec.width, spec.height);
    let (photos, masks) = (dir.join("photos"), dir.join("masks"));
    for d in [&photos, &masks] {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
    }
    cameras.par_iter().enumerate().try_for_each(|(k, camera)| -> Result<()> {
        let mut rng = Rng::new(spec.seed.wrapping_mul(7919).wrapping_add(k as u64));
        let img = render(camera, (&scene.points, &scene.faces), &scene.texture, 2, 1.0, 0.005, &mut rng);
        save_photo(&img, &photos.join(&camera.name), &masks.join(&camera.name))
    })?;
    let mut cloud = crate::PointCloud::from_points(scene.points.clone());
    cloud.normals = Some(scene.normals.clone());
    let scan = dir.join("scan.ply");
    ply::write_ply(&scan, &PlyData { cloud: cloud.clone(), faces: scene.faces.clone(), ..Default::default() })?;
    let mut truth_cloud = cloud;
    truth_cloud.colors = Some(crate::Colors::Rgb8(
        scene.albedo.iter().map(|a| a.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)).collect(),
    ));
    let truth = dir.join("truth.ply");
    ply::write_ply(&truth, &PlyData { cloud: truth_cloud, faces: scene.faces.clone(), ..Default::default() })?;
    Ok(DemoInputs { photos, masks, scan, truth, scene, cameras })
}

fn save_photo(img: &PhotoImage, photo: &Path, mask: &Path) -> Result<()> {
    crate::io::atomic::save_png_atomic(photo, &image::DynamicImage::ImageRgb8(img.to_rgb8()))?;
    let m = img.mask.as_deref().unwrap_or(&[]);
    let gray = image::GrayImage::from_fn(img.width, img.height, |c, r| {
        image::Luma([m.get((r * img.width + c) as usize).copied().unwrap_or(255)])
    });
    crate::io::atomic::save_png_atomic(mask, &image::DynamicImage::ImageLuma8(gray))
}

/// PSNR (dB) of `colors` against `truth` over the points with `seen > 0`.
pub fn psnr(colors: &[[f32; 3]], truth: &[[f32; 3]], seen: &[u16]) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for ((c, t), &k) in colors.iter().zip(truth).zip(seen) {
        if k > 0 {
            sum += (0..3).map(|ch| ((c[ch] - t[ch]) as f64).powi(2)).sum::<f64>();
            n += 3;
        }
    }
    if n == 0 { 0.0 } else { 10.0 * (n as f64 / sum.max(1e-300)).log10() }
}
