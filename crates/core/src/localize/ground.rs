//! Ground feet: where each trunk axis meets the ground, from the ground points around it.
//!
//! A trunk's bottom end is where the scan's lowest row on it happened to fall: a row
//! step times the range above the ground at best, metres above it behind undergrowth or
//! on a slope. Neither is the same from two poses, yet the translation along
//! near-vertical trunks rests on it. The ground around the trunk is seen from both: per
//! trunk, the scan's points in an annulus around the axis are binned into cells (two
//! rings × twelve sectors), the lowest point of each cell kept, a plane fitted through
//! those minima (cells far above it — shrubs, leaves — dropped and the plane refitted),
//! and the plane's height at the axis gives the foot.

use super::landmark::Landmark;
use crate::geometry::{orthonormal_basis, Vec3};
use crate::scan::Scan;
use nalgebra::{Matrix3, Vector3};

/// Parameters of [`attach_ground_feet`].
#[derive(Debug, Clone, PartialEq)]
pub struct GroundParams {
    /// Annulus from `radius + inner_gap_m` … metres. Default 0.1.
    pub inner_gap_m: f64,
    /// … to `radius + outer_gap_m`, metres. Default 1.2.
    pub outer_gap_m: f64,
    /// Points from this far below the bottom end, metres. Default 4.
    pub below_bottom_m: f64,
    /// … to this far above it, metres. Default 1.
    pub above_bottom_m: f64,
    /// Fewest cells with a ground point. Default 5.
    pub min_cells: usize,
    /// Cells more than this above the plane are not ground, metres. Default 0.12.
    pub outlier_m: f64,
}

impl Default for GroundParams {
    fn default() -> Self {
        GroundParams {
            inner_gap_m: 0.1,
            outer_gap_m: 1.2,
            below_bottom_m: 4.0,
            above_bottom_m: 1.0,
            min_cells: 5,
            outlier_m: 0.12,
        }
    }
}

const SECTORS: usize = 12;
const RINGS: usize = 2;
const GRID_M: f64 = 1.0;
const MAX_GRID_SIDE: usize = 2048;

/// Fits h = a + b x + c y to `(x, y, h)` (least squares); `None` when singular.
fn fit_plane(cells: &[(f64, f64, f64)]) -> Option<Vector3<f64>> {
    let mut m = Matrix3::zeros();
    let mut v = Vector3::zeros();
    for &(x, y, h) in cells {
        let row = Vector3::new(1.0, x, y);
        m += row * row.transpose();
        v += row * h;
    }
    m.cholesky().map(|c| c.solve(&v))
}

/// Sets [`Landmark::ground_foot_m`] for each landmark of `scan` (same frame) whose
/// surrounding ground the scan saw; leaves it `None` otherwise.
pub fn attach_ground_feet(scan: &Scan, landmarks: &mut [Landmark], p: &GroundParams) {
    let n = landmarks.len();
    if n == 0 {
        return;
    }
    // Horizontal grid over the landmarks' reach, cell → landmarks. A landmark reaches
    // the XY box of its annulus centres over the height window, grown by the annulus.
    let boxes: Vec<[f64; 4]> = landmarks
        .iter()
        .map(|l| {
            let lo = l.bottom_m - l.direction * p.below_bottom_m;
            let hi = l.bottom_m + l.direction * p.above_bottom_m;
            let g = l.radius_m + p.outer_gap_m;
            [
                lo.x.min(hi.x) - g,
                lo.y.min(hi.y) - g,
                lo.x.max(hi.x) + g,
                lo.y.max(hi.y) + g,
            ]
        })
        .collect();
    let x0 = boxes.iter().map(|b| b[0]).fold(f64::INFINITY, f64::min);
    let y0 = boxes.iter().map(|b| b[1]).fold(f64::INFINITY, f64::min);
    let x1 = boxes.iter().map(|b| b[2]).fold(f64::NEG_INFINITY, f64::max);
    let y1 = boxes.iter().map(|b| b[3]).fold(f64::NEG_INFINITY, f64::max);
    if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
        return;
    }
    let nx = (((x1 - x0) / GRID_M).ceil() as usize).clamp(1, MAX_GRID_SIDE);
    let ny = (((y1 - y0) / GRID_M).ceil() as usize).clamp(1, MAX_GRID_SIDE);
    let cell_of = |x: f64, y: f64| -> Option<usize> {
        let (gx, gy) = ((x - x0) / GRID_M, (y - y0) / GRID_M);
        (gx >= 0.0 && gy >= 0.0 && (gx as usize) < nx && (gy as usize) < ny)
            .then(|| gx as usize * ny + gy as usize)
    };
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); nx * ny];
    for (i, b) in boxes.iter().enumerate() {
        let gx = |x: f64| (((x - x0) / GRID_M).floor().max(0.0) as usize).min(nx - 1);
        let gy = |y: f64| (((y - y0) / GRID_M).floor().max(0.0) as usize).min(ny - 1);
        for cx in gx(b[0])..=gx(b[2]) {
            for cy in gy(b[1])..=gy(b[3]) {
                grid[cx * ny + cy].push(i);
            }
        }
    }
    let bases: Vec<_> = landmarks
        .iter()
        .map(|l| orthonormal_basis(l.direction).expect("unit direction"))
        .collect();
    // Lowest height (along the axis, from the bottom end) per cell, with the cell point.
    let mut lowest = vec![[(f64::INFINITY, 0.0, 0.0); SECTORS * RINGS]; n];
    for pt in scan.points() {
        let q = Vec3::new(pt.x as f64, pt.y as f64, pt.z as f64);
        let Some(cell) = cell_of(q.x, q.y) else {
            continue;
        };
        for &i in &grid[cell] {
            let l = &landmarks[i];
            let v = q - l.bottom_m;
            let h = v.dot(&l.direction);
            if h < -p.below_bottom_m || h > p.above_bottom_m {
                continue;
            }
            let (x, y) = (v.dot(&bases[i].u), v.dot(&bases[i].v));
            let r = (x * x + y * y).sqrt() - l.radius_m;
            if r < p.inner_gap_m || r > p.outer_gap_m {
                continue;
            }
            let ring = (((r - p.inner_gap_m) / (p.outer_gap_m - p.inner_gap_m) * RINGS as f64)
                as usize)
                .min(RINGS - 1);
            let a = y.atan2(x) + std::f64::consts::PI;
            let sector = ((a / std::f64::consts::TAU * SECTORS as f64) as usize).min(SECTORS - 1);
            let cell = &mut lowest[i][ring * SECTORS + sector];
            if h < cell.0 {
                *cell = (h, x, y);
            }
        }
    }
    for (l, cells) in landmarks.iter_mut().zip(&lowest) {
        let mut pts: Vec<(f64, f64, f64)> = cells
            .iter()
            .filter(|c| c.0.is_finite())
            .map(|&(h, x, y)| (x, y, h))
            .collect();
        l.ground_foot_m = None;
        for _ in 0..3 {
            if pts.len() < p.min_cells {
                break;
            }
            let Some(c) = fit_plane(&pts) else { break };
            let before = pts.len();
            pts.retain(|&(x, y, h)| h - (c[0] + c[1] * x + c[2] * y) <= p.outlier_m);
            if pts.len() == before {
                l.ground_foot_m = Some(l.bottom_m + l.direction * c[0]);
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::{Point, RowSource};

    #[test]
    fn finds_a_sloped_ground_under_a_high_bottom() {
        // Ground z = 0.2 x − 1, a vertical trunk at (5, 0) whose bottom end is 1.5 m up.
        let mut pts = Vec::new();
        let mut col = 0;
        for i in 0..60 {
            for j in 0..60 {
                let (x, y) = (3.0 + i as f64 * 0.07, -2.0 + j as f64 * 0.07);
                if ((x - 5.0).powi(2) + y * y).sqrt() < 0.25 {
                    continue;
                }
                let z = 0.2 * x - 1.0;
                pts.push(Point::new(x as f32, y as f32, z as f32, 0, col));
                col += 1;
            }
        }
        // A shrub cell above the ground.
        pts.push(Point::new(5.5, 0.4, 0.8, 0, col));
        let scan = Scan::from_points(pts, RowSource::Real).unwrap();
        let bottom = Vec3::new(5.0, 0.0, 1.5);
        let mut l = [Landmark::new(bottom, bottom + Vec3::z() * 4.0, 0.2).unwrap()];
        attach_ground_feet(&scan, &mut l, &GroundParams::default());
        let foot = l[0].ground_foot_m.expect("ground seen");
        assert!((foot - Vec3::new(5.0, 0.0, 0.0)).norm() < 0.03, "{foot:?}");
    }
}
