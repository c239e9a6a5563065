//! Stage 4 — diameter at breast height per stem, with the quality flags foresters
//! filter on (after 3DFin's quality tiers and ITSMe's `arc_coverage`).
//!
//! Breast height is `breast_height_m` (1.3 m, IUFRO) above the ground on the stem's
//! uphill side: the highest DTM value on the stem's circle at its foot. The DBH comes
//! from the inliers of the slice circles in the band ±`dbh_band_half_m` around it,
//! projected onto the plane perpendicular to the axis and fitted as one circle (robust
//! fit, centre and radius free), not from one slice. The row pipeline measures its
//! trunks with the same two steps ([`ground_at_stem`], [`fit_breast_circle`]; see
//! [`crate::trunk::dbh`]).

use super::dtm::{Dtm, GroundRing};
use super::params::StemParams;
use super::slices::SliceCircle;
use super::stack::Stem;
use crate::geometry::{
    fit_circle_robust, orthonormal_basis, Line3, RobustCircleOptions, Vec2, Vec3,
};

/// Breast-height measurement of a stem, in the frame of the points.
#[derive(Debug, Clone, PartialEq)]
pub struct Dbh {
    /// Diameter at breast height, metres.
    pub diameter_m: f64,
    /// Axis point at breast height, metres.
    pub position_m: Vec3,
    /// Breast height used above the ground, metres.
    pub height_m: f64,
    /// Ground height at the stem (uphill side), metres.
    pub ground_z_m: f64,
    /// Whether ground points were measured round the stem, in a ring beyond the cells
    /// its own surface falls in ([`Dtm::seen_around`]; else the DTM there is
    /// interpolated).
    pub ground_seen: bool,
    /// Degrees of the breast-height circle with points (0–360).
    pub arc_coverage_deg: f64,
    /// Circles of the band that gave the diameter: slice circles (stem pipeline; 0: none
    /// in the band, the diameter is then twice the stem's median radius) or the row
    /// pipeline's segment circles (one per scan row) with inliers.
    pub circles: u32,
    /// Inlier points of the breast-height fit.
    pub points: u32,
    /// RMS residual of the breast-height fit, metres.
    pub residual_m: f64,
}

/// Ground height at a stem whose axis meets the ground at `foot_m`: the highest DTM value
/// of 16 points on the circle of `radius_m` around it (the uphill side), metres.
pub fn ground_at_stem(dtm: &Dtm, foot_m: &Vec3, radius_m: f64) -> f64 {
    (0..16)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 16.0;
            dtm.height_at(foot_m.x + radius_m * a.cos(), foot_m.y + radius_m * a.sin())
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The breast-height circle of [`fit_breast_circle`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BreastCircle {
    /// Diameter, metres.
    pub diameter_m: f64,
    /// Arc covered by the inliers, radians (0–2π).
    pub arc_coverage_rad: f64,
    /// Inlier points.
    pub points: u32,
    /// RMS residual of the inliers, metres.
    pub residual_m: f64,
    /// Centre in the plane perpendicular to the axis, relative to `position_m`, metres.
    pub offset_m: Vec2,
}

/// One circle, centre and radius free, through `points` projected onto the plane
/// perpendicular to `axis` through `position_m` (robust fit: RANSAC, then Huber with the
/// inlier distance `circle_inlier_m`, radii within `min_radius_m`–`max_radius_m`).
///
/// `None` when the fit fails, or its centre lies `max_offset_m` or more from the axis
/// (an arc of something else). With the circle, the inliers' indices in input order.
pub fn fit_breast_circle(
    axis: &Line3,
    position_m: &Vec3,
    points: impl IntoIterator<Item = [f64; 3]>,
    max_offset_m: f64,
    p: &StemParams,
) -> Option<(BreastCircle, Vec<usize>)> {
    let b = orthonormal_basis(axis.direction)?;
    let xy: Vec<Vec2> = points
        .into_iter()
        .map(|q| b.in_plane(&(Vec3::new(q[0], q[1], q[2]) - position_m)))
        .collect();
    let opts = RobustCircleOptions {
        inlier_m: p.circle_inlier_m,
        samples: p.ransac_samples.max(100),
        confidence: 1.0,
        min_samples: p.ransac_samples.max(100),
        min_radius_m: p.min_radius_m,
        max_radius_m: p.max_radius_m,
        seed: 0xdb4,
    };
    let rc = fit_circle_robust(&xy, &opts)?;
    // A centre off the axis, or not a number: an arc of something else.
    let near_axis = rc.fit.center_m.norm() < max_offset_m;
    if !near_axis {
        return None;
    }
    let circle = BreastCircle {
        diameter_m: 2.0 * rc.fit.radius_m,
        arc_coverage_rad: rc.arc_coverage_rad,
        points: rc.inliers.len() as u32,
        residual_m: rc.fit.rms_m,
        offset_m: rc.fit.center_m,
    };
    Some((circle, rc.inliers))
}

/// Measures the DBH of `stem`.
pub fn measure_dbh(stem: &Stem, circles: &[SliceCircle], dtm: &Dtm, p: &StemParams) -> Dbh {
    let axis = &stem.axis;
    let foot_z = stem
        .circles
        .first()
        .map(|&k| circles[k].z_m - circles[k].height_m)
        .unwrap_or(axis.point_m.z);
    let foot = axis.at_height(foot_z).unwrap_or(axis.point_m);
    let r = stem.radius_m;
    let ground_z_m = ground_at_stem(dtm, &foot, r);
    let bh_z = ground_z_m + p.breast_height_m;
    let position_m = axis.at_height(bh_z).unwrap_or(axis.point_m);
    let lowest_z = stem.circles.first().map_or(foot.z, |&k| circles[k].z_m);
    let ground_seen = dtm.seen_around(foot.x, foot.y, r, lowest_z, &GroundRing::MULTI_VIEW);
    let fallback = Dbh {
        diameter_m: 2.0 * r,
        position_m,
        height_m: p.breast_height_m,
        ground_z_m,
        ground_seen,
        arc_coverage_deg: 0.0,
        circles: 0,
        points: 0,
        residual_m: 0.0,
    };
    let t_bh = axis.param_of(&position_m);
    let band: Vec<usize> = stem
        .circles
        .iter()
        .copied()
        .filter(|&k| {
            let c = &circles[k];
            let t = axis.param_of(&Vec3::new(c.center_m.x, c.center_m.y, c.z_m));
            (t - t_bh).abs() <= p.dbh_band_half_m
        })
        .collect();
    let points = band.iter().flat_map(|&k| circles[k].points.iter().copied());
    match fit_breast_circle(axis, &position_m, points, r, p) {
        Some((c, _)) => Dbh {
            diameter_m: c.diameter_m,
            arc_coverage_deg: c.arc_coverage_rad.to_degrees(),
            circles: band.len() as u32,
            points: c.points,
            residual_m: c.residual_m,
            ..fallback
        },
        None => fallback,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Line3;

    #[test]
    fn breast_height_is_taken_from_the_uphill_side_of_a_sloped_plot() {
        // Ground z = 0.5·x (26.6°), a vertical stem of radius 0.2 at x = 4 whose
        // diameter grows with height: 0.40 m at 1.3 m above the uphill ground.
        let g = 0.5;
        let mut ground = Vec::new();
        for i in 0..80 {
            for j in 0..80 {
                let (x, y) = (i as f64 * 0.1, j as f64 * 0.1);
                ground.push([x, y, g * x]);
            }
        }
        let p = StemParams::default();
        let dtm = super::super::ground::build_dtm(&ground, &p).unwrap();
        let (cx, cy) = (4.0, 4.0);
        let uphill = g * (cx + 0.2);
        let radius_at = |z: f64| 0.2 + 0.01 * (z - (uphill + 1.3));
        let mut circles = Vec::new();
        for s in 0..30u32 {
            let z = g * cx + 0.35 + s as f64 * 0.1;
            let r = radius_at(z);
            circles.push(SliceCircle {
                slice: s,
                center_m: Vec2::new(cx, cy),
                z_m: z,
                height_m: z - g * cx,
                radius_m: r,
                rms_m: 0.0,
                arc_coverage_rad: std::f64::consts::TAU,
                points: (0..40)
                    .map(|k| {
                        let a = k as f64 * 0.157;
                        [cx + r * a.cos(), cy + r * a.sin(), z]
                    })
                    .collect(),
            });
        }
        let stem = Stem {
            circles: (0..30).collect(),
            axis: Line3::new(Vec3::new(cx, cy, 0.0), Vec3::z()).unwrap(),
            radii_m: circles.iter().map(|c| c.radius_m).collect(),
            radius_m: 0.2,
            chains: 1,
        };
        let d = measure_dbh(&stem, &circles, &dtm, &p);
        assert!((d.ground_z_m - uphill).abs() < 0.03, "{}", d.ground_z_m);
        assert!((d.position_m.z - (uphill + 1.3)).abs() < 0.03);
        // Band ±0.25 m: the slices around breast height average the taper.
        assert!((d.diameter_m - 0.40).abs() < 0.002, "{}", d.diameter_m);
        assert!((4..=6).contains(&d.circles), "{}", d.circles);
        assert!(d.arc_coverage_deg > 350.0 && d.ground_seen);
    }
}
