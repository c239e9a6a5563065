//! Exact Euclidean distance transform (Felzenszwalb & Huttenlocher 2012, "Distance
//! Transforms of Sampled Functions"): two passes of the 1D lower-envelope-of-parabolas
//! transform, O(pixels).
//!
//! The branch module reads branch radii from it (the stereo fruit-tree paper §2, "radius information of the
//! characteristic points by the branch range image").

/// Distance of every pixel to the nearest background pixel, in pixels (0 on background).
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceMap {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Row-major Euclidean distances, pixels; `+∞` everywhere when there is no background.
    pub distance_px: Vec<f32>,
}

impl DistanceMap {
    /// Distance at `(x, y)`; `None` outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        (x < self.width && y < self.height).then(|| self.distance_px[y * self.width + x])
    }
}

/// Exact Euclidean distance from each pixel to the nearest pixel where `foreground` is
/// false. Pixels outside the image do not count as background (a branch cut by the image
/// border keeps its width).
///
/// Returns `None` when `foreground.len() != width · height`.
///
/// # Examples
/// ```
/// use trunkline_camera::imaging::distance::euclidean_distance;
/// // A 5-wide horizontal band in a 9 × 7 image: the centre row is 3 px from background.
/// let fg: Vec<bool> = (0..63).map(|i| (1..6).contains(&(i / 9))).collect();
/// let d = euclidean_distance(&fg, 9, 7).unwrap();
/// assert_eq!(d.get(4, 3), Some(3.0));
/// ```
pub fn euclidean_distance(foreground: &[bool], width: usize, height: usize) -> Option<DistanceMap> {
    if foreground.len() != width * height {
        return None;
    }
    const INF: f64 = 1e20;
    let mut sq: Vec<f64> = foreground
        .iter()
        .map(|&f| if f { INF } else { 0.0 })
        .collect();
    let n = width.max(height);
    let mut scratch = Scratch {
        f: vec![0.0; n],
        d: vec![0.0; n],
        v: vec![0; n],
        z: vec![0.0; n + 1],
    };
    // Columns, then rows.
    for x in 0..width {
        for y in 0..height {
            scratch.f[y] = sq[y * width + x];
        }
        scratch.transform(height);
        for y in 0..height {
            sq[y * width + x] = scratch.d[y];
        }
    }
    for y in 0..height {
        let row = &mut sq[y * width..(y + 1) * width];
        scratch.f[..width].copy_from_slice(row);
        scratch.transform(width);
        row.copy_from_slice(&scratch.d[..width]);
    }
    let distance_px = sq
        .iter()
        .map(|&s| {
            if s >= INF * 0.5 {
                f32::INFINITY
            } else {
                s.sqrt() as f32
            }
        })
        .collect();
    Some(DistanceMap {
        width,
        height,
        distance_px,
    })
}

struct Scratch {
    f: Vec<f64>,
    d: Vec<f64>,
    v: Vec<usize>,
    z: Vec<f64>,
}

impl Scratch {
    /// 1D squared-distance transform of `f[..n]` into `d[..n]`:
    /// `d(q) = min_p (q − p)² + f(p)`.
    fn transform(&mut self, n: usize) {
        let (f, d, v, z) = (&self.f, &mut self.d, &mut self.v, &mut self.z);
        // "+∞" samples are 1e20: finite in the arithmetic, they never win against a real
        // background sample, and an all-foreground line stays ≥ 1e20.
        let mut k = 0usize;
        v[0] = 0;
        z[0] = f64::NEG_INFINITY;
        z[1] = f64::INFINITY;
        for q in 1..n {
            let s = loop {
                let p = v[k];
                let s =
                    ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
                // z[0] = −∞, so this stops at k = 0 for any finite s.
                if s <= z[k] {
                    k -= 1;
                } else {
                    break s;
                }
            };
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
        }
        k = 0;
        for (q, dq) in d.iter_mut().enumerate().take(n) {
            while z[k + 1] < q as f64 {
                k += 1;
            }
            let p = v[k];
            let dx = q as f64 - p as f64;
            *dq = dx * dx + f[p];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(fg: &[bool], w: usize, h: usize) -> Vec<f32> {
        let bg: Vec<(i64, i64)> = (0..w * h)
            .filter(|&i| !fg[i])
            .map(|i| ((i % w) as i64, (i / w) as i64))
            .collect();
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as i64, (i / w) as i64);
                bg.iter()
                    .map(|&(bx, by)| (((bx - x).pow(2) + (by - y).pow(2)) as f64).sqrt() as f32)
                    .fold(f32::INFINITY, f32::min)
            })
            .collect()
    }

    #[test]
    fn matches_brute_force_on_random_masks() {
        let mut state = 12345u64;
        for (w, h, density) in [
            (17, 11, 70),
            (1, 9, 50),
            (23, 1, 80),
            (31, 29, 95),
            (8, 8, 100),
        ] {
            let fg: Vec<bool> = (0..w * h)
                .map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    ((state >> 33) % 100) < density
                })
                .collect();
            let got = euclidean_distance(&fg, w, h).unwrap();
            let want = brute(&fg, w, h);
            for (i, (a, b)) in got.distance_px.iter().zip(&want).enumerate() {
                assert!(
                    a == b || (a - b).abs() < 1e-5,
                    "{w}x{h} pixel {i}: {a} vs {b}"
                );
            }
        }
        assert!(euclidean_distance(&[true; 3], 2, 2).is_none());
    }
}
