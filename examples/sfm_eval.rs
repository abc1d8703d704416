//! Compares the cameras of an SfM model with Strecha-format ground truth (fountain-P11,
//! entry-P10, ...) after a similarity alignment of the camera centres, and prints the errors.
//! `cargo run --release --example sfm_eval -- WORK/model GT_DIR [unit]`
//! (WORK/model: a COLMAP model folder, e.g. from `photofuse sfm`; GT_DIR: the `*.camera` files).

use std::path::Path;
use std::process::ExitCode;

use photofuse::io::colmap::read_colmap;
use photofuse::sfm::evaluate::evaluate_cameras;
use photofuse::sfm::strecha::read_strecha_folder;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: sfm_eval MODEL_DIR GROUND_TRUTH_DIR [unit]");
        return ExitCode::FAILURE;
    }
    let unit = args.get(3).map_or("m", String::as_str);
    let run = || -> photofuse::Result<String> {
        let (model, _) = read_colmap(Path::new(&args[1]))?;
        let truth = read_strecha_folder(Path::new(&args[2]))?;
        Ok(evaluate_cameras(&model.cameras, &truth)?.report(unit))
    };
    match run() {
        Ok(report) => {
            print!("{report}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("sfm_eval: error: {e}");
            ExitCode::FAILURE
        }
    }
}
