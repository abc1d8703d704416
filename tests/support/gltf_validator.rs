//! The Khronos glTF-Validator for the tests that write GLB files (the npm package
//! `gltf-validator`, installed by `.ci/run` into `target/gltf-validator`; `PF_GLTF_VALIDATOR`
//! names another install folder; `PF_SKIP_GLTF_VALIDATOR=1` skips it on a local run, never
//! under `CI`). Shared by `tests/texture_formats.rs` and `tests/texture_cli.rs`.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn validator_dir() -> PathBuf {
    std::env::var_os("PF_GLTF_VALIDATOR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target/gltf-validator"))
}

/// The validator's reports on `files`; `None` when it is not installed and a local run skips it.
pub fn validate(files: &[PathBuf]) -> Option<Vec<Value>> {
    let dir = validator_dir();
    let installed = dir.join("node_modules/gltf-validator/package.json").is_file();
    let node = Command::new("node").arg("--version").output().is_ok_and(|o| o.status.success());
    if !(installed && node) {
        let how = format!(
            "the Khronos glTF-Validator is needed: install node and run `npm install --prefix {} gltf-validator` (.ci/run does), \
             or set PF_SKIP_GLTF_VALIDATOR=1 to skip this check locally",
            dir.display()
        );
        let skip = std::env::var("PF_SKIP_GLTF_VALIDATOR").as_deref() == Ok("1") && std::env::var_os("CI").is_none();
        assert!(skip, "{how} (node found: {node}, validator found: {installed})");
        println!("skipped: {how}");
        return None;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/support/validate_gltf.mjs");
    let out = Command::new("node").arg(script).arg(&dir).args(files).output().unwrap();
    assert!(out.status.success(), "validator: {}", String::from_utf8_lossy(&out.stderr));
    Some(serde_json::from_slice(&out.stdout).unwrap())
}
