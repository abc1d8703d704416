//! The `photofuse` command-line tool: parses arguments, shows progress, calls the library.

mod cli;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "photofuse", version, about = "Colours 3D scans of heritage objects from ordinary photographs")]
struct Cli {
    /// No progress bars.
    #[arg(long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Register an SfM cloud (source) onto a scan (target) with scale ICP (SICP).
    Register(cli::register::RegisterArgs),
    /// Read, convert and move camera sets (Bundler .out + list.txt, COLMAP folders, MeshLab .mlp).
    #[command(subcommand)]
    Cameras(cli::cameras::CamerasCommand),
    /// Colour a scan from photos: visibility, quality weights (angle, depth edges, border,
    /// mask) and weighted blending; writes a coloured PLY with per-point weight and photo count.
    Colorize(cli::colorize::ColorizeArgs),
    /// The whole pipeline: equalise, SfM (COLMAP), SICP onto the scan, colour projection with
    /// local correction; writes the coloured PLY, a MeshLab project and a report.
    Run(cli::run::RunArgs),
    /// The whole pipeline on a generated scene: renders a textured vase (photos, masks, scan),
    /// runs `photofuse run` on those files and prints the PSNR against the true albedo.
    ///
    /// Writes the generated inputs to OUT/input/ (photos/, masks/, scan.ply, and truth.ply with the
    /// true albedo as colours), then runs the whole `photofuse run` on them into OUT/result/: HSV
    /// equalisation, COLMAP SfM (Debian's colmap must be installed), SICP onto the scan with
    /// automatic coarse alignment, colour projection with local correction. OUT/result/ gets
    /// coloured.ply, project.mlp, report.html and the rest `run` writes; the PSNR of the colours
    /// against the true albedo is printed with the local correction and blended without it.
    ///
    /// With --registration, only the registration demo runs instead: an SfM-like cloud and a scan
    /// with a known similarity between them, registered with SICP; it prints the recovered
    /// transform and its error against the truth.
    Demo(cli::demo::DemoArgs),
    /// Structure from Motion with COLMAP on the CPU: cameras and a coloured sparse cloud from a
    /// folder of photos (work folder: model/ as COLMAP text, sparse.ply, colmap.log).
    Sfm(cli::sfm::SfmArgs),
    /// Prepare photos: V-channel equalisation for SfM, colour-chart calibration, background masks.
    #[command(subcommand)]
    Preprocess(cli::preprocess::PreprocessCommand),
    /// Render a scan with photofuse's CPU renderer: views around it and from cameras, vertex
    /// colours unlit or the shaded geometry, as PNGs (headless, no OpenGL).
    Render(cli::render::RenderArgs),
    /// Tiled colouring for scans larger than memory, step by step for a cluster: plan the
    /// tiles, colour each tile (one job each), merge.
    #[command(subcommand)]
    Tiles(cli::tiles::TilesCommand),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Register(args) => cli::register::run_register(&args, cli.quiet),
        Command::Cameras(command) => cli::cameras::run_cameras(&command),
        Command::Colorize(args) => cli::colorize::run_colorize(&args, cli.quiet),
        Command::Run(args) => cli::run::run_run(&args, cli.quiet),
        Command::Demo(args) => cli::demo::run_demo(&args, cli.quiet),
        Command::Sfm(args) => cli::sfm::run_sfm(&args, cli.quiet),
        Command::Preprocess(command) => cli::preprocess::run_preprocess(&command, cli.quiet),
        Command::Tiles(command) => cli::tiles::run_tiles(&command, cli.quiet),
        Command::Render(args) => cli::render::run_render(&args),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("photofuse: error: {e}");
            ExitCode::FAILURE
        }
    }
}
