//! The streaming extractor: rows in, trunks out (docs/pipeline.md).
//!
//! `push_row` runs stages 1–2 on each row and hands the sections it closes to stages 3–4
//! (in parallel batches with rayon); `finish` fits the remaining sections and runs
//! stages 5–6.

use super::axis::{fit_section, SectionFit, SectionOutcome};
use super::cluster::cluster_sections;
use super::cross::{fit_cross_lines, CrossLines};
use super::dbh::measure_trunk_dbh;
use super::ground::GroundCollector;
use super::integrate::{integrate_cluster, Trunk};
use super::seam::{open_seam, row_wraps};
use super::section::{Section, SectionAssembler};
use super::segment::{segment_row_bridging, segment_row_paper, Segment};
pub use super::stats::{Extraction, StageTimings, Stats};
use crate::params::Params;
use crate::scan::{Row, Scan};
use crate::{Error, Result};
use rayon::prelude::*;
use std::time::Instant;

/// Closed sections fitted per parallel batch.
const BATCH: usize = 64;

/// Streaming trunk extractor.
#[derive(Debug)]
pub struct Extractor {
    params: Params,
    assembler: SectionAssembler,
    segments: Vec<Segment>,
    closed: Vec<Section>,
    fits: Vec<SectionFit>,
    stats: Stats,
    last_row: Option<u32>,
    ascending: Option<bool>,
    clean: Row,
    /// Highest column pushed so far (the beam count is learnt from it when not given).
    max_column: Option<u32>,
    /// Closed sections touching the highest column seen when they closed: whether that
    /// is the field-of-view edge is known only at the end of the scan.
    deferred: Vec<Section>,
    /// Steep points for the cross-line pass, when it is on.
    cross: Option<CrossLines>,
    /// Ground candidates for the trunks' DBH, when it is on.
    ground: Option<GroundCollector>,
    /// Rows that told whether they wrap round in azimuth: (wrap, do not).
    wrap_votes: (u32, u32),
    /// A row rotated to open its azimuth seam.
    seam_row: Row,
    /// The rows are virtual ([`Extractor::set_virtual_rows`]).
    virtual_rows: bool,
}

/// Rows asked whether they wrap round in azimuth: the scan is taken for a spinning
/// LiDAR's (full revolutions) from the first row where those that wrap outnumber those
/// that do not, so that its first rings already get the seam and bridging of one.
const WRAP_VOTES: u32 = 8;

impl Extractor {
    /// An extractor with validated parameters.
    pub fn new(params: Params) -> Result<Self> {
        params.validate()?;
        let cross = (params.cross.enabled && params.additions()).then(CrossLines::new);
        let ground = params
            .dbh
            .enabled
            .then(|| GroundCollector::new(&params.stems));
        Ok(Extractor {
            cross,
            ground,
            assembler: SectionAssembler::for_params(&params),
            params,
            segments: Vec::new(),
            closed: Vec::new(),
            fits: Vec::new(),
            stats: Stats::default(),
            last_row: None,
            ascending: None,
            clean: Row::default(),
            max_column: None,
            deferred: Vec::new(),
            wrap_votes: (0, 0),
            seam_row: Row::default(),
            virtual_rows: false,
        })
    }

    /// Tells the extractor how many beams a row has (columns `0..n`), so that segments
    /// cut by the field-of-view edges give no circle. [`extract`] sets it from the scan.
    ///
    /// Without it the extractor learns the count from the rows: a closed section whose
    /// segments end on the highest column seen so far waits for [`Extractor::finish`],
    /// when that column is known to be the edge or not; the others are fitted at once.
    /// Both ways give the same trunks.
    pub fn set_columns(&mut self, columns: Option<u32>) {
        self.assembler.set_columns(columns);
    }

    /// Tells the extractor that the rows are virtual (an unorganised cloud binned from
    /// its origin: `segment.bridge_missing_beams_virtual_rows` applies). Before the first
    /// row.
    pub fn set_virtual_rows(&mut self, virtual_rows: bool) {
        self.virtual_rows = virtual_rows;
    }

    /// Stages 1–2 on one row. Rows must come in one strictly monotonic order (either
    /// direction); points in ascending column order. Non-finite points are dropped and
    /// counted.
    pub fn push_row(&mut self, row: &Row) -> Result<()> {
        let t0 = Instant::now();
        if let Some(last) = self.last_row {
            let up = row.index > last;
            if row.index == last || self.ascending.is_some_and(|a| a != up) {
                return Err(Error::RowOrder {
                    last,
                    got: row.index,
                });
            }
            self.ascending = Some(up);
        }
        // One pass: column order and finiteness.
        let mut all_finite = true;
        let mut prev: Option<u32> = None;
        for p in &row.points {
            if prev.is_some_and(|c| p.column <= c) {
                return Err(Error::Input(format!(
                    "row {}: points must be in strictly ascending column order",
                    row.index
                )));
            }
            prev = Some(p.column);
            all_finite &= p.is_finite();
        }
        self.last_row = Some(row.index);
        if let Some(p) = row.points.last() {
            self.max_column = self.max_column.max(Some(p.column));
        }
        self.stats.rows += 1;
        self.stats.points += row.points.len() as u64;
        let row = if all_finite {
            row
        } else {
            self.clean.index = row.index;
            self.clean.points.clear();
            self.clean
                .points
                .extend(row.points.iter().filter(|p| p.is_finite()));
            self.stats.points_nonfinite += (row.points.len() - self.clean.points.len()) as u64;
            &self.clean
        };
        if let Some(cross) = &mut self.cross {
            cross.push_row(row);
        }
        if let Some(ground) = &mut self.ground {
            ground.push_row(row);
        }
        let (yes, no) = self.wrap_votes;
        if yes + no < WRAP_VOTES {
            let columns = self
                .assembler
                .columns()
                .or(self.max_column.map(|m| m.saturating_add(1)));
            match row_wraps(&row.points, columns) {
                Some(true) => self.wrap_votes.0 += 1,
                Some(false) => self.wrap_votes.1 += 1,
                None => {}
            }
            if self.wrap_votes.0 > self.wrap_votes.1 && !self.assembler.full_revolution() {
                self.assembler.set_full_revolution();
            }
        }
        let bridged = (self.params.segment)
            .bridged_beams(self.virtual_rows, self.assembler.full_revolution());
        let row = if self.params.additions()
            && self.assembler.full_revolution()
            && open_seam(
                &row.points,
                self.params.max_trunk_radius_m,
                bridged,
                &mut self.seam_row.points,
            ) {
            self.seam_row.index = row.index;
            &self.seam_row
        } else {
            row
        };
        self.segments.clear();
        if self.params.additions() {
            segment_row_bridging(
                &row.points,
                self.params.max_trunk_radius_m,
                bridged,
                &mut self.segments,
            );
        } else {
            segment_row_paper(
                &row.points,
                self.params.max_trunk_radius_m,
                &mut self.segments,
            );
        }
        self.assembler
            .push_row(row, &self.segments, &mut self.closed);
        self.stats.timings.segment_assemble_s += t0.elapsed().as_secs_f64();
        if self.closed.len() >= BATCH {
            self.fit_closed();
        }
        Ok(())
    }

    /// Stages 3–4 on the closed sections, in parallel.
    fn fit_closed(&mut self) {
        let t0 = Instant::now();
        let params = &self.params;
        let mut tall: Vec<Section> = std::mem::take(&mut self.closed);
        let full_revolution = self.assembler.full_revolution();
        if let (None, Some(max), false) =
            (self.assembler.columns(), self.max_column, full_revolution)
        {
            // Beam count unknown: a segment ending below the highest column seen is not
            // at the last edge (the assembler marked column 0 only); one ending on it may
            // be, which only the end of the scan tells.
            let (pending, now): (Vec<Section>, Vec<Section>) = tall
                .into_iter()
                .partition(|s| s.segments.iter().any(|g| g.last_column >= max));
            self.deferred.extend(pending);
            tall = now;
        }
        self.stats.sections_kept += tall.len() as u64;
        let outcomes: Vec<SectionOutcome> = tall
            .into_par_iter()
            .flat_map_iter(|s| fit_section(s, params))
            .collect();
        for o in outcomes {
            match o {
                SectionOutcome::Fitted(f) => {
                    let v = f.valid_circles() as u64;
                    self.stats.circles_valid += v;
                    self.stats.circles_invalid += f.circles.len() as u64 - v;
                    self.fits.push(f);
                }
                SectionOutcome::Rejected { valid, invalid, .. } => {
                    self.stats.sections_dropped_circles += 1;
                    self.stats.circles_valid += valid as u64;
                    self.stats.circles_invalid += invalid as u64;
                }
            }
        }
        self.stats.timings.circle_axis_s += t0.elapsed().as_secs_f64();
    }

    /// Closes the scan: fits the remaining sections, clusters and integrates.
    pub fn finish(mut self) -> Extraction {
        self.assembler.finish(&mut self.closed);
        if self.assembler.columns().is_none() {
            // The scan is complete: its highest column is the field-of-view edge.
            let columns = self.max_column.map(|m| m.saturating_add(1));
            self.assembler.set_columns(columns);
            self.closed.append(&mut self.deferred);
            if !self.assembler.full_revolution() {
                for s in &mut self.closed {
                    s.mark_fov_edges(columns);
                }
            }
        }
        self.fit_closed();
        if let Some(cross) = self.cross.take() {
            let t0 = Instant::now();
            let cross = fit_cross_lines(cross, &self.fits, &self.params);
            self.fits.extend(cross.fits);
            self.stats.cross = cross.counts;
            self.stats.timings.cross_s = t0.elapsed().as_secs_f64();
        }
        let t0 = Instant::now();
        let counts = self.assembler.counts();
        self.stats.segments = counts.segments;
        self.stats.segments_kept = counts.segments_kept;
        self.stats.sections = counts.sections;
        self.stats.sections_dropped_height = counts.sections_dropped_height;
        self.fits.sort_by_key(|f| f.id);
        let mut cluster_params = self.params.cluster.clone();
        if !self.params.additions() {
            // The paper's insertion rule 1 compares heights without a tolerance.
            cluster_params.above_tolerance_m = 0.0;
        }
        let clusters = cluster_sections(&self.fits, &cluster_params);
        let min_run_m = (self.params.additions()).then_some(self.params.section.min_height_m);
        let mut trunks: Vec<Trunk> = clusters
            .iter()
            .filter_map(|c| integrate_cluster(c, &self.fits, &self.params.integrate, min_run_m))
            .collect();
        if self.params.additions() {
            // Saplings, and clusters whose points lie farther from the cylinder on
            // average than it is thick: no trunk was fitted to them.
            let before = trunks.len();
            trunks.retain(|t| t.radius_m >= self.params.min_trunk_radius_m);
            self.stats.trunks_dropped_thin = (before - trunks.len()) as u64;
            let before = trunks.len();
            trunks.retain(|t| t.fitting_error_m.abs() <= t.radius_m);
            self.stats.trunks_dropped_misfit = (before - trunks.len()) as u64;
        }
        trunks.sort_by(|a, b| {
            a.bottom_m
                .xy()
                .norm()
                .total_cmp(&b.bottom_m.xy().norm())
                .then(a.bottom_m.z.total_cmp(&b.bottom_m.z))
        });
        for (i, t) in trunks.iter_mut().enumerate() {
            t.id = i as u32;
        }
        self.stats.clusters = clusters.len() as u64;
        self.stats.trunks = trunks.len() as u64;
        self.stats.timings.cluster_integrate_s = t0.elapsed().as_secs_f64();
        if let Some(ground) = &self.ground {
            let t0 = Instant::now();
            // Each trunk's ground patch and circle are its own: in parallel.
            let (fits, p) = (&self.fits, &self.params);
            trunks.par_iter_mut().for_each(|t| {
                t.dbh = measure_trunk_dbh(t, fits, ground, &p.dbh, &p.stems);
            });
            self.stats.timings.dbh_s = t0.elapsed().as_secs_f64();
        }
        Extraction {
            trunks,
            sections: self.fits,
            stats: self.stats,
        }
    }
}

/// Runs the whole pipeline over a scan held in memory.
pub fn extract(scan: &Scan, params: &Params) -> Result<Extraction> {
    let mut ex = Extractor::new(params.clone())?;
    // Rows are in ascending column order (push_row refuses others): the last point of
    // each row holds its highest column, so no pass over every point is needed.
    ex.set_virtual_rows(scan.row_source == crate::scan::RowSource::Virtual);
    ex.set_columns(
        scan.rows
            .iter()
            .filter_map(|r| r.points.last())
            .map(|p| p.column.saturating_add(1))
            .max(),
    );
    for row in &scan.rows {
        ex.push_row(row)?;
    }
    Ok(ex.finish())
}
