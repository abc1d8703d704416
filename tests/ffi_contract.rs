//! The C ABI contract, exercised from Rust through the exported functions: NULL pointers,
//! bad enum values, short strides, bad parameters, out-params written only on success, the
//! thread-local message, and (with the `test-hooks` feature) the panic boundary.

use std::ffi::CStr;

use photofuse::ffi::last_error::pf_last_error_message;
use photofuse::ffi::points::pf_points;
use photofuse::ffi::registration::{pf_icp_params_default, pf_icp_result, pf_register, pf_similarity};
use photofuse::ffi::status::{pf_status, pf_status_str};
use photofuse::ffi::version::{pf_abi_version, pf_version_string};
use photofuse::synthetic::{RegistrationSceneSpec, registration_scene};

fn last_message() -> String {
    unsafe { CStr::from_ptr(pf_last_error_message()) }.to_string_lossy().into_owned()
}

fn view(points: &[[f64; 3]]) -> pf_points {
    pf_points { data: points.as_ptr().cast(), count: points.len(), stride_bytes: 24, scalar_type: 2 }
}

/// A sentinel result, to prove failures leave the out-param untouched.
fn sentinel() -> pf_icp_result {
    pf_icp_result {
        target_from_source: pf_similarity { scale: -7.0, rotation: [0.0; 9], translation: [0.0; 3] },
        matrix: [0.0; 16],
        rmse: -1.0,
        fitness: -1.0,
        n_correspondences: 0,
        iterations: 0,
        stop_reason: 0,
        inlier_distance: 0.0,
        scale_at_bound: false,
    }
}

fn scene() -> photofuse::synthetic::RegistrationScene {
    registration_scene(&RegistrationSceneSpec {
        seed: 7,
        target_points: 30_000,
        source_points: 3_000,
        ..Default::default()
    })
}

#[test]
fn register_through_the_abi_with_f32_strided_points() {
    let scene = scene();
    // PCL's PointXYZ layout: x, y, z, padding (16 bytes).
    let padded: Vec<[f32; 4]> = scene.source.iter().map(|p| [p[0] as f32, p[1] as f32, p[2] as f32, 0.0]).collect();
    let source = pf_points { data: padded.as_ptr().cast(), count: padded.len(), stride_bytes: 16, scalar_type: 1 };
    let target = view(&scene.target);
    let params = pf_icp_params_default();
    let mut out = sentinel();
    let status = unsafe { pf_register(&source, &target, &params, std::ptr::null(), &mut out) };
    assert_eq!(status, pf_status::Ok, "{}", last_message());
    assert_eq!(last_message(), "");
    let truth = scene.target_from_source;
    assert!((out.target_from_source.scale / truth.scale - 1.0).abs() < 0.005);
    // Row-major: rotation[1] is row 0, column 1; the 4x4 holds scale * R and t in column 3.
    assert!((out.target_from_source.rotation[1] - truth.rotation[(0, 1)]).abs() < 0.01);
    assert!((out.matrix[1] - truth.scale * truth.rotation[(0, 1)]).abs() < 0.01 * truth.scale);
    assert_eq!(out.matrix[3], out.target_from_source.translation[0]);
    assert_eq!(out.matrix[15], 1.0);
    assert!(out.fitness > 0.8 && out.iterations > 0 && (1..=3).contains(&out.stop_reason));

    // NULL params means the defaults; an initial transform skips the coarse search.
    let mut again = sentinel();
    let initial = out.target_from_source;
    let status = unsafe { pf_register(&source, &target, std::ptr::null(), &initial, &mut again) };
    assert_eq!(status, pf_status::Ok, "{}", last_message());
    assert!((again.target_from_source.scale / truth.scale - 1.0).abs() < 0.005);
}

#[test]
fn null_pointers_and_bad_enums_are_named() {
    let scene = scene();
    let (s, t) = (view(&scene.source), view(&scene.target));
    let mut out = sentinel();
    let call = |source: *const pf_points, target: *const pf_points, out: *mut pf_icp_result| {
        let status = unsafe { pf_register(source, target, std::ptr::null(), std::ptr::null(), out) };
        (status, last_message())
    };
    for (status_and_message, name) in [
        (call(std::ptr::null(), &t, &mut out), "source"),
        (call(&s, std::ptr::null(), &mut out), "target"),
        (call(&s, &t, std::ptr::null_mut()), "out_result"),
    ] {
        assert_eq!(status_and_message.0, pf_status::NullArgument);
        assert!(status_and_message.1.contains(name), "{name}: {}", status_and_message.1);
    }

    let bad_enum = pf_points { scalar_type: 7, ..s };
    assert_eq!(
        unsafe { pf_register(&bad_enum, &t, std::ptr::null(), std::ptr::null(), &mut out) },
        pf_status::InvalidEnum
    );
    assert!(last_message().contains("scalar_type") && last_message().contains('7'), "{}", last_message());

    let short_stride = pf_points { stride_bytes: 16, ..s };
    assert_eq!(
        unsafe { pf_register(&short_stride, &t, std::ptr::null(), std::ptr::null(), &mut out) },
        pf_status::InvalidArgument
    );
    assert!(last_message().contains("stride"), "{}", last_message());

    let null_data = pf_points { data: std::ptr::null(), ..s };
    assert_eq!(
        unsafe { pf_register(&null_data, &t, std::ptr::null(), std::ptr::null(), &mut out) },
        pf_status::NullArgument
    );

    let empty = pf_points { data: std::ptr::null(), count: 0, ..s };
    assert_eq!(
        unsafe { pf_register(&empty, &t, std::ptr::null(), std::ptr::null(), &mut out) },
        pf_status::TooFewPoints
    );
    assert!(last_message().contains("source"), "{}", last_message());

    // Out-param untouched by every failure.
    assert_eq!(out, sentinel());
}

#[test]
fn bad_data_and_parameters_give_data_statuses() {
    let scene = scene();
    let t = view(&scene.target);
    let mut out = sentinel();
    let mut nan = scene.source.clone();
    nan[42][2] = f64::NAN;
    let s = view(&nan);
    assert_eq!(unsafe { pf_register(&s, &t, std::ptr::null(), std::ptr::null(), &mut out) }, pf_status::NonFiniteInput);
    assert!(last_message().contains("42") && last_message().contains("source"), "{}", last_message());

    let s = view(&scene.source);
    let mut params = pf_icp_params_default();
    params.scale_min = 2.0;
    params.scale_max = 1.0;
    assert_eq!(unsafe { pf_register(&s, &t, &params, std::ptr::null(), &mut out) }, pf_status::InvalidArgument);
    assert!(last_message().contains("scale_bounds"), "{}", last_message());

    let not_a_rotation =
        pf_similarity { scale: 1.0, rotation: [1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 1.0], translation: [0.0; 3] };
    assert_eq!(unsafe { pf_register(&s, &t, std::ptr::null(), &not_a_rotation, &mut out) }, pf_status::InvalidArgument);
    assert!(last_message().contains("initial"), "{}", last_message());
    assert_eq!(out, sentinel());

    // A success clears the message.
    let small: Vec<[f64; 3]> = scene.source[..500].to_vec();
    let s = view(&small);
    assert_eq!(unsafe { pf_register(&s, &t, std::ptr::null(), std::ptr::null(), &mut out) }, pf_status::Ok);
    assert_eq!(last_message(), "");
}

#[test]
fn versions_and_status_strings() {
    let v = unsafe { CStr::from_ptr(pf_version_string()) }.to_str().unwrap();
    assert_eq!(v, env!("CARGO_PKG_VERSION"));
    assert_eq!(pf_abi_version(), photofuse::ffi::version::ABI_VERSION);
    for (code, text) in [(0, "ok"), (1, "null argument"), (901, "panic"), (12345, "unknown status")] {
        assert_eq!(unsafe { CStr::from_ptr(pf_status_str(code)) }.to_str().unwrap(), text);
    }
}

#[cfg(feature = "test-hooks")]
#[test]
fn panics_become_a_status_not_an_abort() {
    use photofuse::ffi::test_hooks::pf_test_trigger_panic;
    assert_eq!(pf_test_trigger_panic(false), pf_status::Panic);
    assert!(last_message().contains("test panic on the calling thread"), "{}", last_message());
    assert_eq!(pf_test_trigger_panic(true), pf_status::Panic);
    assert!(last_message().contains("test panic on a worker"), "{}", last_message());
    // The library still works afterwards.
    assert_eq!(pf_abi_version(), photofuse::ffi::version::ABI_VERSION);
}
