//! Coordinates stored as integer steps: a LAS file's own (its scale and offset, so its
//! points come back bit for bit), or steps of 10 µm for clouds that come as floating
//! point.

use crate::geometry::round_div_i64;

/// How the collector stores coordinates: coordinate k of a point is `(scale_m[k] · n +
/// offset_m[k]) − shift_m[k]` for an i32 `n` (LAS: the header's scale and offset, and the
/// origin the points are taken relative to; the points are then stored exactly).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantum {
    /// Step per axis, metres (positive).
    pub scale_m: [f64; 3],
    /// Offset per axis, metres.
    pub offset_m: [f64; 3],
    /// Subtracted after scaling, metres.
    pub shift_m: [f64; 3],
}

impl Quantum {
    /// Steps of 10 µm from `anchor_m` (points within ±21 km of it): for clouds that come
    /// as floating point.
    pub fn around(anchor_m: [f64; 3]) -> Quantum {
        Quantum {
            scale_m: [1e-5; 3],
            offset_m: anchor_m.map(|v| if v.is_finite() { v } else { 0.0 }),
            shift_m: [0.0; 3],
        }
    }

    pub(super) fn usable(&self) -> bool {
        (0..3).all(|k| {
            self.scale_m[k].is_finite()
                && self.scale_m[k] > 0.0
                && self.offset_m[k].is_finite()
                && self.shift_m[k].is_finite()
        })
    }

    #[cfg(test)]
    pub(super) fn encode(&self, k: usize, v: f64) -> i32 {
        self.encode_by(k, v, 1.0 / self.scale_m[k])
    }

    /// [`Self::encode`] given `inv_scale` = 1 / `scale_m[k]` (the same integer).
    #[inline]
    pub(super) fn encode_by(&self, k: usize, v: f64, inv_scale: f64) -> i32 {
        let x = v + self.shift_m[k] - self.offset_m[k];
        round_div_i64(x, self.scale_m[k], inv_scale).clamp(i32::MIN.into(), i32::MAX.into()) as i32
    }

    #[inline]
    pub(super) fn decode(&self, k: usize, n: i32) -> f64 {
        (self.scale_m[k] * f64::from(n) + self.offset_m[k]) - self.shift_m[k]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn a_las_quantum_gives_the_points_back_bit_for_bit() {
        let u = Quantum {
            scale_m: [0.001, 0.00025, 0.01],
            offset_m: [431_250.5, 5_120_007.25, -12.0],
            shift_m: [431_260.125, 5_120_011.0, 3.7],
        };
        assert!(u.usable());
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        for _ in 0..10_000 {
            let n: [i32; 3] = [0, 1, 2].map(|_| rng.random_range(-2_000_000..2_000_000));
            for (k, &nk) in n.iter().enumerate() {
                // What a LAS reader gives relative to the origin.
                let v = (u.scale_m[k] * f64::from(nk) + u.offset_m[k]) - u.shift_m[k];
                assert_eq!(u.encode(k, v), nk);
                assert_eq!(u.decode(k, nk).to_bits(), v.to_bits());
            }
        }
        let a = Quantum::around([5.0, -3.0, 1.0]);
        assert!((a.decode(0, a.encode(0, 123.456_789_1)) - 123.456_789_1).abs() <= 5e-6);
        assert!(!Quantum {
            scale_m: [0.0; 3],
            ..a
        }
        .usable());
    }
}
