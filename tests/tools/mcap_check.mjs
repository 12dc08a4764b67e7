// Reads a run.mcap with the reference MCAP library (@mcap/core, the one Foxglove uses; zstd
// chunks through @foxglove/wasm-zstd, Foxglove's decompressor) and prints what it found as
// JSON: the summary (through the indexed reader: footer, summary offsets, chunk indexes,
// statistics), the messages the indexed reader reads through the chunk and message indexes
// (all of them, and from a time on, as a seek does), and every record (through the streaming
// reader, which checks the framing of each one and each chunk's CRC). The /ffsr/state messages
// are CDR under the wire's IDL (omgidl): each is decoded as Foxglove decodes it
// (@foxglove/omgidl-parser's parseIDL, @foxglove/omgidl-serialization's MessageReader) and, given
// STATE.csv, compared with its row value by value (exact: the CSV's shortest round-trip text
// reads back as the very double), and so is every /ffsr/commands message with its row of
// commands.csv beside it; every other message is JSON.
// Usage: node mcap_check.mjs RUN.mcap [SEEK_NS [STATE.csv]]
//        node mcap_check.mjs --same-states A.mcap B.mcap   (the state messages byte by byte)
// (NODE_PATH must hold @mcap/core, @foxglove/wasm-zstd and the two omgidl packages)
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";

const require = createRequire(process.env.NODE_PATH ? process.env.NODE_PATH + "/" : import.meta.url);
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const zstd = require("@foxglove/wasm-zstd");
const { parseIDL } = require("@foxglove/omgidl-parser");
const { MessageReader } = require("@foxglove/omgidl-serialization");
await zstd.isLoaded;
const decompressHandlers = { zstd: (buffer, size) => zstd.decompress(buffer, Number(size)) };

if (process.argv[2] === "--same-states") {
  console.log(JSON.stringify(same_states(process.argv[3], process.argv[4])));
  process.exit(0);
}

// The state messages of a file, in order (the streaming reader).
function state_messages(path) {
  const stream = new McapStreamReader({ validateCrcs: true, decompressHandlers });
  stream.append(new Uint8Array(readFileSync(path)));
  const channels = new Map(), schemas = new Map(), out = [];
  for (let r; (r = stream.nextRecord()); ) {
    if (r.type === "Schema") schemas.set(r.id, r);
    if (r.type === "Channel") channels.set(r.id, r);
    if (r.type === "Message" && channels.get(r.channelId)?.topic === "/ffsr/state") out.push(r.data);
  }
  const channel = [...channels.values()].find((c) => c.topic === "/ffsr/state");
  return { messages: out, schema: channel && schemas.get(channel.schemaId) };
}

// A and B (one run in one process, one over DDS, run ids of one length): their state messages
// are the same bytes but for the run id's characters (the header's first field, at byte 8).
function same_states(a, b) {
  const A = state_messages(a).messages, B = state_messages(b).messages;
  let same = 0, differ = 0, first_difference = null;
  for (let i = 0; i < Math.min(A.length, B.length); i++) {
    const x = A[i], y = B[i];
    const view = (m) => new DataView(m.buffer, m.byteOffset, m.byteLength);
    const lx = view(x).getUint32(4, true), ly = view(y).getUint32(4, true);
    let ok = x.length === y.length && lx === ly;
    for (let j = 0; ok && j < x.length; j++) if ((j < 8 || j >= 8 + lx) && x[j] !== y[j]) ok = false;
    if (ok) same++;
    else {
      differ++;
      if (!first_difference) first_difference = { index: i, a: Buffer.from(x).toString("hex").slice(0, 400), b: Buffer.from(y).toString("hex").slice(0, 400) };
    }
  }
  const header = (m) => (m ? Buffer.from(m.subarray(0, 4)).toString("hex") : null);
  return { a: A.length, b: B.length, same, differ, first_difference, encapsulation: [header(A[0]), header(B[0])] };
}

// The state.csv columns of a decoded State, by name (recorder.cpp's state_csv_row).
function state_columns(s) {
  const c = {};
  const n = (v) => (typeof v === "bigint" ? Number(v) : typeof v === "boolean" ? Number(v) : v);
  const vec = (prefix, axes, values) => axes.forEach((a, i) => (c[prefix + a] = n(values[i])));
  const list = (prefix, values) => Array.from(values ?? []).forEach((v, i) => (c[prefix + (i + 1)] = n(v)));
  const xyz = ["x", "y", "z"], q = ["qw", "qx", "qy", "qz"];
  c.t = Number(s.header.t_ns) * 1e-9;  // as the recorder computes it
  c.step = n(s.header.step);
  c.phase = s.phase;
  vec("base_", q, s.base_quaternion);
  vec("base_", xyz, s.base_position);
  vec("base_w", xyz, s.base_angular_velocity);
  vec("base_v", xyz, s.base_linear_velocity);
  list("joint_angle_", s.joint_angles);
  list("joint_rate_", s.joint_rates);
  list("wheel_angle_", s.wheel_angles);
  list("wheel_speed_", s.wheel_speeds);
  vec("ee_", xyz, s.end_effector_position);
  vec("ee_v", xyz, s.end_effector_velocity);
  vec("L_", xyz, s.angular_momentum);
  vec("P_", xyz, s.linear_momentum);
  c.kinetic_energy = s.kinetic_energy;
  c.max_body_L = s.max_body_angular_momentum;
  c.max_body_P = s.max_body_linear_momentum;
  list("joint_torque_", s.applied_joint_torque);
  list("wheel_torque_", s.applied_wheel_torque);
  list("joint_torque_saturated_", s.joint_torque_saturated);
  list("wheel_torque_saturated_", s.wheel_torque_saturated);
  list("wheel_speed_saturated_", s.wheel_speed_saturated);
  if (s.has_target) {
    vec("ee_", q, s.end_effector_quaternion);
    vec("ee_w", xyz, s.end_effector_angular_velocity);
    vec("arm_on_base_f", xyz, s.arm_on_base_force);
    vec("arm_on_base_t", xyz, s.arm_on_base_torque);
    c.target_attached = n(s.target_attached);
    vec("target_", q, s.target_quaternion);
    vec("target_", xyz, s.target_position);
    vec("target_w", xyz, s.target_angular_velocity);
    vec("target_v", xyz, s.target_linear_velocity);
    vec("grapple_", xyz, s.grapple_point_position);
    vec("grapple_v", xyz, s.grapple_point_velocity);
    c.contact_active = n(s.contact_active);
    vec("contact_f", xyz, s.contact_force);
    vec("contact_t", xyz, s.contact_torque);
    c.contact_normal_force = s.contact_normal_force;
    c.contact_penetration = s.contact_penetration;
    c.insertion_depth = s.insertion_depth;
    c.screw_rotation = s.screw_rotation;
  }
  if (s.has_spacecraft) {
    vec("orbit_", q, s.orbit_quaternion);
    vec("", ["roll_error", "pitch_error", "yaw_error"], s.orbit_euler_321);
    vec("omega_ob_", xyz, s.orbit_angular_velocity);
    list("hinge_angle_", s.hinge_angles);
    list("hinge_rate_", s.hinge_rates);
    vec("J_", ["xx", "yy", "zz", "xy", "xz", "yz"], s.inertia);
    vec("cm_", xyz, s.cm_from_base);
    vec("B_", xyz, s.magnetic_field);
    vec("dipole_", xyz, s.applied_dipole);
    c.dipole_saturated = n(s.dipole_saturated);
    vec("tau_gg_", xyz, s.gravity_gradient_torque);
    vec("tau_aero_", xyz, s.aerodynamic_torque);
    vec("tau_mag_", xyz, s.magnetic_torque);
    list("wheel_torque_cmd_", s.wheel_torque_command);
    list("wheel_voltage_", s.wheel_voltage);
    list("wheel_current_", s.wheel_current);
    list("wheel_energy_", s.wheel_energy);
    list("wheel_voltage_saturated_", s.wheel_voltage_saturated);
  }
  return c;
}

// A CSV cell as the double it prints (to_chars: shortest round trip; nan, inf as text).
function cell_value(text) {
  if (text === "nan" || text === "-nan") return NaN;
  if (text === "inf") return Infinity;
  if (text === "-inf") return -Infinity;
  return Number(text);
}

// Every decoded State against state.csv, row by row, column by column.
function check_states(decoded, csv_path) {
  const lines = readFileSync(csv_path, "utf8").split("\n").filter((l) => l.length);
  const names = lines[0].split(",").map((h) => h.split(" {")[0]);
  const rows = lines.slice(1);
  const result = { rows: rows.length, messages: decoded.length, compared: 0, mismatches: 0, first_mismatches: [], unmapped_columns: [] };
  const unmapped = new Set();
  for (let i = 0; i < Math.min(rows.length, decoded.length); i++) {
    const cells = rows[i].split(","), c = state_columns(decoded[i]);
    names.forEach((name, j) => {
      if (!(name in c)) { unmapped.add(name); return; }
      const want = name === "phase" ? cells[j] : cell_value(cells[j]);
      const got = c[name];
      const equal = name === "phase" ? got === want : Object.is(got, want) || got === want;
      result.compared++;
      if (!equal) {
        result.mismatches++;
        if (result.first_mismatches.length < 5) result.first_mismatches.push({ row: i, column: name, csv: cells[j], mcap: String(got) });
      }
    });
  }
  result.unmapped_columns = [...unmapped];
  return result;
}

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
  schemas: [...indexed.schemasById.values()].map((s) => ({ id: s.id, name: s.name, encoding: s.encoding, valid: (() => {
    const text = new TextDecoder().decode(s.data);
    try {
      if (s.encoding === "omgidl") return parseIDL(text).some((d) => d.name === s.name);
      JSON.parse(text);
      return s.encoding === "jsonschema";
    } catch { return false; }
  })() })),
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
const topics = new Map(), schemas = new Map(), readers = new Map();  // readers: per CDR channel
const decoded_states = [], decoded_commands = [];
let bad_cdr = 0, state_encoding = null;
const counts = {};
const first = {}, last = {};
let records = 0, bad_json = 0, footer = false, sequence_ok = true;
const next_seq = {};
for (let r; (r = stream.nextRecord()); ) {
  records++;
  if (r.type === "Schema") schemas.set(r.id, r);
  if (r.type === "Channel") {
    topics.set(r.id, r.topic);
    if (r.topic === "/ffsr/state") state_encoding = { message: r.messageEncoding, schema: schemas.get(r.schemaId)?.encoding, name: schemas.get(r.schemaId)?.name };
    if (r.messageEncoding === "cdr") {
      const schema = schemas.get(r.schemaId);
      readers.set(r.id, new MessageReader(schema.name, parseIDL(new TextDecoder().decode(schema.data))));
    }
  }
  if (r.type === "Footer") footer = true;
  if (r.type !== "Message") continue;
  const topic = topics.get(r.channelId);
  counts[topic] = (counts[topic] ?? 0) + 1;
  if ((next_seq[topic] ?? 0) !== r.sequence) sequence_ok = false;
  next_seq[topic] = r.sequence + 1;
  let m;
  if (readers.has(r.channelId)) {
    try { m = readers.get(r.channelId).readMessage(r.data); } catch { bad_cdr++; continue; }
    if (topic === "/ffsr/state") decoded_states.push(m);
    m = topic === "/ffsr/state" ? state_columns(m) : {};  // first/last: as the CSV names them
  } else {
    try { m = JSON.parse(new TextDecoder().decode(r.data)); } catch { bad_json++; continue; }
    if (topic === "/ffsr/commands") decoded_commands.push(m);
  }
  m.log_time_ns = Number(r.logTime);
  if (!(topic in first)) first[topic] = m;
  last[topic] = m;
}
const state_check = process.argv[4] ? check_states(decoded_states, process.argv[4]) : null;
const command_check = process.argv[4] ? check_commands(decoded_commands, process.argv[4].replace(/state\.csv$/, "commands.csv")) : null;
console.log(JSON.stringify({ summary, indexed_error, read_indexed, read_seek, records, done: stream.done(), footer, counts, bad_json, bad_cdr,
                             sequence_ok, first, last, state_encoding, state_check, command_check }));

// The /ffsr/commands messages (JSON) against commands.csv beside STATE.csv, row by row in order:
// step, controller, role, channel and every value, exactly (the CSV's shortest round-trip text).
function check_commands(messages, csv) {
  const rows = readFileSync(csv, "utf8").split("\n").slice(1).filter((line) => line.length > 0);
  let mismatches = 0;
  const first_mismatch = [];
  rows.forEach((line, i) => {
    const cells = line.split(","), m = messages[i];
    const ok = m && m.step === Number(cells[1]) && m.controller === cells[2] && m.role === cells[3] && m.channel === cells[4] &&
      Array.isArray(m.values) && m.values.length === cells.length - 5 && m.values.every((v, j) => v === Number(cells[5 + j]));
    if (!ok) {
      mismatches++;
      if (first_mismatch.length < 2) first_mismatch.push({ row: line, message: m ?? null });
    }
  });
  return { messages: messages.length, rows: rows.length, mismatches, first_mismatch };
}
