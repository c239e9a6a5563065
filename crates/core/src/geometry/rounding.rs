//! `floor` and `round` of an f64 straight to an integer, without a library call, and
//! the rounding of a quotient by a multiplication where that is provably the same (a
//! LAS coordinate's integer: the quotient lies next to an integer, so the branch is
//! always the same).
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

/// Below this, the quotient x·(1/d) is within 4·10⁻⁴ of x / d (three roundings of
/// 2⁻⁵³ relative each, on |q| < 2⁴⁰), far less than the margin below.
const FAST_QUOTIENT: f64 = 1_099_511_627_776.0;

/// `round_i64(x / d)`, exactly, with a multiplication by `inv_d` = 1 / d (rounded) where
/// the product lies more than 1/16 from a half-integer, so that the quotient rounds to
/// the same integer; a division otherwise.
#[inline]
pub fn round_div_i64(x: f64, d: f64, inv_d: f64) -> i64 {
    let q = x * inv_d;
    if q.abs() < FAST_QUOTIENT {
        let t = round_i64(q);
        if (q - t as f64).abs() < 0.4375 {
            return t;
        }
    }
    round_i64(x / d)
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

    #[test]
    fn rounded_quotients_by_the_reciprocal_agree_with_the_division() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let check = |x: f64, d: f64| {
            let inv = 1.0 / d;
            assert_eq!(
                round_div_i64(x, d, inv),
                round_i64(x / d),
                "round {x:e} / {d:e}"
            );
        };
        for d in [1e-5, 0.00025, 0.001, 0.01, 0.1, 0.3, 0.5, 1.0, 3.0] {
            for _ in 0..20_000 {
                // LAS-like values (a multiple of the scale, shifted and scaled back),
                // quotients near integers and half-integers, and any.
                let n = rng.random_range(-2_000_000_000i64..2_000_000_000) as f64;
                let offset = rng.random_range(-1e6..1e6);
                let v = (d * n + offset) - offset;
                check(v, d);
                for e in [0.0, 0.5, -0.5] {
                    let x = (n + e) * d;
                    check(x, d);
                    check(x.next_up(), d);
                    check(x.next_down(), d);
                }
                check(rng.random_range(-1e7..1e7), d);
            }
        }
        for x in [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
            -1e300,
            0.0,
            -0.0,
        ] {
            check(x, 0.5);
        }
        check(1.0, 1e-310);
        check(1.0, f64::INFINITY);
    }
}
