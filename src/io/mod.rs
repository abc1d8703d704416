//! Every file format in one place, each with round-trip tests.

pub mod atlas_png;
pub mod atomic;
pub mod bundler;
pub mod cameras;
pub mod colmap;
pub mod gltf;
pub mod image_decode;
pub mod image_size;
pub mod mlp;
pub mod obj;
pub mod photo_files;
pub mod ply;
pub mod text;
pub mod textured_mesh;
pub mod transform_json;
