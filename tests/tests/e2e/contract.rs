//! The generated contract is current, matches the Rust types byte for byte, and a C far end
//! built against the header alone exchanges packets with the Rust codec.

use std::path::PathBuf;

use shaketable_tests::procs::scratch;
use std::process::Command;

use protocol::wire::packet::{self, MAX_PACKET_BYTES};
use protocol::wire::{PacketHeader, Payload, decode, encode};
use protocol::{Drive, Sensor};

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../contract")
}

#[test]
fn the_committed_contract_is_what_the_tables_generate() {
    let _machine = shaketable_tests::procs::shared();
    let stale = shaketable_contract::stale(&dir());
    assert!(
        stale.is_empty(),
        "stale under contract/: {stale:?}; run `cargo run -p shaketable-contract -- write` and commit"
    );
    // And nothing generated is left over from an older set of types.
    let msgs: Vec<_> = std::fs::read_dir(dir().join("shaketable_msgs/msg"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        msgs.len(),
        shaketable_contract::ros2::definitions().len(),
        "{msgs:?}"
    );
}

#[test]
fn every_msg_definition_has_the_size_of_its_rust_type() {
    let _machine = shaketable_tests::procs::shared();
    let defs = shaketable_contract::ros2::definitions();
    let sizes = [
        ("Sensor", size_of::<Sensor>()),
        ("Drive", size_of::<Drive>()),
        ("NotchCommand", size_of::<protocol::NotchCommand>()),
        ("NotchSet", size_of::<protocol::NotchSet>()),
        ("BiquadCoeffs", size_of::<protocol::BiquadCoeffs>()),
        (
            "ExcitationCommand",
            size_of::<protocol::ExcitationCommand>(),
        ),
        ("ExcitationPlan", size_of::<protocol::ExcitationPlan>()),
        (
            "ExcitationComponent",
            size_of::<protocol::ExcitationComponent>(),
        ),
        ("DetectorStatus", size_of::<protocol::DetectorStatus>()),
        ("RecorderStatus", size_of::<protocol::RecorderStatus>()),
        ("PlantTruth", size_of::<protocol::PlantTruth>()),
        ("CycleRecord", size_of::<protocol::CycleRecord>()),
        ("Event", size_of::<protocol::Event>()),
        ("OperatorCommand", size_of::<protocol::OperatorCommand>()),
    ];
    assert_eq!(defs.len(), sizes.len(), "{:?}", defs.keys());
    for (name, size) in sizes {
        // Nested types are named with their package: make the text self-contained.
        let mut text = defs[name].clone();
        for (other, body) in &defs {
            text += &format!(
                "{}MSG: shaketable_msgs/{other}\n{body}",
                recorder::schema::SEP
            );
        }
        assert_eq!(recorder::schema::schema_size(&text), Some(size), "{name}");
    }
}

#[test]
fn the_header_declares_every_field_at_the_rust_offset() {
    let _machine = shaketable_tests::procs::shared();
    let h = std::fs::read_to_string(dir().join("include/shaketable_io.h")).unwrap();
    for l in protocol::wire::layout::LAYOUTS {
        let c = shaketable_contract::c_header::c_name(&l);
        assert!(h.contains(&format!("sizeof({c}) == {}", l.size)), "{c}");
        for f in l.fields {
            assert!(
                h.contains(&format!("offsetof({c}, {}) == {},", f.name, f.offset)),
                "{c}.{}",
                f.name
            );
        }
    }
}

/// A scratch directory for `test` and the C far end compiled into it.
fn far_end(test: &str) -> (PathBuf, PathBuf) {
    let d = scratch(&format!("contract-{test}"));
    let out = d.join("far_end");
    shaketable_tests::cc::compile(&dir().join("tests/far_end.c"), &out);
    (d, out)
}

#[test]
fn a_c_far_end_built_against_the_header_decodes_a_rust_packet_and_answers() {
    let _machine = shaketable_tests::procs::shared();
    let (d, exe) = far_end("c");
    let sensor = Sensor {
        cycle: 123_456,
        deadline_misses: 9,
        flags: protocol::flags::HELD | protocol::flags::RAMP_DOWN,
        displacement_m: 1.25e-3,
        velocity_m_s: -0.031,
        acceleration_m_s2: std::f64::consts::E,
        specimen_acceleration_m_s2: -std::f64::consts::PI,
        load_pressure_pa: 2.1e6,
        spool_a: 1e-4,
        applied_drive: 0.1,
        ..Sensor::default()
    };
    let header = PacketHeader {
        session: 0xABCD_EF01_2345,
        sequence: 42,
        echo: 41,
        cycle: sensor.cycle,
        sent_ns: 99,
        status: packet::status::VALVE_ENABLED | packet::status::WATCHDOG,
        ..PacketHeader::default()
    };
    let mut buf = [0u8; MAX_PACKET_BYTES];
    let n = encode(&header, &Payload::Sensor(sensor), &mut buf);
    std::fs::write(d.join("sensor.bin"), &buf[..n]).unwrap();
    let out = Command::new(&exe)
        .arg(d.join("sensor.bin"))
        .arg(d.join("drive.bin"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let get = |k: &str| -> String {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{k}=")))
            .unwrap_or_else(|| panic!("{k} in {text}"))
            .to_string()
    };
    assert_eq!(get("session"), header.session.to_string());
    assert_eq!(get("sequence"), "42");
    assert_eq!(get("echo"), "41");
    assert_eq!(get("cycle"), "123456");
    assert_eq!(
        get("status"),
        (packet::status::VALVE_ENABLED | packet::status::WATCHDOG).to_string()
    );
    assert_eq!(get("deadline_misses"), "9");
    assert_eq!(
        get("flags"),
        (protocol::flags::HELD | protocol::flags::RAMP_DOWN).to_string()
    );
    for (k, v) in [
        ("displacement_m", sensor.displacement_m),
        ("velocity_m_s", sensor.velocity_m_s),
        ("acceleration_m_s2", sensor.acceleration_m_s2),
        (
            "specimen_acceleration_m_s2",
            sensor.specimen_acceleration_m_s2,
        ),
        ("load_pressure_pa", sensor.load_pressure_pa),
        ("spool_a", sensor.spool_a),
        ("applied_drive", sensor.applied_drive),
    ] {
        assert_eq!(
            get(k).parse::<f64>().unwrap(),
            v,
            "{k}: %.17g round-trips exactly"
        );
    }
    let reply = std::fs::read(d.join("drive.bin")).unwrap();
    let p = decode(&reply).unwrap_or_else(|e| panic!("the C far end's drive packet: {e}"));
    assert_eq!(
        (
            p.header.session,
            p.header.sequence,
            p.header.echo,
            p.header.cycle
        ),
        (77, 1, 42, 123_456)
    );
    assert_eq!(p.header.status, packet::status::VALVE_ENABLED);
    let Payload::Drive(drive) = p.payload else {
        panic!("{:?}", p.payload)
    };
    assert_eq!(drive.cycle, 123_456);
    assert_eq!(drive.flags, protocol::flags::SAFE_STOP);
    assert_eq!(drive.drive, -0.2);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_corrupted_packet_fails_the_c_far_ends_crc() {
    let _machine = shaketable_tests::procs::shared();
    // The header's bitwise CRC-32 and crc32fast (table/SIMD) are two implementations; the
    // test above has each accept the other's packet, this one has C refuse a corrupt one.
    let (d, exe) = far_end("crc");
    let mut buf = [0u8; MAX_PACKET_BYTES];
    let n = encode(
        &PacketHeader {
            session: 3,
            sequence: 1,
            ..Default::default()
        },
        &Payload::Sensor(Sensor::default()),
        &mut buf,
    );
    let mut bad = buf;
    bad[100] ^= 0x40;
    std::fs::write(d.join("bad.bin"), &bad[..n]).unwrap();
    let out = Command::new(&exe)
        .arg(d.join("bad.bin"))
        .arg(d.join("never.bin"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert_eq!(String::from_utf8_lossy(&out.stderr).trim(), "far_end: CRC");
    assert_eq!(crc32fast::hash(b"123456789"), 0xCBF4_3926);
    let _ = std::fs::remove_dir_all(&d);
}
