//! Sobel gradient (Xu et al. eq. 2; Sun et al. §2 "the Sobel operator is used for the
//! gradient operation").
//!
//! The two 3 × 3 templates of eq. 2 are applied to a grey image:
//!
//! ```text
//!       | -1 0 1 |          |  1  2  1 |
//! Gx =  | -2 0 2 | * A,  Gy = |  0  0  0 | * A
//!       | -1 0 1 |          | -1 -2 -1 |
//! ```
//!
//! `Gx` grows to the right (+u), `Gy` grows upwards (towards −v, the template's top row is
//! positive). Pixels outside the image repeat the nearest edge pixel, so a constant image
//! has zero gradient everywhere, borders included.

use image::{GrayImage, ImageBuffer, Luma};

/// A 16-bit single-channel image (gradient magnitudes, watershed input levels).
pub type Gray16Image = ImageBuffer<Luma<u16>, Vec<u16>>;

/// Largest possible Sobel magnitude of an 8-bit image: `4 · 255 · √2`, rounded up.
pub const SOBEL_MAGNITUDE_MAX: u16 = 1443;

/// The two Sobel components of eq. 2, row-major, one value per pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SobelGradient {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Horizontal component `Gx` (positive where the image brightens to the right).
    pub gx: Vec<i16>,
    /// Vertical component `Gy` (positive where the image brightens upwards).
    pub gy: Vec<i16>,
}

/// Sobel components `Gx`, `Gy` of eq. 2 for every pixel of `image` (edges replicated).
///
/// # Examples
/// ```
/// use trunkline_camera::imaging::gradient::sobel;
/// // A vertical step from 0 to 10 between columns 1 and 2.
/// let img = image::GrayImage::from_fn(4, 3, |x, _| image::Luma([if x < 2 { 0 } else { 10 }]));
/// let g = sobel(&img);
/// assert_eq!(g.gx[4 + 1], 40); // row 1, column 1: (10 − 0) · (1 + 2 + 1)
/// assert!(g.gy.iter().all(|&v| v == 0));
/// ```
pub fn sobel(image: &GrayImage) -> SobelGradient {
    let (w, h) = image.dimensions();
    let n = w as usize * h as usize;
    let mut gx = vec![0i16; n];
    let mut gy = vec![0i16; n];
    if n == 0 {
        return SobelGradient {
            width: w,
            height: h,
            gx,
            gy,
        };
    }
    let src = image.as_raw();
    let (wu, hu) = (w as usize, h as usize);
    for y in 0..hu {
        let up = &src[y.saturating_sub(1) * wu..][..wu];
        let mid = &src[y * wu..][..wu];
        let down = &src[(y + 1).min(hu - 1) * wu..][..wu];
        let row_x = &mut gx[y * wu..][..wu];
        let row_y = &mut gy[y * wu..][..wu];
        for x in 0..wu {
            let xl = x.saturating_sub(1);
            let xr = (x + 1).min(wu - 1);
            let p = |r: &[u8], i: usize| i32::from(r[i]);
            let dx = (p(up, xr) - p(up, xl))
                + 2 * (p(mid, xr) - p(mid, xl))
                + (p(down, xr) - p(down, xl));
            let dy = (p(up, xl) + 2 * p(up, x) + p(up, xr))
                - (p(down, xl) + 2 * p(down, x) + p(down, xr));
            // |dx|, |dy| ≤ 4 · 255 = 1020: fits i16.
            row_x[x] = dx as i16;
            row_y[x] = dy as i16;
        }
    }
    SobelGradient {
        width: w,
        height: h,
        gx,
        gy,
    }
}

/// Gradient magnitude `√(Gx² + Gy²)` of eq. 2, rounded to the nearest integer
/// (0 ..= [`SOBEL_MAGNITUDE_MAX`]): the relief the watershed floods.
///
/// # Examples
/// ```
/// use trunkline_camera::imaging::gradient::sobel_magnitude;
/// let img = image::GrayImage::from_fn(5, 5, |x, y| image::Luma([(10 * x + 10 * y) as u8]));
/// let m = sobel_magnitude(&img);
/// // Interior: Gx = Gy = 80, magnitude 80·√2 ≈ 113.
/// assert_eq!(m.get_pixel(2, 2).0[0], 113);
/// ```
pub fn sobel_magnitude(image: &GrayImage) -> Gray16Image {
    let g = sobel(image);
    let data: Vec<u16> =
        g.gx.iter()
            .zip(&g.gy)
            .map(|(&a, &b)| {
                let (a, b) = (f32::from(a), f32::from(b));
                (a * a + b * b).sqrt().round() as u16
            })
            .collect();
    Gray16Image::from_raw(g.width, g.height, data).expect("buffer has width × height pixels")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Direct convolution with the eq. 2 templates, edges replicated.
    fn brute(img: &GrayImage, x: i64, y: i64) -> (i32, i32) {
        let (w, h) = (img.width() as i64, img.height() as i64);
        let at = |dx: i64, dy: i64| {
            let (cx, cy) = ((x + dx).clamp(0, w - 1), (y + dy).clamp(0, h - 1));
            i32::from(img.get_pixel(cx as u32, cy as u32).0[0])
        };
        let kx = [[-1, 0, 1], [-2, 0, 2], [-1, 0, 1]];
        let ky = [[1, 2, 1], [0, 0, 0], [-1, -2, -1]];
        let (mut gx, mut gy) = (0, 0);
        for (r, (rx, ry)) in kx.iter().zip(&ky).enumerate() {
            for c in 0..3 {
                let v = at(c as i64 - 1, r as i64 - 1);
                gx += rx[c] * v;
                gy += ry[c] * v;
            }
        }
        (gx, gy)
    }

    #[test]
    fn matches_direct_convolution_including_borders() {
        let img = GrayImage::from_fn(7, 5, |x, y| {
            image::Luma([((x * 37 + y * 91 + x * y * 13) % 256) as u8])
        });
        let g = sobel(&img);
        for y in 0..5 {
            for x in 0..7 {
                let (bx, by) = brute(&img, x, y);
                let i = (y * 7 + x) as usize;
                assert_eq!(
                    (i32::from(g.gx[i]), i32::from(g.gy[i])),
                    (bx, by),
                    "({x},{y})"
                );
            }
        }
    }

    #[test]
    fn constant_image_has_zero_gradient_and_extremes_fit() {
        let flat = GrayImage::from_pixel(3, 3, image::Luma([200]));
        assert!(sobel_magnitude(&flat).as_raw().iter().all(|&v| v == 0));
        // Checkerboard-like worst case: magnitude stays within the documented maximum.
        let img = GrayImage::from_fn(3, 3, |x, y| image::Luma([if x + y < 2 { 0 } else { 255 }]));
        assert!(sobel_magnitude(&img)
            .as_raw()
            .iter()
            .all(|&v| v <= SOBEL_MAGNITUDE_MAX));
        let one = GrayImage::from_pixel(1, 1, image::Luma([9]));
        assert_eq!(sobel_magnitude(&one).as_raw(), &vec![0]);
        let empty = GrayImage::new(0, 0);
        assert!(sobel(&empty).gx.is_empty());
    }
}
