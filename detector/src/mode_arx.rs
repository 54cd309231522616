//! One mode's pole pair fitted from the band-passed drive and acceleration, whatever puts
//! energy there: a record's content, a sweep passing by (issue #32, item 3).
//!
//! A response measured at one frequency at a time (a lock-in, a DFT line) cannot resolve a
//! lightly damped mode from a broadband drive over a short window: its ring outlasts the
//! window's edges and the notch makes the drive's spectrum anything but flat (on the
//! default bench, 0.5 s DFT lines of El Centro's drive and acceleration scatter the ratio
//! at 35 Hz by 0.6–2×). A model in the time domain takes transients as they come. The plant
//! is linear, a = H u, and the band-pass F is the same on both, so F a = H F u: near the
//! mode, H is one pole pair with a numerator,
//!
//! a(n) + a₁ a(n−1) + a₂ a(n−2) = b₀ u(n) + b₁ u(n−1) + b₂ u(n−2),
//!
//! an ARX model fitted by least squares over a window of [`WINDOW_HOPS`] hops of
//! [`HOP_S`], on the band-passed signals taken at about [`FIT_RATE_HZ`] (the four
//! band-pass stages leave nothing to alias there; at 10 kHz the pole pair sits so close to
//! z = 1 that the normal equations lose it). The pole pair z, z̄ of z² + a₁z + a₂ is the
//! mode: s = ln z / T_d, ω_n = |s|, ζ = −Re s / ω_n.
//!
//! The sensor noise in a biases the equation-error fit towards lighter damping where the
//! drive is weak; the read is judged by its damping against the tones' model
//! (the detector's band follower) and by agreement between windows. Checked against
//! one mode's closed form (tests below); on the default bench under El Centro the first mode
//! reads 38.94 ± 0.03 Hz (truth 38.94), 35.98 Hz after a 3 Hz step (truth 35.94).
//!
//! Per sample: a counter; per fitted sample (one in ten at 10 kHz) 21 multiply-adds.

use nalgebra::{SMatrix, SVector};

/// Rate the fit runs at, about, Hz.
pub const FIT_RATE_HZ: f64 = 1000.0;
/// A hop, s.
pub const HOP_S: f64 = 0.25;
/// Hops in a window: 0.5 s.
pub const WINDOW_HOPS: usize = 2;
/// Left out at the start, s: the band-pass's own transient after it moved (four stages at
/// Q 4 near 40 Hz: 33 ms each).
pub const SETTLE_S: f64 = 0.1;
/// Parameters: a₁, a₂, b₀, b₁, b₂.
const P: usize = 5;
/// Entries of the normal matrix's upper triangle.
const UPPER: usize = P * (P + 1) / 2;

/// A window's fitted pole pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArxRead {
    /// Natural frequency, Hz.
    pub natural_hz: f64,
    /// Damping ratio ζ.
    pub zeta: f64,
    /// Peak of the mode's |H|, Hz.
    pub peak_hz: f64,
    /// Standard error of `peak_hz` from the fit's residual and normal matrix, Hz: small
    /// where the window's drive excites the band richly (a record, a sweep passing the
    /// mode), large where one tone far from the mode carries it.
    pub sigma_hz: f64,
}

/// A hop's sums: the normal matrix's upper triangle, Φᵀy, samples.
#[derive(Debug, Clone, Copy, Default)]
struct ArxSums {
    m: [f64; UPPER],
    b: [f64; P],
    yy: f64,
    n: u32,
}

impl ArxSums {
    fn add(&mut self, o: &Self) {
        self.m.iter_mut().zip(o.m).for_each(|(a, b)| *a += b);
        self.b.iter_mut().zip(o.b).for_each(|(a, b)| *a += b);
        self.yy += o.yy;
        self.n += o.n;
    }
}

/// The fit of one band.
#[derive(Debug, Clone)]
pub struct ModeArx {
    /// The input's sample period, s.
    period_s: f64,
    /// Samples per fitted sample, and the count since the last.
    decimate: u32,
    count: u32,
    /// a(n−1), a(n−2); u(n−1), u(n−2).
    a_past: [f64; 2],
    u_past: [f64; 2],
    /// Fitted samples before the sums start ([`SETTLE_S`]).
    warm: u32,
    hop: ArxSums,
    hop_len: u32,
    ring: [ArxSums; WINDOW_HOPS],
    ring_count: usize,
    /// A hop closed since the last [`Self::take_read`].
    ready: bool,
}

impl ModeArx {
    /// Period of the fitted samples, s.
    fn fit_period_s(&self) -> f64 {
        f64::from(self.decimate) * self.period_s
    }

    /// A fit for signals sampled at `period_s`.
    pub fn new(period_s: f64) -> Self {
        let decimate = ((1.0 / (FIT_RATE_HZ * period_s)).round() as u32).max(1);
        let fit_period_s = f64::from(decimate) * period_s;
        Self {
            period_s,
            decimate,
            count: 0,
            a_past: [0.0; 2],
            u_past: [0.0; 2],
            warm: ((SETTLE_S / fit_period_s).round() as u32).max(2),
            hop: ArxSums::default(),
            hop_len: ((HOP_S / fit_period_s).round() as u32).max(8),
            ring: [ArxSums::default(); WINDOW_HOPS],
            ring_count: 0,
            ready: false,
        }
    }

    /// Starts over (the band-pass moved: what came before is another filter's).
    pub fn restart(&mut self) {
        *self = Self::new(self.period_s);
    }

    /// One sample of the band-passed acceleration and drive.
    #[inline]
    pub fn push(&mut self, a: f64, u: f64) {
        self.count += 1;
        if self.count < self.decimate {
            return;
        }
        self.count = 0;
        let [a1, a2] = self.a_past;
        let phi = [-a1, -a2, u, self.u_past[0], self.u_past[1]];
        self.a_past = [a, a1];
        self.u_past = [u, self.u_past[0]];
        if self.warm > 0 {
            self.warm -= 1;
            return;
        }
        let h = &mut self.hop;
        let mut k = 0;
        for i in 0..P {
            for j in i..P {
                h.m[k] += phi[i] * phi[j];
                k += 1;
            }
            h.b[i] += phi[i] * a;
        }
        h.yy += a * a;
        h.n += 1;
        if h.n >= self.hop_len {
            self.ring.rotate_left(1);
            self.ring[WINDOW_HOPS - 1] = core::mem::take(&mut self.hop);
            self.ring_count = (self.ring_count + 1).min(WINDOW_HOPS);
            self.ready = self.ring_count == WINDOW_HOPS;
        }
    }

    /// The pole pair of the last whole window, once per hop (None: no new window, or no
    /// positively damped pair with a peak fits).
    #[cold]
    #[inline(never)]
    pub fn take_read(&mut self) -> Option<ArxRead> {
        if !core::mem::take(&mut self.ready) {
            return None;
        }
        let mut w = ArxSums::default();
        self.ring.iter().for_each(|h| w.add(h));
        let mut m = SMatrix::<f64, P, P>::zeros();
        let mut k = 0;
        for i in 0..P {
            for j in i..P {
                m[(i, j)] = w.m[k];
                m[(j, i)] = w.m[k];
                k += 1;
            }
        }
        let b = SVector::<f64, P>::from(w.b);
        let chol = m.cholesky()?;
        let theta = chol.solve(&b);
        let read = pole_pair(theta[0], theta[1], self.fit_period_s())?;
        // Cov θ = σ² M⁻¹, σ² the residual's variance; the peak's through its gradient in
        // (a₁, a₂), by central differences.
        let dof = f64::from(w.n).max(P as f64 + 1.0) - P as f64;
        let sigma2 = ((w.yy - theta.dot(&b)) / dof).max(0.0);
        let inv = chol.inverse();
        let peak = |d1: f64, d2: f64| {
            pole_pair(theta[0] + d1, theta[1] + d2, self.fit_period_s()).map(|r| r.peak_hz)
        };
        let h = 1e-7;
        let g1 = (peak(h, 0.0)? - peak(-h, 0.0)?) / (2.0 * h);
        let g2 = (peak(0.0, h)? - peak(0.0, -h)?) / (2.0 * h);
        let var =
            sigma2 * (g1 * g1 * inv[(0, 0)] + 2.0 * g1 * g2 * inv[(0, 1)] + g2 * g2 * inv[(1, 1)]);
        Some(ArxRead {
            sigma_hz: var.max(0.0).sqrt(),
            ..read
        })
    }
}

/// The mode of z² + a₁z + a₂ (a complex pair inside the unit circle), sampled at
/// `period_s`.
pub fn pole_pair(a1: f64, a2: f64, period_s: f64) -> Option<ArxRead> {
    let disc = 4.0 * a2 - a1 * a1;
    if !(disc > 0.0 && a2 < 1.0 && a2 > 0.0) {
        return None;
    }
    // z = r e^{jθ}: r² = a₂, cos θ = −a₁ / 2r.
    let r = a2.sqrt();
    let theta = (-a1 / (2.0 * r)).clamp(-1.0, 1.0).acos();
    let s = nalgebra::Complex::new(r.ln(), theta) / period_s;
    let wn = s.norm();
    let zeta = -s.re / wn;
    let peak2 = 1.0 - 2.0 * zeta * zeta;
    let natural_hz = wn / core::f64::consts::TAU;
    (zeta > 0.0 && peak2 > 0.0 && natural_hz.is_finite()).then(|| ArxRead {
        natural_hz,
        zeta,
        peak_hz: natural_hz * peak2.sqrt(),
        sigma_hz: f64::NAN,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 1e-4;

    /// One mode, H = ω_n²/(s² + 2ζω_n s + ω_n²), driven by `u` through a zero-order hold:
    /// the state space's exact discretisation (the matrix exponential), independent of
    /// the fit.
    fn mode_response(f_hz: f64, zeta: f64, u: &[f64]) -> Vec<f64> {
        let wn = core::f64::consts::TAU * f_hz;
        let a = nalgebra::Matrix2::new(0.0, 1.0, -wn * wn, -2.0 * zeta * wn);
        let b = nalgebra::Vector2::new(0.0, wn * wn);
        let ad = (a * T).exp();
        let bd = a.try_inverse().unwrap() * (ad - nalgebra::Matrix2::identity()) * b;
        let mut x = nalgebra::Vector2::zeros();
        u.iter()
            .map(|&uk| {
                let y = x[0];
                x = ad * x + bd * uk;
                y
            })
            .collect()
    }

    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect()
    }

    /// The band-passed drive and response of one mode under broadband drive.
    fn reads(f_hz: f64, zeta: f64, band_hz: f64) -> Vec<ArxRead> {
        let u = noise(30_000, 7);
        let a = mode_response(f_hz, zeta, &u);
        // The band probe's four stages at Q 4 (not imported: that module imports this one).
        let c = crate::design::bandpass(band_hz, 4.0, T);
        let mut st = [[dsp::biquad::Df1State::default(); 4]; 2];
        let mut fit = ModeArx::new(T);
        let mut out = Vec::new();
        for (uk, ak) in u.iter().zip(&a) {
            let [sa, su] = &mut st;
            let fa = sa.iter_mut().fold(*ak, |v, s| s.process(&c, v));
            let fu = su.iter_mut().fold(*uk, |v, s| s.process(&c, v));
            fit.push(fa, fu);
            if let Some(r) = fit.take_read() {
                out.push(r);
            }
        }
        out
    }

    #[test]
    fn a_mode_under_broadband_drive_is_read_from_half_a_second() {
        for (f, zeta, band) in [
            (38.94, 0.035, 39.0),
            (35.94, 0.035, 39.0),
            (66.0, 0.05, 65.0),
        ] {
            let rs = reads(f, zeta, band);
            assert!(rs.len() >= 8, "{}", rs.len());
            // ZOH pair against the continuous one: well within 0.05 % at 10 kHz.
            for r in &rs[1..] {
                assert!((r.natural_hz / f - 1.0).abs() < 5e-3, "{f}: {r:?}");
                assert!((r.zeta / zeta - 1.0).abs() < 0.05, "{f}: {r:?}");
                let peak = f * (1.0 - 2.0 * zeta * zeta).sqrt();
                assert!((r.peak_hz - peak).abs() < 0.2, "{f}: {r:?}");
            }
        }
    }

    #[test]
    fn the_pole_pair_is_the_closed_forms() {
        // z = e^{sT} for s = −ζω_n ± jω_n√(1 − ζ²).
        let (f, zeta, t) = (40.0, 0.05, 1e-3);
        let wn = core::f64::consts::TAU * f;
        let s = nalgebra::Complex::new(-zeta * wn, wn * (1.0 - zeta * zeta).sqrt());
        let z = (s * t).exp();
        let r = pole_pair(-2.0 * z.re, z.norm_sqr(), t).unwrap();
        assert!((r.natural_hz - f).abs() < 1e-9);
        assert!((r.zeta - zeta).abs() < 1e-12);
        // Real poles, or outside the circle: no mode.
        assert!(pole_pair(-1.5, 0.5, t).is_none());
        assert!(pole_pair(-1.9, 1.01, t).is_none());
    }
}
