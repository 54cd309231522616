//! `CONTRACT.md`: the contract in words. The field tables, constants and bits are generated
//! from the protocol's tables; the rules are this file's text.

use protocol::wire::layout::{Bit, DRIVE, FLAG_BITS, HEADER, Layout, SENSOR, STATUS_BITS};
use protocol::wire::packet::{CRC_BYTES, HEADER_BYTES, LAYOUT_FINGERPRINT, MAGIC, MAJOR, MINOR};

fn table(l: &Layout) -> String {
    let mut s = format!(
        "### {} ({} bytes)\n\n{}\n\n| offset | type | field | unit | meaning |\n|---:|---|---|---|---|\n",
        l.name, l.size, l.doc
    );
    for f in l.fields {
        s += &format!(
            "| {} | {} | `{}` | {} | {} |\n",
            f.offset,
            f.scalar.ros2msg(),
            f.name,
            if f.unit.is_empty() { "—" } else { f.unit },
            f.doc
        );
    }
    s + "\n"
}

fn bit_table(title: &str, prefix: &str, bits: &[Bit]) -> String {
    let mut s = format!("### {title}\n\n| bit | constant | meaning |\n|---:|---|---|\n");
    for b in bits {
        s += &format!(
            "| 0x{:X} | `SHAKETABLE_IO_{prefix}_{}` | {} |\n",
            b.value, b.name, b.doc
        );
    }
    s + "\n"
}

const RULES: &str = r#"## A run

1. **Hello.** The host's bridge opens a run with a Drive of `cycle` 0, a drive of 0 and
   `status` RESET (its first packet, `sequence` 1), sent every 50 ms until the far end
   answers. An idle far end takes the sender as the run's host (a latched fault is cleared
   by it); a far end in a run ignores a hello from anyone else.
2. **Sensor(0)** is the answer: in real time at the far end's first tick, 1 ms after the
   hello, with `scheduled_ns` set; in lockstep at once, with `scheduled_ns` 0. The host
   refuses a far end whose mode is not its own, naming both.
3. **Cycles** as below, until the host's **last Drive**: `flags` STOP and a drive of 0
   (sent three times; `status` LATCHED_FAULT when the host tripped). The far end ramps to
   zero from what it holds, reports the run, and waits for the next hello.
4. **Lockstep** has no clock: the far end samples and sends Sensor(k + 1) as soon as
   Drive(k) is applied, and its watchdog is `lockstep_watchdog_ms` (default 2000 ms): a
   busy machine pauses either end far longer than a period.

## Timing

One cycle k of period T (the run's `rate_hz`; 2, 5 or 10 kHz):

1. At t = kT the far end samples its transducers and sends **Sensor(k)**.
2. The host's bridge hands Sensor(k) to the controller and sends back **Drive(k)**, whose
   header echoes the Sensor packet's `sequence`. The bridge sends it within three quarters
   of the far end's window after Sensor(k) arrived: if the controller is late, the drive
   it sends is the one its guard holds (and counts as a deadline miss).
3. The far end applies Drive(k) over [kT + d, (k+1)T + d] (d: its output latency).
   **Deadline:** Drive(k) is on time if it is in hand by `deadline_fraction` of the period
   after Sensor(k) left (`[pipeline] deadline_fraction`, default 0.8); later, it is
   late and counted, and the far end **holds** the last valid drive through the period
   (Sensor `flags` HELD).
4. After `[pipeline] max_consecutive_misses` late or lost drives in a row (default 10) the
   far end **ramps the valve to zero** over `ramp_down_s` (default 0.05 s) on a raised cosine,
   u(n) = u0 (1 + cos(pi n / N)) / 2, N = `ramp_down_s` * rate (RAMP_DOWN). A valid drive
   that arrives ends the hold and the ramp.

Every packet's `sequence` rises by one per packet and direction; `echo` carries the
newest sequence received from the other end, so either end sees a lost or stale packet
(as LinuxCNC's hm2_eth, KUKA RSI and ABB EGM do).

## Faults

- **The end that drives the valve owns the safe state.** With no valid Drive for its
  watchdog (`[pipeline.plant.link] watchdog_ms`, default 5 ms) the far end ramps to zero as in rule 4 and **latches**
  (`status` LATCHED_FAULT, Sensor `flags` FAULT): outputs stay at zero until the host sends
  a Drive with `status` RESET and a drive of 0, and a new run starts.
- A non-finite drive, or one outside the drive limit, is a fault: ramp to zero, latched.
- The host counts every packet that is not a good one — lost (a jump in `sequence`), late,
  duplicated (a `sequence` seen before), reordered (older than the newest; dropped),
  corrupt (magic or CRC) and refused (version, layout, kind) — into a **leaky bucket**:
  +2 for each error, −1 for each good cycle; at 10 the run trips `io_link` (a named trip:
  the controller ramps to zero, the recording is closed complete, exit 2).
- With no valid Sensor for the same watchdog the host trips `io_link` (its end of the
  link is gone: nothing more can be read, the far end owns the ramp).
- A Sensor with `flags` FAULT (the far end latched a fault of its own) trips the host as
  `far_end_fault` unless its own guard tripped on the same cycle.
- A new `session` from the other end is a restart, not a gap: the sequence starts over.
  A far end that restarts mid-run has lost its state; the host trips the run.

## Versions

- Bytes 0–7 (`magic`, `major`, `minor`) keep their place in every version.
- A packet of another `major` is refused and the refusal names both versions
  ("protocol 4.0 from the other end; this end speaks 3.0").
- `layout` is the CRC-32 of the header's, Sensor's and Drive's field tables
  (`name:type@offset;` each): a packet of another layout under the same version — two ends
  built from different types — is refused, both fingerprints named.
- Checks in order: length, magic, CRC, version, layout, kind and payload size. The first
  that fails is the error; none of them reads past the datagram.
"#;

/// The document's text.
pub fn document() -> String {
    let mut s = format!(
        "<!-- {} -->\n\n# The shaketable wire contract, protocol {MAJOR}.{MINOR}\n\n",
        super::GENERATED
    );
    s += "What a far end — an I/O box in front of the valve amplifier and the transducers, or a real-time target running the plant model — exchanges with the shaketable host in place of `plant-sim`: one UDP datagram each way per cycle. `include/shaketable_io.h` is the same contract in C; `shaketable_msgs/` holds the ROS 2 definitions of every message a recording carries.\n\n";
    s += &format!(
        "## The packet\n\n| bytes | what |\n|---|---|\n| 0 – {} | the header (below) |\n| {HEADER_BYTES} – | the payload: Sensor ({} bytes, far end to host) or Drive ({} bytes, host to far end) |\n| last {CRC_BYTES} | CRC-32 (IEEE 802.3 / zlib) of every byte before it, little-endian |\n\nEvery field is little-endian, at the offset given, with no padding but the named `pad` fields (0). Magic `0x{MAGIC:08X}` (\"STIO\"), protocol {MAJOR}.{MINOR}, layout fingerprint `0x{LAYOUT_FINGERPRINT:08X}`.\n\n",
        HEADER_BYTES - 1,
        SENSOR.size,
        DRIVE.size
    );
    for l in [HEADER, SENSOR, DRIVE] {
        s += &table(&l);
    }
    s += &bit_table("The header's `status` bits", "STATUS", &STATUS_BITS);
    s += &bit_table("Sensor's and Drive's `flags` bits", "FLAG", &FLAG_BITS);
    s + RULES
}
