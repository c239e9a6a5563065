//! Parameters of the global relocalisation ([`super::Relocator`]). None come from a
//! paper: every default is our addition, set on the simulated 1 ha stands of
//! `tests/relocate.rs`, and each field says its unit and what it trades.

use crate::validate::{ensure, in_range, Validate};
use crate::Result;

/// Parameters of [`super::Relocator`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RelocateParams {
    /// Height above the ground at which a trunk's position is taken, in the map and in
    /// the scan, metres. Default 1.3 (breast height, where inventories measure).
    pub breast_height_m: f64,
    /// Longest side of a descriptor triangle, metres: longer sides span more than one
    /// scan sees. Default 12.
    pub max_side_m: f64,
    /// Shortest side of a descriptor triangle, metres: smaller triangles fix the heading
    /// poorly. Default 1.5.
    pub min_side_m: f64,
    /// Two triangles match when each side agrees within this, metres; it must cover the
    /// map's position error (about 3 σ of a side) and the trunks' lean. Default 0.35.
    pub side_tol_m: f64,
    /// Bin width of the side-length hash, metres (at least `side_tol_m`). Default 0.5.
    pub side_bin_m: f64,
    /// Largest radius difference of a corresponding pair where both sides have one:
    /// `radius_abs_tol_m + radius_rel_tol · max(r_map, r_scan)`. Default 0.05 m.
    pub radius_abs_tol_m: f64,
    /// See `radius_abs_tol_m`. Default 0.25.
    pub radius_rel_tol: f64,
    /// Position bin of the pose vote, metres. Default 1.
    pub vote_bin_m: f64,
    /// Heading bin of the pose vote, degrees. Default 4.
    pub vote_bin_deg: f64,
    /// Pose candidates verified per query (best vote first). Default 8.
    pub max_candidates: usize,
    /// Scan trunks used per query, nearest to the sensor first (budget). Default 40.
    pub max_query_trunks: usize,
    /// Scan triangles looked up per query, evenly spread over all of them (budget: the
    /// query's time is about proportional to it). Default 500.
    pub max_query_triangles: usize,
    /// Most map triangles matched per query before the vote stops (budget). Default
    /// 2 000 000.
    pub max_votes: usize,
    /// Most triangles in the map's index (budget; a larger map is an error). Default
    /// 20 000 000.
    pub max_map_triangles: usize,
    /// A scan trunk placed by a candidate pose is compared with map trees within this
    /// horizontal distance, metres. Default 1.5.
    pub candidate_radius_m: f64,
    /// Verification gate: median point-to-line distance of a matched pair, metres (covers
    /// the map's position error). Default 0.35.
    pub inlier_distance_m: f64,
    /// Verification gate on the angle between directions where the map has axes,
    /// degrees. Default 3.
    pub inlier_angle_deg: f64,
    /// Tolerance on the separation of two pairs in the consistency graph, metres.
    /// Default 0.4.
    pub pair_distance_tol_m: f64,
    /// Node budget of the maximum-clique search per candidate. Default 100 000.
    pub max_clique_steps: usize,
    /// Fewest inliers for a confident pose. Default 6.
    pub min_inliers: usize,
    /// Largest heading standard deviation of a confident pose, degrees (from the
    /// refinement's information, scaled by the residuals). Default 0.25 (4 σ = 1°).
    pub max_heading_std_deg: f64,
    /// Largest horizontal position standard deviation of a confident pose, metres.
    /// Default 0.05 (4 σ = 0.2 m).
    pub max_position_std_m: f64,
    /// Two poses differing by more than this are different answers, metres. Default 1.
    pub distinct_distance_m: f64,
    /// … or by more than this heading, degrees. Default 5.
    pub distinct_heading_deg: f64,
    /// The answer is ambiguous when a different pose has at least this share of its
    /// inliers. Default 0.6.
    pub ambiguity_ratio: f64,
}

impl Default for RelocateParams {
    fn default() -> Self {
        RelocateParams {
            breast_height_m: 1.3,
            max_side_m: 12.0,
            min_side_m: 1.5,
            side_tol_m: 0.35,
            side_bin_m: 0.5,
            radius_abs_tol_m: 0.05,
            radius_rel_tol: 0.25,
            vote_bin_m: 1.0,
            vote_bin_deg: 4.0,
            max_candidates: 8,
            max_query_trunks: 40,
            max_query_triangles: 500,
            max_votes: 2_000_000,
            max_map_triangles: 20_000_000,
            candidate_radius_m: 1.5,
            inlier_distance_m: 0.35,
            inlier_angle_deg: 3.0,
            pair_distance_tol_m: 0.4,
            max_clique_steps: 100_000,
            min_inliers: 6,
            max_heading_std_deg: 0.25,
            max_position_std_m: 0.05,
            distinct_distance_m: 1.0,
            distinct_heading_deg: 5.0,
            ambiguity_ratio: 0.6,
        }
    }
}

impl Validate for RelocateParams {
    fn validate(&self) -> Result<()> {
        let f =
            |name: &str, v: f64, lo: f64, hi: f64| in_range(&format!("relocate.{name}"), v, lo, hi);
        f("breast_height_m", self.breast_height_m, 0.0, 10.0)?;
        f("max_side_m", self.max_side_m, 1.0, 100.0)?;
        f("min_side_m", self.min_side_m, 0.0, self.max_side_m)?;
        f("side_tol_m", self.side_tol_m, 1e-3, 5.0)?;
        f("side_bin_m", self.side_bin_m, self.side_tol_m, 20.0)?;
        f("radius_abs_tol_m", self.radius_abs_tol_m, 0.0, 2.0)?;
        f("radius_rel_tol", self.radius_rel_tol, 0.0, 2.0)?;
        f("vote_bin_m", self.vote_bin_m, 0.01, 50.0)?;
        f("vote_bin_deg", self.vote_bin_deg, 0.1, 90.0)?;
        f("max_candidates", self.max_candidates as f64, 1.0, 1000.0)?;
        f("max_query_trunks", self.max_query_trunks as f64, 3.0, 500.0)?;
        f(
            "max_query_triangles",
            self.max_query_triangles as f64,
            1.0,
            1e6,
        )?;
        f("max_votes", self.max_votes as f64, 1.0, 1e9)?;
        f("max_map_triangles", self.max_map_triangles as f64, 1.0, 2e8)?;
        f("candidate_radius_m", self.candidate_radius_m, 0.01, 20.0)?;
        f("inlier_distance_m", self.inlier_distance_m, 1e-3, 5.0)?;
        f("inlier_angle_deg", self.inlier_angle_deg, 0.01, 45.0)?;
        f("pair_distance_tol_m", self.pair_distance_tol_m, 1e-3, 5.0)?;
        f("max_clique_steps", self.max_clique_steps as f64, 1.0, 1e8)?;
        f("min_inliers", self.min_inliers as f64, 3.0, 1e5)?;
        f("max_heading_std_deg", self.max_heading_std_deg, 1e-4, 180.0)?;
        f("max_position_std_m", self.max_position_std_m, 1e-5, 100.0)?;
        f("distinct_distance_m", self.distinct_distance_m, 1e-3, 1e3)?;
        f(
            "distinct_heading_deg",
            self.distinct_heading_deg,
            0.01,
            180.0,
        )?;
        f("ambiguity_ratio", self.ambiguity_ratio, 0.0, 1.0)?;
        ensure(
            self.vote_bin_deg <= 90.0 && 360.0 / self.vote_bin_deg <= 1e5,
            "relocate.vote_bin_deg",
            "too fine",
        )
    }
}

impl RelocateParams {
    /// Parses a `--params` TOML file's text (unknown keys are an error) and validates it.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        crate::validate::from_toml_str(text)
    }

    /// Every value as TOML.
    pub fn to_toml_string(&self) -> Result<String> {
        crate::validate::to_toml_string(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_name_the_field() {
        RelocateParams::default().validate().unwrap();
        let p = RelocateParams {
            max_votes: 0,
            ..RelocateParams::default()
        };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("relocate.max_votes"), "{e}");
        let p = RelocateParams {
            side_bin_m: 0.1,
            ..RelocateParams::default()
        };
        assert!(p.validate().is_err());
        let t = RelocateParams::default().to_toml_string().unwrap();
        assert_eq!(
            RelocateParams::from_toml_str(&t).unwrap(),
            RelocateParams::default()
        );
    }
}
