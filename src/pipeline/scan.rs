//! The run's first stage: the scan, whole, or (coloured tile by tile) a regular sample of its
//! vertices for the registration.

use std::time::Instant;

use super::state::RunState;
use super::{REGISTRATION_SAMPLE, RunConfig, RunProgress};
use crate::error::{Error, Result};
use crate::io::ply::{self, PlyData};

/// Reads the scan (or its sample when the run is tiled) and checks its points are finite and
/// at least three.
pub(super) fn read_scan(
    config: &RunConfig,
    state: &mut RunState,
    progress: &(dyn Fn(RunProgress) + Sync),
) -> Result<PlyData> {
    let t = Instant::now();
    progress(RunProgress { stage: "reading the scan", fraction: 0.0 });
    let scan = if state.tiled() {
        let points = ply::PlyStream::open(&config.scan)?.sample_vertices(REGISTRATION_SAMPLE)?;
        PlyData { cloud: crate::cloud::PointCloud::from_points(points), ..Default::default() }
    } else {
        ply::read_ply(&config.scan)?
    };
    crate::cloud::validate_finite(&scan.cloud.points, &config.scan.display().to_string())?;
    if scan.cloud.points.len() < 3 {
        return Err(Error::TooFewPoints {
            what: config.scan.display().to_string(),
            found: scan.cloud.points.len(),
            required: 3,
        });
    }
    state.times.read_scan = t.elapsed().as_secs_f64();
    Ok(scan)
}
