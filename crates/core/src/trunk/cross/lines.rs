//! The cross-line collector: which points go into cross lines, and stages 1–2 over them
//! (see [`super`]).

use super::CROSS_ID_FLAG;
use crate::params::Params;
use crate::scan::{Point, Row};
use crate::trunk::section::{Section, SectionAssembler};
use crate::trunk::segment::segment_row;

/// The row's direction at a point is taken from a return at most this many columns away.
const MAX_NEIGHBOUR_GAP: u32 = 3;

/// One buffered steep point: 20 bytes.
#[derive(Debug, Clone, Copy)]
struct CrossPoint {
    xyz: [f32; 3],
    row: u32,
    column: u32,
}

/// A recent row: its points with their beam directions and the row's slope there.
#[derive(Debug, Clone, Default)]
struct RecentRow {
    index: u32,
    xyz: Vec<[f32; 3]>,
    columns: Vec<u32>,
    /// Unit directions from the sensor.
    dirs: Vec<[f32; 3]>,
    /// The row's slope at each point (`None`: no close neighbour).
    row_slope: Vec<Option<Slope>>,
}

/// The slope of a step `t` between beam directions, kept as t_z² and |t|² so that two
/// slopes compare without a division.
#[derive(Debug, Clone, Copy)]
struct Slope {
    z2: f32,
    norm2: f32,
}

impl Slope {
    /// The slope of `v − u`; `None` when the directions coincide.
    #[inline]
    fn between(u: &[f32; 3], v: &[f32; 3]) -> Option<Slope> {
        let t = [v[0] - u[0], v[1] - u[1], v[2] - u[2]];
        let norm2 = t[0] * t[0] + t[1] * t[1] + t[2] * t[2];
        (norm2 > 0.0).then_some(Slope {
            z2: t[2] * t[2],
            norm2,
        })
    }

    /// Whether `self` is steeper than `other`: z²/n² > z'²/n'².
    #[inline]
    fn steeper_than(&self, other: &Slope) -> bool {
        self.z2 * other.norm2 > other.z2 * self.norm2
    }
}

/// Collects the steep points of each row while the rows stream in. A point's row slope
/// comes from its row neighbours, its column slope from the same column in the rows
/// before and after, so each row is decided when the next one arrives.
#[derive(Debug, Clone, Default)]
pub struct CrossLines {
    points: Vec<CrossPoint>,
    max_row: Option<u32>,
    /// The row before the last one pushed, already decided.
    before: Option<RecentRow>,
    /// The last row pushed, not yet decided.
    last: Option<RecentRow>,
    spare: Option<RecentRow>,
}

/// Unit direction from the sensor to `p` (zero at the sensor itself).
#[inline]
fn direction(p: &Point) -> [f32; 3] {
    let inv = 1.0 / p.range_sq().sqrt().max(1e-12);
    [p.x * inv, p.y * inv, p.z * inv]
}

/// Walks a row's points in ascending column: the direction at `column`, if any.
struct ColumnCursor<'a> {
    row: Option<&'a RecentRow>,
    k: usize,
}

impl<'a> ColumnCursor<'a> {
    fn at(&mut self, column: u32) -> Option<&'a [f32; 3]> {
        let row = self.row?;
        while self.k < row.columns.len() && row.columns[self.k] < column {
            self.k += 1;
        }
        (row.columns.get(self.k) == Some(&column)).then(|| &row.dirs[self.k])
    }
}

impl CrossLines {
    /// An empty collector.
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes `row` (finite points in ascending column order; rows in one monotonic
    /// order) and decides which points of the row before it are steep.
    pub fn push_row(&mut self, row: &Row) {
        self.max_row = self.max_row.max(Some(row.index));
        let mut current = self.spare.take().unwrap_or_default();
        current.index = row.index;
        let pts = &row.points;
        current.xyz.clear();
        current.xyz.extend(pts.iter().map(|p| [p.x, p.y, p.z]));
        current.columns.clear();
        current.columns.extend(pts.iter().map(|p| p.column));
        current.dirs.clear();
        current.dirs.extend(pts.iter().map(direction));
        current.row_slope.clear();
        let (c, d) = (&current.columns, &current.dirs);
        // The row's direction at k: towards the next return, else from the previous.
        current.row_slope.extend((0..c.len()).map(|k| {
            if k + 1 < c.len() && c[k + 1].abs_diff(c[k]) <= MAX_NEIGHBOUR_GAP {
                Slope::between(&d[k], &d[k + 1])
            } else if k > 0 && c[k].abs_diff(c[k - 1]) <= MAX_NEIGHBOUR_GAP {
                Slope::between(&d[k - 1], &d[k])
            } else {
                None
            }
        }));
        if let Some(last) = self.last.take() {
            self.decide(&last, Some(&current));
            self.spare = self.before.replace(last);
        }
        self.last = Some(current);
    }

    /// Decides the last row, once no row follows.
    fn decide_final(&mut self) {
        if let Some(last) = self.last.take() {
            self.decide(&last, None);
            self.before = Some(last);
        }
    }

    /// Buffers the points of `last` whose row runs steeper than their column there.
    fn decide(&mut self, last: &RecentRow, after: Option<&RecentRow>) {
        let adjacent = |r: &&RecentRow| r.index.abs_diff(last.index) == 1;
        let mut up = ColumnCursor {
            row: self.before.as_ref().filter(adjacent),
            k: 0,
        };
        let mut down = ColumnCursor {
            row: after.filter(adjacent),
            k: 0,
        };
        for (j, row_slope) in last.row_slope.iter().enumerate() {
            // No close row neighbour: never steep.
            let Some(row_slope) = row_slope else { continue };
            let c = last.columns[j];
            let here = &last.dirs[j];
            let column_slope = match (up.at(c), down.at(c)) {
                (Some(u), Some(d)) => Slope::between(u, d),
                (Some(u), None) => Slope::between(u, here),
                (None, Some(d)) => Slope::between(here, d),
                (None, None) => None,
            };
            if column_slope.is_some_and(|s| row_slope.steeper_than(&s)) {
                self.points.push(CrossPoint {
                    xyz: last.xyz[j],
                    row: last.index,
                    column: c,
                });
            }
        }
    }

    /// Indices of the points by column, each column's in ascending row: a counting sort
    /// when the columns are few, as from a real sensor (4 bytes a point, the points stay).
    fn column_order(&self) -> Vec<u32> {
        let n = self.points.len();
        let Some(max) = self.points.iter().map(|p| p.column).max() else {
            return Vec::new();
        };
        let mut order: Vec<u32> = (0..n as u32).collect();
        if max as usize > 4 * n + 4096 {
            order.sort_unstable_by_key(|&i| {
                let p = &self.points[i as usize];
                (p.column, p.row)
            });
            return order;
        }
        let mut start = vec![0u32; max as usize + 2];
        for p in &self.points {
            start[p.column as usize + 1] += 1;
        }
        for k in 1..start.len() {
            start[k] += start[k - 1];
        }
        // Rows arrived in one order, either direction: walk them so rows ascend.
        let descending = self.points.first().map(|p| p.row) > self.points.last().map(|p| p.row);
        let mut place = |i: usize| {
            let at = &mut start[self.points[i].column as usize];
            order[*at as usize] = i as u32;
            *at += 1;
        };
        if descending {
            (0..n).rev().for_each(&mut place);
        } else {
            (0..n).for_each(&mut place);
        }
        order
    }

    /// Points buffered so far.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when no point is buffered.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Stages 1–2 over the cross lines: the closed cross sections that pass the height
    /// filter (identifiers flagged with [`CROSS_ID_FLAG`]).
    pub fn assemble(mut self, params: &Params) -> CrossSections {
        self.decide_final();
        let points = self.points.len() as u64;
        let Some(max_row) = self.max_row else {
            return CrossSections {
                sections: Vec::new(),
                points,
            };
        };
        let order = self.column_order();
        let mut assembler = SectionAssembler::for_params(params);
        // A cross line's beams are the rows: the first and last row are its edges.
        assembler.set_columns(Some(max_row.saturating_add(1)));
        let (mut closed, mut segments, mut line) = (Vec::new(), Vec::new(), Row::default());
        let mut k = 0;
        while k < order.len() {
            let column = self.points[order[k] as usize].column;
            line.index = column;
            line.points.clear();
            while let Some(p) = order
                .get(k)
                .map(|&i| &self.points[i as usize])
                .filter(|p| p.column == column)
            {
                line.points
                    .push(Point::new(p.xyz[0], p.xyz[1], p.xyz[2], column, p.row));
                k += 1;
            }
            segments.clear();
            segment_row(&line.points, params.max_trunk_radius_m, &mut segments);
            assembler.push_row(&line, &segments, &mut closed);
        }
        assembler.finish(&mut closed);
        for s in &mut closed {
            s.id |= CROSS_ID_FLAG;
        }
        CrossSections {
            sections: closed,
            points,
        }
    }
}

/// Stages 1–2 over the cross lines.
#[derive(Debug, Clone, Default)]
pub struct CrossSections {
    /// Closed cross sections that passed the height filter.
    pub sections: Vec<Section>,
    /// Points put into cross lines.
    pub points: u64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::NoddingSensor;

    /// Every beam of the nodding Hokuyo returning at `range_m` (a sphere around it).
    fn sphere_rows(range_m: f64) -> (NoddingSensor, Vec<Row>) {
        let s = NoddingSensor::hokuyo_utm30lx();
        let rows = (0..s.rows)
            .map(|r| Row {
                index: r,
                points: (0..s.beams)
                    .map(|c| {
                        let d = s.direction(r, c) * range_m;
                        Point::new(d.x as f32, d.y as f32, d.z as f32, r, c)
                    })
                    .collect(),
            })
            .collect();
        (s, rows)
    }

    #[test]
    fn points_go_to_cross_lines_where_rows_run_steeper_than_columns() {
        let (s, rows) = sphere_rows(10.0);
        let mut cross = CrossLines::new();
        for row in &rows {
            cross.push_row(row);
        }
        cross.decide_final();
        let steep: std::collections::HashSet<(u32, u32)> =
            cross.points.iter().map(|p| (p.row, p.column)).collect();
        // Analytically: the row's tangent at (θ, φ) has slope sin² = sin²θ sin²φ, the
        // column's cos²φ (its tangent is (−sin φ, 0, cos φ) cos θ).
        let (mut checked, mut wrong) = (0, 0);
        for r in 1..s.rows - 1 {
            for c in 1..s.beams - 1 {
                let (st, sp, cp) = (s.beam_rad(c).sin(), s.nod_rad(r).sin(), s.nod_rad(r).cos());
                let ratio = (st * sp).powi(2) / (cp * cp).max(1e-12);
                if (0.8..1.25).contains(&ratio) {
                    continue; // finite differences near the boundary
                }
                checked += 1;
                wrong += usize::from(steep.contains(&(r, c)) != (ratio > 1.0));
            }
        }
        assert!(checked > 150_000);
        assert_eq!(wrong, 0, "{wrong} of {checked} beams misclassified");
        // Ahead, below 60° nod, rows run level: nothing there goes into cross lines.
        assert!(!steep.iter().any(|&(r, c)| {
            s.beam_rad(c).abs() < 20f64.to_radians() && s.nod_rad(r).abs() < 60f64.to_radians()
        }));
    }

    #[test]
    fn rows_in_either_order_give_the_same_cross_lines() {
        let (_, rows) = sphere_rows(7.0);
        let run = |rows: &mut dyn Iterator<Item = &Row>| {
            let mut cross = CrossLines::new();
            for row in rows {
                cross.push_row(row);
            }
            cross.decide_final();
            cross
                .column_order()
                .iter()
                .map(|&i| {
                    (
                        cross.points[i as usize].column,
                        cross.points[i as usize].row,
                    )
                })
                .collect::<Vec<_>>()
        };
        let up = run(&mut rows.iter());
        let down = run(&mut rows.iter().rev());
        assert!(!up.is_empty());
        assert_eq!(up, down);
        assert!(up.windows(2).all(|w| w[0] < w[1]), "column, then row order");
    }

    #[test]
    fn level_rows_and_empty_input_give_no_cross_sections() {
        let params = Params::default();
        assert!(CrossLines::new().assemble(&params).sections.is_empty());
        // A spinning-like scan: rows are rings of constant elevation.
        let mut cross = CrossLines::new();
        for r in 0..16u32 {
            let el = (r as f64 - 8.0).to_radians() * 2.0;
            let points = (0..1800u32)
                .map(|c| {
                    let az = (c as f64 * 0.2).to_radians();
                    let d = [az.cos() * el.cos(), az.sin() * el.cos(), el.sin()];
                    Point::new(
                        8.0 * d[0] as f32,
                        8.0 * d[1] as f32,
                        8.0 * d[2] as f32,
                        r,
                        c,
                    )
                })
                .collect();
            cross.push_row(&Row { index: r, points });
        }
        cross.decide_final();
        assert_eq!(cross.len(), 0);
    }
}
