//! A tree section of stage 2 (Song et al. §III-B): its segments, row after row, with
//! their points in one buffer, and the height filter that closed sections pass.

use crate::params::SectionParams;

/// One segment as stored in a section: its points are `start..end` of the section's
/// point buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionSegment {
    /// Row index.
    pub row: u32,
    /// First point in [`Section::points`].
    pub start: u32,
    /// One past the last point in [`Section::points`].
    pub end: u32,
    /// Column of the first point.
    pub first_column: u32,
    /// Column of the last point.
    pub last_column: u32,
    /// The return of the beam just before the segment, if that beam returned.
    pub prev_m: Option<[f32; 3]>,
    /// The return of the beam just after the segment, if that beam returned.
    pub next_m: Option<[f32; 3]>,
    /// When the beam before the segment has no return: the return two beams before.
    pub prev_beyond_m: Option<[f32; 3]>,
    /// When the beam after the segment has no return: the return two beams after.
    pub next_beyond_m: Option<[f32; 3]>,
    /// The segment touches the first or last beam of the sensor's field of view: that
    /// end is cut by the field of view, not a silhouette.
    pub at_fov_edge: bool,
}

/// A tree section: consecutive-row segments of one trunk piece.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Section {
    /// Identifier, in order of creation.
    pub id: u32,
    /// Points of all segments, segment after segment, metres.
    pub points: Vec<[f32; 3]>,
    /// The segments, in row order of arrival.
    pub segments: Vec<SectionSegment>,
}

impl SectionSegment {
    /// Whether an end lies on a field-of-view edge: column 0, or the last of `columns`
    /// beams when the count is known.
    pub fn touches_fov_edge(&self, columns: Option<u32>) -> bool {
        self.first_column == 0 || columns.is_some_and(|n| self.last_column.saturating_add(1) >= n)
    }
}

impl Section {
    /// Sets every segment's `at_fov_edge` for rows of `columns` beams.
    pub fn mark_fov_edges(&mut self, columns: Option<u32>) {
        for g in &mut self.segments {
            g.at_fov_edge = g.touches_fov_edge(columns);
        }
    }

    /// Points of segment `k`.
    pub fn segment_points(&self, k: usize) -> &[[f32; 3]] {
        let s = &self.segments[k];
        &self.points[s.start as usize..s.end as usize]
    }

    /// Vertical extent of the points, metres.
    pub fn height_m(&self) -> f64 {
        let (lo, hi) = self
            .points
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), p| {
                (l.min(p[2]), h.max(p[2]))
            });
        if lo.is_finite() {
            (hi - lo) as f64
        } else {
            0.0
        }
    }

    /// The height filter: "the sections not high enough are removed".
    pub fn is_tall_enough(&self, params: &SectionParams) -> bool {
        passes_height_filter(params, self.segments.len(), self.height_m())
    }
}

/// The height filter on a section of `segments` segments spanning `height_m` metres.
pub fn passes_height_filter(params: &SectionParams, segments: usize, height_m: f64) -> bool {
    segments as u32 >= params.min_segments && height_m >= params.min_height_m
}

/// Lowest and highest z of `points`, metres (+∞ and −∞ when there are none).
pub fn z_range_m(points: &[[f32; 3]]) -> (f64, f64) {
    points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p[2] as f64), h.max(p[2] as f64))
        })
}
