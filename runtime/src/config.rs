//! The `[pipeline]` table of the run configuration, and reading one table out of the
//! run's TOML (each process binary takes only the tables it needs; the launcher has
//! already checked the whole file, unknown keys included).

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// How the loop is clocked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Periodic at `rate_hz` on CLOCK_MONOTONIC; late drives are deadline misses.
    Realtime,
    /// No wall clock: the plant steps when Drive(k) arrived, the controller computes cycle k
    /// when the detector has finished cycle k − 1. Bit-for-bit equal to `shaketable sim`.
    Lockstep,
}

impl Mode {
    /// Its name in a file and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Realtime => "realtime",
            Mode::Lockstep => "lockstep",
        }
    }
}

/// How a process waits for its next message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum WaitStrategy {
    /// Busy-poll (lowest latency; wants a core of its own).
    Spin,
    /// Poll and `sched_yield` between polls (lets other processes on the core run: the
    /// lockstep default on a machine with fewer cores than processes).
    Yield,
    /// Sleep on the process's iceoryx2 wake-up event through a WaitSet (no busy CPU; the
    /// publisher notifies after each message this process waits for).
    Event,
    /// Poll for `park_spin_us`, yield for `park_yield_us`, then sleep on the role's doorbell,
    /// a futex in shared memory ([`crate::doorbell`]) that the publisher rings only when the
    /// role sleeps: fast hand-offs while the peer answers quickly, no burnt core while it
    /// does not, and no time slices given away to other programs on a busy machine (a yield
    /// that lost the core skips the yield phase for a while). The lockstep default of the
    /// recorder, which takes every sample off the loop (with `park_yield_us = 0`: it
    /// sleeps until a batch is in), and of a detector given a lead; opt-in for the plant and
    /// the controller: as their lockstep default, two real-time tests after it failed in
    /// full-suite runs (#28).
    Park,
}

/// The SCHED_FIFO priority a lockstep run opts into (`lockstep_fifo_priority = 1` with
/// `lockstep_wait = "park"`): the lowest, below every real-time thread (the plant's 80,
/// the kernel's own). Not the default: at FIFO the set saturates both cores while it runs,
/// and a normal-priority monitor pinned beside it was starved through its start-up wait
/// and missed a short run entirely (#28).
pub const LOCKSTEP_FIFO_PRIORITY: u8 = 1;

/// The default `lockstep_detector_lead_cycles`: 1, a set from cycle j takes effect at
/// j + 1, as the paper's method has it; the detector's silent horizon lets the controller
/// run ahead where no set can come, at speed (#28).
pub const LOCKSTEP_DETECTOR_LEAD_CYCLES: u32 = 1;

/// A long lead, for comparison: every set and plan comes 63 cycles (6.3 ms at 10 kHz)
/// later, which moves the method's own figures (the default bench's error from 1 s after
/// full amplitude 0.023 → 0.043 m/s², its whole-run peak 1.006× → 1.041×; a new mode found
/// 0.22 → 0.46 s after it appears). Before the silent horizon it doubled lockstep's speed;
/// since, it is no faster than lead 1 (`shaketable throughput --detector-lead 64`).
pub const FAST_DETECTOR_LEAD_CYCLES: u32 = 64;

/// The largest lead: a quarter of the detector's tap buffer.
pub const MAX_DETECTOR_LEAD_CYCLES: u32 = 1024;

/// Real-time setup and wait strategy of one process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProcessConfig {
    /// Wait strategy in real-time mode.
    pub wait: WaitStrategy,
    /// Wait strategy in lockstep mode.
    pub lockstep_wait: WaitStrategy,
    /// Pin to this CPU (core_affinity); `"none"`: leave it to the scheduler (written out,
    /// so a file merged onto a pinned base can unpin).
    #[serde(with = "cpu_pin")]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority 1..=99 in real-time mode; 0: the normal scheduler.
    pub fifo_priority: u8,
    /// SCHED_FIFO priority 1..=99 in lockstep mode; 0: the normal scheduler. Only with a
    /// `lockstep_wait` that sleeps (`park` or `event`): a FIFO waiter that never sleeps
    /// would starve every other program on its core. Lockstep's hand-offs then preempt a
    /// busy program at once instead of waiting out its time slice, and its waits give the
    /// core back within `park_yield_us` (#28).
    pub lockstep_fifo_priority: u8,
    /// Lock all pages in memory (`mlockall`) in real-time mode.
    pub mlockall: bool,
    /// With `park`: how long the process polls before it yields, µs (0 by default: a
    /// spinner starves a peer that shares its core, and lockstep's peers do).
    pub park_spin_us: f64,
    /// With `park`: how long it then yields before it sleeps, µs.
    pub park_yield_us: f64,
    /// `[pipeline.plant]` only: what takes the plant's role, `"plant-sim"` (the emulator,
    /// the default) or `"bridge"` (the UDP link to a far end of `[pipeline.plant.link]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub program: Option<PlantProgram>,
    /// `[pipeline.plant.link]`: the hardware-in-the-loop link (the bridge and the far end).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link: Option<LinkConfig>,
}

/// What takes the plant's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum PlantProgram {
    /// `plant-sim`: the built-in emulator, the loop's clock.
    #[value(name = "plant-sim")]
    PlantSim,
    /// `bridge`: the plant's role on this host, the plant itself at the far end of a UDP
    /// link (the wire contract of `protocol::wire`); the far end is the loop's clock.
    Bridge,
}

/// `[pipeline.plant.link]`: the UDP link between the host's bridge and the far end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConfig {
    /// The far end's address, `ip:port` (the bridge sends there; required with
    /// `program = "bridge"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peer: Option<std::net::SocketAddr>,
    /// This host's own address for the link, `ip:port` (port 0: any free one).
    pub listen: std::net::SocketAddr,
    /// Real time: with no valid packet from the other end for this long, ms, the host trips
    /// `io_link` and the far end ramps its valve to zero and latches.
    pub watchdog_ms: f64,
    /// The same in lockstep, ms: each end waits for the other's packet, not for a clock, and
    /// a busy machine can pause either for much longer than a period.
    pub lockstep_watchdog_ms: f64,
    /// The leaky error bucket: what each lost, late, duplicated, reordered, corrupt or
    /// refused packet adds (each good cycle takes 1 away; LinuxCNC hm2_eth's 2).
    pub bucket_per_error: u32,
    /// The bucket's level at which the host trips `io_link` (hm2_eth's 10).
    pub bucket_limit: u32,
    /// A far end whose plant has `wait = "spin"` (the default), in real time: how long
    /// after sending Sensor(k) it polls for Drive(k), yielding its core between polls,
    /// before it sleeps to the deadline (`ppoll`), µs. A sleeping wait costs the round trip
    /// a timer armed and a second system call (measured over the veth pair: 24–30 µs p50
    /// against 12 µs); the budget bounds what the poll takes from programs of lower
    /// priority on the far end's core. 0: sleep at once.
    pub far_end_spin_us: f64,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            peer: None,
            listen: std::net::SocketAddr::from(([0, 0, 0, 0], 0)),
            watchdog_ms: 5.0,
            lockstep_watchdog_ms: 2000.0,
            bucket_per_error: 2,
            bucket_limit: 10,
            far_end_spin_us: 100.0,
        }
    }
}

impl LinkConfig {
    /// The watchdog of `mode`, ns.
    pub fn watchdog_ns(&self, mode: Mode) -> u64 {
        let ms = match mode {
            Mode::Realtime => self.watchdog_ms,
            Mode::Lockstep => self.lockstep_watchdog_ms,
        };
        (ms * 1e6) as u64
    }
}

/// `cpu = 1` or `cpu = "none"`.
mod cpu_pin {
    use serde::de::{Error, Unexpected, Visitor};
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(cpu: &Option<usize>, s: S) -> Result<S::Ok, S::Error> {
        match cpu {
            Some(c) => s.serialize_u64(*c as u64),
            None => s.serialize_str("none"),
        }
    }

    struct Pin;

    impl Visitor<'_> for Pin {
        type Value = Option<usize>;

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a CPU number or \"none\"")
        }

        fn visit_u64<E: Error>(self, v: u64) -> Result<Self::Value, E> {
            usize::try_from(v)
                .map(Some)
                .map_err(|_| E::invalid_value(Unexpected::Unsigned(v), &self))
        }

        fn visit_i64<E: Error>(self, v: i64) -> Result<Self::Value, E> {
            u64::try_from(v)
                .map_err(|_| E::invalid_value(Unexpected::Signed(v), &self))
                .and_then(|v| self.visit_u64(v))
        }

        fn visit_str<E: Error>(self, v: &str) -> Result<Self::Value, E> {
            match v {
                "none" => Ok(None),
                _ => Err(E::invalid_value(Unexpected::Str(v), &self)),
            }
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<usize>, D::Error> {
        d.deserialize_any(Pin)
    }
}

impl ProcessConfig {
    fn with(wait: WaitStrategy, cpu: Option<usize>, fifo_priority: u8) -> Self {
        Self {
            wait,
            lockstep_wait: WaitStrategy::Yield,
            cpu,
            fifo_priority,
            lockstep_fifo_priority: 0,
            mlockall: true,
            park_spin_us: 0.0,
            park_yield_us: 500.0,
            program: None,
            link: None,
        }
    }

    /// In lockstep: park at once (no yields), woken by a batch of rings.
    fn batched(self) -> Self {
        Self {
            lockstep_wait: WaitStrategy::Park,
            park_yield_us: 0.0,
            ..self
        }
    }

    /// The SCHED_FIFO priority for `mode` (0: the normal scheduler).
    pub fn fifo_for(&self, mode: Mode) -> u8 {
        match mode {
            Mode::Realtime => self.fifo_priority,
            Mode::Lockstep => self.lockstep_fifo_priority,
        }
    }

    /// The wait strategy for `mode`.
    pub fn wait_for(&self, mode: Mode) -> WaitStrategy {
        match mode {
            Mode::Realtime => self.wait,
            Mode::Lockstep => self.lockstep_wait,
        }
    }
}

impl Default for ProcessConfig {
    fn default() -> Self {
        Self::with(WaitStrategy::Event, None, 0)
    }
}

/// `pipeline.miss_fill`: what the valve gets for a missed drive of a sine test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MissFill {
    /// The last drive, held.
    Hold,
    /// The drive one period of the test's sine before, continued.
    Period,
}

/// The `[pipeline]` table: how the processes run and talk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineConfig {
    /// `realtime` or `lockstep`.
    pub mode: Mode,
    /// Start the recorder.
    pub record: bool,
    /// Start the monitor (the live view and the remote gateway of `[monitor]`; set by
    /// `shaketable run --foxglove` / `--zenoh-listen`).
    pub monitored: bool,
    /// Drive(k) must arrive within this fraction of the period after the plant's wake-up,
    /// else the cycle is a deadline miss and the plant holds the last drive.
    pub deadline_fraction: f64,
    /// After this many consecutive misses the plant ramps the valve to zero.
    pub max_consecutive_misses: u32,
    /// Duration of that ramp, s.
    pub ramp_down_s: f64,
    /// What a missed drive of a sine test gets: `period`, the drive of one period of the
    /// test's sine before, continued from the last drive (bounded by that period's |u|), or
    /// `hold`, the last drive. Other references always hold.
    pub miss_fill: MissFill,
    /// The last part of each period the plant spins instead of sleeping, µs.
    pub wake_spin_us: f64,
    /// Every process must be connected within this time, s.
    pub connect_timeout_s: f64,
    /// In real-time mode the detector publishes its status every this many cycles.
    pub status_every_cycles: u32,
    /// In lockstep (and `sim`) a notch set or excitation plan the detector derives from
    /// cycle k takes effect at cycle k + this (1, the default: the next cycle). The
    /// controller then waits for the detector only once it is this many cycles behind its
    /// silent horizon (the cycles from which the detector cannot publish, which it
    /// announces in its status), and a detector with `lockstep_wait = "park"` sleeps through
    /// that stretch. The horizon alone gives lockstep its speed at the default of 1, with
    /// every set on the cycle after the one it comes from; a longer lead makes the
    /// detector's batches longer where the horizon is short, at the price of sets that come
    /// that much later. Real time is not affected: there a set takes effect from the cycle
    /// after the one it comes from, or on arrival.
    pub lockstep_detector_lead_cycles: u32,
    /// The plant emulator (the loop's clock).
    pub plant: ProcessConfig,
    /// The controller.
    pub controller: ProcessConfig,
    /// The detector (never in the loop's critical path in real-time mode).
    pub detector: ProcessConfig,
    /// The recorder.
    pub recorder: ProcessConfig,
    /// The monitor (off the loop; its server threads share its CPU).
    pub monitor: ProcessConfig,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            mode: Mode::Realtime,
            record: true,
            monitored: false,
            deadline_fraction: 0.8,
            max_consecutive_misses: 10,
            ramp_down_s: 0.05,
            miss_fill: MissFill::Period,
            wake_spin_us: 20.0,
            connect_timeout_s: 30.0,
            status_every_cycles: 100,
            lockstep_detector_lead_cycles: LOCKSTEP_DETECTOR_LEAD_CYCLES,
            // The plant sleeps most of each period: SCHED_FIFO is safe for it.
            // Its program and link written out, so that `config print-default` shows them.
            plant: ProcessConfig {
                program: Some(PlantProgram::PlantSim),
                link: Some(LinkConfig::default()),
                ..ProcessConfig::with(WaitStrategy::Spin, Some(0), 80)
            },
            // The controller spins on its own core at the normal priority: a SCHED_FIFO
            // spinner uses 100 % of its core and the kernel's RT throttling
            // (sched_rt_runtime_us = 950000) then stops it for 50 ms every second —
            // measured here: 2 677 misses in 50 000 cycles, longest run 384.
            controller: ProcessConfig::with(WaitStrategy::Spin, Some(1), 0),
            // In lockstep it sleeps through its silent horizon (the cycles from which it
            // cannot publish) and takes that stretch's samples in one go.
            detector: ProcessConfig::with(WaitStrategy::Event, Some(0), 0).batched(),
            // Off the loop's critical path in lockstep: it sleeps until a batch of samples
            // is in, instead of yielding the plant's core back and forth (measured with
            // `throughput`: 47 000 cycles/s yielding, 63 000–65 000 parked).
            recorder: ProcessConfig::with(WaitStrategy::Event, Some(0), 0).batched(),
            monitor: ProcessConfig {
                mlockall: false,
                ..ProcessConfig::with(WaitStrategy::Event, Some(0), 0)
            },
        }
    }
}

/// What is wrong with a `[pipeline]` table, the key named.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PipelineConfigError {
    /// A value outside its range.
    #[error(transparent)]
    Range(#[from] protocol::field::OutOfRange),
    /// A key that is set where it does not belong, or missing where it is needed.
    #[error("{field}: {why}")]
    Key {
        /// Its dotted path.
        field: String,
        /// What is wrong, in words.
        why: String,
    },
}

impl PipelineConfigError {
    fn key(field: &str, why: &str) -> Self {
        Self::Key {
            field: field.into(),
            why: why.into(),
        }
    }
}

impl PipelineConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), PipelineConfigError> {
        let check = |field: &str, value: f64, ok: bool, allowed: &str| {
            protocol::field::require(&format!("pipeline.{field}"), value, ok, allowed)
        };
        let f = self.deadline_fraction;
        check("deadline_fraction", f, f > 0.0 && f <= 1.0, "(0, 1]")?;
        let r = self.ramp_down_s;
        check("ramp_down_s", r, r.is_finite() && r >= 0.0, ">= 0")?;
        let w = self.wake_spin_us;
        check("wake_spin_us", w, w.is_finite() && w >= 0.0, ">= 0")?;
        let c = self.connect_timeout_s;
        check("connect_timeout_s", c, c > 0.0 && c.is_finite(), "> 0")?;
        let s = self.status_every_cycles as f64;
        check("status_every_cycles", s, s >= 1.0, ">= 1")?;
        let l = self.lockstep_detector_lead_cycles;
        check(
            "lockstep_detector_lead_cycles",
            l as f64,
            (1..=MAX_DETECTOR_LEAD_CYCLES).contains(&l),
            "1..=1024 (the detector's tap buffer holds 4096 samples)",
        )?;
        for (role, p) in [
            ("plant", &self.plant),
            ("controller", &self.controller),
            ("detector", &self.detector),
            ("recorder", &self.recorder),
            ("monitor", &self.monitor),
        ] {
            for (key, prio) in [
                ("fifo_priority", p.fifo_priority),
                ("lockstep_fifo_priority", p.lockstep_fifo_priority),
            ] {
                let v = prio as f64;
                check(&format!("{role}.{key}"), v, prio <= 99, "0..=99")?;
            }
            let sleeps = matches!(p.lockstep_wait, WaitStrategy::Park | WaitStrategy::Event);
            check(
                &format!("{role}.lockstep_fifo_priority"),
                p.lockstep_fifo_priority as f64,
                p.lockstep_fifo_priority == 0 || sleeps,
                "0 unless lockstep_wait is \"park\" or \"event\" (a SCHED_FIFO process \
                 that spins or yields starves every other program on its core)",
            )?;
            for (key, v) in [
                ("park_spin_us", p.park_spin_us),
                ("park_yield_us", p.park_yield_us),
            ] {
                let ok = v.is_finite() && (0.0..=1e6).contains(&v);
                check(&format!("{role}.{key}"), v, ok, "0..=1e6")?;
            }
            if role != "plant" && (p.program.is_some() || p.link.is_some()) {
                return Err(PipelineConfigError::key(
                    &format!("pipeline.{role}.program"),
                    "only [pipeline.plant] takes a program or a link",
                ));
            }
        }
        self.validate_plant_program()
    }

    fn validate_plant_program(&self) -> Result<(), PipelineConfigError> {
        let check = |field: &str, value: f64, ok: bool, allowed: &str| {
            protocol::field::require(&format!("pipeline.plant.{field}"), value, ok, allowed)
        };
        let l = self.link();
        for (key, ms) in [
            ("watchdog_ms", l.watchdog_ms),
            ("lockstep_watchdog_ms", l.lockstep_watchdog_ms),
        ] {
            let ok = ms.is_finite() && (0.01..=600_000.0).contains(&ms);
            check(&format!("link.{key}"), ms, ok, "0.01..=600000")?;
        }
        let b = l.bucket_limit;
        check("link.bucket_limit", b as f64, b >= 1, ">= 1")?;
        let spin = l.far_end_spin_us;
        let ok = spin.is_finite() && (0.0..=10_000.0).contains(&spin);
        check("link.far_end_spin_us", spin, ok, "0..=10000")?;
        if self.plant_program() == PlantProgram::Bridge && l.peer.is_none() {
            return Err(PipelineConfigError::key(
                "pipeline.plant.link.peer",
                "program = \"bridge\" needs the far end's address (peer = \"host:port\")",
            ));
        }
        Ok(())
    }

    /// How many cycles after the one it comes from a lockstep detector output takes
    /// effect beyond the next: `lockstep_detector_lead_cycles` − 1.
    pub fn lockstep_detector_delay_cycles(&self) -> u64 {
        u64::from(self.lockstep_detector_lead_cycles.max(1) - 1)
    }

    /// The delay of the detector's outputs in this run's mode (0 in real time).
    pub fn detector_delay_cycles(&self) -> u64 {
        match self.mode {
            Mode::Lockstep => self.lockstep_detector_delay_cycles(),
            Mode::Realtime => 0,
        }
    }

    /// What takes the plant's role (checked by [`PipelineConfig::validate`]).
    pub fn plant_program(&self) -> PlantProgram {
        self.plant.program.unwrap_or(PlantProgram::PlantSim)
    }

    /// `[pipeline.plant.link]`, or its defaults.
    pub fn link(&self) -> LinkConfig {
        self.plant.link.clone().unwrap_or_default()
    }

    /// The process settings of `role`.
    pub fn process(&self, role: protocol::services::Role) -> &ProcessConfig {
        use protocol::services::Role;
        match role {
            Role::Plant => &self.plant,
            Role::Controller => &self.controller,
            Role::Detector => &self.detector,
            Role::Recorder => &self.recorder,
            Role::Monitor => &self.monitor,
        }
    }
}

/// The top-level keys every process reads.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Common {
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Run length, s.
    pub duration_s: f64,
    /// Tracking-error statistics start here, s.
    pub report_after_s: f64,
}

impl Common {
    /// Number of cycles of the run (as `shaketable sim` counts them).
    pub fn cycles(&self) -> u64 {
        (self.duration_s * self.rate_hz).round().max(0.0) as u64
    }
}

/// Reads the table `key` of the TOML `text` as `T` (absent: `T::default()`); the error
/// names the key.
pub fn section<T: DeserializeOwned + Default>(text: &str, key: &str) -> anyhow::Result<T> {
    let table: toml::Table = toml::from_str(text)?;
    match table.get(key) {
        None => Ok(T::default()),
        Some(v) => T::deserialize(v.clone()).map_err(|e| anyhow::anyhow!("in [{key}]: {e}")),
    }
}

/// Reads the top-level keys of the TOML `text`.
pub fn common(text: &str) -> anyhow::Result<Common> {
    #[derive(Deserialize)]
    struct Top {
        rate_hz: f64,
        duration_s: f64,
        report_after_s: f64,
    }
    let t: Top = toml::from_str::<toml::Table>(text)?.try_into()?;
    Ok(Common {
        rate_hz: t.rate_hz,
        duration_s: t.duration_s,
        report_after_s: t.report_after_s,
    })
}

#[cfg(test)]
#[path = "config_tests.rs"]
mod tests;
