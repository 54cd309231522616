"""Independent recomputation of the tracking error a recording holds: decode every /drive
message with the official `mcap` reader and its ROS 2 (CDR) decoder, take the window the
recorded config reports on (cycles from round(report_after_s * rate_hz)), and print the
rms and max of tracking_error_m_s2 as JSON.

usage: error_stats.py FILE.mcap
"""

import json
import math
import sys
import tomllib

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path: str) -> int:
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        cfg = tomllib.loads(meta["shaketable"]["config"])
        start = round(cfg["report_after_s"] * cfg["rate_hz"])
        ss, n, peak = 0.0, 0, 0.0
        for _, channel, _, msg in reader.iter_decoded_messages(topics=["/drive"]):
            e = msg.tracking_error_m_s2
            if msg.cycle >= start and math.isfinite(e):
                ss += e * e
                n += 1
                peak = max(peak, abs(e))
    print(json.dumps({"from_cycle": start, "samples": n, "rms_m_s2": math.sqrt(ss / n), "max_m_s2": peak}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
