//! Multi-view clouds (registered TLS plots, merged SLAM submaps) in a report: the stem
//! pipeline's run reduced to a [`ScanSummary`] like a single scan's, with its map slice
//! taken above the ground model (a stem map at breast height) rather than in a sensor
//! frame the cloud does not have.

use super::SIDE_POINTS;
use super::{slice_map, MapSlice, PointSample, ScanMeta, ScanSummary, ScanView, TrunkSummary};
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
    // Read with its points kept (`read_band`'s `keep_points`); without them, the map
    // and the side view are empty.
    let cloud = band.kept_cloud();
    let points = || cloud.into_iter().flat_map(|c| c.points());
    let e = cloud.map_or([f64::NAN; 4], |c| c.extent_m());
    let center_m = if e.iter().all(|v| v.is_finite()) {
        [(e[0] + e[2]) / 2.0, (e[1] + e[3]) / 2.0]
    } else {
        [0.0; 2]
    };
    let dtm = &run.dtm;
    let map = slice_map(
        points,
        |q| q[2] - dtm.height_at(q[0], q[1]),
        MapSlice::around_breast_height(breast_height_m),
        center_m,
    );
    let kept = cloud.map_or(0, |c| c.kept()) as usize;
    let side = PointSample {
        points: points()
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
