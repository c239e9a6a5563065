//! Parameters of the branch module: one struct, one part per stage, `Default` = the values
//! of the stereo fruit-tree paper (or, where the paper gives none, the value chosen here and why).

use crate::{Error, Result};

/// Window similarity measure (the stereo fruit-tree paper §3, eqs. 1–3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MatchMeasure {
    /// Zero-mean normalised cross-correlation (eq. 3), insensitive to gain and offset
    /// between the cameras. The paper's choice.
    #[default]
    Ncc,
    /// Mean absolute grey difference (eq. 1).
    Sad,
    /// Mean squared grey difference (eq. 2).
    Ssd,
}

/// Disparity by window matching, left image as reference: the left pixel `x` matches the
/// right pixel `x − d`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DisparityParams {
    /// Similarity measure. Default NCC (paper §3).
    pub measure: MatchMeasure,
    /// Matching window side `2n + 1`, pixels; odd, 3–181. Default 15 (paper §3: "15×15
    /// matching window").
    pub window: usize,
    /// Smallest disparity searched, pixels. Default 48 (paper §3, depth 1–2 m).
    pub d_min: u32,
    /// Largest disparity searched, pixels (inclusive). Default 96 (paper §3).
    pub d_max: u32,
    /// Prefilter: both images are replaced by their horizontal Sobel derivative clipped to
    /// `±cap` before matching (OpenCV StereoBM's `PREFILTER_XSOBEL`), grey levels; `None`
    /// matches the grey values as the paper does. Default `Some(7)`: on Middlebury Aloe it
    /// halves bad2 at equal density (a clipped edge no longer dominates the windows that
    /// straddle it).
    pub prefilter_cap: Option<u8>,
    /// Texture validation: a left window whose standard deviation (of the matched, possibly
    /// prefiltered, image) is below this is invalid, grey levels. The paper names the test
    /// without a value; default 1.0 (only near-flat windows, where NCC is noise).
    pub min_texture_std: f32,
    /// Uniqueness validation: with the best cost `c₁` (1 − NCC, or mean SAD/SSD) and the
    /// best cost `c₂` of any other peak (local maximum of the score) more than 1 px from
    /// the best, the match is invalid when `c₂ < c₁ · (1 + uniqueness)`. Dimensionless. The
    /// paper names the test without a value; default 0.1, tuned on Middlebury Aloe.
    pub uniqueness: f32,
    /// Similarity threshold (NCC only): matches with a best NCC below this are invalid
    /// (paper §3, "a threshold value of similarity"; occlusions). Dimensionless, −1–1;
    /// the paper gives no value; default 0.36, tuned on Middlebury Aloe.
    pub min_ncc: f32,
    /// Shiftable windows: the score of a pixel is the best of the 9 windows whose centre
    /// is offset by `{−s, 0, s}` pixels in x and y, so that beside an occluding edge a
    /// window wholly on one surface wins over the centred one that straddles the edge
    /// (Bobick & Intille 1999; Fusiello et al. 1997). Still O(1) per pixel and disparity.
    /// Pixels, at most `window / 2`; 0 = the paper's centred window only. Default 0.
    pub shift_px: usize,
    /// Sub-pixel refinement by the parabola through the best score and its two
    /// neighbours. Default true.
    pub subpixel: bool,
    /// Speckle filter: 4-connected patches (neighbours within `speckle_max_step_px`) of
    /// fewer valid pixels than this are invalidated ([`super::speckle`]). Pixels; 0 = off.
    /// Not in the paper; default 200, tuned on Middlebury Aloe.
    pub speckle_min_region_px: usize,
    /// Largest disparity step between neighbours of one speckle patch, pixels. Default 1.
    pub speckle_max_step_px: f32,
    /// Left–right consistency: when set, the right-reference disparity found at `x − d`
    /// must lie within this many pixels of `d`. Pixels; default `Some(1)` (not in the paper,
    /// which handles occlusion by the similarity threshold; it removes most occlusion errors
    /// at no extra matching cost).
    pub left_right_max_diff: Option<u32>,
}

impl Default for DisparityParams {
    fn default() -> Self {
        DisparityParams {
            measure: MatchMeasure::Ncc,
            window: 15,
            d_min: 48,
            d_max: 96,
            prefilter_cap: Some(7),
            min_texture_std: 1.0,
            uniqueness: 0.1,
            min_ncc: 0.36,
            shift_px: 0,
            subpixel: true,
            speckle_min_region_px: 200,
            speckle_max_step_px: 1.0,
            left_right_max_diff: Some(1),
        }
    }
}

impl DisparityParams {
    /// Half window `n`, pixels.
    pub fn half_window(&self) -> usize {
        self.window / 2
    }

    /// Checks ranges; names the offending field.
    pub fn validate(&self) -> Result<()> {
        if self.window < 3 || self.window % 2 == 0 || self.window > 181 {
            return Err(Error::param(
                "disparity.window",
                format!("{} must be odd and within 3–181 pixels", self.window),
            ));
        }
        if self.d_min >= self.d_max {
            return Err(Error::param(
                "disparity.d_min",
                format!("d_min {} must be below d_max {}", self.d_min, self.d_max),
            ));
        }
        if self.d_max > 4096 {
            return Err(Error::param(
                "disparity.d_max",
                "must be at most 4096 pixels",
            ));
        }
        if self.shift_px > self.window / 2 {
            return Err(Error::param(
                "disparity.shift_px",
                format!(
                    "{} must be at most half the window ({})",
                    self.shift_px,
                    self.window / 2
                ),
            ));
        }
        if !(self.min_texture_std.is_finite() && self.min_texture_std >= 0.0) {
            return Err(Error::param(
                "disparity.min_texture_std",
                "must be finite and ≥ 0",
            ));
        }
        if !(self.uniqueness.is_finite() && self.uniqueness >= 0.0) {
            return Err(Error::param(
                "disparity.uniqueness",
                "must be finite and ≥ 0",
            ));
        }
        if !(self.speckle_max_step_px.is_finite() && self.speckle_max_step_px >= 0.0) {
            return Err(Error::param(
                "disparity.speckle_max_step_px",
                "must be finite and ≥ 0",
            ));
        }
        if !(self.min_ncc.is_finite() && (-1.0..=1.0).contains(&self.min_ncc)) {
            return Err(Error::param("disparity.min_ncc", "must lie in [-1, 1]"));
        }
        Ok(())
    }
}

/// Image channel thresholded when the branch mask comes from Otsu's method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Channel {
    /// Red.
    Red,
    /// Green.
    Green,
    /// Blue.
    Blue,
    /// Luma (Rec. 601, as `image` converts).
    #[default]
    Gray,
}

/// Which side of the Otsu threshold is branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Foreground {
    /// The smaller side of the threshold: a branch mask covers less of the picture than
    /// what lies behind it (dark bark against sky, bright vessels on black). Our addition;
    /// the paper shows dark branches.
    #[default]
    Auto,
    /// Branches darker than the background (bark against sky or a backdrop).
    Dark,
    /// Branches brighter than the background.
    Bright,
}

/// Branch mask by Otsu's threshold, used when no mask image is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MaskParams {
    /// Channel thresholded. Default luma.
    pub channel: Channel,
    /// Branch side of the threshold. Default auto (the smaller side).
    pub foreground: Foreground,
}

/// Skeleton: Yokoi thinning, then spur pruning (paper §2.1–2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BranchSkeletonParams {
    /// End branches (one end point, one branch point) with fewer pixels than this are
    /// "false branches" and removed, pixels. Default 15 (paper §2.2).
    pub min_branch_px: usize,
}

impl Default for BranchSkeletonParams {
    fn default() -> Self {
        BranchSkeletonParams { min_branch_px: 15 }
    }
}

/// Branch model: polyline pieces, radii, 3D points (paper §2, §4).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BranchModelParams {
    /// Multi-segment approximation: a skeleton branch is split at its farthest pixel while
    /// that pixel lies farther than this from the chord, pixels. The paper gives no value;
    /// default 2.0 (a fifth of a typical 10 px branch width).
    pub polyline_tolerance_px: f64,
    /// A vertex takes the median of the valid disparities of branch-mask pixels within this
    /// many pixels (Chebyshev) of it, so that a vertex on an unmatched pixel still gets a
    /// depth. Pixels; default 3 (not in the paper, which keeps only skeleton pixels that
    /// have a disparity, Fig. 4c).
    pub disparity_radius_px: usize,
}

impl Default for BranchModelParams {
    fn default() -> Self {
        BranchModelParams {
            polyline_tolerance_px: 2.0,
            disparity_radius_px: 3,
        }
    }
}

/// When a branch model is doubtful ([`super::quality`], our addition). They decide
/// which warnings a result carries, not the result.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BranchQualityParams {
    /// Smallest share of mask pixels with a valid disparity, 0..1. Default 0.25.
    pub min_disparity_share: f64,
}

impl Default for BranchQualityParams {
    fn default() -> Self {
        BranchQualityParams {
            min_disparity_share: 0.25,
        }
    }
}

/// All parameters of the branch module.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BranchParams {
    /// Disparity stage.
    pub disparity: DisparityParams,
    /// Mask stage (Otsu), used only without a mask image.
    pub mask: MaskParams,
    /// Thinning and pruning stage.
    pub skeleton: BranchSkeletonParams,
    /// Polyline, radius and 3D stage.
    pub model: BranchModelParams,
    /// When to warn that the result is doubtful.
    pub quality: BranchQualityParams,
}

impl BranchParams {
    /// Checks every part.
    pub fn validate(&self) -> Result<()> {
        self.disparity.validate()?;
        if !(0.0..=1.0).contains(&self.quality.min_disparity_share) {
            return Err(Error::param(
                "quality.min_disparity_share",
                "must lie in 0..=1",
            ));
        }
        if self.skeleton.min_branch_px > 100_000 {
            return Err(Error::param(
                "skeleton.min_branch_px",
                "must be at most 100000",
            ));
        }
        let t = self.model.polyline_tolerance_px;
        if !(t.is_finite() && t >= 0.0) {
            return Err(Error::param(
                "model.polyline_tolerance_px",
                "must be finite and ≥ 0",
            ));
        }
        if self.model.disparity_radius_px > 64 {
            return Err(Error::param(
                "model.disparity_radius_px",
                "must be at most 64 pixels",
            ));
        }
        Ok(())
    }
}

/// Pinhole stereo rig, rectified, cameras side by side along +X (paper §3).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StereoCamera {
    /// Focal length `f`, pixels.
    pub focal_px: f64,
    /// Baseline `B` between the optical centres, metres.
    pub baseline_m: f64,
    /// Principal point column `u0` of the left image, pixels.
    pub cx_px: f64,
    /// Principal point row `v0` of the left image, pixels.
    pub cy_px: f64,
    /// Disparity offset, pixels: `cx_right − cx_left` when the two principal points
    /// differ, as in the Middlebury 2014 pairs (`doffs`); 0 for a pair rectified to one
    /// principal point, as the paper's.
    #[serde(default)]
    pub doffs_px: f64,
}

impl StereoCamera {
    /// A camera with the principal point at the centre of a `width × height` image
    /// (`((w − 1)/2, (h − 1)/2)` in pixel-centre coordinates).
    pub fn centered(focal_px: f64, baseline_m: f64, width: u32, height: u32) -> Self {
        StereoCamera {
            focal_px,
            baseline_m,
            cx_px: (width as f64 - 1.0) / 2.0,
            cy_px: (height as f64 - 1.0) / 2.0,
            doffs_px: 0.0,
        }
    }

    /// Checks that `f` and `B` are positive and everything finite.
    pub fn validate(&self) -> Result<()> {
        if !(self.focal_px.is_finite() && self.focal_px > 0.0) {
            return Err(Error::param(
                "camera.focal_px",
                "must be a positive number of pixels",
            ));
        }
        if !(self.baseline_m.is_finite() && self.baseline_m > 0.0) {
            return Err(Error::param(
                "camera.baseline_m",
                "must be a positive number of metres",
            ));
        }
        if !self.doffs_px.is_finite() {
            return Err(Error::param("camera.doffs_px", "must be finite"));
        }
        if !(self.cx_px.is_finite() && self.cy_px.is_finite()) {
            return Err(Error::param(
                "camera.cx_px",
                "principal point must be finite",
            ));
        }
        Ok(())
    }

    /// Triangulates left pixel `(u, v)` at disparity `d` (paper §3): `Z = f·B/(d + doffs)`,
    /// `X = (u − u0)·Z/f`, `Y = (v − v0)·Z/f`, metres, in the left camera frame (X right,
    /// Y down, Z forward). `None` for a non-finite disparity or `d + doffs ≤ 0`.
    pub fn triangulate(&self, u_px: f64, v_px: f64, d_px: f64) -> Option<crate::geometry::Vec3> {
        let d = d_px + self.doffs_px;
        if !(d_px.is_finite() && d > 0.0) {
            return None;
        }
        let z = self.focal_px * self.baseline_m / d;
        Some(crate::geometry::Vec3::new(
            (u_px - self.cx_px) * z / self.focal_px,
            (v_px - self.cy_px) * z / self.focal_px,
            z,
        ))
    }
}

impl trunkline_core::validate::Validate for BranchParams {
    fn validate(&self) -> crate::Result<()> {
        BranchParams::validate(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_named() {
        BranchParams::default().validate().unwrap();
        let mut p = BranchParams::default();
        for w in [0, 14, 1, 183] {
            p.disparity.window = w;
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains("disparity.window"), "{e}");
        }
        p.disparity.window = 15;
        p.disparity.d_min = 96;
        assert!(p.validate().unwrap_err().to_string().contains("d_min"));
        let c = StereoCamera::centered(500.0, 0.1, 11, 9);
        assert_eq!((c.cx_px, c.cy_px), (5.0, 4.0));
        let p3 = c.triangulate(15.0, 4.0, 50.0).unwrap();
        assert!((p3.z - 1.0).abs() < 1e-12 && (p3.x - 0.02).abs() < 1e-12 && p3.y == 0.0);
        assert!(c.triangulate(1.0, 1.0, 0.0).is_none());
        // Middlebury: Z = f·B/(d + doffs).
        let m = StereoCamera {
            doffs_px: 30.0,
            ..c
        };
        assert!((m.triangulate(15.0, 4.0, 20.0).unwrap().z - 1.0).abs() < 1e-12);
        assert!(m.triangulate(15.0, 4.0, -30.0).is_none());
        assert!(StereoCamera {
            focal_px: -1.0,
            ..c
        }
        .validate()
        .is_err());
    }
}
