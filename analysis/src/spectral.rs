//! The spectral analysis the analysis commands share: a radix-2 FFT, the Hann window, and
//! Welch's power spectral density (`report`'s spectra, `iterate`'s H1 estimate, which
//! builds its cross-spectra on the same FFT and window).

use nalgebra::Complex;

/// A complex number.
pub type C = Complex<f64>;

/// Radix-2 FFT in place (`x.len()` a power of two; other lengths are left unchanged):
/// forward X_k = Σ_n x_n e^{−2πi kn/N}, or with `inverse` the same sum with e^{+2πi kn/N}
/// (not divided by N).
pub fn fft(x: &mut [C], inverse: bool) {
    let n = x.len();
    if n < 2 || !n.is_power_of_two() {
        return;
    }
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            x.swap(i, j);
        }
    }
    let sign = if inverse { 1.0 } else { -1.0 };
    // Twiddles of the largest stage, each computed directly (no accumulated rounding).
    let twiddle: Vec<C> = (0..n / 2)
        .map(|k| C::from_polar(1.0, sign * core::f64::consts::TAU * k as f64 / n as f64))
        .collect();
    let mut len = 2;
    while len <= n {
        let stride = n / len;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let a = x[start + k];
                let b = x[start + k + len / 2] * twiddle[k * stride];
                x[start + k] = a + b;
                x[start + k + len / 2] = a - b;
            }
        }
        len <<= 1;
    }
}

/// The periodic Hann window of `len` samples, w_n = ½ − ½ cos(2πn/len) (Welch segments).
pub fn hann(len: usize) -> Vec<f64> {
    (0..len)
        .map(|n| 0.5 - 0.5 * (core::f64::consts::TAU * n as f64 / len as f64).cos())
        .collect()
}

/// One-sided power spectral density by Welch's method: Hann segments of `len` samples
/// (a power of two), half overlapping, periodograms averaged. Memory: two segments.
#[derive(Debug, Clone)]
pub struct Welch {
    len: usize,
    ring: Vec<f64>,
    filled: usize,
    since: usize,
    window: Vec<f64>,
    sum: Vec<f64>,
    segments: u64,
    scratch: Vec<C>,
}

impl Welch {
    /// An empty estimate with segments of `len` samples (rounded up to a power of two).
    pub fn new(len: usize) -> Self {
        let len = len.max(16).next_power_of_two();
        let window = hann(len);
        Self {
            len,
            ring: vec![0.0; len],
            filled: 0,
            since: 0,
            window,
            sum: vec![0.0; len / 2 + 1],
            segments: 0,
            scratch: vec![C::new(0.0, 0.0); len],
        }
    }

    /// Adds one sample (a NaN restarts the segment).
    pub fn push(&mut self, v: f64) {
        if !v.is_finite() {
            self.filled = 0;
            self.since = 0;
            return;
        }
        let i = self.filled % self.len;
        self.ring[i] = v;
        self.filled += 1;
        self.since += 1;
        if self.filled >= self.len && self.since >= self.len / 2 {
            self.since = 0;
            self.segment();
        }
    }

    fn segment(&mut self) {
        // The ring's oldest sample is at `filled % len`.
        let start = self.filled % self.len;
        for n in 0..self.len {
            let x = self.ring[(start + n) % self.len];
            self.scratch[n] = C::new(x * self.window[n], 0.0);
        }
        fft(&mut self.scratch, false);
        for (s, x) in self.sum.iter_mut().zip(&self.scratch) {
            *s += x.norm_sqr();
        }
        self.segments += 1;
    }

    /// Segments averaged.
    pub fn segments(&self) -> u64 {
        self.segments
    }

    /// (frequency, Hz; PSD, unit²/Hz) at `rate_hz`, one-sided: P_k = c |X_k|² / (f_s Σ w²),
    /// c = 2 except at DC and Nyquist, so Σ P_k Δf is the signal's mean square.
    pub fn density(&self, rate_hz: f64) -> Vec<(f64, f64)> {
        if self.segments == 0 {
            return Vec::new();
        }
        let w2: f64 = self.window.iter().map(|w| w * w).sum();
        let scale = 1.0 / (rate_hz * w2 * self.segments as f64);
        let last = self.sum.len() - 1;
        self.sum
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let c = if k == 0 || k == last { 1.0 } else { 2.0 };
                (k as f64 * rate_hz / self.len as f64, c * s * scale)
            })
            .collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A reproducible pseudo-random sequence in [−1, 1] (xorshift; the analysis tests'
    /// signal).
    pub(crate) fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn the_fft_equals_the_direct_dft_and_inverts() {
        let n = 64;
        let x: Vec<C> = noise(2 * n, 3)
            .chunks(2)
            .map(|p| C::new(p[0], p[1]))
            .collect();
        let mut y = x.clone();
        fft(&mut y, false);
        for (k, yk) in y.iter().enumerate() {
            let direct: C = x
                .iter()
                .enumerate()
                .map(|(j, xj)| {
                    xj * C::from_polar(1.0, -core::f64::consts::TAU * (j * k) as f64 / n as f64)
                })
                .sum();
            assert!((yk - direct).norm() < 1e-12, "bin {k}");
        }
        fft(&mut y, true);
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b / n as f64).norm() < 1e-14);
        }
    }

    #[test]
    fn welch_of_a_sine_in_noise_free_data_integrates_to_its_mean_square() {
        // A 50 Hz sine of amplitude 2 at 1 kHz: mean square 2, all of it near 50 Hz.
        let rate_hz = 1_000.0;
        let mut w = Welch::new(1_024);
        for k in 0..20_000 {
            w.push(2.0 * (core::f64::consts::TAU * 50.0 * k as f64 / rate_hz).sin());
        }
        let d = w.density(rate_hz);
        let df = rate_hz / 1_024.0;
        let total: f64 = d.iter().map(|(_, p)| p * df).sum();
        assert!((total - 2.0).abs() < 0.01, "Parseval: {total} vs 2");
        let peak = d.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        assert!((peak.0 - 50.0).abs() <= df, "{peak:?}");
        assert!(w.segments() > 30);
    }

    #[test]
    fn the_hann_window_is_periodic_and_sums_to_half_its_length() {
        let w = hann(8);
        assert_eq!(w[0], 0.0);
        assert!((w[4] - 1.0).abs() < 1e-15);
        assert!((w.iter().sum::<f64>() - 4.0).abs() < 1e-12);
    }
}
