//! `plant-sim`: the plant emulator process, and the loop's clock.
//!
//! Cycle k: sample at kT → publish Sensor(k) → wait for Drive(k) → integrate it over
//! [kT, (k+1)T]. Real-time mode wakes at absolute times kT and gives the drive until
//! `deadline_fraction` of the period; a late drive is a deadline miss (the last drive is
//! held; after `max_consecutive_misses` the valve ramps to zero). Lockstep mode has no
//! clock: it steps when Drive(k) is there.

use clap::Parser;
use plant_sim::{Measurements, Plant, PlantConfig};
use protocol::services::{Role, Topic};
use protocol::{DetectorStatus, Drive, MAX_NOTCHES, PlantTruth, RecorderStatus, Sensor, flags};
use runtime::child::{self, ChildArgs};
use runtime::clock::{monotonic_ns, sleep_until_ns};
use runtime::ports::{self, Bus, Pub, Sub};
use runtime::report::PlantReport;
use runtime::stats::{DriveDigest, LatencyHistogram};
use runtime::wait::{self, Waited, Waiter, Wakers};
use runtime::{Mode, PipelineConfig, WaitStrategy, config, rt};

#[derive(Debug, Parser)]
#[command(
    version,
    about = "shaketable plant emulator process (started by `shaketable run`)"
)]
struct Args {
    #[command(flatten)]
    child: ChildArgs,
    /// Derivative order of the response whose peaks are the ground truth (0 displacement,
    /// 1 velocity, 2 acceleration).
    #[arg(long, default_value_t = 2)]
    truth_derivative: i32,
    /// Publish this recording's sensor stream instead of simulating (hardware-in-the-loop
    /// playback): original timing scaled by --speed; the drives are received, not applied.
    #[arg(long)]
    replay: Option<std::path::PathBuf>,
    /// Playback speed for --replay (2: twice as fast).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    child::exit("plant-sim", run(&args))
}

/// The plant's ports.
struct Ports {
    sensor: Pub<Sensor>,
    drive: Sub<Drive>,
    /// The recorder's progress (lockstep with a recorder only).
    recorder: Option<Sub<RecorderStatus>>,
    /// Ground truth, ten times a second.
    truth: Pub<PlantTruth>,
    truth_every: u64,
    /// Event-waiting peers in the loop (the controller): woken as the sensor goes out.
    wake_in_loop: Wakers,
    /// Event-waiting peers off the loop (the recorder): in real time woken only once the
    /// drive is in, so that their notification (a system call) is not in the loop latency.
    wake_after: Wakers,
}

impl Ports {
    fn wake_all(&self) {
        self.wake_in_loop.wake();
        self.wake_after.wake();
    }
}

/// Lockstep keeps the recorder within this many cycles (a quarter of its 4096-sample
/// buffers), so it never loses a sample.
const RECORDER_LEAD: u64 = 1024;

fn run(args: &Args) -> anyhow::Result<()> {
    let text = child::start(&args.child)?;
    let common = config::common(&text)?;
    let pipeline: PipelineConfig = config::section(&text, "pipeline")?;
    let plant_cfg: PlantConfig = config::section(&text, "plant")?;
    let mut plant = Plant::new(&plant_cfg, common.rate_hz)?;
    let me = pipeline.process(Role::Plant);
    let strategy = me.wait_for(pipeline.mode);
    let rt = rt::apply("plant-sim", me, pipeline.mode);

    let bus = Bus::new(&args.child.run_id, Role::Plant)?;
    let sensor_svc = bus.topic::<Sensor>(Topic::Sensor)?;
    let drive_svc = bus.topic::<Drive>(Topic::Drive)?;
    let status_svc = bus.topic::<DetectorStatus>(Topic::Status)?;
    let status = ports::subscriber(&status_svc, 16)?;
    let mut p = Ports {
        sensor: ports::publisher(&sensor_svc)?,
        drive: ports::subscriber(&drive_svc, 16)?,
        recorder: match (pipeline.mode, pipeline.record) {
            (Mode::Lockstep, true) => Some(ports::subscriber(
                &bus.topic::<RecorderStatus>(Topic::Recorder)?,
                16,
            )?),
            _ => None,
        },
        truth: ports::publisher(&bus.topic::<PlantTruth>(Topic::Truth)?)?,
        truth_every: (common.rate_hz / 10.0).round().max(1.0) as u64,
        wake_in_loop: Wakers::default(),
        wake_after: Wakers::default(),
    };
    for peer in [Role::Controller, Role::Recorder] {
        let on = peer != Role::Recorder || pipeline.record;
        if on && pipeline.process(peer).wait_for(pipeline.mode) == WaitStrategy::Event {
            let n = ports::notifier(&bus.wake(peer)?)?;
            match peer {
                Role::Controller => p.wake_in_loop.push(n),
                _ => p.wake_after.push(n),
            }
        }
    }
    let wake = bus.wake(Role::Plant)?;
    let listener = ports::listener(&wake)?;
    let waitset = wait::waitset()?;
    let _guard = wait::attach(&waitset, &listener, strategy)?;
    let waiter = Waiter::new(strategy, &waitset, &listener);

    // Every process connected, and the detector's first status (its initial excitation
    // plan is then in the controller's queue) before cycle 0.
    // The controller, the recorder, and in real time the detector.
    let sensor_readers =
        1 + usize::from(pipeline.record) + usize::from(pipeline.mode == Mode::Realtime);
    wait::connect(
        pipeline.connect_timeout_s,
        "plant-sim: controller, detector and recorder",
        || {
            let (_, subs) = ports::counts(&sensor_svc);
            let (drivers, _) = ports::counts(&drive_svc);
            Ok(subs >= sensor_readers && drivers >= 1 && ports::latest(&status)?.is_some())
        },
    )?;
    tracing::info!(mode = ?pipeline.mode, cycles = common.cycles(), "plant-sim: cycle 0");

    let mut report = PlantReport {
        rt,
        ..PlantReport::default()
    };
    let mut digest = DriveDigest::default();
    let cycles = common.cycles();
    let t0 = monotonic_ns();
    let recorded = match &args.replay {
        Some(path) => Some(load_sensors(path, args.speed)?),
        None => None,
    };
    let outcome = match (pipeline.mode, &recorded) {
        (_, Some(sensors)) => replay(sensors, args.speed, &p, &waiter, &mut report),
        (Mode::Lockstep, None) => {
            lockstep(&mut plant, &p, &waiter, cycles, &mut report, &mut digest)
        }
        (Mode::Realtime, None) => {
            let mut clock = Clock::new(&pipeline, common.rate_hz);
            let r = realtime(
                &mut plant,
                &p,
                &waiter,
                cycles,
                &mut clock,
                &mut report,
                &mut digest,
            );
            report.loop_latency_p50_ns = clock.latency.quantile_ns(0.5);
            report.loop_latency_p99_ns = clock.latency.quantile_ns(0.99);
            report.loop_latency_max_ns = clock.latency.max_ns();
            report.wake_jitter_p99_ns = clock.jitter.quantile_ns(0.99);
            r
        }
    };
    report.loop_ns = monotonic_ns() - t0;
    // Whatever happened, tell the others the run is over.
    let stop = Sensor {
        cycle: report.cycles,
        publish_ns: monotonic_ns(),
        flags: flags::STOP,
        deadline_misses: report.deadline_misses,
        // The detector's input for the last cycle.
        applied_drive: report.last_applied_drive,
        ..Sensor::default()
    };
    ports::send(&p.sensor, stop)?;
    p.wake_all();
    outcome?;
    report.resonances_true_hz = plant.resonance_peaks_hz(args.truth_derivative);
    report.resonances_natural_hz = plant
        .resonances()
        .as_slice()
        .iter()
        .map(|r| r.f_hz)
        .collect();
    report.plant_fault = plant.fault().map(|f| format!("{f:?}"));
    report.applied_drive_digest = digest.hex();
    tracing::info!(
        cycles = report.cycles,
        misses = report.deadline_misses,
        interrupted = report.interrupted,
        "plant-sim: done"
    );
    if let Some(path) = &args.child.report {
        runtime::report::write(path, &report)?;
    }
    Ok(())
}

fn sensor(k: u64, m: &Measurements, applied_drive: f64, misses: u64) -> Sensor {
    Sensor {
        cycle: k,
        deadline_misses: misses,
        displacement_m: m.displacement_m,
        velocity_m_s: m.velocity_m_s,
        acceleration_m_s2: m.acceleration_m_s2,
        specimen_acceleration_m_s2: m.specimen_acceleration_m_s2,
        load_pressure_pa: m.load_pressure_pa,
        spool_a: m.spool_a,
        applied_drive,
        ..Sensor::default()
    }
}

/// Drive(k) from the queue; older drives are stale and dropped (counted).
fn drive_for(sub: &Sub<Drive>, k: u64, stale: &mut u64) -> anyhow::Result<Option<Drive>> {
    while let Some(d) = ports::next(sub)? {
        if d.cycle == k {
            return Ok(Some(d));
        }
        *stale += 1;
    }
    Ok(None)
}

fn lockstep(
    plant: &mut Plant,
    p: &Ports,
    waiter: &Waiter,
    cycles: u64,
    report: &mut PlantReport,
    digest: &mut DriveDigest,
) -> anyhow::Result<()> {
    let mut applied = 0.0;
    let mut recorded = 0u64;
    for k in 0..cycles {
        if let Some(rec) = &p.recorder
            && k >= recorded + RECORDER_LEAD
        {
            let got = waiter.until(None, || {
                if let Some(st) = ports::latest(rec)? {
                    recorded = st.next_cycle;
                }
                Ok((k < recorded + RECORDER_LEAD).then_some(()))
            })?;
            if got != Waited::Got(()) {
                report.interrupted = true;
                return Ok(());
            }
        }
        let m = plant.sample();
        let mut s = sensor(k, &m, applied, 0);
        s.publish_ns = monotonic_ns();
        ports::send(&p.sensor, s)?;
        p.wake_all();
        let mut stale = 0;
        match waiter.until(None, || drive_for(&p.drive, k, &mut stale))? {
            Waited::Got(d) => applied = d.drive,
            Waited::Timeout | Waited::Stop => {
                report.interrupted = true;
                return Ok(());
            }
        }
        report.stale_drives += stale;
        plant.step(applied);
        digest.push(applied);
        report.last_applied_drive = applied;
        report.cycles = k + 1;
        if k.is_multiple_of(p.truth_every) {
            publish_truth(plant, p, k)?;
        }
    }
    Ok(())
}

/// The real-time schedule: absolute wake times on CLOCK_MONOTONIC.
struct Clock {
    start_ns: u64,
    rate_hz: f64,
    deadline_ns: u64,
    spin_ns: u64,
    max_misses: u32,
    ramp_step: f64,
    /// Sensor(k) published → Drive(k) here, ns.
    latency: LatencyHistogram,
    /// Actual − scheduled wake-up, ns.
    jitter: LatencyHistogram,
}

impl Clock {
    fn new(p: &PipelineConfig, rate_hz: f64) -> Self {
        let period_ns = (1e9 / rate_hz).round() as u64;
        Self {
            start_ns: monotonic_ns() + 1_000_000,
            rate_hz,
            deadline_ns: (p.deadline_fraction * period_ns as f64) as u64,
            spin_ns: (p.wake_spin_us * 1e3) as u64,
            max_misses: p.max_consecutive_misses,
            // Full scale (1) to zero in ramp_down_s.
            ramp_step: 1.0 / (p.ramp_down_s * rate_hz).max(1.0),
            latency: LatencyHistogram::default(),
            jitter: LatencyHistogram::default(),
        }
    }

    /// kT, ns on CLOCK_MONOTONIC (computed from k, so no drift accumulates).
    fn scheduled(&self, k: u64) -> u64 {
        self.start_ns + (k as f64 * 1e9 / self.rate_hz).round() as u64
    }
}

fn realtime(
    plant: &mut Plant,
    p: &Ports,
    waiter: &Waiter,
    cycles: u64,
    clock: &mut Clock,
    report: &mut PlantReport,
    digest: &mut DriveDigest,
) -> anyhow::Result<()> {
    let (mut applied, mut consecutive, mut run) = (0.0f64, 0u32, 0u64);
    let mut drive_receive_ns = 0u64;
    for k in 0..cycles {
        if runtime::stop::requested() {
            report.interrupted = true;
            return Ok(());
        }
        let scheduled = clock.scheduled(k);
        // The shared-memory sample is taken before the wake-up, not between sample and send.
        let slot = ports::loan(&p.sensor)?;
        sleep_until_ns(scheduled.saturating_sub(clock.spin_ns));
        while monotonic_ns() < scheduled {
            core::hint::spin_loop();
        }
        let wake_ns = monotonic_ns();
        clock.jitter.push(wake_ns - scheduled);
        let m = plant.sample();
        let mut s = sensor(k, &m, applied, report.deadline_misses);
        s.scheduled_ns = scheduled;
        s.wake_ns = wake_ns;
        s.drive_receive_ns = drive_receive_ns;
        drive_receive_ns = 0;
        if consecutive > 0 {
            s.flags |= flags::HELD;
        }
        if consecutive > clock.max_misses {
            s.flags |= flags::RAMP_DOWN;
        }
        s.publish_ns = monotonic_ns();
        ports::send_loaned(slot, s)?;
        p.wake_in_loop.wake();
        let deadline = scheduled + clock.deadline_ns;
        let mut stale = 0;
        let got = waiter.until(Some(deadline), || drive_for(&p.drive, k, &mut stale))?;
        report.stale_drives += stale;
        match got {
            Waited::Got(d) => {
                let got_ns = monotonic_ns();
                clock.latency.push(got_ns.saturating_sub(s.publish_ns));
                drive_receive_ns = got_ns;
                applied = d.drive;
                consecutive = 0;
                run = 0;
            }
            Waited::Timeout => {
                report.deadline_misses += 1;
                consecutive += 1;
                run += 1;
                report.longest_miss_run = report.longest_miss_run.max(run);
                if consecutive > clock.max_misses {
                    // Safe state: ramp the held drive to zero.
                    report.ramp_down_cycles += 1;
                    applied -= applied.signum() * applied.abs().min(clock.ramp_step);
                }
            }
            Waited::Stop => {
                report.interrupted = true;
                return Ok(());
            }
        }
        p.wake_after.wake();
        plant.step(applied);
        digest.push(applied);
        report.last_applied_drive = applied;
        report.cycles = k + 1;
        if k.is_multiple_of(p.truth_every) {
            publish_truth(plant, p, k)?;
        }
    }
    Ok(())
}

/// The sensor stream of a recording (stop messages left out).
fn load_sensors(path: &std::path::Path, speed: f64) -> anyhow::Result<Vec<Sensor>> {
    anyhow::ensure!(
        speed.is_finite() && speed > 0.0,
        "--speed {speed}: must be a positive number"
    );
    let bytes =
        std::fs::read(path).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
    let r =
        recorder::reader::read(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    if let Some(d) = &r.damage {
        tracing::warn!("{}: replaying the readable prefix ({d})", path.display());
    }
    let sensors: Vec<Sensor> = r
        .sensors
        .into_iter()
        .filter(|s| s.flags & flags::STOP == 0)
        .collect();
    anyhow::ensure!(!sensors.is_empty(), "{}: no sensor samples", path.display());
    Ok(sensors)
}

/// Publishes the recorded sensors at their recorded times (scaled by `speed`); counts the
/// drives that answer them.
fn replay(
    sensors: &[Sensor],
    speed: f64,
    p: &Ports,
    waiter: &Waiter,
    report: &mut PlantReport,
) -> anyhow::Result<()> {
    let start = monotonic_ns() + 1_000_000;
    let first = sensors[0].publish_ns;
    for (i, rec) in sensors.iter().enumerate() {
        if runtime::stop::requested() {
            report.interrupted = true;
            return Ok(());
        }
        let due = start + (rec.publish_ns.saturating_sub(first) as f64 / speed) as u64;
        sleep_until_ns(due);
        let mut s = *rec;
        s.cycle = i as u64;
        s.scheduled_ns = due;
        s.wake_ns = monotonic_ns();
        s.publish_ns = monotonic_ns();
        ports::send(&p.sensor, s)?;
        p.wake_all();
        let deadline = due + 50_000_000;
        let mut stale = 0;
        match waiter.until(Some(deadline), || drive_for(&p.drive, i as u64, &mut stale))? {
            Waited::Got(d) => report.last_applied_drive = d.drive,
            Waited::Timeout => report.deadline_misses += 1,
            Waited::Stop => {
                report.interrupted = true;
                return Ok(());
            }
        }
        report.cycles = i as u64 + 1;
    }
    Ok(())
}

/// The plant's resonances now (cached by the model: a copy, no computation).
fn publish_truth(plant: &Plant, p: &Ports, k: u64) -> anyhow::Result<()> {
    let mut t = PlantTruth {
        cycle: k,
        publish_ns: monotonic_ns(),
        ..PlantTruth::default()
    };
    for (i, r) in plant
        .resonances()
        .as_slice()
        .iter()
        .take(MAX_NOTCHES)
        .enumerate()
    {
        t.natural_hz[i] = r.f_hz;
        t.zeta[i] = r.zeta;
        t.count = i as u32 + 1;
    }
    ports::send(&p.truth, t)
}
