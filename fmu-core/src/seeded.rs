//! Reproducible random numbers for models and scenarios: a seed means the same draws in every
//! build and on every machine.
//!
//! Written here rather than taken from `rand`, whose `StdRng` may change its algorithm between
//! versions (its documentation says so): SplitMix64 (Steele, Lea and Flood 2014) is a fixed,
//! published recurrence of three lines. [`draw`] is counter-based: the `k`-th number of stream
//! `s` of a seed is a pure function of the three, so a model with noise needs no generator in
//! its FMU state, and a restored state, a repeated step or another importer's call order gives
//! the same noise.

/// The SplitMix64 sequence of a seed.
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.0)
    }

    /// A uniform number in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A standard normal number (Box-Muller, from two uniforms).
    pub fn next_normal(&mut self) -> f64 {
        // 1 - u lies in (0, 1]: its logarithm is finite.
        let u = 1.0 - self.next_f64();
        let v = self.next_f64();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// SplitMix64's output function: a bijection of 64 bits that mixes every input bit into all.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A generator for the `counter`-th draw of `stream` under `seed` (agent i's noise at step k,
/// say): its numbers depend on the three alone.
pub fn draw(seed: u64, stream: u64, counter: u64) -> SplitMix64 {
    SplitMix64(mix(mix(seed ^ mix(stream)) ^ counter))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sequence_is_splitmix64s() {
        // The published first outputs of SplitMix64 seeded with 0 (the reference C code).
        let mut g = SplitMix64(0);
        assert_eq!(g.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(g.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn normal_draws_have_mean_0_and_variance_1() {
        let mut g = SplitMix64(42);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| g.next_normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        // Standard errors: 1/sqrt(n) = 0.0022 for the mean, sqrt(2/n) = 0.0032 for the variance.
        assert!(
            mean.abs() < 0.011 && (var - 1.0).abs() < 0.016,
            "{mean} {var}"
        );
        assert!(xs.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn draws_differ_by_seed_stream_and_counter_and_repeat_exactly() {
        let first = |s, t, c| draw(s, t, c).next_u64();
        assert_eq!(first(1, 2, 3), first(1, 2, 3));
        let all = [
            first(1, 2, 3),
            first(2, 2, 3),
            first(1, 3, 3),
            first(1, 2, 4),
            first(0, 0, 0),
        ];
        for (i, a) in all.iter().enumerate() {
            for b in &all[i + 1..] {
                assert_ne!(a, b);
            }
        }
    }
}
