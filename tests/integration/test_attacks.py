"""Only the run's own processes can steer it. An attacker built from idl/ffsr.idl alone
(ffsr-rogue), joined to a paused run's partition with each writer claiming the id it forges,
sends a Grant with every source zero, a Grant with stop, a RunStatus `ended`, a start grant, a
State from a stranger and one from `plant` one step ahead, a Command under joint_pd's id with
valid values and one with NaN, and a ControlRequest `stop` without the token; a second one races
joint_pd with a NaN Command for each of 30 steps. Every sample is rejected by sender, counted
under the attacker's GUID and host in summary.json and logged once per sender; the run completes
with the state log of a clean run, and nobody is blamed. `ffsr ctl` reaches a run only with the
token in its folder (mode 0600) and only for the user who started it; a second run with a live
run's id is refused before it starts anything, naming the live run's processes and host (and a
second orchestrator started by hand gives up, naming the live one)."""
import copy
import json
import os
import shutil
import socket
import stat
import subprocess
import time

import harness as h

d = h.scratch("attacks")
scenario = os.path.join(h.ROOT, "configs", "pd_reach.json")
ROGUE = os.path.join(h.BIN, "ffsr-rogue")
HOST = socket.gethostname()

code, ref, out = h.run(scenario, os.path.join(d, "clean"), tag="clean")
h.check(code == 0 and ref and ref["end_reason"] == "completed", "clean run of pd_reach completes", out)

out_dir = os.path.join(d, "attacked")
p, rid = h.start_run(scenario, out_dir, "--paused", tag="attacked")
h.wait_until_paused(rid)

# ---- one run per run id: refused before anything starts, naming the live run's processes ----
second = os.path.join(d, "second")
r = h.ffsr("run", scenario, "--out", second, "--run-id", rid, "--quiet", timeout=60)
h.check(r.returncode == 1 and "already live" in r.stderr and all(w in r.stderr for w in ("plant", "orchestrator", "joint_pd", HOST))
        and not os.path.exists(second),
        "a second run with the live run's id is refused, naming its processes and host, with no folder written", r.stderr)

# Started by hand, a second orchestrator of the live run id hears the live one and gives up.
twin_out = os.path.join(d, "twin")
twin = subprocess.run([os.path.join(h.BIN, "ffsr-orchestrator"), "--scenario", scenario, "--run-id", rid, "--out", twin_out],
                      env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=60)
ts = h.read_summary(twin_out)
h.check(twin.returncode == 1 and ts and ts["end_reason"] == "error" and "already live" in ts["end_detail"] and HOST in ts["end_detail"],
        "a second orchestrator started by hand with the live run's id gives up, naming the live one: %s"
        % (ts and ts["end_detail"]), twin.stdout[-1500:])

# ---- ffsr ctl: the token, per user ----
token_path = os.path.join(out_dir, "control_token")
mode = stat.S_IMODE(os.stat(token_path).st_mode)
h.check(mode == 0o600 and len(open(token_path).read().strip()) == 32,
        "the run's control token is in its folder, mode %o, 128 bits" % mode)
r = h.ffsr("ctl", "status", "--run", rid)
h.check(r.returncode == 0 and r.stdout.startswith("run %s: " % rid), "a reply names the run it came from: " + r.stdout.strip())
# Another user: its own state folder, so neither the default run nor the run id lead to user A's run.
user_b = dict(h.ENV, HOME=os.path.join(d, "home_b"), XDG_RUNTIME_DIR=os.path.join(d, "runtime_b"))
os.makedirs(user_b["XDG_RUNTIME_DIR"])
for extra in ([], ["--run", rid]):
    r = subprocess.run([os.path.join(h.BIN, "ffsr"), "ctl", "pause"] + extra, env=user_b, stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True, timeout=30)
    h.check(r.returncode == 1 and ("no run given" in r.stderr or "not started by this user" in r.stderr),
            "another user's `ffsr ctl pause %s` does not find user A's run: %s" % (" ".join(extra), r.stderr.strip()))
# A request with the run id but not the token (a folder with the run's run.json and another token).
fake = os.path.join(d, "fake_folder")
os.makedirs(fake)
shutil.copy(os.path.join(out_dir, "run.json"), fake)
with open(os.path.join(fake, "control_token"), "w") as f:
    f.write("0" * 32 + "\n")
r = h.ffsr("ctl", "stop", "--run", fake, timeout=30)
h.check(r.returncode == 1 and ("run %s refuses" % rid) in r.stderr, "a request with a wrong token is refused: " + r.stderr.strip())

# ---- the forgeries, while the run waits at step 0 ----
forge = subprocess.run([ROGUE, "--run-id", rid, "--attack", "forge"], env=h.ENV, stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True, timeout=90)
sent = json.loads(forge.stdout.strip().splitlines()[-1]) if forge.returncode == 0 else {}
h.check(forge.returncode == 0 and sent.get("total") == 9, "the attacker sent its 9 forgeries", forge.stdout)
follow = subprocess.Popen([ROGUE, "--run-id", rid, "--attack", "follow", "--count", "30", "--name", "rogue_follow"], env=h.ENV,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
h.check(follow.stdout.readline().strip() == "ready", "the racing attacker is matched")
h.ffsr("ctl", "resume", "--run", rid, check=True)
stdout, stderr = p.communicate(timeout=120)
follow_out = follow.communicate(timeout=60)[0]
raced = json.loads(follow_out.strip().splitlines()[-1]) if follow.returncode == 0 else {}
s = h.read_summary(out_dir)

h.check(p.returncode == 0 and s and s["end_reason"] == "completed", "attacked, the run completes (exit %s)" % p.returncode,
        stdout + stderr)
h.check(s and s["state_log_sha256"] == ref["state_log_sha256"],
        "attacked, the state log is bit-identical to the clean run's (%s)" % (s and s["state_log_sha256"][:16]))
h.check(s and s["faults"] == [], "nobody is blamed: no fault (the NaN under joint_pd's id is not joint_pd's)", s and s["faults"])

by_guid = {x["participant_guid"]: x for x in (s or {}).get("rejected_by_sender", [])}
mine = by_guid.get(sent.get("participant_guid"), {})
h.check(mine.get("sender") == "rogue" and mine.get("host") == HOST and mine.get("pid", 0) > 0,
        "the summary names the attacker: its GUID, host and pid (%s)" % {k: mine.get(k) for k in ("sender", "host", "pid")})
for topic, what in (("ffsr_grant", "Grant with every source zero, Grant with stop, start grant"),
                    ("ffsr_status", "RunStatus ended"), ("ffsr_state", "State from a stranger, State of `plant` one step ahead"),
                    ("ffsr_command", "Command under joint_pd with valid values, with NaN"),
                    ("ffsr_control", "ControlRequest stop without the token")):
    h.check(mine.get("topics", {}).get(topic) == sent["sent"].get(topic) and sent["sent"].get(topic),
            "rejected and counted under the attacker: %s (%s of %s on %s)" % (what, mine.get("topics", {}).get(topic),
                                                                             sent["sent"].get(topic), topic))
h.check(mine.get("samples") == sent.get("total"), "all %s forgeries counted, none applied (%s)" % (sent.get("total"), mine.get("samples")))
racer = by_guid.get(raced.get("participant_guid"), {})
h.check(follow.returncode == 0 and racer.get("sender") == "rogue_follow" and racer.get("samples") == raced.get("total") == 30,
        "the racing NaN commands under joint_pd's id: 30 sent, %s rejected under the racer's GUID" % racer.get("samples"), follow_out)
ctl_rejected = [x for x in by_guid.values() if x["sender"].startswith("ctl_") and x["topics"].get("ffsr_control") == 1]
h.check(len(ctl_rejected) == 1, "the wrong-token request is counted under its sender (%s)" % [x["sender"] for x in ctl_rejected])
total = sum(x["samples"] for x in by_guid.values())
h.check(s and s["rejected_samples"] == total, "rejected_samples (%s) is the sum over the senders (%d)" % (s and s["rejected_samples"], total))

# Logged once per sender, not once per sample: one event each, one line in each receiver's log.
events = [e for e in h.read_events(out_dir) if e["kind"] == "rejected"]
per_sender = {}
for e in events:
    per_sender[e["participant_guid"]] = per_sender.get(e["participant_guid"], 0) + 1
h.check(per_sender.get(sent.get("participant_guid")) == 1 and per_sender.get(raced.get("participant_guid")) == 1
        and all(n == 1 for n in per_sender.values()), "one `rejected` event per sender (%s)" % per_sender)
for proc in ("plant", "orchestrator", "joint_pd", "attitude_pd"):
    log = open(os.path.join(out_dir, "logs", proc + ".log")).read()
    lines = [l for l in log.splitlines() if "rejected a sample" in l and sent.get("participant_guid", "?") in l]
    h.check(len(lines) == 1 and HOST in lines[0], "%s logged the attacker once, with its GUID and host" % proc, log[-1500:])

# ---- a controller that joins after the start is pinned through the orchestrator ----
# Started by hand once the run waits at step 0, joint_pd_b is pinned by the orchestrator and
# named in the roster of the grant before the one that first assigns it; the plant then counts
# its commands (without the roster it would reject them, and the run would end in a fault).
late = h.load_default()
b = copy.deepcopy(late["controllers"][1])
b["id"] = "joint_pd_b"
b["params"]["kp"] = [40, 40, 15]
late["controllers"].append(b)
late_path = h.write_scenario(d, "late", late)
late_out = os.path.join(d, "late")
late_rid = h.run_id("late")


def start(*cmd):
    return subprocess.Popen([os.path.join(h.BIN, cmd[0]), "--scenario", late_path, "--run-id", late_rid] + list(cmd[1:]),
                            env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


procs = [start("ffsr-orchestrator", "--out", late_out, "--paused"), start("ffsr-plant"),
         start("ffsr-controller", "--id", "attitude_pd"), start("ffsr-controller", "--id", "joint_pd")]
h.wait_until_paused(late_rid)
procs.append(start("ffsr-controller", "--id", "joint_pd_b"))
until = time.time() + 30
while time.time() < until:  # until it has announced itself and its commands reach both
    r = h.ffsr("ctl", "assign", "joints", "joint_pd_b", "--at-step", "100", "--run", late_rid)
    if r.returncode == 0 or "try again" not in r.stderr and "not announced" not in r.stderr:
        break
    time.sleep(0.1)
h.check(r.returncode == 0, "a controller started after the start is accepted for a swap: " + (r.stdout + r.stderr).strip())
h.ffsr("ctl", "resume", "--run", late_rid, check=True)
code = h.wait_run(procs)
s = h.read_summary(late_out)
joints = [(x["controller"], x["first_step"]) for x in (s or {}).get("assignments", []) if x["channel"] == "joints"]
h.check(code == 0 and s and s["end_reason"] == "completed" and s["faults"] == [] and joints == [("joint_pd", 0), ("joint_pd_b", 100)]
        and s["rejected_samples"] == 0,
        "the late controller drives the joints from step 100, counted by the plant, nothing rejected (%s)" % joints,
        procs[0].stdout.read()[-2000:])
h.done()
