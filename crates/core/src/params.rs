//! Parameters of the trunk pipeline (Song et al.), one part per stage.
//!
//! `Default` gives the paper's values where it states them (R_max = 0.5 m, §III-A) and
//! documented choices where it is silent (docs/pipeline.md, parameters). Loadable from TOML;
//! unknown keys are an error. Angles are radians.
//!
//! ```
//! let p = trunkline_core::params::Params::from_toml_str("max_trunk_radius_m = 0.4\n[axis]\nmax_iterations = 5\n").unwrap();
//! assert_eq!(p.axis.max_iterations, 5);
//! assert_eq!(p.section.min_height_m, 1.0);
//! ```

use crate::validate::{self, non_negative, positive, Validate};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// All pipeline parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// R_max, the largest acceptable trunk radius, metres. Drives the occlusion distance
    /// D_t (stage 1, eq. 1), the width filter w < 2 R_max (stage 2, eq. 2) and bounds
    /// valid circles (stage 3). Default 0.5 (paper §III-A).
    pub max_trunk_radius_m: f64,
    /// Trunks thinner than this are not reported, metres (our addition; off in paper
    /// mode). Default 0.035, a diameter of 7 cm: the merchantable-timber limit that
    /// European national forest inventories measure trees from. Thinner stems are
    /// saplings, which sway and are not kept as landmarks; since sections of two returns
    /// a row are assembled and fitted, a sapling of 2–3 cm radius a few metres from the
    /// sensor is found as readily as a trunk.
    pub min_trunk_radius_m: f64,
    /// Stage 1, row segmentation (beyond R_max).
    pub segment: SegmentParams,
    /// Stage 2, tree-section assembly.
    pub section: SectionParams,
    /// Stage 3, circle per segment.
    pub circle: CircleParams,
    /// Stage 4, section axis.
    pub axis: AxisParams,
    /// Stage 5, clustering.
    pub cluster: ClusterParams,
    /// Stage 6, integration.
    pub integrate: IntegrateParams,
    /// Cross lines for nodding scanners (stages 1–4 along columns; our addition).
    pub cross: CrossParams,
    /// The multi-view stem pipeline for registered plots and SLAM submaps (ground,
    /// slices, stacking, DBH; our addition after the TLS inventory tools).
    pub stems: crate::stems::StemParams,
    /// Ground and diameter at breast height of the row pipeline's trunks (our addition;
    /// the model and fit are those of `stems`).
    pub dbh: crate::trunk::dbh::RowDbhParams,
    /// Which method runs: ours, or the paper's steps alone.
    pub mode: ModeParams,
}

/// The method as a whole (see docs/additions.md).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModeParams {
    /// Reproduce the method of Song, Sun & Iagnemma, "Natural Landmark Extraction in
    /// Cluttered Forested Environments", exactly: every addition of ours is off (the
    /// circle end checks, the kink split, the tilt limit, the clump rule, the common
    /// radius, the cross lines …), whatever its own parameter says. Default false.
    pub paper: bool,
}

/// Stage 1 (§III-A): row segmentation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentParams {
    /// Consecutive beams without return that do not split a segment when the points on
    /// both sides pass the occlusion test and the gap matches the segment's beam spacing
    /// ([`crate::trunk::segment::segment_row_bridging`]), in scans whose rows do not wrap a
    /// full revolution (nodding scanners, sectors); our addition, for returns lost on the
    /// bark (dropouts, mixed pixels) that cut a thin trunk's segment and its section in
    /// two. Default 0: the paper splits at every missing beam. A nodding scanner puts ten
    /// or more returns a row on a trunk, so a split leaves pieces that still make circles;
    /// with 1, on our simulator's cluttered scenes bridges to clutter raised mean |e_k|
    /// from 2.83 to 3.84 mm (85.3 % below 5 mm), while the validation scans of an
    /// independent simulator kept their recall (0.937) and |e_k| fell from 1.44 to 1.38 mm.
    pub bridge_missing_beams: u32,
    /// The same in scans whose rows wrap a full revolution (spinning sensors: an OS1-64 or
    /// VLP-16 ring puts 2–6 returns on a trunk, and one dropout leaves pieces too small
    /// for a circle), from the row the scan is known to wrap (within its first eight).
    /// Default 1 (our addition; 0 in paper mode): on the independent simulator's OS1-64
    /// scans recall rose from 0.833 to 0.870 and radius RMSE fell from 8.2 to 6.6 mm
    /// (VLP-16: recall 1.000 both, 3.6 to 3.3 mm); on ours, cluttered OS1-64 recall of the
    /// trees a circle can fit rose from 0.920 to 0.960 and VLP-16's from 0.810 to 0.857,
    /// mean |e_k| of cluttered OS1-64 from 2.94 to 4.10 mm.
    pub bridge_missing_beams_full_revolution: u32,
    /// The same in virtual rows (an unorganised cloud binned from its origin), where a
    /// cell stays empty wherever the grid and the beams disagree, far more often than a
    /// scanner loses a return. Default 1 (our addition; 0 in paper mode): on the
    /// independent simulator's unorganised nodding clouds radius RMSE fell from 5.2 to
    /// 4.7 mm and mean |e_k| from 1.65 to 0.83 mm (recall 0.962 both). Our simulator's
    /// beams lie on an exact grid, which its virtual rows reproduce: it cannot tell.
    pub bridge_missing_beams_virtual_rows: u32,
}

impl Default for SegmentParams {
    fn default() -> Self {
        SegmentParams {
            bridge_missing_beams: 0,
            bridge_missing_beams_full_revolution: 1,
            bridge_missing_beams_virtual_rows: 1,
        }
    }
}

impl SegmentParams {
    /// Missing beams bridged in a row of virtual rows, or of a scan that does
    /// (`full_revolution`) or does not wrap a full revolution.
    pub fn bridged_beams(&self, virtual_rows: bool, full_revolution: bool) -> u32 {
        if virtual_rows {
            self.bridge_missing_beams_virtual_rows
        } else if full_revolution {
            self.bridge_missing_beams_full_revolution
        } else {
            self.bridge_missing_beams
        }
    }
}

/// Stage 2 (§III-B): which closed sections are tall enough to be trunks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SectionParams {
    /// Minimum vertical extent of a section's points, metres ("sections not high enough
    /// are removed"; value not given in the paper). Default 1.0.
    pub min_height_m: f64,
    /// Minimum number of segments (rows) in a section (paper silent). Default 4.
    pub min_segments: u32,
    /// Constraint 2 (a segment joins a section when its mass centre is within half the
    /// section's last segment width) reaches at least this many of that segment's own
    /// beam spacings, and a one-point segment keeps the reach of the one before it. Our
    /// addition (0 in paper mode, which is the paper's rule): a trunk two beams wide
    /// shows two returns a row, its mass centre moves by a whole beam spacing whenever
    /// the sampling shifts by one column, twice the paper's reach, and its section falls
    /// apart into pieces too short to pass the height filter. Default 1.0.
    pub min_reach_beams: f64,
}

/// Stage 3 (§IV-A): circle estimation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CircleParams {
    /// Minimum points of a segment for a valid circle (a circle needs 3). Default 3.
    pub min_segment_points: u32,
    /// A segment end is occluded when the return of the beam just outside it is nearer
    /// the sensor than the end point by more than this, metres. The angular-span bounds
    /// (eqs. 3–5) assume both ends are silhouette edges, so a circle with an occluded end
    /// is invalid. Our addition (the paper is silent); default 0.05 (5σ of the UTM-30LX).
    pub occlusion_margin_m: f64,
    /// A section with too few circles of two silhouettes gets its radius from the circles
    /// tangent to their one visible silhouette (our addition) only when their visible
    /// chords are on average at least this many radii long: a shorter arc does not fix
    /// the radius (1 = an arc of 60°). Chosen on our simulator (10 seeds per scene, radius
    /// RMSE normal / cluttered / sloped): 0 gives 9.2 / 7.9 / 10.3 mm, 0.8 7.7 / 7.4 /
    /// 6.2 mm, 1.0 5.9 / 6.5 / 6.2 mm, 1.2 5.7 / 6.5 / 5.8 mm but recall 0.951 instead of
    /// 0.969 on normal scenes. Default 1.0.
    pub one_sided_min_chord_ratio: f64,
}

/// Stage 4 (§IV-B): axis fit and the circle/axis iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AxisParams {
    /// Stop iterating when the axis direction turns less than this, radians (paper
    /// "until the orientation stabilizes"). Default 0.1° = 0.001745.
    pub convergence_rad: f64,
    /// Maximum circle/axis iterations (paper silent). Default 10.
    pub max_iterations: u32,
    /// Minimum valid circles for a section axis (a line needs 2; paper silent). Default 3.
    pub min_valid_circles: u32,
    /// Sections whose axis leans more than this from vertical are not trunks (ground
    /// patches, fallen logs), radians. Paper silent; default 60° = 1.047.
    pub max_tilt_rad: f64,
    /// A section whose circle centres turn by more than this is split at the kink
    /// (the paper assumes a bent tree gives two sections), radians. Default 10° = 0.1745.
    pub kink_min_turn_rad: f64,
    /// The valid centres give the axis direction only if the second eigenvalue of their
    /// scatter is below this fraction of the largest; above it they are a clump, not a
    /// line, and the section keeps the direction it was projected along (initially
    /// vertical). A nodding scanner slices a trunk at ±90° azimuth, near its nod axis,
    /// with planes through one line, so every row cuts it at the same height. Paper
    /// silent; default 0.05 (trunk sections measure 1e-4–2e-3, such clumps 0.09–0.8).
    pub max_centre_flatness: f64,
    /// Sparse trunks (our addition, off in paper mode): a trunk two beams wide shows one
    /// or two returns a row and no circle of the paper's. A section at least half of
    /// whose segments hold at most two points is fitted as one first: its segments of
    /// more than three points are dropped (clutter or ground joined to it; what is left
    /// must still pass the height filter), its radius is one for the whole section (the
    /// mean of its radius measurements, one-return silhouettes counted at half a beam
    /// step), and every segment whose two ends are silhouettes, two-point ones included,
    /// gives a centre with that radius (eq. 7 needs two points once R is fixed). When
    /// that fails the section takes the paper's path. Default true.
    pub two_point_centres: bool,
}

/// Stage 5 (§V-A): clustering of sections into trees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClusterParams {
    /// Vertical tolerance when testing whether a section is above the highest section
    /// of a cluster (insertion rule 1), metres. Neighbouring sections of one tree
    /// overlap by the height one row spans on the trunk, 2 R tan θ for a row inclined θ
    /// from the horizontal: 0.3 m for R = 0.25 m at 31° (near a nodding scanner's nod
    /// axis rows cross trunks that steeply and more). Paper silent; default 0.3. At 0.1, a section of
    /// the lowest metre found there since sparse rows are assembled overlapped the
    /// trunk above it by 0.11 m, was taken for a branch, and integration then kept the
    /// lowest metre alone (bundled normal scan; validation mean |e_k| 1.46 mm at 0.1,
    /// 1.19 mm at 0.3).
    pub above_tolerance_m: f64,
}

/// Stage 6 (§V-B): integration of a cluster into one trunk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IntegrateParams {
    /// Largest orientation change between consecutive sections that are still merged,
    /// radians (the "orientation change detector"; paper silent). Default 10° = 0.1745.
    pub max_turn_rad: f64,
}

/// Cross lines (`trunk::cross`, our addition): where a nodding scanner's rows cross
/// trunks steeply, near its nod axis, its columns are run through stages 1–4 as well.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CrossParams {
    /// Run the cross-line pass. Default false (Song et al. uses rows only).
    pub enabled: bool,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            max_trunk_radius_m: 0.5,
            min_trunk_radius_m: 0.035,
            segment: SegmentParams::default(),
            section: SectionParams::default(),
            circle: CircleParams::default(),
            axis: AxisParams::default(),
            cluster: ClusterParams::default(),
            integrate: IntegrateParams::default(),
            cross: CrossParams::default(),
            stems: crate::stems::StemParams::default(),
            dbh: crate::trunk::dbh::RowDbhParams::default(),
            mode: ModeParams::default(),
        }
    }
}

impl Params {
    /// The paper's method alone (`mode.paper = true`, everything else default).
    pub fn paper() -> Self {
        Params {
            mode: ModeParams { paper: true },
            ..Params::default()
        }
    }

    /// Whether our additions to the paper run (false in paper mode).
    pub fn additions(&self) -> bool {
        !self.mode.paper
    }
}

impl Default for SectionParams {
    fn default() -> Self {
        SectionParams {
            min_height_m: 1.0,
            min_segments: 4,
            min_reach_beams: 1.0,
        }
    }
}

impl Default for CircleParams {
    fn default() -> Self {
        CircleParams {
            min_segment_points: 3,
            occlusion_margin_m: 0.05,
            one_sided_min_chord_ratio: 1.0,
        }
    }
}

impl Default for AxisParams {
    fn default() -> Self {
        AxisParams {
            convergence_rad: 0.1f64.to_radians(),
            max_iterations: 10,
            min_valid_circles: 3,
            max_tilt_rad: 60f64.to_radians(),
            kink_min_turn_rad: 10f64.to_radians(),
            max_centre_flatness: 0.05,
            two_point_centres: true,
        }
    }
}

impl Default for ClusterParams {
    fn default() -> Self {
        ClusterParams {
            above_tolerance_m: 0.3,
        }
    }
}

impl Default for IntegrateParams {
    fn default() -> Self {
        IntegrateParams {
            max_turn_rad: 10f64.to_radians(),
        }
    }
}

impl Params {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<()> {
        positive("max_trunk_radius_m", self.max_trunk_radius_m)?;
        non_negative("min_trunk_radius_m", self.min_trunk_radius_m)?;
        if self.min_trunk_radius_m >= self.max_trunk_radius_m {
            return Err(Error::param(
                "min_trunk_radius_m",
                "must be below max_trunk_radius_m",
            ));
        }
        non_negative("section.min_height_m", self.section.min_height_m)?;
        non_negative("section.min_reach_beams", self.section.min_reach_beams)?;
        if self.section.min_segments < 2 {
            return Err(Error::param("section.min_segments", "must be at least 2"));
        }
        if self.circle.min_segment_points < 3 {
            return Err(Error::param(
                "circle.min_segment_points",
                "must be at least 3 (a circle needs 3 points)",
            ));
        }
        non_negative("circle.occlusion_margin_m", self.circle.occlusion_margin_m)?;
        non_negative(
            "circle.one_sided_min_chord_ratio",
            self.circle.one_sided_min_chord_ratio,
        )?;
        positive("axis.convergence_rad", self.axis.convergence_rad)?;
        if self.axis.max_iterations == 0 {
            return Err(Error::param("axis.max_iterations", "must be at least 1"));
        }
        validate::budget(
            "axis.max_iterations",
            self.axis.max_iterations.into(),
            1,
            1000,
        )?;
        for (name, beams) in [
            (
                "segment.bridge_missing_beams",
                self.segment.bridge_missing_beams,
            ),
            (
                "segment.bridge_missing_beams_full_revolution",
                self.segment.bridge_missing_beams_full_revolution,
            ),
            (
                "segment.bridge_missing_beams_virtual_rows",
                self.segment.bridge_missing_beams_virtual_rows,
            ),
        ] {
            validate::budget(name, beams.into(), 0, 64)?;
        }
        positive("axis.max_tilt_rad", self.axis.max_tilt_rad)?;
        positive("axis.kink_min_turn_rad", self.axis.kink_min_turn_rad)?;
        if !(self.axis.max_centre_flatness > 0.0 && self.axis.max_centre_flatness <= 1.0) {
            return Err(Error::param(
                "axis.max_centre_flatness",
                format!("must be in (0, 1], got {}", self.axis.max_centre_flatness),
            ));
        }
        if self.axis.min_valid_circles < 2 {
            return Err(Error::param(
                "axis.min_valid_circles",
                "must be at least 2 (a line needs 2 points)",
            ));
        }
        non_negative("cluster.above_tolerance_m", self.cluster.above_tolerance_m)?;
        positive("integrate.max_turn_rad", self.integrate.max_turn_rad)?;
        self.stems.validate()?;
        self.dbh.validate()?;
        Ok(())
    }

    /// Parses TOML (unknown keys are an error) and validates.
    pub fn from_toml_str(text: &str) -> Result<Params> {
        validate::from_toml_str(text)
    }

    /// Serialises to TOML (every value, for `--print-params` style use).
    pub fn to_toml_string(&self) -> Result<String> {
        validate::to_toml_string(self)
    }
}

impl Validate for Params {
    fn validate(&self) -> Result<()> {
        Params::validate(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip() {
        let p = Params::default();
        p.validate().unwrap();
        assert_eq!(
            Params::from_toml_str(&p.to_toml_string().unwrap()).unwrap(),
            p
        );
    }

    #[test]
    fn bad_values_and_unknown_keys_are_errors() {
        assert!(Params::from_toml_str("max_trunk_radius_m = -0.5").is_err());
        assert!(Params::from_toml_str("[axis]\nmax_iterations = 0").is_err());
        assert!(Params::from_toml_str("max_trunk_radius = 0.5").is_err());
        assert!(Params::from_toml_str("[section]\nmin_hieght_m = 1").is_err());
        assert!(Params::from_toml_str("max_trunk_radius_m = \"big\"").is_err());
        assert!(Params::from_toml_str("max_trunk_radius_m = nan").is_err());
        assert!(Params::from_toml_str("min_trunk_radius_m = -0.01").is_err());
        assert!(Params::from_toml_str("min_trunk_radius_m = 0.6").is_err());
        assert!(Params::from_toml_str("[section]\nmin_reach_beams = -1").is_err());
        assert!(Params::from_toml_str("min_trunk_radius_m = 0.0").is_ok());
    }
}
