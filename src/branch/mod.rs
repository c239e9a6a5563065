//! Fruit-tree branch reconstruction from a binocular stereo pair, after *Rapid tree model
//! reconstruction for fruit harvesting robot system based on binocular stereo vision*
//! (paper 002; DESIGN.md §3).
//!
//! [`reconstruct`] runs the paper's steps, one module each:
//!
//! 1. disparity by window matching — NCC (eq. 3, or SAD/SSD, eqs. 1–2) with texture,
//!    similarity and uniqueness validation, O(1) per pixel and disparity ([`disparity`],
//!    [`cost`]);
//! 2. the binary branch mask, given or by Otsu's threshold ([`mask`]);
//! 3. Yokoi thinning with 8-connectivity (§2.1, [`thinning`]);
//! 4. spur pruning of end branches shorter than 15 px (§2.2, [`prune`]);
//! 5. skeleton branches ([`graph`]) → multi-segment polylines, radii from the exact
//!    distance transform, 3D points `Z = f·B/d` (§2–3, [`model`]);
//! 6. one 12-sided frustum per piece, joined into one mesh (§4).
//!
//! The core does no I/O: images come in as `image` buffers, results go out as structs.

pub mod cost;
pub mod disparity;
pub mod evaluate;
pub mod graph;
pub mod mask;
pub mod model;
pub mod params;
pub mod prefilter;
pub mod prune;
pub mod speckle;
pub mod thinning;

pub use disparity::{compute_disparity, DisparityMap, DisparityStats};
pub use evaluate::{score_disparity, DisparityScore};
pub use graph::{trace_branches, SkeletonBranch};
pub use mask::{otsu_mask, BinaryImage};
pub use model::{build_model, Branch, BranchModel, BranchPiece, BranchVertex};
pub use params::*;
pub use prune::{end_points, prune_spurs, PruneReport};
pub use thinning::yokoi_thin;

use crate::imaging::euclidean_distance;
use crate::{Error, Result};
use image::{GrayImage, RgbImage};

/// Everything [`reconstruct`] produces.
#[derive(Debug, Clone)]
pub struct BranchReconstruction {
    /// Disparity map of the left image.
    pub disparity: DisparityMap,
    /// Branch mask.
    pub mask: BinaryImage,
    /// Pruned skeleton.
    pub skeleton: BinaryImage,
    /// What pruning removed.
    pub pruning: PruneReport,
    /// Branches, pieces and mesh.
    pub model: BranchModel,
}

/// Reconstructs the branches seen by a rectified stereo pair.
///
/// `mask` (the left image's branch mask, non-zero = branch) is used when given; otherwise
/// the mask is Otsu's threshold of the left image ([`MaskParams`]).
///
/// Errors on invalid parameters or camera, images of different sizes, a mask of another
/// size or without branch pixels, and whatever [`compute_disparity`] rejects.
pub fn reconstruct(
    left: &RgbImage,
    right: &RgbImage,
    mask: Option<&GrayImage>,
    camera: &StereoCamera,
    params: &BranchParams,
) -> Result<BranchReconstruction> {
    params.validate()?;
    camera.validate()?;
    // §3: grey images, disparity.
    let gray = |im: &RgbImage| image::DynamicImage::ImageRgb8(im.clone()).to_luma8();
    let disparity = compute_disparity(&gray(left), &gray(right), &params.disparity)?;
    // Fig. 1: binary branch image.
    let mask = match mask {
        Some(m) => {
            if m.dimensions() != left.dimensions() {
                return Err(Error::Input(format!(
                    "mask is {}×{} but the images are {}×{}",
                    m.width(),
                    m.height(),
                    left.width(),
                    left.height()
                )));
            }
            let b = BinaryImage::from_gray(m);
            mask::require_foreground(&b)?;
            b
        }
        None => otsu_mask(left, &params.mask)?,
    };
    // §2.1–2.2: thinning and pruning.
    let thin = yokoi_thin(&mask);
    let (skeleton, pruning) = prune_spurs(&thin, params.skeleton.min_branch_px);
    // §2–4: polylines, radii, 3D, frustums.
    let distance = euclidean_distance(&mask.pixels, mask.width, mask.height).expect("mask size is consistent");
    let branches = trace_branches(&skeleton);
    let model = build_model(&branches, &distance, &disparity, &mask.pixels, camera, &params.model);
    Ok(BranchReconstruction {
        disparity,
        mask,
        skeleton,
        pruning,
        model,
    })
}
