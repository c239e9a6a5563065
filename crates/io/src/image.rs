//! Image input for the camera modules (PNG/JPEG through the `image` crate).

use crate::{Error, Result};
use image::{GrayImage, RgbImage};
use std::path::Path;

fn open(path: &Path) -> Result<image::DynamicImage> {
    super::regular::require_regular_file(path)?;
    let reader = image::ImageReader::open(path)
        .map_err(|e| Error::io(path, e))?
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?;
    reader
        .decode()
        .map_err(|e| Error::format(path, format!("cannot decode image: {e}")))
}

/// Loads an image as 8-bit RGB.
pub fn load_rgb(path: &Path) -> Result<RgbImage> {
    let img = open(path)?.to_rgb8();
    if img.width() == 0 || img.height() == 0 {
        return Err(Error::format(path, "image is empty"));
    }
    Ok(img)
}

/// Loads an image as 8-bit grey (luma).
pub fn load_gray(path: &Path) -> Result<GrayImage> {
    let img = open(path)?.to_luma8();
    if img.width() == 0 || img.height() == 0 {
        return Err(Error::format(path, "image is empty"));
    }
    Ok(img)
}

/// Loads a binary mask: a pixel is set where its grey value is above 127.
///
/// Errors when the mask has no set pixel.
pub fn load_mask(path: &Path) -> Result<GrayImage> {
    let mut img = load_gray(path)?;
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
