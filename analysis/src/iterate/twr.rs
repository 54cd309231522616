//! Time-waveform replication (TWR), the offline iteration commercial seismic controllers run
//! for earthquake records (MTS RPC, Moog replication). The table in closed loop is a system
//! from the command c (the acceleration reference the controller plays) to the measured
//! acceleration a; with its frequency response H(f) estimated from the runs, the command is
//! corrected by the regularised inverse of H applied to the error e = d − a (d the desired
//! motion):
//!
//! ```text
//! C_{i+1}(f) = C_i(f) + g · w(f) · H*(f) / (|H(f)|² + δ²) · E_i(f)
//! ```
//!
//! Where H is known exactly, w = 1 and δ = 0, the error of a linear system shrinks by the
//! factor (1 − g) per iteration: E_{i+1} = E_i − H · g · H⁻¹ E_i. H is the H1 estimate
//! S_ca / S_cc (Welch: Hann windows, half overlap), averaged over every run so far; w(f) is
//! its coherence γ² = |S_ca|² / (S_cc S_aa), zero below `min_coherence` and above `max_hz`;
//! δ² = `regularisation` · max |H|² over the corrected band (Tikhonov), so a weak H is not
//! inverted into a huge command: the inverse's gain is at most 1 / (2δ).
//!
//! Pure numerics: no I/O; the runs are the caller's.

use serde::{Deserialize, Serialize};

pub use crate::spectral::{C, fft, hann};

/// The command → response frequency response, from cross-spectra summed over the Welch
/// segments of every run added.
#[derive(Debug, Clone)]
pub struct FrfEstimate {
    segment: usize,
    rate_hz: f64,
    window: Vec<f64>,
    s_cc: Vec<f64>,
    s_aa: Vec<f64>,
    s_ca: Vec<C>,
    segments: usize,
}

impl FrfEstimate {
    /// An empty estimate with Welch segments of `segment` samples (a power of two) at
    /// `rate_hz`: resolution `rate_hz / segment`.
    pub fn new(segment: usize, rate_hz: f64) -> Self {
        let segment = segment.max(2).next_power_of_two();
        let window = hann(segment);
        Self {
            segment,
            rate_hz,
            window,
            s_cc: vec![0.0; segment / 2 + 1],
            s_aa: vec![0.0; segment / 2 + 1],
            s_ca: vec![C::new(0.0, 0.0); segment / 2 + 1],
            segments: 0,
        }
    }

    /// Frequency resolution, Hz.
    pub fn df_hz(&self) -> f64 {
        self.rate_hz / self.segment as f64
    }

    /// Segments averaged so far.
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// Adds one run: the command `c` and the response `a` at the same instants (the shorter
    /// length is used). Each segment's mean is removed before its window.
    pub fn add(&mut self, c: &[f64], a: &[f64]) {
        let n = c.len().min(a.len());
        let m = self.segment;
        if n < m {
            return;
        }
        let mut fc = vec![C::new(0.0, 0.0); m];
        let mut fa = vec![C::new(0.0, 0.0); m];
        let mut start = 0;
        while start + m <= n {
            let (cs, as_) = (&c[start..start + m], &a[start..start + m]);
            let (mc, ma) = (mean(cs), mean(as_));
            for i in 0..m {
                fc[i] = C::new((cs[i] - mc) * self.window[i], 0.0);
                fa[i] = C::new((as_[i] - ma) * self.window[i], 0.0);
            }
            fft(&mut fc, false);
            fft(&mut fa, false);
            for k in 0..=m / 2 {
                self.s_cc[k] += fc[k].norm_sqr();
                self.s_aa[k] += fa[k].norm_sqr();
                self.s_ca[k] += fc[k].conj() * fa[k];
            }
            self.segments += 1;
            start += m / 2;
        }
    }

    /// H1 and the coherence γ² at `f_hz` (0 ≤ f ≤ rate/2), the spectra interpolated linearly
    /// between bins. (0, 0) where nothing was measured.
    pub fn at(&self, f_hz: f64) -> (C, f64) {
        let x = (f_hz / self.df_hz()).clamp(0.0, (self.segment / 2) as f64);
        let i = (x.floor() as usize).min(self.segment / 2 - 1);
        let u = x - i as f64;
        let lerp = |v: &[f64]| v[i] * (1.0 - u) + v[i + 1] * u;
        let (cc, aa) = (lerp(&self.s_cc), lerp(&self.s_aa));
        let ca = self.s_ca[i] * (1.0 - u) + self.s_ca[i + 1] * u;
        if cc <= 0.0 || aa <= 0.0 {
            return (C::new(0.0, 0.0), 0.0);
        }
        (ca / cc, (ca.norm_sqr() / (cc * aa)).min(1.0))
    }
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}

/// How a correction is computed (`[iterate]` in the config, or the command's flags).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UpdateSettings {
    /// Iteration gain g: the share of the error corrected per iteration (0 < g ≤ 1).
    pub gain: f64,
    /// No correction above this frequency, Hz (where the record has no energy, the error is
    /// noise).
    pub max_hz: f64,
    /// No correction where the coherence γ² of the estimate is below this.
    pub min_coherence: f64,
    /// δ² of the regularised inverse, as a fraction of the band's max |H|².
    pub regularisation: f64,
    /// Welch segment length, s (the estimate's resolution is its inverse).
    pub segment_s: f64,
}

impl Default for UpdateSettings {
    fn default() -> Self {
        Self {
            gain: 0.5,
            max_hz: 150.0,
            min_coherence: 0.5,
            regularisation: 0.01,
            segment_s: 1.6,
        }
    }
}

impl UpdateSettings {
    /// Checks every field; the error names it.
    pub fn validate(&self) -> Result<(), String> {
        let bad =
            |field: &str, v: f64, want: &str| Err(format!("iterate.{field}: {v} must be {want}"));
        if !(self.gain > 0.0 && self.gain <= 1.0) {
            return bad("gain", self.gain, "in (0, 1]");
        }
        if !(self.max_hz.is_finite() && self.max_hz > 0.0) {
            return bad("max_hz", self.max_hz, "> 0");
        }
        if !(0.0..1.0).contains(&self.min_coherence) {
            return bad("min_coherence", self.min_coherence, "in [0, 1)");
        }
        if !(self.regularisation.is_finite() && self.regularisation >= 0.0) {
            return bad("regularisation", self.regularisation, ">= 0");
        }
        if !(self.segment_s.is_finite() && self.segment_s > 0.0) {
            return bad("segment_s", self.segment_s, "> 0");
        }
        Ok(())
    }

    /// Welch segment length in samples at `rate_hz` (a power of two, at least 64).
    pub fn segment_samples(&self, rate_hz: f64) -> usize {
        ((self.segment_s * rate_hz).round().max(64.0) as usize).next_power_of_two()
    }
}

/// `x` zero-padded to twice its length (so that a filter's lead or lag does not wrap one end
/// onto the other), each FFT bin multiplied by `gain(|f|, negative)`, transformed back.
fn filter_padded(x: &[f64], rate_hz: f64, mut gain: impl FnMut(f64, bool) -> C) -> Vec<f64> {
    let n = x.len();
    if n == 0 {
        return Vec::new();
    }
    let nfft = (2 * n).next_power_of_two();
    let mut y: Vec<C> = x
        .iter()
        .map(|v| C::new(*v, 0.0))
        .chain(std::iter::repeat_n(C::new(0.0, 0.0), nfft - n))
        .collect();
    fft(&mut y, false);
    for (k, yk) in y.iter_mut().enumerate() {
        let f = k.min(nfft - k) as f64 * rate_hz / nfft as f64;
        *yk *= gain(f, k > nfft / 2);
    }
    fft(&mut y, true);
    y[..n].iter().map(|v| v.re / nfft as f64).collect()
}

/// The command correction Δc for the error `e` (sampled at `rate_hz`), from `frf`:
/// g · w · H* / (|H|² + δ²) · E.
pub fn correction(e: &[f64], frf: &FrfEstimate, rate_hz: f64, s: &UpdateSettings) -> Vec<f64> {
    if frf.segments() == 0 {
        return vec![0.0; e.len()];
    }
    let peak2 = (0..)
        .map(|i| i as f64 * frf.df_hz())
        .take_while(|f| *f <= s.max_hz.min(0.5 * rate_hz))
        .map(|f| frf.at(f))
        .filter(|(_, coherence)| *coherence >= s.min_coherence)
        .fold(0.0f64, |m, (h, _)| m.max(h.norm_sqr()));
    let delta2 = s.regularisation * peak2;
    filter_padded(e, rate_hz, |f, negative| {
        let (h, coherence) = frf.at(f);
        let w = if f > s.max_hz || coherence < s.min_coherence {
            0.0
        } else {
            coherence
        };
        let mag2 = h.norm_sqr();
        if w == 0.0 || mag2 == 0.0 {
            return C::new(0.0, 0.0);
        }
        // Negative frequencies: H(−f) = H(f)*, so its regularised inverse is H / (…).
        let h = if negative { h.conj() } else { h };
        h.conj() * (s.gain * w / (mag2 + delta2))
    })
}

/// `x` without its content above `max_hz` (a zero-phase brick wall: FFT, bins cleared,
/// inverse), for errors judged in the band a record occupies.
pub fn band_limited(x: &[f64], rate_hz: f64, max_hz: f64) -> Vec<f64> {
    filter_padded(x, rate_hz, |f, _| {
        C::new(if f > max_hz { 0.0 } else { 1.0 }, 0.0)
    })
}

/// RMS and peak of `x`.
pub fn rms_and_peak(x: &[f64]) -> (f64, f64) {
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt();
    (rms, x.iter().fold(0.0f64, |m, v| m.max(v.abs())))
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::spectral::tests::noise;

    /// A second-order section y_n = b0 x_n + b1 x_{n−1} + b2 x_{n−2} − a1 y_{n−1} − a2 y_{n−2}.
    struct Biquad {
        b: [f64; 3],
        a: [f64; 2],
    }

    impl Biquad {
        /// A resonance at `f_hz` with damping `zeta` at `rate_hz` (impulse invariance of
        /// ω²/(s² + 2ζωs + ω²), DC gain normalised to 1).
        fn resonance(f_hz: f64, zeta: f64, rate_hz: f64) -> Self {
            let w = core::f64::consts::TAU * f_hz / rate_hz;
            let r = (-zeta * w).exp();
            let a1 = -2.0 * r * (w * (1.0 - zeta * zeta).sqrt()).cos();
            let a2 = r * r;
            let g = 1.0 + a1 + a2;
            Self {
                b: [g, 0.0, 0.0],
                a: [a1, a2],
            }
        }

        fn filter(&self, x: &[f64]) -> Vec<f64> {
            let mut y = vec![0.0; x.len()];
            for n in 0..x.len() {
                let xm = |k: usize| if n >= k { x[n - k] } else { 0.0 };
                let ym = |k: usize, y: &[f64]| if n >= k { y[n - k] } else { 0.0 };
                y[n] = self.b[0] * xm(0) + self.b[1] * xm(1) + self.b[2] * xm(2)
                    - self.a[0] * ym(1, &y)
                    - self.a[1] * ym(2, &y);
            }
            y
        }

        fn response(&self, f_hz: f64, rate_hz: f64) -> C {
            let z1 = C::from_polar(1.0, -core::f64::consts::TAU * f_hz / rate_hz);
            let num = self.b[0] + self.b[1] * z1 + self.b[2] * z1 * z1;
            let den = 1.0 + self.a[0] * z1 + self.a[1] * z1 * z1;
            num / den
        }
    }

    #[test]
    fn welch_h1_of_a_known_filter_matches_its_closed_form_response() {
        let rate = 1000.0;
        let plant = Biquad::resonance(12.0, 0.1, rate);
        let c = noise(1 << 16, 7);
        let a = plant.filter(&c);
        // 0.24 Hz resolution against the resonance's 2.4 Hz half-power band: the Hann
        // window's bias at the peak is then about −0.1 dB (at 0.49 Hz: −0.48 dB).
        let mut frf = FrfEstimate::new(4096, rate);
        frf.add(&c, &a);
        for f in [1.0, 5.0, 10.0, 12.0, 15.0, 30.0, 80.0] {
            let (h, coherence) = frf.at(f);
            let want = plant.response(f, rate);
            let err_db = 20.0 * (h.norm() / want.norm()).log10();
            let err_deg = (h / want).arg().to_degrees();
            assert!(
                err_db.abs() < 0.3 && err_deg.abs() < 2.0,
                "{f} Hz: {err_db:.3} dB, {err_deg:.2}°"
            );
            // Noise-free, so γ² < 1 only by the window's leakage near the resonance
            // (measured 0.971 at 10 Hz).
            assert!(coherence > 0.95, "{f} Hz: γ² {coherence}");
        }
    }

    /// A band-limited "record": noise through two resonances (energy below ~25 Hz).
    fn record(n: usize, rate: f64) -> Vec<f64> {
        let x = noise(n, 11);
        let y = Biquad::resonance(3.0, 0.3, rate).filter(&x);
        Biquad::resonance(8.0, 0.5, rate).filter(&y)
    }

    #[test]
    fn one_iteration_shrinks_a_linear_plants_error_by_one_minus_the_gain() {
        // The plant: a lightly damped 12 Hz resonance with a 5-sample delay, as a table's
        // closed loop might be. Theory: with H exact, E₁ = (1 − g) E₀ in the band.
        let rate = 1000.0;
        let n = 1 << 15;
        let plant = Biquad::resonance(12.0, 0.15, rate);
        let delay = 5;
        let run = |c: &[f64]| -> Vec<f64> {
            let y = plant.filter(c);
            (0..c.len())
                .map(|i| if i >= delay { y[i - delay] } else { 0.0 })
                .collect()
        };
        let d = record(n, rate);
        let s = UpdateSettings {
            gain: 0.5,
            max_hz: 100.0,
            min_coherence: 0.5,
            regularisation: 1e-4,
            segment_s: 2.048,
        };
        let c0 = d.clone();
        let a0 = run(&c0);
        let e0: Vec<f64> = d.iter().zip(&a0).map(|(d, a)| d - a).collect();
        // Broadband identification data (a lab's pink-noise run), so the estimate covers
        // the record's whole band.
        let mut frf = FrfEstimate::new(s.segment_samples(rate), rate);
        let probe = noise(n, 5);
        frf.add(&probe, &run(&probe));
        let dc = correction(&e0, &frf, rate, &s);
        let c1: Vec<f64> = c0.iter().zip(&dc).map(|(c, d)| c + d).collect();
        let a1 = run(&c1);
        let e1: Vec<f64> = d.iter().zip(&a1).map(|(d, a)| d - a).collect();
        // Away from the record's first samples (the plant's own transient).
        let (r0, _) = rms_and_peak(&e0[100..]);
        let (r1, _) = rms_and_peak(&e1[100..]);
        let ratio = r1 / r0;
        eprintln!("RESULT one TWR iteration, g = 0.5: rms error ratio {ratio:.4} (theory 0.5)");
        assert!((ratio - 0.5).abs() < 0.03, "ratio {ratio}");
        // Iterating on: (1 − g)ⁿ.
        let mut c = c1;
        let mut e = e1;
        for _ in 0..3 {
            let dc = correction(&e, &frf, rate, &s);
            c.iter_mut().zip(&dc).for_each(|(c, d)| *c += d);
            let a = run(&c);
            e = d.iter().zip(&a).map(|(d, a)| d - a).collect();
        }
        let (r4, _) = rms_and_peak(&e[100..]);
        let want = 0.5f64.powi(4);
        assert!(
            (r4 / r0 - want).abs() < 0.02,
            "after 4: {} (theory {want})",
            r4 / r0
        );
    }

    #[test]
    fn band_limiting_keeps_a_tone_below_and_removes_one_above() {
        let rate = 1000.0;
        let n = 4000;
        let tone = |f: f64, i: usize| (core::f64::consts::TAU * f * i as f64 / rate).sin();
        let x: Vec<f64> = (0..n)
            .map(|i| tone(10.0, i) + 0.5 * tone(200.0, i))
            .collect();
        let y = band_limited(&x, rate, 50.0);
        // Away from the ends (the brick wall's ringing at the record's edges).
        let worst = (500..n - 500)
            .map(|i| (y[i] - tone(10.0, i)).abs())
            .fold(0.0f64, f64::max);
        assert!(worst < 1e-2, "worst {worst}");
    }

    #[test]
    fn nothing_is_corrected_where_the_estimate_is_incoherent() {
        let rate = 1000.0;
        let n = 1 << 14;
        // The response is unrelated noise: γ² ≈ 0 everywhere.
        let c = noise(n, 1);
        let a = noise(n, 2);
        let mut frf = FrfEstimate::new(1024, rate);
        frf.add(&c, &a);
        let s = UpdateSettings {
            min_coherence: 0.5,
            ..UpdateSettings::default()
        };
        let dc = correction(&noise(n, 3), &frf, rate, &s);
        assert!(dc.iter().all(|v| *v == 0.0));
    }

    #[test]
    fn bad_settings_name_their_field() {
        for (s, field) in [
            (
                UpdateSettings {
                    gain: 1.5,
                    ..Default::default()
                },
                "iterate.gain",
            ),
            (
                UpdateSettings {
                    max_hz: f64::NAN,
                    ..Default::default()
                },
                "iterate.max_hz",
            ),
            (
                UpdateSettings {
                    min_coherence: 1.0,
                    ..Default::default()
                },
                "iterate.min_coherence",
            ),
        ] {
            assert!(s.validate().unwrap_err().starts_with(field));
        }
    }
}
