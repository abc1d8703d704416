//! Progress bars on stderr and scan loading with a spinner, shared by the subcommands.

use std::path::Path;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};

use photofuse::Result;
use photofuse::io::ply::{self, PlyData};
use photofuse::registration::Stage;

/// A progress bar on stderr for the registration stages (hidden when quiet or not a terminal).
pub struct StageProgress {
    pub bar: ProgressBar,
}

impl StageProgress {
    pub fn new(quiet: bool) -> Self {
        let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(1000) };
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg:24} [{bar:30}] {percent:>3}% {elapsed}").expect("template"),
        );
        bar.enable_steady_tick(Duration::from_millis(120));
        StageProgress { bar }
    }

    pub fn update(&self, stage: Stage, fraction: f64) {
        let name = match stage {
            Stage::Index => "building kd-trees",
            Stage::Coarse => "coarse alignment",
            Stage::Refine => "refining (SICP)",
        };
        self.bar.set_message(name);
        self.bar.set_position((fraction * 1000.0) as u64);
    }
}

pub fn load_points(path: &Path, quiet: bool) -> Result<PlyData> {
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new_spinner() };
    bar.set_message(format!("reading {}", path.display()));
    bar.enable_steady_tick(Duration::from_millis(120));
    let data = ply::read_ply(path);
    bar.finish_and_clear();
    data
}
