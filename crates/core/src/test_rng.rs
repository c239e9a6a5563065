//! A deterministic generator for the tests: Knuth's MMIX linear congruential step, the
//! one the tests of this crate used each in its own copy.

/// Knuth's MMIX linear congruential generator.
pub(crate) struct Lcg(pub(crate) u64);

impl Lcg {
    /// Advances the state and returns it.
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }

    /// A uniform value in [0, 1) from the top 53 bits.
    pub(crate) fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}
