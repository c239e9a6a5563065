//! The report's diameter-at-breast-height figure: a histogram of the DBH of every trunk
//! that has one, in the 2 cm diameter classes of forest inventories, with the mean.

use super::plot::{open, Axes};
use super::Report;
use std::fmt::Write;

/// Width of a diameter class, centimetres.
pub const DBH_CLASS_CM: f64 = 2.0;

/// DBH values of the report's trunks, centimetres (trunks without one left out).
pub fn dbh_values_cm(report: &Report) -> Vec<f64> {
    report
        .scans
        .iter()
        .flat_map(|s| s.trunks.iter())
        .filter_map(|t| t.dbh_m)
        .filter(|d| d.is_finite())
        .map(|d| d * 100.0)
        .collect()
}

/// Breast height of the report's DBH values, metres (that of the first trunk with one).
pub fn breast_height_m(report: &Report) -> Option<f64> {
    report
        .scans
        .iter()
        .flat_map(|s| s.trunks.iter())
        .find_map(|t| t.breast_height_m)
}

/// Counts per diameter class: `(lowest class edge, counts)`, classes of
/// [`DBH_CLASS_CM`] from the class of the smallest value to that of the largest.
pub fn dbh_classes(values_cm: &[f64]) -> (f64, Vec<usize>) {
    let lo = values_cm.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values_cm.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if lo > hi {
        return (0.0, Vec::new());
    }
    let first = (lo / DBH_CLASS_CM).floor();
    let n = ((hi / DBH_CLASS_CM).floor() - first) as usize + 1;
    let mut counts = vec![0usize; n];
    for v in values_cm {
        let i = ((v / DBH_CLASS_CM).floor() - first) as usize;
        counts[i.min(n - 1)] += 1;
    }
    (first * DBH_CLASS_CM, counts)
}

/// Histogram of DBH over the report's trunks (`None` when no trunk has one).
pub fn dbh_histogram(report: &Report) -> Option<String> {
    let v = dbh_values_cm(report);
    if v.is_empty() {
        return None;
    }
    let (lo, counts) = dbh_classes(&v);
    let hi = lo + counts.len() as f64 * DBH_CLASS_CM;
    let ymax = counts.iter().copied().max().unwrap_or(0).max(1) as f64 * 1.08;
    let ax = Axes {
        x: (lo, hi.max(lo + 5.0 * DBH_CLASS_CM)),
        y: (0.0, ymax),
        left: 50.0,
        top: 24.0,
        w: 460.0,
        h: 220.0,
    };
    let mut s = String::new();
    open(
        &mut s,
        "dbh-histogram",
        530.0,
        290.0,
        "Histogram of the diameter at breast height",
    );
    ax.frame(&mut s, "diameter at breast height, cm", "trunks");
    for (i, c) in counts.iter().enumerate().filter(|(_, c)| **c > 0) {
        let x0 = lo + i as f64 * DBH_CLASS_CM;
        let _ = write!(
            s,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#4d7a3a" stroke="#222" stroke-width="0.5"><title>{x0:.0}–{:.0} cm: {c}</title></rect>"##,
            ax.px(x0),
            ax.py(*c as f64),
            ax.px(x0 + DBH_CLASS_CM) - ax.px(x0),
            ax.py(0.0) - ax.py(*c as f64),
            x0 + DBH_CLASS_CM
        );
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let x = ax.px(mean);
    let _ = write!(
        s,
        r##"<line x1="{x:.1}" y1="{}" x2="{x:.1}" y2="{:.1}" stroke="#000" stroke-dasharray="4 3"/><text x="{:.1}" y="{}">mean {mean:.1} cm</text><text x="{}" y="14">{} trunks with a DBH, {:.0} cm classes</text></svg>"##,
        ax.top,
        ax.top + ax.h,
        x + 4.0,
        ax.top + 14.0,
        ax.left,
        v.len(),
        DBH_CLASS_CM
    );
    Some(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_count_every_value_once() {
        let v = [20.0, 21.9, 22.0, 35.5, 35.9];
        let (lo, counts) = dbh_classes(&v);
        assert_eq!(lo, 20.0);
        // 20–22: 20, 21.9; 22–24: 22; 34–36: 35.5, 35.9.
        assert_eq!(counts.len(), 8);
        assert_eq!(counts[0], 2);
        assert_eq!(counts[1], 1);
        assert_eq!(counts[7], 2);
        assert_eq!(counts.iter().sum::<usize>(), v.len());
        assert_eq!(dbh_classes(&[]), (0.0, Vec::new()));
    }
}
