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

/// Writes `text` to `path` as an executable file (mode 755), from a child `sh`. A script
/// this process wrote itself could not be run reliably: while its write descriptor is open,
/// another test thread may fork a child that inherits it and holds it until that child execs,
/// and running the script meanwhile fails with ETXTBSY ("Text file busy"). Written by a child
/// that has exited, no descriptor of this process ever refers to the file for writing.
pub fn write_executable(path: &Path, text: &str) {
    use std::io::Write;
    let mut child = Command::new("sh")
        .args(["-c", "cat > \"$1\" && chmod 755 \"$1\"", "sh"])
        .arg(path)
        .stdin(std::process::Stdio::piped())
        .spawn()
        .expect("run sh to write an executable");
    child.stdin.take().expect("stdin").write_all(text.as_bytes()).expect("write the script to sh");
    let status = child.wait().expect("wait for sh");
    assert!(status.success(), "writing {} failed: {status}", path.display());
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

/// Writes a `synthetic::textured` scene as `colorize` reads it: `dir/model` (COLMAP), the photos
/// as 8-bit PNGs without masks in `dir/photos`, the mesh as `dir/scan.ply`. Returns (scan,
/// model, photos).
pub fn write_plain_scene(
    dir: &Path,
    scene: &photofuse::synthetic::textured::TexturedScene,
) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf) {
    use photofuse::io::ply::{PlyData, write_ply};
    let cameras: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let model = dir.join("model");
    photofuse::io::cameras::write_camera_set(&model, &photofuse::camera::CameraSet { cameras, points: None }).unwrap();
    let photos = dir.join("photos");
    std::fs::create_dir_all(&photos).unwrap();
    for p in &scene.photos {
        p.image.to_rgb8().save(photos.join(&p.camera.name)).unwrap();
    }
    let scan = dir.join("scan.ply");
    let cloud = photofuse::PointCloud::from_points(scene.points.clone());
    write_ply(&scan, &PlyData { cloud, faces: scene.faces.clone(), ..Default::default() }).unwrap();
    (scan, model, photos)
}

/// As MeshLab 2023.12 saves it: PyMeshLab 2023.12.post3, `load_project` then `save_project`
/// (headless, so without rendering options). The matrix on one line, `idInFile`, `FocalMm` with
/// 17 digits, `BinaryData="0"`.
pub const MLP_2023_12: &str = r#"<!DOCTYPE MeshLabDocument>
<MeshLabProject>
 <MeshGroup>
  <MLMesh visible="1" label="scan.ply" idInFile="-1" filename="scan.ply">
   <MLMatrix44>
1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 
</MLMatrix44>
  </MLMesh>
 </MeshGroup>
 <RasterGroup>
  <MLRaster label="IMG_0001.png">
   <VCGCamera TranslationVector="-0.183641 0.142347 -2.64373 1" PixelSizeMm="0.0369161 0.0369161" CenterPx="32 24" CameraType="0" FocalMm="35.600200000000001" RotationMatrix="0.998904 -0.0195711 -0.0425217 0 0.0162836 0.99695 -0.0763309 0 0.0438859 0.0755549 0.996175 0 0 0 0 1 " LensDistortion="0 0" ViewportPx="64 48" BinaryData="0"/>
   <Plane semantic="1" fileName="IMG_0001.png"/>
  </MLRaster>
 </RasterGroup>
</MeshLabProject>
"#;
