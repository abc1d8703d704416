//! The textured-mesh writers on synthetic meshes whose every face has its own colour, painted into
//! its own cell of an atlas (seeded): the GLB and the OBJ are parsed here (GLB chunks, JSON,
//! accessors; OBJ, MTL and PNGs) and give back the positions (the GLB's after its node transform,
//! in metres with +Y up), the texture coordinates (v flipped in the OBJ) and, sampled at each
//! face's UV centroid, the face's colour. The GLBs pass the Khronos glTF-Validator with no error
//! and no warning, and PyMeshLab opens the OBJ with its textures and wedge coordinates.
//!
//! The validator is the npm package `gltf-validator`, installed by `.ci/run` with
//! `npm install --prefix target/gltf-validator gltf-validator` (`PF_GLTF_VALIDATOR` names another
//! folder); without it the test fails saying so, unless `PF_SKIP_GLTF_VALIDATOR=1` outside CI.
//! PyMeshLab (`PF_PYTHON`, default `python3`) is skipped when missing, unless CI is set.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use photofuse::io::atlas_png::to_eight_bits;
use photofuse::io::gltf::{GlbOptions, UpAxis, write_glb};
use photofuse::io::obj::{ObjOptions, write_obj};
use photofuse::io::textured_mesh::{Atlas, AtlasPixels, TexturedMesh};
use photofuse::synthetic::Rng;
use serde_json::Value;

/// Texels per cell side; a face's UV triangle lies inside its cell, a texel from its edges.
const CELL: u32 = 8;

#[derive(Clone, Copy)]
struct Spec {
    seed: u64,
    nx: usize,
    ny: usize,
    atlases: usize,
    normals: bool,
    sixteen: bool,
    /// Faces whose UVs form one continuous chart (shared corners) instead of a cell each.
    continuous: bool,
    /// Where the grid sits, in scan units (far from the origin tests the centring).
    offset: [f64; 3],
    extent: f64,
}

impl Default for Spec {
    fn default() -> Self {
        Spec {
            seed: 1,
            nx: 6,
            ny: 5,
            atlases: 1,
            normals: true,
            sixteen: false,
            continuous: false,
            offset: [0.0; 3],
            extent: 1.0,
        }
    }
}

/// A bumpy grid (z = height) with a colour per face; returns the mesh and each face's colour as
/// the atlas holds it (16-bit values for 16-bit atlases). Faces go to atlas `f % atlases`.
fn mesh(spec: Spec) -> (TexturedMesh, Vec<[u16; 3]>) {
    let mut rng = Rng::new(spec.seed);
    let (nx, ny) = (spec.nx, spec.ny);
    let h = |x: f64, y: f64| 0.15 * spec.extent * (3.0 * x / spec.extent).sin() * (2.0 * y / spec.extent).cos();
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            let x = spec.extent * i as f64 / nx as f64 + 0.01 * spec.extent * rng.range(-1.0, 1.0);
            let y = spec.extent * j as f64 / ny as f64;
            let z = h(x, y);
            positions.push([spec.offset[0] + x, spec.offset[1] + y, spec.offset[2] + z]);
            let e = 1e-6 * spec.extent;
            let n =
                Vector3::new(-(h(x + e, y) - h(x - e, y)) / (2.0 * e), -(h(x, y + e) - h(x, y - e)) / (2.0 * e), 1.0);
            // Not quite unit: the writer normalises.
            let n = n.normalize() * 1.0001;
            normals.push([n.x as f32, n.y as f32, n.z as f32]);
        }
    }
    let mut faces = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let a = (j * (nx + 1) + i) as u32;
            let b = a + 1;
            let c = a + nx as u32 + 1;
            let d = c + 1;
            faces.push([a, b, d]);
            faces.push([a, d, c]);
        }
    }
    let nf = faces.len();
    let face_atlas: Vec<u32> = (0..nf).map(|f| (f % spec.atlases) as u32).collect();
    let colours: Vec<[u16; 3]> =
        (0..nf)
            .map(|_| {
                [0, 1, 2].map(|_| {
                    if spec.sixteen { (rng.range(0.0, 65535.0)) as u16 } else { (rng.range(0.0, 255.0)) as u16 }
                })
            })
            .collect();
    // Cells in each atlas: a square grid big enough for its faces, the side a power of two.
    let per_atlas = nf.div_ceil(spec.atlases);
    let cells_side = (per_atlas as f64).sqrt().ceil() as u32;
    let side = (cells_side * CELL).next_power_of_two();
    let mut pixels: Vec<Vec<u16>> = vec![vec![0; (side * side * 3) as usize]; spec.atlases];
    let mut face_uvs = Vec::with_capacity(nf);
    for f in 0..nf {
        let k = face_atlas[f] as usize;
        let slot = (f / spec.atlases) as u32;
        let (cx, cy) = (slot % cells_side * CELL, slot / cells_side * CELL);
        for y in cy..cy + CELL {
            for x in cx..cx + CELL {
                let at = ((y * side + x) * 3) as usize;
                pixels[k][at..at + 3].copy_from_slice(&colours[f]);
            }
        }
        let t = |x: f32, y: f32| [(cx as f32 + x) / side as f32, (cy as f32 + y) / side as f32];
        // Alternate orientations, so some triangles point down and some up in the atlas.
        face_uvs.push(if f % 2 == 0 {
            [t(1.0, 1.0), t(7.0, 1.0), t(7.0, 7.0)]
        } else {
            [t(1.0, 1.0), t(7.0, 7.0), t(1.0, 7.0)]
        });
    }
    if spec.continuous {
        // One chart: every corner's UV is its vertex's grid position (shared by the faces around
        // it); the colours are then those of the texels at the face centroids.
        for (f, face) in faces.iter().enumerate() {
            let uv = |v: u32| {
                let (i, j) = (v as usize % (nx + 1), v as usize / (nx + 1));
                [(0.05 + 0.9 * i as f64 / nx as f64) as f32, (0.05 + 0.9 * j as f64 / ny as f64) as f32]
            };
            face_uvs[f] = face.map(uv);
        }
    }
    let atlases: Vec<Atlas> = pixels
        .into_iter()
        .map(|p| Atlas {
            width: side,
            height: side,
            pixels: if spec.sixteen {
                AtlasPixels::Rgb16(p)
            } else {
                AtlasPixels::Rgb8(p.into_iter().map(|v| v as u8).collect())
            },
        })
        .collect();
    let mut m = TexturedMesh { positions, normals, faces, face_uvs, face_atlas, atlases };
    if !spec.normals {
        m.normals.clear();
    }
    let colours = if spec.continuous {
        (0..nf).map(|f| texel(&m.atlases[m.face_atlas[f] as usize], centroid(&m.face_uvs[f]))).collect()
    } else {
        colours
    };
    assert!(m.validate().is_ok());
    (m, colours)
}

fn centroid(uvs: &[[f32; 2]; 3]) -> [f64; 2] {
    [0, 1].map(|a| uvs.iter().map(|uv| uv[a] as f64).sum::<f64>() / 3.0)
}

/// The texel at `uv` (v down), as the atlas holds it.
fn texel(a: &Atlas, uv: [f64; 2]) -> [u16; 3] {
    let x = ((uv[0] * a.width as f64) as u32).min(a.width - 1);
    let y = ((uv[1] * a.height as f64) as u32).min(a.height - 1);
    let at = ((y * a.width + x) * 3) as usize;
    match &a.pixels {
        AtlasPixels::Rgb8(p) => [p[at] as u16, p[at + 1] as u16, p[at + 2] as u16],
        AtlasPixels::Rgb16(p) => [p[at], p[at + 1], p[at + 2]],
    }
}

/// The texel at `uv` (v down) of a decoded PNG, 16-bit values as they are.
fn png_texel(img: &image::DynamicImage, uv: [f64; 2]) -> [u16; 3] {
    let (w, h) = (img.width(), img.height());
    let x = ((uv[0] * w as f64) as u32).min(w - 1);
    let y = ((uv[1] * h as f64) as u32).min(h - 1);
    match img {
        image::DynamicImage::ImageRgb16(b) => b.get_pixel(x, y).0,
        other => other.to_rgb8().get_pixel(x, y).0.map(|v| v as u16),
    }
}

// --- GLB parsing --------------------------------------------------------------------------------

struct Glb {
    json: Value,
    bin: Vec<u8>,
}

fn parse_glb(bytes: &[u8]) -> Glb {
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap()) as usize;
    assert_eq!(&bytes[0..4], b"glTF");
    assert_eq!(u32_at(4), 2, "version");
    assert_eq!(u32_at(8), bytes.len(), "header length");
    let json_len = u32_at(12);
    assert_eq!(&bytes[16..20], b"JSON");
    assert_eq!(json_len % 4, 0, "JSON chunk padded to 4 bytes");
    let json_bytes = &bytes[20..20 + json_len];
    let trimmed = json_bytes.iter().rposition(|&b| b != b' ').unwrap() + 1;
    assert!(json_bytes[trimmed..].iter().all(|&b| b == b' '), "JSON padded with spaces");
    let json: Value = serde_json::from_slice(json_bytes).unwrap();
    let b = 20 + json_len;
    let bin_len = u32_at(b);
    assert_eq!(&bytes[b + 4..b + 8], b"BIN\0");
    assert_eq!(bin_len % 4, 0, "BIN chunk padded to 4 bytes");
    assert_eq!(b + 8 + bin_len, bytes.len(), "nothing after the BIN chunk");
    let bin = bytes[b + 8..].to_vec();
    let declared = json["buffers"][0]["byteLength"].as_u64().unwrap() as usize;
    assert!(declared <= bin.len() && bin.len() - declared < 4, "buffer length {declared} of chunk {}", bin.len());
    for v in json["bufferViews"].as_array().unwrap() {
        assert_eq!(v["byteOffset"].as_u64().unwrap() % 4, 0, "bufferView aligned: {v}");
    }
    Glb { json, bin }
}

impl Glb {
    fn view(&self, index: &Value) -> &[u8] {
        let v = &self.json["bufferViews"][index.as_u64().unwrap() as usize];
        let (o, n) = (v["byteOffset"].as_u64().unwrap() as usize, v["byteLength"].as_u64().unwrap() as usize);
        &self.bin[o..o + n]
    }

    /// An accessor's values as f64 (f32 or u32 components), `components` per element.
    fn accessor(&self, index: &Value) -> (Vec<f64>, usize) {
        let a = &self.json["accessors"][index.as_u64().unwrap() as usize];
        let count = a["count"].as_u64().unwrap() as usize;
        let comps = match a["type"].as_str().unwrap() {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            t => panic!("type {t}"),
        };
        let data = self.view(&a["bufferView"]);
        assert_eq!(data.len(), count * comps * 4);
        let values = data
            .chunks_exact(4)
            .map(|c| {
                let b: [u8; 4] = c.try_into().unwrap();
                match a["componentType"].as_u64().unwrap() {
                    5126 => f32::from_le_bytes(b) as f64,
                    5125 => u32::from_le_bytes(b) as f64,
                    t => panic!("componentType {t}"),
                }
            })
            .collect();
        (values, comps)
    }
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

/// Checks the GLB of `mesh` against the mesh: positions after the node transform (metres, +Y
/// up), normals turned by it, UVs as they are (v down), each face's colour at its UV centroid.
fn check_glb(path: &Path, mesh: &TexturedMesh, colours: &[[u16; 3]], options: &GlbOptions, sixteen: bool) {
    let glb = parse_glb(&std::fs::read(path).unwrap());
    let j = &glb.json;
    assert_eq!(j["asset"]["version"], "2.0");
    assert!(j["extensionsUsed"].as_array().unwrap().contains(&Value::from("KHR_materials_unlit")));
    let node = &j["nodes"][0];
    let t = Vector3::from_iterator(node["translation"].as_array().unwrap().iter().map(num));
    let q = node["rotation"].as_array().unwrap().iter().map(num).collect::<Vec<_>>();
    let r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2])).to_rotation_matrix();
    let s = num(&node["scale"][0]);
    assert!(node["scale"].as_array().unwrap().iter().all(|v| num(v) == s));
    assert!((s - options.metres_per_unit).abs() < 1e-15);
    // The truth: the scan's points in metres, the scan's up axis turned onto +Y.
    let gltf_from_scan: Matrix3<f64> = match options.up_axis {
        UpAxis::Y => Matrix3::identity(),
        UpAxis::Z => Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0),
        UpAxis::X => Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    };
    assert!((r.matrix() - gltf_from_scan).norm() < 1e-12, "{r}");
    let extent = (0..3)
        .map(|a| {
            let (lo, hi) = mesh.positions.iter().fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p[a]), h.max(p[a])));
            hi - lo
        })
        .fold(0.0, f64::max);
    let tol = extent * options.metres_per_unit * 2e-7;

    let prims = j["meshes"][0]["primitives"].as_array().unwrap();
    let used: Vec<usize> =
        (0..mesh.atlases.len()).filter(|&k| mesh.face_atlas.iter().any(|&a| a as usize == k)).collect();
    assert_eq!(prims.len(), used.len(), "one primitive per atlas with faces");
    let mut faces_seen = 0;
    for (prim, &k) in prims.iter().zip(&used) {
        let attrs = &prim["attributes"];
        let (pos, _) = glb.accessor(&attrs["POSITION"]);
        let (uv, _) = glb.accessor(&attrs["TEXCOORD_0"]);
        let (idx, _) = glb.accessor(&prim["indices"]);
        assert_eq!(attrs.get("NORMAL").is_some(), !mesh.normals.is_empty());
        let nrm = attrs.get("NORMAL").map(|n| glb.accessor(n).0);
        // min/max as the spec requires: the f32 values' own extremes.
        let acc = &j["accessors"][attrs["POSITION"].as_u64().unwrap() as usize];
        for a in 0..3 {
            let vals = pos.iter().skip(a).step_by(3);
            assert_eq!(num(&acc["min"][a]), vals.clone().cloned().fold(f64::MAX, f64::min));
            assert_eq!(num(&acc["max"][a]), vals.cloned().fold(f64::MIN, f64::max));
        }
        // The material: unlit, its texture's image the atlas (8 bits).
        let mat = &j["materials"][prim["material"].as_u64().unwrap() as usize];
        assert!(mat["extensions"]["KHR_materials_unlit"].is_object());
        let tex = &j["textures"][mat["pbrMetallicRoughness"]["baseColorTexture"]["index"].as_u64().unwrap() as usize];
        let sampler = &j["samplers"][tex["sampler"].as_u64().unwrap() as usize];
        assert_eq!((sampler["magFilter"].as_u64(), sampler["minFilter"].as_u64()), (Some(9729), Some(9987)));
        let image = &j["images"][tex["source"].as_u64().unwrap() as usize];
        assert_eq!(image["mimeType"], "image/png");
        let img = image::load_from_memory(glb.view(&image["bufferView"])).unwrap();
        assert!(matches!(img, image::DynamicImage::ImageRgb8(_)), "GLB images are 8-bit");
        assert_eq!((img.width(), img.height()), (mesh.atlases[k].width, mesh.atlases[k].height));

        let faces: Vec<usize> = (0..mesh.faces.len()).filter(|&f| mesh.face_atlas[f] as usize == k).collect();
        assert_eq!(idx.len(), faces.len() * 3);
        let distinct: HashSet<(u32, [u32; 2])> = faces
            .iter()
            .flat_map(|&f| (0..3).map(move |c| (f, c)))
            .map(|(f, c)| (mesh.faces[f][c], mesh.face_uvs[f][c].map(f32::to_bits)))
            .collect();
        assert_eq!(pos.len() / 3, distinct.len(), "vertices split by (vertex, uv), each pair once");
        for (t_i, &f) in faces.iter().enumerate() {
            for c in 0..3 {
                let i = idx[3 * t_i + c] as usize;
                let local = Vector3::new(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]);
                let world = t + r * (s * local);
                let p = mesh.positions[mesh.faces[f][c] as usize];
                let truth = gltf_from_scan * (Vector3::from(p) * options.metres_per_unit);
                assert!((world - truth).norm() < tol, "face {f} corner {c}: {world} vs {truth}");
                assert_eq!(
                    [uv[2 * i] as f32, uv[2 * i + 1] as f32],
                    mesh.face_uvs[f][c],
                    "face {f} corner {c}: UV as kept (v down)"
                );
                if let Some(n) = &nrm {
                    let n_world = r * Vector3::new(n[3 * i], n[3 * i + 1], n[3 * i + 2]);
                    let m = mesh.normals[mesh.faces[f][c] as usize];
                    let truth = gltf_from_scan * Vector3::new(m[0] as f64, m[1] as f64, m[2] as f64).normalize();
                    assert!((n_world.norm() - 1.0).abs() < 1e-6 && (n_world - truth).norm() < 1e-6);
                }
            }
            let want = colours[f].map(|v| if sixteen { to_eight_bits(v) as u16 } else { v });
            assert_eq!(png_texel(&img, centroid(&mesh.face_uvs[f])), want, "face {f}: colour at its UV centroid");
            faces_seen += 1;
        }
    }
    assert_eq!(faces_seen, mesh.faces.len());
    let extras = &j["asset"]["extras"];
    assert_eq!(num(&extras["metres_per_source_unit"]), options.metres_per_unit);
}

// --- OBJ parsing --------------------------------------------------------------------------------

/// A face corner's (vertex, texture coordinate, normal) indices.
type Corner = (usize, usize, Option<usize>);

/// The OBJ's vertices, texture coordinates, normals, and faces with their material (1-based
/// indices made 0-based), and the MTL's map_Kd per material.
struct Obj {
    v: Vec<[f64; 3]>,
    vt: Vec<[f32; 2]>,
    vn: Vec<[f32; 3]>,
    /// (material, [(v, vt, vn)])
    f: Vec<(String, [Corner; 3])>,
    maps: BTreeMap<String, PathBuf>,
}

fn parse_obj(path: &Path) -> Obj {
    let text = std::fs::read_to_string(path).unwrap();
    let dir = path.parent().unwrap();
    let mut o = Obj { v: vec![], vt: vec![], vn: vec![], f: vec![], maps: BTreeMap::new() };
    let mut material = String::new();
    let mut mtllib = None;
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        let nums = |n: usize| -> Vec<f64> { w[1..=n].iter().map(|t| t.parse().unwrap()).collect() };
        match w.first().copied() {
            Some("v") => {
                let p = nums(3);
                o.v.push([p[0], p[1], p[2]]);
            }
            Some("vt") => {
                let t: Vec<f32> = w[1..3].iter().map(|t| t.parse().unwrap()).collect();
                o.vt.push([t[0], t[1]]);
            }
            Some("vn") => {
                let t: Vec<f32> = w[1..4].iter().map(|t| t.parse().unwrap()).collect();
                o.vn.push([t[0], t[1], t[2]]);
            }
            Some("usemtl") => material = w[1].to_string(),
            Some("mtllib") => mtllib = Some(w[1].to_string()),
            Some("f") => {
                assert_eq!(w.len(), 4, "triangles: {line}");
                let corner = |t: &str| {
                    let p: Vec<&str> = t.split('/').collect();
                    (
                        p[0].parse::<usize>().unwrap() - 1,
                        p[1].parse::<usize>().unwrap() - 1,
                        p.get(2).map(|n| n.parse::<usize>().unwrap() - 1),
                    )
                };
                o.f.push((material.clone(), [corner(w[1]), corner(w[2]), corner(w[3])]));
            }
            Some("#") | None => {}
            Some(other) => panic!("unexpected OBJ statement {other}: {line}"),
        }
    }
    let mtl = std::fs::read_to_string(dir.join(mtllib.expect("mtllib"))).unwrap();
    let mut current = String::new();
    for line in mtl.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.first().copied() {
            Some("newmtl") => current = w[1].to_string(),
            Some("map_Kd") => {
                o.maps.insert(current.clone(), dir.join(w[1]));
            }
            Some("illum") => assert_eq!(w[1], "0", "unlit"),
            Some("Kd") => assert_eq!(&w[1..], ["1", "1", "1"]),
            _ => {}
        }
    }
    o
}

fn check_obj(dir: &Path, mesh: &TexturedMesh, colours: &[[u16; 3]], sixteen: bool) {
    let o = parse_obj(&dir.join("model.obj"));
    assert_eq!(o.v, mesh.positions, "positions in scan units, to the bit");
    assert_eq!(o.vn.len(), mesh.normals.len());
    let distinct: HashSet<[u32; 2]> =
        mesh.face_uvs.iter().flatten().map(|uv| [uv[0], 1.0 - uv[1]].map(f32::to_bits)).collect();
    assert_eq!(o.vt.len(), distinct.len(), "each distinct texture coordinate once");
    assert_eq!(o.maps.len(), mesh.atlases.len());
    let images: BTreeMap<&String, image::DynamicImage> =
        o.maps.iter().map(|(m, p)| (m, image::open(p).unwrap())).collect();
    for img in images.values() {
        assert_eq!(matches!(img, image::DynamicImage::ImageRgb16(_)), sixteen, "PNG depth as the atlas");
    }
    // Faces in atlas order, each atlas's in face order.
    let mut order: Vec<usize> = (0..mesh.faces.len()).collect();
    order.sort_by_key(|&f| mesh.face_atlas[f]);
    assert_eq!(o.f.len(), order.len());
    for ((material, corners), &f) in o.f.iter().zip(&order) {
        let img = &images[material];
        let mut uvs = [[0f32; 2]; 3];
        for c in 0..3 {
            let (v, t, n) = corners[c];
            assert_eq!(v, mesh.faces[f][c] as usize);
            let vt = o.vt[t];
            assert!(
                (vt[0] - mesh.face_uvs[f][c][0]).abs() < 1e-6 && (1.0 - vt[1] - mesh.face_uvs[f][c][1]).abs() < 1e-6,
                "face {f}: v up"
            );
            uvs[c] = [vt[0], 1.0 - vt[1]];
            if !mesh.normals.is_empty() {
                assert_eq!(n, Some(v));
                assert_eq!(o.vn[v], mesh.normals[v]);
            }
        }
        assert_eq!(png_texel(img, centroid(&uvs)), colours[f], "face {f}: colour at its UV centroid");
    }
}

// --- the validator ------------------------------------------------------------------------------

#[path = "support/gltf_validator.rs"]
mod gltf_validator;
use gltf_validator::validate;

#[test]
fn glb_files_round_trip_and_pass_the_khronos_validator() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(&str, Spec, GlbOptions)> = vec![
        ("one_atlas", Spec::default(), GlbOptions::default()),
        (
            "three_atlases_no_normals",
            Spec { seed: 2, atlases: 3, normals: false, ..Spec::default() },
            GlbOptions::default(),
        ),
        (
            "sixteen_bit_z_up_mm",
            Spec {
                seed: 3,
                atlases: 2,
                sixteen: true,
                offset: [51234.5, -80211.25, 1203.0],
                extent: 250.0,
                ..Spec::default()
            },
            GlbOptions { metres_per_unit: 0.001, up_axis: UpAxis::Z },
        ),
        (
            "continuous_chart_x_up_inches",
            Spec { seed: 4, nx: 9, ny: 7, continuous: true, extent: 20.0, ..Spec::default() },
            GlbOptions { metres_per_unit: 0.0254, up_axis: UpAxis::X },
        ),
    ];
    let mut files = Vec::new();
    for (name, spec, options) in &cases {
        let (m, colours) = mesh(*spec);
        let path = dir.path().join(format!("{name}.glb"));
        let summary = write_glb(&path, &m, options).unwrap();
        assert_eq!(summary.bytes as u64, std::fs::metadata(&path).unwrap().len());
        if spec.continuous {
            assert_eq!(summary.vertices, m.positions.len(), "{name}: a continuous chart splits no vertex");
        }
        check_glb(&path, &m, &colours, options, spec.sixteen);
        // Same mesh, same bytes.
        let again = dir.path().join(format!("{name}_again.glb"));
        write_glb(&again, &m, options).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(&again).unwrap(), "{name}");
        files.push(path);
    }
    // A copy that claims glTF 3.0: the validator must see the error (so it is really running).
    let bytes = std::fs::read(&files[0]).unwrap();
    let at = bytes.windows(15).position(|w| w == b"\"version\":\"2.0\"").expect("asset.version");
    let mut broken = bytes.clone();
    broken[at + 11] = b'3';
    let broken_path = dir.path().join("broken.glb");
    std::fs::write(&broken_path, &broken).unwrap();
    let Some(mut reports) = validate(&[files.clone(), vec![broken_path]].concat()) else { return };
    let broken = reports.pop().unwrap();
    assert!(
        broken["issues"]["numErrors"].as_u64().unwrap() > 0,
        "the validator finds nothing wrong with glTF 3.0: {broken}"
    );
    assert_eq!(reports.len(), files.len());
    for (report, file) in reports.iter().zip(&files) {
        let issues = &report["issues"];
        let messages = serde_json::to_string_pretty(&issues["messages"]).unwrap();
        println!("{}: {} infos, {} hints", file.display(), issues["numInfos"], issues["numHints"]);
        assert_eq!(issues["numErrors"], 0, "{}: {messages}", file.display());
        assert_eq!(issues["numWarnings"], 0, "{}: {messages}", file.display());
        assert_eq!(report["info"]["version"], "2.0");
    }
}

#[test]
fn obj_files_round_trip_with_v_up_and_their_atlases() {
    for (seed, spec) in [
        (1, Spec::default()),
        (2, Spec { atlases: 3, normals: false, ..Spec::default() }),
        (3, Spec { atlases: 2, sixteen: true, offset: [51234.5, -80211.25, 1203.0], extent: 250.0, ..Spec::default() }),
        (4, Spec { nx: 9, ny: 7, continuous: true, ..Spec::default() }),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let (m, colours) = mesh(Spec { seed, ..spec });
        let files = write_obj(dir.path(), "model", &m, &ObjOptions::default()).unwrap();
        assert_eq!(files.pngs.len(), m.atlases.len());
        if spec.continuous {
            assert_eq!(files.texcoords, m.positions.len(), "one vt per grid vertex on a continuous chart");
        }
        check_obj(dir.path(), &m, &colours, spec.sixteen);
        let names: Vec<String> =
            std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        assert_eq!(names.len(), 2 + m.atlases.len(), "no temporary file stays: {names:?}");
    }
}

// --- PyMeshLab ----------------------------------------------------------------------------------

fn python() -> String {
    std::env::var("PF_PYTHON").unwrap_or_else(|_| "python3".into())
}

#[test]
fn pymeshlab_opens_the_obj_with_its_textures_and_wedge_coordinates() {
    let has = Command::new(python()).args(["-c", "import pymeshlab"]).env("QT_QPA_PLATFORM", "offscreen").output();
    if !has.is_ok_and(|o| o.status.success()) {
        assert!(std::env::var_os("CI").is_none(), "pymeshlab is missing ({}), and CI must run this check", python());
        println!("skipped: pymeshlab not installed for {}", python());
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (m, _) = mesh(Spec { seed: 5, atlases: 2, sixteen: true, ..Spec::default() });
    let files = write_obj(dir.path(), "model", &m, &ObjOptions::default()).unwrap();
    let script = format!(
        "import json, pymeshlab, numpy as np\nms = pymeshlab.MeshSet()\nms.load_new_mesh({obj:?})\nm = ms.current_mesh()\n\
         print(json.dumps(dict(v=m.vertex_matrix().tolist(), f=m.face_matrix().tolist(), wedge=m.has_wedge_tex_coord(),\n\
         uv=m.wedge_tex_coord_matrix().tolist(), tex={{k: [i.width(), i.height()] for k, i in m.textures().items()}})))\n",
        obj = files.obj.to_str().unwrap()
    );
    let out = Command::new(python()).args(["-c", &script]).env("QT_QPA_PLATFORM", "offscreen").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let r: Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(r["wedge"], true);
    let tex = r["tex"].as_object().unwrap();
    assert_eq!(tex.len(), 2, "{tex:?}");
    for k in 0..2 {
        assert_eq!(tex[&format!("model_{k}.png")], serde_json::json!([m.atlases[k].width, m.atlases[k].height]));
    }
    let v: Vec<[f64; 3]> = serde_json::from_value(r["v"].clone()).unwrap();
    assert_eq!(v.len(), m.positions.len());
    for (a, b) in v.iter().zip(&m.positions) {
        assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-5), "{a:?} {b:?}");
    }
    let f: Vec<[u32; 3]> = serde_json::from_value(r["f"].clone()).unwrap();
    let uv: Vec<[f64; 2]> = serde_json::from_value(r["uv"].clone()).unwrap();
    // MeshLab keeps the OBJ's face order, grouped by material, and its v up.
    let mut order: Vec<usize> = (0..m.faces.len()).collect();
    order.sort_by_key(|&i| m.face_atlas[i]);
    assert_eq!(f.len(), order.len());
    for (t, &i) in order.iter().enumerate() {
        assert_eq!(f[t], m.faces[i]);
        for c in 0..3 {
            let (got, want) = (uv[3 * t + c], m.face_uvs[i][c]);
            assert!(
                (got[0] - want[0] as f64).abs() < 1e-6 && (got[1] - (1.0 - want[1] as f64)).abs() < 1e-6,
                "face {i}: {got:?} {want:?}"
            );
        }
    }

    // MeshLab's own texture lookup, on the same faces as disjoint triangles (so each vertex
    // has one face): every corner gets its face's colour, from the face's atlas, v flipped back.
    let (shared, colours) = mesh(Spec { seed: 6, atlases: 3, ..Spec::default() });
    let soup = TexturedMesh {
        positions: shared.faces.iter().flat_map(|f| f.map(|v| shared.positions[v as usize])).collect(),
        normals: shared.faces.iter().flat_map(|f| f.map(|v| shared.normals[v as usize])).collect(),
        faces: (0..shared.faces.len() as u32).map(|f| [3 * f, 3 * f + 1, 3 * f + 2]).collect(),
        ..shared.clone()
    };
    let files = write_obj(dir.path(), "soup", &soup, &ObjOptions::default()).unwrap();
    let script = format!(
        "import json, pymeshlab\nms = pymeshlab.MeshSet()\nms.load_new_mesh({obj:?})\n\
         ms.compute_color_from_texture_per_vertex()\nm = ms.current_mesh()\n\
         print(json.dumps(dict(f=m.face_matrix().tolist(), c=(m.vertex_color_matrix()[:, :3] * 255).round().astype(int).tolist())))\n",
        obj = files.obj.to_str().unwrap()
    );
    let out = Command::new(python()).args(["-c", &script]).env("QT_QPA_PLATFORM", "offscreen").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: Value = serde_json::from_str(String::from_utf8_lossy(&out.stdout).lines().last().unwrap()).unwrap();
    let f: Vec<[usize; 3]> = serde_json::from_value(r["f"].clone()).unwrap();
    let c: Vec<[u16; 3]> = serde_json::from_value(r["c"].clone()).unwrap();
    assert_eq!(f.len(), soup.faces.len());
    for face in &f {
        let original = face[0] / 3;
        for &v in face {
            assert_eq!(c[v], colours[original], "face {original}, vertex {v}: MeshLab's texture colour");
        }
    }
}
