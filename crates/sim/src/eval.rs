//! Accuracy against simulated ground truth: matching extracted trunks to true trees.
//!
//! A trunk matches a tree when the midpoint of its axis lies within
//! max(0.3 m, 1.5 R_true) of one of the tree's trunk pieces (axis segments); matching is
//! one-to-one, nearest pairs first. A tree is *detectable* when the scan hit it on at
//! least `min_rows` rows (12 by default). Recall counts matched detectable
//! trees; precision counts trunks matched to any tree.

use crate::geometry::Vec3;
use crate::scan::Scan;
use crate::shapes::point_segment_distance;
use crate::trunk::Trunk;
use crate::{PieceRole, Truth};

/// Rows a tree must be hit on to count as detectable.
pub const DETECTABLE_MIN_ROWS: u32 = 12;

/// One trunk matched to one tree.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrunkMatch {
    /// Index into the trunk list.
    pub trunk: usize,
    /// Tree id.
    pub tree: u32,
    /// Extracted radius minus the true radius along the trunk (mean over its length of the
    /// nearest true trunk piece's radius: pieces above a branch point are thinner), metres.
    pub radius_error_m: f64,
    /// Distance of the trunk's axis midpoint to the tree's axis, metres.
    pub position_error_m: f64,
    /// Angle between the trunk's direction and the nearest true trunk piece, radians.
    pub axis_error_rad: f64,
    /// Whether the tree counts for recall (a match to another tree is neutral for the
    /// independent truth's precision, see [`evaluate_independent`]).
    pub detectable: bool,
}

/// Accuracy of one extraction against its truth.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Evaluation {
    /// Trees hit on ≥ `min_rows` rows.
    pub detectable: usize,
    /// Detectable trees matched by a trunk.
    pub detected: usize,
    /// Trunks extracted.
    pub trunks: usize,
    /// Trunks matched to some tree (detectable or not).
    pub matched_trunks: usize,
    /// The matches.
    pub matches: Vec<TrunkMatch>,
}

/// Nearest pairs first, one-to-one: the (distance, trunk, tree, …) candidates that are
/// kept, in order of distance.
fn greedy_one_to_one<T>(mut pairs: Vec<(f64, usize, u32, T)>) -> Vec<(f64, usize, u32, T)> {
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut used_trunk = std::collections::HashSet::new();
    let mut used_tree = std::collections::HashSet::new();
    pairs
        .into_iter()
        .filter(|p| {
            if used_trunk.contains(&p.1) || used_tree.contains(&p.2) {
                return false;
            }
            used_trunk.insert(p.1);
            used_tree.insert(p.2);
            true
        })
        .collect()
}

impl Evaluation {
    /// detected / detectable (1 when nothing is detectable).
    pub fn recall(&self) -> f64 {
        if self.detectable == 0 {
            1.0
        } else {
            self.detected as f64 / self.detectable as f64
        }
    }

    /// Matches to detectable trees over those plus the unmatched trunks: a match to a tree
    /// that need not be found is neutral (the independent truth's rule; 1 when nothing
    /// counts).
    pub fn precision_detectable(&self) -> f64 {
        let tp = self.matches.iter().filter(|m| m.detectable).count();
        let fp = self.trunks - self.matched_trunks;
        if tp + fp == 0 {
            1.0
        } else {
            tp as f64 / (tp + fp) as f64
        }
    }

    /// matched trunks / trunks (1 when no trunk).
    pub fn precision(&self) -> f64 {
        if self.trunks == 0 {
            1.0
        } else {
            self.matched_trunks as f64 / self.trunks as f64
        }
    }

    /// Adds another evaluation's counts and matches (for totals over scans).
    pub fn absorb(&mut self, other: &Evaluation) {
        self.detectable += other.detectable;
        self.detected += other.detected;
        self.trunks += other.trunks;
        self.matched_trunks += other.matched_trunks;
        self.matches.extend_from_slice(&other.matches);
    }
}

/// The true radius the trunk should report: the mean, over 16 heights spread along the
/// extracted trunk, of the radius of the true trunk piece nearest the axis there (trunks
/// taper at branch points and kinks, so a single piece radius would be unfair).
fn true_radius_over(tree: &crate::TreeTruth, t: &Trunk) -> f64 {
    let pieces: Vec<_> = tree
        .pieces
        .iter()
        .filter(|p| p.role == PieceRole::Trunk)
        .collect();
    let mut sum = 0.0;
    const N: usize = 16;
    for i in 0..N {
        let q = t.bottom_m + (t.top_m - t.bottom_m) * ((i as f64 + 0.5) / N as f64);
        let nearest = pieces
            .iter()
            .min_by(|a, b| {
                point_segment_distance(&q, &v(a.bottom_m), &v(a.top_m))
                    .total_cmp(&point_segment_distance(&q, &v(b.bottom_m), &v(b.top_m)))
            })
            .map_or(tree.radius_m, |p| p.radius_m);
        sum += nearest;
    }
    sum / N as f64
}

fn v(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// Per tree, the number of rows that hit it with at least `min_points` points (a row
/// "sees" a trunk for the paper's method when its segment can carry a circle, i.e. has
/// ≥ 3 points). `hit_ids` are aligned with `scan.points()`.
pub fn rows_with_points(scan: &Scan, truth: &Truth, min_points: usize) -> Vec<u32> {
    rows_seeing(scan, truth, min_points, |_| false)
}

/// [`rows_with_points`], leaving out the rows where one of the tree's points lies on a
/// column for which `excluded` is true.
fn rows_seeing(
    scan: &Scan,
    truth: &Truth,
    min_points: usize,
    excluded: impl Fn(u32) -> bool,
) -> Vec<u32> {
    let mut rows = vec![0u32; truth.trees.len()];
    let mut counts = vec![(0usize, false); truth.trees.len()];
    let mut k = 0usize;
    for row in &scan.rows {
        counts.iter_mut().for_each(|c| *c = (0, false));
        for p in &row.points {
            if let Some(c) = truth
                .hit_ids
                .get(k)
                .and_then(|&id| counts.get_mut(id as usize))
            {
                c.0 += 1;
                c.1 |= excluded(p.column);
            }
            k += 1;
        }
        for (r, &(n, out)) in rows.iter_mut().zip(&counts) {
            if n >= min_points && !out {
                *r += 1;
            }
        }
    }
    rows
}

/// Detectable flag per tree id: hit on ≥ [`DETECTABLE_MIN_ROWS`] rows with ≥ 3 points
/// each, none of them on the first or last beam of the field of view (on such a row one
/// silhouette lies outside the view, so no method bounding the radius by the silhouettes
/// can measure it). Reported beside [`detectable_usable_rows`], not instead of it.
/// Falls back like it when `truth.hit_ids` are not aligned with the scan.
pub fn detectable_in_view(scan: &Scan, truth: &Truth) -> Vec<bool> {
    if truth.hit_ids.len() != scan.point_count() {
        return detectable_any_point(truth);
    }
    let last = scan.points().map(|p| p.column).max().unwrap_or(0);
    rows_seeing(scan, truth, 3, |c| c == 0 || c == last)
        .iter()
        .map(|&r| r >= DETECTABLE_MIN_ROWS)
        .collect()
}

/// Detectable flag per tree id: hit on ≥ [`DETECTABLE_MIN_ROWS`] rows with any point.
pub fn detectable_any_point(truth: &Truth) -> Vec<bool> {
    truth
        .trees
        .iter()
        .map(|t| t.rows_hit >= DETECTABLE_MIN_ROWS)
        .collect()
}

/// Detectable flag per tree id: hit on ≥ [`DETECTABLE_MIN_ROWS`] rows with ≥ 3 points
/// each (a circle needs 3). Needs `truth.hit_ids` aligned with `scan.points()`; when they
/// are not (a scan not read back from the simulator's file), falls back to
/// [`detectable_any_point`].
pub fn detectable_usable_rows(scan: &Scan, truth: &Truth) -> Vec<bool> {
    if truth.hit_ids.len() != scan.point_count() {
        return detectable_any_point(truth);
    }
    rows_with_points(scan, truth, 3)
        .iter()
        .map(|&r| r >= DETECTABLE_MIN_ROWS)
        .collect()
}

/// Matches `trunks` (sensor frame) against `truth`; trees hit on ≥ `min_rows` rows are
/// detectable.
pub fn evaluate(trunks: &[Trunk], truth: &Truth, min_rows: u32) -> Evaluation {
    let detectable: Vec<bool> = truth.trees.iter().map(|t| t.rows_hit >= min_rows).collect();
    evaluate_detectable(trunks, truth, &detectable)
}

/// [`evaluate`] with an explicit detectable flag per tree id.
pub fn evaluate_detectable(trunks: &[Trunk], truth: &Truth, detectable: &[bool]) -> Evaluation {
    let mut pairs = Vec::new();
    for (ti, t) in trunks.iter().enumerate() {
        let mid = (t.bottom_m + t.top_m) * 0.5;
        for tree in &truth.trees {
            let (mut best, mut dir) = (f64::INFINITY, Vec3::z());
            for p in tree.pieces.iter().filter(|p| p.role == PieceRole::Trunk) {
                let d = point_segment_distance(&mid, &v(p.bottom_m), &v(p.top_m));
                if d < best {
                    best = d;
                    dir = (v(p.top_m) - v(p.bottom_m)).normalize();
                }
            }
            if best <= (1.5 * tree.radius_m).max(0.3) {
                let radius = true_radius_over(tree, t);
                pairs.push((best, ti, tree.id, (dir, radius)));
            }
        }
    }
    let mut used_tree = std::collections::HashSet::new();
    let mut matches = Vec::new();
    for (d, ti, id, (dir, radius)) in greedy_one_to_one(pairs) {
        used_tree.insert(id);
        let t = &trunks[ti];
        matches.push(TrunkMatch {
            trunk: ti,
            tree: id,
            radius_error_m: t.radius_m - radius,
            position_error_m: d,
            axis_error_rad: t.direction.dot(&dir).abs().clamp(0.0, 1.0).acos(),
            detectable: detectable.get(id as usize).copied().unwrap_or(false),
        });
    }
    let detectable: Vec<u32> = truth
        .trees
        .iter()
        .filter(|t| detectable.get(t.id as usize).copied().unwrap_or(false))
        .map(|t| t.id)
        .collect();
    Evaluation {
        detectable: detectable.len(),
        detected: detectable
            .iter()
            .filter(|id| used_tree.contains(*id))
            .count(),
        trunks: trunks.len(),
        matched_trunks: matches.len(),
        matches,
    }
}

/// Truth of a scan from an independent simulator (`STEM.gt.json`): trees as straight
/// cylinder pieces, in the sensor frame.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct IndependentTruth {
    /// The trees.
    pub trees: Vec<IndependentTree>,
    /// Height of the sensor above the ground plane below it, metres.
    #[serde(default)]
    pub sensor_height: Option<f64>,
    /// The ground plane's gradient (dz/dx, dz/dy).
    #[serde(default)]
    pub ground_gradient: Option<[f64; 2]>,
}

impl IndependentTruth {
    /// Ground height at (x, y) in the sensor frame, metres, when the truth gives the plane.
    pub fn ground_z_m(&self, x: f64, y: f64) -> Option<f64> {
        let h = self.sensor_height?;
        let g = self.ground_gradient.unwrap_or([0.0, 0.0]);
        Some(-h + g[0] * x + g[1] * y)
    }

    /// Diameter at 1.3 m above the ground plane of `tree`, from the piece whose axis
    /// crosses that height, metres.
    pub fn dbh_m(&self, tree: u32) -> Option<f64> {
        let t = self.trees.iter().find(|t| t.id == tree)?;
        t.pieces.iter().find_map(|p| {
            let top = [0, 1, 2].map(|k| p.base[k] + p.length * p.direction[k]);
            let h = |q: [f64; 3]| Some(q[2] - self.ground_z_m(q[0], q[1])? - 1.3);
            (h(p.base)? <= 0.0 && h(top)? >= 0.0).then_some(2.0 * p.radius)
        })
    }
}

/// One tree of [`IndependentTruth`].
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct IndependentTree {
    /// Tree id.
    pub id: u32,
    /// Form (`straight`, `tilted`, `bent`, `branched`).
    #[serde(default)]
    pub form: String,
    /// Trunk radius, metres.
    pub radius: f64,
    /// The trunk as straight cylinders.
    pub pieces: Vec<IndependentPiece>,
    /// Rows with at least one return on the trunk.
    pub rows_hit: u32,
    /// Returns on the trunk pieces.
    #[serde(default)]
    pub points: u64,
}

/// One straight cylinder of an [`IndependentTree`].
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct IndependentPiece {
    /// Bottom centre, metres.
    pub base: [f64; 3],
    /// Unit direction, up.
    pub direction: [f64; 3],
    /// Radius, metres.
    pub radius: f64,
    /// Length along `direction`, metres.
    pub length: f64,
}

impl IndependentTruth {
    /// Parses `STEM.gt.json`.
    pub fn from_json_str(text: &str) -> crate::Result<Self> {
        serde_json::from_str(text).map_err(|e| crate::Error::Input(format!("truth: {e}")))
    }
}

/// Matches `trunks` against independent truth by its own rule: a trunk matches a tree
/// when the midpoint of its bottom–top segment lies within 0.5 R + 0.15 m of one of the
/// tree's pieces; one-to-one, nearest first. Trees hit on ≥ `min_rows` rows must be found;
/// a match to another tree is neutral (see [`Evaluation::precision_detectable`]); the
/// radius error is against the tree's radius, the axis error against the nearest piece.
pub fn evaluate_independent(
    trunks: &[Trunk],
    truth: &IndependentTruth,
    min_rows: u32,
) -> Evaluation {
    let mut pairs = Vec::new();
    for (ti, t) in trunks.iter().enumerate() {
        let mid = (t.bottom_m + t.top_m) * 0.5;
        for tree in &truth.trees {
            let nearest = tree
                .pieces
                .iter()
                .map(|p| {
                    let a = v(p.base);
                    let dir = v(p.direction);
                    (point_segment_distance(&mid, &a, &(a + dir * p.length)), dir)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((d, dir)) = nearest {
                if d <= 0.5 * tree.radius + 0.15 {
                    pairs.push((
                        d,
                        ti,
                        tree.id,
                        (dir, tree.radius, tree.rows_hit >= min_rows),
                    ));
                }
            }
        }
    }
    let matches: Vec<TrunkMatch> = greedy_one_to_one(pairs)
        .into_iter()
        .map(|(d, ti, id, (dir, radius, detectable))| {
            let t = &trunks[ti];
            let axis = t.top_m - t.bottom_m;
            let cos = axis.try_normalize(1e-12).map_or(1.0, |a| a.dot(&dir).abs());
            TrunkMatch {
                trunk: ti,
                tree: id,
                radius_error_m: t.radius_m - radius,
                position_error_m: d,
                axis_error_rad: cos.clamp(0.0, 1.0).acos(),
                detectable,
            }
        })
        .collect();
    let detectable = truth
        .trees
        .iter()
        .filter(|t| t.rows_hit >= min_rows)
        .count();
    Evaluation {
        detectable,
        detected: matches.iter().filter(|m| m.detectable).count(),
        trunks: trunks.len(),
        matched_trunks: matches.len(),
        matches,
    }
}

/// Accuracy figures over a set of scans (the accuracy table of the tests and the report).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct AccuracySummary {
    /// Detectable trees.
    pub detectable: usize,
    /// Recall over them.
    pub recall: f64,
    /// Precision over all trunks.
    pub precision: f64,
    /// Root-mean-square radius error of matched trunks, metres.
    pub radius_rmse_m: f64,
    /// Median absolute radius error, metres.
    pub radius_median_abs_m: f64,
    /// Median axis-direction error, radians.
    pub axis_median_rad: f64,
    /// Mean |e_k| over all trunks, metres.
    pub mean_abs_fitting_error_m: f64,
    /// Share of trunks with |e_k| < 5 mm.
    pub share_fitting_error_below_5mm: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

impl AccuracySummary {
    /// Summarises an accumulated evaluation and the fitting errors of all trunks.
    pub fn new(ev: &Evaluation, fitting_errors_m: &[f64]) -> Self {
        let n = ev.matches.len().max(1) as f64;
        let k = fitting_errors_m.len().max(1) as f64;
        AccuracySummary {
            detectable: ev.detectable,
            recall: ev.recall(),
            precision: ev.precision(),
            radius_rmse_m: (ev
                .matches
                .iter()
                .map(|m| m.radius_error_m.powi(2))
                .sum::<f64>()
                / n)
                .sqrt(),
            radius_median_abs_m: median(
                ev.matches.iter().map(|m| m.radius_error_m.abs()).collect(),
            ),
            axis_median_rad: median(ev.matches.iter().map(|m| m.axis_error_rad).collect()),
            mean_abs_fitting_error_m: fitting_errors_m.iter().map(|e| e.abs()).sum::<f64>() / k,
            share_fitting_error_below_5mm: fitting_errors_m
                .iter()
                .filter(|e| e.abs() < 0.005)
                .count() as f64
                / k,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trunk::Label;

    fn trunk(x: f64, y: f64, radius_m: f64) -> Trunk {
        Trunk {
            id: 0,
            bottom_m: Vec3::new(x, y, 0.0),
            top_m: Vec3::new(x, y, 2.0),
            direction: Vec3::z(),
            radius_m,
            fitting_error_m: 0.0,
            label: Label::Whole,
            sections: 1,
            circles: 5,
            points: 50,
            section_ids: vec![0],
            dbh: None,
        }
    }

    fn tree(id: u32, x: f64, radius: f64, rows_hit: u32) -> IndependentTree {
        IndependentTree {
            id,
            form: "straight".into(),
            radius,
            pieces: vec![IndependentPiece {
                base: [x, 0.0, -1.0],
                direction: [0.0, 0.0, 1.0],
                radius,
                length: 8.0,
            }],
            rows_hit,
            points: 100,
        }
    }

    #[test]
    fn independent_dbh_is_the_piece_crossing_breast_height_above_the_plane() {
        // Ground z = -1 + 0.5 x under a sensor 1 m up; at x = 2 the ground is at 0, so
        // breast height is z = 1.3: the second piece (z 1.0 to 3.0) holds it.
        let mut t = tree(0, 2.0, 0.2, 40);
        t.pieces[0].length = 2.0;
        t.pieces.push(IndependentPiece {
            base: [2.0, 0.0, 1.0],
            direction: [0.0, 0.0, 1.0],
            radius: 0.15,
            length: 2.0,
        });
        let mut truth = IndependentTruth {
            trees: vec![t],
            sensor_height: Some(1.0),
            ground_gradient: Some([0.5, 0.0]),
        };
        assert_eq!(truth.ground_z_m(2.0, 3.0), Some(0.0));
        assert_eq!(truth.dbh_m(0), Some(0.3));
        // On flat ground 1 m below, breast height is z = 0.3: the first piece.
        truth.ground_gradient = Some([0.0, 0.0]);
        assert_eq!(truth.dbh_m(0), Some(0.4));
        assert_eq!(truth.dbh_m(7), None);
        truth.sensor_height = None;
        assert_eq!(truth.dbh_m(0), None);
    }

    #[test]
    fn independent_truth_matching_follows_its_rule() {
        let truth = IndependentTruth {
            trees: vec![
                tree(0, 5.0, 0.2, 40),
                tree(1, 8.0, 0.1, 5),
                tree(2, 12.0, 0.3, 30),
            ],
            sensor_height: None,
            ground_gradient: None,
        };
        // Within 0.5 R + 0.15 = 0.25 m of tree 0 (at 0.2 m); a duplicate of it nearer
        // still is kept instead; one near the non-detectable tree 1; one far from all.
        let trunks = vec![
            trunk(5.2, 0.0, 0.21),
            trunk(5.05, 0.0, 0.19),
            trunk(8.1, 0.0, 0.1),
            trunk(20.0, 0.0, 0.2),
        ];
        let e = evaluate_independent(&trunks, &truth, DETECTABLE_MIN_ROWS);
        assert_eq!(
            (e.detectable, e.detected, e.trunks, e.matched_trunks),
            (2, 1, 4, 2)
        );
        let m0 = e.matches.iter().find(|m| m.tree == 0).unwrap();
        assert_eq!(m0.trunk, 1, "nearest first");
        assert!((m0.radius_error_m + 0.01).abs() < 1e-12);
        assert!(m0.detectable && m0.axis_error_rad.abs() < 1e-9);
        let m1 = e.matches.iter().find(|m| m.tree == 1).unwrap();
        assert!(!m1.detectable);
        // Tree 1's match is neutral; the duplicate and the far trunk are false positives.
        assert!((e.precision_detectable() - 1.0 / 3.0).abs() < 1e-12);
        assert!((e.recall() - 0.5).abs() < 1e-12);
        // Just outside the radius of the rule: no match.
        let out = evaluate_independent(&[trunk(5.26, 0.0, 0.2)], &truth, DETECTABLE_MIN_ROWS);
        assert_eq!(out.matched_trunks, 0);
    }
}
