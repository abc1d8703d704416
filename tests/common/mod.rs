//! Helpers shared by the tests that run the `photofuse` binary.
#![allow(dead_code)]

use std::path::Path;
use std::process::Command;

/// Runs `photofuse` with `args`: (success, stdout, stderr).
pub fn photofuse(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_photofuse")).args(args).output().expect("run photofuse");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A path as an argument.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}
