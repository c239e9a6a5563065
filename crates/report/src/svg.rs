//! The report's figures as inline SVG, written by hand: histogram of e_k, e_k against
//! range, truth errors against range, a top-down map per scan and a side view.
//!
//! Every figure is one `<svg class="figure" data-figure="KIND">` element with a
//! `viewBox`, black text on white, colours that survive grey-scale printing (the e_k
//! colour scale also varies in lightness), and its legend inside.

use super::plot::{dots, extent, open, Axes};
pub use super::plot::{ek_color, esc, COLOR_MAX_M};
use super::{Report, ScanSummary, ScanView, TrunkSummary, GOOD_FIT_M};
use std::fmt::Write;

/// Histogram of e_k in 1 mm bins over [−10, 20] mm (outliers in the end bins), with the
/// ±5 mm band and the mean marked.
pub fn ek_histogram(report: &Report) -> String {
    let ek: Vec<f64> = trunks(report).map(|t| t.fitting_error_m * 1e3).collect();
    let (lo, hi, bin) = (-10.0, 20.0, 1.0);
    let nb = ((hi - lo) / bin) as usize;
    let mut counts = vec![0usize; nb];
    for e in &ek {
        let i = (((e - lo) / bin).floor().max(0.0) as usize).min(nb - 1);
        counts[i] += 1;
    }
    let ymax = counts.iter().copied().max().unwrap_or(0).max(1) as f64 * 1.08;
    let ax = Axes {
        x: (lo, hi),
        y: (0.0, ymax),
        left: 50.0,
        top: 24.0,
        w: 460.0,
        h: 220.0,
    };
    let mut s = String::new();
    open(
        &mut s,
        "ek-histogram",
        530.0,
        290.0,
        "Histogram of the fitting error e_k",
    );
    ax.frame(
        &mut s,
        "fitting error e_k, mm (outliers in the end bins)",
        "trunks",
    );
    let _ = write!(
        s,
        r##"<rect x="{:.1}" y="{}" width="{:.1}" height="{}" fill="#1b7837" fill-opacity="0.08"/>"##,
        ax.px(-5.0),
        ax.top,
        ax.px(5.0) - ax.px(-5.0),
        ax.h
    );
    for (i, c) in counts.iter().enumerate().filter(|(_, c)| **c > 0) {
        let x0 = lo + i as f64 * bin;
        let mid = x0 + bin / 2.0;
        let _ = write!(
            s,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{}" stroke="#222" stroke-width="0.5"><title>{x0:.0}..{:.0} mm: {c}</title></rect>"##,
            ax.px(x0),
            ax.py(*c as f64),
            ax.px(x0 + bin) - ax.px(x0),
            ax.py(0.0) - ax.py(*c as f64),
            ek_color(mid / 1e3),
            x0 + bin
        );
    }
    if let Some(m) = report.set.mean_fitting_error_m {
        let x = ax.px((m * 1e3).clamp(lo, hi));
        let _ = write!(
            s,
            r##"<line x1="{x:.1}" y1="{}" x2="{x:.1}" y2="{:.1}" stroke="#000" stroke-dasharray="4 3"/><text x="{:.1}" y="{}">mean {:.2} mm</text>"##,
            ax.top,
            ax.top + ax.h,
            x + 4.0,
            ax.top + 14.0,
            m * 1e3
        );
    }
    let _ = write!(
        s,
        r##"<text x="{}" y="14">{} trunks; shaded: |e_k| &lt; {:.0} mm</text></svg>"##,
        ax.left,
        ek.len(),
        GOOD_FIT_M * 1e3
    );
    s
}

fn trunks(report: &Report) -> impl Iterator<Item = &TrunkSummary> + '_ {
    report.scans.iter().flat_map(|s| s.trunks.iter())
}

/// Scatter of `(x, y)` with y clipped to `ylim` (clipped points drawn as triangles).
fn scatter(
    kind: &str,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    pts: &[(f64, f64, String)],
    ylim: (f64, f64),
    band: Option<f64>,
) -> String {
    let x = extent(pts.iter().map(|p| p.0), (0.0, 10.0));
    let x = (x.0.min(0.0), x.1);
    let ax = Axes {
        x,
        y: ylim,
        left: 50.0,
        top: 24.0,
        w: 460.0,
        h: 220.0,
    };
    let mut s = String::new();
    open(&mut s, kind, 530.0, 290.0, title);
    ax.frame(&mut s, xlabel, ylabel);
    if let Some(b) = band {
        let _ = write!(
            s,
            r##"<rect x="{}" y="{:.1}" width="{}" height="{:.1}" fill="#1b7837" fill-opacity="0.08"/>"##,
            ax.left,
            ax.py(b),
            ax.w,
            ax.py(-b) - ax.py(b)
        );
    }
    let _ = write!(
        s,
        r##"<line x1="{}" y1="{:.1}" x2="{}" y2="{:.1}" stroke="#555"/>"##,
        ax.left,
        ax.py(0.0),
        ax.left + ax.w,
        ax.py(0.0)
    );
    for (px, py, color) in pts {
        let (cx, cy) = (ax.px(*px), ax.py(py.clamp(ylim.0, ylim.1)));
        if *py > ylim.1 || *py < ylim.0 {
            let d = if *py > ylim.1 { 5.0 } else { -5.0 };
            let _ = write!(
                s,
                r##"<path d="M{cx:.1} {cy:.1}l3 {d}h-6z" fill="{color}"/>"##
            );
        } else {
            let _ = write!(
                s,
                r##"<circle cx="{cx:.1}" cy="{cy:.1}" r="2.2" fill="{color}" fill-opacity="0.7"/>"##
            );
        }
    }
    let _ = write!(
        s,
        r##"<text x="{}" y="14">{} trunks{}</text></svg>"##,
        ax.left,
        pts.len(),
        if pts.iter().any(|p| p.1 > ylim.1 || p.1 < ylim.0) {
            "; triangles: off the scale"
        } else {
            ""
        }
    );
    s
}

/// e_k against horizontal range from the sensor, coloured by |e_k|.
pub fn ek_vs_range(report: &Report) -> String {
    let pts: Vec<(f64, f64, String)> = trunks(report)
        .map(|t| {
            (
                t.range_m,
                t.fitting_error_m * 1e3,
                ek_color(t.fitting_error_m),
            )
        })
        .collect();
    scatter(
        "ek-range",
        "Fitting error against range",
        "horizontal range from the sensor, m",
        "e_k, mm",
        &pts,
        (-10.0, 20.0),
        Some(5.0),
    )
}

/// Radius error of matched trunks against range (truth comparison).
pub fn radius_error_vs_range(report: &Report) -> String {
    let pts: Vec<(f64, f64, String)> = trunks(report)
        .filter_map(|t| {
            t.truth
                .map(|e| (t.range_m, e.radius_error_m * 1e3, "#2c5aa0".to_string()))
        })
        .collect();
    scatter(
        "radius-error",
        "Radius error against range",
        "horizontal range from the sensor, m",
        "radius error (extracted − true), mm",
        &pts,
        (-50.0, 50.0),
        Some(10.0),
    )
}

/// Top-down map of one scan: its map slice (grey dots), the sensor, and the trunks as
/// circles (radius to scale, at least 3 px) coloured by |e_k|.
pub fn scan_map(scan: &ScanSummary) -> String {
    let o = scan.origin_m;
    if scan.trunks.is_empty() && scan.map.points_m().next().is_none() {
        // Nothing to draw: say so instead of axes around the sensor alone.
        let mut s = String::new();
        let title = format!(
            "Top-down map of {} scan {}",
            scan.meta.source, scan.meta.index
        );
        open(&mut s, "scan-map", 356.0, 120.0, &title);
        let _ = write!(
            s,
            r##"<text x="10" y="40">Nothing to draw: no trunk, and no point</text><text x="10" y="58">{}.</text></svg>"##,
            scan.map.slice.describe()
        );
        return s;
    }
    // A trunk is drawn where it was measured at breast height, else at its bottom.
    let at = |t: &TrunkSummary| {
        let p = t.dbh_position_m.unwrap_or(t.bottom_m);
        (p[0] - o[0], p[1] - o[1])
    };
    let (tx, ty): (Vec<f64>, Vec<f64>) = scan.trunks.iter().map(at).unzip();
    // The sensor is part of a single scan's map; a multi-view cloud has none.
    let sensor = (scan.view == ScanView::SingleView).then_some(0.0);
    let xs = extent(
        scan.map
            .points_m()
            .map(|p| p.0)
            .chain(tx.iter().copied())
            .chain(sensor),
        (-10.0, 10.0),
    );
    let ys = extent(
        scan.map
            .points_m()
            .map(|p| p.1)
            .chain(ty.iter().copied())
            .chain(sensor),
        (-10.0, 10.0),
    );
    let span = (xs.1 - xs.0).max(ys.1 - ys.0);
    let (cx, cy) = ((xs.0 + xs.1) / 2.0, (ys.0 + ys.1) / 2.0);
    let size = 300.0;
    let ax = Axes {
        x: (cx - span / 2.0, cx + span / 2.0),
        y: (cy - span / 2.0, cy + span / 2.0),
        left: 46.0,
        top: 10.0,
        w: size,
        h: size,
    };
    let mut s = String::new();
    open(
        &mut s,
        "scan-map",
        size + 56.0,
        size + 48.0,
        &format!(
            "Top-down map of {} scan {}",
            scan.meta.source, scan.meta.index
        ),
    );
    ax.frame(&mut s, "x, m", "y, m");
    dots(
        &mut s,
        scan.map.points_m().map(|(x, y)| (ax.px(x), ax.py(y))),
        "#808080",
        1.4,
    );
    let scale = ax.w / span;
    for t in &scan.trunks {
        let (x, y) = at(t);
        let (x, y) = (ax.px(x), ax.py(y));
        let r = (t.radius_m * scale).max(3.0);
        let c = ek_color(t.fitting_error_m);
        let _ = write!(
            s,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="{r:.1}" fill="{c}" fill-opacity="0.45" stroke="{c}" stroke-width="1.5"><title>trunk {}: R {:.0} mm, e_k {:.2} mm</title></circle>"##,
            t.id,
            t.radius_m * 1e3,
            t.fitting_error_m * 1e3
        );
    }
    // Ids printed beside the circles, so a printout matches the trunk table.
    for t in &scan.trunks {
        let (x, y) = at(t);
        let (x, y) = (ax.px(x), ax.py(y));
        let r = (t.radius_m * scale).max(3.0);
        let _ = write!(
            s,
            r##"<text class="trunk-id" x="{:.1}" y="{:.1}" font-size="9">{}</text>"##,
            x + r + 1.5,
            y - r - 1.0,
            t.id
        );
    }
    if sensor.is_some() {
        let (sx, sy) = (ax.px(0.0), ax.py(0.0));
        let _ = write!(
            s,
            r##"<path d="M{:.1} {:.1}l5 9h-10z" fill="#000"/>"##,
            sx,
            sy - 6.0
        );
    }
    s.push_str("</svg>");
    s
}

/// Side view (x–z) of one scan: decimated points and trunk axes coloured by |e_k|.
pub fn side_view(scan: &ScanSummary) -> String {
    let o = scan.origin_m;
    let pts = &scan.side.points;
    let sensor = (scan.view == ScanView::SingleView).then_some(0.0);
    let xs = extent(pts.iter().map(|p| p[0] as f64).chain(sensor), (-10.0, 10.0));
    let zs = extent(pts.iter().map(|p| p[2] as f64).chain(sensor), (-2.0, 10.0));
    let (w, h) = (
        900.0,
        (900.0 * (zs.1 - zs.0) / (xs.1 - xs.0)).clamp(160.0, 420.0),
    );
    let ax = Axes {
        x: xs,
        y: zs,
        left: 46.0,
        top: 10.0,
        w,
        h,
    };
    let mut s = String::new();
    open(
        &mut s,
        "side-view",
        w + 60.0,
        h + 48.0,
        &format!("Side view of {} scan {}", scan.meta.source, scan.meta.index),
    );
    ax.frame(&mut s, "x (heading), m", "z (up), m");
    dots(
        &mut s,
        pts.iter().map(|p| (ax.px(p[0] as f64), ax.py(p[2] as f64))),
        "#888888",
        1.3,
    );
    for t in &scan.trunks {
        let c = ek_color(t.fitting_error_m);
        let wpx = (2.0 * t.radius_m * w / (xs.1 - xs.0)).max(2.5);
        let _ = write!(
            s,
            r##"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{c}" stroke-opacity="0.8" stroke-width="{wpx:.1}"><title>trunk {}: e_k {:.2} mm</title></line>"##,
            ax.px(t.bottom_m[0] - o[0]),
            ax.py(t.bottom_m[2] - o[2]),
            ax.px(t.top_m[0] - o[0]),
            ax.py(t.top_m[2] - o[2]),
            t.id,
            t.fitting_error_m * 1e3
        );
    }
    if sensor.is_some() {
        let _ = write!(
            s,
            r##"<path d="M{:.1} {:.1}l5 9h-10z" fill="#000"/>"##,
            ax.px(0.0),
            ax.py(0.0) - 6.0
        );
    }
    s.push_str("</svg>");
    s
}

/// The |e_k| colour legend as a small SVG-free HTML snippet (a CSS gradient would not
/// print everywhere, so it is a row of swatches).
pub fn legend_html() -> String {
    let mut s = String::from(r#"<div class="legend">|e_k|: "#);
    for mm in [0.0, 2.5, 5.0, 7.5, 10.0] {
        let _ = write!(
            s,
            r#"<span class="sw" style="background:{}"></span>{mm} mm{} "#,
            ek_color(mm / 1e3),
            if mm >= 10.0 { "+" } else { "" }
        );
    }
    s.push_str("</div>");
    s
}
