"""Independent reader: decode every message of every channel of a shaketable recording
with the official `mcap` library and its ROS 2 (CDR) decoder, and check counts and values
against the JSON the run reported.

usage: read_recording.py FILE.mcap SUMMARY.json
Prints one JSON object of what it found; exits non-zero on any mismatch.
"""

import json
import math
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path: str, summary_path: str) -> int:
    summary = json.load(open(summary_path))
    counts = {}
    sensor_cycles = []
    drives = {}
    notch_sequences = []
    peak_a = (0.0, 0)  # the largest |a| measured, and its cycle
    peak_r = 0.0  # the largest |a_r| commanded
    meta = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for m in reader.iter_metadata():
            meta[m.name] = dict(m.metadata)
        for schema, channel, message, msg in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/sensor" and not (msg.flags & 1):
                sensor_cycles.append(msg.cycle)
                assert message.log_time == msg.publish_ns, "log time must be the publish time"
                if math.isfinite(msg.acceleration_m_s2) and abs(msg.acceleration_m_s2) > peak_a[0]:
                    peak_a = (abs(msg.acceleration_m_s2), msg.cycle)
            elif channel.topic == "/drive" and not (msg.flags & 1):
                assert math.isfinite(msg.drive), msg
                assert msg.sensor_publish_ns <= msg.publish_ns, msg
                drives[msg.cycle] = msg.drive
                peak_r = max(peak_r, abs(msg.reference_m_s2))
            elif channel.topic == "/truth":
                assert 1 <= msg.count <= 4 and all(f > 0 for f in msg.natural_hz[: msg.count]), msg
            elif channel.topic == "/notch":
                s = msg.set
                assert 1 <= s.count <= 4, s
                for sec in s.sections[: s.count]:
                    # eq 34: alpha2 + alpha0 = 1 + beta0 for every notch section.
                    assert abs(sec.alpha2 + sec.alpha0 - 1.0 - sec.beta0) < 1e-9, sec
                notch_sequences.append(s.sequence)
    cycles = summary["cycles"]
    problems = []
    if sensor_cycles != list(range(cycles)):
        problems.append(f"sensor cycles: {len(sensor_cycles)} of {cycles}, not 0..{cycles}")
    if sorted(drives) != list(range(cycles)):
        problems.append(f"drive cycles: {len(drives)} of {cycles}")
    if len(notch_sequences) != summary["pipeline"]["notch_sets_published"]:
        problems.append(f"notch sets {len(notch_sequences)} vs {summary['pipeline']['notch_sets_published']}")
    if notch_sequences != sorted(notch_sequences):
        problems.append("notch sequence numbers out of order")
    # The summary's whole run, from cycle 0: the same peaks from the recorded samples.
    w = summary["whole_run"]
    if (w["acceleration_peak_m_s2"], w["acceleration_peak_cycle"]) != peak_a:
        problems.append(f"whole-run peak |a| {w['acceleration_peak_m_s2']} at {w['acceleration_peak_cycle']} vs {peak_a}")
    if w["reference_peak_m_s2"] != peak_r:
        problems.append(f"whole-run commanded peak {w['reference_peak_m_s2']} vs {peak_r}")
    if peak_r > 0 and abs(w["peak_ratio"] - peak_a[0] / peak_r) > 1e-12 * peak_a[0] / peak_r:
        problems.append(f"peak ratio {w['peak_ratio']} vs {peak_a[0] / peak_r}")
    if counts.get("/truth", 0) < 1:
        problems.append("no ground truth on /truth")
    if "shaketable" not in meta or "config" not in meta["shaketable"]:
        problems.append("no config metadata")
    # FNV-1a 64 over the IEEE bits of every drive, in cycle order: the run's drive_digest.
    h = 0xCBF29CE484222325
    import struct
    for k in range(cycles):
        for b in struct.pack("<d", drives.get(k, float("nan"))):
            h ^= b
            h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    digest = f"{h:016x}"
    if digest != summary["drive_digest"]:
        problems.append(f"drive digest {digest} vs {summary['drive_digest']}")
    ratio = peak_a[0] / peak_r if peak_r > 0 else None
    print(json.dumps({"counts": counts, "digest": digest, "peak_ratio": ratio, "problems": problems}))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
