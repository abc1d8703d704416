//! Writing PLY: binary little-endian (or ascii) with the properties the data has, validated
//! first and written through [`write_atomic`], so a failed write never leaves a half file.

use std::io::Write;
use std::path::Path;

use super::PlyData;
use super::header::{MAX_COUNT, role_of};
use crate::cloud::{Colors, PointCloud};
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;

/// Writes `data` to `path` as binary little-endian PLY, through a temporary file and a rename.
///
/// Coordinates are written as `float` unless some coordinate's magnitude exceeds 1e5 (scanner
/// files with georeferenced offsets), then as `double`. The data is validated first: every
/// per-vertex array must have one entry per vertex, scalar names must be non-empty, free of
/// whitespace and distinct from the standard property names, faces must refer to existing
/// vertices, and alpha must fit the colour depth; a violation is [`Error::InvalidParam`] and
/// leaves `path` untouched.
pub fn write_ply(path: &Path, data: &PlyData) -> Result<()> {
    let layout = Layout::check(data)?;
    write_atomic(path, |w| write_body(w, data, &layout))
}

/// Writes `data` to `path` as ascii PLY, otherwise exactly as [`write_ply`] (the same header
/// with `format ascii 1.0`, the same types, checks and atomic rename): one line per vertex and
/// per face. Every float is written as the shortest decimal that reads back as the same value
/// (a `float` property as the shortest decimal of its exact double value), so the file reads
/// back to the same numbers as the binary one.
pub fn write_ply_ascii(path: &Path, data: &PlyData) -> Result<()> {
    let layout = Layout::check(data)?;
    write_atomic(path, |w| write_body_ascii(w, data, &layout))
}

/// Checks that [`write_ply`] can write `data` (the rules it states), without writing anything:
/// the same [`Error::InvalidParam`] it would return.
pub fn check_writable(data: &PlyData) -> Result<()> {
    Layout::check(data).map(|_| ())
}

/// Writes `data` as binary little-endian PLY to any writer; see [`write_ply`]. Invalid data is an
/// error of kind [`std::io::ErrorKind::InvalidInput`], and then nothing is written.
pub fn write_ply_to(w: &mut impl Write, data: &PlyData) -> std::io::Result<()> {
    let layout =
        Layout::check(data).map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e.to_string()))?;
    write_body(w, data, &layout)
}

/// Coordinates beyond this magnitude are written as `double`: an f32 has only about 0.008 units
/// of resolution at 1e5, which would destroy georeferenced scanner coordinates.
const DOUBLE_ABOVE: f64 = 1e5;

/// Flush the record buffer to the writer at this size.
const CHUNK: usize = 1 << 16;

/// Decisions made while validating, used when writing.
pub(super) struct Layout {
    double: bool,
}

impl Layout {
    pub(super) fn check(data: &PlyData) -> Result<Layout> {
        let cloud = &data.cloud;
        let n = cloud.points.len();
        let same_len = |name: &str, len: usize| {
            if len == n {
                Ok(())
            } else {
                Err(Error::invalid_param(name, format!("{name} has {len} entries for {n} vertices")))
            }
        };
        if n as u64 > MAX_COUNT || data.faces.len() as u64 > MAX_COUNT {
            return Err(Error::invalid_param(
                "cloud",
                format!("{n} vertices and {} faces, at most {MAX_COUNT} each", data.faces.len()),
            ));
        }
        if let Some(normals) = &cloud.normals {
            same_len("normals", normals.len())?;
        }
        if let Some(colors) = &cloud.colors {
            same_len("colors", colors.len())?;
        }
        if let Some(alpha) = &data.alpha {
            same_len("alpha", alpha.len())?;
            // With 8-bit colours alpha is written as uchar too.
            if let Some(Colors::Rgb8(_)) = cloud.colors
                && let Some(i) = alpha.iter().position(|&a| a > 255)
            {
                return Err(Error::invalid_param(
                    "alpha",
                    format!("alpha {} at vertex {i} does not fit the uchar alpha written with 8-bit colours", alpha[i]),
                ));
            }
        }
        for (k, s) in data.scalars.iter().enumerate() {
            let field = format!("scalars[{k}]");
            if s.name.is_empty() || s.name.chars().any(|c| c.is_whitespace() || c.is_control()) {
                return Err(Error::invalid_param(
                    field,
                    format!("scalar field name `{}` must be non-empty and contain no whitespace", s.name),
                ));
            }
            if role_of(&s.name).is_some() {
                return Err(Error::invalid_param(
                    field,
                    format!(
                        "scalar field name `{}` is a standard property name (coordinates, normals, colours)",
                        s.name
                    ),
                ));
            }
            if data.scalars[..k].iter().any(|t| t.name == s.name) {
                return Err(Error::invalid_param(field, format!("two scalar fields are named `{}`", s.name)));
            }
            same_len(&format!("scalar field `{}`", s.name), s.values.len())?;
        }
        // Indices are written as `int`.
        let limit = n.min(i32::MAX as usize + 1);
        for (i, f) in data.faces.iter().enumerate() {
            if let Some(&v) = f.iter().find(|&&v| v as usize >= limit) {
                return Err(Error::invalid_param(
                    "faces",
                    format!("face {i} refers to vertex {v}, but there are {n} vertices"),
                ));
            }
        }
        Ok(Layout { double: Layout::coordinates_are_double(cloud) })
    }

    /// Whether the coordinates are written as `double`.
    fn coordinates_are_double(cloud: &PointCloud) -> bool {
        cloud.points.iter().flatten().any(|c| c.abs() > DOUBLE_ABOVE)
    }
}

fn write_body(w: &mut impl Write, data: &PlyData, layout: &Layout) -> std::io::Result<()> {
    write_header(w, data, data.cloud.points.len(), data.faces.len(), layout.double)?;
    write_vertex_records(w, data, layout.double)?;
    write_face_records(w, &data.faces)
}

/// [`write_body`] in ascii: the same header and values, as text.
fn write_body_ascii(w: &mut impl Write, data: &PlyData, layout: &Layout) -> std::io::Result<()> {
    write_header_in(w, data, data.cloud.points.len(), data.faces.len(), layout.double, "ascii")?;
    write_vertex_lines(w, data, layout.double)?;
    let mut buf = String::with_capacity(CHUNK + 256);
    for f in &data.faces {
        buf.push_str(&format!("3 {} {} {}\n", f[0], f[1], f[2]));
        if buf.len() >= CHUNK {
            w.write_all(buf.as_bytes())?;
            buf.clear();
        }
    }
    w.write_all(buf.as_bytes())
}

/// Every vertex as an ascii line, the values in the order of the header [`write_header_in`]
/// writes. Floats go through `f64`'s shortest round-trip decimal (exact for `float` values too).
fn write_vertex_lines(w: &mut impl Write, data: &PlyData, double: bool) -> std::io::Result<()> {
    use std::fmt::Write as _;
    let cloud = &data.cloud;
    let mut buf = String::with_capacity(CHUNK + 256);
    for i in 0..cloud.points.len() {
        let mut values: Vec<String> = Vec::with_capacity(16);
        // Coordinates as `float` are the f32 the binary writer would write.
        for &c in &cloud.points[i] {
            values.push(ascii_float(if double { c } else { c as f32 as f64 }));
        }
        if let Some(normals) = &cloud.normals {
            values.extend(normals[i].iter().map(|&c| ascii_float(c as f64)));
        }
        match &cloud.colors {
            Some(Colors::Rgb8(c)) => values.extend(c[i].iter().map(|v| v.to_string())),
            Some(Colors::Rgb16(c)) => values.extend(c[i].iter().map(|v| v.to_string())),
            None => {}
        }
        if let Some(alpha) = &data.alpha {
            values.push(alpha[i].to_string());
        }
        for s in &data.scalars {
            values.push(ascii_float(s.values[i] as f64));
        }
        let _ = writeln!(buf, "{}", values.join(" "));
        if buf.len() >= CHUNK {
            w.write_all(buf.as_bytes())?;
            buf.clear();
        }
    }
    w.write_all(buf.as_bytes())
}

/// The shortest decimal that reads back as `v`: plain between 1e-4 and 1e15, else with an
/// exponent (`1e-30`), which every PLY reader's strtod takes; `nan`, `inf` as Rust spells them.
fn ascii_float(v: f64) -> String {
    if v == 0.0 || (1e-4..1e15).contains(&v.abs()) || !v.is_finite() { format!("{v}") } else { format!("{v:e}") }
}

/// The header for `n` vertices and `n_faces` faces with the properties `data` has.
pub(super) fn write_header(w: &mut impl Write, data: &PlyData, n: usize, n_faces: usize, double: bool) -> std::io::Result<()> {
    write_header_in(w, data, n, n_faces, double, "binary_little_endian")
}

/// [`write_header`] with the `format` line naming `format`.
fn write_header_in(
    w: &mut impl Write,
    data: &PlyData,
    n: usize,
    n_faces: usize,
    double: bool,
    format: &str,
) -> std::io::Result<()> {
    let cloud = &data.cloud;
    let mut h = String::new();
    h.push_str(&format!("ply\nformat {format} 1.0\n"));
    h.push_str(&format!("comment generated by photofuse {}\n", env!("CARGO_PKG_VERSION")));
    h.push_str(&format!("element vertex {n}\n"));
    let coord = if double { "double" } else { "float" };
    for c in ["x", "y", "z"] {
        h.push_str(&format!("property {coord} {c}\n"));
    }
    if cloud.normals.is_some() {
        h.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    let channel = match cloud.colors {
        Some(Colors::Rgb8(_)) => "uchar",
        // Alpha without colours is written as ushort, which holds every u16 value.
        Some(Colors::Rgb16(_)) | None => "ushort",
    };
    if cloud.colors.is_some() {
        for c in ["red", "green", "blue"] {
            h.push_str(&format!("property {channel} {c}\n"));
        }
    }
    if data.alpha.is_some() {
        h.push_str(&format!("property {channel} alpha\n"));
    }
    for s in &data.scalars {
        h.push_str(&format!("property float {}\n", s.name));
    }
    if n_faces > 0 {
        h.push_str(&format!("element face {n_faces}\nproperty list uchar int vertex_indices\n"));
    }
    h.push_str("end_header\n");
    w.write_all(h.as_bytes())
}

/// Every vertex record of `data` (all per-vertex arrays have one entry per vertex, checked by
/// `Layout::check`).
pub(super) fn write_vertex_records(w: &mut impl Write, data: &PlyData, double: bool) -> std::io::Result<()> {
    let cloud = &data.cloud;
    let mut buf: Vec<u8> = Vec::with_capacity(CHUNK + 256);
    for i in 0..cloud.points.len() {
        let p = cloud.points[i];
        if double {
            p.iter().for_each(|c| buf.extend_from_slice(&c.to_le_bytes()));
        } else {
            p.iter().for_each(|&c| buf.extend_from_slice(&(c as f32).to_le_bytes()));
        }
        if let Some(normals) = &cloud.normals {
            normals[i].iter().for_each(|c| buf.extend_from_slice(&c.to_le_bytes()));
        }
        match &cloud.colors {
            Some(Colors::Rgb8(c)) => {
                buf.extend_from_slice(&c[i]);
                if let Some(alpha) = &data.alpha {
                    buf.push(alpha[i] as u8);
                }
            }
            Some(Colors::Rgb16(c)) => c[i].iter().for_each(|v| buf.extend_from_slice(&v.to_le_bytes())),
            None => {}
        }
        if let (Some(alpha), false) = (&data.alpha, matches!(cloud.colors, Some(Colors::Rgb8(_)))) {
            buf.extend_from_slice(&alpha[i].to_le_bytes());
        }
        for s in &data.scalars {
            buf.extend_from_slice(&s.values[i].to_le_bytes());
        }
        if buf.len() >= CHUNK {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)
}

/// Triangles as `list uchar int` records.
pub(super) fn write_face_records(w: &mut impl Write, faces: &[[u32; 3]]) -> std::io::Result<()> {
    let mut buf: Vec<u8> = Vec::with_capacity(CHUNK + 256);
    for f in faces {
        buf.push(3);
        f.iter().for_each(|&v| buf.extend_from_slice(&(v as i32).to_le_bytes()));
        if buf.len() >= CHUNK {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ply::read_ply;
    use crate::io::ply::test_support::{parse, sample, to_bytes};
    use crate::io::ply::ScalarField;

    #[test]
    fn writer_chooses_double_for_large_coordinates() {
        let mut data = sample();
        let text = to_bytes(&data);
        assert!(text.windows(16).any(|w| w == b"property float x"));
        data.cloud.points[3][1] = -2.5e5;
        let text = to_bytes(&data);
        assert!(text.windows(17).any(|w| w == b"property double x"));
        assert_eq!(parse(&text).unwrap().cloud.points, data.cloud.points);
    }

    #[test]
    fn writer_header_is_as_documented() {
        let mut data = sample();
        data.cloud.colors = Some(Colors::Rgb16(vec![[1, 2, 3]; 5]));
        let bytes = to_bytes(&data);
        let end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        let header = std::str::from_utf8(&bytes[..end]).unwrap();
        let expected = format!(
            "ply\nformat binary_little_endian 1.0\ncomment generated by photofuse {}\nelement vertex 5\n\
             property float x\nproperty float y\nproperty float z\n\
             property float nx\nproperty float ny\nproperty float nz\n\
             property ushort red\nproperty ushort green\nproperty ushort blue\nproperty ushort alpha\n\
             property float quality\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n",
            env!("CARGO_PKG_VERSION")
        );
        assert_eq!(header, expected);
        // 5 vertices of 3*4 + 3*4 + 4*2 + 4 bytes, 2 faces of 1 + 3*4 bytes.
        assert_eq!(bytes.len() - end, 5 * 36 + 2 * 13);
    }

    #[test]
    fn writer_validation() {
        let check = |data: &PlyData, field: &str, what: &str| {
            let e = Layout::check(data).err().expect("expected invalid data");
            assert!(matches!(e, Error::InvalidParam { .. }), "{e:?}");
            let s = e.to_string();
            assert!(s.contains(field) && s.contains(what), "{s}");
            let io = write_ply_to(&mut Vec::new(), data).unwrap_err();
            assert_eq!(io.kind(), std::io::ErrorKind::InvalidInput);
        };
        let mut d = sample();
        d.cloud.normals.as_mut().unwrap().pop();
        check(&d, "normals", "normals has 4 entries for 5 vertices");
        let mut d = sample();
        d.cloud.colors = Some(Colors::Rgb16(vec![[0; 3]; 6]));
        check(&d, "colors", "6 entries for 5 vertices");
        let mut d = sample();
        d.alpha = Some(vec![0; 2]);
        check(&d, "alpha", "2 entries");
        let mut d = sample();
        d.alpha.as_mut().unwrap()[3] = 256;
        check(&d, "alpha", "vertex 3");
        let mut d = sample();
        d.scalars[0].values.push(0.0);
        check(&d, "quality", "6 entries for 5 vertices");
        for bad in ["", "two words", "tab\t", "new\nline"] {
            let mut d = sample();
            d.scalars[0].name = bad.into();
            check(&d, "scalars[0]", "no whitespace");
        }
        let mut d = sample();
        d.scalars[0].name = "nx".into();
        check(&d, "scalars[0]", "standard property name");
        let mut d = sample();
        d.scalars.push(d.scalars[0].clone());
        check(&d, "scalars[1]", "two scalar fields");
        let mut d = sample();
        d.faces.push([0, 5, 1]);
        check(&d, "faces", "face 2 refers to vertex 5");
    }

    /// What the ascii writer writes for `data`, and where its header ends.
    fn ascii_bytes(data: &PlyData) -> (Vec<u8>, usize) {
        let layout = Layout::check(data).unwrap();
        let mut out = Vec::new();
        write_body_ascii(&mut out, data, &layout).unwrap();
        let end = out.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        (out, end)
    }

    #[test]
    fn ascii_writer_reads_back_as_the_binary_one() {
        let mut rng_state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            rng_state ^= rng_state << 13;
            rng_state ^= rng_state >> 7;
            rng_state ^= rng_state << 17;
            (rng_state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut variants = Vec::new();
        let mut d = sample();
        // Values with no short decimal: the f32 0.1 (0.100000001490116...), random mantissas.
        d.cloud.points[1] = [0.1f32 as f64, next() as f32 as f64, (next() * 1e3) as f32 as f64];
        d.cloud.normals.as_mut().unwrap()[2] = [next() as f32, 1e-30, -7.0e30];
        d.scalars[0].values[4] = next() as f32;
        variants.push(d.clone());
        d.cloud.points[3] = [next() * 4e5, next(), 0.1]; // double coordinates
        d.cloud.colors = Some(Colors::Rgb16(vec![[65535, 0, 12345]; 5]));
        variants.push(d.clone());
        d.cloud.colors = None;
        d.cloud.normals = None;
        d.faces.clear();
        variants.push(d);
        for data in variants {
            let binary = to_bytes(&data);
            let (ascii, end) = ascii_bytes(&data);
            let bin_end = binary.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
            let header = std::str::from_utf8(&ascii[..end]).unwrap();
            let bin_header = std::str::from_utf8(&binary[..bin_end]).unwrap();
            assert_eq!(header, bin_header.replace("format binary_little_endian 1.0", "format ascii 1.0"));
            assert_eq!(parse(&ascii).unwrap(), parse(&binary).unwrap());
            let lines = std::str::from_utf8(&ascii[end..]).unwrap().lines().count();
            assert_eq!(lines, data.cloud.points.len() + data.faces.len());
        }
    }

    #[test]
    fn ascii_writer_goes_through_the_atomic_writer_and_checks_first() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.ply");
        write_ply_ascii(&path, &sample()).unwrap();
        assert_eq!(read_ply(&path).unwrap(), parse(&to_bytes(&sample())).unwrap());
        let mut bad = sample();
        bad.faces.push([0, 9, 1]);
        let e = write_ply_ascii(&dir.path().join("b.ply"), &bad).unwrap_err().to_string();
        assert!(e.contains("face 2 refers to vertex 9"), "{e}");
        assert!(!dir.path().join("b.ply").exists());
    }

    #[test]
    fn alpha_without_colours_round_trips() {
        let mut d = sample();
        d.cloud.colors = None;
        d.alpha = Some(vec![0, 1, 300, 65535, 7]);
        assert_eq!(parse(&to_bytes(&d)).unwrap(), d);
    }
}
