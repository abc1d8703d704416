//! Tiled colouring from the command line: `photofuse colorize` when the scan does not fit the
//! memory cap, and `photofuse tiles plan|colour|merge|status` to run the tile jobs on a cluster.

use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use photofuse::Result;
use photofuse::projection::ProjectionParams;
use photofuse::tiling::job::{TileState, colour_tile, tile_state};
use photofuse::tiling::memory::{MemoryBudget, format_bytes};
use photofuse::tiling::merge::merge_tiles;
use photofuse::tiling::run::{TileEvent, colour_tiled};
use photofuse::tiling::{TileInputs, TilePlan};

use super::inputs::TilingArgs;

/// Progress of a tiled run: a bar on a terminal; otherwise (a batch job's log) one line, with
/// the elapsed time, each time the step or the tile changes.
struct TileProgress {
    bar: ProgressBar,
    log: Option<std::sync::Mutex<String>>,
    start: std::time::Instant,
}

fn bar(quiet: bool) -> TileProgress {
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(1) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg:32} [{bar:30}] {pos}/{len} {elapsed}").expect("template"),
    );
    let log =
        (!quiet && !std::io::IsTerminal::is_terminal(&std::io::stderr())).then(|| std::sync::Mutex::new(String::new()));
    TileProgress { bar, log, start: std::time::Instant::now() }
}

fn show(p: &TileProgress, event: TileEvent) {
    let bar = &p.bar;
    let (message, done, total) = match event {
        TileEvent::Plan { step, done, total } => (step.to_string(), done, total),
        TileEvent::Tile { tile, tiles, photos_done, photos } => {
            (format!("tile {} of {tiles}: photos", tile + 1), photos_done, photos)
        }
        TileEvent::Resumed { tile, tiles } => {
            let line = format!("tile {} of {tiles}: done in an earlier run, kept", tile + 1);
            match &p.log {
                Some(_) => eprintln!("photofuse: {line}"),
                None => bar.println(line),
            }
            return;
        }
        TileEvent::Merge { done, total } => ("merging tiles".to_string(), done, total),
    };
    if let Some(last) = &p.log {
        let mut last = last.lock().unwrap_or_else(|e| e.into_inner());
        if *last != message {
            eprintln!("photofuse: [{:>7.1} s] {message} ({total})", p.start.elapsed().as_secs_f64());
            *last = message.clone();
        }
    }
    bar.set_message(message);
    bar.set_length(total as u64);
    bar.set_position(done as u64);
}

/// `colorize` tile by tile (the caller decided the scan does not fit, or tiles were asked for).
#[allow(clippy::too_many_arguments)]
pub fn colorize_tiled(
    inputs: &TileInputs,
    params: &ProjectionParams,
    depth16: bool,
    out: &Path,
    tiling: &TilingArgs,
    budget: &MemoryBudget,
    quiet: bool,
) -> Result<()> {
    let start = Instant::now();
    let dir = tiling.work_dir.clone().unwrap_or_else(|| {
        let mut name = out.file_name().unwrap_or_default().to_os_string();
        name.push(".tiles");
        out.with_file_name(name)
    });
    let bar = bar(quiet);
    let report = colour_tiled(inputs, params, depth16, &dir, out, budget, tiling.tile_points, &|e| show(&bar, e))?;
    bar.bar.finish_and_clear();
    for w in
        report.merge.warnings.iter().map(|w| w.to_string()).chain(report.fit.iter().flat_map(|f| f.warnings.clone()))
    {
        eprintln!("photofuse: warning: {w}");
    }
    if let (Some(fit), Some(sizes)) = (&report.fit, report.fit.as_ref().and_then(|f| f.sizes)) {
        let silhouettes = match fit.silhouette_samples {
            Some(s) => format!("{s} silhouette samples"),
            None => "no silhouettes (the open border did not fit the cap)".into(),
        };
        println!(
            "correction consensus, fitted once on {} of {} vertices: {} matches, {silhouettes}, block {} px, search {:.0} px, photo blocks {:.0} MiB",
            fit.points,
            report.merge.points,
            fit.matches,
            2 * sizes.half_block + 1,
            sizes.search_px,
            fit.copy_bytes as f64 / (1u64 << 20) as f64
        );
        for line in photofuse::correction::summary::describe(&fit.photos, &report.photo_names, sizes.search_px) {
            println!("  {line}");
        }
    }
    println!(
        "tiled: {} tiles in {} ({} kept from an earlier run{}), {} photo decodes{}",
        report.tiles,
        dir.display(),
        report.tiles_resumed,
        if report.plan_reused { ", plan reused" } else { "" },
        report.photos_decoded,
        match report.triangle_bytes {
            0 => String::new(),
            b => format!(", positions out of core ({} of triangles on disk while planning)", format_bytes(b)),
        }
    );
    println!(
        "coloured {} of {} points from {} photos into {} ({:.2} s{})",
        report.merge.coloured,
        report.merge.points,
        report.merge.photo_points.len(),
        out.display(),
        start.elapsed().as_secs_f64(),
        peak_memory()
    );
    Ok(())
}

/// `, peak memory 640 MiB` (empty where the system does not say).
pub fn peak_memory() -> String {
    photofuse::tiling::memory::peak_rss_bytes()
        .map(|b| format!(", peak memory {}", format_bytes(b)))
        .unwrap_or_default()
}

#[derive(clap::Subcommand)]
pub enum TilesCommand {
    /// Split a scan into tiles and draw every photo's depth buffer (the first step on a cluster).
    Plan(Box<PlanArgs>),
    /// Colour one tile (a job: any machine that mounts the tile folder and the photos).
    Colour(ColourArgs),
    /// Check every tile's output and write the coloured scan.
    Merge(MergeArgs),
    /// Each tile's state: done, missing, or unusable and why.
    Status(StatusArgs),
}

#[derive(clap::Args)]
pub struct PlanArgs {
    #[command(flatten)]
    input: super::inputs::ScanInputArgs,
    /// Blend only the K best photos of each point (0: all that see it).
    #[arg(long, default_value_t = 0)]
    best: usize,
    #[command(flatten)]
    correction: super::inputs::CorrectionArgs,
    /// Write 16-bit colours (ushort red green blue).
    #[arg(long)]
    depth16: bool,
    /// Memory a tile job may hold (`6GiB`; default: 60 % of this machine's available memory).
    #[arg(long)]
    max_memory: Option<String>,
    /// At most this many points a tile (default: as the memory cap allows).
    #[arg(long)]
    tile_points: Option<usize>,
    /// The tile folder (created; one that holds a plan for the same inputs is reused, one for
    /// other inputs refused).
    #[arg(long)]
    dir: PathBuf,
}

#[derive(clap::Args)]
pub struct ColourArgs {
    /// The tile folder.
    #[arg(long)]
    dir: PathBuf,
    /// The tile's number (0-based; a Slurm array index or a Dask task's).
    #[arg(long)]
    tile: usize,
}

#[derive(clap::Args)]
pub struct MergeArgs {
    /// The tile folder.
    #[arg(long)]
    dir: PathBuf,
    /// The coloured PLY.
    #[arg(long)]
    out: PathBuf,
    /// Memory the merge may hold (default: 60 % of the memory available).
    #[arg(long)]
    max_memory: Option<String>,
}

#[derive(clap::Args)]
pub struct StatusArgs {
    /// The tile folder.
    #[arg(long)]
    dir: PathBuf,
    /// One JSON object: {"tiles": N, "done": [...], "missing": [...], "invalid": {"k": "why"}}.
    #[arg(long)]
    json: bool,
}

pub fn run_tiles(command: &TilesCommand, quiet: bool) -> Result<()> {
    match command {
        TilesCommand::Plan(a) => {
            let budget = TilingArgs { max_memory: a.max_memory.clone(), work_dir: None, tile_points: None }.budget()?;
            let inputs = a.input.tile_inputs();
            let params = ProjectionParams { best_k: a.best, correction: a.correction.params()?, ..Default::default() };
            let bar = bar(quiet);
            let progress = |step: &str, done: usize, total: usize| show(&bar, TileEvent::Plan { step, done, total });
            let (plan, reused) = photofuse::tiling::plan::plan_or_reuse(
                &inputs,
                &params,
                a.depth16,
                &a.dir,
                &budget,
                a.tile_points,
                &progress,
            )?;
            bar.bar.finish_and_clear();
            let largest = plan.tiles.iter().map(|t| t.points).max().unwrap_or(0);
            println!(
                "{} {} tiles (largest {largest} points) of {} points, {} photos, in {} (cap {})",
                if reused { "reusing the plan of" } else { "planned" },
                plan.tiles.len(),
                plan.points,
                plan.photos.len(),
                a.dir.display(),
                format_bytes(budget.cap_bytes)
            );
            Ok(())
        }
        TilesCommand::Colour(a) => {
            let plan = TilePlan::load(&a.dir)?;
            let bar = bar(quiet);
            let tiles = plan.tiles.len();
            let record = colour_tile(&a.dir, &plan, a.tile, &|photos_done, photos| {
                show(&bar, TileEvent::Tile { tile: a.tile, tiles, photos_done, photos })
            })?;
            bar.bar.finish_and_clear();
            println!(
                "tile {} of {tiles}: {} points from {} photos into {}",
                a.tile,
                record.points,
                record.photos_decoded,
                TilePlan::output_file(&a.dir, a.tile).display()
            );
            Ok(())
        }
        TilesCommand::Merge(a) => {
            let plan = TilePlan::load(&a.dir)?;
            let budget = TilingArgs { max_memory: a.max_memory.clone(), work_dir: None, tile_points: None }.budget()?;
            let bar = bar(quiet);
            let report = merge_tiles(&a.dir, &plan, &a.out, &budget, &|done, total| {
                show(&bar, TileEvent::Merge { done, total })
            })?;
            bar.bar.finish_and_clear();
            for w in &report.warnings {
                eprintln!("photofuse: warning: {w}");
            }
            println!(
                "merged {} tiles: coloured {} of {} points into {}",
                plan.tiles.len(),
                report.coloured,
                report.points,
                a.out.display()
            );
            Ok(())
        }
        TilesCommand::Status(a) => {
            let plan = TilePlan::load(&a.dir)?;
            let (mut done, mut missing, mut invalid) = (Vec::new(), Vec::new(), serde_json::Map::new());
            for t in 0..plan.tiles.len() {
                match tile_state(&a.dir, &plan, t) {
                    TileState::Done(_) => done.push(t),
                    TileState::Missing => missing.push(t),
                    TileState::Invalid(why) => {
                        invalid.insert(t.to_string(), why.into());
                    }
                }
            }
            if a.json {
                let v = serde_json::json!({"tiles": plan.tiles.len(), "done": done, "missing": missing, "invalid": invalid});
                println!("{v}");
            } else {
                println!(
                    "{} tiles: {} done, {} missing, {} unusable",
                    plan.tiles.len(),
                    done.len(),
                    missing.len(),
                    invalid.len()
                );
                for (t, why) in &invalid {
                    println!("  tile {t}: {}", why.as_str().unwrap_or_default());
                }
            }
            Ok(())
        }
    }
}
