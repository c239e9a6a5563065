//! Which trunk each point of a scan was made of, from what the pipeline kept: the points
//! of the sections merged into each trunk (row pipeline), or the circle inliers of each
//! stem (multi-view stem pipeline). No second fit: the points are looked up by their
//! coordinates as the pipeline held them (f32, relative to the scan origin).

use super::Extraction;
use crate::stems::StemRun;
use std::collections::HashMap;

/// Trunk id per point, looked up by coordinates relative to the scan origin.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrunkMembership {
    by_point: HashMap<[u32; 3], u32>,
    /// Points claimed by a second trunk (a cross-line section sharing a row point with
    /// another tree): they keep the first, lowest, id.
    shared: u64,
}

/// The hash key of a point: the bits of its f32 coordinates, −0 taken as +0.
fn key(p: [f32; 3]) -> [u32; 3] {
    p.map(|v| if v == 0.0 { 0 } else { v.to_bits() })
}

impl TrunkMembership {
    /// The points of the sections of each trunk of a row-pipeline extraction
    /// ([`super::Trunk::section_ids`] into [`Extraction::sections`]).
    pub fn from_sections(ex: &Extraction) -> Self {
        let by_id: HashMap<u32, usize> = ex
            .sections
            .iter()
            .enumerate()
            .map(|(k, s)| (s.id, k))
            .collect();
        let mut m = TrunkMembership::default();
        for t in &ex.trunks {
            for id in &t.section_ids {
                if let Some(&k) = by_id.get(id) {
                    for &p in &ex.sections[k].points {
                        m.insert(p, t.id);
                    }
                }
            }
        }
        m
    }

    /// The circle inliers of each stem of a stem-pipeline run
    /// ([`super::Trunk::section_ids`] into [`StemRun::circles`]).
    pub fn from_stems(run: &StemRun) -> Self {
        let mut m = TrunkMembership::default();
        for t in &run.extraction.trunks {
            for &k in &t.section_ids {
                if let Some(c) = run.circles.get(k as usize) {
                    for q in &c.points {
                        m.insert([q[0] as f32, q[1] as f32, q[2] as f32], t.id);
                    }
                }
            }
        }
        m
    }

    fn insert(&mut self, p: [f32; 3], id: u32) {
        match self.by_point.entry(key(p)) {
            std::collections::hash_map::Entry::Vacant(e) => {
                e.insert(id);
            }
            std::collections::hash_map::Entry::Occupied(mut e) => {
                if *e.get() != id {
                    self.shared += 1;
                    if id < *e.get() {
                        e.insert(id);
                    }
                }
            }
        }
    }

    /// The trunk of the point at `p` (relative to the scan origin, metres), if any.
    pub fn trunk_of(&self, p: [f32; 3]) -> Option<u32> {
        self.by_point.get(&key(p)).copied()
    }

    /// Distinct points of some trunk.
    pub fn len(&self) -> usize {
        self.by_point.len()
    }

    /// True when no point belongs to a trunk.
    pub fn is_empty(&self) -> bool {
        self.by_point.is_empty()
    }

    /// Points claimed by two trunks (kept by the lower id).
    pub fn shared(&self) -> u64 {
        self.shared
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;
    use crate::scan::{Point, Row, RowSource, Scan};

    /// Rows of a nodding-like scan of one vertical cylinder (radius 0.15 m, 4 m away)
    /// in front of a far wall: the wall's points belong to no trunk.
    fn cylinder_scan() -> Scan {
        let mut rows = Vec::new();
        for r in 0..60u32 {
            let z = -1.0 + r as f32 * 0.05;
            let mut points = Vec::new();
            for c in 0..400u32 {
                let a = -0.6 + c as f64 * 0.003;
                let (dx, dy) = (a.cos(), a.sin());
                // Ray from the origin against the circle centred (4, 0), radius 0.15.
                let b = dx * 4.0;
                let disc = b * b - (16.0 - 0.0225);
                let t = if disc >= 0.0 { b - disc.sqrt() } else { 12.0 };
                points.push(Point::new((dx * t) as f32, (dy * t) as f32, z, r, c));
            }
            rows.push(Row { index: r, points });
        }
        Scan {
            rows,
            timestamp_s: None,
            row_source: RowSource::Real,
            origin_m: [0.0; 3],
        }
    }

    #[test]
    fn every_point_of_the_trunk_and_no_other_is_a_member() {
        let scan = cylinder_scan();
        let ex = crate::trunk::extract(&scan, &Params::default()).unwrap();
        assert_eq!(ex.trunks.len(), 1, "{:?}", ex.stats);
        let m = TrunkMembership::from_sections(&ex);
        assert_eq!(m.len() as u32, ex.trunks[0].points);
        assert_eq!(m.shared(), 0);
        // Brute force: a member is a point on the cylinder surface, and the trunk's
        // points are a subset of the scan's cylinder points.
        let mut on_cylinder = 0;
        for p in scan.points() {
            let d = ((p.x as f64 - 4.0).powi(2) + (p.y as f64).powi(2)).sqrt();
            let member = m.trunk_of([p.x, p.y, p.z]);
            if member.is_some() {
                assert!((d - 0.15).abs() < 1e-3, "member off the surface: {d}");
                assert_eq!(member, Some(0));
            }
            on_cylinder += usize::from((d - 0.15).abs() < 1e-3);
        }
        assert!(m.len() <= on_cylinder && m.len() * 10 >= on_cylinder * 8);
        assert_eq!(m.trunk_of([12.0, 0.0, 0.0]), None);
    }

    #[test]
    fn stem_members_are_the_inliers_of_its_circles() {
        let mut pts = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                pts.push([i as f64 * 0.1, j as f64 * 0.1, 0.0]);
            }
        }
        for k in 0..6000 {
            let a = k as f64 * 0.61;
            pts.push([3.0 + 0.15 * a.cos(), 3.0 + 0.15 * a.sin(), k as f64 * 0.001]);
        }
        let run = crate::stems::extract_stems(&pts, &crate::stems::StemParams::default()).unwrap();
        assert_eq!(run.extraction.trunks.len(), 1);
        let m = TrunkMembership::from_stems(&run);
        assert_eq!(m.len() as u32, run.extraction.trunks[0].points);
        let p = crate::stems::StemParams::default();
        let heights = crate::stems::heights_above(&pts, &run.dtm);
        let mut members = 0;
        for (q, h) in pts.iter().zip(&heights) {
            if m.trunk_of([q[0] as f32, q[1] as f32, q[2] as f32])
                .is_some()
            {
                members += 1;
                // Brute force: a member lies on the stem, within the slices.
                let d = ((q[0] - 3.0).powi(2) + (q[1] - 3.0).powi(2)).sqrt();
                assert!((d - 0.15).abs() < 1e-9, "{q:?}");
                assert!(*h >= p.min_height_m && *h < p.max_height_m, "{h}");
            }
        }
        assert_eq!(members, m.len());
    }
}
