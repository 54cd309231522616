//! One datagram of the link: a 64-byte [`PacketHeader`], the payload (a [`Sensor`] or a
//! [`Drive`], its `#[repr(C)]` bytes, little-endian), and a CRC-32 (IEEE 802.3, the zlib
//! and Ethernet one) of everything before it. Encoding writes into a caller's buffer and
//! decoding reads any byte slice: neither allocates, and no input panics.

use thiserror::Error;

use crate::messages::{Drive, Sensor};

/// `"STIO"` read as a little-endian u32.
pub const MAGIC: u32 = u32::from_le_bytes(*b"STIO");
/// The link's major version: the payload types' [`crate::PROTOCOL_VERSION`].
pub const MAJOR: u16 = crate::PROTOCOL_VERSION as u16;
/// The link's minor version.
pub const MINOR: u16 = 0;
/// CRC-32 of the canonical text of [`super::layout::LAYOUTS`] (a unit test recomputes it).
pub const LAYOUT_FINGERPRINT: u32 = 0x8EF4_D1E2;

/// Header size, bytes.
pub const HEADER_BYTES: usize = size_of::<PacketHeader>();
/// Trailer (CRC-32) size, bytes.
pub const CRC_BYTES: usize = 4;
/// The largest packet, bytes.
pub const MAX_PACKET_BYTES: usize =
    HEADER_BYTES + max(size_of::<Sensor>(), size_of::<Drive>()) + CRC_BYTES;

const fn max(a: usize, b: usize) -> usize {
    if a > b { a } else { b }
}

/// `kind` values.
pub mod kind {
    /// Sensor(k), far end → host.
    pub const SENSOR: u16 = 1;
    /// Drive(k), host → far end.
    pub const DRIVE: u16 = 2;
}

/// `status` bits: the sender's state.
pub mod status {
    /// The sender's watchdog expired: it holds or ramps its output (far end), or it has
    /// not heard from the far end within its watchdog (host).
    pub const WATCHDOG: u32 = 1;
    /// One of the sender's interlocks tripped.
    pub const INTERLOCK: u32 = 2;
    /// The valve amplifier is enabled (far end).
    pub const VALVE_ENABLED: u32 = 4;
    /// A fault is latched: outputs stay at zero until a reset.
    pub const LATCHED_FAULT: u32 = 8;
    /// Host → far end: clear a latched fault (honoured only while the drive is 0).
    pub const RESET: u32 = 16;
}

/// Every packet's first 64 bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct PacketHeader {
    /// [`MAGIC`].
    pub magic: u32,
    /// [`MAJOR`].
    pub major: u16,
    /// [`MINOR`].
    pub minor: u16,
    /// [`LAYOUT_FINGERPRINT`].
    pub layout: u32,
    /// A [`kind`] value.
    pub kind: u16,
    /// Payload size, bytes.
    pub payload_len: u16,
    /// Random per start of the sender, never 0.
    pub session: u64,
    /// Per direction and session, from 1.
    pub sequence: u64,
    /// The last sequence received from the other end (0: none).
    pub echo: u64,
    /// Cycle index k.
    pub cycle: u64,
    /// The sender's CLOCK_MONOTONIC at send, ns.
    pub sent_ns: u64,
    /// [`status`] bits.
    pub status: u32,
    /// 0.
    pub _pad: u32,
}

/// What a packet carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Payload {
    /// Sensor(k).
    Sensor(Sensor),
    /// Drive(k).
    Drive(Drive),
}

impl Payload {
    /// Its [`kind`] value.
    pub fn kind(&self) -> u16 {
        match self {
            Payload::Sensor(_) => kind::SENSOR,
            Payload::Drive(_) => kind::DRIVE,
        }
    }

    /// Its cycle index.
    pub fn cycle(&self) -> u64 {
        match self {
            Payload::Sensor(s) => s.cycle,
            Payload::Drive(d) => d.cycle,
        }
    }

    fn bytes(&self) -> &[u8] {
        match self {
            Payload::Sensor(s) => bytemuck::bytes_of(s),
            Payload::Drive(d) => bytemuck::bytes_of(d),
        }
    }
}

/// A decoded packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Packet {
    /// Its header.
    pub header: PacketHeader,
    /// Its payload.
    pub payload: Payload,
}

/// Why a datagram is not a packet of this contract.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum PacketError {
    /// Fewer bytes than a header and a CRC.
    #[error("{len} bytes: shorter than a header and a CRC ({} bytes)", HEADER_BYTES + CRC_BYTES)]
    TooShort {
        /// Datagram size.
        len: usize,
    },
    /// Not this contract's magic.
    #[error("magic {found:#010x}, not \"STIO\" ({MAGIC:#010x})")]
    Magic {
        /// What the first four bytes held.
        found: u32,
    },
    /// The CRC-32 does not match: the datagram was corrupted.
    #[error("CRC-32 {found:#010x}, computed {computed:#010x}: corrupt")]
    Crc {
        /// The trailer.
        found: u32,
        /// Over the bytes before it.
        computed: u32,
    },
    /// Another major version.
    #[error("protocol {major}.{minor} from the other end; this end speaks {MAJOR}.{MINOR}")]
    Version {
        /// The other end's major.
        major: u16,
        /// The other end's minor.
        minor: u16,
    },
    /// Another payload layout under the same version.
    #[error(
        "payload layout {found:#010x} from the other end; this end's is {LAYOUT_FINGERPRINT:#010x} (protocol {MAJOR}.{MINOR}): the two were built from different types"
    )]
    Layout {
        /// The other end's fingerprint.
        found: u32,
    },
    /// Not a known kind, or a payload of the wrong size for its kind.
    #[error(
        "kind {kind} with a {len}-byte payload in a {datagram}-byte datagram: not a Sensor (1, 112 bytes) or a Drive (2, 104 bytes)"
    )]
    Payload {
        /// The header's kind.
        kind: u16,
        /// The header's payload length.
        len: u16,
        /// Datagram size.
        datagram: usize,
    },
}

/// Writes `header` (its magic, versions, layout, kind and length set here) and `payload`
/// into `out`; returns the datagram's length.
pub fn encode(header: &PacketHeader, payload: &Payload, out: &mut [u8; MAX_PACKET_BYTES]) -> usize {
    let body = payload.bytes();
    let h = PacketHeader {
        magic: MAGIC,
        major: MAJOR,
        minor: MINOR,
        layout: LAYOUT_FINGERPRINT,
        kind: payload.kind(),
        payload_len: body.len() as u16,
        _pad: 0,
        ..*header
    };
    let end = HEADER_BYTES + body.len();
    out[..HEADER_BYTES].copy_from_slice(bytemuck::bytes_of(&h));
    out[HEADER_BYTES..end].copy_from_slice(body);
    let crc = crc32fast::hash(&out[..end]);
    out[end..end + CRC_BYTES].copy_from_slice(&crc.to_le_bytes());
    end + CRC_BYTES
}

/// Reads one datagram: magic, CRC, version, layout, kind and size are checked in that
/// order, and the first that fails is the error.
pub fn decode(datagram: &[u8]) -> Result<Packet, PacketError> {
    let len = datagram.len();
    if len < HEADER_BYTES + CRC_BYTES {
        return Err(PacketError::TooShort { len });
    }
    let u32_at = |i: usize| {
        u32::from_le_bytes([
            datagram[i],
            datagram[i + 1],
            datagram[i + 2],
            datagram[i + 3],
        ])
    };
    let found = u32_at(0);
    if found != MAGIC {
        return Err(PacketError::Magic { found });
    }
    let (found, computed) = (
        u32_at(len - CRC_BYTES),
        crc32fast::hash(&datagram[..len - CRC_BYTES]),
    );
    if found != computed {
        return Err(PacketError::Crc { found, computed });
    }
    let header: PacketHeader = bytemuck::pod_read_unaligned(&datagram[..HEADER_BYTES]);
    if header.major != MAJOR {
        return Err(PacketError::Version {
            major: header.major,
            minor: header.minor,
        });
    }
    if header.layout != LAYOUT_FINGERPRINT {
        return Err(PacketError::Layout {
            found: header.layout,
        });
    }
    let body = &datagram[HEADER_BYTES..len - CRC_BYTES];
    let wrong = PacketError::Payload {
        kind: header.kind,
        len: header.payload_len,
        datagram: len,
    };
    if body.len() != header.payload_len as usize {
        return Err(wrong);
    }
    let payload = match header.kind {
        kind::SENSOR if body.len() == size_of::<Sensor>() => {
            Payload::Sensor(bytemuck::pod_read_unaligned(body))
        }
        kind::DRIVE if body.len() == size_of::<Drive>() => {
            Payload::Drive(bytemuck::pod_read_unaligned(body))
        }
        _ => return Err(wrong),
    };
    Ok(Packet { header, payload })
}
