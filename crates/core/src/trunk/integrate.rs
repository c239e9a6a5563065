//! Stage 6 — integration of each cluster into one trunk (Song et al. §V-B), and the
//! fitting error e_k (§VI, eq. 13).
//!
//! In a BRANCHED cluster the sections after t_branch are dropped; then sections are
//! merged bottom-up while the orientation change between consecutive ones stays under a
//! threshold; the axis is re-fitted over all merged circle centres.

use super::axis::SectionFit;
use super::cluster::{Cluster, Label};
use crate::geometry::{fit_line3_iter, Line3, Vec3};
use crate::params::IntegrateParams;

/// A trunk landmark: an axis segment and a radius, in the sensor frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Trunk {
    /// Index in the result list.
    pub id: u32,
    /// Axis point at the height of the trunk's lowest point, metres.
    pub bottom_m: Vec3,
    /// Axis point at the height of the trunk's highest point, metres.
    pub top_m: Vec3,
    /// Unit axis direction, pointing up.
    pub direction: Vec3,
    /// Radius R_k: mean R of the merged sections' silhouette segments (see
    /// [`super::axis`]), metres.
    pub radius_m: f64,
    /// Fitting error e_k (eq. 13): mean signed distance of the points to the surface, m.
    pub fitting_error_m: f64,
    /// Cluster label.
    pub label: Label,
    /// Sections merged into the trunk.
    pub sections: u32,
    /// Valid circles of the merged sections.
    pub circles: u32,
    /// Points of the merged sections.
    pub points: u32,
    /// Identifiers of the merged sections (see [`super::Extraction::sections`]); from
    /// the stem pipeline, indices of the stem's circles in [`crate::stems::StemRun::circles`].
    pub section_ids: Vec<u32>,
    /// Diameter at breast height and its quality flags, where the ground is known (the
    /// multi-view stem pipeline, [`crate::stems`]; the row pipeline, [`super::dbh`]).
    pub dbh: Option<crate::stems::Dbh>,
}

impl Trunk {
    /// Axis length between bottom and top, metres.
    pub fn length_m(&self) -> f64 {
        (self.top_m - self.bottom_m).norm()
    }

    /// The axis as a line.
    pub fn axis(&self) -> Line3 {
        Line3 {
            point_m: self.bottom_m,
            direction: self.direction,
        }
    }
}

/// e_k = (1/n) Σ |a_k × (p_i − p)| − R_k (eq. 13), `None` without points.
pub fn fitting_error_m<'a, I>(axis: &Line3, radius_m: f64, points: I) -> Option<f64>
where
    I: IntoIterator<Item = &'a [f32; 3]>,
{
    let (mut sum, mut n) = (0.0, 0usize);
    for p in points {
        sum += axis.distance_to(&Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
        n += 1;
    }
    (n > 0).then(|| sum / n as f64 - radius_m)
}

/// Angle between two axis directions, radians (directions point up).
fn turn_rad(a: &Vec3, b: &Vec3) -> f64 {
    a.dot(b).clamp(-1.0, 1.0).acos()
}

/// Integrates one cluster into a trunk; `None` if its merged circles give no axis.
pub fn integrate_cluster(
    cluster: &Cluster,
    fits: &[SectionFit],
    params: &IntegrateParams,
    min_run_height_m: Option<f64>,
) -> Option<Trunk> {
    let mut chain: &[usize] = &cluster.sections;
    if cluster.label == Label::Branched {
        if let Some(b) = cluster.branch {
            chain = &chain[..=b];
        }
    }
    // Bottom-up merge with the orientation change detector: the paper keeps the run of
    // sections below the first change. With `min_run_height_m` (our addition, with the
    // kink split that makes such runs) that run must be as tall as a section must be,
    // else the next run up that is stands for the trunk: a few rows at the foot merged
    // with undergrowth, split off at a kink, no longer replace the trunk above them.
    let mut runs: Vec<Vec<usize>> = vec![vec![chain[0]]];
    for w in chain.windows(2) {
        if turn_rad(&fits[w[0]].axis.direction, &fits[w[1]].axis.direction) > params.max_turn_rad {
            if min_run_height_m.is_none() {
                break;
            }
            runs.push(Vec::new());
        }
        if let Some(run) = runs.last_mut() {
            run.push(w[1]);
        }
    }
    let tall = |run: &&Vec<usize>| {
        let lo = run
            .iter()
            .map(|&k| fits[k].lowest_z_m)
            .fold(f64::INFINITY, f64::min);
        let hi = run
            .iter()
            .map(|&k| fits[k].highest_z_m)
            .fold(f64::NEG_INFINITY, f64::max);
        min_run_height_m.is_none_or(|h| hi - lo >= h)
    };
    let merged = runs.iter().find(tall).unwrap_or(&runs[0]).clone();
    // One-sided circles (valid centres without a radius measurement, see
    // `super::one_sided`) were centred with their own section's radius: where circles with
    // two silhouettes exist, the axis is theirs.
    let two_sided = merged
        .iter()
        .flat_map(|&k| fits[k].circles.iter())
        .filter(|c| c.valid && c.radius_valid)
        .count();
    let centres = || {
        merged.iter().flat_map(move |&k| {
            fits[k]
                .circles
                .iter()
                .filter(move |c| c.valid && (c.radius_valid || two_sided < 2))
                .map(|c| c.center_m)
        })
    };
    let axis = if merged.len() == 1 {
        fits[merged[0]].axis
    } else {
        fit_line3_iter(centres())?.line
    };
    let (mut rsum, mut circles) = (0.0, 0u32);
    for &k in &merged {
        for c in fits[k].circles.iter().filter(|c| c.radius_valid) {
            rsum += c.radius_m;
            circles += 1;
        }
    }
    let radius_m = if circles > 0 {
        rsum / circles as f64
    } else {
        // No segment with two silhouettes (a trunk seen beside an occluder or the
        // field-of-view edge throughout): the sections' one-sided radii, weighted by
        // their valid circles.
        let (mut wsum, mut w) = (0.0, 0u32);
        for &k in &merged {
            let n = fits[k].valid_circles() as u32;
            wsum += fits[k].radius_m * n as f64;
            w += n;
        }
        if w == 0 {
            return None;
        }
        circles = w;
        wsum / w as f64
    };
    let lo = merged
        .iter()
        .map(|&k| fits[k].lowest_z_m)
        .fold(f64::INFINITY, f64::min);
    let hi = merged
        .iter()
        .map(|&k| fits[k].highest_z_m)
        .fold(f64::NEG_INFINITY, f64::max);
    let bottom_m = axis.at_height(lo).unwrap_or(fits[merged[0]].bottom_m);
    let top_m = axis
        .at_height(hi)
        .unwrap_or(fits[merged[merged.len() - 1]].top_m);
    let points = merged.iter().flat_map(|&k| fits[k].points.iter());
    let fitting_error_m = fitting_error_m(&axis, radius_m, points)?;
    Some(Trunk {
        id: 0,
        bottom_m,
        top_m,
        direction: axis.direction,
        radius_m,
        fitting_error_m,
        label: cluster.label,
        sections: merged.len() as u32,
        circles,
        points: merged.iter().map(|&k| fits[k].points.len() as u32).sum(),
        section_ids: merged.iter().map(|&k| fits[k].id).collect(),
        dbh: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trunk::circle::SegmentCircle;
    use crate::trunk::cluster::tests::fit;

    fn with_circles(mut f: SectionFit, n: usize) -> SectionFit {
        let d = f.top_m - f.bottom_m;
        f.circles = (0..n)
            .map(|i| SegmentCircle {
                center_m: f.bottom_m + d * (i as f64 / (n - 1) as f64),
                radius_m: f.radius_m,
                r_sub_m: f.radius_m,
                r_sup_m: f.radius_m,
                valid: true,
                radius_valid: true,
                tangent: None,
            })
            .collect();
        f.points = f
            .circles
            .iter()
            .map(|c| {
                [
                    (c.center_m.x + c.radius_m) as f32,
                    c.center_m.y as f32,
                    c.center_m.z as f32,
                ]
            })
            .collect();
        f
    }

    #[test]
    fn fitting_error_of_points_on_the_surface_is_zero() {
        let axis = Line3::new(Vec3::new(1.0, 2.0, 0.0), Vec3::new(0.1, 0.0, 1.0)).unwrap();
        let b = crate::geometry::orthonormal_basis(axis.direction).unwrap();
        let pts: Vec<[f32; 3]> = (0..50)
            .map(|i| {
                let a = i as f64 * 0.3;
                let p = axis.at(i as f64 * 0.05) + (b.u * a.cos() + b.v * a.sin()) * 0.25;
                [p.x as f32, p.y as f32, p.z as f32]
            })
            .collect();
        let e = fitting_error_m(&axis, 0.25, pts.iter()).unwrap();
        assert!(e.abs() < 1e-5, "{e}");
        let e = fitting_error_m(&axis, 0.20, pts.iter()).unwrap();
        assert!((e - 0.05).abs() < 1e-5);
        assert!(fitting_error_m(&axis, 0.2, std::iter::empty()).is_none());
    }

    #[test]
    fn bent_cluster_stops_at_the_kink_and_branch_is_dropped() {
        let lower = with_circles(
            fit(0, Vec3::new(3.0, 0.0, 0.0), Vec3::new(3.0, 0.0, 2.0), 0.2),
            5,
        );
        let upper = with_circles(
            fit(1, Vec3::new(3.0, 0.0, 2.0), Vec3::new(3.7, 0.0, 4.0), 0.2),
            5,
        );
        let c = Cluster {
            sections: vec![0, 1],
            label: Label::NonBranched,
            branch: None,
        };
        let fits = vec![lower, upper];
        let t = integrate_cluster(&c, &fits, &IntegrateParams::default(), Some(1.0)).unwrap();
        assert_eq!(t.sections, 1);
        assert!((t.direction - Vec3::z()).norm() < 1e-9);
        let c = Cluster {
            sections: vec![0, 1],
            label: Label::Branched,
            branch: Some(0),
        };
        let t = integrate_cluster(&c, &fits, &IntegrateParams { max_turn_rad: 1.0 }, Some(1.0))
            .unwrap();
        assert_eq!(t.sections, 1, "sections after t_branch are dropped");
    }

    #[test]
    fn broken_cluster_merges_and_refits() {
        let a = with_circles(
            fit(0, Vec3::new(3.0, 0.0, 0.0), Vec3::new(3.0, 0.0, 1.5), 0.2),
            4,
        );
        let b = with_circles(
            fit(1, Vec3::new(3.0, 0.0, 2.5), Vec3::new(3.0, 0.0, 5.0), 0.2),
            6,
        );
        let c = Cluster {
            sections: vec![0, 1],
            label: Label::NonBranched,
            branch: None,
        };
        let t = integrate_cluster(&c, &[a, b], &IntegrateParams::default(), Some(1.0)).unwrap();
        assert_eq!((t.sections, t.circles), (2, 10));
        assert!((t.bottom_m.z - 0.0).abs() < 1e-9 && (t.top_m.z - 5.0).abs() < 1e-9);
    }

    #[test]
    fn a_stub_below_a_kink_gives_way_to_the_trunk_above_it_but_not_in_paper_mode() {
        // Four circles of a tilted foot piece 0.3 m tall, then 20 of a vertical trunk
        // (a bent tree's lower run of 2 m stays the trunk: the test above).
        let stub = with_circles(
            fit(0, Vec3::new(3.0, 0.0, 0.0), Vec3::new(3.1, 0.2, 0.3), 0.3),
            4,
        );
        let trunk = with_circles(
            fit(1, Vec3::new(3.0, 0.0, 0.3), Vec3::new(3.0, 0.0, 3.3), 0.2),
            20,
        );
        let c = Cluster {
            sections: vec![0, 1],
            label: Label::NonBranched,
            branch: None,
        };
        let fits = vec![stub, trunk];
        let t = integrate_cluster(&c, &fits, &IntegrateParams::default(), Some(1.0)).unwrap();
        assert_eq!((t.section_ids.clone(), t.circles), (vec![1], 20));
        assert!((t.direction - Vec3::z()).norm() < 1e-9);
        let t = integrate_cluster(&c, &fits, &IntegrateParams::default(), None).unwrap();
        assert_eq!((t.section_ids, t.circles), (vec![0], 4));
    }
}
