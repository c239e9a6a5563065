//! The local area correlation coefficient of region matching (Xu et al. eqs. 5–7; Sun et
//! al. eq. 4): per channel the normalised cross-correlation of a zero-mean template of
//! image 1 with a window of image 2, summed over R, G and B.

use image::RgbImage;

/// An image as three planes of `value − 128` (f32), row-major.
pub(super) struct Planes {
    /// Width, pixels.
    pub(super) w: usize,
    /// Height, pixels.
    pub(super) h: usize,
    /// The R, G and B planes.
    pub(super) c: [Vec<f32>; 3],
}

impl Planes {
    /// The planes of `img`.
    pub(super) fn new(img: &RgbImage) -> Self {
        let n = img.width() as usize * img.height() as usize;
        let mut c = [
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        ];
        for p in img.pixels() {
            for (plane, &v) in c.iter_mut().zip(&p.0) {
                plane.push(f32::from(v) - 128.0);
            }
        }
        Planes {
            w: img.width() as usize,
            h: img.height() as usize,
            c,
        }
    }
}

/// Sum over the window at `(cx, cy)` of image 2 of the three channel NCCs with the
/// zero-mean template `t` (norms `tn`).
#[inline]
pub(super) fn score_at(
    p2: &Planes,
    t: &[f32],
    tn: &[f32; 3],
    cx: usize,
    cy: usize,
    hw: usize,
    hh: usize,
) -> f32 {
    let ww = 2 * hw + 1;
    let n = (ww * (2 * hh + 1)) as f64;
    let mut total = 0.0f32;
    for k in 0..3 {
        if tn[k] <= 0.0 {
            continue;
        }
        let plane = &p2.c[k];
        let tk = &t[k * ww * (2 * hh + 1)..][..ww * (2 * hh + 1)];
        let (mut s, mut s2, mut st) = (0.0f64, 0.0f64, 0.0f64);
        for (row, trow) in tk.chunks_exact(ww).enumerate() {
            let y = cy + row - hh;
            let src = &plane[y * p2.w + cx - hw..][..ww];
            let (mut a, mut b, mut c) = (0.0f32, 0.0f32, 0.0f32);
            for (&v, &tv) in src.iter().zip(trow) {
                a += v;
                b += v * v;
                c += v * tv;
            }
            s += f64::from(a);
            s2 += f64::from(b);
            st += f64::from(c);
        }
        let var2 = s2 - s * s / n; // n · δ²(channel of image 2)
        if var2 > 1e-6 * n {
            total += (st / (f64::from(tn[k]) * var2.sqrt())) as f32;
        }
    }
    total
}

/// Copies the window at `(cx, cy)` of `p` into `t`, zero-mean per channel; returns the
/// channel norms `√Σ(t²)` (0 for a flat channel), or `None` when all three are flat.
pub(super) fn template(
    p: &Planes,
    cx: usize,
    cy: usize,
    hw: usize,
    hh: usize,
    t: &mut Vec<f32>,
) -> Option<[f32; 3]> {
    let ww = 2 * hw + 1;
    let area = ww * (2 * hh + 1);
    t.clear();
    let mut tn = [0f32; 3];
    for (k, norm) in tn.iter_mut().enumerate() {
        let start = t.len();
        for y in cy - hh..=cy + hh {
            t.extend_from_slice(&p.c[k][y * p.w + cx - hw..][..ww]);
        }
        let tk = &mut t[start..];
        let mean = tk.iter().map(|&v| f64::from(v)).sum::<f64>() / area as f64;
        let mut ss = 0.0f64;
        for v in tk.iter_mut() {
            *v -= mean as f32;
            ss += f64::from(*v) * f64::from(*v);
        }
        *norm = if ss > 1e-6 * area as f64 {
            ss.sqrt() as f32
        } else {
            0.0
        };
    }
    tn.iter().any(|&v| v > 0.0).then_some(tn)
}
