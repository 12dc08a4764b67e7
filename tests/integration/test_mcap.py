"""run.mcap, the run's log in the MCAP robotics format, read back by the reference MCAP
library (@mcap/core, as Foxglove uses it; installed by scripts/setup.sh --tests into .tools/): the
file is well formed and indexed, and it holds exactly what the CSV files hold. A run whose
orchestrator is killed keeps a readable log up to the cut."""
import json
import os
import signal
import subprocess
import time

import harness as h

d = h.scratch("mcap")
NODE_PATH = os.path.join(h.ROOT, ".tools", "mcap", "node_modules")
CHECK = os.path.join(h.ROOT, "tests", "tools", "mcap_check.mjs")
h.check(os.path.isdir(os.path.join(NODE_PATH, "@mcap", "core")),
        "the reference MCAP reader is installed (.tools/mcap, by scripts/setup.sh --tests)")


def read_mcap(path):
    p = subprocess.run(["node", CHECK, path], env=dict(os.environ, NODE_PATH=NODE_PATH), stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True, timeout=120)
    try:
        return json.loads(p.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        h.check(False, "mcap_check.mjs read %s" % path, p.stdout[-3000:])
        h.done()


scenario = os.path.join(h.ROOT, "configs", "pd_reach.json")
out = os.path.join(d, "run")
code, s, text = h.run(scenario, out, tag="mcap")
h.check(code == 0 and s and s["end_reason"] == "completed", "pd_reach completes", text)
m = read_mcap(os.path.join(out, "run.mcap"))
names, rows = h.read_state(out)
with open(os.path.join(out, "commands.csv")) as f:
    n_commands = sum(1 for _ in f) - 1
with open(os.path.join(out, "events.jsonl")) as f:
    n_events = sum(1 for _ in f)
topics = {c["topic"] for c in m["summary"]["channels"]}
h.check(m["footer"] and m["done"] and m["summary"] and m["summary"]["statistics"],
        "the indexed reader finds the footer, summary and statistics; the streaming reader reads %d records to the end"
        % m["records"])
h.check({"/ffsr/state", "/ffsr/commands", "/ffsr/events", "/ffsr/diagnostics/attitude_pd",
         "/ffsr/diagnostics/joint_pd"} <= topics and all(x["valid_json"] for x in m["summary"]["schemas"]),
        "channels for state, commands, events and each controller's diagnostics, each with a JSON schema (%s)" % sorted(topics))
c = m["counts"]
h.check(c.get("/ffsr/state") == len(rows) and c.get("/ffsr/commands") == n_commands and c.get("/ffsr/events") == n_events,
        "as many messages as CSV rows: state %s/%d, commands %s/%d, events %s/%d"
        % (c.get("/ffsr/state"), len(rows), c.get("/ffsr/commands"), n_commands, c.get("/ffsr/events"), n_events))
h.check(m["summary"]["statistics"]["messages"] == sum(c.values()) and m["sequence_ok"] and m["bad_json"] == 0,
        "statistics count every message; sequence numbers run 0, 1, 2, ... per channel; every message is JSON")
first, last = m["first"]["/ffsr/state"], m["last"]["/ffsr/state"]
same = all(last[n] == rows[-1][n] for n in names if n != "phase") and last["phase"] == rows[-1]["phase"]
h.check(same and first["step"] == 0 and last["log_time_ns"] == round(rows[-1]["t"] * 1e9),
        "the last state message equals the last state.csv row in every column, logged at its simulated time")

# The orchestrator killed mid-run: the log has no footer, but every record written is readable.
with open(scenario) as f:
    long_run = json.load(f)
long_run["phases"][1]["exits"][0]["after_s"] = 100  # hold for long enough to be killed in
long_run["max_time_s"] = 200
out = os.path.join(d, "killed")
p, rid = h.start_run(h.write_scenario(d, "long", long_run), out, tag="mcapkill")
h.wait_rows(out, 2000)
time.sleep(0.3)  # past a periodic flush
orch = subprocess.run(["pgrep", "-f", "--", "ffsr-orchestrator .*--run-id " + rid], stdout=subprocess.PIPE, text=True).stdout.split()
h.kill_quietly(int(orch[0]))
p.communicate(timeout=60)
m = read_mcap(os.path.join(out, "run.mcap"))
names, rows = h.read_state(out)
h.check(not m["footer"] and m["counts"].get("/ffsr/state", 0) >= 2000 and m["bad_json"] == 0 and m["sequence_ok"],
        "orchestrator killed: run.mcap has no footer (%s), and its %s state messages up to the cut are readable "
        "(state.csv: %d rows)" % (m["indexed_error"], m["counts"].get("/ffsr/state"), len(rows)))
h.done()
