//! Photo and mask decoding as photofuse does it everywhere (PNG, JPEG, TIFF through the `image`
//! crate), with the size a header claims checked before any pixel buffer is allocated: a
//! 4 KB file whose header says 60 000 × 60 000 is refused with the figure, not decoded into
//! 10.8 GB.

use std::io::{BufRead, Cursor, Seek};
use std::path::Path;

use image::{DynamicImage, ImageDecoder, ImageReader};

use crate::error::{Error, Result};

/// The most bytes one decoded image may take (the decoder's output buffer): 512 MiB, the
/// `image` crate's default allocation limit, made explicit here so that every decode path
/// obeys it. A 100-megapixel 16-bit RGB photo (600 MB) is over it; an 8-bit one (300 MB) is not.
pub const MAX_DECODED_BYTES: u64 = 512 << 20;

/// A decoder for the image `reader` holds (format guessed from its first bytes), after its
/// header has been read and its decoded size checked against [`MAX_DECODED_BYTES`]. Errors name
/// `path`.
pub fn open_decoder<'a, R: BufRead + Seek + 'a>(reader: ImageReader<R>, path: &Path) -> Result<impl ImageDecoder + 'a> {
    let reader = reader.with_guessed_format().map_err(|e| Error::io(path, e))?;
    let decoder = reader.into_decoder().map_err(|e| cannot_decode(path, e))?;
    let (w, h) = decoder.dimensions();
    let bytes = decoder.total_bytes();
    if bytes > MAX_DECODED_BYTES {
        return Err(Error::parse(
            path,
            format!(
                "image header claims {w} x {h} pixels ({:.1} MiB decoded), over the {} MiB one image may take",
                bytes as f64 / (1u64 << 20) as f64,
                MAX_DECODED_BYTES >> 20
            ),
        ));
    }
    Ok(decoder)
}

/// The (width, height) of the image file at `path`, from its header as the decoder reads it,
/// checked as [`open_decoder`] checks it; no pixel is decoded. Errors name the file.
pub fn header_size(path: &Path) -> Result<(u32, u32)> {
    let reader = ImageReader::open(path).map_err(|e| Error::io(path, e))?;
    Ok(open_decoder(reader, path)?.dimensions())
}

/// Decodes the image file at `path`; errors name the file.
pub fn decode_file(path: &Path) -> Result<DynamicImage> {
    let reader = ImageReader::open(path).map_err(|e| Error::io(path, e))?;
    decode(reader, path)
}

/// Decodes an image held in memory; `path` is named in errors.
pub fn decode_bytes(bytes: &[u8], path: &Path) -> Result<DynamicImage> {
    decode(ImageReader::new(Cursor::new(bytes)), path)
}

/// Decodes the image `reader` holds (see [`open_decoder`]).
pub fn decode<R: BufRead + Seek>(reader: ImageReader<R>, path: &Path) -> Result<DynamicImage> {
    DynamicImage::from_decoder(open_decoder(reader, path)?).map_err(|e| cannot_decode(path, e))
}

/// The error for an image the decoder refuses.
pub fn cannot_decode(path: &Path, e: image::ImageError) -> Error {
    Error::parse(path, format!("cannot decode image: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PNG (signature, IHDR, an empty IDAT and IEND, CRCs right) claiming a `w` × `h` 8-bit
    /// RGB image.
    pub(crate) fn png_header(w: u32, h: u32) -> Vec<u8> {
        let mut ihdr = b"IHDR".to_vec();
        ihdr.extend(w.to_be_bytes());
        ihdr.extend(h.to_be_bytes());
        ihdr.extend([8, 2, 0, 0, 0]);
        let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
        png.extend(13u32.to_be_bytes());
        png.extend(&ihdr);
        png.extend(crc32(&ihdr).to_be_bytes());
        for chunk in [&b"IDAT"[..], b"IEND"] {
            png.extend(0u32.to_be_bytes());
            png.extend(chunk);
            png.extend(crc32(chunk).to_be_bytes());
        }
        png
    }

    fn crc32(data: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in data {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    }

    #[test]
    fn a_huge_header_is_refused_with_the_figure() {
        let e = decode_bytes(&png_header(60_000, 60_000), Path::new("huge.png")).unwrap_err().to_string();
        assert!(e.contains("huge.png") && e.contains("60000 x 60000") && e.contains("512 MiB"), "{e}");
    }
}
