//! The plant process: the emulator library ([`plant_sim::Plant`]) on the graph's ports, and
//! the loop's clock.
//!
//! Cycle k: sample at kT → publish Sensor(k) → wait for Drive(k) → publish the tap
//! CycleRecord(k) for the readers off the loop → integrate the drive over [kT, (k+1)T].
//! Real time wakes at absolute times kT and gives the drive until `deadline_fraction` of the
//! period; what a late drive means for the valve is [`plant_sim::DrivePolicy`]. Lockstep has
//! no clock: it steps when Drive(k) is there, and keeps the recorder within
//! [`RecorderLead`]. `--replay` publishes a recording's sensors instead of simulating.

pub mod link;
mod realtime;
mod replay;
pub mod report;

use plant_sim::{DrivePolicy, Guard, Measurements, Plant, PlantConfig, SafetyConfig};
use protocol::services::Role;
use protocol::{
    CycleRecord, DetectorStatus, Drive, Event, MAX_NOTCHES, OperatorCommand, PlantTruth,
    RecorderStatus, Sensor, contents, event, flags,
};
pub use report::PlantReport;
use runtime::Mode;
use runtime::backpressure::RecorderLead;
use runtime::clock::monotonic_ns;
use runtime::ports::{Bus, In, Out, PortError};
use runtime::process::{Flow, Process, RunContext};
use runtime::rt::RtReport;
use runtime::stats::DriveDigest;
use runtime::wait::{Waited, Waiter};

/// The plant's own arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct PlantArgs {
    /// Derivative order of the response whose peaks are the ground truth (0 displacement,
    /// 1 velocity, 2 acceleration).
    #[arg(long, default_value_t = 2)]
    pub truth_derivative: i32,
    /// Publish this recording's sensor stream instead of simulating (hardware-in-the-loop
    /// playback): original timing scaled by --speed; the drives are received, not applied.
    #[arg(long)]
    pub replay: Option<std::path::PathBuf>,
    /// Playback speed for --replay (2: twice as fast).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Take the plant's role as the bridge: the plant is at the far end of the UDP link of
    /// `[pipeline.plant.link]` (the launcher adds this for `program = "bridge"`).
    #[arg(long, conflicts_with = "replay")]
    pub bridge: bool,
}

/// The plant's ports.
#[derive(Debug)]
struct Ports {
    sensor: Out<Sensor>,
    drive: In<Drive>,
    tap: Out<CycleRecord>,
    truth: Out<PlantTruth>,
    events: Out<Event>,
    status: In<DetectorStatus>,
    /// The recorder's progress (lockstep with a recorder only).
    recorder: Option<In<RecorderStatus>>,
    /// The operator's commands (with the monitor only), polled every [`OPERATOR_EVERY`].
    operator: Option<In<OperatorCommand>>,
}

/// Cycles between two polls of the operator's commands (1.6 ms at 10 kHz).
const OPERATOR_EVERY: u64 = 16;

/// The plant process.
#[derive(Debug)]
pub struct PlantProcess {
    plant: Plant,
    mode: Mode,
    p: Ports,
    cycles: u64,
    k: u64,
    truth_every: u64,
    truth_derivative: i32,
    /// Interlocks and the deadline policy: what the valve gets.
    guard: Guard,
    max_misses: u32,
    lead: RecorderLead,
    /// A remote recorder's progress, when it paces the run (lockstep with
    /// `monitor.wait_remote_recorder`): it gets every cycle, as the local recorder does.
    remote_lead: Option<RecorderLead>,
    clock: Option<realtime::Clock>,
    replay: Option<replay::Replay>,
    /// The bridge: the plant is at the far end of this link.
    link: Option<link::HostLink>,
    deadline_fraction: f64,
    connect_timeout_s: f64,
    digest: DriveDigest,
    report: PlantReport,
    t0_ns: u64,
    /// Tap records holding a drive, sent so far.
    drives_tapped: u64,
}

impl Process for PlantProcess {
    const ROLE: Role = Role::Plant;
    type Args = PlantArgs;
    type Report = PlantReport;

    fn open(run: &RunContext, args: PlantArgs, bus: &Bus) -> anyhow::Result<Self> {
        let cfg: PlantConfig = run.section("plant")?;
        let rate_hz = run.common.rate_hz;
        let plant = Plant::new(&cfg, rate_hz)?;
        let replay = match &args.replay {
            Some(path) => Some(replay::Replay::load(path, args.speed)?),
            None => None,
        };
        let p = Ports {
            sensor: bus.publisher()?,
            drive: bus.subscriber()?,
            tap: bus.publisher()?,
            truth: bus.publisher()?,
            events: bus.publisher()?,
            status: bus.subscriber()?,
            recorder: match bus.graph().topic(protocol::services::Topic::Recorder) {
                Some(_) => Some(bus.subscriber()?),
                None => None,
            },
            operator: match bus.graph().topic(protocol::services::Topic::Operator) {
                Some(_) => Some(bus.subscriber()?),
                None => None,
            },
        };
        let pl = &run.pipeline;
        let link = match args.bridge {
            true => Some(link::HostLink::configure(&pl.link(), pl.mode, rate_hz)?),
            false => None,
        };
        Ok(Self {
            plant,
            mode: pl.mode,
            p,
            cycles: replay.as_ref().map_or(run.common.cycles(), |r| r.len()),
            k: 0,
            truth_every: (rate_hz / 10.0).round().max(1.0) as u64,
            truth_derivative: args.truth_derivative,
            guard: guard(&run.text, pl, rate_hz)?,
            max_misses: pl.max_consecutive_misses,
            lead: RecorderLead::new(RecorderLead::DEFAULT_LEAD),
            remote_lead: (pl.mode == Mode::Lockstep && remote_paced(run)?)
                .then(|| RecorderLead::new(RecorderLead::DEFAULT_LEAD)),
            clock: (pl.mode == Mode::Realtime && replay.is_none() && link.is_none())
                .then(|| realtime::Clock::new(pl, rate_hz)),
            replay,
            link,
            deadline_fraction: pl.deadline_fraction,
            connect_timeout_s: pl.connect_timeout_s,
            digest: DriveDigest::default(),
            report: PlantReport::default(),
            drives_tapped: 0,
            t0_ns: 0,
        })
    }

    /// The detector's first status: its initial excitation plan is then in the controller's
    /// queue before cycle 0.
    fn ready(&mut self) -> anyhow::Result<bool> {
        Ok(self.p.status.latest()?.is_some())
    }

    fn start(&mut self, _waiter: &Waiter) -> anyhow::Result<()> {
        tracing::info!(mode = ?self.mode, cycles = self.cycles, "plant-sim: cycle 0");
        self.t0_ns = monotonic_ns();
        if let Some(c) = &mut self.clock {
            c.start(self.t0_ns);
        }
        if let Some(l) = &mut self.link {
            l.activate(self.connect_timeout_s)?;
            tracing::info!("bridge: the far end answered");
        }
        Ok(())
    }

    fn cycle(&mut self, waiter: &Waiter) -> anyhow::Result<Flow> {
        if self.k >= self.cycles || self.guard.finished() {
            return Ok(Flow::Done);
        }
        if self.replay.is_some() {
            self.replay_cycle(waiter)
        } else if self.link.is_some() {
            self.link_cycle(waiter)
        } else if self.clock.is_some() {
            self.realtime_cycle(waiter)
        } else {
            self.lockstep_cycle(waiter)
        }
    }

    /// Whatever ended the loop, the trip is recorded and the others are told the run is over.
    fn stop(&mut self) -> anyhow::Result<()> {
        self.report.loop_ns = monotonic_ns().saturating_sub(self.t0_ns);
        if let Some(t) = self.guard.tripped() {
            tracing::error!(signal = %t.signal, value = t.value, limit = t.limit, cycle = t.cycle, "plant-sim: trip");
            let mut e = Event::new(event::TRIP, t.cycle, &t.signal, t.value, t.limit);
            e.publish_ns = monotonic_ns();
            self.p.events.send(e)?;
        }
        let stop = Sensor {
            cycle: self.report.cycles,
            publish_ns: monotonic_ns(),
            flags: flags::STOP,
            deadline_misses: match self.replay {
                Some(_) => self.report.deadline_misses,
                None => self.guard.policy().misses(),
            },
            applied_drive: self.report.last_applied_drive,
            // Whether the last cycle's drive came: its miss is then classified like any other.
            drive_receive_ns: self
                .clock
                .as_ref()
                .map_or(0, realtime::Clock::last_receive_ns),
            ..Sensor::default()
        };
        if let Some(l) = &mut self.link {
            l.deactivate(self.k, self.guard.tripped().is_some());
            // The link's counters into the recording, beside the trip.
            for (name, value, limit) in l.report().events() {
                let mut e = Event::new(event::LINK, self.k, name, value, limit);
                e.publish_ns = monotonic_ns();
                self.p.events.send(e)?;
            }
        }
        self.p.sensor.send(stop)?;
        self.p.tap.send(CycleRecord {
            cycle: stop.cycle,
            publish_ns: stop.publish_ns,
            contents: contents::SENSOR,
            flags: flags::STOP,
            applied_drive: stop.applied_drive,
            drives_tapped: self.drives_tapped,
            sensor: stop,
            drive: Drive::default(),
        })?;
        Ok(())
    }

    fn report(mut self, rt: RtReport) -> PlantReport {
        let r = &mut self.report;
        if let Some(c) = &self.clock {
            c.fill(r);
        }
        if self.replay.is_none() {
            let policy = self.guard.policy();
            r.deadline_misses = policy.misses();
            r.longest_miss_run = policy.longest_run();
            r.ramp_down_cycles = policy.ramp_down_cycles();
            r.trip = self.guard.tripped().cloned();
            r.whole_run = self.guard.whole_run();
        }
        if let Some(l) = &self.link {
            // The plant is at the far end: its truth is not known here.
            l.fill(r);
        } else {
            r.resonances_true_hz = self.plant.resonance_peaks_hz(self.truth_derivative);
            r.resonances_natural_hz = self
                .plant
                .resonances()
                .as_slice()
                .iter()
                .map(|m| m.f_hz)
                .collect();
            r.plant_fault = self.plant.fault().map(|f| format!("{f:?}"));
        }
        r.applied_drive_digest = self.digest.hex();
        r.rt = rt;
        tracing::info!(
            cycles = r.cycles,
            misses = r.deadline_misses,
            interrupted = r.interrupted,
            "plant-sim: done"
        );
        self.report
    }
}

impl PlantProcess {
    fn lockstep_cycle(&mut self, waiter: &Waiter) -> anyhow::Result<Flow> {
        let k = self.k;
        if !self.wait_for_readers(waiter, k)? {
            self.report.interrupted = true;
            return Ok(Flow::Done);
        }
        let m = self.plant.sample();
        self.guard.measured(k, &m);
        let mut s = sensor(k, &m, self.guard.policy().applied(), 0);
        s.flags |= self.guard_flags();
        s.publish_ns = monotonic_ns();
        self.p.sensor.send(s)?;
        let (applied, d) = match waiter.until(None, || self.drive_for(k))? {
            Waited::Got(d) => (self.apply(k, &d, &s), Some(d)),
            Waited::Timeout | Waited::Stop => {
                self.report.interrupted = true;
                return Ok(Flow::Done);
            }
        };
        let r = self.record(&s, d.as_ref(), applied);
        self.p.tap.send(r)?;
        self.finish_cycle(applied)
    }

    /// Lockstep: cycle k waits until the recorder (and a remote recorder that paces the
    /// run) are within their lead; false when the wait was stopped.
    fn wait_for_readers(&mut self, waiter: &Waiter, k: u64) -> anyhow::Result<bool> {
        if let Some(rec) = &self.p.recorder
            && self.lead.must_wait(k)
        {
            let lead = &mut self.lead;
            let got = waiter.until(None, || {
                if let Some(st) = rec.latest()? {
                    lead.progress(st.next_cycle);
                }
                Ok::<_, PortError>((!lead.must_wait(k)).then_some(()))
            })?;
            if got != Waited::Got(()) {
                return Ok(false);
            }
        }
        if let (Some(op), Some(lead)) = (&self.p.operator, self.remote_lead)
            && lead.must_wait(k)
        {
            let (remote, guard) = (&mut self.remote_lead, &mut self.guard);
            let got = waiter.until(None, || {
                read_operator(op, remote, guard, k)?;
                Ok::<_, PortError>(remote.is_some_and(|l| !l.must_wait(k)).then_some(()))
            })?;
            if got != Waited::Got(()) {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// Drive(k) through the guard: what the valve gets.
    #[inline]
    fn apply(&mut self, k: u64, d: &Drive, s: &Sensor) -> f64 {
        self.guard
            .on_drive(k, d.drive, d.reference_m_s2, s.acceleration_m_s2, d.flags)
    }

    /// The sensor's flags from the guard's state: held, ramping, tripped.
    fn guard_flags(&self) -> u32 {
        guard_flags(&self.guard)
    }

    /// Steps the plant with `applied` and does the cycle's bookkeeping.
    fn finish_cycle(&mut self, applied: f64) -> anyhow::Result<Flow> {
        let k = self.k;
        match &mut self.link {
            // The far end steps its plant when the drive arrives.
            Some(_) => {}
            None => self.plant.step(applied),
        }
        self.digest.push(applied);
        self.report.last_applied_drive = applied;
        self.report.cycles = k + 1;
        if k.is_multiple_of(self.truth_every) && self.link.is_none() {
            self.publish_truth(k)?;
        }
        if k.is_multiple_of(OPERATOR_EVERY) {
            self.poll_operator(k)?;
        }
        self.k += 1;
        Ok(Flow::Continue)
    }

    /// Drive(k) from the queue. Older drives came after their deadline: they are stale,
    /// counted, and forwarded on the tap so that the recording still holds them.
    fn drive_for(&mut self, k: u64) -> Result<Option<Drive>, PortError> {
        while let Some(d) = self.p.drive.next()? {
            if d.cycle == k {
                return Ok(Some(d));
            }
            self.report.stale_drives += 1;
            self.drives_tapped += 1;
            self.p.tap.send(CycleRecord {
                cycle: d.cycle,
                publish_ns: monotonic_ns(),
                contents: contents::DRIVE,
                drives_tapped: self.drives_tapped,
                drive: d,
                ..CycleRecord::default()
            })?;
        }
        Ok(None)
    }

    /// The operator's commands: a trip (a remote stop, a lost host heartbeat) ramps the
    /// valve; a remote recorder's progress moves its lead.
    fn poll_operator(&mut self, k: u64) -> Result<(), PortError> {
        match &self.p.operator {
            Some(op) => read_operator(op, &mut self.remote_lead, &mut self.guard, k),
            None => Ok(()),
        }
    }

    /// The plant's resonances now (cached by the model: a copy, no computation).
    fn publish_truth(&self, k: u64) -> Result<(), PortError> {
        let mut t = PlantTruth {
            cycle: k,
            publish_ns: monotonic_ns(),
            ..PlantTruth::default()
        };
        let modes = self.plant.resonances().as_slice();
        for (i, r) in modes.iter().take(MAX_NOTCHES).enumerate() {
            t.natural_hz[i] = r.f_hz;
            t.zeta[i] = r.zeta;
            t.count = i as u32 + 1;
        }
        self.p.truth.send(t)
    }
}

fn read_operator(
    op: &In<OperatorCommand>,
    remote_lead: &mut Option<RecorderLead>,
    guard: &mut Guard,
    k: u64,
) -> Result<(), PortError> {
    while let Some(c) = op.next()? {
        match c.kind {
            protocol::operator::TRIP => {
                let t = plant_sim::Trip::new(&c.signal(), c.value, c.limit, k);
                tracing::warn!(signal = %t.signal, cycle = k, "plant-sim: operator trip");
                guard.operator_trip(t);
            }
            protocol::operator::PROGRESS => {
                if let Some(l) = remote_lead.as_mut() {
                    l.progress(c.cycle);
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// The guard of a run: the interlocks of `[safety]`, the overshoot limit from the test's
/// commanded peak (`[controller]`), the deadline policy of `[pipeline]`.
pub(crate) fn guard(
    text: &str,
    pl: &runtime::PipelineConfig,
    rate_hz: f64,
) -> anyhow::Result<Guard> {
    let safety: SafetyConfig = runtime::config::section(text, "safety")?;
    safety.validate()?;
    let ctl: controller::ControllerConfig = runtime::config::section(text, "controller")?;
    let peak_m_s2 = ctl.commanded_peak_m_s2()?;
    let policy = DrivePolicy::new(pl.max_consecutive_misses, pl.ramp_down_s, rate_hz)
        .with_fill(fill(pl, &ctl, rate_hz));
    Ok(Guard::new(&safety, policy, rate_hz)
        .with_commanded_peak(peak_m_s2)
        .with_level_watch(ctl.sine_on_a_ladder())
        .with_overshoot_from((ctl.reference_start_s * rate_hz).round() as u64))
}

/// The period fill of a sine test's misses (`pipeline.miss_fill`).
pub fn fill(
    pl: &runtime::PipelineConfig,
    ctl: &controller::ControllerConfig,
    rate_hz: f64,
) -> Option<plant_sim::period_fill::PeriodFill> {
    let f_hz = ctl.reference.sine_hz()?;
    (pl.miss_fill == runtime::MissFill::Period)
        .then(|| plant_sim::period_fill::PeriodFill::new(f_hz, rate_hz))
        .flatten()
}

/// Whether a remote recorder paces the run: the gateway runs and waits for one.
fn remote_paced(run: &RunContext) -> anyhow::Result<bool> {
    /// The keys of `[monitor]` the plant reads (the rest is the monitor's).
    #[derive(Debug, Default, serde::Deserialize)]
    #[serde(default)]
    struct Monitor {
        zenoh_listen: Option<String>,
        wait_remote_recorder: bool,
    }
    let m: Monitor = run.section("monitor")?;
    Ok(run.pipeline.monitored && m.zenoh_listen.is_some() && m.wait_remote_recorder)
}

/// The sensor's flags from the guard's state: held, ramping, tripped.
pub(crate) fn guard_flags(guard: &Guard) -> u32 {
    let p = guard.policy();
    let mut f = 0;
    if p.holding() {
        f |= flags::HELD;
    }
    if p.ramping() || guard.ramping_to_stop() {
        f |= flags::RAMP_DOWN;
    }
    if guard.tripped().is_some() {
        f |= flags::FAULT;
    }
    f
}

/// Sensor(k) from the measurements.
pub(crate) fn sensor(k: u64, m: &Measurements, applied_drive: f64, misses: u64) -> Sensor {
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

impl PlantProcess {
    /// The tap of cycle k: its sensor, its drive if it came, the drive applied.
    fn record(&mut self, s: &Sensor, d: Option<&Drive>, applied_drive: f64) -> CycleRecord {
        self.drives_tapped += u64::from(d.is_some());
        CycleRecord {
            cycle: s.cycle,
            publish_ns: monotonic_ns(),
            contents: contents::SENSOR | if d.is_some() { contents::DRIVE } else { 0 },
            flags: 0,
            applied_drive,
            drives_tapped: self.drives_tapped,
            sensor: *s,
            drive: d.copied().unwrap_or_default(),
        }
    }
}
