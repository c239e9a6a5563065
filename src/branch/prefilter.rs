//! Matching prefilter: the horizontal Sobel derivative clipped to `±cap` (as OpenCV's
//! StereoBM `PREFILTER_XSOBEL`). Not in paper 002, which matches grey values; clipping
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
    for y in 0..h {
        let rows = [y.saturating_sub(1), y, (y + 1).min(h - 1)].map(|r| &src[r * w..(r + 1) * w]);
        let o = &mut out[y * w..(y + 1) * w];
        for x in 0..w {
            let (xl, xr) = (x.saturating_sub(1), (x + 1).min(w - 1));
            let d = |r: &[u8]| r[xr] as i32 - r[xl] as i32;
            let v = d(rows[0]) + 2 * d(rows[1]) + d(rows[2]);
            o[x] = (v.clamp(-cap, cap) + cap) as u8;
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
