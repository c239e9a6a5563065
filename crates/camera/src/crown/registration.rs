//! Mean geometric registration error `En` of the accepted matches (Xu et al. §3.1.4,
//! eqs. 9–10; Sun et al. Table 2).
//!
//! A homography `X₂ = H X₁` is fitted to the matched feature points by the normalised DLT
//! ([`crate::geometry::fit_homography_dlt`]) and `En` is the mean of the forward and
//! backward transfer distances. For a crown (not a plane) `En` is not zero even with
//! perfect matches; the papers use it to compare matchings and thresholds.

use super::matching::RegionMatch;
use crate::geometry::{fit_homography_dlt, mean_registration_error, Vec2};

/// `En` of eq. 10 over `matches`, pixels; `None` with fewer than 4 matches or a degenerate
/// fit.
pub fn registration_error(matches: &[RegionMatch]) -> Option<f64> {
    let src: Vec<Vec2> = matches.iter().map(|m| Vec2::new(m.u1, m.v1)).collect();
    let dst: Vec<Vec2> = matches.iter().map(|m| Vec2::new(m.u2, m.v2)).collect();
    let h = fit_homography_dlt(&src, &dst)?;
    mean_registration_error(&h, &src, &dst)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(u1: f64, v1: f64, du: f64) -> RegionMatch {
        RegionMatch {
            region_id: 1,
            u1,
            v1,
            u2: u1 + du,
            v2: v1,
            disparity_px: du,
            score: 3.0,
            ratio: 0.0,
        }
    }

    #[test]
    fn a_pure_shift_registers_exactly_and_outliers_raise_en() {
        let good: Vec<RegionMatch> = (0..10)
            .map(|i| m((i * 13 % 50) as f64, (i * 7 % 30) as f64, -8.0))
            .collect();
        assert!(registration_error(&good).unwrap() < 1e-6);
        let mut bad = good.clone();
        bad[3].u2 += 20.0;
        assert!(registration_error(&bad).unwrap() > 0.5);
        assert!(registration_error(&good[..3]).is_none());
    }
}
