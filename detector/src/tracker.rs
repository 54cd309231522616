//! One resonance tracker: two excitation tones (eq 23) around a centre, a band-pass around
//! them, the FIR/LMS estimator (eqs 24–32) over blocks, and a peak fit.
//!
//! A block is one beat period of the two tones (1/Δf), because eq 27 averages J over the
//! signal: over a whole beat period λ* of eq 30 is exact. From λ* and the block's mean
//! square the tracker recovers the power at each tone, of the response and of the valve
//! drive alike; their ratio is the plant's |H|² at the tone, independent of the loop around
//! it. With the points of two tone positions it fits the mode's 1/|H|²; the fit gives the
//! peak's shape (its sharpness, ~1/(4ζ²)), and the estimate is the vertex of that shape
//! through the newest pair alone, so that a pair measured before the resonance moved does
//! not pull the estimate (during a drift the older pair is one block stale). The tones
//! move only when the estimate leaves them by more than a quarter spacing; after a move the
//! block starts with a settling time that is not measured (the plant's response to the new
//! tones, the band-pass and the cascade must settle first).

use dsp::biquad::Df1State;
use protocol::{BiquadCoeffs, ExcitationComponent, MAX_NOTCHES};
use serde::{Deserialize, Serialize};

use crate::design::{bandpass, notch_eq34};
use crate::fir_lms::{BlockLambda, FirLms, hz_to_lambda};

/// One mode to track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeConfig {
    /// Where to start looking, Hz.
    pub expected_hz: f64,
    /// The estimate stays within expected ± this, Hz.
    pub search_hz: f64,
    /// Tone spacing for this mode, Hz (default: `[detector] spacing_hz`); the block is
    /// 1/spacing long.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spacing_hz: Option<f64>,
}

/// How a tracker turns a block of samples into λ*.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Estimator {
    /// The block's minimiser of eq 27 in closed form (eq 29 = 0): what eq 32 converges to.
    BlockLs,
    /// The mean over the block of the LMS λ of eq 32.
    Lms,
}

/// Settings shared by every tracker (from `[detector]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerSettings {
    /// The input weighting (its exact gain is divided out of the tone powers).
    pub weighting: crate::weighting::Weighting,
    /// Sample period T, s.
    pub period_s: f64,
    /// Default tone spacing, Hz.
    pub spacing_hz: f64,
    /// Length of the first block, which only sets the amplitude, s.
    pub priming_s: f64,
    /// Unmeasured start of a block after the tones moved, s.
    pub settle_s: f64,
    /// Block estimate of λ*.
    pub estimator: Estimator,
    /// LMS adaptive gain μ of eq 32 (normalised by signal power when `normalised`).
    pub mu: f64,
    /// Power-normalised LMS step.
    pub normalised: bool,
    /// Band-pass quality factor.
    pub bandpass_q: f64,
    /// Target RMS of the tracker's band-passed response (amplitude control), m/s² (weighted).
    pub target_rms_m_s2: f64,
    /// Excitation amplitude bounds per tone, drive units.
    pub amplitude_range: (f64, f64),
    /// Hold the estimate while the reference's RMS in the band exceeds this, m/s².
    pub reference_guard_m_s2: f64,
}

/// The cascade notches inside the detector are wide and full-depth.
const CASCADE_XI: f64 = 0.3;

/// A tracker's state.
#[derive(Debug, Clone)]
pub struct Tracker {
    mode: ModeConfig,
    estimator: Estimator,
    spacing_hz: f64,
    centre_hz: f64,
    estimate_hz: f64,
    amplitude: f64,
    lms: FirLms,
    block: BlockLambda,
    bp: BiquadCoeffs,
    bp_in: [Df1State; 2],
    bp_ref: [Df1State; 2],
    bp_drive: [Df1State; 2],
    pre: [(BiquadCoeffs, Df1State); MAX_NOTCHES],
    pre_drive: [Df1State; MAX_NOTCHES],
    drive_block: BlockLambda,
    drive_sq: f64,
    pre_centres: [f64; MAX_NOTCHES],
    pre_count: usize,
    lambda_sum: f64,
    in_sq: f64,
    ref_sq: f64,
    measured: u64,
    n: u64,
    measure_len: u64,
    priming_len: u64,
    settle_len: u64,
    settling: bool,
    blocks: u64,
    held_blocks: u64,
    points: [(f64, f64); 4],
    point_count: usize,
    /// Sharpness of the peak, q = (α/γ_min)·v*² of the fit (≈ 1/(4ζ²) for one mode);
    /// NaN until the first fit.
    shape_q: f64,
}

impl Tracker {
    /// A tracker starting at the mode's expected frequency with amplitude `amplitude0`.
    pub fn new(mode: ModeConfig, s: &TrackerSettings, amplitude0: f64) -> Self {
        let spacing_hz = mode.spacing_hz.unwrap_or(s.spacing_hz);
        let lo = hz_to_lambda(mode.expected_hz + mode.search_hz, s.period_s);
        let hi = hz_to_lambda((mode.expected_hz - mode.search_hz).max(0.1), s.period_s);
        let lambda0 = hz_to_lambda(mode.expected_hz, s.period_s);
        let samples = |t: f64| (t / s.period_s).round().max(1.0) as u64;
        Self {
            mode,
            estimator: s.estimator,
            spacing_hz,
            centre_hz: mode.expected_hz,
            estimate_hz: mode.expected_hz,
            amplitude: amplitude0,
            lms: FirLms::new(
                lambda0,
                s.mu,
                s.normalised,
                4.0 / (spacing_hz * s.period_s),
                (lo, hi),
            ),
            block: BlockLambda::default(),
            bp: bandpass(mode.expected_hz, s.bandpass_q, s.period_s),
            bp_in: [Df1State::default(); 2],
            bp_ref: [Df1State::default(); 2],
            bp_drive: [Df1State::default(); 2],
            pre: [(BiquadCoeffs::IDENTITY, Df1State::default()); MAX_NOTCHES],
            pre_drive: [Df1State::default(); MAX_NOTCHES],
            drive_block: BlockLambda::default(),
            drive_sq: 0.0,
            pre_centres: [f64::NAN; MAX_NOTCHES],
            pre_count: 0,
            lambda_sum: 0.0,
            in_sq: 0.0,
            ref_sq: 0.0,
            measured: 0,
            n: 0,
            measure_len: samples(1.0 / spacing_hz),
            priming_len: samples(s.priming_s),
            settle_len: samples(s.settle_s),
            settling: false,
            blocks: 0,
            held_blocks: 0,
            points: [(0.0, 0.0); 4],
            point_count: 0,
            shape_q: f64::NAN,
        }
    }

    /// The current estimate, Hz.
    pub fn estimate_hz(&self) -> f64 {
        self.estimate_hz
    }

    /// Centre of the two tones, Hz.
    pub fn centre_hz(&self) -> f64 {
        self.centre_hz
    }

    /// The excitation amplitude per tone, drive units.
    pub fn amplitude(&self) -> f64 {
        self.amplitude
    }

    /// Blocks during which the estimate was held by the reference guard.
    pub fn held_blocks(&self) -> u64 {
        self.held_blocks
    }

    /// Longest block, cycles: settling plus one beat period.
    pub fn block_len(&self) -> u64 {
        self.settle_len + self.measure_len
    }

    /// Sets the cascade: notches at the tone centres of the trackers before this one. A
    /// change makes the next block settle first.
    pub fn set_cascade(&mut self, centres_hz: &[f64], period_s: f64) {
        self.pre_count = centres_hz.len().min(MAX_NOTCHES);
        let mut changed = false;
        for ((centre, pre), f) in self
            .pre_centres
            .iter_mut()
            .zip(self.pre.iter_mut())
            .zip(centres_hz)
        {
            if *centre != *f {
                *centre = *f;
                pre.0 = notch_eq34(hz_to_lambda(*f, period_s), CASCADE_XI, 0.0);
                changed = true;
            }
        }
        if changed {
            self.start_settling();
        }
    }

    /// Leaves the next `settle_s` unmeasured (the loop changed: tones, cascade or notches).
    pub fn start_settling(&mut self) {
        if self.blocks > 0 && !self.settling {
            self.settling = true;
            self.restart_block();
        }
    }

    fn restart_block(&mut self) {
        (
            self.lambda_sum,
            self.in_sq,
            self.ref_sq,
            self.measured,
            self.n,
        ) = (0.0, 0.0, 0.0, 0, 0);
        self.drive_sq = 0.0;
        self.block.take();
        self.drive_block.take();
    }

    /// One sample: `signal` is the (weighted) response a_f − a_r, `reference` the
    /// (weighted) a_r, `drive` the valve command. Returns true when the block is complete
    /// (call [`Self::end_block`]).
    #[inline]
    pub fn step(&mut self, signal: f64, reference: f64, drive: f64) -> bool {
        let mut x = signal;
        let mut u = drive;
        for ((c, st), std) in self.pre[..self.pre_count]
            .iter_mut()
            .zip(self.pre_drive.iter_mut())
        {
            x = st.process(c, x);
            u = std.process(c, u);
        }
        for st in self.bp_drive.iter_mut() {
            u = st.process(&self.bp, u);
        }
        for st in self.bp_in.iter_mut() {
            x = st.process(&self.bp, x);
        }
        let mut r = reference;
        for st in self.bp_ref.iter_mut() {
            r = st.process(&self.bp, r);
        }
        // The LMS of eq 32 runs only when it is the estimator (the block minimiser is its
        // fixed point and needs no per-sample update).
        let lms = self.estimator == Estimator::Lms;
        if lms {
            self.lms.step(x);
        }
        self.n += 1;
        if self.settling {
            self.block.restart(x);
            self.drive_block.restart(u);
            if self.n >= self.settle_len {
                self.settling = false;
                self.n = 0;
            }
            return false;
        }
        self.block.push(x);
        self.drive_block.push(u);
        self.drive_sq += u * u;
        if lms {
            self.lambda_sum += self.lms.lambda();
        }
        self.in_sq += x * x;
        self.ref_sq += r * r;
        self.measured += 1;
        let len = if self.blocks == 0 {
            self.priming_len
        } else {
            self.measure_len
        };
        self.n >= len
    }

    /// Ends a block: updates the estimate (unless held), the amplitude, and moves the tones
    /// if the estimate left them. Returns true if the tones moved (a new plan is needed).
    pub fn end_block(&mut self, s: &TrackerSettings) -> bool {
        let n = self.measured.max(1) as f64;
        let block_lambda = self.block.take();
        let drive_lambda = self.drive_block.take().unwrap_or(f64::NAN);
        let drive_ms = self.drive_sq / n;
        let mean_lambda = match s.estimator {
            Estimator::BlockLs => block_lambda.unwrap_or(f64::NAN),
            Estimator::Lms => self.lambda_sum / n,
        };
        let (rms_in, rms_ref) = ((self.in_sq / n).sqrt(), (self.ref_sq / n).sqrt());
        self.restart_block();
        self.blocks += 1;
        let held = rms_ref > s.reference_guard_m_s2 || !mean_lambda.is_finite();
        if held {
            self.held_blocks += 1;
            return false;
        }
        // Powers first, with the amplitude the block was measured at.
        let tones = self
            .tone_powers(mean_lambda, rms_in * rms_in, s.period_s)
            .zip(self.tone_powers(drive_lambda, drive_ms, s.period_s))
            .map(|(y, u)| {
                let ratio = |i: usize| y[i].1 / u[i].1 * s.weighting.power_correction(y[i].0);
                [(y[0].0, ratio(0)), (y[1].0, ratio(1))]
            });
        let amplitude_changed = self.adjust_amplitude(rms_in, s);
        if amplitude_changed {
            self.settling = true;
        }
        if self.blocks == 1 {
            // The priming block holds the start-up transient: it only sets the amplitude.
            return amplitude_changed;
        }
        let Some(tones) = tones else {
            return amplitude_changed;
        };
        self.add_points(tones);
        let lo = self.mode.expected_hz - self.mode.search_hz;
        let hi = self.mode.expected_hz + self.mode.search_hz;
        self.estimate_hz = self.next_estimate(tones).clamp(lo, hi);
        let offset = self.estimate_hz - self.centre_hz;
        // With a single tone position the fit is not possible yet: move at least δ/2.
        let moved = self.point_count < 4 || offset.abs() > 0.1 * self.spacing_hz;
        if moved {
            let min_step = if self.point_count < 4 {
                0.25 * self.spacing_hz
            } else {
                0.0
            };
            let step = offset.signum() * offset.abs().max(min_step).min(self.spacing_hz);
            self.centre_hz += step;
            self.bp = bandpass(self.centre_hz, s.bandpass_q, s.period_s);
        }
        if moved || amplitude_changed {
            self.settling = true;
        }
        moved || amplitude_changed
    }

    /// Moves the amplitude towards the target response RMS (square-root steps), only when
    /// the response is off by more than 2× (each change disturbs the next measurement).
    fn adjust_amplitude(&mut self, rms_in: f64, s: &TrackerSettings) -> bool {
        if !(rms_in.is_finite() && rms_in > 0.0) {
            return false;
        }
        let k = s.target_rms_m_s2 / rms_in;
        if (0.5..=2.0).contains(&k) {
            return false;
        }
        let step = k.sqrt().clamp(0.5, 4.0);
        let next = (self.amplitude * step).clamp(s.amplitude_range.0, s.amplitude_range.1);
        let changed = next != self.amplitude;
        self.amplitude = next;
        changed
    }

    /// The powers at the two tones c ∓ δ of one filtered signal, from its block λ* (eq 30)
    /// and mean square.
    ///
    /// For two tones, λ* = cos cT cos δT − b sin cT sin δT exactly, b = (P₊ − P₋)/(P₊ + P₋)
    /// the balance of the two powers; the mean square is (P₊ + P₋)/2 in amplitude² terms.
    /// Response and drive go through the same filters, so their ratio at each tone is
    /// |H(jω)|² of the plant from valve command to (weighted) acceleration, whatever the
    /// loop, the notches or the filters do.
    fn tone_powers(&self, lambda: f64, mean_square: f64, period_s: f64) -> Option<[(f64, f64); 2]> {
        let c = self.centre_hz;
        let delta = 0.5 * self.spacing_hz;
        let w = core::f64::consts::TAU * period_s;
        let (sc, cc) = (w * c).sin_cos();
        let (sd, cd) = (w * delta).sin_cos();
        let b = ((cc * cd - lambda) / (sc * sd)).clamp(-0.999, 0.999);
        let lower = mean_square * (1.0 - b);
        let upper = mean_square * (1.0 + b);
        (lower.is_finite() && upper.is_finite() && lower > 0.0 && upper > 0.0)
            .then_some([(c - delta, lower), (c + delta, upper)])
    }

    /// Keeps the latest power at up to four distinct frequencies (two tone positions).
    fn add_points(&mut self, tones: [(f64, f64); 2]) {
        let same = self.point_count >= 2
            && (self.points[self.point_count - 2].0 - tones[0].0).abs() < 1e-9;
        if same {
            let k = self.point_count - 2;
            self.points[k..k + 2].copy_from_slice(&tones);
        } else if self.point_count < 4 {
            self.points[self.point_count..self.point_count + 2].copy_from_slice(&tones);
            self.point_count += 2;
        } else {
            self.points.rotate_left(2);
            self.points[2..].copy_from_slice(&tones);
        }
    }

    /// The estimate. With points at two tone positions, a least-squares quadratic in
    /// v = (f/c)² through 1/P — exact for one mode, whose
    /// 1/|H(jω)|² = (ω⁴ − 2ω_n²(1 − 2ζ²)ω² + ω_n⁴)/K is least at ω² = ω_n²(1 − 2ζ²) —
    /// updates the peak's shape (smoothed over fits); the estimate is the vertex of that
    /// shape through the newest pair ([`pair_vertex`]). Before the first fit, or when
    /// neither lands nearby: a mean-shift step c + b δ towards the stronger tone.
    fn next_estimate(&mut self, tones: [(f64, f64); 2]) -> f64 {
        let c = self.centre_hz;
        let (pl, pu) = (tones[0].1, tones[1].1);
        let shift = c + 0.5 * self.spacing_hz * (pu - pl) / (pu + pl);
        let fitted = (self.point_count == 4)
            .then(|| fit_peak(&self.points, c))
            .flatten();
        if let Some(fit) = fitted {
            self.shape_q = if self.shape_q.is_finite() {
                0.5 * (self.shape_q + fit.shape_q)
            } else {
                fit.shape_q
            };
        }
        let near = |f: &f64| (f - c).abs() <= 2.0 * self.spacing_hz;
        let v_prev = (self.estimate_hz / c).powi(2);
        let from_pair = self
            .shape_q
            .is_finite()
            .then(|| pair_vertex(tones, c, self.shape_q / (v_prev * v_prev)))
            .flatten()
            .filter(near);
        from_pair
            .or(fitted.map(|fit| fit.peak_hz).filter(near))
            .unwrap_or(shift)
    }

    /// The two tones at the centre ∓ δ (δ = spacing / 2), phases 0 and π/2.
    pub fn comb(&self, out: &mut [ExcitationComponent]) {
        let delta = 0.5 * self.spacing_hz;
        for (i, c) in out.iter_mut().take(2).enumerate() {
            *c = ExcitationComponent {
                f_hz: self.centre_hz + if i == 0 { -delta } else { delta },
                amplitude: self.amplitude,
                phase_rad: i as f64 * core::f64::consts::FRAC_PI_2,
            };
        }
    }
}

/// A fitted peak: where it is and how sharp.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PeakFit {
    peak_hz: f64,
    /// q = (α/γ_min)·v*², dimensionless.
    shape_q: f64,
}

/// Least-squares fit of 1/P = α v² + β v + γ = α (v − v*)² + γ_min, v = (f/c)², through
/// `points`; the peak of P if the parabola opens upwards above zero.
fn fit_peak(points: &[(f64, f64); 4], c: f64) -> Option<PeakFit> {
    let scale = points.iter().map(|p| 1.0 / p.1).sum::<f64>() / 4.0;
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for (f, p) in points {
        let v = (f / c) * (f / c);
        let row = nalgebra::Vector3::new(v * v, v, 1.0);
        m += row * row.transpose();
        r += row * (1.0 / (p * scale));
    }
    let x = m.lu().solve(&r)?;
    let (alpha, beta, gamma) = (x[0], x[1], x[2]);
    if alpha.is_nan() || alpha <= 0.0 {
        return None;
    }
    let v_star = -beta / (2.0 * alpha);
    let gamma_min = gamma - alpha * v_star * v_star;
    let fit = PeakFit {
        peak_hz: c * v_star.max(0.0).sqrt(),
        shape_q: alpha / gamma_min * v_star * v_star,
    };
    (v_star > 0.0 && gamma_min > 0.0 && fit.peak_hz.is_finite() && fit.shape_q.is_finite())
        .then_some(fit)
}

/// The vertex v* of 1/P = γ (r (v − v*)² + 1), v = (f/c)², through the two tones of one
/// block, given the sharpness r (γ cancels in the ratio ρ = P₋/P₊ of the two powers).
///
/// With a = v₋ − v* and d = v₊ − v₋: r(1 − ρ) a² + 2 r d a + r d² + 1 − ρ = 0; of its two
/// roots the one whose vertex is nearer the pair's middle.
fn pair_vertex(tones: [(f64, f64); 2], c: f64, r: f64) -> Option<f64> {
    let v_lo = (tones[0].0 / c).powi(2);
    let d = (tones[1].0 / c).powi(2) - v_lo;
    let rho = tones[0].1 / tones[1].1;
    let (qa, qb, qc) = (r * (1.0 - rho), 2.0 * r * d, r * d * d + 1.0 - rho);
    let a = if qa.abs() <= 1e-12 * qb.abs() {
        -qc / qb
    } else {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc.is_nan() || disc < 0.0 {
            return None;
        }
        let roots = [
            (-qb + disc.sqrt()) / (2.0 * qa),
            (-qb - disc.sqrt()) / (2.0 * qa),
        ];
        let middle = -0.5 * d;
        if (roots[0] - middle).abs() <= (roots[1] - middle).abs() {
            roots[0]
        } else {
            roots[1]
        }
    };
    let v_star = v_lo - a;
    (v_star > 0.0)
        .then(|| c * v_star.sqrt())
        .filter(|f| f.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1/|H|² of one mode ω_n, ζ (unit gain), at f.
    fn inverse_power(f: f64, fn_hz: f64, zeta: f64) -> f64 {
        let (w, wn) = (f * f, fn_hz * fn_hz);
        (wn - w).powi(2) + (2.0 * zeta * fn_hz * f).powi(2)
    }

    /// Closed form of one mode's |H| peak: f_n √(1 − 2ζ²).
    fn peak_hz(fn_hz: f64, zeta: f64) -> f64 {
        fn_hz * (1.0 - 2.0 * zeta * zeta).sqrt()
    }

    #[test]
    fn fit_and_pair_vertex_find_one_modes_peak_in_closed_form() {
        let (fn_hz, zeta) = (42.0, 0.035);
        let p = |f: f64| 1.0 / inverse_power(f, fn_hz, zeta);
        let points = [39.0, 43.0, 40.0, 44.0].map(|f| (f, p(f)));
        let fit = fit_peak(&points, 41.5).unwrap();
        assert!((fit.peak_hz - peak_hz(fn_hz, zeta)).abs() < 1e-9, "{fit:?}");
        // q = v*² / (4ζ²(1 − ζ²)) in units of the peak: exactly, with v = (f/c)².
        let v_star = (peak_hz(fn_hz, zeta) / 41.5).powi(2);
        let v_n = (fn_hz / 41.5).powi(2);
        let q = v_star * v_star / (4.0 * zeta * zeta * (1.0 - zeta * zeta) * v_n * v_n);
        assert!(
            (fit.shape_q / q - 1.0).abs() < 1e-9,
            "{} vs {q}",
            fit.shape_q
        );
        // One pair, anywhere around the peak, with that sharpness gives the same vertex.
        for c in [40.0, 41.2, 42.0, 43.5] {
            let tones = [(c - 2.0, p(c - 2.0)), (c + 2.0, p(c + 2.0))];
            let r = fit.shape_q / (v_star * 41.5 * 41.5 / (c * c)).powi(2);
            let f = pair_vertex(tones, c, r).unwrap();
            assert!((f - peak_hz(fn_hz, zeta)).abs() < 1e-9, "c {c}: {f}");
        }
    }

    #[test]
    fn pair_vertex_of_a_balanced_pair_is_its_middle_and_bad_input_gives_none() {
        let tones = [(40.0, 1.0), (44.0, 1.0)];
        let f = pair_vertex(tones, 42.0, 50.0).unwrap();
        let middle = 42.0 * (0.5 * ((40.0f64 / 42.0).powi(2) + (44.0f64 / 42.0).powi(2))).sqrt();
        assert!((f - middle).abs() < 1e-12, "{f} vs {middle}");
        assert_eq!(
            pair_vertex([(40.0, f64::NAN), (44.0, 1.0)], 42.0, 50.0),
            None
        );
        assert!(fit_peak(&[(40.0, 1.0); 4], 42.0).is_none());
    }
}
