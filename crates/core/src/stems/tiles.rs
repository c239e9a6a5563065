//! The stem pipeline on a large cloud, tile by tile: square tiles of `tile_size_m`, each
//! with the points of a border of [`tile_overlap_m`] around it, run independently (in
//! parallel) on one ground model of the whole cloud (so the ground is continuous across
//! tile borders); a tile keeps the stems whose breast-height position lies in it.
//!
//! The border holds the whole of any stem standing in the tile: from its breast-height
//! position a stem within the tilt limit reaches `(max_height_m − min_height_m) ·
//! tan(max_tilt_rad)` sideways over the height band, plus its radius and a DBSCAN
//! neighbourhood. A tile also keeps the stems just outside it (within
//! [`CLAIM_MARGIN_M`]): a stem on a tile border, found by both tiles, is then kept once
//! by the one-stem-per-place rule of the untiled pipeline applied across tiles (the
//! stem with more circles, then the tile that holds its position), and none is lost to
//! a position that moves by rounding between the two tiles' fits.

use super::dtm::Dtm;
use super::height_band::HeightBand;
use super::params::StemParams;
use super::{finish_run, stands_at_kept, stems_in, StemRun, StemStats};
use crate::{Error, Result};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// How far outside its own square a tile keeps stems, metres.
pub const CLAIM_MARGIN_M: f64 = 0.25;

/// Most tiles of one cloud.
const MAX_TILES: usize = 1_000_000;

/// Called with (tiles done, tiles) as tiles finish, from any thread.
pub type TileProgress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Width of the border of points around a tile, metres: `max_radius_m + (max_height_m −
/// min_height_m)·tan(max_tilt_rad) + cluster_eps_m +` [`CLAIM_MARGIN_M`] (2.18 m at the
/// defaults).
pub fn tile_overlap_m(p: &StemParams) -> f64 {
    p.max_radius_m
        + (p.max_height_m - p.min_height_m) * p.max_tilt_rad.tan()
        + p.cluster_eps_m
        + CLAIM_MARGIN_M
}

/// One tile: its square (infinite on the outer sides) and the rectangle of points it
/// takes.
#[derive(Debug, Clone, Copy)]
struct Tile {
    own: [f64; 4],
    take: [f64; 4],
}

fn layout(extent: [f64; 4], p: &StemParams) -> Result<Vec<Tile>> {
    let [x0, y0, x1, y1] = extent;
    let side = p.tile_size_m;
    let count = |lo: f64, hi: f64| (((hi - lo) / side).ceil() as usize).max(1);
    let (nx, ny) = (count(x0, x1), count(y0, y1));
    if nx.saturating_mul(ny) > MAX_TILES {
        return Err(Error::Input(format!(
            "stems: {nx} × {ny} tiles of {side} m exceed {MAX_TILES}; raise stems.tile_size_m"
        )));
    }
    let overlap = tile_overlap_m(p);
    let edge = |lo: f64, k: usize, n: usize| -> (f64, f64) {
        let a = if k == 0 {
            f64::NEG_INFINITY
        } else {
            lo + k as f64 * side
        };
        let b = if k + 1 == n {
            f64::INFINITY
        } else {
            lo + (k + 1) as f64 * side
        };
        (a, b)
    };
    let mut tiles = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let (ax, bx) = edge(x0, i, nx);
            let (ay, by) = edge(y0, j, ny);
            tiles.push(Tile {
                own: [ax, ay, bx, by],
                take: [
                    ax.max(x0) - overlap,
                    ay.max(y0) - overlap,
                    bx.min(x1) + overlap,
                    by.min(y1) + overlap,
                ],
            });
        }
    }
    Ok(tiles)
}

/// Distance of (x, y) outside the rectangle `r`, metres (0 inside; the sides are
/// half-open: [min, max)).
fn outside(r: &[f64; 4], x: f64, y: f64) -> f64 {
    let dx = if x < r[0] {
        r[0] - x
    } else if x >= r[2] {
        x - r[2]
    } else {
        0.0
    };
    let dy = if y < r[1] {
        r[1] - y
    } else if y >= r[3] {
        y - r[3]
    } else {
        0.0
    };
    dx.max(dy)
}

/// Runs the stem pipeline on the points of `band` tile by tile on their ground model
/// `dtm` ([`super::BandCloud::dtm`], built in `ground_s` seconds; `band` is
/// [`HeightBand::new`] of the cloud on it), tiles in parallel; `progress` hears
/// of each finished tile. The result is that of [`super::extract_stems`] on the whole
/// cloud: trunks nearest the origin first; the slice counts and stage times are summed
/// over the tiles (points of the borders counted in each tile that takes them).
///
/// Errors: invalid parameters, more than a million tiles, the store of a band written
/// out fails.
pub fn extract_stems_tiled(
    band: &HeightBand,
    dtm: Dtm,
    ground_s: f64,
    params: &StemParams,
    progress: TileProgress<'_>,
) -> Result<StemRun> {
    params.validate()?;
    let extent = band.extent_m();
    let tiles = if extent.iter().all(|v| v.is_finite()) {
        layout(extent, params)?
    } else {
        Vec::new()
    };
    let done = AtomicUsize::new(0);
    let parts: Vec<(usize, super::StemPart)> = tiles
        .par_iter()
        .enumerate()
        .map(|(k, tile)| {
            let (points, heights) = band.points_in(tile.take)?;
            let mut part = stems_in(&points, &heights, &dtm, params);
            part.trunks.retain(|(t, _)| {
                t.dbh.as_ref().is_some_and(|d| {
                    outside(&tile.own, d.position_m.x, d.position_m.y) <= CLAIM_MARGIN_M
                })
            });
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, tiles.len());
            Ok((k, part))
        })
        .collect::<Result<_>>()?;
    let mut stats = StemStats {
        ground_s,
        ..StemStats::default()
    };
    let mut candidates: Vec<(u32, f64, usize, super::TrunkCircles)> = Vec::new();
    for (k, part) in parts {
        let s = part.stats;
        stats.slices.slices += s.slices.slices;
        stats.slices.points += s.slices.points;
        stats.slices.clusters += s.slices.clusters;
        stats.slices.circles += s.slices.circles;
        stats.chains += s.chains;
        stats.slices_s += s.slices_s;
        stats.stack_s += s.stack_s;
        for tc in part.trunks {
            let d = tc.0.dbh.as_ref().map_or(0.0, |d| {
                outside(&tiles[k].own, d.position_m.x, d.position_m.y)
            });
            candidates.push((tc.0.circles, d, k, tc));
        }
    }
    // One stem per place across tiles: more circles first, then the owning tile.
    candidates.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut trunks: Vec<super::TrunkCircles> = Vec::new();
    for (_, _, _, tc) in candidates {
        let Some(d) = tc.0.dbh.as_ref() else { continue };
        if !stands_at_kept(&trunks, &d.position_m, tc.0.radius_m) {
            trunks.push(tc);
        }
    }
    Ok(finish_run(trunks, dtm, stats, band.seen()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_cover_the_plane_once_and_take_their_borders() {
        let p = StemParams {
            tile_size_m: 10.0,
            ..StemParams::default()
        };
        let overlap = tile_overlap_m(&p);
        assert!((overlap - 2.177).abs() < 0.001, "{overlap}");
        let tiles = layout([-3.0, 2.0, 21.0, 11.0], &p).unwrap();
        assert_eq!(tiles.len(), 3);
        // Every position, inside the extent or not, is owned by exactly one tile.
        for k in 0..400 {
            let (x, y) = (-10.0 + k as f64 * 0.097, 6.0 - k as f64 * 0.05);
            let owners = tiles
                .iter()
                .filter(|t| outside(&t.own, x, y) == 0.0)
                .count();
            assert_eq!(owners, 1, "({x}, {y})");
        }
        // The middle tile takes 7..17 plus its borders, the whole extent in y.
        let m = tiles[1].take;
        assert!((m[0] - (7.0 - overlap)).abs() < 1e-9 && (m[2] - (17.0 + overlap)).abs() < 1e-9);
        assert!(m[1] <= 2.0 - overlap && m[3] >= 11.0 + overlap);
        assert_eq!(layout([0.0, 0.0, 5.0, 5.0], &p).unwrap().len(), 1);
    }
}
