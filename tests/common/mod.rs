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

/// Writes each photo as an RGBA PNG in `dir` under its camera's name, its mask as the alpha
/// channel (the photos of `synthetic::textured` scenes carry masks).
pub fn write_masked_photos(dir: &Path, photos: &[photofuse::projection::Photo]) {
    std::fs::create_dir_all(dir).unwrap();
    for p in photos {
        let img = &p.image;
        let mask = img.mask.as_ref().expect("a masked photo");
        let out = image::RgbaImage::from_fn(img.width, img.height, |c, r| {
            let [a, b, cc] = img.get(c, r).map(|v| (v * 255.0).round() as u8);
            image::Rgba([a, b, cc, mask[(r * img.width + c) as usize]])
        });
        out.save(dir.join(&p.camera.name)).unwrap();
    }
}
