//! What the stages of a run hand on besides their own results: the checked inputs, where the
//! scan is coloured, the stage times and the warnings so far.

use std::path::{Path, PathBuf};

use super::{REGISTRATION_SAMPLE, RunConfig, StageTimes};
use crate::error::{Error, Result};
use crate::io::ply;
use crate::tiling::MemoryBudget;
use crate::tiling::memory::Placement;

/// The run's state, passed from stage to stage.
pub(super) struct RunState {
    /// Every photo in the folder (sorted).
    pub photos: Vec<PathBuf>,
    /// `OUT/work/`: the intermediate files.
    pub work: PathBuf,
    pub budget: MemoryBudget,
    /// In memory, or (a scan the cap cannot hold) registered on a sample of its vertices and
    /// coloured tile by tile.
    pub placement: Placement,
    /// The scan's vertices, as its header declares them.
    pub scan_vertices: usize,
    pub times: StageTimes,
    pub warnings: Vec<String>,
}

impl RunState {
    pub fn tiled(&self) -> bool {
        self.placement.is_tiled()
    }
}

/// Checks the settings and the inputs, lists the photos, makes the output folder and decides
/// where the scan is coloured: every error before any work.
pub(super) fn begin(config: &RunConfig) -> Result<RunState> {
    config.projection.validate()?;
    config.sfm.validate()?;
    if !(0.0..=1.0).contains(&config.min_fitness) {
        return Err(Error::invalid_param("min_fitness", format!("must be in [0, 1], got {}", config.min_fitness)));
    }
    if !config.images.is_dir() {
        return Err(Error::io(
            &config.images,
            std::io::Error::new(std::io::ErrorKind::NotFound, "no such photo folder"),
        ));
    }
    let photos = crate::preprocess::list_photos(&config.images)?;
    prepare_out(&config.out)?;
    let work = config.out.join("work");

    let budget = MemoryBudget::new(config.max_memory.unwrap_or_else(MemoryBudget::default_cap));
    let header = ply::PlyStream::open(&config.scan)?.header();
    let mut largest = 0u64;
    for p in &photos {
        let (w, h) = crate::io::image_size::image_size(p)?;
        largest = largest.max(w as u64 * h as u64);
    }
    let correcting = config.projection.correction.mode != crate::correction::CorrectionMode::Off;
    let placement =
        budget.placement(header.vertices as u64, header.face_records as u64, largest, correcting, config.tile_points);
    let mut warnings = Vec::new();
    if let Some(reason) = placement.over_cap_reason() {
        warnings.push(format!(
            "{reason}: registered on a sample of at most {REGISTRATION_SAMPLE} of its vertices and coloured tile by tile"
        ));
    }
    Ok(RunState {
        photos,
        work,
        budget,
        placement,
        scan_vertices: header.vertices,
        times: StageTimes::default(),
        warnings,
    })
}

/// Creates the output folder and checks that it can be written (an error naming it, before any
/// work).
fn prepare_out(out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| {
        Error::io(
            out,
            std::io::Error::new(e.kind(), format!("cannot create the output folder: {e} (nothing was written)")),
        )
    })?;
    let probe = out.join(".photofuse-write-test");
    std::fs::write(&probe, b"").map_err(|e| {
        Error::io(
            out,
            std::io::Error::new(e.kind(), format!("the output folder cannot be written: {e} (nothing was written)")),
        )
    })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}
