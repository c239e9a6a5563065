//! Speckle filter: small connected patches of disparity are invalidated (as OpenCV's
//! `filterSpeckles`). Not in the stereo fruit-tree paper; window matchers leave isolated islands of wrong
//! disparity where a window locks onto a neighbouring surface, and such islands are small.

/// Invalidates (`+∞`) every 4-connected patch of fewer than `min_region_px` valid pixels,
/// where neighbours belong to one patch when their disparities differ by at most
/// `max_step_px`. Returns the number of pixels invalidated. O(pixels).
///
/// `disparity_px` is row-major `width × height`; a shorter slice is left untouched.
pub fn filter_speckles(
    disparity_px: &mut [f32],
    width: usize,
    height: usize,
    min_region_px: usize,
    max_step_px: f32,
) -> usize {
    let n = width * height;
    if min_region_px <= 1 || disparity_px.len() < n {
        return 0;
    }
    const UNSEEN: u32 = u32::MAX;
    let mut label = vec![UNSEEN; n];
    let mut stack: Vec<u32> = Vec::new();
    let mut region: Vec<u32> = Vec::new();
    let mut removed = 0usize;
    for start in 0..n {
        if label[start] != UNSEEN || !disparity_px[start].is_finite() {
            continue;
        }
        region.clear();
        stack.push(start as u32);
        label[start] = start as u32;
        while let Some(i) = stack.pop() {
            let i = i as usize;
            region.push(i as u32);
            let (x, y, d) = (i % width, i / width, disparity_px[i]);
            let mut visit = |j: usize| {
                if label[j] == UNSEEN
                    && disparity_px[j].is_finite()
                    && (disparity_px[j] - d).abs() <= max_step_px
                {
                    label[j] = start as u32;
                    stack.push(j as u32);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < width {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - width);
            }
            if y + 1 < height {
                visit(i + width);
            }
        }
        if region.len() < min_region_px {
            removed += region.len();
            for &i in &region {
                disparity_px[i as usize] = f32::INFINITY;
            }
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn removes_small_islands_only() {
        let (w, h) = (10, 6);
        let mut d = vec![50.0f32; w * h];
        // A 2×2 island at a very different disparity, and one invalid pixel.
        for (x, y) in [(2, 2), (3, 2), (2, 3), (3, 3)] {
            d[y * w + x] = 80.0;
        }
        d[w * 5 + 9] = f32::INFINITY;
        let removed = filter_speckles(&mut d, w, h, 5, 1.0);
        assert_eq!(removed, 4);
        assert!(!d[2 * w + 2].is_finite() && d[0] == 50.0);
        assert_eq!(d.iter().filter(|v| v.is_finite()).count(), w * h - 5);
        // A smooth ramp is one region, however steep overall.
        let mut ramp: Vec<f32> = (0..w * h).map(|i| (i % w) as f32 * 0.9).collect();
        assert_eq!(filter_speckles(&mut ramp, w, h, 50, 1.0), 0);
        assert_eq!(filter_speckles(&mut ramp, w, h, 61, 1.0), 60);
    }
}
