//! The byte layout of what crosses a hardware-in-the-loop link, as data: one table per
//! type, each field's offset taken from the Rust type itself (`offset_of!`), so the C
//! header, the contract document and the ROS 2 definitions generated from these tables
//! cannot drift from the types the processes exchange.

use core::mem::{offset_of, size_of};

use crate::messages::{Drive, Sensor};
use crate::wire::packet::PacketHeader;

/// A field's scalar type (little-endian on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    /// Unsigned 16-bit.
    U16,
    /// Unsigned 32-bit.
    U32,
    /// Unsigned 64-bit.
    U64,
    /// IEEE 754 binary64.
    F64,
}

impl Scalar {
    /// Size in bytes.
    pub const fn size(self) -> usize {
        match self {
            Scalar::U16 => 2,
            Scalar::U32 => 4,
            Scalar::U64 | Scalar::F64 => 8,
        }
    }

    /// The ros2msg type name.
    pub const fn ros2msg(self) -> &'static str {
        match self {
            Scalar::U16 => "uint16",
            Scalar::U32 => "uint32",
            Scalar::U64 => "uint64",
            Scalar::F64 => "float64",
        }
    }

    /// The C type name (`<stdint.h>`).
    pub const fn c(self) -> &'static str {
        match self {
            Scalar::U16 => "uint16_t",
            Scalar::U32 => "uint32_t",
            Scalar::U64 => "uint64_t",
            Scalar::F64 => "double",
        }
    }
}

/// One field of a [`Layout`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Its name on the wire (the Rust name, `_pad` written `pad`).
    pub name: &'static str,
    /// Its type.
    pub scalar: Scalar,
    /// Byte offset from the start of the type (the Rust type's own, `offset_of!`).
    pub offset: usize,
    /// Unit and scaling ("" for counts, bits and indices).
    pub unit: &'static str,
    /// What it is.
    pub doc: &'static str,
}

/// A fixed-size type's fields, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Its name (the ROS 2 message name, the C struct's suffix).
    pub name: &'static str,
    /// `size_of` the Rust type.
    pub size: usize,
    /// What it is.
    pub doc: &'static str,
    /// Every field, in order.
    pub fields: &'static [Field],
}

impl Layout {
    /// The ros2msg definition (one `type name` line per field), as the recorder writes
    /// the channel's schema.
    pub fn ros2msg(&self) -> String {
        self.fields
            .iter()
            .map(|f| format!("{} {}\n", f.scalar.ros2msg(), f.name))
            .collect()
    }

    /// Fields that do not follow each other without a gap, or do not end at `size`:
    /// `None` when the layout is packed (every field where the previous one ends).
    pub fn gap(&self) -> Option<String> {
        let mut at = 0;
        for f in self.fields {
            if f.offset != at {
                return Some(format!(
                    "{}.{} at {} (expected {at})",
                    self.name, f.name, f.offset
                ));
            }
            at += f.scalar.size();
        }
        (at != self.size).then(|| format!("{} ends at {at}, size {}", self.name, self.size))
    }

    /// The canonical text the layout fingerprint is taken over: `name:type@offset;` for
    /// every field, then the size.
    pub fn canonical(&self) -> String {
        let mut s = format!("{}{{", self.name);
        for f in self.fields {
            s += &format!("{}:{}@{};", f.name, f.scalar.ros2msg(), f.offset);
        }
        s + &format!("}}{}", self.size)
    }
}

macro_rules! layout {
    ($ty:ty, $name:literal, $doc:literal, [$($field:ident $(as $wire:literal)?: $scalar:ident, $unit:literal, $fdoc:literal;)*]) => {
        Layout {
            name: $name,
            size: size_of::<$ty>(),
            doc: $doc,
            fields: &[$(Field {
                name: layout!(@name $field $($wire)?),
                scalar: Scalar::$scalar,
                offset: offset_of!($ty, $field),
                unit: $unit,
                doc: $fdoc,
            },)*],
        }
    };
    (@name $field:ident $wire:literal) => { $wire };
    (@name $field:ident) => { stringify!($field) };
}

/// The packet header (see [`PacketHeader`]).
pub const HEADER: Layout = layout!(PacketHeader, "PacketHeader",
    "Every packet's first 64 bytes, either direction. `magic`, `major` and `minor` stay at bytes 0-7 in every version.",
    [
    magic: U32, "", "`SHAKETABLE_IO_MAGIC`, the bytes \"STIO\" (0x4F495453 read little-endian).";
    major: U16, "", "Protocol major version: a packet of another major is refused.";
    minor: U16, "", "Protocol minor version: told in the refusal with the major.";
    layout: U32, "", "CRC-32 of the header's, Sensor's and Drive's layouts (`SHAKETABLE_IO_LAYOUT`): another layout is refused.";
    kind: U16, "", "`SHAKETABLE_IO_KIND_SENSOR` (far end to host) or `SHAKETABLE_IO_KIND_DRIVE` (host to far end).";
    payload_len: U16, "bytes", "Size of the payload that follows the header: 112 (Sensor) or 104 (Drive).";
    session: U64, "", "Random per start of the sending end, never 0: a new value is a restart, not a gap.";
    sequence: U64, "", "Per direction and session: 1 for the first packet, +1 for each after.";
    echo: U64, "", "The `sequence` of the last packet this end received from the other (0: none yet).";
    cycle: U64, "", "The cycle index k the payload belongs to.";
    sent_ns: U64, "ns", "The sender's CLOCK_MONOTONIC when it sent the packet (its own clock, not comparable across hosts).";
    status: U32, "", "`SHAKETABLE_IO_STATUS_*` bits of the sender.";
    _pad as "pad": U32, "", "0.";
    ]
);

/// Sensor(k), far end → host: the payload of a `SENSOR` packet.
pub const SENSOR: Layout = layout!(Sensor, "Sensor",
    "The transducers at t = kT. A far end fills the measured fields, `deadline_misses`, `flags` and `applied_drive`; the timing fields are its own clock's (0 if it has none); the host's bridge rewrites `publish_ns` and `drive_receive_ns` on its side.",
    [
    cycle: U64, "", "Cycle index k.";
    publish_ns: U64, "ns", "CLOCK_MONOTONIC at publish (the host's, once the bridge has it).";
    scheduled_ns: U64, "ns", "The sender's scheduled wake-up kT (0: none).";
    wake_ns: U64, "ns", "The sender's actual wake-up (0: none); minus `scheduled_ns`, its jitter.";
    deadline_misses: U64, "", "Cycles in which the drive did not arrive in time, so far.";
    drive_receive_ns: U64, "ns", "When the drive of cycle k - 1 was in hand (0: it did not come in time).";
    flags: U32, "", "`SHAKETABLE_IO_FLAG_*` bits (held, ramp-down, fault, stop).";
    _pad as "pad": U32, "", "0.";
    displacement_m: F64, "m", "Table displacement x_p.";
    velocity_m_s: F64, "m/s", "Table velocity.";
    acceleration_m_s2: F64, "m/s^2", "Table acceleration (the controlled quantity).";
    specimen_acceleration_m_s2: F64, "m/s^2", "Specimen acceleration.";
    load_pressure_pa: F64, "Pa", "Actuator load pressure p_L.";
    spool_a: F64, "A-equivalent", "Servo-valve spool position, in valve-current amperes.";
    applied_drive: F64, "normalised, +/-1 full scale", "The drive the valve had over the previous period (held or ramped on misses).";
    ]
);

/// Drive(k), host → far end: the payload of a `DRIVE` packet.
pub const DRIVE: Layout = layout!(Drive, "Drive",
    "The valve command for [kT, (k+1)T], answering Sensor(k). A far end applies `drive` and may ignore the rest (the controller's own signals, for the recording).",
    [
    cycle: U64, "", "Cycle index k (the Sensor(k) it answers).";
    publish_ns: U64, "ns", "The host's CLOCK_MONOTONIC at publish.";
    sensor_publish_ns: U64, "ns", "Echo: Sensor(k).publish_ns.";
    receive_ns: U64, "ns", "When the controller had Sensor(k) in hand (host clock).";
    flags: U32, "", "`SHAKETABLE_IO_FLAG_*` bits (safe stop, sine abort, stop).";
    notch_sequence: U32, "", "Sequence number of the notch set in effect (0: none yet).";
    drive: F64, "normalised, +/-1 full scale", "The valve command, within +/- the drive limit.";
    reference_m_s2: F64, "m/s^2", "Reference acceleration a_r (eq 1).";
    reference_velocity_m_s: F64, "m/s", "Reference velocity.";
    reference_displacement_m: F64, "m", "Reference displacement.";
    tracking_error_m_s2: F64, "m/s^2", "Tracking error a_r - a.";
    excitation: F64, "normalised", "Excitation added at the valve (eq 23).";
    tvc: F64, "normalised", "The TVC's output before the notches.";
    acceleration_m_s2: F64, "m/s^2", "Echo: Sensor(k).acceleration_m_s2.";
    ]
);

/// Every type on the link, in the order the fingerprint covers them.
pub const LAYOUTS: [Layout; 3] = [HEADER, SENSOR, DRIVE];

/// A named bit of a `flags` or `status` field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bit {
    /// Its name (the constant's).
    pub name: &'static str,
    /// Its value.
    pub value: u32,
    /// What it means.
    pub doc: &'static str,
}

/// The `flags` bits of Sensor and Drive ([`crate::flags`]).
pub const FLAG_BITS: [Bit; 7] = {
    use crate::flags::*;
    [
        Bit {
            name: "STOP",
            value: STOP,
            doc: "The run ends: the last message of its stream.",
        },
        Bit {
            name: "SAFE_STOP",
            value: SAFE_STOP,
            doc: "Drive: the controller is in its safe state (drive 0).",
        },
        Bit {
            name: "HELD",
            value: HELD,
            doc: "Sensor: the previous drive was held through the last period (a deadline miss).",
        },
        Bit {
            name: "RAMP_DOWN",
            value: RAMP_DOWN,
            doc: "Sensor: the valve ramps to zero (too many consecutive misses, or a fault).",
        },
        Bit {
            name: "FAULT",
            value: FAULT,
            doc: "Sensor: a fault is latched (non-finite or out-of-range drive, an interlock).",
        },
        Bit {
            name: "SINE_ABORT",
            value: SINE_ABORT,
            doc: "Drive: sine control measured a sweep outside its abort band (latched).",
        },
        Bit {
            name: "TEST_LEVEL",
            value: TEST_LEVEL,
            doc: "Drive: the reference is on its way to its test level or at it (no level ladder, or the ladder's last step taken).",
        },
    ]
};

/// The header's `status` bits ([`crate::wire::packet::status`]).
pub const STATUS_BITS: [Bit; 5] = {
    use crate::wire::packet::status::*;
    [
        Bit {
            name: "WATCHDOG",
            value: WATCHDOG,
            doc: "The sender's watchdog expired: the far end holds or ramps its output; the host has not heard from the far end within its watchdog.",
        },
        Bit {
            name: "INTERLOCK",
            value: INTERLOCK,
            doc: "One of the sender's interlocks tripped.",
        },
        Bit {
            name: "VALVE_ENABLED",
            value: VALVE_ENABLED,
            doc: "Far end: the valve amplifier is enabled.",
        },
        Bit {
            name: "LATCHED_FAULT",
            value: LATCHED_FAULT,
            doc: "A fault is latched: outputs stay at zero until a reset.",
        },
        Bit {
            name: "RESET",
            value: RESET,
            doc: "Host to far end: clear a latched fault; honoured only while the drive is 0.",
        },
    ]
};
