//! Renderings (and photos) put together into one figure: side by side, and thumbnails.

use image::{Rgb, RgbImage};

/// `images` left to right, `gap` pixels of `background` between them, top-aligned (the figure is
/// as tall as the tallest; shorter ones are padded below with `background`).
pub fn side_by_side(images: &[&RgbImage], gap: u32, background: [u8; 3]) -> RgbImage {
    let width = images.iter().map(|i| i.width()).sum::<u32>() + gap * images.len().saturating_sub(1) as u32;
    let height = images.iter().map(|i| i.height()).max().unwrap_or(0);
    let mut out = RgbImage::from_pixel(width.max(1), height.max(1), Rgb(background));
    let mut x = 0;
    for img in images {
        image::imageops::replace(&mut out, *img, x as i64, 0);
        x += img.width() + gap;
    }
    out
}

/// `image` resized to `width` × `height` (a triangle filter: smooth when shrinking a photo to a
/// thumbnail; the same bytes on any thread count).
pub fn thumbnail(image: &RgbImage, width: u32, height: u32) -> RgbImage {
    if image.dimensions() == (width, height) {
        return image.clone();
    }
    image::imageops::resize(image, width.max(1), height.max(1), image::imageops::FilterType::Triangle)
}
