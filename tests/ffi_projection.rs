//! The colour-projection C ABI, exercised from Rust through the exported functions: a plane
//! mesh seen from above by one camera (a COLMAP model written with the Rust API and loaded
//! through `pf_camera_set_new_from_file`), its photo left half red, right half blue, added as a
//! padded BGR8 view (`pf_photo_set_add_image`) and as a PNG (`pf_photo_set_add_file`); the
//! colours on each half, n_photos and the weights, determinism, and the contract: NULL
//! arguments, a bad pixel format, a size mismatch, a short buffer, an out-of-range face.

use std::ffi::{CStr, CString};
use std::path::Path;
use std::ptr::{null, null_mut};

use photofuse::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose};
use photofuse::ffi::cameras::*;
use photofuse::ffi::last_error::pf_last_error_message;
use photofuse::ffi::points::{pf_points, pf_scalar_type};
use photofuse::ffi::projection::*;
use photofuse::ffi::status::pf_status;
use photofuse::io::colmap::{ColmapFormat, write_colmap};

const W: u32 = 80;
const H: u32 = 60;

fn last_message() -> String {
    unsafe { CStr::from_ptr(pf_last_error_message()) }.to_string_lossy().into_owned()
}

struct Cameras(*mut pf_camera_set);
impl Drop for Cameras {
    fn drop(&mut self) {
        unsafe { pf_camera_set_free(self.0) };
    }
}

struct Photos(*mut pf_photo_set);
impl Drop for Photos {
    fn drop(&mut self) {
        unsafe { pf_photo_set_free(self.0) };
    }
}

fn new_photos() -> Photos {
    let mut out = null_mut();
    assert_eq!(unsafe { pf_photo_set_new(&mut out) }, pf_status::Ok);
    assert!(!out.is_null());
    Photos(out)
}

/// A camera 3 units above the origin looking down -z; camera x = world x, so the image's left
/// half sees x < 0. The plane [-1, 1]² spans columns 10..70.
fn camera() -> Camera {
    let pose = Pose::look_at([0.0, 0.0, 3.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    Camera::new("photo.png", W, H, Intrinsics::centred(90.0, W, H), Distortion::None, pose).unwrap()
}

fn load_cameras(dir: &Path) -> Cameras {
    let model = dir.join("model");
    write_colmap(&model, &CameraSet { cameras: vec![camera()], points: None }, ColmapFormat::Text).unwrap();
    let c = CString::new(model.to_str().unwrap()).unwrap();
    let mut out = null_mut();
    let status = unsafe { pf_camera_set_new_from_file(c.as_ptr(), &mut out) };
    assert_eq!(status, pf_status::Ok, "{}", last_message());
    Cameras(out)
}

/// The plane z = 0 over [-1, 1]², an n × n grid of vertices, triangles wound counter-clockwise
/// seen from +z (normals towards the camera).
fn plane(n: usize) -> (Vec<f32>, Vec<u32>) {
    let mut xyz = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let s = |k: usize| -1.0 + 2.0 * k as f32 / (n - 1) as f32;
            xyz.extend_from_slice(&[s(i), s(j), 0.0]);
        }
    }
    let mut faces = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let v = (j * n + i) as u32;
            let n = n as u32;
            faces.extend_from_slice(&[v, v + 1, v + n + 1, v, v + n + 1, v + n]);
        }
    }
    (xyz, faces)
}

fn view(xyz: &[f32]) -> pf_points {
    pf_points {
        data: xyz.as_ptr().cast(),
        count: xyz.len() / 3,
        stride_bytes: 12,
        scalar_type: pf_scalar_type::F32 as u32,
    }
}

/// A BGR8 image with rows padded to `stride` bytes: left half red, right half blue; the
/// padding is green so that reading it would show.
/// A photo set of the one camera and its BGR image passed as a view with row stride `stride`.
fn photos_from_bgr_view(dir: &Path, stride: usize) -> Photos {
    let cams = load_cameras(dir);
    let photos = new_photos();
    let data = bgr_image(stride);
    let image = pf_image_view {
        data: data.as_ptr(),
        width: W,
        height: H,
        row_stride_bytes: stride,
        pixel_format: pf_pixel_format::Bgr8 as u32,
    };
    assert_eq!(unsafe { pf_photo_set_add_image(photos.0, cams.0, 0, &image) }, pf_status::Ok, "{}", last_message());
    photos
}

fn bgr_image(stride: usize) -> Vec<u8> {
    let mut data = vec![0u8; stride * H as usize];
    for y in 0..H as usize {
        let row = &mut data[y * stride..(y + 1) * stride];
        for (k, b) in row.iter_mut().enumerate() {
            let x = k / 3;
            *b = if x >= W as usize {
                if k % 3 == 1 { 255 } else { 0 }
            } else if x < W as usize / 2 {
                [0, 0, 255][k % 3]
            } else {
                [255, 0, 0][k % 3]
            };
        }
    }
    data
}

struct Output {
    rgb: Vec<f32>,
    weight: Vec<f32>,
    n_photos: Vec<u16>,
}

fn project(points: &pf_points, faces: &[u32], photos: &Photos) -> Output {
    let n = points.count;
    let mut out = Output { rgb: vec![-1.0; 3 * n], weight: vec![-1.0; n], n_photos: vec![99; n] };
    let mut written = 0usize;
    let status = unsafe {
        pf_project_colors(
            points,
            null(),
            if faces.is_empty() { null() } else { faces.as_ptr() },
            faces.len() / 3,
            photos.0,
            null(),
            out.rgb.as_mut_ptr(),
            out.rgb.len(),
            out.weight.as_mut_ptr(),
            out.n_photos.as_mut_ptr(),
            null_mut(),
            &mut written,
        )
    };
    assert_eq!(status, pf_status::Ok, "{}", last_message());
    assert_eq!(written, 3 * n);
    out
}

/// Interior points away from the seam: red for x < -0.15, blue for x > 0.15, one photo each.
fn check_halves(xyz: &[f32], out: &Output) {
    let mut checked = [0usize; 2];
    for (i, p) in xyz.chunks_exact(3).enumerate() {
        let (x, y) = (p[0], p[1]);
        if x.abs() > 0.8 || y.abs() > 0.8 || x.abs() < 0.15 {
            continue;
        }
        let c = &out.rgb[3 * i..3 * i + 3];
        let want = if x < 0.0 { [1.0, 0.0, 0.0] } else { [0.0, 0.0, 1.0] };
        for k in 0..3 {
            assert!((c[k] - want[k]).abs() < 1e-5, "point {i} ({x}, {y}): colour {c:?}, want {want:?}");
        }
        assert_eq!(out.n_photos[i], 1, "point {i} ({x}, {y})");
        assert!(out.weight[i] > 0.0, "point {i}: weight {}", out.weight[i]);
        checked[(x > 0.0) as usize] += 1;
    }
    assert!(checked[0] > 50 && checked[1] > 50, "{checked:?}");
}

#[test]
fn plane_from_padded_bgr_view() {
    let dir = tempfile::tempdir().unwrap();
    let photos = photos_from_bgr_view(dir.path(), 3 * W as usize + 17);
    assert_eq!(unsafe { pf_photo_set_len(photos.0) }, 1);
    let (xyz, faces) = plane(41);
    let out = project(&view(&xyz), &faces, &photos);
    check_halves(&xyz, &out);
    // Deterministic: the same bits again.
    let again = project(&view(&xyz), &faces, &photos);
    assert_eq!(
        out.rgb.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        again.rgb.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(out.n_photos, again.n_photos);
    // Points off the plane's view (behind the camera) stay unseen and black.
    let mut extra = xyz.clone();
    extra.extend_from_slice(&[0.0, 0.0, 10.0]);
    let o = project(&view(&extra), &faces, &photos);
    let last = extra.len() / 3 - 1;
    assert_eq!(o.n_photos[last], 0);
    assert_eq!(&o.rgb[3 * last..], &[0.0, 0.0, 0.0]);
}

#[test]
fn plane_from_png_file_and_rgba_mask() {
    let dir = tempfile::tempdir().unwrap();
    let cams = load_cameras(dir.path());
    let png = dir.path().join("photo.png");
    image::RgbImage::from_fn(W, H, |x, _| if x < W / 2 { image::Rgb([255, 0, 0]) } else { image::Rgb([0, 0, 255]) })
        .save(&png)
        .unwrap();
    let photos = new_photos();
    let c = CString::new(png.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { pf_photo_set_add_file(photos.0, cams.0, 0, c.as_ptr()) }, pf_status::Ok, "{}", last_message());
    let (xyz, faces) = plane(41);
    check_halves(&xyz, &project(&view(&xyz), &faces, &photos));

    // RGBA8 with alpha 0 on the right half: the mask removes it (n_photos 0 there).
    let mut rgba = Vec::new();
    for _y in 0..H {
        for x in 0..W {
            rgba.extend_from_slice(if x < W / 2 { &[255, 0, 0, 255] } else { &[0, 0, 255, 0] });
        }
    }
    let masked = new_photos();
    let image = pf_image_view {
        data: rgba.as_ptr(),
        width: W,
        height: H,
        row_stride_bytes: 4 * W as usize,
        pixel_format: pf_pixel_format::Rgba8 as u32,
    };
    assert_eq!(unsafe { pf_photo_set_add_image(masked.0, cams.0, 0, &image) }, pf_status::Ok, "{}", last_message());
    let out = project(&view(&xyz), &faces, &masked);
    for (i, p) in xyz.chunks_exact(3).enumerate() {
        if p[0] > 0.15 && p[0] < 0.8 && p[1].abs() < 0.8 {
            assert_eq!(out.n_photos[i], 0, "point {i} {p:?} is masked out");
        }
        if p[0] < -0.15 && p[0] > -0.8 && p[1].abs() < 0.8 {
            assert_eq!(out.n_photos[i], 1, "point {i} {p:?}");
        }
    }
}

/// Masks set after the photo was added, from a file and from a padded byte view: the right
/// half masked out loses its colour; bad indices, sizes and strides are named and change nothing.
#[test]
fn masks_from_file_and_view_after_adding() {
    let dir = tempfile::tempdir().unwrap();
    let (xyz, faces) = plane(41);
    let right_masked = |p: &[f32], out: &Output, i: usize| {
        if p[0] > 0.15 && p[0] < 0.8 && p[1].abs() < 0.8 {
            assert_eq!(out.n_photos[i], 0, "point {i} {p:?} is masked out");
        }
        if p[0] < -0.15 && p[0] > -0.8 && p[1].abs() < 0.8 {
            assert_eq!(out.n_photos[i], 1, "point {i} {p:?}");
        }
    };
    // From a file (8-bit grey PNG, white = object).
    let mask_png = dir.path().join("mask.png");
    image::GrayImage::from_fn(W, H, |x, _| image::Luma([if x < W / 2 { 255 } else { 0 }])).save(&mask_png).unwrap();
    let photos = photos_from_bgr_view(dir.path(), 3 * W as usize);
    let c = CString::new(mask_png.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { pf_photo_set_set_mask_file(photos.0, 0, c.as_ptr()) }, pf_status::Ok, "{}", last_message());
    let out = project(&view(&xyz), &faces, &photos);
    for (i, p) in xyz.chunks_exact(3).enumerate() {
        right_masked(p, &out, i);
    }
    assert_eq!(unsafe { pf_photo_set_set_mask_file(photos.0, 1, c.as_ptr()) }, pf_status::InvalidArgument);
    assert!(last_message().contains("`photo_index` 1"), "{}", last_message());
    let missing = CString::new(dir.path().join("none.png").to_str().unwrap()).unwrap();
    assert_eq!(unsafe { pf_photo_set_set_mask_file(photos.0, 0, missing.as_ptr()) }, pf_status::Io);
    assert!(last_message().contains("none.png"), "{}", last_message());

    // From a view with padded rows (the padding is 0, so reading it would shift the mask).
    let stride = W as usize + 5;
    let mut bytes = vec![0u8; stride * H as usize];
    for y in 0..H as usize {
        for x in 0..W as usize / 2 {
            bytes[y * stride + x] = 200;
        }
    }
    let photos = photos_from_bgr_view(dir.path(), 3 * W as usize);
    let set =
        |w: u32, h: u32, stride: usize| unsafe { pf_photo_set_set_mask(photos.0, 0, bytes.as_ptr(), w, h, stride) };
    assert_eq!(set(W, H - 1, stride), pf_status::InvalidArgument);
    assert!(last_message().contains(&format!("{W}x{}", H - 1)), "{}", last_message());
    assert_eq!(set(W, H, W as usize - 1), pf_status::InvalidArgument);
    assert!(last_message().contains("row_stride_bytes"), "{}", last_message());
    // The failed calls left the photo unmasked: every point of the view is seen.
    let before = project(&view(&xyz), &faces, &photos);
    check_halves(&xyz, &before);
    assert_eq!(set(W, H, stride), pf_status::Ok, "{}", last_message());
    let out = project(&view(&xyz), &faces, &photos);
    for (i, p) in xyz.chunks_exact(3).enumerate() {
        right_masked(p, &out, i);
    }
}

#[test]
fn defaults_mirror_the_library() {
    let d = pf_projection_params_default();
    assert_eq!(
        photofuse::projection::ProjectionParams::try_from(&d).unwrap(),
        photofuse::projection::ProjectionParams::default()
    );
    assert_eq!(d.correction_mode, pf_correction_mode::Off as u32);
}

#[test]
fn correction_runs_through_the_abi_and_bad_modes_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let photos = photos_from_bgr_view(dir.path(), 3 * W as usize);
    let (xyz, faces) = plane(41);
    let points = view(&xyz);
    let n = points.count;
    let run = |mode: u32, rgb: &mut [f32], displacement: &mut [f32]| {
        let mut params = pf_projection_params_default();
        params.correction_mode = mode;
        let mut written = 0usize;
        unsafe {
            pf_project_colors(
                &points,
                null(),
                faces.as_ptr(),
                faces.len() / 3,
                photos.0,
                &params,
                rgb.as_mut_ptr(),
                rgb.len(),
                null_mut(),
                null_mut(),
                displacement.as_mut_ptr(),
                &mut written,
            )
        }
    };
    let (mut rgb, mut displacement) = (vec![-1.0f32; 3 * n], vec![-1.0f32; n]);
    assert_eq!(run(7, &mut rgb, &mut displacement), pf_status::InvalidEnum);
    assert!(last_message().contains("correction_mode"), "{}", last_message());
    assert!(displacement.iter().all(|&d| d == -1.0), "nothing written on failure");
    // One photo: nothing to match against, so the consensus moves nothing and every
    // displacement is written as 0; the colours equal the plain blend's.
    assert_eq!(
        run(pf_correction_mode::Consensus as u32, &mut rgb, &mut displacement),
        pf_status::Ok,
        "{}",
        last_message()
    );
    assert!(displacement.iter().all(|&d| d == 0.0));
    let plain = project(&points, &faces, &photos);
    assert_eq!(rgb, plain.rgb);
}

#[test]
fn contract() {
    let dir = tempfile::tempdir().unwrap();
    let cams = load_cameras(dir.path());
    let photos = new_photos();
    let stride = 3 * W as usize;
    let data = bgr_image(stride);
    let good = pf_image_view { data: data.as_ptr(), width: W, height: H, row_stride_bytes: stride, pixel_format: 1 };

    assert_eq!(unsafe { pf_photo_set_new(null_mut()) }, pf_status::NullArgument);
    assert_eq!(unsafe { pf_photo_set_len(null()) }, 0);
    unsafe { pf_photo_set_free(null_mut()) };
    assert_eq!(unsafe { pf_photo_set_add_image(null_mut(), cams.0, 0, &good) }, pf_status::NullArgument);
    assert!(last_message().contains("`set`"), "{}", last_message());
    assert_eq!(unsafe { pf_photo_set_add_image(photos.0, null(), 0, &good) }, pf_status::NullArgument);
    assert!(last_message().contains("`cameras`"), "{}", last_message());
    assert_eq!(unsafe { pf_photo_set_add_image(photos.0, cams.0, 0, null()) }, pf_status::NullArgument);
    let no_data = pf_image_view { data: null(), ..good };
    assert_eq!(unsafe { pf_photo_set_add_image(photos.0, cams.0, 0, &no_data) }, pf_status::NullArgument);
    assert_eq!(unsafe { pf_photo_set_add_file(photos.0, cams.0, 0, null()) }, pf_status::NullArgument);

    // Bad enum, size mismatch, short stride, bad camera index, missing file.
    let bad_format = pf_image_view { pixel_format: 9, ..good };
    assert_eq!(unsafe { pf_photo_set_add_image(photos.0, cams.0, 0, &bad_format) }, pf_status::InvalidEnum);
    assert!(last_message().contains("pixel_format") && last_message().contains('9'), "{}", last_message());
    let small = pf_image_view { width: W - 1, ..good };
    assert_eq!(unsafe { pf_photo_set_add_image(photos.0, cams.0, 0, &small) }, pf_status::InvalidArgument);
    let m = last_message();
    assert!(m.contains("79x60") && m.contains("80x60"), "{m}");
    let short = pf_image_view { row_stride_bytes: stride - 1, ..good };
    assert_eq!(unsafe { pf_photo_set_add_image(photos.0, cams.0, 0, &short) }, pf_status::InvalidArgument);
    assert!(last_message().contains("row_stride_bytes"), "{}", last_message());
    assert_eq!(unsafe { pf_photo_set_add_image(photos.0, cams.0, 1, &good) }, pf_status::InvalidArgument);
    assert!(last_message().contains("`camera_index` 1"), "{}", last_message());
    let missing = CString::new(dir.path().join("missing.png").to_str().unwrap()).unwrap();
    assert_eq!(unsafe { pf_photo_set_add_file(photos.0, cams.0, 0, missing.as_ptr()) }, pf_status::Io);
    assert!(last_message().contains("missing.png"), "{}", last_message());
    assert_eq!(unsafe { pf_photo_set_len(photos.0) }, 0, "failures leave the set unchanged");

    assert_eq!(unsafe { pf_photo_set_add_image(photos.0, cams.0, 0, &good) }, pf_status::Ok);
    let (xyz, faces) = plane(5);
    let points = view(&xyz);
    let n = points.count;
    let mut rgb = vec![7.0f32; 3 * n];
    let mut written = 0usize;
    let call = |pts: *const pf_points,
                faces: &[u32],
                photos: *const pf_photo_set,
                rgb: &mut [f32],
                cap: usize,
                written: *mut usize| unsafe {
        pf_project_colors(
            pts,
            null(),
            if faces.is_empty() { null() } else { faces.as_ptr() },
            faces.len() / 3,
            photos,
            null(),
            rgb.as_mut_ptr(),
            cap,
            null_mut(),
            null_mut(),
            null_mut(),
            written,
        )
    };
    assert_eq!(call(null(), &faces, photos.0, &mut rgb, 3 * n, &mut written), pf_status::NullArgument);
    assert_eq!(call(&points, &faces, null(), &mut rgb, 3 * n, &mut written), pf_status::NullArgument);
    assert_eq!(call(&points, &faces, photos.0, &mut rgb, 3 * n, null_mut()), pf_status::NullArgument);
    // Short buffer: *written = 3 * count, nothing computed.
    assert_eq!(call(&points, &faces, photos.0, &mut rgb, 3 * n - 1, &mut written), pf_status::BufferTooSmall);
    assert_eq!(written, 3 * n);
    assert!(rgb.iter().all(|&v| v == 7.0));
    written = 0;
    assert_eq!(
        unsafe {
            pf_project_colors(
                &points,
                null(),
                faces.as_ptr(),
                faces.len() / 3,
                photos.0,
                null(),
                null_mut(),
                0,
                null_mut(),
                null_mut(),
                null_mut(),
                &mut written,
            )
        },
        pf_status::BufferTooSmall
    );
    assert_eq!(written, 3 * n);
    // A face past the points, named.
    let mut bad = faces.clone();
    bad[3 * 3 + 1] = n as u32;
    written = 0;
    assert_eq!(call(&points, &bad, photos.0, &mut rgb, 3 * n, &mut written), pf_status::InvalidArgument);
    assert!(last_message().contains("face 3"), "{}", last_message());
    assert_eq!(written, 0);
    // NULL faces with a count, a bad params value, a normals count mismatch.
    assert_eq!(
        unsafe {
            pf_project_colors(
                &points,
                null(),
                null(),
                2,
                photos.0,
                null(),
                rgb.as_mut_ptr(),
                3 * n,
                null_mut(),
                null_mut(),
                null_mut(),
                &mut written,
            )
        },
        pf_status::NullArgument
    );
    let mut params = pf_projection_params_default();
    params.depth_tolerance = -1.0;
    assert_eq!(
        unsafe {
            pf_project_colors(
                &points,
                null(),
                faces.as_ptr(),
                faces.len() / 3,
                photos.0,
                &params,
                rgb.as_mut_ptr(),
                3 * n,
                null_mut(),
                null_mut(),
                null_mut(),
                &mut written,
            )
        },
        pf_status::InvalidArgument
    );
    assert!(last_message().contains("depth_tolerance"), "{}", last_message());
    let normals = view(&xyz[..6]);
    assert_eq!(
        unsafe {
            pf_project_colors(
                &points,
                &normals,
                faces.as_ptr(),
                faces.len() / 3,
                photos.0,
                null(),
                rgb.as_mut_ptr(),
                3 * n,
                null_mut(),
                null_mut(),
                null_mut(),
                &mut written,
            )
        },
        pf_status::InvalidArgument
    );
    assert!(last_message().contains("normals"), "{}", last_message());
    // And it works with explicit normals.
    let up: Vec<f32> = (0..n).flat_map(|_| [0.0, 0.0, 1.0]).collect();
    assert_eq!(
        unsafe {
            pf_project_colors(
                &points,
                &view(&up),
                faces.as_ptr(),
                faces.len() / 3,
                photos.0,
                null(),
                rgb.as_mut_ptr(),
                3 * n,
                null_mut(),
                null_mut(),
                null_mut(),
                &mut written,
            )
        },
        pf_status::Ok,
        "{}",
        last_message()
    );
    assert_eq!(written, 3 * n);
}

/// A photo added from a file is decoded by the projection, not when added: the same colours as
/// its pixels given as a view, its masks (file or bytes, set after adding) applied at decoding,
/// and a file removed after adding named by the projection's error.
#[test]
fn photo_files_are_decoded_when_the_projection_needs_them() {
    let dir = tempfile::tempdir().unwrap();
    let cams = load_cameras(dir.path());
    let (xyz, faces) = plane(41);
    let png = dir.path().join("photo.png");
    let pixels: Vec<u8> = bgr_image(3 * W as usize).chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect();
    image::RgbImage::from_raw(W, H, pixels).unwrap().save(&png).unwrap();
    let c = CString::new(png.to_str().unwrap()).unwrap();
    let from_file = || {
        let photos = new_photos();
        assert_eq!(
            unsafe { pf_photo_set_add_file(photos.0, cams.0, 0, c.as_ptr()) },
            pf_status::Ok,
            "{}",
            last_message()
        );
        photos
    };
    let viewed = project(&view(&xyz), &faces, &photos_from_bgr_view(dir.path(), 3 * W as usize));
    let decoded = project(&view(&xyz), &faces, &from_file());
    assert_eq!(decoded.rgb, viewed.rgb);
    assert_eq!(decoded.n_photos, viewed.n_photos);

    // Masks on the file's photo, from a file and from bytes: the right half loses its colour.
    let mask_png = dir.path().join("mask.png");
    image::GrayImage::from_fn(W, H, |x, _| image::Luma([if x < W / 2 { 255 } else { 0 }])).save(&mask_png).unwrap();
    let m = CString::new(mask_png.to_str().unwrap()).unwrap();
    let by_file = from_file();
    assert_eq!(unsafe { pf_photo_set_set_mask_file(by_file.0, 0, m.as_ptr()) }, pf_status::Ok, "{}", last_message());
    let bytes: Vec<u8> = (0..W * H).map(|i| if i % W < W / 2 { 255 } else { 0 }).collect();
    let by_bytes = from_file();
    let status = unsafe { pf_photo_set_set_mask(by_bytes.0, 0, bytes.as_ptr(), W, H, W as usize) };
    assert_eq!(status, pf_status::Ok, "{}", last_message());
    let (a, b) = (project(&view(&xyz), &faces, &by_file), project(&view(&xyz), &faces, &by_bytes));
    assert_eq!(a.n_photos, b.n_photos);
    assert_eq!(a.rgb, b.rgb);
    let masked = a.n_photos.iter().zip(&viewed.n_photos).filter(|(m, v)| **m == 0 && **v > 0).count();
    assert!(masked > xyz.len() / 3 / 4, "{masked} points masked out");
    // A mask of another size is refused when set, naming both sizes.
    let small = dir.path().join("small.png");
    image::GrayImage::new(5, 4).save(&small).unwrap();
    let s = CString::new(small.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { pf_photo_set_set_mask_file(by_file.0, 0, s.as_ptr()) }, pf_status::Parse);
    assert!(last_message().contains("5x4"), "{}", last_message());

    // The file gone before the projection: its error names the file.
    let photos = from_file();
    std::fs::remove_file(&png).unwrap();
    let (status, _) = project_status(&xyz, &faces, &photos, None, null_mut());
    assert_eq!(status, pf_status::Io, "{}", last_message());
    assert!(last_message().contains("photo.png"), "{}", last_message());
}

/// `pf_project_colors_with_progress` on a mesh into colours pre-filled with -1: (status, colours).
fn project_status(
    xyz: &[f32],
    faces: &[u32],
    photos: &Photos,
    progress: pf_progress_fn,
    user: *mut std::ffi::c_void,
) -> (pf_status, Vec<f32>) {
    let (mut rgb, mut written) = (vec![-1.0f32; xyz.len()], 0usize);
    let status = unsafe {
        pf_project_colors_with_progress(
            &view(xyz),
            null(),
            faces.as_ptr(),
            faces.len() / 3,
            photos.0,
            null(),
            rgb.as_mut_ptr(),
            rgb.len(),
            null_mut(),
            null_mut(),
            null_mut(),
            &mut written,
            progress,
            user,
        )
    };
    (status, rgb)
}

/// What the progress callback of `pf_project_colors_with_progress` records (user data).
#[derive(Default)]
struct Recorded {
    calls: std::sync::Mutex<Vec<(String, usize, usize)>>,
    cancel_at: usize,
}

unsafe extern "C" fn record_progress(
    user: *mut std::ffi::c_void,
    stage: *const std::ffi::c_char,
    done: usize,
    total: usize,
) -> i32 {
    let r = unsafe { &*(user as *const Recorded) };
    let stage = unsafe { std::ffi::CStr::from_ptr(stage) }.to_string_lossy().into_owned();
    let mut calls = r.calls.lock().unwrap();
    calls.push((stage, done, total));
    i32::from(done == r.cancel_at)
}

/// Progress: each photo reached once, in order, from any thread; the same colours as without
/// progress; a non-zero answer cancels with PF_STATUS_CANCELLED and leaves the outputs as they were.
#[test]
fn progress_reports_each_photo_and_can_cancel() {
    let dir = tempfile::tempdir().unwrap();
    let cams = load_cameras(dir.path());
    let png = dir.path().join("photo.png");
    let pixels: Vec<u8> = bgr_image(3 * W as usize).chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect();
    image::RgbImage::from_raw(W, H, pixels).unwrap().save(&png).unwrap();
    let c = CString::new(png.to_str().unwrap()).unwrap();
    let photos = new_photos();
    for _ in 0..4 {
        assert_eq!(
            unsafe { pf_photo_set_add_file(photos.0, cams.0, 0, c.as_ptr()) },
            pf_status::Ok,
            "{}",
            last_message()
        );
    }
    let (xyz, faces) = plane(41);
    let plain = project(&view(&xyz), &faces, &photos);
    let run = |cancel_at: usize| {
        let rec = Recorded { cancel_at, ..Default::default() };
        let user = &rec as *const Recorded as *mut std::ffi::c_void;
        let (status, rgb) = project_status(&xyz, &faces, &photos, Some(record_progress), user);
        (status, rgb, rec.calls.into_inner().unwrap())
    };
    let (status, rgb, calls) = run(0);
    assert_eq!(status, pf_status::Ok, "{}", last_message());
    assert_eq!(rgb, plain.rgb);
    let want: Vec<_> = (1..=4).map(|k| ("photos".to_string(), k, 4)).collect();
    assert_eq!(calls, want);
    let (status, rgb, calls) = run(2);
    assert_eq!(status, pf_status::Cancelled, "{}", last_message());
    assert!(rgb.iter().all(|&v| v == -1.0), "a cancelled call wrote colours");
    assert_eq!(calls.len(), 2, "{calls:?}");
}

/// `pf_project_colors` with NULL normals on a cloud takes the library's normals
/// (`colorize::normals_of_geometry`, as `colorize` chooses them): a cloud whose points have no
/// usable neighbourhood (three points, each repeated 20 times: every point's 16 neighbours are
/// copies of it) is refused as `colorize` refuses such a scan, where the C ABI used to colour it
/// with zero normals; a cloud too small to estimate normals is PF_STATUS_TOO_FEW_POINTS with
/// the angle factor on and is coloured without normals with it off; a healthy cloud still is.
#[test]
fn null_normals_get_the_library_checks() {
    let dir = tempfile::tempdir().unwrap();
    let photos = photos_from_bgr_view(dir.path(), 3 * W as usize);
    let call = |xyz: &[f32], params: &pf_projection_params| {
        let n = xyz.len() / 3;
        let (mut rgb, mut written) = (vec![-1.0f32; 3 * n], 0usize);
        let status = unsafe {
            pf_project_colors(
                &view(xyz),
                null(),
                null(),
                0,
                photos.0,
                params,
                rgb.as_mut_ptr(),
                rgb.len(),
                null_mut(),
                null_mut(),
                null_mut(),
                &mut written,
            )
        };
        (status, last_message(), rgb)
    };
    let defaults = pf_projection_params_default();
    let mut stacked = Vec::new();
    for p in [[-0.5f32, 0.2, 0.0], [0.5, -0.2, 0.0], [0.1, 0.4, 0.0]] {
        for _ in 0..20 {
            stacked.extend_from_slice(&p);
        }
    }
    let (status, message, rgb) = call(&stacked, &defaults);
    assert_eq!(status, pf_status::InvalidArgument, "{message}");
    assert!(
        message.contains("points") && message.contains("60 of 60 points have no usable neighbourhood"),
        "{message}"
    );
    assert!(rgb.iter().all(|&v| v == -1.0), "nothing is written on failure");
    // The library's own check, word for word, on the same points as a scan.
    let scan = photofuse::io::ply::PlyData {
        cloud: photofuse::PointCloud::from_points(
            stacked.chunks_exact(3).map(|p| [p[0] as f64, p[1] as f64, p[2] as f64]).collect(),
        ),
        ..Default::default()
    };
    let library = photofuse::colorize::scan_normals(&scan).unwrap_err().to_string();
    assert_eq!(library.replace("scan", "points"), message);

    let few: Vec<f32> = (0..5).flat_map(|k| [-0.5 + 0.05 * k as f32, 0.1, 0.0]).collect();
    let few = &few[..];
    let (status, message, _) = call(few, &defaults);
    assert_eq!(status, pf_status::TooFewPoints, "{message}");
    assert!(message.contains("5 points, at least 16 required"), "{message}");
    let (status, message, rgb) = call(few, &pf_projection_params { use_angle: false, ..defaults });
    assert_eq!(status, pf_status::Ok, "{message}");
    for c in rgb.chunks_exact(3) {
        assert!((c[0] - 1.0).abs() < 1e-5 && c[1].abs() < 1e-5 && c[2].abs() < 1e-5, "x < 0 is red: {c:?}");
    }

    let (xyz, _) = plane(20);
    let (status, message, rgb) = call(&xyz, &defaults);
    assert_eq!(status, pf_status::Ok, "{message}");
    let near = |c: &[f32], want: [f32; 3]| (0..3).all(|k| (c[k] - want[k]).abs() < 1e-5);
    let red = rgb.chunks_exact(3).filter(|c| near(c, [1.0, 0.0, 0.0])).count();
    let blue = rgb.chunks_exact(3).filter(|c| near(c, [0.0, 0.0, 1.0])).count();
    assert!(red > 100 && blue > 100, "{red} red and {blue} blue of 400 points");
}

/// The scene of `correction_scenes::a_photo_sfm_supports_weakly_is_left_out_at_a_lower_disagreement`
/// through the C ABI: photo 5 placed 6° round the vase from where it was taken, and SfM
/// tracks that give it 117 observations against about 1,000 for every other. The consensus
/// correction leaves it out only when it hears that support; a photo set built from a camera
/// set with those tracks now passes it on, so `pf_project_colors` gives the colours
/// `colorize` (the CLI's path) gives, bit for bit, and not the ones without the support.
#[test]
fn each_photo_s_sfm_support_reaches_the_wrong_pose_check() {
    use photofuse::camera::SfmPoints;
    use photofuse::cloud::PointCloud;
    use photofuse::colorize::{ColorizeInputs, ImageSource, colorize};
    use photofuse::correction::{CorrectionMode, CorrectionParams};
    use photofuse::io::cameras::read_camera_set;
    use photofuse::io::ply::PlyData;
    use photofuse::projection::{Photo, PhotoImage, ProjectionParams};
    use photofuse::synthetic::textured::{TexturedSceneSpec, textured_scene};

    let scene = textured_scene(&TexturedSceneSpec {
        seed: 8,
        n_theta: 384,
        n_z: 288,
        photos: 16,
        width: 640,
        height: 480,
        relief: (6, 0.12),
        ..Default::default()
    });
    let mut cameras: Vec<Camera> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let c = cameras[5].centre();
    // 6.25° (6° until the disc outline normal, fc5cbd9, mended it below the colour ramp), as in
    // tests/correction_scenes.rs.
    let t = 6.25f64.to_radians();
    let moved = [c[0] * t.cos() - c[1] * t.sin(), c[0] * t.sin() + c[1] * t.cos(), c[2]];
    cameras[5].camera_from_world = Pose::look_at(moved, [0.0, 0.0, 0.95], [0.0, 0.0, 1.0]);
    let tracks: Vec<Vec<(u32, [f64; 2])>> = (0..cameras.len() as u32)
        .flat_map(|k| {
            let n = if k == 5 { 117 } else { 1000 + 7 * k as usize };
            (0..n).map(move |j| vec![(k, [(j % 600) as f64 + 10.0, 10.0])])
        })
        .collect();
    let points = SfmPoints { cloud: PointCloud::from_points(vec![[0.0, 0.0, 1.0]; tracks.len()]), tracks };
    // Both paths use the cameras as the file holds them (COLMAP stores quaternions).
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("model");
    write_colmap(&model, &CameraSet { cameras, points: Some(points) }, ColmapFormat::Text).unwrap();
    let (read, _) = read_camera_set(&model).unwrap();
    assert_eq!(photofuse::sfm_support::observations_per_camera(&read).unwrap()[5], 117);
    let c = CString::new(model.to_str().unwrap()).unwrap();
    let mut handle = null_mut();
    assert_eq!(unsafe { pf_camera_set_new_from_file(c.as_ptr(), &mut handle) }, pf_status::Ok, "{}", last_message());
    let cams = Cameras(handle);

    // The photos as 8-bit RGB with their masks, the same bytes in memory and through the ABI.
    let set = new_photos();
    let mut photos = Vec::new();
    for (k, (p, camera)) in scene.photos.iter().zip(&read.cameras).enumerate() {
        let rgb = p.image.to_rgb8().into_raw();
        let view = pf_image_view {
            data: rgb.as_ptr(),
            width: p.image.width,
            height: p.image.height,
            row_stride_bytes: 3 * p.image.width as usize,
            pixel_format: pf_pixel_format::Rgb8 as u32,
        };
        assert_eq!(unsafe { pf_photo_set_add_image(set.0, cams.0, k, &view) }, pf_status::Ok, "{}", last_message());
        let mut image = PhotoImage::from_rgb8(p.image.width, p.image.height, rgb).unwrap();
        if let Some(mask) = &p.image.mask {
            let (w, h) = (p.image.width, p.image.height);
            let status = unsafe { pf_photo_set_set_mask(set.0, k, mask.as_ptr(), w, h, w as usize) };
            assert_eq!(status, pf_status::Ok, "{}", last_message());
            image.mask = Some(mask.clone());
        }
        photos.push(Photo::new(camera.clone(), image).unwrap());
    }

    let params = ProjectionParams {
        correction: CorrectionParams { mode: CorrectionMode::Consensus, ..Default::default() },
        ..Default::default()
    };
    let inputs = |cameras: CameraSet| ColorizeInputs {
        scan: PlyData {
            cloud: PointCloud::from_points(scene.points.clone()),
            faces: scene.faces.clone(),
            ..Default::default()
        },
        cameras,
        cameras_path: model.clone(),
        images: ImageSource::FromCameras,
        masks: None,
        scan_from_cameras: None,
    };
    let (_, with) = colorize(&inputs(read.clone()), &photos, &params, false).unwrap();
    let (_, without) = colorize(&inputs(CameraSet { points: None, ..read.clone() }), &photos, &params, false).unwrap();
    let left_out = |f: &photofuse::fusion::ColorField| -> Vec<usize> {
        let s = f.correction.as_ref().unwrap();
        s.photos.iter().enumerate().filter(|(_, p)| p.wrong_pose).map(|(k, _)| k).collect()
    };
    assert_eq!(left_out(&with), vec![5], "with the support photo 5 is left out");
    assert!(left_out(&without).is_empty(), "without it the photo stays");

    let n = scene.points.len();
    let mut pf = pf_projection_params_default();
    pf.correction_mode = pf_correction_mode::Consensus as u32;
    let faces: Vec<u32> = scene.faces.iter().flatten().copied().collect();
    let points = pf_points {
        data: scene.points.as_ptr().cast(),
        count: n,
        stride_bytes: 24,
        scalar_type: pf_scalar_type::F64 as u32,
    };
    let (mut rgb, mut n_photos, mut written) = (vec![-1.0f32; 3 * n], vec![0u16; n], 0usize);
    let status = unsafe {
        pf_project_colors(
            &points,
            null(),
            faces.as_ptr(),
            scene.faces.len(),
            set.0,
            &pf,
            rgb.as_mut_ptr(),
            rgb.len(),
            null_mut(),
            n_photos.as_mut_ptr(),
            null_mut(),
            &mut written,
        )
    };
    assert_eq!(status, pf_status::Ok, "{}", last_message());
    let differ = with.colors.iter().zip(&without.colors).filter(|(a, b)| a != b).count();
    println!("the SfM support changes {differ} of {n} colours");
    assert!(differ > n / 100, "the support changes {differ} of {n} colours");
    let bits = |colors: &[[f32; 3]]| -> Vec<u32> { colors.iter().flatten().map(|v| v.to_bits()).collect() };
    let abi: Vec<u32> = rgb.iter().map(|v| v.to_bits()).collect();
    assert_eq!(abi, bits(&with.colors), "the ABI's colours are colorize's with the SfM support");
    assert_eq!(n_photos, with.n_photos);
    assert_ne!(abi, bits(&without.colors), "and not the colours without it");
}
