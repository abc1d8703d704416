//! A `photofuse colorize` killed with SIGKILL at any moment, writing included, leaves the
//! previous output as it was (every byte) or, without one, no output: never a partial file.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use photofuse::synthetic::textured::{TexturedSceneSpec, textured_scene};

mod common;
use common::{s, write_plain_scene};

#[test]
fn sigkill_at_any_moment_leaves_the_previous_output_or_none() {
    let dir = tempfile::tempdir().unwrap();
    // 400k points: the output PLY takes a noticeable part of the run to write.
    let scene = textured_scene(&TexturedSceneSpec {
        n_theta: 640,
        n_z: 625,
        photos: 3,
        width: 320,
        height: 240,
        supersample: 1,
        ..Default::default()
    });
    let (scan, model, photos) = write_plain_scene(dir.path(), &scene);
    let out = dir.path().join("coloured.ply");
    let args = |out: &Path| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_photofuse"));
        c.args(["colorize", "--quiet", "--no-correction", "--scan", s(&scan), "--cameras", s(&model)]);
        c.args(["--images", s(&photos), "--out", s(out)]);
        c
    };
    // How long a whole run takes here.
    let t0 = Instant::now();
    assert!(args(&out).status().unwrap().success());
    let whole = t0.elapsed();
    let previous = std::fs::read(&out).unwrap();
    let fresh = dir.path().join("fresh.ply");
    let (mut kept, mut finished) = (0, 0);
    // Kills spread over the whole run, the writing at its end included: whenever the kill
    // lands, the output is the previous file, or (a run that finished first) a complete file.
    for k in 1..=16u32 {
        let delay = whole.mul_f64(k as f64 / 14.0);
        for (target, before) in [(&out, Some(&previous)), (&fresh, None)] {
            let mut child = args(target).spawn().unwrap();
            std::thread::sleep(delay);
            let _ = child.kill(); // SIGKILL on Unix
            let status = child.wait().unwrap();
            // Only the output path counts: a killed run may leave its temporary sibling.
            match (target.exists(), before) {
                (true, Some(prev)) if status.success() => {
                    finished += 1;
                    assert_eq!(std::fs::read(target).unwrap(), *prev, "a finished run writes the same bytes");
                }
                (true, Some(prev)) => {
                    kept += 1;
                    assert!(
                        std::fs::read(target).unwrap() == *prev,
                        "killed after {delay:?}: the previous file changed"
                    );
                }
                (true, None) => {
                    // Killed after the rename (or finished): the file must be complete.
                    assert_eq!(
                        std::fs::read(target).unwrap(),
                        previous,
                        "killed after {delay:?}: a partial new output"
                    );
                    std::fs::remove_file(target).unwrap();
                }
                (false, Some(_)) => panic!("killed after {delay:?}: the previous output is gone"),
                (false, None) => {}
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    eprintln!("whole run {whole:?}: {kept} killed runs left the previous file, {finished} finished first");
    assert!(kept > 0, "no kill landed before the end of a run");
}
