//! What an extraction gives: its trunks and sections, and its counts and timings per
//! stage ([`super::Extractor`]).

use super::axis::SectionFit;
use super::cross::CrossCounts;
use super::integrate::Trunk;

/// Wall time spent per group of stages, seconds.
///
/// Timings are measurements, not results: two `StageTimings` always compare equal, so
/// [`Stats`] and [`Extraction`] compare by what was extracted, whatever the clock said.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct StageTimings {
    /// Stages 1–2: segmentation and section assembly.
    pub segment_assemble_s: f64,
    /// Stages 3–4: circles and axes.
    pub circle_axis_s: f64,
    /// The cross-line pass at `finish`: stages 1–4 along the columns (choosing the
    /// points while rows stream in counts in `segment_assemble_s`).
    pub cross_s: f64,
    /// Stages 5–6: clustering and integration.
    pub cluster_integrate_s: f64,
    /// Ground models and DBH at `finish` (keeping the ground candidates while rows
    /// stream in counts in `segment_assemble_s`).
    pub dbh_s: f64,
}

impl PartialEq for StageTimings {
    fn eq(&self, _other: &Self) -> bool {
        true
    }
}

impl StageTimings {
    /// All stages together, seconds.
    pub fn total_s(&self) -> f64 {
        self.segment_assemble_s
            + self.circle_axis_s
            + self.cross_s
            + self.cluster_integrate_s
            + self.dbh_s
    }
}

/// Counts per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Rows pushed.
    pub rows: u64,
    /// Points pushed.
    pub points: u64,
    /// Points dropped because a coordinate was not finite.
    pub points_nonfinite: u64,
    /// Segments from stage 1.
    pub segments: u64,
    /// Segments kept by the width filter (eq. 2).
    pub segments_kept: u64,
    /// Sections started in stage 2.
    pub sections: u64,
    /// Sections kept by the height filter.
    pub sections_kept: u64,
    /// Sections dropped by the height filter.
    pub sections_dropped_height: u64,
    /// Sections dropped for too few valid circles (stage 3–4).
    pub sections_dropped_circles: u64,
    /// Valid circles over the fitted sections.
    pub circles_valid: u64,
    /// Invalid circles over the fitted sections.
    pub circles_invalid: u64,
    /// Clusters from stage 5.
    pub clusters: u64,
    /// Trunks from stage 6.
    pub trunks: u64,
    /// Trunks left out as thinner than `min_trunk_radius_m` (saplings).
    pub trunks_dropped_thin: u64,
    /// Trunks left out because |e_k| exceeded their radius: their points do not lie on
    /// the fitted cylinder.
    pub trunks_dropped_misfit: u64,
    /// The cross-line pass (zero when it is off).
    pub cross: CrossCounts,
    /// Timings.
    pub timings: StageTimings,
}

/// Result of an extraction.
#[derive(Debug, Clone, PartialEq)]
pub struct Extraction {
    /// One trunk per tree, nearest first.
    pub trunks: Vec<Trunk>,
    /// Every fitted section (for inspection and reports).
    pub sections: Vec<SectionFit>,
    /// Counts and timings.
    pub stats: Stats,
}
