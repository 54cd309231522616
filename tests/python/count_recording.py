"""Independent count: decode every message of a shaketable recording with the official
`mcap` library and its ROS 2 (CDR) decoder; print the messages per topic, the distinct
/sensor cycles (the plant's stop excluded) and the closing metadata, as one JSON object.

usage: count_recording.py FILE.mcap
"""

import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path: str) -> int:
    counts = {}
    cycles = set()
    meta = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for m in reader.iter_metadata():
            meta[m.name] = dict(m.metadata)
        for _schema, channel, _message, msg in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/sensor" and not (msg.flags & 1):
                cycles.add(msg.cycle)
    print(json.dumps({
        "counts": counts,
        "sensor_cycles": len(cycles),
        "last_cycle": max(cycles) if cycles else None,
        "recorder": meta.get("recorder", {}),
        "run_id": meta.get("shaketable", {}).get("run_id"),
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
