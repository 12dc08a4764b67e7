"""Shared helpers of the integration tests: real processes, real Cyclone DDS.

Every test gets its own run ids (so its runs cannot see another's samples) and its own
scratch folder. A test is a plain script: it exits non-zero with a message on failure.
"""
import argparse
import csv
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def parse_args():
    p = argparse.ArgumentParser()
    p.add_argument("--bin", default=os.path.join(ROOT, "build", "bin"))
    args, _ = p.parse_known_args()
    return args


ARGS = parse_args()
BIN = ARGS.bin
ENV = dict(os.environ)
ENV.setdefault("CYCLONEDDS_URI", "file://" + os.path.join(ROOT, "configs", "dds", "localhost.xml"))

_failures = []
_passes = []


def scratch(name):
    d = os.path.join(tempfile.gettempdir(), "ffsr-tests", name)
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    return d


def load_default():
    """The PD reach scenario the runtime tests vary (configs/pd_reach.json)."""
    with open(os.path.join(ROOT, "configs", "pd_reach.json")) as f:
        return json.load(f)


def long_run(sim_s):
    """pd_reach with its one phase `reach` lasting `sim_s` simulated seconds and no early exit, so
    that there is a "mid-run" to kill in."""
    s = load_default()
    s["phases"] = [{"name": "reach", "assign": {"wheels": "attitude_pd", "joints": "joint_pd"},
                    "exits": [{"to": "end", "after_s": sim_s}]}]
    s["max_time_s"] = 2 * sim_s
    return s


def write_scenario(folder, name, scenario):
    path = os.path.join(folder, name + ".json")
    with open(path, "w") as f:
        json.dump(scenario, f, indent=1)
    return path


def run_id(tag):
    return "t%s_%d_%d" % (tag, os.getpid(), int(time.time() * 1000) % 100000000)


def ffsr(*args, timeout=120, check=False):
    """Runs build/bin/ffsr to the end; returns CompletedProcess."""
    p = subprocess.run([os.path.join(BIN, "ffsr")] + list(args), env=ENV, stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True, timeout=timeout)
    if check and p.returncode != 0:
        raise AssertionError("ffsr %s failed (%d):\n%s\n%s" % (" ".join(args), p.returncode, p.stdout, p.stderr))
    return p


def start_run(scenario_path, out, *extra, tag="run", quiet=True):
    """Starts `ffsr run` in the background; returns (Popen, run id)."""
    rid = run_id(tag)
    # No overview.png unless a test asks for it ("--plot"): it costs seconds per run.
    extra = [x for x in extra if x != "--plot"] if "--plot" in extra else list(extra) + ["--no-plot"]
    # A test may run into the same folder again (a retry, a second pass): --force clears it, as a
    # user would ask; test_cli checks the refusal without it.
    extra = [x for x in extra if x != "--no-force"] if "--no-force" in extra else list(extra) + ["--force"]
    p = subprocess.Popen([os.path.join(BIN, "ffsr"), "run", scenario_path, "--out", out, "--run-id", rid]
                         + (["--quiet"] if quiet else []) + extra, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return p, rid


def run(scenario_path, out, *extra, tag="run", timeout=180):
    """Runs a scenario to the end with the launcher; returns (exit code, summary or None, output)."""
    p, rid = start_run(scenario_path, out, *extra, tag=tag)
    stdout, stderr = p.communicate(timeout=timeout)
    if "died at the end of the run" in stderr:  # every test's runs: no process crashes on its way out
        check(False, "no process of %s died at the end of the run" % os.path.basename(scenario_path), stderr)
    return p.returncode, read_summary(out), stdout + stderr


def read_summary(out):
    path = os.path.join(out, "summary.json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


def read_events(out):
    path = os.path.join(out, "events.jsonl")
    if not os.path.exists(path):
        return []
    events = []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if line:
                try:
                    events.append(json.loads(line))
                except ValueError:
                    pass  # a line being written
    return events


def end_event(out):
    """The run's `end` event from events.jsonl (its end_reason, detail, and shadow_drain when a
    completed run waited for shadows' last commands), or None if there is none yet."""
    return next((e for e in read_events(out) if e["kind"] == "end"), None)


def read_state(out):
    """state.csv as (header names without units, list of rows as dicts of floats/strings)."""
    with open(os.path.join(out, "state.csv")) as f:
        rows = list(csv.reader(f))
    if not rows:  # made but empty: the orchestrator died before its header was written
        return [], []
    names = [h.split(" {")[0] for h in rows[0]]
    data = []
    for r in rows[1:]:
        d = {}
        for n, v in zip(names, r):
            try:
                d[n] = float(v)
            except ValueError:
                d[n] = v
        data.append(d)
    return names, data


def patient(scenario):
    """`scenario` (a loaded dict) with a step timeout of 10 s and a liveliness lease of 5 s, for
    tests of many processes at once that are not about fault detection: on 2 busy cores, the
    shipped 0.5 s of each can starve a process into a fault (a fresh-clone run of test_scale once
    ended `fault`: joint_pd "lost liveliness" at step 608, alive all along). Both are wall clock
    only, so the state log is the same. Returns the same dict."""
    scenario["runtime"]["step_timeout_s"] = 10
    scenario["runtime"]["liveliness_lease_s"] = 5
    return scenario


def read_commands(out):
    """commands.csv as a list of dicts, one per command and channel: t (float), step (int),
    controller, role, channel (strings) and values (the row's floats; empty cells are left out)."""
    with open(os.path.join(out, "commands.csv")) as f:
        rows = list(csv.reader(f))
    return [{"t": float(r[0]), "step": int(r[1]), "controller": r[2], "role": r[3], "channel": r[4],
             "values": [float(v) for v in r[5:] if v != ""]} for r in rows[1:]]


def momentum_drift(rows, disturbance=(0.0, 0.0, 0.1)):
    """max |L - L0 - D t| / max body |L| and max |P - P0| / max body |P| over every step of
    read_state() rows, D the constant base disturbance torque (the Chapter 5 scenarios' 0.1 N m)."""
    r0 = rows[0]
    scale_L = max(r["max_body_L"] for r in rows)
    scale_P = max(r["max_body_P"] for r in rows)
    dL = max(math.sqrt(sum((r["L_" + a] - r0["L_" + a] - disturbance[i] * r["t"]) ** 2 for i, a in enumerate("xyz")))
             for r in rows)
    dP = max(math.sqrt(sum((r["P_" + a] - r0["P_" + a]) ** 2 for a in "xyz")) for r in rows)
    return dL / scale_L, dP / scale_P


def state_rows(out):
    try:
        with open(os.path.join(out, "state.csv")) as f:
            return max(0, sum(1 for _ in f) - 1)
    except FileNotFoundError:
        return 0


def pid_of(out, participant, timeout=30):
    """The pid a participant announced (events.jsonl)."""
    until = time.time() + timeout
    while time.time() < until:
        for e in read_events(out):
            if e.get("kind") == "announce" and e.get("participant") == participant:
                return e["pid"]
        time.sleep(0.02)
    raise AssertionError("%s never announced itself in %s" % (participant, out))


def wait_rows(out, n, timeout=60):
    until = time.time() + timeout
    while time.time() < until:
        if state_rows(out) >= n:
            return
        time.sleep(0.01)
    raise AssertionError("state.csv of %s never reached %d rows" % (out, n))


def check(condition, message, detail=None):
    """Records one assertion; `detail` is printed only when it fails."""
    if condition:
        _passes.append(message)
        print("  ok   " + message, flush=True)
    else:
        _failures.append(message)
        print("  FAIL " + message, flush=True)
        if detail:
            print("       " + str(detail).replace("\n", "\n       "), flush=True)


def done():
    """Prints the closing line and exits with the right status."""
    print("%d passed, %d failed" % (len(_passes), len(_failures)))
    sys.exit(1 if _failures else 0)


def ctl(rid, *args):
    """`ffsr ctl ARGS --run RID`; returns (exit code, its output). It waits up to 20 s for the
    orchestrator's answer (ctl's default is 5 s: a fresh process's discovery, and a --secure
    run's handshakes, can take longer on a busy machine)."""
    p = ffsr("ctl", *args, "--run", rid, "--timeout", "20", timeout=60)
    return p.returncode, (p.stdout + p.stderr).strip()


def wait_until_paused(rid, timeout=30):
    """Waits until a run holds paused (a --paused run: at step 0, every participant matched);
    returns the step it holds at."""
    until = time.time() + timeout
    while time.time() < until:
        code, msg = ctl(rid, "status")
        if "mode paused" in msg:
            return int(re.search(r"step (-?\d+)", msg).group(1))
        time.sleep(0.05)
    raise AssertionError("run %s never paused" % rid)


def wait_run(procs, timeout=120):
    """Hand-started processes of a run, the orchestrator first: waits for it, then gives the others
    10 s each to leave by themselves (they do on its stop grant) before killing them; returns the
    orchestrator's exit code."""
    code = procs[0].wait(timeout=timeout)
    for p in procs[1:]:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
    return code


def kill_quietly(pid, sig=signal.SIGKILL):
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass


def pids_with(text):
    """Pids whose command line (its arguments joined by spaces) contains `text`: read from /proc in
    this process, so that a poll can catch a process that lives a tenth of a second (a pgrep per
    poll is a fork and a scan of its own)."""
    pids = []
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open("/proc/%s/cmdline" % name, "rb") as f:
                cmdline = f.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmdline and int(name) != os.getpid():
            pids.append(int(name))
    return pids


def processes_of(rid, exe=""):
    """Pids of the processes of run `rid` still alive (only `exe`'s, if given: e.g. ffsr-orchestrator)."""
    pattern = (exe + " .*" if exe else "") + "--run-id " + rid + "( |$)"
    out = subprocess.run(["pgrep", "-f", "--", pattern], stdout=subprocess.PIPE, text=True).stdout.split()
    return [int(p) for p in out]


def whole_rows_problems(folder):
    """What in a results folder is not whole rows: a text file that does not end with a newline,
    a CSV row without its header's column count, a JSON line that does not parse, a JSON file
    that does not parse, an MCAP file that does not end at a record boundary. [] if none."""
    problems = []
    for name in sorted(os.listdir(folder)):
        path = os.path.join(folder, name)
        if not os.path.isfile(path):
            continue
        with open(path, "rb") as f:
            data = f.read()
        if name.endswith(".mcap"):
            problems += _mcap_problems(name, data)
            continue
        text = data.decode("utf-8", "replace")
        if name.endswith(".json"):
            try:
                json.loads(text)
            except ValueError as e:
                problems.append("%s: not valid JSON (%s)" % (name, e))
            continue
        if not (name.endswith(".csv") or name.endswith(".jsonl")):
            continue
        if text and not text.endswith("\n"):
            problems.append("%s: ends in a partial row %r" % (name, text[-80:]))
        lines = text.split("\n")[:-1]
        if name.endswith(".csv"):
            rows = list(csv.reader(lines))
            bad = [i for i, r in enumerate(rows) if len(r) != len(rows[0])]
            if bad:
                problems.append("%s: %d rows without the header's %d columns, first line %d: %r"
                                % (name, len(bad), len(rows[0]), bad[0] + 1, lines[bad[0]][:80]))
        else:
            for i, line in enumerate(lines):
                try:
                    json.loads(line)
                except ValueError:
                    problems.append("%s: line %d is not JSON: %r" % (name, i + 1, line[:80]))
                    break
    return problems


def _mcap_problems(name, data):
    magic = b"\x89MCAP0\r\n"
    if not data:
        return []  # created, nothing written yet: no partial record either
    if not data.startswith(magic):
        return ["%s: no MCAP magic" % name]
    at = len(magic)
    while at < len(data):
        if data[at:] == magic:  # the closing magic after the footer
            return []
        if at + 9 > len(data):
            return ["%s: a partial record head at byte %d" % (name, at)]
        length = int.from_bytes(data[at + 1:at + 9], "little")
        if at + 9 + length > len(data):
            return ["%s: a partial record at byte %d (%d of %d bytes)" % (name, at, len(data) - at - 9, length)]
        at += 9 + length
    return []
