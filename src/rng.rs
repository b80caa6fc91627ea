//! The seeded random numbers every stage shares (training batches, initialisation, the seed's
//! choice among library matches, rollout noise, evaluation pairs): SplitMix64, the same sequence
//! on every machine and thread count.

/// A small deterministic generator (SplitMix64). The state is the whole generator, so it
/// serialises into a training checkpoint and resumes bit for bit.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Rng(pub u64);

impl Rng {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A number in `0..n` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }

    /// A uniform number in `[0, 1)` with 53 random bits.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A standard normal sample (Box–Muller, one of the pair).
    pub fn gaussian(&mut self) -> f64 {
        let u = ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::Rng;

    #[test]
    fn same_seed_same_sequence_and_ranges_hold() {
        let (mut a, mut b) = (Rng(3), Rng(3));
        for _ in 0..100 {
            assert_eq!(a.next_u64(), b.next_u64());
            let n = a.below(7);
            assert!(n < 7);
            assert_eq!(n, b.below(7));
            let u = a.unit();
            assert!((0.0..1.0).contains(&u));
            assert_eq!(u, b.unit());
            let g = a.gaussian();
            assert!(g.is_finite());
            assert_eq!(g, b.gaussian());
        }
        assert_eq!(Rng(1).below(0), 0);
        assert_ne!(Rng(1).next_u64(), Rng(2).next_u64());
    }
}
