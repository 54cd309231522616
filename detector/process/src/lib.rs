//! The detector process: [`detector::Detector`] on the graph's ports.
//!
//! Its input is the plant's tap, one [`CycleRecord`] per cycle published once the drive is
//! in: the acceleration of Sensor(k), the reference of Drive(k) (the last one if Drive(k)
//! was late) and the drive the plant really applied over cycle k (held or ramped on a miss).
//! It publishes notch sets and excitation plans that take effect at the cycle they name, and
//! its status. Never in the loop's critical path: in real time the controller applies
//! whatever has arrived; in lockstep the controller waits for its status.

use detector::{Detector, DetectorConfig, DetectorInput};
use protocol::services::Role;
use protocol::{
    CycleRecord, DetectorStatus, ExcitationCommand, MAX_NOTCHES, NotchCommand, contents, flags,
};
pub use report::DetectorReport;
use runtime::clock::monotonic_ns;
use runtime::ports::{Bus, In, Out, PortError};
use runtime::process::{Flow, Process, RunContext};

pub mod report;
use runtime::rt::RtReport;
use runtime::wait::{Waited, Waiter};

/// The detector process.
#[derive(Debug)]
pub struct DetectorProcess {
    det: Detector,
    tap: In<CycleRecord>,
    notch: Out<NotchCommand>,
    excitation: Out<ExcitationCommand>,
    status: Out<DetectorStatus>,
    lockstep: bool,
    /// Lockstep's detector lead less one: how much later than they name the outputs apply.
    delay_cycles: u64,
    status_every: u64,
    /// What the last status announced: every set and plan effective through this cycle
    /// (less the delay) is out.
    known_through_cycle: u64,
    /// The horizon the controller has been told (lockstep publishes a status when it grows).
    announced_through: u64,
    inputs: Inputs,
    report: DetectorReport,
}

impl Process for DetectorProcess {
    const ROLE: Role = Role::Detector;
    type Args = ();
    type Report = DetectorReport;

    fn open(run: &RunContext, _: (), bus: &Bus) -> anyhow::Result<Self> {
        let cfg: DetectorConfig = run.section("detector")?;
        Ok(Self {
            det: Detector::new(&cfg, run.common.rate_hz)?,
            tap: bus.subscriber()?,
            notch: bus.publisher()?,
            excitation: bus.publisher()?,
            status: bus.publisher()?,
            lockstep: run.mode() == runtime::Mode::Lockstep,
            delay_cycles: run.pipeline.detector_delay_cycles(),
            status_every: u64::from(run.pipeline.status_every_cycles.max(1)),
            known_through_cycle: 0,
            announced_through: 0,
            inputs: Inputs::default(),
            report: DetectorReport::default(),
        })
    }

    /// The initial plan (and set, with `initial_notches`), and the first status (the plant
    /// starts cycle 0 on it).
    fn start(&mut self, waiter: &Waiter) -> anyhow::Result<()> {
        if let Some(set) = self.det.initial_notches() {
            self.notch.send(NotchCommand {
                publish_ns: monotonic_ns(),
                set,
                ..NotchCommand::default()
            })?;
            self.report.notch_sets_published += 1;
        }
        let plan = self.det.initial_plan();
        self.excitation.send(ExcitationCommand {
            publish_ns: monotonic_ns(),
            plan,
            ..ExcitationCommand::default()
        })?;
        self.report.plans_published += 1;
        if self.lockstep {
            self.horizon(0, waiter);
        }
        self.announced_through = self.known_through_cycle;
        self.publish_status(0, 0)?;
        Ok(())
    }

    fn cycle(&mut self, waiter: &Waiter) -> anyhow::Result<Flow> {
        let (tap, inputs, gaps) = (&self.tap, &mut self.inputs, &mut self.report.gaps);
        let got = waiter.until(None, || {
            Ok::<_, PortError>(tap.next()?.map(|r| inputs.take(&r, gaps)))
        })?;
        let step = match got {
            Waited::Got(s) => s,
            Waited::Timeout | Waited::Stop => return Ok(Flow::Done),
        };
        let Some((k, x, drive_ns)) = step.input else {
            return Ok(if step.stop {
                Flow::Done
            } else {
                Flow::Continue
            });
        };
        let out = self.det.step(k, &x).delayed(self.delay_cycles);
        let emitted = out.notch_set.is_some() || out.plan.is_some();
        if let Some(set) = out.notch_set {
            self.notch.send(NotchCommand {
                cycle: k,
                publish_ns: monotonic_ns(),
                drive_publish_ns: drive_ns,
                set,
            })?;
            self.report.notch_sets_published += 1;
        }
        if let Some(plan) = out.plan {
            self.excitation.send(ExcitationCommand {
                cycle: k,
                publish_ns: monotonic_ns(),
                drive_publish_ns: drive_ns,
                plan,
            })?;
            self.report.plans_published += 1;
        }
        self.report.cycles += 1;
        if self.lockstep {
            self.horizon(k + 1, waiter);
        }
        // Lockstep: the controller waits for this before it passes the horizon.
        let announce = self.lockstep && self.known_through_cycle > self.announced_through;
        if announce || emitted || (k + 1).is_multiple_of(self.status_every) {
            self.announced_through = self.known_through_cycle;
            self.publish_status(k + 1, drive_ns)?;
        }
        Ok(if step.stop {
            Flow::Done
        } else {
            Flow::Continue
        })
    }

    /// A last status flagged STOP: the recorder then knows nothing more comes from here.
    fn stop(&mut self) -> anyhow::Result<()> {
        self.publish_status_flagged(self.report.cycles, 0, flags::STOP)?;
        Ok(())
    }

    fn report(self, rt: RtReport) -> DetectorReport {
        for (t, f) in self.det.trackers().iter().zip(self.det.findings()) {
            if f == detector::tracker::Finding::Nothing {
                let (lo, hi) = t.search_band_hz();
                tracing::warn!(
                    "detector: a tracker found no resonance in {lo:.1}-{hi:.1} Hz (estimate \
                     {:.2} Hz): no notch was published for it",
                    t.estimate_hz()
                );
            }
        }
        let report = DetectorReport {
            resonances_estimated_hz: self.det.estimates_hz().collect(),
            resonances_found: self.det.findings().map(|f| f.name().to_owned()).collect(),
            resonances_searched_hz: self.det.found().map(|(_, f)| f).collect(),
            rt,
            ..self.report
        };
        tracing::info!(
            cycles = report.cycles,
            sets = report.notch_sets_published,
            estimates = ?report.resonances_estimated_hz,
            "detector: done"
        );
        report
    }
}

impl DetectorProcess {
    /// Lockstep, before cycle `next_cycle`: the controller runs up to the silent horizon
    /// (plus the lead's delay) without waiting for this process; with `park` it sleeps until
    /// the samples of that stretch are in, then takes them in one go.
    fn horizon(&mut self, next_cycle: u64, waiter: &Waiter) {
        let silent = self.det.silent_cycles(next_cycle);
        self.known_through_cycle = next_cycle + silent;
        let samples = 1 + silent + self.delay_cycles;
        waiter.set_park_batch(u32::try_from(samples).unwrap_or(u32::MAX));
    }

    fn publish_status(&self, next_cycle: u64, drive_publish_ns: u64) -> Result<(), PortError> {
        self.publish_status_flagged(next_cycle, drive_publish_ns, 0)
    }

    fn publish_status_flagged(
        &self,
        next_cycle: u64,
        drive_publish_ns: u64,
        flags: u32,
    ) -> Result<(), PortError> {
        let r = &self.report;
        let mut s = DetectorStatus {
            next_cycle,
            publish_ns: monotonic_ns(),
            drive_publish_ns,
            gaps: r.gaps,
            notch_sets: r.notch_sets_published,
            plans: r.plans_published,
            flags,
            known_through_cycle: self.known_through_cycle.max(next_cycle),
            ..DetectorStatus::default()
        };
        // By notch section: a section with no tracker (one released) reads NaN.
        let count = self.det.section_count().min(MAX_NOTCHES);
        s.estimate_hz[..count].fill(f64::NAN);
        s.centre_hz[..count].fill(f64::NAN);
        for (i, (slot, t)) in self.det.slotted().enumerate() {
            if slot >= count {
                continue;
            }
            s.confidence[slot] = self.det.confidence(i);
            s.estimate_hz[slot] = t.estimate_hz();
            s.centre_hz[slot] = t.centre_hz();
            s.amplitude[slot] = t.amplitude();
        }
        // A mode a scout found and holds: its estimate, and the scout's tones.
        for (slot, sc) in self.det.holding().filter(|(slot, _)| *slot < count) {
            s.estimate_hz[slot] = sc.held_hz().unwrap_or(f64::NAN);
            s.confidence[slot] = if self.det.tones_running() { 1.0 } else { 0.0 };
            s.centre_hz[slot] = sc.tracker.centre_hz();
            s.amplitude[slot] = sc.tracker.amplitude();
        }
        // A tracker that found no resonance in its band: its bit in the flags.
        for ((slot, _), f) in self.det.slotted().zip(self.det.findings()) {
            if f == detector::tracker::Finding::Nothing && slot < MAX_NOTCHES {
                s.flags |= flags::NO_RESONANCE_0 << slot;
            }
        }
        s.count = count as u32;
        self.status.send(s)
    }
}

/// What one tap gave: the input for cycle k (with the Drive's publish time), and whether
/// the stream ended.
#[derive(Debug)]
pub struct Step {
    /// Cycle k, the detector's input for it, and Drive(k)'s publish time (ns).
    pub input: Option<(u64, DetectorInput, u64)>,
    /// The stream ended.
    pub stop: bool,
}

/// Turns taps into the detector's inputs, keeping the last reference for a cycle whose
/// drive was late, and counting the cycles missing from the stream. Public so that a replay
/// feeds the detector exactly as the process did.
#[derive(Debug, Default)]
pub struct Inputs {
    next: Option<u64>,
    reference_m_s2: f64,
    test_level: bool,
    drive_ns: u64,
}

impl Inputs {
    /// The input a tap gives (none for a drive-only tap or the stop); `gaps` counts the
    /// cycles missing before it.
    pub fn take(&mut self, r: &CycleRecord, gaps: &mut u64) -> Step {
        let stop = r.flags & flags::STOP != 0;
        if stop || r.contents & contents::SENSOR == 0 {
            // The end, or a late drive forwarded for the recording.
            return Step { input: None, stop };
        }
        if let Some(n) = self.next {
            *gaps += r.cycle.saturating_sub(n);
        }
        self.next = Some(r.cycle + 1);
        if r.contents & contents::DRIVE != 0 {
            self.reference_m_s2 = r.drive.reference_m_s2;
            self.test_level = r.drive.flags & flags::TEST_LEVEL != 0;
            self.drive_ns = r.drive.publish_ns;
        }
        let x = DetectorInput {
            acceleration_m_s2: r.sensor.acceleration_m_s2,
            reference_m_s2: self.reference_m_s2,
            drive: r.applied_drive,
            test_level: self.test_level,
        };
        Step {
            input: Some((r.cycle, x, self.drive_ns)),
            stop: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{Drive, Sensor};

    fn tap(k: u64, with_drive: bool) -> CycleRecord {
        CycleRecord {
            cycle: k,
            contents: contents::SENSOR | if with_drive { contents::DRIVE } else { 0 },
            applied_drive: 0.1 * k as f64,
            sensor: Sensor {
                acceleration_m_s2: k as f64,
                ..Sensor::default()
            },
            drive: Drive {
                reference_m_s2: 10.0 + k as f64,
                publish_ns: 100 + k,
                ..Drive::default()
            },
            ..CycleRecord::default()
        }
    }

    #[test]
    fn a_late_drive_keeps_the_last_reference_and_gaps_are_counted() {
        let (mut i, mut gaps) = (Inputs::default(), 0);
        let a = i.take(&tap(0, true), &mut gaps).input.unwrap();
        assert_eq!(
            (a.0, a.1.reference_m_s2, a.1.drive, a.2),
            (0, 10.0, 0.0, 100)
        );
        // Cycle 1's drive missed its deadline: the reference of cycle 0, the applied drive.
        let b = i.take(&tap(1, false), &mut gaps).input.unwrap();
        assert_eq!(
            (b.1.reference_m_s2, b.1.drive, b.1.acceleration_m_s2),
            (10.0, 0.1, 1.0)
        );
        // Cycles 2 and 3 never came.
        i.take(&tap(4, true), &mut gaps);
        assert_eq!(gaps, 2);
        // A drive-only tap (a late drive for the recording) is no input.
        let late = CycleRecord {
            contents: contents::DRIVE,
            ..tap(1, true)
        };
        assert!(i.take(&late, &mut gaps).input.is_none());
        let stop = CycleRecord {
            flags: flags::STOP,
            ..tap(5, false)
        };
        assert!(i.take(&stop, &mut gaps).stop);
    }
}
