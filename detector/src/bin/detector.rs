//! `detector`: the resonance detector process.
//!
//! Takes every Drive(k) (which carries the sensor's acceleration and the reference it
//! answers), runs the trackers, and publishes notch sets and excitation plans that take
//! effect at the cycle they name, plus its status. Never in the loop's critical path in
//! real-time mode: the controller applies whatever has arrived.

use clap::Parser;
use protocol::services::{Role, Topic};
use protocol::{DetectorStatus, Drive, ExcitationCommand, MAX_NOTCHES, NotchCommand, flags};
use runtime::child::{self, ChildArgs};
use runtime::clock::monotonic_ns;
use runtime::ports::{self, Bus, Pub};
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
            Ok(plan_readers > record && status_readers >= 2 + record && controllers >= 1)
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
    let mut expected = 0u64;
    loop {
        let d = match waiter.until(None, || ports::next(&drives))? {
            Waited::Got(d) => d,
            Waited::Timeout | Waited::Stop => break,
        };
        if d.flags & flags::STOP != 0 {
            break;
        }
        let k = d.cycle;
        report.gaps += k.saturating_sub(expected);
        expected = k + 1;
        let out = det.step(
            k,
            &DetectorInput {
                acceleration_m_s2: d.acceleration_m_s2,
                reference_m_s2: d.reference_m_s2,
                drive: d.drive,
            },
        );
        let emitted = out.notch_set.is_some() || out.plan.is_some();
        if let Some(set) = out.notch_set {
            let c = NotchCommand {
                cycle: k,
                publish_ns: monotonic_ns(),
                drive_publish_ns: d.publish_ns,
                set,
            };
            ports::send(&p.notch, c)?;
            report.notch_sets_published += 1;
        }
        if let Some(plan) = out.plan {
            let c = ExcitationCommand {
                cycle: k,
                publish_ns: monotonic_ns(),
                drive_publish_ns: d.publish_ns,
                plan,
            };
            ports::send(&p.excitation, c)?;
            report.plans_published += 1;
        }
        report.cycles += 1;
        // Lockstep: the controller waits for this before cycle k + 1.
        if lockstep || emitted || (k + 1).is_multiple_of(every) {
            publish_status(&p, &det, k + 1, d.publish_ns, &report)?;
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
