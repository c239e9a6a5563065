//! Pose voting: every triangle match proposes a planar rigid motion (heading and
//! translation, closed form); the motions are binned and the best-supported bins, their
//! 3 × 3 × 3 neighbourhoods summed, become the candidate poses.

use nalgebra::{Rotation2, Vector2};
use std::collections::HashMap;
use std::f64::consts::{PI, TAU};

/// A planar rigid motion `p ↦ R(heading) p + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose2 {
    /// Heading, radians in (−π, π].
    pub heading_rad: f64,
    /// Translation, metres.
    pub t_m: Vector2<f64>,
}

impl Pose2 {
    /// Applies the motion to `p`.
    pub fn apply(&self, p: &Vector2<f64>) -> Vector2<f64> {
        Rotation2::new(self.heading_rad) * p + self.t_m
    }
}

/// The least-squares rigid motion taking `from[i]` to `to[i]` (2D Kabsch); `None` for
/// fewer than two pairs or coincident points.
pub fn fit_pose2(from: &[Vector2<f64>], to: &[Vector2<f64>]) -> Option<Pose2> {
    let n = from.len().min(to.len());
    if n < 2 {
        return None;
    }
    let cf = from[..n].iter().sum::<Vector2<f64>>() / n as f64;
    let ct = to[..n].iter().sum::<Vector2<f64>>() / n as f64;
    let (mut s, mut c) = (0.0, 0.0);
    for (a, b) in from[..n].iter().zip(&to[..n]) {
        let (a, b) = (a - cf, b - ct);
        c += a.dot(&b);
        s += a.perp(&b);
    }
    if s.hypot(c) < 1e-12 {
        return None;
    }
    let heading_rad = s.atan2(c);
    Some(Pose2 {
        heading_rad,
        t_m: ct - Rotation2::new(heading_rad) * cf,
    })
}

/// A fast hasher for the integer bin keys (the multiply-rotate of rustc's FxHash): the
/// vote does one hash-map update per triangle match.
#[derive(Debug, Clone, Copy, Default)]
pub struct FxHasher(u64);

impl std::hash::Hasher for FxHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }
}

/// [`FxHasher`] as a `BuildHasher`.
pub type FxBuild = std::hash::BuildHasherDefault<FxHasher>;

/// Bins (by their own votes) whose neighbourhoods are summed, per candidate asked for.
const NEIGHBOURHOODS_PER_CANDIDATE: usize = 32;

#[derive(Debug, Clone, Copy, Default)]
struct Bin {
    votes: u32,
    sum_t: Vector2<f64>,
    sum_cs: Vector2<f64>,
}

/// Votes binned by (x, y, heading).
#[derive(Debug, Clone)]
pub struct Votes {
    bin_m: f64,
    bin_rad: f64,
    headings: i64,
    bins: HashMap<(i64, i64, i64), Bin, FxBuild>,
    /// Votes cast.
    pub cast: usize,
}

/// A candidate pose and its support.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CandidatePose {
    /// Mean of the votes in the neighbourhood of the bin.
    pub pose: Pose2,
    /// Votes in the neighbourhood.
    pub votes: u32,
}

impl Votes {
    /// Empty votes with bins of `bin_m` and `bin_rad`.
    pub fn new(bin_m: f64, bin_rad: f64) -> Self {
        let headings = (TAU / bin_rad).round().max(1.0) as i64;
        Votes {
            bin_m,
            bin_rad: TAU / headings as f64,
            headings,
            bins: HashMap::default(),
            cast: 0,
        }
    }

    fn key(&self, p: &Pose2) -> (i64, i64, i64) {
        let h = ((p.heading_rad + PI) / self.bin_rad).floor() as i64;
        (
            (p.t_m.x / self.bin_m).floor() as i64,
            (p.t_m.y / self.bin_m).floor() as i64,
            h.rem_euclid(self.headings),
        )
    }

    /// Adds one vote for `p`.
    pub fn add(&mut self, p: &Pose2) {
        let b = self.bins.entry(self.key(p)).or_default();
        b.votes += 1;
        b.sum_t += p.t_m;
        b.sum_cs += Vector2::new(p.heading_rad.cos(), p.heading_rad.sin());
        self.cast += 1;
    }

    fn neighbourhood(&self, k: (i64, i64, i64)) -> Bin {
        let mut acc = Bin::default();
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dh in -1..=1 {
                    let key = (k.0 + dx, k.1 + dy, (k.2 + dh).rem_euclid(self.headings));
                    if let Some(b) = self.bins.get(&key) {
                        acc.votes += b.votes;
                        acc.sum_t += b.sum_t;
                        acc.sum_cs += b.sum_cs;
                    }
                }
            }
        }
        acc
    }

    /// The `k` best neighbourhoods, each at least `min_sep_m` or `min_sep_rad` from the
    /// better ones, best first (ties in bin order, so the result is deterministic).
    pub fn best(&self, k: usize, min_sep_m: f64, min_sep_rad: f64) -> Vec<CandidatePose> {
        // Only the bins with the most votes of their own can head the best
        // neighbourhoods: summing the neighbourhood of every bin would cost 27 look-ups
        // per vote.
        let mut own: Vec<((i64, i64, i64), u32)> =
            self.bins.iter().map(|(&k, b)| (k, b.votes)).collect();
        let keep = (k * NEIGHBOURHOODS_PER_CANDIDATE).min(own.len());
        if keep < own.len() {
            own.select_nth_unstable_by(keep, |a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            own.truncate(keep);
        }
        let mut scored: Vec<((i64, i64, i64), Bin)> = own
            .into_iter()
            .map(|(key, _)| (key, self.neighbourhood(key)))
            .collect();
        scored.sort_by(|a, b| b.1.votes.cmp(&a.1.votes).then(a.0.cmp(&b.0)));
        let mut out: Vec<CandidatePose> = Vec::new();
        for (_, b) in scored {
            if out.len() == k {
                break;
            }
            let n = b.votes.max(1) as f64;
            let pose = Pose2 {
                heading_rad: b.sum_cs.y.atan2(b.sum_cs.x),
                t_m: b.sum_t / n,
            };
            let close = out.iter().any(|c| {
                let dh = angle_diff(c.pose.heading_rad, pose.heading_rad).abs();
                (c.pose.t_m - pose.t_m).norm() < min_sep_m && dh < min_sep_rad
            });
            if !close {
                out.push(CandidatePose {
                    pose,
                    votes: b.votes,
                });
            }
        }
        out
    }
}

/// `a − b` wrapped into (−π, π].
pub fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    if d > PI {
        d - TAU
    } else {
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kabsch_recovers_an_exact_motion_and_votes_peak_there() {
        let truth = Pose2 {
            heading_rad: -2.5,
            t_m: Vector2::new(31.0, -12.5),
        };
        let from = [
            Vector2::new(1.0, 2.0),
            Vector2::new(-3.0, 5.0),
            Vector2::new(4.0, -1.0),
        ];
        let to: Vec<_> = from.iter().map(|p| truth.apply(p)).collect();
        let p = fit_pose2(&from, &to).unwrap();
        assert!(angle_diff(p.heading_rad, truth.heading_rad).abs() < 1e-12);
        assert!((p.t_m - truth.t_m).norm() < 1e-12);
        assert!(fit_pose2(&from[..1], &to[..1]).is_none());
        let mut v = Votes::new(1.0, 4f64.to_radians());
        for i in 0..10 {
            let mut q = truth;
            q.t_m.x += 0.03 * i as f64;
            v.add(&q);
        }
        v.add(&Pose2 {
            heading_rad: 1.0,
            t_m: Vector2::new(-40.0, 3.0),
        });
        let best = v.best(2, 2.0, 0.2);
        assert_eq!(best[0].votes, 10);
        assert!((best[0].pose.t_m - truth.t_m).norm() < 0.2);
        assert_eq!(best[1].votes, 1);
        assert!((angle_diff(0.1, -0.1) - 0.2).abs() < 1e-12);
        assert!((angle_diff(3.1, -3.1) + (TAU - 6.2)).abs() < 1e-12);
    }
}
