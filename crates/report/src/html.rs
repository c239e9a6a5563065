//! The report page: one self-contained HTML file (inline CSS and SVG, no scripts, no
//! fonts, no network), laid out to print on A4/Letter (`@media print`).

use super::stats::SetSummary;
use super::svg::{self, esc};
use super::{Report, ScanView, GOOD_FIT_M};
use std::fmt::Write;

/// Buffers the page and hands it to an `io::Write` in 64 KiB pieces, so the page is
/// never held whole (it grows with the number of scans: one map each).
struct Sink<'a> {
    buf: String,
    w: &'a mut dyn std::io::Write,
    err: Option<std::io::Error>,
}

impl Sink<'_> {
    fn push_str(&mut self, s: &str) {
        self.buf.push_str(s);
        if self.buf.len() >= 1 << 16 {
            self.flush();
        }
    }

    fn flush(&mut self) {
        if self.err.is_none() {
            self.err = self.w.write_all(self.buf.as_bytes()).err();
        }
        self.buf.clear();
    }
}

impl std::fmt::Write for Sink<'_> {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        self.push_str(s);
        Ok(())
    }
}

const CSS: &str = r#"
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;color:#111;background:#fff;margin:2em auto;max-width:1100px;padding:0 1em;line-height:1.35}
h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.25em;border-bottom:1px solid #999;margin-top:1.6em}
.meta{color:#444;margin-top:0}
table{border-collapse:collapse;font-size:.8em;margin:.5em 0}.tw{overflow-x:auto;max-width:100%}
th,td{border:1px solid #bbb;padding:2px 6px;text-align:right;white-space:nowrap}
th{background:#eee;white-space:normal;vertical-align:bottom;text-align:center}td.l,th.l{text-align:left}tr.total td{font-weight:bold;background:#f6f6f6}
tr.paper td{font-style:italic;color:#333}tr.fail td{background:#fde8e8}
.figs{display:flex;flex-wrap:wrap;gap:12px}
figure{margin:0 0 10px 0;break-inside:avoid;page-break-inside:avoid}
figcaption{font-size:.8em;color:#333;max-width:520px;overflow-wrap:anywhere}
svg.figure{max-width:100%;height:auto;display:block}
.maps figure{width:356px}.maps svg.figure{width:356px}
.legend{font-size:.85em;margin:.3em 0}.sw{display:inline-block;width:1.4em;height:.9em;border:1px solid #444;vertical-align:middle;margin:0 .25em 0 .6em;print-color-adjust:exact;-webkit-print-color-adjust:exact}
.err{color:#a00}
@media print{body{margin:0;max-width:none;font-size:10pt}h2{break-after:avoid;page-break-after:avoid}
thead{display:table-header-group}table{font-size:7.5pt}.tw{overflow:visible}tr{break-inside:avoid}*{print-color-adjust:exact;-webkit-print-color-adjust:exact}
.figs figure{width:48%}.figs svg.figure{width:100%}.maps figure{width:31%}.maps svg.figure{width:100%}@page{margin:12mm}}
"#;

fn mm(v: Option<f64>) -> String {
    v.map(|v| format!("{:.2}", v * 1e3))
        .unwrap_or_else(|| "–".into())
}

fn pct(v: Option<f64>) -> String {
    v.map(|v| format!("{:.2} %", v * 100.0))
        .unwrap_or_else(|| "–".into())
}

fn num(v: Option<f64>, digits: usize) -> String {
    v.map(|v| format!("{v:.digits$}"))
        .unwrap_or_else(|| "–".into())
}

fn rows_of(report: &Report) -> Vec<(&SetSummary, bool)> {
    let mut rows: Vec<(&SetSummary, bool)> = report.groups.iter().map(|g| (g, false)).collect();
    rows.push((&report.set, true));
    rows
}

fn fit_table(out: &mut Sink<'_>, report: &Report) {
    out.push_str(r#"<div class="tw"><table><thead><tr><th class="l">set</th><th>scans</th><th>failed</th><th>trunks</th><th>trunks / scan</th><th>mean e<sub>k</sub>, mm</th><th>mean |e<sub>k</sub>|, mm</th><th>median |e<sub>k</sub>|, mm</th><th>|e<sub>k</sub>| &lt; 5 mm</th><th>WHOLE</th><th>NON_BRANCHED</th><th>BRANCHED</th><th>extract / scan, ms</th></tr></thead><tbody>"#);
    for (s, total) in rows_of(report) {
        let per = (s.scans > 0).then(|| s.trunks as f64 / s.scans as f64);
        let _ = write!(
            out,
            r#"<tr{}><td class="l">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>"#,
            if total { r#" class="total""# } else { "" },
            esc(&s.name),
            s.scans,
            s.failed,
            s.trunks,
            num(per, 1),
            mm(s.mean_fitting_error_m),
            mm(s.mean_abs_fitting_error_m),
            mm(s.median_abs_fitting_error_m),
            pct(s.share_below_5mm),
            s.labels.whole,
            s.labels.non_branched,
            s.labels.branched,
            num(s.timings.mean_extract_s.map(|t| t * 1e3), 1)
        );
    }
    out.push_str(r#"<tr class="paper"><td class="l">Song, Sun &amp; Iagnemma (real scans)</td><td>100</td><td></td><td>2103</td><td>21.0</td><td>6.27</td><td></td><td></td><td>88.96 %</td><td></td><td></td><td></td><td></td></tr></tbody></table></div>"#);
}

fn truth_table(out: &mut Sink<'_>, report: &Report) {
    out.push_str(r#"<div class="tw"><table><thead><tr><th class="l">set</th><th>scans</th><th>detectable</th><th>detected</th><th>recall</th><th>recall (any point)</th><th>trunks</th><th>precision</th><th>radius error mean, mm</th><th>radius RMSE, mm</th><th>position error mean, mm</th><th>median, mm</th><th>axis error mean, °</th><th>median, °</th></tr></thead><tbody>"#);
    for (s, total) in rows_of(report) {
        let Some(t) = &s.truth else { continue };
        let _ = write!(
            out,
            r#"<tr{}><td class="l">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{} ({}/{})</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>"#,
            if total { r#" class="total""# } else { "" },
            esc(&s.name),
            t.scans,
            t.detectable,
            t.detected,
            pct(t.recall),
            pct(t.recall_any),
            t.detected_any,
            t.detectable_any,
            t.trunks,
            pct(t.precision),
            mm(t.radius_error_mean_m),
            mm(t.radius_error_rmse_m),
            mm(t.position_error_mean_m),
            mm(t.position_error_median_m),
            num(t.axis_error_mean_deg, 2),
            num(t.axis_error_median_deg, 2)
        );
    }
    out.push_str("</tbody></table></div>");
}

fn figure(out: &mut Sink<'_>, svg: &str, caption: &str) {
    let _ = write!(
        out,
        "<figure>{svg}<figcaption>{caption}</figcaption></figure>"
    );
}

/// Renders the whole page into a string.
pub fn render(report: &Report) -> String {
    let mut v = Vec::new();
    write_html(&mut v, report).expect("writing to memory");
    String::from_utf8(v).expect("the page is UTF-8")
}

/// Writes the whole page to `w`, piece by piece.
pub fn write_html(w: &mut dyn std::io::Write, report: &Report) -> std::io::Result<()> {
    let mut o = Sink {
        buf: String::with_capacity(1 << 17),
        w,
        err: None,
    };
    let _ = write!(
        o,
        r#"<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1"><title>trunkline report: {} scans, {} trunks</title><style>{CSS}</style></head><body>"#,
        report.set.scans, report.set.trunks
    );
    let wall = report
        .set
        .timings
        .wall_s
        .map(|w| format!(", wall time {w:.1} s"))
        .unwrap_or_default();
    let _ = write!(
        o,
        r#"<h1>Trunk landmark report</h1><p class="meta">trunkline {} · {} scans processed, {} failed · {} trunks · {} points{wall}</p>"#,
        report.version, report.set.scans, report.set.failed, report.set.trunks, report.set.points
    );
    o.push_str("<h2>Fitting error</h2><p>e<sub>k</sub> is the mean signed distance of a trunk's points to its fitted cylinder surface, as defined by Song, Sun &amp; Iagnemma, <i>Natural Landmark Extraction in Cluttered Forested Environments</i>. Trunks per cluster label of that paper's clustering (WHOLE, NON_BRANCHED, BRANCHED).</p>");
    fit_table(&mut o, report);
    let t = &report.set.timings;
    let cross = if t.cross_s > 0.0 {
        format!(", cross lines {:.2} s", t.cross_s)
    } else {
        String::new()
    };
    let _ = write!(o, "<p>Time summed over scans: reading {:.2} s, extraction {:.2} s (stages 1–2 {:.2} s, 3–4 {:.2} s{cross}, 5–6 {:.2} s; stage times are worker-thread time).</p>",
        t.read_s, t.extract_s, t.segment_assemble_s, t.circle_axis_s, t.cluster_integrate_s);
    if report.set.truth.is_some() {
        o.push_str("<h2>Against simulated truth</h2><p>From the <code>*.truth.json</code> sidecars. A tree is <em>detectable</em> when at least 12 rows hit it with at least 3 points each (a circle needs 3); <em>any point</em> counts rows with at least one point. A trunk matches a tree when its axis midpoint lies within max(0.3 m, 1.5 R) of the tree's axis (one-to-one, nearest first). Radius error: extracted minus true radius of the nearest trunk piece; position error: axis midpoint to the true axis; axis error: angle between the axes.</p>");
        truth_table(&mut o, report);
    }
    if !report.failures.is_empty() {
        let _ = write!(
            o,
            r#"<h2 class="err">Failures ({})</h2><div class="tw"><table><thead><tr><th class="l">input</th><th>scan</th><th class="l">error</th></tr></thead><tbody>"#,
            report.failures.len()
        );
        for f in &report.failures {
            let _ = write!(
                o,
                r#"<tr class="fail"><td class="l">{}</td><td>{}</td><td class="l">{}</td></tr>"#,
                esc(&f.source),
                f.index.map(|i| i.to_string()).unwrap_or_else(|| "–".into()),
                esc(&f.error)
            );
        }
        o.push_str("</tbody></table></div>");
    }
    o.push_str(r#"<h2>Figures</h2><div class="figs">"#);
    figure(&mut o, &svg::ek_histogram(report), &format!("Histogram of e<sub>k</sub> over all trunks, 1 mm bins; the shaded band is |e<sub>k</sub>| &lt; {:.0} mm, bars coloured by |e<sub>k</sub>|.", GOOD_FIT_M * 1e3));
    if let Some(svg) = super::dbh::dbh_histogram(report) {
        figure(&mut o, &svg, &format!("Diameter at breast height ({} m above the ground at the stem) of the trunks that have one, {:.0} cm classes.", super::dbh::breast_height_m(report).unwrap_or(1.3), super::dbh::DBH_CLASS_CM));
    }
    figure(
        &mut o,
        &svg::ek_vs_range(report),
        "e<sub>k</sub> against the horizontal range of the trunk's axis midpoint from the sensor.",
    );
    if report.set.truth.is_some() {
        figure(
            &mut o,
            &svg::radius_error_vs_range(report),
            "Radius error of the trunks matched to a true tree, against range; shaded: ±10 mm.",
        );
    }
    o.push_str("</div>");
    if let Some(s) = report.side_view.and_then(|i| report.scans.get(i)) {
        figure(&mut o, &svg::side_view(s), &format!("Side view (x–z) of {} scan {} (the scan with the most trunks): {} of its {} points, trunk axes drawn at their diameter (at least 2.5 px) and coloured by |e<sub>k</sub>|{}.",
            esc(&s.meta.source), s.meta.index, s.side.points.len(), s.side.of,
            if s.view == ScanView::SingleView { "; the triangle is the sensor" } else { "; a multi-view cloud, kept up to the stem band above the ground" }));
    }
    o.push_str(r#"<h2>Scans</h2><div class="tw"><table><thead><tr><th>#</th><th class="l">source</th><th>scan</th><th class="l">view</th><th class="l">scene</th><th>points</th><th>rows</th><th>trunks</th><th>mean e<sub>k</sub>, mm</th><th>read, ms</th><th>extract, ms</th></tr></thead><tbody>"#);
    for (i, s) in report.scans.iter().enumerate() {
        let _ = write!(
            o,
            r#"<tr><td>{i}</td><td class="l">{}</td><td>{}</td><td class="l">{}</td><td class="l">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.1}</td><td>{:.1}</td></tr>"#,
            esc(&s.meta.source),
            s.meta.index,
            match s.view {
                ScanView::SingleView => "single",
                ScanView::MultiView => "multi-view",
            },
            esc(s.scene.as_deref().unwrap_or("")),
            s.points,
            s.rows,
            s.trunks.len(),
            mm(s.mean_fitting_error_m()),
            s.meta.read_s * 1e3,
            s.meta.extract_s * 1e3
        );
    }
    for f in &report.failures {
        let _ = write!(
            o,
            r#"<tr class="fail"><td></td><td class="l">{}</td><td>{}</td><td class="l err" colspan="8">failed: {}</td></tr>"#,
            esc(&f.source),
            f.index.map(|i| i.to_string()).unwrap_or_else(|| "–".into()),
            esc(&f.error)
        );
    }
    o.push_str("</tbody></table></div>");
    if !report.scans.is_empty() {
        let _ = write!(
            o,
            r#"<h2>Maps</h2><p>Top-down view of each scan: the points of a trunk slice (at most {} per scan; its heights are under each map), trunks as circles at their radius (at least 3 px) where they were measured at breast height (else at their bottom), coloured by |e<sub>k</sub>| and labelled with their id in the trunk table. The slice is taken above a ground model of the scan, around breast height (for a single scan whose ground could not be modelled, in the sensor frame); on a single scan's map the triangle is the sensor.</p>"#,
            super::MAP_POINTS
        );
        o.push_str(&svg::legend_html());
        o.push_str(r#"<div class="figs maps">"#);
        for (i, s) in report.scans.iter().enumerate() {
            figure(
                &mut o,
                &svg::scan_map(s),
                &format!(
                    "#{i} {} scan {}: {} trunks, mean e<sub>k</sub> {} mm; points {}",
                    esc(&s.meta.source),
                    s.meta.index,
                    s.trunks.len(),
                    mm(s.mean_fitting_error_m()),
                    s.map.slice.describe()
                ),
            );
        }
        o.push_str("</div>");
    }
    o.push_str(r#"<h2>Trunks</h2><p>Coordinates in the input files' frame, metres; range is horizontal, from the sensor (the origin, for a multi-view cloud) to the axis midpoint; tilt from vertical; DBH and its arc coverage where the ground was found under the trunk and the trunk reaches breast height.</p><div class="tw"><table><thead><tr><th>scan #</th><th>id</th><th>bottom x</th><th>bottom y</th><th>bottom z</th><th>radius, mm</th><th>length, m</th><th>tilt, °</th><th>range, m</th><th class="l">label</th><th>points</th><th>e<sub>k</sub>, mm</th><th>DBH, cm</th><th>DBH arc, °</th><th>radius err, mm</th><th>position err, mm</th><th>axis err, °</th></tr></thead><tbody>"#);
    for (i, s) in report.scans.iter().enumerate() {
        for t in &s.trunks {
            let e = t.truth;
            let _ = write!(
                o,
                r#"<tr><td>{i}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{:.1}</td><td>{:.2}</td><td>{:.1}</td><td>{:.2}</td><td class="l">{}</td><td>{}</td><td>{:.2}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>"#,
                t.id,
                t.bottom_m[0],
                t.bottom_m[1],
                t.bottom_m[2],
                t.radius_m * 1e3,
                t.length_m,
                t.tilt_deg,
                t.range_m,
                t.label,
                t.points,
                t.fitting_error_m * 1e3,
                num(t.dbh_m.map(|d| d * 100.0), 1),
                num(t.dbh_arc_coverage_deg, 0),
                mm(e.map(|e| e.radius_error_m)),
                mm(e.map(|e| e.position_error_m)),
                num(e.map(|e| e.axis_error_deg), 2)
            );
        }
    }
    o.push_str("</tbody></table></div></body></html>\n");
    o.flush();
    o.err.map_or(Ok(()), Err)
}
