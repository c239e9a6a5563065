//! Parameters of the crown module ([`CrownParams`], `Default` = the papers' values where
//! they give one) and the camera pair ([`StereoRig`], calibration, no default).

use crate::imaging::morphology::StructuringElement;
use crate::Result;

pub use super::watershed::Connectivity;

/// A pixel rectangle `[x, x + width) × [y, y + height)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PixelRect {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width in pixels (> 0).
    pub width: u32,
    /// Height in pixels (> 0).
    pub height: u32,
}

/// Stage 1 — image input (Xu et al. §3: "we intercept the same size of 128 × 128 as the
/// crown area of two successive aerial images manually").
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InputParams {
    /// Crop applied to both images (and the mask) before anything else; `None` keeps the
    /// whole image. Results are reported in the uncropped images' pixels. Default `None`.
    pub crop: Option<PixelRect>,
    /// Colour-threshold background removal used when no mask image is given: a pixel is
    /// crown when its excess-green index `2G − R − B` is at least this value (−510..=510).
    /// `None` keeps every pixel. The papers use GrabCut/BgCut, which is out of scope.
    /// Default `None`.
    pub excess_green_min: Option<i32>,
}

/// Stage 2 — feature regions (Xu et al. §3.1.1, Sun et al. §2).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RegionParams {
    /// Structuring element of the opening-then-closing smoothing of the gradient (eq. 3).
    /// Papers: size not given. Default: 3 × 3 square (radius 1).
    pub structuring_element: StructuringElement,
    /// Gradient floor `g_θ` of eq. 4: the relief is `max(grad, g_θ)`, which merges the
    /// shallow basins below it. Grey-level gradient units (Sobel magnitude, 0..=1443).
    /// Papers: value not given. Default 0 (no floor: full over-segmentation).
    pub gradient_floor: u16,
    /// Watershed neighbourhood. Papers: not given. Default 4-connectivity.
    pub connectivity: Connectivity,
}

impl Default for RegionParams {
    fn default() -> Self {
        RegionParams {
            structuring_element: StructuringElement::Square { radius: 1 },
            gradient_floor: 0,
            connectivity: Connectivity::Four,
        }
    }
}

/// Stage 3 — region matching by the local area correlation coefficient (Xu et al.
/// §3.1.2–3.1.3, Sun et al. §2).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatchParams {
    /// Smallest displacement searched along the flight direction, pixels (≥ 1; depth is
    /// `f·|T| / disparity`). Papers: "the image disparity constraints … restrict the
    /// searching area", no values. Default 1.
    pub disparity_min_px: u32,
    /// Largest displacement searched along the flight direction, pixels. Default 64.
    pub disparity_max_px: u32,
    /// Half width of the search band across the flight direction, pixels (0 = the
    /// epipolar line only, right for a rectified pair). Default 0.
    pub cross_track_slack_px: u32,
    /// Smallest half size of the correlation window, pixels: the window is the region's
    /// bounding box (Xu et al. after eq. 6), but a 1-pixel region needs some support.
    /// Papers: not given. Default 2 (a 5 × 5 window at least).
    pub window_half_min_px: u32,
    /// Largest half size of the correlation window, pixels. Papers: not given (their
    /// 128 × 128 crowns have regions of 40–150 pixels, boxes of ~7–14 px). Default 3
    /// (7 × 7): larger windows straddle depth edges. On Middlebury (K ≤ 0.91, with the
    /// cross-check) the share of matches within 1 px is 0.967 / 0.965 (Aloe / Flowerpots)
    /// with 3, 0.937 / 0.892 with 7; without cross-check and a cap of 15, 0.807 / 0.749.
    pub window_half_max_px: u32,
    /// Ratio test: reject a match when `K = second-best / best` correlation exceeds this
    /// (Xu et al. §4 and 001 §4: 0.91). Must lie in (0, 1]. Default 0.91.
    pub ratio_max: f64,
    /// Smallest accepted best score `c` (eq. 5, range −3..3). Papers: "if the current
    /// areas … are matched, the value correlation coefficient is close to 1" (per channel),
    /// no threshold. Default 0 (any positive score).
    pub score_min: f64,
    /// Left–right consistency: search the matched window back in image 1 (same window,
    /// same range, opposite direction) and reject the match when the best back position
    /// lies farther than this from the region's centre, pixels; `None` switches it off.
    /// Not in the papers: it removes occlusion mismatches the ratio test keeps (Middlebury
    /// Aloe, K ≤ 0.91, window cap 7: 0.83 → 0.94 of matches within 1 px). Default
    /// `Some(0.0)`.
    pub cross_check_px: Option<f64>,
    /// Refine the best disparity to sub-pixel by a parabola through the scores at
    /// `d − 1, d, d + 1`. Papers: integer search. Default `true`.
    pub subpixel: bool,
}

impl Default for MatchParams {
    fn default() -> Self {
        MatchParams {
            disparity_min_px: 1,
            disparity_max_px: 64,
            cross_track_slack_px: 0,
            window_half_min_px: 2,
            window_half_max_px: 3,
            ratio_max: 0.91,
            score_min: 0.0,
            cross_check_px: Some(0.0),
            subpixel: true,
        }
    }
}

/// Stage 5 — skeleton (Xu et al. §3.3 (i)–(v), Sun et al. §3.2).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CrownSkeletonParams {
    /// Angle between a new trunk and the trunk it grows from, radians. Papers: 30°.
    pub branch_angle_rad: f64,
    /// Deepest trunk level; the main trunk has depth 1. Papers: 4.
    pub max_depth: u32,
}

impl Default for CrownSkeletonParams {
    fn default() -> Self {
        CrownSkeletonParams {
            branch_angle_rad: 30f64.to_radians(),
            max_depth: 4,
        }
    }
}

/// Stage 6 — L-system model geometry. The papers draw the model with OpenGL and give no
/// dimensions; these are this crate's choices.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CrownModelParams {
    /// Base radius of the main trunk as a fraction of the tree height. Default 0.03.
    pub trunk_radius_fraction: f64,
    /// Radius of a trunk of depth `d + 1` relative to depth `d`. Default 0.6.
    pub child_radius_ratio: f64,
    /// Radius at a trunk's end relative to its start. Default 0.6.
    pub tip_radius_ratio: f64,
    /// Leaf quads drawn at the end of every trunk without children. Default 6.
    pub leaves_per_tip: u32,
    /// Leaf quad side as a fraction of the tree height. Default 0.05.
    pub leaf_size_fraction: f64,
}

impl Default for CrownModelParams {
    fn default() -> Self {
        CrownModelParams {
            trunk_radius_fraction: 0.03,
            child_radius_ratio: 0.6,
            tip_radius_ratio: 0.6,
            leaves_per_tip: 6,
            leaf_size_fraction: 0.05,
        }
    }
}

/// Stage 7 (our addition) — when a reconstruction is doubtful ([`super::quality`]).
/// None of these change the result; they decide which warnings it carries.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QualityParams {
    /// Fewest accepted matches for a crown, count. Not in the papers (their crowns give
    /// 40–150 regions). Default 20.
    pub min_matches: usize,
    /// Smallest median best score `c` of the accepted matches (eq. 5, −3..3): a mean
    /// correlation of 2/3 per channel. True pairs give 2.85–2.88, unrelated aerial tiles
    /// 1.46–1.6. Default 2.0.
    pub min_median_score: f64,
    /// Largest share of accepted matches at the smallest or largest disparity searched,
    /// 0..1. Default 0.25.
    pub max_bound_share: f64,
}

impl Default for QualityParams {
    fn default() -> Self {
        QualityParams {
            min_matches: 20,
            min_median_score: 2.0,
            max_bound_share: 0.25,
        }
    }
}

/// Every parameter of the crown module, one part per stage.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CrownParams {
    /// Image input, crop and background.
    pub input: InputParams,
    /// Watershed feature regions.
    pub regions: RegionParams,
    /// Region matching.
    pub matching: MatchParams,
    /// Skeleton.
    pub skeleton: CrownSkeletonParams,
    /// Model geometry.
    pub model: CrownModelParams,
    /// When to warn that the result is doubtful.
    pub quality: QualityParams,
}

use trunkline_core::validate::ensure as check;

impl CrownParams {
    /// Checks every field; the error names the field as `stage.field`.
    pub fn validate(&self) -> Result<()> {
        if let Some(c) = self.input.crop {
            check(
                c.width > 0 && c.height > 0,
                "input.crop",
                "width and height must be > 0",
            )?;
        }
        if let Some(t) = self.input.excess_green_min {
            check(
                (-510..=510).contains(&t),
                "input.excess_green_min",
                format!("{t} is outside −510..=510"),
            )?;
        }
        let m = &self.matching;
        check(
            m.disparity_min_px >= 1,
            "matching.disparity_min_px",
            "must be ≥ 1",
        )?;
        check(
            m.disparity_max_px >= m.disparity_min_px,
            "matching.disparity_max_px",
            format!(
                "{} is below disparity_min_px {}",
                m.disparity_max_px, m.disparity_min_px
            ),
        )?;
        check(
            m.disparity_max_px <= 4096,
            "matching.disparity_max_px",
            "must be ≤ 4096",
        )?;
        check(
            m.cross_track_slack_px <= 64,
            "matching.cross_track_slack_px",
            "must be ≤ 64",
        )?;
        check(
            m.window_half_min_px >= 1,
            "matching.window_half_min_px",
            "must be ≥ 1",
        )?;
        check(
            m.window_half_max_px >= m.window_half_min_px && m.window_half_max_px <= 256,
            "matching.window_half_max_px",
            "must lie in window_half_min_px..=256",
        )?;
        check(
            m.ratio_max > 0.0 && m.ratio_max <= 1.0,
            "matching.ratio_max",
            format!("K = {} is outside (0, 1]", m.ratio_max),
        )?;
        check(
            m.score_min.is_finite() && m.score_min < 3.0,
            "matching.score_min",
            "must be a number below 3",
        )?;
        if let Some(t) = m.cross_check_px {
            check(
                t.is_finite() && t >= 0.0,
                "matching.cross_check_px",
                "must be ≥ 0",
            )?;
        }
        let s = &self.skeleton;
        check(
            s.branch_angle_rad > 0.0 && s.branch_angle_rad < std::f64::consts::FRAC_PI_2,
            "skeleton.branch_angle_rad",
            "must lie in (0, π/2)",
        )?;
        check(
            s.max_depth >= 1 && s.max_depth <= 64,
            "skeleton.max_depth",
            "must lie in 1..=64",
        )?;
        let g = &self.model;
        let frac = |v: f64| v.is_finite() && v > 0.0 && v <= 1.0;
        check(
            frac(g.trunk_radius_fraction),
            "model.trunk_radius_fraction",
            "must lie in (0, 1]",
        )?;
        check(
            frac(g.child_radius_ratio),
            "model.child_radius_ratio",
            "must lie in (0, 1]",
        )?;
        check(
            frac(g.tip_radius_ratio),
            "model.tip_radius_ratio",
            "must lie in (0, 1]",
        )?;
        check(
            frac(g.leaf_size_fraction),
            "model.leaf_size_fraction",
            "must lie in (0, 1]",
        )?;
        check(
            g.leaves_per_tip <= 64,
            "model.leaves_per_tip",
            "must be ≤ 64",
        )?;
        let q = &self.quality;
        check(
            q.min_median_score.is_finite() && q.min_median_score <= 3.0,
            "quality.min_median_score",
            "must be a number ≤ 3",
        )?;
        check(
            (0.0..=1.0).contains(&q.max_bound_share),
            "quality.max_bound_share",
            "must lie in 0..=1",
        )?;
        Ok(())
    }
}

/// The two camera poses of Xu et al. §3.2: one intrinsic matrix `K` (eq. 14), no rotation
/// (eq. 15: `R₁ = R₂ = I`), `t₁ = 0` and `t₂ = (Tx, Ty, 0)`, where `P₂ = K (I | t₂)`
/// (so camera 2's centre sits at `−t₂` in camera 1's frame: a rectified left → right pair
/// has `Tx = −baseline`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoRig {
    /// Focal length along u (columns), pixels.
    pub fu_px: f64,
    /// Focal length along v (rows), pixels.
    pub fv_px: f64,
    /// Principal point column, pixels.
    pub u0_px: f64,
    /// Principal point row, pixels.
    pub v0_px: f64,
    /// `Tx` of `t₂`, metres (or any length unit; depths come out in it).
    pub tx_m: f64,
    /// `Ty` of `t₂`, metres.
    pub ty_m: f64,
}

impl StereoRig {
    /// Checks that focal lengths are positive, everything is finite and `T ≠ 0`.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [("rig.fu", self.fu_px), ("rig.fv", self.fv_px)] {
            check(
                v.is_finite() && v > 0.0,
                name,
                format!("focal length {v} must be a positive number of pixels"),
            )?;
        }
        for (name, v) in [
            ("rig.u0", self.u0_px),
            ("rig.v0", self.v0_px),
            ("rig.tx", self.tx_m),
            ("rig.ty", self.ty_m),
        ] {
            check(v.is_finite(), name, format!("{v} is not finite"))?;
        }
        check(
            self.tx_m != 0.0 || self.ty_m != 0.0,
            "rig.tx",
            "the translation (Tx, Ty) between the two images must not be zero",
        )?;
        Ok(())
    }

    /// `(fu·Tx, fv·Ty)`: a point at depth Z moves by this vector / Z from image 1 to
    /// image 2 (eq. 12 with eq. 15), pixels · metres.
    pub fn flight_vector(&self) -> [f64; 2] {
        [self.fu_px * self.tx_m, self.fv_px * self.ty_m]
    }
}

impl trunkline_core::validate::Validate for CrownParams {
    fn validate(&self) -> crate::Result<()> {
        CrownParams::validate(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_the_papers_values() {
        let p = CrownParams::default();
        p.validate().unwrap();
        assert_eq!(p.matching.ratio_max, 0.91);
        assert_eq!(p.skeleton.max_depth, 4);
        assert!((p.skeleton.branch_angle_rad.to_degrees() - 30.0).abs() < 1e-12);
    }

    #[test]
    fn bad_values_name_their_field() {
        for k in [0.0, -0.5, 1.01, f64::NAN] {
            let mut p = CrownParams::default();
            p.matching.ratio_max = k;
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains("matching.ratio_max"), "{e}");
        }
        let mut p = CrownParams::default();
        p.matching.disparity_max_px = 0;
        assert!(p.validate().is_err());
        let rig = StereoRig {
            fu_px: 0.0,
            fv_px: 500.0,
            u0_px: 0.0,
            v0_px: 0.0,
            tx_m: 0.0,
            ty_m: 1.0,
        };
        assert!(rig.validate().unwrap_err().to_string().contains("rig.fu"));
        let still = StereoRig {
            fu_px: 500.0,
            tx_m: 0.0,
            ty_m: 0.0,
            ..rig
        };
        assert!(still.validate().is_err());
    }
}
