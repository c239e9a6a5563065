//! Synthetic rectified stereo pairs with known disparity: a textured, shaded cylinder
//! branch before a textured wall, for tests, benchmarks and example data.

use image::GrayImage;

/// A rectified pair with its truth.
#[derive(Debug, Clone)]
pub struct SyntheticPair {
    /// Left image.
    pub left: GrayImage,
    /// Right image.
    pub right: GrayImage,
    /// True disparity of each left pixel (row-major), pixels.
    pub disparity_px: Vec<f32>,
    /// The branch's pixels in the left image (255), else 0.
    pub mask: GrayImage,
}

/// Value noise on a 3-px lattice, bilinear, in `0..=255`: smooth texture that an
/// integer shift moves exactly.
pub fn texture(seed: u32, x: i64, y: i64) -> f64 {
    let hash = |i: i64, j: i64| {
        let mut h = (i as u32).wrapping_mul(73856093)
            ^ (j as u32).wrapping_mul(19349663)
            ^ seed.wrapping_mul(83492791);
        h ^= h >> 13;
        h = h.wrapping_mul(0x5bd1e995);
        h ^= h >> 15;
        (h & 0xff) as f64
    };
    let (cx, cy) = (x.div_euclid(3), y.div_euclid(3));
    let (fx, fy) = (x.rem_euclid(3) as f64 / 3.0, y.rem_euclid(3) as f64 / 3.0);
    let a = hash(cx, cy) * (1.0 - fx) + hash(cx + 1, cy) * fx;
    let b = hash(cx, cy + 1) * (1.0 - fx) + hash(cx + 1, cy + 1) * fx;
    a * (1.0 - fy) + b * fy
}

/// A synthetic rectified pair: a textured, shaded cylinder branch (axis from
/// `(x0, y0)` to `(x1, y1)` in the left image, radius `r` px) at disparity `d_fg` in
/// front of a textured wall at `d_bg`.
pub fn cylinder_pair(
    w: u32,
    h: u32,
    axis: [(f64, f64); 2],
    r: f64,
    d_fg: i64,
    d_bg: i64,
) -> SyntheticPair {
    let [(x0, y0), (x1, y1)] = axis;
    // Signed distance across the axis of left pixel (x, y), or None outside.
    let across = |x: i64, y: i64| -> Option<f64> {
        let (dx, dy) = (x1 - x0, y1 - y0);
        let len2 = dx * dx + dy * dy;
        let t = ((x as f64 - x0) * dx + (y as f64 - y0) * dy) / len2;
        let (px, py) = (x0 + t * dx, y0 + t * dy);
        let d = ((x as f64 - px).powi(2) + (y as f64 - py).powi(2)).sqrt();
        ((0.0..=1.0).contains(&t) && d <= r).then_some(d)
    };
    let fg = |x: i64, y: i64, a: f64| {
        let shade = (1.0 - (a / r).powi(2)).max(0.0).sqrt();
        (40.0 + 0.7 * texture(1, x, y) * (0.4 + 0.6 * shade)).min(255.0)
    };
    let bg = |x: i64, y: i64| 20.0 + 0.8 * texture(2, x, y);
    let left = GrayImage::from_fn(w, h, |x, y| {
        let (x, y) = (x as i64, y as i64);
        image::Luma([match across(x, y) {
            Some(a) => fg(x, y, a),
            None => bg(x, y),
        } as u8])
    });
    let right = GrayImage::from_fn(w, h, |x, y| {
        let (x, y) = (x as i64, y as i64);
        // The branch occludes the wall.
        image::Luma([match across(x + d_fg, y) {
            Some(a) => fg(x + d_fg, y, a),
            None => bg(x + d_bg, y),
        } as u8])
    });
    let mut truth = vec![0f32; (w * h) as usize];
    let mask = GrayImage::from_fn(w, h, |x, y| {
        let on = across(x as i64, y as i64).is_some();
        truth[(y * w + x) as usize] = if on { d_fg } else { d_bg } as f32;
        image::Luma([if on { 255 } else { 0 }])
    });
    SyntheticPair {
        left,
        right,
        disparity_px: truth,
        mask,
    }
}
