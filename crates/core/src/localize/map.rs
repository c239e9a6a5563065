//! A landmark map for scan-to-map odometry: trunks in the odometry frame, each fused
//! over the scans that saw it.
//!
//! A map trunk keeps the axis segments of its last observations (moved into the map
//! frame); its axis is the least-squares line through points sampled on them
//! ([`fit_line3`]), its extent the union of their projections, its foot the lowest
//! observed bottom end (a foot hidden by undergrowth is only ever too high), its ground
//! foot the mean of the observed ones projected on the axis, its radius the mean.

use super::associate::Candidate;
use super::landmark::Landmark;
use super::params::AssociateParams;
use super::refine::gate;
use crate::geometry::{fit_line3, Vec3};
use nalgebra::Isometry3;

/// Observations kept per map trunk.
pub const MAX_OBSERVATIONS: usize = 16;

/// Points sampled per observed segment for the axis fit.
const FIT_SAMPLES: usize = 5;

/// One map trunk as written to a map file (map frame, metres).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MapRecord {
    /// Map id.
    pub id: usize,
    /// Lower end of the fused axis segment, metres.
    #[serde(alias = "bottom")]
    pub bottom_m: [f64; 3],
    /// Upper end, metres.
    #[serde(alias = "top")]
    pub top_m: [f64; 3],
    /// Unit direction, bottom to top.
    pub direction: [f64; 3],
    /// Radius, metres.
    #[serde(alias = "radius")]
    pub radius_m: f64,
    /// Scans that saw it.
    pub observations: usize,
    /// Index of the last scan that saw it.
    pub last_seen: usize,
}

/// One map trunk.
#[derive(Debug, Clone, PartialEq)]
pub struct MapLandmark {
    /// Map id (index in [`LandmarkMap::landmarks`]).
    pub id: usize,
    /// The fused landmark, map frame.
    pub landmark: Landmark,
    /// Scans that saw it.
    pub observations: usize,
    /// Index of the last scan that saw it.
    pub last_seen: usize,
    segments: Vec<(Vec3, Vec3, f64)>,
    ground_feet: Vec<Vec3>,
    radius_sum_m: f64,
}

impl MapLandmark {
    fn new(id: usize, l: Landmark, scan: usize) -> Self {
        MapLandmark {
            id,
            landmark: l,
            observations: 1,
            last_seen: scan,
            segments: vec![(l.bottom_m, l.top_m, l.foot_range_m)],
            ground_feet: l.ground_foot_m.into_iter().collect(),
            radius_sum_m: l.radius_m,
        }
    }

    fn absorb(&mut self, l: Landmark, scan: usize) {
        self.observations += 1;
        self.last_seen = scan;
        self.radius_sum_m += l.radius_m;
        if self.segments.len() == MAX_OBSERVATIONS {
            self.segments.remove(0);
        }
        self.segments.push((l.bottom_m, l.top_m, l.foot_range_m));
        if let Some(g) = l.ground_foot_m {
            if self.ground_feet.len() == MAX_OBSERVATIONS {
                self.ground_feet.remove(0);
            }
            self.ground_feet.push(g);
        }
        let pts: Vec<Vec3> = self
            .segments
            .iter()
            .flat_map(|(b, t, _)| {
                (0..FIT_SAMPLES).map(move |s| b + (t - b) * (s as f64 / (FIT_SAMPLES - 1) as f64))
            })
            .collect();
        let Some(fit) = fit_line3(&pts) else {
            return;
        };
        let line = fit.line;
        let mut dir = line.direction;
        if dir.dot(&self.landmark.direction) < 0.0 {
            dir = -dir;
        }
        let along = |p: &Vec3| (p - line.point_m).dot(&dir);
        let (lo, foot_range_m) = self
            .segments
            .iter()
            .map(|(b, _, r)| (along(b), *r))
            .fold((f64::INFINITY, 0.0), |x, y| if y.0 < x.0 { y } else { x });
        let hi = self
            .segments
            .iter()
            .map(|(_, t, _)| along(t))
            .fold(f64::NEG_INFINITY, f64::max);
        let radius = self.radius_sum_m / self.observations as f64;
        if let Some(fused) = Landmark::new(line.point_m + dir * lo, line.point_m + dir * hi, radius)
        {
            let ground_foot_m = (!self.ground_feet.is_empty()).then(|| {
                let h =
                    self.ground_feet.iter().map(along).sum::<f64>() / self.ground_feet.len() as f64;
                line.point_m + dir * h
            });
            self.landmark = Landmark {
                foot_range_m,
                ground_foot_m,
                ..fused
            };
        }
    }
}

/// Trunks in the odometry (map) frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LandmarkMap {
    /// The map trunks, by id.
    pub landmarks: Vec<MapLandmark>,
}

impl LandmarkMap {
    /// An empty map.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of map trunks.
    pub fn len(&self) -> usize {
        self.landmarks.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.landmarks.is_empty()
    }

    /// The map as records, by id.
    pub fn records(&self) -> Vec<MapRecord> {
        let a = |v: &Vec3| [v.x, v.y, v.z];
        self.landmarks
            .iter()
            .map(|m| MapRecord {
                id: m.id,
                bottom_m: a(&m.landmark.bottom_m),
                top_m: a(&m.landmark.top_m),
                direction: a(&m.landmark.direction),
                radius_m: m.landmark.radius_m,
                observations: m.observations,
                last_seen: m.last_seen,
            })
            .collect()
    }

    /// The fused landmarks, by id.
    pub fn fused(&self) -> Vec<Landmark> {
        self.landmarks.iter().map(|m| m.landmark).collect()
    }

    /// Correspondences (a = map id, b = scan index) of `scan` placed at `map_from_scan`:
    /// radius-compatible pairs within `distance_m` / `angle_rad` ([`gate`]), one-to-one.
    pub fn associate(
        &self,
        scan: &[Landmark],
        map_from_scan: &Isometry3<f64>,
        radius: &AssociateParams,
        distance_m: f64,
        angle_rad: f64,
    ) -> Vec<Candidate> {
        let map = self.fused();
        let mut cands = Vec::new();
        for (ia, la) in map.iter().enumerate() {
            for (ib, lb) in scan.iter().enumerate() {
                let tol =
                    radius.radius_abs_tol_m + radius.radius_rel_tol * la.radius_m.max(lb.radius_m);
                if (la.radius_m - lb.radius_m).abs() <= tol {
                    cands.push(Candidate { a: ia, b: ib });
                }
            }
        }
        gate(
            &map,
            scan,
            &cands,
            map_from_scan,
            distance_m,
            angle_rad,
            FIT_SAMPLES,
        )
    }

    /// Adds scan `index` placed at `map_from_scan`: matched trunks (`matches`, a = map
    /// id, b = scan index) are fused, the others become new map trunks.
    pub fn update(
        &mut self,
        scan: &[Landmark],
        map_from_scan: &Isometry3<f64>,
        matches: &[Candidate],
        index: usize,
    ) {
        let mut matched = vec![false; scan.len()];
        for m in matches {
            if let (Some(ml), Some(l)) = (self.landmarks.get_mut(m.a), scan.get(m.b)) {
                ml.absorb(l.transformed(map_from_scan), index);
                matched[m.b] = true;
            }
        }
        for (l, _) in scan.iter().zip(&matched).filter(|(_, &m)| !m) {
            let id = self.landmarks.len();
            self.landmarks
                .push(MapLandmark::new(id, l.transformed(map_from_scan), index));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fuses_overlapping_observations_and_adds_new_ones() {
        let mut map = LandmarkMap::new();
        let l1 = Landmark::new(Vec3::new(5.0, 0.0, 0.0), Vec3::new(5.0, 0.0, 3.0), 0.2).unwrap();
        map.update(&[l1], &Isometry3::identity(), &[], 0);
        let l2 = Landmark::new(Vec3::new(5.0, 0.0, -0.5), Vec3::new(5.0, 0.0, 5.0), 0.22).unwrap();
        let other = Landmark::new(Vec3::new(0.0, 6.0, 0.0), Vec3::new(0.0, 6.0, 4.0), 0.1).unwrap();
        let m = map.associate(
            &[l2, other],
            &Isometry3::identity(),
            &AssociateParams::default(),
            0.3,
            0.05,
        );
        assert_eq!(m, vec![Candidate { a: 0, b: 0 }]);
        map.update(&[l2, other], &Isometry3::identity(), &m, 1);
        assert_eq!(map.len(), 2);
        let f = &map.landmarks[0];
        assert_eq!(f.observations, 2);
        assert!(
            (f.landmark.bottom_m.z + 0.5).abs() < 1e-9 && (f.landmark.top_m.z - 5.0).abs() < 1e-9
        );
        assert!((f.landmark.radius_m - 0.21).abs() < 1e-12);
    }
}
