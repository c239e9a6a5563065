//! Landmarks as the registration sees them: an axis segment and a radius, plus the
//! frame-independent quantities the association compares.
//!
//! A [`Landmark`] is built from an extracted [`Trunk`] (or read back from a landmark
//! file). Within one scan, [`ScanLandmarks`] adds a reference "up" direction (the robust
//! mean of the trunk directions, ≈ gravity in the sensor frame) and, per landmark, the
//! point where its axis crosses the plane through the sensor perpendicular to "up". Both
//! move rigidly with the scan up to the sensor's height change between two poses, which
//! is what makes the pairwise invariants of [`super::associate`] work without a guess.

use crate::geometry::{Line3, Vec3};
use crate::trunk::Trunk;
use nalgebra::{Isometry3, Point3};

/// Directions farther than this from the first mean are left out of the reference up.
const UP_OUTLIER_RAD: f64 = 0.25;

/// An axis segment with a radius, in some frame (sensor frame for a scan).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landmark {
    /// Lower end of the observed axis segment, metres.
    pub bottom_m: Vec3,
    /// Upper end of the observed axis segment, metres.
    pub top_m: Vec3,
    /// Unit axis direction, pointing from bottom to top.
    pub direction: Vec3,
    /// Radius, metres.
    pub radius_m: f64,
    /// Range from the sensor at which the foot (bottom end) was observed, metres: the
    /// foot's height is known to about a row step times this range.
    pub foot_range_m: f64,
    /// Where the axis meets the ground, if the scan saw the ground around the trunk
    /// ([`super::ground::attach_ground_feet`]).
    pub ground_foot_m: Option<Vec3>,
}

impl Landmark {
    /// A landmark from its segment ends, its foot observed from the frame origin;
    /// `None` for coincident or non-finite ends or a
    /// non-finite or negative radius.
    pub fn new(bottom_m: Vec3, top_m: Vec3, radius_m: f64) -> Option<Self> {
        let d = (top_m - bottom_m).try_normalize(1e-9)?;
        let finite = bottom_m.iter().chain(top_m.iter()).all(|v| v.is_finite());
        (finite && radius_m.is_finite() && radius_m >= 0.0).then_some(Landmark {
            bottom_m,
            top_m,
            direction: d,
            radius_m,
            foot_range_m: bottom_m.norm(),
            ground_foot_m: None,
        })
    }

    /// The landmark of an extracted trunk (its direction is kept as extracted).
    pub fn from_trunk(t: &Trunk) -> Self {
        Landmark {
            bottom_m: t.bottom_m,
            top_m: t.top_m,
            direction: t.direction,
            radius_m: t.radius_m,
            foot_range_m: t.bottom_m.norm(),
            ground_foot_m: None,
        }
    }

    /// The axis line through the bottom end.
    pub fn axis(&self) -> Line3 {
        Line3 {
            point_m: self.bottom_m,
            direction: self.direction,
        }
    }

    /// Length of the observed segment, metres.
    pub fn length_m(&self) -> f64 {
        (self.top_m - self.bottom_m).norm()
    }

    /// The segment point at fraction `s` (0 = bottom, 1 = top).
    pub fn sample(&self, s: f64) -> Vec3 {
        self.bottom_m + (self.top_m - self.bottom_m) * s
    }

    /// This landmark moved by `iso` (points and direction).
    pub fn transformed(&self, iso: &Isometry3<f64>) -> Self {
        Landmark {
            bottom_m: iso.transform_point(&Point3::from(self.bottom_m)).coords,
            top_m: iso.transform_point(&Point3::from(self.top_m)).coords,
            direction: iso.rotation * self.direction,
            radius_m: self.radius_m,
            foot_range_m: self.foot_range_m,
            ground_foot_m: self
                .ground_foot_m
                .map(|g| iso.transform_point(&Point3::from(g)).coords),
        }
    }
}

/// The landmarks of one scan with their reference up and crossing points.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanLandmarks {
    /// The landmarks, in the scan's frame.
    pub landmarks: Vec<Landmark>,
    /// Reference up: the length-weighted mean direction without outliers (Z when empty).
    pub up: Vec3,
    /// Per landmark, where its axis crosses the plane `up · x = 0` (through the sensor);
    /// the bottom end for an axis within 60° of that plane.
    pub crossing_m: Vec<Vec3>,
    /// Per landmark, its direction divided by its `up` component (the crossing point's
    /// velocity per metre of height), perpendicular part only.
    pub drift_per_m: Vec<Vec3>,
}

impl ScanLandmarks {
    /// Computes the reference up and crossing points of `landmarks`.
    pub fn new(landmarks: Vec<Landmark>) -> Self {
        let up = reference_up(&landmarks);
        let mut crossing_m = Vec::with_capacity(landmarks.len());
        let mut drift_per_m = Vec::with_capacity(landmarks.len());
        for l in &landmarks {
            let dz = l.direction.dot(&up);
            if dz.abs() < 0.5 {
                crossing_m.push(l.bottom_m - up * l.bottom_m.dot(&up));
                drift_per_m.push(Vec3::zeros());
            } else {
                let h = l.bottom_m.dot(&up);
                crossing_m.push(l.bottom_m - l.direction * (h / dz));
                let v = l.direction / dz;
                drift_per_m.push(v - up * v.dot(&up));
            }
        }
        ScanLandmarks {
            landmarks,
            up,
            crossing_m,
            drift_per_m,
        }
    }

    /// From extracted trunks.
    pub fn from_trunks(trunks: &[Trunk]) -> Self {
        Self::new(trunks.iter().map(Landmark::from_trunk).collect())
    }

    /// Number of landmarks.
    pub fn len(&self) -> usize {
        self.landmarks.len()
    }

    /// True without landmarks.
    pub fn is_empty(&self) -> bool {
        self.landmarks.is_empty()
    }
}

/// Length-weighted mean of the directions (flipped to agree with +Z of the frame) that
/// lie within 0.25 rad of the best-supported direction (the one with the most
/// length within that angle); Z when empty.
pub fn reference_up(landmarks: &[Landmark]) -> Vec3 {
    let dirs: Vec<(Vec3, f64)> = landmarks
        .iter()
        .map(|l| {
            let d = if l.direction.z < 0.0 {
                -l.direction
            } else {
                l.direction
            };
            (d, l.length_m().max(0.1))
        })
        .collect();
    let cos = UP_OUTLIER_RAD.cos();
    let support = |c: &Vec3| -> f64 {
        dirs.iter()
            .filter(|(d, _)| d.dot(c) >= cos)
            .map(|(_, w)| w)
            .sum()
    };
    let Some((centre, _)) = dirs
        .iter()
        .max_by(|x, y| support(&x.0).total_cmp(&support(&y.0)))
    else {
        return Vec3::z();
    };
    dirs.iter()
        .filter(|(d, _)| d.dot(centre) >= cos)
        .map(|(d, w)| d * *w)
        .sum::<Vec3>()
        .try_normalize(1e-12)
        .unwrap_or(Vec3::z())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn lm(x: f64, y: f64, lean: Vec3) -> Landmark {
        let b = Vec3::new(x, y, -1.0);
        Landmark::new(b, b + (Vec3::z() + lean).normalize() * 5.0, 0.2).unwrap()
    }

    #[test]
    fn crossing_points_move_rigidly_for_vertical_axes() {
        let set = vec![
            lm(5.0, 0.0, Vec3::zeros()),
            lm(0.0, 7.0, Vec3::zeros()),
            lm(-4.0, -3.0, Vec3::zeros()),
        ];
        let iso = Isometry3::from_parts(
            Translation3::new(1.0, -2.0, 0.3),
            UnitQuaternion::from_euler_angles(0.1, -0.05, 0.7),
        );
        let a = ScanLandmarks::new(set.clone());
        let b = ScanLandmarks::new(set.iter().map(|l| l.transformed(&iso)).collect());
        for i in 0..3 {
            for k in 0..3 {
                let da = (a.crossing_m[i] - a.crossing_m[k]).norm();
                let db = (b.crossing_m[i] - b.crossing_m[k]).norm();
                assert!((da - db).abs() < 1e-9);
            }
        }
        assert!((b.up - iso.rotation * Vec3::z()).norm() < 1e-12);
    }

    #[test]
    fn up_ignores_an_outlier_and_defaults_to_z() {
        assert_eq!(reference_up(&[]), Vec3::z());
        let set = vec![
            lm(5.0, 0.0, Vec3::zeros()),
            lm(0.0, 7.0, Vec3::zeros()),
            lm(-4.0, -3.0, Vec3::new(3.0, 0.0, 0.0)),
        ];
        assert!((reference_up(&set) - Vec3::z()).norm() < 1e-12);
        assert!(Landmark::new(Vec3::zeros(), Vec3::zeros(), 0.1).is_none());
    }
}
