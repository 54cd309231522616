use super::layout::{DRIVE, HEADER, LAYOUTS, SENSOR};
use super::packet::{self, HEADER_BYTES, LAYOUT_FINGERPRINT, MAX_PACKET_BYTES};
use super::*;
use crate::messages::{Drive, Sensor};

fn sensor() -> Sensor {
    Sensor {
        cycle: 41,
        publish_ns: 1_000,
        scheduled_ns: 2_000,
        wake_ns: 2_010,
        deadline_misses: 3,
        drive_receive_ns: 990,
        flags: crate::flags::HELD,
        _pad: 0,
        displacement_m: 1.5e-3,
        velocity_m_s: -0.02,
        acceleration_m_s2: 2.75,
        specimen_acceleration_m_s2: 3.25,
        load_pressure_pa: 1.2e6,
        spool_a: 0.004,
        applied_drive: -0.125,
    }
}

fn header() -> PacketHeader {
    PacketHeader {
        session: 0xDEAD_BEEF,
        sequence: 7,
        echo: 6,
        cycle: 41,
        sent_ns: 123_456_789,
        status: packet::status::VALVE_ENABLED,
        ..PacketHeader::default()
    }
}

fn packet_of(p: &Payload) -> ([u8; MAX_PACKET_BYTES], usize) {
    let mut buf = [0u8; MAX_PACKET_BYTES];
    let n = encode(&header(), p, &mut buf);
    (buf, n)
}

#[test]
fn every_layout_is_packed_and_its_offsets_are_the_rust_types() {
    for l in LAYOUTS {
        assert_eq!(l.gap(), None, "{}", l.name);
    }
    assert_eq!(HEADER.size, 64);
    assert_eq!(SENSOR.size, 112);
    assert_eq!(DRIVE.size, 104);
    assert_eq!(packet::MAX_PACKET_BYTES, 64 + 112 + 4);
}

#[test]
fn the_fingerprint_constant_is_the_crc_of_the_layouts() {
    let text: String = LAYOUTS.iter().map(|l| l.canonical()).collect();
    let crc = crc32fast::hash(text.as_bytes());
    assert_eq!(
        LAYOUT_FINGERPRINT, crc,
        "set LAYOUT_FINGERPRINT to {crc:#010x}: the layouts changed (and bump MINOR or MAJOR)"
    );
}

#[test]
fn sensor_and_drive_ros2msg_are_the_recorders_schemas() {
    // The text recordings carry since protocol v3 (recorder/src/schema.rs before the
    // contract): a recording written before the tables decodes with the generated package.
    assert_eq!(
        SENSOR.ros2msg(),
        "uint64 cycle\nuint64 publish_ns\nuint64 scheduled_ns\nuint64 wake_ns\nuint64 deadline_misses\nuint64 drive_receive_ns\n\
         uint32 flags\nuint32 pad\nfloat64 displacement_m\nfloat64 velocity_m_s\nfloat64 acceleration_m_s2\n\
         float64 specimen_acceleration_m_s2\nfloat64 load_pressure_pa\nfloat64 spool_a\nfloat64 applied_drive\n"
    );
    assert_eq!(
        DRIVE.ros2msg(),
        "uint64 cycle\nuint64 publish_ns\nuint64 sensor_publish_ns\nuint64 receive_ns\nuint32 flags\n\
         uint32 notch_sequence\nfloat64 drive\nfloat64 reference_m_s2\nfloat64 reference_velocity_m_s\n\
         float64 reference_displacement_m\nfloat64 tracking_error_m_s2\nfloat64 excitation\nfloat64 tvc\n\
         float64 acceleration_m_s2\n"
    );
}

#[test]
fn a_sensor_and_a_drive_round_trip() {
    let s = Payload::Sensor(sensor());
    let (buf, n) = packet_of(&s);
    assert_eq!(n, 64 + 112 + 4);
    let p = decode(&buf[..n]).unwrap();
    assert_eq!(p.payload, s);
    assert_eq!(p.header.magic, u32::from_le_bytes(*b"STIO"));
    assert_eq!(&buf[..4], b"STIO");
    assert_eq!(
        (p.header.kind, p.header.payload_len),
        (packet::kind::SENSOR, 112)
    );
    assert_eq!(
        (p.header.sequence, p.header.echo, p.header.cycle),
        (7, 6, 41)
    );
    let d = Payload::Drive(Drive {
        cycle: 41,
        drive: 0.25,
        flags: 2,
        ..Drive::default()
    });
    let (buf, n) = packet_of(&d);
    assert_eq!(n, 64 + 104 + 4);
    assert_eq!(decode(&buf[..n]).unwrap().payload, d);
}

#[test]
fn the_crc_is_the_ieee_crc32_of_the_bytes_before_it() {
    // The check value of CRC-32/ISO-HDLC (zlib, Ethernet): an independent known answer.
    assert_eq!(crc32fast::hash(b"123456789"), 0xCBF4_3926);
    let (buf, n) = packet_of(&Payload::Sensor(sensor()));
    let trailer = u32::from_le_bytes(buf[n - 4..n].try_into().unwrap());
    assert_eq!(trailer, crc32fast::hash(&buf[..n - 4]));
}

#[test]
fn every_single_bit_flip_is_refused() {
    let (buf, n) = packet_of(&Payload::Sensor(sensor()));
    for bit in 0..n * 8 {
        let mut b = buf;
        b[bit / 8] ^= 1 << (bit % 8);
        let e = decode(&b[..n]).unwrap_err();
        assert!(
            matches!(e, PacketError::Magic { .. } | PacketError::Crc { .. }),
            "bit {bit}: {e}"
        );
    }
}

#[test]
fn another_version_or_layout_is_refused_with_both_named() {
    let mut buf = [0u8; MAX_PACKET_BYTES];
    let p = Payload::Sensor(sensor());
    let n = encode(&header(), &p, &mut buf);
    let reseal = |b: &mut [u8; MAX_PACKET_BYTES]| {
        let crc = crc32fast::hash(&b[..n - 4]);
        b[n - 4..n].copy_from_slice(&crc.to_le_bytes());
    };
    let mut v = buf;
    v[4..6].copy_from_slice(&9u16.to_le_bytes());
    v[6..8].copy_from_slice(&2u16.to_le_bytes());
    reseal(&mut v);
    let e = decode(&v[..n]).unwrap_err();
    assert_eq!(e, PacketError::Version { major: 9, minor: 2 });
    assert_eq!(
        e.to_string(),
        format!(
            "protocol 9.2 from the other end; this end speaks {}.0",
            crate::PROTOCOL_VERSION
        )
    );
    let mut l = buf;
    l[8..12].copy_from_slice(&0x1234_5678u32.to_le_bytes());
    reseal(&mut l);
    let e = decode(&l[..n]).unwrap_err();
    assert_eq!(e, PacketError::Layout { found: 0x1234_5678 });
    assert!(
        e.to_string().contains("0x12345678")
            && e.to_string()
                .contains(&format!("{LAYOUT_FINGERPRINT:#010x}")),
        "{e}"
    );
    let mut k = buf;
    k[12..14].copy_from_slice(&2u16.to_le_bytes()); // a Drive kind with a Sensor's size
    reseal(&mut k);
    assert!(matches!(
        decode(&k[..n]),
        Err(PacketError::Payload {
            kind: 2,
            len: 112,
            ..
        })
    ));
    assert_eq!(
        decode(&buf[..HEADER_BYTES]),
        Err(PacketError::TooShort { len: 64 })
    );
}

#[test]
fn random_bytes_of_any_length_never_panic_and_are_never_a_packet() {
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let mut buf = [0u8; 512];
    for _ in 0..20_000 {
        let len = (next() % 512) as usize;
        for b in buf[..len].iter_mut() {
            *b = next() as u8;
        }
        // Half with the magic in front, so the later checks see random input too.
        if next() % 2 == 0 && len >= 4 {
            buf[..4].copy_from_slice(b"STIO");
        }
        assert!(decode(&buf[..len]).is_err());
    }
}

#[test]
fn the_tracker_counts_loss_duplicates_reordering_and_restarts() {
    let mut t = SequenceTracker::default();
    let mut c = LinkCounters::default();
    for (session, seq, want) in [
        (5, 1, Arrival::First),
        (5, 2, Arrival::InOrder { lost: 0 }),
        (5, 5, Arrival::InOrder { lost: 2 }),
        (5, 5, Arrival::Duplicate),
        (5, 4, Arrival::Reordered),
        (5, 6, Arrival::InOrder { lost: 0 }),
        (8, 1, Arrival::Restart),
        (8, 2, Arrival::InOrder { lost: 0 }),
    ] {
        let a = t.arrive(session, seq);
        assert_eq!(a, want, "{session}/{seq}");
        SequenceTracker::count(a, false, &mut c);
    }
    assert_eq!(t.newest(), 2);
    assert_eq!(
        (c.received, c.lost, c.duplicated, c.reordered, c.restarts),
        (6, 2, 1, 1, 1)
    );
    assert_eq!(c.errors(), 4);
}

#[test]
fn the_bucket_trips_at_its_limit_and_drains_one_per_good_cycle() {
    // hm2_eth: +2 per error, -1 per good cycle, limit 10.
    let mut b = ErrorBucket::new(2, 10);
    // One error in every three cycles fills by 2 and drains by 2: it never trips.
    for _ in 0..1_000 {
        assert!(!b.error());
        b.good();
        b.good();
    }
    assert_eq!(b.level(), 0);
    for i in 1..=5 {
        assert_eq!(b.error(), i == 5, "error {i}");
    }
    b.good();
    assert!(b.tripped(), "latched");
}

#[test]
fn the_bit_tables_are_distinct_single_bits() {
    use super::layout::{FLAG_BITS, STATUS_BITS};
    for table in [&FLAG_BITS[..], &STATUS_BITS[..]] {
        let all = table.iter().fold(0u32, |acc, b| {
            assert_eq!(b.value.count_ones(), 1, "{}", b.name);
            assert_eq!(acc & b.value, 0, "{} repeats a bit", b.name);
            acc | b.value
        });
        assert_eq!(all, (1 << table.len()) - 1, "no gap in the bits");
    }
}
