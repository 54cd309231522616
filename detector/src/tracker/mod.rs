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
use protocol::BiquadCoeffs;

use crate::design::{bandpass, notch_eq34};
use crate::fir_lms::{BlockLambda, FirLms, hz_to_lambda};
use crate::lock_in::{LockIn, fit_mode};
use nalgebra::Complex;

mod finding;
mod measure;
mod neighbour;
mod scan;
mod settings;
pub mod trend;
mod window;

pub use finding::{FOUND_MAX_ZETA, FOUND_WINDOWS, Finding, NOTHING_AFTER_S};
use measure::HopSums;
pub use neighbour::CHANGING_WINDOW;
pub use scan::ScanHop;
use settings::*;
pub use settings::{
    CASCADE_XI, ColdStart, Estimator, HOPS, MAX_PRE, MAX_SCOUTS, ModeConfig, SCOUT_TONE_XI,
    TrackerSettings,
};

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
    pre: [(BiquadCoeffs, Df1State); MAX_PRE],
    pre_drive: [Df1State; MAX_PRE],
    drive_block: BlockLambda,
    /// The cascade's notches as (centre Hz, ξ).
    pre_centres: [(f64, f64); MAX_PRE],
    pre_count: usize,
    /// The hop being measured.
    hop: HopSums,
    lock_in: LockIn,
    /// The last [`HOPS`] hops: their sum is one beat period, the sliding window.
    ring: [HopSums; HOPS],
    ring_next: usize,
    /// Hops measured since the window last restarted (tones, cascade or amplitude changed).
    hops_measured: u64,
    /// The estimates of the last [`STEADY_WINDOWS`] windows, Hz, newest last (NaN: none).
    recent_hz: [f64; STEADY_WINDOWS],
    /// After a restart: the estimate holds until the new windows agree.
    hold: bool,
    /// Windows evaluated since the last restart.
    held_windows: u64,
    n: u64,
    hop_len: u64,
    priming_len: u64,
    settle_len: u64,
    settling: bool,
    blocks: u64,
    held_blocks: u64,
    points: [(f64, f64); 4],
    point_count: usize,
    /// The complex response at the last two tone positions.
    cpoints: [(f64, Complex<f64>); 4],
    cpoint_count: usize,
    /// Sharpness of the peak, q = (α/γ_min)·v*² of the fit (≈ 1/(4ζ²) for one mode);
    /// NaN until the first fit.
    shape_q: f64,
    /// A fit of the shape is due (the tones moved since the last).
    fit_due: bool,
    /// A calibration of the lock-in fit's bias is due (the tones moved since the last).
    quad_due: bool,
    /// The two-point mode fit's bias against the four-point quadratic, Hz (NaN: none yet).
    bias_hz: f64,
    calibration_attempts: u8,
    /// Samples since the start (the trend's clock).
    clock: u64,
    period_s: f64,
    /// The line through the accepted estimates of a resonance that ramps.
    trend: trend::Trend,
    /// A change of the cascade restarts the window (a scout's does not: [`Self::scout`]).
    settle_on_cascade: bool,
    /// Whether a resonance was found in the search band ([`Finding`]).
    finding: Finding,
    /// Windows in a row whose mode fit is a resonance in the band.
    found_windows: u32,
    /// Windows in a row whose fit was no resonance in the band.
    empty_windows: u32,
    /// The peak of the last window's fit that was a resonance in the band, Hz (NaN: none).
    last_found_hz: f64,
    /// When the first window was judged, s.
    first_judged_s: Option<f64>,
    /// The estimate after each of the last [`neighbour::PAST_HOPS`] hops, oldest first.
    past_hz: [f64; neighbour::PAST_HOPS],
    /// The last window's mode jumped from the estimate ([`Self::take_jump`]).
    jumped: bool,
    /// The previous window's response at the tones (None after a restart).
    prev_response: Option<[(f64, Complex<f64>); 2]>,
    /// How far the last window's response at the tones moved from the previous window's,
    /// relative ([`Self::window_change`]; 0 when not measured).
    window_change: f64,
    /// The estimate before the hop last ended ([`Self::undo_hop`]), Hz.
    before_hop_hz: f64,
    /// The drift line before the hop last ended.
    trend_before_hop: trend::Trend,
    /// The usual window change: an exponential mean over [`neighbour::FLOOR_HOPS`] hops (NaN
    /// before the first).
    change_floor: f64,
    /// The last window's change was a burst ([`Self::window_burst`]).
    burst: bool,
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
            pre: [(BiquadCoeffs::IDENTITY, Df1State::default()); MAX_PRE],
            pre_drive: [Df1State::default(); MAX_PRE],
            drive_block: BlockLambda::default(),
            pre_centres: [(f64::NAN, f64::NAN); MAX_PRE],
            pre_count: 0,
            hop: HopSums::default(),
            lock_in: LockIn::new(
                [
                    mode.expected_hz - 0.5 * spacing_hz,
                    mode.expected_hz + 0.5 * spacing_hz,
                ],
                s.period_s,
            ),
            ring: [HopSums::default(); HOPS],
            ring_next: 0,
            hops_measured: 0,
            recent_hz: [f64::NAN; STEADY_WINDOWS],
            hold: false,
            held_windows: 0,
            n: 0,
            hop_len: samples(1.0 / (spacing_hz * HOPS as f64)),
            priming_len: samples(s.priming_s),
            settle_len: samples(s.settle_s),
            settling: false,
            blocks: 0,
            held_blocks: 0,
            points: [(0.0, 0.0); 4],
            point_count: 0,
            cpoints: [(0.0, Complex::new(0.0, 0.0)); 4],
            cpoint_count: 0,
            shape_q: f64::NAN,
            fit_due: true,
            quad_due: false,
            bias_hz: f64::NAN,
            calibration_attempts: 0,
            clock: 0,
            period_s: s.period_s,
            trend: trend::Trend::default(),
            settle_on_cascade: true,
            finding: Finding::Undecided,
            found_windows: 0,
            empty_windows: 0,
            last_found_hz: f64::NAN,
            first_judged_s: None,
            past_hz: [f64::NAN; neighbour::PAST_HOPS],
            jumped: false,
            prev_response: None,
            window_change: 0.0,
            before_hop_hz: f64::NAN,
            trend_before_hop: trend::Trend::default(),
            change_floor: f64::NAN,
            burst: false,
        }
    }

    /// The current estimate, Hz: where the resonance drifts on a line
    /// ([`trend::Trend`]), the line read now plus the estimates' lag, within the search band.
    pub fn estimate_hz(&self) -> f64 {
        let (lo, hi) = self.band_hz();
        self.trend
            .at(self.now_s())
            .map_or(self.estimate_hz, |f| f.clamp(lo, hi))
    }

    /// The mode through the newest pair of the tones' complex response
    /// ([`fit_mode`]; None before one is measured or if none fits).
    pub fn mode_fit(&self) -> Option<crate::lock_in::ModeFit> {
        let k = self.cpoint_count.checked_sub(2)?;
        fit_mode([self.cpoints[k], self.cpoints[k + 1]])
    }

    /// The plant model near the mode, from the newest pair of the tones' complex response:
    /// H(f) ≈ c/D̃(f), D̃ the fitted pole pair of unit static gain
    /// ([`crate::lock_in::ModeModel`]; None before a fit).
    pub fn mode_model(&self) -> Option<crate::lock_in::ModeModel> {
        let k = self.cpoint_count.checked_sub(2)?;
        crate::lock_in::ModeModel::through([self.cpoints[k], self.cpoints[k + 1]])
    }

    /// Puts the estimate at `f_hz` (within the search band), measured by something other
    /// than the tones ([`crate::reference_probe`]); a drift line is dropped.
    pub fn follow(&mut self, f_hz: f64) {
        let (lo, hi) = self.band_hz();
        self.trend.forget();
        self.estimate_hz = f_hz.clamp(lo, hi);
    }

    /// The comb spacing, Hz.
    pub fn spacing_hz(&self) -> f64 {
        self.spacing_hz
    }

    /// True if `f_hz` is inside the search band, expected ± search.
    pub fn in_band(&self, f_hz: f64) -> bool {
        let (lo, hi) = self.band_hz();
        (lo..=hi).contains(&f_hz)
    }

    /// The search band, expected ± search, Hz.
    pub(super) fn band_hz(&self) -> (f64, f64) {
        (
            self.mode.expected_hz - self.mode.search_hz,
            self.mode.expected_hz + self.mode.search_hz,
        )
    }

    /// How many more [`Self::step`]s until one returns true (at least 1): what is left of the
    /// settling, then of the priming block or the hop. Nothing but `step` and what follows a
    /// true from it changes this count, so the steps before it end no block.
    pub fn steps_to_block_end(&self) -> u64 {
        let len = if self.blocks == 0 {
            self.priming_len
        } else {
            self.hop_len
        };
        if self.settling {
            self.settle_len.saturating_sub(self.n).max(1) + len.max(1)
        } else {
            len.saturating_sub(self.n).max(1)
        }
    }

    /// True while the estimate follows a drift line (it moves between hops).
    pub fn extrapolating(&self) -> bool {
        self.trend.line().is_some()
    }

    pub(super) fn now_s(&self) -> f64 {
        self.clock as f64 * self.period_s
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
        self.settle_len + self.hop_len * HOPS as u64
    }

    /// Sets the cascade: full-depth notches as (centre Hz, ξ), at most [`MAX_PRE`]: wide
    /// ones ([`CASCADE_XI`]) at the tone centres of the other trackers, narrow ones
    /// ([`SCOUT_TONE_XI`]) at a scout's tones. A change makes the next window settle first
    /// (measured: without, eq 35 from cold takes 1.05 s, not 0.55 s).
    pub fn set_cascade(&mut self, notches: &[(f64, f64)], period_s: f64) {
        self.pre_count = notches.len().min(MAX_PRE);
        let mut changed = false;
        for ((centre, pre), f) in self
            .pre_centres
            .iter_mut()
            .zip(self.pre.iter_mut())
            .zip(notches)
        {
            if *centre != *f {
                *centre = *f;
                pre.0 = notch_eq34(hz_to_lambda(f.0, period_s), f.1, 0.0);
                changed = true;
            }
        }
        if changed && self.settle_on_cascade {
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
        // Warm, a restarted window starts in a transient (the tones, the cascade or the
        // amplitude changed): the estimate holds until the new windows agree.
        self.hold = self.bias_hz.is_finite();
        self.held_windows = 0;
        self.n = 0;
        self.hop = HopSums::default();
        self.hops_measured = 0;
        self.recent_hz = [f64::NAN; STEADY_WINDOWS];
        self.prev_response = None;
        self.window_change = 0.0;
        self.burst = false;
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
        self.clock += 1;
        if self.settling {
            self.block.restart(x);
            self.drive_block.restart(u);
            self.lock_in.advance();
            if self.n >= self.settle_len {
                self.settling = false;
                self.n = 0;
            }
            return false;
        }
        self.block.push(x);
        self.drive_block.push(u);
        self.lock_in.push(x, u, &mut self.hop.lock);
        let h = &mut self.hop;
        h.uu += u * u;
        if lms {
            h.lambda_sum += self.lms.lambda();
        }
        h.yy += x * x;
        h.rr += r * r;
        let len = if self.blocks == 0 {
            self.priming_len
        } else {
            self.hop_len
        };
        self.n >= len
    }

    /// Closes the hop that [`Self::step`] reported complete; the window of the last
    /// [`HOPS`] hops if it is whole (with whether it is a fresh one, whose hops none of the
    /// previous windows evaluated).
    fn close_hop(&mut self) -> Option<(HopSums, bool)> {
        let mut hop = core::mem::take(&mut self.hop);
        (hop.y_sxx, hop.y_sxy) = self.block.take_sums();
        (hop.u_sxx, hop.u_sxy) = self.drive_block.take_sums();
        self.n = 0;
        if self.blocks == 0 {
            // The priming block is a window of its own.
            return Some((hop, true));
        }
        self.ring[self.ring_next] = hop;
        self.ring_next = (self.ring_next + 1) % HOPS;
        self.hops_measured += 1;
        if self.hops_measured < HOPS as u64 {
            return None;
        }
        // Oldest first: the window's lock-in phase is that of its first sample.
        let mut w = HopSums::default();
        for k in 0..HOPS {
            w.add(&self.ring[(self.ring_next + k) % HOPS]);
        }
        Some((w, self.hops_measured.is_multiple_of(HOPS as u64)))
    }
}
