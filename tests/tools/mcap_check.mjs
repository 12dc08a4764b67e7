// Reads a run.mcap with the reference MCAP library (@mcap/core, the one Foxglove uses; zstd
// chunks through @foxglove/wasm-zstd, Foxglove's decompressor) and prints what it found as
// JSON: the summary (through the indexed reader: footer, summary offsets, chunk indexes,
// statistics), the messages the indexed reader reads through the chunk and message indexes
// (all of them, and from a time on, as a seek does), and every record (through the streaming
// reader, which checks the framing of each one and each chunk's CRC).
// Usage: node mcap_check.mjs RUN.mcap [SEEK_NS]   (NODE_PATH must hold @mcap/core and @foxglove/wasm-zstd)
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";

const require = createRequire(process.env.NODE_PATH ? process.env.NODE_PATH + "/" : import.meta.url);
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const zstd = require("@foxglove/wasm-zstd");
await zstd.isLoaded;
const decompressHandlers = { zstd: (buffer, size) => zstd.decompress(buffer, Number(size)) };

const bytes = new Uint8Array(readFileSync(process.argv[2]));
const readable = {
  size: async () => BigInt(bytes.length),
  read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
};
let indexed = null, summary = null, indexed_error = null;
try {
  indexed = await McapIndexedReader.Initialize({ readable, decompressHandlers });
} catch (e) {
  indexed_error = String(e.message ?? e);  // e.g. a file cut short: no footer
}
if (indexed) summary = {
  profile: indexed.header.profile,
  library: indexed.header.library,
  channels: [...indexed.channelsById.values()].map((c) => ({ id: c.id, topic: c.topic, encoding: c.messageEncoding, schema: indexed.schemasById.get(c.schemaId)?.name })),
  schemas: [...indexed.schemasById.values()].map((s) => ({ id: s.id, name: s.name, encoding: s.encoding, valid_json: (() => { try { JSON.parse(new TextDecoder().decode(s.data)); return true; } catch { return false; } })() })),
  statistics: indexed.statistics ? {
    messages: Number(indexed.statistics.messageCount), start_ns: Number(indexed.statistics.messageStartTime),
    end_ns: Number(indexed.statistics.messageEndTime), chunks: indexed.statistics.chunkCount,
    counts: Object.fromEntries([...indexed.statistics.channelMessageCounts].map(([id, n]) => [indexed.channelsById.get(id)?.topic, Number(n)])),
  } : null,
  chunks: indexed.chunkIndexes.map((c) => ({ compression: c.compression, compressed: Number(c.compressedSize), uncompressed: Number(c.uncompressedSize), channels: c.messageIndexOffsets.size })),
};

// The indexed reader's messages, per topic: all of them in log time order, and from SEEK_NS on.
async function indexed_counts(startTime) {
  const counts = {};
  let ordered = true, previous = -1n;
  for await (const m of indexed.readMessages({ startTime, validateCrcs: true })) {
    const topic = indexed.channelsById.get(m.channelId).topic;
    counts[topic] = (counts[topic] ?? 0) + 1;
    if (m.logTime < previous) ordered = false;
    previous = m.logTime;
  }
  return { counts, ordered };
}
let read_indexed = null, read_seek = null;
if (indexed) {
  try {
    read_indexed = await indexed_counts(undefined);
    if (process.argv[3]) read_seek = await indexed_counts(BigInt(process.argv[3]));
  } catch (e) {
    indexed_error = String(e.message ?? e);
  }
}

const stream = new McapStreamReader({ validateCrcs: true, decompressHandlers });
stream.append(bytes);
const topics = new Map();
const counts = {};
const first = {}, last = {};
let records = 0, bad_json = 0, footer = false, sequence_ok = true;
const next_seq = {};
for (let r; (r = stream.nextRecord()); ) {
  records++;
  if (r.type === "Channel") topics.set(r.id, r.topic);
  if (r.type === "Footer") footer = true;
  if (r.type !== "Message") continue;
  const topic = topics.get(r.channelId);
  counts[topic] = (counts[topic] ?? 0) + 1;
  if ((next_seq[topic] ?? 0) !== r.sequence) sequence_ok = false;
  next_seq[topic] = r.sequence + 1;
  let m;
  try { m = JSON.parse(new TextDecoder().decode(r.data)); } catch { bad_json++; continue; }
  m.log_time_ns = Number(r.logTime);
  if (!(topic in first)) first[topic] = m;
  last[topic] = m;
}
console.log(JSON.stringify({ summary, indexed_error, read_indexed, read_seek, records, done: stream.done(), footer, counts, bad_json, sequence_ok, first, last }));
