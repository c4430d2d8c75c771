//! Reproducible pseudo-random numbers for the numerics' unit tests, without a dependency: a
//! 64-bit linear congruential generator with Knuth's MMIX constants (Knuth, TAOCP vol. 2,
//! §3.3.4). Not for production: the low bits are weak, so every draw reads the high ones.

/// The generator's state; each draw advances it once.
pub(crate) struct Lcg(u64);

impl Lcg {
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed)
    }

    fn next_state(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }

    /// A uniform variate in [−½, ½) from the top 53 bits.
    pub(crate) fn centred(&mut self) -> f64 {
        (self.next_state() >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    /// An integer in `0..m` (m ≥ 1) from the top 31 bits (bias below 2⁻³¹·m, irrelevant for
    /// test shuffles).
    pub(crate) fn below(&mut self, m: usize) -> usize {
        ((self.next_state() >> 33) as usize) % m
    }
}
