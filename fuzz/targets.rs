//! The bodies of the fuzz targets, one function per reader, each taking the fuzzer's bytes.
//!
//! Shared by the libFuzzer binaries in `fuzz/fuzz_targets/` (nightly, `cargo +nightly fuzz run
//! <name>`) and by `tests/fuzz_corpus_replay.rs`, which runs every function over every file in
//! `fuzz/corpus/<name>/` and `fuzz/regressions/<name>/` on stable, so that `.ci/run` replays the
//! corpora without fuzzing. A target passes when it returns: errors are fine, panics, hangs and
//! huge allocations are not. `seeds()` gives the files the seed corpora are made from.
//!
//! Inputs made of several files (Bundler `.out` + list, a COLMAP model's three files) are
//! length-prefixed: a little-endian `u16` length per file but the last, then the files one after
//! the other (see [`split`]).

#![allow(dead_code)]

use std::io::Cursor;
use std::path::Path;

use photofuse::io::{bundler, colmap, image_size, mlp, ply, transform_json};
use photofuse::preprocess::color_chart;
use photofuse::projection::photo;

/// A target: the fuzzer's bytes in, whether the reader accepted them out.
pub type Target = fn(&[u8]) -> bool;

/// Every target, by name (the name of its binary and corpus folder).
pub const TARGETS: &[(&str, Target)] = &[
    ("ply", ply),
    ("ply_structured", ply_structured),
    ("bundler", bundler),
    ("colmap_text", colmap_text),
    ("colmap_bin", colmap_bin),
    ("mlp", mlp),
    ("transform_json", transform_json),
    ("chart_layout", chart_layout),
    ("photo", photo),
];

/// Raw bytes as a PLY file.
pub fn ply(data: &[u8]) -> bool {
    ply::parse_ply(data, Path::new("fuzz.ply")).is_ok()
}

/// A valid PLY header built from the first bytes (format, elements, properties of any type,
/// list properties), then a body: the remaining bytes as they are for the binary formats, or
/// turned into number tokens for ascii. Reaches the data parsers far more often than raw bytes.
pub fn ply_structured(data: &[u8]) -> bool {
    ply::parse_ply(&structured_ply(data), Path::new("fuzz.ply")).is_ok()
}

/// The PLY file [`ply_structured`] parses.
pub fn structured_ply(data: &[u8]) -> Vec<u8> {
    const FORMATS: [&str; 3] = ["ascii", "binary_little_endian", "binary_big_endian"];
    const TYPES: [&str; 16] = [
        "char", "uchar", "short", "ushort", "int", "uint", "float", "double", "int8", "uint8", "int16", "uint16",
        "int32", "uint32", "float32", "float64",
    ];
    const ELEMENTS: [&str; 4] = ["vertex", "face", "range_grid", "edge"];
    const VERTEX_PROPS: [&str; 13] =
        ["x", "y", "z", "nx", "ny", "nz", "red", "green", "blue", "alpha", "quality", "scalar_a", "x"];
    const FACE_PROPS: [&str; 4] = ["vertex_indices", "vertex_index", "flags", "texcoord"];
    let mut r = ByteReader(data);
    let format = FORMATS[r.byte() as usize % 3];
    let mut h = format!("ply\nformat {format} 1.0\ncomment fuzz\n");
    if r.byte() % 4 == 0 {
        h.push_str("obj_info num_cols 2\n");
    }
    let n_elements = 1 + r.byte() % 3;
    for e in 0..n_elements {
        let name = if e == 0 { "vertex" } else { ELEMENTS[r.byte() as usize % ELEMENTS.len()] };
        let count = match r.byte() {
            255 => u32::from_le_bytes([r.byte(), r.byte(), r.byte(), r.byte()]) as u64,
            c => (c % 16) as u64,
        };
        h.push_str(&format!("element {name} {count}\n"));
        let n_props = if name == "vertex" { 3 + r.byte() % 8 } else { r.byte() % 4 };
        for p in 0..n_props {
            let ty = TYPES[r.byte() as usize % TYPES.len()];
            if name == "vertex" {
                let prop = if p < 3 { VERTEX_PROPS[p as usize] } else { VERTEX_PROPS[r.byte() as usize % 13] };
                h.push_str(&format!("property {ty} {prop}\n"));
            } else if r.byte() % 4 != 0 {
                let count_ty = TYPES[r.byte() as usize % TYPES.len()];
                let prop = FACE_PROPS[r.byte() as usize % FACE_PROPS.len()];
                h.push_str(&format!("property list {count_ty} {ty} {prop}\n"));
            } else {
                h.push_str(&format!("property {ty} s{p}\n"));
            }
        }
    }
    h.push_str("end_header\n");
    let mut out = h.into_bytes();
    let body = r.rest();
    if format == "ascii" {
        for &b in body {
            match b % 16 {
                0 => out.push(b'\n'),
                1 => out.extend_from_slice(b" nan"),
                2 => out.extend_from_slice(b" 0,5"),
                3 => out.extend_from_slice(b" 1e40"),
                _ => out.extend_from_slice(format!(" {}", (b as i8) as i32 / 4).as_bytes()),
            }
        }
        out.push(b'\n');
    } else {
        out.extend_from_slice(body);
    }
    out
}

/// A Bundler `.out` file and its image list; every listed image is 640 × 480.
pub fn bundler(data: &[u8]) -> bool {
    let [out, list] = split::<2>(data);
    let n = std::str::from_utf8(list).map(bundler::list_len).unwrap_or(0);
    let sizes = vec![(640, 480); n];
    bundler::parse_bundler(out, Path::new("fuzz/bundle.out"), list, Path::new("fuzz/list.txt"), Some(&sizes)).is_ok()
}

/// A COLMAP text model: cameras.txt, images.txt, points3D.txt (absent when empty).
pub fn colmap_text(data: &[u8]) -> bool {
    colmap_model(data, colmap::ColmapFormat::Text)
}

/// A COLMAP binary model: cameras.bin, images.bin, points3D.bin (absent when empty).
pub fn colmap_bin(data: &[u8]) -> bool {
    colmap_model(data, colmap::ColmapFormat::Binary)
}

fn colmap_model(data: &[u8], format: colmap::ColmapFormat) -> bool {
    let [cameras, images, points] = split::<3>(data);
    let points = (!points.is_empty()).then_some(points);
    colmap::parse_colmap(cameras, images, points, format, Path::new("fuzz/sparse")).is_ok()
}

/// A MeshLab project (`.mlp`, text or BinaryData attributes).
pub fn mlp(data: &[u8]) -> bool {
    mlp::parse_mlp(data, Path::new("fuzz/project.mlp")).is_ok()
}

/// A transform JSON file (`read_transform` refuses non-UTF-8 before parsing).
pub fn transform_json(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else { return false };
    transform_json::parse_transform(text, Path::new("fuzz/transform.json")).is_ok()
}

/// A colour-chart patch file, then its patches measured on a 32 × 24 photo (regions anywhere,
/// of any size).
pub fn chart_layout(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else { return false };
    let Ok(layout) = color_chart::parse_layout(text, Path::new("fuzz/patches.json")) else { return false };
    let img = image::RgbImage::from_fn(32, 24, |x, y| image::Rgb([(x * 8) as u8, (y * 10) as u8, 128]));
    color_chart::measure_patches(&image::DynamicImage::ImageRgb8(img), &layout).is_ok()
}

/// A photo or mask file (PNG, JPEG, TIFF) decoded as colour projection and preprocessing decode
/// it, and its size sniffed from the header as the Bundler reader does.
pub fn photo(data: &[u8]) -> bool {
    let path = Path::new("fuzz/photo");
    let image = photo::PhotoImage::parse(data, path).is_ok();
    let mask = photo::parse_mask(data, path).is_ok();
    let with_metadata = photofuse::preprocess::parse_photo_with_metadata(data, path).is_ok();
    let size = image_size::sniff_image_size(&mut Cursor::new(data));
    image && mask && with_metadata && matches!(size, Ok(Some(_)))
}

/// Splits `data` into `N` files: a little-endian `u16` length for each but the last (clamped to
/// what is left), then the files; missing bytes make empty files.
pub fn split<const N: usize>(data: &[u8]) -> [&[u8]; N] {
    let mut r = ByteReader(data);
    let mut lens = [0usize; N];
    for len in lens.iter_mut().take(N - 1) {
        *len = u16::from_le_bytes([r.byte(), r.byte()]) as usize;
    }
    let mut rest = r.rest();
    let mut out = [&[][..]; N];
    for (i, part) in out.iter_mut().enumerate() {
        let n = if i == N - 1 { rest.len() } else { lens[i].min(rest.len()) };
        let (a, b) = rest.split_at(n);
        *part = a;
        rest = b;
    }
    out
}

/// The inverse of [`split`]: the input that splits into `files`.
pub fn join(files: &[&[u8]]) -> Vec<u8> {
    let mut out = Vec::new();
    for f in &files[..files.len() - 1] {
        out.extend_from_slice(&(f.len() as u16).to_le_bytes());
    }
    for f in files {
        out.extend_from_slice(f);
    }
    out
}

/// Bytes read one at a time, zero once exhausted.
struct ByteReader<'a>(&'a [u8]);

impl<'a> ByteReader<'a> {
    fn byte(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }

    fn rest(self) -> &'a [u8] {
        self.0
    }
}
