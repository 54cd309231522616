//! `detector`: the resonance detector process.
//!
//! Cycle k's input is the plant's own account: the acceleration of Sensor(k) and the drive
//! the plant really applied over cycle k, which Sensor(k + 1) carries (held or ramped on a
//! deadline miss). The reference a_r(k) comes from Drive(k) (the last one if Drive(k) is
//! late). So cycle k is processed when Sensor(k + 1) arrives. It publishes notch sets and
//! excitation plans that take effect at the cycle they name, plus its status. Never in the
//! loop's critical path in real-time mode: the controller applies whatever has arrived.

use clap::Parser;
use protocol::services::{Role, Topic};
use protocol::{
    DetectorStatus, Drive, ExcitationCommand, MAX_NOTCHES, NotchCommand, Sensor, flags,
};
use runtime::child::{self, ChildArgs};
use runtime::clock::monotonic_ns;
use runtime::ports::{self, Bus, Pub, Sub};
use runtime::report::DetectorReport;
use runtime::wait::{self, Waited, Waiter, Wakers};
use runtime::{Mode, PipelineConfig, WaitStrategy, config, rt};
use shaketable_detector::{Detector, DetectorConfig, DetectorInput};

#[derive(Debug, Parser)]
#[command(
    version,
    about = "shaketable detector process (started by `shaketable run`)"
)]
struct Args {
    #[command(flatten)]
    child: ChildArgs,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    child::exit("detector", run(&args))
}

/// The detector's publishers.
struct Ports {
    notch: Pub<NotchCommand>,
    excitation: Pub<ExcitationCommand>,
    status: Pub<DetectorStatus>,
    wakers: Wakers,
}

fn run(args: &Args) -> anyhow::Result<()> {
    let text = child::start(&args.child)?;
    let common = config::common(&text)?;
    let pipeline: PipelineConfig = config::section(&text, "pipeline")?;
    let cfg: DetectorConfig = config::section(&text, "detector")?;
    let mut det = Detector::new(&cfg, common.rate_hz)?;
    let me = pipeline.process(Role::Detector);
    let strategy = me.wait_for(pipeline.mode);
    let rt = rt::apply("detector", me, pipeline.mode);

    let bus = Bus::new(&args.child.run_id, Role::Detector)?;
    let drive_svc = bus.topic::<Drive>(Topic::Drive)?;
    let notch_svc = bus.topic::<NotchCommand>(Topic::Notch)?;
    let excitation_svc = bus.topic::<ExcitationCommand>(Topic::Excitation)?;
    let status_svc = bus.topic::<DetectorStatus>(Topic::Status)?;
    let sensor_svc = bus.topic::<Sensor>(Topic::Sensor)?;
    // Real time only (lockstep takes everything from Drive: no queue to fill).
    let sensors = match pipeline.mode {
        Mode::Realtime => Some(ports::subscriber(&sensor_svc, 4096)?),
        Mode::Lockstep => None,
    };
    let drives = ports::subscriber(&drive_svc, 4096)?;
    let mut p = Ports {
        notch: ports::publisher(&notch_svc)?,
        excitation: ports::publisher(&excitation_svc)?,
        status: ports::publisher(&status_svc)?,
        wakers: Wakers::default(),
    };
    for peer in [Role::Controller, Role::Recorder] {
        let on = peer != Role::Recorder || pipeline.record;
        if on && pipeline.process(peer).wait_for(pipeline.mode) == WaitStrategy::Event {
            p.wakers.push(ports::notifier(&bus.wake(peer)?)?);
        }
    }
    let wake = bus.wake(Role::Detector)?;
    let listener = ports::listener(&wake)?;
    let waitset = wait::waitset()?;
    let _guard = wait::attach(&waitset, &listener, strategy)?;
    let waiter = Waiter::new(strategy, &waitset, &listener);

    // The controller must hear the initial plan, the plant the first status.
    let record = usize::from(pipeline.record);
    wait::connect(
        pipeline.connect_timeout_s,
        "detector: controller, plant and recorder",
        || {
            let (_, plan_readers) = ports::counts(&excitation_svc);
            let (_, status_readers) = ports::counts(&status_svc);
            let (controllers, _) = ports::counts(&drive_svc);
            let (plants, _) = ports::counts(&sensor_svc);
            Ok(plan_readers > record
                && status_readers >= 2 + record
                && controllers >= 1
                && plants >= 1)
        },
    )?;
    let mut report = DetectorReport {
        rt,
        ..DetectorReport::default()
    };
    let plan = det.initial_plan();
    ports::send(
        &p.excitation,
        ExcitationCommand {
            publish_ns: monotonic_ns(),
            plan,
            ..ExcitationCommand::default()
        },
    )?;
    report.plans_published += 1;
    publish_status(&p, &det, 0, 0, &report)?;

    let lockstep = pipeline.mode == Mode::Lockstep;
    let every = u64::from(pipeline.status_every_cycles.max(1));
    let mut input = Inputs::default();
    loop {
        // Lockstep: Drive(k) is the applied drive (no misses), and taking it at once keeps
        // the detector beside the plant's step instead of after it. Real time: the plant's
        // own account, from Sensor(k + 1).
        let got = waiter.until(None, || {
            if lockstep {
                Ok(ports::next(&drives)?.map(Step::from_drive))
            } else {
                let Some(sensors) = &sensors else {
                    return Ok(None);
                };
                ports::next(sensors)?
                    .map(|s| input.cycle(s, &drives, &mut report))
                    .transpose()
            }
        })?;
        let step = match got {
            Waited::Got(Step {
                input: None,
                stop: true,
                ..
            }) => break,
            Waited::Got(Step { input: None, .. }) => continue,
            Waited::Got(s) => s,
            Waited::Timeout | Waited::Stop => break,
        };
        let Some((k, x, drive_ns)) = step.input else {
            continue;
        };
        let out = det.step(k, &x);
        let emitted = out.notch_set.is_some() || out.plan.is_some();
        if let Some(set) = out.notch_set {
            let c = NotchCommand {
                cycle: k,
                publish_ns: monotonic_ns(),
                drive_publish_ns: drive_ns,
                set,
            };
            ports::send(&p.notch, c)?;
            report.notch_sets_published += 1;
        }
        if let Some(plan) = out.plan {
            let c = ExcitationCommand {
                cycle: k,
                publish_ns: monotonic_ns(),
                drive_publish_ns: drive_ns,
                plan,
            };
            ports::send(&p.excitation, c)?;
            report.plans_published += 1;
        }
        report.cycles += 1;
        // Lockstep: the controller waits for this before cycle k + 1.
        if lockstep || emitted || (k + 1).is_multiple_of(every) {
            publish_status(&p, &det, k + 1, drive_ns, &report)?;
        }
        if step.stop {
            break;
        }
    }
    report.resonances_estimated_hz = det.estimates_hz().collect();
    tracing::info!(
        cycles = report.cycles,
        sets = report.notch_sets_published,
        estimates = ?report.resonances_estimated_hz,
        "detector: done"
    );
    if let Some(path) = &args.child.report {
        runtime::report::write(path, &report)?;
    }
    Ok(())
}

fn publish_status(
    p: &Ports,
    det: &Detector,
    next_cycle: u64,
    drive_publish_ns: u64,
    report: &DetectorReport,
) -> anyhow::Result<()> {
    let mut s = DetectorStatus {
        next_cycle,
        publish_ns: monotonic_ns(),
        drive_publish_ns,
        gaps: report.gaps,
        notch_sets: report.notch_sets_published,
        plans: report.plans_published,
        ..DetectorStatus::default()
    };
    for (i, t) in det.trackers().iter().take(MAX_NOTCHES).enumerate() {
        s.estimate_hz[i] = t.estimate_hz();
        s.centre_hz[i] = t.centre_hz();
        s.amplitude[i] = t.amplitude();
        s.count = i as u32 + 1;
    }
    ports::send(&p.status, s)?;
    p.wakers.wake();
    Ok(())
}

/// What one message gave: an input for cycle k (with the Drive's publish time), and
/// whether the stream ended.
struct Step {
    input: Option<(u64, DetectorInput, u64)>,
    stop: bool,
}

impl Step {
    fn from_drive(d: Drive) -> Self {
        if d.flags & flags::STOP != 0 {
            return Self {
                input: None,
                stop: true,
            };
        }
        let x = DetectorInput {
            acceleration_m_s2: d.acceleration_m_s2,
            reference_m_s2: d.reference_m_s2,
            drive: d.drive,
        };
        Self {
            input: Some((d.cycle, x, d.publish_ns)),
            stop: false,
        }
    }
}

/// Pairs the streams into the detector's input of one cycle.
#[derive(Default)]
struct Inputs {
    previous: Option<Sensor>,
    pending: Option<Drive>,
    reference_m_s2: f64,
    drive_ns: u64,
}

impl Inputs {
    /// With Sensor(k + 1) in hand: cycle k's input (None for the first sample or after a
    /// gap in the sensor stream, which is counted).
    fn cycle(
        &mut self,
        s: Sensor,
        drives: &Sub<Drive>,
        report: &mut DetectorReport,
    ) -> anyhow::Result<Step> {
        let stop = s.flags & flags::STOP != 0;
        let none = Step { input: None, stop };
        let Some(a) = self.previous.replace(s) else {
            return Ok(none);
        };
        if s.cycle != a.cycle + 1 {
            report.gaps += s.cycle.saturating_sub(a.cycle + 1);
            return Ok(none);
        }
        let k = a.cycle;
        // Drive(k) for the reference; keep a later drive for the next cycle.
        loop {
            let Some(d) = self
                .pending
                .take()
                .map_or_else(|| ports::next(drives), |d| Ok(Some(d)))?
            else {
                break;
            };
            if d.cycle > k || d.flags & flags::STOP != 0 {
                self.pending = Some(d);
                break;
            }
            if d.cycle == k {
                self.reference_m_s2 = d.reference_m_s2;
                self.drive_ns = d.publish_ns;
            }
        }
        let input = DetectorInput {
            acceleration_m_s2: a.acceleration_m_s2,
            reference_m_s2: self.reference_m_s2,
            drive: s.applied_drive,
        };
        Ok(Step {
            input: Some((k, input, self.drive_ns)),
            stop,
        })
    }
}
