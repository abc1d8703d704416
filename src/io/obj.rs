//! Wavefront OBJ + MTL + PNG: a [`TexturedMesh`] as MeshLab, Blender and most tools open a
//! textured model.
//!
//! `write_obj(dir, stem, ..)` writes `stem.obj`, `stem.mtl` and one `stem_<k>.png` per atlas, all
//! together or none (each through a temporary sibling, renamed only when all are written).
//! Positions stay in the scan's frame and units (OBJ has no unit); texture coordinates are written
//! with `v` up (`1 - v` of the mesh's v-down convention), each distinct pair once; `vn` when the
//! mesh has normals; faces grouped by atlas, each group under `usemtl` of the atlas's material.
//! Materials are unlit (`illum 0`: the colour is the texture, `Kd 1 1 1` so tools that multiply
//! it keep the texture as it is, no specular), `map_Kd` naming the PNG beside the `.mtl`.
//! Same mesh, same bytes.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::io::atlas_png::{PngDepth, encode_atlas_png};
use crate::io::atomic::Staged;
use crate::io::textured_mesh::TexturedMesh;

/// How [`write_obj`] writes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ObjOptions {
    /// Leave out `vn` even when the mesh has normals.
    pub omit_normals: bool,
    /// A line written as a comment at the top of the `.obj` (the scan's units, say); `None`:
    /// only the generator line.
    pub comment: Option<String>,
}

/// The files [`write_obj`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjFiles {
    pub obj: PathBuf,
    pub mtl: PathBuf,
    /// One per atlas, in the mesh's atlas order.
    pub pngs: Vec<PathBuf>,
    /// Distinct texture coordinates written (`vt` lines).
    pub texcoords: usize,
}

/// The material name of atlas `k`.
pub fn material_name(k: usize) -> String {
    format!("atlas_{k}")
}

/// Writes `dir/stem.obj`, `dir/stem.mtl` and `dir/stem_<k>.png` (8- or 16-bit as the atlas is)
/// for `mesh`. `dir` must exist. A mesh that does not validate or has no face, a `stem` that is
/// empty or holds a path separator, whitespace or a control character (the `.mtl` names the files
/// by it), a non-finite position: refused before anything is written. When any file cannot be
/// written, none is changed.
pub fn write_obj(dir: &Path, stem: &str, mesh: &TexturedMesh, options: &ObjOptions) -> Result<ObjFiles> {
    check_mesh(mesh)?;
    check_stem(stem)?;
    let obj_path = dir.join(format!("{stem}.obj"));
    let mtl_path = dir.join(format!("{stem}.mtl"));
    let png_names: Vec<String> = (0..mesh.atlases.len()).map(|k| format!("{stem}_{k}.png")).collect();
    let pngs: Vec<Vec<u8>> =
        mesh.atlases.iter().enumerate().map(|(k, a)| encode_atlas_png(a, k, PngDepth::Keep)).collect::<Result<_>>()?;

    let mut staged = Staged::default();
    let mut texcoords = 0;
    staged.write(&obj_path, |w| {
        texcoords = write_obj_text(w, &format!("{stem}.mtl"), mesh, options)?;
        Ok(())
    })?;
    staged.write(&mtl_path, |w| w.write_all(mtl_text(&png_names).as_bytes()))?;
    let mut png_paths = Vec::with_capacity(pngs.len());
    for (name, bytes) in png_names.iter().zip(&pngs) {
        let path = dir.join(name);
        staged.write(&path, |w| w.write_all(bytes))?;
        png_paths.push(path);
    }
    staged.commit()?;
    Ok(ObjFiles { obj: obj_path, mtl: mtl_path, pngs: png_paths, texcoords })
}

/// The checks both writers make on a mesh: it validates, has a face, and finite positions.
pub(crate) fn check_mesh(mesh: &TexturedMesh) -> Result<()> {
    mesh.validate().map_err(|reason| Error::invalid_param("mesh", reason))?;
    if mesh.faces.is_empty() {
        return Err(Error::invalid_param("mesh", "no faces: a textured mesh needs at least one triangle"));
    }
    if let Some((index, p)) = mesh.positions.iter().enumerate().find(|(_, p)| p.iter().any(|c| !c.is_finite())) {
        return Err(Error::NonFinitePoint { what: "mesh positions".into(), index, x: p[0], y: p[1], z: p[2] });
    }
    Ok(())
}

fn check_stem(stem: &str) -> Result<()> {
    let bad = stem.is_empty()
        || stem.starts_with('.')
        || stem.chars().any(|c| c == '/' || c == '\\' || c.is_whitespace() || c.is_control());
    if bad {
        return Err(Error::invalid_param(
            "stem",
            format!(
                "{stem:?}: a file name stem without path separators, whitespace or a leading dot is needed (the .mtl names the files by it)"
            ),
        ));
    }
    Ok(())
}

/// The `.obj` text; returns the number of `vt` lines.
fn write_obj_text(
    w: &mut impl Write,
    mtl_name: &str,
    mesh: &TexturedMesh,
    options: &ObjOptions,
) -> std::io::Result<usize> {
    let normals = !options.omit_normals && !mesh.normals.is_empty();
    writeln!(w, "# photofuse {}", env!("CARGO_PKG_VERSION"))?;
    if let Some(c) = &options.comment {
        for line in c.lines() {
            writeln!(w, "# {line}")?;
        }
    }
    writeln!(w, "# {} vertices, {} faces, {} atlases", mesh.positions.len(), mesh.faces.len(), mesh.atlases.len())?;
    writeln!(w, "mtllib {mtl_name}")?;
    let mut line = String::with_capacity(96);
    for p in &mesh.positions {
        line.clear();
        let _ = writeln!(line, "v {} {} {}", p[0], p[1], p[2]);
        w.write_all(line.as_bytes())?;
    }
    if normals {
        for n in &mesh.normals {
            line.clear();
            let _ = writeln!(line, "vn {} {} {}", n[0], n[1], n[2]);
            w.write_all(line.as_bytes())?;
        }
    }
    // Distinct (u, 1 - v) pairs in order of first use; `index[f][c]` is face f's corner c's.
    let mut seen: HashMap<[u32; 2], u32> = HashMap::new();
    let mut index = vec![[0u32; 3]; mesh.faces.len()];
    for (f, uvs) in mesh.face_uvs.iter().enumerate() {
        for (c, uv) in uvs.iter().enumerate() {
            let vt = [uv[0], 1.0 - uv[1]];
            let key = vt.map(|x| if x == 0.0 { 0 } else { x.to_bits() });
            let next = seen.len() as u32;
            let k = *seen.entry(key).or_insert(next);
            if k == next {
                line.clear();
                let _ = writeln!(line, "vt {} {}", vt[0], vt[1]);
                w.write_all(line.as_bytes())?;
            }
            index[f][c] = k + 1;
        }
    }
    // Faces grouped by atlas, each group in face order.
    for k in 0..mesh.atlases.len() {
        let mut header = false;
        for (f, face) in mesh.faces.iter().enumerate() {
            if mesh.face_atlas[f] as usize != k {
                continue;
            }
            if !header {
                writeln!(w, "usemtl {}", material_name(k))?;
                header = true;
            }
            line.clear();
            line.push('f');
            for c in 0..3 {
                let v = face[c] + 1;
                let t = index[f][c];
                let _ = if normals { write!(line, " {v}/{t}/{v}") } else { write!(line, " {v}/{t}") };
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
    }
    Ok(seen.len())
}

/// The `.mtl` text: one unlit material per atlas.
fn mtl_text(png_names: &[String]) -> String {
    let mut s = format!("# photofuse {}\n", env!("CARGO_PKG_VERSION"));
    for (k, png) in png_names.iter().enumerate() {
        let _ = write!(
            s,
            "\nnewmtl {}\nKa 0 0 0\nKd 1 1 1\nKs 0 0 0\nNs 0\nd 1\nillum 0\nmap_Kd {png}\n",
            material_name(k)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::textured_mesh::{Atlas, AtlasPixels};

    fn quad() -> TexturedMesh {
        TexturedMesh {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.5]],
            normals: vec![],
            faces: vec![[0, 1, 2], [0, 2, 3]],
            face_uvs: vec![[[0.0, 1.0], [1.0, 1.0], [1.0, 0.0]], [[0.0, 1.0], [1.0, 0.0], [0.0, 0.25]]],
            face_atlas: vec![0, 1],
            atlases: vec![
                Atlas { width: 2, height: 2, pixels: AtlasPixels::Rgb8(vec![9; 12]) },
                Atlas { width: 1, height: 1, pixels: AtlasPixels::Rgb16(vec![1, 2, 3]) },
            ],
        }
    }

    #[test]
    fn shared_texture_coordinates_are_written_once_with_v_up() {
        let dir = tempfile::tempdir().unwrap();
        let files = write_obj(dir.path(), "m", &quad(), &ObjOptions::default()).unwrap();
        assert_eq!(files.texcoords, 4, "(0,1) and (1,0) are shared by both faces");
        let text = std::fs::read_to_string(&files.obj).unwrap();
        let vt: Vec<&str> = text.lines().filter(|l| l.starts_with("vt ")).collect();
        assert_eq!(vt, ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 0.75"]);
        assert!(text.contains("usemtl atlas_0\nf 1/1 2/2 3/3\nusemtl atlas_1\nf 1/1 3/3 4/4\n"), "{text}");
        assert!(text.contains("mtllib m.mtl\n") && !text.contains("vn "), "{text}");
        let mtl = std::fs::read_to_string(&files.mtl).unwrap();
        assert!(mtl.contains("newmtl atlas_1\n") && mtl.contains("map_Kd m_1.png\n"), "{mtl}");
        let sixteen = image::open(&files.pngs[1]).unwrap();
        assert!(matches!(sixteen, image::DynamicImage::ImageRgb16(_)));
    }

    #[test]
    fn bad_input_is_refused_before_anything_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let e = write_obj(dir.path(), "a b", &quad(), &ObjOptions::default()).unwrap_err().to_string();
        assert!(e.contains("`stem`") && e.contains("\"a b\""), "{e}");
        let mut m = quad();
        m.face_atlas[1] = 2;
        let e = write_obj(dir.path(), "m", &m, &ObjOptions::default()).unwrap_err().to_string();
        assert!(e.contains("face 1 uses atlas 2 of 2"), "{e}");
        let mut m = quad();
        m.positions[3][1] = f64::NAN;
        let e = write_obj(dir.path(), "m", &m, &ObjOptions::default()).unwrap_err().to_string();
        assert!(e.contains("point 3"), "{e}");
        let m = TexturedMesh { atlases: quad().atlases, ..Default::default() };
        let e = write_obj(dir.path(), "m", &m, &ObjOptions::default()).unwrap_err().to_string();
        assert!(e.contains("no faces"), "{e}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn a_png_in_the_way_leaves_the_whole_set_unchanged() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("m.obj"), b"old").unwrap();
        std::fs::create_dir(dir.path().join("m_1.png")).unwrap();
        std::fs::write(dir.path().join("m_1.png").join("x"), b"x").unwrap();
        let e = write_obj(dir.path(), "m", &quad(), &ObjOptions::default()).unwrap_err().to_string();
        assert!(e.contains("m_1.png"), "{e}");
        assert_eq!(std::fs::read(dir.path().join("m.obj")).unwrap(), b"old");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 2, "no temporary or new file stays: {names:?}");
    }
}
