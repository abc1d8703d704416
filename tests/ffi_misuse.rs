//! Every function `include/photofuse.h` declares, misused every way its signature allows: NULL
//! for each pointer parameter, zero and absurd lengths (counts whose byte size overflows
//! `size_t`), strides shorter than a point or a row, NaN and infinite coordinates, enum values
//! out of range, buffers too small, indices out of range. Each misuse returns its documented
//! status with a message in `pf_last_error_message()`, never crashes, and leaves every
//! out-parameter as it was (pre-filled with a sentinel; owned out-handles are set to NULL, as
//! documented). Freeing a handle twice is undefined behaviour (documented in the header), so
//! it is not called.
//!
//! The table is checked against the header: a function declared there without a row, a row
//! for a function no longer declared, or a pointer parameter no row passes NULL for, fails
//! `the_table_covers_the_whole_header`.
//!
//! `separate_handles_on_several_threads_match_one_at_a_time` runs the same work on four
//! threads at once (each with its own handles) and checks the results equal the serial ones
//! bit for bit.

use std::collections::{BTreeMap, BTreeSet};
use std::ffi::{CStr, CString, c_char};
use std::path::Path;
use std::ptr::{null, null_mut};

use photofuse::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose};
use photofuse::cloud::{Colors, PointCloud};
use photofuse::ffi::cameras::*;
use photofuse::ffi::last_error::pf_last_error_message;
use photofuse::ffi::mesh::*;
use photofuse::ffi::points::pf_points;
use photofuse::ffi::projection::*;
use photofuse::ffi::registration::*;
use photofuse::ffi::status::{pf_status, pf_status_str};
use photofuse::ffi::texture::*;
use photofuse::ffi::version::{pf_abi_version, pf_version_string};
use photofuse::io::colmap::{ColmapFormat, write_colmap};
use photofuse::io::ply::{PlyData, ScalarField};

const W: u32 = 16;
const H: u32 = 12;

fn message() -> String {
    unsafe { CStr::from_ptr(pf_last_error_message()) }.to_string_lossy().into_owned()
}

/// What one row found: the pointer parameters it passed NULL for, and what went wrong.
struct Checks {
    func: &'static str,
    nulls: BTreeSet<&'static str>,
    failures: Vec<String>,
}

impl Checks {
    /// A call that must fail with `want` and leave a message (naming `names` when given).
    fn fails(&mut self, case: &str, got: pf_status, want: pf_status, names: &str) {
        let m = message();
        if got != want {
            self.failures.push(format!("{}: {case}: status {got:?}, expected {want:?} ({m})", self.func));
        } else if m.is_empty() {
            self.failures.push(format!("{}: {case}: {got:?} with no message", self.func));
        } else if !m.contains(names) {
            self.failures.push(format!("{}: {case}: message `{m}` does not name `{names}`", self.func));
        }
    }

    /// A NULL `param` must give PF_STATUS_NULL_ARGUMENT naming it.
    fn null(&mut self, param: &'static str, got: pf_status) {
        self.nulls.insert(param);
        self.fails(&format!("NULL `{param}`"), got, pf_status::NullArgument, param);
    }

    /// A NULL `param` to a function without a status: `ok` says it gave its documented default.
    fn null_default(&mut self, param: &'static str, ok: bool) {
        self.nulls.insert(param);
        self.check(ok, &format!("NULL `{param}` did not give the documented default"));
    }

    /// Nullable pointer parameters, all NULL in a call that must succeed (their documented meaning).
    fn nullable(&mut self, params: &[&'static str], got: pf_status) {
        self.nulls.extend(params);
        self.ok(&format!("NULL {params:?}"), got);
    }

    /// A call that must succeed and clear the message.
    fn ok(&mut self, case: &str, got: pf_status) {
        if got != pf_status::Ok || !message().is_empty() {
            self.failures.push(format!("{}: {case}: {got:?} `{}`", self.func, message()));
        }
    }

    fn check(&mut self, cond: bool, what: &str) {
        if !cond {
            self.failures.push(format!("{}: {what}", self.func));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Fixtures
// ---------------------------------------------------------------------------------------------

fn camera(i: usize) -> Camera {
    let centre = [0.3 * i as f64, -0.2, -3.0];
    let pose = Pose::look_at(centre, [0.0, 0.0, 0.0], [0.0, -1.0, 0.0]);
    Camera::new(format!("img_{i}.png"), W, H, Intrinsics::centred(20.0, W, H), Distortion::None, pose).unwrap()
}

/// A COLMAP text model of two 16 x 12 cameras (no points3D.txt), a 16 x 12 photo and a mask,
/// in a temporary folder.
struct Model {
    dir: tempfile::TempDir,
}

impl Model {
    fn new() -> Model {
        let dir = tempfile::tempdir().unwrap();
        let set = CameraSet { cameras: vec![camera(0), camera(1)], points: None };
        write_colmap(&dir.path().join("sparse"), &set, ColmapFormat::Text).unwrap();
        // Without points3D the reader warns, so that the warning accessors have something.
        std::fs::remove_file(dir.path().join("sparse/points3D.txt")).unwrap();
        image::RgbImage::from_pixel(W, H, image::Rgb([200, 100, 50])).save(dir.path().join("img_0.png")).unwrap();
        image::GrayImage::from_pixel(W, H, image::Luma([255])).save(dir.path().join("mask.png")).unwrap();
        Model { dir }
    }

    fn path(&self, name: &str) -> CString {
        CString::new(self.dir.path().join(name).to_str().unwrap()).unwrap()
    }

    fn cameras(&self) -> *mut pf_camera_set {
        let mut out = null_mut();
        let status = unsafe { pf_camera_set_new_from_file(self.path("sparse").as_ptr(), &mut out) };
        assert_eq!(status, pf_status::Ok, "{}", message());
        out
    }

    /// A photo set holding camera 0 with a uniform image.
    fn photos(&self, cameras: *const pf_camera_set) -> *mut pf_photo_set {
        let mut out = null_mut();
        assert_eq!(unsafe { pf_photo_set_new(&mut out) }, pf_status::Ok);
        let img = image_rgb8();
        let view = rgb8_view(&img);
        assert_eq!(unsafe { pf_photo_set_add_image(out, cameras, 0, &view) }, pf_status::Ok, "{}", message());
        out
    }
}

fn image_rgb8() -> Vec<u8> {
    (0..W * H * 3).map(|i| (i % 251) as u8).collect()
}

fn rgb8_view(img: &[u8]) -> pf_image_view {
    pf_image_view { data: img.as_ptr(), width: W, height: H, row_stride_bytes: W as usize * 3, pixel_format: 2 }
}

/// A small plane in front of the cameras, as f64 points.
fn plane() -> Vec<[f64; 3]> {
    (0..100).map(|i| [(i % 10) as f64 * 0.1 - 0.45, (i / 10) as f64 * 0.1 - 0.45, 0.0]).collect()
}

fn view(points: &[[f64; 3]]) -> pf_points {
    pf_points { data: points.as_ptr().cast(), count: points.len(), stride_bytes: 24, scalar_type: 2 }
}

/// Point views that must be refused before any read, with their status and a word of the message.
fn bad_views(good: &pf_points) -> Vec<(&'static str, pf_points, pf_status, &'static str)> {
    let dangling = std::ptr::NonNull::<[f64; 3]>::dangling().as_ptr().cast();
    vec![
        ("scalar_type 0", pf_points { scalar_type: 0, ..*good }, pf_status::InvalidEnum, "scalar_type"),
        ("scalar_type u32::MAX", pf_points { scalar_type: u32::MAX, ..*good }, pf_status::InvalidEnum, "scalar_type"),
        ("stride shorter than a point", pf_points { stride_bytes: 23, ..*good }, pf_status::InvalidArgument, "stride"),
        ("stride 0", pf_points { stride_bytes: 0, ..*good }, pf_status::InvalidArgument, "stride"),
        (
            "count x stride overflows size_t",
            pf_points { data: dangling, count: usize::MAX / 8, stride_bytes: 24, scalar_type: 2 },
            pf_status::InvalidArgument,
            "overflow",
        ),
        (
            // Within isize::MAX bytes, so only the allocation can refuse it (it used to abort).
            "count x stride = isize::MAX",
            pf_points { data: dangling, count: usize::MAX / 48, stride_bytes: 24, scalar_type: 2 },
            pf_status::InvalidArgument,
            "count",
        ),
        ("NULL data with a count", pf_points { data: null(), ..*good }, pf_status::NullArgument, "points"),
    ]
}

fn non_finite(points: &[[f64; 3]]) -> Vec<(&'static str, Vec<[f64; 3]>)> {
    let mut out = Vec::new();
    for (name, v) in [("NaN", f64::NAN), ("+inf", f64::INFINITY), ("-inf", f64::NEG_INFINITY)] {
        let mut p = points.to_vec();
        p[37][1] = v;
        out.push((name, p));
    }
    out
}

fn sentinel_camera() -> pf_camera {
    pf_camera {
        width: 77,
        height: 77,
        fx: -1.0,
        fy: -1.0,
        cx: -1.0,
        cy: -1.0,
        distortion_model: pf_distortion_model::Opencv,
        distortion: [-1.0; 4],
        rotation: [-1.0; 9],
        translation: [-1.0; 3],
    }
}

fn sentinel_result() -> pf_icp_result {
    pf_icp_result {
        target_from_source: pf_similarity { scale: -7.0, rotation: [-7.0; 9], translation: [-7.0; 3] },
        matrix: [-7.0; 16],
        rmse: -7.0,
        fitness: -7.0,
        n_correspondences: 7,
        iterations: 7,
        stop_reason: 7,
        inlier_distance: -7.0,
        scale_at_bound: true,
    }
}

const SENTINEL_PTR: usize = 0xdead_beef;
const SENTINEL_LEN: usize = 0x5e47_1e57;

fn invalid_utf8() -> CString {
    CString::new(vec![b'/', 0xff, 0xfe, b'x']).unwrap()
}

fn identity() -> pf_similarity {
    pf_similarity { scale: 1.0, rotation: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], translation: [0.0; 3] }
}

/// Every camera of a set, to prove a failed mutation left it as it was.
fn all_cameras(set: *const pf_camera_set) -> Vec<pf_camera> {
    (0..unsafe { pf_camera_set_len(set) })
        .map(|i| {
            let mut c = sentinel_camera();
            assert_eq!(unsafe { pf_camera_set_get_camera(set, i, &mut c) }, pf_status::Ok);
            c
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// The rows, one per exported function
// ---------------------------------------------------------------------------------------------

fn camera_set_new_from_file(c: &mut Checks) {
    let m = Model::new();
    let mut out = SENTINEL_PTR as *mut pf_camera_set;
    c.null("path", unsafe { pf_camera_set_new_from_file(null(), &mut out) });
    c.check(out.is_null(), "a failure did not set *out to NULL");
    c.null("out", unsafe { pf_camera_set_new_from_file(m.path("sparse").as_ptr(), null_mut()) });
    for (case, path, want, names) in [
        ("invalid UTF-8", invalid_utf8(), pf_status::InvalidArgument, "UTF-8"),
        ("empty path", CString::new("").unwrap(), pf_status::InvalidArgument, "empty"),
        ("missing file", m.path("nothing_here"), pf_status::Io, "nothing_here"),
        ("a photo, not a camera file", m.path("img_0.png"), pf_status::Unsupported, "img_0.png"),
    ] {
        let mut out = SENTINEL_PTR as *mut pf_camera_set;
        c.fails(case, unsafe { pf_camera_set_new_from_file(path.as_ptr(), &mut out) }, want, names);
        c.check(out.is_null(), &format!("{case}: *out not set to NULL"));
    }
    let set = m.cameras();
    c.check(unsafe { pf_camera_set_len(set) } == 2, "the model has two cameras");
    unsafe { pf_camera_set_free(set) };
}

fn camera_set_free(c: &mut Checks) {
    // NULL is a no-op; freeing twice is undefined (documented), so it is not tried.
    unsafe { pf_camera_set_free(null_mut()) };
    c.null_default("set", true);
}

fn camera_set_clone(c: &mut Checks) {
    let m = Model::new();
    let set = m.cameras();
    let mut out = SENTINEL_PTR as *mut pf_camera_set;
    c.null("set", unsafe { pf_camera_set_clone(null(), &mut out) });
    c.check(out.is_null(), "a failure did not set *out to NULL");
    c.null("out", unsafe { pf_camera_set_clone(set, null_mut()) });
    c.ok("clone", unsafe { pf_camera_set_clone(set, &mut out) });
    c.check(all_cameras(out) == all_cameras(set), "the clone differs");
    unsafe { pf_camera_set_free(out) };
    unsafe { pf_camera_set_free(set) };
}

fn camera_set_len(c: &mut Checks) {
    c.null_default("set", unsafe { pf_camera_set_len(null()) } == 0);
}

fn camera_set_warning_count(c: &mut Checks) {
    c.null_default("set", unsafe { pf_camera_set_warning_count(null()) } == 0);
}

fn camera_set_warning(c: &mut Checks) {
    c.null_default("set", unsafe { pf_camera_set_warning(null(), 0) }.is_null());
    let m = Model::new();
    let set = m.cameras();
    let n = unsafe { pf_camera_set_warning_count(set) };
    c.check(n > 0, "a model without points3D warns");
    for index in [n, usize::MAX] {
        c.check(unsafe { pf_camera_set_warning(set, index) }.is_null(), "an index out of range is not NULL");
    }
    unsafe { pf_camera_set_free(set) };
}

fn camera_set_get_camera(c: &mut Checks) {
    let m = Model::new();
    let set = m.cameras();
    let mut out = sentinel_camera();
    c.null("set", unsafe { pf_camera_set_get_camera(null(), 0, &mut out) });
    c.null("out", unsafe { pf_camera_set_get_camera(set, 0, null_mut()) });
    for index in [2, usize::MAX] {
        let got = unsafe { pf_camera_set_get_camera(set, index, &mut out) };
        c.fails(&format!("index {index}"), got, pf_status::InvalidArgument, &index.to_string());
    }
    c.check(out == sentinel_camera(), "a failure wrote *out");
    unsafe { pf_camera_set_free(set) };
}

fn camera_set_image_path(c: &mut Checks) {
    c.null_default("set", unsafe { pf_camera_set_image_path(null(), 0) }.is_null());
    let m = Model::new();
    let set = m.cameras();
    c.check(!unsafe { pf_camera_set_image_path(set, 1) }.is_null(), "camera 1 has a name");
    for index in [2, usize::MAX] {
        c.check(unsafe { pf_camera_set_image_path(set, index) }.is_null(), "an index out of range is not NULL");
    }
    unsafe { pf_camera_set_free(set) };
}

fn camera_set_project(c: &mut Checks) {
    let m = Model::new();
    let set = m.cameras();
    let pts = plane();
    let good = view(&pts);
    let mut buf = vec![-3.0f64; 2 * pts.len()];
    let mut written = SENTINEL_LEN;
    let call = |set, index, points: *const pf_points, out: *mut f64, cap, written: *mut usize| unsafe {
        pf_camera_set_project(set, index, points, out, cap, written)
    };
    let cap = buf.len();
    c.null("set", call(null(), 0, &good, buf.as_mut_ptr(), cap, &mut written));
    c.null("points", call(set, 0, null(), buf.as_mut_ptr(), cap, &mut written));
    c.null("written", call(set, 0, &good, buf.as_mut_ptr(), cap, null_mut()));
    c.null("out_pixels", call(set, 0, &good, null_mut(), cap, &mut written));
    for index in [2, usize::MAX] {
        let got = call(set, index, &good, buf.as_mut_ptr(), cap, &mut written);
        c.fails(&format!("camera index {index}"), got, pf_status::InvalidArgument, "index");
    }
    for (case, bad, want, names) in bad_views(&good) {
        c.fails(case, call(set, 0, &bad, buf.as_mut_ptr(), cap, &mut written), want, names);
    }
    for (case, p) in non_finite(&pts) {
        let got = call(set, 0, &view(&p), buf.as_mut_ptr(), cap, &mut written);
        c.fails(case, got, pf_status::NonFiniteInput, "37");
    }
    c.check(written == SENTINEL_LEN, "a failure other than BUFFER_TOO_SMALL wrote *written");
    c.check(buf.iter().all(|&v| v == -3.0), "a failure wrote out_pixels");
    // Too small (and the size query with capacity 0 and NULL): only *written is set.
    for (out, cap) in [(buf.as_mut_ptr(), cap - 1), (null_mut(), 0)] {
        written = SENTINEL_LEN;
        c.fails("capacity too small", call(set, 0, &good, out, cap, &mut written), pf_status::BufferTooSmall, "200");
        c.check(written == 200, "BUFFER_TOO_SMALL did not give the needed size");
    }
    c.check(buf.iter().all(|&v| v == -3.0), "BUFFER_TOO_SMALL wrote out_pixels");
    // Zero points: nothing to write, NULL buffer allowed.
    let empty = pf_points { data: null(), count: 0, ..good };
    written = SENTINEL_LEN;
    c.ok("zero points", call(set, 0, &empty, null_mut(), 0, &mut written));
    c.check(written == 0, "zero points wrote a size other than 0");
    c.ok("project", call(set, 0, &good, buf.as_mut_ptr(), cap, &mut written));
    unsafe { pf_camera_set_free(set) };
}

fn camera_set_transform(c: &mut Checks) {
    let m = Model::new();
    let set = m.cameras();
    let before = all_cameras(set);
    c.null("set", unsafe { pf_camera_set_transform(null_mut(), &identity()) });
    c.null("target_from_source", unsafe { pf_camera_set_transform(set, null()) });
    let bad: Vec<(&str, pf_similarity)> = vec![
        ("scale 0", pf_similarity { scale: 0.0, ..identity() }),
        ("scale -1", pf_similarity { scale: -1.0, ..identity() }),
        ("scale NaN", pf_similarity { scale: f64::NAN, ..identity() }),
        ("scale inf", pf_similarity { scale: f64::INFINITY, ..identity() }),
        ("translation NaN", pf_similarity { translation: [0.0, f64::NAN, 0.0], ..identity() }),
        ("translation -inf", pf_similarity { translation: [f64::NEG_INFINITY, 0.0, 0.0], ..identity() }),
        ("rotation NaN", pf_similarity { rotation: [f64::NAN; 9], ..identity() }),
        ("not a rotation", pf_similarity { rotation: [1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 1.0], ..identity() }),
        ("a reflection", pf_similarity { rotation: [-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], ..identity() }),
        (
            "scale 1e308 moves the set out of range",
            pf_similarity { scale: 1e308, translation: [1e308; 3], ..identity() },
        ),
    ];
    for (case, s) in bad {
        c.fails(case, unsafe { pf_camera_set_transform(set, &s) }, pf_status::InvalidArgument, "target_from_source");
    }
    c.check(all_cameras(set) == before, "a failed transform changed the set");
    unsafe { pf_camera_set_free(set) };
}

fn camera_set_write(c: &mut Checks) {
    let m = Model::new();
    let set = m.cameras();
    c.null("set", unsafe { pf_camera_set_write(null(), m.path("out").as_ptr()) });
    c.null("path", unsafe { pf_camera_set_write(set, null()) });
    c.fails(
        "invalid UTF-8",
        unsafe { pf_camera_set_write(set, invalid_utf8().as_ptr()) },
        pf_status::InvalidArgument,
        "UTF-8",
    );
    // A folder under a regular file cannot be made.
    let under_a_file = m.path("img_0.png/sub");
    c.fails("unwritable", unsafe { pf_camera_set_write(set, under_a_file.as_ptr()) }, pf_status::Io, "img_0.png");
    c.fails(
        "unknown extension",
        unsafe { pf_camera_set_write(set, m.path("x.obj").as_ptr()) },
        pf_status::Unsupported,
        ".obj",
    );
    c.check(!m.dir.path().join("x.obj").exists(), "a failed write left a file");
    unsafe { pf_camera_set_free(set) };
}

fn camera_set_write_mlp_undistorted(c: &mut Checks) {
    let m = Model::new();
    let set = m.cameras();
    let call = |set, path: *const c_char, images: *const c_char, to: *const c_char| unsafe {
        pf_camera_set_write_mlp_undistorted(set, path, images, to)
    };
    let (mlp, to) = (m.path("p.mlp"), m.path("undistorted"));
    c.null("set", call(null(), mlp.as_ptr(), null(), to.as_ptr()));
    c.null("path", call(set, null(), null(), to.as_ptr()));
    c.null("undistort_to", call(set, mlp.as_ptr(), null(), null()));
    c.fails(
        "invalid UTF-8",
        call(set, invalid_utf8().as_ptr(), null(), to.as_ptr()),
        pf_status::InvalidArgument,
        "UTF-8",
    );
    let images_bad = invalid_utf8();
    c.fails(
        "invalid UTF-8 images",
        call(set, mlp.as_ptr(), images_bad.as_ptr(), to.as_ptr()),
        pf_status::InvalidArgument,
        "images",
    );
    let empty = CString::new("").unwrap();
    c.fails(
        "empty undistort_to",
        call(set, mlp.as_ptr(), null(), empty.as_ptr()),
        pf_status::InvalidArgument,
        "undistort_to",
    );
    c.fails("not .mlp", call(set, m.path("x.out").as_ptr(), null(), to.as_ptr()), pf_status::InvalidArgument, ".mlp");
    c.check(!m.dir.path().join("p.mlp").exists(), "a failed write left a project");
    // No distortion: the project as pf_camera_set_write writes it, no copies (NULL images).
    c.nullable(&["images"], call(set, mlp.as_ptr(), null(), to.as_ptr()));
    c.check(m.dir.path().join("p.mlp").is_file() && !m.dir.path().join("undistorted").exists(), "no copies");
    unsafe { pf_camera_set_free(set) };
    // With distortion: img_0.png is in the model's parent folder, img_1.png nowhere.
    let distorted = CameraSet {
        cameras: (0..2).map(|i| camera(i).with_distortion(Distortion::SimpleRadial { k: -0.05 })).collect(),
        points: None,
    };
    write_colmap(&m.dir.path().join("sparse_d"), &distorted, ColmapFormat::Text).unwrap();
    let mut set = null_mut();
    assert_eq!(unsafe { pf_camera_set_new_from_file(m.path("sparse_d").as_ptr(), &mut set) }, pf_status::Ok);
    let (mlp, root) = (m.path("d.mlp"), m.path(""));
    c.fails("photo missing beside the model", call(set, mlp.as_ptr(), null(), to.as_ptr()), pf_status::Io, "img_0.png");
    c.fails("a photo missing", call(set, mlp.as_ptr(), root.as_ptr(), to.as_ptr()), pf_status::Io, "img_1.png");
    c.check(!m.dir.path().join("d.mlp").exists(), "a failed write left a project");
    std::fs::copy(m.dir.path().join("img_0.png"), m.dir.path().join("img_1.png")).unwrap();
    c.fails(
        "a folder under a file",
        call(set, mlp.as_ptr(), root.as_ptr(), m.path("img_0.png/sub").as_ptr()),
        pf_status::Io,
        "img_0.png",
    );
    c.ok("write", call(set, mlp.as_ptr(), root.as_ptr(), to.as_ptr()));
    c.check(m.dir.path().join("undistorted/img_1.png").is_file(), "the undistorted copy");
    unsafe { pf_camera_set_free(set) };
}

fn last_error_message(c: &mut Checks) {
    unsafe { pf_camera_set_get_camera(null(), 0, null_mut()) };
    c.check(message().contains("set"), "the message of the last failure");
    c.check(!pf_status_str(0).is_null(), "pf_status_str");
    // A call without a status leaves the message as it was; a success clears it.
    c.check(message().contains("set"), "a call without status cleared the message");
    let mut photos = null_mut();
    unsafe { pf_photo_set_new(&mut photos) };
    c.check(message().is_empty(), "a success did not clear the message");
    unsafe { pf_photo_set_free(photos) };
}

fn projection_params_default(c: &mut Checks) {
    let p = pf_projection_params_default();
    c.check(p.depth_tolerance > 0.0 && p.correction_mode == 0, "defaults");
}

fn photo_set_new(c: &mut Checks) {
    c.null("out", unsafe { pf_photo_set_new(null_mut()) });
}

fn photo_set_free(c: &mut Checks) {
    unsafe { pf_photo_set_free(null_mut()) };
    c.null_default("set", true);
}

fn photo_set_len(c: &mut Checks) {
    c.null_default("set", unsafe { pf_photo_set_len(null()) } == 0);
}

fn photo_set_add_file(c: &mut Checks) {
    let m = Model::new();
    let cams = m.cameras();
    let mut photos = null_mut();
    unsafe { pf_photo_set_new(&mut photos) };
    let img = m.path("img_0.png");
    let call = |set, cams, i, path: *const c_char| unsafe { pf_photo_set_add_file(set, cams, i, path) };
    c.null("set", call(null_mut(), cams, 0, img.as_ptr()));
    c.null("cameras", call(photos, null(), 0, img.as_ptr()));
    c.null("image_path", call(photos, cams, 0, null()));
    for index in [2, usize::MAX] {
        c.fails(
            &format!("camera index {index}"),
            call(photos, cams, index, img.as_ptr()),
            pf_status::InvalidArgument,
            "camera_index",
        );
    }
    c.fails("invalid UTF-8", call(photos, cams, 0, invalid_utf8().as_ptr()), pf_status::InvalidArgument, "UTF-8");
    c.fails("empty path", call(photos, cams, 0, c"".as_ptr()), pf_status::InvalidArgument, "empty");
    c.fails("missing file", call(photos, cams, 0, m.path("none.png").as_ptr()), pf_status::Io, "none.png");
    std::fs::write(m.dir.path().join("junk.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap();
    c.fails("undecodable", call(photos, cams, 0, m.path("junk.png").as_ptr()), pf_status::Parse, "junk.png");
    // Camera 0 is 16 x 12; a mask of another size is refused naming both sizes.
    image::GrayImage::new(5, 4).save(m.dir.path().join("small.png")).unwrap();
    c.fails(
        "size differs from the camera's",
        call(photos, cams, 0, m.path("small.png").as_ptr()),
        pf_status::Parse,
        "5x4",
    );
    c.check(unsafe { pf_photo_set_len(photos) } == 0, "a failure added a photo");
    c.ok("add", call(photos, cams, 0, img.as_ptr()));
    c.check(unsafe { pf_photo_set_len(photos) } == 1, "the photo was not added");
    unsafe { pf_photo_set_free(photos) };
    unsafe { pf_camera_set_free(cams) };
}

fn photo_set_add_image(c: &mut Checks) {
    let m = Model::new();
    let cams = m.cameras();
    let mut photos = null_mut();
    unsafe { pf_photo_set_new(&mut photos) };
    let img = image_rgb8();
    let good = rgb8_view(&img);
    let call = |set, cams, i, v: *const pf_image_view| unsafe { pf_photo_set_add_image(set, cams, i, v) };
    c.null("set", call(null_mut(), cams, 0, &good));
    c.null("cameras", call(photos, null(), 0, &good));
    c.null("image", call(photos, cams, 0, null()));
    c.null("image->data", call(photos, cams, 0, &pf_image_view { data: null(), ..good }));
    c.fails("camera index", call(photos, cams, usize::MAX, &good), pf_status::InvalidArgument, "camera_index");
    for format in [0, 6, u32::MAX] {
        let v = pf_image_view { pixel_format: format, ..good };
        c.fails(&format!("pixel_format {format}"), call(photos, cams, 0, &v), pf_status::InvalidEnum, "pixel_format");
    }
    let dangling = std::ptr::NonNull::<u8>::dangling().as_ptr();
    for (case, v, names) in [
        ("stride shorter than a row", pf_image_view { row_stride_bytes: 47, ..good }, "row_stride_bytes"),
        ("stride 0", pf_image_view { row_stride_bytes: 0, ..good }, "row_stride_bytes"),
        (
            "stride x height overflows",
            pf_image_view { data: dangling, row_stride_bytes: usize::MAX / 2, ..good },
            "overflow",
        ),
        ("width 0", pf_image_view { width: 0, ..good }, "0x12"),
        ("height 0", pf_image_view { height: 0, ..good }, "16x0"),
        ("size other than the camera's", pf_image_view { width: 8, row_stride_bytes: 24, ..good }, "8x12"),
        (
            "u32::MAX x u32::MAX",
            pf_image_view { data: dangling, width: u32::MAX, height: u32::MAX, ..good },
            "4294967295",
        ),
    ] {
        c.fails(case, call(photos, cams, 0, &v), pf_status::InvalidArgument, names);
    }
    c.check(unsafe { pf_photo_set_len(photos) } == 0, "a failure added a photo");
    c.ok("add", call(photos, cams, 0, &good));
    unsafe { pf_photo_set_free(photos) };
    unsafe { pf_camera_set_free(cams) };
}

fn photo_set_set_mask_file(c: &mut Checks) {
    let m = Model::new();
    let cams = m.cameras();
    let photos = m.photos(cams);
    let mask = m.path("mask.png");
    let call = |set, i, p: *const c_char| unsafe { pf_photo_set_set_mask_file(set, i, p) };
    c.null("set", call(null_mut(), 0, mask.as_ptr()));
    c.null("mask_path", call(photos, 0, null()));
    c.fails("photo index", call(photos, 1, mask.as_ptr()), pf_status::InvalidArgument, "photo_index");
    c.fails("invalid UTF-8", call(photos, 0, invalid_utf8().as_ptr()), pf_status::InvalidArgument, "UTF-8");
    c.fails("missing file", call(photos, 0, m.path("none.png").as_ptr()), pf_status::Io, "none.png");
    image::GrayImage::new(5, 4).save(m.dir.path().join("small.png")).unwrap();
    c.fails("size differs", call(photos, 0, m.path("small.png").as_ptr()), pf_status::Parse, "5x4");
    c.ok("set mask", call(photos, 0, mask.as_ptr()));
    unsafe { pf_photo_set_free(photos) };
    unsafe { pf_camera_set_free(cams) };
}

fn photo_set_set_mask(c: &mut Checks) {
    let m = Model::new();
    let cams = m.cameras();
    let photos = m.photos(cams);
    let mask = vec![255u8; (W * H) as usize];
    let call = |set, i, d: *const u8, w, h, s| unsafe { pf_photo_set_set_mask(set, i, d, w, h, s) };
    let stride = W as usize;
    c.null("set", call(null_mut(), 0, mask.as_ptr(), W, H, stride));
    c.null("data", call(photos, 0, null(), W, H, stride));
    let dangling = std::ptr::NonNull::<u8>::dangling().as_ptr();
    for (case, i, d, w, h, s, names) in [
        ("photo index", usize::MAX, mask.as_ptr(), W, H, stride, "photo_index"),
        ("stride shorter than a row", 0, mask.as_ptr(), W, H, stride - 1, "row_stride_bytes"),
        ("stride x height overflows", 0, dangling as *const u8, W, H, usize::MAX / 4, "overflow"),
        ("size differs", 0, mask.as_ptr(), W, H - 1, stride, "16x11"),
        ("u32::MAX x u32::MAX", 0, dangling as *const u8, u32::MAX, u32::MAX, usize::MAX, "4294967295"),
    ] {
        c.fails(case, call(photos, i, d, w, h, s), pf_status::InvalidArgument, names);
    }
    c.ok("set mask", call(photos, 0, mask.as_ptr(), W, H, stride));
    unsafe { pf_photo_set_free(photos) };
    unsafe { pf_camera_set_free(cams) };
}

fn project_colors(c: &mut Checks) {
    project_colors_via(c, false);
}

fn project_colors_with_progress(c: &mut Checks) {
    project_colors_via(c, true);
}

/// Counts the progress calls it gets (user data: an `AtomicUsize`).
unsafe extern "C" fn count_progress(
    user: *mut std::ffi::c_void,
    stage: *const c_char,
    done: usize,
    total: usize,
) -> i32 {
    assert!(!stage.is_null() && done >= 1 && done <= total);
    unsafe { &*(user as *const std::sync::atomic::AtomicUsize) }.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    0
}

/// The misuse checks of `pf_project_colors`, or of `pf_project_colors_with_progress` with a
/// counting callback (which must then have been called).
fn project_colors_via(c: &mut Checks, with_progress: bool) {
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let user = &calls as *const std::sync::atomic::AtomicUsize as *mut std::ffi::c_void;
    let m = Model::new();
    let cams = m.cameras();
    let photos = m.photos(cams);
    let pts = plane();
    let good = view(&pts);
    let n = pts.len();
    let normals = vec![[0.0f64, 0.0, -1.0]; n];
    let nview = view(&normals);
    let faces: Vec<u32> = vec![0, 1, 10, 1, 11, 10];
    let mut rgb = vec![-5.0f32; 3 * n];
    let mut wsum = vec![-5.0f32; n];
    let mut nph = vec![0xabcdu16; n];
    let mut disp = vec![-5.0f32; n];
    let mut written = SENTINEL_LEN;
    let call = |p: *const pf_points,
                nr: *const pf_points,
                f: *const u32,
                fc: usize,
                ph: *const pf_photo_set,
                prm: *const pf_projection_params,
                rgb: *mut f32,
                cap: usize,
                outs: (*mut f32, *mut u16, *mut f32),
                w: *mut usize|
     -> pf_status {
        if with_progress {
            let cb: pf_progress_fn = Some(count_progress);
            unsafe {
                pf_project_colors_with_progress(p, nr, f, fc, ph, prm, rgb, cap, outs.0, outs.1, outs.2, w, cb, user)
            }
        } else {
            unsafe { pf_project_colors(p, nr, f, fc, ph, prm, rgb, cap, outs.0, outs.1, outs.2, w) }
        }
    };
    let cap = rgb.len();
    let outs = (wsum.as_mut_ptr(), nph.as_mut_ptr(), disp.as_mut_ptr());
    let (r, f) = (rgb.as_mut_ptr(), faces.as_ptr());
    c.null("points", call(null(), &nview, f, 2, photos, null(), r, cap, outs, &mut written));
    c.null("photos", call(&good, &nview, f, 2, null(), null(), r, cap, outs, &mut written));
    c.null("written", call(&good, &nview, f, 2, photos, null(), r, cap, outs, null_mut()));
    c.null("faces_or_null", call(&good, &nview, null(), 2, photos, null(), r, cap, outs, &mut written));
    c.null("out_rgb", call(&good, &nview, f, 2, photos, null(), null_mut(), cap, outs, &mut written));
    // The nullable parameters: NULL is allowed and documented (normals estimated from the faces,
    // default parameters, outputs skipped): a success with each NULL further down. Bad point
    // views are given a capacity that passes the buffer check (which comes first), so that
    // they reach the view checks; they are refused before anything is written.
    for (case, bad, want, names) in bad_views(&good) {
        let got = call(&bad, &nview, f, 2, photos, null(), r, usize::MAX, outs, &mut written);
        c.fails(&format!("points: {case}"), got, want, names);
        let bad_normals = pf_points { count: n, ..bad };
        if bad.count == n {
            let got = call(&good, &bad_normals, f, 2, photos, null(), r, cap, outs, &mut written);
            c.fails(&format!("normals: {case}"), got, want, if names == "points" { "normals_or_null" } else { names });
        }
    }
    for (case, p) in non_finite(&pts) {
        let got = call(&view(&p), &nview, f, 2, photos, null(), r, cap, outs, &mut written);
        c.fails(case, got, pf_status::NonFiniteInput, "37");
        let got = call(&good, &view(&p), f, 2, photos, null(), r, cap, outs, &mut written);
        c.fails(&format!("normal {case}"), got, pf_status::NonFiniteInput, "normals_or_null");
    }
    let short_normals = pf_points { count: n - 1, ..nview };
    c.fails(
        "normals count",
        call(&good, &short_normals, f, 2, photos, null(), r, cap, outs, &mut written),
        pf_status::InvalidArgument,
        "normals",
    );
    let past = [0u32, 1, n as u32];
    c.fails(
        "face index past the points",
        call(&good, &nview, past.as_ptr(), 1, photos, null(), r, cap, outs, &mut written),
        pf_status::InvalidArgument,
        "face 0",
    );
    c.fails(
        "face_count x 3 overflows",
        call(&good, &nview, f, usize::MAX / 2, photos, null(), r, cap, outs, &mut written),
        pf_status::InvalidArgument,
        "face_count",
    );
    for mode in [3, u32::MAX] {
        let p = pf_projection_params { correction_mode: mode, ..pf_projection_params_default() };
        c.fails(
            &format!("correction_mode {mode}"),
            call(&good, &nview, f, 2, photos, &p, r, cap, outs, &mut written),
            pf_status::InvalidEnum,
            "correction_mode",
        );
    }
    for (case, p) in [
        ("depth_tolerance NaN", pf_projection_params { depth_tolerance: f64::NAN, ..pf_projection_params_default() }),
        ("depth_tolerance 0", pf_projection_params { depth_tolerance: 0.0, ..pf_projection_params_default() }),
        (
            "angle_exponent -inf",
            pf_projection_params { angle_exponent: f64::NEG_INFINITY, ..pf_projection_params_default() },
        ),
    ] {
        let got = call(&good, &nview, f, 2, photos, &p, r, cap, outs, &mut written);
        c.check(
            got == pf_status::InvalidArgument && !message().is_empty(),
            &format!("{case}: {got:?} `{}`", message()),
        );
    }
    let huge = pf_points { count: usize::MAX / 2, ..good };
    c.fails(
        "3 x count overflows size_t",
        call(&huge, &nview, f, 2, photos, null(), r, usize::MAX, outs, &mut written),
        pf_status::InvalidArgument,
        "overflow",
    );
    c.check(written == SENTINEL_LEN, "a failure other than BUFFER_TOO_SMALL wrote *written");
    for (out, cap) in [(r, cap - 1), (null_mut(), 0)] {
        written = SENTINEL_LEN;
        c.fails(
            "capacity too small",
            call(&good, &nview, f, 2, photos, null(), out, cap, outs, &mut written),
            pf_status::BufferTooSmall,
            "300",
        );
        c.check(written == 3 * n, "BUFFER_TOO_SMALL did not give the needed size");
    }
    c.check(
        rgb.iter().all(|&v| v == -5.0)
            && wsum.iter().all(|&v| v == -5.0)
            && nph.iter().all(|&v| v == 0xabcd)
            && disp.iter().all(|&v| v == -5.0),
        "a failure wrote an output buffer",
    );
    let none = (null_mut(), null_mut(), null_mut());
    let nullable = ["normals_or_null", "params_or_null", "out_weight_sum", "out_n_photos", "out_displacement_px"];
    c.nullable(&nullable, call(&good, null(), f, 2, photos, null(), r, cap, none, &mut written));
    c.ok("project", call(&good, &nview, null(), 0, photos, null(), r, cap, outs, &mut written));
    c.check(written == 3 * n && nph.contains(&1), "the plane is seen");
    if with_progress {
        c.check(calls.load(std::sync::atomic::Ordering::Relaxed) > 0, "the progress callback was never called");
        // NULL callback and user data: no progress, the same call.
        let (o0, o1, o2) = outs;
        let got = unsafe {
            pf_project_colors_with_progress(
                &good,
                &nview,
                null(),
                0,
                photos,
                null(),
                r,
                cap,
                o0,
                o1,
                o2,
                &mut written,
                None,
                null_mut(),
            )
        };
        c.nullable(&["user_data"], got);
    }
    unsafe { pf_photo_set_free(photos) };
    unsafe { pf_camera_set_free(cams) };
}

// ---------------------------------------------------------------------------------------------
// pf_mesh
// ---------------------------------------------------------------------------------------------

/// A small mesh file written by the library's writer (normals, 8-bit colours, two scalar
/// fields, two triangles) in a temporary folder, with the data it holds.
struct MeshFile {
    dir: tempfile::TempDir,
    data: PlyData,
}

impl MeshFile {
    fn new() -> MeshFile {
        let dir = tempfile::tempdir().unwrap();
        let n = 6;
        let data = PlyData {
            cloud: PointCloud {
                points: (0..n).map(|i| [i as f64 * 0.5, -(i as f64), 2.0 + i as f64 * 0.25]).collect(),
                normals: Some((0..n).map(|i| [0.0, 1.0, i as f32 * 0.125]).collect()),
                colors: Some(Colors::Rgb8((0..n).map(|i| [i as u8, 100, 255 - i as u8]).collect())),
            },
            alpha: None,
            faces: vec![[0, 1, 2], [2, 3, 5]],
            scalars: vec![
                ScalarField { name: "quality".into(), values: (0..n).map(|i| i as f32 * 1.5).collect() },
                ScalarField { name: "scalar_x".into(), values: vec![-1.0; n] },
            ],
        };
        photofuse::io::ply::write_ply(&dir.path().join("mesh.ply"), &data).unwrap();
        MeshFile { dir, data }
    }

    fn path(&self, name: &str) -> CString {
        CString::new(self.dir.path().join(name).to_str().unwrap()).unwrap()
    }

    fn mesh(&self) -> *mut pf_mesh {
        let mut out = null_mut();
        let status = unsafe { pf_mesh_new_from_ply(self.path("mesh.ply").as_ptr(), &mut out) };
        assert_eq!(status, pf_status::Ok, "{}", message());
        out
    }
}

fn mesh_new_from_ply(c: &mut Checks) {
    let f = MeshFile::new();
    let mut out = SENTINEL_PTR as *mut pf_mesh;
    c.null("path", unsafe { pf_mesh_new_from_ply(null(), &mut out) });
    c.check(out.is_null(), "a failure did not set *out to NULL");
    c.null("out", unsafe { pf_mesh_new_from_ply(f.path("mesh.ply").as_ptr(), null_mut()) });
    let bytes = std::fs::read(f.dir.path().join("mesh.ply")).unwrap();
    std::fs::write(f.dir.path().join("truncated.ply"), &bytes[..bytes.len() - 20]).unwrap();
    let mut nan = f.data.clone();
    nan.cloud.points[4][2] = f64::NAN;
    photofuse::io::ply::write_ply(&f.dir.path().join("nan.ply"), &nan).unwrap();
    for (case, path, want, names) in [
        ("invalid UTF-8", invalid_utf8(), pf_status::InvalidArgument, "UTF-8"),
        ("empty path", CString::new("").unwrap(), pf_status::InvalidArgument, "empty"),
        ("missing file", f.path("nothing_here.ply"), pf_status::Io, "nothing_here.ply"),
        ("truncated file", f.path("truncated.ply"), pf_status::Parse, "truncated.ply"),
        ("NaN coordinate", f.path("nan.ply"), pf_status::NonFiniteInput, "nan.ply: point 4"),
    ] {
        let mut out = SENTINEL_PTR as *mut pf_mesh;
        c.fails(case, unsafe { pf_mesh_new_from_ply(path.as_ptr(), &mut out) }, want, names);
        c.check(out.is_null(), &format!("{case}: *out not set to NULL"));
    }
    let mesh = f.mesh();
    c.check(unsafe { pf_mesh_vertex_count(mesh) } == 6 && unsafe { pf_mesh_face_count(mesh) } == 2, "counts");
    unsafe { pf_mesh_free(mesh) };
}

fn mesh_new(c: &mut Checks) {
    let pts = plane();
    let good = view(&pts);
    let normals: Vec<[f64; 3]> = vec![[0.0, 0.0, 1.0]; pts.len()];
    let nview = view(&normals);
    let faces: [u32; 6] = [0, 1, 11, 0, 11, 10];
    let f = faces.as_ptr();
    let mut out = SENTINEL_PTR as *mut pf_mesh;
    let call = |p: *const pf_points, n: *const pf_points, f: *const u32, nf, out: *mut *mut pf_mesh| unsafe {
        pf_mesh_new(p, n, f, nf, out)
    };
    c.null("points", call(null(), &nview, f, 2, &mut out));
    c.check(out.is_null(), "a failure did not set *out to NULL");
    c.null("out", call(&good, &nview, f, 2, null_mut()));
    c.null("faces_or_null", call(&good, &nview, null(), 2, &mut out));
    for (case, bad, want, names) in bad_views(&good) {
        c.fails(case, call(&bad, &nview, f, 2, &mut out), want, names);
    }
    for (case, p) in non_finite(&pts) {
        c.fails(case, call(&view(&p), &nview, f, 2, &mut out), pf_status::NonFiniteInput, "point 37");
        c.fails(case, call(&good, &view(&p), f, 2, &mut out), pf_status::NonFiniteInput, "normals_or_null");
    }
    c.fails("too few normals", call(&good, &view(&normals[1..]), f, 2, &mut out), pf_status::InvalidArgument, "99");
    let bad_faces: [u32; 6] = [0, 1, 2, 0, 1, 100];
    c.fails(
        "face out of range",
        call(&good, null(), bad_faces.as_ptr(), 2, &mut out),
        pf_status::InvalidArgument,
        "face 1",
    );
    let dangling = std::ptr::NonNull::<u32>::dangling().as_ptr();
    c.fails(
        "face_count overflows",
        call(&good, null(), dangling, usize::MAX / 2, &mut out),
        pf_status::InvalidArgument,
        "overflow",
    );
    c.check(out.is_null(), "a failure left *out set");
    c.nullable(&["normals_or_null"], call(&good, null(), null(), 0, &mut out));
    c.check(unsafe { pf_mesh_vertex_count(out) } == 100 && !unsafe { pf_mesh_has_normals(out) }, "a bare cloud");
    unsafe { pf_mesh_free(out) };
    c.ok("mesh", call(&good, &nview, f, 2, &mut out));
    c.check(unsafe { pf_mesh_face_count(out) } == 2 && unsafe { pf_mesh_has_normals(out) }, "a mesh with normals");
    unsafe { pf_mesh_free(out) };
}

fn mesh_free(c: &mut Checks) {
    unsafe { pf_mesh_free(null_mut()) };
    c.null_default("mesh", true);
}

fn mesh_vertex_count(c: &mut Checks) {
    c.null_default("mesh", unsafe { pf_mesh_vertex_count(null()) } == 0);
}

fn mesh_face_count(c: &mut Checks) {
    c.null_default("mesh", unsafe { pf_mesh_face_count(null()) } == 0);
}

fn mesh_has_normals(c: &mut Checks) {
    c.null_default("mesh", !unsafe { pf_mesh_has_normals(null()) });
}

fn mesh_color_depth(c: &mut Checks) {
    c.null_default("mesh", unsafe { pf_mesh_color_depth(null()) } == 0);
    let f = MeshFile::new();
    let mesh = f.mesh();
    c.check(unsafe { pf_mesh_color_depth(mesh) } == 8, "the file's colours are 8-bit");
    unsafe { pf_mesh_free(mesh) };
}

fn mesh_scalar_field_count(c: &mut Checks) {
    c.null_default("mesh", unsafe { pf_mesh_scalar_field_count(null()) } == 0);
}

fn mesh_scalar_field_name(c: &mut Checks) {
    c.null_default("mesh", unsafe { pf_mesh_scalar_field_name(null(), 0) }.is_null());
    let f = MeshFile::new();
    let mesh = f.mesh();
    let name = unsafe { pf_mesh_scalar_field_name(mesh, 1) };
    c.check(!name.is_null() && unsafe { CStr::from_ptr(name) } == c"scalar_x", "field 1 is scalar_x");
    for index in [2, usize::MAX] {
        c.check(unsafe { pf_mesh_scalar_field_name(mesh, index) }.is_null(), "an index out of range is not NULL");
    }
    unsafe { pf_mesh_free(mesh) };
}

/// The copy-out misuses of one `pf_mesh_copy_*`: NULL mesh, written and out; too small
/// (and the size query); then a copy that must equal `want`.
fn copy_checks<T: Copy + PartialEq>(
    c: &mut Checks,
    mesh: *const pf_mesh,
    sentinel: T,
    want: &[T],
    call: impl Fn(*const pf_mesh, *mut T, usize, *mut usize) -> pf_status,
) {
    let mut buf = vec![sentinel; want.len()];
    let cap = buf.len();
    let mut written = SENTINEL_LEN;
    c.null("mesh", call(null(), buf.as_mut_ptr(), cap, &mut written));
    c.null("written", call(mesh, buf.as_mut_ptr(), cap, null_mut()));
    c.null("out", call(mesh, null_mut(), cap, &mut written));
    c.check(written == SENTINEL_LEN, "a failure other than BUFFER_TOO_SMALL wrote *written");
    for (out, cap) in [(buf.as_mut_ptr(), cap - 1), (null_mut(), 0)] {
        written = SENTINEL_LEN;
        let needed = want.len().to_string();
        c.fails("capacity too small", call(mesh, out, cap, &mut written), pf_status::BufferTooSmall, &needed);
        c.check(written == want.len(), "BUFFER_TOO_SMALL did not give the needed size");
    }
    c.check(buf.iter().all(|v| *v == sentinel), "a failure wrote out");
    c.ok("copy", call(mesh, buf.as_mut_ptr(), cap, &mut written));
    c.check(written == want.len() && buf == want, "the copy differs from the file");
}

fn mesh_copy_xyz_f64(c: &mut Checks) {
    let f = MeshFile::new();
    let mesh = f.mesh();
    let want = f.data.cloud.points.as_flattened().to_vec();
    copy_checks(c, mesh, -9.0, &want, |m, o, n, w| unsafe { pf_mesh_copy_xyz_f64(m, o, n, w) });
    unsafe { pf_mesh_free(mesh) };
}

fn mesh_copy_xyz_f32(c: &mut Checks) {
    let f = MeshFile::new();
    let mesh = f.mesh();
    let want: Vec<f32> = f.data.cloud.points.as_flattened().iter().map(|&v| v as f32).collect();
    copy_checks(c, mesh, -9.0, &want, |m, o, n, w| unsafe { pf_mesh_copy_xyz_f32(m, o, n, w) });
    unsafe { pf_mesh_free(mesh) };
}

fn mesh_copy_faces(c: &mut Checks) {
    let f = MeshFile::new();
    let mesh = f.mesh();
    let want = f.data.faces.as_flattened().to_vec();
    copy_checks(c, mesh, 0xffff, &want, |m, o, n, w| unsafe { pf_mesh_copy_faces(m, o, n, w) });
    unsafe { pf_mesh_free(mesh) };
}

fn mesh_copy_normals(c: &mut Checks) {
    let f = MeshFile::new();
    let mesh = f.mesh();
    let want = f.data.cloud.normals.as_ref().unwrap().as_flattened().to_vec();
    copy_checks(c, mesh, -9.0, &want, |m, o, n, w| unsafe { pf_mesh_copy_normals(m, o, n, w) });
    unsafe { pf_mesh_free(mesh) };
    let pts = plane();
    let mut bare = null_mut();
    assert_eq!(unsafe { pf_mesh_new(&view(&pts), null(), null(), 0, &mut bare) }, pf_status::Ok);
    let mut buf = vec![0.0f32; 300];
    let mut written = SENTINEL_LEN;
    let got = unsafe { pf_mesh_copy_normals(bare, buf.as_mut_ptr(), 300, &mut written) };
    c.fails("no normals", got, pf_status::InvalidArgument, "no normals");
    c.check(written == SENTINEL_LEN, "a failure wrote *written");
    unsafe { pf_mesh_free(bare) };
}

fn mesh_copy_rgb8(c: &mut Checks) {
    let f = MeshFile::new();
    let mesh = f.mesh();
    let Some(Colors::Rgb8(rgb)) = &f.data.cloud.colors else { unreachable!() };
    copy_checks(c, mesh, 0xee, rgb.as_flattened(), |m, o, n, w| unsafe { pf_mesh_copy_rgb8(m, o, n, w) });
    let mut buf = [0u8; 18];
    let mut written = SENTINEL_LEN;
    let rgb16 = [7u16; 18];
    assert_eq!(unsafe { pf_mesh_set_rgb16(mesh, rgb16.as_ptr(), 6) }, pf_status::Ok);
    let got = unsafe { pf_mesh_copy_rgb8(mesh, buf.as_mut_ptr(), 18, &mut written) };
    c.fails("16-bit colours", got, pf_status::InvalidArgument, "16-bit");
    unsafe { pf_mesh_free(mesh) };
}

fn mesh_copy_rgb16(c: &mut Checks) {
    let f = MeshFile::new();
    let mesh = f.mesh();
    let mut buf = [0u16; 18];
    let mut written = SENTINEL_LEN;
    let got = unsafe { pf_mesh_copy_rgb16(mesh, buf.as_mut_ptr(), 18, &mut written) };
    c.fails("8-bit colours", got, pf_status::InvalidArgument, "8-bit");
    let rgb16: Vec<u16> = (0..18).map(|i| i * 3000).collect();
    assert_eq!(unsafe { pf_mesh_set_rgb16(mesh, rgb16.as_ptr(), 6) }, pf_status::Ok);
    copy_checks(c, mesh, 0xeeee, &rgb16, |m, o, n, w| unsafe { pf_mesh_copy_rgb16(m, o, n, w) });
    unsafe { pf_mesh_free(mesh) };
    let pts = plane();
    let mut bare = null_mut();
    assert_eq!(unsafe { pf_mesh_new(&view(&pts), null(), null(), 0, &mut bare) }, pf_status::Ok);
    let got = unsafe { pf_mesh_copy_rgb16(bare, buf.as_mut_ptr(), 18, &mut written) };
    c.fails("no colours", got, pf_status::InvalidArgument, "no colours");
    unsafe { pf_mesh_free(bare) };
}

fn mesh_copy_scalar_field(c: &mut Checks) {
    let f = MeshFile::new();
    let mesh = f.mesh();
    let want = f.data.scalars[0].values.clone();
    copy_checks(c, mesh, -9.0, &want, |m, o, n, w| unsafe { pf_mesh_copy_scalar_field(m, 0, o, n, w) });
    let mut buf = [0f32; 6];
    for index in [2, usize::MAX] {
        let mut written = SENTINEL_LEN;
        let got = unsafe { pf_mesh_copy_scalar_field(mesh, index, buf.as_mut_ptr(), 6, &mut written) };
        c.fails(&format!("index {index}"), got, pf_status::InvalidArgument, &index.to_string());
        c.check(written == SENTINEL_LEN, "a failure wrote *written");
    }
    unsafe { pf_mesh_free(mesh) };
}

fn mesh_set_rgb8(c: &mut Checks) {
    let f = MeshFile::new();
    let mesh = f.mesh();
    let rgb = [200u8; 18];
    c.null("mesh", unsafe { pf_mesh_set_rgb8(null_mut(), rgb.as_ptr(), 6) });
    c.null("rgb", unsafe { pf_mesh_set_rgb8(mesh, null(), 6) });
    for count in [5, 7, usize::MAX] {
        let got = unsafe { pf_mesh_set_rgb8(mesh, rgb.as_ptr(), count) };
        c.fails(&format!("count {count}"), got, pf_status::InvalidArgument, "6 vertices");
    }
    let mut buf = [0u8; 18];
    let mut written = 0;
    assert_eq!(unsafe { pf_mesh_copy_rgb8(mesh, buf.as_mut_ptr(), 18, &mut written) }, pf_status::Ok);
    let Some(Colors::Rgb8(before)) = &f.data.cloud.colors else { unreachable!() };
    c.check(buf == before.as_flattened(), "a failure changed the colours");
    c.ok("set", unsafe { pf_mesh_set_rgb8(mesh, rgb.as_ptr(), 6) });
    assert_eq!(unsafe { pf_mesh_copy_rgb8(mesh, buf.as_mut_ptr(), 18, &mut written) }, pf_status::Ok);
    c.check(buf == rgb, "the colours were not set");
    unsafe { pf_mesh_free(mesh) };
}

fn mesh_set_rgb16(c: &mut Checks) {
    let f = MeshFile::new();
    let mesh = f.mesh();
    let rgb = [60000u16; 18];
    c.null("mesh", unsafe { pf_mesh_set_rgb16(null_mut(), rgb.as_ptr(), 6) });
    c.null("rgb", unsafe { pf_mesh_set_rgb16(mesh, null(), 6) });
    let got = unsafe { pf_mesh_set_rgb16(mesh, rgb.as_ptr(), 5) };
    c.fails("count 5", got, pf_status::InvalidArgument, "6 vertices");
    c.check(unsafe { pf_mesh_color_depth(mesh) } == 8, "a failure changed the colours");
    c.ok("set", unsafe { pf_mesh_set_rgb16(mesh, rgb.as_ptr(), 6) });
    c.check(unsafe { pf_mesh_color_depth(mesh) } == 16, "the colours were not set");
    unsafe { pf_mesh_free(mesh) };
}

fn mesh_add_scalar_field(c: &mut Checks) {
    let f = MeshFile::new();
    let mesh = f.mesh();
    let values = [0.25f32; 6];
    let v = values.as_ptr();
    let call = |m, name: *const c_char, v, n| unsafe { pf_mesh_add_scalar_field(m, name, v, n) };
    c.null("mesh", call(null_mut(), c"scalar_y".as_ptr(), v, 6));
    c.null("name", call(mesh, null(), v, 6));
    c.null("values", call(mesh, c"scalar_y".as_ptr(), null(), 6));
    for (case, name, count, names) in [
        ("empty name", c"", 6, "empty"),
        ("whitespace", c"two words", 6, "whitespace"),
        ("a standard name", c"nx", 6, "standard property name"),
        ("a field the mesh has", c"quality", 6, "two scalar fields"),
        ("count 5", c"scalar_y", 5, "6 vertices"),
    ] {
        c.fails(case, call(mesh, name.as_ptr(), v, count), pf_status::InvalidArgument, names);
    }
    c.fails("invalid UTF-8", call(mesh, invalid_utf8().as_ptr(), v, 6), pf_status::InvalidArgument, "UTF-8");
    c.check(unsafe { pf_mesh_scalar_field_count(mesh) } == 2, "a failure added a field");
    c.ok("add", call(mesh, c"scalar_y".as_ptr(), v, 6));
    let name = unsafe { pf_mesh_scalar_field_name(mesh, 2) };
    c.check(!name.is_null() && unsafe { CStr::from_ptr(name) } == c"scalar_y", "the field was not added");
    unsafe { pf_mesh_free(mesh) };
}

fn mesh_write_ply(c: &mut Checks) {
    let f = MeshFile::new();
    let mesh = f.mesh();
    c.null("mesh", unsafe { pf_mesh_write_ply(null(), f.path("out.ply").as_ptr(), true) });
    c.null("path", unsafe { pf_mesh_write_ply(mesh, null(), true) });
    c.fails(
        "invalid UTF-8",
        unsafe { pf_mesh_write_ply(mesh, invalid_utf8().as_ptr(), true) },
        pf_status::InvalidArgument,
        "UTF-8",
    );
    c.fails("empty path", unsafe { pf_mesh_write_ply(mesh, c"".as_ptr(), false) }, pf_status::InvalidArgument, "empty");
    let under_a_file = f.path("mesh.ply/out.ply");
    for binary in [true, false] {
        let got = unsafe { pf_mesh_write_ply(mesh, under_a_file.as_ptr(), binary) };
        c.fails("unwritable", got, pf_status::Io, "mesh.ply");
    }
    for (name, binary, format) in [("out.ply", true, "binary_little_endian"), ("ascii.ply", false, "ascii")] {
        c.ok("write", unsafe { pf_mesh_write_ply(mesh, f.path(name).as_ptr(), binary) });
        let back = photofuse::io::ply::read_ply(&f.dir.path().join(name)).unwrap();
        c.check(back == f.data, &format!("{name}: the written file differs from the one read"));
        let text = std::fs::read(f.dir.path().join(name)).unwrap();
        c.check(text.starts_with(format!("ply\nformat {format} 1.0\n").as_bytes()), "the format asked for");
    }
    unsafe { pf_mesh_free(mesh) };
}

fn icp_params_default(c: &mut Checks) {
    let p = pf_icp_params_default();
    c.check(p.max_iterations > 0 && p.coarse_alignment, "defaults");
}

fn register(c: &mut Checks) {
    let pts = plane();
    let good = view(&pts);
    let mut out = sentinel_result();
    let call = |s: *const pf_points, t: *const pf_points, p: *const pf_icp_params, i: *const pf_similarity, o| unsafe {
        pf_register(s, t, p, i, o)
    };
    c.null("source", call(null(), &good, null(), null(), &mut out));
    c.null("target", call(&good, null(), null(), null(), &mut out));
    c.null("out_result", call(&good, &good, null(), null(), null_mut()));
    for (case, bad, want, names) in bad_views(&good) {
        let names = if names == "points" { "source" } else { names };
        c.fails(&format!("source: {case}"), call(&bad, &good, null(), null(), &mut out), want, names);
    }
    for (case, p) in non_finite(&pts) {
        c.fails(case, call(&good, &view(&p), null(), null(), &mut out), pf_status::NonFiniteInput, "target");
    }
    let empty = pf_points { data: null(), count: 0, ..good };
    c.fails("zero points", call(&empty, &good, null(), null(), &mut out), pf_status::TooFewPoints, "source");
    let p = pf_icp_params { scale_min: f64::NAN, ..pf_icp_params_default() };
    c.fails("scale_min NaN", call(&good, &good, &p, null(), &mut out), pf_status::InvalidArgument, "scale");
    let bad_initial = pf_similarity { scale: f64::INFINITY, ..identity() };
    c.fails(
        "initial scale inf",
        call(&good, &good, null(), &bad_initial, &mut out),
        pf_status::InvalidArgument,
        "initial",
    );
    c.check(out == sentinel_result(), "a failure wrote *out_result");
    let (source, target) = register_scene(0);
    c.nullable(&["params", "initial"], call(&view(&source), &view(&target), null(), null(), &mut out));
    c.check(out.fitness > 0.5, "the registration succeeded");
}

/// The library's synthetic registration problem, small: (source, target).
fn register_scene(seed: usize) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let scene = photofuse::synthetic::registration_scene(&photofuse::synthetic::RegistrationSceneSpec {
        seed: 11 + seed as u64,
        target_points: 2_000,
        source_points: 200,
        ..Default::default()
    });
    (scene.source, scene.target)
}

fn status_str(c: &mut Checks) {
    for code in [0, 4, 999, u32::MAX] {
        let s = unsafe { CStr::from_ptr(pf_status_str(code)) };
        c.check(!s.to_bytes().is_empty(), &format!("pf_status_str({code}) is empty"));
    }
}

fn version_string(c: &mut Checks) {
    c.check(unsafe { CStr::from_ptr(pf_version_string()) }.to_str() == Ok(env!("CARGO_PKG_VERSION")), "version");
}

fn abi_version(c: &mut Checks) {
    c.check(pf_abi_version() == photofuse::ffi::version::ABI_VERSION, "ABI version");
}

// ---------------------------------------------------------------------------------------------
// Texture
// ---------------------------------------------------------------------------------------------

fn texture_params_default(c: &mut Checks) {
    let t = pf_texture_params_default();
    c.check(t.max_texture_size == 8192 && t.texel_size == 0.0 && t.metres_per_unit == 1.0, "defaults");
}

/// The plane (10 x 10 points, 162 triangles) as a mesh handle, and the model with photos for
/// both cameras.
fn textured_fixture() -> (Model, *mut pf_camera_set, *mut pf_mesh) {
    let m = Model::new();
    // Photos as the camera file names them: beside it.
    for k in 0..2 {
        std::fs::copy(m.dir.path().join("img_0.png"), m.dir.path().join(format!("sparse/img_{k}.png"))).unwrap();
    }
    let cams = m.cameras();
    let pts = plane();
    let mut faces = Vec::new();
    for y in 0..9u32 {
        for x in 0..9u32 {
            let i = y * 10 + x;
            faces.extend([i, i + 10, i + 1, i + 1, i + 10, i + 11]);
        }
    }
    let mut mesh = null_mut();
    let status = unsafe { pf_mesh_new(&view(&pts), null(), faces.as_ptr(), faces.len() / 3, &mut mesh) };
    assert_eq!(status, pf_status::Ok, "{}", message());
    (m, cams, mesh)
}

fn sentinel_texture_result() -> pf_texture_result {
    pf_texture_result { atlas_count: SENTINEL_LEN, texel_size: -7.0, ..Default::default() }
}

fn colorize_texture_write(c: &mut Checks) {
    let (m, cams, mesh) = textured_fixture();
    let out = m.path("tex");
    let mut result = sentinel_texture_result();
    let call = |scan: *const pf_mesh,
                cams: *const pf_camera_set,
                images: *const c_char,
                prm: *const pf_projection_params,
                tex: *const pf_texture_params,
                out: *const c_char,
                result: *mut pf_texture_result| unsafe {
        pf_colorize_texture_write(scan, cams, images, null(), prm, tex, out, null(), result)
    };
    c.null("scan", call(null(), cams, null(), null(), null(), out.as_ptr(), &mut result));
    c.null("cameras", call(mesh, null(), null(), null(), null(), out.as_ptr(), &mut result));
    c.null("out_dir", call(mesh, cams, null(), null(), null(), null(), &mut result));
    let bad_utf8 = invalid_utf8();
    let empty = CString::new("").unwrap();
    c.fails(
        "invalid UTF-8 out_dir",
        call(mesh, cams, null(), null(), null(), bad_utf8.as_ptr(), &mut result),
        pf_status::InvalidArgument,
        "UTF-8",
    );
    c.fails(
        "empty out_dir",
        call(mesh, cams, null(), null(), null(), empty.as_ptr(), &mut result),
        pf_status::InvalidArgument,
        "empty",
    );
    c.fails(
        "empty images dir",
        call(mesh, cams, empty.as_ptr(), null(), null(), out.as_ptr(), &mut result),
        pf_status::InvalidArgument,
        "images_dir_or_null",
    );
    let d = pf_texture_params_default();
    for (case, t, names) in [
        ("max_texture_size not a power of two", pf_texture_params { max_texture_size: 100, ..d }, "max_texture_size"),
        ("max_texture_size 0", pf_texture_params { max_texture_size: 0, ..d }, "max_texture_size"),
        ("NaN texel size", pf_texture_params { texel_size: f64::NAN, ..d }, "texel_size"),
        ("infinite texel size", pf_texture_params { texel_size: f64::INFINITY, ..d }, "texel_size"),
        ("negative metres per unit", pf_texture_params { metres_per_unit: -1.0, ..d }, "metres_per_unit"),
        ("cone 0", pf_texture_params { max_cone_deg: 0.0, ..d }, "max_cone_deg"),
    ] {
        c.fails(
            case,
            call(mesh, cams, null(), null(), &t, out.as_ptr(), &mut result),
            pf_status::InvalidArgument,
            names,
        );
    }
    let bad_mode = pf_projection_params { correction_mode: 3, ..pf_projection_params_default() };
    c.fails(
        "correction_mode 3",
        call(mesh, cams, null(), &bad_mode, null(), out.as_ptr(), &mut result),
        pf_status::InvalidEnum,
        "correction_mode",
    );
    let missing = m.path("no_photos_here");
    c.fails(
        "missing photo folder",
        call(mesh, cams, missing.as_ptr(), null(), null(), out.as_ptr(), &mut result),
        pf_status::Io,
        "no_photos_here",
    );
    let pts = plane();
    let mut cloud = null_mut();
    assert_eq!(unsafe { pf_mesh_new(&view(&pts), null(), null(), 0, &mut cloud) }, pf_status::Ok);
    c.fails(
        "a cloud",
        call(cloud, cams, null(), null(), null(), out.as_ptr(), &mut result),
        pf_status::InvalidArgument,
        "no faces",
    );
    unsafe { pf_mesh_free(cloud) };
    c.check(result == sentinel_texture_result(), "a failure wrote the result");
    c.check(!m.dir.path().join("tex").exists(), "a failure wrote the folder");
    // Every nullable input NULL: photos as the camera file names them, defaults, no PLY, no result.
    c.nullable(
        &[
            "images_dir_or_null",
            "masks_dir_or_null",
            "params_or_null",
            "texture_or_null",
            "out_ply_or_null",
            "out_result_or_null",
        ],
        unsafe {
            pf_colorize_texture_write(mesh, cams, null(), null(), null(), null(), out.as_ptr(), null(), null_mut())
        },
    );
    c.check(m.dir.path().join("tex/model.obj").is_file(), "model.obj written");
    c.ok("with a result", call(mesh, cams, null(), null(), null(), out.as_ptr(), &mut result));
    c.check(result.atlas_count >= 1 && result.faces == 162 && result.vertex_count == 100, "the result's figures");
    unsafe { pf_mesh_free(mesh) };
    unsafe { pf_camera_set_free(cams) };
}

fn colorize_texture_write_colors(c: &mut Checks) {
    let (m, cams, mesh) = textured_fixture();
    let out = m.path("tex");
    let mut result = sentinel_texture_result();
    let (mut rgb, mut weight, mut count, mut disp) =
        (vec![-1.0f32; 300], vec![-1.0f32; 100], vec![7u16; 100], vec![-1.0f32; 100]);
    let mut written = SENTINEL_LEN;
    let mut call = |scan: *const pf_mesh,
                    cams: *const pf_camera_set,
                    out: *const c_char,
                    rgb: *mut f32,
                    capacity: usize,
                    written: *mut usize| unsafe {
        pf_colorize_texture_write_colors(
            scan,
            cams,
            null(),
            null(),
            null(),
            null(),
            out,
            &mut result,
            rgb,
            capacity,
            weight.as_mut_ptr(),
            count.as_mut_ptr(),
            disp.as_mut_ptr(),
            written,
        )
    };
    c.null("scan", call(null(), cams, out.as_ptr(), rgb.as_mut_ptr(), 300, &mut written));
    c.null("cameras", call(mesh, null(), out.as_ptr(), rgb.as_mut_ptr(), 300, &mut written));
    c.null("out_dir", call(mesh, cams, null(), rgb.as_mut_ptr(), 300, &mut written));
    c.null("written", call(mesh, cams, out.as_ptr(), rgb.as_mut_ptr(), 300, null_mut()));
    c.null("out_rgb", call(mesh, cams, out.as_ptr(), null_mut(), 300, &mut written));
    c.check(written == SENTINEL_LEN, "a NULL argument wrote `written`");
    c.fails(
        "capacity 299 floats for 100 vertices",
        call(mesh, cams, out.as_ptr(), rgb.as_mut_ptr(), 299, &mut written),
        pf_status::BufferTooSmall,
        "out_rgb",
    );
    c.check(written == 300, "a small buffer did not report the size needed");
    let misaligned = unsafe { (rgb.as_mut_ptr() as *mut u8).add(1) } as *mut f32;
    c.fails(
        "misaligned out_rgb",
        call(mesh, cams, out.as_ptr(), misaligned, 300, &mut written),
        pf_status::InvalidArgument,
        "aligned",
    );
    c.check(result == sentinel_texture_result(), "a failure wrote the result");
    c.check(rgb.iter().all(|&v| v == -1.0) && count.iter().all(|&v| v == 7), "a failure wrote the colours");
    c.check(!m.dir.path().join("tex").exists(), "a failure wrote the folder");
    // The nullable inputs and outputs NULL.
    let mut written = SENTINEL_LEN;
    c.nullable(
        &[
            "images_dir_or_null",
            "masks_dir_or_null",
            "params_or_null",
            "texture_or_null",
            "out_result_or_null",
            "out_weight_sum",
            "out_n_photos",
            "out_displacement_px",
        ],
        unsafe {
            pf_colorize_texture_write_colors(
                mesh,
                cams,
                null(),
                null(),
                null(),
                null(),
                out.as_ptr(),
                null_mut(),
                rgb.as_mut_ptr(),
                300,
                null_mut(),
                null_mut(),
                null_mut(),
                &mut written,
            )
        },
    );
    c.check(written == 300 && m.dir.path().join("tex/model.obj").is_file(), "colours and folder written");
    c.check(rgb.iter().all(|v| (0.0..=1.0).contains(v)), "colours in 0..1");
    unsafe { pf_mesh_free(mesh) };
    unsafe { pf_camera_set_free(cams) };
}

fn texture_dir_atlas_sizes(c: &mut Checks) {
    let (m, cams, mesh) = textured_fixture();
    let out = m.path("tex");
    let status = unsafe {
        pf_colorize_texture_write(mesh, cams, null(), null(), null(), null(), out.as_ptr(), null(), null_mut())
    };
    assert_eq!(status, pf_status::Ok, "{}", message());
    let mut sizes = [0xabcd_u32; 8];
    let mut written = SENTINEL_LEN;
    c.null("out_dir", unsafe { pf_texture_dir_atlas_sizes(null(), sizes.as_mut_ptr(), 4, &mut written) });
    c.null("written", unsafe { pf_texture_dir_atlas_sizes(out.as_ptr(), sizes.as_mut_ptr(), 4, null_mut()) });
    c.null("out_sizes", unsafe { pf_texture_dir_atlas_sizes(out.as_ptr(), null_mut(), 4, &mut written) });
    c.check(written == SENTINEL_LEN && sizes == [0xabcd; 8], "a failure wrote an output");
    let no_atlas = m.path("sparse");
    c.fails(
        "a folder without atlases",
        unsafe { pf_texture_dir_atlas_sizes(no_atlas.as_ptr(), sizes.as_mut_ptr(), 4, &mut written) },
        pf_status::Io,
        "model_0.png",
    );
    c.fails(
        "capacity 0",
        unsafe { pf_texture_dir_atlas_sizes(out.as_ptr(), sizes.as_mut_ptr(), 0, &mut written) },
        pf_status::BufferTooSmall,
        "out_sizes",
    );
    c.check(written == 1 && sizes == [0xabcd; 8], "too small: *written is the count, sizes untouched");
    c.ok("sizes", unsafe { pf_texture_dir_atlas_sizes(out.as_ptr(), sizes.as_mut_ptr(), 4, &mut written) });
    c.check(
        written == 1 && sizes[0].is_power_of_two() && sizes[1].is_power_of_two() && sizes[2] == 0xabcd,
        "one atlas's size",
    );
    unsafe { pf_mesh_free(mesh) };
    unsafe { pf_camera_set_free(cams) };
}

type Row = (&'static str, fn(&mut Checks));

const TABLE: &[Row] = &[
    ("pf_camera_set_new_from_file", camera_set_new_from_file),
    ("pf_camera_set_free", camera_set_free),
    ("pf_camera_set_clone", camera_set_clone),
    ("pf_camera_set_len", camera_set_len),
    ("pf_camera_set_warning_count", camera_set_warning_count),
    ("pf_camera_set_warning", camera_set_warning),
    ("pf_camera_set_get_camera", camera_set_get_camera),
    ("pf_camera_set_image_path", camera_set_image_path),
    ("pf_camera_set_project", camera_set_project),
    ("pf_camera_set_transform", camera_set_transform),
    ("pf_camera_set_write", camera_set_write),
    ("pf_camera_set_write_mlp_undistorted", camera_set_write_mlp_undistorted),
    ("pf_last_error_message", last_error_message),
    ("pf_projection_params_default", projection_params_default),
    ("pf_photo_set_new", photo_set_new),
    ("pf_photo_set_free", photo_set_free),
    ("pf_photo_set_len", photo_set_len),
    ("pf_photo_set_add_file", photo_set_add_file),
    ("pf_photo_set_add_image", photo_set_add_image),
    ("pf_photo_set_set_mask_file", photo_set_set_mask_file),
    ("pf_photo_set_set_mask", photo_set_set_mask),
    ("pf_project_colors", project_colors),
    ("pf_project_colors_with_progress", project_colors_with_progress),
    ("pf_mesh_new_from_ply", mesh_new_from_ply),
    ("pf_mesh_new", mesh_new),
    ("pf_mesh_free", mesh_free),
    ("pf_mesh_vertex_count", mesh_vertex_count),
    ("pf_mesh_face_count", mesh_face_count),
    ("pf_mesh_has_normals", mesh_has_normals),
    ("pf_mesh_color_depth", mesh_color_depth),
    ("pf_mesh_scalar_field_count", mesh_scalar_field_count),
    ("pf_mesh_scalar_field_name", mesh_scalar_field_name),
    ("pf_mesh_copy_xyz_f64", mesh_copy_xyz_f64),
    ("pf_mesh_copy_xyz_f32", mesh_copy_xyz_f32),
    ("pf_mesh_copy_faces", mesh_copy_faces),
    ("pf_mesh_copy_normals", mesh_copy_normals),
    ("pf_mesh_copy_rgb8", mesh_copy_rgb8),
    ("pf_mesh_copy_rgb16", mesh_copy_rgb16),
    ("pf_mesh_copy_scalar_field", mesh_copy_scalar_field),
    ("pf_mesh_set_rgb8", mesh_set_rgb8),
    ("pf_mesh_set_rgb16", mesh_set_rgb16),
    ("pf_mesh_add_scalar_field", mesh_add_scalar_field),
    ("pf_mesh_write_ply", mesh_write_ply),
    ("pf_texture_params_default", texture_params_default),
    ("pf_colorize_texture_write", colorize_texture_write),
    ("pf_colorize_texture_write_colors", colorize_texture_write_colors),
    ("pf_texture_dir_atlas_sizes", texture_dir_atlas_sizes),
    ("pf_icp_params_default", icp_params_default),
    ("pf_register", register),
    ("pf_status_str", status_str),
    ("pf_version_string", version_string),
    ("pf_abi_version", abi_version),
];

/// The functions the header declares, each with its pointer parameters.
fn header_functions() -> BTreeMap<String, BTreeSet<String>> {
    let header = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("include/photofuse.h")).unwrap();
    let mut out = BTreeMap::new();
    let mut decl = String::new();
    for line in header.lines() {
        let starts = line.chars().next().is_some_and(|ch| ch.is_ascii_alphabetic())
            && !line.starts_with("typedef")
            && !line.starts_with("enum")
            && !line.starts_with("extern");
        if decl.is_empty() && !(starts && line.contains("pf_") && line.contains('(')) {
            continue;
        }
        decl.push_str(line);
        if !decl.contains(");") {
            continue;
        }
        let open = decl.find('(').unwrap();
        let name = decl[..open].rsplit(|ch: char| !(ch.is_alphanumeric() || ch == '_')).next().unwrap().to_string();
        let params = &decl[open + 1..decl.rfind(')').unwrap()];
        let pointers = params
            .split(',')
            .filter(|p| p.contains('*'))
            .map(|p| p.rsplit(|ch: char| !(ch.is_alphanumeric() || ch == '_')).next().unwrap().to_string())
            .collect();
        out.insert(name, pointers);
        decl.clear();
    }
    out
}

#[test]
fn the_table_covers_the_whole_header() {
    let header = header_functions();
    assert!(header.len() >= 26, "parsed only {} functions from the header: {header:?}", header.len());
    let rows: BTreeSet<String> = TABLE.iter().map(|r| r.0.to_string()).collect();
    let declared: BTreeSet<String> = header.keys().cloned().collect();
    let missing: Vec<_> = declared.difference(&rows).collect();
    let stale: Vec<_> = rows.difference(&declared).collect();
    assert!(missing.is_empty(), "exported functions without a row in tests/ffi_misuse.rs: {missing:?}");
    assert!(stale.is_empty(), "rows for functions the header no longer declares: {stale:?}");
    let mut failures = Vec::new();
    for &(name, run) in TABLE {
        let mut checks = Checks { func: name, nulls: BTreeSet::new(), failures: Vec::new() };
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(&mut checks)));
        if outcome.is_err() {
            failures.push(format!("{name}: the row panicked"));
        }
        failures.extend(checks.failures);
        // `image->data` is a pointer inside a pointer parameter: covered, but not a parameter.
        let nulled: BTreeSet<String> =
            checks.nulls.iter().filter(|p| !p.contains("->")).map(|p| p.to_string()).collect();
        let pointers = &header[name];
        for p in pointers.difference(&nulled) {
            failures.push(format!("{name}: no case passes NULL for pointer parameter `{p}`"));
        }
        for p in nulled.difference(pointers) {
            failures.push(format!("{name}: a case names `{p}`, which is not a pointer parameter"));
        }
    }
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures.join("\n"));
}

/// One unit of work per thread: read the cameras, project the plane through both, register
/// the plane onto a moved copy and colour it; everything on handles of its own.
fn work(model: &Model, seed: usize) -> (Vec<u64>, pf_icp_result, Vec<u32>) {
    let cams = model.cameras();
    let pts: Vec<[f64; 3]> = plane().iter().map(|p| [p[0], p[1] + 0.001 * seed as f64, p[2]]).collect();
    let mut pixels = vec![0.0; 2 * pts.len()];
    let mut written = 0;
    let mut bits = Vec::new();
    for index in 0..2 {
        let st =
            unsafe { pf_camera_set_project(cams, index, &view(&pts), pixels.as_mut_ptr(), pixels.len(), &mut written) };
        assert_eq!(st, pf_status::Ok, "{}", message());
        bits.extend(pixels.iter().map(|v| v.to_bits()));
    }
    let (source, target) = register_scene(seed);
    let mut result = sentinel_result();
    let params = pf_icp_params_default();
    let st = unsafe { pf_register(&view(&source), &view(&target), &params, null(), &mut result) };
    assert_eq!(st, pf_status::Ok, "{}", message());
    let photos = model.photos(cams);
    let mut rgb = vec![0.0f32; 3 * pts.len()];
    let st = unsafe {
        pf_project_colors(
            &view(&pts),
            null(),
            null(),
            0,
            photos,
            &pf_projection_params { use_angle: false, ..pf_projection_params_default() },
            rgb.as_mut_ptr(),
            rgb.len(),
            null_mut(),
            null_mut(),
            null_mut(),
            &mut written,
        )
    };
    assert_eq!(st, pf_status::Ok, "{}", message());
    unsafe { pf_photo_set_free(photos) };
    unsafe { pf_camera_set_free(cams) };
    (bits, result, rgb.iter().map(|v| v.to_bits()).collect())
}

#[test]
fn separate_handles_on_several_threads_match_one_at_a_time() {
    let model = Model::new();
    let serial: Vec<_> = (0..4).map(|seed| work(&model, seed)).collect();
    for _round in 0..2 {
        let parallel: Vec<_> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..4)
                .map(|seed| {
                    s.spawn({
                        let model = &model;
                        move || work(model, seed)
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert!(parallel == serial, "results on four threads at once differ from one at a time");
    }
    // A failure on one thread leaves the other threads' messages alone.
    std::thread::scope(|s| {
        let a = s.spawn(|| {
            unsafe { pf_camera_set_get_camera(null(), 0, null_mut()) };
            std::thread::sleep(std::time::Duration::from_millis(50));
            message()
        });
        let b = s.spawn(|| {
            std::thread::sleep(std::time::Duration::from_millis(10));
            let mut p = null_mut();
            unsafe { pf_photo_set_new(&mut p) };
            unsafe { pf_photo_set_free(p) };
            message()
        });
        assert!(a.join().unwrap().contains("set"));
        assert_eq!(b.join().unwrap(), "");
    });
}
