//! The detector's side of [`crate::band_probe`]: once the tones are off and the reference
//! is no steady sine (a record, a sweep, a multi-sine), each tracker reads its mode from
//! what the reference puts in its band, and its notch follows (issue #32, item 3).
//!
//! A hop reads the mode when the band's reference is loud enough ([`MIN_RMS_M_S2`]), one
//! tone rather than a spread ([`MAX_SPREAD_HZ`]), and near the mode ([`READ_SPACINGS`]):
//! the model the tones left, H = c/D̃ ([`crate::lock_in::ModeModel`]), gives the moved pole
//! pair in closed form from G at that one frequency ([`moved_mode`]), as the sine's probe
//! does at its sine. The estimate moves as the sine follower's does (five reads that agree;
//! [`super::follow`]'s constants), at most [`SLEW_HZ_PER_HOP`] a hop, and keeps
//! [`SINE_CLEARANCE_HZ`] from a steady tone the reference holds there (a multi-sine's
//! component, which APC controls).
//!
//! What the detector knows of each mode is said in `/status`: the share of the last
//! [`CONFIDENCE_HOPS`] hops that read it ([`Detector::confidence`]); none of them is a
//! reference with too little energy near the mode, and the estimate holds.

use protocol::MAX_NOTCHES;

use super::follow::{
    DRIFT_AGREE_HZ, JUMP_HZ, JUMP_SPREAD_HZ, SINE_CLEARANCE_HZ, SLEW_HZ_PER_HOP, WINDOWS,
};
use super::{Detector, DetectorOutput};
use crate::band_probe::{BandProbe, BandRead};
use crate::lock_in::ModeModel;
use crate::mode_arx::ArxRead;
use crate::reference_probe::moved_mode;

/// Least RMS of the band-passed reference a hop reads with, m/s²: 50× the default bench's
/// sensor noise in the band.
pub const MIN_RMS_M_S2: f64 = 0.01;
/// Widest spread of the band's reference a hop reads with, Hz (one sine: 0; a record's
/// content: several hertz).
pub const MAX_SPREAD_HZ: f64 = 1.0;
/// A hop reads only a frequency within this many comb spacings of the estimate: the model
/// is the tones' (one spacing apart), and its c is taken as constant only near them. Eq 35's
/// second mode read from 70 Hz, 3.6 Hz (0.9 spacing) above it and 10 Hz above the
/// anti-resonance, 0.47 Hz high; its first read from 37 Hz, 1.9 Hz below, within 0.1 Hz.
pub const READ_SPACINGS: f64 = 0.75;
/// Two reads' frequencies within this: a steady tone, Hz. A multi-sine's component reads
/// within ±0.01 Hz of itself (the sine probe's tolerance), its neighbours' leaks moving it.
pub const TONE_TOL_HZ: f64 = 0.05;
/// Hops the confidence counts over: 1 s.
pub const CONFIDENCE_HOPS: u32 = 20;
/// A pole pair fitted from a broadband band ([`crate::mode_arx`]) is the mode's only if its
/// damping is within this fraction of the tones' model's: where the drive is weak the
/// fit's equation error pulls it towards a lightly damped pair at whatever tone the band
/// holds (a sweep's: ζ 0.002–0.007 for eq 35's 0.035).
pub const FIT_ZETA_TOL: f64 = 0.35;
/// Largest standard error of a fitted peak that reads the mode, Hz. On the default bench a
/// record's or a passing sweep's windows fit the first mode to 0.4–5 mHz; a sweep's single
/// tone far from the mode, a window holding a step, or eq 35's second mode beside its zero
/// fit to 0.02–0.27 Hz, and those are the reads 0.5–2 Hz off.
pub const FIT_MAX_SIGMA_HZ: f64 = 0.02;
/// A fitted pole pair is read within this many comb spacings of the estimate.
pub const FIT_SPACINGS: f64 = 1.0;
/// Least RMS of the band-passed reference a fit reads with, m/s² (reference off: none).
pub const FIT_MIN_RMS_M_S2: f64 = 1e-3;
/// Two fits that agree validate the fit for this band once they are within this of the
/// estimate the tones left, Hz; until then the band holds on fits. Where the fit does not
/// read the mode as one pole pair it never validates (eq 35's second mode reads 64.2–64.9
/// Hz for its 66.3 Hz peak: the 60 Hz zero and the first mode's flank beside it); a sweep
/// far below the band reads the first mode 1 Hz low, and validates it as it passes.
pub const FIT_VALIDATE_HZ: f64 = 0.5;
/// Fits the confidence counts over: 1 s.
pub const CONFIDENCE_FITS: u32 = 4;

/// One tracker's band follower.
#[derive(Debug, Clone)]
pub(super) struct BandFollower {
    probe: BandProbe,
    /// The plant near the mode, as the tones left it (None: they fitted none).
    model: Option<ModeModel>,
    /// The tracker's estimate less the model's peak then, Hz (its calibrated bias).
    offset_hz: f64,
    /// The comb spacing, Hz.
    spacing_hz: f64,
    /// The mode's peak through the last hops, newest last (NaN: not read).
    recent_hz: [f64; WINDOWS],
    /// Where the estimate is going, Hz.
    target_hz: Option<f64>,
    /// The last read's frequency, Hz (a steady tone: the same twice).
    last_f_hz: f64,
    /// One bit per hop, newest lowest: it read the mode.
    informed: u32,
    /// The steady tone the band's reference held at the last hop, Hz.
    tone_hz: Option<f64>,
    /// RMS of the band-passed reference at the last hop that measured it, m/s².
    ref_rms_m_s2: f64,
    /// The last two fitted peaks that passed, newest last (NaN: not read), Hz.
    fit_recent: [f64; 2],
    /// One bit per fit, newest lowest: it read the mode.
    fit_informed: u32,
    /// A pair of fits has read this band's mode where the tones left it
    /// ([`FIT_VALIDATE_HZ`]).
    fit_valid: bool,
}

impl BandFollower {
    /// `tracker`'s follower, from its estimate and model when the tones stop.
    pub(super) fn new(tracker: &crate::tracker::Tracker, period_s: f64) -> Self {
        let model = tracker.mode_model();
        Self {
            probe: BandProbe::new(tracker.estimate_hz(), period_s),
            offset_hz: model.map_or(0.0, |m| tracker.estimate_hz() - m.mode.peak_hz),
            model,
            spacing_hz: tracker.spacing_hz(),
            recent_hz: [f64::NAN; WINDOWS],
            target_hz: None,
            last_f_hz: f64::NAN,
            informed: 0,
            tone_hz: None,
            ref_rms_m_s2: 0.0,
            fit_recent: [f64::NAN; 2],
            fit_informed: 0,
            fit_valid: false,
        }
    }

    /// The larger of the shares of the last [`CONFIDENCE_HOPS`] hops and of the last
    /// [`CONFIDENCE_FITS`] fits that read the mode.
    pub(super) fn confidence(&self) -> f64 {
        let share =
            |bits: u32, n: u32| f64::from((bits & ((1u32 << n) - 1)).count_ones()) / f64::from(n);
        share(self.informed, CONFIDENCE_HOPS).max(share(self.fit_informed, CONFIDENCE_FITS))
    }

    /// The mode's peak that the fitted pole pair `f` reads, Hz (None: not the mode's): its
    /// damping near the tones' model's, near the estimate, from a band with no steady tone
    /// (that is the band reads') and some reference.
    fn read_fit(&self, f: &ArxRead, estimate_hz: f64) -> Option<f64> {
        let model = self.model?;
        let damped = (f.zeta / model.mode.zeta - 1.0).abs() <= FIT_ZETA_TOL;
        let near = (f.peak_hz - estimate_hz).abs() <= FIT_SPACINGS * self.spacing_hz;
        let sure = f.sigma_hz <= FIT_MAX_SIGMA_HZ;
        let broad = self.tone_hz.is_none() && self.ref_rms_m_s2 >= FIT_MIN_RMS_M_S2;
        (damped && near && sure && broad).then_some(f.peak_hz)
    }

    /// Takes fit `f`: two that agree within [`DRIFT_AGREE_HZ`] and are farther than that
    /// from where the estimate is going send it to their mean, once two that agreed
    /// validated the fit ([`FIT_VALIDATE_HZ`]). A move before that is not taken as the
    /// normal: the band holds on fits and says so (confidence 0).
    fn take_fit(&mut self, f: Option<ArxRead>, estimate_hz: f64) {
        let Some(f) = f else {
            return;
        };
        let read = self.read_fit(&f, estimate_hz);
        self.fit_informed = (self.fit_informed << 1) | u32::from(read.is_some() && self.fit_valid);
        self.fit_recent = [self.fit_recent[1], read.unwrap_or(f64::NAN)];
        let [a, b] = self.fit_recent;
        let mean = 0.5 * (a + b);
        let target = self.target_hz.unwrap_or(estimate_hz);
        // (NaN, a fit that did not read, agrees with nothing.)
        let agree = (a - b).abs() <= DRIFT_AGREE_HZ;
        if !agree {
            return;
        }
        if !self.fit_valid {
            self.fit_valid = (mean - estimate_hz).abs() <= FIT_VALIDATE_HZ;
        } else if (mean - target).abs() > DRIFT_AGREE_HZ {
            self.target_hz = Some(mean);
        }
    }

    /// The mode's peak that `r` reads, Hz (None: the hop does not inform it).
    fn read(
        &self,
        r: &BandRead,
        estimate_hz: f64,
        weighting: &crate::weighting::Weighting,
    ) -> Option<f64> {
        let model = self.model?;
        let near = (r.f_hz - estimate_hz).abs() <= READ_SPACINGS * self.spacing_hz;
        if r.rms_m_s2 < MIN_RMS_M_S2 || r.spread_hz > MAX_SPREAD_HZ || !near {
            return None;
        }
        let g0 = model.response(r.f_hz) / weighting.ideal(r.f_hz);
        let moved = moved_mode(&model.mode, g0, r.g, r.f_hz)?;
        Some(moved.peak_hz + self.offset_hz)
    }

    /// Takes hop `r` (None: nothing measured) and returns where the estimate, now
    /// `estimate_hz`, should go (None: stay).
    fn take(
        &mut self,
        r: Option<BandRead>,
        estimate_hz: f64,
        weighting: &crate::weighting::Weighting,
    ) -> Option<f64> {
        // A steady tone here (a multi-sine's component): the notch keeps clear of it. A hop
        // that measured nothing (the band-pass settling after a move) keeps what is known:
        // forgotten there, the notch slewed onto the tone (6.0 m/s² of error).
        let was_tone = self.tone_hz.is_some();
        if let Some(r) = r {
            self.tone_hz = Some(r.f_hz).filter(|f| (f - self.last_f_hz).abs() <= TONE_TOL_HZ);
            self.last_f_hz = r.f_hz;
            self.ref_rms_m_s2 = r.rms_m_s2;
        }
        // One tone's read is the band's only where the tone is steady (now or at the last
        // hop): a sweep's moving tone is the fit's ([`Self::take_fit`]).
        let steady = was_tone || self.tone_hz.is_some();
        let read = r
            .filter(|_| steady)
            .and_then(|r| self.read(&r, estimate_hz, weighting));
        self.informed = (self.informed << 1) | u32::from(read.is_some());
        self.recent_hz.rotate_left(1);
        self.recent_hz[WINDOWS - 1] = read.unwrap_or(f64::NAN);
        let tone_hz = self.tone_hz;
        if self.recent_hz.iter().all(|f| f.is_finite()) {
            self.decide(estimate_hz, tone_hz);
        }
        // Within the clearance of the tone the notch stops at it, on the side the mode is:
        // parked on the estimate's side instead (38.0 Hz for a mode at 36.1 beside a 37 Hz
        // component), it cost a steady 0.6–1.0 m/s² of error, more than left where it was.
        self.target_hz.map(|f| match tone_hz {
            Some(tone) if (f - tone).abs() < SINE_CLEARANCE_HZ => {
                tone + SINE_CLEARANCE_HZ * (f - tone).signum()
            }
            _ => f,
        })
    }

    /// Five reads in a row: the estimate goes to their median if they agree within
    /// [`DRIFT_AGREE_HZ`] and it is farther than that; or, under a steady tone it does
    /// not cross, if they agree within [`JUMP_SPREAD_HZ`] and it is [`JUMP_HZ`] away. A sweep's reads
    /// once it has crossed the mode scatter by ±0.6 Hz (the mode's ring in the window),
    /// and a jump on them moved a steady mode by 0.5 Hz.
    fn decide(&mut self, estimate_hz: f64, tone_hz: Option<f64>) {
        let lo = self.recent_hz.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = self
            .recent_hz
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let mut sorted = self.recent_hz;
        sorted.sort_by(f64::total_cmp);
        let median = sorted[WINDOWS / 2];
        let target = self.target_hz.unwrap_or(estimate_hz);
        let agree = hi - lo <= DRIFT_AGREE_HZ && (median - target).abs() > DRIFT_AGREE_HZ;
        let crosses = tone_hz.is_some_and(|f| (estimate_hz - f) * (median - f) < 0.0);
        let jump = tone_hz.is_some()
            && !crosses
            && hi - lo <= JUMP_SPREAD_HZ
            && (median - target).abs() > JUMP_HZ;
        // (A read is D̃' = c/G at its frequency: it does not depend on where the model's
        // pole pair was, so the model stays the tones'.)
        if agree || jump {
            self.target_hz = Some(median);
        }
    }
}

/// The band followers, by tracker index (created when the tones stop).
#[derive(Debug, Clone, Default)]
pub(super) struct Bands {
    pub(super) followers: [Option<BandFollower>; MAX_NOTCHES],
    /// They have been created.
    started: bool,
    /// A cycle after the tones has been stepped.
    after_tones: bool,
}

impl Bands {
    /// The steps until a band probe may end a hop (None: none runs), for the silent
    /// horizon; 1 before they are created (the next step creates and steps them).
    pub(super) fn steps_to_hop_end(&self) -> Option<u64> {
        if !self.started {
            return Some(1);
        }
        self.followers
            .iter()
            .flatten()
            .map(|b| b.probe.steps_to_hop_end())
            .min()
    }
}

impl Detector {
    /// A cycle after the tones: the estimates and the notches hold, or follow what the
    /// reference puts near them: a steady sine (its probe), anything else (the band
    /// probes, with `broadband_probe`).
    #[inline]
    pub(super) fn step_after_tones(
        &mut self,
        cycle: u64,
        input: &super::DetectorInput,
        signal: f64,
        reference: f64,
    ) -> DetectorOutput {
        self.bands.after_tones = true;
        let band = if self.cfg.broadband_probe {
            self.step_bands(cycle, input)
        } else {
            DetectorOutput::default()
        };
        let mut out = self.step_sounding(cycle, signal, reference, input.drive);
        if out.notch_set.is_none() {
            out.notch_set = band.notch_set;
        }
        if let Some(fw) = self.follower.as_mut()
            && fw
                .probe
                .step(input.reference_m_s2, input.acceleration_m_s2, input.drive)
        {
            let sine = self.follow_reference(cycle);
            if sine.notch_set.is_some() {
                out.notch_set = sine.notch_set;
            }
            if let Some(plan) = self.update_sounding(cycle, input.test_level) {
                out.plan = Some(plan);
            }
        }
        out
    }

    /// The trackers' tones still run (the detector has not yet passed `excite_until_s`).
    pub fn tones_running(&self) -> bool {
        !self.bands.after_tones
    }

    /// One cycle of the band probes, after the tones: a new set if a mode moved.
    #[inline]
    fn step_bands(&mut self, cycle: u64, input: &super::DetectorInput) -> DetectorOutput {
        if !self.bands.started {
            self.start_bands();
        }
        let mut ended = 0u32;
        for (i, b) in self.bands.followers.iter_mut().enumerate() {
            if let Some(b) = b
                && b.probe
                    .step(input.reference_m_s2, input.acceleration_m_s2, input.drive)
            {
                ended |= 1 << i;
            }
        }
        if ended == 0 {
            return DetectorOutput::default();
        }
        self.end_band_hops(cycle, ended)
    }

    #[cold]
    #[inline(never)]
    fn start_bands(&mut self) {
        self.bands.started = true;
        let period_s = self.settings.period_s;
        for (i, t) in self.trackers.iter().enumerate().take(MAX_NOTCHES) {
            if t.finding() != crate::tracker::Finding::Nothing {
                self.bands.followers[i] = Some(BandFollower::new(t, period_s));
            }
        }
    }

    #[cold]
    #[inline(never)]
    fn end_band_hops(&mut self, cycle: u64, ended: u32) -> DetectorOutput {
        // A steady sine is the reference probe's: its followed mode is read there.
        let sine = self.probe_locked_hz().is_some();
        for (i, b) in self.bands.followers.iter_mut().enumerate() {
            let Some(b) = b.as_mut().filter(|_| ended & (1 << i) != 0) else {
                continue;
            };
            let r = b.probe.end_hop().filter(|_| !sine);
            let fit = b.probe.take_fit().filter(|_| !sine);
            let t = &mut self.trackers[i];
            let estimate = t.estimate_hz();
            b.take_fit(fit, estimate);
            let Some(target) = b
                .take(r, estimate, &self.settings.weighting)
                .filter(|f| t.in_band(*f))
            else {
                continue;
            };
            if (target - estimate).abs() < 1e-9 {
                continue;
            }
            // Across a steady tone in one move, as across the sine: a notch slewed over it
            // sits on it for a while, and APC raises the command through it.
            let crosses = b
                .tone_hz
                .is_some_and(|f| (estimate - f) * (target - f) < 0.0);
            let slew = if crosses {
                f64::INFINITY
            } else {
                SLEW_HZ_PER_HOP
            };
            let step = (target - estimate).clamp(-slew, slew);
            t.follow(estimate + step);
            b.probe.follow(t.estimate_hz());
        }
        // With no move a set still goes out if the last move's was held back by the
        // publication interval (the notch sat 0.36 Hz from the estimate otherwise).
        DetectorOutput {
            notch_set: self.publish(cycle),
            plan: None,
        }
    }

    /// How much of the last second measured each tracker's mode, in the order of
    /// [`Self::trackers`]: 1 while the tones run or the sine's probe follows it; after the
    /// tones, the share of the band probe's hops that read it ([`CONFIDENCE_HOPS`]); 0 says
    /// the reference carries too little energy near the mode and the estimate holds.
    pub fn confidence(&self, tracker: usize) -> f64 {
        if self.tones_running() || self.following().is_some_and(|(i, _)| i == tracker) {
            return 1.0;
        }
        self.bands
            .followers
            .get(tracker)
            .and_then(Option::as_ref)
            .map_or(0.0, BandFollower::confidence)
    }
}
