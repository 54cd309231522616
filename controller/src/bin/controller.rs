//! `controller`: the TVC controller process with the notch cascade.
//!
//! Waits for Sensor(k), applies every coefficient set and excitation plan the detector has
//! published (each takes effect at the cycle it names), computes Drive(k) and publishes it.
//! Real-time mode never waits for the detector; lockstep mode waits until the detector has
//! finished cycle k − 1, which makes the run equal `shaketable sim` bit for bit.

use clap::Parser;
use protocol::services::{Role, Topic};
use protocol::{DetectorStatus, Drive, ExcitationCommand, NotchCommand, Sensor, flags};
use runtime::child::{self, ChildArgs};
use runtime::clock::monotonic_ns;
use runtime::ports::{self, Bus, Pub, Sub};
use runtime::report::ControllerReport;
use runtime::stats::{DriveDigest, ErrorStats};
use runtime::wait::{self, Waited, Waiter, Wakers};
use runtime::{Mode, PipelineConfig, WaitStrategy, config, rt};
use shaketable_controller::{Controller, ControllerConfig, Feedback};

#[derive(Debug, Parser)]
#[command(
    version,
    about = "shaketable controller process (started by `shaketable run`)"
)]
struct Args {
    #[command(flatten)]
    child: ChildArgs,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    child::exit("controller", run(&args))
}

/// The controller's ports.
struct Ports {
    sensor: Sub<Sensor>,
    drive: Pub<Drive>,
    notch: Sub<NotchCommand>,
    excitation: Sub<ExcitationCommand>,
    status: Sub<DetectorStatus>,
    wakers: Wakers,
}

/// The loop's running totals.
#[derive(Default)]
struct Totals {
    digest: DriveDigest,
    errors: ErrorStats,
    report: ControllerReport,
    detector_next_cycle: u64,
}

fn run(args: &Args) -> anyhow::Result<()> {
    let text = child::start(&args.child)?;
    let common = config::common(&text)?;
    let pipeline: PipelineConfig = config::section(&text, "pipeline")?;
    let cfg: ControllerConfig = config::section(&text, "controller")?;
    let history = shaketable_controller::reference::load_history(&cfg.reference)
        .map_err(anyhow::Error::msg)?;
    let mut ctl = Controller::new(&cfg, 1.0 / common.rate_hz, history)?;
    let me = pipeline.process(Role::Controller);
    let strategy = me.wait_for(pipeline.mode);
    let rt = rt::apply("controller", me, pipeline.mode);

    let bus = Bus::new(&args.child.run_id, Role::Controller)?;
    let sensor_svc = bus.topic::<Sensor>(Topic::Sensor)?;
    let drive_svc = bus.topic::<Drive>(Topic::Drive)?;
    let notch_svc = bus.topic::<NotchCommand>(Topic::Notch)?;
    let excitation_svc = bus.topic::<ExcitationCommand>(Topic::Excitation)?;
    let status_svc = bus.topic::<DetectorStatus>(Topic::Status)?;
    let mut p = Ports {
        sensor: ports::subscriber(&sensor_svc, 16)?,
        drive: ports::publisher(&drive_svc)?,
        notch: ports::subscriber(&notch_svc, 16)?,
        excitation: ports::subscriber(&excitation_svc, 16)?,
        status: ports::subscriber(&status_svc, 16)?,
        wakers: Wakers::default(),
    };
    for peer in [Role::Plant, Role::Detector, Role::Recorder] {
        let on = peer != Role::Recorder || pipeline.record;
        if on && pipeline.process(peer).wait_for(pipeline.mode) == WaitStrategy::Event {
            p.wakers.push(ports::notifier(&bus.wake(peer)?)?);
        }
    }
    let wake = bus.wake(Role::Controller)?;
    let listener = ports::listener(&wake)?;
    let waitset = wait::waitset()?;
    let _guard = wait::attach(&waitset, &listener, strategy)?;
    let waiter = Waiter::new(strategy, &waitset, &listener);

    let drive_readers = 2 + usize::from(pipeline.record);
    wait::connect(
        pipeline.connect_timeout_s,
        "controller: plant, detector and recorder",
        || {
            let (_, readers) = ports::counts(&drive_svc);
            let (plants, _) = ports::counts(&sensor_svc);
            let (detectors, _) = ports::counts(&notch_svc);
            Ok(readers >= drive_readers && plants >= 1 && detectors >= 1)
        },
    )?;

    let report_from = (common.report_after_s * common.rate_hz).round() as u64;
    let mut t = Totals::default();
    let lockstep = pipeline.mode == Mode::Lockstep;
    loop {
        // The Drive sample is taken while waiting, not between the sensor and the send.
        let slot = ports::loan(&p.drive)?;
        let got = waiter.until(None, || {
            if lockstep {
                ports::next(&p.sensor)
            } else {
                newest(&p.sensor, &mut t.report.sensors_skipped)
            }
        })?;
        let s = match got {
            Waited::Got(s) => s,
            Waited::Timeout | Waited::Stop => break,
        };
        let receive_ns = monotonic_ns();
        if s.flags & flags::STOP != 0 {
            let stop = Drive {
                cycle: s.cycle,
                publish_ns: monotonic_ns(),
                flags: flags::STOP,
                ..Drive::default()
            };
            ports::send_loaned(slot, stop)?;
            p.wakers.wake();
            break;
        }
        let k = s.cycle;
        if lockstep {
            // Everything the detector derived from cycles before k is in the queues.
            let got = waiter.until(None, || {
                if let Some(st) = ports::latest(&p.status)? {
                    t.detector_next_cycle = st.next_cycle;
                }
                Ok((t.detector_next_cycle >= k).then_some(()))
            })?;
            if got != Waited::Got(()) {
                break;
            }
        }
        apply_detector_output(&mut ctl, &p, k, &mut t.report)?;
        let out = ctl.step(
            k,
            &Feedback {
                displacement_m: s.displacement_m,
                acceleration_m_s2: s.acceleration_m_s2,
            },
        );
        let d = Drive {
            cycle: k,
            publish_ns: monotonic_ns(),
            sensor_publish_ns: s.publish_ns,
            receive_ns,
            flags: if out.safe_stop { flags::SAFE_STOP } else { 0 },
            notch_sequence: ctl.notches().active().sequence as u32,
            drive: out.drive,
            reference_m_s2: out.reference.a_m_s2,
            reference_velocity_m_s: out.reference.v_m_s,
            reference_displacement_m: out.reference.d_m,
            tracking_error_m_s2: out.tracking_error_m_s2,
            excitation: out.excitation,
            tvc: out.tvc,
            acceleration_m_s2: s.acceleration_m_s2,
        };
        ports::send_loaned(slot, d)?;
        p.wakers.wake();
        t.digest.push(out.drive);
        if k >= report_from {
            t.errors.push(out.tracking_error_m_s2);
        }
        t.report.cycles += 1;
    }
    let mut report = t.report;
    report.drive_digest = t.digest.hex();
    report.notch_sets_applied = ctl.notches().applied();
    report.notch_sets_rejected = ctl.notches().rejected();
    report.tracking_error_max_m_s2 = t.errors.max_abs();
    report.tracking_error_rms_m_s2 = t.errors.rms();
    report.safe_stop = ctl.safe_stop();
    report.rt = rt;
    tracing::info!(cycles = report.cycles, digest = %report.drive_digest, "controller: done");
    if let Some(path) = &args.child.report {
        runtime::report::write(path, &report)?;
    }
    Ok(())
}

/// The newest sensor sample, counting the older ones skipped (real-time catch-up).
fn newest(sub: &Sub<Sensor>, skipped: &mut u64) -> anyhow::Result<Option<Sensor>> {
    let mut last: Option<Sensor> = None;
    while let Some(s) = ports::next(sub)? {
        if last.is_some() && s.flags & flags::STOP == 0 {
            *skipped += 1;
        }
        last = Some(s);
        if s.flags & flags::STOP != 0 {
            break;
        }
    }
    Ok(last)
}

/// Proposes every plan and set that arrived, in order (each applies at its own cycle).
fn apply_detector_output(
    ctl: &mut Controller,
    p: &Ports,
    k: u64,
    report: &mut ControllerReport,
) -> anyhow::Result<()> {
    while let Some(c) = ports::next(&p.excitation)? {
        ctl.propose_excitation(&c.plan);
    }
    while let Some(c) = ports::next(&p.notch)? {
        if c.set.effective_cycle < k {
            report.notch_sets_late += 1;
        }
        // A rejected set is counted by the cascade; the last good set stays.
        let _ = ctl.propose_notches(&c.set);
    }
    Ok(())
}
