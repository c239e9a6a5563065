//! Fruit-tree branch reconstruction from a binocular stereo pair, after *Rapid tree model
//! reconstruction for fruit harvesting robot system based on binocular stereo vision*
//! (the stereo fruit-tree paper; docs/pipeline.md, camera modules).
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
//! 6. one 12-sided frustum per piece, joined into one mesh (§4);
//! 7. warnings when the mask is fragmented, the disparity sparse or the model empty
//!    (our addition, [`quality`]).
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
pub mod quality;
pub mod speckle;
pub mod synthetic;
pub mod thinning;

pub use disparity::{compute_disparity, DisparityMap, DisparityStats};
pub use evaluate::{score_disparity, DisparityScore};
pub use graph::{trace_branches, SkeletonBranch};
pub use mask::{otsu_mask, otsu_mask_side, BinaryImage, OtsuMask};
pub use model::{build_model, Branch, BranchModel, BranchPiece, BranchVertex};
pub use params::*;
pub use prune::{end_points, prune_spurs, PruneReport};
pub use quality::BranchWarning;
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
    /// How the mask was obtained: `None` when given, else Otsu's level and side.
    pub otsu: Option<OtsuChoice>,
    /// Reasons to doubt the result (empty when none).
    pub warnings: Vec<BranchWarning>,
}

/// Otsu's level and the side of it taken as branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct OtsuChoice {
    /// Dark pixels are `≤ level`.
    pub level: u8,
    /// [`Foreground::Dark`] or [`Foreground::Bright`].
    pub foreground: Foreground,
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
            (b, None)
        }
        None => {
            let o = otsu_mask_side(left, &params.mask)?;
            let choice = OtsuChoice {
                level: o.level,
                foreground: o.foreground,
            };
            (o.mask, Some(choice))
        }
    };
    let (mask, otsu) = mask;
    // §2.1–2.2: thinning and pruning.
    let thin = yokoi_thin(&mask);
    let (skeleton, pruning) = prune_spurs(&thin, params.skeleton.min_branch_px);
    // §2–4: polylines, radii, 3D, frustums.
    let distance =
        euclidean_distance(&mask.pixels, mask.width, mask.height).expect("mask size is consistent");
    let branches = trace_branches(&skeleton);
    let model = build_model(
        &branches,
        &distance,
        &disparity,
        &mask.pixels,
        camera,
        &params.model,
    );
    let warnings = quality::assess(
        &mask,
        &disparity,
        &model,
        params.skeleton.min_branch_px,
        params.quality.min_disparity_share,
        (params.disparity.d_min, params.disparity.d_max),
    );
    Ok(BranchReconstruction {
        disparity,
        mask,
        skeleton,
        pruning,
        model,
        otsu,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;

    /// A thick Y: three capsules of radius `r` from a junction, with bumps on the outline
    /// that thinning turns into spurs.
    fn y_mask(w: usize, h: usize, r: f64) -> BinaryImage {
        let j = (60.0, 60.0);
        let ends = [(60.0, 130.0), (20.0, 15.0), (105.0, 20.0)];
        let seg_dist = |p: (f64, f64), a: (f64, f64), b: (f64, f64)| {
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let t = (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
            ((p.0 - a.0 - t * dx).powi(2) + (p.1 - a.1 - t * dy).powi(2)).sqrt()
        };
        let bumps = [(60.0 + r, 100.0), (60.0 - r, 85.0), (35.0, 40.0)];
        let mut m = BinaryImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let p = (x as f64, y as f64);
                let arm = ends.iter().any(|&e| seg_dist(p, j, e) <= r);
                let bump = bumps
                    .iter()
                    .any(|&b| (p.0 - b.0).powi(2) + (p.1 - b.1).powi(2) <= 9.0);
                m.pixels[y * w + x] = arm || bump;
            }
        }
        m
    }

    #[test]
    fn y_mask_prunes_to_three_end_points() {
        let m = y_mask(130, 145, 6.0);
        let thin = yokoi_thin(&m);
        let (pruned, report) = prune_spurs(&thin, 15);
        assert!(report.end_points_before > 3, "{report:?}");
        assert_eq!(end_points(&pruned).len(), 3, "{report:?}");
        assert_eq!(report.end_points_after, 3);
        // Still one connected skeleton with one junction: 3 branches.
        assert_eq!(trace_branches(&pruned).len(), 3);
        // Without pruning the spurs stay.
        assert!(end_points(&thin).len() > 3);
    }

    #[test]
    fn radii_from_the_distance_transform_are_within_a_pixel() {
        for r in [3.0, 5.5, 9.0] {
            let m = y_mask(130, 145, r);
            let (skel, _) = prune_spurs(&yokoi_thin(&m), 15);
            let dist = euclidean_distance(&m.pixels, m.width, m.height).unwrap();
            let disp = DisparityMap {
                width: m.width,
                height: m.height,
                disparity_px: vec![60.0; m.width * m.height],
                stats: DisparityStats::default(),
            };
            let cam = StereoCamera::centered(600.0, 0.1, 130, 145);
            // Tolerance 0: a vertex at every bend of the digital line, so radii are sampled
            // all along the arms.
            let fine = BranchModelParams {
                polyline_tolerance_px: 0.0,
                ..Default::default()
            };
            let model = build_model(&trace_branches(&skel), &dist, &disp, &m.pixels, &cam, &fine);
            let mut checked = 0;
            for v in model.branches.iter().flat_map(|b| &b.vertices) {
                // Away from the junction (60, 60), the bumps and the rounded arm ends.
                let near = |x: f64, y: f64, d: f64| (v.u_px - x).hypot(v.v_px - y) < d;
                let bumps = [(60.0 + r, 100.0), (60.0 - r, 85.0), (35.0, 40.0)];
                if near(60.0, 60.0, 2.5 * r) || bumps.iter().any(|b| near(b.0, b.1, r + 4.0)) {
                    continue;
                }
                if [(60.0, 130.0), (20.0, 15.0), (105.0, 20.0)]
                    .iter()
                    .any(|e| near(e.0, e.1, r + 1.5))
                {
                    continue;
                }
                checked += 1;
                assert!(
                    (v.radius_px - r).abs() <= 1.0,
                    "r {r}: vertex at {},{} has {}",
                    v.u_px,
                    v.v_px,
                    v.radius_px
                );
                // Z = f·B/d, R = r·Z/f.
                let z = 600.0 * 0.1 / 60.0;
                assert!((v.point_m.unwrap().z - z).abs() < 1e-12);
                assert!((v.radius_m.unwrap() - v.radius_px * z / 600.0).abs() < 1e-12);
            }
            assert!(checked >= 3, "r {r}: {checked} vertices checked");
            // One frustum per piece, 24 vertices each.
            assert_eq!(model.mesh.vertices.len(), 24 * model.pieces.len());
        }
    }

    #[test]
    fn frustum_vertices_lie_at_the_piece_radii_around_its_axis() {
        // A straight branch across a constant disparity: one piece.
        let (w, h) = (120, 40);
        let mut m = BinaryImage::new(w, h);
        for y in 15..26 {
            for x in 10..110 {
                m.pixels[y * w + x] = true;
            }
        }
        let disp = DisparityMap {
            width: w,
            height: h,
            disparity_px: vec![50.0; w * h],
            stats: DisparityStats::default(),
        };
        let dist = euclidean_distance(&m.pixels, w, h).unwrap();
        let (skel, _) = prune_spurs(&yokoi_thin(&m), 15);
        let cam = StereoCamera::centered(500.0, 0.12, w as u32, h as u32);
        let model = build_model(
            &trace_branches(&skel),
            &dist,
            &disp,
            &m.pixels,
            &cam,
            &BranchModelParams::default(),
        );
        assert!(!model.pieces.is_empty());
        for (i, piece) in model.pieces.iter().enumerate() {
            let axis = (piece.top_m - piece.bottom_m).normalize();
            let verts: &[Vec3] = &model.mesh.vertices[24 * i..24 * (i + 1)];
            for (k, v) in verts.iter().enumerate() {
                let (base, want) = if k < 12 {
                    (piece.bottom_m, piece.r_bottom_m)
                } else {
                    (piece.top_m, piece.r_top_m)
                };
                let off = v - base;
                assert!(
                    (axis.cross(&off).norm() - want).abs() < 1e-9,
                    "vertex {k} off radius"
                );
                assert!(off.dot(&axis).abs() < 1e-9, "vertex {k} not on its end cap");
            }
            // Z = f·B/d = 1.2 m at both ends.
            assert!((piece.bottom_m.z - 1.2).abs() < 1e-12 && (piece.top_m.z - 1.2).abs() < 1e-12);
        }
    }

    #[test]
    fn reconstruct_runs_the_pipeline_and_rejects_bad_input() {
        // The whole branch lies right of x = d + n, where disparity 70 can be searched.
        let synthetic::SyntheticPair {
            left: l,
            right: r,
            mask,
            ..
        } = synthetic::cylinder_pair(200, 120, [(100.0, 10.0), (190.0, 110.0)], 9.0, 70, 52);
        let rgb = |g: &GrayImage| image::DynamicImage::ImageLuma8(g.clone()).to_rgb8();
        let (lc, rc) = (rgb(&l), rgb(&r));
        let cam = StereoCamera::centered(700.0, 0.1, 200, 120);
        let p = BranchParams::default();
        let rec = reconstruct(&lc, &rc, Some(&mask), &cam, &p).unwrap();
        assert_eq!(rec.model.branches.len(), 1);
        assert!(!rec.model.pieces.is_empty());
        // Depth of the branch: f·B/70 = 1 m.
        for pc in &rec.model.pieces {
            assert!((pc.bottom_m.z - 1.0).abs() < 0.01, "{}", pc.bottom_m.z);
        }
        // Bad input: empty mask, mask of another size, images of different sizes.
        let empty = GrayImage::new(200, 120);
        let e = reconstruct(&lc, &rc, Some(&empty), &cam, &p)
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(e.contains("no foreground"), "{e}");
        let e = reconstruct(&lc, &rc, Some(&GrayImage::new(10, 10)), &cam, &p)
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(e.contains("mask is 10×10"), "{e}");
        let small = image::RgbImage::new(199, 120);
        assert!(reconstruct(&lc, &small, None, &cam, &p).is_err());
        let bad_cam = StereoCamera {
            baseline_m: 0.0,
            ..cam
        };
        assert!(reconstruct(&lc, &rc, None, &bad_cam, &p).is_err());
    }
}
