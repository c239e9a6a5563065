//! Parameters of the trunk registration. The paper gives none (its conclusion only names
//! the step); every default below was set on the simulated pairs of
//! `examples/register_eval.rs` and is documented with its meaning and unit.

use crate::validate::{self, in_range, Validate};
use crate::{Error, Result};

/// Parameters of [`register`](super::register), one struct per concern.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RegisterParams {
    /// Association (invariants and consensus).
    pub associate: AssociateParams,
    /// Least-squares refinement.
    pub refine: RefineParams,
    /// When a result is "not enough structure".
    pub degeneracy: DegeneracyParams,
}

/// Pairwise invariants and the consensus over them ([`super::associate`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AssociateParams {
    /// Two trunks may correspond when their radii differ by at most
    /// `radius_abs_tol_m + radius_rel_tol · max(r_a, r_b)`. Default 0.04 m.
    pub radius_abs_tol_m: f64,
    /// See `radius_abs_tol_m`. Default 0.2.
    pub radius_rel_tol: f64,
    /// Base tolerance on the separation of two trunks (measured between their crossings of
    /// the plane through the sensor perpendicular to up), metres. Default 0.12.
    pub distance_tol_m: f64,
    /// Relative part of the separation tolerance (errors of the up estimate grow with
    /// range). Default 0.01.
    pub distance_rel_tol: f64,
    /// Largest sensor height change along up between the two scans that the separation
    /// test allows for (it moves the crossings of leaning trunks), metres. Default 1.5.
    pub height_change_max_m: f64,
    /// Tolerance on the angle between two trunks' directions, radians. Default 2°.
    pub angle_tol_rad: f64,
    /// At most this many candidate correspondences (best radius agreement first) enter
    /// the consensus graph. Default 1500.
    pub max_candidates: usize,
    /// Node budget of the maximum-clique search (it returns the best clique found when
    /// exhausted). Default 200 000.
    pub max_clique_steps: usize,
}

/// Gauss–Newton on SE(3) over point-to-line distances ([`super::refine`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RefineParams {
    /// Points sampled along each axis segment (ends included). Default 5.
    pub samples_per_segment: usize,
    /// Scale of the point-to-line residuals (Cauchy loss), metres. Default 0.02.
    pub line_sigma_m: f64,
    /// Scale of the along-axis distance of the trunk feet (bottom ends; Cauchy loss):
    /// feet pin the translation along near-parallel trunks, but a foot hidden by
    /// undergrowth is an outlier. The scale of a pair is
    /// √(foot_sigma_m² + (foot_sigma_per_m · range_a)² + (foot_sigma_per_m · range_b)²):
    /// the lowest row that sees a trunk is a row step times the range above its foot.
    /// Default 0.02 m.
    pub foot_sigma_m: f64,
    /// Range-proportional part of the foot scale, metres per metre. Default 0.005
    /// (a 1° row step, uniform: 0.0175 / √12).
    pub foot_sigma_per_m: f64,
    /// Scale of the along-axis distance of two ground feet (where both scans saw the
    /// ground around the trunk; they replace the bottom ends then), metres. Default 0.03.
    pub ground_sigma_m: f64,
    /// Fewest feet agreeing (residual within 2 scales) for the feet to count in the
    /// covariance; with fewer, only the lines do. Default 3.
    pub min_agreeing_feet: usize,
    /// Gauss–Newton iterations at most. Default 20.
    pub max_iterations: usize,
    /// A correspondence is an inlier when its median point-to-line distance is below
    /// this, metres. Default 0.15.
    pub inlier_distance_m: f64,
    /// … and its directions agree within this, radians. Default 3°.
    pub inlier_angle_rad: f64,
}

/// When a result is flagged "not enough structure" ([`super::Degeneracy`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DegeneracyParams {
    /// Fewest inlier correspondences. Default 3.
    pub min_inliers: usize,
    /// Largest standard deviation of a translation component, metres. Default 0.05.
    pub max_translation_std_m: f64,
    /// Largest standard deviation of a rotation component, radians. Default 0.5°.
    pub max_rotation_std_rad: f64,
    /// Inlier crossings whose minor spread (standard deviation across their best-fit
    /// line) is below this are collinear, metres. Default 0.3.
    pub min_spread_m: f64,
    /// Inlier directions all within this of their mean are parallel, radians.
    /// Default 2°. Parallel and collinear inliers are degenerate.
    pub parallel_tol_rad: f64,
    /// A rival hypothesis (a consensus among the correspondences the result rejects)
    /// with at least `inliers − rival_margin` inliers makes the result ambiguous.
    /// Default 1.
    pub rival_margin: usize,
}

impl Default for AssociateParams {
    fn default() -> Self {
        AssociateParams {
            radius_abs_tol_m: 0.04,
            radius_rel_tol: 0.2,
            distance_tol_m: 0.12,
            distance_rel_tol: 0.01,
            height_change_max_m: 1.5,
            angle_tol_rad: 2f64.to_radians(),
            max_candidates: 1500,
            max_clique_steps: 200_000,
        }
    }
}

impl Default for RefineParams {
    fn default() -> Self {
        RefineParams {
            samples_per_segment: 5,
            line_sigma_m: 0.02,
            foot_sigma_m: 0.02,
            foot_sigma_per_m: 0.005,
            ground_sigma_m: 0.03,
            min_agreeing_feet: 3,
            max_iterations: 20,
            inlier_distance_m: 0.15,
            inlier_angle_rad: 3f64.to_radians(),
        }
    }
}

impl Default for DegeneracyParams {
    fn default() -> Self {
        DegeneracyParams {
            min_inliers: 3,
            max_translation_std_m: 0.05,
            max_rotation_std_rad: 0.5f64.to_radians(),
            min_spread_m: 0.3,
            parallel_tol_rad: 2f64.to_radians(),
            rival_margin: 1,
        }
    }
}

impl RegisterParams {
    /// Checks every field; the error names it (`register.<stage>.<field>`).
    pub fn validate(&self) -> Result<()> {
        let a = &self.associate;
        in_range(
            "register.associate.radius_abs_tol_m",
            a.radius_abs_tol_m,
            0.0,
            1.0,
        )?;
        in_range(
            "register.associate.radius_rel_tol",
            a.radius_rel_tol,
            0.0,
            1.0,
        )?;
        in_range(
            "register.associate.distance_tol_m",
            a.distance_tol_m,
            1e-4,
            5.0,
        )?;
        in_range(
            "register.associate.distance_rel_tol",
            a.distance_rel_tol,
            0.0,
            0.5,
        )?;
        in_range(
            "register.associate.height_change_max_m",
            a.height_change_max_m,
            0.0,
            50.0,
        )?;
        in_range(
            "register.associate.angle_tol_rad",
            a.angle_tol_rad,
            1e-5,
            0.5,
        )?;
        if a.max_candidates < 3 || a.max_clique_steps == 0 {
            return Err(Error::param(
                "register.associate.max_candidates",
                "needs at least 3 candidates and a positive clique budget",
            ));
        }
        crate::validate::budget(
            "register.associate.max_candidates",
            a.max_candidates as u64,
            3,
            20_000,
        )?;
        crate::validate::budget(
            "register.associate.max_clique_steps",
            a.max_clique_steps as u64,
            1,
            2_000_000,
        )?;
        let r = &self.refine;
        if !(2..=64).contains(&r.samples_per_segment) {
            return Err(Error::param(
                "register.refine.samples_per_segment",
                format!("{} is outside [2, 64]", r.samples_per_segment),
            ));
        }
        in_range("register.refine.line_sigma_m", r.line_sigma_m, 1e-5, 1.0)?;
        in_range("register.refine.foot_sigma_m", r.foot_sigma_m, 1e-5, 10.0)?;
        in_range(
            "register.refine.foot_sigma_per_m",
            r.foot_sigma_per_m,
            0.0,
            1.0,
        )?;
        in_range(
            "register.refine.ground_sigma_m",
            r.ground_sigma_m,
            1e-5,
            10.0,
        )?;
        in_range(
            "register.refine.max_iterations",
            r.max_iterations as f64,
            1.0,
            1000.0,
        )?;
        in_range(
            "register.refine.inlier_distance_m",
            r.inlier_distance_m,
            1e-4,
            5.0,
        )?;
        in_range(
            "register.refine.inlier_angle_rad",
            r.inlier_angle_rad,
            1e-5,
            1.0,
        )?;
        let d = &self.degeneracy;
        in_range(
            "register.degeneracy.min_inliers",
            d.min_inliers as f64,
            3.0,
            1e6,
        )?;
        in_range(
            "register.degeneracy.max_translation_std_m",
            d.max_translation_std_m,
            1e-6,
            100.0,
        )?;
        in_range(
            "register.degeneracy.max_rotation_std_rad",
            d.max_rotation_std_rad,
            1e-7,
            3.2,
        )?;
        in_range(
            "register.degeneracy.min_spread_m",
            d.min_spread_m,
            0.0,
            100.0,
        )?;
        in_range(
            "register.degeneracy.parallel_tol_rad",
            d.parallel_tol_rad,
            0.0,
            1.6,
        )
    }
}

impl Validate for RegisterParams {
    fn validate(&self) -> Result<()> {
        RegisterParams::validate(self)
    }
}

impl RegisterParams {
    /// Parses a `--register-params` TOML file's text (unknown keys are an error) and
    /// validates it.
    pub fn from_toml_str(text: &str) -> Result<RegisterParams> {
        validate::from_toml_str(text)
    }

    /// Every value as TOML.
    pub fn to_toml_string(&self) -> Result<String> {
        validate::to_toml_string(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_name_the_field() {
        RegisterParams::default().validate().unwrap();
        let mut p = RegisterParams::default();
        p.refine.line_sigma_m = f64::NAN;
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("register.refine.line_sigma_m"), "{e}");
        let mut p = RegisterParams::default();
        p.degeneracy.min_inliers = 2;
        assert!(p.validate().is_err());
    }
}
