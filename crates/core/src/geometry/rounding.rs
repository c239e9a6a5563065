//! `floor` and `round` of an f64 straight to an integer, without a library call.
//!
//! On the x86-64 baseline (no SSE4.1), `f64::floor` and `f64::round` are calls into the
//! runtime's soft implementations, about 25 instructions each, and the ground grid takes
//! several of them per point. These give exactly `v.floor() as i64` and
//! `v.round() as i64` (Rust's saturating casts: NaN → 0, beyond the range → the
//! nearest end) with a truncating conversion and a comparison.

/// `v.floor() as i64`, exactly, for every `v`.
#[inline]
pub fn floor_i64(v: f64) -> i64 {
    // Below 2⁵² in magnitude the truncation is exact; above, v is already an integer
    // (or beyond i64, where both saturate alike).
    let t = v as i64;
    t.saturating_sub((v < t as f64) as i64)
}

/// `v.round() as i64` (halves away from zero), exactly, for every `v`.
#[inline]
pub fn round_i64(v: f64) -> i64 {
    let t = v as i64;
    // The fraction v − trunc(v) is exact for |v| < 2⁵², and 0 above.
    let frac = v - t as f64;
    if frac >= 0.5 {
        t.saturating_add(1)
    } else if frac <= -0.5 {
        t.saturating_sub(1)
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn check(v: f64) {
        assert_eq!(floor_i64(v), v.floor() as i64, "floor {v:e}");
        assert_eq!(round_i64(v), v.round() as i64, "round {v:e}");
    }

    #[test]
    fn agree_with_the_library_on_edges_and_at_random() {
        let two52 = (1u64 << 52) as f64;
        let two63 = 9_223_372_036_854_775_808.0f64;
        for v in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
            1.0 - f64::EPSILON / 2.0,
            -1.0 + f64::EPSILON / 2.0,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            two52 - 0.5,
            -(two52 - 0.5),
            two52 + 1.0,
            two63,
            -two63,
            two63 * 2.0,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ] {
            check(v);
            check(v.next_up());
            check(v.next_down());
        }
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        for _ in 0..200_000 {
            let scale = 10f64.powi(rng.random_range(-3..20));
            check(rng.random_range(-1.0..1.0) * scale);
            // Halves and near-halves.
            let h = rng.random_range(-1_000_000i64..1_000_000) as f64 + 0.5;
            check(h);
            check(h.next_up());
            check(h.next_down());
            check(f64::from_bits(rng.random::<u64>()));
        }
    }
}
