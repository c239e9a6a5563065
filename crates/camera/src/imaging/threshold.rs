//! Global thresholding: Otsu's method (Otsu 1979), used to make the branch mask when no
//! mask image is given (the stereo fruit-tree paper Fig. 1, "binary image of branch").

/// Otsu's threshold of a 256-bin histogram: the level `t` maximising the between-class
/// variance of `{v ≤ t}` and `{v > t}`.
///
/// Returns `None` when the histogram is empty or holds a single grey level (no split
/// exists).
pub fn otsu_level(histogram: &[u64; 256]) -> Option<u8> {
    let total: u64 = histogram.iter().sum();
    if total == 0 || histogram.iter().filter(|&&c| c > 0).count() < 2 {
        return None;
    }
    let sum_all: f64 = histogram
        .iter()
        .enumerate()
        .map(|(v, &c)| v as f64 * c as f64)
        .sum();
    let (mut w0, mut sum0) = (0f64, 0f64);
    let (mut best, mut best_var) = (0u8, -1f64);
    for (t, &c) in histogram.iter().enumerate().take(255) {
        w0 += c as f64;
        sum0 += t as f64 * c as f64;
        let w1 = total as f64 - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let (m0, m1) = (sum0 / w0, (sum_all - sum0) / w1);
        let var = w0 * w1 * (m0 - m1) * (m0 - m1);
        if var > best_var {
            best_var = var;
            best = t as u8;
        }
    }
    Some(best)
}

/// Histogram of 8-bit values.
pub fn histogram(values: impl IntoIterator<Item = u8>) -> [u64; 256] {
    let mut h = [0u64; 256];
    for v in values {
        h[v as usize] += 1;
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_two_modes() {
        let mut v = vec![40u8; 300];
        v.extend(std::iter::repeat_n(200u8, 100));
        v.extend([38, 41, 43, 198, 205]);
        let t = otsu_level(&histogram(v)).unwrap();
        assert!((43..198).contains(&t), "{t}");
    }

    #[test]
    fn otsu_matches_brute_force() {
        let v: Vec<u8> = (0..5000u32)
            .map(|i| ((i * i * 7 + i * 13) % 256) as u8 / 2 + (i % 3 * 60) as u8)
            .collect();
        let h = histogram(v.iter().copied());
        let t = otsu_level(&h).unwrap();
        let between = |t: usize| {
            let (a, b): (Vec<f64>, Vec<f64>) = (
                v.iter()
                    .filter(|&&x| x as usize <= t)
                    .map(|&x| x as f64)
                    .collect(),
                v.iter()
                    .filter(|&&x| x as usize > t)
                    .map(|&x| x as f64)
                    .collect(),
            );
            if a.is_empty() || b.is_empty() {
                return -1.0;
            }
            let ma = a.iter().sum::<f64>() / a.len() as f64;
            let mb = b.iter().sum::<f64>() / b.len() as f64;
            a.len() as f64 * b.len() as f64 * (ma - mb).powi(2)
        };
        let best = (0..255).map(between).fold(f64::MIN, f64::max);
        assert!((between(t as usize) - best).abs() <= 1e-9 * best);
    }

    #[test]
    fn single_level_has_no_threshold() {
        assert_eq!(otsu_level(&histogram([9u8; 10])), None);
        assert_eq!(otsu_level(&[0; 256]), None);
    }
}
