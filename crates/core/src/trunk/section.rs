//! Stage 2 — tree-section assembly (Song et al. §III-B, docs/pipeline.md).
//!
//! Segments narrower than 2 R_max (eq. 2) are grouped row by row: a segment joins the
//! open section whose last segment is on the adjacent row (constraint 1) and whose last
//! mass centre is within half that segment's width (constraint 2); the nearest wins and a
//! section takes at most one segment per row. A section that the current row did not
//! extend can never grow again, so it is closed at once. The pairs are found by azimuth:
//! the row's kept segments sorted by the azimuth of their centres, and each open section
//! testing those within the angle its reach subtends.

use super::segment::Segment;
use crate::params::SectionParams;
use crate::scan::{Point, Row};

pub use super::section_data::{passes_height_filter, z_range_m, Section, SectionSegment};

#[derive(Debug)]
struct OpenSection {
    section: Section,
    last_row: u32,
    last_center: [f64; 2],
    /// Constraint 2's distance for the next row's segment, metres.
    reach_m: f64,
}

/// Counts kept by the assembler.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct AssemblyCounts {
    /// Segments produced by stage 1.
    pub segments: u64,
    /// Segments kept by the width filter (eq. 2).
    pub segments_kept: u64,
    /// Sections started.
    pub sections: u64,
    /// Closed sections dropped by the height filter.
    pub sections_dropped_height: u64,
}

/// Builds sections row by row.
#[derive(Debug)]
pub struct SectionAssembler {
    max_width_m: f64,
    filter: SectionParams,
    reach_beams: f64,
    columns: Option<u32>,
    full_revolution: bool,
    spare: Vec<Section>,
    open: Vec<OpenSection>,
    next_id: u32,
    counts: AssemblyCounts,
    // Scratch buffers reused across rows.
    candidates: Vec<(f64, usize, usize)>,
    taken_section: Vec<bool>,
    taken_segment: Vec<Option<usize>>,
    adjacent: Vec<usize>,
    by_azimuth: Vec<(f64, usize)>,
    new_index: Vec<usize>,
    still_open: Vec<OpenSection>,
}

impl SectionAssembler {
    /// An assembler for trunks up to `max_trunk_radius_m`; closed sections failing the
    /// height filter `filter` are dropped (and their buffers reused).
    pub fn new(max_trunk_radius_m: f64, filter: SectionParams) -> Self {
        SectionAssembler {
            max_width_m: 2.0 * max_trunk_radius_m,
            filter,
            reach_beams: 0.0,
            columns: None,
            full_revolution: false,
            spare: Vec::new(),
            open: Vec::new(),
            next_id: 0,
            counts: AssemblyCounts::default(),
            candidates: Vec::new(),
            taken_section: Vec::new(),
            taken_segment: Vec::new(),
            adjacent: Vec::new(),
            by_azimuth: Vec::new(),
            new_index: Vec::new(),
            still_open: Vec::new(),
        }
    }

    /// The assembler of `params`: constraint 2's reach of `section.min_reach_beams`
    /// unless in paper mode.
    pub fn for_params(params: &crate::params::Params) -> Self {
        let mut a = Self::new(params.max_trunk_radius_m, params.section.clone());
        if params.additions() {
            a.set_min_reach_beams(params.section.min_reach_beams);
        }
        a
    }

    /// Constraint 2 reaches at least `beams` of a segment's own beam spacings
    /// (`section.min_reach_beams`, our addition; 0, the paper's half width, by default
    /// here). A one-point segment keeps the reach of the segment before it.
    pub fn set_min_reach_beams(&mut self, beams: f64) {
        self.reach_beams = beams;
    }

    /// Constraint 2's distance after segment `s`, with `previous_m` the section's
    /// distance before it (none for a new section).
    fn reach_m(&self, s: &Segment, previous_m: f64) -> f64 {
        let half = 0.5 * s.width_m;
        if self.reach_beams <= 0.0 {
            return half;
        }
        match s.len() {
            0 | 1 => previous_m,
            n => half.max(self.reach_beams * s.width_m / (n - 1) as f64),
        }
    }

    /// Counts so far.
    pub fn counts(&self) -> AssemblyCounts {
        self.counts
    }

    /// Sets the number of beams per row (columns `0..n`), so that segments touching the
    /// field-of-view edges are marked. Without it only column 0 is known to be an edge.
    pub fn set_columns(&mut self, columns: Option<u32>) {
        self.columns = columns;
    }

    /// The number of beams per row, if set.
    pub fn columns(&self) -> Option<u32> {
        self.columns
    }

    /// Rows are full revolutions (a spinning LiDAR's rings, [`super::seam`]): no segment
    /// touches a field-of-view edge, from now on and in the open sections.
    pub fn set_full_revolution(&mut self) {
        self.full_revolution = true;
        for o in &mut self.open {
            for g in &mut o.section.segments {
                g.at_fov_edge = false;
            }
        }
    }

    /// Whether rows are full revolutions.
    pub fn full_revolution(&self) -> bool {
        self.full_revolution
    }

    /// Adds the segments of `row` (from [`super::segment::segment_row`]) and moves every
    /// section that this row did not extend to `closed`.
    pub fn push_row(&mut self, row: &Row, segments: &[Segment], closed: &mut Vec<Section>) {
        self.counts.segments += segments.len() as u64;
        let kept = |s: &&Segment| s.width_m < self.max_width_m;
        // Candidate (distance, segment, section) pairs from the previous row's sections.
        self.candidates.clear();
        self.adjacent.clear();
        self.adjacent.extend(
            (0..self.open.len()).filter(|&k| self.open[k].last_row.abs_diff(row.index) == 1),
        );
        let adjacent = &self.adjacent;
        if !adjacent.is_empty() {
            // The kept segments sorted by the azimuth of their centres; each open section
            // then tests those within the angle its reach subtends from the origin
            // (constraint 2, its own reach): a centre within `reach` of c lies within
            // asin(reach / |c|) of c's azimuth, so the window only skips pairs the test
            // would refuse. Azimuths as pseudo-angles: no trigonometry per segment.
            self.by_azimuth.clear();
            for (si, s) in segments.iter().enumerate().filter(|(_, s)| kept(s)) {
                let c = s.center_xy_m;
                self.by_azimuth.push((pseudo_angle(c[0], c[1]), si));
            }
            self.by_azimuth.sort_by(|a, b| a.0.total_cmp(&b.0));
            let by_azimuth = &self.by_azimuth;
            let candidates = &mut self.candidates;
            for &k in adjacent.iter() {
                let o = &self.open[k];
                let reach2 = o.reach_m.powi(2);
                let mut test = |range: &[(f64, usize)]| {
                    for &(_, si) in range {
                        let c = segments[si].center_xy_m;
                        let d2 =
                            (o.last_center[0] - c[0]).powi(2) + (o.last_center[1] - c[1]).powi(2);
                        if d2 <= reach2 {
                            candidates.push((d2.sqrt(), si, k));
                        }
                    }
                };
                let [x, y] = o.last_center;
                let r = (x * x + y * y).sqrt();
                // The window's edges: c turned by ± asin(reach / r), the sine widened by
                // a relative 1e-9 and an absolute 1e-12 for rounding.
                let sin = o.reach_m / r * (1.0 + 1e-9) + 1e-12;
                if sin.is_nan() || sin >= 1.0 {
                    test(by_azimuth);
                    continue;
                }
                let cos = (1.0 - sin * sin).sqrt();
                let (ux, uy) = (x / r, y / r);
                let lo = pseudo_angle(ux * cos + uy * sin, uy * cos - ux * sin);
                let hi = pseudo_angle(ux * cos - uy * sin, uy * cos + ux * sin);
                let from = |a: f64| by_azimuth.partition_point(|e| e.0 < a);
                let to = |a: f64| by_azimuth.partition_point(|e| e.0 <= a);
                if lo <= hi {
                    let (a, b) = (from(lo), to(hi));
                    test(&by_azimuth[a..b.max(a)]);
                } else {
                    // The window wraps past azimuth 0.
                    test(&by_azimuth[from(lo)..]);
                    test(&by_azimuth[..to(hi)]);
                }
            }
        }
        // Nearest pairs first; one segment per section and one section per segment.
        self.candidates
            .sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        self.taken_section.clear();
        self.taken_section.resize(self.open.len(), false);
        self.taken_segment.clear();
        self.taken_segment.resize(segments.len(), None);
        for &(_, si, k) in &self.candidates {
            if !self.taken_section[k] && self.taken_segment[si].is_none() {
                self.taken_section[k] = true;
                self.taken_segment[si] = Some(k);
            }
        }
        // Close sections not extended by this row (they can never grow again).
        self.new_index.clear();
        self.new_index.resize(self.open.len(), usize::MAX);
        self.still_open.clear();
        for (k, o) in self.open.drain(..).enumerate() {
            if self.taken_section[k] {
                self.new_index[k] = self.still_open.len();
                self.still_open.push(o);
            } else {
                Self::close(
                    o.section,
                    &self.filter,
                    &mut self.counts,
                    &mut self.spare,
                    closed,
                );
            }
        }
        std::mem::swap(&mut self.open, &mut self.still_open);
        for (si, s) in segments.iter().enumerate() {
            if !kept(&s) {
                continue;
            }
            self.counts.segments_kept += 1;
            let target = match self.taken_segment[si] {
                Some(k) => self.new_index[k],
                // A one-point segment has width 0: no later segment can lie within half
                // its width (constraint 2), so a section started by it never grows and
                // would be dropped by the height filter. Skip it.
                None if s.len() < 2 => continue,
                None => {
                    self.counts.sections += 1;
                    let mut section = self.spare.pop().unwrap_or_default();
                    section.id = self.next_id;
                    self.open.push(OpenSection {
                        section,
                        last_row: row.index,
                        last_center: s.center_xy_m,
                        reach_m: 0.0,
                    });
                    self.next_id += 1;
                    self.open.len() - 1
                }
            };
            let reach_m = self.reach_m(s, self.open[target].reach_m);
            let o = &mut self.open[target];
            o.last_row = row.index;
            o.last_center = s.center_xy_m;
            o.reach_m = reach_m;
            append_segment(&mut o.section, row, s, self.columns);
            if self.full_revolution {
                if let Some(g) = o.section.segments.last_mut() {
                    g.at_fov_edge = false;
                }
            }
        }
    }

    /// Closes every open section (end of scan).
    pub fn finish(&mut self, closed: &mut Vec<Section>) {
        for o in std::mem::take(&mut self.open) {
            Self::close(
                o.section,
                &self.filter,
                &mut self.counts,
                &mut self.spare,
                closed,
            );
        }
    }

    /// The height filter: tall sections go to `closed`, the others are recycled.
    fn close(
        mut section: Section,
        filter: &SectionParams,
        counts: &mut AssemblyCounts,
        spare: &mut Vec<Section>,
        closed: &mut Vec<Section>,
    ) {
        if section.is_tall_enough(filter) {
            closed.push(section);
        } else {
            counts.sections_dropped_height += 1;
            section.points.clear();
            section.segments.clear();
            spare.push(section);
        }
    }
}

/// A monotone stand-in for the azimuth of (x, y), in [0, 4): 0 along +x, 1 along +y, 2
/// along −x, 3 along −y.
#[inline]
fn pseudo_angle(x: f64, y: f64) -> f64 {
    let d = x.abs() + y.abs();
    if d == 0.0 {
        return 0.0;
    }
    let t = x / d;
    if y >= 0.0 {
        1.0 - t
    } else {
        3.0 + t
    }
}

fn append_segment(section: &mut Section, row: &Row, s: &Segment, columns: Option<u32>) {
    let pts = &row.points;
    let start = section.points.len() as u32;
    section
        .points
        .extend(pts[s.start..s.end].iter().map(|p| [p.x, p.y, p.z]));
    let first = &pts[s.start];
    let last = &pts[s.end - 1];
    let neighbour = |p: Option<&Point>, want: Option<u32>| match (p, want) {
        (Some(p), Some(c)) if p.column == c => Some([p.x, p.y, p.z]),
        _ => None,
    };
    let before = s.start.checked_sub(1).map(|i| &pts[i]);
    let after = pts.get(s.end);
    let prev_m = neighbour(before, first.column.checked_sub(1));
    let next_m = neighbour(after, last.column.checked_add(1));
    let mut segment = SectionSegment {
        row: row.index,
        start,
        end: section.points.len() as u32,
        first_column: first.column,
        last_column: last.column,
        prev_m,
        next_m,
        at_fov_edge: false,
        prev_beyond_m: if prev_m.is_none() {
            neighbour(before, first.column.checked_sub(2))
        } else {
            None
        },
        next_beyond_m: if next_m.is_none() {
            neighbour(after, last.column.checked_add(2))
        } else {
            None
        },
    };
    segment.at_fov_edge = segment.touches_fov_edge(columns);
    section.segments.push(segment);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trunk::segment::segment_row;

    fn arc_row(index: u32, centre: [f64; 2], radius: f64, z: f64) -> Row {
        // Beams every 0.25° from the origin hitting a circle: near hits only.
        let mut points = Vec::new();
        for c in 0..1440u32 {
            let a = (c as f64 * 0.25).to_radians();
            let d = [a.cos(), a.sin()];
            let b = d[0] * centre[0] + d[1] * centre[1];
            let disc = b * b - (centre[0].powi(2) + centre[1].powi(2) - radius * radius);
            if disc >= 0.0 && b > 0.0 {
                let t = b - disc.sqrt();
                points.push(Point::new(
                    (t * d[0]) as f32,
                    (t * d[1]) as f32,
                    z as f32,
                    index,
                    c,
                ));
            }
        }
        Row { index, points }
    }

    /// An assembler for trunks up to `max_radius_m` with the height filter off.
    fn loose_assembler(max_radius_m: f64) -> SectionAssembler {
        SectionAssembler::new(
            max_radius_m,
            SectionParams {
                min_height_m: 0.0,
                min_segments: 1,
                ..SectionParams::default()
            },
        )
    }

    #[test]
    fn stacked_arcs_form_one_section_and_close_when_passed() {
        let mut asm = loose_assembler(0.5);
        let mut closed = Vec::new();
        let mut segs = Vec::new();
        for i in 0..6 {
            let row = arc_row(i, [4.0, 1.0], 0.2, i as f64 * 0.3);
            segs.clear();
            segment_row(&row.points, 0.5, &mut segs);
            asm.push_row(&row, &segs, &mut closed);
        }
        assert!(closed.is_empty());
        // A row elsewhere closes the section.
        let row = arc_row(6, [-4.0, -3.0], 0.2, 0.0);
        segs.clear();
        segment_row(&row.points, 0.5, &mut segs);
        asm.push_row(&row, &segs, &mut closed);
        assert_eq!(closed.len(), 1);
        assert_eq!(closed[0].segments.len(), 6);
        assert!((closed[0].height_m() - 1.5).abs() < 1e-6);
        asm.finish(&mut closed);
        assert_eq!(closed.len(), 2);
        assert_eq!(asm.counts().sections, 2);
    }

    #[test]
    fn skipped_row_breaks_a_section() {
        let mut asm = loose_assembler(0.5);
        let mut closed = Vec::new();
        let mut segs = Vec::new();
        for i in [0u32, 1, 3, 4] {
            let row = arc_row(i, [4.0, 1.0], 0.2, i as f64 * 0.3);
            segs.clear();
            segment_row(&row.points, 0.5, &mut segs);
            asm.push_row(&row, &segs, &mut closed);
        }
        asm.finish(&mut closed);
        assert_eq!(closed.len(), 2);
    }

    #[test]
    fn wide_segments_are_dropped() {
        let mut asm = loose_assembler(0.1);
        let mut closed = Vec::new();
        let row = arc_row(0, [4.0, 1.0], 0.3, 0.0);
        let mut segs = Vec::new();
        segment_row(&row.points, 0.5, &mut segs);
        asm.push_row(&row, &segs, &mut closed);
        assert_eq!(asm.counts().segments_kept, 0);
    }

    /// Rows of a trunk 0.1 m across at 11.5 m, about two beams wide, leaning across the
    /// beams so that the sampling phase drifts: rows show one to three returns.
    fn thin_trunk_rows() -> Vec<Row> {
        (0..30u32)
            .map(|i| {
                let a = (0.37 + 0.02 * i as f64).to_radians();
                let centre = [
                    11.5 * (45f64.to_radians() + a).cos(),
                    11.5 * (45f64.to_radians() + a).sin(),
                ];
                arc_row(i, centre, 0.05, i as f64 * 0.2)
            })
            .collect()
    }

    fn assemble(rows: &[Row], reach_beams: f64) -> Vec<Section> {
        let mut asm = loose_assembler(0.5);
        asm.set_min_reach_beams(reach_beams);
        let (mut closed, mut segs) = (Vec::new(), Vec::new());
        for row in rows {
            segs.clear();
            segment_row(&row.points, 0.5, &mut segs);
            asm.push_row(row, &segs, &mut closed);
        }
        asm.finish(&mut closed);
        closed.retain(|s| s.points.len() > 1);
        closed
    }

    #[test]
    fn a_trunk_two_beams_wide_is_one_section_when_the_reach_is_a_beam() {
        let rows = thin_trunk_rows();
        let counts: Vec<usize> = rows.iter().map(|r| r.points.len()).collect();
        assert!(counts.iter().all(|&n| (1..=3).contains(&n)), "{counts:?}");
        assert!(
            counts.iter().filter(|&&n| n == 2).count() >= 10,
            "{counts:?}"
        );
        // The paper's reach (half the last width) breaks it wherever the columns shift.
        let paper = assemble(&rows, 0.0);
        assert!(paper.len() >= 3, "{} sections {counts:?}", paper.len());
        // One beam spacing of reach, and one-point rows carrying it: one section.
        let ours = assemble(&rows, 1.0);
        assert_eq!(ours.len(), 1, "{} sections", ours.len());
        assert_eq!(ours[0].segments.len(), 30);
    }

    #[test]
    fn pseudo_angle_orders_directions_as_the_azimuth_does() {
        let mut prev = -1.0;
        for k in 0..3600 {
            let a = (k as f64 * 0.1).to_radians();
            let p = pseudo_angle(a.cos(), a.sin());
            assert!((0.0..4.0).contains(&p) && p > prev, "{k}: {p} after {prev}");
            prev = p;
        }
        assert_eq!(pseudo_angle(2.0, 0.0), 0.0);
        assert_eq!(pseudo_angle(0.0, 3.0), 1.0);
        assert_eq!(pseudo_angle(-1.0, 0.0), 2.0);
        assert_eq!(pseudo_angle(0.0, -1.0), 3.0);
    }
}
