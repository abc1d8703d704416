//! PLY point clouds and meshes, in the dialects MeshLab and CloudCompare write and open.
//!
//! The reader takes `ascii`, `binary_little_endian` and `binary_big_endian` files (version 1.0).
//! Vertex properties are matched by name, never by position; elements other than `vertex` and
//! `face` are skipped. The writer always writes `binary_little_endian`, through
//! [`write_atomic`], so a failed write never leaves a half file behind.
//!
//! Untrusted input never panics the reader: every read is bounds-checked, every count from the
//! header is checked against the data before it drives an allocation, and every failure is an
//! [`Error::Parse`] or [`Error::Unsupported`] naming the file and the element, index and (for
//! ascii) line at fault.

use std::io::Write;
use std::path::Path;

use crate::cloud::{Colors, PointCloud};
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;

mod stream;
pub use stream::{PlyChunkWriter, PlyStream, StreamedHeader};

/// A named per-vertex scalar field (written as `property float <name>`; CloudCompare shows
/// `scalar_*` names as scalar fields, MeshLab shows `quality`).
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarField {
    pub name: String,
    pub values: Vec<f32>,
}

/// What a PLY file holds that photofuse uses.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlyData {
    /// Points, with normals and colours when the file has them.
    pub cloud: PointCloud,
    /// Per-vertex alpha: `uchar` and `ushort` values as they are, float values scaled to the
    /// colour depth (255, or 65535 with 16-bit colours).
    pub alpha: Option<Vec<u16>>,
    /// Triangles; polygons are fan-triangulated on reading.
    pub faces: Vec<[u32; 3]>,
    /// Vertex properties of type float or double that are not coordinates, normals or colours.
    pub scalars: Vec<ScalarField>,
}

/// Reads a PLY file. The whole file is read into memory, then parsed.
pub fn read_ply(path: &Path) -> Result<PlyData> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_ply(&bytes, path)
}

/// Parses the bytes of a PLY file; `path` is only used in error messages.
pub fn parse_ply(bytes: &[u8], path: &Path) -> Result<PlyData> {
    let header = parse_header(bytes, path)?;
    let vertex_el = header
        .elements
        .iter()
        .find(|e| e.name == "vertex")
        .ok_or_else(|| Error::parse(path, "the header declares no `vertex` element"))?;
    // Resolve what every property means before touching the data, so header problems are
    // reported as such and not as a failure somewhere in the data.
    let vertex_plan = VertexPlan::new(vertex_el, path)?;
    let face_list = match header.elements.iter().find(|e| e.name == "face") {
        Some(el) => face_list_property(el, path)?,
        None => None,
    };

    let data = bytes.get(header.data_start..).unwrap_or(&[]);
    let mut body = Body { data, pos: 0, format: header.format, line: header.lines, file_len: bytes.len(), path };
    let mut out = PlyData::default();
    for el in &header.elements {
        match el.name.as_str() {
            "vertex" => read_vertices(&mut body, el, &vertex_plan, &mut out)?,
            "face" => match face_list {
                Some(list) => out.faces = read_faces(&mut body, el, list, vertex_el.count)?,
                None => skip_element(&mut body, el)?,
            },
            _ => skip_element(&mut body, el)?,
        }
    }
    body.finish()?;
    Ok(out)
}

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

// ---------------------------------------------------------------------------------------------
// Header
// ---------------------------------------------------------------------------------------------

/// Element counts above this are refused as absurd: face indices are `u32`, and no scan has
/// four billion of anything.
const MAX_COUNT: u64 = u32::MAX as u64;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Ascii,
    BinaryLe,
    BinaryBe,
}

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ty {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Ty {
    fn from_name(name: &str) -> Option<Ty> {
        Some(match name {
            "char" | "int8" => Ty::I8,
            "uchar" | "uint8" => Ty::U8,
            "short" | "int16" => Ty::I16,
            "ushort" | "uint16" => Ty::U16,
            "int" | "int32" => Ty::I32,
            "uint" | "uint32" => Ty::U32,
            "float" | "float32" => Ty::F32,
            "double" | "float64" => Ty::F64,
            _ => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            Ty::I8 => "char",
            Ty::U8 => "uchar",
            Ty::I16 => "short",
            Ty::U16 => "ushort",
            Ty::I32 => "int",
            Ty::U32 => "uint",
            Ty::F32 => "float",
            Ty::F64 => "double",
        }
    }

    fn size(self) -> usize {
        match self {
            Ty::I8 | Ty::U8 => 1,
            Ty::I16 | Ty::U16 => 2,
            Ty::I32 | Ty::U32 | Ty::F32 => 4,
            Ty::F64 => 8,
        }
    }

    fn is_float(self) -> bool {
        matches!(self, Ty::F32 | Ty::F64)
    }

    /// The inclusive value range of an integer type.
    fn int_range(self) -> Option<(i64, i64)> {
        Some(match self {
            Ty::I8 => (i8::MIN.into(), i8::MAX.into()),
            Ty::U8 => (0, u8::MAX.into()),
            Ty::I16 => (i16::MIN.into(), i16::MAX.into()),
            Ty::U16 => (0, u16::MAX.into()),
            Ty::I32 => (i32::MIN.into(), i32::MAX.into()),
            Ty::U32 => (0, u32::MAX.into()),
            Ty::F32 | Ty::F64 => return None,
        })
    }

    /// Decodes one binary value; every type up to 32-bit integers is exact in `f64`.
    /// `None` when `b` is not exactly `self.size()` long.
    #[inline]
    fn decode(self, b: &[u8], big: bool) -> Option<f64> {
        macro_rules! num {
            ($t:ty) => {{
                let a = b.try_into().ok()?;
                (if big { <$t>::from_be_bytes(a) } else { <$t>::from_le_bytes(a) }) as f64
            }};
        }
        Some(match self {
            Ty::I8 => num!(i8),
            Ty::U8 => num!(u8),
            Ty::I16 => num!(i16),
            Ty::U16 => num!(u16),
            Ty::I32 => num!(i32),
            Ty::U32 => num!(u32),
            Ty::F32 => num!(f32),
            Ty::F64 => num!(f64),
        })
    }
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Scalar(Ty),
    List { count: Ty, item: Ty },
}

#[derive(Debug, Clone)]
struct Property {
    name: String,
    kind: Kind,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

impl Element {
    fn has_lists(&self) -> bool {
        self.props.iter().any(|p| matches!(p.kind, Kind::List { .. }))
    }

    /// Bytes of one binary record with every list empty.
    fn min_binary_size(&self) -> usize {
        self.props
            .iter()
            .map(|p| match p.kind {
                Kind::Scalar(ty) => ty.size(),
                Kind::List { count, .. } => count.size(),
            })
            .sum()
    }
}

struct Header {
    format: Format,
    elements: Vec<Element>,
    /// Offset of the first byte after the `end_header` line.
    data_start: usize,
    /// Number of lines up to and including `end_header`.
    lines: usize,
}

fn unsupported(path: &Path, message: impl Into<String>) -> Error {
    Error::Unsupported { path: path.to_path_buf(), message: message.into() }
}

fn parse_header(bytes: &[u8], path: &Path) -> Result<Header> {
    let first = bytes.split(|&b| b == b'\n').next().unwrap_or_default();
    if first.trim_ascii() != b"ply" {
        return Err(Error::parse(path, "not a PLY file: it does not start with a `ply` line"));
    }

    // Find `end_header` first, so that a missing one is reported as such rather than as the
    // first data line being a bad header line.
    let mut pos = 0;
    let mut lines = 0;
    let data_start = loop {
        let Some(rest) = bytes.get(pos..).filter(|r| !r.is_empty()) else {
            return Err(Error::parse(path, "missing `end_header`: the header never ends"));
        };
        let len = rest.iter().position(|&b| b == b'\n');
        lines += 1;
        let next = len.map_or(bytes.len(), |l| pos + l + 1);
        if rest[..len.unwrap_or(rest.len())].trim_ascii() == b"end_header" {
            break next;
        }
        pos = next;
    };

    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for (i, raw) in bytes[..data_start].split(|&b| b == b'\n').enumerate().skip(1) {
        let lineno = i + 1;
        let raw = raw.trim_ascii();
        let keyword = raw.split(|b| b.is_ascii_whitespace()).next().unwrap_or_default();
        // Comments may be in any encoding (Latin-1 is common), so they are skipped unread.
        if raw.is_empty() || keyword == b"comment" || keyword == b"obj_info" {
            continue;
        }
        let line =
            std::str::from_utf8(raw).map_err(|_| Error::parse(path, format!("header line {lineno} is not text")))?;
        let tokens: Vec<&str> = line.split_ascii_whitespace().collect();
        match tokens.as_slice() {
            ["format", name, version] => {
                if format.is_some() {
                    return Err(Error::parse(path, format!("header line {lineno}: a second `format` line")));
                }
                format = Some(match *name {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::BinaryLe,
                    "binary_big_endian" => Format::BinaryBe,
                    other => return Err(unsupported(path, format!("format `{other}` (header line {lineno})"))),
                });
                if version.parse::<f64>() != Ok(1.0) {
                    return Err(unsupported(
                        path,
                        format!("format version `{version}` (header line {lineno}), only 1.0 is known"),
                    ));
                }
            }
            ["element", name, count] => {
                let count = parse_count(count, name, lineno, path)?;
                if (*name == "vertex" || *name == "face") && elements.iter().any(|e| e.name == *name) {
                    return Err(Error::parse(path, format!("header line {lineno}: a second `{name}` element")));
                }
                elements.push(Element { name: name.to_string(), count, props: Vec::new() });
            }
            ["property", rest @ ..] => {
                let Some(el) = elements.last_mut() else {
                    return Err(Error::parse(path, format!("header line {lineno}: a property before any element")));
                };
                let ty = |t: &str, prop: &str| {
                    Ty::from_name(t).ok_or_else(|| {
                        unsupported(
                            path,
                            format!(
                                "property type `{t}` of property `{prop}` in element `{}` (header line {lineno})",
                                el.name
                            ),
                        )
                    })
                };
                let (name, kind) = match rest {
                    ["list", count, item, name] => {
                        (*name, Kind::List { count: ty(count, name)?, item: ty(item, name)? })
                    }
                    [t, name] if *t != "list" => (*name, Kind::Scalar(ty(t, name)?)),
                    _ => return Err(Error::parse(path, format!("header line {lineno}: cannot read `{line}`"))),
                };
                if let Kind::List { count, .. } = kind
                    && count.is_float()
                {
                    return Err(unsupported(
                        path,
                        format!(
                            "list property `{name}` in element `{}` has a {} count (header line {lineno})",
                            el.name,
                            count.name()
                        ),
                    ));
                }
                el.props.push(Property { name: name.to_string(), kind });
            }
            ["end_header"] => break,
            _ => return Err(Error::parse(path, format!("header line {lineno}: cannot read `{line}`"))),
        }
    }
    let format = format.ok_or_else(|| Error::parse(path, "the header has no `format` line"))?;
    Ok(Header { format, elements, data_start, lines })
}

/// An element count: a non-negative integer no larger than [`MAX_COUNT`].
fn parse_count(s: &str, element: &str, lineno: usize, path: &Path) -> Result<usize> {
    let digits = |d: &str| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit());
    let at = format!("element `{element}` (header line {lineno})");
    if let Some(d) = s.strip_prefix('-')
        && digits(d)
    {
        return Err(Error::parse(path, format!("negative count {s} for {at}")));
    }
    if !digits(s.strip_prefix('+').unwrap_or(s)) {
        return Err(Error::parse(path, format!("count `{s}` of {at} is not an integer")));
    }
    match s.parse::<u64>() {
        Ok(n) if n <= MAX_COUNT => {
            usize::try_from(n).map_err(|_| Error::parse(path, format!("absurd count {s} for {at}")))
        }
        _ => Err(Error::parse(path, format!("absurd count {s} for {at}; at most {MAX_COUNT} is accepted"))),
    }
}

// ---------------------------------------------------------------------------------------------
// What the vertex and face properties mean
// ---------------------------------------------------------------------------------------------

/// The names of the properties photofuse interprets, by role: x, y, z, nx, ny, nz, red, green,
/// blue, alpha. These names are never returned (or written) as scalar fields.
const ROLE_NAMES: [&[&str]; 10] = [
    &["x"],
    &["y"],
    &["z"],
    &["nx"],
    &["ny"],
    &["nz"],
    &["red", "r", "diffuse_red"],
    &["green", "g", "diffuse_green"],
    &["blue", "b", "diffuse_blue"],
    &["alpha", "a", "diffuse_alpha"],
];

fn role_of(name: &str) -> Option<usize> {
    ROLE_NAMES.iter().position(|names| names.contains(&name))
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ColorKind {
    /// `uchar` channels.
    U8,
    /// `ushort` channels.
    U16,
    /// `float` or `double` channels in 0..1, stored as 8 bits.
    Unit,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum AlphaKind {
    /// `uchar` or `ushort`, kept as it is.
    Int,
    /// `float` or `double` in 0..1, scaled by this.
    Unit(f64),
}

/// Which vertex property feeds what, as indices into the element's properties.
struct VertexPlan {
    xyz: [usize; 3],
    normals: Option<[usize; 3]>,
    colors: Option<([usize; 3], ColorKind)>,
    alpha: Option<(usize, AlphaKind)>,
    scalars: Vec<(usize, String)>,
}

impl VertexPlan {
    /// Whether property `k` feeds anything.
    fn uses(&self, k: usize) -> bool {
        self.xyz.contains(&k)
            || self.normals.is_some_and(|n| n.contains(&k))
            || self.colors.is_some_and(|(c, _)| c.contains(&k))
            || self.alpha.is_some_and(|(a, _)| a == k)
            || self.scalars.iter().any(|(s, _)| *s == k)
    }

    fn new(el: &Element, path: &Path) -> Result<VertexPlan> {
        for (i, p) in el.props.iter().enumerate() {
            if el.props[..i].iter().any(|q| q.name == p.name) {
                return Err(Error::parse(path, format!("element `vertex` has two properties named `{}`", p.name)));
            }
        }
        let mut slots: [Option<(usize, Ty)>; 10] = [None; 10];
        let mut scalars = Vec::new();
        for (i, p) in el.props.iter().enumerate() {
            match (role_of(&p.name), p.kind) {
                // With aliases (`red` and `diffuse_red`) the first one wins.
                (Some(role), Kind::Scalar(ty)) => {
                    slots[role].get_or_insert((i, ty));
                }
                (Some(_), Kind::List { .. }) => {
                    return Err(Error::parse(
                        path,
                        format!("property `{}` of element `vertex` is a list, not a number", p.name),
                    ));
                }
                (None, Kind::Scalar(ty)) if ty.is_float() => scalars.push((i, p.name.clone())),
                // Integer and list properties photofuse has no use for (flags, ...).
                _ => {}
            }
        }
        let coord = |k: usize| {
            slots[k]
                .map(|s| s.0)
                .ok_or_else(|| Error::parse(path, format!("element `vertex` has no property `{}`", ROLE_NAMES[k][0])))
        };
        let xyz = [coord(0)?, coord(1)?, coord(2)?];
        let normals = match (slots[3], slots[4], slots[5]) {
            (Some(a), Some(b), Some(c)) => Some([a.0, b.0, c.0]),
            _ => None,
        };
        let colors = match (slots[6], slots[7], slots[8]) {
            (Some(r), Some(g), Some(b)) => Some(([r.0, g.0, b.0], color_kind(el, [r, g, b], path)?)),
            _ => None,
        };
        let alpha = match slots[9] {
            None => None,
            Some((i, ty)) => Some((
                i,
                match ty {
                    Ty::U8 | Ty::U16 => AlphaKind::Int,
                    Ty::F32 | Ty::F64 => {
                        AlphaKind::Unit(if matches!(colors, Some((_, ColorKind::U16))) { 65535.0 } else { 255.0 })
                    }
                    _ => {
                        return Err(unsupported(
                            path,
                            format!(
                                "alpha property `{}` of type {}; photofuse reads uchar, ushort, float or double alpha",
                                el.props[i].name,
                                ty.name()
                            ),
                        ));
                    }
                },
            )),
        };
        Ok(VertexPlan { xyz, normals, colors, alpha, scalars })
    }
}

fn color_kind(el: &Element, channels: [(usize, Ty); 3], path: &Path) -> Result<ColorKind> {
    let mut kinds = [ColorKind::U8; 3];
    for (k, &(i, ty)) in kinds.iter_mut().zip(&channels) {
        *k = match ty {
            Ty::U8 => ColorKind::U8,
            Ty::U16 => ColorKind::U16,
            Ty::F32 | Ty::F64 => ColorKind::Unit,
            _ => {
                return Err(unsupported(
                    path,
                    format!(
                        "colour property `{}` of type {}; photofuse reads uchar, ushort, float or double colours",
                        el.props[i].name,
                        ty.name()
                    ),
                ));
            }
        };
    }
    if kinds[1] != kinds[0] || kinds[2] != kinds[0] {
        let desc: Vec<String> =
            channels.iter().map(|&(i, ty)| format!("`{}` {}", el.props[i].name, ty.name())).collect();
        return Err(unsupported(path, format!("colour properties of mixed types ({})", desc.join(", "))));
    }
    Ok(kinds[0])
}

/// The index of the face element's `vertex_indices` (or `vertex_index`) list, if any.
fn face_list_property(el: &Element, path: &Path) -> Result<Option<usize>> {
    let found = el.props.iter().enumerate().find(|(_, p)| p.name == "vertex_indices" || p.name == "vertex_index");
    match found {
        Some((i, p)) => match p.kind {
            Kind::List { item, .. } if !item.is_float() => Ok(Some(i)),
            Kind::List { item, .. } => Err(unsupported(
                path,
                format!("face property `{}` has {} indices; indices must be integers", p.name, item.name()),
            )),
            Kind::Scalar(_) => Err(Error::parse(path, format!("face property `{}` is not a list", p.name))),
        },
        None if el.count > 0 => {
            Err(Error::parse(path, "element `face` has no `vertex_indices` (or `vertex_index`) list property"))
        }
        None => Ok(None),
    }
}

// ---------------------------------------------------------------------------------------------
// Data
// ---------------------------------------------------------------------------------------------

/// The data after the header, read record by record.
struct Body<'a> {
    data: &'a [u8],
    pos: usize,
    format: Format,
    /// Ascii: the number of the last line read.
    line: usize,
    file_len: usize,
    path: &'a Path,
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

    fn truncated(&self, el: &Element, index: usize) -> Error {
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
    fn record(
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
    fn finish(&mut self) -> Result<()> {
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
struct VertexSink<'p> {
    plan: &'p VertexPlan,
    points: Vec<[f64; 3]>,
    normals: Option<Vec<[f32; 3]>>,
    colors: Option<ColorBuf>,
    alpha: Option<Vec<u16>>,
    scalars: Vec<Vec<f32>>,
}

impl<'p> VertexSink<'p> {
    fn new(plan: &'p VertexPlan, cap: usize) -> Self {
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
    fn push(&mut self, vals: &[f64]) {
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

    fn finish(self, out: &mut PlyData) {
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

fn read_vertices(body: &mut Body, el: &Element, plan: &VertexPlan, out: &mut PlyData) -> Result<()> {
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
fn push_face(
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

// ---------------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------------

/// Coordinates beyond this magnitude are written as `double`: an f32 has only about 0.008 units
/// of resolution at 1e5, which would destroy georeferenced scanner coordinates.
const DOUBLE_ABOVE: f64 = 1e5;

/// Flush the record buffer to the writer at this size.
const CHUNK: usize = 1 << 16;

/// Decisions made while validating, used when writing.
struct Layout {
    double: bool,
}

impl Layout {
    fn check(data: &PlyData) -> Result<Layout> {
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
fn write_header(w: &mut impl Write, data: &PlyData, n: usize, n_faces: usize, double: bool) -> std::io::Result<()> {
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
fn write_vertex_records(w: &mut impl Write, data: &PlyData, double: bool) -> std::io::Result<()> {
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
fn write_face_records(w: &mut impl Write, faces: &[[u32; 3]]) -> std::io::Result<()> {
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

    const P: &str = "unit.ply";

    fn parse(text: &[u8]) -> Result<PlyData> {
        parse_ply(text, Path::new(P))
    }

    fn err(text: &[u8]) -> String {
        let e = parse(text).expect_err("expected an error");
        let s = e.to_string();
        assert!(s.contains(P), "error does not name the file: {s}");
        s
    }

    fn sample() -> PlyData {
        let n = 5;
        PlyData {
            cloud: PointCloud {
                points: (0..n).map(|i| [i as f64 * 0.5, -(i as f64), 2.0 + i as f64 * 0.25]).collect(),
                normals: Some((0..n).map(|i| [0.0, 1.0, i as f32 * 0.125]).collect()),
                colors: Some(Colors::Rgb8((0..n).map(|i| [i as u8, 100, 255 - i as u8]).collect())),
            },
            alpha: Some((0..n as u16).map(|i| i * 50).collect()),
            faces: vec![[0, 1, 2], [2, 3, 4]],
            scalars: vec![ScalarField { name: "quality".into(), values: (0..n).map(|i| i as f32 * 1.5).collect() }],
        }
    }

    fn to_bytes(data: &PlyData) -> Vec<u8> {
        let mut out = Vec::new();
        write_ply_to(&mut out, data).unwrap();
        out
    }

    #[test]
    fn type_names_and_aliases() {
        for (names, ty, size) in [
            (["char", "int8"], Ty::I8, 1),
            (["uchar", "uint8"], Ty::U8, 1),
            (["short", "int16"], Ty::I16, 2),
            (["ushort", "uint16"], Ty::U16, 2),
            (["int", "int32"], Ty::I32, 4),
            (["uint", "uint32"], Ty::U32, 4),
            (["float", "float32"], Ty::F32, 4),
            (["double", "float64"], Ty::F64, 8),
        ] {
            for name in names {
                assert_eq!(Ty::from_name(name), Some(ty), "{name}");
            }
            assert_eq!(ty.size(), size);
        }
        assert_eq!(Ty::from_name("int64"), None);
        assert_eq!(Ty::from_name("list"), None);
    }

    #[test]
    fn decode_both_endians() {
        assert_eq!(Ty::I16.decode(&(-2i16).to_be_bytes(), true), Some(-2.0));
        assert_eq!(Ty::U32.decode(&7u32.to_le_bytes(), false), Some(7.0));
        assert_eq!(Ty::F64.decode(&1.5f64.to_be_bytes(), true), Some(1.5));
        assert_eq!(Ty::F32.decode(&[0, 0], false), None);
    }

    #[test]
    fn counts() {
        let p = Path::new(P);
        assert_eq!(parse_count("0", "vertex", 3, p).unwrap(), 0);
        assert_eq!(parse_count("4294967295", "vertex", 3, p).unwrap(), u32::MAX as usize);
        let e = parse_count("-5", "vertex", 3, p).unwrap_err().to_string();
        assert!(e.contains("negative") && e.contains("vertex") && e.contains("line 3"), "{e}");
        let e = parse_count("4294967296", "face", 4, p).unwrap_err().to_string();
        assert!(e.contains("absurd") && e.contains("face"), "{e}");
        let e = parse_count("99999999999999999999999", "face", 4, p).unwrap_err().to_string();
        assert!(e.contains("absurd"), "{e}");
        let e = parse_count("12x", "face", 4, p).unwrap_err().to_string();
        assert!(e.contains("not an integer") && e.contains("12x"), "{e}");
    }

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
