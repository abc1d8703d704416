//! Transform JSON: `scale`, `rotation` (three rows), `translation`, with
//! x_target = scale * rotation * x_source + translation, plus the registration figures
//! (`rmse`, `fitness`, `iterations`, `stop_reason`) when written by `register` (the registration
//! fills them in, `IcpResult::to_transform_file`: a file format knows no algorithm).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::transform::Similarity;

/// The file's contents. Reading needs only the transform; the figures are optional.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TransformFile {
    /// Which frames the transform maps between (informative).
    #[serde(default = "default_maps")]
    pub maps: String,
    pub scale: f64,
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
    /// The same transform as a row-major 4x4 matrix (written for tools that want one; ignored on read).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matrix: Option<[[f64; 4]; 4]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rmse: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fitness: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iterations: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_reason: Option<String>,
}

fn default_maps() -> String {
    "target_from_source".into()
}

impl TransformFile {
    /// The file for a transform alone.
    pub fn from_similarity(t: &Similarity) -> Self {
        let m = t.to_row_major_4x4();
        TransformFile {
            maps: default_maps(),
            scale: t.scale,
            rotation: t.rotation_rows(),
            translation: [t.translation.x, t.translation.y, t.translation.z],
            matrix: Some(std::array::from_fn(|r| std::array::from_fn(|c| m[4 * r + c]))),
            rmse: None,
            fitness: None,
            iterations: None,
            stop_reason: None,
        }
    }
}

/// Reads a transform; the error names the file and what is wrong.
pub fn read_transform(path: &Path) -> Result<Similarity> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_transform(&text, path)
}

/// [`read_transform`] on the text of the file; `path` is named in errors.
pub fn parse_transform(text: &str, path: &Path) -> Result<Similarity> {
    let file: TransformFile =
        serde_json::from_str(text).map_err(|e| Error::parse(path, format!("not a transform JSON file: {e}")))?;
    Similarity::from_parts_row_major(file.scale, &file.rotation, &file.translation).ok_or_else(|| {
        Error::parse(
            path,
            "the transform is not a similarity: `scale` must be finite and > 0, `rotation` orthonormal with determinant +1 (to 1e-6), `translation` finite",
        )
    })
}

/// Writes the file atomically (temporary file, then rename).
pub fn write_transform(path: &Path, file: &TransformFile) -> Result<()> {
    let text = transform_text(file)?;
    crate::io::atomic::write_atomic(path, |w| {
        use std::io::Write;
        w.write_all(text.as_bytes())
    })
}

/// The text [`write_transform`] writes (pretty JSON and a final newline).
pub fn transform_text(file: &TransformFile) -> Result<String> {
    let text = serde_json::to_string_pretty(file).map_err(|e| Error::invalid_param("transform", e.to_string()))?;
    Ok(text + "\n")
}

#[cfg(test)]
mod tests {
    /// Numbers written in their shortest round-trip form (as Python's `json.dumps` and Rust's
    /// `{:?}` write them) are read back exactly: a start pose one bit off made `register --init`
    /// iterate differently from the same pose given through the C ABI (40 against 31 iterations).
    #[test]
    fn floats_are_read_back_to_the_bit() {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if !v.is_finite() {
                continue;
            }
            let back: f64 = serde_json::from_str(&format!("{v:?}")).unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v:?}");
        }
    }

    use super::*;
    use nalgebra::{Rotation3, Vector3};

    #[test]
    fn round_trip_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.json");
        let t = Similarity::new(
            0.25,
            Rotation3::from_euler_angles(1.0, 2.0, -0.5).into_inner(),
            Vector3::new(1.0, 2.0, 3.0),
        );
        write_transform(&path, &TransformFile::from_similarity(&t)).unwrap();
        let back = read_transform(&path).unwrap();
        assert!((back.rotation - t.rotation).abs().max() < 1e-15);
        assert_eq!(back.scale, 0.25);

        std::fs::write(&path, r#"{"scale": 1, "rotation": [[1,0,0],[0,1,0],[0,0,2]], "translation": [0,0,0]}"#)
            .unwrap();
        let e = read_transform(&path).unwrap_err().to_string();
        assert!(e.contains("t.json") && e.contains("orthonormal"), "{e}");
        std::fs::write(&path, r#"{"scale": 1}"#).unwrap();
        let e = read_transform(&path).unwrap_err().to_string();
        assert!(e.contains("t.json") && e.contains("rotation"), "{e}");
        let e = read_transform(&dir.path().join("missing.json")).unwrap_err().to_string();
        assert!(e.contains("missing.json"), "{e}");
    }
}
