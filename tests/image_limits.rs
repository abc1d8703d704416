//! A photo or mask whose header claims 60 000 × 60 000 pixels (10 GB decoded) is refused from
//! its header, with the figure, by every path that decodes images (colour projection, masks,
//! preprocessing with and without metadata, the C ABI), before a buffer of that size exists.
//! Before `io::image_decode`, the preprocessing path with metadata (`equalize`, chart
//! correction) skipped the `image` crate's allocation limit and asked for the whole buffer.

use std::ffi::CString;
use std::path::Path;

use photofuse::preprocess;
use photofuse::projection::photo::{self, PhotoImage};

/// A PNG (signature, IHDR, an empty IDAT, IEND, CRCs right) claiming `w` x `h` 8-bit RGB: 57
/// bytes whose header asks for w * h * 3 bytes of pixels.
fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]);
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend(13u32.to_be_bytes());
    png.extend(&ihdr);
    png.extend(crc32(&ihdr).to_be_bytes());
    for chunk in [&b"IDAT"[..], b"IEND"] {
        png.extend(0u32.to_be_bytes());
        png.extend(chunk);
        png.extend(crc32(chunk).to_be_bytes());
    }
    png
}

fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// A little-endian baseline TIFF claiming `w` x `h` 8-bit RGB in one uncompressed strip that
/// the file does not hold.
fn tiff_header(w: u32, h: u32) -> Vec<u8> {
    let mut t = b"II*\0".to_vec();
    t.extend(8u32.to_le_bytes());
    let entries: [(u16, u16, u32, u32); 9] = [
        (256, 4, 1, w),     // ImageWidth
        (257, 4, 1, h),     // ImageLength
        (258, 3, 1, 8),     // BitsPerSample (one value for all samples)
        (259, 3, 1, 1),     // Compression: none
        (262, 3, 1, 2),     // PhotometricInterpretation: RGB
        (273, 4, 1, 200),   // StripOffsets
        (277, 3, 1, 3),     // SamplesPerPixel
        (278, 4, 1, h),     // RowsPerStrip
        (279, 4, 1, w * 3), // StripByteCounts (wrong, and the data is not there)
    ];
    t.extend((entries.len() as u16).to_le_bytes());
    for (tag, ty, count, value) in entries {
        t.extend(tag.to_le_bytes());
        t.extend(ty.to_le_bytes());
        t.extend(count.to_le_bytes());
        if ty == 3 {
            t.extend((value as u16).to_le_bytes());
            t.extend([0, 0]);
        } else {
            t.extend(value.to_le_bytes());
        }
    }
    t.extend(0u32.to_le_bytes());
    t
}

fn assert_refused_with_the_figure(e: photofuse::Error, file: &Path) {
    let e = e.to_string();
    assert!(e.contains(&file.display().to_string()), "{e}");
    assert!(e.contains("60000 x 60000") && e.contains("MiB"), "{e}");
}

#[test]
fn huge_headers_are_refused_by_every_decode_path() {
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes) in [("huge.png", png_header(60_000, 60_000)), ("huge.tif", tiff_header(60_000, 60_000))] {
        let path = dir.path().join(name);
        std::fs::write(&path, &bytes).unwrap();
        assert_refused_with_the_figure(PhotoImage::load(&path).unwrap_err(), &path);
        assert_refused_with_the_figure(PhotoImage::parse(&bytes, &path).unwrap_err(), &path);
        assert_refused_with_the_figure(photo::load_mask(&path).unwrap_err(), &path);
        assert_refused_with_the_figure(preprocess::decode_photo(&path).unwrap_err(), &path);
        assert_refused_with_the_figure(preprocess::decode_photo_with_metadata(&path).unwrap_err(), &path);
        assert_refused_with_the_figure(preprocess::parse_photo_with_metadata(&bytes, &path).unwrap_err(), &path);
        assert_refused_with_the_figure(
            preprocess::masks::load_mask(&path, (60_000, 60_000), Path::new("photo.png")).unwrap_err(),
            &path,
        );
        // The header alone still gives the size (what SfM's photo listing reads).
        assert_eq!(preprocess::photo_size(&path).unwrap(), (60_000, 60_000));
    }
}

#[test]
fn the_c_abi_refuses_a_huge_photo_as_a_parse_error() {
    use photofuse::ffi::cameras::{pf_camera_set_free, pf_camera_set_new_from_file};
    use photofuse::ffi::last_error::pf_last_error_message;
    use photofuse::ffi::projection::{pf_photo_set_add_file, pf_photo_set_free, pf_photo_set_len, pf_photo_set_new};
    use photofuse::ffi::status::pf_status;

    let dir = tempfile::tempdir().unwrap();
    let huge = dir.path().join("huge.png");
    std::fs::write(&huge, png_header(60_000, 60_000)).unwrap();
    // A Bundler file with one camera of that size (sizes come from the image header).
    std::fs::write(dir.path().join("bundle.out"), "# Bundle file v0.3\n1 0\n50000 0 0\n1 0 0\n0 1 0\n0 0 1\n0 0 0\n")
        .unwrap();
    std::fs::write(dir.path().join("list.txt"), "huge.png\n").unwrap();
    let c = |p: &Path| CString::new(p.to_str().unwrap()).unwrap();
    unsafe {
        let mut cams = std::ptr::null_mut();
        assert_eq!(pf_camera_set_new_from_file(c(&dir.path().join("bundle.out")).as_ptr(), &mut cams), pf_status::Ok);
        let mut photos = std::ptr::null_mut();
        assert_eq!(pf_photo_set_new(&mut photos), pf_status::Ok);
        assert_eq!(pf_photo_set_add_file(photos, cams, 0, c(&huge).as_ptr()), pf_status::Parse);
        let msg = std::ffi::CStr::from_ptr(pf_last_error_message()).to_string_lossy().into_owned();
        assert!(msg.contains("60000 x 60000") && msg.contains("huge.png"), "{msg}");
        assert_eq!(pf_photo_set_len(photos), 0);
        pf_photo_set_free(photos);
        pf_camera_set_free(cams);
    }
}
