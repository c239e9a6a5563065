//! The `--csv` output: one row per trunk, the columns of `trunkline extract --format csv`
//! (one trunk record for both), then the scene kind and, with truth, the trunk's errors.

use super::Report;
use std::io::Write;
use trunkline_io::landmarks::{csv_row, CSV_HEADER};

/// Columns after [`CSV_HEADER`]'s: the scene kind and the errors against the truth.
pub const TRUTH_COLUMNS: [&str; 4] = [
    "scene",
    "radius_error_m",
    "position_error_m",
    "axis_error_deg",
];

/// The header of [`write()`]: [`CSV_HEADER`] then [`TRUTH_COLUMNS`].
pub fn header() -> impl Iterator<Item = &'static str> {
    CSV_HEADER.into_iter().chain(TRUTH_COLUMNS)
}

/// Writes every trunk of `report` as CSV (metres unless the column says otherwise;
/// truth columns empty without a match).
pub fn write(w: &mut dyn Write, report: &Report) -> std::io::Result<()> {
    let mut c = csv::Writer::from_writer(w);
    c.write_record(header())?;
    let f = |v: f64| format!("{v:.6}");
    for s in &report.scans {
        for t in &s.trunks {
            let e = t.truth;
            let opt = |v: Option<f64>| v.map(f).unwrap_or_default();
            let mut row = csv_row(&s.meta.source, s.meta.index, s.timestamp_s, t);
            row.extend([
                s.scene.clone().unwrap_or_default(),
                opt(e.map(|e| e.radius_error_m)),
                opt(e.map(|e| e.position_error_m)),
                opt(e.map(|e| e.axis_error_deg)),
            ]);
            c.write_record(row)?;
        }
    }
    c.flush()
}
