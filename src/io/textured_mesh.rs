//! A triangle mesh with texture atlases: what the texture builder makes and the OBJ and glTF
//! writers write. Plain data, no algorithm.

/// One atlas image, rows from the top, RGB interleaved.
#[derive(Debug, Clone, PartialEq)]
pub enum AtlasPixels {
    Rgb8(Vec<u8>),
    Rgb16(Vec<u16>),
}

/// A texture atlas: `width` x `height` texels (powers of two).
#[derive(Debug, Clone, PartialEq)]
pub struct Atlas {
    pub width: u32,
    pub height: u32,
    /// `width * height * 3` values.
    pub pixels: AtlasPixels,
}

/// A mesh whose faces carry texture coordinates per corner (wedge UVs, as MeshLab keeps them):
/// a vertex on a chart seam has one position and a UV per face around it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TexturedMesh {
    /// Vertex positions in the scan's frame and units.
    pub positions: Vec<[f64; 3]>,
    /// One unit normal per vertex (may be empty: the writers then leave normals out).
    pub normals: Vec<[f32; 3]>,
    /// Triangles, indices into `positions`.
    pub faces: Vec<[u32; 3]>,
    /// Per face, per corner: `[u, v]` in [0, 1], `u` to the right and `v` DOWN from the atlas's
    /// top row (glTF's convention; OBJ writers write `1 - v`). A texel's centre is
    /// `((x + 0.5) / width, (y + 0.5) / height)`.
    pub face_uvs: Vec<[[f32; 2]; 3]>,
    /// Per face, the index of its atlas in `atlases`.
    pub face_atlas: Vec<u32>,
    pub atlases: Vec<Atlas>,
}

impl TexturedMesh {
    /// Checks the arrays agree: faces index existing vertices, one UV triple and atlas per face,
    /// normals empty or one per vertex, atlas pixel counts match their sizes, UVs finite.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.positions.len();
        if !self.normals.is_empty() && self.normals.len() != n {
            return Err(format!("{} normals for {n} vertices", self.normals.len()));
        }
        if self.face_uvs.len() != self.faces.len() || self.face_atlas.len() != self.faces.len() {
            return Err(format!(
                "{} faces, {} UV triples, {} atlas indices",
                self.faces.len(),
                self.face_uvs.len(),
                self.face_atlas.len()
            ));
        }
        for (f, face) in self.faces.iter().enumerate() {
            if let Some(&v) = face.iter().find(|&&v| v as usize >= n) {
                return Err(format!("face {f} indexes vertex {v} of {n}"));
            }
            if self.face_atlas[f] as usize >= self.atlases.len() {
                return Err(format!("face {f} uses atlas {} of {}", self.face_atlas[f], self.atlases.len()));
            }
            if self.face_uvs[f].iter().flatten().any(|c| !c.is_finite()) {
                return Err(format!("face {f} has a non-finite texture coordinate"));
            }
        }
        for (k, a) in self.atlases.iter().enumerate() {
            let want = a.width as usize * a.height as usize * 3;
            let have = match &a.pixels {
                AtlasPixels::Rgb8(p) => p.len(),
                AtlasPixels::Rgb16(p) => p.len(),
            };
            if have != want {
                return Err(format!("atlas {k}: {have} values for {} x {} texels", a.width, a.height));
            }
        }
        Ok(())
    }
}
