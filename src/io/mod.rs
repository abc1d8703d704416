//! Every file format in one place, each with round-trip tests.

pub mod atomic;
pub mod ply;
pub mod transform_json;
