//! Image sizes read from PNG, JPEG and TIFF headers, without decoding the image (Bundler
//! files do not store them).

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use crate::error::{Error, Result};

/// The (width, height) of a PNG, JPEG or TIFF image, read from its header (the stored size,
/// ignoring any EXIF orientation, as Bundler, COLMAP and MeshLab do).
pub fn image_size(path: &Path) -> Result<(u32, u32)> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut r = BufReader::with_capacity(1 << 16, file);
    match sniff_image_size(&mut r) {
        Ok(Some(size)) => Ok(size),
        Ok(None) => Err(Error::Unsupported {
            path: path.to_path_buf(),
            message: "not a PNG, JPEG or TIFF image (cannot read its size)".into(),
        }),
        Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
            Err(Error::parse(path, "image header is truncated (cannot read its size)"))
        }
        Err(e) if e.kind() == std::io::ErrorKind::InvalidData => Err(Error::parse(path, e.to_string())),
        Err(e) => Err(Error::io(path, e)),
    }
}

/// The (width, height) of the PNG, JPEG or TIFF image `r` holds, from its header; `Ok(None)`
/// when the signature is none of these. A malformed header is [`std::io::ErrorKind::InvalidData`],
/// a truncated one [`std::io::ErrorKind::UnexpectedEof`].
pub fn sniff_image_size<R: Read + Seek>(r: &mut R) -> std::io::Result<Option<(u32, u32)>> {
    let mut sig = [0u8; 8];
    let n = read_up_to(r, &mut sig)?;
    let sig = &sig[..n];
    if sig.starts_with(b"\x89PNG\r\n\x1a\n") {
        let mut ihdr = [0u8; 16];
        r.read_exact(&mut ihdr)?;
        if &ihdr[4..8] != b"IHDR" {
            return Err(invalid("PNG: the first chunk is not IHDR"));
        }
        let w = u32::from_be_bytes(ihdr[8..12].try_into().unwrap());
        let h = u32::from_be_bytes(ihdr[12..16].try_into().unwrap());
        return positive(w, h).map(Some);
    }
    if sig.starts_with(&[0xFF, 0xD8]) {
        r.seek(SeekFrom::Start(2))?;
        return jpeg_size(r).map(Some);
    }
    if sig.starts_with(b"II*\0") || sig.starts_with(b"MM\0*") {
        if sig.len() < 8 {
            return Err(std::io::Error::new(std::io::ErrorKind::UnexpectedEof, "TIFF: header shorter than 8 bytes"));
        }
        return tiff_size(r, sig[0] == b'I', u32_at(sig, 4, sig[0] == b'I')).map(Some);
    }
    Ok(None)
}

fn read_up_to<R: Read>(r: &mut R, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

fn invalid(msg: &str) -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::InvalidData, msg.to_string())
}

fn positive(w: u32, h: u32) -> std::io::Result<(u32, u32)> {
    if w == 0 || h == 0 {
        return Err(invalid(&format!("image header gives a size of {w}x{h}")));
    }
    Ok((w, h))
}

fn u32_at(b: &[u8], at: usize, le: bool) -> u32 {
    let a: [u8; 4] = b[at..at + 4].try_into().unwrap();
    if le { u32::from_le_bytes(a) } else { u32::from_be_bytes(a) }
}

fn read_u8<R: Read>(r: &mut R) -> std::io::Result<u8> {
    let mut b = [0u8; 1];
    r.read_exact(&mut b)?;
    Ok(b[0])
}

fn read_u16_be<R: Read>(r: &mut R) -> std::io::Result<u16> {
    let mut b = [0u8; 2];
    r.read_exact(&mut b)?;
    Ok(u16::from_be_bytes(b))
}

/// Walks the JPEG marker segments (after SOI) to the first start-of-frame marker.
fn jpeg_size<R: Read + Seek>(r: &mut R) -> std::io::Result<(u32, u32)> {
    loop {
        let mut b = read_u8(r)?;
        if b != 0xFF {
            return Err(invalid("JPEG: expected a marker"));
        }
        while b == 0xFF {
            b = read_u8(r)?; // fill bytes
        }
        match b {
            0xD8 | 0x01 | 0xD0..=0xD7 => continue, // markers without a length
            0xD9 | 0xDA => return Err(invalid("JPEG: no start-of-frame marker before the image data")),
            _ => {}
        }
        let len = read_u16_be(r)?;
        if len < 2 {
            return Err(invalid("JPEG: marker segment length below 2"));
        }
        // SOF0..SOF15 except DHT (C4), JPG (C8) and DAC (CC).
        if matches!(b, 0xC0..=0xCF) && !matches!(b, 0xC4 | 0xC8 | 0xCC) {
            let _precision = read_u8(r)?;
            let h = read_u16_be(r)? as u32;
            let w = read_u16_be(r)? as u32;
            return positive(w, h);
        }
        r.seek(SeekFrom::Current(len as i64 - 2))?;
    }
}

/// Reads ImageWidth (256) and ImageLength (257) from the first IFD of a classic TIFF.
fn tiff_size<R: Read + Seek>(r: &mut R, le: bool, ifd: u32) -> std::io::Result<(u32, u32)> {
    r.seek(SeekFrom::Start(ifd as u64))?;
    let mut b = [0u8; 2];
    r.read_exact(&mut b)?;
    let count = if le { u16::from_le_bytes(b) } else { u16::from_be_bytes(b) };
    let (mut w, mut h) = (None, None);
    for _ in 0..count {
        let mut e = [0u8; 12];
        r.read_exact(&mut e)?;
        let u16_at = |at: usize| {
            let a = [e[at], e[at + 1]];
            if le { u16::from_le_bytes(a) } else { u16::from_be_bytes(a) }
        };
        let tag = u16_at(0);
        let ty = u16_at(2);
        let value = match ty {
            3 => u16_at(8) as u32,
            4 => u32_at(&e, 8, le),
            _ => continue,
        };
        match tag {
            256 => w = Some(value),
            257 => h = Some(value),
            _ => {}
        }
        if let (Some(w), Some(h)) = (w, h) {
            return positive(w, h);
        }
    }
    Err(invalid("TIFF: the first IFD has no ImageWidth/ImageLength"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    #[test]
    fn sniffs_png_jpeg_tiff() {
        let mut png = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
        png.extend(640u32.to_be_bytes());
        png.extend(480u32.to_be_bytes());
        png.extend([8, 2, 0, 0, 0]);
        assert_eq!(sniff_image_size(&mut Cursor::new(png)).unwrap(), Some((640, 480)));

        // SOI, APP0 of 16 bytes, a fill byte, SOF2 with height 5344 and width 4008.
        let mut jpg = vec![0xFF, 0xD8, 0xFF, 0xE0, 0, 16];
        jpg.extend([0u8; 14]);
        jpg.extend([0xFF, 0xFF, 0xC2, 0, 17, 8]);
        jpg.extend(5344u16.to_be_bytes());
        jpg.extend(4008u16.to_be_bytes());
        jpg.extend([3, 1, 0x22, 0, 2, 0x11, 1, 3, 0x11, 1]);
        assert_eq!(sniff_image_size(&mut Cursor::new(jpg)).unwrap(), Some((4008, 5344)));

        for le in [true, false] {
            let u16b = |v: u16| if le { v.to_le_bytes() } else { v.to_be_bytes() };
            let u32b = |v: u32| if le { v.to_le_bytes() } else { v.to_be_bytes() };
            let mut t = if le { b"II*\0".to_vec() } else { b"MM\0*".to_vec() };
            t.extend(u32b(8));
            t.extend(u16b(2));
            t.extend(u16b(256));
            t.extend(u16b(3));
            t.extend(u32b(1));
            t.extend(u16b(1234));
            t.extend([0, 0]);
            t.extend(u16b(257));
            t.extend(u16b(4));
            t.extend(u32b(1));
            t.extend(u32b(70000));
            assert_eq!(sniff_image_size(&mut Cursor::new(t)).unwrap(), Some((1234, 70000)));
        }
        assert_eq!(sniff_image_size(&mut Cursor::new(b"GIF89a....".to_vec())).unwrap(), None);
        let e = sniff_image_size(&mut Cursor::new(vec![0xFF, 0xD8, 0xFF, 0xC0, 0, 17])).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::UnexpectedEof);
        // Found by fuzzing (fuzz/regressions/photo/): a TIFF signature in a file of fewer than 8
        // bytes indexed past the header read.
        for short in [&b"MM\0*\x89P"[..], b"II*\0", b"II*\0\x08\0\0"] {
            let e = sniff_image_size(&mut Cursor::new(short.to_vec())).unwrap_err();
            assert_eq!(e.kind(), std::io::ErrorKind::UnexpectedEof, "{short:?}");
        }
    }
}
