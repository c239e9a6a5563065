//! Aggregation over a set of scans: the paper's §VI numbers, label counts, timings and
//! the truth comparison.

use super::{ScanSummary, GOOD_FIT_M};
use serde::Serialize;

/// Trunks per cluster label (§V-A).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LabelCounts {
    /// One section.
    pub whole: usize,
    /// Several sections stacked upwards.
    pub non_branched: usize,
    /// With a branch.
    pub branched: usize,
}

/// Time spent, seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timings {
    /// Wall time of the whole run (`None` for a group within a run).
    pub wall_s: Option<f64>,
    /// Reading (decoding) summed over scans.
    pub read_s: f64,
    /// Extraction summed over scans.
    pub extract_s: f64,
    /// Mean extraction time per scan.
    pub mean_extract_s: Option<f64>,
    /// Stages 1–2 summed over scans.
    pub segment_assemble_s: f64,
    /// Stages 3–4 summed over scans.
    pub circle_axis_s: f64,
    /// The cross-line pass (when on) summed over scans.
    pub cross_s: f64,
    /// Stages 5–6 summed over scans.
    pub cluster_integrate_s: f64,
}

/// Truth comparison summed over the scans that have a sidecar.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct TruthTotals {
    /// Scans with truth.
    pub scans: usize,
    /// Trees hit on ≥ 12 rows with ≥ 3 points each.
    pub detectable: usize,
    /// Of those, matched.
    pub detected: usize,
    /// detected / detectable.
    pub recall: Option<f64>,
    /// Trees hit on ≥ 12 rows by any point.
    pub detectable_any: usize,
    /// Of those, matched.
    pub detected_any: usize,
    /// detected_any / detectable_any.
    pub recall_any: Option<f64>,
    /// Trunks of the scans with truth.
    pub trunks: usize,
    /// Of those, matched to a tree.
    pub matched_trunks: usize,
    /// matched_trunks / trunks.
    pub precision: Option<f64>,
    /// Mean extracted − true radius, metres.
    pub radius_error_mean_m: Option<f64>,
    /// Root mean square radius error, metres.
    pub radius_error_rmse_m: Option<f64>,
    /// Mean position error (axis midpoint to true axis), metres.
    pub position_error_mean_m: Option<f64>,
    /// Median position error, metres.
    pub position_error_median_m: Option<f64>,
    /// Mean axis error, degrees.
    pub axis_error_mean_deg: Option<f64>,
    /// Median axis error, degrees.
    pub axis_error_median_deg: Option<f64>,
}

/// The numbers of one set of scans (the whole run, or one scene kind).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SetSummary {
    /// `all`, or the scene kind.
    pub name: String,
    /// Scans processed.
    pub scans: usize,
    /// Scans or inputs that failed.
    pub failed: usize,
    /// Points over the scans.
    pub points: u64,
    /// Trunks over the scans.
    pub trunks: usize,
    /// Mean e_k, metres (the paper: 6.27 mm).
    pub mean_fitting_error_m: Option<f64>,
    /// Mean |e_k|, metres.
    pub mean_abs_fitting_error_m: Option<f64>,
    /// Median |e_k|, metres.
    pub median_abs_fitting_error_m: Option<f64>,
    /// Share of trunks with |e_k| < 5 mm (the paper: 0.8896).
    pub share_below_5mm: Option<f64>,
    /// Trunks per label.
    pub labels: LabelCounts,
    /// Timings.
    pub timings: Timings,
    /// Truth comparison, when some scans have truth.
    pub truth: Option<TruthTotals>,
}

/// Mean of `v` (`None` when empty).
pub fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Median of `v` (`None` when empty; mean of the middle two for an even count).
pub fn median(v: &[f64]) -> Option<f64> {
    crate::geometry::median(v.to_vec())
}

fn ratio(a: usize, b: usize) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

impl SetSummary {
    /// Aggregates `scans`; `failed` and `wall_s` (NaN: not known) are passed through.
    pub fn over<'a, I>(name: &str, scans: I, failed: usize, wall_s: f64) -> Self
    where
        I: Iterator<Item = &'a ScanSummary>,
    {
        let mut n = 0usize;
        let mut points = 0u64;
        let mut ek = Vec::new();
        let mut labels = LabelCounts::default();
        let mut t = Timings {
            wall_s: wall_s.is_finite().then_some(wall_s),
            ..Timings::default()
        };
        let mut truth: Option<TruthTotals> = None;
        let (mut rad, mut pos, mut ax) = (Vec::new(), Vec::new(), Vec::new());
        for s in scans {
            n += 1;
            points += s.points;
            t.read_s += s.meta.read_s;
            t.extract_s += s.meta.extract_s;
            t.segment_assemble_s += s.stats.timings.segment_assemble_s;
            t.circle_axis_s += s.stats.timings.circle_axis_s;
            t.cross_s += s.stats.timings.cross_s;
            t.cluster_integrate_s += s.stats.timings.cluster_integrate_s;
            for tr in &s.trunks {
                ek.push(tr.fitting_error_m);
                match tr.label.as_str() {
                    "WHOLE" => labels.whole += 1,
                    "NON_BRANCHED" => labels.non_branched += 1,
                    _ => labels.branched += 1,
                }
            }
            if let Some(st) = &s.truth {
                let tt = truth.get_or_insert_with(TruthTotals::default);
                tt.scans += 1;
                tt.detectable += st.detectable;
                tt.detected += st.detected;
                tt.detectable_any += st.detectable_any;
                tt.detected_any += st.detected_any;
                tt.trunks += s.trunks.len();
                tt.matched_trunks += st.matched_trunks;
                for e in s.trunks.iter().filter_map(|tr| tr.truth) {
                    rad.push(e.radius_error_m);
                    pos.push(e.position_error_m);
                    ax.push(e.axis_error_deg);
                }
            }
        }
        t.mean_extract_s = (n > 0).then(|| t.extract_s / n as f64);
        if let Some(tt) = truth.as_mut() {
            tt.recall = ratio(tt.detected, tt.detectable);
            tt.recall_any = ratio(tt.detected_any, tt.detectable_any);
            tt.precision = ratio(tt.matched_trunks, tt.trunks);
            tt.radius_error_mean_m = mean(&rad);
            tt.radius_error_rmse_m =
                mean(&rad.iter().map(|r| r * r).collect::<Vec<_>>()).map(f64::sqrt);
            tt.position_error_mean_m = mean(&pos);
            tt.position_error_median_m = median(&pos);
            tt.axis_error_mean_deg = mean(&ax);
            tt.axis_error_median_deg = median(&ax);
        }
        let abs: Vec<f64> = ek.iter().map(|e| e.abs()).collect();
        SetSummary {
            name: name.to_string(),
            scans: n,
            failed,
            points,
            trunks: ek.len(),
            mean_fitting_error_m: mean(&ek),
            mean_abs_fitting_error_m: mean(&abs),
            median_abs_fitting_error_m: median(&abs),
            share_below_5mm: ratio(abs.iter().filter(|e| **e < GOOD_FIT_M).count(), abs.len()),
            labels,
            timings: t,
            truth,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_median() {
        assert_eq!(mean(&[]), None);
        assert_eq!(mean(&[1.0, 2.0, 6.0]), Some(3.0));
        assert_eq!(median(&[5.0, 1.0, 3.0]), Some(3.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
    }

    #[test]
    fn empty_set() {
        let s = SetSummary::over("all", std::iter::empty(), 2, 1.0);
        assert_eq!((s.scans, s.failed, s.trunks), (0, 2, 0));
        assert_eq!(s.share_below_5mm, None);
        assert!(s.truth.is_none());
    }
}
