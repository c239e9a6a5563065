//! Summed-area tables ("integral images") of values and squared values.
//!
//! Window sums and window standard deviations in O(1) per window, as the branch
//! module's NCC matcher needs them (the stereo fruit-tree paper §3; Crow 1984).

/// Integral image of an 8-bit image: `sum[(y+1)(w+1) + x+1] = Σ_{y'≤y, x'≤x} I(x', y')`,
/// with a zero first row and column, and the same for `I²`.
#[derive(Debug, Clone, PartialEq)]
pub struct IntegralImage {
    width: usize,
    height: usize,
    sum: Vec<u64>,
    sum_sq: Vec<u64>,
}

/// Sums over one rectangular window, from [`IntegralImage::window`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WindowSums {
    /// Number of pixels in the window.
    pub count: u64,
    /// Σ I.
    pub sum: u64,
    /// Σ I².
    pub sum_sq: u64,
}

impl WindowSums {
    /// Mean grey value.
    pub fn mean(&self) -> f64 {
        self.sum as f64 / self.count.max(1) as f64
    }

    /// Population standard deviation (divides by `count`), grey levels.
    pub fn std_dev(&self) -> f64 {
        let n = self.count.max(1) as f64;
        // n·Σx² − (Σx)² is exact in integers.
        let n_var = (self.count as i128 * self.sum_sq as i128 - (self.sum as i128).pow(2)).max(0);
        (n_var as f64).sqrt() / n
    }
}

impl IntegralImage {
    /// Builds the tables of a `width × height` row-major 8-bit image.
    ///
    /// Returns `None` when `pixels.len() != width · height`.
    pub fn new(pixels: &[u8], width: usize, height: usize) -> Option<Self> {
        if pixels.len() != width * height {
            return None;
        }
        let stride = width + 1;
        let mut sum = vec![0u64; stride * (height + 1)];
        let mut sum_sq = vec![0u64; stride * (height + 1)];
        for y in 0..height {
            let (mut row, mut row_sq) = (0u64, 0u64);
            for x in 0..width {
                let v = pixels[y * width + x] as u64;
                row += v;
                row_sq += v * v;
                let i = (y + 1) * stride + x + 1;
                sum[i] = sum[i - stride] + row;
                sum_sq[i] = sum_sq[i - stride] + row_sq;
            }
        }
        Some(IntegralImage {
            width,
            height,
            sum,
            sum_sq,
        })
    }

    /// Image width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The raw tables `(Σ I, Σ I²)`, row-major with stride `width + 1` and a zero first
    /// row and column, for callers that walk windows themselves.
    pub fn tables(&self) -> (&[u64], &[u64]) {
        (&self.sum, &self.sum_sq)
    }

    /// Sums over columns `x0..x1` and rows `y0..y1` (half-open, clamped to the image).
    pub fn window(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> WindowSums {
        let (x1, y1) = (x1.min(self.width), y1.min(self.height));
        let (x0, y0) = (x0.min(x1), y0.min(y1));
        let s = self.width + 1;
        let rect = |t: &[u64]| t[y1 * s + x1] + t[y0 * s + x0] - t[y0 * s + x1] - t[y1 * s + x0];
        WindowSums {
            count: ((x1 - x0) * (y1 - y0)) as u64,
            sum: rect(&self.sum),
            sum_sq: rect(&self.sum_sq),
        }
    }

    /// Sums over the `(2·half + 1)²` window centred on `(x, y)`; `None` when the window
    /// leaves the image.
    pub fn centered(&self, x: usize, y: usize, half: usize) -> Option<WindowSums> {
        if x < half || y < half || x + half >= self.width || y + half >= self.height {
            return None;
        }
        Some(self.window(x - half, y - half, x + half + 1, y + half + 1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_sums_match_brute_force() {
        let (w, h) = (13, 9);
        let px: Vec<u8> = (0..w * h).map(|i| ((i * 37 + 11) % 251) as u8).collect();
        let ii = IntegralImage::new(&px, w, h).unwrap();
        for (x0, y0, x1, y1) in [(0, 0, w, h), (2, 3, 7, 8), (5, 5, 6, 6), (4, 4, 4, 9)] {
            let got = ii.window(x0, y0, x1, y1);
            let (mut s, mut q) = (0u64, 0u64);
            for y in y0..y1 {
                for x in x0..x1 {
                    let v = px[y * w + x] as u64;
                    s += v;
                    q += v * v;
                }
            }
            assert_eq!((got.sum, got.sum_sq), (s, q));
        }
        let c = ii.centered(6, 4, 3).unwrap();
        assert_eq!(c.count, 49);
        assert!(ii.centered(2, 4, 3).is_none());
        assert!(IntegralImage::new(&px, w + 1, h).is_none());
    }

    #[test]
    fn std_dev_of_constant_is_zero() {
        let ii = IntegralImage::new(&[7u8; 25], 5, 5).unwrap();
        let c = ii.centered(2, 2, 2).unwrap();
        assert_eq!(c.std_dev(), 0.0);
        assert_eq!(c.mean(), 7.0);
    }
}
