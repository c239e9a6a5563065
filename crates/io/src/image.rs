//! Image input for the camera modules (PNG/JPEG through the `image` crate).

use crate::{Error, Result};
use image::{GrayImage, RgbImage};
use std::path::Path;

/// Default budget of one image, pixels (30 million: a 20-megapixel UAV frame fits; the
/// camera pipelines take about 50 bytes per pixel, so 1.5 GB at the most).
pub const DEFAULT_MAX_PIXELS: u64 = 30_000_000;

fn open(path: &Path, max_pixels: u64) -> Result<image::DynamicImage> {
    super::regular::require_regular_file(path)?;
    let reader = || -> Result<image::ImageReader<std::io::BufReader<std::fs::File>>> {
        image::ImageReader::open(path)
            .map_err(|e| Error::io(path, e))?
            .with_guessed_format()
            .map_err(|e| Error::io(path, e))
    };
    // The size from the header first: a small file can announce gigapixels.
    let (w, h) = reader()?
        .into_dimensions()
        .map_err(|e| Error::format(path, format!("cannot decode image: {e}")))?;
    let pixels = u64::from(w) * u64::from(h);
    if pixels > max_pixels {
        return Err(Error::format(
            path,
            format!(
                "image is {w} × {h} = {pixels} pixels, more than the {max_pixels} accepted \
                 (the memory budget; --max-image-pixels raises it)"
            ),
        ));
    }
    let mut reader = reader()?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(w);
    limits.max_image_height = Some(h);
    // 16-bit RGBA, the widest decoded pixel, plus room for the decoder's own buffers.
    limits.max_alloc = Some(pixels.saturating_mul(8).saturating_add(64 << 20));
    reader.limits(limits);
    reader
        .decode()
        .map_err(|e| Error::format(path, format!("cannot decode image: {e}")))
}

/// Loads an image as 8-bit RGB.
pub fn load_rgb(path: &Path) -> Result<RgbImage> {
    load_rgb_within(path, DEFAULT_MAX_PIXELS)
}

/// Loads an image as 8-bit RGB; errors when it has more than `max_pixels` pixels.
pub fn load_rgb_within(path: &Path, max_pixels: u64) -> Result<RgbImage> {
    let img = open(path, max_pixels)?.to_rgb8();
    if img.width() == 0 || img.height() == 0 {
        return Err(Error::format(path, "image is empty"));
    }
    Ok(img)
}

/// Loads an image as 8-bit grey (luma).
pub fn load_gray(path: &Path) -> Result<GrayImage> {
    load_gray_within(path, DEFAULT_MAX_PIXELS)
}

/// Loads an image as 8-bit grey; errors when it has more than `max_pixels` pixels.
pub fn load_gray_within(path: &Path, max_pixels: u64) -> Result<GrayImage> {
    let img = open(path, max_pixels)?.to_luma8();
    if img.width() == 0 || img.height() == 0 {
        return Err(Error::format(path, "image is empty"));
    }
    Ok(img)
}

/// Loads a binary mask: a pixel is set where its grey value is above 127.
///
/// Errors when the mask has no set pixel.
pub fn load_mask(path: &Path) -> Result<GrayImage> {
    load_mask_within(path, DEFAULT_MAX_PIXELS)
}

/// [`load_mask`] with a pixel budget.
pub fn load_mask_within(path: &Path, max_pixels: u64) -> Result<GrayImage> {
    let mut img = load_gray_within(path, max_pixels)?;
    let mut any = false;
    for p in img.pixels_mut() {
        let on = p.0[0] > 127;
        any |= on;
        p.0[0] = if on { 255 } else { 0 };
    }
    if !any {
        return Err(Error::format(path, "mask has no foreground pixel"));
    }
    Ok(img)
}
