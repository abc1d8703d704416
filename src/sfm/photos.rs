//! The photo folder SfM reads: which files are photos, their sizes (one shared camera needs
//! one size), and the conversion of photofuse's by-stem masks into COLMAP's naming.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::io::image_size::image_size;

pub use crate::preprocess::PHOTO_EXTENSIONS;

/// One photo of the set: its file name (relative to the folder, as COLMAP names it) and size.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PhotoFile {
    pub name: String,
    pub width: u32,
    pub height: u32,
}

/// The photos directly inside `dir` (no subfolders), sorted by name, with their sizes read from
/// the file headers. An error when the folder cannot be read, holds no photo, or a photo's
/// header cannot be read (naming the file). Names must be UTF-8 (COLMAP stores them as text).
pub fn list_photos(dir: &Path) -> Result<Vec<PhotoFile>> {
    // The same photos as every other stage takes from a folder (hidden files skipped).
    crate::preprocess::list_photos(dir)?
        .into_iter()
        .map(|path| {
            let name = path.file_name().unwrap_or_default().to_os_string().into_string().map_err(|n| {
                Error::invalid_param("images", format!("photo file name {n:?} in {} is not UTF-8", dir.display()))
            })?;
            if name.chars().any(char::is_whitespace) {
                // COLMAP's text model ends a name at the first space.
                return Err(Error::invalid_param(
                    "images",
                    format!("photo `{name}` in {} has whitespace in its name; rename it", dir.display()),
                ));
            }
            let (width, height) = image_size(&path)?;
            Ok(PhotoFile { name, width, height })
        })
        .collect()
}

/// With one shared camera every photo must have the same size: an error naming the photos
/// that differ from the most common size (and the sizes), and the way out.
pub fn check_same_size(photos: &[PhotoFile], dir: &Path) -> Result<()> {
    let mut by_size: BTreeMap<(u32, u32), Vec<&str>> = BTreeMap::new();
    for p in photos {
        by_size.entry((p.width, p.height)).or_default().push(&p.name);
    }
    if by_size.len() <= 1 {
        return Ok(());
    }
    // The most common size is "the" size; ties go to the larger image.
    let (&(w, h), common) = by_size.iter().max_by_key(|(size, names)| (names.len(), **size)).expect("non-empty");
    let odd: Vec<String> = photos
        .iter()
        .filter(|p| (p.width, p.height) != (w, h))
        .map(|p| format!("{} ({}x{})", p.name, p.width, p.height))
        .collect();
    let first_odd = photos.iter().find(|p| (p.width, p.height) != (w, h)).expect("two sizes");
    Err(Error::invalid_param(
        "images",
        format!(
            "photos of mixed sizes in {}: {} is {w}x{h} but {} is {}x{}; one shared camera needs one size \
             ({} photos are {w}x{h}, {} {} not: {}); resize or remove them, or give each photo its own \
             camera (`--separate-cameras`, SfmParams::single_camera = false)",
            dir.display(),
            common[0],
            first_odd.name,
            first_odd.width,
            first_odd.height,
            common.len(),
            odd.len(),
            if odd.len() == 1 { "is" } else { "are" },
            odd.join(", ")
        ),
    ))
}

/// Writes one COLMAP mask per photo into `out_dir`: `<photo name>.png`, 8-bit grey, 255 where
/// photofuse's mask (found by the photo's stem in `masks_dir`, as `colorize` finds it) is at
/// least 0.5 and 0 (COLMAP: no features) elsewhere. Errors name a missing mask, or one whose
/// size is not the photo's.
pub fn convert_masks(photos: &[PhotoFile], images_dir: &Path, masks_dir: &Path, out_dir: &Path) -> Result<()> {
    std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
    for p in photos {
        let src = crate::io::photo_files::mask_path(masks_dir, &images_dir.join(&p.name))?;
        let (w, h, values) = crate::projection::photo::load_mask(&src)?;
        if (w, h) != (p.width, p.height) {
            return Err(Error::invalid_param(
                "masks",
                format!("mask {} is {w}x{h} but photo {} is {}x{}", src.display(), p.name, p.width, p.height),
            ));
        }
        let pixels: Vec<u8> =
            values.iter().map(|&v| if crate::projection::photo::mask_keeps(v) { 255 } else { 0 }).collect();
        let img = image::GrayImage::from_raw(w, h, pixels).expect("mask buffer has w*h values");
        let dst: PathBuf = out_dir.join(format!("{}.png", p.name));
        img.save_with_format(&dst, image::ImageFormat::Png)
            .map_err(|e| Error::io(&dst, std::io::Error::other(e.to_string())))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png(path: &Path, w: u32, h: u32, value: u8) {
        image::GrayImage::from_pixel(w, h, image::Luma([value])).save(path).unwrap();
    }

    #[test]
    fn lists_photos_only_sorted_with_sizes() {
        let d = tempfile::tempdir().unwrap();
        png(&d.path().join("b.png"), 4, 3, 10);
        png(&d.path().join("a.PNG"), 4, 3, 10);
        std::fs::write(d.path().join("notes.txt"), "x").unwrap();
        std::fs::create_dir(d.path().join("sub.png")).unwrap();
        let photos = list_photos(d.path()).unwrap();
        let names: Vec<&str> = photos.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["a.PNG", "b.png"]);
        assert_eq!((photos[0].width, photos[0].height), (4, 3));
    }

    #[test]
    fn empty_folder_is_named() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("readme.md"), "x").unwrap();
        let e = list_photos(d.path()).unwrap_err().to_string();
        assert!(e.contains("no photos") && e.contains(&d.path().display().to_string()), "{e}");
        let e = list_photos(&d.path().join("missing")).unwrap_err().to_string();
        assert!(e.contains("missing"), "{e}");
    }

    #[test]
    fn mixed_sizes_name_the_odd_photos() {
        let p = |name: &str, w, h| PhotoFile { name: name.into(), width: w, height: h };
        let photos = [p("a.jpg", 640, 480), p("b.jpg", 640, 480), p("c.jpg", 800, 600), p("d.jpg", 640, 480)];
        let e = check_same_size(&photos, Path::new("/photos")).unwrap_err().to_string();
        assert!(e.contains("a.jpg is 640x480 but c.jpg is 800x600"), "{e}");
        assert!(e.contains("3 photos are 640x480") && e.contains("c.jpg (800x600)") && !e.contains("b.jpg"), "{e}");
        assert!(check_same_size(&photos[..2], Path::new("/photos")).is_ok());
    }

    #[test]
    fn masks_are_renamed_and_thresholded() {
        let d = tempfile::tempdir().unwrap();
        let (imgs, masks, out) = (d.path().join("i"), d.path().join("m"), d.path().join("o"));
        std::fs::create_dir_all(&imgs).unwrap();
        std::fs::create_dir_all(&masks).unwrap();
        png(&imgs.join("a.png"), 4, 3, 0);
        png(&masks.join("a.tif"), 4, 3, 200);
        let photos = list_photos(&imgs).unwrap();
        convert_masks(&photos, &imgs, &masks, &out).unwrap();
        let m = image::open(out.join("a.png.png")).unwrap().to_luma8();
        assert!(m.pixels().all(|p| p[0] == 255));
        png(&masks.join("a.tif"), 5, 3, 200);
        let e = convert_masks(&photos, &imgs, &masks, &out).unwrap_err().to_string();
        assert!(e.contains("5x3") && e.contains("a.png"), "{e}");
    }
}
