//! PLY files streamed in chunks, for scans larger than memory: a reader that hands over vertices
//! and faces a chunk at a time (the same parsing and the same messages as [`super::read_ply`],
//! record indices counted over the whole file), and a writer that writes a header for known
//! counts and then the records a chunk at a time.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::PlyData;
use super::header::{Element, Format, Header, parse_header};
use super::read::{Body, VertexSink, push_face, read_vertices};
use super::write::{Layout, write_face_records, write_header, write_vertex_records};
use crate::error::{Error, Result};

/// Bytes read from the file at a time.
const READ_BLOCK: usize = 8 << 20;
/// A record (a line in ascii) may be this long; a longer one reads as truncated.
const MAX_RECORD: usize = 4 << 20;
/// The header is looked for in this many first bytes.
const MAX_HEADER: usize = 1 << 20;

/// What a streamed file's header says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamedHeader {
    pub vertices: usize,
    /// Face records (polygons before fan triangulation); 0 without a face element.
    pub face_records: usize,
    pub has_normals: bool,
    pub ascii: bool,
}

/// A PLY file whose header was read and checked; [`PlyStream::read`] streams its data.
pub struct PlyStream {
    path: PathBuf,
    header: Header,
    file_len: usize,
}

/// Called with the index of a chunk's first vertex and the chunk (points and what else the
/// file has: normals, colours, alpha, scalar fields).
pub type OnVertices<'a> = &'a mut dyn FnMut(usize, PlyData) -> Result<()>;
/// Called with consecutive chunks of triangles (polygons fan-triangulated), in file order.
pub type OnFaces<'a> = &'a mut dyn FnMut(&[[u32; 3]]) -> Result<()>;

impl PlyStream {
    /// Every ⌈n / max⌉-th vertex position (at most `max` of the n), streamed; a non-finite
    /// coordinate anywhere in the file is an error naming the vertex.
    pub fn sample_vertices(&self, max: usize) -> Result<Vec<[f64; 3]>> {
        let n = self.header.vertex_count;
        let stride = n.div_ceil(max.max(1)).max(1);
        let mut out = Vec::with_capacity(n.div_ceil(stride));
        self.read(
            1 << 16,
            Some(&mut |first, chunk| {
                for (k, p) in chunk.cloud.points.iter().enumerate() {
                    let i = first + k;
                    if !p.iter().all(|c| c.is_finite()) {
                        return Err(Error::NonFinitePoint {
                            what: self.path.display().to_string(),
                            index: i,
                            x: p[0],
                            y: p[1],
                            z: p[2],
                        });
                    }
                    if i % stride == 0 {
                        out.push(*p);
                    }
                }
                Ok(())
            }),
            None,
        )?;
        Ok(out)
    }

    /// Reads and checks the header of `path` (the data is read by [`PlyStream::read`]).
    pub fn open(path: &Path) -> Result<PlyStream> {
        let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
        let file_len = file.metadata().map_err(|e| Error::io(path, e))?.len() as usize;
        let mut head = Vec::new();
        (&mut file).take(MAX_HEADER as u64).read_to_end(&mut head).map_err(|e| Error::io(path, e))?;
        let header = parse_header(&head, path)?;
        Ok(PlyStream { path: path.to_path_buf(), header, file_len })
    }

    pub fn header(&self) -> StreamedHeader {
        StreamedHeader {
            vertices: self.header.vertex_count,
            face_records: self.header.face_records(),
            has_normals: self.header.vertex_plan.normals.is_some(),
            ascii: self.header.format == Format::Ascii,
        }
    }

    /// The vertex properties read as scalar fields, in order.
    pub fn scalar_names(&self) -> Vec<String> {
        self.header.vertex_plan.scalars.iter().map(|(_, name)| name.clone()).collect()
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Streams the file once: vertices in chunks of `chunk` to `on_vertices`, triangles in
    /// chunks of about `chunk` to `on_faces`; a part without a callback is skipped (binary
    /// fixed-size records by seeking). The first error (a callback's or the file's) stops it.
    pub fn read(&self, chunk: usize, mut on_vertices: Option<OnVertices>, mut on_faces: Option<OnFaces>) -> Result<()> {
        let chunk = chunk.max(1);
        let path = self.path.as_path();
        let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
        file.seek(SeekFrom::Start(self.header.data_start as u64)).map_err(|e| Error::io(path, e))?;
        let mut win = Window { file, buf: Vec::new(), start: 0, eof: false };
        let mut line = self.header.lines;
        let format = self.header.format;
        let file_len = self.file_len;
        let mut vals = Vec::new();
        let mut list = Vec::new();
        for el in &self.header.elements {
            vals.clear();
            vals.resize(el.props.len(), 0.0);
            let fixed = format != Format::Ascii && !el.has_lists();
            let is_faces = el.name == "face" && self.header.face_list.is_some();
            let wanted = match el.name.as_str() {
                "vertex" => on_vertices.is_some(),
                _ if is_faces => on_faces.is_some(),
                _ => false,
            };
            if el.props.is_empty() {
                continue;
            }
            if fixed && !wanted {
                // Fixed-size binary records nobody reads: skipped in one seek.
                let size = el.min_binary_size();
                let bytes = el.count.saturating_mul(size);
                if !win.skip(bytes, path)? {
                    let body = Body { data: &[], pos: 0, format, line, file_len, path };
                    let done = (win.position(path)? as usize).saturating_sub(self.header.data_start);
                    return Err(body.truncated(el, done / size.max(1)));
                }
                continue;
            }
            if el.name == "vertex" && fixed {
                let size = el.min_binary_size();
                let mut first = 0;
                while first < el.count {
                    let k = chunk.min(el.count - first);
                    win.fill(k * size, path)?;
                    let complete = k.min(win.avail().len() / size);
                    let part = Element { count: complete, ..el.clone() };
                    let mut out = PlyData::default();
                    let mut body = Body { data: win.avail(), pos: 0, format, line, file_len, path };
                    read_vertices(&mut body, &part, &self.header.vertex_plan, &mut out)?;
                    if complete < k {
                        return Err(body.truncated(el, first + complete));
                    }
                    win.consume(complete * size);
                    if let Some(cb) = on_vertices.as_mut() {
                        cb(first, out)?;
                    }
                    first += k;
                }
                continue;
            }
            // Record by record: ascii, lists, faces, and elements skipped record by record.
            let keep = if is_faces { self.header.face_list } else { None };
            let mut sink =
                (el.name == "vertex" && wanted).then(|| VertexSink::new(&self.header.vertex_plan, chunk.min(el.count)));
            let mut sink_first = 0;
            let mut faces: Vec<[u32; 3]> = Vec::new();
            for i in 0..el.count {
                win.fill(MAX_RECORD, path)?;
                let mut body = Body { data: win.avail(), pos: 0, format, line, file_len, path };
                body.record(el, i, keep, &mut vals, &mut list)?;
                if is_faces && wanted {
                    push_face(&body, el, i, &list, self.header.vertex_count, &mut faces)?;
                }
                let used = body.pos;
                line = body.line;
                win.consume(used);
                if let Some(s) = sink.as_mut() {
                    s.push(&vals);
                    if i + 1 - sink_first == chunk || i + 1 == el.count {
                        let full =
                            std::mem::replace(s, VertexSink::new(&self.header.vertex_plan, chunk.min(el.count - i - 1)));
                        let mut out = PlyData::default();
                        full.finish(&mut out);
                        if let Some(cb) = on_vertices.as_mut() {
                            cb(sink_first, out)?;
                        }
                        sink_first = i + 1;
                    }
                }
                if faces.len() >= chunk
                    && let Some(cb) = on_faces.as_mut()
                {
                    cb(&faces)?;
                    faces.clear();
                }
            }
            if !faces.is_empty()
                && let Some(cb) = on_faces.as_mut()
            {
                cb(&faces)?;
            }
        }
        if format == Format::Ascii {
            win.fill(MAX_RECORD, path)?;
            let mut body = Body { data: win.avail(), pos: 0, format, line, file_len, path };
            body.finish()?;
        }
        Ok(())
    }
}

/// A window on the file: bytes read but not yet parsed.
struct Window {
    file: File,
    buf: Vec<u8>,
    start: usize,
    eof: bool,
}

impl Window {
    /// Makes at least `want` unparsed bytes available, unless the file ends first.
    fn fill(&mut self, want: usize, path: &Path) -> Result<()> {
        if self.buf.len() - self.start >= want || self.eof {
            return Ok(());
        }
        self.buf.drain(..self.start);
        self.start = 0;
        let target = want.max(READ_BLOCK);
        while self.buf.len() < target && !self.eof {
            let old = self.buf.len();
            self.buf.resize(target, 0);
            let n = self.file.read(&mut self.buf[old..]).map_err(|e| Error::io(path, e))?;
            self.buf.truncate(old + n);
            self.eof = n == 0;
        }
        Ok(())
    }

    fn avail(&self) -> &[u8] {
        &self.buf[self.start..]
    }

    fn consume(&mut self, n: usize) {
        self.start += n;
    }

    /// Skips `n` bytes; false when the file ends before.
    fn skip(&mut self, n: usize, path: &Path) -> Result<bool> {
        let have = self.buf.len() - self.start;
        if n <= have {
            self.start += n;
            return Ok(true);
        }
        let rest = (n - have) as u64;
        self.buf.clear();
        self.start = 0;
        let at = self.file.stream_position().map_err(|e| Error::io(path, e))?;
        let len = self.file.metadata().map_err(|e| Error::io(path, e))?.len();
        if at.saturating_add(rest) > len {
            self.file.seek(SeekFrom::End(0)).map_err(|e| Error::io(path, e))?;
            self.eof = true;
            return Ok(false);
        }
        self.file.seek(SeekFrom::Current(rest as i64)).map_err(|e| Error::io(path, e))?;
        Ok(true)
    }

    /// The file offset of the first unparsed byte.
    fn position(&mut self, path: &Path) -> Result<u64> {
        let at = self.file.stream_position().map_err(|e| Error::io(path, e))?;
        Ok(at - (self.buf.len() - self.start) as u64)
    }
}

/// Writes a binary little-endian PLY a chunk at a time: the header for the final counts first,
/// then vertex chunks, then face chunks. The counts written must be the counts announced
/// ([`PlyChunkWriter::finish`] checks).
pub struct PlyChunkWriter<'w, W: Write> {
    w: &'w mut W,
    template: PlyData,
    double: bool,
    vertices: usize,
    faces: usize,
    written_vertices: usize,
    written_faces: usize,
}

impl<'w, W: Write> PlyChunkWriter<'w, W> {
    /// `template` has the properties every chunk will have (its own data is ignored);
    /// `double` writes coordinates as `double`.
    pub fn new(w: &'w mut W, template: &PlyData, vertices: usize, faces: usize, double: bool) -> std::io::Result<Self> {
        let template = PlyData {
            cloud: crate::cloud::PointCloud {
                points: Vec::new(),
                normals: template.cloud.normals.as_ref().map(|_| Vec::new()),
                colors: template.cloud.colors.as_ref().map(|c| match c {
                    crate::cloud::Colors::Rgb8(_) => crate::cloud::Colors::Rgb8(Vec::new()),
                    crate::cloud::Colors::Rgb16(_) => crate::cloud::Colors::Rgb16(Vec::new()),
                }),
            },
            alpha: template.alpha.as_ref().map(|_| Vec::new()),
            faces: Vec::new(),
            scalars: template
                .scalars
                .iter()
                .map(|s| super::ScalarField { name: s.name.clone(), values: Vec::new() })
                .collect(),
        };
        write_header(w, &template, vertices, faces, double)?;
        Ok(PlyChunkWriter { w, template, double, vertices, faces, written_vertices: 0, written_faces: 0 })
    }

    /// The next vertices; `chunk` must have the template's properties, one entry per vertex.
    pub fn vertices(&mut self, chunk: &PlyData) -> std::io::Result<()> {
        let bad = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
        let t = &self.template;
        let same = chunk.cloud.normals.is_some() == t.cloud.normals.is_some()
            && chunk.cloud.colors.as_ref().map(std::mem::discriminant)
                == t.cloud.colors.as_ref().map(std::mem::discriminant)
            && chunk.alpha.is_some() == t.alpha.is_some()
            && chunk.scalars.iter().map(|s| &s.name).eq(t.scalars.iter().map(|s| &s.name));
        if !same {
            return Err(bad("a vertex chunk's properties differ from the header's".into()));
        }
        Layout::check(chunk).map_err(|e| bad(e.to_string()))?;
        if self.written_vertices + chunk.cloud.points.len() > self.vertices {
            return Err(bad(format!("more than the {} vertices announced", self.vertices)));
        }
        write_vertex_records(self.w, chunk, self.double)?;
        self.written_vertices += chunk.cloud.points.len();
        Ok(())
    }

    /// The next triangles (after every vertex).
    pub fn faces(&mut self, faces: &[[u32; 3]]) -> std::io::Result<()> {
        let bad = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
        if self.written_vertices != self.vertices {
            return Err(bad("faces before every vertex was written".into()));
        }
        if let Some(f) = faces.iter().find(|f| f.iter().any(|&v| v as usize >= self.vertices)) {
            return Err(bad(format!("face {f:?} refers to a vertex beyond the {} written", self.vertices)));
        }
        if self.written_faces + faces.len() > self.faces {
            return Err(bad(format!("more than the {} faces announced", self.faces)));
        }
        write_face_records(self.w, faces)?;
        self.written_faces += faces.len();
        Ok(())
    }

    /// Checks that every announced record was written.
    pub fn finish(self) -> std::io::Result<()> {
        if self.written_vertices != self.vertices || self.written_faces != self.faces {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "{} of {} vertices and {} of {} faces written",
                    self.written_vertices, self.vertices, self.written_faces, self.faces
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::{Colors, PointCloud};
    use crate::io::ply::{ScalarField, parse_ply, write_ply_to};

    fn sample(n: usize) -> PlyData {
        PlyData {
            cloud: PointCloud {
                points: (0..n).map(|i| [i as f64 * 0.5, -(i as f64), 2.0 + i as f64 * 0.25]).collect(),
                normals: Some((0..n).map(|i| [0.0, 1.0, i as f32 * 0.125]).collect()),
                colors: Some(Colors::Rgb8((0..n).map(|i| [i as u8, 100, 255 - i as u8]).collect())),
            },
            alpha: None,
            faces: (0..n.saturating_sub(2)).map(|i| [i as u32, i as u32 + 1, i as u32 + 2]).collect(),
            scalars: vec![ScalarField { name: "quality".into(), values: (0..n).map(|i| i as f32 * 1.5).collect() }],
        }
    }

    /// Everything a stream hands over, put back together.
    fn collect(path: &Path, chunk: usize) -> Result<PlyData> {
        let stream = PlyStream::open(path)?;
        let mut parts: Vec<(usize, PlyData)> = Vec::new();
        let mut faces = Vec::new();
        stream.read(
            chunk,
            Some(&mut |first, part| {
                parts.push((first, part));
                Ok(())
            }),
            Some(&mut |f: &[[u32; 3]]| {
                faces.extend_from_slice(f);
                Ok(())
            }),
        )?;
        let mut out = parts.first().map(|p| p.1.clone()).unwrap_or_default();
        let mut next = out.cloud.points.len();
        for (first, p) in parts.into_iter().skip(1) {
            assert_eq!(first, next, "chunks in order");
            next += p.cloud.points.len();
            out.cloud.points.extend(p.cloud.points);
            if let (Some(a), Some(b)) = (out.cloud.normals.as_mut(), p.cloud.normals) {
                a.extend(b);
            }
            if let (Some(Colors::Rgb8(a)), Some(Colors::Rgb8(b))) = (out.cloud.colors.as_mut(), p.cloud.colors) {
                a.extend(b);
            }
            for (a, b) in out.scalars.iter_mut().zip(p.scalars) {
                a.values.extend(b.values);
            }
        }
        out.faces = faces;
        Ok(out)
    }

    fn ascii(data: &PlyData, extra: &str) -> Vec<u8> {
        let mut s = String::from("ply\r\nformat ascii 1.0\r\ncomment x\r\n");
        s += &format!("element vertex {}\r\n", data.cloud.points.len());
        s += "property float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\n";
        s += "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty float quality\n";
        s += "element extra 2\nproperty list uchar int stuff\n";
        s += &format!("element face {}\nproperty list uchar int vertex_indices\nend_header\n", data.faces.len() / 2);
        let Some(Colors::Rgb8(c)) = &data.cloud.colors else { unreachable!() };
        for i in 0..data.cloud.points.len() {
            let p = data.cloud.points[i];
            let n = data.cloud.normals.as_ref().unwrap()[i];
            s += &format!(
                "{} {} {} {} {} {} {} {} {} {}\n\n",
                p[0], p[1], p[2], n[0], n[1], n[2], c[i][0], c[i][1], c[i][2], data.scalars[0].values[i]
            );
        }
        s += "2 1 2\n0\n";
        // Quads: two triangles of the sample each.
        for f in data.faces.chunks_exact(2) {
            s += &format!("4 {} {} {} {}\n", f[0][0], f[0][1], f[0][2], f[1][2]);
        }
        s += extra;
        s.into_bytes()
    }

    #[test]
    fn streams_what_the_reader_reads_in_any_chunk_size() {
        let dir = std::env::temp_dir().join(format!("pf_stream_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let data = sample(41);
        let mut binary = Vec::new();
        write_ply_to(&mut binary, &data).unwrap();
        for (name, bytes) in [("bin.ply", binary.clone()), ("ascii.ply", ascii(&data, ""))] {
            let path = dir.join(name);
            std::fs::write(&path, &bytes).unwrap();
            let whole = parse_ply(&bytes, &path).unwrap();
            for chunk in [1, 3, 40, 41, 1000] {
                assert_eq!(collect(&path, chunk).unwrap(), whole, "{name}, chunk {chunk}");
            }
            // Vertices only, faces only.
            let stream = PlyStream::open(&path).unwrap();
            let mut n = 0;
            stream
                .read(
                    7,
                    Some(&mut |_, p: PlyData| {
                        n += p.cloud.points.len();
                        Ok(())
                    }),
                    None,
                )
                .unwrap();
            assert_eq!(n, 41);
            let mut f = 0;
            stream
                .read(
                    7,
                    None,
                    Some(&mut |x: &[[u32; 3]]| {
                        f += x.len();
                        Ok(())
                    }),
                )
                .unwrap();
            assert_eq!(f, whole.faces.len());
        }
        // Truncation is named with the record's index in the whole file, not in the chunk.
        let path = dir.join("short.ply");
        let header_len = binary.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        let record = 3 * 4 + 3 * 4 + 3 + 4;
        std::fs::write(&path, &binary[..header_len + 30 * record + 5]).unwrap();
        let e = collect(&path, 8).unwrap_err().to_string();
        assert!(e.contains("vertex 30 of 41") && e.contains("short.ply"), "{e}");
        // Ascii: a bad token names its line; extra data after the last element is refused.
        let path = dir.join("extra.ply");
        std::fs::write(&path, ascii(&data, "9 9 9\n")).unwrap();
        let e = collect(&path, 8).unwrap_err().to_string();
        assert!(e.contains("extra data"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn chunk_writer_writes_the_bytes_write_ply_writes() {
        let data = sample(23);
        let mut whole = Vec::new();
        write_ply_to(&mut whole, &data).unwrap();
        let mut out = Vec::new();
        let mut w = PlyChunkWriter::new(&mut out, &data, 23, data.faces.len(), false).unwrap();
        for (a, b) in [(0, 5), (5, 6), (6, 23)] {
            let part = PlyData {
                cloud: PointCloud {
                    points: data.cloud.points[a..b].to_vec(),
                    normals: data.cloud.normals.as_ref().map(|n| n[a..b].to_vec()),
                    colors: match &data.cloud.colors {
                        Some(Colors::Rgb8(c)) => Some(Colors::Rgb8(c[a..b].to_vec())),
                        _ => unreachable!(),
                    },
                },
                alpha: None,
                faces: Vec::new(),
                scalars: vec![ScalarField { name: "quality".into(), values: data.scalars[0].values[a..b].to_vec() }],
            };
            w.vertices(&part).unwrap();
        }
        assert!(w.faces(&[[0, 1, 99]]).is_err(), "a face beyond the vertices");
        w.faces(&data.faces[..4]).unwrap();
        w.faces(&data.faces[4..]).unwrap();
        w.finish().unwrap();
        assert_eq!(out, whole);
        // Too few records is an error at the end; a chunk with other properties at once.
        let mut out = Vec::new();
        let w = PlyChunkWriter::new(&mut out, &data, 23, 0, false).unwrap();
        assert!(w.finish().is_err());
        let mut out = Vec::new();
        let mut w = PlyChunkWriter::new(&mut out, &data, 23, 0, false).unwrap();
        let mut other = sample(2);
        other.cloud.normals = None;
        other.faces.clear();
        assert!(w.vertices(&other).is_err());
    }
}
