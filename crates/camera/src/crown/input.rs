//! Stage 1 — image input: the two images, a crop, and the background mask.
//!
//! The papers cut a 128 × 128 crown window out of two successive UAV frames by hand and
//! remove the background with GrabCut / BgCut (Xu et al. §3 and §4). Interactive
//! segmentation is **out of scope** here: the background comes either from a mask image
//! (non-zero = crown) or from a simple colour threshold on the excess-green index
//! `2G − R − B` of image 1. The mask applies to image 1, where the feature regions are
//! extracted; image 2 is searched in full.

use super::params::{InputParams, PixelRect};
use crate::{Error, Result};
use image::{GrayImage, RgbImage};

/// The two images ready for the pipeline.
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedPair {
    /// Image 1 (after the crop).
    pub image1: RgbImage,
    /// Image 2 (after the crop).
    pub image2: RgbImage,
    /// Crown mask of image 1 (after the crop): 255 = crown, 0 = background; `None` when
    /// every pixel is crown.
    pub mask: Option<GrayImage>,
    /// Pixel offset `(x, y)` of the crop in the input images: add it to report positions
    /// in the input images' pixels.
    pub offset_px: [u32; 2],
}

/// Mask of the pixels whose excess-green index `2G − R − B` is at least `min_index`.
///
/// # Examples
/// ```
/// use trunkline_camera::crown::input::excess_green_mask;
/// let mut img = image::RgbImage::from_pixel(2, 1, image::Rgb([90, 90, 90])); // grey soil
/// img.put_pixel(1, 0, image::Rgb([40, 120, 30])); // leaf: 2·120 − 40 − 30 = 170
/// let m = excess_green_mask(&img, 20);
/// assert_eq!(m.as_raw(), &vec![0, 255]);
/// ```
pub fn excess_green_mask(image: &RgbImage, min_index: i32) -> GrayImage {
    let data = image
        .pixels()
        .map(|p| {
            let [r, g, b] = p.0.map(i32::from);
            if 2 * g - r - b >= min_index {
                255
            } else {
                0
            }
        })
        .collect();
    GrayImage::from_raw(image.width(), image.height(), data).expect("one value per pixel")
}

fn check_crop(rect: PixelRect, w: u32, h: u32) -> Result<()> {
    let fits = rect.width > 0
        && rect.height > 0
        && u64::from(rect.x) + u64::from(rect.width) <= u64::from(w)
        && u64::from(rect.y) + u64::from(rect.height) <= u64::from(h);
    if fits {
        Ok(())
    } else {
        Err(Error::param(
            "input.crop",
            format!(
                "{}×{} at ({}, {}) does not fit in the {w}×{h} image",
                rect.width, rect.height, rect.x, rect.y
            ),
        ))
    }
}

fn crop<P: image::Pixel + 'static>(
    img: &image::ImageBuffer<P, Vec<P::Subpixel>>,
    r: PixelRect,
) -> image::ImageBuffer<P, Vec<P::Subpixel>>
where
    P::Subpixel: 'static,
{
    image::imageops::crop_imm(img, r.x, r.y, r.width, r.height).to_image()
}

/// Checks the pair and applies the crop and background of `params`.
///
/// Errors: images of different sizes, a mask of another size than image 1, a crop that
/// does not fit, or a mask (given or from the colour threshold) with no crown pixel.
pub fn prepare(
    image1: &RgbImage,
    image2: &RgbImage,
    mask: Option<&GrayImage>,
    params: &InputParams,
) -> Result<PreparedPair> {
    let (w, h) = image1.dimensions();
    if w == 0 || h == 0 {
        return Err(Error::Empty {
            what: "image 1 is empty".into(),
        });
    }
    if image2.dimensions() != (w, h) {
        return Err(Error::SizeMismatch {
            what: "the two images differ in size".into(),
            expected: (w, h),
            got: image2.dimensions(),
        });
    }
    if let Some(m) = mask {
        if m.dimensions() != (w, h) {
            return Err(Error::Input(format!(
                "the mask is {}×{} but the images are {w}×{h}",
                m.width(),
                m.height()
            )));
        }
    }
    let rect = params.crop.unwrap_or(PixelRect {
        x: 0,
        y: 0,
        width: w,
        height: h,
    });
    check_crop(rect, w, h)?;
    let whole = rect
        == PixelRect {
            x: 0,
            y: 0,
            width: w,
            height: h,
        };
    let (image1, image2) = if whole {
        (image1.clone(), image2.clone())
    } else {
        (crop(image1, rect), crop(image2, rect))
    };
    let mask = match (mask, params.excess_green_min) {
        (Some(m), _) => Some(if whole { m.clone() } else { crop(m, rect) }),
        (None, Some(t)) => Some(excess_green_mask(&image1, t)),
        (None, None) => None,
    };
    if let Some(m) = &mask {
        if m.as_raw().iter().all(|&v| v == 0) {
            return Err(Error::Empty {
                what:
                    "the crown mask has no foreground pixel (in the crop): nothing to reconstruct"
                        .into(),
            });
        }
    }
    Ok(PreparedPair {
        image1,
        image2,
        mask,
        offset_px: [rect.x, rect.y],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_and_checks() {
        let a = RgbImage::from_fn(6, 4, |x, y| image::Rgb([x as u8, y as u8, 0]));
        let p = InputParams {
            crop: Some(PixelRect {
                x: 2,
                y: 1,
                width: 3,
                height: 2,
            }),
            excess_green_min: None,
        };
        let out = prepare(&a, &a, None, &p).unwrap();
        assert_eq!(out.image1.dimensions(), (3, 2));
        assert_eq!(out.image1.get_pixel(0, 0).0, [2, 1, 0]);
        assert_eq!(out.offset_px, [2, 1]);
        let too_big = InputParams {
            crop: Some(PixelRect {
                x: 4,
                y: 0,
                width: 3,
                height: 2,
            }),
            ..p.clone()
        };
        assert!(matches!(
            prepare(&a, &a, None, &too_big),
            Err(Error::Param { .. })
        ));
        let b = RgbImage::new(6, 5);
        let e = prepare(&a, &b, None, &InputParams::default()).unwrap_err();
        assert!(
            matches!(
                e,
                Error::SizeMismatch {
                    expected: (6, 4),
                    got: (6, 5),
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("differ in size: 6×4 and 6×5"), "{e}");
        let black = GrayImage::new(6, 4);
        let e = prepare(&a, &a, Some(&black), &InputParams::default()).unwrap_err();
        assert!(matches!(e, Error::Empty { .. }), "{e}");
        assert!(e.to_string().contains("no foreground"), "{e}");
        let small = GrayImage::new(3, 3);
        assert!(prepare(&a, &a, Some(&small), &InputParams::default()).is_err());
        // Colour threshold that nothing passes.
        let t = InputParams {
            crop: None,
            excess_green_min: Some(100),
        };
        assert!(prepare(&a, &a, None, &t).is_err());
    }
}
