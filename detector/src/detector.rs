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
use serde::{Deserialize, Serialize};

use crate::design::{NotchDesign, notch_eq34};
use crate::fir_lms::hz_to_lambda;
use crate::tracker::{ModeConfig, Tracker, TrackerSettings};
pub use crate::weighting::{InputWeighting, Weighting};

/// A configuration the detector cannot run with; names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct DetectorConfigError {
    /// Dotted path of the field.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

/// `[detector]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// The modes to track (1 to 4).
    pub modes: Vec<ModeConfig>,
    /// The motion whose response peaks are tracked.
    pub input_weighting: InputWeighting,
    /// Notch width and depth.
    pub notch: NotchDesign,
    /// Comb spacing, Hz; also sets the averaging block, 1/spacing.
    pub spacing_hz: f64,
    /// Length of the first block, which only sets the excitation amplitude, s.
    pub priming_s: f64,
    /// Start of each block left out while the response settles after the tones move, s.
    pub settle_s: f64,
    /// How λ* of a block is obtained.
    pub estimator: crate::tracker::Estimator,
    /// What leads the estimates from cold: `powers` (eq 30's, the default) or `lock-in`
    /// (the two-point mode fit, for a plant whose resonances have no close neighbour).
    pub cold_start: crate::tracker::ColdStart,
    /// LMS adaptive gain μ (eq 32).
    pub mu: f64,
    /// Normalise the LMS step by the signal power.
    pub normalised: bool,
    /// Band-pass quality factor of each tracker.
    pub bandpass_q: f64,
    /// Target RMS of each tracker's band-passed response, m/s².
    pub target_rms_m_s2: f64,
    /// Starting excitation amplitude per component, drive units.
    pub initial_amplitude: f64,
    /// Largest excitation amplitude per component, drive units.
    pub max_amplitude: f64,
    /// Hold a tracker's estimate while the reference's RMS in its band exceeds this, m/s².
    pub reference_guard_m_s2: f64,
    /// Publish a set only if an estimate moved more than this since the last one, Hz.
    pub publish_threshold_hz: f64,
    /// At most one set per this interval, s.
    pub min_publish_interval_s: f64,
    /// Blocks before the first set is published (the first estimate needs one block).
    pub warmup_blocks: u64,
    /// Stop exciting after this time, s (0: excite for the whole run).
    pub excite_until_s: f64,
    /// Corrupted sets to publish (testing the controller's set validation).
    pub faults: Vec<crate::faults::SetFault>,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            modes: vec![
                ModeConfig {
                    expected_hz: 40.0,
                    search_hz: 10.0,
                    spacing_hz: Some(4.0),
                },
                ModeConfig {
                    expected_hz: 65.0,
                    search_hz: 10.0,
                    spacing_hz: Some(4.0),
                },
            ],
            input_weighting: InputWeighting::Displacement,
            notch: NotchDesign::default(),
            spacing_hz: 2.0,
            priming_s: 0.1,
            settle_s: 0.15,
            estimator: crate::tracker::Estimator::BlockLs,
            cold_start: crate::tracker::ColdStart::Powers,
            mu: 5e-3,
            normalised: true,
            bandpass_q: 8.0,
            target_rms_m_s2: 0.03,
            initial_amplitude: 1e-6,
            max_amplitude: 2e-2,
            reference_guard_m_s2: 0.05,
            publish_threshold_hz: 0.05,
            min_publish_interval_s: 0.05,
            warmup_blocks: 1,
            excite_until_s: 0.0,
            faults: Vec::new(),
        }
    }
}

impl From<protocol::field::OutOfRange> for DetectorConfigError {
    fn from(e: protocol::field::OutOfRange) -> Self {
        Self {
            reason: format!("{} must be {}", e.value, e.allowed),
            field: e.field,
        }
    }
}

use protocol::field::in_range as check;

impl DetectorConfig {
    /// Checks every field against the loop rate.
    pub fn validate(&self, rate_hz: f64) -> Result<(), DetectorConfigError> {
        if self.modes.is_empty() || self.modes.len() > MAX_NOTCHES {
            return Err(DetectorConfigError {
                field: "detector.modes".into(),
                reason: format!(
                    "1 to {MAX_NOTCHES} modes required, got {}",
                    self.modes.len()
                ),
            });
        }
        let nyquist = 0.5 * rate_hz;
        for (i, m) in self.modes.iter().enumerate() {
            check(
                &format!("detector.modes[{i}].expected_hz"),
                m.expected_hz,
                0.5,
                0.4 * nyquist,
            )?;
            check(
                &format!("detector.modes[{i}].search_hz"),
                m.search_hz,
                0.0,
                m.expected_hz - 0.25,
            )?;
            if let Some(sp) = m.spacing_hz {
                check(&format!("detector.modes[{i}].spacing_hz"), sp, 0.05, 50.0)?;
            }
        }
        check("detector.spacing_hz", self.spacing_hz, 0.05, 50.0)?;
        check("detector.mu", self.mu, 0.0, 0.5)?;
        check("detector.priming_s", self.priming_s, 1.0 / rate_hz, 100.0)?;
        check("detector.settle_s", self.settle_s, 0.0, 100.0)?;
        check("detector.bandpass_q", self.bandpass_q, 0.3, 100.0)?;
        check("detector.target_rms_m_s2", self.target_rms_m_s2, 0.0, 100.0)?;
        check(
            "detector.initial_amplitude",
            self.initial_amplitude,
            0.0,
            1.0,
        )?;
        check(
            "detector.max_amplitude",
            self.max_amplitude,
            self.initial_amplitude,
            1.0,
        )?;
        check(
            "detector.reference_guard_m_s2",
            self.reference_guard_m_s2,
            0.0,
            1e6,
        )?;
        check(
            "detector.publish_threshold_hz",
            self.publish_threshold_hz,
            0.0,
            1e3,
        )?;
        check(
            "detector.min_publish_interval_s",
            self.min_publish_interval_s,
            0.0,
            1e3,
        )?;
        check("detector.excite_until_s", self.excite_until_s, 0.0, 1e7)?;
        for (i, f) in self.faults.iter().enumerate() {
            check(&format!("detector.faults[{i}].at_s"), f.at_s, 0.0, 1e7)?;
        }
        check("detector.notch.xi", self.notch.xi, 1e-4, 10.0)?;
        check(
            "detector.notch.notch_depth",
            self.notch.notch_depth,
            0.0,
            1.0 - 1e-9,
        )?;
        Ok(())
    }
}

/// What the detector reads each cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DetectorInput {
    /// Measured table acceleration a_f, m/s².
    pub acceleration_m_s2: f64,
    /// Reference acceleration a_r, m/s².
    pub reference_m_s2: f64,
    /// The drive sent to the valve at this cycle (normalised), excitation included.
    pub drive: f64,
}

/// New outputs of one cycle (usually none).
#[derive(Debug, Clone, Copy, Default)]
pub struct DetectorOutput {
    /// A new notch set to send to the controller.
    pub notch_set: Option<NotchSet>,
    /// A new excitation plan to send to the controller.
    pub plan: Option<ExcitationPlan>,
}

/// The detector and its state.
#[derive(Debug, Clone)]
pub struct Detector {
    cfg: DetectorConfig,
    settings: TrackerSettings,
    trackers: Vec<Tracker>,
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
        let mut d = Self {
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
            cfg: cfg.clone(),
        };
        d.update_cascade();
        Ok(d)
    }

    /// The estimates, Hz, one per mode.
    pub fn estimates_hz(&self) -> impl Iterator<Item = f64> + '_ {
        self.trackers.iter().map(Tracker::estimate_hz)
    }

    /// The trackers (amplitudes, held blocks).
    pub fn trackers(&self) -> &[Tracker] {
        &self.trackers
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

    fn plan(&self, effective_cycle: u64) -> ExcitationPlan {
        let mut plan = ExcitationPlan {
            effective_cycle,
            ..ExcitationPlan::default()
        };
        if effective_cycle >= self.excite_until_cycle {
            return plan;
        }
        for (i, t) in self.trackers.iter().enumerate() {
            t.comb(&mut plan.components[2 * i..2 * i + 2]);
        }
        plan.count = (2 * self.trackers.len()) as u32;
        plan
    }

    /// Gives every tracker notches at the tone centres of all the others.
    fn update_cascade(&mut self) {
        let period = self.settings.period_s;
        let n = self.trackers.len();
        let mut centres = [0.0; MAX_NOTCHES];
        for (c, t) in centres.iter_mut().zip(&self.trackers) {
            *c = t.centre_hz();
        }
        for i in 0..n {
            let mut others = [0.0; MAX_NOTCHES - 1];
            let rest = centres[..i].iter().chain(&centres[i + 1..n]);
            for (o, c) in others.iter_mut().zip(rest) {
                *o = *c;
            }
            self.trackers[i].set_cascade(&others[..n.saturating_sub(1)], period);
        }
    }

    /// The notch set for the current estimates, effective at `cycle`.
    pub fn notch_set(&self, effective_cycle: u64) -> NotchSet {
        let mut set = NotchSet {
            effective_cycle,
            sequence: self.sequence,
            count: self.trackers.len() as u32,
            ..NotchSet::default()
        };
        for (i, t) in self.trackers.iter().enumerate() {
            let lambda = hz_to_lambda(t.estimate_hz(), self.settings.period_s);
            set.sections[i] = notch_eq34(lambda, self.cfg.notch.xi, self.cfg.notch.notch_depth);
            set.centre_hz[i] = t.estimate_hz();
        }
        set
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
            // No tones, nothing to measure: the estimates and the notches hold.
            return DetectorOutput::default();
        }
        let mut ended = 0u32;
        for (i, t) in self.trackers.iter_mut().enumerate() {
            if t.step(signal, reference, input.drive) {
                ended |= 1 << i;
            }
        }
        let mut out = DetectorOutput::default();
        if cycle + 1 == self.excite_until_cycle {
            out.plan = Some(ExcitationPlan {
                effective_cycle: cycle + 1,
                ..ExcitationPlan::default()
            });
        }
        if ended == 0 {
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
        for (i, t) in self.trackers.iter_mut().enumerate() {
            if ended & (1 << i) != 0 {
                moved |= t.end_block(&self.settings);
            }
        }
        if ended & 1 != 0 {
            self.blocks += 1;
        }
        self.update_cascade();
        if moved && cycle + 1 < self.excite_until_cycle {
            out.plan = Some(self.plan(cycle + 1));
        }
        out.notch_set = self.publish(cycle);
        out
    }

    /// Publishes a notch set effective at `cycle + 1` if an estimate moved by more than
    /// `publish_threshold_hz`, warm-up is over and the last set is `min_publish_interval_s`
    /// old.
    fn publish(&mut self, cycle: u64) -> Option<NotchSet> {
        let interval_ok = self.last_publish_cycle.is_none_or(|last| {
            (cycle - last) as f64 * self.settings.period_s >= self.cfg.min_publish_interval_s
        });
        let changed = self.trackers.iter().zip(&self.published_hz).any(|(t, p)| {
            let moved = (t.estimate_hz() - p).abs();
            moved.is_nan() || moved > self.cfg.publish_threshold_hz
        });
        if self.blocks >= self.cfg.warmup_blocks && interval_ok && changed {
            self.sequence += 1;
            // The windows keep sliding under a new set: the tones enter after the notches,
            // and the ratio of response to drive at them is the plant's whatever the loop.
            for (p, t) in self.published_hz.iter_mut().zip(&self.trackers) {
                *p = t.estimate_hz();
            }
            self.last_publish_cycle = Some(cycle);
            return Some(self.notch_set(cycle + 1));
        }
        None
    }

    /// Between hops: every [`DRIFT_CHECK_S`], a set if a tracker on a drift line moved.
    #[cold]
    #[inline(never)]
    fn publish_drift(&mut self, cycle: u64) -> Option<NotchSet> {
        self.drift_check_left = self.drift_check_cycles;
        if self.trackers.iter().any(Tracker::extrapolating) {
            self.publish(cycle)
        } else {
            None
        }
    }
}
