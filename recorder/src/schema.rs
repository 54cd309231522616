//! Channel schemas: each message's `#[repr(C)]` bytes are its CDR body, declared as
//! `ros2msg` so Foxglove and the official readers decode them. A CDR body is a 4-byte
//! encapsulation header (little-endian CDR: 00 01 00 00) followed by the fields, each
//! aligned to its size relative to the body start; every message here is a sequence of
//! naturally aligned little-endian fields with explicit padding, which is exactly that.

use protocol::Message;
use protocol::services::Topic;
use protocol::wire::layout::{DRIVE, SENSOR};

const BIQUAD: &str =
    "float64 alpha2\nfloat64 alpha1\nfloat64 alpha0\nfloat64 beta1\nfloat64 beta0\n";
const NOTCH_SET: &str = "uint64 effective_cycle\nuint64 sequence\nuint32 count\nuint32 pad\nshaketable_msgs/BiquadCoeffs[4] sections\nfloat64[4] centre_hz\n";
const COMPONENT: &str = "float64 f_hz\nfloat64 amplitude\nfloat64 phase_rad\n";
const PLAN: &str = "uint64 effective_cycle\nuint32 count\nuint32 pad\nshaketable_msgs/ExcitationComponent[64] components\n";
/// The line between a ros2msg schema's own definition and each nested one's (`MSG: name`).
pub const SEP: &str =
    "================================================================================\n";

/// The ros2msg schema name and text of `topic`'s message.
pub fn schema(topic: Topic) -> (&'static str, String) {
    match topic {
        // The link's tables (protocol::wire::layout) are the one source of these two: the
        // contract's C header and ROS 2 package are generated from them too.
        Topic::Sensor => ("shaketable_msgs/msg/Sensor", SENSOR.ros2msg()),
        Topic::Drive => ("shaketable_msgs/msg/Drive", DRIVE.ros2msg()),
        Topic::Notch => (
            "shaketable_msgs/msg/NotchCommand",
            format!(
                "uint64 cycle\nuint64 publish_ns\nuint64 drive_publish_ns\nshaketable_msgs/NotchSet set\n\
                 {SEP}MSG: shaketable_msgs/NotchSet\n{NOTCH_SET}{SEP}MSG: shaketable_msgs/BiquadCoeffs\n{BIQUAD}"
            ),
        ),
        Topic::Excitation => (
            "shaketable_msgs/msg/ExcitationCommand",
            format!(
                "uint64 cycle\nuint64 publish_ns\nuint64 drive_publish_ns\nshaketable_msgs/ExcitationPlan plan\n\
                 {SEP}MSG: shaketable_msgs/ExcitationPlan\n{PLAN}{SEP}MSG: shaketable_msgs/ExcitationComponent\n{COMPONENT}"
            ),
        ),
        Topic::Status => (
            "shaketable_msgs/msg/DetectorStatus",
            "uint64 next_cycle\nuint64 publish_ns\nuint64 drive_publish_ns\nuint64 gaps\nuint64 notch_sets\n\
             uint64 plans\nuint32 flags\nuint32 count\nfloat64[4] estimate_hz\nfloat64[4] centre_hz\nfloat64[4] amplitude\n\
             uint64 known_through_cycle\nfloat64[4] confidence\n"
                .into(),
        ),
        Topic::Truth => (
            "shaketable_msgs/msg/PlantTruth",
            "uint64 cycle\nuint64 publish_ns\nuint32 count\nuint32 pad\nfloat64[4] natural_hz\nfloat64[4] zeta\n"
                .into(),
        ),
        Topic::Recorder => (
            "shaketable_msgs/msg/RecorderStatus",
            "uint64 next_cycle\nuint64 publish_ns\nuint64 gaps\n".into(),
        ),
        Topic::Events => (
            "shaketable_msgs/msg/Event",
            "uint64 cycle\nuint64 publish_ns\nuint32 kind\nuint32 pad\nfloat64 value\nfloat64 limit\nuint8[32] signal\n".into(),
        ),
        Topic::Operator => (
            "shaketable_msgs/msg/OperatorCommand",
            "uint64 publish_ns\nuint64 cycle\nuint32 kind\nuint32 pad\nfloat64 value\nfloat64 limit\nuint8[32] signal\n".into(),
        ),
        Topic::Tap => (
            "shaketable_msgs/msg/CycleRecord",
            format!(
                "uint64 cycle\nuint64 publish_ns\nuint32 contents\nuint32 flags\nfloat64 applied_drive\nuint64 drives_tapped\n\
                 shaketable_msgs/Sensor sensor\nshaketable_msgs/Drive drive\n\
                 {SEP}MSG: shaketable_msgs/Sensor\n{}{SEP}MSG: shaketable_msgs/Drive\n{}",
                schema(Topic::Sensor).1,
                schema(Topic::Drive).1
            ),
        ),
    }
}

/// Little-endian CDR encapsulation header.
pub const CDR_HEADER: [u8; 4] = [0, 1, 0, 0];

/// The CDR body of a message: header + its bytes. A [`Message`] is `bytemuck::Pod` (no
/// padding, every byte initialised), checked by the compiler, so its bytes are its body.
pub fn cdr<T: Message>(value: &T, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&CDR_HEADER);
    out.extend_from_slice(bytemuck::bytes_of(value));
}

/// The message of a CDR body, if it has the header and the exact size (any alignment).
pub fn from_cdr<T: Message>(body: &[u8]) -> Option<T> {
    let rest = body.strip_prefix(&CDR_HEADER)?;
    bytemuck::try_pod_read_unaligned(rest).ok()
}

/// Size in bytes of a ros2msg definition (fixed-size fields and arrays only), following
/// nested `MSG:` sections: an independent count to hold against `size_of`.
pub fn schema_size(text: &str) -> Option<usize> {
    let mut sections = text.split(SEP);
    let main = sections.next()?;
    let nested: Vec<(&str, &str)> = sections
        .filter_map(|s| {
            let (head, body) = s.split_once('\n')?;
            Some((head.strip_prefix("MSG: ")?, body))
        })
        .collect();
    fn size(body: &str, nested: &[(&str, &str)]) -> Option<usize> {
        let mut total = 0;
        for line in body.lines().filter(|l| !l.trim().is_empty()) {
            let ty = line.split_whitespace().next()?;
            let (base, n) = match ty.split_once('[') {
                Some((b, rest)) => (b, rest.trim_end_matches(']').parse::<usize>().ok()?),
                None => (ty, 1),
            };
            let one = match base {
                "uint64" | "int64" | "float64" => 8,
                "uint32" | "int32" | "float32" => 4,
                "uint8" | "int8" => 1,
                other => size(nested.iter().find(|(name, _)| *name == other)?.1, nested)?,
            };
            total += one * n;
        }
        Some(total)
    }
    size(main, &nested)
}
