//! The scan model: points, rows, scans and the sensors that make them (docs/pipeline.md, input model).
//!
//! A [`Scan`] is a list of [`Row`]s in ascending row index; a row holds its points in
//! ascending column (beam) order, at most one point per column. A column gap larger than
//! one is a beam without return, which the pipeline treats as a break.
//!
//! Row order, fixed and documented:
//! - nodding scanner: row 0 is the first nod, φ = +90° (looking up), the last row
//!   φ = −90°, i.e. descending φ as in Song et al. §II;
//! - spinning LiDAR: row 0 is the lowest ring (most negative elevation), ascending;
//! - virtual rows: see [`virtual_rows`]; their grid is chosen from the cloud by
//!   [`grid_choice`].

pub mod grid_choice;
pub mod sensor;
pub mod virtual_rows;

pub use grid_choice::{
    choose_grid, grid_coherence, GridCandidate, GridChoice, GridCoherence, GridRequest,
};
pub use sensor::{NoddingSensor, Sensor, SpinningSensor};
pub use virtual_rows::{
    build_virtual_rows, estimate_angular_step, rows_from_rings, Projection, VirtualGrid,
};

use crate::{Error, Result};

/// One return in the sensor frame L (X = heading, Z = up), metres.
///
/// 32 bytes: intensity and time are stored with NaN for "not recorded" (see
/// [`Point::intensity`], [`Point::time_s`]) rather than as `Option`s, which would make
/// it 48, since scans are held whole in memory.
#[derive(Debug, Clone, Copy)]
pub struct Point {
    /// X in the sensor frame, metres.
    pub x: f32,
    /// Y in the sensor frame, metres.
    pub y: f32,
    /// Z in the sensor frame (up), metres.
    pub z: f32,
    /// Row index (scan line or ring).
    pub row: u32,
    /// Column index (beam within the row).
    pub column: u32,
    /// Return intensity, sensor units; NaN if not recorded.
    intensity: f32,
    /// Acquisition time, seconds; NaN if not recorded.
    time_s: f64,
}

/// Field by field, an unrecorded intensity or time equal to an unrecorded one.
impl PartialEq for Point {
    fn eq(&self, o: &Self) -> bool {
        self.x == o.x
            && self.y == o.y
            && self.z == o.z
            && self.row == o.row
            && self.column == o.column
            && self.intensity() == o.intensity()
            && self.time_s() == o.time_s()
    }
}

impl Point {
    /// A point with no intensity and no time.
    pub fn new(x: f32, y: f32, z: f32, row: u32, column: u32) -> Self {
        Point {
            x,
            y,
            z,
            row,
            column,
            intensity: f32::NAN,
            time_s: f64::NAN,
        }
    }

    /// Return intensity, sensor units, if recorded.
    #[inline]
    pub fn intensity(&self) -> Option<f32> {
        (!self.intensity.is_nan()).then_some(self.intensity)
    }

    /// Acquisition time, seconds, if recorded.
    #[inline]
    pub fn time_s(&self) -> Option<f64> {
        (!self.time_s.is_nan()).then_some(self.time_s)
    }

    /// Sets the intensity (`None` or NaN: not recorded).
    pub fn set_intensity(&mut self, intensity: Option<f32>) {
        self.intensity = intensity.unwrap_or(f32::NAN);
    }

    /// Sets the time (`None` or NaN: not recorded).
    pub fn set_time_s(&mut self, time_s: Option<f64>) {
        self.time_s = time_s.unwrap_or(f64::NAN);
    }

    /// The point with this intensity.
    pub fn with_intensity(mut self, intensity: Option<f32>) -> Self {
        self.set_intensity(intensity);
        self
    }

    /// The point with this time.
    pub fn with_time_s(mut self, time_s: Option<f64>) -> Self {
        self.set_time_s(time_s);
        self
    }

    /// True when x, y and z are finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }

    /// Squared distance from the origin, m².
    #[inline]
    pub fn range_sq(&self) -> f32 {
        self.x * self.x + self.y * self.y + self.z * self.z
    }
}

/// One scan line: points of one row in ascending column order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Row {
    /// Row index.
    pub index: u32,
    /// Points, ascending column, one per column at most.
    pub points: Vec<Point>,
}

/// Whether a scan's rows come from the sensor or were rebuilt from geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RowSource {
    /// Row and column were recorded with the points.
    Real,
    /// Rows were built by binning angles seen from an origin ([`virtual_rows`]).
    Virtual,
}

/// A full 3D scan.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    /// Rows in ascending index; empty rows are omitted.
    pub rows: Vec<Row>,
    /// Acquisition time of the scan, seconds, if known.
    pub timestamp_s: Option<f64>,
    /// Where the rows come from.
    pub row_source: RowSource,
    /// Sensor position in the source file's coordinates, metres: points are stored
    /// relative to it, and results are shifted back by it when written.
    pub origin_m: [f64; 3],
}

/// Builds a [`Scan`] from points arriving in any order, placing each point in its row at
/// once (one copy of the points in memory, not two).
#[derive(Debug, Default)]
pub struct ScanBuilder {
    rows: std::collections::BTreeMap<u32, Vec<Point>>,
    /// Row that received the last point: a new row reserves as much as it holds, since
    /// neighbouring rows are alike and files come row by row (less doubling waste).
    last_row: Option<u32>,
}

impl ScanBuilder {
    /// An empty builder.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one point; non-finite coordinates are an error.
    pub fn push(&mut self, p: Point) -> Result<()> {
        if !p.is_finite() {
            return Err(Error::Input(format!(
                "point at row {}, column {} has a non-finite coordinate ({}, {}, {})",
                p.row, p.column, p.x, p.y, p.z
            )));
        }
        let hint = self
            .last_row
            .filter(|&r| r != p.row)
            .and_then(|r| self.rows.get(&r))
            .map_or(0, |v| v.len() + v.len() / 8);
        self.rows
            .entry(p.row)
            .or_insert_with(|| Vec::with_capacity(hint))
            .push(p);
        self.last_row = Some(p.row);
        Ok(())
    }

    /// Sorts each row by column, keeps the nearest point per column, and returns the scan.
    pub fn finish(self, row_source: RowSource) -> Scan {
        let rows = self
            .rows
            .into_iter()
            .map(|(index, mut points)| {
                tidy_row(&mut points);
                points.shrink_to_fit();
                Row { index, points }
            })
            .collect();
        Scan {
            rows,
            timestamp_s: None,
            row_source,
            origin_m: [0.0; 3],
        }
    }
}

/// Sorts the points of one row by column and keeps the nearest point per column.
pub fn tidy_row(points: &mut Vec<Point>) {
    points.sort_unstable_by(|a, b| {
        a.column
            .cmp(&b.column)
            .then(a.range_sq().total_cmp(&b.range_sq()))
    });
    points.dedup_by(|later, kept| later.column == kept.column);
}

impl Scan {
    /// Groups points into rows, sorts rows and columns.
    ///
    /// Where two points share a row and column, the one nearer the sensor is kept (as a
    /// range image would). Non-finite coordinates are an error: readers drop missing
    /// returns before they get here.
    pub fn from_points(mut points: Vec<Point>, row_source: RowSource) -> Result<Scan> {
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            let p = points[i];
            return Err(Error::Input(format!(
                "point {i} (row {}, column {}) has a non-finite coordinate ({}, {}, {})",
                p.row, p.column, p.x, p.y, p.z
            )));
        }
        points.sort_unstable_by(|a, b| {
            (a.row, a.column)
                .cmp(&(b.row, b.column))
                .then(a.range_sq().total_cmp(&b.range_sq()))
        });
        points.dedup_by(|later, kept| later.row == kept.row && later.column == kept.column);
        let mut rows: Vec<Row> = Vec::new();
        for p in points {
            match rows.last_mut() {
                Some(r) if r.index == p.row => r.points.push(p),
                _ => rows.push(Row {
                    index: p.row,
                    points: vec![p],
                }),
            }
        }
        Ok(Scan {
            rows,
            timestamp_s: None,
            row_source,
            origin_m: [0.0; 3],
        })
    }

    /// Number of points over all rows.
    #[inline]
    pub fn point_count(&self) -> usize {
        self.rows.iter().map(|r| r.points.len()).sum()
    }

    /// Iterates over all points, row by row.
    pub fn points(&self) -> impl Iterator<Item = &Point> + '_ {
        self.rows.iter().flat_map(|r| r.points.iter())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_decoded_point_takes_32_bytes() {
        // scripts/memory_check.sh measures peak RSS against point count × 32 bytes.
        assert_eq!(std::mem::size_of::<Point>(), 32);
    }

    #[test]
    fn from_points_sorts_and_keeps_nearest_duplicate() {
        let pts = vec![
            Point::new(5.0, 0.0, 0.0, 1, 3),
            Point::new(1.0, 0.0, 0.0, 0, 2),
            Point::new(2.0, 0.0, 0.0, 1, 3),
            Point::new(1.0, 1.0, 0.0, 1, 1),
        ];
        let s = Scan::from_points(pts, RowSource::Real).unwrap();
        assert_eq!(s.rows.len(), 2);
        assert_eq!(s.rows[1].points.len(), 2);
        assert_eq!(s.rows[1].points[0].column, 1);
        assert_eq!(s.rows[1].points[1].x, 2.0);
        assert_eq!(s.point_count(), 3);
    }

    #[test]
    fn from_points_rejects_nan() {
        let pts = vec![Point::new(f32::NAN, 0.0, 0.0, 0, 0)];
        assert!(Scan::from_points(pts, RowSource::Real).is_err());
    }
}
