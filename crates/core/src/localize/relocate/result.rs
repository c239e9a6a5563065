//! What a relocalisation query returns.

use nalgebra::Isometry3;

/// Why a query gave no pose.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "reason")]
pub enum RelocateDegeneracy {
    /// The map holds no trees.
    EmptyMap,
    /// The scan holds fewer than 3 trunks.
    TooFewTrunks {
        /// Trunks in the scan.
        found: usize,
    },
    /// No map constellation matches the scan's.
    NoCandidate,
    /// The best pose has fewer inliers than `min_inliers`.
    TooFewInliers {
        /// Inliers of the best pose.
        found: usize,
    },
    /// The inliers fix the heading or the position too loosely (few or clustered trunks).
    WeaklyConstrained {
        /// Heading standard deviation, degrees (∞ when singular).
        heading_std_deg: f64,
        /// Horizontal position standard deviation, metres (∞ when singular).
        position_std_m: f64,
    },
}

impl std::fmt::Display for RelocateDegeneracy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RelocateDegeneracy::EmptyMap => f.write_str("the map holds no trees"),
            RelocateDegeneracy::TooFewTrunks { found } => {
                write!(f, "the scan holds {found} trunk(s); 3 are needed")
            }
            RelocateDegeneracy::NoCandidate => {
                f.write_str("no group of map trees looks like the scan's trunks")
            }
            RelocateDegeneracy::TooFewInliers { found } => {
                write!(f, "the best pose explains only {found} trunk(s)")
            }
            RelocateDegeneracy::WeaklyConstrained {
                heading_std_deg,
                position_std_m,
            } => write!(
                f,
                "the matched trunks fix the pose too loosely (σ heading {heading_std_deg:.2}°, σ position {:.0} mm)",
                position_std_m * 1e3
            ),
        }
    }
}

/// One scan trunk matched to a map tree.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RelocateMatch {
    /// Index of the map tree (input order).
    pub map: usize,
    /// Index of the scan trunk (input order).
    pub scan: usize,
    /// Median point-to-line distance of the pair at the pose, metres.
    pub residual_m: f64,
}

/// The best different pose, when one was verified.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RunnerUp {
    /// Its inliers.
    pub inliers: usize,
    /// Its position, map coordinates, metres.
    pub x_m: f64,
    /// See `x_m`.
    pub y_m: f64,
    /// Its heading, degrees.
    pub heading_deg: f64,
}

/// The result of [`super::Relocator::locate`].
#[derive(Debug, Clone, PartialEq)]
pub struct Relocation {
    /// Maps scan (sensor-frame) points into map coordinates; identity without a pose.
    pub map_from_scan: Isometry3<f64>,
    /// Inlier pairs, by scan index.
    pub matches: Vec<RelocateMatch>,
    /// RMS of the inlier residuals, metres.
    pub rms_m: f64,
    /// Standard deviation of the heading, degrees (∞ when unknown).
    pub heading_std_deg: f64,
    /// Standard deviation of the horizontal position, metres (∞ when unknown).
    pub position_std_m: f64,
    /// Votes of the winning candidate's bin neighbourhood.
    pub votes: u32,
    /// The best different pose ([`super::RelocateParams::distinct_distance_m`]).
    pub runner_up: Option<RunnerUp>,
    /// True when the runner-up has at least `ambiguity_ratio` of the inliers: two
    /// different poses fit about equally (a regular plantation) and neither is given
    /// as the answer.
    pub ambiguous: bool,
    /// Why there is no pose at all, if so.
    pub degeneracy: Option<RelocateDegeneracy>,
    /// Candidate poses verified.
    pub candidates_verified: usize,
    /// Triangle matches voted.
    pub votes_cast: usize,
}

impl Relocation {
    /// A result without a pose.
    pub fn degenerate(why: RelocateDegeneracy) -> Self {
        Relocation {
            map_from_scan: Isometry3::identity(),
            matches: Vec::new(),
            rms_m: 0.0,
            heading_std_deg: f64::INFINITY,
            position_std_m: f64::INFINITY,
            votes: 0,
            runner_up: None,
            ambiguous: false,
            degeneracy: Some(why),
            candidates_verified: 0,
            votes_cast: 0,
        }
    }

    /// True for a pose to act on: neither degenerate nor ambiguous.
    pub fn is_confident(&self) -> bool {
        self.degeneracy.is_none() && !self.ambiguous
    }

    /// Inlier count.
    pub fn inliers(&self) -> usize {
        self.matches.len()
    }

    /// Sensor position in map coordinates, metres.
    pub fn position_m(&self) -> [f64; 3] {
        let t = self.map_from_scan.translation.vector;
        [t.x, t.y, t.z]
    }

    /// Heading of the sensor's +X axis in the map's XY plane, degrees from +X
    /// counter-clockwise.
    pub fn heading_deg(&self) -> f64 {
        let x = self.map_from_scan.rotation * nalgebra::Vector3::x();
        x.y.atan2(x.x).to_degrees()
    }

    /// Roll and pitch of the sensor (R = Rz·Ry·Rx), degrees.
    pub fn roll_pitch_deg(&self) -> (f64, f64) {
        let (r, p, _) = self.map_from_scan.rotation.euler_angles();
        (r.to_degrees(), p.to_degrees())
    }

    /// `map_from_scan` as a 4 × 4 row-major matrix.
    pub fn matrix_row_major(&self) -> [f64; 16] {
        let m = self.map_from_scan.to_homogeneous();
        std::array::from_fn(|i| m[(i / 4, i % 4)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn pose_forms_agree() {
        let mut r = Relocation::degenerate(RelocateDegeneracy::NoCandidate);
        assert!(!r.is_confident());
        r.degeneracy = None;
        r.map_from_scan = Isometry3::from_parts(
            Translation3::new(500_001.0, 2.0, 3.0),
            UnitQuaternion::from_euler_angles(0.05, -0.02, 2.0),
        );
        assert!((r.heading_deg() - 2f64.to_degrees()).abs() < 1e-9);
        let (roll, pitch) = r.roll_pitch_deg();
        assert!(
            (roll - 0.05f64.to_degrees()).abs() < 1e-9
                && (pitch + 0.02f64.to_degrees()).abs() < 1e-9
        );
        assert_eq!(r.matrix_row_major()[3], 500_001.0);
        assert!(RelocateDegeneracy::TooFewTrunks { found: 2 }
            .to_string()
            .contains("2 trunk"));
    }
}
