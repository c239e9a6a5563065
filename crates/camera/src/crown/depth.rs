//! Stage 4 — depth of the matched feature points by triangulation (Xu et al. §3.2, eqs.
//! 11–15).
//!
//! With `R₁ = R₂ = I` (eq. 15), `t₁ = 0`, `t₂ = (Tx, Ty, 0)` and the intrinsics of eq. 14,
//! eq. 12 gives `u₂ − u₁ = fu·Tx / Z` and `v₂ − v₁ = fv·Ty / Z`. The paper solves the `v`
//! equation only (eq. 13, a flight along the image rows):
//!
//! ```text
//! Z = −fv·Ty / (v₁ − v₂),   X = (u₁ − u₀)·Z / fu,   Y = (v₁ − v₀)·Z / fv
//! ```
//!
//! Here both equations are used in least squares, `1/Z = a·δ / ‖a‖²` with
//! `a = (fu·Tx, fv·Ty)` and `δ = (u₂ − u₁, v₂ − v₁)`, which is eq. 13 exactly when
//! `Tx = 0` and its `u` twin when `Ty = 0`.

use super::matching::RegionMatch;
use super::params::StereoRig;
use crate::geometry::Vec3;

/// A triangulated feature point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrownPoint {
    /// Id of the image-1 region it comes from.
    pub region_id: u32,
    /// `(X_W, Y_W, Z_W)` in camera 1's frame (X along u, Y along v, Z = depth along the
    /// optical axis), in the unit of `T`.
    pub camera_m: Vec3,
}

/// Triangulates one correspondence `(u₁, v₁) ↔ (u₂, v₂)`.
///
/// Returns `None` when the displacement does not point along the flight direction
/// (`Z ≤ 0` or not finite).
///
/// # Examples
/// ```
/// use trunkline_camera::crown::{depth::triangulate, StereoRig};
/// let rig = StereoRig { fu_px: 800.0, fv_px: 800.0, u0_px: 100.0, v0_px: 100.0, tx_m: 0.0, ty_m: 2.0 };
/// // A point at Z = 40 moves by fv·Ty/Z = 40 px along v.
/// let p = triangulate(&rig, [120.0, 90.0], [120.0, 130.0]).unwrap();
/// assert!((p.z - 40.0).abs() < 1e-12 && (p.x - 1.0).abs() < 1e-12 && (p.y + 0.5).abs() < 1e-12);
/// ```
pub fn triangulate(rig: &StereoRig, p1_px: [f64; 2], p2_px: [f64; 2]) -> Option<Vec3> {
    let a = rig.flight_vector();
    let delta = [p2_px[0] - p1_px[0], p2_px[1] - p1_px[1]];
    let inv_z = (a[0] * delta[0] + a[1] * delta[1]) / (a[0] * a[0] + a[1] * a[1]);
    let z = 1.0 / inv_z;
    if !(z.is_finite() && z > 0.0) {
        return None;
    }
    let x = (p1_px[0] - rig.u0_px) * z / rig.fu_px;
    let y = (p1_px[1] - rig.v0_px) * z / rig.fv_px;
    Some(Vec3::new(x, y, z))
}

/// Triangulates every match; matches that give no valid depth are left out.
pub fn triangulate_matches(rig: &StereoRig, matches: &[RegionMatch]) -> Vec<CrownPoint> {
    matches
        .iter()
        .filter_map(|m| {
            triangulate(rig, [m.u1, m.v1], [m.u2, m.v2]).map(|camera_m| CrownPoint {
                region_id: m.region_id,
                camera_m,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Projects with eq. 12: `λ (u, v, 1)ᵀ = K (I | t) (X, 1)ᵀ`.
    fn project(rig: &StereoRig, x: Vec3, t: [f64; 2]) -> [f64; 2] {
        let c = Vec3::new(x.x + t[0], x.y + t[1], x.z);
        [
            rig.u0_px + rig.fu_px * c.x / c.z,
            rig.v0_px + rig.fv_px * c.y / c.z,
        ]
    }

    #[test]
    fn equals_eq13_for_a_flight_along_v_and_inverts_projection() {
        let rig = StereoRig {
            fu_px: 700.0,
            fv_px: 720.0,
            u0_px: 64.0,
            v0_px: 60.0,
            tx_m: 0.0,
            ty_m: -1.5,
        };
        let x = Vec3::new(2.0, -3.0, 35.0);
        let (p1, p2) = (
            project(&rig, x, [0.0, 0.0]),
            project(&rig, x, [rig.tx_m, rig.ty_m]),
        );
        let got = triangulate(&rig, p1, p2).unwrap();
        assert!((got - x).norm() < 1e-9, "{got:?}");
        // Eq. 13 verbatim.
        let (u1, v1, v2) = (p1[0], p1[1], p2[1]);
        let zw = -rig.fv_px * rig.ty_m / (v1 - v2);
        let xw = -rig.fv_px * rig.ty_m * (u1 - rig.u0_px) / (rig.fu_px * (v1 - v2));
        let yw = -rig.ty_m * (v1 - rig.v0_px) / (v1 - v2);
        assert!((got - Vec3::new(xw, yw, zw)).norm() < 1e-9);
        // An oblique flight.
        let rig2 = StereoRig {
            tx_m: 0.8,
            ty_m: 0.6,
            ..rig
        };
        let (q1, q2) = (project(&rig2, x, [0.0, 0.0]), project(&rig2, x, [0.8, 0.6]));
        assert!((triangulate(&rig2, q1, q2).unwrap() - x).norm() < 1e-9);
        // Displacement against the flight direction: no depth.
        assert!(triangulate(&rig, p2, p1).is_none());
        assert!(triangulate(&rig, p1, p1).is_none());
    }
}
