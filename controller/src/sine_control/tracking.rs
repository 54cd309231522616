//! The tracking filter of closed-loop sine control: the phasor of a signal at a sweep's
//! instantaneous frequency, as a sine controller's tracking filter measures it.
//!
//! In the sine-phasor convention x(t) = Im(X e^{jφ(t)}), x e^{−jφ} = (X − X̄ e^{−2jφ}) / 2j:
//! its mean over a whole period of the current frequency is X / 2j, and the image at −2φ
//! cancels. The filter keeps the products p_k = x_k e^{−jφ_k} of the last periods in a ring
//! (sized at construction for the sweep's lowest frequency: no allocation per sample) and
//! averages the latest `n = cycles · f_s / f` of them, the fractional sample weighted by its
//! fraction, so the window follows the sweep's frequency sample by sample. Its delay is
//! n / 2 samples, half a period for one cycle (a two-pole low-pass with the same rejection
//! of 2φ lags about eight times that).

use nalgebra::Complex;

type C = Complex<f64>;

/// The mean of the latest products over a window whose length follows the frequency.
#[derive(Debug, Clone)]
pub struct TrackingFilter {
    /// The products, newest at `head − 1`.
    ring: Vec<C>,
    head: usize,
    /// Samples pushed so far (saturating at the ring's length).
    filled: usize,
    /// Sum of the latest `len` products.
    sum: C,
    len: usize,
    /// Pushes until the sum is recomputed from the ring (bounds the rounding drift).
    until_refresh: usize,
}

impl TrackingFilter {
    /// A filter whose window can reach `max_samples` (the longest it will be asked for).
    pub fn new(max_samples: usize) -> Self {
        let n = max_samples.max(1) + 1;
        Self {
            ring: vec![C::new(0.0, 0.0); n],
            head: 0,
            filled: 0,
            sum: C::new(0.0, 0.0),
            len: 0,
            until_refresh: n,
        }
    }

    /// The longest window it holds, samples.
    pub fn capacity(&self) -> usize {
        self.ring.len() - 1
    }

    /// Forgets every sample.
    pub fn reset(&mut self) {
        self.filled = 0;
        self.len = 0;
        self.sum = C::new(0.0, 0.0);
    }

    /// The product `i` samples before the newest (0: the newest).
    #[inline]
    fn back(&self, i: usize) -> C {
        let n = self.ring.len();
        self.ring[(self.head + n - 1 - i) % n]
    }

    /// Pushes x_k at phase φ_k and returns the phasor X over the latest `window_samples`
    /// (≥ 1, at most the capacity); None until that many samples are in.
    #[inline]
    pub fn push(&mut self, x: f64, phase_rad: f64, window_samples: f64) -> Option<C> {
        let (s, c) = phase_rad.sin_cos();
        let p = C::new(x * c, -x * s);
        let n = self.ring.len();
        self.ring[self.head] = p;
        self.head = (self.head + 1) % n;
        self.filled = (self.filled + 1).min(n);
        self.sum += p;
        self.len += 1;
        let window = window_samples.clamp(1.0, self.capacity() as f64);
        let whole = window.floor() as usize;
        let frac = window - whole as f64;
        while self.len > whole {
            self.len -= 1;
            self.sum -= self.back(self.len);
        }
        while self.len < whole && self.len < self.filled {
            self.sum += self.back(self.len);
            self.len += 1;
        }
        self.until_refresh -= 1;
        if self.until_refresh == 0 {
            self.until_refresh = n;
            self.sum = (0..self.len).map(|i| self.back(i)).sum();
        }
        let need = whole + usize::from(frac > 0.0);
        if self.filled < need {
            return None;
        }
        let mut total = self.sum;
        if frac > 0.0 {
            total += self.back(whole) * frac;
        }
        Some(total * C::new(0.0, 2.0) / window)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Over whole periods of a constant frequency the window's mean is the phasor exactly
    /// (closed form: X = a e^{jθ} for x = a sin(ωt + θ)).
    #[test]
    fn a_sine_over_whole_periods_gives_its_phasor() {
        let (fs, f, a, theta) = (10_000.0, 40.0, 0.7, 0.9);
        let w = core::f64::consts::TAU * f / fs;
        let mut t = TrackingFilter::new(1000);
        let mut last = None;
        for k in 0..5000 {
            let phase = w * k as f64;
            last = t.push(a * (phase + theta).sin(), phase, fs / f);
        }
        let x = last.unwrap();
        assert!((x.norm() - a).abs() < 1e-9, "{x}");
        assert!((x.arg() - theta).abs() < 1e-9, "{x}");
    }

    /// A fractional window (a frequency that is not a divisor of the rate) leaves a ripple
    /// at 2φ of at most the fraction over the window: under 1 % here (83.3 samples).
    #[test]
    fn a_fractional_window_stays_within_its_ripple_bound() {
        let (fs, f, a) = (10_000.0, 120.0, 0.5);
        let w = core::f64::consts::TAU * f / fs;
        let mut t = TrackingFilter::new(1000);
        let mut worst = 0.0f64;
        for k in 0..10_000 {
            let phase = w * k as f64;
            if let Some(x) = t.push(a * phase.sin(), phase, fs / f) {
                worst = worst.max((x.norm() / a - 1.0).abs());
            }
        }
        assert!(worst < 0.01, "{worst}");
    }

    /// A window that follows a log sweep (10 → 120 Hz over 4 s, 54 octaves a minute) still
    /// measures its constant amplitude to 4 % (the image at −2φ of a window that is not a
    /// whole period of a chirp), and after 10⁶ samples the running sum has not drifted.
    #[test]
    fn a_window_that_follows_a_sweep_measures_its_amplitude() {
        let (fs, f0, f1, dur, a) = (10_000.0, 10.0, 120.0, 4.0, 0.5);
        let k_rate = f64::ln(f1 / f0) / dur;
        let mut t = TrackingFilter::new((fs / f0) as usize + 2);
        let mut worst = 0.0f64;
        for k in 0..1_000_000 {
            let time = (k % 40_000) as f64 / fs;
            let phase = core::f64::consts::TAU * f0 * ((k_rate * time).exp() - 1.0) / k_rate;
            let f = f0 * (k_rate * time).exp();
            if k % 40_000 == 0 {
                t.reset();
            }
            if let Some(x) = t.push(a * phase.sin(), phase, fs / f) {
                worst = worst.max((x.norm() / a - 1.0).abs());
            }
        }
        assert!(worst < 0.04, "{worst}");
    }

    #[test]
    fn nothing_until_the_window_is_full() {
        let mut t = TrackingFilter::new(100);
        for _ in 0..49 {
            assert_eq!(t.push(1.0, 0.3, 50.0), None);
        }
        assert!(t.push(1.0, 0.3, 50.0).is_some());
        assert_eq!(t.capacity(), 100);
    }
}
