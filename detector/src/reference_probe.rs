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
use crate::lock_in::{ModeFit, unit_factor};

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
/// The followed mode's pole is annihilated only this far from the sine, Hz
/// ([`ReferenceProbe::set_mode`]).
pub const ANNIHILATOR_CLEARANCE_HZ: f64 = 1.0;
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
    /// The followed mode's pole pair as a FIR on the acceleration, A_p(z) =
    /// 1 + c₁z⁻¹ + c₂z⁻² ([`Self::set_mode`]; [1, 0, 0]: none), its last two inputs, and
    /// A_p(e^{jω_r T}) at the sine, which each hop's A is divided by.
    annihilator: [f64; 3],
    a_past: [f64; 2],
    annihilator_at_sine: Complex<f64>,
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
            annihilator: [1.0, 0.0, 0.0],
            a_past: [0.0; 2],
            annihilator_at_sine: Complex::new(1.0, 0.0),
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
            let [_, c1, c2] = self.annihilator;
            let a = acceleration_m_s2 + c1 * self.a_past[0] + c2 * self.a_past[1];
            self.a_past = [acceleration_m_s2, self.a_past[0]];
            let c = &self.bandpass;
            let a = self.bp_a[0].process(c, a);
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
        let hop = (self.hop_a / self.annihilator_at_sine, self.hop_u);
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
        if !sine || (locked && !agrees(self.locked_hz, self.locked_amplitude, f64::INFINITY)) {
            self.unlock();
        } else if locked && !agrees(self.locked_hz, self.locked_amplitude, AMPLITUDE_TOL) {
            // The same sine at another level (a level ladder's step): G = A/U stays the
            // plant's, so the lock stays and the windows go on; steadiness is judged anew.
            self.locked_amplitude = amplitude;
            self.recent_count = 0;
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

    /// Filters the acceleration, from the next hop on, by the pole pair of `mode`,
    /// A_p(z) = (1 − p z⁻¹)(1 − p̄ z⁻¹): the mode's free ring (after a step, an APC
    /// correction, a new notch set), which leaks into a window at the sine two hertz away,
    /// is annihilated, and the response at the sine is unchanged (each hop's A is divided
    /// by A_p there; A_p·G is smooth near the mode, so a drive whose phasor moves within
    /// the window is read as well as a steady one).
    ///
    /// A pole within [`ANNIHILATOR_CLEARANCE_HZ`] of the sine is put that far from it, on
    /// its side: A_p would otherwise annihilate the sine itself, and the window's reading
    /// would be pulled onto the pole.
    pub fn set_mode(&mut self, mode: Option<&ModeFit>) {
        if mode.is_some_and(|m| !(m.zeta.is_finite() && m.natural_hz.is_finite())) {
            return;
        }
        let clear = mode.map(|m| {
            let side = if m.natural_hz >= self.locked_hz {
                1.0
            } else {
                -1.0
            };
            let natural_hz = if (m.natural_hz - self.locked_hz).abs() < ANNIHILATOR_CLEARANCE_HZ {
                self.locked_hz + side * ANNIHILATOR_CLEARANCE_HZ
            } else {
                m.natural_hz
            };
            ModeFit { natural_hz, ..*m }
        });
        let mode = clear.as_ref();
        self.annihilator = mode.map_or([1.0, 0.0, 0.0], |m| {
            let wn = core::f64::consts::TAU * m.natural_hz;
            let zeta = m.zeta.clamp(1e-3, 0.5);
            let r = (-zeta * wn * self.period_s).exp();
            let theta = wn * (1.0 - zeta * zeta).sqrt() * self.period_s;
            [1.0, -2.0 * r * theta.cos(), r * r]
        });
        let z_inv = Complex::from_polar(
            1.0,
            -core::f64::consts::TAU * self.locked_hz * self.period_s,
        );
        let [c0, c1, c2] = self.annihilator;
        let at = Complex::new(c0, 0.0) + z_inv * c1 + z_inv * z_inv * c2;
        self.annihilator_at_sine = if at.norm() > 0.0 && at.re.is_finite() {
            at
        } else {
            Complex::new(1.0, 0.0)
        };
    }

    /// Locks the lock-in to `f_hz`: hops of the whole cycles nearest [`HOP_S`].
    fn lock(&mut self, f_hz: f64, amplitude: f64) {
        (self.locked_hz, self.locked_amplitude) = (f_hz, amplitude);
        self.hop_len = whole_cycles_len(HOP_S, f_hz, self.period_s);
        self.rotation = Complex::from_polar(1.0, core::f64::consts::TAU * f_hz * self.period_s);
        self.phasor = Complex::new(1.0, 0.0);
        self.bandpass = crate::design::bandpass(f_hz, BANDPASS_Q, self.period_s);
        self.bp_a = [Df1State::default(); 2];
        self.bp_u = [Df1State::default(); 2];
        self.ring_count = 0;
        self.recent_count = 0;
        self.set_mode(None);
    }

    fn unlock(&mut self) {
        self.locked_hz = f64::NAN;
        self.hop_len = self.ident_len;
        self.ring_count = 0;
        self.recent_count = 0;
    }
}

/// Samples in the whole cycles of `f_hz` nearest `hop_s` (at least 8), at `period_s`: a
/// hop over which a sine at `f_hz` demodulates without a remainder.
pub(crate) fn whole_cycles_len(hop_s: f64, f_hz: f64, period_s: f64) -> u64 {
    let cycles = (hop_s * f_hz).round().max(1.0);
    ((cycles / (f_hz * period_s)).round() as u64).max(8)
}

/// The mode after its pole pair moved: D̃' = D̃·G₀/G at `f_hz`, where `base` is the mode
/// when the response there was `g0` and it is now `g`; D̃ is the factor of unit static
/// gain ([`unit_factor`]): the move keeps the table's static gain, as the plant's drift does.
/// None if D̃' is no positively damped pole pair with a peak (what moved was not that
/// pair alone).
pub fn moved_mode(base: &ModeFit, g0: Complex<f64>, g: Complex<f64>, f_hz: f64) -> Option<ModeFit> {
    let d = unit_factor(base, f_hz) * (g0 / g);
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

    /// A one-mode plant (a discrete pole pair at `mode_hz`, ζ 0.035, a(n) = u(n) − a₁a(n−1)
    /// − a₂a(n−2)) under a 40 Hz drive whose phasor steps at 0.6 s (an APC correction:
    /// twice the amplitude, half a radian on), so the mode rings; the probe's annihilator at
    /// `annihilate`. Returns the plant's exact response at 40 Hz and every window's G that
    /// ends after the step.
    fn stepped(mode_hz: f64, annihilate: Option<ModeFit>) -> (Complex<f64>, Vec<Complex<f64>>) {
        let t_s = 1e-4;
        let wn = core::f64::consts::TAU * mode_hz;
        let zeta: f64 = 0.035;
        let r = (-zeta * wn * t_s).exp();
        let (a1, a2) = (
            -2.0 * r * (wn * (1.0 - zeta * zeta).sqrt() * t_s).cos(),
            r * r,
        );
        let z_inv = Complex::from_polar(1.0, -core::f64::consts::TAU * 40.0 * t_s);
        let g = Complex::new(1.0, 0.0) / (1.0 + z_inv * a1 + z_inv * z_inv * a2);
        let mut probe = ReferenceProbe::new(t_s);
        let (mut y, mut out, mut set) = ([0.0f64; 2], Vec::new(), false);
        for k in 0..14_000u64 {
            let t = k as f64 * t_s;
            let phasor = if t < 0.6 {
                Complex::new(0.01, 0.0)
            } else {
                Complex::from_polar(0.02, 0.5)
            };
            let u = (phasor * Complex::from_polar(1.0, core::f64::consts::TAU * 40.0 * t)).im;
            let a = u - a1 * y[0] - a2 * y[1];
            y = [a, y[0]];
            let reference = 3.0 * (core::f64::consts::TAU * 40.0 * t).sin();
            if probe.step(reference, a, u) {
                let w = probe.end_hop();
                if !set && probe.locked_hz().is_some() {
                    probe.set_mode(annihilate.as_ref());
                    set = true;
                }
                if let Some(w) = w.filter(|_| t > 0.6) {
                    out.push(w.g);
                }
            }
        }
        (g, out)
    }

    #[test]
    fn the_annihilator_removes_the_modes_ring_and_leaves_the_response_at_the_sine() {
        let at = |f: f64| ModeFit {
            natural_hz: f,
            zeta: 0.035,
            peak_hz: f,
        };
        let worst = |(g, v): (Complex<f64>, Vec<Complex<f64>>)| {
            v.iter().map(|w| (w / g - 1.0).norm()).fold(0.0, f64::max)
        };
        // The mode 2 Hz above the sine rings after the drive's step: with no annihilator the
        // windows after it are off by 25 %; with one at the mode's pole, not at all (A_p·a is
        // the drive through the plant's numerator), and one a hertz off takes 40 % of it
        // away (the windows then read the mode nearer, and the next is put there).
        let bare = worst(stepped(42.0, None));
        let exact = worst(stepped(42.0, Some(at(42.0))));
        let near = worst(stepped(42.0, Some(at(41.0))));
        assert!(bare > 0.1, "{bare}");
        assert!(exact < 1e-6, "{exact} vs {bare}");
        assert!(near < 0.7 * bare, "{near} vs {bare}");
        // A pole put on the sine itself is kept a clearance away (the sine is not
        // annihilated), and the last window reads the plant within the ring's tail.
        let (g, v) = stepped(42.0, Some(at(40.0)));
        assert!(
            (v[v.len() - 1] / g - 1.0).norm() < 1e-2,
            "{:?} vs {g}",
            v.last()
        );
    }

    #[test]
    fn a_level_step_of_the_same_sine_keeps_the_lock() {
        let mut probe = ReferenceProbe::new(1e-4);
        let g = eq35(39.0, 40.0);
        let mut unlocked_after_lock = false;
        let mut locked = false;
        for k in 0..20_000u64 {
            let t = k as f64 * 1e-4;
            // 1.5 m/s² for 1 s, then 3 m/s² (a ladder's step; the drive doubles with it).
            let level = if t < 1.0 { 1.5 } else { 3.0 };
            let r = level * (core::f64::consts::TAU * 40.0 * t).sin();
            let u = Complex::from_polar(0.005 * level, core::f64::consts::TAU * 40.0 * t);
            if probe.step(r, (g * u).im, u.im) {
                let w = probe.end_hop();
                locked |= probe.locked_hz().is_some();
                unlocked_after_lock |= locked && probe.locked_hz().is_none();
                if t > 1.5 {
                    let w = w.unwrap();
                    assert!((w.g / g - 1.0).norm() < 1e-6);
                }
            }
        }
        assert!(locked && !unlocked_after_lock);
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
