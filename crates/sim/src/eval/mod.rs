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

mod independent;
pub use independent::{evaluate_independent, IndependentPiece, IndependentTree, IndependentTruth};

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
