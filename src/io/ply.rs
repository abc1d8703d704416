//! PLY point clouds and meshes, in the dialects MeshLab and CloudCompare write and open.
//!
//! The reader takes `ascii`, `binary_little_endian` and `binary_big_endian` files (version 1.0).
//! Vertex properties are matched by name, never by position; elements other than `vertex` and
//! `face` are skipped. The writer always writes `binary_little_endian`, through
//! [`write_atomic`](crate::io::atomic::write_atomic), so a failed write never leaves a half file
//! behind.
//!
//! Untrusted input never panics the reader: every read is bounds-checked, every count from the
//! header is checked against the data before it drives an allocation, and every failure is an
//! [`Error::Parse`](crate::Error::Parse) or [`Error::Unsupported`](crate::Error::Unsupported)
//! naming the file and the element, index and (for ascii) line at fault.
//!
//! One file a concept: `header` reads and checks the header (shared by both readers), `read` is
//! the whole-file reader, `write` the writers, `stream` the chunked reader and writer for scans
//! larger than memory.

use crate::cloud::PointCloud;

mod header;
mod read;
mod stream;
mod write;

pub use read::{parse_ply, read_ply};
pub use stream::{PlyChunkWriter, PlyStream, StreamedHeader};
pub use write::{check_writable, write_ply, write_ply_ascii, write_ply_to};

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

/// The unit tests' shared data: a small PLY with every property, and the readers' errors.
#[cfg(test)]
mod test_support {
    use std::path::Path;

    use super::*;
    use crate::cloud::Colors;
    use crate::error::Result;

    pub const P: &str = "unit.ply";

    pub fn parse(text: &[u8]) -> Result<PlyData> {
        parse_ply(text, Path::new(P))
    }

    pub fn err(text: &[u8]) -> String {
        let e = parse(text).expect_err("expected an error");
        let s = e.to_string();
        assert!(s.contains(P), "error does not name the file: {s}");
        s
    }

    pub fn sample() -> PlyData {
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

    pub fn to_bytes(data: &PlyData) -> Vec<u8> {
        let mut out = Vec::new();
        write_ply_to(&mut out, data).unwrap();
        out
    }
}
