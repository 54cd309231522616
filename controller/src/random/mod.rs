//! Closed-loop random vibration control to a target PSD, as a vibration controller runs a
//! random test (IEC 60068-2-64, MIL-STD-810 method 514): the drive is Gaussian noise shaped
//! line by line, the table's measured acceleration is analysed on the same lines, and the
//! drive's spectrum is corrected frame by frame until the control PSD sits in its band.
//!
//! **Lines and frames.** The resolution is Δf = f_max / `lines` (f_max the profile's
//! highest frequency), rounded so that a frame of N = f_s / Δf samples is a whole, even
//! number of cycles; the lines k Δf inside the profile's band are controlled. Frames start
//! every H = N/2 cycles.
//!
//! **Synthesis (time-domain randomisation).** Frame f carries a complex amplitude
//! c_k = A_k e^{jφ_k} per line, A_k = √(2 S_d,k Δf) (a sine's power A²/2 in one line), φ_k
//! drawn afresh (splitmix64 from `seed`), and is shaped by the sine window sin(π p/N) over
//! its N cycles. Two frames overlap at every cycle and their windows' squares sum to 1, so
//! the drive is stationary with the PSD S_d, and it has no step: the first frame rises from
//! 0, the last one falls to 0, and a new S_d enters through a cross-fade of H cycles. The
//! drive is r(n) = Σ_k Im(z_k(n) (w_new c_new,k + w_old c_old,k)), z_k(n) = e^{j2πkn/N}
//! rotated once per cycle (exactly ±1 at every frame start), clipped at `sigma_clip` of its
//! standard deviation. No allocation per cycle; a cycle costs a few operations per line.
//!
//! **Analysis.** The measured acceleration's DFT on the same lines over the same frames,
//! Hann-windowed (the square of the sine window), half overlapping: the periodogram
//! P_k = 2 |X_k|² / (f_s Σ w²), Σ w² = 3N/8 (one-sided, (m/s²)²/Hz).
//!
//! **Control.** The pre-test identification plays S_d = the target at `identify_db` and
//! averages `identify_frames` frames: the loop's response |H_k|² = P̄_k / S_d,k. The first
//! drive at the test level is the target over it. From then on every update averages
//! `loop_frames` frames and moves each line by γ = `gain` of its log error,
//! S_d,k ← S_d,k (T_k / (|H̃_k|² S_d,k))^γ: the FRF update, |H_k|² = P̄_k / S_d,k measured
//! again each time and smoothed over three lines; the whole scaled so that the control rms
//! moves by γ of its own error (the power of many lines is unbiased, one line's inverse is
//! not); each line's step ≤ 3 dB after the identification's, its drive within
//! ± `max_boost_db` of its target. **The work is spread** over the cycles of the hop after
//! the measurement (`CHUNK` lines a cycle: the update's three passes, then the next frame's
//! amplitudes and phases), so no cycle does it whole (at 191 lines the frame's end cost
//! 60 µs, now 10); the new drive starts with the frame after next, and the three frames
//! measured before a frame holds it alone are skipped.
//!
//! **Equalised** at the first update, the second or later at the test level, whose average
//! has the rms within ± `rms_tolerance`, and, each line smoothed over three, 90 % of its
//! lines within ± `tolerance_db` and none outside ± `abort_db`. The test then holds the level for
//! `test_s` and until the control PSD's average since has `dof` degrees of freedom
//! (ν = 2K / (1 + 2ρ²(1 − 1/K)) for K Hann frames half overlapping, ρ = 1/6), and fades out.
//!
//! **Abort.** Once equalised, an exponential average of the frames with `dof` degrees of
//! freedom is checked every frame: its rms outside ± `rms_abort_db`, or, once it holds
//! 60 dof or `dof`, a line outside ± `abort_db`, latches the abort (`random_abort` at the
//! valve's interlocks); so does a loop not equalised after `max_equalise_updates`.

use nalgebra::Complex;

pub use config::RandomTest;
pub use profile::{Profile, PsdBreakpoint};

use crate::error::ControllerConfigError;

pub mod config;
pub mod profile;
#[cfg(test)]
mod tests;
mod work;

use work::{Job, Update};

type C = Complex<f64>;

/// The overlap correlation of two Hann windows half overlapping,
/// Σ w_n w_{n+N/2} / Σ w_n² = 1/6 (Harris 1978, table 1).
pub const HANN_HALF_OVERLAP_RHO: f64 = 1.0 / 6.0;

/// Welch's degrees of freedom of `frames` Hann periodograms half overlapping.
pub fn welch_dof(frames: f64) -> f64 {
    if frames < 1.0 {
        return 0.0;
    }
    let rho2 = HANN_HALF_OVERLAP_RHO * HANN_HALF_OVERLAP_RHO;
    2.0 * frames / (1.0 + 2.0 * rho2 * (1.0 - 1.0 / frames))
}

/// Frames skipped after an update: its drive starts a hop after the update (the work is
/// spread over the cycles of that hop), and a frame holds only the new drive two hops on.
const SETTLE_FRAMES: u32 = 3;

/// Frames skipped at the start (the first measured frame saw no frame before the first).
const START_FRAMES: u32 = 2;

/// Lines of the deferred work (the update, the next frame's amplitudes and phases) done per
/// cycle: no cycle does more than this many lines' transcendental functions.
const CHUNK: usize = 16;

/// A line's largest step per update, power ratio (3 dB).
const MAX_STEP: f64 = 1.995_262_314_968_879_5;

/// The weights |H|² is smoothed with over three lines, side and centre.
const SMOOTH: [f64; 2] = [1.0 / 6.0, 2.0 / 3.0];

/// The least dof of the abort estimate before lines are checked.
const LINE_ABORT_MIN_DOF: f64 = 60.0;

/// Where the test is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RandomPhase {
    /// The pre-test identification at `identify_db`.
    Identify,
    /// At the test level, not yet equalised.
    Equalise,
    /// Equalised at the test level: the control PSD judged.
    Test,
    /// The last frames fading out.
    Ending,
}

/// Why the test stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RandomAbort {
    /// A line of the control estimate outside the abort band.
    Line {
        /// Its frequency, Hz.
        frequency_hz: f64,
        /// Its level re the target, dB.
        db: f64,
    },
    /// The control rms outside its abort band, dB re the target.
    Rms {
        /// dB re the target's.
        db: f64,
    },
    /// Not equalised after so many updates.
    NotEqualised {
        /// Updates at the test level.
        updates: u32,
    },
}

/// The closed-loop random test's state ([module docs](self)).
#[derive(Debug, Clone)]
pub struct RandomControl {
    test: RandomTest,
    start_cycle: u64,
    /// N, H = N/2, cycles.
    frame: u64,
    hop: u64,
    df_hz: f64,
    rate_hz: f64,
    k_lo: u64,
    target: Vec<f64>,
    target_power: f64,
    /// S_d,k re the level in force.
    drive_psd: Vec<f64>,
    level: f64,
    c_new: Vec<C>,
    c_old: Vec<C>,
    var_new: f64,
    var_old: f64,
    /// The next frame's amplitudes, made over the cycles before it starts.
    c_next: Vec<C>,
    var_next: f64,
    next_at_test_level: bool,
    /// The average an update works on, the loop's gain per line and each line's step.
    avg: Vec<f64>,
    h2: Vec<f64>,
    q: Vec<f64>,
    /// The deferred work in progress.
    job: Job,
    z: Vec<C>,
    rot: Vec<C>,
    x_new: Vec<C>,
    x_old: Vec<C>,
    /// Sum of the periodograms of the frames averaged for the next action, and their count.
    sum: Vec<f64>,
    summed: u32,
    skip: u32,
    /// The abort estimate (an exponential average) and the frames in it.
    abort_psd: Vec<f64>,
    abort_frames: u64,
    abort_alpha: f64,
    /// The control PSD's average since equalised, and its frames.
    test_psd: Vec<f64>,
    test_frames: u64,
    scratch: Vec<f64>,
    phase: RandomPhase,
    updates: u32,
    next_n: u64,
    frames_started: u64,
    phase_state: u64,
    equalised_cycle: Option<u64>,
    test_level_cycle: Option<u64>,
    ending_cycle: Option<u64>,
    abort: Option<RandomAbort>,
}

impl RandomControl {
    /// The test at `rate_hz`, starting at `start_s`.
    pub fn new(
        test: &RandomTest,
        start_s: f64,
        rate_hz: f64,
    ) -> Result<Self, ControllerConfigError> {
        let profile = test.checked_profile()?;
        let (f_lo, f_hi) = profile.band_hz();
        let err = |reason: String| ControllerConfigError {
            field: "controller.reference.profile".into(),
            reason,
        };
        if f_hi >= 0.4 * rate_hz {
            return Err(err(format!(
                "its highest frequency {f_hi} Hz must be below 0.4 of the loop's rate ({rate_hz} Hz)"
            )));
        }
        let mut frame = (rate_hz * f64::from(test.lines) / f_hi).round() as u64;
        frame += frame % 2;
        let df_hz = rate_hz / frame as f64;
        let k_lo = (f_lo / df_hz).ceil() as u64;
        let k_hi = (f_hi / df_hz).floor() as u64;
        if k_hi < k_lo + 3 {
            return Err(err(format!(
                "{f_lo}–{f_hi} Hz holds {} line(s) at {df_hz:.4} Hz; a test needs at least 4",
                (k_hi + 1).saturating_sub(k_lo)
            )));
        }
        let lines = (k_hi - k_lo + 1) as usize;
        let target: Vec<f64> = (k_lo..=k_hi)
            .map(|k| profile.level(k as f64 * df_hz))
            .collect();
        let rot = (k_lo..=k_hi)
            .map(|k| C::from_polar(1.0, core::f64::consts::TAU * k as f64 / frame as f64))
            .collect();
        let zero = vec![C::new(0.0, 0.0); lines];
        let k_abort = test.dof * (1.0 + 2.0 * HANN_HALF_OVERLAP_RHO.powi(2)) / 2.0;
        let mut rc = Self {
            start_cycle: (start_s.max(0.0) * rate_hz).round() as u64,
            frame,
            hop: frame / 2,
            df_hz,
            rate_hz,
            k_lo,
            target_power: target.iter().sum(),
            drive_psd: target.clone(),
            target,
            level: 10f64.powf(test.identify_db / 10.0),
            c_new: zero.clone(),
            c_old: zero.clone(),
            var_new: 0.0,
            var_old: 0.0,
            c_next: zero.clone(),
            var_next: 0.0,
            next_at_test_level: false,
            avg: vec![0.0; lines],
            h2: vec![0.0; lines],
            q: vec![0.0; lines],
            job: Job::Coeffs {
                cursor: 0,
                var: 0.0,
            },
            z: vec![C::new(1.0, 0.0); lines],
            rot,
            x_new: zero.clone(),
            x_old: zero,
            sum: vec![0.0; lines],
            summed: 0,
            skip: START_FRAMES,
            abort_psd: vec![0.0; lines],
            abort_frames: 0,
            abort_alpha: 2.0 / (k_abort + 1.0),
            test_psd: vec![0.0; lines],
            test_frames: 0,
            scratch: vec![0.0; lines],
            phase: RandomPhase::Identify,
            updates: 0,
            next_n: 0,
            frames_started: 0,
            phase_state: test.seed,
            equalised_cycle: None,
            test_level_cycle: None,
            ending_cycle: None,
            abort: None,
            test: test.clone(),
        };
        // The first frame's amplitudes, before any cycle.
        rc.finish_work();
        Ok(rc)
    }

    /// The resolution Δf, Hz, and the frame N, cycles.
    pub fn resolution(&self) -> (f64, u64) {
        (self.df_hz, self.frame)
    }

    /// The controlled lines' frequencies, Hz.
    pub fn line_hz(&self, i: usize) -> f64 {
        (self.k_lo + i as u64) as f64 * self.df_hz
    }

    /// The controlled lines' count.
    pub fn lines(&self) -> usize {
        self.target.len()
    }

    /// Where the test is.
    pub fn phase(&self) -> RandomPhase {
        self.phase
    }

    /// Why it stopped, once it has.
    pub fn abort(&self) -> Option<RandomAbort> {
        self.abort
    }

    /// Whether the abort is latched.
    pub fn aborted(&self) -> bool {
        self.abort.is_some()
    }

    /// The cycle the first frame at the test level started.
    pub fn test_level_cycle(&self) -> Option<u64> {
        self.test_level_cycle
    }

    /// The cycle the loop was equalised.
    pub fn equalised_cycle(&self) -> Option<u64> {
        self.equalised_cycle
    }

    /// Whether cycles now are judged (equalised, at the test level, not yet fading out).
    pub fn judged(&self) -> bool {
        self.phase == RandomPhase::Test
    }

    /// Whether the drive is at the test level or on its way (identification over).
    pub fn at_test_level(&self) -> bool {
        self.test_level_cycle.is_some()
    }

    /// Updates of the drive at the test level.
    pub fn updates(&self) -> u32 {
        self.updates
    }

    /// The control PSD averaged since equalised, (m/s²)²/Hz per line, and its dof.
    pub fn control_psd(&self) -> (Vec<f64>, f64) {
        let k = self.test_frames.max(1) as f64;
        (
            self.test_psd.iter().map(|s| s / k).collect(),
            welch_dof(self.test_frames as f64),
        )
    }

    /// The target per line, (m/s²)²/Hz.
    pub fn target(&self) -> &[f64] {
        &self.target
    }

    /// The drive PSD in force per line, (m/s²)²/Hz.
    pub fn drive_psd(&self) -> Vec<f64> {
        self.drive_psd.iter().map(|s| s * self.level).collect()
    }

    /// The command r(cycle), m/s², with `a_m_s2` the acceleration measured at the same
    /// cycle (analysed on the lines). Called once per cycle, in order.
    #[inline]
    pub fn next(&mut self, cycle: u64, a_m_s2: f64) -> f64 {
        if cycle < self.start_cycle {
            return 0.0;
        }
        let n = cycle - self.start_cycle;
        if n != self.next_n {
            self.resync(n);
        }
        let m = n % self.hop;
        if m == 0 {
            self.start_frame(n / self.hop, cycle);
        }
        let (s, c) = (core::f64::consts::PI * m as f64 / self.frame as f64).sin_cos();
        let (w_new, w_old) = (s, c);
        let (mut y_new, mut y_old) = (0.0, 0.0);
        let a = if a_m_s2.is_finite() { a_m_s2 } else { 0.0 };
        let (h_new, h_old) = (a * s * s, a * c * c);
        for i in 0..self.z.len() {
            let z = self.z[i];
            let (cn, co) = (self.c_new[i], self.c_old[i]);
            y_new += z.re * cn.im + z.im * cn.re;
            y_old += z.re * co.im + z.im * co.re;
            let zc = z.conj();
            self.x_new[i] += zc * h_new;
            self.x_old[i] += zc * h_old;
            self.z[i] = z * self.rot[i];
        }
        self.next_n = n + 1;
        if m + 1 == self.hop {
            self.frame_measured(cycle);
        } else {
            self.work(CHUNK);
        }
        let r = w_new * y_new + w_old * y_old;
        let sd = (w_new * w_new * self.var_new + w_old * w_old * self.var_old).sqrt();
        let clip = self.test.sigma_clip * sd;
        r.clamp(-clip, clip)
    }

    /// z_k(n) exactly, after a gap in the cycles (the frames' boundaries follow n).
    fn resync(&mut self, n: u64) {
        for (i, z) in self.z.iter_mut().enumerate() {
            let k = self.k_lo + i as u64;
            let p = (k as u128 * n as u128 % self.frame as u128) as f64;
            *z = C::from_polar(1.0, core::f64::consts::TAU * p / self.frame as f64);
        }
        let f = n / self.hop;
        if f >= self.frames_started {
            // A boundary was passed in the gap: the frame in progress is the newest.
            self.frames_started = f;
        }
    }

    /// Frame f starts at cycle f·H: the newest becomes the older, a new one is drawn.
    fn start_frame(&mut self, f: u64, cycle: u64) {
        // z_k(fH) = e^{jπ k f} = ±1 exactly.
        for (i, z) in self.z.iter_mut().enumerate() {
            let odd = ((self.k_lo + i as u64) * f) % 2 == 1;
            *z = C::new(if odd { -1.0 } else { 1.0 }, 0.0);
        }
        std::mem::swap(&mut self.c_old, &mut self.c_new);
        self.var_old = self.var_new;
        self.frames_started = f + 1;
        // Made over the hop before (a hop too short for it finishes it here); an update
        // that has just begun is for the frame after this one.
        self.finish_coeffs();
        std::mem::swap(&mut self.c_new, &mut self.c_next);
        self.var_new = self.var_next;
        if self.next_at_test_level && self.test_level_cycle.is_none() {
            self.test_level_cycle = Some(cycle);
        }
        if matches!(self.job, Job::Ready) {
            self.job = Job::Coeffs {
                cursor: 0,
                var: 0.0,
            };
        }
    }

    /// The older measurement frame is complete at the end of cycle `cycle`.
    fn frame_measured(&mut self, cycle: u64) {
        // Σ w² of the Hann window = 3N/8; P = 2|X|² / (f_s Σ w²).
        let scale = 2.0 / (self.rate_hz * 3.0 * self.frame as f64 / 8.0);
        for i in 0..self.x_old.len() {
            self.scratch[i] = self.x_old[i].norm_sqr() * scale;
        }
        std::mem::swap(&mut self.x_old, &mut self.x_new);
        self.x_new.iter_mut().for_each(|x| *x = C::new(0.0, 0.0));
        if self.phase == RandomPhase::Test {
            self.judge(cycle);
            if self.phase == RandomPhase::Ending || self.abort.is_some() {
                self.silence_next();
            }
        }
        if self.phase == RandomPhase::Ending || self.abort.is_some() {
            return;
        }
        if self.skip > 0 {
            self.skip -= 1;
            return;
        }
        for (s, p) in self.sum.iter_mut().zip(&self.scratch) {
            *s += p;
        }
        self.summed += 1;
        let needed = match self.phase {
            RandomPhase::Identify => self.test.identify_frames,
            _ => self.test.loop_frames,
        };
        if self.summed < needed {
            return;
        }
        let k = f64::from(self.summed);
        for (a, s) in self.avg.iter_mut().zip(&self.sum) {
            *a = s / k;
        }
        let measured_power: f64 = self.avg.iter().sum();
        // The update is done over the next cycles; its drive starts with the next frame
        // but one (the next is made already).
        self.finish_coeffs();
        let mut update = Update {
            identify: false,
            drive_level: 1.0,
            gamma: self.test.gain,
            measured: measured_power,
            predicted: 0.0,
            pass: 0,
            cursor: 0,
        };
        match self.phase {
            RandomPhase::Identify => {
                // |H|² = P̄ / (L S_d): the first drive at the test level is T / |H|².
                update.identify = true;
                update.drive_level = self.level;
                update.gamma = 1.0;
                update.measured = measured_power / self.level;
                self.job = Job::Update(update);
            }
            _ => {
                let lines_equalised = self.lines_equalised();
                let rms_ratio = (measured_power / self.target_power).sqrt();
                self.job = Job::Update(update);
                self.updates += 1;
                if self.phase == RandomPhase::Equalise {
                    if self.updates >= 2
                        && (rms_ratio - 1.0).abs() <= self.test.rms_tolerance
                        && lines_equalised
                    {
                        self.phase = RandomPhase::Test;
                        self.equalised_cycle = Some(cycle + 1);
                    } else if self.updates >= self.test.max_equalise_updates {
                        self.abort = Some(RandomAbort::NotEqualised {
                            updates: self.updates,
                        });
                        self.silence_next();
                    }
                }
            }
        }
        self.sum.iter_mut().for_each(|s| *s = 0.0);
        self.summed = 0;
        self.skip = SETTLE_FRAMES;
    }

    /// Whether the average in `avg` (each line smoothed over three) is equalised: ≥ 90 % of
    /// lines within ± `tolerance_db`, none outside ± `abort_db`.
    fn lines_equalised(&self) -> bool {
        let n = self.target.len();
        let (tol, abort) = (
            10f64.powf(self.test.tolerance_db / 10.0),
            10f64.powf(self.test.abort_db / 10.0),
        );
        let mut within = 0;
        for i in 0..n {
            let ratio = |j: usize| self.avg[j] / self.target[j];
            let r = 0.25 * ratio(i.saturating_sub(1))
                + 0.5 * ratio(i)
                + 0.25 * ratio((i + 1).min(n - 1));
            if r > abort || r * abort < 1.0 {
                return false;
            }
            if r <= tol && r * tol >= 1.0 {
                within += 1;
            }
        }
        within as f64 >= 0.9 * n as f64
    }

    /// A frame measured while equalised: the abort estimate and the test's average.
    fn judge(&mut self, cycle: u64) {
        self.abort_frames += 1;
        let alpha = self.abort_alpha.max(1.0 / self.abort_frames as f64);
        let mut power = 0.0;
        for i in 0..self.scratch.len() {
            self.abort_psd[i] += alpha * (self.scratch[i] - self.abort_psd[i]);
            self.test_psd[i] += self.scratch[i];
            power += self.abort_psd[i];
        }
        self.test_frames += 1;
        let rms_db = 10.0 * (power / self.target_power).log10();
        if rms_db.abs() > self.test.rms_abort_db {
            self.abort = Some(RandomAbort::Rms { db: rms_db });
        }
        let frames = self.abort_frames as f64;
        let k_ema = (2.0 - self.abort_alpha) / self.abort_alpha;
        let dof = welch_dof(frames.min(k_ema));
        if self.abort.is_none() && dof >= LINE_ABORT_MIN_DOF.min(self.test.dof) {
            // Ratios against the band, no logarithm per line.
            let band = 10f64.powf(self.test.abort_db / 10.0);
            let out = self
                .abort_psd
                .iter()
                .zip(&self.target)
                .position(|(p, t)| *p > t * band || p * band < *t);
            if let Some(i) = out {
                self.abort = Some(RandomAbort::Line {
                    frequency_hz: self.line_hz(i),
                    db: 10.0 * (self.abort_psd[i] / self.target[i]).log10(),
                });
            }
        }
        let held_s =
            (cycle + 1).saturating_sub(self.equalised_cycle.unwrap_or(0)) as f64 / self.rate_hz;
        if welch_dof(self.test_frames as f64) >= self.test.dof && held_s >= self.test.test_s {
            self.phase = RandomPhase::Ending;
            self.ending_cycle = Some(cycle + 1);
        }
    }

    /// The cycle the last frames began fading out.
    pub fn ending_cycle(&self) -> Option<u64> {
        self.ending_cycle
    }
}
