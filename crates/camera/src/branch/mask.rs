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

/// A mask by Otsu's threshold and the side of it taken as branch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OtsuMask {
    /// The mask.
    pub mask: BinaryImage,
    /// Otsu's level: dark pixels are `≤ level`.
    pub level: u8,
    /// Branch side used ([`Foreground::Dark`] or [`Foreground::Bright`], never `Auto`).
    pub foreground: Foreground,
}

/// Branch mask by Otsu's threshold on the chosen channel of `image`.
///
/// Errors when the channel holds a single grey level (no threshold exists) or the
/// threshold leaves no branch pixel.
pub fn otsu_mask(image: &RgbImage, p: &MaskParams) -> Result<BinaryImage> {
    otsu_mask_side(image, p).map(|m| m.mask)
}

/// [`otsu_mask`], also saying which side of the threshold was taken.
pub fn otsu_mask_side(image: &RgbImage, p: &MaskParams) -> Result<OtsuMask> {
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
    let foreground = match p.foreground {
        Foreground::Auto => {
            let dark = values.iter().filter(|&&v| v <= t).count();
            if 2 * dark <= values.len() {
                Foreground::Dark
            } else {
                Foreground::Bright
            }
        }
        side => side,
    };
    let bright = foreground == Foreground::Bright;
    let pixels = values.iter().map(|&v| (v > t) == bright).collect();
    let mask = BinaryImage {
        width: image.width() as usize,
        height: image.height() as usize,
        pixels,
    };
    require_foreground(&mask)?;
    Ok(OtsuMask {
        mask,
        level: t,
        foreground,
    })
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
        // The smaller side is the branch, whichever it is.
        let inverted = RgbImage::from_fn(20, 10, |x, y| {
            let p = img.get_pixel(x, y).0;
            image::Rgb(p.map(|c| 255 - c))
        });
        let auto = otsu_mask_side(&inverted, &MaskParams::default()).unwrap();
        assert_eq!(auto.foreground, Foreground::Bright);
        assert_eq!(auto.mask, m);
        let dark = MaskParams {
            foreground: Foreground::Dark,
            ..Default::default()
        };
        assert_eq!(otsu_mask(&img, &dark).unwrap(), m);
        assert_eq!(otsu_mask(&inverted, &dark).unwrap().count(), 160);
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
