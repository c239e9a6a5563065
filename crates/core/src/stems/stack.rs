//! Stage 3 — stacking: slice circles chained upwards into stems, one axis per stem
//! ([`crate::geometry::fit_line3`]) and the radii re-fitted in planes perpendicular to
//! it.
//!
//! Chaining runs bottom-up: a circle extends the chain whose predicted centre (the line
//! through its last circles, or its last centre) is nearest, within the centre-shift and
//! radius-change tolerances, over at most `max_gap_slices` skipped slices; otherwise it
//! starts a chain. Chains split by occlusion are then joined when one continues the
//! other's line with a similar radius.

use super::params::StemParams;
use super::slices::SliceCircle;
use crate::geometry::{
    fit_circle_geometric, fit_line3, orthonormal_basis, CircleFit, Line3, Vec2, Vec3,
};

/// Circles used to predict a chain's next centre.
const PREDICT_CIRCLES: usize = 5;

/// A stem: its circles and axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Stem {
    /// Indices of its circles in the slice-circle list, bottom-up.
    pub circles: Vec<usize>,
    /// Axis through the re-fitted centres, pointing up.
    pub axis: Line3,
    /// Re-fitted radius per circle (same order), metres.
    pub radii_m: Vec<f64>,
    /// Median of `radii_m`, metres.
    pub radius_m: f64,
    /// Chains joined into the stem.
    pub chains: u32,
}

fn centre3(c: &SliceCircle) -> Vec3 {
    Vec3::new(c.center_m.x, c.center_m.y, c.z_m)
}

/// What a chain predicts from: the line through its last circles (when it has two or
/// more and a line fits) and its last centre.
struct Predictor {
    line: Option<Line3>,
    last: Vec2,
}

impl Predictor {
    fn of(chain: &[usize], circles: &[SliceCircle]) -> Predictor {
        let tail = &chain[chain.len().saturating_sub(PREDICT_CIRCLES)..];
        let line = (tail.len() >= 2)
            .then(|| {
                let pts: Vec<Vec3> = tail.iter().map(|&k| centre3(&circles[k])).collect();
                fit_line3(&pts).map(|f| f.line)
            })
            .flatten();
        Predictor {
            line,
            last: circles[*chain.last().unwrap_or(&0)].center_m,
        }
    }

    /// Horizontal position the chain predicts at height `z_m`.
    fn at(&self, z_m: f64) -> Vec2 {
        match self.line.and_then(|l| l.at_height(z_m)) {
            Some(p) => Vec2::new(p.x, p.y),
            None => self.last,
        }
    }
}

fn radius_ok(a: f64, b: f64, share: f64) -> bool {
    (a - b).abs() <= share * a.max(b) + 0.01
}

/// Chains the circles bottom-up.
pub fn chain_circles(circles: &[SliceCircle], p: &StemParams) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..circles.len()).collect();
    order.sort_by_key(|&k| circles[k].slice);
    let mut chains: Vec<Vec<usize>> = Vec::new();
    let mut i = 0;
    while i < order.len() {
        let s = circles[order[i]].slice;
        let mut j = i;
        while j < order.len() && circles[order[j]].slice == s {
            j += 1;
        }
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (ci, chain) in chains.iter().enumerate() {
            let head = &circles[*chain.last().unwrap_or(&0)];
            let gap = s.saturating_sub(head.slice);
            if gap == 0 || gap > p.max_gap_slices + 1 {
                continue;
            }
            let predictor = Predictor::of(chain, circles);
            for &k in &order[i..j] {
                let c = &circles[k];
                let dz = c.z_m - head.z_m;
                let tol = if chain.len() >= 2 {
                    p.max_centre_shift_m
                } else {
                    p.max_centre_shift_m + dz.abs() * p.max_tilt_rad.tan()
                };
                let d = (predictor.at(c.z_m) - c.center_m).norm();
                if d <= tol && radius_ok(c.radius_m, head.radius_m, p.max_radius_change) {
                    pairs.push((d, ci, k));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut chain_used = vec![false; chains.len()];
        let mut circle_used = std::collections::HashSet::new();
        for (_, ci, k) in pairs {
            if chain_used[ci] || circle_used.contains(&k) {
                continue;
            }
            chain_used[ci] = true;
            circle_used.insert(k);
            chains[ci].push(k);
        }
        for &k in &order[i..j] {
            if !circle_used.contains(&k) {
                chains.push(vec![k]);
            }
        }
        i = j;
    }
    chains
}

/// Joins chains that continue one another (gap of occlusion) or run side by side at
/// the same place (duplicate circles of one stem: the better per slice is kept).
pub fn join_chains(
    mut chains: Vec<Vec<usize>>,
    circles: &[SliceCircle],
    p: &StemParams,
) -> Vec<(Vec<usize>, u32)> {
    chains.retain(|c| c.len() >= 2);
    let mut items: Vec<(Vec<usize>, u32)> = chains.into_iter().map(|c| (c, 1)).collect();
    // Per chain, what the pair test needs (computed once, and again for a joined chain).
    struct Summary {
        median_r: f64,
        line: Option<Line3>,
        first: Vec3,
        last: Vec3,
        top_z: f64,
    }
    let summary = |c: &[usize]| {
        let mut r: Vec<f64> = c.iter().map(|&k| circles[k].radius_m).collect();
        r.sort_by(f64::total_cmp);
        let pa: Vec<Vec3> = c.iter().map(|&k| centre3(&circles[k])).collect();
        Summary {
            median_r: r[r.len() / 2],
            line: fit_line3(&pa).map(|f| f.line),
            first: pa[0],
            last: pa[pa.len() - 1],
            top_z: circles[*c.last().unwrap_or(&0)].z_m,
        }
    };
    let mut summaries: Vec<Summary> = items.iter().map(|(c, _)| summary(c)).collect();
    loop {
        let mut joined = false;
        'outer: for a in 0..items.len() {
            for b in 0..items.len() {
                if a == b {
                    continue;
                }
                let (sa, sb) = (&summaries[a], &summaries[b]);
                let (ra, rb) = (sa.median_r, sb.median_r);
                if !radius_ok(ra, rb, 2.0 * p.max_radius_change) {
                    continue;
                }
                let cb = &items[b].0;
                let a_top = sa.top_z;
                let b_bottom = circles[cb[0]].z_m;
                let Some(la) = sa.line else { continue };
                let continues = b_bottom >= a_top - 0.15 && b_bottom - a_top <= 1.5 && {
                    let q = la.at_height(b_bottom).unwrap_or(sa.last);
                    (Vec2::new(q.x, q.y) - circles[cb[0]].center_m).norm()
                        <= 2.0 * p.max_centre_shift_m
                };
                let beside = !continues && {
                    let mean_d: f64 = cb
                        .iter()
                        .map(|&k| {
                            let c = &circles[k];
                            let q = la.at_height(c.z_m).unwrap_or(sa.first);
                            (Vec2::new(q.x, q.y) - c.center_m).norm()
                        })
                        .sum::<f64>()
                        / cb.len() as f64;
                    mean_d <= 0.5 * ra.min(rb).max(p.max_centre_shift_m)
                };
                if continues || beside {
                    let (b_items, b_n) = items.swap_remove(b);
                    summaries.swap_remove(b);
                    let a = if a == items.len() { b } else { a };
                    let merged = &mut items[a];
                    merged.0.extend(b_items);
                    merged.1 += b_n;
                    dedupe_slices(&mut merged.0, circles);
                    summaries[a] = summary(&merged.0);
                    joined = true;
                    break 'outer;
                }
            }
        }
        if !joined {
            return items;
        }
    }
}

/// Sorts a chain by slice and keeps the best-fitting circle of each slice.
fn dedupe_slices(chain: &mut Vec<usize>, circles: &[SliceCircle]) {
    chain.sort_by(|&a, &b| {
        (circles[a].slice, circles[a].rms_m)
            .partial_cmp(&(circles[b].slice, circles[b].rms_m))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    chain.dedup_by_key(|k| circles[*k].slice);
}

/// Fits the stem of a chain: axis through the centres, radii re-fitted in the planes
/// perpendicular to it (centres re-fitted too), axis again through those. `None` when
/// it has too few circles, leans too much or an axis cannot be fitted.
pub fn fit_stem(
    chain: Vec<usize>,
    chains: u32,
    circles: &[SliceCircle],
    p: &StemParams,
) -> Option<Stem> {
    if chain.len() < p.min_stem_circles as usize {
        return None;
    }
    let mut centres: Vec<Vec3> = chain.iter().map(|&k| centre3(&circles[k])).collect();
    let mut axis = fit_line3(&centres)?.line;
    let mut radii_m: Vec<f64> = chain.iter().map(|&k| circles[k].radius_m).collect();
    for _ in 0..2 {
        let b = orthonormal_basis(axis.direction)?;
        for (n, &k) in chain.iter().enumerate() {
            let c = &circles[k];
            let Some(a) = axis.at_height(c.z_m) else {
                continue;
            };
            let xy: Vec<Vec2> = c
                .points
                .iter()
                .map(|q| b.in_plane(&(Vec3::new(q[0], q[1], q[2]) - a)))
                .collect();
            let start = CircleFit {
                center_m: b.in_plane(&(centre3(c) - a)),
                radius_m: c.radius_m,
                rms_m: 0.0,
                iterations: 0,
            };
            if let Some(f) = fit_circle_geometric(&xy, &start, p.circle_inlier_m) {
                if f.radius_m <= p.max_radius_m && (f.center_m - start.center_m).norm() < c.radius_m
                {
                    radii_m[n] = f.radius_m;
                    centres[n] = a + b.u * f.center_m.x + b.v * f.center_m.y;
                }
            }
        }
        axis = fit_line3(&centres)?.line;
    }
    if axis.direction.z.clamp(-1.0, 1.0).acos() > p.max_tilt_rad {
        return None;
    }
    let mut sorted = radii_m.clone();
    sorted.sort_by(f64::total_cmp);
    let radius_m = sorted[sorted.len() / 2];
    Some(Stem {
        circles: chain,
        axis,
        radii_m,
        radius_m,
        chains,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The slice of a cylinder of radius `r` leaning by `tilt_rad` towards +x: an
    /// ellipse stretched by 1/cos(tilt) along x.
    fn circle(slice: u32, x: f64, y: f64, r: f64, tilt_rad: f64) -> SliceCircle {
        let z = 0.35 + slice as f64 * 0.1;
        SliceCircle {
            slice,
            center_m: Vec2::new(x, y),
            z_m: z,
            height_m: z,
            radius_m: r,
            rms_m: 0.001,
            arc_coverage_rad: 6.0,
            points: (0..24)
                .map(|k| {
                    let a = k as f64 * 0.26;
                    [x + r / tilt_rad.cos() * a.cos(), y + r * a.sin(), z]
                })
                .collect(),
        }
    }

    #[test]
    fn two_stems_and_a_gap_give_two_chains_after_joining() {
        let p = StemParams::default();
        let mut c = Vec::new();
        for s in 0..30 {
            // Stem A leans 10° towards +x; a gap (occlusion) over slices 10..16.
            if !(10..16).contains(&s) {
                let z = 0.35 + s as f64 * 0.1;
                let t = 10f64.to_radians();
                c.push(circle(s, 1.0 + z * t.tan(), 0.0, 0.15, t));
            }
            c.push(circle(s, 1.5, 0.1, 0.08, 0.0));
        }
        let chains = chain_circles(&c, &p);
        assert_eq!(chains.iter().filter(|ch| ch.len() >= 2).count(), 3);
        let joined = join_chains(chains, &c, &p);
        assert_eq!(joined.len(), 2);
        let stems: Vec<Stem> = joined
            .into_iter()
            .filter_map(|(ch, n)| fit_stem(ch, n, &c, &p))
            .collect();
        assert_eq!(stems.len(), 2);
        let a = stems
            .iter()
            .find(|s| (s.radius_m - 0.15).abs() < 1e-3)
            .unwrap();
        assert_eq!((a.circles.len(), a.chains), (24, 2));
        let tilt = a.axis.direction.z.acos().to_degrees();
        assert!((tilt - 10.0).abs() < 0.1, "{tilt}");
        assert!(stems.iter().any(|s| (s.radius_m - 0.08).abs() < 1e-3));
    }
}
