//! Stage 5 — the crown skeleton from the 3D feature points (Xu et al. §3.3 (i)–(v), paper
//! 001 §3.2 (1)–(3)).
//!
//! The UAV looks down, so height is the opposite of depth. Points are first put in a
//! **tree frame** (z up, right-handed): `x = X`, `y = −Y`, `z = Z_ground − Z`, with
//! `Z_ground` the largest depth, so that the lowest point has `z = 0`. Then:
//!
//! 1. `dz = z_max − z_min` is the tree height.
//! 2. The main trunk (depth 1) is the vertical through the highest point, from `z_min` up
//!    to it; the highest point is included.
//! 3. Among the points not yet included, take the one nearest to any trunk (point-to-segment
//!    distance) whose depth is below the limit.
//! 4. Grow a new trunk from that trunk to the point at 30° to it: it starts on the trunk
//!    `r·cot 30°` before the foot of the perpendicular (`r` = the point's distance to the
//!    trunk's line), clamped to the trunk's ends — a clamp bends the angle, which the
//!    papers do not address. Its depth is the parent's plus one (at most `max_depth`).
//! 5. Repeat from 3 until every point is included.
//!
//! A point lying on its trunk adds no trunk. Paper 001 also mentions limits of 6 and 3 in a
//! garbled sentence; only the depth limit of both papers is implemented.

use super::depth::CrownPoint;
use super::params::CrownSkeletonParams;
use crate::geometry::Vec3;
use crate::{Error, Result};

/// Camera frame → tree frame (z up): `x = X`, `y = −Y`, `z = ground_depth − Z`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreeFrame {
    /// Depth of the lowest point (largest `Z`) in the unit of `T`.
    pub ground_depth_m: f64,
}

impl TreeFrame {
    /// The frame whose ground is the deepest of `points`.
    pub fn from_points(points: &[CrownPoint]) -> Option<TreeFrame> {
        let g = points
            .iter()
            .map(|p| p.camera_m.z)
            .fold(f64::NEG_INFINITY, f64::max);
        g.is_finite().then_some(TreeFrame { ground_depth_m: g })
    }

    /// A camera-frame point in the tree frame.
    pub fn tree_from_camera(&self, p: &Vec3) -> Vec3 {
        Vec3::new(p.x, -p.y, self.ground_depth_m - p.z)
    }
}

/// One limb of the skeleton (the main trunk or a branch segment), tree frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limb {
    /// Index in [`Skeleton::trunks`].
    pub id: usize,
    /// The trunk it grows from (`None` for the main trunk).
    pub parent: Option<usize>,
    /// 1 for the main trunk, parent's depth + 1 otherwise.
    pub depth: u32,
    /// Start point (on the parent), metres.
    pub start_m: Vec3,
    /// End point (the feature point it reaches), metres.
    pub end_m: Vec3,
    /// Index of the feature point at its end.
    pub point: usize,
}

impl Limb {
    /// Length, metres.
    pub fn length_m(&self) -> f64 {
        (self.end_m - self.start_m).norm()
    }
}

/// Output of [`build_skeleton`].
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    /// Trunks; `trunks[0]` is the main trunk.
    pub trunks: Vec<Limb>,
    /// Tree height `dz`, metres.
    pub height_m: f64,
    /// Deepest trunk level present.
    pub max_depth: u32,
}

/// Distance from `p` to the segment `a`–`b`.
fn segment_distance(p: &Vec3, a: &Vec3, b: &Vec3) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Start of a branch from trunk `a`–`b` to `p` at `angle` to the trunk.
fn branch_start(p: &Vec3, a: &Vec3, b: &Vec3, angle_rad: f64) -> Vec3 {
    let ab = b - a;
    let len = ab.norm();
    if len == 0.0 {
        return *a;
    }
    let d = ab / len;
    let s = (p - a).dot(&d);
    let r = (p - (a + d * s)).norm();
    let s0 = (s - r / angle_rad.tan()).clamp(0.0, len);
    a + d * s0
}

/// Builds the skeleton of `points_m` (tree frame).
///
/// Errors when there is no point or a point is not finite.
pub fn build_skeleton(points_m: &[Vec3], params: &CrownSkeletonParams) -> Result<Skeleton> {
    if points_m.is_empty() {
        return Err(Error::Empty {
            what: "no 3D feature point: the skeleton needs at least one".into(),
        });
    }
    if !points_m.iter().all(|p| p.iter().all(|v| v.is_finite())) {
        return Err(Error::NonFinite {
            what: "a 3D feature point".into(),
        });
    }
    let top = (0..points_m.len())
        .max_by(|&i, &j| points_m[i].z.total_cmp(&points_m[j].z))
        .expect("non-empty");
    let z_min = points_m.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let pt = points_m[top];
    let mut trunks = vec![Limb {
        id: 0,
        parent: None,
        depth: 1,
        start_m: Vec3::new(pt.x, pt.y, z_min),
        end_m: pt,
        point: top,
    }];
    // Nearest eligible trunk of every point not yet included.
    let mut best: Vec<Option<(f64, usize)>> = points_m
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (i != top).then(|| (segment_distance(p, &trunks[0].start_m, &trunks[0].end_m), 0))
        })
        .collect();
    let eligible = |t: &Limb| t.depth < params.max_depth;
    if !eligible(&trunks[0]) {
        best.iter_mut().for_each(|b| *b = None);
    }
    loop {
        let next = best
            .iter()
            .enumerate()
            .filter_map(|(i, b)| b.map(|(d, t)| (i, d, t)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Some((i, _, parent)) = next else { break };
        best[i] = None;
        let p = points_m[i];
        let pa = trunks[parent];
        let start = branch_start(&p, &pa.start_m, &pa.end_m, params.branch_angle_rad);
        if (p - start).norm() <= 1e-12 * (1.0 + p.norm()) {
            continue; // on the trunk already
        }
        let t = Limb {
            id: trunks.len(),
            parent: Some(parent),
            depth: pa.depth + 1,
            start_m: start,
            end_m: p,
            point: i,
        };
        trunks.push(t);
        if eligible(&t) {
            for (j, b) in best.iter_mut().enumerate() {
                if let Some((d, _)) = b {
                    let dj = segment_distance(&points_m[j], &t.start_m, &t.end_m);
                    if dj < *d {
                        *b = Some((dj, t.id));
                    }
                }
            }
        }
    }
    let max_depth = trunks.iter().map(|t| t.depth).max().unwrap_or(1);
    Ok(Skeleton {
        trunks,
        height_m: pt.z - z_min,
        max_depth,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_worked_three_points() {
        // Top at (0,0,10); a point 2 m aside at z = 6; a point beyond it.
        let pts = [
            Vec3::new(0.0, 0.0, 10.0),
            Vec3::new(2.0, 0.0, 6.0),
            Vec3::new(3.0, 0.0, 5.5),
            Vec3::new(0.0, 0.0, 0.0),
        ];
        let s = build_skeleton(&pts, &CrownSkeletonParams::default()).unwrap();
        assert_eq!(s.height_m, 10.0);
        let main = s.trunks[0];
        assert_eq!(
            (main.start_m, main.end_m, main.depth),
            (Vec3::new(0.0, 0.0, 0.0), pts[0], 1)
        );
        // The ground point lies on the main trunk: no trunk for it.
        assert_eq!(s.trunks.len(), 3);
        let b = s.trunks[1];
        assert_eq!((b.parent, b.depth, b.point), (Some(0), 2, 1));
        // Starts 2·cot 30° = 3.464 m below the foot at z = 6.
        assert!((b.start_m - Vec3::new(0.0, 0.0, 6.0 - 2.0 * 3f64.sqrt())).norm() < 1e-12);
        let dir = (b.end_m - b.start_m).normalize();
        assert!((dir.z.acos().to_degrees() - 30.0).abs() < 1e-9);
        // The third point is nearer to the branch than to the main trunk.
        assert_eq!((s.trunks[2].parent, s.trunks[2].depth), (Some(1), 3));
    }

    #[test]
    fn depth_never_exceeds_the_limit() {
        // A chain of points each nearest to the previous one.
        let pts: Vec<Vec3> = (0..12)
            .map(|i| Vec3::new(i as f64, 0.0, 20.0 - 0.3 * i as f64))
            .collect();
        for max_depth in [1, 2, 4] {
            let s = build_skeleton(
                &pts,
                &CrownSkeletonParams {
                    max_depth,
                    ..CrownSkeletonParams::default()
                },
            )
            .unwrap();
            assert!(s.trunks.iter().all(|t| t.depth <= max_depth));
            assert_eq!(s.max_depth, max_depth);
            for t in &s.trunks[1..] {
                assert!(s.trunks[t.parent.unwrap()].depth < t.depth);
            }
        }
        assert!(build_skeleton(&[], &CrownSkeletonParams::default()).is_err());
        assert!(build_skeleton(
            &[Vec3::new(f64::NAN, 0.0, 0.0)],
            &CrownSkeletonParams::default()
        )
        .is_err());
        let one =
            build_skeleton(&[Vec3::new(1.0, 2.0, 3.0)], &CrownSkeletonParams::default()).unwrap();
        assert_eq!((one.trunks.len(), one.height_m), (1, 0.0));
    }
}
