//! Stage 7 (our addition) — is the reconstruction believable? The papers assume a true
//! pair of overlapping UAV shots; given two unrelated images, or a pair whose depth lies
//! outside the disparity search, the pipeline still triangulates whatever correlates best
//! and builds a crown from it. Three measurements on the accepted matches tell those
//! cases apart from a true pair:
//!
//! - **how many** matches passed the ratio test: a skeleton through a handful of points
//!   is not a crown;
//! - **how well** the matched windows correlate: the median best score `c` (eq. 5 of Xu et
//!   al., the sum of three channel correlations, at most 3). On true pairs (the synthetic
//!   canopy, Middlebury Aloe) it is 2.85–2.88; on unrelated aerial tiles 1.46–1.6;
//! - **where** they matched: a match at the end of the disparity search is a bound, not a
//!   measurement (identical images give d = d_min for three quarters of the matches).

use super::matching::RegionMatch;
use super::params::{MatchParams, QualityParams};
use crate::geometry::median;
use std::fmt;

/// A reason to doubt a crown reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum CrownWarning {
    /// Fewer accepted matches than [`QualityParams::min_matches`].
    FewMatches {
        /// Accepted matches.
        accepted: usize,
        /// The least that makes a crown.
        min: usize,
    },
    /// The median best score of the accepted matches lies below
    /// [`QualityParams::min_median_score`].
    WeakCorrelation {
        /// Median `c` of eq. 5 (−3..3).
        median_score: f64,
        /// The threshold.
        min: f64,
    },
    /// A larger share of the matches than [`QualityParams::max_bound_share`] lies at
    /// the smallest or largest disparity searched.
    AtSearchBound {
        /// Share of the accepted matches within 0.5 px of either bound.
        share: f64,
        /// Smallest disparity searched, pixels.
        min_px: u32,
        /// Largest disparity searched, pixels.
        max_px: u32,
    },
}

impl fmt::Display for CrownWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            CrownWarning::FewMatches { accepted, min } => write!(
                f,
                "only {accepted} matches passed the ratio test (a crown needs {min}): the \
                 skeleton rests on too few points"
            ),
            CrownWarning::WeakCorrelation { median_score, min } => write!(
                f,
                "the matched windows correlate weakly (median score {median_score:.2} of 3, \
                 expected at least {min:.1}): the images may not show the same scene, or the \
                 rig (--tx, --ty) does not match them"
            ),
            CrownWarning::AtSearchBound {
                share,
                min_px,
                max_px,
            } => write!(
                f,
                "{:.0}% of the matches lie at the edge of the disparity search ({min_px}–{max_px} \
                 px): their depth is a bound, not a measurement; widen --dmin/--dmax or check \
                 that the images differ",
                100.0 * share
            ),
        }
    }
}

/// The warnings of a set of accepted matches, in the order of [`CrownWarning`]'s variants.
pub fn assess(
    accepted: &[RegionMatch],
    matching: &MatchParams,
    q: &QualityParams,
) -> Vec<CrownWarning> {
    let mut out = Vec::new();
    if accepted.len() < q.min_matches {
        out.push(CrownWarning::FewMatches {
            accepted: accepted.len(),
            min: q.min_matches,
        });
    }
    if accepted.is_empty() {
        return out;
    }
    let median_score = median(accepted.iter().map(|m| m.score).collect()).unwrap_or(0.0);
    if median_score < q.min_median_score {
        out.push(CrownWarning::WeakCorrelation {
            median_score,
            min: q.min_median_score,
        });
    }
    let (lo, hi) = (
        f64::from(matching.disparity_min_px),
        f64::from(matching.disparity_max_px),
    );
    let at_bound = accepted
        .iter()
        .filter(|m| m.disparity_px <= lo + 0.5 || m.disparity_px >= hi - 0.5)
        .count();
    let share = at_bound as f64 / accepted.len() as f64;
    if share > q.max_bound_share {
        out.push(CrownWarning::AtSearchBound {
            share,
            min_px: matching.disparity_min_px,
            max_px: matching.disparity_max_px,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(disparity_px: f64, score: f64) -> RegionMatch {
        RegionMatch {
            region_id: 0,
            u1: 0.0,
            v1: 0.0,
            u2: disparity_px,
            v2: 0.0,
            disparity_px,
            score,
            ratio: 0.3,
        }
    }

    #[test]
    fn each_warning_fires_on_its_own_case_only() {
        let p = MatchParams::default(); // d ∈ [1, 64]
        let q = QualityParams::default();
        let good: Vec<RegionMatch> = (0..40).map(|i| m(10.0 + i as f64, 2.9)).collect();
        assert!(assess(&good, &p, &q).is_empty());
        assert_eq!(
            assess(&good[..5], &p, &q),
            vec![CrownWarning::FewMatches {
                accepted: 5,
                min: 20
            }]
        );
        let weak: Vec<RegionMatch> = good.iter().map(|g| m(g.disparity_px, 1.5)).collect();
        assert!(matches!(
            assess(&weak, &p, &q)[..],
            [CrownWarning::WeakCorrelation { median_score, .. }] if median_score == 1.5
        ));
        // 11 of 40 at d = 1 or 64: 27.5 % > 25 %; 10 of 40 is not.
        let mut bound = good.clone();
        for b in bound.iter_mut().take(6) {
            *b = m(1.2, 2.9);
        }
        for b in bound.iter_mut().skip(6).take(4) {
            *b = m(63.6, 2.9);
        }
        assert!(assess(&bound, &p, &q).is_empty());
        bound[10] = m(1.0, 2.9);
        assert!(matches!(
            assess(&bound, &p, &q)[..],
            [CrownWarning::AtSearchBound { share, .. }] if (share - 0.275).abs() < 1e-12
        ));
        assert_eq!(
            assess(&[], &p, &q),
            vec![CrownWarning::FewMatches {
                accepted: 0,
                min: 20
            }]
        );
        assert!(CrownWarning::FewMatches {
            accepted: 3,
            min: 20
        }
        .to_string()
        .contains("only 3 matches"));
    }
}
