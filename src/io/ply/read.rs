//! Reading a whole PLY file: the records after the header, vertex by vertex and face by face
//! (polygons fan-triangulated), every read bounds-checked and every count checked against the
//! bytes present before it drives an allocation.

use std::path::Path;

use super::header::{AlphaKind, ColorKind, Element, Format, Kind, Property, Ty, VertexPlan, parse_header};
use super::{PlyData, ScalarField};
use crate::cloud::{Colors, PointCloud};
use crate::error::{Error, Result};

/// Reads a PLY file. The whole file is read into memory, then parsed.
pub fn read_ply(path: &Path) -> Result<PlyData> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_ply(&bytes, path)
}

/// Parses the bytes of a PLY file; `path` is only used in error messages.
pub fn parse_ply(bytes: &[u8], path: &Path) -> Result<PlyData> {
    // What every property means is resolved before touching the data.
    let header = parse_header(bytes, path)?;

    let data = bytes.get(header.data_start..).unwrap_or(&[]);
    let mut body = Body { data, pos: 0, format: header.format, line: header.lines, file_len: bytes.len(), path };
    let mut out = PlyData::default();
    for el in &header.elements {
        match el.name.as_str() {
            "vertex" => read_vertices(&mut body, el, &header.vertex_plan, &mut out)?,
            "face" => match header.face_list {
                Some(list) => out.faces = read_faces(&mut body, el, list, header.vertex_count)?,
                None => skip_element(&mut body, el)?,
            },
            _ => skip_element(&mut body, el)?,
        }
    }
    body.finish()?;
    Ok(out)
}

/// The data after the header, read record by record.
pub(super) struct Body<'a> {
    pub(super) data: &'a [u8],
    pub(super) pos: usize,
    pub(super) format: Format,
    /// Ascii: the number of the last line read.
    pub(super) line: usize,
    pub(super) file_len: usize,
    pub(super) path: &'a Path,
}

impl<'a> Body<'a> {
    fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }

    /// A capacity for `el`'s records that the remaining bytes can actually fill, so a huge
    /// declared count cannot trigger a huge allocation before the data is seen. `list` is a
    /// list property each valid record has at least three items in (a face's indices).
    fn capacity_hint(&self, el: &Element, list: Option<usize>) -> usize {
        let list_item = list.and_then(|k| el.props.get(k)).and_then(|p| match p.kind {
            Kind::List { item, .. } => Some(item),
            Kind::Scalar(_) => None,
        });
        let per_record = match self.format {
            // At least one character and one separator per value.
            Format::Ascii => 2 * (el.props.len() + if list_item.is_some() { 3 } else { 0 }),
            Format::BinaryLe | Format::BinaryBe => el.min_binary_size() + list_item.map_or(0, |t| 3 * t.size()),
        };
        el.count.min(self.remaining() / per_record.max(1))
    }

    /// `vertex 12`, and for ascii `vertex 12 (line 40)`: where a record error is.
    fn at(&self, el: &Element, index: usize) -> String {
        match self.format {
            Format::Ascii => format!("{} {index} (line {})", el.name, self.line),
            Format::BinaryLe | Format::BinaryBe => format!("{} {index}", el.name),
        }
    }

    fn error(&self, message: String) -> Error {
        Error::parse(self.path, message)
    }

    pub(super) fn truncated(&self, el: &Element, index: usize) -> Error {
        self.error(format!(
            "truncated: {} {index} of {} is incomplete, the file ends at byte {}",
            el.name, el.count, self.file_len
        ))
    }

    /// A list length, read as a number of an integer type (checked by the header).
    fn list_len(&self, n: f64, el: &Element, index: usize, prop: &Property) -> Result<usize> {
        if n < 0.0 {
            return Err(self.error(format!(
                "{}: negative list length {n} in property `{}`",
                self.at(el, index),
                prop.name
            )));
        }
        Ok(n as usize)
    }

    /// Reads one record of `el`. Scalar values land in `vals` (one slot per property, list slots
    /// untouched); the items of list property `keep` land in `list`, other lists are skipped.
    pub(super) fn record(
        &mut self,
        el: &Element,
        index: usize,
        keep: Option<usize>,
        vals: &mut [f64],
        list: &mut Vec<i64>,
    ) -> Result<()> {
        match self.format {
            Format::Ascii => self.ascii_record(el, index, keep, vals, list),
            Format::BinaryLe => self.binary_record(el, index, keep, vals, list, false),
            Format::BinaryBe => self.binary_record(el, index, keep, vals, list, true),
        }
    }

    #[inline]
    fn binary_scalar(&mut self, ty: Ty, big: bool) -> Option<f64> {
        let end = self.pos.checked_add(ty.size())?;
        let v = ty.decode(self.data.get(self.pos..end)?, big)?;
        self.pos = end;
        Some(v)
    }

    fn binary_record(
        &mut self,
        el: &Element,
        index: usize,
        keep: Option<usize>,
        vals: &mut [f64],
        list: &mut Vec<i64>,
        big: bool,
    ) -> Result<()> {
        for (pi, prop) in el.props.iter().enumerate() {
            match prop.kind {
                Kind::Scalar(ty) => {
                    let v = self.binary_scalar(ty, big).ok_or_else(|| self.truncated(el, index))?;
                    if let Some(slot) = vals.get_mut(pi) {
                        *slot = v;
                    }
                }
                Kind::List { count, item } => {
                    let n = self.binary_scalar(count, big).ok_or_else(|| self.truncated(el, index))?;
                    let n = self.list_len(n, el, index, prop)?;
                    // Check the whole list fits before reserving or skipping anything.
                    let bytes = n
                        .checked_mul(item.size())
                        .filter(|&b| b <= self.remaining())
                        .ok_or_else(|| self.truncated(el, index))?;
                    if keep == Some(pi) {
                        list.clear();
                        list.reserve(n);
                        for _ in 0..n {
                            let v = self.binary_scalar(item, big).ok_or_else(|| self.truncated(el, index))?;
                            list.push(v as i64);
                        }
                    } else {
                        self.pos += bytes;
                    }
                }
            }
        }
        Ok(())
    }

    /// The next non-blank ascii line, with its number.
    fn next_line(&mut self) -> Result<Option<&'a str>> {
        let data: &'a [u8] = self.data;
        while let Some(rest) = data.get(self.pos..).filter(|r| !r.is_empty()) {
            let len = rest.iter().position(|&b| b == b'\n');
            let raw = &rest[..len.unwrap_or(rest.len())];
            self.pos += len.map_or(rest.len(), |l| l + 1);
            self.line += 1;
            if raw.trim_ascii().is_empty() {
                continue;
            }
            let line = std::str::from_utf8(raw).map_err(|_| self.error(format!("line {} is not text", self.line)))?;
            return Ok(Some(line));
        }
        Ok(None)
    }

    fn ascii_record(
        &mut self,
        el: &Element,
        index: usize,
        keep: Option<usize>,
        vals: &mut [f64],
        list: &mut Vec<i64>,
    ) -> Result<()> {
        let Some(line) = self.next_line()? else {
            return Err(self.error(format!(
                "truncated: the data ends at line {} before {} {index} of {}",
                self.line, el.name, el.count
            )));
        };
        let mut tokens = line.split_ascii_whitespace();
        let mut used = 0;
        let too_few = |body: &Self| {
            let found = line.split_ascii_whitespace().count();
            let expected = if el.has_lists() { "more".to_string() } else { el.props.len().to_string() };
            body.error(format!("line {}: {} {index} has {found} values, expected {expected}", body.line, el.name))
        };
        for (pi, prop) in el.props.iter().enumerate() {
            match prop.kind {
                Kind::Scalar(ty) => {
                    let token = tokens.next().ok_or_else(|| too_few(self))?;
                    used += 1;
                    let v = self.ascii_value(token, ty, el, index, prop)?;
                    if let Some(slot) = vals.get_mut(pi) {
                        *slot = v;
                    }
                }
                Kind::List { count, item } => {
                    let token = tokens.next().ok_or_else(|| too_few(self))?;
                    used += 1;
                    let n = self.ascii_value(token, count, el, index, prop)?;
                    let n = self.list_len(n, el, index, prop)?;
                    if keep == Some(pi) {
                        list.clear();
                    }
                    // No reserve: `n` is untrusted, the loop stops at the first missing token.
                    for _ in 0..n {
                        let token = tokens.next().ok_or_else(|| too_few(self))?;
                        used += 1;
                        let v = self.ascii_value(token, item, el, index, prop)?;
                        if keep == Some(pi) {
                            list.push(v as i64);
                        }
                    }
                }
            }
        }
        if tokens.next().is_some() {
            let found = line.split_ascii_whitespace().count();
            return Err(
                self.error(format!("line {}: {} {index} has {found} values, expected {used}", self.line, el.name))
            );
        }
        Ok(())
    }

    fn ascii_value(&self, token: &str, ty: Ty, el: &Element, index: usize, prop: &Property) -> Result<f64> {
        let bad = |what: &str| {
            // A decimal comma (`1,5`) is refused, never read as 1 or 15: say so.
            let hint = if token.contains(',') && token.replacen(',', ".", 1).parse::<f64>().is_ok() {
                "; it looks like a number with a decimal comma, but PLY numbers use a decimal point"
            } else {
                ""
            };
            self.error(format!(
                "line {}: `{token}` {what} ({} {index}, property `{}`){hint}",
                self.line, el.name, prop.name
            ))
        };
        let Some((lo, hi)) = ty.int_range() else {
            return token.parse::<f64>().map_err(|_| bad("is not a number"));
        };
        // Integers written as `12.0` are accepted; `12.5` is not.
        let v = match token.parse::<i64>() {
            Ok(v) => v,
            Err(_) => match token.parse::<f64>() {
                Ok(f) if f.is_finite() && f.fract() == 0.0 && f.abs() < 9.0e15 => f as i64,
                Ok(_) => return Err(bad("is not an integer")),
                Err(_) => return Err(bad("is not a number")),
            },
        };
        if v < lo || v > hi {
            return Err(bad(&format!("is out of range for {}", ty.name())));
        }
        Ok(v as f64)
    }

    /// After the last element: ascii may only have whitespace left, binary may have anything.
    pub(super) fn finish(&mut self) -> Result<()> {
        if self.format == Format::Ascii
            && let Some(line) = self.next_line()?
        {
            let preview: String = line.trim().chars().take(40).collect();
            return Err(self.error(format!(
                "line {}: extra data `{preview}` after the last element; the header's counts do not match the data",
                self.line
            )));
        }
        Ok(())
    }
}

/// Maps a 0..1 value to 0..`max`, clamped and rounded; NaN becomes 0.
fn unit_to(v: f64, max: f64) -> f64 {
    (v.clamp(0.0, 1.0) * max).round()
}

enum ColorBuf {
    C8(Vec<[u8; 3]>),
    C16(Vec<[u16; 3]>),
}

/// The vertex arrays being filled, one `push` per record.
pub(super) struct VertexSink<'p> {
    plan: &'p VertexPlan,
    points: Vec<[f64; 3]>,
    normals: Option<Vec<[f32; 3]>>,
    colors: Option<ColorBuf>,
    alpha: Option<Vec<u16>>,
    scalars: Vec<Vec<f32>>,
}

impl<'p> VertexSink<'p> {
    pub(super) fn new(plan: &'p VertexPlan, cap: usize) -> Self {
        VertexSink {
            plan,
            points: Vec::with_capacity(cap),
            normals: plan.normals.map(|_| Vec::with_capacity(cap)),
            colors: plan.colors.map(|(_, kind)| match kind {
                ColorKind::U16 => ColorBuf::C16(Vec::with_capacity(cap)),
                ColorKind::U8 | ColorKind::Unit => ColorBuf::C8(Vec::with_capacity(cap)),
            }),
            alpha: plan.alpha.map(|_| Vec::with_capacity(cap)),
            scalars: plan.scalars.iter().map(|_| Vec::with_capacity(cap)).collect(),
        }
    }

    /// Takes one record's values, one per property of the vertex element. Plan indices are
    /// property indices, so indexing `vals` with them cannot fail.
    #[inline]
    pub(super) fn push(&mut self, vals: &[f64]) {
        let plan = self.plan;
        let [x, y, z] = plan.xyz;
        self.points.push([vals[x], vals[y], vals[z]]);
        if let (Some(n), Some([a, b, c])) = (self.normals.as_mut(), plan.normals) {
            n.push([vals[a] as f32, vals[b] as f32, vals[c] as f32]);
        }
        if let (Some(buf), Some(([r, g, b], kind))) = (self.colors.as_mut(), plan.colors) {
            let (r, g, b) = (vals[r], vals[g], vals[b]);
            match buf {
                // The property types guarantee these values are in range of the target type.
                ColorBuf::C16(c) => c.push([r as u16, g as u16, b as u16]),
                ColorBuf::C8(c) if kind == ColorKind::Unit => {
                    c.push([unit_to(r, 255.0) as u8, unit_to(g, 255.0) as u8, unit_to(b, 255.0) as u8])
                }
                ColorBuf::C8(c) => c.push([r as u8, g as u8, b as u8]),
            }
        }
        if let (Some(al), Some((k, kind))) = (self.alpha.as_mut(), plan.alpha) {
            al.push(match kind {
                AlphaKind::Int => vals[k] as u16,
                AlphaKind::Unit(max) => unit_to(vals[k], max) as u16,
            });
        }
        for (s, (k, _)) in self.scalars.iter_mut().zip(&plan.scalars) {
            s.push(vals[*k] as f32);
        }
    }

    pub(super) fn finish(self, out: &mut PlyData) {
        out.cloud = PointCloud {
            points: self.points,
            normals: self.normals,
            colors: self.colors.map(|c| match c {
                ColorBuf::C8(c) => Colors::Rgb8(c),
                ColorBuf::C16(c) => Colors::Rgb16(c),
            }),
        };
        out.alpha = self.alpha;
        out.scalars = self
            .plan
            .scalars
            .iter()
            .zip(self.scalars)
            .map(|((_, name), values)| ScalarField { name: name.clone(), values })
            .collect();
    }
}

pub(super) fn read_vertices(body: &mut Body, el: &Element, plan: &VertexPlan, out: &mut PlyData) -> Result<()> {
    let mut sink = VertexSink::new(plan, body.capacity_hint(el, None));
    let mut vals = vec![0.0f64; el.props.len()];
    match body.format {
        // Fixed-size binary records (the usual case): decode only the properties used, straight
        // from the record's bytes, with one bounds check per record.
        Format::BinaryLe | Format::BinaryBe if !el.has_lists() => {
            let size = el.min_binary_size().max(1);
            let mut offset = 0;
            let mut used = Vec::new();
            for (k, p) in el.props.iter().enumerate() {
                if let Kind::Scalar(ty) = p.kind {
                    if plan.uses(k) {
                        used.push((k, offset, ty));
                    }
                    offset += ty.size();
                }
            }
            let complete = el.count.min(body.remaining() / size);
            let bytes = body.data.get(body.pos..body.pos + complete * size).unwrap_or_default();
            let big = body.format == Format::BinaryBe;
            for record in bytes.chunks_exact(size) {
                for &(k, at, ty) in &used {
                    // In range: offsets and sizes come from the same properties as `size`.
                    vals[k] = record.get(at..at + ty.size()).and_then(|b| ty.decode(b, big)).unwrap_or_default();
                }
                sink.push(&vals);
            }
            body.pos += bytes.len();
            if complete < el.count {
                return Err(body.truncated(el, complete));
            }
        }
        _ => {
            let mut list = Vec::new();
            for i in 0..el.count {
                body.record(el, i, None, &mut vals, &mut list)?;
                sink.push(&vals);
            }
        }
    }
    sink.finish(out);
    Ok(())
}

fn read_faces(body: &mut Body, el: &Element, list_prop: usize, vertex_count: usize) -> Result<Vec<[u32; 3]>> {
    let mut faces = Vec::with_capacity(body.capacity_hint(el, Some(list_prop)));
    let mut vals = vec![0.0f64; el.props.len()];
    let mut list = Vec::new();
    for i in 0..el.count {
        body.record(el, i, Some(list_prop), &mut vals, &mut list)?;
        push_face(body, el, i, &list, vertex_count, &mut faces)?;
    }
    Ok(faces)
}

/// Checks face `i`'s vertex list and appends its fan triangulation to `faces`.
pub(super) fn push_face(
    body: &Body,
    el: &Element,
    i: usize,
    list: &[i64],
    vertex_count: usize,
    faces: &mut Vec<[u32; 3]>,
) -> Result<()> {
    if let Some(&v) = list.iter().find(|&&v| v < 0 || v as u64 >= vertex_count as u64) {
        return Err(
            body.error(format!("{} refers to vertex {v}, but there are {vertex_count} vertices", body.at(el, i)))
        );
    }
    // Indices are now in 0..vertex_count, which fits u32 (MAX_COUNT).
    let [first, rest @ ..] = list else {
        return Err(body.error(format!("{} has no vertices, at least 3 are needed", body.at(el, i))));
    };
    if rest.len() < 2 {
        return Err(body.error(format!("{} has {} vertices, at least 3 are needed", body.at(el, i), list.len())));
    }
    // Fan triangulation: (v0, v1, v2), (v0, v2, v3), ...
    for pair in rest.windows(2) {
        faces.push([*first as u32, pair[0] as u32, pair[1] as u32]);
    }
    Ok(())
}

fn skip_element(body: &mut Body, el: &Element) -> Result<()> {
    if el.props.is_empty() {
        // Records without properties occupy no bytes (and, in ascii, no tokens).
        return Ok(());
    }
    if body.format != Format::Ascii && !el.has_lists() {
        // Fixed-size binary records: skip them all at once.
        let size = el.min_binary_size();
        return match el.count.checked_mul(size).filter(|&b| b <= body.remaining()) {
            Some(bytes) => {
                body.pos += bytes;
                Ok(())
            }
            None => Err(body.truncated(el, body.remaining() / size)),
        };
    }
    let mut vals = vec![0.0f64; el.props.len()];
    let mut list = Vec::new();
    for i in 0..el.count {
        body.record(el, i, None, &mut vals, &mut list)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ply::test_support::{P, err, parse, sample, to_bytes};

    #[test]
    fn ascii_integer_tokens() {
        let text = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
        let ok = [text.as_slice(), b"1 2 3 255 0.0 +7\n"].concat();
        let d = parse(&ok).unwrap();
        assert_eq!(d.cloud.colors, Some(Colors::Rgb8(vec![[255, 0, 7]])));
        let e = err(&[text.as_slice(), b"1 2 3 256 0 0\n"].concat());
        assert!(e.contains("`256`") && e.contains("out of range for uchar") && e.contains("line 11"), "{e}");
        let e = err(&[text.as_slice(), b"1 2 3 2.5 0 0\n"].concat());
        assert!(e.contains("`2.5`") && e.contains("not an integer") && e.contains("red"), "{e}");
        let e = err(&[text.as_slice(), b"1 2 3 -1 0 0\n"].concat());
        assert!(e.contains("`-1`"), "{e}");
    }

    #[test]
    fn crlf_header_and_data() {
        let text = b"ply\r\nformat ascii 1.0\r\ncomment made on windows\r\nelement vertex 2\r\nproperty double x\r\nproperty double y\r\nproperty double z\r\nend_header\r\n1 2 3\r\n4 5 6\r\n";
        let d = parse(text).unwrap();
        assert_eq!(d.cloud.points, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    }

    #[test]
    fn latin1_comment_is_skipped() {
        let mut text = b"ply\nformat ascii 1.0\ncomment cr\xe9\xe9\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n".to_vec();
        assert_eq!(parse(&text).unwrap().cloud.points, vec![[1.0, 2.0, 3.0]]);
        // Outside comments, non-text is an error, not a panic.
        text.splice(4..4, b"\xff\n".iter().copied());
        assert!(err(&text).contains("not text"));
    }

    #[test]
    fn huge_declared_count_with_little_data() {
        let mut text = b"ply\nformat binary_little_endian 1.0\nelement vertex 4294967295\nproperty float x\nproperty float y\nproperty float z\nelement face 4294967295\nproperty list uint uint vertex_indices\nend_header\n".to_vec();
        text.extend_from_slice(&[0u8; 24]);
        let e = err(&text);
        assert!(e.contains("truncated: vertex 2 of 4294967295"), "{e}");
        // A list length far beyond the data is refused before any allocation.
        let mut text = b"ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uint uint vertex_indices\nend_header\n".to_vec();
        text.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(err(&text).contains("truncated: face 0 of 1"));
    }

    #[test]
    fn capacity_is_bounded_by_the_bytes_present() {
        let data = [0u8; 130];
        let body = |format| Body { data: &data, pos: 0, format, line: 0, file_len: 130, path: Path::new(P) };
        let prop = |name: &str, kind| Property { name: name.into(), kind };
        let vertex = Element {
            name: "vertex".into(),
            count: u32::MAX as usize,
            props: ["x", "y", "z"].map(|n| prop(n, Kind::Scalar(Ty::F32))).to_vec(),
        };
        let face = Element {
            name: "face".into(),
            count: u32::MAX as usize,
            props: vec![prop("vertex_indices", Kind::List { count: Ty::U8, item: Ty::I32 })],
        };
        assert_eq!(body(Format::BinaryLe).capacity_hint(&vertex, None), 130 / 12);
        assert_eq!(body(Format::BinaryBe).capacity_hint(&face, Some(0)), 130 / 13);
        assert_eq!(body(Format::Ascii).capacity_hint(&vertex, None), 130 / 6);
        assert_eq!(body(Format::Ascii).capacity_hint(&face, Some(0)), 130 / 8);
        let few = Element { count: 3, ..vertex };
        assert_eq!(body(Format::BinaryLe).capacity_hint(&few, None), 3);
    }

    #[test]
    fn negative_list_length() {
        let mut text = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty uchar x\nproperty uchar y\nproperty uchar z\nelement face 1\nproperty list char int vertex_indices\nend_header\n".to_vec();
        text.extend_from_slice(&[0; 9]);
        text.push(0xff);
        let e = err(&text);
        assert!(e.contains("negative list length -1") && e.contains("face 0"), "{e}");
    }

    #[test]
    fn no_panic_on_any_prefix_or_byte_change() {
        let mut data = sample();
        data.scalars.push(ScalarField { name: "scalar_Intensity".into(), values: vec![1.0; 5] });
        let mut inputs = vec![to_bytes(&data)];
        data.cloud.points[0][0] = 1e6; // double coordinates
        data.cloud.colors = Some(Colors::Rgb16(vec![[1, 2, 3]; 5]));
        inputs.push(to_bytes(&data));
        // The same file in big-endian and ascii spelling, with a list element to skip.
        inputs.push(
            b"ply\nformat ascii 1.0\nelement range_grid 2\nproperty list uchar int vertex_indices\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n1 0\n0\n1 2 3 4 5 6\n0 0 0 0 0 0\n1 1 1 9 9 9\n4 0 1 2 0\n"
                .to_vec(),
        );
        let mut be = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty double x\nproperty float y\nproperty short z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
        for i in 0..3i16 {
            be.extend_from_slice(&(i as f64).to_be_bytes());
            be.extend_from_slice(&(i as f32).to_be_bytes());
            be.extend_from_slice(&i.to_be_bytes());
        }
        be.push(3);
        (0..3u32).for_each(|i| be.extend_from_slice(&i.to_be_bytes()));
        inputs.push(be);

        for input in &inputs {
            assert!(parse(input).is_ok());
            for len in 0..input.len() {
                let _ = parse(&input[..len]);
            }
            for i in 0..input.len() {
                for v in [0u8, 1, 3, b'\n', b' ', b'-', b'9', 0x7f, 0x80, 0xff] {
                    let mut m = input.clone();
                    m[i] = v;
                    let _ = parse(&m);
                }
            }
        }
    }
}
