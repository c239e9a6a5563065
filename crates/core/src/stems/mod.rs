//! Stems of clouds without a single viewpoint (registered TLS plots, SLAM submaps):
//! ground, slices, stacking, DBH — the approach shared by 3DFin, TreeLS and other TLS
//! inventory tools, giving the row pipeline's [`Trunk`] records (with a [`Dbh`]).
//!
//! 1. [`ground`]: a grid DTM (progressive morphological filter), heights above it.
//! 2. [`slices`]: slices above the ground, DBSCAN per slice, a robust circle per cluster.
//! 3. [`stack`]: circles chained upwards into stems; one axis each; radii re-fitted.
//! 4. [`dbh`]: diameter at breast height from a band of circles, with quality flags.
//!
//! [`detect`] decides whether a cloud needs this pipeline (the occlusion test).
//!
//! # Examples
//! ```
//! use trunkline_core::stems::{extract_stems, StemParams};
//! // A flat floor and one stem of radius 0.15 m seen from all sides.
//! let mut pts = Vec::new();
//! for i in 0..60 { for j in 0..60 { pts.push([i as f64 * 0.1, j as f64 * 0.1, 0.0]); } }
//! for k in 0..6000 {
//!     let a = k as f64 * 0.61;
//!     pts.push([3.0 + 0.15 * a.cos(), 3.0 + 0.15 * a.sin(), k as f64 * 0.001]);
//! }
//! let run = extract_stems(&pts, &StemParams::default()).unwrap();
//! assert_eq!(run.extraction.trunks.len(), 1);
//! let dbh = run.extraction.trunks[0].dbh.as_ref().unwrap();
//! assert!((dbh.diameter_m - 0.30).abs() < 0.005);
//! ```

pub mod band;
mod band_blocks;
mod band_cloud;
mod cells;
pub mod dbh;
pub mod detect;
pub mod dtm;
pub mod ground;
pub mod height_band;
mod morphology;
pub mod params;
mod quantum;
pub mod slices;
pub mod spill;
mod spill_read;
mod spill_store;
pub mod stack;
pub mod tiles;

pub use band::{BandCloud, BandCollector, Quantum};
pub use dbh::{measure_dbh, Dbh};
pub use detect::{detect_multiview, detect_multiview_from, ViewEvidence};
pub use dtm::{heights_above, Dtm, GroundRing};
pub use ground::{build_dtm, build_dtm_from};
pub use height_band::HeightBand;
pub use params::{StemParams, ViewMode};
pub use slices::{slice_circles, SliceCircle, SliceCounts};
pub use spill::{MemoryStore, SpillStore};
pub use stack::{chain_circles, fit_stem, join_chains, Stem};
pub use tiles::{extract_stems_tiled, TileProgress};

use crate::trunk::integrate::fitting_error_m;
use crate::trunk::{Extraction, Label, Stats, Trunk};
use crate::Result;
use std::time::Instant;

/// Counts and timings of a stem run.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct StemStats {
    /// The slice stage.
    pub slices: SliceCounts,
    /// Chains of at least two circles before joining.
    pub chains: u64,
    /// Stems kept.
    pub stems: u64,
    /// Ground model, seconds.
    pub ground_s: f64,
    /// Slices and circles, seconds.
    pub slices_s: f64,
    /// Stacking and DBH, seconds.
    pub stack_s: f64,
}

/// Result of [`extract_stems`].
#[derive(Debug, Clone, PartialEq)]
pub struct StemRun {
    /// Trunks (nearest the origin first), each with its DBH; `sections` is empty.
    pub extraction: Extraction,
    /// The ground model.
    pub dtm: Dtm,
    /// The slice circles; each trunk's `section_ids` index its circles here.
    pub circles: Vec<SliceCircle>,
    /// Counts and timings.
    pub stats: StemStats,
}

/// Runs the stem pipeline on `points` (metres, Z up, relative to the scan origin).
///
/// Errors: invalid parameters, no finite point, a grid too large for one tile.
pub fn extract_stems(points: &[[f64; 3]], params: &StemParams) -> Result<StemRun> {
    params.validate()?;
    let t0 = Instant::now();
    let dtm = build_dtm(points, params)?;
    let heights = heights_above(points, &dtm);
    let ground_s = t0.elapsed().as_secs_f64();
    let mut part = stems_in(points, &heights, &dtm, params);
    part.stats.ground_s = ground_s;
    Ok(finish_run(
        part.trunks,
        dtm,
        part.stats,
        points.len() as u64,
    ))
}

/// A trunk found in a piece of a cloud and the slice circles it was stacked from (its
/// `section_ids` index them).
pub(crate) type TrunkCircles = (Trunk, Vec<SliceCircle>);

/// Trunks found in one piece of a cloud (not yet ordered or numbered), with the
/// counts and timings of its slice and stacking stages.
pub(crate) struct StemPart {
    pub(crate) trunks: Vec<TrunkCircles>,
    pub(crate) stats: StemStats,
}

/// Whether a trunk at breast-height position `position_m` with radius `radius_m`
/// stands where one of `kept` does: one stem per place.
pub(crate) fn stands_at_kept(
    kept: &[TrunkCircles],
    position_m: &crate::geometry::Vec3,
    radius_m: f64,
) -> bool {
    kept.iter().any(|(t, _)| {
        t.dbh.as_ref().is_some_and(|d| {
            (d.position_m - position_m).xy().norm() < (t.radius_m + radius_m).max(0.1)
        })
    })
}

/// Slices, stacking and DBH on `points` with their `heights` above `dtm`.
pub(crate) fn stems_in(
    points: &[[f64; 3]],
    heights: &[f64],
    dtm: &Dtm,
    params: &StemParams,
) -> StemPart {
    let t1 = Instant::now();
    let (circles, slice_counts) = slice_circles(points, heights, params);
    let slices_s = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let chains = chain_circles(&circles, params);
    let n_chains = chains.iter().filter(|c| c.len() >= 2).count() as u64;
    let joined = join_chains(chains, &circles, params);
    let mut stems: Vec<Stem> = joined
        .into_iter()
        .filter_map(|(c, n)| fit_stem(c, n, &circles, params))
        .collect();
    stems.sort_by_key(|s| std::cmp::Reverse(s.circles.len()));
    let mut trunks: Vec<TrunkCircles> = Vec::new();
    for s in &stems {
        let dbh = measure_dbh(s, &circles, dtm, params);
        // One stem per place: a shorter duplicate at the same breast-height position
        // (a branch stub chained beside the stem) is dropped.
        if stands_at_kept(&trunks, &dbh.position_m, s.radius_m) {
            continue;
        }
        let found = accepted_trunk(s, &circles, dbh, params)
            .map(|t| (t, s.circles.clone()))
            .or_else(|| straight_lower_part(s, &circles, dtm, params));
        if let Some((mut t, used)) = found {
            // The trunk takes its own circles along: tiles are merged later.
            let own: Vec<SliceCircle> = used.iter().map(|&k| circles[k].clone()).collect();
            t.section_ids = (0..own.len() as u32).collect();
            trunks.push((t, own));
        }
    }
    let stats = StemStats {
        slices: slice_counts,
        chains: n_chains,
        slices_s,
        stack_s: t2.elapsed().as_secs_f64(),
        ..StemStats::default()
    };
    StemPart { trunks, stats }
}

/// The trunk of stem `s` with its DBH, if one line follows it (e_k within
/// `max_fitting_error_m`) and it reaches breast height (trees are tallied once they
/// reach it, IUFRO).
fn accepted_trunk(
    s: &Stem,
    circles: &[SliceCircle],
    dbh: Dbh,
    params: &StemParams,
) -> Option<Trunk> {
    let ground_z_m = dbh.ground_z_m;
    let t = stem_trunk(s, circles, dbh)?;
    (t.fitting_error_m.abs() <= params.max_fitting_error_m
        && t.top_m.z >= ground_z_m + params.breast_height_m)
        .then_some(t)
}

/// A stem one line does not follow (a trunk bent or forked above breast height): its
/// longest lower part that one line does, cut from the top a circle at a time, with its
/// circles; `None` when no part reaching breast height with half the stem's circles or
/// more (and `min_stem_circles`) does: cut further, what is left is no longer a bent
/// trunk's lower part but any run of circles that happens to fit.
fn straight_lower_part(
    s: &Stem,
    circles: &[SliceCircle],
    dtm: &Dtm,
    params: &StemParams,
) -> Option<(Trunk, Vec<usize>)> {
    let shortest = (params.min_stem_circles as usize).max(s.circles.len().div_ceil(2));
    (shortest..s.circles.len()).rev().find_map(|k| {
        let part = fit_stem(s.circles[..k].to_vec(), s.chains, circles, params)?;
        let dbh = measure_dbh(&part, circles, dtm, params);
        accepted_trunk(&part, circles, dbh, params).map(|t| (t, part.circles))
    })
}

/// Orders the trunks (nearest the origin first), numbers them, gathers their circles
/// (each trunk's `section_ids` then index [`StemRun::circles`]) and the run.
pub(crate) fn finish_run(
    mut found: Vec<TrunkCircles>,
    dtm: Dtm,
    mut stats: StemStats,
    points: u64,
) -> StemRun {
    let t = Instant::now();
    found.sort_by(|(a, _), (b, _)| {
        let da = a.dbh.as_ref().map_or(0.0, |d| d.position_m.xy().norm());
        let db = b.dbh.as_ref().map_or(0.0, |d| d.position_m.xy().norm());
        da.total_cmp(&db)
    });
    let mut circles = Vec::new();
    let mut trunks = Vec::with_capacity(found.len());
    for (i, (mut t, own)) in found.into_iter().enumerate() {
        t.id = i as u32;
        t.section_ids = (circles.len() as u32..(circles.len() + own.len()) as u32).collect();
        circles.extend(own);
        trunks.push(t);
    }
    stats.stack_s += t.elapsed().as_secs_f64();
    stats.stems = trunks.len() as u64;
    let mut ex_stats = Stats {
        points,
        trunks: trunks.len() as u64,
        circles_valid: stats.slices.circles,
        clusters: stats.slices.clusters,
        ..Stats::default()
    };
    ex_stats.timings.segment_assemble_s = stats.ground_s;
    ex_stats.timings.circle_axis_s = stats.slices_s;
    ex_stats.timings.cluster_integrate_s = stats.stack_s;
    StemRun {
        extraction: Extraction {
            trunks,
            sections: Vec::new(),
            stats: ex_stats,
        },
        dtm,
        circles,
        stats,
    }
}

/// The [`Trunk`] record of a stem: axis between its lowest and highest inlier, radius
/// the median re-fitted radius, e_k over its inliers as in the row pipeline (eq. 13 of
/// Song, Sun & Iagnemma).
fn stem_trunk(s: &Stem, circles: &[SliceCircle], dbh: Dbh) -> Option<Trunk> {
    let pts: Vec<[f32; 3]> = s
        .circles
        .iter()
        .flat_map(|&k| circles[k].points.iter())
        .map(|q| [q[0] as f32, q[1] as f32, q[2] as f32])
        .collect();
    let (lo, hi) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
            (lo.min(q[2] as f64), hi.max(q[2] as f64))
        });
    let fitting_error_m = fitting_error_m(&s.axis, s.radius_m, pts.iter())?;
    Some(Trunk {
        id: 0,
        bottom_m: s.axis.at_height(lo)?,
        top_m: s.axis.at_height(hi)?,
        direction: s.axis.direction,
        radius_m: s.radius_m,
        fitting_error_m,
        label: if s.chains > 1 {
            Label::NonBranched
        } else {
            Label::Whole
        },
        sections: s.chains,
        circles: s.circles.len() as u32,
        points: pts.len() as u32,
        section_ids: s.circles.iter().map(|&k| k as u32).collect(),
        dbh: Some(dbh),
    })
}
