//! [`SfmParams`]: what [`crate::sfm::run_colmap`] asks COLMAP for, with defaults for a set of
//! DSLR photos of one object taken with one camera and lens (the paper's assumption).

use std::path::PathBuf;

use crate::error::{Error, Result};

/// The environment variable that names the `colmap` executable when [`SfmParams::colmap`] is
/// `None`; without it, `colmap` is looked up on the `PATH`.
pub const COLMAP_ENV: &str = "PHOTOFUSE_COLMAP";

/// The COLMAP camera models photofuse imports (`src/colmap/sensor/models.h` names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CameraModel {
    /// f, cx, cy.
    SimplePinhole,
    /// fx, fy, cx, cy.
    Pinhole,
    /// f, cx, cy, k: one radial term, enough for most DSLR lenses (COLMAP's default).
    #[default]
    SimpleRadial,
    /// f, cx, cy, k1, k2.
    Radial,
    /// fx, fy, cx, cy, k1, k2, p1, p2.
    OpenCv,
}

impl CameraModel {
    /// Every model, in COLMAP's id order.
    pub const ALL: [CameraModel; 5] = [
        CameraModel::SimplePinhole,
        CameraModel::Pinhole,
        CameraModel::SimpleRadial,
        CameraModel::Radial,
        CameraModel::OpenCv,
    ];

    /// The name COLMAP's `--ImageReader.camera_model` takes.
    pub fn colmap_name(self) -> &'static str {
        match self {
            CameraModel::SimplePinhole => "SIMPLE_PINHOLE",
            CameraModel::Pinhole => "PINHOLE",
            CameraModel::SimpleRadial => "SIMPLE_RADIAL",
            CameraModel::Radial => "RADIAL",
            CameraModel::OpenCv => "OPENCV",
        }
    }

    /// The model with this COLMAP name (case-insensitive).
    pub fn from_colmap_name(name: &str) -> Result<CameraModel> {
        CameraModel::ALL.into_iter().find(|m| m.colmap_name().eq_ignore_ascii_case(name)).ok_or_else(|| {
            let names: Vec<&str> = CameraModel::ALL.iter().map(|m| m.colmap_name()).collect();
            Error::invalid_param(
                "camera_model",
                format!("unknown or unsupported model `{name}`; photofuse imports {}", names.join(", ")),
            )
        })
    }
}

/// Which image pairs COLMAP matches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Matcher {
    /// Every pair (`exhaustive_matcher`): best for the few hundred photos of one object.
    #[default]
    Exhaustive,
    /// Each photo with the next `overlap` in file-name order (`sequential_matcher`), for photos
    /// taken in a walk around the object; quadratic overlap as COLMAP's default.
    Sequential { overlap: u32 },
}

/// Settings of the SfM stage.
#[derive(Debug, Clone, PartialEq)]
pub struct SfmParams {
    /// The `colmap` executable; `None`: the [`COLMAP_ENV`] variable, else `colmap` on the PATH.
    pub colmap: Option<PathBuf>,
    /// One camera (intrinsics and distortion) shared by every photo, as the paper assumes; all
    /// photos must then be the same size. `false` gives each photo its own intrinsics.
    pub single_camera: bool,
    /// The camera model COLMAP estimates.
    pub camera_model: CameraModel,
    /// Photos larger than this (longer side, pixels) are downscaled for feature extraction
    /// (`--SiftExtraction.max_image_size`); the model stays in full-resolution pixels.
    /// `None`: COLMAP's default, 3200.
    pub max_image_size: Option<u32>,
    /// At most this many SIFT features per photo (`--SiftExtraction.max_num_features`);
    /// `None`: COLMAP's default, 8192.
    pub max_num_features: Option<u32>,
    /// Which pairs are matched.
    pub matcher: Matcher,
    /// Threads for every COLMAP step; `None`: all cores.
    pub threads: Option<usize>,
    /// The smallest fraction of the photos the model must register, else the run is an error
    /// naming the photos left out.
    pub min_registered_fraction: f64,
    /// Background masks, one per photo named by the photo's file stem (any format photofuse
    /// reads; white = object, black = background). Features are taken on the object only.
    pub masks: Option<PathBuf>,
    /// COLMAP's `--random_seed` (RANSAC and the mapper's sampling).
    pub seed: u64,
}

impl Default for SfmParams {
    fn default() -> Self {
        SfmParams {
            colmap: None,
            single_camera: true,
            camera_model: CameraModel::default(),
            max_image_size: None,
            max_num_features: None,
            matcher: Matcher::default(),
            threads: None,
            min_registered_fraction: 0.5,
            masks: None,
            seed: 0,
        }
    }
}

impl SfmParams {
    /// Checks ranges; errors name the field.
    pub fn validate(&self) -> Result<()> {
        let f = self.min_registered_fraction;
        if !(0.0..=1.0).contains(&f) {
            return Err(Error::invalid_param("min_registered_fraction", format!("must be in [0, 1], got {f}")));
        }
        if self.max_image_size == Some(0) {
            return Err(Error::invalid_param("max_image_size", "must be positive"));
        }
        if self.max_num_features == Some(0) {
            return Err(Error::invalid_param("max_num_features", "must be positive"));
        }
        if self.threads == Some(0) {
            return Err(Error::invalid_param("threads", "must be positive (None: all cores)"));
        }
        if self.matcher == (Matcher::Sequential { overlap: 0 }) {
            return Err(Error::invalid_param("matcher", "sequential overlap must be positive"));
        }
        Ok(())
    }

    /// The executable to run: [`SfmParams::colmap`], else `$PHOTOFUSE_COLMAP`, else `colmap`.
    pub fn colmap_executable(&self) -> PathBuf {
        if let Some(p) = &self.colmap {
            return p.clone();
        }
        match std::env::var_os(COLMAP_ENV) {
            Some(v) if !v.is_empty() => PathBuf::from(v),
            _ => PathBuf::from("colmap"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_names_round_trip() {
        for m in CameraModel::ALL {
            assert_eq!(CameraModel::from_colmap_name(m.colmap_name()).unwrap(), m);
        }
        assert_eq!(CameraModel::from_colmap_name("simple_radial").unwrap(), CameraModel::SimpleRadial);
        let e = CameraModel::from_colmap_name("FOV").unwrap_err().to_string();
        assert!(e.contains("camera_model") && e.contains("FOV") && e.contains("OPENCV"), "{e}");
    }

    #[test]
    fn validation_names_the_field() {
        assert!(SfmParams::default().validate().is_ok());
        let bad = SfmParams { min_registered_fraction: 1.5, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("min_registered_fraction"));
        let bad = SfmParams { threads: Some(0), ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("threads"));
        let bad = SfmParams { matcher: Matcher::Sequential { overlap: 0 }, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("matcher"));
    }

    #[test]
    fn explicit_executable_wins() {
        let p = SfmParams { colmap: Some("/opt/colmap/bin/colmap".into()), ..Default::default() };
        assert_eq!(p.colmap_executable(), PathBuf::from("/opt/colmap/bin/colmap"));
    }
}
