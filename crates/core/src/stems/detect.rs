//! Stage 0 — is a cloud multi-view? The occlusion test.
//!
//! From one viewpoint a surface hides what lies behind it, so along any line of sight a
//! single scan has one return (two at most at a silhouette edge). Registered TLS
//! stations and SLAM submaps see trunks from all sides: the far side of a trunk, and the
//! ground and stems in its shadow, lie behind the near side as seen from any one origin.
//! The test bins the points between `min_height_m` and `max_height_m` above the ground
//! (where trunks stand and the grazing ground does not fake depth steps) by direction
//! from the origin, in cells of `detect_cell_rad`, and counts a point as hidden when a
//! point of its cell is nearer by more than `detect_margin_m`. The cloud is multi-view
//! when the hidden share reaches `detect_min_hidden_share`.

use super::params::StemParams;

/// What the occlusion test measured.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ViewEvidence {
    /// Points in the height band tested.
    pub points: u64,
    /// Share of them hidden behind a nearer point of their direction cell.
    pub hidden_share: f64,
    /// The decision: `hidden_share ≥ detect_min_hidden_share` (and points to test).
    pub multiview: bool,
}

/// Runs the occlusion test on `points` (relative to the origin, metres) whose heights
/// above the ground are `heights`.
pub fn detect_multiview(points: &[[f64; 3]], heights: &[f64], p: &StemParams) -> ViewEvidence {
    detect_multiview_from(points.iter().copied().zip(heights.iter().copied()), p)
}

/// [`detect_multiview`] over `points` with their heights: the same test on a cloud held
/// in any form, or on the part of it within the height band (see [`super::band`]).
pub fn detect_multiview_from(
    points: impl IntoIterator<Item = ([f64; 3], f64)>,
    p: &StemParams,
) -> ViewEvidence {
    let mut nearest: super::band::IntMap<f64> = Default::default();
    // Each point's cell and range, kept for the second pass (16 bytes a point of the
    // band, against computing its three angles again).
    let mut keyed: Vec<((i32, i32), f64)> = Vec::new();
    for (q, h) in points {
        if !p.in_height_band(h) {
            continue;
        }
        let (k, r) = view_cell(&q, p);
        keyed.push((k, r));
        let e = nearest.entry(k).or_insert(f64::INFINITY);
        if r < *e {
            *e = r;
        }
    }
    let hidden = keyed
        .iter()
        .filter(|(k, r)| *r > nearest[k] + p.detect_margin_m)
        .count() as u64;
    evidence(keyed.len() as u64, hidden, p)
}

/// [`detect_multiview_from`] on points handed over twice (`points` is called once for
/// each pass): the same evidence, without holding a cell per point (for a band read
/// back from a store).
pub(crate) fn detect_multiview_twice<I>(points: impl Fn() -> I, p: &StemParams) -> ViewEvidence
where
    I: Iterator<Item = ([f64; 3], f64)>,
{
    let mut nearest: super::band::IntMap<f64> = Default::default();
    for (q, h) in points() {
        if p.in_height_band(h) {
            let (k, r) = view_cell(&q, p);
            let e = nearest.entry(k).or_insert(f64::INFINITY);
            if r < *e {
                *e = r;
            }
        }
    }
    let (mut n, mut hidden) = (0u64, 0u64);
    for (q, h) in points() {
        if p.in_height_band(h) {
            let (k, r) = view_cell(&q, p);
            n += 1;
            hidden += u64::from(nearest.get(&k).is_some_and(|&e| r > e + p.detect_margin_m));
        }
    }
    evidence(n, hidden, p)
}

/// The angular cell of a point seen from the origin, and its range.
fn view_cell(q: &[f64; 3], p: &StemParams) -> ((i32, i32), f64) {
    let cell = p.detect_cell_rad;
    let hr = q[0].hypot(q[1]);
    let az = q[1].atan2(q[0]);
    let el = q[2].atan2(hr);
    // Azimuth cells widen towards the poles by 1/cos(elevation).
    let az_cell = cell / el.cos().max(1e-3);
    (
        ((el / cell).floor() as i32, (az / az_cell).floor() as i32),
        (hr * hr + q[2] * q[2]).sqrt(),
    )
}

fn evidence(n: u64, hidden: u64, p: &StemParams) -> ViewEvidence {
    let hidden_share = if n > 0 { hidden as f64 / n as f64 } else { 0.0 };
    ViewEvidence {
        points: n,
        hidden_share,
        multiview: n >= 100 && hidden_share >= p.detect_min_hidden_share,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on cylinders of radius 0.2 at 4–8 m; `all_sides` keeps the far halves.
    fn trunks(all_sides: bool) -> Vec<[f64; 3]> {
        let mut pts = Vec::new();
        for t in 0..6 {
            let az = t as f64 * 1.0;
            let d = 4.0 + t as f64 * 0.8;
            let (cx, cy) = (d * az.cos(), d * az.sin());
            for k in 0..180 {
                let a = k as f64 * std::f64::consts::TAU / 180.0;
                let (x, y) = (cx + 0.2 * a.cos(), cy + 0.2 * a.sin());
                let near_side = (a - az).cos() < 0.0;
                if all_sides || near_side {
                    for z in 0..200 {
                        pts.push([x, y, 0.5 + z as f64 * 0.01]);
                    }
                }
            }
        }
        pts
    }

    #[test]
    fn far_sides_make_a_cloud_multiview() {
        let p = StemParams::default();
        let single = trunks(false);
        let h: Vec<f64> = single.iter().map(|q| q[2]).collect();
        let e = detect_multiview(&single, &h, &p);
        assert!(!e.multiview && e.hidden_share < 0.02, "{e:?}");
        let multi = trunks(true);
        let h: Vec<f64> = multi.iter().map(|q| q[2]).collect();
        let e = detect_multiview(&multi, &h, &p);
        assert!(e.multiview && e.hidden_share > 0.4, "{e:?}");
    }
}
