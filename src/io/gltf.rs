//! glTF 2.0 binary (`.glb`): a [`TexturedMesh`] for glTF viewers, Sketchfab, Voyager and Blender.
//!
//! glTF is in metres with +Y up; the scan is in its own units with its own up axis. The positions
//! are stored as f32 relative to the centre of the scan's bounding box (so f32 keeps the scan's
//! precision far from its origin), in scan units and axes; the one node maps them to glTF's world:
//! `world = translation + rotation * (scale * local)` with `scale` the metres per scan unit,
//! `rotation` the scan's up axis onto +Y, and `translation = rotation * scale * centre`, so the
//! world origin is the scan's origin. `asset.extras` records the source units, up axis and centre.
//!
//! One primitive per atlas that has faces, each with its own vertices (the distinct (vertex, UV)
//! pairs of its faces, in order of first use), `POSITION` (with min/max), `NORMAL` when the mesh
//! has normals, `TEXCOORD_0` (v down, as the mesh keeps it), u32 indices, and a material whose base
//! colour is the atlas, embedded as an 8-bit PNG (16-bit atlases are rounded to 8 bits), shown
//! unlit (`KHR_materials_unlit`, with the extension's recommended PBR fallback), double-sided (open
//! scans show their back), sampled with linear filtering and trilinear mipmaps, clamped to edge.
//! Every bufferView starts on a 4-byte boundary; the JSON chunk is padded with spaces, the BIN
//! chunk with zeros. Same mesh, same bytes.

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde_json::{Value, json};

use crate::error::{Error, Result};
use crate::io::atlas_png::{PngDepth, encode_atlas_png};
use crate::io::atomic::write_atomic;
use crate::io::obj::check_mesh;
use crate::io::textured_mesh::TexturedMesh;

/// The scan's up axis (positive direction), turned onto glTF's +Y.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UpAxis {
    X,
    #[default]
    Y,
    Z,
}

impl UpAxis {
    /// `gltf_from_scan`: the rotation taking this axis to +Y (Z up: `(x, y, z) -> (x, z, -y)`, as
    /// Blender's exporter does; X up: `(x, y, z) -> (-y, x, z)`).
    pub fn gltf_from_scan(self) -> Matrix3<f64> {
        match self {
            UpAxis::Y => Matrix3::identity(),
            UpAxis::Z => Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0),
            UpAxis::X => Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        }
    }

    fn name(self) -> &'static str {
        match self {
            UpAxis::X => "+X",
            UpAxis::Y => "+Y",
            UpAxis::Z => "+Z",
        }
    }
}

/// How [`write_glb`] maps the scan to glTF's metres and +Y up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlbOptions {
    /// Metres per scan unit ([`metres_per_unit`] of `--scan-units`: m 1, cm 0.01, mm 0.001,
    /// in 0.0254).
    pub metres_per_unit: f64,
    pub up_axis: UpAxis,
}

impl Default for GlbOptions {
    fn default() -> Self {
        GlbOptions { metres_per_unit: 1.0, up_axis: UpAxis::Y }
    }
}

/// The unit names `--scan-units` takes and their metres.
pub const SCAN_UNITS: [(&str, f64); 4] = [("m", 1.0), ("cm", 0.01), ("mm", 0.001), ("in", 0.0254)];

/// Metres per unit of a unit name (`m`, `cm`, `mm`, `in`); an error naming `--scan-units` and
/// the names it takes otherwise.
pub fn metres_per_unit(units: &str) -> Result<f64> {
    SCAN_UNITS.iter().find(|(n, _)| *n == units).map(|(_, m)| *m).ok_or_else(|| {
        let names: Vec<&str> = SCAN_UNITS.iter().map(|(n, _)| *n).collect();
        Error::invalid_param("--scan-units", format!("{units:?} is not one of {}", names.join(", ")))
    })
}

/// What [`write_glb`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct GlbSummary {
    /// Primitives (atlases with faces).
    pub primitives: usize,
    /// Vertices over all primitives (after splitting by UV).
    pub vertices: usize,
    pub bytes: usize,
}

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const LINEAR: u32 = 9729;
const LINEAR_MIPMAP_LINEAR: u32 = 9987;
const CLAMP_TO_EDGE: u32 = 33071;

/// Writes `mesh` as a GLB file at `path` (through a temporary sibling and a rename). Refused
/// before anything is written: a mesh that does not validate or has no face, a non-finite
/// position, a normal that is zero or not finite (named by vertex), `metres_per_unit` not
/// finite and positive, a file beyond glTF's 4 GiB.
pub fn write_glb(path: &Path, mesh: &TexturedMesh, options: &GlbOptions) -> Result<GlbSummary> {
    let (bytes, mut summary) = encode(mesh, options)?;
    write_atomic(path, |w| w.write_all(&bytes))?;
    summary.bytes = bytes.len();
    Ok(summary)
}

/// One primitive's vertices: each a (mesh vertex, UV) pair, and its triangles over them.
struct Primitive {
    atlas: usize,
    /// (mesh vertex, u, v) per primitive vertex.
    corners: Vec<(u32, [f32; 2])>,
    indices: Vec<u32>,
}

/// Splits the mesh into one primitive per atlas with faces, in atlas order.
fn split_vertices(mesh: &TexturedMesh) -> Vec<Primitive> {
    let mut out = Vec::new();
    for k in 0..mesh.atlases.len() {
        let mut seen: HashMap<(u32, [u32; 2]), u32> = HashMap::new();
        let mut p = Primitive { atlas: k, corners: Vec::new(), indices: Vec::new() };
        for (f, face) in mesh.faces.iter().enumerate() {
            if mesh.face_atlas[f] as usize != k {
                continue;
            }
            for c in 0..3 {
                let uv = mesh.face_uvs[f][c];
                let key = (face[c], uv.map(|x| if x == 0.0 { 0 } else { x.to_bits() }));
                let next = p.corners.len() as u32;
                let i = *seen.entry(key).or_insert(next);
                if i == next {
                    p.corners.push((face[c], uv));
                }
                p.indices.push(i);
            }
        }
        if !p.indices.is_empty() {
            out.push(p);
        }
    }
    out
}

/// The GLB file's bytes, as [`write_glb`] writes them.
pub fn glb_bytes(mesh: &TexturedMesh, options: &GlbOptions) -> Result<Vec<u8>> {
    encode(mesh, options).map(|(bytes, _)| bytes)
}

fn encode(mesh: &TexturedMesh, options: &GlbOptions) -> Result<(Vec<u8>, GlbSummary)> {
    check_mesh(mesh)?;
    let s = options.metres_per_unit;
    if !(s.is_finite() && s > 0.0) {
        return Err(Error::invalid_param("metres_per_unit", format!("{s}: must be finite and positive")));
    }
    let normals = !mesh.normals.is_empty();
    let mut unit_normals = Vec::new();
    if normals {
        unit_normals.reserve(mesh.normals.len());
        for (i, n) in mesh.normals.iter().enumerate() {
            let len = (n.iter().map(|&c| c as f64 * c as f64).sum::<f64>()).sqrt();
            if !(len.is_finite() && len > 1e-12) {
                return Err(Error::invalid_param(
                    "mesh.normals",
                    format!("vertex {i} has normal ({}, {}, {}): zero or not finite", n[0], n[1], n[2]),
                ));
            }
            unit_normals.push(n.map(|c| (c as f64 / len) as f32));
        }
    }
    // The centre of the bounding box, in scan units.
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in &mesh.positions {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let centre = [0, 1, 2].map(|a| if lo[a] <= hi[a] { 0.5 * (lo[a] + hi[a]) } else { 0.0 });

    let mut bin: Vec<u8> = Vec::new();
    let mut views: Vec<Value> = Vec::new();
    let mut accessors: Vec<Value> = Vec::new();
    let mut add_view = |bin: &mut Vec<u8>, data: &[u8], target: Option<u32>| -> usize {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let mut v = json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": data.len() });
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        bin.extend_from_slice(data);
        views.push(v);
        views.len() - 1
    };

    let primitives = split_vertices(mesh);
    let summary = GlbSummary {
        primitives: primitives.len(),
        vertices: primitives.iter().map(|p| p.corners.len()).sum(),
        bytes: 0,
    };
    let mut json_primitives = Vec::new();
    let mut materials = Vec::new();
    let mut textures = Vec::new();
    let mut images = Vec::new();
    let mut image_views = Vec::new();
    for (m, prim) in primitives.iter().enumerate() {
        let n = prim.corners.len();
        let mut pos = Vec::with_capacity(n * 12);
        let mut min = [f32::INFINITY; 3];
        let mut max = [f32::NEG_INFINITY; 3];
        for &(v, _) in &prim.corners {
            let p = mesh.positions[v as usize];
            for a in 0..3 {
                let x = (p[a] - centre[a]) as f32;
                min[a] = min[a].min(x);
                max[a] = max[a].max(x);
                pos.extend_from_slice(&x.to_le_bytes());
            }
        }
        let view = add_view(&mut bin, &pos, Some(ARRAY_BUFFER));
        accessors.push(json!({
            "bufferView": view, "componentType": FLOAT, "count": n, "type": "VEC3",
            // f32 values written as the f64 they are, so readers in either precision agree.
            "min": min.map(|x| x as f64), "max": max.map(|x| x as f64),
        }));
        let mut attributes = json!({ "POSITION": accessors.len() - 1 });
        if normals {
            let mut nb = Vec::with_capacity(n * 12);
            for &(v, _) in &prim.corners {
                for c in unit_normals[v as usize] {
                    nb.extend_from_slice(&c.to_le_bytes());
                }
            }
            let view = add_view(&mut bin, &nb, Some(ARRAY_BUFFER));
            accessors.push(json!({ "bufferView": view, "componentType": FLOAT, "count": n, "type": "VEC3" }));
            attributes["NORMAL"] = json!(accessors.len() - 1);
        }
        let mut tb = Vec::with_capacity(n * 8);
        for &(_, uv) in &prim.corners {
            tb.extend_from_slice(&uv[0].to_le_bytes());
            tb.extend_from_slice(&uv[1].to_le_bytes());
        }
        let view = add_view(&mut bin, &tb, Some(ARRAY_BUFFER));
        accessors.push(json!({ "bufferView": view, "componentType": FLOAT, "count": n, "type": "VEC2" }));
        attributes["TEXCOORD_0"] = json!(accessors.len() - 1);
        let ib: Vec<u8> = prim.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let view = add_view(&mut bin, &ib, Some(ELEMENT_ARRAY_BUFFER));
        accessors.push(json!({
            "bufferView": view, "componentType": UNSIGNED_INT, "count": prim.indices.len(), "type": "SCALAR",
        }));
        json_primitives
            .push(json!({ "attributes": attributes, "indices": accessors.len() - 1, "material": m, "mode": 4 }));
        materials.push(json!({
            "name": crate::io::obj::material_name(prim.atlas),
            "pbrMetallicRoughness": {
                "baseColorTexture": { "index": m },
                "metallicFactor": 0.0,
                "roughnessFactor": 0.9,
            },
            "doubleSided": true,
            "extensions": { "KHR_materials_unlit": {} },
        }));
        textures.push(json!({ "sampler": 0, "source": m }));
        image_views.push(prim.atlas);
    }
    for &k in &image_views {
        let png = encode_atlas_png(&mesh.atlases[k], k, PngDepth::Eight)?;
        let view = add_view(&mut bin, &png, None);
        images.push(json!({ "name": crate::io::obj::material_name(k), "bufferView": view, "mimeType": "image/png" }));
    }

    let gltf_from_scan = options.up_axis.gltf_from_scan();
    let rotation = UnitQuaternion::from_matrix(&gltf_from_scan);
    let translation = gltf_from_scan * (Vector3::from(centre) * s);
    let q = rotation.coords; // x, y, z, w
    let units = SCAN_UNITS.iter().find(|(_, m)| *m == s).map(|(n, _)| n.to_string());
    let gltf = json!({
        "asset": {
            "version": "2.0",
            "generator": format!("photofuse {}", env!("CARGO_PKG_VERSION")),
            "extras": {
                "source_units": units.unwrap_or_else(|| format!("{s} m")),
                "metres_per_source_unit": s,
                "source_up_axis": options.up_axis.name(),
                "source_centre": centre,
                "node_transform": "world = translation + rotation * (scale * position); position = source point - source_centre",
            },
        },
        "extensionsUsed": ["KHR_materials_unlit"],
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{
            "name": "scan",
            "mesh": 0,
            "translation": [translation.x, translation.y, translation.z],
            "rotation": [q.x, q.y, q.z, q.w],
            "scale": [s, s, s],
        }],
        "meshes": [{ "name": "scan", "primitives": json_primitives }],
        "materials": materials,
        "textures": textures,
        "images": images,
        "samplers": [{
            "magFilter": LINEAR, "minFilter": LINEAR_MIPMAP_LINEAR, "wrapS": CLAMP_TO_EDGE, "wrapT": CLAMP_TO_EDGE,
        }],
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": views,
        "accessors": accessors,
    });
    let mut json_bytes =
        serde_json::to_vec(&gltf).map_err(|e| Error::invalid_param("mesh", format!("glTF JSON: {e}")))?;
    while !json_bytes.len().is_multiple_of(4) {
        json_bytes.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin.len();
    if total > u32::MAX as usize {
        return Err(Error::invalid_param("mesh", format!("{total} bytes: beyond the 4 GiB a GLB file can hold")));
    }
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    Ok((out, summary))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn up_axes_turn_onto_plus_y_by_proper_rotations() {
        for (axis, scan_up) in [(UpAxis::X, Vector3::x()), (UpAxis::Y, Vector3::y()), (UpAxis::Z, Vector3::z())] {
            let r = axis.gltf_from_scan();
            assert!((r * scan_up - Vector3::y()).norm() < 1e-15, "{axis:?}");
            assert!((r.determinant() - 1.0).abs() < 1e-15 && (r.transpose() * r - Matrix3::identity()).norm() < 1e-15);
        }
        assert_eq!(metres_per_unit("mm").unwrap(), 0.001);
        let e = metres_per_unit("ft").unwrap_err().to_string();
        assert!(e.contains("--scan-units") && e.contains("\"ft\"") && e.contains("m, cm, mm, in"), "{e}");
    }

    #[test]
    fn bad_normals_and_units_are_refused_before_anything_is_written() {
        use crate::io::textured_mesh::{Atlas, AtlasPixels};
        let mesh = TexturedMesh {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            normals: vec![[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            faces: vec![[0, 1, 2]],
            face_uvs: vec![[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]],
            face_atlas: vec![0],
            atlases: vec![Atlas { width: 1, height: 1, pixels: AtlasPixels::Rgb8(vec![1, 2, 3]) }],
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.glb");
        let e = write_glb(&path, &mesh, &GlbOptions::default()).unwrap_err().to_string();
        assert!(e.contains("mesh.normals") && e.contains("vertex 1"), "{e}");
        let ok = TexturedMesh { normals: vec![], ..mesh };
        let e =
            write_glb(&path, &ok, &GlbOptions { metres_per_unit: 0.0, ..Default::default() }).unwrap_err().to_string();
        assert!(e.contains("metres_per_unit"), "{e}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        let summary = write_glb(&path, &ok, &GlbOptions::default()).unwrap();
        assert_eq!((summary.primitives, summary.vertices), (1, 3));
    }
}
