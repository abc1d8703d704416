//! The camera-set C ABI, exercised from Rust through the exported functions: COLMAP and
//! Bundler files written with the Rust API and loaded through `pf_camera_set_new_from_file`,
//! camera fields (row-major rotation), image names, projections against `Camera::project`,
//! `pf_camera_set_transform` and `pf_camera_set_write`, and the contract: NULL arguments,
//! invalid UTF-8, missing files, bad indices, short buffers, NaN input, NULL handles.

use std::ffi::{CStr, CString, c_char};
use std::path::Path;
use std::ptr::{null, null_mut};

use nalgebra::{Rotation3, Vector3};
use photofuse::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose, SfmPoints};
use photofuse::ffi::cameras::*;
use photofuse::ffi::last_error::pf_last_error_message;
use photofuse::ffi::points::pf_points;
use photofuse::ffi::registration::pf_similarity;
use photofuse::ffi::status::pf_status;
use photofuse::io::bundler::write_bundler;
use photofuse::io::cameras::read_camera_set;
use photofuse::io::colmap::{ColmapFormat, write_colmap};
use photofuse::{PointCloud, Similarity};

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

fn last_message() -> String {
    unsafe { CStr::from_ptr(pf_last_error_message()) }.to_string_lossy().into_owned()
}

fn c_path(p: &Path) -> CString {
    CString::new(p.to_str().unwrap()).unwrap()
}

/// An owned handle for the tests: freed on drop.
struct Set(*mut pf_camera_set);

impl Drop for Set {
    fn drop(&mut self) {
        unsafe { pf_camera_set_free(self.0) };
    }
}

fn load(path: &Path) -> Set {
    let c = c_path(path);
    let mut out = null_mut();
    let status = unsafe { pf_camera_set_new_from_file(c.as_ptr(), &mut out) };
    assert_eq!(status, pf_status::Ok, "{}: {}", path.display(), last_message());
    assert!(!out.is_null());
    assert_eq!(last_message(), "");
    Set(out)
}

fn get_camera(set: &Set, index: usize) -> pf_camera {
    let mut out = sentinel_camera();
    let status = unsafe { pf_camera_set_get_camera(set.0, index, &mut out) };
    assert_eq!(status, pf_status::Ok, "{}", last_message());
    out
}

fn image_path(set: &Set, index: usize) -> Option<String> {
    let p = unsafe { pf_camera_set_image_path(set.0, index) };
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_str().unwrap().to_owned())
}

fn view(points: &[[f64; 3]]) -> pf_points {
    pf_points { data: points.as_ptr().cast(), count: points.len(), stride_bytes: 24, scalar_type: 2 }
}

/// Projects through the ABI, asserting success.
fn project(set: &Set, index: usize, points: &pf_points) -> Vec<[f64; 2]> {
    let mut out = vec![-1.0; 2 * points.count];
    let mut written = usize::MAX;
    let status = unsafe { pf_camera_set_project(set.0, index, points, out.as_mut_ptr(), out.len(), &mut written) };
    assert_eq!(status, pf_status::Ok, "{}", last_message());
    assert_eq!(written, 2 * points.count);
    out.chunks(2).map(|c| [c[0], c[1]]).collect()
}

fn sentinel_camera() -> pf_camera {
    pf_camera {
        width: 7,
        height: 7,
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

/// A 5 × 5 × 5 grid around the origin, which every test camera sees.
fn grid() -> Vec<[f64; 3]> {
    let mut g = Vec::new();
    for i in 0..5 {
        for j in 0..5 {
            for k in 0..5 {
                g.push([-0.5 + 0.25 * i as f64, -0.5 + 0.25 * j as f64, -0.5 + 0.25 * k as f64]);
            }
        }
    }
    g
}

fn pose(centre: [f64; 3]) -> Pose {
    Pose::look_at(centre, [0.05, -0.1, 0.02], [0.0, 0.0, 1.0])
}

/// Three COLMAP-style cameras (every model the writer keeps) and SfM points seen by them.
fn colmap_scene() -> CameraSet {
    let k = |fx: f64, fy: f64, cx: f64, cy: f64| Intrinsics { fx, fy, cx, cy };
    let cameras = vec![
        Camera::new("images/a.png", 640, 480, k(700.0, 690.0, 322.5, 237.25), Distortion::None, pose([4.0, 0.5, 1.0]))
            .unwrap(),
        Camera::new(
            "images/b.jpg",
            1920,
            1080,
            k(1500.0, 1512.0, 955.0, 545.5),
            Distortion::OpenCv { k1: -0.08, k2: 0.012, p1: 4e-4, p2: -3e-4 },
            pose([-1.0, 4.5, 0.5]),
        )
        .unwrap(),
        Camera::new(
            "c.png",
            800,
            600,
            k(900.0, 900.0, 400.0, 300.0),
            Distortion::Radial { k1: 0.05, k2: -0.004 },
            pose([0.5, -3.5, 3.0]),
        )
        .unwrap(),
    ];
    let points = grid()[..10].to_vec();
    let tracks = points
        .iter()
        .map(|p| (0..3u32).filter_map(|c| cameras[c as usize].project(*p).map(|px| (c, px))).collect())
        .collect();
    CameraSet { cameras, points: Some(SfmPoints { cloud: PointCloud::from_points(points), tracks }) }
}

fn rotation_row_major(c: &Camera) -> [f64; 9] {
    let r = &c.camera_from_world.rotation;
    std::array::from_fn(|i| r[(i / 3, i % 3)])
}

fn assert_same_camera(got: &pf_camera, want: &Camera) {
    assert_eq!((got.width, got.height), (want.width, want.height));
    let k = &want.intrinsics;
    assert_eq!([got.fx, got.fy, got.cx, got.cy], [k.fx, k.fy, k.cx, k.cy]);
    assert_eq!(got.distortion, want.distortion.as_opencv());
    assert_eq!(got.rotation, rotation_row_major(want), "rotation is row-major: rotation[3r + c] = R(r, c)");
    let t = &want.camera_from_world.translation;
    assert_eq!(got.translation, [t.x, t.y, t.z]);
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1.0)
}

/// A PNG signature and IHDR chunk: enough for the size sniffer.
fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut b = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
    b.extend(w.to_be_bytes());
    b.extend(h.to_be_bytes());
    b.extend([8, 2, 0, 0, 0, 0, 0, 0, 0]);
    b
}

fn known_similarity() -> Similarity {
    Similarity::new(1.75, Rotation3::from_euler_angles(0.4, -0.9, 2.2).into_inner(), Vector3::new(12.5, -7.25, 30.0))
}

// ---------------------------------------------------------------------------------------------
// COLMAP and Bundler through the ABI
// ---------------------------------------------------------------------------------------------

#[test]
fn colmap_model_through_the_abi() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("sparse");
    let truth = colmap_scene();
    write_colmap(&model, &truth, ColmapFormat::Text).unwrap();
    // What the Rust reader makes of the files: the ABI must give exactly this.
    let (read, _) = read_camera_set(&model).unwrap();

    let set = load(&model);
    assert_eq!(unsafe { pf_camera_set_len(set.0) }, 3);
    assert_eq!(unsafe { pf_camera_set_warning_count(set.0) }, 0);
    assert!(unsafe { pf_camera_set_warning(set.0, 0) }.is_null());

    let models = [pf_distortion_model::None, pf_distortion_model::Opencv, pf_distortion_model::Radial];
    for (i, want) in truth.cameras.iter().enumerate() {
        let got = get_camera(&set, i);
        assert_same_camera(&got, &read.cameras[i]);
        assert_eq!(got.distortion_model, models[i], "camera {i}");
        // And the camera written: the text files round-trip every number but the rotation
        // (through a quaternion).
        assert_eq!(
            [got.fx, got.fy, got.cx, got.cy],
            [want.intrinsics.fx, want.intrinsics.fy, want.intrinsics.cx, want.intrinsics.cy]
        );
        assert_eq!(got.distortion, want.distortion.as_opencv());
        for (a, b) in got.rotation.iter().zip(rotation_row_major(want)) {
            assert!((a - b).abs() < 1e-12, "camera {i}: {:?} vs {:?}", got.rotation, rotation_row_major(want));
        }
        assert_eq!(image_path(&set, i).as_deref(), Some(want.name.as_str()));
    }
    assert_eq!(get_camera(&set, 1).distortion, [-0.08, 0.012, 4e-4, -3e-4]);
    assert_eq!(image_path(&set, 3), None);

    // Projections equal Camera::project; a point behind the camera gives NaN.
    let mut points = grid();
    for (i, c) in read.cameras.iter().enumerate() {
        let centre = c.centre();
        let v = c.view_direction();
        points.push([centre[0] - v[0], centre[1] - v[1], centre[2] - v[2]]);
        let px = project(&set, i, &view(&points));
        for (p, got) in points.iter().zip(&px) {
            match c.project(*p) {
                Some(want) => assert!(
                    (got[0] - want[0]).abs() < 1e-9 && (got[1] - want[1]).abs() < 1e-9,
                    "camera {i}: {got:?} vs {want:?}"
                ),
                None => assert!(got[0].is_nan() && got[1].is_nan(), "camera {i}: behind gives {got:?}"),
            }
        }
        assert!(px.last().unwrap().iter().all(|v| v.is_nan()));
        assert!(px[..125].iter().all(|p| p[0].is_finite() && p[1].is_finite()));
        points.pop();
    }

    // PCL's layout (f32 x, y, z, padding) gives the projections of the f32-rounded points.
    let padded: Vec<[f32; 4]> = points.iter().map(|p| [p[0] as f32, p[1] as f32, p[2] as f32, 0.0]).collect();
    let f32_view = pf_points { data: padded.as_ptr().cast(), count: padded.len(), stride_bytes: 16, scalar_type: 1 };
    let px = project(&set, 1, &f32_view);
    for (p, got) in padded.iter().zip(&px) {
        let want = read.cameras[1].project([p[0] as f64, p[1] as f64, p[2] as f64]).unwrap();
        assert!((got[0] - want[0]).abs() < 1e-9 && (got[1] - want[1]).abs() < 1e-9);
    }

    // Zero points: nothing needed, NULL output allowed.
    let mut written = usize::MAX;
    let empty = pf_points { data: null(), count: 0, stride_bytes: 24, scalar_type: 2 };
    assert_eq!(unsafe { pf_camera_set_project(set.0, 0, &empty, null_mut(), 0, &mut written) }, pf_status::Ok);
    assert_eq!(written, 0);
}

#[test]
fn colmap_model_without_points_warns() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("sparse");
    write_colmap(&model, &colmap_scene(), ColmapFormat::Text).unwrap();
    std::fs::remove_file(model.join("points3D.txt")).unwrap();
    let set = load(&model);
    assert_eq!(unsafe { pf_camera_set_warning_count(set.0) }, 1);
    let w = unsafe { CStr::from_ptr(pf_camera_set_warning(set.0, 0)) }.to_str().unwrap();
    assert!(w.contains("points3D.txt") && w.contains("no points"), "{w}");
    assert!(unsafe { pf_camera_set_warning(set.0, 1) }.is_null());
}

#[test]
fn bundler_file_through_the_abi() {
    let dir = tempfile::tempdir().unwrap();
    let cameras: Vec<Camera> = [([3.0, 1.0, 1.5], (640, 480), 0.0), ([-2.0, 3.0, 0.5], (321, 241), -0.07)]
        .iter()
        .enumerate()
        .map(|(i, &(centre, (w, h), k1))| {
            let d = if k1 == 0.0 { Distortion::None } else { Distortion::Bundler { k1, k2: 0.006 } };
            Camera::new(
                format!("img_{i}.png"),
                w,
                h,
                Intrinsics::centred(650.0 + 40.0 * i as f64, w, h),
                d,
                pose(centre),
            )
            .unwrap()
        })
        .collect();
    for c in &cameras {
        std::fs::write(dir.path().join(&c.name), png_header(c.width, c.height)).unwrap();
    }
    let truth = CameraSet { cameras, points: None };
    let out = dir.path().join("bundle.out");
    write_bundler(&out, &dir.path().join("list.txt"), &truth).unwrap();

    let set = load(&out);
    assert_eq!(unsafe { pf_camera_set_len(set.0) }, 2);
    for (i, want) in truth.cameras.iter().enumerate() {
        let got = get_camera(&set, i);
        assert_eq!((got.width, got.height), (want.width, want.height), "sizes come from the image headers");
        assert_eq!([got.cx, got.cy], [want.width as f64 / 2.0, want.height as f64 / 2.0]);
        assert_eq!([got.fx, got.fy], [want.intrinsics.fx; 2]);
        // Bundler stores k1 k2 whatever the model was; a read camera is always BUNDLER.
        assert_eq!(got.distortion_model, pf_distortion_model::Bundler);
        assert_eq!(got.distortion, want.distortion.as_opencv());
        // Bundler's D = diag(1, -1, -1) flips signs only: the rotation comes back exactly.
        assert_eq!(got.rotation, rotation_row_major(want));
        assert_eq!(image_path(&set, i).as_deref(), Some(want.name.as_str()));

        let mut points = grid();
        let c = want.centre();
        points.push([2.0 * c[0], 2.0 * c[1], 2.0 * c[2]]); // behind: away from the origin it looks at
        let px = project(&set, i, &view(&points));
        for (p, got) in points.iter().zip(&px) {
            match want.project(*p) {
                Some(w) => assert!((got[0] - w[0]).abs() < 1e-9 && (got[1] - w[1]).abs() < 1e-9, "{got:?} vs {w:?}"),
                None => assert!(got[0].is_nan() && got[1].is_nan()),
            }
        }
        assert!(px.last().unwrap().iter().all(|v| v.is_nan()), "the point behind gives NaN");
    }
}

#[test]
fn transform_moves_cameras_and_points_and_write_keeps_it() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("sparse");
    let truth = colmap_scene();
    write_colmap(&model, &truth, ColmapFormat::Text).unwrap();
    let set = load(&model);
    let points = grid();
    let before: Vec<Vec<[f64; 2]>> = (0..3).map(|i| project(&set, i, &view(&points))).collect();

    let s = known_similarity();
    let abi_s = pf_similarity::from(&s);
    assert_eq!(unsafe { pf_camera_set_transform(set.0, &abi_s) }, pf_status::Ok, "{}", last_message());
    let moved: Vec<[f64; 3]> = points.iter().map(|p| s.apply(p)).collect();
    for (i, before) in before.iter().enumerate() {
        let after = project(&set, i, &view(&moved));
        for (a, b) in before.iter().zip(&after) {
            assert!(close(a[0], b[0], 1e-9) && close(a[1], b[1], 1e-9), "camera {i}: {a:?} vs {b:?}");
        }
        // The centre moved with the world: C' = s R C + t.
        let c = get_camera(&set, i);
        let r = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_row_slice(&c.rotation)).into_inner();
        let centre = -(r.transpose() * Vector3::from(c.translation));
        let want = s.apply(&truth.cameras[i].centre());
        for k in 0..3 {
            assert!(close(centre[k], want[k], 1e-9), "camera {i}: centre {centre:?} vs {want:?}");
        }
        // Intrinsics stay.
        assert_eq!([c.fx, c.fy, c.cx, c.cy], {
            let k = &truth.cameras[i].intrinsics;
            [k.fx, k.fy, k.cx, k.cy]
        });
    }

    // Writing keeps the moved cameras and the moved SfM points.
    let out = dir.path().join("moved");
    let c = c_path(&out);
    assert_eq!(unsafe { pf_camera_set_write(set.0, c.as_ptr()) }, pf_status::Ok, "{}", last_message());
    let (back, _) = read_camera_set(&out).unwrap();
    let sfm = back.points.as_ref().unwrap();
    for (got, p) in sfm.cloud.points.iter().zip(&truth.points.as_ref().unwrap().cloud.points) {
        let want = s.apply(p);
        for k in 0..3 {
            assert!(close(got[k], want[k], 1e-9), "{got:?} vs {want:?}");
        }
    }
    for (i, c) in back.cameras.iter().enumerate() {
        for (p, b) in moved.iter().zip(&before[i]) {
            let a = c.project(*p).unwrap();
            assert!(close(a[0], b[0], 1e-9) && close(a[1], b[1], 1e-9));
        }
    }

    // A similarity that is not one: INVALID_ARGUMENT, and the set is unchanged.
    let cam0 = get_camera(&set, 0);
    for bad in [
        pf_similarity { scale: 0.0, ..abi_s },
        pf_similarity { scale: f64::NAN, ..abi_s },
        pf_similarity { rotation: [1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 1.0], ..abi_s },
        pf_similarity { rotation: [-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], ..abi_s },
        pf_similarity { translation: [0.0, f64::INFINITY, 0.0], ..abi_s },
    ] {
        assert_eq!(unsafe { pf_camera_set_transform(set.0, &bad) }, pf_status::InvalidArgument);
        assert!(last_message().contains("target_from_source"), "{}", last_message());
        assert_eq!(get_camera(&set, 0), cam0);
    }
    assert_eq!(unsafe { pf_camera_set_transform(set.0, null()) }, pf_status::NullArgument);
    assert_eq!(unsafe { pf_camera_set_transform(null_mut(), &abi_s) }, pf_status::NullArgument);
    assert!(last_message().contains("set"), "{}", last_message());

    // A format that cannot hold the cameras: UNSUPPORTED naming the camera, nothing written.
    let bundle = dir.path().join("x.out");
    let c = c_path(&bundle);
    assert_eq!(unsafe { pf_camera_set_write(set.0, c.as_ptr()) }, pf_status::Unsupported);
    assert!(last_message().contains("x.out") && last_message().contains("camera 0"), "{}", last_message());
    assert!(!bundle.exists());
    assert_eq!(unsafe { pf_camera_set_write(set.0, null()) }, pf_status::NullArgument);
    assert_eq!(unsafe { pf_camera_set_write(null(), c.as_ptr()) }, pf_status::NullArgument);
}

// ---------------------------------------------------------------------------------------------
// The contract
// ---------------------------------------------------------------------------------------------

/// A clone is independent: moving it leaves the original's cameras as they were; NULLs are named.
#[test]
fn clone_is_independent_of_the_original() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("sparse");
    write_colmap(&model, &colmap_scene(), ColmapFormat::Text).unwrap();
    let set = load(&model);
    let mut raw = null_mut();
    assert_eq!(unsafe { pf_camera_set_clone(set.0, &mut raw) }, pf_status::Ok, "{}", last_message());
    let copy = Set(raw);
    assert_eq!(unsafe { pf_camera_set_len(copy.0) }, unsafe { pf_camera_set_len(set.0) });
    assert_eq!(image_path(&copy, 2), image_path(&set, 2));
    let abi_s = pf_similarity::from(&known_similarity());
    assert_eq!(unsafe { pf_camera_set_transform(copy.0, &abi_s) }, pf_status::Ok, "{}", last_message());
    let (moved, kept) = (get_camera(&copy, 1), get_camera(&load(&model), 1));
    assert_eq!(get_camera(&set, 1), kept);
    assert_ne!(moved.translation, kept.translation);

    let mut out = dangling();
    assert_eq!(unsafe { pf_camera_set_clone(std::ptr::null(), &mut out) }, pf_status::NullArgument);
    assert!(out.is_null());
    assert!(last_message().contains("`set`"), "{}", last_message());
    assert_eq!(unsafe { pf_camera_set_clone(set.0, null_mut()) }, pf_status::NullArgument);
}

/// A non-NULL pointer that no handle has, to prove failures overwrite `*out` with NULL.
fn dangling() -> *mut pf_camera_set {
    std::ptr::NonNull::dangling().as_ptr()
}

#[test]
fn new_from_file_failures_set_out_to_null() {
    let dir = tempfile::tempdir().unwrap();

    let mut out = dangling();
    assert_eq!(unsafe { pf_camera_set_new_from_file(null(), &mut out) }, pf_status::NullArgument);
    assert!(out.is_null());
    assert!(last_message().contains("path"), "{}", last_message());

    let missing = dir.path().join("no_such_model");
    let c = c_path(&missing);
    assert_eq!(unsafe { pf_camera_set_new_from_file(c.as_ptr(), null_mut()) }, pf_status::NullArgument);
    assert!(last_message().contains("out"), "{}", last_message());

    let mut out = dangling();
    let bad_utf8 = b"/tmp/\xff\xfe.out\0";
    let st = unsafe { pf_camera_set_new_from_file(bad_utf8.as_ptr().cast::<c_char>(), &mut out) };
    assert_eq!(st, pf_status::InvalidArgument);
    assert!(out.is_null());
    assert!(last_message().contains("UTF-8") && last_message().contains("offset 5"), "{}", last_message());

    let mut out = dangling();
    assert_eq!(unsafe { pf_camera_set_new_from_file(c"".as_ptr(), &mut out) }, pf_status::InvalidArgument);
    assert!(out.is_null() && last_message().contains("empty"), "{}", last_message());

    // A missing folder, a missing Bundler file: IO naming the path.
    for missing in [missing, dir.path().join("no_such.out")] {
        let c = c_path(&missing);
        let mut out = dangling();
        assert_eq!(unsafe { pf_camera_set_new_from_file(c.as_ptr(), &mut out) }, pf_status::Io);
        assert!(out.is_null());
        assert!(last_message().contains(missing.to_str().unwrap()), "{}", last_message());
    }

    // Malformed contents: PARSE naming the file and the line.
    let model = dir.path().join("sparse");
    write_colmap(&model, &colmap_scene(), ColmapFormat::Text).unwrap();
    let cams = model.join("cameras.txt");
    let text = std::fs::read_to_string(&cams).unwrap().replace("1 PINHOLE 640 480 700", "1 PINHOLE 640 480 7x0");
    std::fs::write(&cams, text).unwrap();
    let c = c_path(&model);
    let mut out = dangling();
    assert_eq!(unsafe { pf_camera_set_new_from_file(c.as_ptr(), &mut out) }, pf_status::Parse);
    assert!(out.is_null());
    let m = last_message();
    assert!(m.contains("cameras.txt") && m.contains("line 4") && m.contains("7x0"), "{m}");

    // A folder that is not a model, a file of another kind: UNSUPPORTED.
    let c = c_path(dir.path());
    assert_eq!(unsafe { pf_camera_set_new_from_file(c.as_ptr(), &mut out) }, pf_status::Unsupported);
    assert!(out.is_null());
}

#[test]
fn handles_indices_and_buffers() {
    // NULL handles.
    unsafe { pf_camera_set_free(null_mut()) };
    assert_eq!(unsafe { pf_camera_set_len(null()) }, 0);
    assert_eq!(unsafe { pf_camera_set_warning_count(null()) }, 0);
    assert!(unsafe { pf_camera_set_warning(null(), 0) }.is_null());
    assert!(unsafe { pf_camera_set_image_path(null(), 0) }.is_null());
    let mut cam = sentinel_camera();
    assert_eq!(unsafe { pf_camera_set_get_camera(null(), 0, &mut cam) }, pf_status::NullArgument);
    assert!(last_message().contains("set"), "{}", last_message());

    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("sparse");
    write_colmap(&model, &colmap_scene(), ColmapFormat::Text).unwrap();
    let set = load(&model);

    // A bad index: INVALID_ARGUMENT naming the index and the count; the out-param untouched.
    assert_eq!(unsafe { pf_camera_set_get_camera(set.0, 3, &mut cam) }, pf_status::InvalidArgument);
    assert!(last_message().contains("`index` 3") && last_message().contains("3 cameras"), "{}", last_message());
    assert_eq!(cam, sentinel_camera());
    assert_eq!(unsafe { pf_camera_set_get_camera(set.0, 0, null_mut()) }, pf_status::NullArgument);
    assert!(last_message().contains("out"), "{}", last_message());

    let points = grid();
    let v = view(&points);
    let needed = 2 * points.len();
    let mut buf = vec![-1.0; needed];
    let mut written = usize::MAX;
    let st = unsafe { pf_camera_set_project(set.0, 9, &v, buf.as_mut_ptr(), buf.len(), &mut written) };
    assert_eq!(st, pf_status::InvalidArgument);
    assert!(last_message().contains("`index` 9"), "{}", last_message());
    assert_eq!(written, usize::MAX);

    // A short buffer: BUFFER_TOO_SMALL, *written = the doubles needed, nothing projected.
    let st = unsafe { pf_camera_set_project(set.0, 0, &v, buf.as_mut_ptr(), needed - 1, &mut written) };
    assert_eq!(st, pf_status::BufferTooSmall);
    assert_eq!(written, needed);
    assert!(last_message().contains(&needed.to_string()) && last_message().contains("out_pixels"));
    assert!(buf.iter().all(|&x| x == -1.0), "nothing written on BUFFER_TOO_SMALL");
    // The size query: capacity 0, NULL buffer.
    written = 0;
    let st = unsafe { pf_camera_set_project(set.0, 0, &v, null_mut(), 0, &mut written) };
    assert_eq!((st, written), (pf_status::BufferTooSmall, needed));
    // Enough capacity but a NULL buffer.
    let st = unsafe { pf_camera_set_project(set.0, 0, &v, null_mut(), needed, &mut written) };
    assert_eq!(st, pf_status::NullArgument);
    assert!(last_message().contains("out_pixels"), "{}", last_message());

    // NaN input: NON_FINITE_INPUT naming the point; nothing written.
    let mut nan = points.clone();
    nan[17][1] = f64::NAN;
    written = usize::MAX;
    let st = unsafe { pf_camera_set_project(set.0, 0, &view(&nan), buf.as_mut_ptr(), buf.len(), &mut written) };
    assert_eq!(st, pf_status::NonFiniteInput);
    assert!(last_message().contains("point 17") && last_message().contains("points"), "{}", last_message());
    assert_eq!(written, usize::MAX);
    assert!(buf.iter().all(|&x| x == -1.0));

    // The point view's own checks, and NULL arguments.
    let bad = pf_points { scalar_type: 9, ..v };
    let st = unsafe { pf_camera_set_project(set.0, 0, &bad, buf.as_mut_ptr(), buf.len(), &mut written) };
    assert_eq!(st, pf_status::InvalidEnum);
    let short = pf_points { stride_bytes: 8, ..v };
    let st = unsafe { pf_camera_set_project(set.0, 0, &short, buf.as_mut_ptr(), buf.len(), &mut written) };
    assert_eq!(st, pf_status::InvalidArgument);
    let st = unsafe { pf_camera_set_project(set.0, 0, null(), buf.as_mut_ptr(), buf.len(), &mut written) };
    assert_eq!(st, pf_status::NullArgument);
    let st = unsafe { pf_camera_set_project(set.0, 0, &v, buf.as_mut_ptr(), buf.len(), null_mut()) };
    assert_eq!(st, pf_status::NullArgument);
    assert!(last_message().contains("written"), "{}", last_message());
    let st = unsafe { pf_camera_set_project(null(), 0, &v, buf.as_mut_ptr(), buf.len(), &mut written) };
    assert_eq!(st, pf_status::NullArgument);

    // Accessors that return no status leave the last message alone; a success clears it.
    let before = last_message();
    assert!(!before.is_empty());
    assert_eq!(unsafe { pf_camera_set_len(set.0) }, 3);
    assert!(image_path(&set, 0).is_some());
    assert_eq!(last_message(), before);
    let _ = get_camera(&set, 2);
    assert_eq!(last_message(), "");
}

/// A MeshLab project with one raster whose rotation, a turn of 45° about x, is written with the
/// entries given (`r11` the second diagonal entry, `c` the third, `s` the sine).
fn mlp_with_rotation(r11: &str, c: &str, s: &str) -> String {
    format!(
        "<!DOCTYPE MeshLabDocument>\n<MeshLabProject>\n <MeshGroup/>\n <RasterGroup>\n  <MLRaster label=\"a.jpg\">\n   \
         <VCGCamera TranslationVector=\"0 0 -3 1\" RotationMatrix=\"1 0 0 0 0 {r11} -{s} 0 0 {s} {c} 0 0 0 0 1 \" \
         CameraType=\"0\" FocalMm=\"500\" LensDistortion=\"0 0\" PixelSizeMm=\"1 1\" ViewportPx=\"640 480\" \
         CenterPx=\"320 240\"/>\n   <Plane semantic=\"1\" fileName=\"a.jpg\"/>\n  </MLRaster>\n </RasterGroup>\n\
         </MeshLabProject>\n"
    )
}

#[test]
fn rotations_written_with_limited_precision_warn_through_the_abi() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("six.mlp");
    // cos 45° = sin 45° = 0.70710678...; 4 digits leave the rotation 1.9e-5 from orthonormal.
    std::fs::write(&p, mlp_with_rotation("0.7071", "0.7071", "0.7071")).unwrap();
    let set = load(&p);
    assert_eq!(unsafe { pf_camera_set_warning_count(set.0) }, 1);
    let w = unsafe { CStr::from_ptr(pf_camera_set_warning(set.0, 0)) }.to_str().unwrap();
    let written: f64 = "0.7071".parse().unwrap();
    let dev = (2.0 * written * written - 1.0).abs();
    assert!(w.contains("six.mlp") && w.contains("nearest rotation") && w.contains(&format!("{dev:.1e}")), "{w}");
    let cam = get_camera(&set, 0);
    let h = std::f64::consts::FRAC_1_SQRT_2;
    // diag(1, −1, −1) · R_vcg, now exactly a rotation.
    let expect = [1.0, 0.0, 0.0, 0.0, -h, h, 0.0, -h, -h];
    for (got, want) in cam.rotation.iter().zip(expect) {
        assert!((got - want).abs() < 1e-4, "{:?}", cam.rotation);
    }

    // 5e-2 off: PF_STATUS_PARSE with the figure, and no handle.
    let bad = dir.path().join("bad.mlp");
    std::fs::write(&bad, mlp_with_rotation("0.7571", "0.7071", "0.7071")).unwrap();
    let c = c_path(&bad);
    let mut out = null_mut();
    let status = unsafe { pf_camera_set_new_from_file(c.as_ptr(), &mut out) };
    assert_eq!(status, pf_status::Parse);
    assert!(out.is_null());
    let m = last_message();
    assert!(m.contains("bad.mlp") && m.contains("line 6") && m.contains("raster 0") && m.contains("1e-2"), "{m}");
}
