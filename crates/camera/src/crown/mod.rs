//! Tree-crown reconstruction from two UAV images, after Xu et al., *3D Reconstruction of
//! Tree-Crown Based on the UAV Aerial Images* (Xu et al.) and Sun et al., *3D
//! reconstruction of tree and limb based on aerial image of UAV* (Sun et al.).
//!
//! The pipeline, one stage per file, as the papers' steps:
//!
//! 1. [`input`] — the two images, a crop and the background mask (a mask image or an
//!    excess-green threshold; the papers' GrabCut / BgCut is out of scope);
//! 2. [`regions`] — Sobel gradient (eq. 2), opening then closing (eq. 3), Vincent–Soille
//!    [`watershed`] (over-segmentation wanted), region centroids as feature points (eq. 8)
//!    and their size statistics (Sun et al. Table 1);
//! 3. [`matching`] — local area correlation coefficient summed over R, G, B (eqs. 5–7),
//!    the region's bounding box as window, searched along the flight direction within a
//!    disparity range; ratio test `K = second / best ≤ 0.91`;
//!    [`registration`] — the mean geometric registration error `En` (eq. 10);
//! 4. [`depth`] — triangulation with `R₁ = R₂ = I`, `T = (Tx, Ty, 0)` (eqs. 11–15);
//! 5. [`skeleton`] — main trunk through the highest point, 30° branches to the nearest
//!    points, depth ≤ 4 (Xu et al. §3.3);
//! 6. [`lsystem`] — the skeleton as a bracketed L-system string, drawn by a 3D turtle
//!    (H, L, U) into frustum limbs and leaf quads;
//! 7. [`quality`] (our addition) — warnings when the matches do not look like a true
//!    pair: too few, weakly correlated, or piled at the end of the disparity search.
//!
//! The core does no I/O: the CLI loads the images (`io::image`) and writes the mesh
//! (`io::mesh`).
//!
//! # Example
//! ```
//! use trunkline_camera::crown::{reconstruct, CrownParams, StereoRig};
//! // A random texture on a plane 40 m below the camera, the camera moving along v.
//! let rig = StereoRig { fu_px: 800.0, fv_px: 800.0, u0_px: 32.0, v0_px: 32.0, tx_m: 0.0, ty_m: 1.0 };
//! let shift = 20; // fv·Ty / Z pixels
//! let tex = |x: u32, y: u32| {
//!     let h = (x.wrapping_mul(2654435761) ^ y.wrapping_mul(40503)).wrapping_mul(2246822519);
//!     image::Rgb([(h >> 8) as u8, (h >> 16) as u8, (h >> 24) as u8])
//! };
//! let img1 = image::RgbImage::from_fn(64, 64, |x, y| tex(x, y + 100));
//! let img2 = image::RgbImage::from_fn(64, 64, |x, y| tex(x, y + 100 - shift));
//! let out = reconstruct(&img1, &img2, None, &rig, &CrownParams::default()).unwrap();
//! assert!(!out.points.is_empty());
//! assert!(out.points.iter().all(|p| (p.camera_m.z - 40.0).abs() < 1.0));
//! ```

mod correlation;
pub mod depth;
pub mod input;
pub mod lsystem;
pub mod matching;
pub mod params;
pub mod quality;
pub mod regions;
pub mod registration;
pub mod skeleton;
pub mod synthetic;
pub mod watershed;

pub use depth::CrownPoint;
pub use lsystem::CrownModel;
pub use matching::{MatchSet, RegionMatch};
pub use params::{
    CrownModelParams, CrownParams, CrownSkeletonParams, InputParams, MatchParams, PixelRect,
    QualityParams, RegionParams, StereoRig,
};
pub use quality::CrownWarning;
pub use regions::{FeatureRegion, FeatureRegions, RegionSizeStats};
pub use skeleton::{Limb, Skeleton, TreeFrame};

use crate::geometry::Vec3;
use crate::{Error, Result};
use image::{GrayImage, RgbImage};

/// Everything [`reconstruct`] found. Pixel positions are in the input images (before the
/// crop); 3D positions are in camera 1's frame ([`CrownPoint::camera_m`]) and, for the
/// skeleton and model, in the tree frame ([`TreeFrame`]).
#[derive(Debug, Clone)]
pub struct CrownReconstruction {
    /// Feature regions of image 1 and their size statistics.
    pub regions: FeatureRegions,
    /// Best match of every region, before the ratio test.
    pub candidates: MatchSet,
    /// The matches that passed the ratio test.
    pub accepted: Vec<RegionMatch>,
    /// Mean geometric registration error `En` of eq. 10, pixels (`None` with fewer than 4
    /// accepted matches or a degenerate homography).
    pub registration_error_px: Option<f64>,
    /// Triangulated feature points.
    pub points: Vec<CrownPoint>,
    /// Camera → tree frame.
    pub frame: TreeFrame,
    /// The feature points in the tree frame (same order as `points`).
    pub points_tree_m: Vec<Vec3>,
    /// Crown skeleton (tree frame).
    pub skeleton: Skeleton,
    /// L-system string and mesh (tree frame).
    pub model: CrownModel,
    /// Reasons to doubt the result (empty when it looks like a true pair).
    pub warnings: Vec<CrownWarning>,
}

/// Output of [`find_matches`].
#[derive(Debug, Clone)]
pub struct FoundMatches {
    /// Feature regions of image 1.
    pub regions: FeatureRegions,
    /// Best match of every region, before the ratio test.
    pub candidates: MatchSet,
}

/// Stages 1–3 (feature regions and their matches, before the ratio test), for
/// evaluations that sweep the threshold `K`. Positions are in the input images' pixels.
pub fn find_matches(
    image1: &RgbImage,
    image2: &RgbImage,
    mask: Option<&GrayImage>,
    rig: &StereoRig,
    params: &CrownParams,
) -> Result<FoundMatches> {
    params.validate()?;
    rig.validate()?;
    let pair = input::prepare(image1, image2, mask, &params.input)?;
    let mut regions = regions::extract_regions(&pair.image1, pair.mask.as_ref(), &params.regions)?;
    let mut set = matching::match_regions(
        &pair.image1,
        &pair.image2,
        &regions.regions,
        rig.flight_vector(),
        &params.matching,
    )?;
    // Back to the input images' pixels.
    let [ox, oy] = pair.offset_px;
    if ox != 0 || oy != 0 {
        for r in &mut regions.regions {
            r.centroid_px[0] += f64::from(ox);
            r.centroid_px[1] += f64::from(oy);
            r.bbox.u_min += ox;
            r.bbox.u_max += ox;
            r.bbox.v_min += oy;
            r.bbox.v_max += oy;
        }
        for m in &mut set.candidates {
            m.u1 += f64::from(ox);
            m.u2 += f64::from(ox);
            m.v1 += f64::from(oy);
            m.v2 += f64::from(oy);
        }
    }
    Ok(FoundMatches {
        regions,
        candidates: set,
    })
}

/// The whole pipeline on one image pair.
///
/// Parameters: `image1`, `image2` — the two UAV images (same size); `mask` — crown pixels
/// of image 1 (non-zero), or `None` (then `params.input.excess_green_min`, if set, makes
/// one); `rig` — intrinsics and translation; `params` — every stage's parameters.
///
/// Errors: invalid parameters or rig, images of different sizes, a mask of the wrong size
/// or with no crown pixel, and no match surviving the ratio test (nothing to model).
pub fn reconstruct(
    image1: &RgbImage,
    image2: &RgbImage,
    mask: Option<&GrayImage>,
    rig: &StereoRig,
    params: &CrownParams,
) -> Result<CrownReconstruction> {
    let FoundMatches {
        regions,
        candidates,
    } = find_matches(image1, image2, mask, rig, params)?;
    let accepted = candidates.accepted(params.matching.ratio_max);
    let registration_error_px = registration::registration_error(&accepted);
    let points = depth::triangulate_matches(rig, &accepted);
    let frame = TreeFrame::from_points(&points).ok_or_else(|| {
        Error::Input(format!(
            "no 3D point: {} regions, {} matched, none passed the ratio test K ≤ {} with a positive depth",
            regions.regions.len(),
            candidates.candidates.len(),
            params.matching.ratio_max
        ))
    })?;
    let points_tree_m: Vec<Vec3> = points
        .iter()
        .map(|p| frame.tree_from_camera(&p.camera_m))
        .collect();
    let skeleton = skeleton::build_skeleton(&points_tree_m, &params.skeleton)?;
    let model = lsystem::build_model(&skeleton, &params.model)?;
    let warnings = quality::assess(&accepted, &params.matching, &params.quality);
    Ok(CrownReconstruction {
        regions,
        candidates,
        accepted,
        registration_error_px,
        points,
        frame,
        points_tree_m,
        skeleton,
        model,
        warnings,
    })
}
