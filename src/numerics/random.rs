//! Seeded random streams for noise and random disturbances: SplitMix64, small and exactly
//! reproducible on every machine. Each stream is derived from the scene's one seed and a
//! stream number, so adding a stream never changes another's numbers.

/// A stream of pseudo-random numbers.
#[derive(Debug, Clone)]
pub struct Stream {
    state: u64,
    /// A second normal deviate from Box-Muller, kept for the next call.
    spare: Option<f64>,
}

fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Stream {
    /// Stream number `id` of the scene seed `seed`.
    pub fn new(seed: u64, id: u64) -> Self {
        Self {
            state: mix(seed ^ mix(id.wrapping_add(0x9E37_79B9_7F4A_7C15))),
            spare: None,
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.state)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// The stream as a `rand` generator, for `rand_distr`'s samplers.
impl rand_core::RngCore for Stream {
    fn next_u32(&mut self) -> u32 {
        (Stream::next_u64(self) >> 32) as u32
    }

    fn next_u64(&mut self) -> u64 {
        Stream::next_u64(self)
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        for chunk in dst.chunks_mut(8) {
            let bytes = Stream::next_u64(self).to_le_bytes();
            chunk.copy_from_slice(&bytes[..chunk.len()]);
        }
    }
}

impl Stream {
    /// Standard normal by the ziggurat method (`rand_distr`): a few times faster than
    /// [`Stream::normal`] and a different sequence, for the many draws of the IMUs.
    pub fn fast_normal(&mut self) -> f64 {
        use rand_distr::Distribution;
        rand_distr::StandardNormal.sample(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| Stream::new(7, 1).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(Stream::new(7, 1).next_u64(), Stream::new(7, 2).next_u64());
        assert_ne!(Stream::new(7, 1).next_u64(), Stream::new(8, 1).next_u64());
        let mut s = Stream::new(1, 0);
        let n = 20_000;
        // Mean and variance of n draws.
        let mut moments = |draw: fn(&mut Stream) -> f64| {
            let (mut sum, mut sq) = (0.0, 0.0);
            for _ in 0..n {
                let z = draw(&mut s);
                sum += z;
                sq += z * z;
            }
            (sum / n as f64, sq / n as f64)
        };
        for (mean, var) in [moments(Stream::normal), moments(Stream::fast_normal)] {
            assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.05);
        }
    }
}
