"""Decode every message of a shaketable recording with the ROS 2 package
contract/shaketable_msgs (the `rosbags` CDR decoder given only the package's .msg files,
not the schemas inside the recording), and compare each message, field by field and bit
for bit, with the official `mcap-ros2-support` decoder's reading of the file's own schemas.

usage: decode_with_package.py FILE.mcap MSG_DIR
Prints one JSON object {topic: messages}; exits non-zero on any difference.
"""

import dataclasses
import json
import math
import pathlib
import struct
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def same(a, b, path, problems):
    """a: rosbags' value, b: mcap-ros2's."""
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            if f.name.startswith("__"):
                continue
            same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}", problems)
        return
    if hasattr(a, "tolist"):  # a numpy array of a fixed-size primitive array
        a = a.tolist()
    if isinstance(b, (bytes, bytearray)):
        b = list(b)
    if isinstance(a, list):
        if not isinstance(b, list) or len(a) != len(b):
            problems.append(f"{path}: {len(a)} elements vs {b!r}")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{path}[{i}]", problems)
        return
    if isinstance(a, float) or isinstance(b, float):
        if struct.pack("<d", float(a)) != struct.pack("<d", float(b)) and not (math.isnan(a) and math.isnan(b)):
            problems.append(f"{path}: {a!r} vs {b!r}")
        return
    if a != b:
        problems.append(f"{path}: {a!r} vs {b!r}")


def main(path: str, msg_dir: str) -> int:
    store = get_typestore(Stores.EMPTY)
    types = {}
    for p in sorted(pathlib.Path(msg_dir).glob("*.msg")):
        types.update(get_types_from_msg(p.read_text(), f"shaketable_msgs/msg/{p.stem}"))
    store.register(types)
    counts, problems = {}, []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, official in reader.iter_decoded_messages():
            ours = store.deserialize_cdr(message.data, schema.name)
            before = len(problems)
            same(ours, official, f"{channel.topic}#{counts.get(channel.topic, 0)}", problems)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if len(problems) > before + 20 or len(problems) > 100:
                break
    print(json.dumps(counts, sort_keys=True))
    for p in problems[:20]:
        print("DIFFERENT", p, file=sys.stderr)
    if not counts.get("/sensor"):
        print("no /sensor messages", file=sys.stderr)
        return 1
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
