//! The resonance detector: up to four trackers in a cascade (tracker i sees the signal after
//! wide notches at the tone centres of every other tracker), the excitation plan they ask for,
//! and the notch sets (eqs 33–34) it publishes — only when an estimate moved by more than a
//! threshold, and at most once per `min_publish_interval_s`.
//!
//! The cascade is two-sided, not only "after the trackers before it": a tracker measures the
//! valve drive's power at its tones, and a neighbour's tones are in the drive with whatever
//! amplitude that neighbour needs (large near an anti-resonance). Through the band-pass alone
//! they biased the eq 35 estimate at 45 Hz by −0.45 Hz; notched out, by −0.08 Hz.

use protocol::{ExcitationPlan, MAX_NOTCHES, NotchSet};

pub use crate::config::{DetectorConfig, DetectorConfigError};
use crate::fir_lms::hz_to_lambda;
use crate::scout::Scout;
use crate::tracker::{Finding, Tracker, TrackerSettings};
pub use crate::weighting::{InputWeighting, Weighting};

mod broadband;
mod follow;
mod horizon;
mod neighbours;
mod outputs;
mod scouting;
mod sounding;
pub use horizon::MAX_SILENT_CYCLES;

/// What the detector reads each cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DetectorInput {
    /// Measured table acceleration a_f, m/s².
    pub acceleration_m_s2: f64,
    /// Reference acceleration a_r, m/s².
    pub reference_m_s2: f64,
    /// The drive sent to the valve at this cycle (normalised), excitation included.
    pub drive: f64,
    /// The reference is on its way to its test level or at it (the drive's `TEST_LEVEL`
    /// flag: no level ladder, or the ladder's last step taken); the sounding under a sine
    /// waits for it.
    pub test_level: bool,
}

/// New outputs of one cycle (usually none).
#[derive(Debug, Clone, Copy, Default)]
pub struct DetectorOutput {
    /// A new notch set to send to the controller.
    pub notch_set: Option<NotchSet>,
    /// A new excitation plan to send to the controller.
    pub plan: Option<ExcitationPlan>,
}

impl DetectorOutput {
    /// The outputs taking effect `cycles` later than they name: lockstep's detector lead
    /// (`pipeline.lockstep_detector_lead_cycles` − 1), the same in `sim` and in the
    /// process set, so both stay bit for bit equal.
    #[inline]
    pub fn delayed(mut self, cycles: u64) -> Self {
        if let Some(s) = self.notch_set.as_mut() {
            s.effective_cycle += cycles;
        }
        if let Some(p) = self.plan.as_mut() {
            p.effective_cycle += cycles;
        }
        self
    }
}

/// The detector and its state.
#[derive(Debug, Clone)]
pub struct Detector {
    cfg: DetectorConfig,
    settings: TrackerSettings,
    trackers: Vec<Tracker>,
    /// The notch section (and tone slot) of each tracker.
    slots: Vec<usize>,
    /// The scouts of `[[detector.search]]`.
    scouts: Vec<Scout>,
    /// The notch section of the mode each scout holds: a section keeps its mode while it
    /// is held, so a mode coming or going does not move another's notch.
    scout_slots: Vec<Option<usize>>,
    /// A mode came or went since the last set.
    slots_changed: bool,
    /// λ of each section whose tracker was released (NaN: none): the section stays a notch
    /// at that λ of depth 1, a pass-through whose state goes on from the notch's, so that
    /// it leaves the drive without a step ([`Self::notch_set`]).
    released_lambda: [f64; MAX_NOTCHES],
    weight_signal: Weighting,
    weight_reference: Weighting,
    blocks: u64,
    published_hz: [f64; MAX_NOTCHES],
    last_publish_cycle: Option<u64>,
    /// Between hops, a tracker on a drift line is checked for publication this often.
    drift_check_cycles: u64,
    /// Cycles until the next such check.
    drift_check_left: u64,
    sequence: u64,
    excite_until_cycle: u64,
    /// `[[detector.faults]]` as (cycle, kind), in time order.
    faults: Vec<(u64, crate::faults::SetFaultKind)>,
    next_fault: usize,
    /// The reference probe, once the tones stop (None: `reference_probe = false`).
    follower: Option<follow::Follower>,
    /// Each tracker's finding as the sets last knew it.
    findings: [Finding; MAX_NOTCHES],
    /// The band probes, once the tones stop (`broadband_probe`).
    bands: broadband::Bands,
    /// The trackers that sound under a sine ([`sounding`]).
    sounding: sounding::Sounding,
}

/// Interval at which a drifting estimate is checked for publication between hops, s.
const DRIFT_CHECK_S: f64 = 0.005;

impl Detector {
    /// A detector at `rate_hz`.
    pub fn new(cfg: &DetectorConfig, rate_hz: f64) -> Result<Self, DetectorConfigError> {
        cfg.validate(rate_hz)?;
        let period_s = 1.0 / rate_hz;
        let settings = TrackerSettings {
            weighting: Weighting::new(cfg.input_weighting, period_s),
            period_s,
            spacing_hz: cfg.spacing_hz,
            priming_s: cfg.priming_s,
            settle_s: cfg.settle_s,
            estimator: cfg.estimator,
            cold_start: cfg.cold_start,
            mu: cfg.mu,
            normalised: cfg.normalised,
            bandpass_q: cfg.bandpass_q,
            target_rms_m_s2: cfg.target_rms_m_s2,
            amplitude_range: (cfg.initial_amplitude.min(1e-9), cfg.max_amplitude),
            reference_guard_m_s2: cfg.reference_guard_m_s2,
        };
        let trackers = cfg
            .modes
            .iter()
            .map(|m| Tracker::new(*m, &settings, cfg.initial_amplitude))
            .collect();
        let scouts: Vec<Scout> = cfg
            .search
            .iter()
            .enumerate()
            .flat_map(|(i, b)| (0..b.scouts()).map(move |k| (i, b, k)))
            .map(|(i, b, k)| Scout::new(b, i, k, &settings, cfg.initial_amplitude))
            .collect();
        let mut d = Self {
            slots: (0..cfg.modes.len()).collect(),
            scout_slots: vec![None; scouts.len()],
            scouts,
            slots_changed: false,
            released_lambda: [f64::NAN; MAX_NOTCHES],
            weight_signal: Weighting::new(cfg.input_weighting, period_s),
            weight_reference: Weighting::new(cfg.input_weighting, period_s),
            settings,
            trackers,
            blocks: 0,
            published_hz: [f64::NAN; MAX_NOTCHES],
            last_publish_cycle: None,
            drift_check_cycles: ((DRIFT_CHECK_S * rate_hz).round() as u64).max(1),
            drift_check_left: 1,
            sequence: 0,
            excite_until_cycle: if cfg.excite_until_s > 0.0 {
                (cfg.excite_until_s * rate_hz).round() as u64
            } else {
                u64::MAX
            },
            faults: {
                let mut f: Vec<_> = cfg
                    .faults
                    .iter()
                    .map(|f| ((f.at_s * rate_hz).round() as u64, f.kind))
                    .collect();
                f.sort_by_key(|(at, _)| *at);
                f
            },
            next_fault: 0,
            follower: cfg.reference_probe.then(|| follow::Follower::new(period_s)),
            findings: [Finding::Undecided; MAX_NOTCHES],
            bands: broadband::Bands::default(),
            sounding: sounding::Sounding::default(),
            cfg: cfg.clone(),
        };
        d.rest_scouts();
        d.update_cascade();
        Ok(d)
    }

    /// The estimates, Hz, one per tracker (configured modes first, in order).
    pub fn estimates_hz(&self) -> impl Iterator<Item = f64> + '_ {
        self.trackers.iter().map(Tracker::estimate_hz)
    }

    /// The trackers (amplitudes, held blocks): the configured modes first, in order, then
    /// those the scouts gave.
    pub fn trackers(&self) -> &[Tracker] {
        &self.trackers
    }

    /// Each tracker with its notch section (its index in the set and in the status).
    pub fn slotted(&self) -> impl Iterator<Item = (usize, &Tracker)> + '_ {
        self.slots.iter().copied().zip(&self.trackers)
    }

    /// Each mode a scout holds (found in a search band), with its notch section: (section,
    /// Hz).
    pub fn found(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.scout_slots
            .iter()
            .zip(&self.scouts)
            .filter_map(|(slot, sc)| Some(((*slot)?, sc.held_hz()?)))
    }

    /// Each scout that holds a mode, with the mode's notch section.
    pub fn holding(&self) -> impl Iterator<Item = (usize, &Scout)> + '_ {
        self.scout_slots
            .iter()
            .zip(&self.scouts)
            .filter_map(|(slot, sc)| Some(((*slot)?, sc)))
            .filter(|(_, sc)| sc.held_hz().is_some())
    }

    /// Sections a set spans: one past the highest in use or released.
    pub fn section_count(&self) -> usize {
        let released = (0..MAX_NOTCHES).filter(|s| self.released_lambda[*s].is_finite());
        let found = self.scout_slots.iter().flatten().copied();
        self.slots
            .iter()
            .copied()
            .chain(found)
            .chain(released)
            .max()
            .map_or(0, |s| s + 1)
    }

    /// Every notch section in use with its centre: (section, Hz). A tracker's unless it
    /// found nothing in its band ([`Finding`]).
    fn sections_hz(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.slotted()
            .filter(|(_, t)| t.finding() != Finding::Nothing)
            .map(|(slot, t)| (slot, t.estimate_hz()))
            .chain(self.found())
    }

    /// Each tracker with what it found in its band, in the order of [`Self::trackers`].
    pub fn findings(&self) -> impl Iterator<Item = Finding> + '_ {
        self.trackers.iter().map(Tracker::finding)
    }

    /// A tracker's finding changed: its section comes (a find) or goes. A section that
    /// goes after a set carried its notch stays that notch at depth 1, as a released
    /// scout's does ([`Self::notch_set`]), so that the drive does not step.
    /// Returns true if one changed.
    fn update_findings(&mut self) -> bool {
        let mut any = false;
        for (i, (slot, t)) in self.slots.iter().zip(&self.trackers).enumerate() {
            let now = t.finding();
            if now == self.findings[i] {
                continue;
            }
            any = true;
            self.findings[i] = now;
            self.slots_changed = true;
            if now == Finding::Found {
                self.released_lambda[*slot] = f64::NAN;
            } else if now == Finding::Nothing && self.published_hz[*slot].is_finite() {
                let last = self.published_hz[*slot];
                self.released_lambda[*slot] = hz_to_lambda(last, self.settings.period_s);
                self.published_hz[*slot] = f64::NAN;
            }
        }
        any
    }

    /// The steady sine the reference probe is locked to, Hz, if any.
    pub fn probe_locked_hz(&self) -> Option<f64> {
        self.follower.as_ref().and_then(|f| f.probe.locked_hz())
    }

    /// The mode the reference probe follows, as (tracker index, sine Hz), if any.
    pub fn following(&self) -> Option<(usize, f64)> {
        self.follower.as_ref().and_then(|f| f.following())
    }

    /// The scouts of `[[detector.search]]`.
    pub fn scouts(&self) -> &[Scout] {
        &self.scouts
    }

    /// Cycles of the shortest averaging block among the trackers.
    pub fn block_len(&self) -> u64 {
        self.trackers
            .iter()
            .map(Tracker::block_len)
            .min()
            .unwrap_or(1)
    }

    /// The plan to start with (cycle 0).
    pub fn initial_plan(&self) -> ExcitationPlan {
        self.plan(0)
    }

    /// With `initial_notches`, the set to start with (cycle 0): a notch at each mode's
    /// expected frequency, sequence 1; the first estimate's set follows as usual. Call once,
    /// before cycle 0 (None without the option or without modes).
    pub fn initial_notches(&mut self) -> Option<NotchSet> {
        if !self.cfg.initial_notches || self.section_count() == 0 {
            return None;
        }
        self.sequence += 1;
        Some(self.notch_set(0))
    }

    /// One cycle k. Outputs take effect from cycle k + 1.
    #[inline]
    pub fn step(&mut self, cycle: u64, input: &DetectorInput) -> DetectorOutput {
        let mut out = self.step_method(cycle, input);
        // An injected set goes out on the first cycle at or after its time that has no set
        // of its own, so it adds to the method's output and replaces nothing.
        if let Some(&(at, kind)) = self.faults.get(self.next_fault)
            && at <= cycle
            && out.notch_set.is_none()
        {
            self.next_fault += 1;
            let set = self.notch_set(cycle + 1);
            out.notch_set = Some(crate::faults::corrupt(set, kind, self.settings.period_s));
        }
        out
    }

    /// The method itself: eqs 23–34 for one cycle.
    #[inline]
    fn step_method(&mut self, cycle: u64, input: &DetectorInput) -> DetectorOutput {
        let raw = input.acceleration_m_s2 - input.reference_m_s2;
        if !raw.is_finite() || !input.reference_m_s2.is_finite() || !input.drive.is_finite() {
            return DetectorOutput::default();
        }
        let signal = self.weight_signal.apply(raw);
        let reference = self.weight_reference.apply(input.reference_m_s2);
        if cycle >= self.excite_until_cycle {
            return self.step_after_tones(cycle, input, signal, reference);
        }
        let mut ended = 0u32;
        let scouting = !self.scouts.is_empty();
        for (i, t) in self.trackers.iter_mut().enumerate() {
            // One that found nothing has handed its band to the scouts: silent, unmeasured.
            if scouting && t.finding() == Finding::Nothing {
                continue;
            }
            if t.step(signal, reference, input.drive) {
                ended |= 1 << i;
            }
        }
        let mut scouted = 0u32;
        for (k, sc) in self.scouts.iter_mut().enumerate() {
            if !sc.resting && sc.tracker.step(signal, reference, input.drive) {
                scouted |= 1 << k;
            }
        }
        let mut out = DetectorOutput::default();
        if cycle + 1 == self.excite_until_cycle {
            out.plan = Some(ExcitationPlan {
                effective_cycle: cycle + 1,
                ..ExcitationPlan::default()
            });
            // The tones stop: a tracker that found no resonance by now found nothing.
            self.trackers.iter_mut().for_each(Tracker::conclude);
            let _ = self.update_findings();
            if self.slots_changed {
                out.notch_set = self.publish(cycle);
            }
        }
        if ended == 0 && scouted == 0 {
            if out.notch_set.is_some() {
                return out;
            }
            // A tracker on a drift line moves its estimate between hops: its notch follows
            // at the publication interval.
            // (A countdown: a modulo per cycle costs more than the check.)
            self.drift_check_left -= 1;
            if self.drift_check_left == 0 {
                out.notch_set = self.publish_drift(cycle);
            }
            return out;
        }
        let mut moved = false;
        let mut jumps = 0u32;
        for (i, t) in self.trackers.iter_mut().enumerate() {
            if ended & (1 << i) != 0 {
                moved |= t.end_block(&self.settings);
                if t.take_jump() {
                    jumps |= 1 << i;
                }
            }
        }
        // One mode stepped: the others' windows that hold its step measured its transient,
        // not their own modes (`tracker::neighbour`, `neighbours`).
        let measuring = self
            .trackers
            .iter()
            .enumerate()
            .filter(|(_, t)| !(scouting && t.finding() == Finding::Nothing))
            .fold(0u32, |m, (i, _)| m | (1 << i));
        self.after_hops(ended, jumps, measuring);
        if ended & 1 != 0 {
            self.blocks += 1;
        }
        if ended != 0 {
            // A tracker that found nothing goes silent where scouts search (a new plan).
            moved |= self.update_findings() && !self.scouts.is_empty();
        }
        if scouted != 0 {
            moved |= self.scout(scouted);
        }
        if ended != 0 {
            moved |= self.rest_scouts();
        }
        self.update_cascade();
        if moved && cycle + 1 < self.excite_until_cycle {
            out.plan = Some(self.plan(cycle + 1));
        }
        out.notch_set = self.publish(cycle);
        out
    }
}
