//! The controller process: [`controller::Controller`] on the graph's ports.
//!
//! Waits for Sensor(k), applies every coefficient set and excitation plan the detector has
//! published (each takes effect at the cycle it names), computes Drive(k) and publishes it.
//! Real time never waits for the detector; lockstep waits until the detector has finished
//! cycle k − L (L = `pipeline.lockstep_detector_lead_cycles`; its outputs from a cycle j
//! take effect at j + L, in `shaketable sim` alike), or until the detector's silent horizon
//! (the cycles from which it cannot publish, `DetectorStatus::known_through_cycle`) covers
//! k, which makes the run equal `sim` bit for bit while the detector runs behind.

use controller::{Controller, ControllerConfig, Feedback};
use protocol::services::Role;
use protocol::{DetectorStatus, Drive, ExcitationCommand, NotchCommand, Sensor, flags};
pub use report::{ApcReport, ControllerReport, NotchRejections};
use runtime::clock::monotonic_ns;
use runtime::ports::{Bus, In, Out, PortError};
use runtime::process::{Flow, Process, RunContext};

pub mod report;
use runtime::rt::RtReport;
use runtime::stats::{DriveDigest, ErrorStats};
use runtime::wait::{Waited, Waiter};

/// The longest gap of lost samples the controller steps through, cycles (0.1 s at 10 kHz,
/// `safety.drive_stale_s`: a longer stall has tripped the run).
pub const MAX_GAP_CYCLES: u64 = 1_000;

/// The controller process.
#[derive(Debug)]
pub struct ControllerProcess {
    ctl: Controller,
    sensor: In<Sensor>,
    drive: Out<Drive>,
    notch: In<NotchCommand>,
    excitation: In<ExcitationCommand>,
    /// The detector's progress (lockstep only).
    status: Option<In<DetectorStatus>>,
    /// The detector's last word: every set and plan effective through this cycle (less the
    /// lead's delay) is in the queues (`DetectorStatus::known_through_cycle`).
    detector_known_through: u64,
    /// Lockstep's detector lead less one: cycle k waits until the detector has taken cycle
    /// k − lead (its sets for k are then in).
    detector_delay_cycles: u64,
    /// Runs of the plant's deadline misses.
    plant_misses: MissRun,
    /// Real time: the last cycle the controller stepped, and its feedback.
    stepped: Option<(u64, Feedback)>,
    /// A sensor sample younger than this (half a period) is the newest there is, ns.
    fresh_ns: u64,
    report_from: u64,
    digest: DriveDigest,
    errors: ErrorStats,
    report: ControllerReport,
}

impl Process for ControllerProcess {
    const ROLE: Role = Role::Controller;
    type Args = ();
    type Report = ControllerReport;

    fn open(run: &RunContext, _: (), bus: &Bus) -> anyhow::Result<Self> {
        let cfg: ControllerConfig = run.section("controller")?;
        let history =
            controller::reference::load_history(&cfg.reference).map_err(anyhow::Error::msg)?;
        let rate_hz = run.common.rate_hz;
        Ok(Self {
            ctl: Controller::new(&cfg, 1.0 / rate_hz, history)?,
            sensor: bus.subscriber()?,
            drive: bus.publisher()?,
            notch: bus.subscriber()?,
            excitation: bus.subscriber()?,
            status: match bus
                .graph()
                .subscription(protocol::services::Topic::Status, Role::Controller)
            {
                Some(_) => Some(bus.subscriber()?),
                None => None,
            },
            detector_known_through: 0,
            detector_delay_cycles: run.pipeline.lockstep_detector_delay_cycles(),
            plant_misses: MissRun::default(),
            stepped: None,
            fresh_ns: (0.5e9 / rate_hz) as u64,
            report_from: (run.common.report_after_s * rate_hz).round() as u64,
            digest: DriveDigest::default(),
            errors: ErrorStats::default(),
            report: ControllerReport::default(),
        })
    }

    fn cycle(&mut self, waiter: &Waiter) -> anyhow::Result<Flow> {
        // The Drive sample is taken while waiting, not between the sensor and the send.
        let slot = self.drive.loan()?;
        let lockstep = self.status.is_some();
        let sensor = &self.sensor;
        let got = waiter.until(None, || sensor.next())?;
        let Waited::Got(s) = got else {
            return Ok(Flow::Done);
        };
        let s = if lockstep { s } else { self.catch_up(s)? };
        let receive_ns = monotonic_ns();
        if s.flags & flags::STOP != 0 {
            let stop = Drive {
                cycle: s.cycle,
                publish_ns: monotonic_ns(),
                flags: flags::STOP,
                ..Drive::default()
            };
            self.drive.send_loaned(slot, stop)?;
            return Ok(Flow::Done);
        }
        let k = s.cycle;
        if let Some(status) = &self.status {
            // Everything that takes effect by cycle k is in the queues once the detector's
            // horizon (where it cannot publish), moved on by the lead's delay, reaches k.
            let (known, delay) = (&mut self.detector_known_through, self.detector_delay_cycles);
            let got = waiter.until(None, || {
                if *known + delay < k
                    && let Some(st) = status.latest()?
                {
                    *known = st.known_through_cycle;
                }
                Ok::<_, PortError>((*known + delay >= k).then_some(()))
            })?;
            if got != Waited::Got(()) {
                return Ok(Flow::Done);
            }
            self.apply_detector_output(k)?;
        }
        let out = self.step_on(&s);
        let d = Drive {
            cycle: k,
            publish_ns: monotonic_ns(),
            sensor_publish_ns: s.publish_ns,
            receive_ns,
            flags: out.flags(),
            notch_sequence: self.ctl.notches().active().sequence as u32,
            drive: out.drive,
            reference_m_s2: out.reference.a_m_s2,
            reference_velocity_m_s: out.reference.v_m_s,
            reference_displacement_m: out.reference.d_m,
            tracking_error_m_s2: out.tracking_error_m_s2,
            excitation: out.excitation,
            tvc: out.tvc,
            acceleration_m_s2: s.acceleration_m_s2,
        };
        self.drive.send_loaned(slot, d)?;
        if !lockstep {
            // Real time: what the detector sent is taken in once the drive is out, off the
            // loop's critical path; a set for cycle k + 1 still applies at k + 1.
            self.apply_detector_output(k + 1)?;
        }
        self.digest.push(out.drive);
        if k >= self.report_from {
            self.errors.push(out.tracking_error_m_s2);
        }
        self.report.cycles += 1;
        Ok(Flow::Continue)
    }

    fn report(self, rt: RtReport) -> ControllerReport {
        let n = self.ctl.notches();
        let report = ControllerReport {
            drive_digest: self.digest.hex(),
            notch_sets_applied: n.applied(),
            notch_sets_rejected: n.rejected(),
            notch_rejections: NotchRejections::from_counts(n.rejected_by()),
            tracking_error_max_m_s2: self.errors.max_abs(),
            tracking_error_rms_m_s2: self.errors.rms(),
            safe_stop: self.ctl.safe_stop(),
            apc: self
                .ctl
                .apc()
                .map_or_else(ApcReport::default, |a| ApcReport {
                    updates: a.updates(),
                    predicted: a.predicted_updates(),
                    skipped: a.skipped_updates(),
                }),
            sine_control: self.ctl.sine_control().map(|s| s.report()),
            level_ladder: self.ctl.apc().and_then(|a| a.ladder_report()),
            rt,
            ..self.report
        };
        if let Some(l) = &report.level_ladder
            && l.test_level_at_s.is_none()
        {
            tracing::warn!("controller: the level ladder {}", l.render());
        }
        if let Some(sc) = &report.sine_control
            && (sc.drive_limited.s > 0.0 || sc.abort_cycle.is_some())
        {
            tracing::warn!(report = ?sc, "controller: the sweep was drive-limited or aborted");
        }
        if report.notch_sets_rejected > 0 {
            tracing::warn!(
                rejected = report.notch_sets_rejected,
                reasons = ?report.notch_rejections,
                "controller: refused notch sets from the detector; the last good set stayed"
            );
        }
        tracing::info!(cycles = report.cycles, digest = %report.drive_digest, "controller: done");
        report
    }
}

impl ControllerProcess {
    /// Real time: the newest sensor sample, from `first`. A controller that was stalled
    /// (this VM stops a process for up to 5 ms) finds older samples queued, whose drives are
    /// late whatever they are: it steps through each of them without publishing (counted in
    /// `sensors_skipped`), so that its filters, its TVC and APC move one cycle per cycle
    /// and see the feedback of every cycle. Skipping to the newest instead jumped the
    /// reference's phase by the stall inside the input filter and the notches (40 cycles
    /// of a 40 Hz sine are a sixth of its period) and rang the table's mode. A sample
    /// published less than `fresh_ns` ago is the newest (the plant publishes once a period).
    /// Cycles whose samples the queue no longer holds (a stall past its room) are stepped
    /// with the feedback last seen, up to [`MAX_GAP_CYCLES`].
    fn catch_up(&mut self, first: Sensor) -> Result<Sensor, PortError> {
        let mut s = first;
        loop {
            if s.flags & flags::STOP != 0 {
                return Ok(s);
            }
            self.step_through_gap(s.cycle);
            if monotonic_ns().saturating_sub(s.publish_ns) < self.fresh_ns {
                return Ok(s);
            }
            let Some(next) = self.sensor.next()? else {
                return Ok(s);
            };
            if next.flags & flags::STOP == 0 {
                // Nothing the detector sent is taken in here: see `apply_detector_output`.
                let _late = self.step_on(&s);
                self.report.sensors_skipped += 1;
            }
            s = next;
        }
    }

    /// One cycle on sample `s`: the plant's misses noted, the controller stepped, the cycle
    /// and its feedback kept for a gap after it.
    fn step_on(&mut self, s: &Sensor) -> controller::ControlOutput {
        self.note_plant_misses(s.cycle, s.deadline_misses);
        let fb = Feedback::from(s);
        self.stepped = Some((s.cycle, fb));
        self.ctl.step(s.cycle, &fb)
    }

    /// Steps the controller through the cycles before `k` it has no sample of, with the
    /// feedback last seen (none before the first sample; a gap past [`MAX_GAP_CYCLES`] is
    /// jumped, as a stall that long has tripped the run).
    fn step_through_gap(&mut self, k: u64) {
        let Some((last, fb)) = self.stepped else {
            return;
        };
        let gap = k.saturating_sub(last + 1);
        if gap == 0 || gap > MAX_GAP_CYCLES {
            return;
        }
        for j in last + 1..k {
            let _late = self.ctl.step(j, &fb);
        }
        self.report.sensors_lost += gap;
        self.stepped = Some((k - 1, fb));
    }

    /// Tells APC about a run of held drives (see [`MissRun`]).
    fn note_plant_misses(&mut self, k: u64, misses: u64) {
        if self.plant_misses.held(misses) {
            self.ctl.drives_held(k);
        }
    }

    /// Proposes every plan and set that arrived, in order (each applies at its own cycle, or
    /// at k if that has passed). Real time takes them in only after a published drive (never
    /// during a catch-up or before the first drive), lockstep before each cycle: either way
    /// at a cycle the recording names, so that `replay verify` knows where each one that
    /// came late switched in (the drive after the last published one), bit for bit.
    fn apply_detector_output(&mut self, k: u64) -> Result<(), PortError> {
        while let Some(c) = self.excitation.next()? {
            self.ctl.propose_excitation(&c.plan);
        }
        while let Some(c) = self.notch.next()? {
            if c.set.effective_cycle < k {
                self.report.notch_sets_late += 1;
            }
            // A rejected set is counted by the cascade; the last good set stays.
            let _ = self.ctl.propose_notches(&c.set);
        }
        Ok(())
    }
}

/// A run of [`MissRun::MISS_RUN`] or more plant deadline misses (drives held for that many
/// cycles) is a disturbance APC must not fit; a lone miss holds one drive for one cycle and
/// is not. Fed each sample's `deadline_misses`, in the order the controller took them (a
/// replay feeds it the recorded ones).
#[derive(Debug, Clone, Copy, Default)]
pub struct MissRun {
    /// The count in the last sample.
    last: u64,
    /// Samples in a row in which it rose.
    run: u64,
}

impl MissRun {
    /// Samples in a row with a new miss that make a run.
    pub const MISS_RUN: u64 = 3;

    /// Takes a sample's miss count; whether the drives are now held for a run.
    pub fn held(&mut self, misses: u64) -> bool {
        self.run = if misses > self.last { self.run + 1 } else { 0 };
        self.last = misses;
        self.run >= Self::MISS_RUN
    }
}
