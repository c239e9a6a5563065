//! The decimated points a report keeps of each scan: the top-down map, a slice around
//! breast height above the scan's ground model, and the side view.

use crate::scan::Scan;
use crate::PLOT_MAP_HALF_M;
use trunkline_core::stems::{build_dtm, StemParams};

/// Decimated points kept per scan for its top-down map.
pub const MAP_POINTS: usize = 3000;
/// Lowest point height kept in the map of a scan without a ground model, metres in the
/// sensor frame (the paper's sensor is about 1 m above the ground, so the map is a slice
/// from 0.5 m to 2.5 m above it).
pub const MAP_SLICE_MIN_Z_M: f32 = -0.5;
/// Highest point height kept in a map, metres in the sensor frame.
pub const MAP_SLICE_MAX_Z_M: f32 = 1.5;
/// Decimated points of a scan, sensor frame (relative to the scan origin), metres.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointSample {
    /// The kept points.
    pub points: Vec<[f32; 3]>,
    /// Points the sample was drawn from.
    pub of: u64,
}

/// Decimated map points of a scan: x, y relative to `center_m` (itself in the scan's
/// frame), centimetres (i16: ±327 m), so that a summary costs little memory (4 bytes a
/// point).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapSample {
    /// The kept points, cm from `center_m`.
    pub xy_cm: Vec<[i16; 2]>,
    /// Points the sample was drawn from.
    pub of: u64,
    /// Where the sample is centred, in the scan's frame, metres.
    pub center_m: [f64; 2],
    /// The height slice the points were taken from.
    pub slice: MapSlice,
}

impl MapSample {
    /// The points in metres, in the scan's frame.
    pub fn points_m(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let [cx, cy] = self.center_m;
        self.xy_cm
            .iter()
            .map(move |p| (cx + p[0] as f64 / 100.0, cy + p[1] as f64 / 100.0))
    }
}

/// The height slice of a map: above the ground model, or, for a single scan whose
/// ground could not be modelled, in the sensor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapSlice {
    /// Lowest height kept, metres.
    pub min_m: f64,
    /// Highest height kept, metres.
    pub max_m: f64,
    /// Heights are above the ground model (else z in the sensor frame).
    pub above_ground: bool,
}

impl Default for MapSlice {
    fn default() -> Self {
        MapSlice {
            min_m: MAP_SLICE_MIN_Z_M as f64,
            max_m: MAP_SLICE_MAX_Z_M as f64,
            above_ground: false,
        }
    }
}

impl MapSlice {
    /// [`PLOT_MAP_HALF_M`] either side of `breast_height_m`, above the ground.
    pub fn around_breast_height(breast_height_m: f64) -> Self {
        MapSlice {
            min_m: breast_height_m - PLOT_MAP_HALF_M,
            max_m: breast_height_m + PLOT_MAP_HALF_M,
            above_ground: true,
        }
    }

    /// The slice in words (`between 0.8 m and 1.8 m above the ground`).
    pub fn describe(&self) -> String {
        format!(
            "between {} m and {} m {}",
            self.min_m,
            self.max_m,
            if self.above_ground {
                "above the ground"
            } else {
                "in height in the sensor frame"
            }
        )
    }
}

/// A single scan's map: the points 0.5 m either side of breast height above a ground
/// model of the scan (the stem pipeline's, on all its points) where one can be built
/// and measured a tenth of its cells; else the slice [`MAP_SLICE_MIN_Z_M`] to
/// [`MAP_SLICE_MAX_Z_M`] in the sensor frame.
pub fn map_of_scan(scan: &Scan, stems: &StemParams) -> MapSample {
    let pts: Vec<[f64; 3]> = scan
        .points()
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
        .map(|p| [p.x as f64, p.y as f64, p.z as f64])
        .collect();
    let dtm = build_dtm(&pts, stems)
        .ok()
        .filter(|d| 10 * (0..d.z_m.len()).filter(|&i| d.measured(i)).count() >= d.z_m.len());
    let slice = match dtm {
        Some(_) => MapSlice::around_breast_height(stems.breast_height_m),
        None => MapSlice::default(),
    };
    let height = |q: &[f64; 3]| {
        dtm.as_ref()
            .map_or(q[2], |d| q[2] - d.height_at(q[0], q[1]))
    };
    slice_map(|| pts.iter().copied(), height, slice, [0.0; 2])
}

/// The map of the points (`points()` walks them, twice) whose `height` lies in `slice`:
/// at most [`MAP_POINTS`] of them, evenly taken, in cm relative to `center_m`.
pub(crate) fn slice_map<I>(
    points: impl Fn() -> I,
    height: impl Fn(&[f64; 3]) -> f64,
    slice: MapSlice,
    center_m: [f64; 2],
) -> MapSample
where
    I: Iterator<Item = [f64; 3]>,
{
    let keep = |q: &[f64; 3]| (slice.min_m..=slice.max_m).contains(&height(q));
    let n = points().filter(|q| keep(q)).count();
    let step = n.div_ceil(MAP_POINTS).max(1);
    let cm = |v: f64| (v * 100.0).round().clamp(i16::MIN as f64, i16::MAX as f64) as i16;
    MapSample {
        xy_cm: points()
            .filter(|q| keep(q))
            .step_by(step)
            .map(|q| [cm(q[0] - center_m[0]), cm(q[1] - center_m[1])])
            .collect(),
        of: n as u64,
        center_m,
        slice,
    }
}

/// Every `step`-th point so that at most `max` remain.
pub(crate) fn sample<'a, I>(points: I, total: usize, max: usize) -> PointSample
where
    I: Iterator<Item = &'a crate::scan::Point>,
{
    let step = total.div_ceil(max.max(1)).max(1);
    PointSample {
        points: points.step_by(step).map(|p| [p.x, p.y, p.z]).collect(),
        of: total as u64,
    }
}
