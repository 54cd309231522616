//! `include/shaketable_io.h`: the contract as C, for a far end written against it (an I/O
//! box's firmware, a real-time target). Packed structs with every offset asserted at
//! compile time, the constants and bits, and a CRC-32 that needs nothing but `<stdint.h>`.

use protocol::wire::layout::{Bit, DRIVE, FLAG_BITS, HEADER, Layout, SENSOR, STATUS_BITS};
use protocol::wire::packet::{
    self, CRC_BYTES, HEADER_BYTES, LAYOUT_FINGERPRINT, MAGIC, MAJOR, MAX_PACKET_BYTES, MINOR,
};

/// The C struct name of a layout.
pub fn c_name(l: &Layout) -> String {
    let mut s = String::from("shaketable_io_");
    for (i, ch) in l.name.chars().enumerate() {
        if ch.is_uppercase() && i > 0 {
            s.push('_');
        }
        s.push(ch.to_ascii_lowercase());
    }
    s
}

fn wrap(doc: &str) -> String {
    doc.replace("*/", "* /")
}

fn structure(l: &Layout) -> String {
    let name = c_name(l);
    let mut s = format!("/* {} */\ntypedef struct {name} {{\n", wrap(l.doc));
    for f in l.fields {
        let unit = if f.unit.is_empty() {
            String::new()
        } else {
            format!(" [{}]", f.unit)
        };
        s += &format!(
            "    {} {}; /* @{}{unit} {} */\n",
            f.scalar.c(),
            f.name,
            f.offset,
            wrap(f.doc)
        );
    }
    s += &format!("}} {name};\n\n");
    s += &format!(
        "_Static_assert(sizeof({name}) == {}, \"{name}: {} bytes\");\n",
        l.size, l.size
    );
    for f in l.fields {
        s += &format!(
            "_Static_assert(offsetof({name}, {}) == {}, \"{name}.{}\");\n",
            f.name, f.offset, f.name
        );
    }
    s + "\n"
}

fn bits(prefix: &str, table: &[Bit]) -> String {
    table
        .iter()
        .map(|b| {
            format!(
                "#define SHAKETABLE_IO_{prefix}_{} 0x{:X}u /* {} */\n",
                b.name,
                b.value,
                wrap(b.doc)
            )
        })
        .collect()
}

/// The header's text.
pub fn header() -> String {
    let mut s = format!(
        "/* shaketable_io.h: the shaketable hardware-in-the-loop wire contract, protocol {MAJOR}.{MINOR}.\n * {}\n * See CONTRACT.md beside this directory for the timing and fault rules. */\n",
        super::GENERATED
    );
    s += "#ifndef SHAKETABLE_IO_H\n#define SHAKETABLE_IO_H\n\n#include <stddef.h>\n#include <stdint.h>\n\n";
    s += "/* Every field is little-endian on the wire: a big-endian far end swaps each one. */\n";
    s += &format!("#define SHAKETABLE_IO_MAGIC 0x{MAGIC:08X}u /* the bytes \"STIO\" */\n");
    s += &format!("#define SHAKETABLE_IO_MAJOR {MAJOR}u\n#define SHAKETABLE_IO_MINOR {MINOR}u\n");
    s += &format!(
        "#define SHAKETABLE_IO_LAYOUT 0x{LAYOUT_FINGERPRINT:08X}u /* CRC-32 of the three layouts below */\n"
    );
    s += &format!(
        "#define SHAKETABLE_IO_KIND_SENSOR {}u\n#define SHAKETABLE_IO_KIND_DRIVE {}u\n",
        packet::kind::SENSOR,
        packet::kind::DRIVE
    );
    s += &format!(
        "#define SHAKETABLE_IO_HEADER_BYTES {HEADER_BYTES}u\n#define SHAKETABLE_IO_CRC_BYTES {CRC_BYTES}u\n#define SHAKETABLE_IO_SENSOR_PACKET_BYTES {}u\n#define SHAKETABLE_IO_DRIVE_PACKET_BYTES {}u\n#define SHAKETABLE_IO_MAX_PACKET_BYTES {MAX_PACKET_BYTES}u\n\n",
        HEADER_BYTES + SENSOR.size + CRC_BYTES,
        HEADER_BYTES + DRIVE.size + CRC_BYTES,
    );
    s += "/* The header's status bits. */\n";
    s += &bits("STATUS", &STATUS_BITS);
    s += "\n/* The flags bits of Sensor and Drive. */\n";
    s += &bits("FLAG", &FLAG_BITS);
    s += "\n#pragma pack(push, 1)\n\n";
    for l in [HEADER, SENSOR, DRIVE] {
        s += &structure(&l);
    }
    s += "#pragma pack(pop)\n\n";
    s += "/* CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, initial and final XOR\n * 0xFFFFFFFF: zlib's) of n bytes. A packet's last four bytes are the CRC-32 of the\n * bytes before them, little-endian. */\n";
    s += "static inline uint32_t shaketable_io_crc32(const uint8_t *p, size_t n) {\n    uint32_t crc = 0xFFFFFFFFu;\n    for (size_t i = 0; i < n; i++) {\n        crc ^= p[i];\n        for (int b = 0; b < 8; b++) {\n            crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));\n        }\n    }\n    return ~crc;\n}\n\n";
    s += "#endif /* SHAKETABLE_IO_H */\n";
    s
}
