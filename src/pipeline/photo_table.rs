//! The report's photo table: one row a photo in the folder, registered or not, with what SfM,
//! the correction and the projection made of it, and its thumbnail.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::camera::CameraSet;
use crate::error::Result;
use crate::fusion::ColorField;

/// Thumbnails fit in this many pixels each way.
pub const THUMBNAIL_PX: u32 = 160;

/// Samples each way over the photo for a field's size.
const FIELD_GRID: usize = 16;

/// One photo's row.
#[derive(Debug, Clone, PartialEq)]
pub struct PhotoRow {
    /// The file name.
    pub name: String,
    pub path: PathBuf,
    /// Its index among the registered cameras; `None` when it has no camera.
    pub camera: Option<usize>,
    /// SfM's triangulated observations of it (when the cameras came with points).
    pub sfm_support: Option<usize>,
    pub weak_support: bool,
    /// Why the projection left it out, if it did.
    pub left_out: Option<String>,
    /// The correction's parametric field: RMS displacement over the photo of the one applied
    /// and of the one fitted (pixels), and whether the held-out check kept it.
    pub field_px: Option<[f64; 2]>,
    pub field_kept: Option<bool>,
    /// The local grid: kept or not, and its nodes.
    pub local_kept: Option<bool>,
    pub local_nodes: Option<usize>,
    /// Coarse searches that hit the search limit, of those made, and whether that counts as
    /// saturated.
    pub saturation: Option<(usize, usize, bool)>,
    /// The fraction of the scan's points it contributed colour to.
    pub coloured_share: Option<f64>,
}

/// The rows for every photo in `all_photos` (the folder, sorted), matched to the cameras by
/// path (`photo_paths`, one per camera); cameras whose photo is not in the list follow.
pub fn photo_rows(
    all_photos: &[PathBuf],
    cameras: &CameraSet,
    photo_paths: &[PathBuf],
    sfm_support: &[usize],
    field: &ColorField,
) -> Vec<PhotoRow> {
    let (weak, _) = crate::sfm_support::weakly_supported(sfm_support);
    let mut listed: Vec<(PathBuf, Option<usize>)> =
        all_photos.iter().map(|p| (p.clone(), photo_paths.iter().position(|q| q == p))).collect();
    for (k, q) in photo_paths.iter().enumerate() {
        if !all_photos.contains(q) {
            listed.push((q.clone(), Some(k)));
        }
    }
    let n_points = field.len().max(1) as f64;
    let correction = field.correction.as_ref().filter(|c| c.photos.len() == cameras.cameras.len());
    listed
        .into_iter()
        .map(|(path, camera)| {
            let name = path.file_name().unwrap_or_default().to_string_lossy().into_owned();
            let mut row = PhotoRow {
                name,
                path,
                camera,
                sfm_support: None,
                weak_support: false,
                left_out: None,
                field_px: None,
                field_kept: None,
                local_kept: None,
                local_nodes: None,
                saturation: None,
                coloured_share: None,
            };
            let Some(k) = camera else {
                row.left_out = Some("no camera: SfM did not register it".into());
                return row;
            };
            row.sfm_support = sfm_support.get(k).copied();
            row.weak_support = weak.contains(&k);
            let points = field.photo_points.get(k).copied().unwrap_or(0);
            row.coloured_share = Some(points as f64 / n_points);
            if let Some(p) = correction.map(|c| &c.photos[k]) {
                let cam = &cameras.cameras[k];
                row.field_px = Some([
                    field_rms_px(|u| p.field.eval(u), cam.width, cam.height),
                    field_rms_px(|u| p.fitted.eval(u), cam.width, cam.height),
                ]);
                row.field_kept = Some(p.accepted);
                row.local_kept = Some(p.local_accepted);
                row.local_nodes = Some(p.local_nodes);
                row.saturation = Some((p.saturated, p.attempted, p.is_saturated()));
                if p.wrong_pose {
                    row.left_out = Some(format!(
                        "wrong pose: its colours disagree with the other photos' (median L1 {:.3}){}",
                        p.disagreement,
                        if p.weak_support { "; weak SfM support" } else { "" }
                    ));
                }
            }
            if row.left_out.is_none() && points == 0 {
                row.left_out = Some("it sees no point of the scan".into());
            }
            row
        })
        .collect()
}

/// The RMS length of a displacement field over a `FIELD_GRID`² grid of pixel centres of a
/// `width` × `height` photo, pixels.
pub fn field_rms_px(field: impl Fn([f64; 2]) -> [f64; 2], width: u32, height: u32) -> f64 {
    let mut sum = 0.0;
    for i in 0..FIELD_GRID {
        for j in 0..FIELD_GRID {
            let u = [
                (i as f64 + 0.5) / FIELD_GRID as f64 * width as f64,
                (j as f64 + 0.5) / FIELD_GRID as f64 * height as f64,
            ];
            let d = field(u);
            sum += d[0] * d[0] + d[1] * d[1];
        }
    }
    (sum / (FIELD_GRID * FIELD_GRID) as f64).sqrt()
}

/// Writes each row's thumbnail as `dir/photo_NNNN.png` (row order) and returns the file names.
pub fn write_thumbnails(dir: &Path, rows: &[PhotoRow]) -> Result<Vec<String>> {
    std::fs::create_dir_all(dir).map_err(|e| crate::error::Error::io(dir, e))?;
    rows.par_iter()
        .enumerate()
        .map(|(k, row)| {
            let img = crate::preprocess::decode_photo(&row.path)?;
            let thumb = image::DynamicImage::ImageRgb8(img.thumbnail(THUMBNAIL_PX, THUMBNAIL_PX).to_rgb8());
            let name = format!("photo_{k:04}.png");
            crate::io::atomic::save_png_atomic(&dir.join(&name), &thumb)?;
            Ok(name)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::projection::Blend;

    #[test]
    fn a_field_rms_is_its_constant_shift_and_grows_with_a_linear_term() {
        assert!((field_rms_px(|_| [3.0, 4.0], 640, 480) - 5.0).abs() < 1e-12);
        assert_eq!(field_rms_px(|_| [0.0, 0.0], 640, 480), 0.0);
        // A pure x-scaling about the centre: RMS over a symmetric grid of |x - 320| / 320 × 2 px.
        let r = field_rms_px(|u| [2.0 * (u[0] - 320.0) / 320.0, 0.0], 640, 480);
        let expected =
            ((0..16).map(|i| ((i as f64 + 0.5) / 16.0 * 2.0 - 1.0).powi(2) * 4.0).sum::<f64>() / 16.0).sqrt();
        assert!((r - expected).abs() < 1e-12);
    }

    #[test]
    fn every_photo_gets_a_row_and_the_unregistered_say_why() {
        let cameras = CameraSet { cameras: crate::synthetic::textured::ring_cameras(2, 64, 48), points: None };
        let dir = PathBuf::from("photos");
        let all: Vec<PathBuf> = ["a.png", "b.png", "c.png"].iter().map(|n| dir.join(n)).collect();
        // Cameras for c and a (in that order).
        let paths = vec![dir.join("c.png"), dir.join("a.png")];
        let field = ColorField::from(Blend {
            colors: vec![[0.0; 3]; 10],
            weight_sum: vec![1.0; 10],
            n_photos: vec![1; 10],
            photo_points: vec![4, 0],
            photo_gains: vec![1.0; 2],
            warnings: Vec::new(),
            photo_names: vec!["c.png".into(), "a.png".into()],
        });
        let rows = photo_rows(&all, &cameras, &paths, &[120, 80], &field);
        assert_eq!(rows.iter().map(|r| r.name.as_str()).collect::<Vec<_>>(), ["a.png", "b.png", "c.png"]);
        assert_eq!(rows.iter().map(|r| r.camera).collect::<Vec<_>>(), [Some(1), None, Some(0)]);
        assert!(rows[1].left_out.as_deref().unwrap().contains("did not register"));
        assert!(rows[0].left_out.as_deref().unwrap().contains("sees no point"));
        assert_eq!(rows[2].left_out, None);
        assert_eq!((rows[2].coloured_share, rows[2].sfm_support), (Some(0.4), Some(120)));
        assert_eq!(rows[0].sfm_support, Some(80));
    }
}
