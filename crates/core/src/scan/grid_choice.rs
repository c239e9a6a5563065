//! Choosing the virtual-row grid of an unorganised single-viewpoint cloud from the cloud
//! itself (docs/stems.md, "Unorganised, one viewpoint").
//!
//! A scanner's beams lie on a lattice in its own angular coordinates. Binned with the
//! right projection and steps, the cloud keeps nearly every point in a cell of its own,
//! and a cell's row neighbour is the next beam, usually on the same surface. Binned with
//! the wrong projection, the estimated steps come out coarse (many points collapse into
//! one cell) or the lattice is scrambled (neighbouring cells hold returns of unrelated
//! beams, or none). [`grid_coherence`] measures both; [`choose_grid`] estimates the steps
//! for each candidate projection ([`estimate_angular_step`]) and keeps the most coherent.

use super::virtual_rows::{bin_cells, estimate_angular_step, Projection, VirtualGrid};
use crate::{Error, Result};

/// Largest incidence angle at which two neighbouring returns still count as one
/// continuous surface, radians: their gap may then be up to r·δ / cos ι, r the larger
/// range and δ the column step; a larger gap is a depth jump. Our choice: 80°, grazing
/// ground at a few metres' range stays continuous.
pub const MAX_INCIDENCE_RAD: f64 = 80.0 * std::f64::consts::PI / 180.0;

/// Above this many points, [`grid_coherence`] measures blocks of 64 columns chosen by a
/// hash (whole blocks, so the local density and the neighbours are the cloud's own).
const SAMPLE_ABOVE_POINTS: usize = 2_000_000;

/// Columns per sampled block.
const BLOCK_COLUMNS_LOG2: u32 = 6;

/// How well a grid holds a cloud.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GridCoherence {
    /// Points measured (all usable points, or a block sample of a large cloud).
    pub points: u64,
    /// Occupied cells over points: the share of points kept, one per cell.
    pub kept_share: f64,
    /// Share of occupied cells whose next column in the same row is occupied by a
    /// return on the same surface ([`MAX_INCIDENCE_RAD`]).
    pub continuous_share: f64,
    /// Share of the rows between the first and the last occupied one that hold a
    /// point: a row step finer than the scanner's leaves rows empty.
    pub row_share: f64,
    /// `kept_share × continuous_share × row_share`: 1 for a perfect lattice.
    pub score: f64,
}

/// One candidate grid and how coherent it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridCandidate {
    /// The grid (steps estimated from the cloud unless given).
    pub grid: VirtualGrid,
    /// Its coherence.
    pub coherence: GridCoherence,
}

/// What the caller fixes; `None` fields are chosen from the cloud.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GridRequest {
    /// Projection, or `None` to choose the more coherent one.
    pub projection: Option<Projection>,
    /// Row step, radians, or `None` to estimate it.
    pub row_step_rad: Option<f64>,
    /// Column step, radians, or `None` to estimate it.
    pub col_step_rad: Option<f64>,
}

/// The grid chosen for a cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridChoice {
    /// The grid used.
    pub chosen: GridCandidate,
    /// The other projection, when the projection was chosen from the cloud and its
    /// steps could be estimated.
    pub other: Option<GridCandidate>,
    /// The projection was chosen from the cloud (not given).
    pub projection_from_cloud: bool,
    /// At least one step was estimated from the cloud (not given).
    pub steps_from_cloud: bool,
}

/// Measures how coherent a cloud is on `grid` (see [`GridCoherence`]). Points at the
/// origin are skipped; a cloud without any other point measures 0 everywhere.
///
/// Errors: those of the binning (non-positive steps, non-finite origin or points).
pub fn grid_coherence(points: &[[f64; 3]], grid: &VirtualGrid) -> Result<GridCoherence> {
    let mut cells = bin_cells(points, grid)?;
    if cells.len() > SAMPLE_ABOVE_POINTS {
        let keep_one_in = (cells.len() / SAMPLE_ABOVE_POINTS + 1) as u64;
        cells.retain(|c| {
            let block = ((c.row as u64) << 32) | (c.column >> BLOCK_COLUMNS_LOG2) as u64;
            (block.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40) % keep_one_in == 0
        });
    }
    let n = cells.len();
    if n == 0 {
        return Ok(GridCoherence {
            points: 0,
            kept_share: 0.0,
            continuous_share: 0.0,
            row_share: 0.0,
            score: 0.0,
        });
    }
    let range_sq = |p: &[f64; 3]| p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
    cells.sort_unstable_by(|a, b| {
        (a.row, a.column)
            .cmp(&(b.row, b.column))
            .then(range_sq(&a.xyz).total_cmp(&range_sq(&b.xyz)))
    });
    cells.dedup_by(|later, kept| later.row == kept.row && later.column == kept.column);
    // Gap allowed per metre of range between neighbours one column apart.
    let gap_per_m = grid.col_step_rad.tan() / MAX_INCIDENCE_RAD.cos();
    let continuous = cells
        .windows(2)
        .filter(|w| {
            let (a, b) = (&w[0], &w[1]);
            if a.row != b.row || a.column + 1 != b.column {
                return false;
            }
            let gap_sq = (0..3).map(|k| (a.xyz[k] - b.xyz[k]).powi(2)).sum::<f64>();
            let r_sq = range_sq(&a.xyz).max(range_sq(&b.xyz));
            gap_sq <= gap_per_m * gap_per_m * r_sq
        })
        .count();
    let kept_share = cells.len() as f64 / n as f64;
    let continuous_share = continuous as f64 / cells.len() as f64;
    let rows_occupied = 1 + cells.windows(2).filter(|w| w[0].row != w[1].row).count();
    let row_span = (cells[cells.len() - 1].row - cells[0].row) as usize + 1;
    let row_share = rows_occupied as f64 / row_span as f64;
    Ok(GridCoherence {
        points: n as u64,
        kept_share,
        continuous_share,
        row_share,
        score: kept_share * continuous_share * row_share,
    })
}

/// Chooses the virtual-row grid of an unorganised cloud seen from `origin_m`: for each
/// projection not ruled out by `request`, the steps not given are estimated from the
/// cloud ([`estimate_angular_step`]) and the grid's coherence is measured
/// ([`grid_coherence`]); the highest score wins (spinning on a tie).
///
/// Errors: a non-finite origin, non-finite points, given steps that are not positive,
/// or too few usable points (fewer than 10 away from the origin) to estimate a step
/// that was not given.
pub fn choose_grid(
    points: &[[f64; 3]],
    origin_m: [f64; 3],
    request: &GridRequest,
) -> Result<GridChoice> {
    if !origin_m.iter().all(|v| v.is_finite()) {
        return Err(Error::param("origin", "must be finite"));
    }
    if let Some(i) = points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(Error::Input(format!(
            "point {i} has a non-finite coordinate"
        )));
    }
    let projections: &[Projection] = match &request.projection {
        Some(p) => std::slice::from_ref(p),
        None => &[Projection::Spinning, Projection::Nodding],
    };
    let steps_from_cloud = request.row_step_rad.is_none() || request.col_step_rad.is_none();
    let mut candidates: Vec<GridCandidate> = Vec::with_capacity(2);
    for &projection in projections {
        let steps = match (request.row_step_rad, request.col_step_rad) {
            (Some(r), Some(c)) => Some((r, c)),
            (r, c) => estimate_angular_step(points, origin_m, projection)
                .map(|s| (r.unwrap_or(s.row_step_rad), c.unwrap_or(s.col_step_rad))),
        };
        let Some((row_step_rad, col_step_rad)) = steps else {
            continue;
        };
        let grid = VirtualGrid {
            projection,
            origin_m,
            row_step_rad,
            col_step_rad,
        };
        let coherence = grid_coherence(points, &grid)?;
        candidates.push(GridCandidate { grid, coherence });
    }
    if candidates.is_empty() {
        let usable = points
            .iter()
            .filter(|p| (0..3).any(|k| p[k] != origin_m[k]))
            .count();
        return Err(Error::Input(format!(
            "{usable} points away from the origin: too few to estimate the virtual-row steps \
             (at least 10 are needed, or give both steps)"
        )));
    }
    let best = (0..candidates.len())
        .reduce(|a, b| {
            if candidates[b].coherence.score > candidates[a].coherence.score {
                b
            } else {
                a
            }
        })
        .unwrap_or(0);
    let chosen = candidates[best];
    let other = (candidates.len() > 1).then(|| candidates[1 - best]);
    Ok(GridChoice {
        chosen,
        other,
        projection_from_cloud: request.projection.is_none(),
        steps_from_cloud,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(projection: Projection, row_deg: f64, col_deg: f64) -> VirtualGrid {
        VirtualGrid {
            projection,
            origin_m: [0.0; 3],
            row_step_rad: row_deg.to_radians(),
            col_step_rad: col_deg.to_radians(),
        }
    }

    /// A cylinder wall of radius 8 m around the origin seen by 16 rings 2° apart with
    /// columns every 0.5°: a perfect spinning lattice.
    fn ringed_wall() -> Vec<[f64; 3]> {
        let mut pts = Vec::new();
        for ring in 0..16 {
            let e = (-15.0 + 2.0 * ring as f64).to_radians();
            for c in 0..720 {
                let a = (c as f64 * 0.5).to_radians();
                let r = 8.0 / e.cos();
                pts.push([r * e.cos() * a.cos(), r * e.cos() * a.sin(), r * e.sin()]);
            }
        }
        pts
    }

    #[test]
    fn coherence_of_a_perfect_lattice_by_brute_force() {
        let pts = ringed_wall();
        let c = grid_coherence(&pts, &grid(Projection::Spinning, 2.0, 0.5)).unwrap();
        assert_eq!(c.points, pts.len() as u64);
        assert_eq!(c.kept_share, 1.0);
        // Each ring has 720 cells in a row of 720 columns (−180°..179.5°): 719 have a
        // right neighbour; the wall is at equal range, so all of those are continuous.
        let expected = 719.0 / 720.0;
        assert!((c.continuous_share - expected).abs() < 1e-12, "{c:?}");
        assert!((c.score - expected).abs() < 1e-12);
    }

    #[test]
    fn coarse_cells_lose_points_and_fine_cells_lose_neighbours() {
        let pts = ringed_wall();
        let coarse = grid_coherence(&pts, &grid(Projection::Spinning, 2.0, 1.0)).unwrap();
        // Two columns per cell: half the points kept.
        assert!((coarse.kept_share - 0.5).abs() < 0.01, "{coarse:?}");
        let fine = grid_coherence(&pts, &grid(Projection::Spinning, 2.0, 0.25)).unwrap();
        assert_eq!(fine.kept_share, 1.0);
        // Every other column is empty: no occupied cell has an occupied neighbour.
        assert!(fine.continuous_share < 0.01, "{fine:?}");
    }

    #[test]
    fn a_fine_row_step_leaves_rows_empty() {
        let pts = ringed_wall();
        let c = grid_coherence(&pts, &grid(Projection::Spinning, 1.0, 0.5)).unwrap();
        // 16 rings on rows 0, 2, …, 30: 16 of 31 rows occupied.
        assert!((c.row_share - 16.0 / 31.0).abs() < 1e-12, "{c:?}");
        assert!((c.score - c.kept_share * c.continuous_share * c.row_share).abs() < 1e-15);
    }

    #[test]
    fn a_depth_jump_is_not_continuous() {
        // Two returns one column (1°) apart, at 5 m and 10 m: gap ≈ 5 m, far above
        // 10 m · tan 1° / cos 80° ≈ 1.0 m.
        let a = 1f64.to_radians();
        let pts = [[5.0, 0.0, 0.0], [10.0 * a.cos(), 10.0 * a.sin(), 0.0]];
        let c = grid_coherence(&pts, &grid(Projection::Spinning, 1.0, 1.0)).unwrap();
        assert_eq!(c.kept_share, 1.0);
        assert_eq!(c.continuous_share, 0.0);
        // At 10 m and 10.5 m the gap (≈ 0.52 m) is within the bound.
        let pts = [[10.0, 0.0, 0.0], [10.5 * a.cos(), 10.5 * a.sin(), 0.0]];
        let c = grid_coherence(&pts, &grid(Projection::Spinning, 1.0, 1.0)).unwrap();
        assert_eq!(c.continuous_share, 0.5);
    }

    #[test]
    fn a_ringed_cloud_chooses_spinning_and_its_steps() {
        let pts = ringed_wall();
        let ch = choose_grid(&pts, [0.0; 3], &GridRequest::default()).unwrap();
        assert_eq!(ch.chosen.grid.projection, Projection::Spinning);
        assert!(ch.projection_from_cloud && ch.steps_from_cloud);
        assert!((ch.chosen.grid.row_step_rad.to_degrees() - 2.0).abs() < 0.01);
        assert!((ch.chosen.grid.col_step_rad.to_degrees() - 0.5).abs() < 0.01);
        let other = ch.other.unwrap();
        assert!(other.coherence.score < ch.chosen.coherence.score);
    }

    #[test]
    fn given_projection_and_steps_are_kept() {
        let pts = ringed_wall();
        let req = GridRequest {
            projection: Some(Projection::Nodding),
            row_step_rad: Some(0.01),
            col_step_rad: Some(0.02),
        };
        let ch = choose_grid(&pts, [0.0; 3], &req).unwrap();
        assert_eq!(ch.chosen.grid.projection, Projection::Nodding);
        assert_eq!(ch.chosen.grid.row_step_rad, 0.01);
        assert_eq!(ch.chosen.grid.col_step_rad, 0.02);
        assert!(ch.other.is_none());
        assert!(!ch.projection_from_cloud && !ch.steps_from_cloud);
    }

    #[test]
    fn degenerate_clouds_are_errors_or_trivial() {
        let req = GridRequest::default();
        // Empty, one point, all at the origin: too few to estimate the steps.
        for pts in [vec![], vec![[1.0, 2.0, 3.0]], vec![[0.0; 3]; 50]] {
            let e = choose_grid(&pts, [0.0; 3], &req).unwrap_err().to_string();
            assert!(e.contains("too few"), "{e}");
        }
        // NaN and infinite coordinates, a NaN origin.
        let mut pts = ringed_wall();
        pts[7] = [f64::NAN, 0.0, 0.0];
        assert!(choose_grid(&pts, [0.0; 3], &req).is_err());
        pts[7] = [f64::INFINITY, 0.0, 0.0];
        assert!(choose_grid(&pts, [0.0; 3], &req).is_err());
        assert!(choose_grid(&ringed_wall(), [f64::NAN, 0.0, 0.0], &req).is_err());
        // All points on one ray: one cell, no neighbour, no panic.
        let ray: Vec<[f64; 3]> = (1..100).map(|i| [i as f64, 0.5 * i as f64, 0.0]).collect();
        let ch = choose_grid(&ray, [0.0; 3], &req).unwrap();
        assert_eq!(ch.chosen.coherence.continuous_share, 0.0);
        assert!(ch.chosen.coherence.kept_share <= 1.0 / 99.0 + 1e-12);
        // Given steps with too few points are fine: the grid needs no estimate.
        let given = GridRequest {
            projection: None,
            row_step_rad: Some(0.01),
            col_step_rad: Some(0.01),
        };
        let ch = choose_grid(&[[1.0, 0.0, 0.0]], [0.0; 3], &given).unwrap();
        assert_eq!(ch.chosen.coherence.kept_share, 1.0);
        // A non-positive given step is an error.
        let bad = GridRequest {
            row_step_rad: Some(0.0),
            ..given
        };
        assert!(choose_grid(&ringed_wall(), [0.0; 3], &bad).is_err());
    }
}
