//! Fitting-error reports over sets of scans (Song et al. §VI).
//!
//! The paper evaluates its landmarks over 100 scans: 2103 trunks, mean fitting error
//! e_k (eq. 13) 6.27 mm, 88.96 % of |e_k| below 5 mm. This module reproduces that table
//! and more, streaming: each scan is read, extracted and reduced to a small
//! [`ScanSummary`] (its trunks, counts, and at most [`MAP_POINTS`] decimated points for
//! the figures) before the next one is read, so memory does not grow with the set.
//!
//! - [`source`]: inputs (files, folders) → scan sources yielding one scan at a time;
//! - [`summarize_scan`]: one extraction → [`ScanSummary`], with the truth comparison when
//!   the scan has a `*.truth.json` sidecar ([`crate::eval`]);
//! - [`stats`]: aggregation per set and per scene kind ([`SetSummary`]);
//! - [`run()`]: the parallel, streaming batch run over files and folders;
//! - [`trunks_csv`]: one CSV row per trunk;
//! - [`svg`] and [`html`]: the figures (inline SVG) and the self-contained HTML page;
//! - [`Report`]: everything, serialisable as the `--json` document.
//!
//! # Reproducing the §VI table
//! `scripts/make_dataset.sh DIR 100` simulates 100 nodding scans (normal, cluttered and
//! sloped scenes in turn, seeds 1..), each with its truth sidecar; then
//! `trunkline report DIR -o report.html --json report.json --csv trunks.csv`.
//!
//! # Examples
//! ```
//! use trunkline_report::{summarize_scan, Report, ScanMeta};
//! use trunkline_core::scan::{NoddingSensor, Sensor};
//! use trunkline_sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};
//! let scene = generate_scene(SceneKind::Normal, 3);
//! let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
//! let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
//! let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), 3).unwrap();
//! let ex = trunkline_core::trunk::extract(&sim.scan, &Default::default()).unwrap();
//! let meta = ScanMeta { source: "sim".into(), index: 0, read_s: 0.0, extract_s: 0.1 };
//! let stems = trunkline_core::stems::StemParams::default();
//! let summary = summarize_scan(meta, &sim.scan, &ex, Some(&sim.truth), &stems);
//! let report = Report::new(vec![summary], Vec::new(), 0.1);
//! assert_eq!(report.set.trunks, ex.trunks.len());
//! let html = trunkline_report::html::render(&report);
//! assert!(html.starts_with("<!DOCTYPE html>"));
//! ```

#![deny(missing_docs, unreachable_pub)]

pub mod dbh;
pub mod html;
mod map;
mod multiview;
mod plot;
pub mod run;
pub mod source;
pub mod stats;
pub mod svg;
pub mod trunks_csv;

pub(crate) use trunkline_core::{geometry, params, scan, trunk, Error, Result};
pub(crate) use trunkline_io as io;
pub(crate) use trunkline_sim as sim;
pub(crate) use trunkline_sim::eval;

pub use map::{
    map_of_scan, MapSample, MapSlice, PointSample, MAP_POINTS, MAP_SLICE_MAX_Z_M, MAP_SLICE_MIN_Z_M,
};
pub(crate) use map::{sample, slice_map};
pub use multiview::{summarize_plot, PLOT_MAP_HALF_M};
pub use run::{run, Progress};
pub use source::{collect_inputs, open_source, InputProblem, ScanItem, ScanSource};
pub use stats::{SetSummary, TruthTotals};

use crate::eval::{detectable_any_point, detectable_usable_rows, evaluate_detectable};
use crate::scan::Scan;
use crate::sim::Truth;
use crate::trunk::Extraction;
use serde::Serialize;
use trunkline_core::stems::StemParams;
use trunkline_io::landmarks::TrunkRecord;

/// Decimated points kept for the side view (of one scan only).
pub const SIDE_POINTS: usize = 8000;
/// |e_k| threshold of the paper's share, metres.
pub const GOOD_FIT_M: f64 = 0.005;

/// Where a scan came from and how long it took.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScanMeta {
    /// Input path as given (or as found in a folder); `FILE:TOPIC` for MCAP scans.
    pub source: String,
    /// Scan index within the source (0 for LAS/LAZ; message index for MCAP).
    pub index: usize,
    /// Time to read (decode) the scan, seconds.
    pub read_s: f64,
    /// Time to extract the trunks, seconds.
    pub extract_s: f64,
}

/// One trunk as reported: the trunk record every output shares
/// ([`trunkline_io::landmarks::TrunkRecord`], coordinates in the input file's frame) and,
/// with truth, its errors. Derefs to the record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrunkSummary {
    /// The trunk record.
    #[serde(flatten)]
    pub record: TrunkRecord,
    /// Against the truth, when the scan has some and the trunk matched a tree.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth: Option<TrunkTruthError>,
}

impl std::ops::Deref for TrunkSummary {
    type Target = TrunkRecord;
    fn deref(&self) -> &TrunkRecord {
        &self.record
    }
}

/// Errors of one matched trunk against its true tree ([`crate::eval::TrunkMatch`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrunkTruthError {
    /// Tree id in the truth sidecar.
    pub tree: u32,
    /// Extracted minus true radius, metres.
    pub radius_error_m: f64,
    /// Axis-midpoint distance to the true axis, metres.
    pub position_error_m: f64,
    /// Angle to the true axis, degrees.
    pub axis_error_deg: f64,
}

/// Truth counts of one scan (two definitions of a detectable tree).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct ScanTruth {
    /// Scene kind of the simulation (`normal`, `cluttered`, `sloped`).
    #[serde(skip)]
    pub scene_kind: Option<&'static str>,
    /// Trees hit on ≥ 12 rows with ≥ 3 points each (the main definition).
    pub detectable: usize,
    /// Of those, matched by a trunk.
    pub detected: usize,
    /// Trees hit on ≥ 12 rows by any point.
    pub detectable_any: usize,
    /// Of those, matched by a trunk.
    pub detected_any: usize,
    /// Trunks matched to some tree.
    pub matched_trunks: usize,
}

/// How a scan's trunks were found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScanView {
    /// One viewpoint: the rows of the scan (recorded or virtual), the paper's pipeline.
    SingleView,
    /// A registered plot or a merged submap: the stem pipeline on the ground model.
    MultiView,
}

/// One scan reduced to what the report needs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScanSummary {
    /// Source, index, timings.
    #[serde(flatten)]
    pub meta: ScanMeta,
    /// Scan time, seconds, if known.
    pub timestamp_s: Option<f64>,
    /// Scan origin in file coordinates, metres (for a multi-view cloud, the origin its
    /// points were taken relative to, not a sensor).
    pub origin_m: [f64; 3],
    /// Single scan or multi-view cloud.
    pub view: ScanView,
    /// Points in the scan.
    pub points: u64,
    /// Rows in the scan.
    pub rows: u64,
    /// Scene kind from the truth sidecar, if any.
    pub scene: Option<String>,
    /// The trunks, nearest first.
    pub trunks: Vec<TrunkSummary>,
    /// Per-stage counts and timings of the extraction.
    pub stats: crate::trunk::Stats,
    /// Truth comparison, when the scan has a sidecar.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth: Option<ScanTruth>,
    /// Map points (a height slice, decimated).
    #[serde(skip)]
    pub map: MapSample,
    /// Side-view points (all heights, decimated); only kept for the scan shown.
    #[serde(skip)]
    pub side: PointSample,
}

impl ScanSummary {
    /// Mean e_k over the scan's trunks, metres (`None` without trunks).
    pub fn mean_fitting_error_m(&self) -> Option<f64> {
        let n = self.trunks.len();
        (n > 0).then(|| self.trunks.iter().map(|t| t.fitting_error_m).sum::<f64>() / n as f64)
    }
}

/// A scan (or a whole input) that could not be processed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScanFailure {
    /// Input path.
    pub source: String,
    /// Scan index within the source, if the failure concerns one scan of it.
    pub index: Option<usize>,
    /// The error, one line.
    pub error: String,
}

/// Reduces one extraction to its summary: trunk records in file coordinates, decimated
/// points, a map slice (see [`map_of_scan`]), and, with `truth`, the matches of
/// [`crate::eval`].
pub fn summarize_scan(
    meta: ScanMeta,
    scan: &Scan,
    ex: &Extraction,
    truth: Option<&Truth>,
    stems: &StemParams,
) -> ScanSummary {
    let mut trunks: Vec<TrunkSummary> = ex
        .trunks
        .iter()
        .map(|t| TrunkSummary {
            record: TrunkRecord::new(t, scan.origin_m),
            truth: None,
        })
        .collect();
    let truth = truth.map(|truth| {
        let any = detectable_any_point(truth);
        let usable = detectable_usable_rows(scan, truth);
        let e_any = evaluate_detectable(&ex.trunks, truth, &any);
        let e = evaluate_detectable(&ex.trunks, truth, &usable);
        for m in &e.matches {
            trunks[m.trunk].truth = Some(TrunkTruthError {
                tree: m.tree,
                radius_error_m: m.radius_error_m,
                position_error_m: m.position_error_m,
                axis_error_deg: m.axis_error_rad.to_degrees(),
            });
        }
        ScanTruth {
            scene_kind: Some(truth.scene_kind.name()),
            detectable: e.detectable,
            detected: e.detected,
            detectable_any: e_any.detectable,
            detected_any: e_any.detected,
            matched_trunks: e.matched_trunks,
        }
    });
    let map = map_of_scan(scan, stems);
    let side = sample(scan.points(), scan.point_count(), SIDE_POINTS);
    ScanSummary {
        meta,
        timestamp_s: scan.timestamp_s,
        origin_m: scan.origin_m,
        view: ScanView::SingleView,
        points: ex.stats.points,
        rows: ex.stats.rows,
        scene: truth.and_then(|t| t.scene_kind).map(str::to_string),
        trunks,
        stats: ex.stats,
        truth,
        map,
        side,
    }
}

/// Order of preference for the side view: most trunks, then first source and index.
pub fn side_view_key(s: &ScanSummary) -> (std::cmp::Reverse<usize>, &str, usize) {
    (
        std::cmp::Reverse(s.trunks.len()),
        s.meta.source.as_str(),
        s.meta.index,
    )
}

/// A whole report: the set's numbers, per-scene-kind groups, per-scan summaries and the
/// failures. Serialises as the `--json` document.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Version of the document and its trunk records
    /// ([`trunkline_io::landmarks::SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// trunkline version that made it.
    pub version: &'static str,
    /// Over every scan.
    pub set: SetSummary,
    /// Per scene kind (from truth sidecars), when there is more than one kind.
    pub groups: Vec<SetSummary>,
    /// Per scan, in input order.
    pub scans: Vec<ScanSummary>,
    /// What failed, in input order.
    pub failures: Vec<ScanFailure>,
    /// Index into `scans` of the scan drawn in the side view.
    #[serde(skip)]
    pub side_view: Option<usize>,
}

impl Report {
    /// Builds the report from the scans' summaries (any order: they are sorted by source
    /// and index) and failures; `wall_s` is the run's wall time. The side view shows the
    /// scan with the most trunks (first in order on ties, [`side_view_key`]); only it
    /// keeps its side sample.
    pub fn new(mut scans: Vec<ScanSummary>, mut failures: Vec<ScanFailure>, wall_s: f64) -> Self {
        scans.sort_by(|a, b| {
            (a.meta.source.as_str(), a.meta.index).cmp(&(b.meta.source.as_str(), b.meta.index))
        });
        failures.sort_by(|a, b| (a.source.as_str(), a.index).cmp(&(b.source.as_str(), b.index)));
        let side_view = scans
            .iter()
            .enumerate()
            .min_by(|(_, a), (_, b)| side_view_key(a).cmp(&side_view_key(b)))
            .map(|(i, _)| i);
        for (i, s) in scans.iter_mut().enumerate() {
            if Some(i) != side_view {
                s.side = PointSample::default();
            }
        }
        let set = SetSummary::over("all", scans.iter(), failures.len(), wall_s);
        let mut kinds: Vec<&str> = scans.iter().filter_map(|s| s.scene.as_deref()).collect();
        kinds.sort_unstable();
        kinds.dedup();
        let groups = if kinds.len() > 1 {
            kinds
                .iter()
                .map(|k| {
                    let of_kind = scans.iter().filter(|s| s.scene.as_deref() == Some(*k));
                    SetSummary::over(k, of_kind, 0, f64::NAN)
                })
                .collect()
        } else {
            Vec::new()
        };
        Report {
            schema_version: trunkline_io::landmarks::SCHEMA_VERSION,
            version: env!("CARGO_PKG_VERSION"),
            set,
            groups,
            scans,
            failures,
            side_view,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::{Point, RowSource, ScanBuilder};

    #[test]
    fn a_scan_map_is_a_slice_above_its_ground_or_in_the_sensor_frame_without_one() {
        // Ground z = -1 + 0.3 x (sensor 1 m up), and one point per column 1.3 m above it
        // and 2.5 m above it: the map keeps the first (breast height ± 0.5 m) only.
        let mut b = ScanBuilder::new();
        for i in 0..200u32 {
            for j in 0..40u32 {
                let (x, y) = (i as f32 * 0.05 - 5.0, j as f32 * 0.1 - 2.0);
                let g = -1.0 + 0.3 * x;
                b.push(Point::new(x, y, g, i, 3 * j)).unwrap();
                if j % 8 == 0 {
                    b.push(Point::new(x, y, g + 1.3, i, 3 * j + 1)).unwrap();
                    b.push(Point::new(x, y, g + 2.5, i, 3 * j + 2)).unwrap();
                }
            }
        }
        let scan = b.finish(RowSource::Real);
        let p = StemParams::default();
        let map = map_of_scan(&scan, &p);
        assert!(map.slice.above_ground);
        assert_eq!((map.slice.min_m, map.slice.max_m), (0.8, 1.8));
        assert_eq!(map.of, 200 * 5);
        // No point: the sensor-frame slice, empty.
        let map = map_of_scan(&ScanBuilder::new().finish(RowSource::Real), &p);
        assert_eq!(map.slice, MapSlice::default());
        assert_eq!(map.of, 0);
    }
}
