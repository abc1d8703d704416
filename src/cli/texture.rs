//! The texture options `colorize --texture DIR` and `run --texture` share, turned into the
//! library's parameters.

use photofuse::io::gltf::{GlbOptions, metres_per_unit};
use photofuse::texture::TextureParams;
use photofuse::texture::colour::TexturedOptions;
use photofuse::{Error, Result};

#[derive(clap::Args, Clone, Default)]
pub struct TextureArgs {
    /// With --texture: simplify the scan's mesh to about this many faces first (quadric error,
    /// meshoptimizer); without it the mesh is textured as it is.
    #[arg(long)]
    pub simplify: Option<usize>,
    /// With --texture: largest atlas edge, a power of two from 64 to 32768.
    #[arg(long, default_value_t = 8192)]
    pub max_texture_size: u32,
    /// With --texture: at most this many texels inside charts (the texel size is raised to fit).
    #[arg(long)]
    pub max_texels: Option<u64>,
    /// With --texture: the texel size in millimetres (default: the finest photo pixel footprint
    /// on the surface).
    #[arg(long)]
    pub texel_size: Option<f64>,
    /// The scan's units, for the texel size and the GLB's metres: m, cm, mm or in.
    #[arg(long, default_value = "m")]
    pub scan_units: String,
}

impl TextureArgs {
    /// The options when `texture` (`--texture` was given); texture options without it are an
    /// error.
    pub fn wanted(&self, texture: bool) -> Result<Option<(TexturedOptions, GlbOptions)>> {
        if !texture {
            let given = [
                ("--simplify", self.simplify.is_some()),
                ("--max-texels", self.max_texels.is_some()),
                ("--texel-size", self.texel_size.is_some()),
                ("--max-texture-size", self.max_texture_size != 8192),
            ];
            if let Some((flag, _)) = given.iter().find(|(_, g)| *g) {
                return Err(Error::invalid_param(*flag, "needs --texture"));
            }
            return Ok(None);
        }
        self.options().map(Some)
    }

    /// The library's options, checked where they need no mesh.
    pub fn options(&self) -> Result<(TexturedOptions, GlbOptions)> {
        let metres = metres_per_unit(&self.scan_units)?;
        let texel_size = match self.texel_size {
            Some(mm) if !(mm.is_finite() && mm > 0.0) => {
                return Err(Error::invalid_param("--texel-size", format!("{mm} mm is not a positive size")));
            }
            Some(mm) => Some(mm * 1e-3 / metres),
            None => None,
        };
        if self.simplify == Some(0) {
            return Err(Error::invalid_param("--simplify", "must be at least 1 face"));
        }
        let texture = TextureParams {
            texel_size,
            max_texels: self.max_texels,
            max_texture_size: self.max_texture_size,
            ..Default::default()
        };
        texture.validate(0).map_err(|e| match e {
            Error::InvalidParam { name, reason } => {
                Error::invalid_param(format!("--{}", name.replace('_', "-")), reason)
            }
            e => e,
        })?;
        let glb = GlbOptions { metres_per_unit: metres, ..Default::default() };
        Ok((TexturedOptions { texture, simplify_faces: self.simplify, ..Default::default() }, glb))
    }
}
