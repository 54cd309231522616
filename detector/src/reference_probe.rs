//! Following a mode through the test's own sine, once the tones are off: the reference
//! carries the energy near the resonance, so it is the probe.
//!
//! 1. The reference is identified as one steady sine by eq 30's λ* over hops of it: for a
//!    pure sine x(n+1) + x(n−1) = 2 cos(ωT) x(n) exactly, so λ* = cos ωT; two hops in a row
//!    that agree within [`FREQ_TOL_HZ`] lock the probe to it (a record or a sweep never
//!    does, and unlocks it).
//! 2. A lock-in at that frequency measures the plant's response G = A/U, acceleration over
//!    the valve drive, over a window of whole cycles, both through the same band-passes at
//!    the sine ([`BANDPASS_Q`]). G is the plant's whatever the loop does around it (APC's
//!    corrections, a new notch set) once their transients are gone; a window is steady when
//!    it agrees with the two before within [`STEADY_TOL`].
//! 3. A change of G is read as a move of the nearest tracked mode's pole pair. Near it the
//!    plant is G(s) = c(s)/D̃(s), D̃ = 1 − (ω/ω_n)² + 2jζω/ω_n the pair of unit static gain,
//!    with c(s) what the other factors make; if only that pair moved, G₀/G = D̃'/D̃ at the
//!    sine's frequency, so D̃' = D̃·G₀/G gives the new ω_n' and ζ' in closed form
//!    ([`moved_mode`]). D̃ itself is the tracker's last mode fit through its tones
//!    ([`crate::lock_in::fit_mode`]).
//!
//! Per sample: two λ sums; once locked, four biquads, a phasor rotation and two complex
//! accumulations. No tones.

use dsp::biquad::Df1State;
use nalgebra::Complex;
use protocol::BiquadCoeffs;

use crate::fir_lms::{lambda_of_sums, lambda_to_hz};
use crate::lock_in::ModeFit;

/// Length of a hop while the sine is identified, s; once locked, the whole cycles nearest.
pub const HOP_S: f64 = 0.05;
/// Quality of each of the two band-passes at the sine that the acceleration and the drive
/// go through alike before the lock-in (the ratio at the sine is unchanged): the drive's
/// slow motion, 50× its component at a 40 Hz, 3 m/s² sine, leaks into a window otherwise.
pub const BANDPASS_Q: f64 = 2.0;
/// Hops in a window: 0.2 s, 8 cycles of the default bench's 40 Hz sine.
pub const WINDOW_HOPS: usize = 4;
/// Two hops' frequencies agree within this: one steady sine, Hz.
pub const FREQ_TOL_HZ: f64 = 0.01;
/// A window is steady when its G is within this relative change of the two before.
pub const STEADY_TOL: f64 = 0.01;
/// The reference's amplitude stays within this relative change of the lock's (locking
/// takes a fifth of it between two hops).
pub const AMPLITUDE_TOL: f64 = 0.05;
/// Least reference amplitude the probe measures with, m/s² (peak).
pub const MIN_AMPLITUDE_M_S2: f64 = 0.1;

/// One window's response at the sine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// G = A/U, acceleration over drive.
    pub g: Complex<f64>,
    /// It agrees with the two windows before within [`STEADY_TOL`].
    pub steady: bool,
}

/// The probe's state: the sine it is locked to and the lock-in's windows.
#[derive(Debug, Clone)]
pub struct ReferenceProbe {
    period_s: f64,
    ident_len: u64,
    hop_len: u64,
    n: u64,
    /// The reference's last two samples, newest first.
    x: [f64; 2],
    /// Σ x(n)², Σ x(n)(x(n+1) + x(n−1)) over the hop (the middle sample lags one).
    sxx: f64,
    sxy: f64,
    /// The last hop's frequency, Hz, and amplitude, m/s² (NaN: none).
    last_hz: f64,
    last_amplitude: f64,
    /// The amplitude locked at, m/s².
    locked_amplitude: f64,
    /// The frequency locked to, Hz (NaN: not locked).
    locked_hz: f64,
    rotation: Complex<f64>,
    phasor: Complex<f64>,
    /// The band-pass at the locked frequency, and its two stages' states for a and u.
    bandpass: BiquadCoeffs,
    bp_a: [Df1State; 2],
    bp_u: [Df1State; 2],
    /// This hop's Σ a·e^{−jωt} and Σ u·e^{−jωt}.
    hop_a: Complex<f64>,
    hop_u: Complex<f64>,
    ring: [(Complex<f64>, Complex<f64>); WINDOW_HOPS],
    ring_count: usize,
    /// G of the last three windows, newest last.
    recent: [Complex<f64>; 3],
    recent_count: usize,
}

impl ReferenceProbe {
    /// A probe at sample period `period_s`, not locked.
    pub fn new(period_s: f64) -> Self {
        let ident_len = ((HOP_S / period_s).round() as u64).max(8);
        let zero = Complex::new(0.0, 0.0);
        Self {
            period_s,
            ident_len,
            hop_len: ident_len,
            n: 0,
            x: [0.0; 2],
            sxx: 0.0,
            sxy: 0.0,
            last_hz: f64::NAN,
            last_amplitude: f64::NAN,
            locked_amplitude: f64::NAN,
            locked_hz: f64::NAN,
            rotation: Complex::new(1.0, 0.0),
            phasor: Complex::new(1.0, 0.0),
            bandpass: BiquadCoeffs::default(),
            bp_a: [Df1State::default(); 2],
            bp_u: [Df1State::default(); 2],
            hop_a: zero,
            hop_u: zero,
            ring: [(zero, zero); WINDOW_HOPS],
            ring_count: 0,
            recent: [zero; 3],
            recent_count: 0,
        }
    }

    /// How many more [`Self::step`]s until one returns true (at least 1).
    pub fn steps_to_hop_end(&self) -> u64 {
        self.hop_len.saturating_sub(self.n).max(1)
    }

    /// The sine's frequency it is locked to, Hz (None: no steady sine).
    pub fn locked_hz(&self) -> Option<f64> {
        self.locked_hz.is_finite().then_some(self.locked_hz)
    }

    /// One sample: reference `reference_m_s2`, measured acceleration `acceleration_m_s2`,
    /// the drive `drive`. Returns true at the end of a hop ([`Self::end_hop`] is due).
    #[inline]
    pub fn step(&mut self, reference_m_s2: f64, acceleration_m_s2: f64, drive: f64) -> bool {
        // λ sums of the reference: the middle sample x[0] with its neighbours.
        let mid = self.x[0];
        self.sxx += mid * mid;
        self.sxy += mid * (reference_m_s2 + self.x[1]);
        self.x = [reference_m_s2, mid];
        if self.locked_hz.is_finite() {
            let c = &self.bandpass;
            let a = self.bp_a[0].process(c, acceleration_m_s2);
            let a = self.bp_a[1].process(c, a);
            let u = self.bp_u[0].process(c, drive);
            let u = self.bp_u[1].process(c, u);
            let e = self.phasor.conj();
            self.hop_a += e * a;
            self.hop_u += e * u;
            self.phasor *= self.rotation;
        }
        self.n += 1;
        self.n >= self.hop_len
    }

    /// Ends a hop: checks the sine, and returns the window's G = A/U once the window is
    /// full, with whether it agrees with the two windows before within [`STEADY_TOL`].
    #[cold]
    #[inline(never)]
    pub fn end_hop(&mut self) -> Option<Window> {
        let n = self.n as f64;
        let hop = (self.hop_a, self.hop_u);
        let lambda = lambda_of_sums(self.sxx, self.sxy);
        let amplitude = (2.0 * self.sxx / n).sqrt();
        let (zero, one) = (Complex::new(0.0, 0.0), Complex::new(1.0, 0.0));
        (self.n, self.sxx, self.sxy, self.hop_a, self.hop_u) = (0, 0.0, 0.0, zero, zero);
        // Renormalise the oscillator once a hop (the rotation's rounding would grow).
        self.phasor /= self.phasor.norm();
        let f_hz = lambda.map_or(f64::NAN, |l| lambda_to_hz(l, self.period_s));
        let sine = amplitude >= MIN_AMPLITUDE_M_S2 && f_hz.is_finite() && f_hz > 0.0;
        let agrees = |f: f64, a: f64, tol: f64| {
            (f_hz - f).abs() <= FREQ_TOL_HZ && (amplitude / a - 1.0).abs() <= tol
        };
        let locked = self.locked_hz.is_finite();
        if !sine || (locked && !agrees(self.locked_hz, self.locked_amplitude, AMPLITUDE_TOL)) {
            self.unlock();
        }
        if !self.locked_hz.is_finite() {
            // Locks on two hops that agree in frequency and amplitude: not during a fade.
            if sine && agrees(self.last_hz, self.last_amplitude, 0.2 * AMPLITUDE_TOL) {
                self.lock(f_hz, amplitude);
            }
            (self.last_hz, self.last_amplitude) = (f_hz, amplitude);
            return None;
        }
        self.ring.rotate_left(1);
        self.ring[WINDOW_HOPS - 1] = hop;
        self.ring_count = (self.ring_count + 1).min(WINDOW_HOPS);
        if self.ring_count < WINDOW_HOPS {
            return None;
        }
        let (a, u) = self
            .ring
            .iter()
            .fold((zero, zero), |s, h| (s.0 + h.0, s.1 + h.1));
        let g = a / u;
        if !(g.re.is_finite() && g.im.is_finite()) {
            return None;
        }
        self.recent.rotate_left(1);
        self.recent[2] = g;
        self.recent_count = (self.recent_count + 1).min(3);
        let steady = self.recent_count == 3
            && self.recent[..2]
                .iter()
                .all(|r| (g / r - one).norm() <= STEADY_TOL);
        Some(Window { g, steady })
    }

    /// Locks the lock-in to `f_hz`: hops of the whole cycles nearest [`HOP_S`].
    fn lock(&mut self, f_hz: f64, amplitude: f64) {
        (self.locked_hz, self.locked_amplitude) = (f_hz, amplitude);
        let cycles = (HOP_S * f_hz).round().max(1.0);
        self.hop_len = ((cycles / (f_hz * self.period_s)).round() as u64).max(8);
        self.rotation = Complex::from_polar(1.0, core::f64::consts::TAU * f_hz * self.period_s);
        self.phasor = Complex::new(1.0, 0.0);
        self.bandpass = crate::design::bandpass(f_hz, BANDPASS_Q, self.period_s);
        self.bp_a = [Df1State::default(); 2];
        self.bp_u = [Df1State::default(); 2];
        self.ring_count = 0;
        self.recent_count = 0;
    }

    fn unlock(&mut self) {
        self.locked_hz = f64::NAN;
        self.hop_len = self.ident_len;
        self.ring_count = 0;
        self.recent_count = 0;
    }
}

/// D̃(jω) = 1 − (ω/ω_n)² + 2jζω/ω_n: the mode's pole pair with unit static gain, as
/// eq 35 writes each factor, at `f_hz`.
fn factor(natural_hz: f64, zeta: f64, f_hz: f64) -> Complex<f64> {
    let x = f_hz / natural_hz;
    Complex::new(1.0 - x * x, 2.0 * zeta * x)
}

/// The mode after its pole pair moved: D̃' = D̃·G₀/G at `f_hz`, where `base` is the mode
/// when the response there was `g0` and it is now `g`; D̃ is the factor of unit static
/// gain (`factor`): the move keeps the table's static gain, as the plant's drift does.
/// None if D̃' is no positively damped pole pair with a peak (what moved was not that
/// pair alone).
pub fn moved_mode(base: &ModeFit, g0: Complex<f64>, g: Complex<f64>, f_hz: f64) -> Option<ModeFit> {
    let d = factor(base.natural_hz, base.zeta, f_hz) * (g0 / g);
    // 1 − (f/f_n')² = Re D̃', 2ζ' f/f_n' = Im D̃'.
    let x2 = 1.0 - d.re;
    if x2.is_nan() || x2 <= 0.0 {
        return None;
    }
    let x = x2.sqrt();
    let natural_hz = f_hz / x;
    let zeta = d.im / (2.0 * x);
    let peak2 = 1.0 - 2.0 * zeta * zeta;
    (zeta > 0.0 && peak2 > 0.0 && natural_hz.is_finite()).then(|| ModeFit {
        natural_hz,
        zeta,
        peak_hz: natural_hz * peak2.sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eq 35 (unit DC gain) with its first pole pair at `f1_hz`, acceleration over drive at
    /// `f_hz`: an independent closed form of the plant.
    fn eq35(f1_hz: f64, f_hz: f64) -> Complex<f64> {
        let s = Complex::new(0.0, core::f64::consts::TAU * f_hz);
        let factor = |fn_hz: f64, zeta: f64| {
            let wn = core::f64::consts::TAU * fn_hz;
            (s * s + s * (2.0 * zeta * wn) + wn * wn) / (wn * wn)
        };
        s * s * factor(60.0, 0.01) / (factor(f1_hz, 0.035) * factor(65.0, 0.05))
    }

    #[test]
    fn a_pole_pair_that_moved_is_found_from_one_frequency_in_closed_form() {
        let base = ModeFit {
            natural_hz: 39.0,
            zeta: 0.035,
            peak_hz: 39.0 * (1.0f64 - 2.0 * 0.035 * 0.035).sqrt(),
        };
        for (to, f) in [(36.0, 40.0), (42.0, 40.0), (35.0, 37.0), (39.5, 3.0)] {
            let m = moved_mode(&base, eq35(39.0, f), eq35(to, f), f).unwrap();
            assert!((m.natural_hz - to).abs() < 1e-9, "{to} at {f}: {m:?}");
            assert!((m.zeta - 0.035).abs() < 1e-9, "{m:?}");
        }
        // A change that is no move of that pair (the response halved) fits none or another.
        let g0 = eq35(39.0, 40.0);
        assert!(moved_mode(&base, g0, -g0, 40.0).is_none());
    }

    /// Feeds `seconds` of a plant G at the reference `f_hz` through the probe; returns the
    /// last steady G and how many windows were steady.
    fn run(
        probe: &mut ReferenceProbe,
        seconds: f64,
        g: impl Fn(f64) -> Complex<f64>,
    ) -> (Option<Complex<f64>>, usize) {
        let t_s = probe.period_s;
        let (mut last, mut steady) = (None, 0);
        for k in 0..(seconds / t_s) as u64 {
            let t = k as f64 * t_s;
            // A 40 Hz reference; the drive a sine at it, the response G times the drive.
            let (r, f) = (3.0 * (core::f64::consts::TAU * 40.0 * t).sin(), 40.0);
            let u = Complex::from_polar(0.01, core::f64::consts::TAU * f * t);
            let a = (g(t) * u).im;
            if probe.step(r, a, u.im)
                && let Some(w) = probe.end_hop().filter(|w| w.steady)
            {
                last = Some(w.g);
                steady += 1;
            }
        }
        (last, steady)
    }

    #[test]
    fn the_probe_locks_to_a_steady_sine_and_measures_the_plant_at_it() {
        let mut probe = ReferenceProbe::new(1e-4);
        let g = eq35(39.0, 40.0);
        let (last, steady) = run(&mut probe, 1.0, |_| g);
        assert!((probe.locked_hz().unwrap() - 40.0).abs() < 1e-6);
        assert!(steady >= 10, "{steady}");
        assert!((last.unwrap() / g - 1.0).norm() < 1e-6, "{last:?} vs {g}");
        // A sweep never locks; a silent reference unlocks.
        let mut probe = ReferenceProbe::new(1e-4);
        let mut locks = 0;
        for k in 0..20_000u64 {
            let t = k as f64 * 1e-4;
            let r = (core::f64::consts::TAU * (20.0 + 10.0 * t) * t).sin();
            if probe.step(r, r, r) {
                assert!(probe.end_hop().is_none());
                locks += probe.locked_hz().is_some() as u32;
            }
        }
        assert_eq!(locks, 0);
        let mut probe = ReferenceProbe::new(1e-4);
        run(&mut probe, 0.5, |_| g);
        for _ in 0..1000 {
            if probe.step(0.0, 0.0, 0.0) {
                probe.end_hop();
            }
        }
        assert!(probe.locked_hz().is_none());
        // Non-finite input: no G, no panic.
        for _ in 0..1000 {
            if probe.step(f64::NAN, f64::NAN, 0.0) {
                assert!(probe.end_hop().is_none());
            }
        }
    }
}
