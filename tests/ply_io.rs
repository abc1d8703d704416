//! PLY reading and writing through the public API: round trips, the dialects MeshLab and
//! CloudCompare write, hand-built ascii and big-endian files, and every error case.

use std::path::{Path, PathBuf};

use photofuse::io::ply::*;
use photofuse::{Colors, Error, PointCloud};

/// Writes `bytes` to a file named `name` in a fresh temporary folder.
fn file_with(name: &str, bytes: &[u8]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    (dir, path)
}

fn read_bytes(name: &str, bytes: &[u8]) -> photofuse::Result<PlyData> {
    let (_dir, path) = file_with(name, bytes);
    read_ply(&path)
}

/// Reads `bytes` as a file named `name`, expects an error naming the file, returns its text.
fn error_of(name: &str, bytes: &[u8]) -> (Error, String) {
    let e = read_bytes(name, bytes).expect_err("expected an error");
    let s = e.to_string();
    assert!(s.contains(name), "error does not name the file: {s}");
    assert!(matches!(e, Error::Parse { .. } | Error::Unsupported { .. }), "{e:?}");
    (e, s)
}

fn assert_contains(s: &str, parts: &[&str]) {
    for p in parts {
        assert!(s.contains(p), "`{s}` does not contain `{p}`");
    }
}

fn round_trip(data: &PlyData) -> PlyData {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("round.ply");
    write_ply(&path, data).unwrap();
    read_ply(&path).unwrap()
}

/// A cloud with every optional part; coordinates are exact in f32 unless `offset` is large.
fn full(n: usize, offset: f64, colors: Colors, alpha: Vec<u16>) -> PlyData {
    PlyData {
        cloud: PointCloud {
            points: (0..n).map(|i| [offset + i as f64 * 0.25, -(i as f64) * 0.5, (i % 7) as f64 * 0.125]).collect(),
            normals: Some((0..n).map(|i| [(i % 3) as f32 * 0.5, 1.0, -0.25]).collect()),
            colors: Some(colors),
        },
        alpha: Some(alpha),
        faces: (0..n.saturating_sub(2) as u32).map(|i| [i, i + 1, i + 2]).collect(),
        scalars: vec![
            ScalarField { name: "scalar_Intensity".into(), values: (0..n).map(|i| i as f32 * 0.1).collect() },
            ScalarField { name: "quality".into(), values: (0..n).map(|i| -(i as f32)).collect() },
        ],
    }
}

const XYZ: &str = "property float x\nproperty float y\nproperty float z\n";

fn ascii(header_body: &str, data: &str) -> Vec<u8> {
    format!("ply\nformat ascii 1.0\n{header_body}end_header\n{data}").into_bytes()
}

// ---------------------------------------------------------------------------------------------
// Round trips
// ---------------------------------------------------------------------------------------------

#[test]
fn round_trip_float_coordinates_rgb8() {
    let n = 50;
    let data =
        full(n, 0.0, Colors::Rgb8((0..n).map(|i| [i as u8, 255 - i as u8, 7]).collect()), (0..n as u16).collect());
    assert_eq!(round_trip(&data), data);
}

#[test]
fn round_trip_double_coordinates_rgb16() {
    // Georeferenced scanner coordinates: f32 would lose the millimetres.
    let n = 40;
    let mut data = full(
        n,
        0.0,
        Colors::Rgb16((0..n as u16).map(|i| [i * 1000, 65535 - i, 3]).collect()),
        (0..n as u16).map(|i| i * 1500).collect(),
    );
    for p in &mut data.cloud.points {
        p[0] += 512_345.678_9;
        p[1] += 5_412_345.001_2;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("geo.ply");
    write_ply(&path, &data).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let text = String::from_utf8_lossy(&bytes);
    assert_contains(&text, &["property double x", "property ushort red", "property ushort alpha"]);
    assert_eq!(read_ply(&path).unwrap(), data);
}

#[test]
fn round_trip_plain_points_and_empty_cloud() {
    let plain = PlyData {
        cloud: PointCloud::from_points(vec![[1.0, 2.0, 3.0], [-4.5, 0.0, 1e-3f32 as f64]]),
        ..Default::default()
    };
    assert_eq!(round_trip(&plain), plain);
    let empty = PlyData::default();
    assert_eq!(round_trip(&empty), empty);
}

#[test]
fn round_trip_200k_vertices() {
    let n = 200_000;
    let data = full(
        n,
        1.0,
        Colors::Rgb8((0..n).map(|i| [(i % 256) as u8, (i / 256 % 256) as u8, 9]).collect()),
        (0..n).map(|i| (i % 256) as u16).collect(),
    );
    assert_eq!(round_trip(&data), data);
}

#[test]
fn write_to_memory_equals_file() {
    let data = full(10, 0.0, Colors::Rgb8(vec![[1, 2, 3]; 10]), vec![4; 10]);
    let mut mem = Vec::new();
    write_ply_to(&mut mem, &data).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.ply");
    write_ply(&path, &data).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), mem);
    assert_eq!(parse_ply(&mem, Path::new("mem.ply")).unwrap(), data);
}

#[test]
fn invalid_data_is_refused_and_leaves_no_file() {
    let mut data = full(6, 0.0, Colors::Rgb8(vec![[0; 3]; 6]), vec![0; 6]);
    data.cloud.normals.as_mut().unwrap().truncate(5);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.ply");
    let e = write_ply(&path, &data).unwrap_err();
    assert!(matches!(e, Error::InvalidParam { .. }), "{e:?}");
    assert_contains(&e.to_string(), &["normals has 5 entries for 6 vertices"]);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);

    let mut data = full(6, 0.0, Colors::Rgb8(vec![[0; 3]; 6]), vec![0; 6]);
    data.scalars[1].name = "my quality".into();
    let e = write_ply(&path, &data).unwrap_err();
    assert_contains(&e.to_string(), &["my quality", "whitespace"]);
}

// ---------------------------------------------------------------------------------------------
// Hand-written ascii files
// ---------------------------------------------------------------------------------------------

#[test]
fn ascii_with_comments_obj_info_and_range_grids() {
    // range_grid (a list element, as in the Stanford scans) both before and after the vertices,
    // and a camera element with scalars.
    let text = ascii(
        "comment a scan\nobj_info num_cols 2\nobj_info num_rows 2\n\
         element range_grid 4\nproperty list uchar int vertex_indices\n\
         element vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
         element camera 1\nproperty float view_px\nproperty float view_py\n\
         element range_grid_after 2\nproperty list uchar int vertex_indices\nproperty uchar flag\n\
         comment comments may appear anywhere\n",
        "1 0\n0\n1 1\n1 2\n\
         0.5 1.5 -2\n1 2 3\n  4   5   6  \n\
         100 200\n\
         2 7 8 1\n0 0\n\n  \n",
    );
    let d = read_bytes("grid.ply", &text).unwrap();
    assert_eq!(d.cloud.points, vec![[0.5, 1.5, -2.0], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    assert!(d.faces.is_empty() && d.scalars.is_empty() && d.cloud.normals.is_none() && d.cloud.colors.is_none());
}

#[test]
fn ascii_properties_in_unusual_order() {
    let text = ascii(
        "element vertex 2\nproperty uchar blue\nproperty float nz\nproperty double z\nproperty uchar flags\n\
         property float confidence\nproperty uchar green\nproperty float y\nproperty float nx\nproperty uchar red\n\
         property float ny\nproperty float x\n",
        "3 0.5 30 1 0.9 2 20 0.25 1 0.75 10\n\
         6 -1 31 0 0.8 5 21 0 4 0 11\n",
    );
    let d = read_bytes("order.ply", &text).unwrap();
    assert_eq!(d.cloud.points, vec![[10.0, 20.0, 30.0], [11.0, 21.0, 31.0]]);
    assert_eq!(d.cloud.normals, Some(vec![[0.25, 0.75, 0.5], [0.0, 0.0, -1.0]]));
    assert_eq!(d.cloud.colors, Some(Colors::Rgb8(vec![[1, 2, 3], [4, 5, 6]])));
    // `flags` is an integer and skipped; `confidence` is a float and kept.
    assert_eq!(d.scalars, vec![ScalarField { name: "confidence".into(), values: vec![0.9, 0.8] }]);
}

#[test]
fn ascii_vertex_index_and_quads() {
    let text = ascii(
        &format!(
            "element vertex 5\n{XYZ}element face 3\nproperty uchar flags\nproperty list uchar uint vertex_index\n"
        ),
        "0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 2 0\n\
         0 4 0 1 2 3\n\
         1 3 1 4 2\n\
         0 5 0 1 4 2 3\n",
    );
    let d = read_bytes("quads.ply", &text).unwrap();
    assert_eq!(d.faces, vec![[0, 1, 2], [0, 2, 3], [1, 4, 2], [0, 1, 4], [0, 4, 2], [0, 2, 3]]);
}

#[test]
fn ascii_float_colours_and_aliases() {
    let text = ascii(
        &format!(
            "element vertex 3\n{XYZ}property float diffuse_red\nproperty double g\nproperty float b\nproperty float alpha\n"
        ),
        "0 0 0 0 0.5 1 1\n0 0 0 -0.5 1.5 0.2 0.5\n0 0 0 0.999 0.001 0.5019 0\n",
    );
    let d = read_bytes("fcol.ply", &text).unwrap();
    assert_eq!(d.cloud.colors, Some(Colors::Rgb8(vec![[0, 128, 255], [0, 255, 51], [255, 0, 128]])));
    assert_eq!(d.alpha, Some(vec![255, 128, 0]));
}

#[test]
fn ascii_ushort_colours_are_rgb16() {
    let text = ascii(
        &format!(
            "element vertex 2\n{XYZ}property ushort red\nproperty ushort green\nproperty ushort blue\nproperty uchar alpha\n"
        ),
        "1 2 3 65535 0 300 200\n4 5 6 1 2 3 0\n",
    );
    let d = read_bytes("c16.ply", &text).unwrap();
    assert_eq!(d.cloud.colors, Some(Colors::Rgb16(vec![[65535, 0, 300], [1, 2, 3]])));
    assert_eq!(d.alpha, Some(vec![200, 0]));
}

#[test]
fn trailing_whitespace_in_ascii_and_bytes_in_binary_are_tolerated() {
    let text = ascii(&format!("element vertex 1\n{XYZ}"), "1 2 3\n\n \t \r\n");
    assert_eq!(read_bytes("ws.ply", &text).unwrap().cloud.points, vec![[1.0, 2.0, 3.0]]);
    let data = PlyData { cloud: PointCloud::from_points(vec![[1.0, 2.0, 3.0]]), ..Default::default() };
    let mut bytes = Vec::new();
    write_ply_to(&mut bytes, &data).unwrap();
    bytes.extend_from_slice(b"\0\0garbage");
    assert_eq!(read_bytes("tail.ply", &bytes).unwrap(), data);
}

// ---------------------------------------------------------------------------------------------
// Hand-built binary files
// ---------------------------------------------------------------------------------------------

/// Appends numbers in one byte order.
struct Bytes {
    out: Vec<u8>,
    big: bool,
}

impl Bytes {
    fn new(header: &str, big: bool) -> Self {
        Bytes { out: header.as_bytes().to_vec(), big }
    }
    fn f32(&mut self, v: f32) -> &mut Self {
        self.out.extend_from_slice(&if self.big { v.to_be_bytes() } else { v.to_le_bytes() });
        self
    }
    fn f64(&mut self, v: f64) -> &mut Self {
        self.out.extend_from_slice(&if self.big { v.to_be_bytes() } else { v.to_le_bytes() });
        self
    }
    fn i32(&mut self, v: i32) -> &mut Self {
        self.out.extend_from_slice(&if self.big { v.to_be_bytes() } else { v.to_le_bytes() });
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.out.extend_from_slice(&if self.big { v.to_be_bytes() } else { v.to_le_bytes() });
        self
    }
    fn i16(&mut self, v: i16) -> &mut Self {
        self.out.extend_from_slice(&if self.big { v.to_be_bytes() } else { v.to_le_bytes() });
        self
    }
    fn u16(&mut self, v: u16) -> &mut Self {
        self.out.extend_from_slice(&if self.big { v.to_be_bytes() } else { v.to_le_bytes() });
        self
    }
    fn u8(&mut self, v: u8) -> &mut Self {
        self.out.push(v);
        self
    }
}

#[test]
fn binary_big_endian_built_byte_by_byte() {
    let header = "ply\nformat binary_big_endian 1.0\ncomment built by hand\n\
        element range_grid 2\nproperty list uchar int vertex_indices\n\
        element vertex 4\nproperty double x\nproperty float y\nproperty short z\nproperty uint flags\n\
        property ushort red\nproperty ushort green\nproperty ushort blue\nproperty double scalar_Distance\n\
        element material 1\nproperty uchar ambient_red\nproperty float shininess\n\
        element face 1\nproperty list ushort uint vertex_indices\nproperty char tag\n\
        element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n";
    let mut b = Bytes::new(header, true);
    b.u8(2).i32(7).i32(-8).u8(0);
    for i in 0..4u16 {
        b.f64(1e6 + i as f64).f32(-0.5 * i as f32).i16(-(i as i16)).u32(0xdead_beef);
        b.u16(i).u16(1000 + i).u16(65535 - i).f64(i as f64 * 0.25);
    }
    b.u8(9).f32(2.0);
    b.u16(4).u32(0).u32(1).u32(2).u32(3).u8(0xff);
    b.i32(0).i32(1);
    let d = read_bytes("big.ply", &b.out).unwrap();
    assert_eq!(
        d.cloud.points,
        vec![[1e6, 0.0, 0.0], [1e6 + 1.0, -0.5, -1.0], [1e6 + 2.0, -1.0, -2.0], [1e6 + 3.0, -1.5, -3.0]]
    );
    assert_eq!(
        d.cloud.colors,
        Some(Colors::Rgb16(vec![[0, 1000, 65535], [1, 1001, 65534], [2, 1002, 65533], [3, 1003, 65532]]))
    );
    assert_eq!(d.faces, vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(d.scalars, vec![ScalarField { name: "scalar_Distance".into(), values: vec![0.0, 0.25, 0.5, 0.75] }]);

    // The same content little-endian gives the same data.
    let mut l = Bytes::new(&header.replace("binary_big_endian", "binary_little_endian"), false);
    l.u8(2).i32(7).i32(-8).u8(0);
    for i in 0..4u16 {
        l.f64(1e6 + i as f64).f32(-0.5 * i as f32).i16(-(i as i16)).u32(0xdead_beef);
        l.u16(i).u16(1000 + i).u16(65535 - i).f64(i as f64 * 0.25);
    }
    l.u8(9).f32(2.0);
    l.u16(4).u32(0).u32(1).u32(2).u32(3).u8(0xff);
    l.i32(0).i32(1);
    assert_eq!(read_bytes("little.ply", &l.out).unwrap(), d);
}

#[test]
fn meshlab_style_file() {
    // What MeshLab writes for a coloured mesh with per-vertex quality.
    let header = "ply\nformat binary_little_endian 1.0\ncomment VCGLIB generated\n\
        element vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
        property float nx\nproperty float ny\nproperty float nz\n\
        property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n\
        property float quality\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    let mut b = Bytes::new(header, false);
    for i in 0..3u8 {
        b.f32(i as f32).f32(0.0).f32(1.0).f32(0.0).f32(0.0).f32(1.0);
        b.u8(10 * i).u8(20 * i).u8(30 * i).u8(255).f32(0.5 * i as f32);
    }
    b.u8(3).i32(0).i32(1).i32(2);
    let d = read_bytes("meshlab.ply", &b.out).unwrap();
    assert_eq!(d.cloud.points, vec![[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [2.0, 0.0, 1.0]]);
    assert_eq!(d.cloud.normals, Some(vec![[0.0, 0.0, 1.0]; 3]));
    assert_eq!(d.cloud.colors, Some(Colors::Rgb8(vec![[0, 0, 0], [10, 20, 30], [20, 40, 60]])));
    assert_eq!(d.alpha, Some(vec![255; 3]));
    assert_eq!(d.scalars, vec![ScalarField { name: "quality".into(), values: vec![0.0, 0.5, 1.0] }]);
    assert_eq!(d.faces, vec![[0, 1, 2]]);
    // Writing it back gives the same data.
    assert_eq!(round_trip(&d), d);
}

#[test]
fn cloudcompare_style_file() {
    // CloudCompare writes colours before normals and scalar fields as `scalar_<name>`.
    let header = "ply\nformat binary_little_endian 1.0\ncomment Created by CloudCompare v2.13\n\
        obj_info Generated by CloudCompare!\nelement vertex 2\n\
        property double x\nproperty double y\nproperty double z\n\
        property uchar red\nproperty uchar green\nproperty uchar blue\n\
        property float nx\nproperty float ny\nproperty float nz\nproperty float scalar_Intensity\nend_header\n";
    let mut b = Bytes::new(header, false);
    b.f64(100.125).f64(-3.5).f64(0.1).u8(1).u8(2).u8(3).f32(0.0).f32(1.0).f32(0.0).f32(0.75);
    b.f64(7.0).f64(8.0).f64(9.0).u8(4).u8(5).u8(6).f32(1.0).f32(0.0).f32(0.0).f32(-2.0);
    let d = read_bytes("cloudcompare.ply", &b.out).unwrap();
    assert_eq!(d.cloud.points, vec![[100.125, -3.5, 0.1], [7.0, 8.0, 9.0]]);
    assert_eq!(d.cloud.colors, Some(Colors::Rgb8(vec![[1, 2, 3], [4, 5, 6]])));
    assert_eq!(d.cloud.normals, Some(vec![[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]));
    assert_eq!(d.scalars, vec![ScalarField { name: "scalar_Intensity".into(), values: vec![0.75, -2.0] }]);
    assert!(d.alpha.is_none() && d.faces.is_empty());

    // The ascii spelling of the same file reads the same (0.1 is exact in both: f64 tokens).
    let text = ascii(
        "comment Created by CloudCompare v2.13\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\n\
         property float nx\nproperty float ny\nproperty float nz\nproperty float scalar_Intensity\n",
        "100.125 -3.5 0.1 1 2 3 0 1 0 0.75\n7 8 9 4 5 6 1 0 0 -2\n",
    );
    assert_eq!(read_bytes("cloudcompare_ascii.ply", &text).unwrap(), d);
}

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

#[test]
fn error_not_a_ply_file() {
    let (_, s) = error_of("notply.ply", b"OFF\n3 1 0\n");
    assert_contains(&s, &["not a PLY file", "`ply`"]);
    error_of("empty.ply", b"");
    error_of("plyx.ply", b"plyx\nformat ascii 1.0\nend_header\n");
}

#[test]
fn error_missing_end_header() {
    let (_, s) = error_of("noend.ply", format!("ply\nformat ascii 1.0\nelement vertex 1\n{XYZ}1 2 3\n").as_bytes());
    assert_contains(&s, &["missing `end_header`"]);
}

#[test]
fn error_unknown_format_and_version() {
    let (e, s) = error_of(
        "fmt.ply",
        &format!("ply\nformat binary_middle_endian 1.0\nelement vertex 0\n{XYZ}end_header\n").into_bytes(),
    );
    assert!(matches!(e, Error::Unsupported { .. }));
    assert_contains(&s, &["binary_middle_endian"]);
    let (_, s) =
        error_of("ver.ply", &format!("ply\nformat ascii 2.0\nelement vertex 0\n{XYZ}end_header\n").into_bytes());
    assert_contains(&s, &["version", "2.0"]);
    let (_, s) = error_of("nofmt.ply", &format!("ply\nelement vertex 0\n{XYZ}end_header\n").into_bytes());
    assert_contains(&s, &["no `format` line"]);
}

#[test]
fn error_unsupported_property_type() {
    let (e, s) =
        error_of("i64.ply", &ascii(&format!("element vertex 1\n{XYZ}property int64 timestamp\n"), "1 2 3 4\n"));
    assert!(matches!(e, Error::Unsupported { .. }), "{e:?}");
    assert_contains(&s, &["int64", "timestamp", "vertex", "line 7"]);
    let (e, s) = error_of(
        "list64.ply",
        &ascii(&format!("element vertex 0\n{XYZ}element face 0\nproperty list uchar uint64 vertex_indices\n"), ""),
    );
    assert!(matches!(e, Error::Unsupported { .. }));
    assert_contains(&s, &["uint64", "vertex_indices", "face"]);
    let (e, s) = error_of(
        "intcol.ply",
        &ascii(
            &format!("element vertex 1\n{XYZ}property int red\nproperty int green\nproperty int blue\n"),
            "1 2 3 4 5 6\n",
        ),
    );
    assert!(matches!(e, Error::Unsupported { .. }));
    assert_contains(&s, &["colour property `red`", "int"]);
    let (_, s) = error_of(
        "mixcol.ply",
        &ascii(
            &format!("element vertex 1\n{XYZ}property uchar red\nproperty ushort green\nproperty uchar blue\n"),
            "1 2 3 4 5 6\n",
        ),
    );
    assert_contains(&s, &["mixed types", "`green` ushort"]);
}

#[test]
fn error_truncated_binary() {
    let n = 5000;
    let data = PlyData {
        cloud: PointCloud::from_points((0..n).map(|i| [i as f64, 0.0, 0.0]).collect()),
        ..Default::default()
    };
    let mut bytes = Vec::new();
    write_ply_to(&mut bytes, &data).unwrap();
    // Cut vertex 1234 in the middle.
    let header_len = bytes.len() - n * 12;
    bytes.truncate(header_len + 1234 * 12 + 5);
    let (_, s) = error_of("cut.ply", &bytes);
    assert_contains(&s, &["truncated", "vertex 1234 of 5000"]);

    // Truncated inside a face list, and inside a skipped element.
    let mut b = Bytes::new(
        "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty uchar x\nproperty uchar y\nproperty uchar z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n",
        false,
    );
    b.u8(0).u8(0).u8(0).u8(1).u8(0).u8(0).u8(0).u8(1).u8(0);
    b.u8(3).i32(0).i32(1).i32(2).u8(3).i32(0);
    assert_contains(&error_of("face.ply", &b.out).1, &["truncated", "face 1 of 2"]);
    let mut b = Bytes::new(
        &format!(
            "ply\nformat binary_big_endian 1.0\nelement vertex 0\n{XYZ}element camera 3\nproperty float a\nproperty double b\nend_header\n"
        ),
        true,
    );
    b.f32(0.0).f64(1.0).f32(0.0);
    assert_contains(&error_of("camera.ply", &b.out).1, &["truncated", "camera 1 of 3"]);
}

#[test]
fn error_ascii_wrong_token_count() {
    let header = format!("element vertex 3\n{XYZ}");
    let (_, s) = error_of("few.ply", &ascii(&header, "1 2 3\n4 5\n7 8 9\n"));
    assert_contains(&s, &["line 9", "vertex 1", "2 values, expected 3"]);
    let (_, s) = error_of("many.ply", &ascii(&header, "1 2 3\n4 5 6\n7 8 9 10\n"));
    assert_contains(&s, &["line 10", "vertex 2", "4 values, expected 3"]);
    // A face whose list is shorter than its count says.
    let (_, s) = error_of(
        "list.ply",
        &ascii(
            &format!("{header}element face 1\nproperty list uchar int vertex_indices\n"),
            "1 2 3\n4 5 6\n7 8 9\n4 0 1 2\n",
        ),
    );
    assert_contains(&s, &["line 13", "face 0"]);
}

#[test]
fn error_non_numeric_token() {
    let (_, s) = error_of("nan.ply", &ascii(&format!("element vertex 2\n{XYZ}"), "1 2 3\n4 five 6\n"));
    assert_contains(&s, &["`five`", "not a number", "line 9", "vertex 1", "property `y`"]);
}

#[test]
fn error_counts_that_do_not_match_the_data() {
    let header = format!("element vertex 3\n{XYZ}");
    let (_, s) = error_of("short.ply", &ascii(&header, "1 2 3\n4 5 6\n"));
    assert_contains(&s, &["truncated", "vertex 2 of 3"]);
    let (_, s) = error_of("long.ply", &ascii(&header, "1 2 3\n4 5 6\n7 8 9\n10 11 12\n"));
    assert_contains(&s, &["extra data", "line 11", "counts do not match"]);
}

#[test]
fn error_negative_or_absurd_count() {
    let (_, s) = error_of("neg.ply", &ascii(&format!("element vertex -1\n{XYZ}"), ""));
    assert_contains(&s, &["negative count -1", "vertex", "line 3"]);
    let (_, s) = error_of("absurd.ply", &ascii(&format!("element vertex 123456789012345\n{XYZ}"), "1 2 3\n"));
    assert_contains(&s, &["absurd count 123456789012345", "vertex"]);
    // A large but representable count with no data is a truncation, found without allocating.
    let (_, s) = error_of(
        "big.ply",
        format!("ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n{XYZ}end_header\n").as_bytes(),
    );
    assert_contains(&s, &["truncated", "vertex 0 of 4000000000"]);
}

#[test]
fn error_missing_coordinates_or_vertex_element() {
    let (_, s) = error_of("noz.ply", &ascii("element vertex 1\nproperty float x\nproperty float y\n", "1 2\n"));
    assert_contains(&s, &["no property `z`"]);
    let (_, s) = error_of("novertex.ply", &ascii("element camera 0\nproperty float x\n", ""));
    assert_contains(&s, &["no `vertex` element"]);
}

#[test]
fn error_bad_faces() {
    let header = format!("element vertex 3\n{XYZ}element face 2\nproperty list uchar int vertex_indices\n");
    let (_, s) = error_of("two.ply", &ascii(&header, "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n2 0 1\n"));
    assert_contains(&s, &["face 1", "2 vertices", "at least 3", "line 14"]);
    let (_, s) = error_of("index.ply", &ascii(&header, "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n3 0 1 2\n"));
    assert_contains(&s, &["face 0", "vertex 3", "3 vertices"]);
    let (_, s) = error_of("negidx.ply", &ascii(&header, "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 -1 2\n"));
    assert_contains(&s, &["face 1", "vertex -1"]);
}

#[test]
fn error_missing_file_names_path() {
    let e = read_ply(Path::new("/nonexistent-dir/scan.ply")).unwrap_err();
    assert!(matches!(e, Error::Io { .. }));
    assert_contains(&e.to_string(), &["/nonexistent-dir/scan.ply"]);
}

/// Not run by default: `cargo test --release --test ply_io -- --ignored --nocapture`.
#[test]
#[ignore]
fn timing_2m_vertices() {
    let n = 2_000_000;
    let data = full(n, 0.0, Colors::Rgb8(vec![[1, 2, 3]; n]), vec![255; n]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.ply");
    let t = std::time::Instant::now();
    write_ply(&path, &data).unwrap();
    let written = t.elapsed();
    let t = std::time::Instant::now();
    let back = read_ply(&path).unwrap();
    let read = t.elapsed();
    println!("2M vertices with faces: write {written:?}, read {read:?}");
    assert_eq!(back.cloud.points.len(), n);
}
