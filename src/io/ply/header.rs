//! The PLY header, read once for both readers (the whole file, [`super::read_ply`], and the
//! stream, [`super::PlyStream`]): the format, the elements and their properties with every count
//! checked, and what the vertex and face properties mean to photofuse.

use std::path::Path;

use crate::error::{Error, Result};

/// Element counts above this are refused as absurd: face indices are `u32`, and no scan has
/// four billion of anything.
pub(super) const MAX_COUNT: u64 = u32::MAX as u64;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Format {
    Ascii,
    BinaryLe,
    BinaryBe,
}

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Ty {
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
    pub(super) fn from_name(name: &str) -> Option<Ty> {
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

    pub(super) fn name(self) -> &'static str {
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

    pub(super) fn size(self) -> usize {
        match self {
            Ty::I8 | Ty::U8 => 1,
            Ty::I16 | Ty::U16 => 2,
            Ty::I32 | Ty::U32 | Ty::F32 => 4,
            Ty::F64 => 8,
        }
    }

    pub(super) fn is_float(self) -> bool {
        matches!(self, Ty::F32 | Ty::F64)
    }

    /// The inclusive value range of an integer type.
    pub(super) fn int_range(self) -> Option<(i64, i64)> {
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
    pub(super) fn decode(self, b: &[u8], big: bool) -> Option<f64> {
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
pub(super) enum Kind {
    Scalar(Ty),
    List { count: Ty, item: Ty },
}

#[derive(Debug, Clone)]
pub(super) struct Property {
    pub(super) name: String,
    pub(super) kind: Kind,
}

#[derive(Debug, Clone)]
pub(super) struct Element {
    pub(super) name: String,
    pub(super) count: usize,
    pub(super) props: Vec<Property>,
}

impl Element {
    pub(super) fn has_lists(&self) -> bool {
        self.props.iter().any(|p| matches!(p.kind, Kind::List { .. }))
    }

    /// Bytes of one binary record with every list empty.
    pub(super) fn min_binary_size(&self) -> usize {
        self.props
            .iter()
            .map(|p| match p.kind {
                Kind::Scalar(ty) => ty.size(),
                Kind::List { count, .. } => count.size(),
            })
            .sum()
    }
}

/// A checked header and what its properties mean: the one reading of a PLY header, which the
/// whole-file reader and the stream share.
pub(super) struct Header {
    pub(super) format: Format,
    pub(super) elements: Vec<Element>,
    /// Offset of the first byte after the `end_header` line.
    pub(super) data_start: usize,
    /// Number of lines up to and including `end_header`.
    pub(super) lines: usize,
    /// Which vertex property feeds what.
    pub(super) vertex_plan: VertexPlan,
    /// The vertex element's count.
    pub(super) vertex_count: usize,
    /// The face element's vertex list property, when the file has faces.
    pub(super) face_list: Option<usize>,
}

impl Header {
    /// Face records (polygons before fan triangulation); 0 without a face list.
    pub(super) fn face_records(&self) -> usize {
        match self.face_list {
            Some(_) => self.elements.iter().find(|e| e.name == "face").map_or(0, |e| e.count),
            None => 0,
        }
    }
}

fn unsupported(path: &Path, message: impl Into<String>) -> Error {
    Error::Unsupported { path: path.to_path_buf(), message: message.into() }
}

/// Reads and checks the header at the start of `bytes` (the whole file, or its first bytes):
/// its syntax, then what every vertex and face property means, so that header problems are
/// reported as such and not as a failure somewhere in the data.
pub(super) fn parse_header(bytes: &[u8], path: &Path) -> Result<Header> {
    let (format, elements, data_start, lines) = parse_lines(bytes, path)?;
    let vertex_el = elements
        .iter()
        .find(|e| e.name == "vertex")
        .ok_or_else(|| Error::parse(path, "the header declares no `vertex` element"))?;
    let vertex_plan = VertexPlan::new(vertex_el, path)?;
    let vertex_count = vertex_el.count;
    let face_list = match elements.iter().find(|e| e.name == "face") {
        Some(el) => face_list_property(el, path)?,
        None => None,
    };
    Ok(Header { format, elements, data_start, lines, vertex_plan, vertex_count, face_list })
}

/// The header's lines: the format, the elements with their properties, where the data starts
/// and the number of header lines.
fn parse_lines(bytes: &[u8], path: &Path) -> Result<(Format, Vec<Element>, usize, usize)> {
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
    Ok((format, elements, data_start, lines))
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

// What the vertex and face properties mean.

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

pub(super) fn role_of(name: &str) -> Option<usize> {
    ROLE_NAMES.iter().position(|names| names.contains(&name))
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum ColorKind {
    /// `uchar` channels.
    U8,
    /// `ushort` channels.
    U16,
    /// `float` or `double` channels in 0..1, stored as 8 bits.
    Unit,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum AlphaKind {
    /// `uchar` or `ushort`, kept as it is.
    Int,
    /// `float` or `double` in 0..1, scaled by this.
    Unit(f64),
}

/// Which vertex property feeds what, as indices into the element's properties.
pub(super) struct VertexPlan {
    pub(super) xyz: [usize; 3],
    pub(super) normals: Option<[usize; 3]>,
    pub(super) colors: Option<([usize; 3], ColorKind)>,
    pub(super) alpha: Option<(usize, AlphaKind)>,
    pub(super) scalars: Vec<(usize, String)>,
}

impl VertexPlan {
    /// Whether property `k` feeds anything.
    pub(super) fn uses(&self, k: usize) -> bool {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ply::test_support::P;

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
}
