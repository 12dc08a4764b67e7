"""The command line (CLI11): help on every verb, --version (git describe, also in run.json),
unknown options refused with a suggestion, numbers checked, usage errors with their own exit
status 64 (beside a run's 0/1/2/3), --log-level, rounded numbers; and the results folder:
self-contained (the scenario as run, the version, the DDS configuration, no path of this
machine), a reused --out refused unless --force, which clears it first."""
import json
import os
import re
import subprocess

import harness as h

d = h.scratch("cli")
PD = os.path.join(h.ROOT, "configs", "pd_reach.json")
USAGE = 64

version = subprocess.run(["git", "-C", h.ROOT, "describe", "--always", "--dirty", "--tags"], stdout=subprocess.PIPE,
                         text=True).stdout.strip()
r = h.ffsr("--version")
h.check(r.returncode == 0 and r.stdout.strip() == "ffsr " + version, "--version is git describe: " + r.stdout.strip(),
        "expected ffsr %s, got %r %r" % (version, r.stdout, r.stderr))

for verb in (["run"], ["ctl"], ["ctl", "step"], ["ctl", "assign"], ["ctl", "run-to"], ["keys", "init"], ["validate"]):
    r = h.ffsr(*verb, "--help")
    h.check(r.returncode == 0 and "Usage: ffsr " + " ".join(verb) in r.stdout, "ffsr %s --help: its usage, exit 0" % " ".join(verb),
            r.stdout + r.stderr)
r = h.ffsr("run", "--help")
h.check(all(o in r.stdout for o in ("--out", "--force", "--run-id", "--in-process", "--log-level", "--paused")),
        "run --help lists run's options")

cases = [
    (("run", PD, "--outt", os.path.join(d, "x")), "did you mean --out?"),
    (("run", PD, "--in-proces"), "did you mean --in-process?"),
    (("ctl", "step", "1.5"), "expected a whole number >= 1, got 1.5"),
    (("ctl", "step", "abc"), "expected a whole number >= 1, got abc"),
    (("ctl", "step", "0"), "expected a whole number >= 1, got 0"),
    (("ctl", "run-to", "-1"), "expected a time >= 0 s, got -1"),
    (("ctl", "assign", "wheels"), "CONTROLLER_ID is required"),
    (("ctl", "assign", "wheels", "x", "--at-step", "-3"), "expected a whole number >= 0, got -3"),
    (("ctl", "frobnicate"), "frobnicate"),
    (("run", PD, "--log-level", "loud"), "loud"),
    (("run", PD, "--in-process", "--paused", "--out", os.path.join(d, "never")), "--in-process takes none of"),
    ((), "A subcommand is required"),
]
for args, says in cases:
    r = h.ffsr(*args, timeout=30)
    h.check(r.returncode == USAGE and says in r.stderr and "--help" in r.stderr,
            "ffsr %s: usage error %d saying %r" % (" ".join(a.replace(h.ROOT + "/", "") for a in args), USAGE, says),
            "exit %d: %s" % (r.returncode, r.stderr))
h.check(not os.path.exists(os.path.join(d, "never")), "a usage error starts nothing and writes no folder")

# A run: the folder is self-contained, the numbers are rounded.
out = os.path.join(d, "first")
p = subprocess.run([os.path.join(h.BIN, "ffsr"), "run", PD, "--out", out, "--no-plot", "--log-level", "debug",
                    "--run-id", h.run_id("cli")], env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                   timeout=180)
h.check(p.returncode == 0, "pd_reach completes", p.stdout + p.stderr)
m = re.search(r"simulated (\S+) s in (\S+) s wall \(real-time factor (\S+)\)", p.stdout)
h.check(m and m.group(1) == "12.5" and re.fullmatch(r"\d+\.\d\d", m.group(2)) and len(m.group(3)) <= 5,
        "the summary's numbers are rounded: " + (m.group(0) if m else p.stdout[:300]))
run = json.load(open(os.path.join(out, "run.json")))
h.check(run.get("version") == version, "run.json has the version (%s)" % run.get("version"))
with open(PD, "rb") as a, open(os.path.join(out, "scenario.json"), "rb") as b:
    h.check(a.read() == b.read() and run.get("scenario_copy") == "scenario.json", "the scenario as run is in the folder")
with open(os.path.join(h.ROOT, "configs", "dds", "localhost.xml"), "rb") as a, open(os.path.join(out, "dds.xml"), "rb") as b:
    h.check(a.read() == b.read() and run.get("dds_config") == "dds.xml", "the DDS configuration used is in the folder (dds.xml)")
paths = [v for k, v in run.items() if isinstance(v, str) and v.startswith("/")]
h.check(not paths, "run.json names no path of this machine", str(paths))
with open(os.path.join(out, "logs", "plant.log")) as f:
    h.check("[debug]" in f.read(), "--log-level debug reaches the processes (plant.log has debug lines)")

# A reused --out: refused, then cleared by --force (no stale file survives).
stale = os.path.join(out, "stale.txt")
open(stale, "w").write("from an earlier run\n")
r = h.ffsr("run", PD, "--out", out, "--quiet", "--no-plot", timeout=60)
h.check(r.returncode == USAGE and "--force" in r.stderr and os.path.exists(stale),
        "a reused --out is refused, naming --force, and left as it was: " + r.stderr.strip())
r = h.ffsr("run", PD, "--out", out, "--quiet", "--no-plot", "--force", timeout=180)
h.check(r.returncode == 0 and not os.path.exists(stale) and os.path.exists(os.path.join(out, "summary.json")),
        "--force clears the folder first (the stale file is gone) and runs", r.stderr)
other = os.path.join(d, "not_results")
os.makedirs(other)
open(os.path.join(other, "keep.txt"), "w").write("mine\n")
r = h.ffsr("run", PD, "--out", other, "--force", timeout=60)
h.check(r.returncode == USAGE and os.path.exists(os.path.join(other, "keep.txt")) and "not a results folder" in r.stderr,
        "--force never clears a folder that is not a results folder: " + r.stderr.strip())
# The observers as verbs: ffsr run --foxglove starts the bridge beside the run (the run's log is
# the same), ffsr echo and ffsr bridge refuse a bad topic or option as usage errors.
import socket
with socket.socket() as sk:
    sk.bind(("127.0.0.1", 0))
    port = sk.getsockname()[1]
fox = os.path.join(d, "foxglove")
r = h.ffsr("run", PD, "--out", fox, "--no-plot", "--foxglove", "--foxglove-port", str(port), "--run-id", h.run_id("fox"), timeout=180)
ref = json.load(open(os.path.join(out, "summary.json")))["state_log_sha256"]
got = json.load(open(os.path.join(fox, "summary.json")))["state_log_sha256"] if os.path.exists(os.path.join(fox, "summary.json")) else None
log = open(os.path.join(fox, "logs", "bridge.log")).read() if os.path.exists(os.path.join(fox, "logs", "bridge.log")) else ""
h.check(r.returncode == 0 and ("ws://127.0.0.1:%d" % port) in r.stdout and "ws://" in log and got == ref,
        "ffsr run --foxglove serves the run on the port it names, and the state log is the same", r.stdout + r.stderr + log)
for args, says in ((("echo", "nope"), "nope"), (("bridge", "--port", "x"), "x"), (("run", PD, "--in-process", "--foxglove"), "--foxglove")):
    r = h.ffsr(*args, timeout=30)
    h.check(r.returncode == USAGE and says in r.stderr, "ffsr %s: a usage error" % " ".join(a.replace(h.ROOT + "/", "") for a in args),
            r.stderr)
h.done()
