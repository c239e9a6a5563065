//! Closed-form first transform from matched axes (before [`super::refine`]).
//!
//! One weighted Kabsch (SVD) over two kinds of pairs: the matched directions, weighted
//! by a lever of [`DIRECTION_LEVER_M`], and the centred crossings of the plane through
//! each sensor perpendicular to up. Where the directions differ enough they fix the whole
//! rotation; where the trunks are all near-parallel (gravity-aligned) they fix only the
//! tilt and the crossings, spread in the horizontal plane, fix the rotation about up.
//! The translation is the crossings' centroid difference plus, along up, the most
//! supported offset of the trunk feet (the crossings are both at sensor height, and the
//! sensors' heights differ).

use super::associate::Candidate;
use super::landmark::ScanLandmarks;
use crate::geometry::Vec3;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

/// Weight of a direction pair relative to a crossing pair, as a lever in metres.
pub const DIRECTION_LEVER_M: f64 = 5.0;

/// The value of `values` with the most others within `window` of it, refined to the
/// mean of those; `None` when empty.
pub fn robust_mode(values: &[f64], window: f64) -> Option<f64> {
    let support = |v: f64| values.iter().filter(|&&w| (w - v).abs() <= window).count();
    let best = values.iter().copied().max_by(|&x, &y| {
        support(x)
            .cmp(&support(y))
            .then_with(|| y.abs().total_cmp(&x.abs()))
    })?;
    let near: Vec<f64> = values
        .iter()
        .copied()
        .filter(|w| (w - best).abs() <= window)
        .collect();
    Some(near.iter().sum::<f64>() / near.len() as f64)
}

/// True when every match pairs two bit-identical landmarks: the transform is the identity.
pub fn is_exact_identity(a: &ScanLandmarks, b: &ScanLandmarks, matches: &[Candidate]) -> bool {
    !matches.is_empty() && matches.iter().all(|m| a.landmarks[m.a] == b.landmarks[m.b])
}

/// The first `a_from_b` from `matches` (module docs); `None` for fewer than two matches
/// or a degenerate SVD. `foot_window_m` is the window of the feet's offset mode.
pub fn initial_transform(
    a: &ScanLandmarks,
    b: &ScanLandmarks,
    matches: &[Candidate],
    foot_window_m: f64,
) -> Option<Isometry3<f64>> {
    if matches.len() < 2 {
        return None;
    }
    if is_exact_identity(a, b, matches) {
        return Some(Isometry3::identity());
    }
    let n = matches.len() as f64;
    let ca: Vec3 = matches.iter().map(|m| a.crossing_m[m.a]).sum::<Vec3>() / n;
    let cb: Vec3 = matches.iter().map(|m| b.crossing_m[m.b]).sum::<Vec3>() / n;
    let mut h = Matrix3::<f64>::zeros();
    let w_dir = DIRECTION_LEVER_M * DIRECTION_LEVER_M;
    for m in matches {
        let pa = a.crossing_m[m.a] - ca;
        let pb = b.crossing_m[m.b] - cb;
        h += pb * pa.transpose();
        h += w_dir * b.landmarks[m.b].direction * a.landmarks[m.a].direction.transpose();
    }
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut v = v_t.transpose();
    if (v * u.transpose()).determinant() < 0.0 {
        let mut c = v.column_mut(2);
        c *= -1.0;
    }
    let r = v * u.transpose();
    if !r.iter().all(|x| x.is_finite()) {
        return None;
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let mut t = ca - rot * cb;
    let offsets: Vec<f64> = matches
        .iter()
        .map(|m| {
            let la = &a.landmarks[m.a];
            (la.bottom_m - (rot * b.landmarks[m.b].bottom_m + t)).dot(&a.up)
        })
        .collect();
    t += a.up * robust_mode(&offsets, foot_window_m).unwrap_or(0.0);
    Some(Isometry3::from_parts(Translation3::from(t), rot))
}

#[cfg(test)]
mod tests {
    use super::super::landmark::Landmark;
    use super::*;

    #[test]
    fn mode_prefers_the_supported_cluster() {
        let v = [0.01, -0.02, 0.0, 1.5, -2.0, 0.03];
        assert!(robust_mode(&v, 0.05).unwrap().abs() < 0.02);
        assert!(robust_mode(&[], 0.05).is_none());
    }

    #[test]
    fn near_exact_on_vertical_trunks_with_feet() {
        let pts = [(4.0, 1.0), (-3.0, 6.0), (7.5, -4.0), (-6.0, -5.0)];
        let a: Vec<Landmark> = pts
            .iter()
            .map(|&(x, y)| {
                let f = Vec3::new(x, y, -1.0);
                Landmark::new(f, f + Vec3::z() * 6.0, 0.2).unwrap()
            })
            .collect();
        let b_from_a = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, -0.4),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.7),
        );
        let b: Vec<Landmark> = a.iter().map(|l| l.transformed(&b_from_a)).collect();
        let m: Vec<Candidate> = (0..4).map(|i| Candidate { a: i, b: i }).collect();
        let (sa, sb) = (ScanLandmarks::new(a), ScanLandmarks::new(b));
        let t = initial_transform(&sa, &sb, &m, 0.1).unwrap();
        let err = t * b_from_a;
        assert!(err.translation.vector.norm() < 1e-9, "{err:?}");
        assert!(err.rotation.angle() < 1e-9);
        let same = initial_transform(&sa, &sa, &m, 0.1).unwrap();
        assert_eq!(same, Isometry3::identity());
    }
}
