//! Stage 0, preprocessing: photos in, photos (or masks) out, before SfM and colour projection.
//!
//! - [`equalize`]: HSV V-channel histogram equalisation (MATLAB `rgb2hsv` → `histeq` →
//!   `hsv2rgb`), over the object only when masks are given. The equalised copies feed SfM only;
//!   colour projection always uses the calibrated originals.
//! - [`color_chart`]: colour calibration from an X-Rite ColorChecker Classic in a photo: patch
//!   measurement, a 3x3 or 3x4 matrix fitted in linear RGB, CIEDE2000 before and after, and the
//!   correction applied to a photo set ([`colorchecker`] holds the reference values,
//!   [`ciede2000`] the colour difference, [`color_space`] the conversions).
//! - [`masks`]: the user's background masks (matched by file stem) and automatic masks for
//!   photos on a plain backdrop ([`morphology`] holds the binary-image operations).
//!
//! Folder jobs write every output through a staging file and rename them all at the end, so a
//! failure (an undecodable photo, a mask of the wrong size, a full disk) leaves no output file
//! at all, and results never depend on the number of threads ([`batch`]).

pub mod batch;
pub mod ciede2000;
pub mod color_chart;
pub mod color_space;
pub mod colorchecker;
pub mod equalize;
pub mod masks;
pub mod morphology;

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use image::{DynamicImage, ImageBuffer, ImageDecoder, ImageReader, Rgb, RgbImage};

use crate::error::{Error, Result};

/// File extensions taken as photos (compared case-insensitively).
pub const PHOTO_EXTENSIONS: [&str; 5] = ["png", "jpg", "jpeg", "tif", "tiff"];

/// True when `path`'s extension is one of [`PHOTO_EXTENSIONS`].
pub fn is_photo(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| PHOTO_EXTENSIONS.iter().any(|p| p.eq_ignore_ascii_case(e)))
}

/// The photos in `dir` (files with a photo extension, hidden files skipped), sorted by name.
/// A folder with none is an error naming the folder.
pub fn list_photos(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut photos = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let path = entry.path();
        let hidden = path.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with('.'));
        if !hidden && is_photo(&path) && path.is_file() {
            photos.push(path);
        }
    }
    photos.sort();
    if photos.is_empty() {
        return Err(Error::parse(
            dir,
            format!("no photos in this folder (looked for files ending in .{})", PHOTO_EXTENSIONS.join(", .")),
        ));
    }
    Ok(photos)
}

/// Decodes a photo (PNG, JPEG, TIFF; 8 or 16 bit); errors name the file.
pub fn decode_photo(path: &Path) -> Result<DynamicImage> {
    crate::io::image_decode::decode_file(path)
}

/// What a photo carries besides its pixels, copied into the files written from it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PhotoMetadata {
    /// The EXIF block (camera, focal length, orientation: SfM reads the focal length from it).
    pub exif: Option<Vec<u8>>,
    /// The embedded ICC profile.
    pub icc: Option<Vec<u8>>,
}

/// Decodes a photo together with its EXIF block and ICC profile (when the format has them);
/// errors name the file. The pixels are as stored: the EXIF orientation is not applied (and is
/// carried over with the EXIF block).
pub fn decode_photo_with_metadata(path: &Path) -> Result<(DynamicImage, PhotoMetadata)> {
    let reader = ImageReader::open(path).map_err(|e| Error::io(path, e))?;
    decode_with_metadata(reader, path)
}

/// [`decode_photo_with_metadata`] on a photo held in memory; `path` is named in errors.
pub fn parse_photo_with_metadata(bytes: &[u8], path: &Path) -> Result<(DynamicImage, PhotoMetadata)> {
    decode_with_metadata(ImageReader::new(std::io::Cursor::new(bytes)), path)
}

fn decode_with_metadata<R: std::io::BufRead + std::io::Seek>(
    reader: ImageReader<R>,
    path: &Path,
) -> Result<(DynamicImage, PhotoMetadata)> {
    let bad = |e: image::ImageError| crate::io::image_decode::cannot_decode(path, e);
    let mut decoder = crate::io::image_decode::open_decoder(reader, path)?;
    // Metadata that cannot be read is dropped, not fatal: the pixels are what matters.
    let exif = decoder.exif_metadata().ok().flatten().filter(|e| !e.is_empty());
    let icc = decoder.icc_profile().ok().flatten().filter(|e| !e.is_empty());
    let img = DynamicImage::from_decoder(decoder).map_err(bad)?;
    Ok((img, PhotoMetadata { exif, icc }))
}

/// The size of a photo from its header only; errors name the file.
pub fn photo_size(path: &Path) -> Result<(u32, u32)> {
    let reader = ImageReader::open(path).map_err(|e| Error::io(path, e))?;
    let reader = reader.with_guessed_format().map_err(|e| Error::io(path, e))?;
    reader.into_dimensions().map_err(|e| Error::parse(path, format!("cannot read image header: {e}")))
}

/// The common size of a photo set (read from the headers), for the stages that need one size
/// (SfM with one shared camera). Photos of another size than the first are an error naming them.
pub fn photo_set_size(photos: &[PathBuf]) -> Result<(u32, u32)> {
    let first = photos.first().ok_or_else(|| Error::invalid_param("photos", "no photos given"))?;
    let size = photo_size(first)?;
    let odd: Vec<String> = photos[1..]
        .iter()
        .map(|p| Ok((p, photo_size(p)?)))
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .filter(|(_, s)| *s != size)
        .map(|(p, s)| format!("{} is {}x{}", p.display(), s.0, s.1))
        .collect();
    if !odd.is_empty() {
        return Err(Error::invalid_param(
            "photos",
            format!(
                "photos of mixed sizes: {} is {}x{}, but {}{}",
                first.display(),
                size.0,
                size.1,
                odd.iter().take(5).cloned().collect::<Vec<_>>().join(", "),
                if odd.len() > 5 { format!(" and {} more", odd.len() - 5) } else { String::new() }
            ),
        ));
    }
    Ok(size)
}

/// Bits per channel of a decoded image: 8, 16, or 32 (float).
pub(crate) fn bits_per_channel(img: &DynamicImage) -> u16 {
    img.color().bits_per_pixel() / u16::from(img.color().channel_count())
}

/// 16-bit RGB.
pub(crate) type Rgb16Image = ImageBuffer<Rgb<u16>, Vec<u16>>;

/// An image's RGB code values at 8 or 16 bits (grey images repeat their value; float images are
/// taken at 16 bits), borrowed when the image already is RGB of that depth.
pub(crate) enum RgbCodes<'a> {
    U8(Cow<'a, RgbImage>),
    U16(Cow<'a, Rgb16Image>),
}

impl<'a> RgbCodes<'a> {
    pub(crate) fn of(img: &'a DynamicImage) -> Self {
        match img {
            DynamicImage::ImageRgb8(b) => RgbCodes::U8(Cow::Borrowed(b)),
            DynamicImage::ImageRgb16(b) => RgbCodes::U16(Cow::Borrowed(b)),
            _ if bits_per_channel(img) == 8 => RgbCodes::U8(Cow::Owned(img.to_rgb8())),
            _ => RgbCodes::U16(Cow::Owned(img.to_rgb16())),
        }
    }

    /// Bits per channel: 8 or 16.
    pub(crate) fn bits(&self) -> u32 {
        match self {
            RgbCodes::U8(_) => 8,
            RgbCodes::U16(_) => 16,
        }
    }

    /// The largest code value (255 or 65535).
    pub(crate) fn max_code(&self) -> u16 {
        match self {
            RgbCodes::U8(_) => 255,
            RgbCodes::U16(_) => 65535,
        }
    }

    /// The code values of pixel `i` (row-major).
    #[inline]
    pub(crate) fn get(&self, i: usize) -> [u16; 3] {
        match self {
            RgbCodes::U8(b) => {
                let p = &b.as_raw()[3 * i..3 * i + 3];
                [p[0].into(), p[1].into(), p[2].into()]
            }
            RgbCodes::U16(b) => {
                let p = &b.as_raw()[3 * i..3 * i + 3];
                [p[0], p[1], p[2]]
            }
        }
    }
}
