//! The wire layout: sizes and offsets are fixed (no implicit padding), and every type name
//! carries the protocol version.

use iceoryx2::prelude::ZeroCopySend;
use shaketable_protocol::*;
use std::mem::{align_of, offset_of, size_of};

fn type_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: only reads the name the derive put in.
    unsafe { <T as ZeroCopySend>::type_name() }
}

#[test]
fn every_type_name_carries_the_protocol_version() {
    let prefix = format!("shaketable/v{PROTOCOL_VERSION}/");
    for name in [
        type_name::<Sensor>(),
        type_name::<Drive>(),
        type_name::<NotchCommand>(),
        type_name::<ExcitationCommand>(),
        type_name::<DetectorStatus>(),
        type_name::<NotchSet>(),
        type_name::<ExcitationPlan>(),
        type_name::<CycleRecord>(),
        type_name::<Event>(),
        type_name::<PlantTruth>(),
        type_name::<RecorderStatus>(),
    ] {
        assert!(name.starts_with(&prefix), "{name} lacks {prefix}");
    }
}

#[test]
fn sizes_are_sums_of_fields_without_holes() {
    // Hand-counted field sizes: 8-byte fields and u32 pairs.
    assert_eq!(size_of::<Sensor>(), 6 * 8 + 2 * 4 + 7 * 8);
    assert_eq!(size_of::<Drive>(), 4 * 8 + 2 * 4 + 8 * 8);
    assert_eq!(size_of::<BiquadCoeffs>(), 5 * 8);
    assert_eq!(
        size_of::<NotchSet>(),
        2 * 8 + 2 * 4 + MAX_NOTCHES * (40 + 8)
    );
    assert_eq!(size_of::<ExcitationPlan>(), 8 + 2 * 4 + MAX_EXCITATION * 24);
    assert_eq!(size_of::<NotchCommand>(), 3 * 8 + size_of::<NotchSet>());
    assert_eq!(
        size_of::<ExcitationCommand>(),
        3 * 8 + size_of::<ExcitationPlan>()
    );
    assert_eq!(
        size_of::<DetectorStatus>(),
        6 * 8 + 2 * 4 + 3 * MAX_NOTCHES * 8 + 8 + MAX_NOTCHES * 8
    );
    assert_eq!(
        size_of::<CycleRecord>(),
        2 * 8 + 2 * 4 + 2 * 8 + size_of::<Sensor>() + size_of::<Drive>()
    );
    assert_eq!(offset_of!(CycleRecord, sensor), 40);
    assert_eq!(size_of::<Event>(), 2 * 8 + 2 * 4 + 2 * 8 + 32);
    assert_eq!(offset_of!(Sensor, displacement_m), 56);
    assert_eq!(offset_of!(Drive, drive), 40);
    for a in [
        align_of::<Sensor>(),
        align_of::<Drive>(),
        align_of::<NotchCommand>(),
    ] {
        assert_eq!(a, 8);
    }
}

#[test]
fn every_message_names_its_own_topic_once() {
    use services::Topic;
    let topics = [
        Sensor::TOPIC,
        Drive::TOPIC,
        NotchCommand::TOPIC,
        ExcitationCommand::TOPIC,
        DetectorStatus::TOPIC,
        RecorderStatus::TOPIC,
        PlantTruth::TOPIC,
        CycleRecord::TOPIC,
        Event::TOPIC,
        OperatorCommand::TOPIC,
    ];
    for t in Topic::ALL {
        assert_eq!(topics.iter().filter(|x| **x == t).count(), 1, "{t:?}");
    }
}

#[test]
fn run_ids_are_checked_and_names_carry_them() {
    assert!(services::valid_run_id("t-12_ab"));
    assert!(!services::valid_run_id(""));
    assert!(!services::valid_run_id("a/b"));
    assert_eq!(
        services::topic_service("r1", services::Topic::Drive),
        "shaketable/r1/drive"
    );
}
