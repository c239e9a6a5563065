//! Landmark output records: JSON documents and CSV rows (the landmark format).
//!
//! Coordinates are metres in the sensor frame, shifted back by the scan's origin so they
//! are in the input file's coordinates; `direction` is a unit vector pointing up.

use crate::scan::{GridChoice, Projection};
use crate::trunk::{Extraction, Stats, Trunk};
use serde::{Deserialize, Serialize};

/// Version of the trunk record and of the documents around it ([`SourceRecord`], the
/// report's JSON). Raised when a field changes meaning or goes away; new fields may be
/// added within a version. Documented field by field in `docs/outputs.md`.
pub const SCHEMA_VERSION: u32 = 2;

/// One trunk as written: the one record behind `extract`'s JSON and CSV, the report's
/// trunks and the landmark maps. Units are in the names; coordinates are metres in the
/// input file's frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrunkRecord {
    /// Index within the scan.
    pub id: u32,
    /// Axis point at the lowest point's height, metres.
    #[serde(alias = "bottom")]
    pub bottom_m: [f64; 3],
    /// Axis point at the highest point's height, metres.
    #[serde(alias = "top")]
    pub top_m: [f64; 3],
    /// Unit direction, up.
    pub direction: [f64; 3],
    /// Lean of the axis from vertical, degrees.
    #[serde(default)]
    pub tilt_deg: f64,
    /// Radius R_k, metres.
    #[serde(alias = "radius")]
    pub radius_m: f64,
    /// Axis length, bottom to top, metres.
    #[serde(default)]
    pub length_m: f64,
    /// Horizontal distance from the sensor origin to the axis midpoint, metres.
    #[serde(default)]
    pub range_m: f64,
    /// Fitting error e_k (eq. 13 of Song, Sun & Iagnemma), signed, metres.
    #[serde(alias = "fitting_error")]
    pub fitting_error_m: f64,
    /// WHOLE, NON_BRANCHED or BRANCHED.
    pub label: String,
    /// Sections merged.
    pub sections: u32,
    /// Valid circles.
    pub circles: u32,
    /// Points.
    pub points: u32,
    /// Diameter at breast height, metres (absent where none was measured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dbh_m: Option<f64>,
    /// Axis point at breast height, metres.
    #[serde(
        default,
        alias = "dbh_position",
        skip_serializing_if = "Option::is_none"
    )]
    pub dbh_position_m: Option<[f64; 3]>,
    /// Breast height above the ground used, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub breast_height_m: Option<f64>,
    /// Ground height at the stem (uphill side), metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_z_m: Option<f64>,
    /// Whether ground points were measured near the stem (else interpolated).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_seen: Option<bool>,
    /// Degrees of the breast-height circle with points (0–360).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dbh_arc_coverage_deg: Option<f64>,
    /// Slice circles that gave the DBH (0: none in the band, DBH from the stem radius).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dbh_circles: Option<u32>,
    /// Inlier points of the breast-height fit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dbh_points: Option<u32>,
    /// RMS residual of the breast-height fit, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dbh_residual_m: Option<f64>,
}

impl TrunkRecord {
    /// The record of `t` (sensor frame), shifted by `origin_m` into the file's frame.
    pub fn new(t: &Trunk, origin_m: [f64; 3]) -> Self {
        let shift =
            |v: &crate::geometry::Vec3| [v.x + origin_m[0], v.y + origin_m[1], v.z + origin_m[2]];
        let mid = (t.bottom_m + t.top_m) * 0.5;
        TrunkRecord {
            id: t.id,
            bottom_m: shift(&t.bottom_m),
            top_m: shift(&t.top_m),
            direction: [t.direction.x, t.direction.y, t.direction.z],
            tilt_deg: t.direction.z.abs().clamp(0.0, 1.0).acos().to_degrees(),
            radius_m: t.radius_m,
            length_m: t.length_m(),
            range_m: mid.xy().norm(),
            fitting_error_m: t.fitting_error_m,
            label: t.label.as_str().to_string(),
            sections: t.sections,
            circles: t.circles,
            points: t.points,
            dbh_m: t.dbh.as_ref().map(|d| d.diameter_m),
            dbh_position_m: t.dbh.as_ref().map(|d| shift(&d.position_m)),
            breast_height_m: t.dbh.as_ref().map(|d| d.height_m),
            ground_z_m: t.dbh.as_ref().map(|d| d.ground_z_m + origin_m[2]),
            ground_seen: t.dbh.as_ref().map(|d| d.ground_seen),
            dbh_arc_coverage_deg: t.dbh.as_ref().map(|d| d.arc_coverage_deg),
            dbh_circles: t.dbh.as_ref().map(|d| d.circles),
            dbh_points: t.dbh.as_ref().map(|d| d.points),
            dbh_residual_m: t.dbh.as_ref().map(|d| d.residual_m),
        }
    }
}

/// One scan as written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScanRecord {
    /// Scan index within the source (0 for LAS/LAZ).
    pub index: usize,
    /// Scan time, seconds, if known.
    pub timestamp_s: Option<f64>,
    /// Points in the scan.
    pub points: u64,
    /// Rows in the scan.
    pub rows: u64,
    /// Extraction wall time, seconds.
    pub elapsed_s: f64,
    /// The trunks.
    pub trunks: Vec<TrunkRecord>,
    /// Per-stage counts and timings.
    pub stats: Stats,
    /// The virtual-row grid, for clouds without rows (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub virtual_rows: Option<VirtualRowsRecord>,
    /// Why the result is doubtful, in words ([`scan_doubts`]; absent when none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// Reasons to doubt an extraction, from its counts: a scan with no point, every point
/// not finite, no trunk because every tree section was shorter than the height filter
/// (a thin slice of a plot, say, rather than a scan), or most trunks with a DBH standing
/// where no ground was measured (their breast height is then taken above an
/// interpolated ground).
pub fn scan_doubts(st: &Stats, trunks: &[Trunk]) -> Vec<String> {
    let mut out = Vec::new();
    let measured: Vec<bool> = trunks
        .iter()
        .filter_map(|t| t.dbh.as_ref().map(|d| d.ground_seen))
        .collect();
    let unseen = measured.iter().filter(|s| !**s).count();
    if unseen > 0 && 2 * unseen > measured.len() {
        out.push(format!(
            "{unseen} of {} trunks with a DBH stand where no ground was measured round \
             them: their breast height is taken above an interpolated ground (has the \
             ground been removed from the cloud?)",
            measured.len()
        ));
    }
    if st.points == 0 {
        out.push("the scan holds no point".to_string());
    } else if st.points_nonfinite == st.points {
        out.push(format!("all {} points are not finite", st.points));
    }
    if st.trunks == 0 && st.sections > 0 && st.sections_dropped_height == st.sections {
        out.push(format!(
            "no trunk: all {} tree sections were shorter than the section height filter \
             (section.min_height_m); is the cloud a thin slice rather than a scan?",
            st.sections
        ));
    }
    out
}

/// The virtual-row grid of an unorganised cloud as written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VirtualRowsRecord {
    /// `spinning` or `nodding`.
    pub projection: String,
    /// The projection was chosen from the cloud (not given).
    pub projection_from_cloud: bool,
    /// Row step, degrees.
    pub row_step_deg: f64,
    /// Column step, degrees.
    pub col_step_deg: f64,
    /// Share of the cloud's points kept, one per cell.
    pub kept_share: f64,
    /// Share of the kept points whose next column holds a return on the same surface.
    pub continuous_share: f64,
    /// Share of the rows in the grid's span that hold points.
    pub row_share: f64,
    /// Coherence of the grid, `kept_share × continuous_share × row_share` (1 for a
    /// perfect lattice).
    pub coherence: f64,
}

impl VirtualRowsRecord {
    /// The record of a grid choice.
    pub fn new(choice: &GridChoice) -> Self {
        let g = &choice.chosen.grid;
        VirtualRowsRecord {
            projection: match g.projection {
                Projection::Spinning => "spinning",
                Projection::Nodding => "nodding",
            }
            .to_string(),
            projection_from_cloud: choice.projection_from_cloud,
            row_step_deg: g.row_step_rad.to_degrees(),
            col_step_deg: g.col_step_rad.to_degrees(),
            kept_share: choice.chosen.coherence.kept_share,
            continuous_share: choice.chosen.coherence.continuous_share,
            row_share: choice.chosen.coherence.row_share,
            coherence: choice.chosen.coherence.score,
        }
    }
}

impl ScanRecord {
    /// The record of one extraction.
    pub fn new(
        index: usize,
        timestamp: Option<f64>,
        origin_m: [f64; 3],
        ex: &Extraction,
        elapsed_s: f64,
    ) -> Self {
        ScanRecord {
            index,
            timestamp_s: timestamp,
            points: ex.stats.points,
            rows: ex.stats.rows,
            elapsed_s,
            trunks: ex
                .trunks
                .iter()
                .map(|t| TrunkRecord::new(t, origin_m))
                .collect(),
            stats: ex.stats,
            virtual_rows: None,
            warnings: scan_doubts(&ex.stats, &ex.trunks),
        }
    }
}

/// One input file as written: the JSON document of `trunkline extract`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SourceRecord {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Input path as given.
    pub source: String,
    /// Its scans.
    pub scans: Vec<ScanRecord>,
}

/// CSV header matching [`csv_row`].
pub const CSV_HEADER: [&str; 32] = [
    "source",
    "scan",
    "timestamp_s",
    "id",
    "bottom_x_m",
    "bottom_y_m",
    "bottom_z_m",
    "top_x_m",
    "top_y_m",
    "top_z_m",
    "direction_x",
    "direction_y",
    "direction_z",
    "tilt_deg",
    "radius_m",
    "length_m",
    "range_m",
    "fitting_error_m",
    "label",
    "sections",
    "circles",
    "points",
    "dbh_m",
    "dbh_x_m",
    "dbh_y_m",
    "dbh_z_m",
    "ground_z_m",
    "ground_seen",
    "dbh_arc_coverage_deg",
    "dbh_circles",
    "dbh_points",
    "dbh_residual_m",
];

/// One CSV row for trunk `t` of scan `scan` (its index within the source) of `source`.
pub fn csv_row(
    source: &str,
    scan: usize,
    timestamp_s: Option<f64>,
    t: &TrunkRecord,
) -> Vec<String> {
    let f = |v: f64| format!("{v:.6}");
    vec![
        source.to_string(),
        scan.to_string(),
        timestamp_s.map(|t| format!("{t:.9}")).unwrap_or_default(),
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
        format!("{:.3}", t.tilt_deg),
        f(t.radius_m),
        f(t.length_m),
        f(t.range_m),
        f(t.fitting_error_m),
        t.label.clone(),
        t.sections.to_string(),
        t.circles.to_string(),
        t.points.to_string(),
        t.dbh_m.map(f).unwrap_or_default(),
        t.dbh_position_m.map(|p| f(p[0])).unwrap_or_default(),
        t.dbh_position_m.map(|p| f(p[1])).unwrap_or_default(),
        t.dbh_position_m.map(|p| f(p[2])).unwrap_or_default(),
        t.ground_z_m.map(f).unwrap_or_default(),
        t.ground_seen.map(|b| b.to_string()).unwrap_or_default(),
        t.dbh_arc_coverage_deg
            .map(|v| format!("{v:.1}"))
            .unwrap_or_default(),
        t.dbh_circles.map(|v| v.to_string()).unwrap_or_default(),
        t.dbh_points.map(|v| v.to_string()).unwrap_or_default(),
        t.dbh_residual_m.map(f).unwrap_or_default(),
    ]
}
