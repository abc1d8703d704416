//! What a run did, for `run.json` and the report: the figures of every stage, and the settings
//! that decide the result.

use super::cameras::Cameras;
use super::colouring::{Coloured, Colouring};
use super::outputs::Staged;
use super::register::Registered;
use super::state::RunState;
use super::{RunArtifacts, RunConfig, RunSummary};

/// The summary of the stages so far (`outputs` and the write and total times are filled in when
/// `run.json` is written).
pub(super) fn summarise(
    config: &RunConfig,
    state: &RunState,
    cameras: Cameras,
    registered: &Registered,
    coloured: &Coloured,
    staged: &Staged,
) -> RunSummary {
    let (seen, mean_displacement_px, scan_points, scan_faces) = match &coloured.colouring {
        Colouring::InMemory { scan, field, .. } => {
            (field.coloured(), field.mean_displacement_px(), scan.cloud.points.len(), scan.faces.len())
        }
        Colouring::Tiled { report, .. } => {
            (report.merge.coloured, report.merge.mean_displacement_px, state.scan_vertices, report.merge.triangles)
        }
    };
    // The correction's summary: the in-memory fit's, or the tiled run's global fit.
    let (correction_matches, correction_photos, correction_notes) = match &coloured.colouring {
        Colouring::InMemory { field, .. } => match &field.correction {
            Some(c) => (
                c.matches,
                crate::correction::summary::photo_reports(&c.photos, &field.photo_names),
                crate::correction::summary::describe(&c.photos, &field.photo_names, c.sizes.search_px),
            ),
            None => (0, Vec::new(), Vec::new()),
        },
        Colouring::Tiled { report, .. } => match (&report.fit, report.fit.as_ref().and_then(|f| f.sizes)) {
            (Some(f), Some(sizes)) => (
                f.matches,
                crate::correction::summary::photo_reports(&f.photos, &report.photo_names),
                crate::correction::summary::describe(&f.photos, &report.photo_names, sizes.search_px),
            ),
            _ => (0, Vec::new(), Vec::new()),
        },
    };
    RunSummary {
        photofuse_version: env!("CARGO_PKG_VERSION").to_string(),
        colmap_version: cameras.colmap_version,
        images: config.images.clone(),
        scan: config.scan.clone(),
        photos: state.photos.len(),
        registered_photos: registered.aligned.cameras.len(),
        unregistered_photos: cameras.unregistered,
        sfm_support: cameras.sfm_support,
        sfm_points: cameras.sfm_points.len(),
        scan_points,
        scan_faces,
        cameras_from: cameras.from,
        transform_from: registered.from.clone(),
        scale: registered.scan_from_cameras.scale,
        fitness: registered.registration.as_ref().map(|r| r.fitness),
        near_fraction: registered.near_fraction,
        rmse: registered.registration.as_ref().map(|r| r.rmse),
        coloured_points: seen,
        correction: config.projection.correction.mode.name().to_string(),
        correction_matches,
        mean_displacement_px,
        correction_photos,
        correction_notes,
        undistorted_rasters: staged.undistorted_rasters,
        undistortion_corner_shift_px: staged.worst_corner_shift_px,
        texture: staged.texture.clone(),
        times: state.times.clone(),
        outputs: Vec::new(),
        settings: settings_json(config),
        warnings: state.warnings.clone(),
    }
}

/// What the report needs besides the summary, for a scan coloured in memory (`None` tile by
/// tile: the report needs the scan in memory).
pub(super) fn artifacts<'a>(
    config: &'a RunConfig,
    photos: &'a [std::path::PathBuf],
    registered: &'a Registered,
    coloured: &'a Coloured,
) -> Option<RunArtifacts<'a>> {
    match &coloured.colouring {
        Colouring::InMemory { scan, coloured: ply, field } => Some(RunArtifacts {
            scan,
            coloured: ply,
            field,
            cameras: &registered.aligned,
            photo_paths: &coloured.photo_paths,
            registration: registered.registration.as_ref(),
            check: registered.check.as_ref(),
            all_photos: photos,
            config,
            texture: coloured.texture.as_ref().map(|t| &t.mesh),
        }),
        Colouring::Tiled { .. } => None,
    }
}

/// The settings that decide the result, for reproducing it.
fn settings_json(c: &RunConfig) -> serde_json::Value {
    let p = &c.projection;
    let k = &p.correction;
    serde_json::json!({
        "masks": c.masks,
        "cameras": c.cameras,
        "transform": c.transform,
        "cameras_in_scan_frame": c.cameras_in_scan_frame,
        "equalize": c.equalize,
        "sfm": {
            "single_camera": c.sfm.single_camera,
            "camera_model": c.sfm.camera_model.colmap_name(),
            "max_image_size": c.sfm.max_image_size,
            "max_num_features": c.sfm.max_num_features,
            "matcher": format!("{:?}", c.sfm.matcher),
            "min_registered_fraction": c.sfm.min_registered_fraction,
            "seed": c.sfm.seed,
        },
        "icp": format!("{:?}", c.icp),
        "min_fitness": c.min_fitness,
        "projection": {
            "depth_tolerance": p.depth_tolerance,
            "angle": [p.use_angle, p.angle_exponent],
            "depth_edges": [p.use_depth_edges, p.depth_edge_ratio, p.depth_edge_ramp],
            "border": [p.use_border, p.border_ramp],
            "mask": [p.use_mask, p.mask_ramp],
            "best_k": p.best_k,
            "exposure_iterations": p.exposure_iterations,
        },
        "correction": {
            "mode": k.mode.name(),
            "block_px": k.block_px,
            "search_px": k.search_px,
            "max_photos": k.max_photos,
            "flat_std": k.flat_std,
            "max_anchors": k.max_anchors,
            "silhouettes": k.silhouettes,
        },
        "depth16": c.depth16,
        "max_memory": c.max_memory,
        "work_dir": c.work_dir,
        "tile_points": c.tile_points,
    })
}
