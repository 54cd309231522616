//! A small seeded random source (xoshiro256++ seeded by splitmix64) with Gaussian samples.
//!
//! Written out here rather than taken from a crate so that a seed gives the same noise on
//! every machine and every dependency version: the recorded runs and the lockstep digests
//! depend on it. The Gaussian's transforms are `libm`'s (a pure-Rust port of musl's): std's
//! `ln` and `sin_cos` call the platform's maths library, whose last bits differ between
//! platforms, so a recording made on one machine could fail `replay --verify` on another.
//! A test pins the first samples of a seeded stream to committed values.

/// xoshiro256++ (Blackman & Vigna, 2019), with a Box–Muller Gaussian on top.
#[derive(Debug, Clone)]
pub struct NoiseRng {
    s: [u64; 4],
    spare_gaussian: Option<f64>,
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl NoiseRng {
    /// A generator whose whole stream is fixed by `seed`.
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Self {
            s,
            spare_gaussian: None,
        }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in the open interval (0, 1).
    pub fn uniform_open(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal sample (mean 0, standard deviation 1), Box–Muller.
    pub fn gaussian(&mut self) -> f64 {
        if let Some(g) = self.spare_gaussian.take() {
            return g;
        }
        // IEEE 754 makes `sqrt` and the products exact to the last bit everywhere.
        let r = (-2.0 * libm::log(self.uniform_open())).sqrt();
        let phase = core::f64::consts::TAU * self.uniform_open();
        let (s, c) = (libm::sin(phase), libm::cos(phase));
        self.spare_gaussian = Some(r * s);
        r * c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_other_seed_other_stream() {
        let mut a = NoiseRng::new(7);
        let mut b = NoiseRng::new(7);
        let mut c = NoiseRng::new(8);
        let xa: Vec<u64> = (0..16).map(|_| a.next_u64()).collect();
        let xb: Vec<u64> = (0..16).map(|_| b.next_u64()).collect();
        let xc: Vec<u64> = (0..16).map(|_| c.next_u64()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
    }

    /// The first samples of seed 2026, as this code gave them (bit patterns): any platform or
    /// dependency that changes one bit of the noise fails here, not in a replay.
    #[test]
    fn a_seeded_stream_is_the_committed_one_to_the_bit() {
        let mut r = NoiseRng::new(2026);
        let bits: Vec<u64> = (0..4).map(|_| r.next_u64()).collect();
        let gauss: Vec<u64> = (0..6).map(|_| r.gaussian().to_bits()).collect();
        assert_eq!(bits, PINNED_BITS);
        assert_eq!(gauss, PINNED_GAUSSIAN);
    }

    const PINNED_BITS: [u64; 4] = [
        0x6d4ff0619c339b97,
        0x9d34f4497825b7a7,
        0xb8d25ad967770acd,
        0xdd36bb1af6b6f104,
    ];
    const PINNED_GAUSSIAN: [u64; 6] = [
        0x40023b418cbd5281,
        0xbff580242b2eb6ce,
        0x3fe0cd3f2f7a6e35,
        0xbfd8b0cb800f4e59,
        0xbfe39ab2b8f6d820,
        0x3fb9d5fc5a64601f,
    ];

    #[test]
    fn gaussian_moments() {
        let mut r = NoiseRng::new(1);
        let n = 200_000;
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let g = r.gaussian();
            s1 += g;
            s2 += g * g;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        // Standard error of the mean is 1/sqrt(n) = 0.0022; of the variance sqrt(2/n) = 0.0032.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "variance {var}");
    }
}
