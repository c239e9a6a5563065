//! Our addition — is the branch model believable? The paper's pictures show dark branches
//! against a plain background; on a textured backdrop Otsu's threshold cuts the texture
//! instead, thinning turns it into thousands of few-pixel skeleton pieces, and the model
//! is a cloud of tiny frustums. Where the depth search misses the scene, few branch
//! pixels get a disparity and the model is thin or empty. Both are measured here and
//! reported as warnings; the result itself is unchanged.

use super::disparity::DisparityMap;
use super::mask::BinaryImage;
use super::model::BranchModel;
use std::fmt;

/// A reason to doubt a branch model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum BranchWarning {
    /// The median skeleton branch is shorter than the pruning length: the mask is
    /// fragmented (texture, noise), not a branching structure.
    Fragmented {
        /// Skeleton branches.
        branches: usize,
        /// Median skeleton pixels per branch.
        median_px: usize,
        /// The pruning length (the paper's 15 px).
        min_branch_px: usize,
    },
    /// Few mask pixels have a disparity in the searched range.
    SparseDisparity {
        /// Share of mask pixels with a valid disparity, 0..1.
        share: f64,
        /// The threshold.
        min: f64,
        /// Smallest disparity searched, pixels.
        d_min: u32,
        /// Largest disparity searched, pixels.
        d_max: u32,
    },
    /// No piece of the model has both ends in 3D: the model is empty.
    Empty,
}

impl fmt::Display for BranchWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            BranchWarning::Fragmented {
                branches,
                median_px,
                min_branch_px,
            } => write!(
                f,
                "the mask is fragmented: {branches} skeleton branches with a median of {median_px} \
                 px (branches shorter than {min_branch_px} px are spurs); the threshold does not \
                 separate the branches from the background (a textured backdrop?): give --mask, \
                 or try --channel or --foreground"
            ),
            BranchWarning::SparseDisparity {
                share,
                min,
                d_min,
                d_max,
            } => write!(
                f,
                "only {:.0}% of the mask's pixels have a disparity in {d_min}–{d_max} px \
                 (expected {:.0}%): the branches may lie outside the depth searched \
                 (--dmin/--dmax), or the images do not form a rectified pair",
                100.0 * share,
                100.0 * min
            ),
            BranchWarning::Empty => write!(
                f,
                "no piece of the model has a disparity at both ends: the model is empty"
            ),
        }
    }
}

/// The warnings of a reconstruction, in the order of [`BranchWarning`]'s variants.
pub fn assess(
    mask: &BinaryImage,
    disparity: &DisparityMap,
    model: &BranchModel,
    min_branch_px: usize,
    min_disparity_share: f64,
    (d_min, d_max): (u32, u32),
) -> Vec<BranchWarning> {
    let mut out = Vec::new();
    if let Some(median_px) = model.median_branch_px() {
        if median_px < min_branch_px {
            out.push(BranchWarning::Fragmented {
                branches: model.branches.len(),
                median_px,
                min_branch_px,
            });
        }
    }
    let (on_mask, with_d) = mask
        .pixels
        .iter()
        .zip(&disparity.disparity_px)
        .filter(|(&m, _)| m)
        .fold((0usize, 0usize), |(n, k), (_, d)| {
            (n + 1, k + usize::from(d.is_finite()))
        });
    if on_mask > 0 {
        let share = with_d as f64 / on_mask as f64;
        if share < min_disparity_share {
            out.push(BranchWarning::SparseDisparity {
                share,
                min: min_disparity_share,
                d_min,
                d_max,
            });
        }
    }
    if model.pieces.is_empty() {
        out.push(BranchWarning::Empty);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::branch::model::Branch;

    #[test]
    fn fragmented_sparse_and_empty_are_told_apart() {
        let mut mask = BinaryImage::new(10, 1);
        mask.pixels[..4].fill(true);
        let map = |valid: usize| DisparityMap {
            width: 10,
            height: 1,
            disparity_px: (0..10)
                .map(|i| if i < valid { 50.0 } else { f32::INFINITY })
                .collect(),
            stats: Default::default(),
        };
        let branches = |lens: &[usize]| BranchModel {
            branches: lens
                .iter()
                .map(|&skeleton_px| Branch {
                    skeleton_px,
                    vertices: Vec::new(),
                })
                .collect(),
            ..Default::default()
        };
        // 3 of 5 branches under 15 px: median 4 → fragmented; 1 of 4 mask pixels with a
        // disparity (25 %) is not below 25 %; no piece → empty.
        let w = assess(
            &mask,
            &map(1),
            &branches(&[4, 3, 40, 2, 90]),
            15,
            0.25,
            (48, 96),
        );
        assert_eq!(
            w,
            vec![
                BranchWarning::Fragmented {
                    branches: 5,
                    median_px: 4,
                    min_branch_px: 15
                },
                BranchWarning::Empty
            ]
        );
        let w = assess(&mask, &map(0), &branches(&[20, 30]), 15, 0.25, (48, 96));
        assert!(matches!(w[0], BranchWarning::SparseDisparity { share, .. } if share == 0.0));
        assert!(w[0].to_string().contains("48–96 px"));
    }
}
