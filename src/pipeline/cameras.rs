//! The cameras of a run: from the user, or SfM (COLMAP) on equalised copies of the photos.

use std::path::PathBuf;
use std::time::Instant;

use super::state::RunState;
use super::{RunConfig, RunProgress};
use crate::camera::CameraSet;
use crate::error::Result;
use crate::preprocess::equalize::{EqualizeParams, equalize_folder};
use crate::sfm::{SfmParams, SfmProgress, run_colmap};

/// The cameras in their own frame (SfM's or the file's), with what the summary says of them.
pub(super) struct Cameras {
    pub set: CameraSet,
    /// The model folder or file they came from (the photos' names are resolved against it).
    pub path: PathBuf,
    /// `file X` or `COLMAP SfM: ...`.
    pub from: String,
    pub colmap_version: Option<String>,
    /// The photos SfM could not place.
    pub unregistered: Vec<String>,
    /// The triangulated SfM points (empty when the cameras came without points).
    pub sfm_points: Vec<[f64; 3]>,
    /// Per camera, its observations of triangulated points.
    pub sfm_support: Vec<usize>,
}

/// Reads the cameras, or runs SfM; a pose SfM placed from a fraction of the others'
/// observations is named in the warnings.
pub(super) fn find_cameras(
    config: &RunConfig,
    state: &mut RunState,
    progress: &(dyn Fn(RunProgress) + Sync),
) -> Result<Cameras> {
    let (set, path, from, colmap_version, unregistered) = match &config.cameras {
        Some(path) => {
            let (set, w) = crate::io::cameras::read_camera_set(path)?;
            state.warnings.extend(w);
            (set, path.clone(), format!("file {}", path.display()), None, Vec::new())
        }
        None => {
            let sfm_images = if config.equalize {
                let t = Instant::now();
                let dir = state.work.join("equalized");
                let done = |d: usize, n: usize| {
                    progress(RunProgress { stage: "equalising (for SfM)", fraction: d as f64 / n.max(1) as f64 })
                };
                equalize_folder(&state.photos, config.masks.as_deref(), &dir, &EqualizeParams::default(), &done)?;
                state.times.equalize = t.elapsed().as_secs_f64();
                dir
            } else {
                config.images.clone()
            };
            let t = Instant::now();
            let params = SfmParams { masks: config.masks.clone(), ..config.sfm.clone() };
            let mut report = |p: SfmProgress| {
                let f = if p.total > 0 { p.done as f64 / p.total as f64 } else { 0.0 };
                progress(RunProgress { stage: p.step.name(), fraction: f });
            };
            let outcome = run_colmap(&sfm_images, &state.work.join("sfm"), &params, &mut report)?;
            state.times.sfm = t.elapsed().as_secs_f64();
            state.warnings.extend(outcome.warnings.iter().cloned());
            let from = format!(
                "COLMAP SfM: {} of {} photos registered, {} points",
                outcome.registered.len(),
                outcome.photos.len(),
                outcome.points().len()
            );
            (
                outcome.cameras.clone(),
                outcome.model_dir.clone(),
                from,
                Some(outcome.colmap_version),
                outcome.unregistered,
            )
        }
    };
    set.validate()?;
    let sfm_points: Vec<[f64; 3]> = set.points.as_ref().map(|p| p.cloud.points.clone()).unwrap_or_default();
    // A pose SfM placed from a fraction of the others' observations is named beside the colour
    // check (which decides what is left out).
    let sfm_support = crate::sfm_support::observations_per_camera(&set).unwrap_or_default();
    let (weak, median_support) = crate::sfm_support::weakly_supported(&sfm_support);
    for k in weak {
        state.warnings.push(format!(
            "photo {k} ({}): SfM triangulated {} of its observations, against a median of {median_support} over the photos: its pose is weakly supported",
            set.cameras[k].name, sfm_support[k]
        ));
    }
    Ok(Cameras { set, path, from, colmap_version, unregistered, sfm_points, sfm_support })
}
