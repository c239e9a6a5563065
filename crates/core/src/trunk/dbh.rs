//! Diameter at breast height of the row pipeline's trunks (our addition; Song, Sun &
//! Iagnemma give an axis and a radius only).
//!
//! Per trunk, on the ground model of a patch around its foot ([`super::ground`]):
//! 1. the foot: where the axis meets the ground model (a fixed point of
//!    z ← ground(axis at height z), from the trunk's bottom);
//! 2. the ground at the stem: the highest model value on the trunk's circle around the
//!    foot (the uphill side), as the stem pipeline takes it; breast height
//!    `stems.breast_height_m` (1.3 m, IUFRO) above it, and the axis point there;
//! 3. the diameter: the trunk's own points within ±`stems.dbh_band_half_m` of breast
//!    height along the axis, projected onto the plane perpendicular to the axis, one
//!    robust circle with free centre and radius ([`crate::stems::dbh::fit_breast_circle`],
//!    the stem pipeline's fit).
//!
//! The circle must pass the stem pipeline's acceptance of a slice circle: at least
//! `stems.min_circle_points` inliers, `stems.min_inlier_share` of the band's points,
//! `stems.min_arc_coverage_rad` of arc, an RMS residual of at most `stems.max_circle_rms_m`.
//! A trunk gets no DBH (`None`, not a diameter from elsewhere) when no ground was kept
//! near it, when its points do not reach breast height, or when the circle there fails
//! (occluded at breast height, seen over too short an arc); `ground_seen` says whether
//! ground was measured in a ring round the foot ([`crate::stems::Dtm::seen_around`],
//! [`crate::stems::dtm::GroundRing::SINGLE_VIEW`]) or interpolated from farther
//! cells of the patch.

use super::axis::SectionFit;
use super::ground::{GroundCollector, NearAxis};
use super::integrate::Trunk;
use crate::geometry::Vec3;
use crate::stems::dbh::{fit_breast_circle, ground_at_stem};
use crate::stems::{Dbh, StemParams};
use crate::validate::{positive, Validate};
use crate::Result;
use serde::{Deserialize, Serialize};

/// DBH of the row pipeline's trunks (`[dbh]` in the TOML parameters; our addition). The
/// ground model, breast height, band and circle fit are those of `[stems]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RowDbhParams {
    /// Measure the ground and the DBH of each trunk. Default true (also in paper mode:
    /// the trunks themselves do not change).
    pub enabled: bool,
    /// Half the side of the square of ground cells around a trunk's foot its ground model
    /// is built on, metres. Default 4.0 (our choice: the model's windows of 3, 5 and 9
    /// cells of 0.5 m fit in it, and it reaches past the shadow a trunk casts on the
    /// ground behind it; a 30 m scan's whole grid costs as much as the extraction).
    pub ground_patch_half_m: f64,
}

impl Default for RowDbhParams {
    fn default() -> Self {
        RowDbhParams {
            enabled: true,
            ground_patch_half_m: 4.0,
        }
    }
}

impl Validate for RowDbhParams {
    fn validate(&self) -> Result<()> {
        positive("dbh.ground_patch_half_m", self.ground_patch_half_m)?;
        crate::validate::in_range(
            "dbh.ground_patch_half_m",
            self.ground_patch_half_m,
            0.0,
            100.0,
        )
    }
}

/// Fixed-point steps of the foot search.
const FOOT_STEPS: usize = 4;

/// Largest departure of the breast-height diameter from the trunk's (twice its fitted
/// radius), as a share of the latter. Taper between breast height and the middle of a
/// trunk's visible length is a few per cent to a fifth; a free circle on a short, noisy
/// arc of a few points can miss by half (a validation tree: 9 points on 164°, 0.07 m for
/// a 0.22 m trunk), and such a DBH is left out rather than reported.
const MAX_DEPARTURE: f64 = 0.35;

/// The DBH of `trunk` from the points of its sections (`fits`, sorted by id) and the
/// ground candidates of its scan (see the module notes).
pub fn measure_trunk_dbh(
    trunk: &Trunk,
    fits: &[SectionFit],
    ground: &GroundCollector,
    params: &RowDbhParams,
    p: &StemParams,
) -> Option<Dbh> {
    let axis = trunk.axis();
    let r = trunk.radius_m;
    // The trunk's own returns (within the inlier distance of its surface) are not ground.
    let own = NearAxis {
        axis,
        within_m: r + p.circle_inlier_m,
    };
    let dtm = ground.dtm_near(&trunk.bottom_m, params.ground_patch_half_m, p, Some(&own))?;
    let mut foot = trunk.bottom_m;
    for _ in 0..FOOT_STEPS {
        foot = axis.at_height(dtm.height_at(foot.x, foot.y))?;
    }
    let ground_z_m = ground_at_stem(&dtm, &foot, r);
    let position_m = axis.at_height(ground_z_m + p.breast_height_m)?;
    let t_bh = axis.param_of(&position_m);
    let sections: Vec<&SectionFit> = trunk
        .section_ids
        .iter()
        .filter_map(|id| {
            fits.binary_search_by_key(id, |f| f.id)
                .ok()
                .map(|k| &fits[k])
        })
        .collect();
    let in_band = |q: &Vec3| (axis.param_of(q) - t_bh).abs() <= p.dbh_band_half_m;
    let band: Vec<[f64; 3]> = sections
        .iter()
        .flat_map(|f| f.points.iter())
        .filter_map(|q| {
            let v = Vec3::new(q[0] as f64, q[1] as f64, q[2] as f64);
            in_band(&v).then_some([v.x, v.y, v.z])
        })
        .collect();
    let (circle, _) = fit_breast_circle(&axis, &position_m, band.iter().copied(), r, p)?;
    // The stem pipeline's acceptance of a slice circle, and the trunk's own diameter.
    let accepted = p.accepts_circle(
        circle.points as usize,
        band.len(),
        circle.arc_coverage_rad,
        circle.residual_m,
    );
    if !accepted || (circle.diameter_m - 2.0 * r).abs() > MAX_DEPARTURE * 2.0 * r {
        return None;
    }
    let circles = sections
        .iter()
        .flat_map(|f| f.circles.iter())
        .filter(|c| c.valid && in_band(&c.center_m))
        .count() as u32;
    Some(Dbh {
        diameter_m: circle.diameter_m,
        position_m,
        height_m: p.breast_height_m,
        ground_z_m,
        ground_seen: dtm.seen_around(
            foot.x,
            foot.y,
            r,
            trunk.bottom_m.z,
            &crate::stems::dtm::GroundRing::SINGLE_VIEW,
        ),
        arc_coverage_deg: circle.arc_coverage_rad.to_degrees(),
        circles,
        points: circle.points,
        residual_m: circle.residual_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Line3;
    use crate::trunk::circle::SegmentCircle;
    use crate::trunk::Label;

    /// Ground z = 0.3·x; a vertical trunk at (4, 2) seen from the origin over `arc_deg`
    /// (centred on the sensor's side), from `from_m` to 4 m above the ground at its axis,
    /// its radius 0.2 m at 1.3 m above the uphill ground, growing 2 cm a metre.
    fn scene(arc_deg: f64, from_m: f64) -> (Trunk, Vec<SectionFit>, GroundCollector) {
        let g = 0.3;
        let p = StemParams::default();
        let mut ground = GroundCollector::new(&p);
        for i in 0..200 {
            for j in 0..200 {
                let (x, y) = (i as f64 * 0.05, -3.0 + j as f64 * 0.05);
                ground.push(x as f32, y as f32, (g * x) as f32);
            }
        }
        let (cx, cy) = (4.0f64, 2.0f64);
        let bh_z = g * (cx + 0.2) + 1.3;
        let radius_at = |z: f64| 0.2 + 0.02 * (z - bh_z);
        let facing = (-cy).atan2(-cx);
        let mut points = Vec::new();
        let mut circles = Vec::new();
        let mut z = g * cx + from_m;
        while z < g * cx + 4.0 {
            let r = radius_at(z);
            for k in 0..=20 {
                let a = facing + (k as f64 / 20.0 - 0.5) * arc_deg.to_radians();
                let q = [cx + r * a.cos(), cy + r * a.sin(), z];
                points.push(q.map(|v| v as f32));
                ground.push(q[0] as f32, q[1] as f32, q[2] as f32);
            }
            circles.push(SegmentCircle {
                center_m: Vec3::new(cx, cy, z),
                radius_m: r,
                r_sub_m: r,
                r_sup_m: r,
                valid: true,
                radius_valid: true,
                tangent: None,
            });
            z += 0.05;
        }
        let axis = Line3::new(Vec3::new(cx, cy, 0.0), Vec3::z()).unwrap();
        let (lo, hi) = (g * cx + from_m, z - 0.05);
        let fit = SectionFit {
            id: 7,
            axis,
            bottom_m: Vec3::new(cx, cy, lo),
            top_m: Vec3::new(cx, cy, hi),
            radius_m: 0.2,
            max_circle_radius_m: 0.25,
            lowest_z_m: lo,
            highest_z_m: hi,
            circles,
            iterations: 1,
            points,
        };
        let trunk = Trunk {
            id: 0,
            bottom_m: fit.bottom_m,
            top_m: fit.top_m,
            direction: Vec3::z(),
            radius_m: 0.2,
            fitting_error_m: 0.0,
            label: Label::Whole,
            sections: 1,
            circles: fit.circles.len() as u32,
            points: fit.points.len() as u32,
            section_ids: vec![7],
            dbh: None,
        };
        (trunk, vec![fit], ground)
    }

    #[test]
    fn breast_height_on_the_uphill_side_and_the_diameter_of_a_half_seen_trunk() {
        let p = StemParams::default();
        let q = RowDbhParams::default();
        let (trunk, fits, ground) = scene(160.0, 0.3);
        let d = measure_trunk_dbh(&trunk, &fits, &ground, &q, &p).unwrap();
        // Uphill ground 0.3 × 4.2 = 1.26 m; breast height 2.56 m.
        assert!((d.ground_z_m - 1.26).abs() < 0.01, "{}", d.ground_z_m);
        assert!((d.position_m - Vec3::new(4.0, 2.0, 2.56)).norm() < 0.01);
        // The band ±0.25 m averages the taper: 0.400 m.
        assert!((d.diameter_m - 0.400).abs() < 1e-3, "{}", d.diameter_m);
        assert!(
            (d.arc_coverage_deg - 160.0).abs() < 2.0,
            "{}",
            d.arc_coverage_deg
        );
        assert_eq!((d.circles, d.points), (10, 210));
        // The taper spreads the radii by ±5 mm over the band: RMS 5/√3 = 2.9 mm.
        assert!((d.residual_m - 0.0029).abs() < 3e-4, "{}", d.residual_m);
        assert!(d.ground_seen);
    }

    #[test]
    fn no_dbh_without_ground_above_breast_height_or_over_a_short_arc() {
        let p = StemParams::default();
        let q = RowDbhParams::default();
        // The trunk is seen from 2 m above the ground only.
        let (trunk, fits, ground) = scene(160.0, 2.0);
        assert!(measure_trunk_dbh(&trunk, &fits, &ground, &q, &p).is_none());
        // 60° of arc is below the 90° a circle needs.
        let (trunk, fits, ground) = scene(60.0, 0.3);
        assert!(measure_trunk_dbh(&trunk, &fits, &ground, &q, &p).is_none());
        // No ground candidate near the trunk.
        let (trunk, fits, _) = scene(160.0, 0.3);
        let empty = GroundCollector::new(&p);
        assert!(measure_trunk_dbh(&trunk, &fits, &empty, &q, &p).is_none());
        // A trunk whose fitted radius is 0.29 m (its points say 0.2 m at breast height):
        // the diameter departs by 31 % and is kept; at 0.32 m (38 %) it is left out.
        let (mut trunk, fits, ground) = scene(160.0, 0.3);
        trunk.radius_m = 0.29;
        assert!(measure_trunk_dbh(&trunk, &fits, &ground, &q, &p).is_some());
        trunk.radius_m = 0.32;
        assert!(measure_trunk_dbh(&trunk, &fits, &ground, &q, &p).is_none());
    }
}
