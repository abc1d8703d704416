//! A digest of everything a tile folder was made from, so that a folder is never reused or
//! merged for other inputs.
//!
//! It covers the scan's and the camera files' bytes, the transform's bytes, each photo's and
//! mask's path, size and modification time (their bytes are not read again: 2,000 DSLR frames
//! would be tens of gigabytes), and the projection parameters.

use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};

/// Bumped when the tile folder's layout or arithmetic changes.
const VERSION: &str = "photofuse tiles 1";

/// Builds the digest piece by piece.
pub struct InputDigest(blake3::Hasher);

impl Default for InputDigest {
    fn default() -> Self {
        let mut h = blake3::Hasher::new();
        h.update(VERSION.as_bytes());
        InputDigest(h)
    }
}

impl InputDigest {
    fn tag(&mut self, tag: &str) {
        self.0.update(&(tag.len() as u64).to_le_bytes());
        self.0.update(tag.as_bytes());
    }

    /// A file's bytes, or for a folder (a COLMAP model) every file directly in it, by name.
    pub fn contents(&mut self, tag: &str, path: &Path) -> Result<()> {
        self.tag(tag);
        if path.is_dir() {
            let mut names: Vec<_> = std::fs::read_dir(path)
                .map_err(|e| Error::io(path, e))?
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.is_file())
                .collect();
            names.sort();
            for p in names {
                self.tag(&p.file_name().unwrap_or_default().to_string_lossy());
                self.file(&p)?;
            }
            return Ok(());
        }
        self.file(path)
    }

    fn file(&mut self, path: &Path) -> Result<()> {
        let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut buf = vec![0u8; 1 << 20];
        let mut total = 0u64;
        loop {
            let n = f.read(&mut buf).map_err(|e| Error::io(path, e))?;
            if n == 0 {
                break;
            }
            total += n as u64;
            self.0.update(&buf[..n]);
        }
        self.0.update(&total.to_le_bytes());
        Ok(())
    }

    /// A file's path, size and modification time.
    pub fn metadata(&mut self, tag: &str, path: &Path) -> Result<()> {
        self.tag(tag);
        let m = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
        let modified = m.modified().ok().and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok());
        self.tag(&path.to_string_lossy());
        self.0.update(&m.len().to_le_bytes());
        self.0.update(&modified.map_or(0, |d| d.as_nanos()).to_le_bytes());
        Ok(())
    }

    pub fn text(&mut self, tag: &str, text: &str) {
        self.tag(tag);
        self.tag(text);
    }

    pub fn finish(self) -> String {
        self.0.finalize().to_hex().to_string()
    }
}

/// The hex digest of a file's bytes (a tile output's checksum).
pub fn file_hash(path: &Path) -> Result<String> {
    let mut h = InputDigest::default();
    h.contents("file", path)?;
    Ok(h.finish())
}
