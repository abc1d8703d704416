//! Files as other tools write them, built byte for byte here: Cyberware range scans, the face
//! list spellings of several writers, CRLF headers, truncated files, decimal commas, COLMAP models
//! with gaps in their ids, and MeshLab projects as MeshLab 2020.09 and 2023.12 saved them
//! (captured from those versions). Each either loads with the values asserted, or fails naming
//! the file, the line or byte, and the cause.

use std::path::{Path, PathBuf};

use photofuse::camera::Distortion;
use photofuse::io::cameras::read_camera_set;
use photofuse::io::colmap::read_colmap;
use photofuse::io::mlp::read_mlp;
use photofuse::io::ply::{PlyData, ScalarField, read_ply};
use photofuse::{Colors, Error};

mod common;
use common::MLP_2023_12;

fn file_with(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

fn read_ply_bytes(name: &str, bytes: &[u8]) -> photofuse::Result<PlyData> {
    let dir = tempfile::tempdir().unwrap();
    read_ply(&file_with(dir.path(), name, bytes))
}

/// The error of reading `bytes` as `name`; it must name the file.
fn ply_error(name: &str, bytes: &[u8]) -> String {
    let e = read_ply_bytes(name, bytes).expect_err("expected an error");
    assert!(matches!(e, Error::Parse { .. }), "{e:?}");
    let s = e.to_string();
    assert!(s.contains(name), "the error does not name the file: {s}");
    s
}

fn assert_contains(s: &str, parts: &[&str]) {
    for p in parts {
        assert!(s.contains(p), "`{s}` does not contain `{p}`");
    }
}

/// Little- or big-endian byte builder.
struct Bytes {
    out: Vec<u8>,
    big: bool,
}

impl Bytes {
    fn new(header: &str, big: bool) -> Self {
        Bytes { out: header.as_bytes().to_vec(), big }
    }
    fn f32(&mut self, v: f32) -> &mut Self {
        self.out.extend(if self.big { v.to_be_bytes() } else { v.to_le_bytes() });
        self
    }
    fn f64(&mut self, v: f64) -> &mut Self {
        self.out.extend(if self.big { v.to_be_bytes() } else { v.to_le_bytes() });
        self
    }
    fn i32(&mut self, v: i32) -> &mut Self {
        self.out.extend(if self.big { v.to_be_bytes() } else { v.to_le_bytes() });
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.out.extend(if self.big { v.to_be_bytes() } else { v.to_le_bytes() });
        self
    }
    fn i64(&mut self, v: i64) -> &mut Self {
        self.out.extend(if self.big { v.to_be_bytes() } else { v.to_le_bytes() });
        self
    }
    fn u64(&mut self, v: u64) -> &mut Self {
        self.out.extend(if self.big { v.to_be_bytes() } else { v.to_le_bytes() });
        self
    }
    fn u8(&mut self, v: u8) -> &mut Self {
        self.out.push(v);
        self
    }
}

// ---------------------------------------------------------------------------------------------
// PLY
// ---------------------------------------------------------------------------------------------

/// The header of a Cyberware range scan as the Stanford repository's `bun000.ply` has it
/// (`obj_info` lines, the vertices, then a `range_grid` of num_cols × num_rows entries), here
/// with a 3 × 2 grid.
const CYBERWARE_OBJ_INFO: &str = "obj_info is_cyberware_data 1\nobj_info is_mesh 0\nobj_info is_warped 0\n\
obj_info is_interlaced 1\nobj_info num_cols 3\nobj_info num_rows 2\nobj_info echo_rgb_offset_x 0.013000\n\
obj_info echo_rgb_offset_y 0.153600\nobj_info echo_rgb_offset_z 0.172000\nobj_info echo_rgb_frontfocus 0.930000\n\
obj_info echo_rgb_backfocus 0.012660\nobj_info echo_rgb_pixelsize 0.000010\nobj_info echo_rgb_centerpixel 232\n\
obj_info echo_frames 512\nobj_info echo_lgincr 0.000500\n";

const CYBER_POINTS: [[f32; 3]; 4] = [
    [-0.0378297, 0.12794, 0.00447467],
    [-0.0447794, 0.128887, 0.00190497],
    [-0.0680095, 0.151244, 0.0371953],
    [0.0112, -0.05, 0.25],
];

#[test]
fn cyberware_range_scan_ascii_and_binary() {
    let header = format!(
        "ply\nformat ascii 1.0\n{CYBERWARE_OBJ_INFO}element vertex 4\nproperty float x\nproperty float y\n\
         property float z\nproperty float confidence\nelement range_grid 6\nproperty list uchar int vertex_indices\n\
         end_header\n"
    );
    let mut text = header.clone();
    for (i, p) in CYBER_POINTS.iter().enumerate() {
        text += &format!("{} {} {} {}\n", p[0], p[1], p[2], 0.25 * i as f32);
    }
    // Grid cells: empty ones hold 0, the others 1 and a vertex index.
    text += "1 0\n0\n1 1\n1 2\n0\n1 3\n";
    let d = read_ply_bytes("bun000.ply", text.as_bytes()).unwrap();
    let expect: Vec<[f64; 3]> = CYBER_POINTS.iter().map(|p| p.map(|v| v as f64)).collect();
    // ASCII tokens are parsed as f64: compare with the f32 values through f32.
    let got: Vec<[f32; 3]> = d.cloud.points.iter().map(|p| p.map(|v| v as f32)).collect();
    assert_eq!(got, CYBER_POINTS.to_vec());
    assert!(d.faces.is_empty() && d.cloud.normals.is_none() && d.cloud.colors.is_none());
    assert_eq!(d.scalars, vec![ScalarField { name: "confidence".into(), values: vec![0.0, 0.25, 0.5, 0.75] }]);

    // The same scan binary big-endian (Cyberware's SGI byte order).
    let mut b = Bytes::new(&header.replace("format ascii", "format binary_big_endian"), true);
    for (i, p) in CYBER_POINTS.iter().enumerate() {
        b.f32(p[0]).f32(p[1]).f32(p[2]).f32(0.25 * i as f32);
    }
    b.u8(1).i32(0).u8(0).u8(1).i32(1).u8(1).i32(2).u8(0).u8(1).i32(3);
    let d = read_ply_bytes("bun000_be.ply", &b.out).unwrap();
    assert_eq!(d.cloud.points, expect);
    assert_eq!(d.scalars[0].values, vec![0.0, 0.25, 0.5, 0.75]);
}

const SQUARE: [[f32; 3]; 4] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];

fn square_header(format: &str, face_props: &str) -> String {
    format!(
        "ply\nformat {format} 1.0\ncomment made by hand\nelement vertex 4\nproperty float x\nproperty float y\n\
         property float z\nelement face 2\n{face_props}end_header\n"
    )
}

#[test]
fn face_lists_as_every_writer_spells_them() {
    // `vertex_index` with sized type names (`uint8`, `int32`), binary little-endian.
    let mut b = Bytes::new(&square_header("binary_little_endian", "property list uint8 int32 vertex_index\n"), false);
    for p in SQUARE {
        b.f32(p[0]).f32(p[1]).f32(p[2]);
    }
    b.u8(3).i32(0).i32(1).i32(2).u8(3).i32(0).i32(2).i32(3);
    let d = read_ply_bytes("sized.ply", &b.out).unwrap();
    assert_eq!(d.faces, vec![[0, 1, 2], [0, 2, 3]]);

    // `list int uint` (a 4-byte count), big-endian, one quad and one triangle.
    let mut b = Bytes::new(&square_header("binary_big_endian", "property list int uint vertex_indices\n"), true);
    for p in SQUARE {
        b.f32(p[0]).f32(p[1]).f32(p[2]);
    }
    b.i32(4).u32(0).u32(1).u32(2).u32(3).i32(3).u32(3).u32(1).u32(0);
    let d = read_ply_bytes("intcount.ply", &b.out).unwrap();
    assert_eq!(d.faces, vec![[0, 1, 2], [0, 2, 3], [3, 1, 0]]);

    // The same in ascii.
    let text = square_header("ascii", "property list int uint vertex_indices\n")
        + "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n3 3 1 0\n";
    assert_eq!(
        read_ply_bytes("intcount_ascii.ply", text.as_bytes()).unwrap().faces,
        vec![[0, 1, 2], [0, 2, 3], [3, 1, 0]]
    );
}

#[test]
fn faces_with_extra_properties_as_meshlab_writes_textured_meshes() {
    // MeshLab's wedge texture coordinates and texture number, and per-face colour and flags.
    let props = "property list uchar int vertex_indices\nproperty list uchar float texcoord\nproperty int texnumber\n\
                 property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\nproperty int flags\n";
    let mut b = Bytes::new(&square_header("binary_little_endian", props), false);
    for p in SQUARE {
        b.f32(p[0]).f32(p[1]).f32(p[2]);
    }
    for (f, tri) in [[0, 1, 2], [0, 2, 3]].iter().enumerate() {
        b.u8(3);
        for &v in tri {
            b.i32(v);
        }
        b.u8(6);
        for k in 0..6 {
            b.f32(k as f32 / 6.0);
        }
        b.i32(f as i32).u8(10).u8(20).u8(30).u8(255).i32(0x20);
    }
    let d = read_ply_bytes("textured.ply", &b.out).unwrap();
    assert_eq!(d.faces, vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(d.cloud.points.len(), 4);
    assert!(d.cloud.colors.is_none(), "face colours are not vertex colours");

    // Ascii, with the vertex list after the extra properties.
    let props = "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty list uchar int vertex_indices\n\
                 property float quality\n";
    let text = square_header("ascii", props) + "0 0 0\n1 0 0\n1 1 0\n0 1 0\n1 2 3 3 0 1 2 0.5\n4 5 6 3 0 2 3 0.25\n";
    assert_eq!(read_ply_bytes("facecolour.ply", text.as_bytes()).unwrap().faces, vec![[0, 1, 2], [0, 2, 3]]);
}

#[test]
fn crlf_line_ends_and_comments_everywhere_in_the_header() {
    let header = "ply\r\nformat ascii 1.0\r\ncomment exported on Windows\r\nobj_info scanner 42\r\nelement vertex 3\r\n\
                  comment between element and property\r\nproperty double x\r\nproperty double y\r\nproperty double z\r\n\
                  property uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\ncomment before faces\r\n\
                  element face 1\r\nproperty list uchar int vertex_indices\r\ncomment last\r\nend_header\r\n";
    let text = format!("{header}0.5 -1.25 3 0 0 0\r\n1 2 3 4 5 6\r\n7 8 9 250 251 252\r\n3 0 1 2\r\n");
    let d = read_ply_bytes("crlf.ply", text.as_bytes()).unwrap();
    assert_eq!(d.cloud.points, vec![[0.5, -1.25, 3.0], [1.0, 2.0, 3.0], [7.0, 8.0, 9.0]]);
    assert_eq!(d.cloud.colors, Some(Colors::Rgb8(vec![[0, 0, 0], [4, 5, 6], [250, 251, 252]])));
    assert_eq!(d.faces, vec![[0, 1, 2]]);

    // A binary file whose header has CRLF line ends: the data starts after `end_header\r\n`.
    let bin_header = "ply\r\nformat binary_little_endian 1.0\r\ncomment crlf\r\nelement vertex 2\r\nproperty float x\r\n\
                      property float y\r\nproperty float z\r\nend_header\r\n";
    let mut b = Bytes::new(bin_header, false);
    b.f32(13.0).f32(10.0).f32(-2.5).f32(0.125).f32(1e6).f32(-7.0);
    let d = read_ply_bytes("crlf_bin.ply", &b.out).unwrap();
    assert_eq!(d.cloud.points, vec![[13.0, 10.0, -2.5], [0.125, 1e6, -7.0]]);
}

#[test]
fn header_promising_more_vertices_than_the_file_holds() {
    // Binary: 10 vertices promised, 6 and a half written; the error gives the vertex and the byte.
    let header = "ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\nproperty float y\n\
                  property float z\nend_header\n";
    let mut b = Bytes::new(header, false);
    for i in 0..6 {
        b.f32(i as f32).f32(0.0).f32(1.0);
    }
    b.f32(6.0).f32(0.0);
    let len = b.out.len();
    assert_eq!(len, header.len() + 6 * 12 + 8);
    let s = ply_error("short.ply", &b.out);
    assert_contains(&s, &["truncated", "vertex 6 of 10", &format!("byte {len}")]);

    // Ascii: the line where the data ends.
    let text = "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n\
                end_header\n0 0 0\n1 1 1\n2 2 2\n";
    let s = ply_error("short_ascii.ply", text.as_bytes());
    assert_contains(&s, &["truncated", "line 10", "vertex 3 of 5"]);
}

#[test]
fn decimal_commas_are_refused_not_misread() {
    let text = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n\
                end_header\n0,5 1,25 2\n3 4 5\n";
    let s = ply_error("comma.ply", text.as_bytes());
    assert_contains(&s, &["line 8", "`0,5`", "vertex 0", "property `x`", "decimal comma"]);
    // `1,5` as an integer property is refused the same way.
    let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
                property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n1 2 3 1,5 0 0\n";
    assert_contains(
        &ply_error("comma_int.ply", text.as_bytes()),
        &["line 11", "`1,5`", "property `red`", "decimal comma"],
    );
    // A token with a comma that is not a number is not called a decimal comma.
    let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
                end_header\n1 2 a,b\n";
    let s = ply_error("comma_text.ply", text.as_bytes());
    assert!(s.contains("`a,b`") && !s.contains("decimal comma"), "{s}");
}

// ---------------------------------------------------------------------------------------------
// COLMAP
// ---------------------------------------------------------------------------------------------

/// Image ids 2, 5 and 9 (image 5 sees no point), camera ids 3 and 7, point ids 4 and 100:
/// gaps everywhere, as COLMAP leaves them after filtering.
const CAMERAS_TXT: &str = "# Camera list with one line of data per camera:\n\
#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n# Number of cameras: 2\n\
7 SIMPLE_RADIAL 640 480 512.5 320 240 -0.0125\n3 PINHOLE 800 600 700 710 401.5 299.5\n";

const IMAGES_TXT: &str = "# Image list with two lines of data per image:\n\
#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n#   POINTS2D[] as (X, Y, POINT3D_ID)\n\
# Number of images: 3, mean observations per image: 1.33\n\
9 0.8 0.36 -0.48 0 1 2 3 3 img_9.jpg\n100.5 200.25 100 10 20 -1\n\
2 1 0 0 0 0 0 5 7 img_2.jpg\n320 240 4 330 250 100\n\
5 0 1 0 0 -1 0 4 7 img_5.jpg\n\n";

const POINTS_TXT: &str = "# 3D point list with one line of data per point:\n\
#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n\
# Number of points: 2, mean track length: 2\n\
100 0.5 0.25 -0.125 10 20 30 0.7 2 1 9 0\n4 0 0 0 255 128 0 0.1 2 0\n";

fn check_gappy_model(dir: &Path) {
    let (set, warnings) = read_colmap(dir).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    // Cameras in increasing image id.
    let names: Vec<&str> = set.cameras.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["img_2.jpg", "img_5.jpg", "img_9.jpg"]);
    let (c2, c5, c9) = (&set.cameras[0], &set.cameras[1], &set.cameras[2]);
    assert_eq!((c2.width, c2.height, c2.intrinsics.fx, c2.intrinsics.cx), (640, 480, 512.5, 320.0));
    assert_eq!(c2.distortion, Distortion::SimpleRadial { k: -0.0125 });
    assert_eq!(c5.intrinsics, c2.intrinsics);
    assert_eq!((c9.width, c9.height), (800, 600));
    assert_eq!((c9.intrinsics.fx, c9.intrinsics.fy, c9.intrinsics.cx, c9.intrinsics.cy), (700.0, 710.0, 401.5, 299.5));
    assert_eq!(c9.distortion, Distortion::None);
    assert_eq!(c2.centre(), [0.0, 0.0, -5.0]);
    // q = (0, 1, 0, 0) is a half turn about x.
    let r5 = c5.camera_from_world.rotation;
    assert!((r5 - nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)).abs().max() < 1e-15);
    // Points in increasing point id; tracks give camera indices (not image ids) and pixels.
    let pts = set.points.unwrap();
    assert_eq!(pts.cloud.points, vec![[0.0, 0.0, 0.0], [0.5, 0.25, -0.125]]);
    assert_eq!(pts.cloud.colors, Some(Colors::Rgb8(vec![[255, 128, 0], [10, 20, 30]])));
    assert_eq!(pts.tracks[0], vec![(0, [320.0, 240.0])]);
    assert_eq!(pts.tracks[1], vec![(0, [330.0, 250.0]), (2, [100.5, 200.25])]);
}

#[test]
fn colmap_text_model_with_gaps_in_ids_and_an_image_without_points() {
    let dir = tempfile::tempdir().unwrap();
    file_with(dir.path(), "cameras.txt", CAMERAS_TXT.as_bytes());
    file_with(dir.path(), "images.txt", IMAGES_TXT.as_bytes());
    file_with(dir.path(), "points3D.txt", POINTS_TXT.as_bytes());
    check_gappy_model(dir.path());
    // Through the dispatch too.
    assert_eq!(read_camera_set(dir.path()).unwrap().0.cameras.len(), 3);
}

#[test]
fn colmap_binary_model_with_gaps_in_ids_and_an_image_without_points() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = Bytes::new("", false);
    c.u64(2);
    c.i32(7).i32(2).u64(640).u64(480).f64(512.5).f64(320.0).f64(240.0).f64(-0.0125);
    c.i32(3).i32(1).u64(800).u64(600).f64(700.0).f64(710.0).f64(401.5).f64(299.5);
    file_with(dir.path(), "cameras.bin", &c.out);

    let mut im = Bytes::new("", false);
    im.u64(3);
    let image = |b: &mut Bytes, id: u32, q: [f64; 4], t: [f64; 3], cam: u32, name: &str, pts: &[(f64, f64, i64)]| {
        b.u32(id);
        for v in q.iter().chain(&t) {
            b.f64(*v);
        }
        b.u32(cam);
        b.out.extend(name.as_bytes());
        b.u8(0);
        b.u64(pts.len() as u64);
        for &(x, y, p) in pts {
            b.f64(x).f64(y).i64(p);
        }
    };
    image(
        &mut im,
        9,
        [0.8, 0.36, -0.48, 0.0],
        [1.0, 2.0, 3.0],
        3,
        "img_9.jpg",
        &[(100.5, 200.25, 100), (10.0, 20.0, -1)],
    );
    image(&mut im, 2, [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 5.0], 7, "img_2.jpg", &[(320.0, 240.0, 4), (330.0, 250.0, 100)]);
    image(&mut im, 5, [0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 4.0], 7, "img_5.jpg", &[]);
    file_with(dir.path(), "images.bin", &im.out);

    let mut p = Bytes::new("", false);
    p.u64(2);
    p.u64(100).f64(0.5).f64(0.25).f64(-0.125).u8(10).u8(20).u8(30).f64(0.7).u64(2).u32(2).u32(1).u32(9).u32(0);
    p.u64(4).f64(0.0).f64(0.0).f64(0.0).u8(255).u8(128).u8(0).f64(0.1).u64(1).u32(2).u32(0);
    file_with(dir.path(), "points3D.bin", &p.out);
    check_gappy_model(dir.path());

    // Cut inside the last image's name: the error names the file and the image.
    let cut = &im.out[..im.out.len() - 6];
    file_with(dir.path(), "images.bin", cut);
    let s = read_colmap(dir.path()).unwrap_err().to_string();
    assert_contains(&s, &["images.bin", "image index 2"]);
}

// ---------------------------------------------------------------------------------------------
// MeshLab projects
// ---------------------------------------------------------------------------------------------

// The two projects below were captured: both tools loaded the same hand-written project (one
// mesh, one 64 x 48 raster with a 6-digit rotation) and saved it again.

/// As MeshLab 2020.09 (Debian 12's `meshlab`) saves it: `meshlabserver -p in.mlp -w out.mlp`
/// under `xvfb-run` (the mesh is renamed `scan_out.ply`, as meshlabserver saves the meshes too).
/// The matrix on four lines, `visible` but no `idInFile`, `FocalMm` in single precision.
const MLP_2020_09: &str = r#"<!DOCTYPE MeshLabDocument>
<MeshLabProject>
 <MeshGroup>
  <MLMesh filename="scan_out.ply" label="scan_out.ply" visible="1">
   <MLMatrix44>
1 0 0 0 
0 1 0 0 
0 0 1 0 
0 0 0 1 
</MLMatrix44>
  </MLMesh>
 </MeshGroup>
 <RasterGroup>
  <MLRaster label="IMG_0001.png">
   <VCGCamera CenterPx="32 24" PixelSizeMm="0.0369161 0.0369161" FocalMm="35.600201" TranslationVector="-0.183641 0.142347 -2.64373 1" RotationMatrix="0.998904 -0.0195711 -0.0425217 0 0.0162836 0.99695 -0.0763309 0 0.0438859 0.0755549 0.996175 0 0 0 0 1 " BinaryData="0" CameraType="0" LensDistortion="0 0" ViewportPx="64 48"/>
   <Plane semantic="1" fileName="IMG_0001.png"/>
  </MLRaster>
 </RasterGroup>
</MeshLabProject>
"#;

#[test]
fn mlp_as_meshlab_2020_09_and_2023_12_write_them() {
    let r_vcg = nalgebra::Matrix3::new(
        0.998904, -0.0195711, -0.0425217, 0.0162836, 0.99695, -0.0763309, 0.0438859, 0.0755549, 0.996175,
    );
    for (name, text, mesh, focal_mm) in [
        ("meshlab2020.mlp", MLP_2020_09, "scan_out.ply", 35.600201),
        ("meshlab2023.mlp", MLP_2023_12, "scan.ply", 35.6002), // written as 35.600200000000001
    ] {
        let dir = tempfile::tempdir().unwrap();
        let path = file_with(dir.path(), name, text.as_bytes());
        let (project, warnings) = read_mlp(&path).unwrap();
        assert_eq!(project.meshes.len(), 1, "{name}");
        let m = &project.meshes[0];
        assert_eq!((m.label.as_str(), m.filename.as_str(), m.visible), (mesh, mesh, true), "{name}");
        assert_eq!(m.matrix, [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        assert_eq!(project.rasters.len(), 1);
        let r = &project.rasters[0];
        assert_eq!((r.label.as_str(), r.filename.as_str()), ("IMG_0001.png", "IMG_0001.png"));
        let c = &r.camera;
        assert_eq!((c.width, c.height), (64, 48));
        let f = focal_mm / 0.0369161;
        assert!((c.intrinsics.fx - f).abs() < 1e-9 && (c.intrinsics.fy - f).abs() < 1e-9, "{name}");
        assert_eq!((c.intrinsics.cx, c.intrinsics.cy), (32.0, 48.0 - 24.0));
        assert_eq!(c.centre().map(|v| (v * 1e6).round() / 1e6), [0.183641, -0.142347, 2.64373]);
        // R = diag(1, −1, −1)·R_vcg, to the 6 digits written.
        let flip = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, -1.0));
        let d = (c.camera_from_world.rotation - flip * r_vcg).abs().max();
        assert!(d < 2e-6, "{name}: rotation off by {d:e}");
        // vcg looks down −Z: a point in front of the camera (along −Z_vcg) projects to CenterPx.
        let ahead = [0.183641 - r_vcg[(2, 0)], -0.142347 - r_vcg[(2, 1)], 2.64373 - r_vcg[(2, 2)]];
        let px = c.project(ahead).unwrap();
        assert!((px[0] - 32.0).abs() < 1e-2 && (px[1] - 24.0).abs() < 1e-2, "{name}: {px:?}");
        // 6 digits leave this rotation within 1e-6: no warning.
        assert!(warnings.is_empty(), "{name}: {warnings:?}");
        // Through the dispatch.
        let (set, _) = read_camera_set(&path).unwrap();
        assert_eq!(set.cameras, vec![c.clone()]);
    }
}
