//! The `--csv` output: one row per trunk, with its scan and, with truth, its errors.

use super::Report;
use std::io::Write;

/// Column names of [`write()`].
pub const HEADER: [&str; 22] = [
    "source",
    "scan",
    "scene",
    "id",
    "bottom_x",
    "bottom_y",
    "bottom_z",
    "top_x",
    "top_y",
    "top_z",
    "direction_x",
    "direction_y",
    "direction_z",
    "radius",
    "length",
    "range",
    "label",
    "points",
    "fitting_error",
    "radius_error",
    "position_error",
    "axis_error_deg",
];

/// Writes every trunk of `report` as CSV (metres unless the column says otherwise;
/// truth columns empty without a match).
pub fn write(w: &mut dyn Write, report: &Report) -> std::io::Result<()> {
    let mut c = csv::Writer::from_writer(w);
    c.write_record(HEADER)?;
    let f = |v: f64| format!("{v:.6}");
    for s in &report.scans {
        for t in &s.trunks {
            let e = t.truth;
            let opt = |v: Option<f64>| v.map(f).unwrap_or_default();
            c.write_record([
                s.meta.source.clone(),
                s.meta.index.to_string(),
                s.scene.clone().unwrap_or_default(),
                t.id.to_string(),
                f(t.bottom_m[0]),
                f(t.bottom_m[1]),
                f(t.bottom_m[2]),
                f(t.top_m[0]),
                f(t.top_m[1]),
                f(t.top_m[2]),
                f(t.direction[0]),
                f(t.direction[1]),
                f(t.direction[2]),
                f(t.radius_m),
                f(t.length_m),
                f(t.range_m),
                t.label.clone(),
                t.points.to_string(),
                f(t.fitting_error_m),
                opt(e.map(|e| e.radius_error_m)),
                opt(e.map(|e| e.position_error_m)),
                opt(e.map(|e| e.axis_error_deg)),
            ])?;
        }
    }
    c.flush()
}
