// A Foxglove WebSocket client for tests/integration/test_bridge.py, built on the reference
// client (@foxglove/ws-protocol's FoxgloveClient over the `ws` package; installed by
// scripts/setup.sh --tests into .tools/foxglove).
//   node foxglove_client.mjs URL OUT_JSONL [TOPIC...]
// Subscribes to every advertised channel whose topic is listed (all if none), writes one JSON
// line per message received ({"topic", "t_ns", "data"}), and on the server's close writes a
// last line {"done": true, "server_info", "channels", "subscribed"} and exits 0.
import fs from "node:fs";
import { createRequire } from "node:module";

const require = createRequire(process.env.NODE_PATH + "/");
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const [url, outPath, ...topics] = process.argv.slice(2);
const out = fs.openSync(outPath, "w");
const write = (obj) => fs.writeSync(out, JSON.stringify(obj) + "\n");

const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const channels = new Map(); // channel id -> channel
const subscriptions = new Map(); // subscription id -> channel
let serverInfo = null;
const decoder = new TextDecoder();

client.on("serverInfo", (info) => {
  serverInfo = info;
  write({ event: "serverInfo", info });
});
client.on("advertise", (list) => {
  for (const ch of list) {
    channels.set(ch.id, ch);
    if (topics.length === 0 || topics.includes(ch.topic)) {
      const sub = client.subscribe(ch.id);
      subscriptions.set(sub, ch);
      write({ event: "subscribed", topic: ch.topic, schemaName: ch.schemaName });
    }
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const ch = subscriptions.get(subscriptionId);
  const text = decoder.decode(data);
  write({ topic: ch ? ch.topic : null, t_ns: timestamp.toString(), data: JSON.parse(text) });
});
client.on("error", (e) => process.stderr.write("foxglove_client: " + (e && e.message) + "\n"));
client.on("close", () => {
  write({
    done: true,
    server_info: serverInfo,
    channels: [...channels.values()].map((c) => ({ id: c.id, topic: c.topic, schemaName: c.schemaName, encoding: c.encoding,
      schemaEncoding: c.schemaEncoding, schema_valid_json: (() => { try { JSON.parse(c.schema); return true; } catch { return false; } })() })),
    subscribed: [...subscriptions.values()].map((c) => c.topic),
  });
  fs.closeSync(out);
  process.exit(0);
});
