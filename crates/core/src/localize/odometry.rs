//! Trunk odometry over a sequence of scans: scan-to-scan registration chained into a
//! trajectory, corrected scan-to-map against the trunks seen so far.
//!
//! Per scan (its landmarks in its sensor frame):
//! 1. register it onto the previous scan ([`register`]); a confident result predicts
//!    the pose `world_from_prev · prev_from_scan`, otherwise the last motion is repeated
//!    (constant velocity);
//! 2. with the map on, gate the scan's trunks against the map at the predicted pose and,
//!    with enough matches and a well-constrained fit, refine the pose over them
//!    ([`super::refine::refine`]) — the map trunks are longer and steadier than
//!    one scan's, and trunks seen long ago close loops;
//! 3. fuse the scan's trunks into the map at the final pose.
//!
//! The world (odometry) frame is the first scan's sensor frame. Feed scans from LAS
//! files, MCAP messages or the simulator alike: [`Odometry::push`] takes landmarks.

use super::map::LandmarkMap;
use super::params::RegisterParams;
use super::refine::{gate, refine};
use super::result::{covariance, Registration};
use super::{register, Landmark};
use crate::{Error, Result};
use nalgebra::Isometry3;

/// Parameters of [`Odometry`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryParams {
    /// Scan-to-scan registration.
    pub register: RegisterParams,
    /// Refine against the landmark map (scan-to-map). Default true.
    pub use_map: bool,
    /// Map gate: median point-to-line distance, metres. Default 0.3.
    pub map_distance_m: f64,
    /// Map gate: angle between directions, radians. Default 3°.
    pub map_angle_rad: f64,
    /// Fewest map matches for a scan-to-map refinement. Default 4.
    pub min_map_matches: usize,
}

impl Default for OdometryParams {
    fn default() -> Self {
        OdometryParams {
            register: RegisterParams::default(),
            use_map: true,
            map_distance_m: 0.3,
            map_angle_rad: 3f64.to_radians(),
            min_map_matches: 4,
        }
    }
}

/// Where a step's pose came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseSource {
    /// The first scan: the origin of the odometry frame.
    First,
    /// Refined against the map.
    ScanToMap,
    /// Scan-to-scan registration only.
    ScanToScan,
    /// Neither worked: the previous motion repeated.
    ConstantVelocity,
}

/// One scan's result.
#[derive(Debug, Clone, PartialEq)]
pub struct OdometryStep {
    /// Scan index in the sequence.
    pub index: usize,
    /// Scan time, seconds.
    pub timestamp_s: f64,
    /// The scan's pose in the odometry frame.
    pub world_from_scan: Isometry3<f64>,
    /// Where the pose came from.
    pub source: PoseSource,
    /// The scan-to-scan registration (none for the first scan).
    pub scan_to_scan: Option<Registration>,
    /// Map trunks matched.
    pub map_matches: usize,
}

impl OdometryStep {
    /// The TUM trajectory line `timestamp tx ty tz qx qy qz qw`.
    pub fn tum_line(&self) -> String {
        let t = self.world_from_scan.translation.vector;
        let q = self.world_from_scan.rotation.coords;
        format!(
            "{:.6} {:.6} {:.6} {:.6} {:.9} {:.9} {:.9} {:.9}",
            self.timestamp_s, t.x, t.y, t.z, q.x, q.y, q.z, q.w
        )
    }
}

/// The odometry state (module docs).
#[derive(Debug, Clone)]
pub struct Odometry {
    params: OdometryParams,
    map: LandmarkMap,
    prev: Option<Vec<Landmark>>,
    world_from_prev: Isometry3<f64>,
    last_motion: Isometry3<f64>,
    steps: Vec<OdometryStep>,
}

impl Odometry {
    /// An odometry with validated parameters.
    pub fn new(params: OdometryParams) -> Result<Self> {
        params.register.validate()?;
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(params.map_distance_m)
            || !positive(params.map_angle_rad)
            || params.min_map_matches < 3
        {
            return Err(Error::param(
                "odometry.map_distance_m",
                "map gates must be positive and min_map_matches ≥ 3",
            ));
        }
        Ok(Odometry {
            params,
            map: LandmarkMap::new(),
            prev: None,
            world_from_prev: Isometry3::identity(),
            last_motion: Isometry3::identity(),
            steps: Vec::new(),
        })
    }

    /// The steps so far.
    pub fn trajectory(&self) -> &[OdometryStep] {
        &self.steps
    }

    /// The landmark map so far (empty with the map off).
    pub fn map(&self) -> &LandmarkMap {
        &self.map
    }

    /// Adds one scan's landmarks (its sensor frame) taken at `timestamp_s`.
    pub fn push(&mut self, timestamp_s: f64, landmarks: Vec<Landmark>) -> Result<&OdometryStep> {
        let index = self.steps.len();
        let (mut pose, mut source, mut s2s) = (Isometry3::identity(), PoseSource::First, None);
        if let Some(prev) = &self.prev {
            let reg = register(prev, &landmarks, &self.params.register)?;
            if reg.is_degenerate() {
                pose = self.world_from_prev * self.last_motion;
                source = PoseSource::ConstantVelocity;
            } else {
                pose = self.world_from_prev * reg.a_from_b;
                source = PoseSource::ScanToScan;
            }
            s2s = Some(reg);
        }
        let mut map_matches = Vec::new();
        if self.params.use_map && index > 0 {
            if let Some((refined, m)) = self.scan_to_map(&landmarks, &pose) {
                pose = refined;
                source = PoseSource::ScanToMap;
                map_matches = m;
            }
        }
        if self.params.use_map {
            self.map.update(&landmarks, &pose, &map_matches, index);
        }
        if index > 0 {
            self.last_motion = self.world_from_prev.inverse() * pose;
        }
        self.world_from_prev = pose;
        self.prev = Some(landmarks);
        self.steps.push(OdometryStep {
            index,
            timestamp_s,
            world_from_scan: pose,
            source,
            scan_to_scan: s2s,
            map_matches: map_matches.len(),
        });
        Ok(self.steps.last().expect("just pushed"))
    }

    /// Gate, refine, re-gate, refine against the map from `predicted`; `None` with too
    /// few matches or a weakly constrained fit.
    fn scan_to_map(
        &self,
        scan: &[Landmark],
        predicted: &Isometry3<f64>,
    ) -> Option<(Isometry3<f64>, Vec<super::associate::Candidate>)> {
        let p = &self.params;
        let rp = &p.register.refine;
        let map = self.map.fused();
        let mut matches = self.map.associate(
            scan,
            predicted,
            &p.register.associate,
            p.map_distance_m,
            p.map_angle_rad,
        );
        if matches.len() < p.min_map_matches {
            return None;
        }
        let mut r = refine(&map, scan, &matches, *predicted, rp);
        let cands: Vec<_> = self.map.associate(
            scan,
            &r.a_from_b,
            &p.register.associate,
            rp.inlier_distance_m,
            rp.inlier_angle_rad,
        );
        if cands.len() >= p.min_map_matches && cands != matches {
            r = refine(&map, scan, &cands, r.a_from_b, rp);
            matches = gate(
                &map,
                scan,
                &cands,
                &r.a_from_b,
                rp.inlier_distance_m,
                rp.inlier_angle_rad,
                rp.samples_per_segment,
            );
        }
        if matches.len() < p.min_map_matches {
            return None;
        }
        let cov = covariance(&r.information, r.chi2, r.rows)?;
        let dp = &p.register.degeneracy;
        let ok = (0..3).all(|i| cov[(i, i)].sqrt() <= dp.max_rotation_std_rad)
            && (3..6).all(|i| cov[(i, i)].sqrt() <= dp.max_translation_std_m);
        ok.then_some((r.a_from_b, matches))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn follows_a_straight_drive_through_a_synthetic_forest() {
        let world: Vec<Landmark> = (0..40)
            .map(|i| {
                let (x, y) = ((i % 8) as f64 * 3.1 - 8.0, (i / 8) as f64 * 3.7 - 7.0);
                let (x, y) = (
                    x + 0.4 * ((i * 7) % 5) as f64,
                    y + 0.3 * ((i * 3) % 4) as f64,
                );
                let f = Vec3::new(x, y, -1.0);
                let lean = Vec3::new(
                    0.02 * ((i % 3) as f64 - 1.0),
                    0.01 * ((i % 5) as f64 - 2.0),
                    1.0,
                );
                Landmark::new(f, f + lean.normalize() * 6.0, 0.1 + 0.01 * (i % 9) as f64).unwrap()
            })
            .collect();
        let mut odo = Odometry::new(OdometryParams::default()).unwrap();
        let mut truth = Vec::new();
        for k in 0..10 {
            let pose = Isometry3::from_parts(
                Translation3::new(0.5 * k as f64, 0.1 * k as f64, 0.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, 0.05 * k as f64),
            );
            let seen: Vec<Landmark> = world
                .iter()
                .map(|l| l.transformed(&pose.inverse()))
                .filter(|l| l.bottom_m.xy().norm() < 12.0)
                .collect();
            truth.push(pose);
            odo.push(k as f64, seen).unwrap();
        }
        let last = odo.trajectory().last().unwrap();
        let err = last.world_from_scan.inverse() * truth[9];
        assert!(err.translation.vector.norm() < 1e-6, "{err:?}");
        assert!(last.tum_line().starts_with("9.000000 4.5"));
        assert!(odo.map().len() >= 30);
    }
}
