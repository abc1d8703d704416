//! The scan's vertex positions on disk, and its triangles streamed in face order with their
//! corners' positions, so that the planner's memory does not grow with the scan.
//!
//! Positions file (`positions.tmp`, the planner's own): 3 × f64 little-endian per vertex, in
//! vertex order, no header. When the positions fit the planner's room they are held, and each
//! chunk of faces looks its corners up. Otherwise the faces are dereferenced out of core, once,
//! by distribution (the external-memory way to join faces with their vertices): every corner is
//! written to a bucket by its vertex's range, each range's positions are loaded and its corners'
//! positions written to buckets by triangle range, and each triangle range is assembled in
//! order into the triangle file (`triangles.tmp`: 9 coordinates per triangle, in the order the
//! PLY's faces are triangulated), which later passes read beside the PLY's faces. Its
//! coordinates are f32 when every vertex's are exactly (a PLY of floats, the usual case: half
//! the disk, the same values), f64 otherwise.

use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::types::Progress;
use crate::cloud::Bounds;
use crate::error::{Error, Result};
use crate::io::ply::PlyStream;

/// Bytes of one position record.
const POSITION_BYTES: usize = 24;
/// A corner waiting for its position: slot (triangle × 3 + corner, u64) and vertex (u32).
const CORNER_BYTES: usize = 12;
/// A corner with its position: slot (u64), then the position.
const SLOT_BYTES: usize = 8;
/// Buckets open at once, at most.
const MAX_BUCKETS: usize = 256;
/// Each bucket's write buffer.
const BUCKET_BUFFER: usize = 64 << 10;
/// Records per streamed chunk.
const CHUNK: usize = 1 << 18;

/// Bytes a distribution pass holds besides its range: the buckets' write buffers.
pub const BUCKET_BUFFER_BYTES: u64 = (MAX_BUCKETS * BUCKET_BUFFER) as u64;

/// Receives consecutive chunks of positions: (index of the first, the positions).
pub type OnPositions<'a> = &'a mut dyn FnMut(usize, &[[f64; 3]]) -> Result<()>;
/// Receives consecutive chunks of triangles: their vertex indices and their corners' positions.
pub type OnTriangles<'a> = &'a mut dyn FnMut(&[[u32; 3]], &[[[f64; 3]; 3]]) -> Result<()>;

/// The scan's vertex positions in a file.
#[derive(Debug)]
pub struct PositionFile {
    path: PathBuf,
    count: usize,
}

/// What streaming the vertices found.
#[derive(Debug)]
pub struct ScanVertices {
    pub positions: PositionFile,
    pub bounds: Bounds,
    /// Some coordinate's magnitude is above 1e5 (the tiles' PLYs then write doubles).
    pub double: bool,
    /// Every coordinate is exactly an f32.
    pub exact_f32: bool,
}

/// How the triangle file stores a coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Precision {
    F32,
    F64,
}

impl Precision {
    /// Bytes of one position.
    fn position_bytes(self) -> usize {
        match self {
            Precision::F32 => 12,
            Precision::F64 => 24,
        }
    }

    fn put(self, p: [f64; 3], out: &mut [u8]) {
        for (k, c) in p.iter().enumerate() {
            match self {
                Precision::F32 => out[4 * k..4 * k + 4].copy_from_slice(&(*c as f32).to_le_bytes()),
                Precision::F64 => out[8 * k..8 * k + 8].copy_from_slice(&c.to_le_bytes()),
            }
        }
    }

    fn get(self, rec: &[u8]) -> [f64; 3] {
        match self {
            Precision::F32 => {
                std::array::from_fn(|k| f32::from_le_bytes(rec[4 * k..4 * k + 4].try_into().expect("4 bytes")) as f64)
            }
            Precision::F64 => position_at(rec),
        }
    }
}

/// Streams the scan's vertices into `path` (each checked finite; `scan` names the file in errors)
/// and, with `normals`, the file's vertex normals (3 × f32 a vertex, little-endian, in vertex
/// order) into that path in the same pass.
pub fn write_positions(
    stream: &PlyStream,
    scan: &Path,
    path: &Path,
    normals: Option<&Path>,
    progress: Progress,
) -> Result<ScanVertices> {
    let n = stream.header().vertices;
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    let mut normals_out = match normals {
        Some(p) => Some((BufWriter::with_capacity(1 << 20, std::fs::File::create(p).map_err(|e| Error::io(p, e))?), p)),
        None => None,
    };
    let mut normal_buf = Vec::new();
    let mut bounds: Option<Bounds> = None;
    let mut double = false;
    let mut exact_f32 = true;
    let mut buf = Vec::with_capacity(CHUNK * POSITION_BYTES);
    stream.read(
        CHUNK,
        Some(&mut |first, chunk| {
            buf.clear();
            for (k, p) in chunk.cloud.points.iter().enumerate() {
                if !p.iter().all(|c| c.is_finite()) {
                    return Err(Error::NonFinitePoint {
                        what: scan.display().to_string(),
                        index: first + k,
                        x: p[0],
                        y: p[1],
                        z: p[2],
                    });
                }
                let b = bounds.get_or_insert(Bounds { min: *p, max: *p });
                for a in 0..3 {
                    b.min[a] = b.min[a].min(p[a]);
                    b.max[a] = b.max[a].max(p[a]);
                }
                double |= p.iter().any(|c| c.abs() > 1e5);
                exact_f32 &= p.iter().all(|&c| (c as f32) as f64 == c);
                p.iter().for_each(|c| buf.extend_from_slice(&c.to_le_bytes()));
            }
            w.write_all(&buf).map_err(|e| Error::io(path, e))?;
            if let Some((nw, np)) = normals_out.as_mut() {
                let normals =
                    chunk.cloud.normals.as_ref().ok_or_else(|| Error::parse(scan, "the vertices have no normals"))?;
                normal_buf.clear();
                normals.iter().flatten().for_each(|c| normal_buf.extend_from_slice(&c.to_le_bytes()));
                nw.write_all(&normal_buf).map_err(|e| Error::io(*np, e))?;
            }
            progress("reading vertices", first + chunk.cloud.points.len(), n);
            Ok(())
        }),
        None,
    )?;
    w.flush().map_err(|e| Error::io(path, e))?;
    if let Some((mut nw, np)) = normals_out {
        nw.flush().map_err(|e| Error::io(np, e))?;
    }
    let bounds = bounds.ok_or_else(|| Error::TooFewPoints { what: "projection".into(), found: 0, required: 1 })?;
    Ok(ScanVertices { positions: PositionFile { path: path.to_path_buf(), count: n }, bounds, double, exact_f32 })
}

fn position_at(rec: &[u8]) -> [f64; 3] {
    std::array::from_fn(|k| f64::from_le_bytes(rec[8 * k..8 * k + 8].try_into().expect("8 bytes")))
}

impl PositionFile {
    pub fn len(&self) -> usize {
        self.count
    }

    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Calls `on(first, positions)` for consecutive chunks of the vertices, in order.
    pub fn read_chunks(&self, on: OnPositions) -> Result<()> {
        let file = std::fs::File::open(&self.path).map_err(|e| Error::io(&self.path, e))?;
        let mut r = BufReader::with_capacity(1 << 20, file);
        let mut raw = vec![0u8; CHUNK * POSITION_BYTES];
        let mut first = 0;
        while first < self.count {
            let k = CHUNK.min(self.count - first);
            r.read_exact(&mut raw[..k * POSITION_BYTES]).map_err(|e| Error::io(&self.path, e))?;
            let chunk: Vec<[f64; 3]> =
                raw[..k * POSITION_BYTES].chunks_exact(POSITION_BYTES).map(position_at).collect();
            on(first, &chunk)?;
            first += k;
        }
        Ok(())
    }

    /// The positions of vertices `start..end`.
    pub fn read_range(&self, start: usize, end: usize) -> Result<Vec<[f64; 3]>> {
        let end = end.min(self.count);
        let mut file = std::fs::File::open(&self.path).map_err(|e| Error::io(&self.path, e))?;
        file.seek(SeekFrom::Start((start * POSITION_BYTES) as u64)).map_err(|e| Error::io(&self.path, e))?;
        let mut r = BufReader::with_capacity(1 << 20, file);
        let mut out = Vec::with_capacity(end.saturating_sub(start));
        let mut rec = [0u8; POSITION_BYTES];
        for _ in start..end {
            r.read_exact(&mut rec).map_err(|e| Error::io(&self.path, e))?;
            out.push(position_at(&rec));
        }
        Ok(out)
    }

    /// The positions of `ids` (ascending, each below the count), in one pass.
    pub fn gather(&self, ids: &[u32]) -> Result<Vec<[f64; 3]>> {
        let mut out = Vec::with_capacity(ids.len());
        let mut next = 0;
        self.read_chunks(&mut |first, chunk| {
            while next < ids.len() && (ids[next] as usize) < first + chunk.len() {
                out.push(chunk[ids[next] as usize - first]);
                next += 1;
            }
            Ok(())
        })?;
        Ok(out)
    }

    pub fn remove(self) {
        std::fs::remove_file(&self.path).ok();
    }
}

/// Where the triangles' corner positions come from.
enum Corners {
    /// Every vertex's position, held.
    Held(Vec<[f64; 3]>),
    /// The triangle file.
    File(PathBuf, Precision),
}

/// The scan's triangles in face order, each with its vertex indices and corner positions.
pub struct Triangles<'a> {
    stream: &'a PlyStream,
    corners: Corners,
}

impl<'a> Triangles<'a> {
    /// Holds the positions when they fit in `room` bytes; otherwise dereferences the faces out
    /// of core into `dir/triangles.tmp`, with ranges of at most `room` bytes.
    pub fn prepare(
        stream: &'a PlyStream,
        vertices: &ScanVertices,
        dir: &Path,
        room: u64,
        progress: Progress,
    ) -> Result<Triangles<'a>> {
        let positions = &vertices.positions;
        let n = positions.len();
        if (n as u64) * POSITION_BYTES as u64 <= room {
            let held = positions.read_range(0, n)?;
            return Ok(Triangles { stream, corners: Corners::Held(held) });
        }
        let path = dir.join("triangles.tmp");
        let precision = if vertices.exact_f32 { Precision::F32 } else { Precision::F64 };
        dereference(stream, positions, precision, dir, &path, room, progress)?;
        Ok(Triangles { stream, corners: Corners::File(path, precision) })
    }

    /// Bytes held for the positions (none when they are read from the triangle file).
    pub fn held_bytes(&self) -> u64 {
        match &self.corners {
            Corners::Held(p) => (p.len() * POSITION_BYTES) as u64,
            Corners::File(..) => 0,
        }
    }

    /// Bytes of the triangle file (none when the positions are held).
    pub fn file_bytes(&self) -> u64 {
        match &self.corners {
            Corners::Held(_) => 0,
            Corners::File(path, _) => std::fs::metadata(path).map_or(0, |m| m.len()),
        }
    }

    /// Calls `on(faces, corners)` for consecutive chunks of the triangles, in face order:
    /// `corners[k]` are the positions of `faces[k]`'s vertices.
    pub fn read(&self, on: OnTriangles) -> Result<()> {
        let mut corners: Vec<[[f64; 3]; 3]> = Vec::new();
        match &self.corners {
            Corners::Held(points) => self.stream.read(
                CHUNK,
                None,
                Some(&mut |faces| {
                    corners.clear();
                    corners.extend(faces.iter().map(|f| f.map(|i| points[i as usize])));
                    on(faces, &corners)
                }),
            ),
            Corners::File(path, precision) => {
                let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
                let mut r = BufReader::with_capacity(1 << 20, file);
                let mut raw = Vec::new();
                let size = precision.position_bytes();
                self.stream.read(
                    CHUNK,
                    None,
                    Some(&mut |faces| {
                        raw.resize(faces.len() * 3 * size, 0);
                        r.read_exact(&mut raw).map_err(|e| Error::io(path, e))?;
                        corners.clear();
                        corners.extend(
                            raw.chunks_exact(3 * size)
                                .map(|t| std::array::from_fn(|c| precision.get(&t[c * size..(c + 1) * size]))),
                        );
                        on(faces, &corners)
                    }),
                )
            }
        }
    }

    /// Removes the triangle file, if any.
    pub fn remove(self) {
        if let Corners::File(path, _) = &self.corners {
            std::fs::remove_file(path).ok();
        }
    }
}

/// Buffered writers of numbered bucket files `dir/{stem}_{k}.tmp`.
struct Buckets {
    paths: Vec<PathBuf>,
    writers: Vec<BufWriter<std::fs::File>>,
}

impl Buckets {
    fn create(dir: &Path, stem: &str, count: usize) -> Result<Buckets> {
        let paths: Vec<PathBuf> = (0..count).map(|k| dir.join(format!("{stem}_{k:03}.tmp"))).collect();
        let writers = paths
            .iter()
            .map(|p| {
                std::fs::File::create(p)
                    .map(|f| BufWriter::with_capacity(BUCKET_BUFFER, f))
                    .map_err(|e| Error::io(p, e))
            })
            .collect::<Result<_>>()?;
        Ok(Buckets { paths, writers })
    }

    fn write(&mut self, k: usize, bytes: &[u8]) -> Result<()> {
        self.writers[k].write_all(bytes).map_err(|e| Error::io(&self.paths[k], e))
    }

    /// Flushes and closes every bucket; their paths.
    fn finish(self) -> Result<Vec<PathBuf>> {
        for (mut w, p) in self.writers.into_iter().zip(&self.paths) {
            w.flush().map_err(|e| Error::io(p, e))?;
        }
        Ok(self.paths)
    }
}

/// Reads `path`'s fixed records in chunks, then removes it.
fn drain_records(path: &Path, size: usize, on: &mut dyn FnMut(&[u8]) -> Result<()>) -> Result<()> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut r = BufReader::with_capacity(1 << 20, file);
    let mut raw = vec![0u8; CHUNK * size];
    loop {
        let mut got = 0;
        while got < raw.len() {
            let k = r.read(&mut raw[got..]).map_err(|e| Error::io(path, e))?;
            if k == 0 {
                break;
            }
            got += k;
        }
        if got % size != 0 {
            return Err(Error::parse(path, "a bucket ends inside a record"));
        }
        for rec in raw[..got].chunks_exact(size) {
            on(rec)?;
        }
        if got < raw.len() {
            break;
        }
    }
    std::fs::remove_file(path).map_err(|e| Error::io(path, e))
}

/// Writes every triangle's corner positions to `out` in face order.
fn dereference(
    stream: &PlyStream,
    positions: &PositionFile,
    precision: Precision,
    dir: &Path,
    out: &Path,
    room: u64,
    progress: Progress,
) -> Result<()> {
    let n = positions.len();
    // Vertices per range: as many as the room holds, few enough ranges to keep the buckets open.
    let range = ((room / POSITION_BYTES as u64) as usize).max(n.div_ceil(MAX_BUCKETS)).max(1);
    let ranges = n.div_ceil(range).max(1);
    let mut by_vertex = Buckets::create(dir, "corners", ranges)?;
    let records = stream.header().face_records;
    let mut count = 0usize;
    stream.read(
        CHUNK,
        None,
        Some(&mut |faces| {
            for f in faces {
                for (c, &v) in f.iter().enumerate() {
                    let slot = (count * 3 + c) as u64;
                    let mut rec = [0u8; CORNER_BYTES];
                    rec[..8].copy_from_slice(&slot.to_le_bytes());
                    rec[8..].copy_from_slice(&v.to_le_bytes());
                    by_vertex.write(v as usize / range, &rec)?;
                }
                count += 1;
            }
            progress("triangles: corners by vertex", count.min(records), records);
            Ok(())
        }),
    )?;
    let corner_files = by_vertex.finish()?;
    // Triangles per assembled range.
    let size = precision.position_bytes();
    let span = ((room / (3 * size) as u64) as usize).max(count.div_ceil(MAX_BUCKETS)).max(1);
    let spans = count.div_ceil(span).max(1);
    let mut by_triangle = Buckets::create(dir, "placed", spans)?;
    for (b, file) in corner_files.iter().enumerate() {
        let start = b * range;
        let held = positions.read_range(start, start + range)?;
        drain_records(file, CORNER_BYTES, &mut |rec| {
            let slot = u64::from_le_bytes(rec[..8].try_into().expect("8 bytes"));
            let v = u32::from_le_bytes(rec[8..].try_into().expect("4 bytes")) as usize;
            let p = held[v - start];
            let mut placed = [0u8; SLOT_BYTES + 24];
            placed[..SLOT_BYTES].copy_from_slice(&slot.to_le_bytes());
            precision.put(p, &mut placed[SLOT_BYTES..]);
            by_triangle.write(slot as usize / (3 * span), &placed[..SLOT_BYTES + size])
        })?;
        progress("triangles: corner positions", b + 1, ranges);
    }
    let placed_files = by_triangle.finish()?;
    crate::io::atomic::write_atomic(out, |w| {
        let mut failure = None;
        for (s, file) in placed_files.iter().enumerate() {
            let first = s * span;
            let m = span.min(count - first.min(count));
            let mut tri = vec![0u8; m * 3 * size];
            let mut filled = 0usize;
            let drained = drain_records(file, SLOT_BYTES + size, &mut |rec| {
                let slot = u64::from_le_bytes(rec[..8].try_into().expect("8 bytes")) as usize - 3 * first;
                tri[slot * size..(slot + 1) * size].copy_from_slice(&rec[SLOT_BYTES..]);
                filled += 1;
                Ok(())
            });
            if let Err(e) = drained {
                failure = Some(e);
                break;
            }
            if filled != 3 * m {
                failure = Some(Error::parse(file, format!("{filled} corners for {m} triangles")));
                break;
            }
            w.write_all(&tri)?;
            progress("triangles: assembled", s + 1, spans);
        }
        match failure {
            Some(e) => Err(std::io::Error::other(e.to_string())),
            None => Ok(()),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ply::{PlyData, write_ply};

    /// A grid mesh whose vertices are listed in a scrambled order (no coherence between a face's
    /// indices), written as a PLY.
    /// `offset` is added to x (beyond 1e5 the PLY holds doubles).
    fn scrambled_grid(dir: &Path, w: usize, h: usize, offset: f64) -> (PathBuf, Vec<[u32; 3]>) {
        let n = w * h;
        // A fixed permutation: multiplication by a unit modulo n.
        let step = (0..).map(|k| 7919 + k).find(|s| gcd(*s, n) == 1).unwrap();
        let new_of = |i: usize| (i * step) % n;
        let mut points = vec![[0.0; 3]; n];
        for i in 0..n {
            points[new_of(i)] = [offset + (i % w) as f64 * 0.25, (i / w) as f64 * 0.5, ((i * 31) % 17) as f64 * 0.01];
        }
        let mut faces = Vec::new();
        for y in 0..h - 1 {
            for x in 0..w - 1 {
                let v = |dx: usize, dy: usize| new_of((y + dy) * w + x + dx) as u32;
                faces.push([v(0, 0), v(1, 0), v(1, 1)]);
                faces.push([v(0, 0), v(1, 1), v(0, 1)]);
            }
        }
        let path = dir.join("grid.ply");
        let ply = PlyData {
            cloud: crate::cloud::PointCloud::from_points(points),
            faces: faces.clone(),
            ..Default::default()
        };
        write_ply(&path, &ply).unwrap();
        (path, faces)
    }

    fn gcd(a: usize, b: usize) -> usize {
        if b == 0 { a } else { gcd(b, a % b) }
    }

    #[test]
    fn triangles_out_of_core_equal_them_held() {
        // Floats (the triangle file in f32), and doubles that no f32 holds (in f64).
        for (offset, bytes) in [(0.0, 36), (1e6 + 0.1, 72)] {
            let dir = tempfile::tempdir().unwrap();
            let (path, faces) = scrambled_grid(dir.path(), 61, 47, offset);
            // As stored.
            let points = crate::io::ply::read_ply(&path).unwrap().cloud.points;
            let stream = PlyStream::open(&path).unwrap();
            let vertices =
                write_positions(&stream, &path, &dir.path().join("positions.tmp"), None, &|_, _, _| {}).unwrap();
            assert_eq!(vertices.exact_f32, offset == 0.0);
            assert_eq!(vertices.positions.len(), points.len());
            assert!(vertices.positions.read_range(0, points.len()).unwrap() == points);
            assert_eq!(vertices.positions.gather(&[0, 5, 2000, 2866]).unwrap(), [0, 5, 2000, 2866].map(|i| points[i]));
            // Held; then ranges of 100 vertices and triangles (29 corner buckets, over a hundred
            // triangle buckets); then the room of a single position.
            for room in [u64::MAX, 100 * 24, 1] {
                let tri = Triangles::prepare(&stream, &vertices, dir.path(), room, &|_, _, _| {}).unwrap();
                assert_eq!(tri.held_bytes() > 0, room == u64::MAX);
                assert_eq!(tri.file_bytes(), if room == u64::MAX { 0 } else { bytes * faces.len() as u64 });
                let mut seen = 0;
                tri.read(&mut |f, c| {
                    for (k, face) in f.iter().enumerate() {
                        assert_eq!(*face, faces[seen + k]);
                        assert!(c[k] == face.map(|i| points[i as usize]), "triangle {}", seen + k);
                    }
                    seen += f.len();
                    Ok(())
                })
                .unwrap();
                assert_eq!(seen, faces.len());
                tri.remove();
                // Only the scan and the positions remain: every bucket was removed.
                let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
                assert_eq!(left.len(), 2, "{left:?}");
            }
        }
    }

    #[test]
    fn a_non_finite_vertex_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.ply");
        let ply = PlyData {
            cloud: crate::cloud::PointCloud::from_points(vec![[0.0; 3], [1.0, f64::NAN, 0.0], [0.0, 1.0, 0.0]]),
            faces: vec![[0, 1, 2]],
            ..Default::default()
        };
        write_ply(&path, &ply).unwrap();
        let stream = PlyStream::open(&path).unwrap();
        let e =
            write_positions(&stream, &path, &dir.path().join("p.tmp"), None, &|_, _, _| {}).unwrap_err().to_string();
        assert!(e.contains("bad.ply") && e.contains('1'), "{e}");
    }
}
