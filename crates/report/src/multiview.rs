//! Multi-view clouds (registered TLS plots, merged SLAM submaps) in a report: the stem
//! pipeline's run reduced to a [`ScanSummary`] like a single scan's, with its map slice
//! taken above the ground model (a stem map at breast height) rather than in a sensor
//! frame the cloud does not have.

use super::{MapSample, MapSlice, PointSample, ScanMeta, ScanSummary, ScanView, TrunkSummary};
use super::{MAP_POINTS, SIDE_POINTS};
use crate::io::multiview::BandRead;
use trunkline_core::stems::StemRun;
use trunkline_io::landmarks::TrunkRecord;

/// Half-height of a plot's map slice around breast height, metres: the map shows the
/// points from 0.5 m below to 0.5 m above breast height over the ground model, where the
/// stems are measured and the understorey is thin.
pub const PLOT_MAP_HALF_M: f64 = 0.5;

/// Reduces a stem run on the multi-view cloud `band` to its summary: trunk records in
/// file coordinates (each with its DBH), the map slice around `breast_height_m` above
/// the ground model, centred on the cloud, and a side sample of the kept points.
pub fn summarize_plot(
    meta: ScanMeta,
    band: &BandRead,
    run: &StemRun,
    breast_height_m: f64,
) -> ScanSummary {
    let origin_m = band.origin_m;
    let trunks: Vec<TrunkSummary> = run
        .extraction
        .trunks
        .iter()
        .map(|t| TrunkSummary {
            record: TrunkRecord::new(t, origin_m),
            truth: None,
        })
        .collect();
    let slice = MapSlice {
        min_m: breast_height_m - PLOT_MAP_HALF_M,
        max_m: breast_height_m + PLOT_MAP_HALF_M,
        above_ground: true,
    };
    let dtm = &run.dtm;
    let in_slice = |q: &[f64; 3]| {
        let h = q[2] - dtm.height_at(q[0], q[1]);
        h >= slice.min_m && h <= slice.max_m
    };
    let e = band.cloud.extent_m();
    let center_m = if e.iter().all(|v| v.is_finite()) {
        [(e[0] + e[2]) / 2.0, (e[1] + e[3]) / 2.0]
    } else {
        [0.0; 2]
    };
    let n = band.cloud.points().filter(in_slice).count();
    let step = n.div_ceil(MAP_POINTS).max(1);
    let cm = |v: f64| (v * 100.0).round().clamp(i16::MIN as f64, i16::MAX as f64) as i16;
    let map = MapSample {
        xy_cm: band
            .cloud
            .points()
            .filter(in_slice)
            .step_by(step)
            .map(|q| [cm(q[0] - center_m[0]), cm(q[1] - center_m[1])])
            .collect(),
        of: n as u64,
        center_m,
        slice,
    };
    let kept = band.cloud.kept() as usize;
    let side = PointSample {
        points: band
            .cloud
            .points()
            .step_by(kept.div_ceil(SIDE_POINTS).max(1))
            .map(|q| [q[0] as f32, q[1] as f32, q[2] as f32])
            .collect(),
        of: kept as u64,
    };
    ScanSummary {
        meta,
        timestamp_s: None,
        origin_m,
        view: ScanView::MultiView,
        points: run.extraction.stats.points,
        rows: 0,
        scene: None,
        trunks,
        stats: run.extraction.stats,
        truth: None,
        map,
        side,
    }
}
