//! The pipeline's messages. Every one carries the cycle index it belongs to and the
//! CLOCK_MONOTONIC time it was published, and echoes the publish time of the message it
//! answers, so each hop's latency can be computed afterwards from a recording.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use crate::{ExcitationPlan, MAX_NOTCHES, NotchSet};

/// Bits of the `flags` fields.
pub mod flags {
    /// The run ends: the last message of its stream; receivers finish and exit.
    pub const STOP: u32 = 1;
    /// The controller is in its safe state (drive 0).
    pub const SAFE_STOP: u32 = 2;
    /// The plant held the previous drive through the last period (a deadline miss).
    pub const HELD: u32 = 4;
    /// The plant ramps the valve to zero (too many consecutive misses, or a fault).
    pub const RAMP_DOWN: u32 = 8;
    /// The plant latched a fault (non-finite or out-of-range drive).
    pub const FAULT: u32 = 16;
    /// The controller's sine control measured a sweep's amplitude outside its abort band
    /// (latched; the valve's interlocks trip `sine_abort`).
    pub const SINE_ABORT: u32 = 32;
    /// Drive: the reference is on its way to its test level or at it (no level ladder, or
    /// the ladder's last step taken). The detector's sounding under a sine waits for it.
    pub const TEST_LEVEL: u32 = 64;
    /// Drive: the random test's control estimate left its abort band, or the loop did not
    /// equalise (latched; the valve's interlocks trip `random_abort`).
    pub const RANDOM_ABORT: u32 = 128;
    /// Drive: the random test is equalised at its test level: the cycles its control PSD
    /// is judged over.
    pub const RANDOM_JUDGED: u32 = 1 << 12;
    /// DetectorStatus: the tracker of notch section 0 found no resonance in its search band
    /// (no notch is published for it); section s is this bit shifted left by s.
    pub const NO_RESONANCE_0: u32 = 1 << 8;
}

/// Sensor(k): the transducers at t = kT, plant → controller, detector, recorder.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/Sensor")
)]
pub struct Sensor {
    /// Cycle index k.
    pub cycle: u64,
    /// CLOCK_MONOTONIC at publish, ns.
    pub publish_ns: u64,
    /// Scheduled wake-up kT on CLOCK_MONOTONIC, ns (real-time mode; 0 in lockstep).
    pub scheduled_ns: u64,
    /// Actual wake-up, ns (real-time mode; 0 in lockstep). Minus `scheduled_ns`: jitter.
    pub wake_ns: u64,
    /// Deadline misses so far.
    pub deadline_misses: u64,
    /// When the plant had Drive(k − 1) in hand, ns (0: it did not come in time). Minus
    /// Sensor(k − 1).publish_ns: the whole loop's latency.
    pub drive_receive_ns: u64,
    /// [`flags`] bits.
    pub flags: u32,
    /// Explicit padding.
    pub _pad: u32,
    /// Table displacement x_p, m.
    pub displacement_m: f64,
    /// Table velocity ẋ_p, m/s.
    pub velocity_m_s: f64,
    /// Table acceleration ẍ_p, m/s².
    pub acceleration_m_s2: f64,
    /// Specimen acceleration ẍ_s, m/s².
    pub specimen_acceleration_m_s2: f64,
    /// Load pressure p_L, Pa.
    pub load_pressure_pa: f64,
    /// Spool position x_v, A-equivalent.
    pub spool_a: f64,
    /// The drive the plant applied over the previous period (held or ramped on misses).
    pub applied_drive: f64,
}

/// Drive(k): the valve command for [kT, (k+1)T], controller → plant, detector, recorder.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/Drive")
)]
pub struct Drive {
    /// Cycle index k (the Sensor(k) it answers).
    pub cycle: u64,
    /// CLOCK_MONOTONIC at publish, ns.
    pub publish_ns: u64,
    /// Echo: Sensor(k).publish_ns.
    pub sensor_publish_ns: u64,
    /// When the controller had Sensor(k) in hand, ns.
    pub receive_ns: u64,
    /// [`flags`] bits.
    pub flags: u32,
    /// Sequence number of the notch set in effect (0: none yet).
    pub notch_sequence: u32,
    /// Normalised valve command, within ± the drive limit.
    pub drive: f64,
    /// Reference acceleration a_r (eq 1 output), m/s².
    pub reference_m_s2: f64,
    /// Reference velocity v_r, m/s.
    pub reference_velocity_m_s: f64,
    /// Reference displacement d_r, m.
    pub reference_displacement_m: f64,
    /// Tracking error a_r − a_f, m/s².
    pub tracking_error_m_s2: f64,
    /// Excitation added at the valve (eq 23), drive units.
    pub excitation: f64,
    /// TVC output before the notches, drive units.
    pub tvc: f64,
    /// Echo: Sensor(k).acceleration_m_s2 (the detector's input comes with the drive).
    pub acceleration_m_s2: f64,
}

/// A notch coefficient set, detector → controller (latest value wins).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/NotchCommand")
)]
pub struct NotchCommand {
    /// Detector cycle that produced it.
    pub cycle: u64,
    /// CLOCK_MONOTONIC at publish, ns.
    pub publish_ns: u64,
    /// Echo: the publish time of the Drive(cycle) it was computed from.
    pub drive_publish_ns: u64,
    /// The set, with the cycle it takes effect at.
    pub set: NotchSet,
}

/// An excitation plan (eq 23), detector → controller.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/ExcitationCommand")
)]
pub struct ExcitationCommand {
    /// Detector cycle that produced it.
    pub cycle: u64,
    /// CLOCK_MONOTONIC at publish, ns.
    pub publish_ns: u64,
    /// Echo: the publish time of the Drive(cycle) it was computed from.
    pub drive_publish_ns: u64,
    /// The plan, with the cycle it takes effect at.
    pub plan: ExcitationPlan,
}

/// The detector's progress and estimates, detector → controller (lockstep), plant
/// (start-up), recorder.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/DetectorStatus")
)]
pub struct DetectorStatus {
    /// Cycles processed: every cycle below this one is done, its sets and plans published.
    pub next_cycle: u64,
    /// CLOCK_MONOTONIC at publish, ns.
    pub publish_ns: u64,
    /// Echo: publish time of the last Drive processed, ns.
    pub drive_publish_ns: u64,
    /// Drive messages missing from the detector's stream (sequence gaps).
    pub gaps: u64,
    /// Notch sets published so far.
    pub notch_sets: u64,
    /// Excitation plans published so far.
    pub plans: u64,
    /// [`flags`] bits.
    pub flags: u32,
    /// Number of trackers in use.
    pub count: u32,
    /// Estimated resonance frequency per tracker, Hz.
    pub estimate_hz: [f64; MAX_NOTCHES],
    /// Centre of each tracker's excitation tones, Hz.
    pub centre_hz: [f64; MAX_NOTCHES],
    /// Tone amplitude per tracker, drive units.
    pub amplitude: [f64; MAX_NOTCHES],
    /// Every set and plan that takes effect at or before this cycle (less the lockstep
    /// lead's delay) is published: `next_cycle` plus the steps from it that cannot publish
    /// (the detector's silent horizon). Lockstep's controller runs up to here without
    /// waiting.
    pub known_through_cycle: u64,
    /// How much of the last second measured each section's mode, 0 to 1
    /// (`Detector::confidence`): 1 while the tones run or the sine's probe follows it; after
    /// the tones, the share of its band probe's reads (one-tone hops, or pole-pair fits)
    /// that read it; 0: nothing near the mode informs it (too little reference there, a fit
    /// that never validated, or no probe), and its estimate holds.
    pub confidence: [f64; MAX_NOTCHES],
}

impl Default for NotchSet {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Default for ExcitationPlan {
    fn default() -> Self {
        Self::EMPTY
    }
}

/// The recorder's progress, recorder → plant (lockstep waits on it so the recording is
/// complete), recorder.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/RecorderStatus")
)]
pub struct RecorderStatus {
    /// Sensor samples up to this cycle are in the recorder's hands.
    pub next_cycle: u64,
    /// CLOCK_MONOTONIC at publish, ns.
    pub publish_ns: u64,
    /// Messages lost so far (sequence gaps and full queues).
    pub gaps: u64,
}

/// The plant's ground truth: its resonances at `cycle` (natural frequency and damping of
/// each mode), plant → recorder, ten times a second.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/PlantTruth")
)]
pub struct PlantTruth {
    /// The cycle it describes.
    pub cycle: u64,
    /// CLOCK_MONOTONIC at publish, ns.
    pub publish_ns: u64,
    /// Number of modes in use.
    pub count: u32,
    /// Explicit padding.
    pub _pad: u32,
    /// Natural frequency per mode, Hz.
    pub natural_hz: [f64; MAX_NOTCHES],
    /// Damping ratio per mode.
    pub zeta: [f64; MAX_NOTCHES],
}

/// Bits of [`CycleRecord::contents`].
pub mod contents {
    /// `sensor` holds Sensor(cycle).
    pub const SENSOR: u32 = 1;
    /// `drive` holds a Drive (Drive(cycle), or a late drive the plant discarded).
    pub const DRIVE: u32 = 2;
}

/// The plant's tap: one cycle as the plant saw it, plant → detector, recorder (and later
/// monitors). Published once Drive(k) is in or its deadline passed, so the loop's two hops
/// keep one subscriber each and nobody off the loop is on its critical path. A drive that
/// came after its deadline is forwarded in a record of its own (`contents` = DRIVE only).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/CycleRecord")
)]
pub struct CycleRecord {
    /// Cycle index k.
    pub cycle: u64,
    /// CLOCK_MONOTONIC at publish, ns.
    pub publish_ns: u64,
    /// [`contents`] bits: which of `sensor` and `drive` hold data.
    pub contents: u32,
    /// [`flags`] bits (STOP: the run ends).
    pub flags: u32,
    /// The drive the plant applies over [kT, (k+1)T] (Drive(k), or held or ramped).
    pub applied_drive: f64,
    /// Records holding a drive the plant has put on the tap so far, this one included: a
    /// subscriber that received fewer lost the difference (a cycle whose drive never came
    /// is a loop miss, not a loss).
    pub drives_tapped: u64,
    /// Sensor(k) as published.
    pub sensor: Sensor,
    /// Drive(k) as received (zero when it did not come in time).
    pub drive: Drive,
}

/// A message of the graph: its topic (which fixes its service, its channel in a recording
/// and its place in the topology). `bytemuck::Pod`: every bit pattern is a valid value and
/// there is no padding, which is what lets its bytes be its CDR body.
pub trait Message: bytemuck::Pod + core::fmt::Debug + 'static {
    /// The topic that carries it.
    const TOPIC: crate::services::Topic;
}

macro_rules! message {
    ($($t:ty => $topic:ident),* $(,)?) => {
        $(impl Message for $t {
            const TOPIC: crate::services::Topic = crate::services::Topic::$topic;
        })*
    };
}

message!(
    Sensor => Sensor,
    Drive => Drive,
    NotchCommand => Notch,
    ExcitationCommand => Excitation,
    DetectorStatus => Status,
    RecorderStatus => Recorder,
    PlantTruth => Truth,
    CycleRecord => Tap,
);

/// Kinds of [`Event`].
pub mod event {
    /// An interlock tripped: the valve ramps to zero and the run stops.
    pub const TRIP: u32 = 1;
    /// A degraded mode began (the detector was lost; the last good notch set stays).
    pub const DEGRADED: u32 = 2;
    /// A hardware-in-the-loop link's counter at the end of the run (the bridge): `signal`
    /// names it (`link.lost`, `link.corrupt`, …), `value` is its count, `limit` the
    /// bucket's limit for `link.bucket_peak` (else 0).
    pub const LINK: u32 = 3;
}

/// Something the run's record must hold: a trip (signal, value, limit, cycle) or a degraded
/// mode, plant → recorder.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/Event")
)]
pub struct Event {
    /// The cycle it happened at.
    pub cycle: u64,
    /// CLOCK_MONOTONIC at publish, ns.
    pub publish_ns: u64,
    /// [`event`] kind.
    pub kind: u32,
    /// Explicit padding.
    pub _pad: u32,
    /// The signal's value.
    pub value: f64,
    /// The limit it crossed.
    pub limit: f64,
    /// The signal's name, ASCII, zero-padded.
    pub signal: [u8; 32],
}

impl Event {
    /// An event of `kind` naming `signal` (cut to 32 bytes).
    pub fn new(kind: u32, cycle: u64, signal: &str, value: f64, limit: f64) -> Self {
        Self {
            cycle,
            kind,
            value,
            limit,
            signal: pack_name(signal),
            ..Self::default()
        }
    }

    /// The signal's name.
    pub fn signal(&self) -> String {
        unpack_name(&self.signal)
    }
}

/// A name as ASCII, zero-padded (cut to 32 bytes).
fn pack_name(name: &str) -> [u8; 32] {
    let mut out = [0u8; 32];
    let n = name.len().min(32);
    out[..n].copy_from_slice(&name.as_bytes()[..n]);
    out
}

/// The name of a zero-padded field.
fn unpack_name(field: &[u8; 32]) -> String {
    let end = field.iter().position(|b| *b == 0).unwrap_or(32);
    String::from_utf8_lossy(&field[..end]).into_owned()
}

message!(Event => Events);

/// Kinds of [`OperatorCommand`].
pub mod operator {
    /// Trip the run: the valve ramps to zero, the trip is named by the command's signal.
    pub const TRIP: u32 = 1;
    /// A remote recorder's progress (lockstep, paced by it): it has every cycle below
    /// the command's `cycle`.
    pub const PROGRESS: u32 = 2;
}

/// An operator's command from off the loop (a remote stop, a host's lost heartbeat),
/// monitor → plant. The plant polls it between cycles; a [`operator::TRIP`] is a trip like
/// an interlock's, named by `signal` (`remote_stop`, `host_watchdog`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("shaketable/v3/OperatorCommand")
)]
pub struct OperatorCommand {
    /// CLOCK_MONOTONIC at publish, ns.
    pub publish_ns: u64,
    /// [`operator::PROGRESS`]: the remote recorder's next cycle.
    pub cycle: u64,
    /// [`operator`] kind.
    pub kind: u32,
    /// Explicit padding.
    pub _pad: u32,
    /// The trip's value (`host_watchdog`: the heartbeat's silence, ms).
    pub value: f64,
    /// The limit it crossed (`host_watchdog`: the watchdog, ms).
    pub limit: f64,
    /// The trip's name, ASCII, zero-padded.
    pub signal: [u8; 32],
}

impl OperatorCommand {
    /// A trip named `signal` (cut to 32 bytes) at `value` against `limit`.
    pub fn trip(signal: &str, value: f64, limit: f64, publish_ns: u64) -> Self {
        Self {
            publish_ns,
            cycle: 0,
            kind: operator::TRIP,
            _pad: 0,
            value,
            limit,
            signal: pack_name(signal),
        }
    }

    /// A remote recorder's progress: it has every cycle below `next_cycle`.
    pub fn progress(next_cycle: u64, publish_ns: u64) -> Self {
        Self {
            publish_ns,
            cycle: next_cycle,
            kind: operator::PROGRESS,
            ..Self::default()
        }
    }

    /// The trip's name.
    pub fn signal(&self) -> String {
        unpack_name(&self.signal)
    }
}

message!(OperatorCommand => Operator);
