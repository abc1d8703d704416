//! Folder jobs: one output image per photo, computed in parallel, written all-or-nothing.
//!
//! Each output is first written (atomically) to a hidden staging file beside its final name;
//! only when every photo has succeeded are the staging files renamed to their final names. On
//! any failure the staging files are removed, so the output folder holds no new file at all.
//! The error reported is the one of the first failing photo in input order, whatever the
//! number of threads (photos after a known failure are skipped, photos before it are not).

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use image::{DynamicImage, ImageFormat};
use rayon::prelude::*;

use super::PhotoMetadata;
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;

/// What a job makes of one photo: the image to write and the metadata to carry into it.
#[derive(Debug, Clone)]
pub struct BatchOutput {
    pub image: DynamicImage,
    /// Written where the output format can hold it (JPEG and PNG: EXIF and ICC; TIFF: neither).
    pub metadata: PhotoMetadata,
}

/// JPEG quality of JPEG outputs (the `image` crate's default, 75, is too lossy for photos that
/// feed SfM or colour projection).
pub const JPEG_QUALITY: u8 = 95;

/// Runs `work` on every photo and writes its image to `out_dir / out_name(photo)`; the output
/// format follows the output's extension. Returns the written paths in input order.
/// `progress(done, total)` is called from worker threads as photos finish.
pub fn run_batch(
    photos: &[PathBuf],
    out_dir: &Path,
    out_name: &(dyn Fn(&Path) -> PathBuf + Sync),
    work: &(dyn Fn(usize, &Path) -> Result<BatchOutput> + Sync),
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<PathBuf>> {
    let outputs = plan_outputs(photos, out_dir, out_name)?;
    let created = prepare_dir(out_dir)?;
    let staged: Vec<PathBuf> = outputs.iter().map(|p| staging_path(p)).collect();
    let first_failure = AtomicUsize::new(usize::MAX);
    let done = AtomicUsize::new(0);
    let results: Vec<Option<Result<()>>> = (0..photos.len())
        .into_par_iter()
        .map(|i| {
            if i > first_failure.load(Ordering::Relaxed) {
                return None;
            }
            let r =
                work(i, &photos[i]).and_then(|out| write_image_as(&staged[i], &outputs[i], &out.image, &out.metadata));
            if r.is_err() {
                first_failure.fetch_min(i, Ordering::Relaxed);
            }
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, photos.len());
            Some(r)
        })
        .collect();
    if let Some(err) = results.into_iter().flatten().find_map(|r| r.err()) {
        discard(&staged, out_dir, created);
        return Err(err);
    }
    for (i, (from, to)) in staged.iter().zip(&outputs).enumerate() {
        if let Err(e) = std::fs::rename(from, to) {
            // All or nothing: the outputs already renamed go too.
            discard(&staged[i..], out_dir, false);
            discard(&outputs[..i], out_dir, created);
            return Err(Error::io(to, e));
        }
    }
    Ok(outputs)
}

/// The output paths, checked: no two photos write the same file, and no output is an input.
fn plan_outputs(photos: &[PathBuf], out_dir: &Path, out_name: &dyn Fn(&Path) -> PathBuf) -> Result<Vec<PathBuf>> {
    if photos.is_empty() {
        return Err(Error::invalid_param("photos", "no photos given"));
    }
    let outputs: Vec<PathBuf> = photos.iter().map(|p| out_dir.join(out_name(p))).collect();
    let mut seen: HashMap<&Path, &Path> = HashMap::new();
    for (photo, out) in photos.iter().zip(&outputs) {
        if let Some(other) = seen.insert(out, photo) {
            return Err(Error::invalid_param(
                "photos",
                format!("{} and {} would both be written to {}", other.display(), photo.display(), out.display()),
            ));
        }
    }
    // An output that is an input would overwrite the originals: compare through the real paths.
    if let Ok(real_out_dir) = std::fs::canonicalize(out_dir) {
        let real_inputs: HashMap<PathBuf, &Path> =
            photos.iter().filter_map(|p| Some((std::fs::canonicalize(p).ok()?, p.as_path()))).collect();
        for out in &outputs {
            if let Some(photo) = real_inputs.get(&real_out_dir.join(out.file_name().unwrap_or_default())) {
                return Err(Error::invalid_param(
                    "out",
                    format!(
                        "writing {} would overwrite the photo {}; choose another output folder",
                        out.display(),
                        photo.display()
                    ),
                ));
            }
        }
    }
    Ok(outputs)
}

/// Creates `dir` when missing; true when it was created here.
fn prepare_dir(dir: &Path) -> Result<bool> {
    if dir.is_dir() {
        return Ok(false);
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    Ok(true)
}

fn staging_path(out: &Path) -> PathBuf {
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    out.with_file_name(format!(".{name}.{}.staged", std::process::id()))
}

fn discard(staged: &[PathBuf], dir: &Path, remove_dir: bool) {
    for p in staged {
        let _ = std::fs::remove_file(p);
    }
    if remove_dir {
        // Only succeeds when empty, so nothing that was there before is lost.
        let _ = std::fs::remove_dir(dir);
    }
}

/// The image format for an output path's extension.
pub fn format_for(path: &Path) -> Result<ImageFormat> {
    match ImageFormat::from_path(path) {
        Ok(f @ (ImageFormat::Png | ImageFormat::Jpeg | ImageFormat::Tiff)) => Ok(f),
        _ => Err(Error::Unsupported {
            path: path.to_path_buf(),
            message: "output images must be .png, .jpg/.jpeg or .tif/.tiff".into(),
        }),
    }
}

/// Writes `img` to `path` atomically, in the format of `path`'s extension (JPEG at quality
/// [`JPEG_QUALITY`], as 8-bit RGB, or 8-bit grey for a grey image), with `metadata` where the
/// format holds it.
pub fn write_image(path: &Path, img: &DynamicImage, metadata: &PhotoMetadata) -> Result<()> {
    write_image_as(path, path, img, metadata)
}

/// Writes `img` to `path` in the format that `named`'s extension calls for.
fn write_image_as(path: &Path, named: &Path, img: &DynamicImage, metadata: &PhotoMetadata) -> Result<()> {
    use image::ImageEncoder;
    let format = format_for(named)?;
    let attach = |enc: &mut dyn ImageEncoder| {
        // Both encoders used here accept both blocks; an encoder that refused one would only
        // lose the metadata, never the pixels.
        if let Some(exif) = &metadata.exif {
            let _ = enc.set_exif_metadata(exif.clone());
        }
        if let Some(icc) = &metadata.icc {
            let _ = enc.set_icc_profile(icc.clone());
        }
    };
    write_atomic(path, |w| {
        match format {
            ImageFormat::Jpeg => {
                let eight = if img.color().has_color() {
                    DynamicImage::ImageRgb8(img.to_rgb8())
                } else {
                    DynamicImage::ImageLuma8(img.to_luma8())
                };
                let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut *w, JPEG_QUALITY);
                attach(&mut enc);
                eight.write_with_encoder(enc).map_err(std::io::Error::other)?;
            }
            ImageFormat::Png => {
                let mut enc = image::codecs::png::PngEncoder::new(&mut *w);
                attach(&mut enc);
                img.write_with_encoder(enc).map_err(std::io::Error::other)?;
            }
            f => img.write_to(&mut *w, f).map_err(std::io::Error::other)?,
        }
        w.flush()
    })
}
