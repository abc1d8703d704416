//! The tile folder's binary files: tile inputs (`PFTILE01`) and depth buffers (`PFDEPTH1`).
//!
//! Tile input: the 8-byte magic `PFTILE01`, the point count (u64), then one 40-byte record per
//! point: its index in the scan (u32), position (3 × f64) and unit normal (3 × f32), all
//! little-endian, in Morton order.
//!
//! Depth buffer: the magic `PFDEPTH1`, width and height (u32), then per row the covered span
//! `[x0, x1)` (2 × u32) and its x1 − x0 depths (f32); pixels outside the span are empty
//! (infinite depth). Objects photographed on a background cover part of each row, so the file
//! is smaller than the raw buffer.

use std::io::{BufReader, Read, Write};
use std::path::Path;

use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::projection::visibility::DepthBuffer;

const TILE_MAGIC: &[u8; 8] = b"PFTILE01";
const DEPTH_MAGIC: &[u8; 8] = b"PFDEPTH1";
/// Bytes of one tile record.
pub const TILE_RECORD: usize = 40;

/// A tile's points.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TilePoints {
    /// Index of each point in the scan.
    pub indices: Vec<u32>,
    pub points: Vec<[f64; 3]>,
    pub normals: Vec<[f32; 3]>,
}

impl TilePoints {
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    pub fn push(&mut self, index: u32, point: [f64; 3], normal: [f32; 3]) {
        self.indices.push(index);
        self.points.push(point);
        self.normals.push(normal);
    }
}

/// Writes a tile input file (through a temporary file and a rename).
pub fn write_tile(path: &Path, tile: &TilePoints) -> Result<()> {
    let mut w = TileWriter::create(path, tile.len())?;
    for ((&i, &p), &n) in tile.indices.iter().zip(&tile.points).zip(&tile.normals) {
        w.push(i, p, n)?;
    }
    w.finish()
}

/// Writes a tile input file point by point, for tiles assembled while the scan streams: the
/// count is announced first, the file appears under its name only when that many were written.
pub struct TileWriter {
    path: std::path::PathBuf,
    tmp: std::path::PathBuf,
    w: Option<std::io::BufWriter<std::fs::File>>,
    announced: usize,
    written: usize,
}

impl TileWriter {
    pub fn create(path: &Path, count: usize) -> Result<TileWriter> {
        let mut name = path.file_name().unwrap_or_default().to_os_string();
        name.push(".partial");
        let tmp = path.with_file_name(name);
        let file = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut w = std::io::BufWriter::with_capacity(64 << 10, file);
        let head = (|| {
            w.write_all(TILE_MAGIC)?;
            w.write_all(&(count as u64).to_le_bytes())
        })();
        head.map_err(|e| Error::io(&tmp, e))?;
        Ok(TileWriter { path: path.to_path_buf(), tmp, w: Some(w), announced: count, written: 0 })
    }

    pub fn push(&mut self, index: u32, p: [f64; 3], n: [f32; 3]) -> Result<()> {
        let mut rec = [0u8; TILE_RECORD];
        rec[..4].copy_from_slice(&index.to_le_bytes());
        for k in 0..3 {
            rec[4 + 8 * k..12 + 8 * k].copy_from_slice(&p[k].to_le_bytes());
            rec[28 + 4 * k..32 + 4 * k].copy_from_slice(&n[k].to_le_bytes());
        }
        let w = self.w.as_mut().expect("open until finished");
        w.write_all(&rec).map_err(|e| Error::io(&self.tmp, e))?;
        self.written += 1;
        Ok(())
    }

    /// Flushes, syncs and renames; an error if the count written is not the count announced.
    pub fn finish(mut self) -> Result<()> {
        if self.written != self.announced {
            return Err(Error::invalid_param(
                "tile",
                format!("{}: {} points written, {} announced", self.path.display(), self.written, self.announced),
            ));
        }
        let w = self.w.take().expect("open until finished");
        let file = w.into_inner().map_err(|e| Error::io(&self.tmp, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(&self.tmp, e))?;
        std::fs::rename(&self.tmp, &self.path).map_err(|e| Error::io(&self.path, e))
    }
}

impl Drop for TileWriter {
    fn drop(&mut self) {
        // Not finished: no half tile is left behind.
        if self.w.take().is_some() {
            std::fs::remove_file(&self.tmp).ok();
        }
    }
}

/// Reads a tile input file; a wrong magic, a count the file does not hold or a non-finite
/// coordinate is an error naming the file (and the byte offset or record).
pub fn read_tile(path: &Path) -> Result<TilePoints> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if bytes.len() < 16 || &bytes[..8] != TILE_MAGIC {
        return Err(Error::parse(path, "not a photofuse tile file (no PFTILE01 header)"));
    }
    let count = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes"));
    let body = &bytes[16..];
    if count.checked_mul(TILE_RECORD as u64) != Some(body.len() as u64) {
        return Err(Error::parse(
            path,
            format!(
                "truncated: the header announces {count} points ({} bytes of records), the file has {} bytes after byte 16",
                count.saturating_mul(TILE_RECORD as u64),
                body.len()
            ),
        ));
    }
    let mut tile = TilePoints::default();
    let f64_at = |r: &[u8], o: usize| f64::from_le_bytes(r[o..o + 8].try_into().expect("8 bytes"));
    let f32_at = |r: &[u8], o: usize| f32::from_le_bytes(r[o..o + 4].try_into().expect("4 bytes"));
    for (k, r) in body.chunks_exact(TILE_RECORD).enumerate() {
        let index = u32::from_le_bytes(r[..4].try_into().expect("4 bytes"));
        let p = [f64_at(r, 4), f64_at(r, 12), f64_at(r, 20)];
        if !p.iter().all(|c| c.is_finite()) {
            return Err(Error::parse(path, format!("record {k} (scan vertex {index}) has a non-finite coordinate")));
        }
        tile.push(index, p, [f32_at(r, 28), f32_at(r, 32), f32_at(r, 36)]);
    }
    Ok(tile)
}

/// Writes a depth buffer (through a temporary file and a rename).
pub fn write_depth(path: &Path, depth: &DepthBuffer) -> Result<()> {
    write_atomic(path, |w| {
        w.write_all(DEPTH_MAGIC)?;
        w.write_all(&depth.width.to_le_bytes())?;
        w.write_all(&depth.height.to_le_bytes())?;
        for row in depth.depth.chunks_exact(depth.width.max(1) as usize) {
            let x0 = row.iter().position(|d| d.is_finite()).unwrap_or(0);
            let x1 = row.iter().rposition(|d| d.is_finite()).map_or(0, |x| x + 1);
            w.write_all(&(x0 as u32).to_le_bytes())?;
            w.write_all(&(x1 as u32).to_le_bytes())?;
            for d in &row[x0..x1.max(x0)] {
                w.write_all(&d.to_le_bytes())?;
            }
        }
        Ok(())
    })
}

/// Reads a depth buffer of the given size; any other size, a bad span or a short file is an
/// error naming the file.
pub fn read_depth(path: &Path, width: u32, height: u32) -> Result<DepthBuffer> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut r = BufReader::with_capacity(1 << 20, file);
    let short = |e: std::io::Error| {
        if e.kind() == std::io::ErrorKind::UnexpectedEof {
            Error::parse(path, "truncated depth buffer")
        } else {
            Error::io(path, e)
        }
    };
    let mut head = [0u8; 16];
    r.read_exact(&mut head).map_err(short)?;
    if &head[..8] != DEPTH_MAGIC {
        return Err(Error::parse(path, "not a photofuse depth buffer (no PFDEPTH1 header)"));
    }
    let w = u32::from_le_bytes(head[8..12].try_into().expect("4 bytes"));
    let h = u32::from_le_bytes(head[12..16].try_into().expect("4 bytes"));
    if (w, h) != (width, height) {
        return Err(Error::parse(path, format!("depth buffer of {w} × {h}, the camera is {width} × {height}")));
    }
    let mut depth = DepthBuffer::new(w, h);
    let mut span = [0u8; 8];
    let mut buf = Vec::new();
    for row in 0..h as usize {
        r.read_exact(&mut span).map_err(short)?;
        let x0 = u32::from_le_bytes(span[..4].try_into().expect("4 bytes")) as usize;
        let x1 = u32::from_le_bytes(span[4..].try_into().expect("4 bytes")) as usize;
        if x1 > w as usize || x0 > x1.max(x0) || (x1 > 0 && x0 >= x1) {
            return Err(Error::parse(path, format!("row {row}: span {x0}..{x1} outside the width {w}")));
        }
        if x1 == 0 {
            continue;
        }
        buf.resize((x1 - x0) * 4, 0);
        r.read_exact(&mut buf).map_err(short)?;
        let line = &mut depth.depth[row * w as usize..(row + 1) * w as usize];
        for (d, b) in line[x0..x1].iter_mut().zip(buf.chunks_exact(4)) {
            *d = f32::from_le_bytes(b.try_into().expect("4 bytes"));
        }
    }
    Ok(depth)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_and_depth_buffers_round_trip_and_damage_is_named() {
        let dir = std::env::temp_dir().join(format!("pf_tilefiles_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut tile = TilePoints::default();
        for i in 0..100u32 {
            tile.push(i * 7, [i as f64 * 0.1, -1e6 + i as f64, 3.0], [0.0, 0.6, 0.8]);
        }
        let path = dir.join("t.pts");
        write_tile(&path, &tile).unwrap();
        assert_eq!(read_tile(&path).unwrap(), tile);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
        let e = read_tile(&path).unwrap_err().to_string();
        assert!(e.contains("truncated") && e.contains("t.pts"), "{e}");

        let mut depth = DepthBuffer::new(9, 4);
        depth.depth[2] = 1.5;
        depth.depth[5] = 2.5;
        depth.depth[9 * 3 + 8] = 0.25;
        let path = dir.join("d.depth");
        write_depth(&path, &depth).unwrap();
        assert_eq!(read_depth(&path, 9, 4).unwrap(), depth);
        assert!(read_depth(&path, 8, 4).unwrap_err().to_string().contains("9 × 4"));
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 2]).unwrap();
        assert!(read_depth(&path, 9, 4).unwrap_err().to_string().contains("truncated"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
