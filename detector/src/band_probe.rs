//! The plant's response near one tracked mode from whatever the reference puts there, once
//! the tones are off: a sweep passing by, a multi-sine's component, a record's content
//! (issue #32, item 3). One probe per tracker; no tones.
//!
//! The reference r, the acceleration a and the valve drive u go through the same
//! band-pass stages at the tracker's estimate ([`BAND_Q`]), so the ratio of a to u at any
//! frequency is the plant's. Over a hop of whole cycles:
//! 1. Eq 30's λ* of the band-passed reference x is cos ωT of the one frequency that carries
//!    its energy in the band (exact for a pure tone). It is formed from the second
//!    difference d(n) = x(n+1) − 2x(n) + x(n−1) (= 2(λ − 1)x(n) for a tone, no cancellation
//!    at 10 kHz where λ is 0.9997): λ* = 1 + Σ x d / 2Σ x². The residual Σ d² − (Σ x d)²/Σ x²
//!    is 4 Σ x² times the variance of the λᵢ of the components, so it gives their spread
//!    in hertz ([`BandRead::spread_hz`]): 0 for one sine, 2 Hz for equal tones at 37 and
//!    41 Hz, large for a record's content.
//! 2. The reference is the instrument: it is what the loop does not make, so the sensor
//!    noise the controller feeds back into u does not bias the ratio (the closed loop's
//!    indirect method). For a tone r(n) = R cos ωn and x(n) = X cos(ωn + φ), over whole
//!    cycles Σ x(n) r(n) = N R X cos φ / 2 and Σ x(n) r(n−1) = N R X cos(φ + ω) / 2, so
//!    (X/R) e^{jφ} = c + js with c = Σ x r / Σ r², s = (c cos ω − Σ x(n) r(n−1) / Σ r²) / sin ω.
//!    G(f) = A/U is the quotient of a's and u's (Σ r² cancels).
//!
//! Per sample: twelve biquads, seven multiply-adds, and the pole pair's fit
//! ([`crate::mode_arx`], one sample in ten).

use dsp::biquad::Df1State;
use nalgebra::Complex;
use protocol::BiquadCoeffs;

use crate::fir_lms::{lambda_of_sums, lambda_to_hz};
use crate::mode_arx::{ArxRead, ModeArx};

/// Nominal hop, s; each is the whole cycles of the last hop's frequency nearest it.
pub const HOP_S: f64 = 0.05;
/// Quality of each band-pass stage at the tracker's estimate.
pub const BAND_Q: f64 = 4.0;
/// Band-pass stages: four at Q 4 pass a 25 Hz component at 0.5 % of a 37 Hz one through a
/// band at 39 Hz (two: 8 %, and a multi-sine's neighbour then spreads the read by 2 Hz).
pub const STAGES: usize = 4;
/// Hops in a window, the read sliding by one hop: 0.2 s.
pub const WINDOW_HOPS: usize = 4;
/// The band-pass is moved to the estimate once it is this many of its bandwidths
/// (f / Q) away.
pub const RETUNE_BANDWIDTHS: f64 = 0.25;

/// What one hop measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandRead {
    /// The frequency carrying the band's reference energy, Hz (λ*).
    pub f_hz: f64,
    /// G(f) = A/U, acceleration over drive.
    pub g: Complex<f64>,
    /// RMS of the band-passed reference, m/s².
    pub rms_m_s2: f64,
    /// RMS spread of the band's reference components about `f_hz`, Hz: 0 for one tone.
    pub spread_hz: f64,
}

/// One band's probe.
#[derive(Debug, Clone)]
pub struct BandProbe {
    period_s: f64,
    centre_hz: f64,
    bandpass: BiquadCoeffs,
    bp: [[Df1State; STAGES]; 3],
    hop_len: u64,
    n: u64,
    /// Hops to skip after the band-pass moved (its transient).
    settle_hops: u32,
    /// The band-passed reference's last two samples, newest first.
    r: [f64; 2],
    /// This hop's sums.
    hop: Sums,
    /// The last [`WINDOW_HOPS`] hops' sums, and how many are in.
    ring: [Sums; WINDOW_HOPS],
    ring_count: usize,
    /// The mode's pole pair from the same band-passed a and u ([`crate::mode_arx`]).
    arx: ModeArx,
}

/// A hop's sums: Σ x², Σ x d, Σ d² (the middle sample lags one); Σ a r, Σ a(n) r(n−1),
/// Σ u r, Σ u(n) r(n−1); samples.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    sxx: f64,
    sxd: f64,
    sdd: f64,
    sa0: f64,
    sa1: f64,
    su0: f64,
    su1: f64,
    n: f64,
}

impl Sums {
    fn add(&mut self, o: &Self) {
        self.sxx += o.sxx;
        self.sxd += o.sxd;
        self.sdd += o.sdd;
        self.sa0 += o.sa0;
        self.sa1 += o.sa1;
        self.su0 += o.su0;
        self.su1 += o.su1;
        self.n += o.n;
    }
}

impl BandProbe {
    /// A probe at `centre_hz`, sample period `period_s`.
    pub fn new(centre_hz: f64, period_s: f64) -> Self {
        let mut p = Self {
            period_s,
            centre_hz,
            bandpass: BiquadCoeffs::default(),
            bp: [[Df1State::default(); STAGES]; 3],
            hop_len: 1,
            n: 0,
            settle_hops: 0,
            r: [0.0; 2],
            hop: Sums::default(),
            ring: [Sums::default(); WINDOW_HOPS],
            ring_count: 0,
            arx: ModeArx::new(period_s),
        };
        p.tune(centre_hz);
        p.hop_len = p.whole_cycles(centre_hz);
        p
    }

    /// The band-pass's centre, Hz.
    pub fn centre_hz(&self) -> f64 {
        self.centre_hz
    }

    /// Moves the band-pass to `f_hz` if it is [`RETUNE_BANDWIDTHS`] away; the next two
    /// hops (its transient) are left out of the windows.
    pub fn follow(&mut self, f_hz: f64) {
        if (f_hz - self.centre_hz).abs() > RETUNE_BANDWIDTHS * self.centre_hz / BAND_Q {
            self.tune(f_hz);
        }
    }

    fn tune(&mut self, f_hz: f64) {
        self.centre_hz = f_hz;
        self.bandpass = crate::design::bandpass(f_hz, BAND_Q, self.period_s);
        self.bp = [[Df1State::default(); STAGES]; 3];
        self.settle_hops = 2;
        self.ring_count = 0;
        self.arx.restart();
    }

    /// The mode's pole pair over the last half second, once per fit hop (None: no new
    /// window since the last call, or no mode fits).
    pub fn take_fit(&mut self) -> Option<ArxRead> {
        self.arx.take_read()
    }

    /// Samples in the whole cycles of `f_hz` nearest [`HOP_S`].
    fn whole_cycles(&self, f_hz: f64) -> u64 {
        crate::reference_probe::whole_cycles_len(HOP_S, f_hz, self.period_s)
    }

    /// How many more [`Self::step`]s until one returns true (at least 1).
    pub fn steps_to_hop_end(&self) -> u64 {
        self.hop_len.saturating_sub(self.n).max(1)
    }

    /// One sample. Returns true at the end of a hop ([`Self::end_hop`] is due).
    #[inline]
    pub fn step(&mut self, reference_m_s2: f64, acceleration_m_s2: f64, drive: f64) -> bool {
        let c = &self.bandpass;
        let [br, ba, bu] = &mut self.bp;
        let stages =
            |st: &mut [Df1State; STAGES], x: f64| st.iter_mut().fold(x, |v, s| s.process(c, v));
        let r = stages(br, reference_m_s2);
        let a = stages(ba, acceleration_m_s2);
        let u = stages(bu, drive);
        self.arx.push(a, u);
        let [r1, r2] = self.r;
        let d = r - 2.0 * r1 + r2;
        let h = &mut self.hop;
        h.sxx += r1 * r1;
        h.sxd += r1 * d;
        h.sdd += d * d;
        h.sa0 += a * r;
        h.sa1 += a * r1;
        h.su0 += u * r;
        h.su1 += u * r1;
        self.r = [r, r1];
        self.n += 1;
        self.n >= self.hop_len
    }

    /// Ends a hop: what it read (None while the band-pass settles or where nothing is
    /// defined, e.g. no reference at all). The next hop spans the whole cycles of this
    /// one's frequency.
    #[cold]
    #[inline(never)]
    pub fn end_hop(&mut self) -> Option<BandRead> {
        let mut hop = core::mem::take(&mut self.hop);
        hop.n = self.n as f64;
        self.n = 0;
        let hop_lambda = lambda_of_sums(hop.sxx, 2.0 * hop.sxx + hop.sxd).filter(|l| l.abs() < 1.0);
        let hop_hz = hop_lambda.map(|l| lambda_to_hz(l, self.period_s));
        self.hop_len = self.whole_cycles(hop_hz.unwrap_or(self.centre_hz));
        if self.settle_hops > 0 {
            self.settle_hops -= 1;
            return None;
        }
        self.ring.rotate_left(1);
        self.ring[WINDOW_HOPS - 1] = hop;
        self.ring_count = (self.ring_count + 1).min(WINDOW_HOPS);
        if self.ring_count < WINDOW_HOPS {
            return None;
        }
        let mut w = Sums::default();
        self.ring.iter().for_each(|h| w.add(h));
        let (sxx, sxd, sdd, n) = (w.sxx, w.sxd, w.sdd, w.n.max(1.0));
        let (a, u) = ((w.sa0, w.sa1), (w.su0, w.su1));
        let lambda = lambda_of_sums(sxx, 2.0 * sxx + sxd).filter(|l| l.abs() < 1.0);
        let f_hz = lambda.map(|l| lambda_to_hz(l, self.period_s));
        let (lambda, f_hz) = (lambda?, f_hz?);
        let sin = (1.0 - lambda * lambda).sqrt();
        let ratio = |(s0, s1): (f64, f64)| Complex::new(s0, (s0 * lambda - s1) / sin);
        let g = ratio(a) / ratio(u);
        let variance = ((sdd - sxd * sxd / sxx) / sxx).max(0.0);
        let spread_hz = variance.sqrt() / 2.0 / (sin * core::f64::consts::TAU * self.period_s);
        (g.re.is_finite() && g.im.is_finite()).then_some(BandRead {
            f_hz,
            g,
            rms_m_s2: (sxx / n).sqrt(),
            spread_hz,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 1e-4;

    /// One mode's closed form, H(jω) = ω_n² / (ω_n² − ω² + 2jζω_nω): the test drives
    /// steady-state tones through it and compares the reads with it.
    fn h(f_n: f64, zeta: f64, f: f64) -> Complex<f64> {
        let (wn, w) = (core::f64::consts::TAU * f_n, core::f64::consts::TAU * f);
        Complex::new(wn * wn, 0.0) / Complex::new(wn * wn - w * w, 2.0 * zeta * wn * w)
    }

    /// Drives the probe with r = cos ωt, u = U e^{jθ} r and a = H u (steady-state tones),
    /// and returns the reads after the band-pass settled.
    fn reads(f: f64, gu: Complex<f64>, ga: Complex<f64>, extra: &[(f64, f64)]) -> Vec<BandRead> {
        let mut p = BandProbe::new(40.0, T);
        let w = core::f64::consts::TAU * f;
        let mut out = Vec::new();
        for k in 0..20_000 {
            let t = k as f64 * T;
            let tone = |g: Complex<f64>| (g * Complex::from_polar(1.0, w * t)).re;
            let more: f64 = extra
                .iter()
                .map(|(amp, fx)| amp * (core::f64::consts::TAU * fx * t).cos())
                .sum();
            if p.step(tone(Complex::new(1.0, 0.0)) + more, tone(ga), tone(gu))
                && let Some(r) = p.end_hop()
            {
                out.push(r);
            }
        }
        out.split_off(4)
    }

    #[test]
    fn a_tone_in_the_band_reads_the_plants_response_at_it() {
        // u = 2e^{0.3j} r; a = H u with a mode at 39 Hz, ζ 0.03: G = A/U = H, whatever the
        // loop's factor from r to u.
        for f in [36.0, 39.0, 40.0, 41.5, 44.0] {
            let gu = Complex::from_polar(2.0, 0.3);
            let hf = h(39.0, 0.03, f);
            let rs = reads(f, gu, gu * hf, &[]);
            assert!(rs.len() > 20);
            for r in &rs {
                assert!((r.f_hz - f).abs() < 0.02, "{} vs {f}", r.f_hz);
                assert!((r.g / hf - 1.0).norm() < 1e-3, "{f}: {} vs {hf}", r.g);
                assert!(r.spread_hz < 0.1, "{f}: {}", r.spread_hz);
                // Four stages at Q 4: the gain at the centre is 1.
                if f == 40.0 {
                    assert!(
                        (r.rms_m_s2 / 0.5f64.sqrt() - 1.0).abs() < 0.01,
                        "{}",
                        r.rms_m_s2
                    );
                }
            }
        }
    }

    #[test]
    fn two_tones_in_the_band_are_not_pure() {
        let g = Complex::new(1.0, 0.0);
        let one = reads(41.0, g, g, &[(0.02, 12.0)]);
        let two = reads(41.0, g, g, &[(1.0, 37.0)]);
        // A 12 Hz tone at 2 % of the 41 Hz one is filtered to about 0.1 % of it.
        assert!(one.iter().all(|r| r.spread_hz < 0.2), "{:?}", one[0]);
        // Equal tones at 37 and 41 Hz (0.75 and 0.87 of them through the band-pass at 40 Hz):
        // a window of 0.2 s spans most of their beat (0.25 s), and reads them ±2 Hz apart.
        for r in &two {
            assert!((1.0..2.6).contains(&r.spread_hz), "{r:?}");
        }
    }

    #[test]
    fn a_records_spread_is_wide() {
        // White noise through the band-pass at 40 Hz (Q 4, four stages).
        let mut p = BandProbe::new(40.0, T);
        let mut seed = 1u64;
        let mut spreads = Vec::new();
        for _ in 0..50_000 {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let x = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            if p.step(x, x, x)
                && let Some(r) = p.end_hop()
            {
                spreads.push(r.spread_hz);
            }
        }
        spreads.sort_by(f64::total_cmp);
        let median = spreads[spreads.len() / 2];
        assert!(median > 2.0, "{median}");
    }

    #[test]
    fn a_retune_reads_nothing_until_a_settled_window() {
        let mut p = BandProbe::new(40.0, T);
        p.follow(40.5);
        assert_eq!(p.centre_hz(), 40.0, "within a quarter bandwidth: stays");
        p.follow(45.0);
        assert_eq!(p.centre_hz(), 45.0);
        let (mut got, mut hops) = (0, 0);
        for k in 0..5_000 {
            let x = (core::f64::consts::TAU * 45.0 * k as f64 * T).cos();
            if p.step(x, x, x) {
                hops += 1;
                got += usize::from(p.end_hop().is_some());
            }
        }
        assert!(got >= 5);
        // Two hops to settle, then a window fills.
        assert_eq!(got, hops - 2 - (WINDOW_HOPS - 1));
    }
}
