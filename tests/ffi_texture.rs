//! The textured colouring C ABI (`pf_colorize_texture_write`), exercised from Rust through the
//! exported functions on the seeded vase of `synthetic::textured` (photos rendered from the
//! textured geometry, written as PNG with alpha masks, cameras as a COLMAP model): the folder
//! it writes is byte for byte the one `photofuse colorize --texture` writes for the same inputs,
//! its figures are those of texture.json, and the contract: NULL arguments, bad values, a cloud.

use std::ffi::{CStr, CString};
use std::path::Path;
use std::ptr::{null, null_mut};

use photofuse::PointCloud;
use photofuse::camera::CameraSet;
use photofuse::ffi::cameras::{pf_camera_set, pf_camera_set_free, pf_camera_set_new_from_file};
use photofuse::ffi::last_error::pf_last_error_message;
use photofuse::ffi::mesh::{pf_mesh, pf_mesh_free, pf_mesh_new_from_ply};
use photofuse::ffi::projection::{pf_correction_mode, pf_projection_params_default};
use photofuse::ffi::status::pf_status;
use photofuse::ffi::texture::*;
use photofuse::io::cameras::write_camera_set;
use photofuse::io::ply::{PlyData, write_ply};
use photofuse::synthetic::textured::{TexturedSceneSpec, textured_scene};

mod common;
use common::{photofuse, s, write_masked_photos};

fn c(p: &Path) -> CString {
    CString::new(s(p)).unwrap()
}

fn last_message() -> String {
    unsafe { CStr::from_ptr(pf_last_error_message()) }.to_string_lossy().into_owned()
}

struct Handles(*mut pf_mesh, *mut pf_camera_set);
impl Drop for Handles {
    fn drop(&mut self) {
        unsafe {
            pf_mesh_free(self.0);
            pf_camera_set_free(self.1);
        }
    }
}

/// The scene's scan, photos and cameras in `dir`, loaded through the ABI.
fn scene(dir: &Path) -> Handles {
    let scene = textured_scene(&TexturedSceneSpec { n_theta: 96, n_z: 72, photos: 6, ..Default::default() });
    std::fs::create_dir_all(dir.join("model")).unwrap();
    let cameras: Vec<_> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    write_camera_set(&dir.join("model"), &CameraSet { cameras, points: None }).unwrap();
    write_masked_photos(&dir.join("photos"), &scene.photos);
    let mut cloud = PointCloud::from_points(scene.points.clone());
    cloud.normals = Some(scene.normals.clone());
    write_ply(&dir.join("scan.ply"), &PlyData { cloud, faces: scene.faces.clone(), ..Default::default() }).unwrap();
    let (mut mesh, mut cams) = (null_mut(), null_mut());
    assert_eq!(unsafe { pf_mesh_new_from_ply(c(&dir.join("scan.ply")).as_ptr(), &mut mesh) }, pf_status::Ok);
    assert_eq!(unsafe { pf_camera_set_new_from_file(c(&dir.join("model")).as_ptr(), &mut cams) }, pf_status::Ok);
    Handles(mesh, cams)
}

#[test]
fn the_folder_written_through_the_abi_is_the_clis_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let h = scene(d);
    let cli_tex = d.join("cli_tex");
    let p = |name: &str| d.join(name).to_string_lossy().into_owned();
    let (scan, model, photos, cli_ply, tex) = (p("scan.ply"), p("model"), p("photos"), p("cli.ply"), p("cli_tex"));
    let args = [
        "colorize",
        "--quiet",
        "--scan",
        &scan,
        "--cameras",
        &model,
        "--images",
        &photos,
        "--no-correction",
        "--out",
        &cli_ply,
        "--texture",
        &tex,
        "--simplify",
        "2000",
        "--scan-units",
        "mm",
    ];
    let (ok, _, stderr) = photofuse(&args);
    assert!(ok, "{stderr}");

    let mut params = pf_projection_params_default();
    params.correction_mode = pf_correction_mode::Off as u32;
    let texture = pf_texture_params { simplify_faces: 2000, metres_per_unit: 1e-3, ..pf_texture_params_default() };
    let abi_tex = d.join("abi_tex");
    let mut result = pf_texture_result::default();
    let status = unsafe {
        pf_colorize_texture_write(
            h.0,
            h.1,
            c(&d.join("photos")).as_ptr(),
            null(),
            &params,
            &texture,
            c(&abi_tex).as_ptr(),
            c(&d.join("abi.ply")).as_ptr(),
            &mut result,
        )
    };
    assert_eq!(status, pf_status::Ok, "{}", last_message());
    let figures: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cli_tex.join("texture.json")).unwrap()).unwrap();
    let n_atlases = figures["atlas_count"].as_u64().unwrap() as usize;
    assert!(n_atlases >= 1);
    let mut files = vec!["model.obj".to_string(), "model.mtl".into(), "model.glb".into()];
    files.extend((0..n_atlases).map(|k| format!("model_{k}.png")));
    for f in &files {
        let (a, b) = (std::fs::read(cli_tex.join(f)).unwrap(), std::fs::read(abi_tex.join(f)).unwrap());
        assert!(a == b, "{f} differs: {} bytes from the CLI, {} through the ABI", a.len(), b.len());
    }
    assert_eq!(std::fs::read(d.join("cli.ply")).unwrap(), std::fs::read(d.join("abi.ply")).unwrap());
    // The figures are texture.json's (timings aside).
    assert_eq!(result.atlas_count, n_atlases);
    assert_eq!(result.texel_size, figures["texel_size"].as_f64().unwrap());
    assert_eq!(result.fill_ratio, figures["fill_ratio"].as_f64().unwrap());
    assert_eq!(result.chart_count as u64, figures["chart_count"].as_u64().unwrap());
    assert_eq!(result.worst_stretch, figures["worst_stretch"].as_f64().unwrap());
    assert_eq!(result.unseen_texels, figures["unseen_texels"].as_u64().unwrap());
    assert_eq!(result.faces as u64, figures["faces"].as_u64().unwrap());
    assert!(result.faces <= 2100 && result.coloured_points > 0 && result.vertex_count >= result.coloured_points);
    // Atlas sizes: too small a buffer says how many, then the sizes of texture.json.
    let mut written = 0usize;
    let dir_c = c(&abi_tex);
    assert_eq!(
        unsafe { pf_texture_dir_atlas_sizes(dir_c.as_ptr(), null_mut(), 0, &mut written) },
        pf_status::BufferTooSmall
    );
    assert_eq!(written, n_atlases);
    let mut sizes = vec![0u32; 2 * n_atlases];
    assert_eq!(
        unsafe { pf_texture_dir_atlas_sizes(dir_c.as_ptr(), sizes.as_mut_ptr(), n_atlases, &mut written) },
        pf_status::Ok
    );
    for k in 0..n_atlases {
        let want = &figures["atlas_sizes"][k];
        assert_eq!(
            [sizes[2 * k] as u64, sizes[2 * k + 1] as u64],
            [want[0].as_u64().unwrap(), want[1].as_u64().unwrap()]
        );
    }
}

#[test]
fn bad_arguments_are_refused_naming_them_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let h = scene(d);
    let out = c(&d.join("tex"));
    let images = c(&d.join("photos"));
    let mut result = pf_texture_result { atlas_count: 77, ..Default::default() };
    let call = |mesh,
                cams,
                out: *const std::ffi::c_char,
                tex: *const pf_texture_params,
                result: *mut pf_texture_result| unsafe {
        pf_colorize_texture_write(mesh, cams, images.as_ptr(), null(), null(), tex, out, null(), result)
    };
    assert_eq!(call(null(), h.1, out.as_ptr(), null(), &mut result), pf_status::NullArgument);
    assert!(last_message().contains("scan"), "{}", last_message());
    assert_eq!(call(h.0, null(), out.as_ptr(), null(), &mut result), pf_status::NullArgument);
    assert!(last_message().contains("cameras"), "{}", last_message());
    assert_eq!(call(h.0, h.1, null(), null(), &mut result), pf_status::NullArgument);
    assert!(last_message().contains("out_dir"), "{}", last_message());
    let bad = [
        (pf_texture_params { max_texture_size: 1000, ..pf_texture_params_default() }, "max_texture_size"),
        (pf_texture_params { texel_size: f64::NAN, ..pf_texture_params_default() }, "texel_size"),
        (pf_texture_params { texel_size: -1.0, ..pf_texture_params_default() }, "texel_size"),
        (pf_texture_params { metres_per_unit: 0.0, ..pf_texture_params_default() }, "metres_per_unit"),
        (pf_texture_params { max_cone_deg: 90.0, ..pf_texture_params_default() }, "max_cone_deg"),
    ];
    for (t, name) in bad {
        assert_eq!(call(h.0, h.1, out.as_ptr(), &t, &mut result), pf_status::InvalidArgument, "{name}");
        assert!(last_message().contains(name), "{name}: {}", last_message());
    }
    let mut params = pf_projection_params_default();
    params.correction_mode = 9;
    let status = unsafe {
        pf_colorize_texture_write(h.0, h.1, images.as_ptr(), null(), &params, null(), out.as_ptr(), null(), &mut result)
    };
    assert_eq!(status, pf_status::InvalidEnum);
    // A cloud (no faces) cannot carry a texture.
    let cloud_path = d.join("cloud.ply");
    write_ply(&cloud_path, &PlyData { cloud: PointCloud::from_points(vec![[0.0, 0.0, 0.0]; 4]), ..Default::default() })
        .unwrap();
    let mut cloud = null_mut();
    assert_eq!(unsafe { pf_mesh_new_from_ply(c(&cloud_path).as_ptr(), &mut cloud) }, pf_status::Ok);
    assert_eq!(call(cloud, h.1, out.as_ptr(), null(), &mut result), pf_status::InvalidArgument);
    assert!(last_message().contains("no faces"), "{}", last_message());
    unsafe { pf_mesh_free(cloud) };
    // A missing photo folder names the photo.
    let missing = c(&d.join("nowhere"));
    let status = unsafe {
        pf_colorize_texture_write(h.0, h.1, missing.as_ptr(), null(), null(), null(), out.as_ptr(), null(), &mut result)
    };
    assert_eq!(status, pf_status::Io, "{}", last_message());
    assert!(last_message().contains("nowhere"), "{}", last_message());
    assert_eq!(result.atlas_count, 77, "the result is written on success only");
    assert!(!d.join("tex").exists(), "nothing written on failure");
    // The atlas-size reader: NULLs and a folder without atlases.
    let mut written = 0usize;
    assert_eq!(unsafe { pf_texture_dir_atlas_sizes(null(), null_mut(), 0, &mut written) }, pf_status::NullArgument);
    assert_eq!(
        unsafe { pf_texture_dir_atlas_sizes(images.as_ptr(), null_mut(), 0, null_mut()) },
        pf_status::NullArgument
    );
    assert_eq!(unsafe { pf_texture_dir_atlas_sizes(images.as_ptr(), null_mut(), 0, &mut written) }, pf_status::Io);
}

/// `pf_colorize_texture_write_colors` writes the folder `pf_colorize_texture_write` writes, byte
/// for byte, and hands back the vertex colours of that same colouring: rounded to 8 bits they
/// are the coloured PLY's, and the photo counts say which vertices were seen.
#[test]
fn the_colours_variant_writes_the_same_folder_and_the_plys_colours() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let h = scene(d);
    let images = c(&d.join("photos"));
    let texture = pf_texture_params { simplify_faces: 2000, ..pf_texture_params_default() };
    let (tex_a, tex_b, ply) = (d.join("a"), d.join("b"), d.join("a.ply"));
    let status = unsafe {
        pf_colorize_texture_write(
            h.0,
            h.1,
            images.as_ptr(),
            null(),
            null(),
            &texture,
            c(&tex_a).as_ptr(),
            c(&ply).as_ptr(),
            null_mut(),
        )
    };
    assert_eq!(status, pf_status::Ok, "{}", last_message());
    let PlyData { cloud, .. } = photofuse::io::ply::read_ply(&ply).unwrap();
    let n = cloud.points.len();
    let Some(photofuse::Colors::Rgb8(want)) = cloud.colors else { panic!("no 8-bit colours") };
    let (mut rgb, mut weight, mut count, mut disp) =
        (vec![-1.0f32; 3 * n], vec![-1.0f32; n], vec![0u16; n], vec![-1.0f32; n]);
    let mut written = 0usize;
    let mut result = pf_texture_result::default();
    let status = unsafe {
        pf_colorize_texture_write_colors(
            h.0,
            h.1,
            images.as_ptr(),
            null(),
            null(),
            &texture,
            c(&tex_b).as_ptr(),
            &mut result,
            rgb.as_mut_ptr(),
            rgb.len(),
            weight.as_mut_ptr(),
            count.as_mut_ptr(),
            disp.as_mut_ptr(),
            &mut written,
        )
    };
    assert_eq!(status, pf_status::Ok, "{}", last_message());
    assert_eq!(written, 3 * n);
    assert_eq!(result.vertex_count, n);
    let names = std::fs::read_dir(&tex_a).unwrap().map(|e| e.unwrap().file_name()).collect::<Vec<_>>();
    assert!(names.len() >= 5, "{names:?}");
    for f in names {
        let f = Path::new(&f);
        if f == Path::new("texture.json") {
            continue; // timings
        }
        assert!(std::fs::read(tex_a.join(f)).unwrap() == std::fs::read(tex_b.join(f)).unwrap(), "{f:?} differs");
    }
    let seen = count.iter().filter(|&&k| k > 0).count();
    assert_eq!(seen, result.coloured_points);
    assert!(seen > n / 2, "{seen} of {n} seen");
    for i in 0..n {
        assert!(weight[i] >= 0.0 && disp[i] == 0.0, "vertex {i}: weight {} displacement {}", weight[i], disp[i]);
        if count[i] > 0 {
            let got = [0, 1, 2].map(|k| (rgb[3 * i + k].clamp(0.0, 1.0) * 255.0).round() as u8);
            assert_eq!(got, want[i], "vertex {i}");
        }
    }
}
