//! Simulator support for registration and odometry: the same scene scanned from two
//! poses (translation and full rotation) with the true relative pose, random pair poses
//! in the evaluation's ranges, and smooth pose sequences along a path.
//!
//! Poses are `world_from_sensor`; the relative pose of a pair is
//! `a_from_b = world_from_a⁻¹ · world_from_b`, which maps B's points into A's frame —
//! what [`register`](trunkline_core::localize::register) estimates.

use crate::geometry::Vec3;
use crate::scan::Sensor;
use crate::shapes::point_segment_distance;
use crate::Result;
use crate::{pose_on_ground, simulate, PieceRole, Scene, SimOptions, SimulatedScan};
use nalgebra::Isometry3;
use rand::Rng;
use std::f64::consts::PI;

/// Least horizontal clearance between a sensor spot and any trunk surface, metres.
pub const MIN_CLEARANCE_M: f64 = 0.6;

/// Two scans of one scene and the true `a_from_b`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanPair {
    /// Scan at pose A.
    pub a: SimulatedScan,
    /// Scan at pose B.
    pub b: SimulatedScan,
    /// True transform mapping B's points into A's frame.
    pub a_from_b: Isometry3<f64>,
}

/// Ranges of [`random_pair_poses`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairRanges {
    /// Horizontal displacement of B from A, drawn uniformly in `[0, max]`, metres.
    pub max_displacement_m: f64,
    /// Yaw of B relative to A, uniform in `±max`, radians.
    pub max_yaw_rad: f64,
    /// Roll and pitch of B, each uniform in `±max`, radians.
    pub max_tilt_b_rad: f64,
    /// Roll and pitch of A, each uniform in `±max`, radians.
    pub max_tilt_a_rad: f64,
}

impl Default for PairRanges {
    /// Issue 8's ranges: 3 m, 45° yaw, roll/pitch 10° (B) and 5° (A).
    fn default() -> Self {
        PairRanges {
            max_displacement_m: 3.0,
            max_yaw_rad: 45f64.to_radians(),
            max_tilt_b_rad: 10f64.to_radians(),
            max_tilt_a_rad: 5f64.to_radians(),
        }
    }
}

/// Horizontal distance from the sensor spot (`x`, `y`, at sensor height) to the nearest
/// trunk surface of `scene`, metres (∞ without trees).
pub fn clearance_m(scene: &Scene, x_m: f64, y_m: f64) -> f64 {
    let z = scene.ground.height_at(x_m, y_m) + scene.params.sensor_height_m;
    let p = Vec3::new(x_m, y_m, z);
    scene
        .trees
        .iter()
        .flat_map(|t| t.pieces.iter().filter(|q| q.role == PieceRole::Trunk))
        .map(|q| point_segment_distance(&p, &q.bottom_m, &q.top_m) - q.radius_m)
        .fold(f64::INFINITY, f64::min)
}

/// Random poses A (at the scene origin, any heading) and B (within the ranges, at least
/// [`MIN_CLEARANCE_M`] from any trunk), both on the ground. Returns the poses and the
/// drawn displacement.
pub fn random_pair_poses<R: Rng>(
    scene: &Scene,
    rng: &mut R,
    ranges: &PairRanges,
) -> (Isometry3<f64>, Isometry3<f64>, f64) {
    let sym = |rng: &mut R, m: f64| {
        if m > 0.0 {
            rng.random_range(-m..=m)
        } else {
            0.0
        }
    };
    let yaw_a = rng.random_range(-PI..PI);
    let pose_a = pose_on_ground(
        scene,
        0.0,
        0.0,
        yaw_a,
        sym(rng, ranges.max_tilt_a_rad),
        sym(rng, ranges.max_tilt_a_rad),
    );
    let (mut x, mut y, mut d) = (0.0, 0.0, 0.0);
    for _ in 0..100 {
        d = rng.random_range(0.0..=ranges.max_displacement_m);
        let heading = rng.random_range(-PI..PI);
        (x, y) = (d * heading.cos(), d * heading.sin());
        if clearance_m(scene, x, y) >= MIN_CLEARANCE_M {
            break;
        }
    }
    let pose_b = pose_on_ground(
        scene,
        x,
        y,
        yaw_a + sym(rng, ranges.max_yaw_rad),
        sym(rng, ranges.max_tilt_b_rad),
        sym(rng, ranges.max_tilt_b_rad),
    );
    (pose_a, pose_b, d)
}

/// Scans `scene` from `pose_a` and `pose_b` (noise streams `seed` and `seed + 1`).
pub fn simulate_pair(
    scene: &Scene,
    sensor: &Sensor,
    pose_a: &Isometry3<f64>,
    pose_b: &Isometry3<f64>,
    opts: &SimOptions,
    seed: u64,
) -> Result<ScanPair> {
    let a = simulate(scene, sensor, pose_a, opts, seed)?;
    let b = simulate(scene, sensor, pose_b, opts, seed.wrapping_add(1))?;
    Ok(ScanPair {
        a,
        b,
        a_from_b: pose_a.inverse() * pose_b,
    })
}

/// `n` poses on an elliptic loop (semi-axes 1.3 r and 0.75 r, r = `length_m` / 2π, so
/// about `length_m` long) centred on the scene origin, heading along the path, with a slow roll/pitch sway of
/// `sway_rad`. Spots closer than [`MIN_CLEARANCE_M`] to a trunk are pushed away from it.
pub fn path_poses(scene: &Scene, n: usize, length_m: f64, sway_rad: f64) -> Vec<Isometry3<f64>> {
    // A circle of the given circumference, squashed into an ellipse so the heading
    // change per step varies.
    let r = length_m / (2.0 * PI);
    let spot = |s: f64| -> (f64, f64) {
        let a = 2.0 * PI * s;
        (1.3 * r * a.cos(), 0.75 * r * a.sin())
    };
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let s = i as f64 / n.max(1) as f64 * 0.999;
        let (mut x, mut y) = spot(s);
        for _ in 0..20 {
            let c = clearance_m(scene, x, y);
            if c >= MIN_CLEARANCE_M {
                break;
            }
            // Push away from the nearest trunk along the gradient of the clearance.
            let h = 0.05;
            let gx = clearance_m(scene, x + h, y) - clearance_m(scene, x - h, y);
            let gy = clearance_m(scene, x, y + h) - clearance_m(scene, x, y - h);
            let g = (gx * gx + gy * gy).sqrt().max(1e-9);
            let step = MIN_CLEARANCE_M - c + 0.05;
            x += step * gx / g;
            y += step * gy / g;
        }
        let (nx, ny) = spot(s + 0.002);
        let (sx, sy) = spot(s);
        let yaw = (ny - sy).atan2(nx - sx);
        let roll = sway_rad * (2.0 * PI * 3.0 * s).sin();
        let pitch = sway_rad * (2.0 * PI * 5.0 * s).cos();
        out.push(pose_on_ground(scene, x, y, yaw, roll, pitch));
    }
    out
}

/// Length of the polyline through the poses' positions, metres.
pub fn path_length_m(poses: &[Isometry3<f64>]) -> f64 {
    poses
        .windows(2)
        .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{generate_scene, SceneKind};
    use rand::SeedableRng;

    #[test]
    fn pair_poses_respect_ranges_and_clearance() {
        let scene = generate_scene(SceneKind::Normal, 4);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
        let r = PairRanges::default();
        for _ in 0..50 {
            let (a, b, d) = random_pair_poses(&scene, &mut rng, &r);
            let rel = a.inverse() * b;
            let horiz = (b.translation.vector - a.translation.vector).xy().norm();
            assert!((horiz - d).abs() < 1e-9 && d <= 3.0);
            assert!(rel.rotation.angle() < (45f64 + 20.0).to_radians());
            let (x, y) = (b.translation.x, b.translation.y);
            assert!(clearance_m(&scene, x, y) >= MIN_CLEARANCE_M - 1e-9 || d == 0.0);
        }
    }

    #[test]
    fn path_is_a_loop_of_about_the_asked_length() {
        let scene = generate_scene(SceneKind::Normal, 4);
        let poses = path_poses(&scene, 50, 40.0, 0.05);
        assert_eq!(poses.len(), 50);
        let len = path_length_m(&poses);
        assert!(len > 30.0 && len < 50.0, "{len}");
        for p in &poses {
            assert!(
                clearance_m(&scene, p.translation.x, p.translation.y) >= MIN_CLEARANCE_M - 0.05
            );
        }
    }
}
