//! Stage 5 — clustering of tree sections (Song et al. §V-A, docs/pipeline.md).
//!
//! The distance of two sections is the distance of their axes (eqs. 8–10); the distance
//! of a section to a cluster is the minimum over the cluster's sections (eq. 11); sorted
//! bottom-up, each section joins the first cluster with D ≤ R^i_max + R^j_max (eq. 12),
//! else starts one. Insertion rules (1)–(2) label clusters WHOLE, NON_BRANCHED or
//! BRANCHED and keep t_branch.

use super::axis::SectionFit;
use crate::params::ClusterParams;

/// Cluster label F_k (§V-A).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum Label {
    /// One section.
    Whole,
    /// Several sections stacked upwards.
    NonBranched,
    /// A section starts beside another: a branch.
    Branched,
}

impl Label {
    /// The paper's spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Label::Whole => "WHOLE",
            Label::NonBranched => "NON_BRANCHED",
            Label::Branched => "BRANCHED",
        }
    }
}

/// A cluster T_k: indices into the section list, in storage order (bottom-up until the
/// first branch, then in insertion order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cluster {
    /// Section indices, storage order.
    pub sections: Vec<usize>,
    /// Label F_k.
    pub label: Label,
    /// Position in `sections` of t_branch, the lowest trunk section with a branch point.
    pub branch: Option<usize>,
}

/// D(d_i, d_j) of eqs. 9–10. When the feet of the common perpendicular fall on both axis
/// segments it is the line–line distance; otherwise, with t_i the section whose lowest
/// point is lower, min(dist(top_i, l_j), dist(bottom_j, l_i)).
pub fn axis_distance_m(a: &SectionFit, b: &SectionFit) -> f64 {
    let on_segment = |f: &SectionFit, t: f64| {
        let (t0, t1) = (f.axis.param_of(&f.bottom_m), f.axis.param_of(&f.top_m));
        t >= t0.min(t1) - 1e-9 && t <= t0.max(t1) + 1e-9
    };
    if let Some((s, t)) = a.axis.common_perpendicular(&b.axis) {
        if on_segment(a, s) && on_segment(b, t) {
            return (a.axis.at(s) - b.axis.at(t)).norm();
        }
    }
    let (lower, upper) = if a.lowest_z_m <= b.lowest_z_m {
        (a, b)
    } else {
        (b, a)
    };
    upper
        .axis
        .distance_to(&lower.top_m)
        .min(lower.axis.distance_to(&upper.bottom_m))
}

/// Clusters sections (eq. 11–12 and the insertion rules). Returns clusters in order of
/// creation; every section belongs to exactly one.
pub fn cluster_sections(fits: &[SectionFit], params: &ClusterParams) -> Vec<Cluster> {
    let mut order: Vec<usize> = (0..fits.len()).collect();
    order.sort_by(|&a, &b| {
        fits[a]
            .lowest_z_m
            .total_cmp(&fits[b].lowest_z_m)
            .then(fits[a].id.cmp(&fits[b].id))
    });
    let mut clusters: Vec<Cluster> = Vec::new();
    for &i in &order {
        let ti = &fits[i];
        // First cluster satisfying eq. 12 with its closest section (eq. 11).
        let target = clusters.iter().position(|c| {
            let (d, j) = c
                .sections
                .iter()
                .map(|&j| (axis_distance_m(ti, &fits[j]), j))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .unwrap_or((f64::INFINITY, usize::MAX));
            j != usize::MAX && d <= ti.max_circle_radius_m + fits[j].max_circle_radius_m
        });
        match target {
            None => clusters.push(Cluster {
                sections: vec![i],
                label: Label::Whole,
                branch: None,
            }),
            Some(k) => insert(&mut clusters[k], i, fits, params),
        }
    }
    clusters
}

/// Insertion rules (1)–(2) of §V-A.
fn insert(c: &mut Cluster, i: usize, fits: &[SectionFit], params: &ClusterParams) {
    let ti = &fits[i];
    let highest = c.sections[c.sections.len() - 1];
    // (1) Not branched and above the highest section: the tree continues upwards.
    if c.label != Label::Branched
        && ti.lowest_z_m >= fits[highest].highest_z_m - params.above_tolerance_m
    {
        c.sections.push(i);
        c.label = Label::NonBranched;
        return;
    }
    // (2) Already branched: append.
    if c.label == Label::Branched {
        c.sections.push(i);
        return;
    }
    // Otherwise t_i starts beside a trunk section: the first whose vertical extent holds
    // t_i's bottom is t_branch (the highest one when none does).
    let j = c
        .sections
        .iter()
        .position(|&j| ti.lowest_z_m >= fits[j].lowest_z_m && ti.lowest_z_m <= fits[j].highest_z_m)
        .unwrap_or(c.sections.len() - 1);
    c.sections.push(i);
    c.label = Label::Branched;
    c.branch = Some(j);
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geometry::{Line3, Vec3};

    /// A section fit with a straight axis from `bottom` to `top`.
    pub(crate) fn fit(id: u32, bottom: Vec3, top: Vec3, radius: f64) -> SectionFit {
        SectionFit {
            id,
            axis: Line3::new(bottom, top - bottom).unwrap(),
            bottom_m: bottom,
            top_m: top,
            radius_m: radius,
            max_circle_radius_m: radius,
            lowest_z_m: bottom.z,
            highest_z_m: top.z,
            circles: Vec::new(),
            iterations: 1,
            points: Vec::new(),
        }
    }

    #[test]
    fn eq9_when_feet_fall_on_both_axes() {
        // Two skew axes crossing at height 1 m, 0.3 m apart.
        let a = fit(0, Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 2.0), 0.1);
        let b = fit(1, Vec3::new(-1.0, 0.3, 0.0), Vec3::new(1.0, 0.3, 2.0), 0.1);
        assert!((axis_distance_m(&a, &b) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn eq10_when_a_foot_falls_outside() {
        // A lower section and an upper one, offset 0.05 m sideways, slightly tilted.
        let a = fit(0, Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 2.0), 0.2);
        let b = fit(1, Vec3::new(0.05, 0.0, 3.0), Vec3::new(0.15, 0.0, 5.0), 0.2);
        let d = axis_distance_m(&a, &b);
        let want = b
            .axis
            .distance_to(&a.top_m)
            .min(a.axis.distance_to(&b.bottom_m));
        assert!((d - want).abs() < 1e-12);
        assert!((a.axis.distance_to(&b.bottom_m) - 0.05).abs() < 1e-12);
        assert_eq!(axis_distance_m(&b, &a), d, "symmetric");
        // Parallel axes use eq. 10 too.
        let c = fit(2, Vec3::new(1.0, 0.0, 0.5), Vec3::new(1.0, 0.0, 2.5), 0.2);
        assert!((axis_distance_m(&a, &c) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn broken_tree_is_non_branched_and_neighbour_is_separate() {
        let fits = vec![
            fit(0, Vec3::new(3.0, 0.0, 2.5), Vec3::new(3.0, 0.0, 5.0), 0.2),
            fit(1, Vec3::new(3.0, 0.0, -0.8), Vec3::new(3.0, 0.0, 1.5), 0.2),
            fit(2, Vec3::new(6.0, 1.0, -0.8), Vec3::new(6.0, 1.0, 4.0), 0.3),
        ];
        let c = cluster_sections(&fits, &ClusterParams::default());
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].sections, vec![1, 0]);
        assert_eq!(c[0].label, Label::NonBranched);
        assert_eq!(c[1].label, Label::Whole);
    }

    #[test]
    fn side_branch_makes_a_branched_cluster() {
        let fits = vec![
            fit(0, Vec3::new(3.0, 0.0, -0.8), Vec3::new(3.0, 0.0, 5.0), 0.25),
            // Leaves the trunk's side at 2 m, leaning out.
            fit(1, Vec3::new(3.2, 0.0, 2.0), Vec3::new(4.2, 0.0, 4.0), 0.08),
        ];
        let c = cluster_sections(&fits, &ClusterParams::default());
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].label, Label::Branched);
        assert_eq!(c[0].branch, Some(0));
    }
}
