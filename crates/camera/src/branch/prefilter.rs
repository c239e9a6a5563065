//! Matching prefilter: the horizontal Sobel derivative clipped to `±cap` (as OpenCV's
//! StereoBM `PREFILTER_XSOBEL`). Not in the stereo fruit-tree paper, which matches grey values; clipping
//! stops a high-contrast edge (a branch silhouette against the sky) from dominating a
//! window that straddles it, which is what drags the edge's disparity onto its neighbours.

use image::GrayImage;

/// `clamp(Sobel_x(I), −cap, cap) + cap` per pixel (borders replicate), so the output lies
/// in `0 ..= 2·cap`. `cap = 0` returns a copy of the input.
pub fn xsobel_clipped(img: &GrayImage, cap: u8) -> GrayImage {
    if cap == 0 {
        return img.clone();
    }
    let (w, h) = (img.width() as usize, img.height() as usize);
    let src = img.as_raw();
    let mut out = vec![0u8; w * h];
    let cap = cap as i32;
    let tab: Vec<u8> = (-1020..=1020)
        .map(|v: i32| (v.clamp(-cap, cap) + cap) as u8)
        .collect();
    let sobel = |r0: &[u8], r1: &[u8], r2: &[u8], xl: usize, xr: usize| {
        let d = |r: &[u8]| r[xr] as i32 - r[xl] as i32;
        tab[(d(r0) + 2 * d(r1) + d(r2) + 1020) as usize]
    };
    for y in 0..h {
        let [r0, r1, r2] =
            [y.saturating_sub(1), y, (y + 1).min(h - 1)].map(|r| &src[r * w..(r + 1) * w]);
        let o = &mut out[y * w..(y + 1) * w];
        if w < 3 {
            for (x, v) in o.iter_mut().enumerate() {
                *v = sobel(r0, r1, r2, x.saturating_sub(1), (x + 1).min(w - 1));
            }
            continue;
        }
        o[0] = sobel(r0, r1, r2, 0, 1);
        o[w - 1] = sobel(r0, r1, r2, w - 2, w - 1);
        // Interior: right neighbours r·[x + 1] against left neighbours r·[x − 1].
        for ((((o, a), b), c), (d, (e, f))) in o[1..w - 1]
            .iter_mut()
            .zip(&r0[2..])
            .zip(&r1[2..])
            .zip(&r2[2..])
            .zip(r0.iter().zip(r1.iter().zip(r2.iter())))
        {
            let v = (*a as i32 - *d as i32) + 2 * (*b as i32 - *e as i32) + (*c as i32 - *f as i32);
            *o = tab[(v + 1020) as usize];
        }
    }
    GrayImage::from_raw(w as u32, h as u32, out).expect("buffer matches dimensions")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_gives_constant_gradient_and_edges_clip() {
        let img = GrayImage::from_fn(8, 4, |x, _| image::Luma([(x * 2) as u8]));
        let f = xsobel_clipped(&img, 31);
        // Interior: (2·2 + 2·2·2 + 2·2) = 16 → 16 + 31.
        assert_eq!(f.get_pixel(3, 2).0[0], 47);
        let step = GrayImage::from_fn(8, 4, |x, _| image::Luma([if x < 4 { 0 } else { 200 }]));
        let f = xsobel_clipped(&step, 7);
        assert_eq!((f.get_pixel(3, 1).0[0], f.get_pixel(0, 1).0[0]), (14, 7));
        assert_eq!(xsobel_clipped(&step, 0), step);
    }
}
