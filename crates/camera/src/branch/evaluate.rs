//! Scoring a disparity map against ground truth (Middlebury conventions: bad-δ is the
//! share of valid estimates more than δ pixels off).

use super::disparity::DisparityMap;
use crate::{Error, Result};

/// Accuracy of a disparity map over the pixels whose ground truth is known and in range.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DisparityScore {
    /// Pixels scored: ground truth finite, positive and within the range.
    pub scored: usize,
    /// Scored pixels with a valid estimate.
    pub valid: usize,
    /// `valid / scored`.
    pub density: f64,
    /// Share of valid estimates with |d − GT| > 1 px, percent.
    pub bad1_pct: f64,
    /// Share of valid estimates with |d − GT| > 2 px, percent.
    pub bad2_pct: f64,
    /// Mean |d − GT| over valid estimates, pixels.
    pub mae_px: f64,
}

/// Scores `map` against `truth_px` (row-major, same size; unknown = non-finite or ≤ 0) on
/// the pixels whose truth lies in `[lo_px, hi_px]`.
pub fn score_disparity(
    map: &DisparityMap,
    truth_px: &[f32],
    lo_px: f32,
    hi_px: f32,
) -> Result<DisparityScore> {
    if truth_px.len() != map.disparity_px.len() {
        return Err(Error::Input(format!(
            "ground truth has {} pixels, the disparity map {}",
            truth_px.len(),
            map.disparity_px.len()
        )));
    }
    let (mut scored, mut valid, mut bad1, mut bad2, mut abs) =
        (0usize, 0usize, 0usize, 0usize, 0f64);
    for (&d, &t) in map.disparity_px.iter().zip(truth_px) {
        if !(t.is_finite() && t > 0.0 && t >= lo_px && t <= hi_px) {
            continue;
        }
        scored += 1;
        if !d.is_finite() {
            continue;
        }
        valid += 1;
        let e = (d - t).abs() as f64;
        abs += e;
        bad1 += (e > 1.0) as usize;
        bad2 += (e > 2.0) as usize;
    }
    let pct = |n: usize| 100.0 * n as f64 / valid.max(1) as f64;
    Ok(DisparityScore {
        scored,
        valid,
        density: valid as f64 / scored.max(1) as f64,
        bad1_pct: pct(bad1),
        bad2_pct: pct(bad2),
        mae_px: abs / valid.max(1) as f64,
    })
}
