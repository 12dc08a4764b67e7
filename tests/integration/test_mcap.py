"""run.mcap, the run's log in the MCAP robotics format, read back by the reference MCAP
library (@mcap/core, as Foxglove uses it, with Foxglove's zstd decompressor; installed by
scripts/setup.sh --tests into .tools/): the file is well formed, chunked and indexed, the indexed
reader (Foxglove's seek) reads every message through the chunk and message indexes, and it holds
exactly what the CSV files hold, for pd_reach and for the default mission. The state channel is
CDR under the wire's IDL (omgidl), decoded as Foxglove decodes it (@foxglove/omgidl-parser,
@foxglove/omgidl-serialization) and compared with state.csv value by value, exactly; a run in one
process records the very bytes the same run over DDS received. A run whose orchestrator is
killed keeps a readable log up to the last chunk written."""
import glob
import json
import os
import subprocess
import time

import harness as h

d = h.scratch("mcap")
NODE_PATH = os.path.join(h.ROOT, ".tools", "mcap", "node_modules")
CHECK = os.path.join(h.ROOT, "tests", "tools", "mcap_check.mjs")
CHUNK_BYTES = 1 << 20  # McapWriter::kChunkBytes
JSON_BYTES_DEFAULT = 18812524  # the default mission's run.mcap with a JSON state channel (before CDR)
h.check(all(os.path.isdir(os.path.join(NODE_PATH, m)) for m in ("@mcap/core", "@foxglove/wasm-zstd", "@foxglove/omgidl-parser",
                                                                  "@foxglove/omgidl-serialization")),
        "the reference MCAP reader, its zstd decompressor and Foxglove's omgidl decoders are installed (.tools/mcap, by "
        "scripts/setup.sh --tests)")


def read_mcap(path, seek_ns=None, state_csv=None):
    args = [str(seek_ns)] if seek_ns is not None else []
    if state_csv:
        args = [str(seek_ns if seek_ns is not None else 0), state_csv]
    p = subprocess.run(["node", CHECK, path] + args,
                       env=dict(os.environ, NODE_PATH=NODE_PATH), stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True, timeout=600)
    try:
        return json.loads(p.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        h.check(False, "mcap_check.mjs read %s" % path, p.stdout[-3000:])
        h.done()


def lines(path):
    with open(path) as f:
        return sum(1 for _ in f)


def run_fixed(scenario, out, rid, *extra):
    """`ffsr run` with a run id of our choosing (two runs compared byte by byte need ids of one length)."""
    p = subprocess.run([os.path.join(h.BIN, "ffsr"), "run", scenario, "--out", out, "--run-id", rid, "--quiet", "--no-plot",
                        "--force"] + list(extra), env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=900)
    return p.returncode, h.read_summary(out), p.stdout


def check_recording(name, scenario, *extra, rid=None):
    """Runs `scenario` and checks its run.mcap against its CSV files; returns the file's size."""
    out = os.path.join(d, name)
    code, s, text = run_fixed(scenario, out, rid, *extra) if rid else h.run(scenario, out, *extra, tag="mcap", timeout=900)
    h.check(code == 0 and s and s["end_reason"] == "completed", "%s completes" % name, text)
    names, rows = h.read_state(out)
    seek_ns = round(rows[len(rows) // 2]["t"] * 1e9)  # half way: what a reader seeking there must read
    path = os.path.join(out, "run.mcap")
    m = read_mcap(path, seek_ns, os.path.join(out, "state.csv"))
    expected = {"/ffsr/state": len(rows), "/ffsr/commands": lines(os.path.join(out, "commands.csv")) - 1,
                "/ffsr/events": lines(os.path.join(out, "events.jsonl"))}
    for f in glob.glob(os.path.join(out, "diagnostics_*.csv")):
        expected["/ffsr/diagnostics/" + os.path.basename(f)[len("diagnostics_"):-len(".csv")]] = lines(f) - 1
    h.check(m["footer"] and m["done"] and m["summary"] and m["summary"]["statistics"] and not m["indexed_error"],
            "%s: the indexed reader finds the footer, summary and statistics (%s); the streaming reader reads %d "
            "records to the end" % (name, m["indexed_error"], m["records"]))
    summary = m["summary"]
    topics = {c["topic"] for c in summary["channels"]}
    h.check(set(expected) <= topics and all(x["valid"] for x in summary["schemas"]),
            "%s: channels for state, commands, events and each controller's diagnostics, each with a valid schema (%s)"
            % (name, sorted(topics)), summary["schemas"])
    h.check(m["state_encoding"] == {"message": "cdr", "schema": "omgidl", "name": "ffsr_wire::State"}
            and all(c["encoding"] == "json" for c in summary["channels"] if c["topic"] != "/ffsr/state"),
            "%s: /ffsr/state is CDR with the wire's IDL as its omgidl schema (ffsr_wire::State); the rest JSON (%s)"
            % (name, m["state_encoding"]))
    sc = m["state_check"]
    h.check(sc["messages"] == sc["rows"] == len(rows) and sc["mismatches"] == 0 and not sc["unmapped_columns"]
            and sc["compared"] == len(rows) * len(names),
            "%s: every state message, decoded by Foxglove's omgidl MessageReader, equals its state.csv row in every "
            "column, exactly (%d values)" % (name, sc["compared"]), sc)
    cc = m["command_check"]
    h.check(cc["messages"] == cc["rows"] == expected["/ffsr/commands"] and cc["mismatches"] == 0,
            "%s: every command message (JSON) equals its commands.csv row: step, controller, role, channel and every "
            "value, exactly (%d rows)" % (name, cc["rows"]), cc)
    chunks, st = summary["chunks"], summary["statistics"]
    biggest = max((c["uncompressed"] for c in chunks), default=0)
    h.check(chunks and all(c["compression"] == "zstd" for c in chunks) and st["chunks"] == len(chunks)
            and biggest < CHUNK_BYTES + 64 * 1024,
            "%s: %d zstd chunks indexed, as many as the statistics count, none over %d KiB uncompressed (largest %d)"
            % (name, len(chunks), CHUNK_BYTES // 1024, biggest))
    c, ci = m["counts"], (m["read_indexed"] or {}).get("counts", {})
    h.check(c == expected and ci == expected and st["counts"] == expected and st["messages"] == sum(expected.values()),
            "%s: the indexed reader (readMessages), the streaming reader and the statistics each count as many "
            "messages per channel as the CSV rows (%s)" % (name, expected), {"stream": c, "indexed": ci, "statistics": st})
    h.check(m["read_indexed"]["ordered"] and m["sequence_ok"] and m["bad_json"] == 0 and m["bad_cdr"] == 0,
            "%s: the indexed reader gives them in log time order; sequence numbers run 0, 1, 2, ... per channel; "
            "every message decodes (CDR state, JSON others)" % name)
    later = sum(1 for r in rows if round(r["t"] * 1e9) >= seek_ns)
    seek = (m["read_seek"] or {}).get("counts", {}).get("/ffsr/state")
    h.check(seek == later, "%s: read from %.2f s on, as a seek does, the indexed reader gives the %d state rows from "
            "there (%s)" % (name, seek_ns / 1e9, later, seek))
    first, last = m["first"]["/ffsr/state"], m["last"]["/ffsr/state"]
    same = all(last[n] == rows[-1][n] for n in names if n != "phase") and last["phase"] == rows[-1]["phase"]
    h.check(same and first["step"] == 0 and last["log_time_ns"] == round(rows[-1]["t"] * 1e9),
            "%s: the last state message equals the last state.csv row in every column, logged at its simulated time"
            % name)
    size = os.path.getsize(path)
    print("%s: run.mcap %d bytes (%.1f MB), %d chunks, %d messages" % (name, size, size / 1e6, len(chunks), st["messages"]))
    return size


scenario = os.path.join(h.ROOT, "configs", "pd_reach.json")
pid = "%07d" % (os.getpid() % 10000000)
check_recording("pd_reach", scenario, rid="tmcapdds" + pid)
check_recording("pd_reach_in_process", scenario, "--in-process", rid="tmcapone" + pid)
# Over DDS the recorder keeps the bytes that arrived; in one process it serializes the State
# itself (wire::state_cdr). Same run, run ids of one length: the same bytes but the id's.
p = subprocess.run(["node", CHECK, "--same-states", os.path.join(d, "pd_reach_in_process", "run.mcap"),
                    os.path.join(d, "pd_reach", "run.mcap")], env=dict(os.environ, NODE_PATH=NODE_PATH),
                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600)
same = json.loads(p.stdout.strip().splitlines()[-1]) if p.returncode == 0 else {"error": p.stdout[-2000:]}
h.check(same.get("a") == same.get("b") and same.get("same") == same.get("a") and same.get("differ") == 0
        and all(e and e.startswith("0001") for e in same.get("encapsulation") or [None]),
        "pd_reach: every state message of the run in one process is byte for byte the CDR the run over DDS received "
        "(%s of %s; encapsulation CDR_LE, XCDR1)" % (same.get("same"), same.get("b")), same)
size = check_recording("default", os.path.join(h.ROOT, "configs", "default.json"))
print("default: run.mcap %.1f MB with the state as CDR, %.1f MB with it as JSON (before): %.0f%% of it"
      % (size / 1e6, JSON_BYTES_DEFAULT / 1e6, 100.0 * size / JSON_BYTES_DEFAULT))

# The orchestrator killed mid-run: the log has no footer, but every chunk written is readable.
with open(scenario) as f:
    long_run = json.load(f)
long_run["phases"][1]["exits"][0]["after_s"] = 100  # hold for long enough to be killed in
long_run["max_time_s"] = 200
out = os.path.join(d, "killed")
p, rid = h.start_run(h.write_scenario(d, "long", long_run), out, tag="mcapkill")
h.wait_rows(out, 2000)
# Until run.mcap has grown twice more: a chunk written after the 2000th state was recorded holds
# it (a chunk closes after McapWriter::kChunkSeconds). Polled, not slept: the recorder runs at
# nice 19 and a busy machine can hold it back for longer than a fixed wait.
grown, size, until = 0, os.path.getsize(os.path.join(out, "run.mcap")), time.time() + 60
while grown < 2 and time.time() < until:
    now = os.path.getsize(os.path.join(out, "run.mcap"))
    grown, size = grown + (now != size), now
    time.sleep(0.02)
orch = h.processes_of(rid, "ffsr-orchestrator")
h.kill_quietly(orch[0])
p.communicate(timeout=60)
m = read_mcap(os.path.join(out, "run.mcap"))
names, rows = h.read_state(out)
h.check(not m["footer"] and m["counts"].get("/ffsr/state", 0) >= 2000 and m["bad_json"] == 0 and m["sequence_ok"],
        "orchestrator killed: run.mcap has no footer (%s), and its %s state messages up to the cut are readable "
        "(state.csv: %d rows)" % (m["indexed_error"], m["counts"].get("/ffsr/state"), len(rows)))
h.done()
