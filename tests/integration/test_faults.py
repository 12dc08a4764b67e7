"""Dead and hung controllers, over real processes: SIGKILL and SIGSTOP are detected within
the step timeout, named, and each channel's fault policy (abort, hold, zero, failover) is
applied; a controller that publishes non-finite torques is named as misbehaving."""
import copy
import os
import signal
import subprocess
import threading
import time

import harness as h

d = h.scratch("faults")
base = h.load_default()
# A long run, so that there is a "mid-run" to kill in: 100 s simulated, no early exit.
base["phases"] = [{"name": "reach", "assign": {"wheels": "attitude_pd", "joints": "joint_pd"},
                   "exits": [{"to": "end", "after_s": 100}]}]
base["max_time_s"] = 200
standby = copy.deepcopy(base["controllers"][1])
standby["id"] = "joint_pd_b"
base["controllers"].append(standby)


def scenario_spec(wheels="abort", joints="abort", standby_id=None):
    s = copy.deepcopy(base)
    s["channels"] = {"wheels": {"fault_policy": wheels}, "joints": {"fault_policy": joints}}
    if standby_id:
        s["channels"]["joints"]["standby"] = standby_id
    return s


def scenario_with(name, wheels="abort", joints="abort", standby_id=None):
    return h.write_scenario(d, name, scenario_spec(wheels, joints, standby_id))


def kill_mid_run(name, path, victim, sig=signal.SIGKILL, rows=800):
    """Runs `path`, sends `sig` to `victim` once `rows` states are recorded; returns
    (exit code, summary, seconds from the signal to the first fault's decision (its unix_time_s)
    and to the summary, output)."""
    out = os.path.join(d, name)
    p, rid = h.start_run(path, out, tag=name)
    pid = h.pid_of(out, victim)
    h.wait_rows(out, rows)
    os.kill(pid, sig)
    t_kill = time.time()
    t_summary = None
    while p.poll() is None:
        if t_summary is None and os.path.exists(os.path.join(out, "summary.json")):
            t_summary = time.time()
        time.sleep(0.005)
    if t_summary is None:
        t_summary = time.time()
    output = p.stdout.read() + p.stderr.read()
    if sig == signal.SIGSTOP:
        h.kill_quietly(pid, signal.SIGKILL)
    s = h.read_summary(out)
    decided = s["faults"][0]["unix_time_s"] - t_kill if s and s.get("faults") else float("inf")
    return p.returncode, s, (decided, t_summary - t_kill), output


# abort: the run ends `fault` within 2 s, naming the controller.
code, s, dt, out = kill_mid_run("abort", scenario_with("abort"), "joint_pd")
h.check(code == 2 and s and s["end_reason"] == "fault", "abort: SIGKILL of joint_pd ends the run `fault`, exit 2 (got %s)" % code, out)
h.check(s and s["faults"] and s["faults"][0]["participant"] == "joint_pd" and s["faults"][0]["policy"] == "abort",
        "abort: the summary names joint_pd", s and s["faults"])
h.check(s and "joint_pd" in s["end_detail"], "abort: the end detail names joint_pd: %s" % (s and s["end_detail"]))
# Decided within 2 s (the orchestrator's clock, this machine's); the summary follows once the
# recorder, at nice 19, has written everything out, which a busy machine can delay.
h.check(dt[0] < 2.0 and dt[1] < 30, "abort: the fault is decided %.2f s after the kill (< 2 s), the summary written %.2f s "
        "after the kill" % dt)
names, rows = h.read_state(os.path.join(d, "abort"))
h.check([int(r["step"]) for r in rows] == list(range(len(rows))) and len(rows) == s["steps"] + 1,
        "abort: state.csv is complete up to the last step (%d rows)" % len(rows))

# hold and zero: the run goes on to completion without the controller.
for policy, source in (("hold", "$hold"), ("zero", "$zero")):
    code, s, dt, out = kill_mid_run(policy, scenario_with(policy, joints=policy), "joint_pd")
    h.check(code == 0 and s and s["end_reason"] == "completed", "%s: the run completes after joint_pd is killed" % policy, out)
    f = s["faults"][0] if s and s["faults"] else {}
    h.check(f.get("participant") == "joint_pd" and f.get("policy") == policy, "%s: the fault is recorded with its policy" % policy, s and s["faults"])
    joints = [a for a in s["assignments"] if a["channel"] == "joints"] if s else []
    h.check(len(joints) == 2 and joints[0]["controller"] == "joint_pd" and joints[1]["controller"] == source
            and joints[1]["first_step"] == f.get("step") and joints[1]["last_step"] == s["steps"] - 1,
            "%s: joints driven by joint_pd, then by %s from the fault step %s" % (policy, source, f.get("step")), joints)
    names, rows = h.read_state(os.path.join(d, policy))
    k = f.get("step", 0)
    if policy == "zero":
        zero_after = all(r["joint_torque_%d" % i] == 0.0 for r in rows[k + 1:] for i in (1, 2, 3))
        h.check(zero_after, "zero: every joint torque applied after step %d is 0" % k)
    else:
        held = rows[k]["joint_torque_1"]
        h.check(all(r["joint_torque_1"] == held for r in rows[k + 1:]), "hold: the last joint torque is held after step %d" % k)

# failover: the standby takes over at a step boundary.
code, s, dt, out = kill_mid_run("failover", scenario_with("failover", joints="failover", standby_id="joint_pd_b"), "joint_pd")
f = s["faults"][0] if s and s["faults"] else {}
h.check(code == 0 and s and s["end_reason"] == "completed", "failover: the run completes", out)
joints = [a for a in s["assignments"] if a["channel"] == "joints"] if s else []
h.check("handover_step" in f and len(joints) == 2 and joints[1]["controller"] == "joint_pd_b"
        and joints[1]["first_step"] == f["handover_step"] and joints[0]["last_step"] == f["handover_step"] - 1,
        "failover: joint_pd_b drives joints from the hand-over step %s" % f.get("handover_step"), joints)
names, rows = h.read_state(os.path.join(d, "failover"))
h.check([int(r["step"]) for r in rows] == list(range(s["steps"] + 1)), "failover: no step lost or doubled")

# SIGSTOP (a hung controller) is detected the same way.
code, s, dt, out = kill_mid_run("sigstop", scenario_with("sigstop"), "attitude_pd", sig=signal.SIGSTOP)
h.check(code == 2 and s and s["faults"] and s["faults"][0]["participant"] == "attitude_pd"
        and s["faults"][0]["kind"] in ("stopped", "lost_liveliness", "timeout"), "SIGSTOP of attitude_pd: fault, named (%s)"
        % (s and s["faults"] and s["faults"][0]["kind"]), s and s["faults"])
h.check(dt[0] < 2.0 and dt[1] < 30, "SIGSTOP: detected %.2f s after the signal (< 2 s), summarised %.2f s after the signal" % dt)

# --debug: no wall-clock timeouts, so a controller may sit in a debugger (here: stopped for 2 s).
out_dir = os.path.join(d, "debug")
p, rid = h.start_run(scenario_with("debug"), out_dir, "--debug", tag="dbg")
pid = h.pid_of(out_dir, "joint_pd")
h.wait_rows(out_dir, 500)
os.kill(pid, signal.SIGSTOP)
time.sleep(2.0)
os.kill(pid, signal.SIGCONT)
stdout, stderr = p.communicate(timeout=120)
s = h.read_summary(out_dir)
h.check(p.returncode == 0 and s["end_reason"] == "completed" and s["faults"] == [],
        "--debug: a controller stopped for 2 s (4x the step timeout) is no fault; the run completes", s and s["faults"])

# A dead plant is named too, and the recording up to that point is kept.
code, s, dt, out = kill_mid_run("plant_killed", scenario_with("plant_killed", joints="hold", wheels="hold"), "plant")
h.check(code == 2 and s and s["end_reason"] == "fault" and s["faults"] and s["faults"][-1]["participant"] == "plant",
        "SIGKILL of the plant: the run ends `fault`, naming the plant", s and s["faults"])
names, rows = h.read_state(os.path.join(d, "plant_killed"))
h.check(len(rows) == s["steps"] + 1 and len(rows) >= 800, "plant killed: state.csv kept up to the last step (%d rows)" % len(rows))

# A dead orchestrator: the launcher names it, stops the rest, and the recording so far is kept.
out_dir = os.path.join(d, "orchestrator_killed")
p, rid = h.start_run(scenario_with("orchestrator_killed"), out_dir, tag="orchk")
h.wait_rows(out_dir, 800)
orch = h.processes_of(rid, "ffsr-orchestrator")
h.kill_quietly(orch[0])
t0 = time.time()
stdout, stderr = p.communicate(timeout=60)
h.check(p.returncode != 0 and "orchestrator" in stderr, "orchestrator killed: the launcher fails and names it (%.1f s)" % (time.time() - t0),
        stdout + stderr)
h.check(h.state_rows(out_dir) >= 800, "orchestrator killed: state.csv keeps the recorded rows (%d)" % h.state_rows(out_dir))
left = h.processes_of(rid)
h.check(not left, "orchestrator killed: no process of the run is left (%s)" % left)

def run_processes(name, path, plant_extra=(), joint_extra=(), orchestrator_extra=(), standby_extra=(), rid=None):
    """Starts every process of `path` by hand (so that each can get its own flags); returns
    (orchestrator exit code, its output, the results folder). The plant's output goes to
    <results folder>.plant.log."""
    rid = rid or h.run_id(name)
    out_dir = os.path.join(d, name)
    procs = [subprocess.Popen([os.path.join(h.BIN, "ffsr-orchestrator"), "--scenario", path, "--run-id", rid, "--out", out_dir]
                              + list(orchestrator_extra), env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)]
    plant_log = open(out_dir + ".plant.log", "w")
    for exe, extra in (("ffsr-plant", list(plant_extra)), ("ffsr-controller", ["--id", "attitude_pd"]),
                       ("ffsr-controller", ["--id", "joint_pd"] + list(joint_extra)), ("ffsr-controller", ["--id", "joint_pd_b"] + list(standby_extra))):
        log = plant_log if exe == "ffsr-plant" else subprocess.DEVNULL
        procs.append(subprocess.Popen([os.path.join(h.BIN, exe), "--scenario", path, "--run-id", rid] + extra,
                                      env=h.ENV, stdout=log, stderr=subprocess.STDOUT if log != subprocess.DEVNULL else log))
    code = procs[0].wait(timeout=120)
    for p in procs[1:]:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
    return code, procs[0].stdout.read(), out_dir


# A controller that dies in the middle of its write reaches the orchestrator but not the plant.
# The plant reports the command it lacks, so the controller is blamed, not the plant
# (`--inject drop-command:` makes the plant drop it on arrival, as if lost).
code, out, out_dir = run_processes("lost_abort", scenario_with("lost_abort"), plant_extra=["--inject", "drop-command:joint_pd@300"])
s = h.read_summary(out_dir)
f = s["faults"][0] if s and s["faults"] else {}
h.check(code == 2 and s and s["end_reason"] == "fault" and f.get("participant") == "joint_pd" and f.get("step") == 300
        and "not the plant" in f.get("detail", ""),
        "lost command, abort: joint_pd is named at step 300, not the plant (%s)" % f, out[-2000:])
waiting = [e for e in h.read_events(out_dir) if e["kind"] == "plant_waiting"]
h.check(waiting and waiting[0]["step"] == 300 and waiting[0]["missing"] == ["joint_pd"],
        "lost command: the plant's report is in events.jsonl (%s)" % waiting)
code, out, out_dir = run_processes("lost_hold", scenario_with("lost_hold", joints="hold"),
                                   plant_extra=["--inject", "drop-command:joint_pd@300"])
s = h.read_summary(out_dir)
names, rows = h.read_state(out_dir)
h.check(code == 0 and s and s["end_reason"] == "completed" and s["faults"] and s["faults"][0]["policy"] == "hold"
        and all(r["joint_torque_1"] == rows[300]["joint_torque_1"] for r in rows[301:]),
        "lost command, hold: the run completes and holds the joints from step 300", out[-2000:])
roles = {(r["controller"], r["step"]): r["role"] for r in h.read_commands(out_dir)}
h.check(roles.get(("joint_pd", 300)) == "unapplied" and roles.get(("joint_pd", 299)) == "active",
        "lost command, hold: commands.csv says joint_pd's command for step 300 was not applied, 299's was (%s, %s)"
        % (roles.get(("joint_pd", 300)), roles.get(("joint_pd", 299))))

# The mirror case: the command reaches the plant but not the orchestrator. The plant applies it
# (it holds it and the grant), the orchestrator declares joint_pd timed out at step 300 once the
# step timeout has passed, and the hold starts at the step whose grant first names it. By then
# the plant has usually integrated that step ahead with joint_pd's command, so it takes the step
# back and integrates it again with the held torque.
code, out, out_dir = run_processes("lost_at_orchestrator", scenario_with("lost_at_orchestrator", joints="hold"),
                                   orchestrator_extra=["--inject", "drop-command:joint_pd@300"])
s = h.read_summary(out_dir)
f = s["faults"][0] if s and s["faults"] else {}
h.check(code == 0 and s and s["end_reason"] == "completed" and f.get("participant") == "joint_pd" and f.get("step") == 300
        and f.get("kind") == "timeout" and f.get("policy") == "hold",
        "lost at the orchestrator, hold: joint_pd times out at step 300 and the run completes (%s)" % f, out[-2000:])
names, rows = h.read_state(out_dir)
held = [a for a in s["assignments"] if a["channel"] == "joints" and a["controller"] == "$hold"] if s else []
first = held[0]["first_step"] if held else None
# Row k of state.csv carries the torque applied over step k-1: row `first` has joint_pd's last
# command, and every later row the same torque, held.
h.check(first is not None and first > 300 and rows[first]["joint_torque_1"] != rows[first - 1]["joint_torque_1"]
        and all(r["joint_torque_1"] == rows[first]["joint_torque_1"] for r in rows[first + 1:]),
        "lost at the orchestrator: the joints hold joint_pd's last applied torque from step %s on" % first)
plant_log = open(out_dir + ".plant.log").read()
print("  info: the plant took %d step(s) back" % plant_log.count("taken back"))

# A standby (a shadow until it is needed) that falls behind: no step waits for it, so the run
# ends with its answers to the last steps still to come; the end drains them (docs/architecture.md).
spec = scenario_spec(joints="failover", standby_id="joint_pd_b")
spec["phases"][0]["exits"][0]["after_s"] = 1000 * spec["dt_s"]  # 1000 steps; the standby 2 ms late from 900 on
spec["runtime"]["step_timeout_s"] = 2.0           # the drain's bound: far more than the lag
lagging = h.write_scenario(d, "lagging_standby", spec)
code, out, out_dir = run_processes("lagging_standby", lagging, standby_extra=["--inject", "lag@900"])
s = h.read_summary(out_dir)
standby_steps = [r["step"] for r in h.read_commands(out_dir) if r["controller"] == "joint_pd_b"]
drain = (h.end_event(out_dir) or {}).get("shadow_drain")
h.check(code == 0 and s and s["end_reason"] == "completed" and standby_steps == list(range(s["steps"])),
        "a lagging standby's commands are recorded for every one of the %d integrated steps (%d rows)"
        % (s["steps"] if s else 0, len(standby_steps)), out[-2000:])
h.check(drain and drain["complete"] and drain["wall_s"] > 0,
        "the run's end waited for them: its end event's shadow_drain %s" % drain)
# One far behind (50 ms a step from 900 on: about 5 s to catch up): `ffsr ctl status` says the
# run is draining, and `ffsr ctl stop` cuts the wait short; the run stays completed.
spec["runtime"]["step_timeout_s"] = 30.0
stalled = h.write_scenario(d, "stalled_standby", spec)
rid = h.run_id("stalled_standby")
ended = {}
runner = threading.Thread(target=lambda: ended.update(r=run_processes("stalled_standby", stalled, rid=rid,
                                                                        standby_extra=["--inject", "lag50@900"])))
runner.start()
said, until = "", time.time() + 120
while runner.is_alive() and time.time() < until and "mode draining" not in said:
    said = h.ctl(rid, "status")[1]
stop_code, stop_said = h.ctl(rid, "stop") if "mode draining" in said else (None, "")
runner.join(timeout=180)
code, out, out_dir = ended.get("r", (None, "", os.path.join(d, "stalled_standby")))
s = h.read_summary(out_dir)
drain = (h.end_event(out_dir) or {}).get("shadow_drain")
h.check("mode draining" in said and stop_code == 0 and "cut short" in stop_said,
        "ffsr ctl status during the wait: %s; ctl stop: %s" % (said, stop_said))
h.check(code == 0 and s and s["end_reason"] == "completed" and drain and not drain["complete"] and drain["wall_s"] < 4.5,
        "the stopped wait ends the run completed, its shadow_drain saying so: %s" % drain, out[-2000:])

# A misbehaving controller: non-finite torques are never applied; the sender is named.
code, out, out_dir = run_processes("nan", scenario_with("nan", joints="hold"), joint_extra=["--inject", "nan@300"])
s = h.read_summary(out_dir)
f = s["faults"][0] if s and s["faults"] else {}
h.check(code == 0 and s["end_reason"] == "completed", "NaN: the run completes under hold", out)
h.check(f.get("participant") == "joint_pd" and f.get("kind") == "misbehaving" and f.get("step") == 300
        and "not finite" in f.get("detail", ""), "NaN: joint_pd named as misbehaving at step 300", f)
names, rows = h.read_state(out_dir)
h.check(all(r["joint_torque_1"] == rows[300]["joint_torque_1"] for r in rows[301:]),
        "NaN: the NaN command was never applied (the held torque is finite: %g)" % rows[301]["joint_torque_1"])
rejected = [e for e in h.read_events(out_dir) if e["kind"] == "rejected"]
h.check(s["rejected_samples"] >= 1 and any("not finite" in e["reason"] for e in rejected),
        "NaN: the sample is rejected, counted (%d) and logged" % s["rejected_samples"])
# Under the fault the grant names another source (hold) than the assignment the plant published
# (joint_pd); the plant restarts its integrator at that step whether it had integrated ahead or
# not, and whether the NaN reached the orchestrator before State{300} or after it. So a second
# run gives the same state log.
code2, out2, out_dir2 = run_processes("nan_again", scenario_with("nan_again", joints="hold"), joint_extra=["--inject", "nan@300"])
s2 = h.read_summary(out_dir2)
h.check(code2 == 0 and s2 and s2["state_log_sha256"] == s["state_log_sha256"],
        "NaN under hold: two runs give the same state log (%s, %s)" % (s["state_log_sha256"][:12], s2 and s2["state_log_sha256"][:12]), out2[-2000:])
h.done()
