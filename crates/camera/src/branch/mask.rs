//! The binary branch mask (the stereo fruit-tree paper Fig. 1, "binary image of branch"): from a mask image,
//! or by Otsu's threshold on one channel of the left image.

use super::params::{Channel, Foreground, MaskParams};
use crate::imaging::threshold::{histogram, otsu_level};
use crate::{Error, Result};
use image::{GrayImage, RgbImage};

/// A binary image, row-major; `true` = branch (foreground).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BinaryImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Row-major pixels.
    pub pixels: Vec<bool>,
}

impl BinaryImage {
    /// An all-background image.
    pub fn new(width: usize, height: usize) -> Self {
        BinaryImage {
            width,
            height,
            pixels: vec![false; width * height],
        }
    }

    /// Pixel `(x, y)`; `false` outside the image.
    #[inline]
    pub fn get(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.pixels[y as usize * self.width + x as usize]
    }

    /// Number of foreground pixels.
    pub fn count(&self) -> usize {
        self.pixels.iter().filter(|&&p| p).count()
    }

    /// Foreground where the grey value is non-zero.
    pub fn from_gray(mask: &GrayImage) -> Self {
        BinaryImage {
            width: mask.width() as usize,
            height: mask.height() as usize,
            pixels: mask.as_raw().iter().map(|&v| v > 0).collect(),
        }
    }

    /// 0/255 grey image.
    pub fn to_gray(&self) -> GrayImage {
        let px = self
            .pixels
            .iter()
            .map(|&p| if p { 255 } else { 0 })
            .collect();
        GrayImage::from_raw(self.width as u32, self.height as u32, px).expect("size matches")
    }
}

/// Checks that a mask has at least one branch pixel.
pub fn require_foreground(mask: &BinaryImage) -> Result<()> {
    if mask.pixels.iter().any(|&p| p) {
        Ok(())
    } else {
        Err(Error::Empty {
            what: "branch mask has no foreground pixel".into(),
        })
    }
}

/// Branch mask by Otsu's threshold on the chosen channel of `image`.
///
/// Errors when the channel holds a single grey level (no threshold exists) or the
/// threshold leaves no branch pixel.
pub fn otsu_mask(image: &RgbImage, p: &MaskParams) -> Result<BinaryImage> {
    let value = |px: &image::Rgb<u8>| -> u8 {
        let [r, g, b] = px.0;
        match p.channel {
            Channel::Red => r,
            Channel::Green => g,
            Channel::Blue => b,
            // Rec. 601 luma, as `image`'s to_luma8.
            Channel::Gray => {
                ((r as u32 * 299 + g as u32 * 587 + b as u32 * 114 + 500) / 1000) as u8
            }
        }
    };
    let values: Vec<u8> = image.pixels().map(value).collect();
    let t = otsu_level(&histogram(values.iter().copied())).ok_or_else(|| {
        Error::Input(format!(
            "{:?} channel is uniform: Otsu's threshold does not exist",
            p.channel
        ))
    })?;
    let pixels = values
        .iter()
        .map(|&v| match p.foreground {
            Foreground::Dark => v <= t,
            Foreground::Bright => v > t,
        })
        .collect();
    let mask = BinaryImage {
        width: image.width() as usize,
        height: image.height() as usize,
        pixels,
    };
    require_foreground(&mask)?;
    Ok(mask)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_separates_dark_branch_from_sky() {
        let img = RgbImage::from_fn(20, 10, |x, _| {
            if (8..12).contains(&x) {
                image::Rgb([60, 40, 30])
            } else {
                image::Rgb([150, 190, 240])
            }
        });
        let m = otsu_mask(&img, &MaskParams::default()).unwrap();
        assert_eq!(m.count(), 40);
        assert!(m.get(9, 3) && !m.get(2, 3) && !m.get(-1, 0));
        let bright = otsu_mask(
            &img,
            &MaskParams {
                foreground: Foreground::Bright,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(bright.count(), 160);
        let flat = RgbImage::from_pixel(5, 5, image::Rgb([9, 9, 9]));
        assert!(otsu_mask(&flat, &MaskParams::default())
            .unwrap_err()
            .to_string()
            .contains("uniform"));
        assert!(require_foreground(&BinaryImage::new(3, 3)).is_err());
    }
}
