//! Rotations and frames: plane bases and the "two rotations" of the stereo fruit-tree paper §4.2.

use super::{Vec2, Vec3};
use nalgebra::Rotation3;

/// A right-handed orthonormal basis `(u, v, n)`; `u`, `v` span the plane normal to `n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Basis {
    /// First in-plane axis.
    pub u: Vec3,
    /// Second in-plane axis, `n × u`.
    pub v: Vec3,
    /// Plane normal (unit).
    pub n: Vec3,
}

impl Basis {
    /// Coordinates of `d` along `u` and `v`: its projection onto the plane.
    #[inline]
    pub fn in_plane(&self, d: &Vec3) -> Vec2 {
        Vec2::new(d.dot(&self.u), d.dot(&self.v))
    }
}

/// An orthonormal basis whose third axis is `normal` (normalised here).
///
/// For `normal = Z` the basis is exactly (X, Y, Z), so the projection plane of Song et al.
/// §IV-A starts as the XY plane. Returns `None` for a zero or non-finite normal.
pub fn orthonormal_basis(normal: Vec3) -> Option<Basis> {
    let len = normal.norm();
    if !(len.is_finite() && len > 0.0) {
        return None;
    }
    let n = normal / len;
    // Project X on the plane; fall back to Y when n is close to X.
    let seed = if n.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let u = (seed - n * seed.dot(&n)).normalize();
    let v = n.cross(&u);
    Some(Basis { u, v, n })
}

/// The rotation taking the +Y axis onto `direction`, composed as in the stereo fruit-tree paper §4.2 of two
/// rotations: about X by the elevation `asin(d_z)`, then about Z by `atan2(−d_x, d_y)`.
///
/// Returns `None` for a zero or non-finite direction.
///
/// # Examples
/// ```
/// use trunkline_core::geometry::{rotation_y_to, Vec3};
/// let d = Vec3::new(0.3, -0.5, 0.8).normalize();
/// let r = rotation_y_to(d).unwrap();
/// assert!((r * Vec3::y() - d).norm() < 1e-12);
/// ```
pub fn rotation_y_to(direction: Vec3) -> Option<Rotation3<f64>> {
    let len = direction.norm();
    if !(len.is_finite() && len > 0.0) {
        return None;
    }
    let d = direction / len;
    let elevation = d.z.clamp(-1.0, 1.0).asin();
    let heading = if d.x.abs() + d.y.abs() < 1e-15 {
        0.0
    } else {
        (-d.x).atan2(d.y)
    };
    let rx = Rotation3::from_axis_angle(&Vec3::x_axis(), elevation);
    let rz = Rotation3::from_axis_angle(&Vec3::z_axis(), heading);
    Some(rz * rx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal_and_identity_for_z() {
        let b = orthonormal_basis(Vec3::z()).unwrap();
        assert!((b.u - Vec3::x()).norm() < 1e-15 && (b.v - Vec3::y()).norm() < 1e-15);
        for n in [
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.2, 0.3, 0.9),
            Vec3::new(-1.0, 1e-9, 0.0),
        ] {
            let b = orthonormal_basis(n).unwrap();
            assert!(b.u.dot(&b.v).abs() < 1e-12 && b.u.dot(&b.n).abs() < 1e-12);
            assert!((b.u.cross(&b.v) - b.n).norm() < 1e-12);
        }
        assert!(orthonormal_basis(Vec3::zeros()).is_none());
    }

    #[test]
    fn rotation_maps_y_onto_any_direction() {
        for d in [
            Vec3::z(),
            -Vec3::z(),
            Vec3::x(),
            -Vec3::y(),
            Vec3::new(1.0, 2.0, -3.0),
        ] {
            let r = rotation_y_to(d).unwrap();
            assert!((r * Vec3::y() - d.normalize()).norm() < 1e-12, "{d:?}");
        }
    }
}
