//! Preprocessing: V equalisation, the colour-chart fit, masks, and their failure modes. All data is
//! rendered here from fixed seeds.

mod common;

use std::path::{Path, PathBuf};

use image::{DynamicImage, GrayImage, ImageBuffer, ImageDecoder, Luma, Rgb, RgbImage};

use common::{photofuse, s};
use photofuse::preprocess::color_chart::{self, ColorCorrection, ColorModel, OutputDepth};
use photofuse::preprocess::color_space::{linear_to_srgb, srgb_to_linear};
use photofuse::preprocess::colorchecker;
use photofuse::preprocess::equalize::{self, Background, EqualizeParams};
use photofuse::preprocess::masks::{self, AutoMaskParams, MaskSource};
use photofuse::preprocess::{decode_photo_with_metadata, list_photos};

/// SplitMix64 with Box–Muller normals: a fixed-seed generator for the renders.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
}

fn files_in(dir: &Path) -> Vec<PathBuf> {
    match std::fs::read_dir(dir) {
        Ok(entries) => entries.flatten().map(|e| e.path()).collect(),
        Err(_) => Vec::new(),
    }
}

fn no_progress(_: usize, _: usize) {}

fn value(p: &Rgb<u8>) -> u8 {
    p[0].max(p[1]).max(p[2])
}

/// `levels` distinct V values (a colour ramp of one hue), each on the same number of pixels,
/// shuffled over the image.
fn level_image(w: u32, h: u32, levels: u32, rng: &mut Rng) -> RgbImage {
    let n = (w * h) as usize;
    let mut vals: Vec<u32> = (0..n).map(|i| (i as u32 * levels) / n as u32).collect();
    for i in (1..n).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        vals.swap(i, j);
    }
    // Levels packed in 60..=140 of 255: a dull photo that equalisation must spread.
    let code = |k: u32| 60 + (k * 80) / (levels - 1).max(1);
    RgbImage::from_fn(w, h, |c, r| {
        let v = code(vals[(r * w + c) as usize]) as f64;
        Rgb([v as u8, (v * 0.6).round() as u8, (v * 0.3).round() as u8])
    })
}

fn histogram_of_v(img: &RgbImage, keep: impl Fn(u32, u32) -> bool) -> Vec<usize> {
    let mut hist = vec![0usize; 256];
    for (c, r, p) in img.enumerate_pixels() {
        if keep(c, r) {
            hist[value(p) as usize] += 1;
        }
    }
    hist
}

#[test]
fn equalising_a_few_levels_gives_a_flat_histogram() {
    let mut rng = Rng(1);
    for levels in [4u32, 8, 64] {
        let img = level_image(64, 64, levels, &mut rng);
        let out = equalize::equalize_v(&DynamicImage::ImageRgb8(img.clone()), None).unwrap().to_rgb8();
        let used: Vec<(usize, usize)> =
            histogram_of_v(&out, |_, _| true).into_iter().enumerate().filter(|&(_, c)| c > 0).collect();
        assert_eq!(used.len(), levels as usize, "{levels} levels in, {used:?} out");
        assert!(used.iter().all(|&(_, c)| c == 4096 / levels as usize), "not flat: {used:?}");
        // Spread evenly over the range: MATLAB's rule puts the k-th of L equal levels at output
        // level j = ceil(32 (2k + 1) / L), that is V = (j - 1) / 63.
        for (k, &(v, _)) in used.iter().enumerate() {
            let j = (32.0 * (2 * k + 1) as f64 / levels as f64).ceil();
            let expected = ((j - 1.0) / 63.0 * 255.0).round() as usize;
            assert!(v.abs_diff(expected) <= 1, "{levels} levels: level {k} at {v}, expected {expected}");
        }
        // Hue kept: R : G : B stays 1 : 0.6 : 0.3 to rounding.
        for p in out.pixels().filter(|p| p[0] > 50) {
            assert!((p[1] as f64 / p[0] as f64 - 0.6).abs() < 0.03, "{p:?}");
        }
    }
}

#[test]
fn masked_pixels_are_left_out_of_the_histogram() {
    let mut rng = Rng(2);
    let object = level_image(64, 32, 64, &mut rng);
    // The object in the top half; a large bright uniform backdrop below it.
    let (w, h) = (64u32, 96u32);
    let img = RgbImage::from_fn(w, h, |c, r| if r < 32 { *object.get_pixel(c, r) } else { Rgb([230, 230, 220]) });
    let mask = GrayImage::from_fn(w, h, |_, r| Luma([if r < 32 { 255 } else { 0 }]));
    let dynimg = DynamicImage::ImageRgb8(img.clone());

    let alone = equalize::equalize_v(&DynamicImage::ImageRgb8(object), None).unwrap().to_rgb8();
    let masked = equalize::equalize_v(&dynimg, Some(&mask)).unwrap().to_rgb8();
    for r in 0..32 {
        for c in 0..w {
            assert_eq!(masked.get_pixel(c, r), alone.get_pixel(c, r), "object pixel ({c}, {r})");
        }
    }
    let hist = histogram_of_v(&masked, |_, r| r < 32);
    let used: Vec<usize> = hist.into_iter().filter(|&c| c > 0).collect();
    assert!(used.len() == 64 && used.iter().all(|&c| c == 32), "{used:?}");
    // Without the mask the backdrop dominates and the object's levels are not flat.
    let unmasked = equalize::equalize_v(&dynimg, None).unwrap().to_rgb8();
    assert_ne!(histogram_of_v(&unmasked, |_, r| r < 32), histogram_of_v(&masked, |_, r| r < 32));
    // The background: the same mapping by default (V 230 is above every object level, so 1.0),
    // unchanged with Background::Keep.
    assert_eq!(value(masked.get_pixel(0, 50)), 255);
    let params = EqualizeParams { background: Background::Keep, ..Default::default() };
    let kept = equalize::equalize_v_with(&dynimg, Some(&mask), &params).unwrap().to_rgb8();
    assert_eq!(*kept.get_pixel(0, 50), Rgb([230, 230, 220]));
    assert_eq!(kept.get_pixel(3, 3), masked.get_pixel(3, 3));
}

#[test]
fn sixteen_bit_stays_sixteen_bit() {
    let mut rng = Rng(3);
    let (w, h) = (40u32, 30u32);
    let img: ImageBuffer<Rgb<u16>, Vec<u16>> = ImageBuffer::from_fn(w, h, |_, _| {
        let v = 10_000.0 + 30_000.0 * rng.uniform();
        Rgb([v.round() as u16, (v * 0.5123).round() as u16, (v * 0.2511).round() as u16])
    });
    let out = equalize::equalize_v(&DynamicImage::ImageRgb16(img.clone()), None).unwrap();
    let DynamicImage::ImageRgb16(out) = out else { panic!("not 16-bit: {:?}", out.color()) };
    let mut values = std::collections::BTreeSet::new();
    for (a, b) in img.pixels().zip(out.pixels()) {
        values.insert(b[0]);
        if b[0] < 5000 {
            continue; // the darkest bin maps to black, where ratios mean nothing
        }
        // The colour keeps 16-bit precision: the ratios are those of the input.
        assert!((b[1] as f64 / b[0] as f64 - a[1] as f64 / a[0] as f64).abs() < 2e-4, "{a:?} -> {b:?}");
        assert!((b[2] as f64 / b[0] as f64 - a[2] as f64 / a[0] as f64).abs() < 2e-4, "{a:?} -> {b:?}");
    }
    // V is one of the 64 output levels j/63, at 16-bit precision.
    assert!(values.len() > 40 && values.len() <= 64, "{} levels", values.len());
    for v in values {
        let j = (v as f64 / 65535.0 * 63.0).round();
        assert_eq!(v, (j / 63.0 * 65535.0).round() as u16);
    }
}

#[test]
fn equalize_folder_keeps_names_formats_and_exif() {
    let dir = tempfile::tempdir().unwrap();
    let (images, out) = (dir.path().join("images"), dir.path().join("out"));
    std::fs::create_dir(&images).unwrap();
    let mut rng = Rng(4);
    let img = level_image(48, 32, 16, &mut rng);
    // A JPEG with an EXIF block (a minimal little-endian TIFF header with no entries).
    let exif = vec![b'I', b'I', 42, 0, 8, 0, 0, 0, 0, 0, 0, 0, 0, 0];
    {
        use image::ImageEncoder;
        let mut bytes = Vec::new();
        let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, 95);
        enc.set_exif_metadata(exif.clone()).unwrap();
        enc.write_image(img.as_raw(), 48, 32, image::ExtendedColorType::Rgb8).unwrap();
        std::fs::write(images.join("b.jpg"), bytes).unwrap();
    }
    let sixteen: ImageBuffer<Rgb<u16>, Vec<u16>> =
        ImageBuffer::from_fn(48, 32, |c, r| Rgb([(c * 1000 + r * 300) as u16, 2000, (r * 900) as u16]));
    sixteen.save(images.join("a.png")).unwrap();
    let photos = list_photos(&images).unwrap();
    let written = equalize::equalize_folder(&photos, None, &out, &EqualizeParams::default(), &no_progress).unwrap();
    assert_eq!(written, vec![out.join("a.png"), out.join("b.jpg")]);
    assert_eq!(files_in(&out).len(), 2, "only the outputs: {:?}", files_in(&out));
    let (a, _) = decode_photo_with_metadata(&written[0]).unwrap();
    assert!(matches!(a, DynamicImage::ImageRgb16(_)), "{:?}", a.color());
    let (b, meta) = decode_photo_with_metadata(&written[1]).unwrap();
    assert_eq!((b.width(), b.height()), (48, 32));
    assert_eq!(meta.exif.as_deref(), Some(exif.as_slice()), "EXIF not carried over");
    // The photos are not touched.
    assert_eq!(files_in(&images).len(), 2);
}

// ---------------------------------------------------------------------------------------------
// Colour chart

/// A camera's response in linear RGB: `camera = M · scene + t`.
const CAMERA: [[f64; 4]; 3] = [[0.78, 0.16, 0.02, 0.010], [0.06, 0.70, 0.12, 0.008], [0.03, 0.14, 0.52, 0.015]];

const PATCH: u32 = 36;
const GAP: u32 = 12;

/// A photo of the chart: 6 x 4 patches from the reference values through `camera`, 8-bit sRGB
/// with Gaussian noise of `noise` code values, on a dark surround; and its patch boxes (inset).
fn render_chart(camera: &[[f64; 4]; 3], noise: f64, seed: u64) -> (RgbImage, String) {
    let mut rng = Rng(seed);
    let refs = colorchecker::linear_srgb();
    let (w, h) = (GAP + 6 * (PATCH + GAP) + 20, GAP + 4 * (PATCH + GAP) + 10);
    let mut img = RgbImage::from_pixel(w, h, Rgb([30, 30, 32]));
    let mut boxes = Vec::new();
    for (i, scene) in refs.iter().enumerate() {
        let (col, row) = ((i % 6) as u32, (i / 6) as u32);
        let (x0, y0) = (GAP + col * (PATCH + GAP), GAP + row * (PATCH + GAP));
        let cam = camera.map(|m| m[0] * scene[0] + m[1] * scene[1] + m[2] * scene[2] + m[3]);
        for y in y0..y0 + PATCH {
            for x in x0..x0 + PATCH {
                let px = cam.map(|c| {
                    let code = linear_to_srgb(c.clamp(0.0, 1.0)) * 255.0 + noise * rng.normal();
                    code.round().clamp(0.0, 255.0) as u8
                });
                img.put_pixel(x, y, Rgb(px));
            }
        }
        boxes.push(format!("[{}, {}, {}, {}]", x0 + 4, y0 + 4, PATCH - 8, PATCH - 8));
    }
    (img, format!("{{\"patches\": [{}]}}", boxes.join(", ")))
}

#[test]
fn chart_fit_recovers_a_camera_transform() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, patches) = (dir.path().join("chart.png"), dir.path().join("patches.json"));
    // A 3x3 fit of a camera without an offset; a 3x4 fit of one with an offset (flare).
    let no_offset = CAMERA.map(|r| [r[0], r[1], r[2], 0.0]);
    for (camera, model) in [(no_offset, ColorModel::Matrix3x3), (CAMERA, ColorModel::Affine3x4)] {
        let (img, json) = render_chart(&camera, 1.5, 11);
        img.save(&photo).unwrap();
        std::fs::write(&patches, &json).unwrap();
        let fit = color_chart::calibrate(&photo, &patches, model).unwrap();
        eprintln!(
            "{model:?}: ΔE00 before mean {:.2} max {:.2}, after mean {:.3} max {:.3}",
            fit.before.mean, fit.before.max, fit.after.mean, fit.after.max
        );
        assert!(fit.before.mean > 5.0, "the camera transform should be visible: {:?}", fit.before);
        assert!(fit.after.mean < 1.0, "{model:?}: {:?}", fit.after);
        assert!(fit.warnings.is_empty(), "{:?}", fit.warnings);
    }
    // The 3x4 model recovers the inverse of the camera.
    let fit = color_chart::calibrate(&photo, &patches, ColorModel::Affine3x4).unwrap();
    let scene = [0.3, 0.5, 0.2];
    let cam = CAMERA.map(|m| m[0] * scene[0] + m[1] * scene[1] + m[2] * scene[2] + m[3]);
    let back = fit.correction.apply(cam);
    for k in 0..3 {
        assert!((back[k] - scene[k]).abs() < 0.01, "{back:?} vs {scene:?}");
    }
}

#[test]
fn corrected_photos_measure_close_to_the_references() {
    let dir = tempfile::tempdir().unwrap();
    let (img, json) = render_chart(&CAMERA, 1.0, 12);
    let (photos, out) = (dir.path().join("photos"), dir.path().join("out"));
    std::fs::create_dir(&photos).unwrap();
    let photo = photos.join("chart.jpg");
    DynamicImage::ImageRgb8(img.clone()).save(photos.join("chart.png")).unwrap();
    // A JPEG too, to check its 16-bit output becomes a PNG.
    DynamicImage::ImageRgb8(img).save(&photo).unwrap();
    let layout = color_chart::parse_layout(&json, Path::new("patches.json")).unwrap();
    let fit = color_chart::fit_chart(
        &color_chart::measure_patches(
            &photofuse::preprocess::decode_photo(&photos.join("chart.png")).unwrap(),
            &layout,
        )
        .unwrap(),
        &layout.reference_lab,
        ColorModel::Affine3x4,
    )
    .unwrap();
    let only_png = vec![photos.join("chart.png")];
    let written =
        color_chart::correct_folder(&only_png, &fit.correction, &out, OutputDepth::SameAsInput, &no_progress).unwrap();
    let corrected = photofuse::preprocess::decode_photo(&written[0]).unwrap();
    assert!(matches!(corrected, DynamicImage::ImageRgb8(_)));
    let again = color_chart::fit_chart(
        &color_chart::measure_patches(&corrected, &layout).unwrap(),
        &layout.reference_lab,
        ColorModel::Matrix3x3,
    )
    .unwrap();
    eprintln!("corrected photo: ΔE00 before refit mean {:.3} max {:.3}", again.before.mean, again.before.max);
    assert!(again.before.mean < 1.0, "{:?}", again.before);

    let out16 = dir.path().join("out16");
    let written =
        color_chart::correct_folder(&[photo], &fit.correction, &out16, OutputDepth::Sixteen, &no_progress).unwrap();
    assert_eq!(written, vec![out16.join("chart.png")]);
    assert!(matches!(photofuse::preprocess::decode_photo(&written[0]).unwrap(), DynamicImage::ImageRgb16(_)));
}

#[test]
fn bad_patch_files_name_the_file_and_the_patch() {
    let dir = tempfile::tempdir().unwrap();
    let (img, json) = render_chart(&CAMERA, 0.0, 13);
    let photo = dir.path().join("chart.png");
    img.save(&photo).unwrap();
    let patches = dir.path().join("patches.json");

    // 23 patches.
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let mut boxes = v["patches"].as_array().unwrap().clone();
    boxes.pop();
    std::fs::write(&patches, serde_json::json!({ "patches": boxes }).to_string()).unwrap();
    let err = color_chart::calibrate(&photo, &patches, ColorModel::Matrix3x3).unwrap_err().to_string();
    assert!(err.contains("patches.json") && err.contains("23"), "{err}");

    // A box outside the image.
    let mut boxes = v["patches"].as_array().unwrap().clone();
    boxes[9] = serde_json::json!([img.width() - 5, 10, 20, 20]);
    std::fs::write(&patches, serde_json::json!({ "patches": boxes }).to_string()).unwrap();
    let err = color_chart::calibrate(&photo, &patches, ColorModel::Matrix3x3).unwrap_err().to_string();
    assert!(err.contains("patches.json") && err.contains("patch 10 (purple)") && err.contains("outside"), "{err}");

    // Through the CLI: a failure before --apply-to writes nothing.
    let out = dir.path().join("out");
    let (ok, _, stderr) = photofuse(&[
        "preprocess",
        "chart",
        "--quiet",
        "--photo",
        s(&photo),
        "--patches",
        s(&patches),
        "--apply-to",
        s(dir.path()),
        "--out",
        s(&out),
    ]);
    assert!(!ok && stderr.contains("patch 10 (purple)"), "{stderr}");
    assert!(files_in(&out).is_empty());
}

#[test]
fn chart_cli_prints_delta_e_and_corrects_a_folder() {
    let dir = tempfile::tempdir().unwrap();
    let (img, json) = render_chart(&CAMERA, 1.0, 14);
    let (photos, out) = (dir.path().join("photos"), dir.path().join("out"));
    std::fs::create_dir(&photos).unwrap();
    img.save(photos.join("chart.png")).unwrap();
    img.save(photos.join("other.tif")).unwrap();
    let patches = dir.path().join("patches.json");
    std::fs::write(&patches, json).unwrap();
    let report = dir.path().join("fit.json");
    let (ok, stdout, stderr) = photofuse(&[
        "preprocess",
        "chart",
        "--quiet",
        "--photo",
        s(&photos.join("chart.png")),
        "--patches",
        s(&patches),
        "--model",
        "3x4",
        "--apply-to",
        s(&photos),
        "--out",
        s(&out),
        "--depth16",
        "--report",
        s(&report),
    ]);
    assert!(ok, "{stderr}");
    let line = stdout.lines().find(|l| l.starts_with("ΔE00 mean")).expect(&stdout);
    let nums: Vec<f64> = line.split_whitespace().filter_map(|t| t.trim_end_matches(';').parse().ok()).collect();
    assert!(nums.len() == 4 && nums[0] > 5.0 && nums[2] < 1.0, "{line}");
    assert!(stdout.contains("corrected 2 photos"), "{stdout}");
    let mut names: Vec<String> =
        files_in(&out).iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names, ["chart.png", "other.tif"]);
    let fit: color_chart::ChartFit = serde_json::from_str(&std::fs::read_to_string(report).unwrap()).unwrap();
    assert_eq!(fit.correction.model, ColorModel::Affine3x4);
    assert!(matches!(
        photofuse::preprocess::decode_photo(&out.join("other.tif")).unwrap(),
        DynamicImage::ImageRgb16(_)
    ));
    let _ = ColorCorrection::identity();
}

// ---------------------------------------------------------------------------------------------
// Masks

/// A vase-like object on a plain backdrop with a lighting gradient, a soft shadow, sensor noise
/// and anti-aliased edges; returns the photo and the true mask (pixel centre inside the object).
fn render_object(w: u32, h: u32, backdrop: [f64; 3], seed: u64) -> (RgbImage, GrayImage) {
    let mut rng = Rng(seed);
    let (cx, cy) = (w as f64 * (0.45 + 0.1 * rng.uniform()), h as f64 * 0.55);
    let s = h as f64 * (0.8 + 0.1 * rng.uniform());
    let inside = |x: f64, y: f64| {
        let (u, v) = ((x - cx) / s, (y - cy) / s);
        let body = (u / 0.22).powi(2) + (v / 0.2).powi(2) <= 1.0;
        let neck = u.abs() <= 0.07 && (-0.38..=0.0).contains(&v);
        let lip = (u / 0.12).powi(2) + ((v + 0.38) / 0.03).powi(2) <= 1.0;
        let foot = u.abs() <= 0.12 && (0.15..=0.25).contains(&v);
        let handle = {
            let d = ((u - 0.2).powi(2) + (v + 0.1).powi(2)).sqrt();
            (0.07..=0.1).contains(&d) && u > 0.2
        };
        body || neck || lip || foot || handle
    };
    // The object's own colours: bands of glaze, one of them close in hue to the backdrop.
    let bands = [[0.55, 0.25, 0.12], [0.15, 0.22, 0.45], [0.6, 0.55, 0.35], [0.08, 0.08, 0.07]];
    let object_colour = |x: f64, y: f64| {
        let band = (((y - cy) / s + 0.5) * 9.0).floor().rem_euclid(4.0) as usize;
        let shade = 0.55 + 0.45 * (1.0 - ((x - cx) / (0.25 * s)).powi(2)).max(0.0).sqrt();
        bands[band].map(|c| c * shade)
    };
    let floor_y = cy + 0.25 * s;
    let mut img = RgbImage::new(w, h);
    let mut truth = GrayImage::new(w, h);
    const SS: usize = 4;
    for r in 0..h {
        for c in 0..w {
            let mut acc = [0.0f64; 3];
            for sy in 0..SS {
                for sx in 0..SS {
                    let (x, y) = (c as f64 + (sx as f64 + 0.5) / SS as f64, r as f64 + (sy as f64 + 0.5) / SS as f64);
                    let col = if inside(x, y) {
                        object_colour(x, y)
                    } else {
                        // Vignetting-like gradient and a soft shadow on the floor to the right.
                        let grad = 1.0 - 0.12 * ((x / w as f64 - 0.5).powi(2) + (y / h as f64 - 0.5).powi(2));
                        let dy = (y - floor_y) / (0.04 * s);
                        let dx = (x - cx - 0.12 * s) / (0.3 * s);
                        let shadow = 1.0 - 0.25 * (-(dx * dx + dy * dy)).exp();
                        backdrop.map(|b| b * grad * shadow)
                    };
                    for k in 0..3 {
                        acc[k] += col[k] / (SS * SS) as f64;
                    }
                }
            }
            let px = acc.map(|a| (linear_to_srgb(a) * 255.0 + 1.5 * rng.normal()).round().clamp(0.0, 255.0) as u8);
            img.put_pixel(c, r, Rgb(px));
            truth.put_pixel(c, r, Luma([if inside(c as f64 + 0.5, r as f64 + 0.5) { 255 } else { 0 }]));
        }
    }
    (img, truth)
}

const BACKDROPS: [(&str, [f64; 3]); 3] =
    [("white", [0.85, 0.85, 0.83]), ("black", [0.012, 0.012, 0.013]), ("blue", [0.05, 0.12, 0.45])];

/// `img` through a JPEG encoder at `quality` (4:2:0 chroma, block artefacts), decoded again.
fn through_jpeg(img: &RgbImage, quality: u8) -> RgbImage {
    let mut bytes = Vec::new();
    let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality);
    DynamicImage::ImageRgb8(img.clone()).write_with_encoder(enc).unwrap();
    image::load_from_memory(&bytes).unwrap().to_rgb8()
}

#[test]
fn automatic_masks_match_rendered_objects() {
    let mut ious = Vec::new();
    for (k, (name, backdrop)) in BACKDROPS.iter().enumerate() {
        for (w, h, seed) in [(640, 480, 20 + k as u64), (480, 360, 40 + k as u64)] {
            let (exact, truth) = render_object(w, h, *backdrop, seed);
            for (form, img) in
                [("png", exact.clone()), ("jpeg90", through_jpeg(&exact, 90)), ("jpeg75", through_jpeg(&exact, 75))]
            {
                let auto = masks::auto_mask(&DynamicImage::ImageRgb8(img.clone()), &AutoMaskParams::default()).unwrap();
                let iou = masks::mask_iou(&auto.mask, &truth).unwrap();
                eprintln!(
                    "{name} backdrop {w}x{h} {form}: IoU {iou:.4} (threshold ΔE {:.2}: Otsu {:.2}, noise floor {:.2}; \
                     object {:.1} %)",
                    auto.threshold,
                    auto.otsu_threshold,
                    auto.noise_threshold,
                    100.0 * auto.object_fraction
                );
                // PF_DUMP=dir writes the renders and masks there, to look at.
                if let Ok(dir) = std::env::var("PF_DUMP") {
                    img.save(format!("{dir}/{name}_{w}_{form}.png")).unwrap();
                    auto.mask.save(format!("{dir}/{name}_{w}_{form}_auto.png")).unwrap();
                }
                ious.push(iou);
            }
        }
    }
    let mean = ious.iter().sum::<f64>() / ious.len() as f64;
    let min = ious.iter().cloned().fold(1.0, f64::min);
    eprintln!("automatic masks: IoU mean {mean:.4}, min {min:.4} over {} renders", ious.len());
    assert!(ious.iter().all(|&i| i > 0.95), "{ious:?}");
}

#[test]
fn automatic_masks_do_not_depend_on_the_thread_count() {
    let (img, _) = render_object(200, 150, BACKDROPS[0].1, 30);
    let img = DynamicImage::ImageRgb8(img);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let m = masks::auto_mask(&img, &AutoMaskParams::default()).unwrap();
            let e = equalize::equalize_v(&img, Some(&m.mask)).unwrap();
            (m.mask, m.threshold.to_bits(), e.to_rgb8())
        })
    };
    assert!(run(1) == run(3));
}

#[test]
fn masks_cli_writes_auto_masks_and_reports_iou() {
    let dir = tempfile::tempdir().unwrap();
    let (images, truth, out) = (dir.path().join("images"), dir.path().join("truth"), dir.path().join("out"));
    std::fs::create_dir(&images).unwrap();
    std::fs::create_dir(&truth).unwrap();
    for (k, (_, backdrop)) in BACKDROPS.iter().enumerate() {
        let (img, t) = render_object(480, 360, *backdrop, 40 + k as u64);
        img.save(images.join(format!("IMG_{k}.jpg"))).unwrap();
        t.save(truth.join(format!("IMG_{k}.png"))).unwrap();
    }
    let (ok, stdout, stderr) = photofuse(&[
        "preprocess",
        "masks",
        "--quiet",
        "--images",
        s(&images),
        "--out",
        s(&out),
        "--auto",
        "--compare",
        s(&truth),
    ]);
    assert!(ok, "{stderr}");
    assert_eq!(files_in(&out).len(), 3);
    let line = stdout.lines().find(|l| l.starts_with("IoU mean")).expect(&stdout);
    let min: f64 = line.split_whitespace().nth(4).unwrap().parse().unwrap();
    assert!(min > 0.95, "{stdout}");

    // The user's masks: checked and rewritten under the photos' stems.
    let out2 = dir.path().join("out2");
    let (ok, _, stderr) =
        photofuse(&["preprocess", "masks", "--quiet", "--images", s(&images), "--out", s(&out2), "--from", s(&truth)]);
    assert!(ok, "{stderr}");
    assert_eq!(masks::iou_against(&files_in(&out2), &truth).unwrap(), vec![1.0; 3]);
}

// ---------------------------------------------------------------------------------------------
// Bad input: clear errors, nothing written

#[test]
fn a_folder_without_photos_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let (images, out) = (dir.path().join("empty"), dir.path().join("out"));
    std::fs::create_dir(&images).unwrap();
    std::fs::write(images.join("notes.txt"), "not a photo").unwrap();
    for sub in [&["equalize"][..], &["masks", "--auto"][..]] {
        let mut args = vec!["preprocess"];
        args.extend_from_slice(sub);
        args.extend_from_slice(&["--quiet", "--images", s(&images), "--out", s(&out)]);
        let (ok, _, stderr) = photofuse(&args);
        assert!(!ok && stderr.contains(s(&images)) && stderr.contains("no photos"), "{stderr}");
        assert!(files_in(&out).is_empty());
    }
}

#[test]
fn a_missing_or_broken_photo_leaves_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let (images, out) = (dir.path().join("images"), dir.path().join("out"));
    std::fs::create_dir(&images).unwrap();
    let mut rng = Rng(50);
    for name in ["a.png", "c.png", "d.png"] {
        level_image(16, 16, 8, &mut rng).save(images.join(name)).unwrap();
    }
    std::fs::write(images.join("b.png"), b"\x89PNG\r\n\x1a\n truncated").unwrap();
    let mut photos = list_photos(&images).unwrap();
    let params = EqualizeParams::default();
    let err = equalize::equalize_folder(&photos, None, &out, &params, &no_progress).unwrap_err().to_string();
    assert!(err.contains("b.png"), "{err}");
    assert!(files_in(&out).is_empty(), "{:?}", files_in(&out));

    photos[1] = images.join("missing.png");
    let err = equalize::equalize_folder(&photos, None, &out, &params, &no_progress).unwrap_err().to_string();
    assert!(err.contains("missing.png"), "{err}");
    assert!(files_in(&out).is_empty(), "{:?}", files_in(&out));
    let err =
        color_chart::correct_folder(&photos, &ColorCorrection::identity(), &out, OutputDepth::Sixteen, &no_progress)
            .unwrap_err()
            .to_string();
    assert!(err.contains("missing.png"), "{err}");
    assert!(files_in(&out).is_empty(), "{:?}", files_in(&out));

    // An output folder that already holds files keeps them, and only them.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    photos[1] = images.join("b.png");
    assert!(equalize::equalize_folder(&photos, None, &out, &params, &no_progress).is_err());
    assert_eq!(files_in(&out), vec![out.join("keep.txt")]);
}

#[test]
fn masks_of_the_wrong_size_or_missing_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let (images, mask_dir, out) = (dir.path().join("images"), dir.path().join("masks"), dir.path().join("out"));
    std::fs::create_dir(&images).unwrap();
    std::fs::create_dir(&mask_dir).unwrap();
    let mut rng = Rng(60);
    for name in ["p1", "p2"] {
        level_image(32, 24, 8, &mut rng).save(images.join(format!("{name}.jpg"))).unwrap();
    }
    GrayImage::from_pixel(32, 24, Luma([255])).save(mask_dir.join("p1.png")).unwrap();
    GrayImage::from_pixel(24, 32, Luma([255])).save(mask_dir.join("p2.png")).unwrap();
    let photos = list_photos(&images).unwrap();
    let params = EqualizeParams::default();
    let err = equalize::equalize_folder(&photos, Some(&mask_dir), &out, &params, &no_progress).unwrap_err().to_string();
    assert!(err.contains("p2.png") && err.contains("24x32") && err.contains("32x24"), "{err}");
    assert!(files_in(&out).is_empty());
    let err =
        masks::masks_folder(&photos, &MaskSource::User(mask_dir.clone()), &out, &no_progress).unwrap_err().to_string();
    assert!(err.contains("p2.png"), "{err}");
    assert!(files_in(&out).is_empty());

    // An all-black mask: no object to build the histogram of.
    GrayImage::new(32, 24).save(mask_dir.join("p2.png")).unwrap();
    let err = equalize::equalize_folder(&photos, Some(&mask_dir), &out, &params, &no_progress).unwrap_err().to_string();
    assert!(err.contains("p2.png") && err.contains("no object"), "{err}");
    assert!(files_in(&out).is_empty());

    // No mask for a photo.
    std::fs::remove_file(mask_dir.join("p2.png")).unwrap();
    let (ok, _, stderr) = photofuse(&[
        "preprocess",
        "equalize",
        "--quiet",
        "--images",
        s(&images),
        "--masks",
        s(&mask_dir),
        "--out",
        s(&out),
    ]);
    assert!(!ok && stderr.contains("p2.jpg") && stderr.contains("no mask"), "{stderr}");
    assert!(files_in(&out).is_empty());
}

#[test]
fn the_srgb_curve_round_trips_8_bit_codes() {
    for v in 0..=255u32 {
        let c = v as f64 / 255.0;
        assert_eq!((linear_to_srgb(srgb_to_linear(c)) * 255.0).round() as u32, v);
    }
}

#[test]
fn a_grey_image_decoder_reports_its_colour_type() {
    // Guards the 16-bit detection of `correct_folder`, which reads only the header.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("g.png");
    ImageBuffer::<Luma<u16>, Vec<u16>>::from_pixel(4, 4, Luma([40000])).save(&p).unwrap();
    let dec = image::ImageReader::open(&p).unwrap().with_guessed_format().unwrap().into_decoder().unwrap();
    assert_eq!(dec.color_type(), image::ColorType::L16);
    let out = dir.path().join("out");
    let written =
        color_chart::correct_folder(&[p], &ColorCorrection::identity(), &out, OutputDepth::SameAsInput, &no_progress)
            .unwrap();
    let img = photofuse::preprocess::decode_photo(&written[0]).unwrap();
    let DynamicImage::ImageRgb16(img) = img else { panic!("{:?}", img.color()) };
    let p = img.get_pixel(0, 0);
    assert!(p[0] == p[1] && p[1] == p[2] && p[0].abs_diff(40000) <= 1, "{p:?}");
}
