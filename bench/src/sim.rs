//! The reference simulation: plant, controller and detector wired together in one thread,
//! no IPC. Every multi-process lockstep run must equal it bit for bit.
//!
//! Cycle k: the plant samples at kT → the controller computes drive(k) → the detector takes
//! the cycle's sample and may emit a notch set or excitation plan for cycle k + L (L =
//! `pipeline.lockstep_detector_lead_cycles`, lockstep's) → the plant integrates drive(k)
//! over [kT, (k+1)T].

use controller::{ControlOutput, Controller, Feedback};
use detector::{Detector, DetectorInput};
use plant_sim::{DrivePolicy, Guard, Measurements, Plant};

use crate::config::RunConfig;
use crate::summary::{DriveDigest, ErrorStats, Summary};

/// What one cycle produced, for observers (tests, recorders).
#[derive(Debug, Clone, Copy)]
pub struct CycleRecord {
    /// Cycle index k.
    pub cycle: u64,
    /// The plant's measurements at kT.
    pub measurements: Measurements,
    /// The controller's output.
    pub output: ControlOutput,
}

/// The three libraries wired together.
#[derive(Debug)]
pub struct Simulation {
    cfg: RunConfig,
    plant: Plant,
    controller: Controller,
    detector: Detector,
    guard: Guard,
    cycle: u64,
    /// Lockstep's detector lead less one (the process set's, so both are equal).
    detector_delay_cycles: u64,
    digest: DriveDigest,
    errors: ErrorStats,
    report_from: u64,
}

/// Reads a `file` reference's samples, if the config has one (never in the loop).
pub fn load_history(cfg: &RunConfig) -> anyhow::Result<Option<controller::history::History>> {
    controller::reference::load_history(&cfg.controller.reference).map_err(anyhow::Error::msg)
}

impl Simulation {
    /// Builds every part from `cfg`; errors name the bad field.
    pub fn new(cfg: &RunConfig) -> anyhow::Result<Self> {
        let plant = Plant::new(&cfg.plant, cfg.rate_hz)?;
        let history = load_history(cfg)?;
        let peak_m_s2 = cfg
            .controller
            .reference
            .peak_m_s2(history.as_ref())
            .unwrap_or(0.0);
        let mut controller = Controller::new(&cfg.controller, plant.period_s(), history)?;
        let mut detector = Detector::new(&cfg.detector, cfg.rate_hz)?;
        controller.propose_excitation(&detector.initial_plan());
        if let Some(set) = detector.initial_notches() {
            controller
                .propose_notches(&set)
                .map_err(|e| anyhow::anyhow!("the detector's initial notch set: {e:?}"))?;
        }
        let p = &cfg.pipeline;
        let policy = DrivePolicy::new(p.max_consecutive_misses, p.ramp_down_s, cfg.rate_hz)
            .with_fill(plant_sim_process::fill(p, &cfg.controller, cfg.rate_hz));
        Ok(Self {
            plant,
            controller,
            detector,
            guard: Guard::new(&cfg.safety, policy, cfg.rate_hz)
                .with_commanded_peak(peak_m_s2)
                .with_level_watch(cfg.controller.sine_on_a_ladder())
                .with_overshoot_from(
                    (cfg.controller.reference_start_s * cfg.rate_hz).round() as u64
                ),
            cycle: 0,
            detector_delay_cycles: p.lockstep_detector_delay_cycles(),
            digest: DriveDigest::default(),
            errors: ErrorStats::default(),
            report_from: (cfg.report_after_s * cfg.rate_hz).round() as u64,
            cfg: cfg.clone(),
        })
    }

    /// The plant (ground truth).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The controller (notch counts).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The detector (estimates).
    pub fn detector(&self) -> &Detector {
        &self.detector
    }

    /// The valve's guard (the trip, if one happened).
    pub fn guard(&self) -> &Guard {
        &self.guard
    }

    /// One loop cycle: what the plant process does, with the guard between the controller
    /// and the valve.
    #[inline]
    pub fn step(&mut self) -> CycleRecord {
        let k = self.cycle;
        let m = self.plant.sample();
        self.guard.measured(k, &m);
        let out = self.controller.step(
            k,
            &Feedback {
                displacement_m: m.displacement_m,
                acceleration_m_s2: m.acceleration_m_s2,
            },
        );
        let applied = self.guard.on_drive(
            k,
            out.drive,
            out.reference.a_m_s2,
            m.acceleration_m_s2,
            out.flags(),
        );
        let det = self
            .detector
            .step(
                k,
                &DetectorInput {
                    acceleration_m_s2: m.acceleration_m_s2,
                    reference_m_s2: out.reference.a_m_s2,
                    drive: applied,
                    test_level: out.test_level,
                },
            )
            .delayed(self.detector_delay_cycles);
        if let Some(set) = det.notch_set {
            // A rejected set is counted by the cascade; the loop goes on with the last good one.
            let _ = self.controller.propose_notches(&set);
        }
        if let Some(plan) = det.plan {
            self.controller.propose_excitation(&plan);
        }
        self.plant.step(applied);
        self.digest.push(out.drive);
        if k >= self.report_from {
            self.errors.push(out.tracking_error_m_s2);
        }
        self.cycle += 1;
        CycleRecord {
            cycle: k,
            measurements: m,
            output: out,
        }
    }

    /// Runs `cycles` cycles, handing every record to `observe`; stops early once a trip has
    /// brought the valve to zero.
    pub fn run(&mut self, cycles: u64, mut observe: impl FnMut(&CycleRecord)) {
        for _ in 0..cycles {
            let r = self.step();
            observe(&r);
            if self.guard.finished() {
                break;
            }
        }
    }

    /// The summary of the run so far.
    pub fn summary(&self) -> Summary {
        Summary {
            mode: "sim".into(),
            rate_hz: self.cfg.rate_hz,
            cycles: self.cycle,
            plant_model: format!("{:?}", self.cfg.plant.model),
            resonances_true_hz: self.plant.resonance_peaks_hz(self.cfg.truth_derivative()),
            resonances_natural_hz: self
                .plant
                .resonances()
                .as_slice()
                .iter()
                .map(|r| r.f_hz)
                .collect(),
            resonances_estimated_hz: self.detector.estimates_hz().collect(),
            resonances_found: self
                .detector
                .findings()
                .map(|f| f.name().to_owned())
                .collect(),
            resonances_searched_hz: self.detector.found().map(|(_, f)| f).collect(),
            notches_enabled: self.cfg.controller.notches_enabled,
            notch_sets_applied: self.controller.notches().applied(),
            notch_sets_rejected: self.controller.notches().rejected(),
            notch_rejections: shaketable_controller_process::NotchRejections::from_counts(
                self.controller.notches().rejected_by(),
            ),
            tracking_error_max_m_s2: self.errors.max_abs(),
            tracking_error_rms_m_s2: self.errors.rms(),
            deadline_misses: 0,
            safe_stop: self.controller.safe_stop(),
            plant_fault: self.plant.fault().map(|f| format!("{f:?}")),
            drive_digest: self.digest.hex(),
            loop_s: 0.0,
            trip: self.guard.tripped().cloned(),
            report_after_s: self.cfg.report_after_s,
            whole_run: self.guard.whole_run(),
            sine_control: self.controller.sine_control().map(|s| s.report()),
            level_ladder: self.controller.apc().and_then(|a| a.ladder_report()),
            pipeline: None,
        }
    }
}
