//! The run's outputs, built in a staging folder inside OUT and moved into place only when every
//! one was written: the coloured PLY, the MeshLab project (with undistorted copies of the photos
//! whose camera has lens distortion), the aligned cameras, the transform, the report and
//! `run.json`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::colouring::{Coloured, Colouring};
use super::register::Registered;
use super::{RunArtifacts, RunConfig, RunProgress, RunSummary, UNDISTORTED_DIR, report};
use crate::error::{Error, Result};
use crate::io::mlp::{MlpMesh, MlpProject};
use crate::io::ply;
use crate::io::transform_json::{self, TransformFile};

const TMP_NAME: &str = ".photofuse-run.tmp";

/// The outputs written so far into the staging folder.
pub(super) struct Staged {
    pub staging: PathBuf,
    /// Their names relative to OUT.
    pub names: Vec<PathBuf>,
    /// Rasters of `project.mlp` shown through undistorted copies of their photos.
    pub undistorted_rasters: usize,
    /// The largest shift those cameras' distortion makes at a frame corner, pixels.
    pub worst_corner_shift_px: f64,
    /// With a texture: its figures (its files are in `texture/`).
    pub texture: Option<crate::texture::output::TextureFigures>,
}

/// Writes the coloured PLY, `project.mlp`, the cameras and `transform.json` into a fresh
/// staging folder; on an error the folder is removed.
pub(super) fn stage_outputs(
    config: &RunConfig,
    registered: &Registered,
    coloured: &Coloured,
    progress: &(dyn Fn(RunProgress) + Sync),
) -> Result<Staged> {
    progress(RunProgress { stage: "writing outputs", fraction: 0.0 });
    let staging = config.out.join(TMP_NAME);
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
    match write_staged(config, registered, coloured, &staging) {
        Ok((names, undistorted_rasters, worst_corner_shift_px, texture)) => {
            Ok(Staged { staging, names, undistorted_rasters, worst_corner_shift_px, texture })
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            Err(e)
        }
    }
}

fn write_staged(
    config: &RunConfig,
    registered: &Registered,
    coloured: &Coloured,
    staging: &Path,
) -> Result<(Vec<PathBuf>, usize, f64, Option<crate::texture::output::TextureFigures>)> {
    let aligned = &registered.aligned;
    let paths = &coloured.photo_paths;
    let mut names = vec![PathBuf::from("coloured.ply")];
    match &coloured.colouring {
        Colouring::InMemory { coloured, .. } => ply::write_ply(&staging.join("coloured.ply"), coloured)?,
        Colouring::Tiled { ply: tiled, .. } => {
            std::fs::rename(tiled, staging.join("coloured.ply")).map_err(|e| Error::io(tiled, e))?
        }
    }
    // MeshLab applies no lens distortion: rasters whose camera has it get undistorted copies
    // (result/undistorted/), on pinhole cameras that see the model where the photos do.
    let mut project = MlpProject::from_cameras(aligned);
    let out_abs = std::path::absolute(&config.out).map_err(|e| Error::io(&config.out, e))?;
    for (raster, path) in project.rasters.iter_mut().zip(paths) {
        let abs = std::path::absolute(path).map_err(|e| Error::io(path, e))?;
        // Relative to OUT (not to the staging folder, one level deeper).
        raster.filename = crate::io::text::name_relative_to(&abs.to_string_lossy(), &out_abs);
    }
    let masks = match &config.masks {
        Some(dir) => Some(paths.iter().map(|p| crate::io::photo_files::mask_path(dir, p)).collect::<Result<Vec<_>>>()?),
        None => None,
    };
    let undistorted = crate::projection::undistort::undistort_rasters(
        &mut project,
        paths,
        masks.as_deref(),
        &staging.join(UNDISTORTED_DIR),
    )?;
    for raster in project.rasters.iter_mut() {
        if let Some(copy) = undistorted.files.iter().find(|f| f.to_string_lossy() == raster.filename) {
            let name = copy.file_name().unwrap_or_default().to_string_lossy();
            raster.filename = format!("{UNDISTORTED_DIR}/{name}");
        }
    }
    if !undistorted.files.is_empty() {
        names.push(UNDISTORTED_DIR.into());
    }
    project.meshes.push(MlpMesh {
        label: "coloured.ply".into(),
        filename: "coloured.ply".into(),
        matrix: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        visible: true,
    });
    crate::io::mlp::write_mlp(&staging.join("project.mlp"), &project)?;
    names.push("project.mlp".into());
    let cams_dir = staging.join("cameras");
    std::fs::create_dir_all(&cams_dir).map_err(|e| Error::io(&cams_dir, e))?;
    crate::io::colmap::write_colmap(&cams_dir, aligned, crate::io::colmap::ColmapFormat::Text)?;
    names.push("cameras".into());
    let tf = match &registered.registration {
        Some(r) => TransformFile { maps: "scan_from_cameras".into(), ..r.to_transform_file() },
        None => TransformFile {
            maps: "scan_from_cameras".into(),
            ..TransformFile::from_similarity(&registered.scan_from_cameras)
        },
    };
    transform_json::write_transform(&staging.join("transform.json"), &tf)?;
    names.push("transform.json".into());
    let texture = match (&coloured.texture, &config.texture) {
        (Some(t), Some((_, glb))) => {
            let files = crate::texture::output::write_texture_dir(&staging.join("texture"), t, glb)?;
            names.push("texture".into());
            Some(files.figures)
        }
        _ => None,
    };
    Ok((names, undistorted.files.len(), undistorted.worst_corner_shift_px, texture))
}

/// Writes the report (for a scan coloured in memory) into the staging folder; on an error the
/// folder is removed. Its files join `staged.names`.
pub(super) fn stage_report(
    staged: &mut Staged,
    summary: &RunSummary,
    artifacts: Option<RunArtifacts<'_>>,
    progress: &(dyn Fn(RunProgress) + Sync),
) -> Result<()> {
    let Some(artifacts) = artifacts else { return Ok(()) };
    match report::write_report(&staged.staging, summary, &artifacts, progress) {
        Ok(mut extra) => {
            staged.names.append(&mut extra);
            Ok(())
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staged.staging);
            Err(e)
        }
    }
}

/// Completes the summary (the write stage's and the whole run's times since `t_write` and
/// `t_all`, the outputs), writes it as `run.json` and moves every output into OUT.
pub(super) fn finish(
    config: &RunConfig,
    mut staged: Staged,
    summary: &mut RunSummary,
    t_write: Instant,
    t_all: Instant,
) -> Result<()> {
    staged.names.push("run.json".into());
    summary.times.write = t_write.elapsed().as_secs_f64();
    summary.times.total = t_all.elapsed().as_secs_f64();
    summary.outputs = staged.names.iter().map(|n| config.out.join(n)).collect();
    let json = serde_json::to_string_pretty(summary).map_err(|e| Error::invalid_param("summary", e.to_string()))?;
    crate::io::atomic::write_atomic(&staged.staging.join("run.json"), |w| {
        use std::io::Write;
        w.write_all(json.as_bytes())
    })?;
    move_into_place(&staged.staging, &config.out, &staged.names)
}

/// Moves the staged outputs over the previous ones, then removes the staging folder.
fn move_into_place(staging: &Path, out: &Path, names: &[PathBuf]) -> Result<()> {
    for name in names {
        let (from, to) = (staging.join(name), out.join(name));
        if to.is_dir() {
            std::fs::remove_dir_all(&to).map_err(|e| Error::io(&to, e))?;
        }
        std::fs::rename(&from, &to).map_err(|e| Error::io(&to, e))?;
    }
    let _ = std::fs::remove_dir_all(staging);
    Ok(())
}
