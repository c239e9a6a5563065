//! The scan side of a query: trunks levelled by their reference up (roll and pitch come
//! from the trunk axes), their positions at breast height above the scan's ground, and
//! their triangles.

use super::super::landmark::{Landmark, ScanLandmarks};
use super::descriptor::{triangles, Triangle};
use crate::geometry::{median, Vec3};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector2};

/// Levelled axes steeper than this (vertical component) give a breast-height point; flatter
/// ones use their bottom end.
const MIN_DIRECTION_Z: f64 = 0.3;

/// One scan prepared for the look-up.
#[derive(Debug, Clone, PartialEq)]
pub struct Query {
    /// Input indices of the trunks used, nearest to the sensor first.
    pub input_index: Vec<usize>,
    /// Their landmarks, sensor frame, with up and crossings.
    pub scan: ScanLandmarks,
    /// `level_from_scan`: rotates the scan's reference up onto +Z.
    pub level_from_scan: UnitQuaternion<f64>,
    /// Ground height in the levelled frame (sensor at 0), metres.
    pub ground_z_m: f64,
    /// Per trunk, its ground point in the sensor frame: the ground foot, else the axis
    /// at the levelled ground height.
    pub ground_point_m: Vec<Vec3>,
    /// Per trunk, its position at breast height, levelled XY.
    pub positions_m: Vec<Vector2<f64>>,
    /// Triangles of `positions_m`.
    pub triangles: Vec<Triangle>,
}

/// The axis point of levelled landmark `l` at levelled height `z`.
fn at_height(l: &Landmark, z: f64) -> Vec3 {
    if l.direction.z.abs() < MIN_DIRECTION_Z {
        return l.bottom_m;
    }
    l.bottom_m + l.direction * ((z - l.bottom_m.z) / l.direction.z)
}

impl Query {
    /// Prepares `landmarks` (sensor frame): keeps the `max_trunks` nearest the sensor and
    /// at most `max_triangles` triangles (those of the nearest trunks first).
    pub fn new(
        landmarks: &[Landmark],
        max_trunks: usize,
        breast_height_m: f64,
        min_side_m: f64,
        max_side_m: f64,
        max_triangles: usize,
    ) -> Self {
        let mut order: Vec<usize> = (0..landmarks.len()).collect();
        let range = |l: &Landmark| 0.5 * (l.bottom_m + l.top_m).xy().norm();
        order.sort_by(|&a, &b| {
            range(&landmarks[a])
                .total_cmp(&range(&landmarks[b]))
                .then(a.cmp(&b))
        });
        order.truncate(max_trunks);
        let kept: Vec<Landmark> = order.iter().map(|&i| landmarks[i]).collect();
        let scan = ScanLandmarks::new(kept);
        let level = UnitQuaternion::rotation_between(&scan.up, &Vec3::z()).unwrap_or_default();
        let iso = Isometry3::from_parts(Default::default(), level);
        let levelled: Vec<Landmark> = scan.landmarks.iter().map(|l| l.transformed(&iso)).collect();
        let feet: Vec<f64> = levelled
            .iter()
            .filter_map(|l| l.ground_foot_m.map(|g| g.z))
            .collect();
        let ground_z_m = median(feet)
            .or_else(|| median(levelled.iter().map(|l| l.bottom_m.z).collect()))
            .unwrap_or(0.0);
        let mut positions_m = Vec::with_capacity(levelled.len());
        let mut ground_point_m = Vec::with_capacity(levelled.len());
        for l in &levelled {
            let g = l.ground_foot_m.map_or(ground_z_m, |g| g.z);
            positions_m.push(at_height(l, g + breast_height_m).xy());
            let gp = l.ground_foot_m.unwrap_or_else(|| at_height(l, ground_z_m));
            ground_point_m.push(iso.inverse_transform_point(&Point3::from(gp)).coords);
        }
        let n = positions_m.len() as u32;
        let (triangles, _) = triangles(
            &positions_m,
            |_| (0..n).collect(),
            min_side_m,
            max_side_m,
            max_triangles,
        );
        Query {
            input_index: order,
            scan,
            level_from_scan: level,
            ground_z_m,
            ground_point_m,
            positions_m,
            triangles,
        }
    }

    /// Number of trunks used.
    pub fn len(&self) -> usize {
        self.positions_m.len()
    }

    /// True without trunks.
    pub fn is_empty(&self) -> bool {
        self.positions_m.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Translation3;

    #[test]
    fn tilted_scan_gives_level_positions() {
        let trees = [(4.0, 1.0), (-3.0, 6.0), (7.5, -4.0), (-6.0, -5.0)];
        let world: Vec<Landmark> = trees
            .iter()
            .map(|&(x, y)| {
                let mut l =
                    Landmark::new(Vec3::new(x, y, -0.5), Vec3::new(x, y, 5.0), 0.2).unwrap();
                l.ground_foot_m = Some(Vec3::new(x, y, -1.0));
                l
            })
            .collect();
        let scan_from_world = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.1, -0.12, 0.7),
        );
        let scan: Vec<Landmark> = world
            .iter()
            .map(|l| l.transformed(&scan_from_world))
            .collect();
        let q = Query::new(&scan, 40, 1.3, 1.0, 20.0, usize::MAX);
        assert!((q.ground_z_m + 1.0).abs() < 1e-9);
        for (k, &i) in q.input_index.iter().enumerate() {
            let (x, y) = trees[i];
            // Levelled positions are the world ones up to a yaw.
            assert!((q.positions_m[k].norm() - Vector2::new(x, y).norm()).abs() < 1e-9);
            let g = scan_from_world.inverse_transform_point(&Point3::from(q.ground_point_m[k]));
            assert!((g.coords - Vec3::new(x, y, -1.0)).norm() < 1e-9);
        }
        assert_eq!(q.triangles.len(), 4);
    }
}
