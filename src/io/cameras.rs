//! Camera files of every supported format behind one pair of functions, plus the helpers the
//! camera formats share: image-size sniffing (PNG, JPEG, TIFF headers), number formatting that
//! round-trips f64 exactly, a line-aware tokenizer and path relativisation.
//!
//! [`read_camera_set`] chooses the format from the path:
//! - a folder holding `cameras.bin` or `cameras.txt`: a COLMAP model ([`crate::io::colmap`]);
//! - a file ending in `.out`: a Bundler v0.3 file ([`crate::io::bundler`]); the image list is
//!   the first of these that exists, in the same folder: `<prefix>.list.txt` when the file is
//!   named `<prefix>.bundle.out` (what `colmap model_converter --output_type Bundler` writes),
//!   `<stem>.list.txt` (for `bundle.rd.out`: `bundle.rd.list.txt`), then `list.txt`; image
//!   sizes are read from the images' headers;
//! - a file ending in `.mlp` or `.mlb`: a MeshLab project ([`crate::io::mlp`]); its rasters become
//!   the cameras, its meshes are ignored.
//!
//! [`write_camera_set`] uses the same rules: `.out` writes Bundler, with the list at
//! [`bundler_list_path`]; `.mlp` writes a MeshLab project with one raster per camera and no
//! meshes; any other path is a COLMAP model folder (created if missing), written as binary
//! when the folder's name ends with `_bin` and as text otherwise ([`crate::io::colmap::write_colmap`]
//! takes the format explicitly).

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Component, Path, PathBuf};

use crate::camera::CameraSet;
use crate::error::{Error, Result};
use crate::io::bundler::{read_bundler, write_bundler};
use crate::io::colmap::{ColmapFormat, read_colmap, write_colmap};
use crate::io::mlp::{MlpProject, read_mlp, write_mlp};

/// Reads cameras (and SfM points, where the format has them) from `path`, choosing the format
/// as the module docs say. Returns the set and warnings (skipped cameras, ignored attributes).
pub fn read_camera_set(path: &Path) -> Result<(CameraSet, Vec<String>)> {
    if path.is_dir() {
        if !path.join("cameras.bin").is_file() && !path.join("cameras.txt").is_file() {
            return Err(Error::Unsupported {
                path: path.to_path_buf(),
                message: "folder holds neither cameras.bin nor cameras.txt (not a COLMAP model)".into(),
            });
        }
        return read_colmap(path);
    }
    match extension(path).as_deref() {
        Some("out") => {
            let list = find_bundler_list(path)?;
            read_bundler(path, &list, None)
        }
        Some("mlp") | Some("mlb") => {
            let (project, warnings) = read_mlp(path)?;
            Ok((CameraSet { cameras: project.rasters.into_iter().map(|r| r.camera).collect(), points: None }, warnings))
        }
        _ if !path.exists() => Err(Error::io(path, std::io::Error::from(std::io::ErrorKind::NotFound))),
        _ => Err(Error::Unsupported {
            path: path.to_path_buf(),
            message: "not a camera file: expected a COLMAP model folder, a Bundler .out or a MeshLab .mlp".into(),
        }),
    }
}

/// Writes `set` to `path` in the format the path names (see the module docs).
pub fn write_camera_set(path: &Path, set: &CameraSet) -> Result<()> {
    match extension(path).as_deref() {
        Some("out") => write_bundler(path, &bundler_list_path(path), set),
        Some("mlp") => write_mlp(path, &MlpProject::from_cameras(set)),
        Some("mlb") => Err(Error::Unsupported {
            path: path.to_path_buf(),
            message: "photofuse writes MeshLab projects as text (.mlp), not binary (.mlb)".into(),
        }),
        Some(ext) if !path.is_dir() => Err(Error::Unsupported {
            path: path.to_path_buf(),
            message: format!(
                "unknown camera file extension `.{ext}`: use .out (Bundler), .mlp (MeshLab) or a folder (COLMAP)"
            ),
        }),
        _ => {
            let binary = path.file_name().is_some_and(|n| n.to_string_lossy().ends_with("_bin"));
            write_colmap(path, set, if binary { ColmapFormat::Binary } else { ColmapFormat::Text })
        }
    }
}

/// The image list [`write_camera_set`] writes beside a Bundler file: `list.txt` for
/// `bundle.out`, `<prefix>.list.txt` for `<prefix>.bundle.out`, `<stem>.list.txt` otherwise.
pub fn bundler_list_path(out_path: &Path) -> PathBuf {
    let name = out_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let list = if name == "bundle.out" {
        "list.txt".to_string()
    } else if let Some(prefix) = name.strip_suffix(".bundle.out") {
        format!("{prefix}.list.txt")
    } else {
        let stem = name.strip_suffix(".out").unwrap_or(&name);
        format!("{stem}.list.txt")
    };
    out_path.with_file_name(list)
}

/// The image list for a Bundler file: the first existing of `<prefix>.list.txt` (for
/// `<prefix>.bundle.out`), `<stem>.list.txt`, `list.txt`, all in the file's folder.
pub fn find_bundler_list(out_path: &Path) -> Result<PathBuf> {
    let name = out_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut candidates = Vec::new();
    if let Some(prefix) = name.strip_suffix(".bundle.out") {
        candidates.push(format!("{prefix}.list.txt"));
    }
    candidates.push(format!("{}.list.txt", name.strip_suffix(".out").unwrap_or(&name)));
    candidates.push("list.txt".to_string());
    for c in &candidates {
        let p = out_path.with_file_name(c);
        if p.is_file() {
            return Ok(p);
        }
    }
    Err(Error::parse(out_path, format!("no image list found beside it (looked for {})", candidates.join(", "))))
}

fn extension(path: &Path) -> Option<String> {
    path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase())
}

// ---------------------------------------------------------------------------------------------
// Image size sniffing
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// Shared text helpers
// ---------------------------------------------------------------------------------------------

/// Formats an f64 so that parsing it gives the same value back (Rust's shortest round-trip
/// representation), in plain notation for magnitudes in [1e-4, 1e15) and in exponent notation
/// otherwise, so that no number runs to hundreds of digits. C's `strtod`, C++ streams and Qt's
/// `toDouble` all read both forms.
pub(crate) fn fmt_f64(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 {
        "0".to_string()
    } else if (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Parses a finite number, or explains what was expected.
pub(crate) fn parse_f64(tok: &str) -> Option<f64> {
    tok.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// Whitespace-separated tokens with the 1-based line each came from, for the text formats.
pub(crate) struct Tokens<'a> {
    path: &'a Path,
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    current: std::str::SplitWhitespace<'a>,
    line: usize,
}

impl<'a> Tokens<'a> {
    /// Tokens of `text`, starting after the first `skip_lines` lines.
    pub(crate) fn new(text: &'a str, path: &'a Path, skip_lines: usize) -> Self {
        let mut lines = text.lines().enumerate();
        for _ in 0..skip_lines {
            lines.next();
        }
        Tokens { path, lines, current: "".split_whitespace(), line: skip_lines }
    }

    /// The line of the last token returned (or the last line read).
    pub(crate) fn line(&self) -> usize {
        self.line
    }

    pub(crate) fn next_token(&mut self) -> Option<&'a str> {
        loop {
            if let Some(t) = self.current.next() {
                return Some(t);
            }
            let (i, l) = self.lines.next()?;
            self.line = i + 1;
            self.current = l.split_whitespace();
        }
    }

    fn expect(&mut self, what: &dyn std::fmt::Display) -> Result<&'a str> {
        let line = self.line;
        self.next_token().ok_or_else(|| {
            Error::parse(self.path, format!("truncated: the file ends after line {line}, while reading {what}"))
        })
    }

    /// The next token as a finite f64.
    pub(crate) fn f64(&mut self, what: &dyn std::fmt::Display) -> Result<f64> {
        let t = self.expect(what)?;
        parse_f64(t).ok_or_else(|| {
            Error::parse(self.path, format!("line {}: expected a number for {what}, found `{t}`", self.line))
        })
    }

    /// The next token as an unsigned integer.
    pub(crate) fn u64(&mut self, what: &dyn std::fmt::Display) -> Result<u64> {
        let t = self.expect(what)?;
        t.parse::<u64>().map_err(|_| {
            Error::parse(
                self.path,
                format!("line {}: expected a non-negative integer for {what}, found `{t}`", self.line),
            )
        })
    }

    /// The next token as a signed integer.
    pub(crate) fn i64(&mut self, what: &dyn std::fmt::Display) -> Result<i64> {
        let t = self.expect(what)?;
        t.parse::<i64>().map_err(|_| {
            Error::parse(self.path, format!("line {}: expected an integer for {what}, found `{t}`", self.line))
        })
    }
}

/// The name a file in `dir` should use for `name`: relative names are kept as they are (they
/// are taken to be relative to `dir` already); absolute paths are made relative to `dir`
/// lexically (with `..` where needed), with `/` separators.
pub(crate) fn name_relative_to(name: &str, dir: &Path) -> String {
    let p = Path::new(name);
    if !p.is_absolute() {
        return name.to_string();
    }
    let base = std::path::absolute(if dir.as_os_str().is_empty() { Path::new(".") } else { dir })
        .unwrap_or_else(|_| dir.to_path_buf());
    let norm = |p: &Path| -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for c in p.components() {
            match c {
                Component::ParentDir => {
                    out.pop();
                }
                Component::CurDir => {}
                other => out.push(other.as_os_str().to_string_lossy().into_owned()),
            }
        }
        out
    };
    let (t, b) = (norm(p), norm(&base));
    if t.first() != b.first() {
        return name.to_string(); // another root or drive: keep it absolute
    }
    let common = t.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut parts: Vec<String> = vec!["..".to_string(); b.len() - common];
    parts.extend(t[common..].iter().cloned());
    parts.join("/")
}

/// Resolves an image name read from a file in `dir` to a path.
pub fn resolve_image_path(dir: &Path, name: &str) -> PathBuf {
    let p = Path::new(name);
    if p.is_absolute() { p.to_path_buf() } else { dir.join(p) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    #[test]
    fn fmt_round_trips() {
        for x in [0.0, 1.0, -0.1, 1e-300, 123456789.12345679, -4.9e-324, 1e300, 3.0e15, 0.000123, f64::MAX] {
            let s = fmt_f64(x);
            assert_eq!(s.parse::<f64>().unwrap(), x, "{s}");
            assert!(s.len() < 26, "{s}");
        }
    }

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
    }

    #[test]
    fn relative_names() {
        assert_eq!(name_relative_to("img/a.jpg", Path::new("/x/y")), "img/a.jpg");
        assert_eq!(name_relative_to("/x/y/img/a.jpg", Path::new("/x/y")), "img/a.jpg");
        assert_eq!(name_relative_to("/x/img/a.jpg", Path::new("/x/y")), "../img/a.jpg");
    }

    #[test]
    fn list_paths() {
        assert_eq!(bundler_list_path(Path::new("/d/bundle.out")), Path::new("/d/list.txt"));
        assert_eq!(bundler_list_path(Path::new("/d/m.bundle.out")), Path::new("/d/m.list.txt"));
        assert_eq!(bundler_list_path(Path::new("/d/bundle.rd.out")), Path::new("/d/bundle.rd.list.txt"));
    }
}
