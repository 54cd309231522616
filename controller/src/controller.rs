//! The controller of one loop cycle: reference → input filter (eq 1) → TVC (eqs 2–3) →
//! notch cascade (eqs 21–22) → + excitation (eq 23) → drive limit → valve.
//!
//! The excitation is added after the notches, at the valve, so the detector always sees the
//! plant's resonance, also when a notch sits on it.

use protocol::{ExcitationPlan, NotchSet};
use serde::{Deserialize, Serialize};

use crate::apc::Apc;
use crate::excitation::ExcitationSynth;
use crate::input_filter::{InputFilter, InputFilterConfig, Reference3};
use crate::notch_cascade::{NotchCascade, Rejection};
use crate::random::RandomControl;
use crate::reference::{LevelLadder, Reference, ReferenceKind};
use crate::sine_control::SineControl;
use crate::tone_canceller::ToneCanceller;
use crate::tvc::{DisplacementBlend, TvcConfig, VelocityBlend, tvc_output};

pub use crate::error::ControllerConfigError;

use protocol::field::in_range as check;

/// `[controller]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// The reference acceleration.
    pub reference: ReferenceKind,
    /// Time the reference starts, s.
    pub reference_start_s: f64,
    /// Raised-cosine fade-in of the reference, s.
    pub reference_fade_s: f64,
    /// Eq 1.
    pub input_filter: InputFilterConfig,
    /// Amplitude-phase control of a periodic reference (on by default).
    pub apc: crate::apc::ApcConfig,
    /// Closed-loop sine control of a sweep's amplitude (on by default).
    pub sine_control: crate::sine_control::SineControlConfig,
    /// Eqs 2–3.
    pub tvc: TvcConfig,
    /// Apply the detector's notch sets (false: the loop without adaptive notches).
    pub notches_enabled: bool,
    /// A section is accepted only if each of its poles decays at least this fast, 1/s: pole
    /// radius ≤ exp(−σ T). A rate-independent margin (10 /s is a radius margin of 1e-3 at
    /// 10 kHz and 5e-4 at 20 kHz); an eq 34 notch of width ξ at f decays at ≈ ξ·2πf
    /// (19.6 /s for ξ 0.08 at 39 Hz). A fixed radius margin rejected that notch at 20 kHz.
    pub notch_min_pole_decay_per_s: f64,
    /// Notches are accepted only centred inside this band, Hz [low, high] (a set centred
    /// elsewhere is a detector fault: a notch near DC would take the loop's gain away).
    pub notch_band_hz: [f64; 2],
    /// Advance the feedforward by the notch cascade's low-frequency delay.
    pub compensate_notch_delay: bool,
    /// A measurement multi-sine added at the valve (for `shaketable margins`; none by default).
    pub valve_injection: crate::injection::ValveInjection,
    /// Drive limit, normalised valve command (≤ 1).
    pub drive_limit: f64,
    /// A measured |acceleration| above this, m/s², is out of range: safe stop.
    pub max_acceleration_m_s2: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            reference: ReferenceKind::default(),
            reference_start_s: 0.0,
            reference_fade_s: 0.1,
            input_filter: InputFilterConfig::default(),
            apc: crate::apc::ApcConfig::default(),
            sine_control: crate::sine_control::SineControlConfig::default(),
            tvc: TvcConfig::default(),
            notches_enabled: true,
            notch_min_pole_decay_per_s: 10.0,
            notch_band_hz: [5.0, 2000.0],
            compensate_notch_delay: true,
            valve_injection: crate::injection::ValveInjection::default(),
            drive_limit: 1.0,
            max_acceleration_m_s2: 200.0,
        }
    }
}

impl ControllerConfig {
    /// The test's commanded peak |r|, m/s², from the reference's definition (a `file`
    /// reference's record is read): what the valve's overshoot limit is a margin over.
    pub fn commanded_peak_m_s2(&self) -> Result<f64, ControllerConfigError> {
        let err = |reason: String| ControllerConfigError {
            field: "controller.reference".into(),
            reason,
        };
        let history = crate::reference::load_history(&self.reference).map_err(err)?;
        self.reference
            .peak_m_s2(history.as_ref())
            .ok_or_else(|| err("its record was not loaded".into()))
    }

    /// Whether the reference is a sine that starts on a level ladder under APC: the valve
    /// then watches the overshoot of the level in force as well as the test's.
    pub fn sine_on_a_ladder(&self) -> bool {
        matches!(&self.reference, crate::reference::ReferenceKind::Sine { levels_db, .. }
            if levels_db.len() > 1)
            && self.apc.enabled
    }

    /// Checks every numeric field.
    pub fn validate(&self) -> Result<(), ControllerConfigError> {
        let f = &self.input_filter;
        check(
            "controller.input_filter.omega0_hz",
            f.omega0_hz,
            1e-4,
            100.0,
        )?;
        check("controller.input_filter.zeta0", f.zeta0, 1e-3, 10.0)?;
        check("controller.input_filter.ku", f.ku, -1e6, 1e6)?;
        let g = &self.tvc;
        for (n, v) in [
            ("kdr", g.kdr),
            ("kvr", g.kvr),
            ("kar", g.kar),
            ("kdf", g.kdf),
            ("kvf", g.kvf),
            ("kaf", g.kaf),
        ] {
            check(&format!("controller.tvc.{n}"), v, -1e9, 1e9)?;
        }
        check(
            "controller.tvc.velocity_crossover_hz",
            g.velocity_crossover_hz,
            1e-3,
            1e4,
        )?;
        check(
            "controller.tvc.displacement_crossover_hz",
            g.displacement_crossover_hz,
            0.0,
            1e4,
        )?;
        check(
            "controller.notch_min_pole_decay_per_s",
            self.notch_min_pole_decay_per_s,
            0.0,
            1e5,
        )?;
        check(
            "controller.notch_band_hz[0]",
            self.notch_band_hz[0],
            0.0,
            1e6,
        )?;
        check(
            "controller.notch_band_hz[1]",
            self.notch_band_hz[1],
            self.notch_band_hz[0],
            1e6,
        )?;
        check("controller.drive_limit", self.drive_limit, 0.0, 1.0)?;
        check(
            "controller.max_acceleration_m_s2",
            self.max_acceleration_m_s2,
            0.0,
            1e6,
        )?;
        check(
            "controller.reference_start_s",
            self.reference_start_s,
            0.0,
            1e7,
        )?;
        check(
            "controller.reference_fade_s",
            self.reference_fade_s,
            0.0,
            1e4,
        )?;
        Ok(())
    }
}

/// What the controller reads each cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Feedback {
    /// Table displacement d_f, m.
    pub displacement_m: f64,
    /// Table acceleration a_f, m/s².
    pub acceleration_m_s2: f64,
}

impl From<&protocol::Sensor> for Feedback {
    /// What the controller reads of a sensor sample.
    fn from(s: &protocol::Sensor) -> Self {
        Self {
            displacement_m: s.displacement_m,
            acceleration_m_s2: s.acceleration_m_s2,
        }
    }
}

/// What the controller produces each cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControlOutput {
    /// The drive sent to the valve, normalised, within ± drive limit.
    pub drive: f64,
    /// The reference signals of eq 1 at this cycle.
    pub reference: Reference3,
    /// Raw reference r(k) before the input filter, m/s².
    pub r_m_s2: f64,
    /// Tracking error a_r − a_f, m/s².
    pub tracking_error_m_s2: f64,
    /// Excitation added at the valve (the detector's tones and any valve injection), drive
    /// units.
    pub excitation: f64,
    /// TVC output before the notches, drive units.
    pub tvc: f64,
    /// True while the controller is in its safe state (drive 0).
    pub safe_stop: bool,
    /// Sine control measured the sweep's amplitude outside its abort band (latched).
    pub sine_abort: bool,
    /// The random test's abort is latched (the drive's `RANDOM_ABORT` flag).
    pub random_abort: bool,
    /// The random test is equalised at its test level (the drive's `RANDOM_JUDGED` flag).
    pub random_judged: bool,
    /// The reference is on its way to its test level or at it: no level ladder, or the
    /// ladder's last step taken, or a random test's identification over (the drive's
    /// `TEST_LEVEL` flag).
    pub test_level: bool,
}

impl ControlOutput {
    /// The drive message's [`protocol::flags`] this output sets: `SAFE_STOP`, `SINE_ABORT`,
    /// `RANDOM_ABORT`, `RANDOM_JUDGED`, `TEST_LEVEL`.
    #[inline]
    pub fn flags(&self) -> u32 {
        let mut f = 0;
        if self.test_level {
            f |= protocol::flags::TEST_LEVEL;
        }
        if self.safe_stop {
            f |= protocol::flags::SAFE_STOP;
        }
        if self.sine_abort {
            f |= protocol::flags::SINE_ABORT;
        }
        if self.random_abort {
            f |= protocol::flags::RANDOM_ABORT;
        }
        if self.random_judged {
            f |= protocol::flags::RANDOM_JUDGED;
        }
        f
    }
}

/// Time constant with which the feedforward's advance follows a new notch set's delay, s.
const NOTCH_DELAY_TAU_S: f64 = 0.01;

/// The controller and its state.
#[derive(Debug, Clone)]
pub struct Controller {
    cfg: ControllerConfig,
    period_s: f64,
    reference: Reference,
    input_filter: InputFilter,
    /// APC of a periodic reference, and the input filter its command goes through.
    apc: Option<(Apc, InputFilter)>,
    /// Sine control of a sweep, and the input filter its command goes through.
    sine: Option<(SineControl, InputFilter)>,
    /// The closed-loop random test of a `random` reference (its drive is the reference).
    random: Option<RandomControl>,
    velocity: VelocityBlend,
    displacement: DisplacementBlend,
    notches: NotchCascade,
    excitation: ExcitationSynth,
    /// The tones' share of the error APC measures ([`ToneCanceller`]).
    tone_canceller: ToneCanceller,
    safe_stop: bool,
}

impl Controller {
    /// A controller at `period_s`; `history` holds a `file` reference's samples.
    pub fn new(
        cfg: &ControllerConfig,
        period_s: f64,
        history: Option<crate::history::History>,
    ) -> Result<Self, ControllerConfigError> {
        cfg.validate()?;
        cfg.valve_injection.validate(1.0 / period_s)?;
        cfg.apc.validate()?;
        cfg.sine_control.validate()?;
        let reference = Reference::new(
            &cfg.reference,
            cfg.reference_start_s,
            cfg.reference_fade_s,
            history,
        )
        .map_err(|reason| ControllerConfigError {
            field: "controller.reference".into(),
            reason,
        })?;
        let ladder = cfg.reference.ladder()?;
        let apc = match reference.tones() {
            Some(tones) if cfg.apc.enabled => Some((
                Apc::new(
                    &cfg.apc,
                    &tones,
                    reference.start_s(),
                    reference.fade_s(),
                    period_s,
                )
                .with_ladder(&ladder.unwrap_or_else(LevelLadder::none)),
                InputFilter::new(&cfg.input_filter, period_s),
            )),
            _ => None,
        };
        let sine = match reference.sweep_lowest_hz() {
            Some(f_min) if cfg.sine_control.enabled => Some((
                SineControl::new(&cfg.sine_control, f_min, 1.0 / period_s),
                InputFilter::new(&cfg.input_filter, period_s),
            )),
            _ => None,
        };
        let random = match &cfg.reference {
            ReferenceKind::Random(test) => Some(RandomControl::new(
                test,
                cfg.reference_start_s,
                1.0 / period_s,
            )?),
            _ => None,
        };
        Ok(Self {
            period_s,
            reference,
            apc,
            sine,
            random,
            input_filter: InputFilter::new(&cfg.input_filter, period_s),
            velocity: VelocityBlend::new(cfg.tvc.velocity_crossover_hz, period_s),
            displacement: DisplacementBlend::new(cfg.tvc.displacement_crossover_hz, period_s),
            notches: NotchCascade::new(1.0 - (-cfg.notch_min_pole_decay_per_s * period_s).exp())
                .with_band_hz(cfg.notch_band_hz[0], cfg.notch_band_hz[1], period_s)
                .with_delay_smoothing(NOTCH_DELAY_TAU_S, period_s),
            excitation: ExcitationSynth::new(period_s),
            tone_canceller: ToneCanceller::new(period_s),
            safe_stop: false,
            cfg: cfg.clone(),
        })
    }

    /// APC of a periodic reference, when on.
    pub fn apc(&self) -> Option<&Apc> {
        self.apc.as_ref().map(|(a, _)| a)
    }

    /// Sine control of a sweep, when on.
    pub fn sine_control(&self) -> Option<&SineControl> {
        self.sine.as_ref().map(|(s, _)| s)
    }

    /// The closed-loop random test, for a `random` reference.
    pub fn random(&self) -> Option<&RandomControl> {
        self.random.as_ref()
    }

    /// The reference generator (for its duration and sweep frequency).
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The notch cascade (applied/rejected counts, active set).
    pub fn notches(&self) -> &NotchCascade {
        &self.notches
    }

    /// Offers a coefficient set from the detector; ignored when notches are disabled.
    pub fn propose_notches(&mut self, set: &NotchSet) -> Result<(), Rejection> {
        if self.cfg.notches_enabled {
            self.notches.propose(set)
        } else {
            Ok(())
        }
    }

    /// Offers an excitation plan from the detector.
    pub fn propose_excitation(&mut self, plan: &ExcitationPlan) {
        self.excitation.propose(plan);
    }

    /// The plant held late drives up to cycle `cycle`'s sample (a run of deadline misses):
    /// APC leaves the disturbed blocks out of its fit.
    pub fn drives_held(&mut self, cycle: u64) {
        if let Some((apc, _)) = &mut self.apc {
            apc.disturbed(cycle);
        }
    }

    /// Whether the safe stop is latched.
    pub fn safe_stop(&self) -> bool {
        self.safe_stop
    }

    /// One cycle k with the feedback sampled at kT. No allocation, no I/O.
    #[inline]
    pub fn step(&mut self, cycle: u64, fb: &Feedback) -> ControlOutput {
        let t_s = cycle as f64 * self.period_s;
        // A periodic reference under APC starts on its level ladder.
        let level = self.apc.as_ref().map_or(1.0, |(apc, _)| apc.level(cycle));
        let r = match &mut self.random {
            Some(random) => random.next(cycle, fb.acceleration_m_s2),
            None => self.reference.value(t_s) * level,
        };
        let test_level = match (&self.apc, &self.random) {
            (Some((apc, _)), _) => apc.full_level_cycle().is_some(),
            (None, Some(random)) => random.at_test_level(),
            (None, None) => true,
        };
        let random_abort = self.random.as_ref().is_some_and(RandomControl::aborted);
        let random_judged = self.random.as_ref().is_some_and(RandomControl::judged);
        let reference = self.input_filter.step(r);
        // What the TVC's feedforward follows: the reference, or APC's corrected command.
        let command = match (&mut self.apc, &mut self.sine) {
            (Some((apc, filter)), _) => filter.step(apc.command(cycle, self.reference.fade(t_s))),
            (None, Some((sine, filter))) => {
                let point = self.reference.sweep_point(t_s);
                filter.step(sine.command(point))
            }
            (None, None) => reference,
        };
        let bad = !fb.displacement_m.is_finite()
            || !fb.acceleration_m_s2.is_finite()
            || fb.acceleration_m_s2.abs() > self.cfg.max_acceleration_m_s2;
        if bad {
            self.safe_stop = true;
        }
        if self.notches.begin_cycle(cycle) {
            let (notches, period_s) = (&self.notches, self.period_s);
            if let Some((apc, _)) = &mut self.apc {
                apc.notches_switched(cycle, |f| notches.switch_ratio(f, period_s));
            }
            if let Some((sine, _)) = &mut self.sine {
                sine.notches_switched(|f| notches.switch_ratio(f, period_s));
            }
        }
        let sine_abort = self.sine.as_ref().is_some_and(|(s, _)| s.aborted());
        let excitation = self.excitation.next(cycle)
            + self.cfg.valve_injection.value(cycle as f64 * self.period_s);
        let tracking_error_m_s2 = reference.a_m_s2 - fb.acceleration_m_s2;
        if self.safe_stop {
            return ControlOutput {
                reference,
                r_m_s2: r,
                tracking_error_m_s2,
                safe_stop: true,
                sine_abort,
                random_abort,
                random_judged,
                test_level,
                ..ControlOutput::default()
            };
        }
        let d = self
            .displacement
            .update(fb.displacement_m, fb.acceleration_m_s2);
        let v = self.velocity.update(d, fb.acceleration_m_s2);
        let advance_s = if self.cfg.compensate_notch_delay {
            self.notches.dc_delay_samples() * self.period_s
        } else {
            0.0
        };
        if let Some((apc, _)) = &mut self.apc {
            // The detector's tones are no error at the reference's tones.
            let error = if self.cfg.apc.cancel_tones {
                self.tone_canceller
                    .cancel(&self.excitation, tracking_error_m_s2)
            } else {
                tracking_error_m_s2
            };
            if self.cfg.apc.cancel_tones && self.tone_canceller.settling() {
                // A tone that has just started is not learnt yet: no block of it is fitted.
                apc.disturbed(cycle);
            }
            apc.observe(cycle, error);
        }
        if let Some((sine, _)) = &mut self.sine {
            sine.observe(cycle, reference.a_m_s2, tracking_error_m_s2);
        }
        let tvc = tvc_output(
            &self.cfg.tvc,
            &command,
            advance_s,
            d,
            v,
            fb.acceleration_m_s2,
        );
        let limit = self.cfg.drive_limit;
        let unclipped = self.notches.process(tvc) + excitation;
        let drive = unclipped.clamp(-limit, limit);
        if let Some((sine, _)) = &mut self.sine {
            sine.drive_clipped(unclipped.abs() >= limit);
        }
        ControlOutput {
            drive,
            reference,
            r_m_s2: r,
            tracking_error_m_s2,
            excitation,
            tvc,
            safe_stop: false,
            sine_abort,
            random_abort,
            random_judged,
            test_level,
        }
    }
}
