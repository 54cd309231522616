// A real Foxglove WebSocket client (the official @foxglove/ws-protocol client) that
// subscribes to the given topics of a shaketable live view and decodes every message with
// the official ROS 2 CDR reader (@foxglove/rosmsg2-serialization) from the schema the server
// advertised: nothing of shaketable's own code.
//
//   node foxglove_client.mjs ws://127.0.0.1:8765 SECONDS /sensor /notch /summary
//
// Prints one JSON object: the server's name, the channels advertised, and per subscribed
// topic the count, the first and last decoded messages, and the decoded cycles (sensor).
// Exits after SECONDS, or as soon as /summary arrived when it was asked for.

import wsProtocol from "@foxglove/ws-protocol";
import rosmsg from "@foxglove/rosmsg";
import rosmsg2 from "@foxglove/rosmsg2-serialization";
import WebSocket from "ws";

// CommonJS packages: their exports are the default import's fields.
const { FoxgloveClient } = wsProtocol;
const { parse } = rosmsg;
const { MessageReader } = rosmsg2;

const [url, seconds, ...topics] = process.argv.slice(2);
const out = { server: null, advertised: [], topics: {}, errors: [] };
const subs = new Map();

const plain = (v) =>
  JSON.parse(
    JSON.stringify(v, (_k, x) =>
      typeof x === "bigint" ? Number(x) : ArrayBuffer.isView(x) ? Array.from(x) : x,
    ),
  );

function finish() {
  process.stdout.write(JSON.stringify(out) + "\n");
  process.exit(0);
}

// The Foxglove SDK's server names the ws-protocol spec (inline schemas) `foxglove.sdk.v1`;
// this client's own name for the same spec is `foxglove.websocket.v1`.
const client = new FoxgloveClient({
  ws: new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]),
});
client.on("error", (e) => out.errors.push(String(e?.message ?? e)));
client.on("serverInfo", (info) => {
  out.server = info.name;
});
client.on("advertise", (channels) => {
  for (const ch of channels) {
    out.advertised.push({
      topic: ch.topic,
      encoding: ch.encoding,
      schemaName: ch.schemaName,
      schemaEncoding: ch.schemaEncoding,
    });
    if (!topics.includes(ch.topic)) continue;
    let reader = null;
    if (ch.encoding === "cdr") {
      reader = new MessageReader(parse(ch.schema, { ros2: true }));
    }
    const id = client.subscribe(ch.id);
    subs.set(id, { topic: ch.topic, reader });
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const sub = subs.get(subscriptionId);
  if (!sub) return;
  const t = (out.topics[sub.topic] ??= { count: 0, first: null, last: null, cycles: [], log_time_ns: [] });
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  let msg;
  try {
    msg = sub.reader ? plain(sub.reader.readMessage(bytes)) : JSON.parse(new TextDecoder().decode(bytes));
  } catch (e) {
    out.errors.push(`${sub.topic}: ${e.message}`);
    return;
  }
  t.count += 1;
  t.first ??= msg;
  t.last = msg;
  if (msg.cycle !== undefined && sub.topic === "/sensor") t.cycles.push(msg.cycle);
  if (t.log_time_ns.length < 4) t.log_time_ns.push(Number(timestamp));
  if (sub.topic === "/summary") setTimeout(finish, 100);
});

setTimeout(finish, Number(seconds) * 1000);
