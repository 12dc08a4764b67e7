"""Live swap and the control tool, over real processes: a channel moved with `ffsr ctl
assign --at-step K` while the run goes on gives the same state log as a run that had the
new controller scheduled from step K; killing the old controller afterwards changes
nothing; pause, step, run-to and shadow work on a running run."""
import copy
import os
import time

import harness as h

d = h.scratch("live_swap")
base = h.load_default()
b = copy.deepcopy(base["controllers"][1])
b["id"] = "joint_pd_b"
b["params"]["kp"] = [40, 40, 15]
b["params"]["kd"] = [50, 50, 12]
c = copy.deepcopy(base["controllers"][1])
c["id"] = "joint_pd_c"
c["params"]["kp"] = [10, 10, 5]
base["controllers"] += [b, c]
K = 300

scheduled = copy.deepcopy(base)
scheduled["schedule"] = [{"step": K, "channel": "joints", "controller": "joint_pd_b"}]
code_a, sa, out_a = h.run(h.write_scenario(d, "scheduled", scheduled), os.path.join(d, "a"), tag="swapA")
h.check(code_a == 0 and sa["end_reason"] == "completed", "scheduled swap run completes", out_a)
joints_a = [x for x in sa["assignments"] if x["channel"] == "joints"]
h.check([(x["controller"], x["first_step"]) for x in joints_a] == [("joint_pd", 0), ("joint_pd_b", K)],
        "scheduled: joints move from joint_pd to joint_pd_b at step %d" % K, joints_a)


live = h.write_scenario(d, "live", base)
out_b = os.path.join(d, "b")
p, rid = h.start_run(live, out_b, "--paused", tag="swapB")
step0 = h.wait_until_paused(rid)
h.check(step0 == 0, "--paused: the run holds at step 0 (status says %d)" % step0)
# A pause longer than the peers' silence limit (10 s): the orchestrator's status keeps the plant
# and the controllers waiting, so the run goes on afterwards (and must give the same log).
time.sleep(11)
code, msg = h.ctl(rid, "status")


def alive(pid):
    try:
        os.kill(pid, 0)
        return True
    except ProcessLookupError:
        return False


peers = {who: h.pid_of(out_b, who) for who in ("plant", "attitude_pd", "joint_pd", "joint_pd_b", "joint_pd_c")
         if any(c["id"] == who for c in base["controllers"]) or who == "plant"}
h.check(code == 0 and "mode paused" in msg and all(alive(pid) for pid in peers.values()),
        "after 11 s paused the plant and every controller still wait (%s): %s" % (", ".join(sorted(peers)), msg.strip()[:60]))
code, msg = h.ctl(rid, "run-to", "2.0")
h.check(code == 0, "ctl run-to 2.0 accepted: " + msg)
at = h.wait_until_paused(rid)
h.check(at == 200, "run-to 2.0 pauses at step 200 (got %d)" % at)
code, msg = h.ctl(rid, "step", "5")
at = h.wait_until_paused(rid)
h.check(code == 0 and at == 205, "ctl step 5 advances exactly 5 steps (now %d)" % at)
code, msg = h.ctl(rid, "assign", "joints", "joint_pd_b", "--at-step", "100")
h.check(code != 0 and "already decided" in msg, "assign at a past step is refused: " + msg)
code, msg = h.ctl(rid, "assign", "joints", "nobody")
h.check(code != 0 and "not a controller" in msg, "assign to an unknown controller is refused: " + msg)
code, msg = h.ctl(rid, "shadow", "joints", "joint_pd_c")
h.check(code == 0, "ctl shadow joints joint_pd_c accepted: " + msg)
code, msg = h.ctl(rid, "assign", "joints", "joint_pd_b", "--at-step", str(K))
h.check(code == 0 and ("at step %d" % K) in msg, "ctl assign joints joint_pd_b --at-step %d accepted: %s" % (K, msg))
code, msg = h.ctl(rid, "resume")
h.check(code == 0, "ctl resume accepted: " + msg)
old_pid = h.pid_of(out_b, "joint_pd")
h.wait_rows(out_b, K + 100)
h.kill_quietly(old_pid)  # the old controller, after the swap: no effect on the run
stdout, stderr = p.communicate(timeout=120)
sb = h.read_summary(out_b)
h.check(p.returncode == 0 and sb and sb["end_reason"] == "completed", "live-swap run completes after the old controller is killed",
        stdout + stderr)
h.check(sb and sb["faults"] == [], "killing the old controller after the swap is not a fault", sb and sb["faults"])
joints_b = [x for x in sb["assignments"] if x["channel"] == "joints"]
h.check(joints_b == joints_a, "live swap: same hand-over step as the scheduled run", joints_b)
h.check(sb["state_log_sha256"] == sa["state_log_sha256"],
        "live swap: state log identical to the scheduled run (%s)" % sb["state_log_sha256"][:16])
names, rows = h.read_state(out_b)
h.check([int(r["step"]) for r in rows] == list(range(sb["steps"] + 1)), "no step lost or doubled")
shadow_rows = [r for r in h.read_commands(out_b) if r["controller"] == "joint_pd_c" and r["role"] == "shadow"]
# Steps 206 .. steps-1 were integrated; a shadow is never waited for, but the end of the run
# drains what it still owes, so every one of them is recorded, as a shadow row.
shadow_steps = [r["step"] for r in shadow_rows]
h.check(shadow_steps == list(range(206, sb["steps"])),
        "shadow: joint_pd_c's commands are recorded for every step from 206 on (%d rows of the %d steps from 206), "
        "never applied" % (len(shadow_rows), sb["steps"] - 206), shadow_steps[-5:])
events = [e for e in h.read_events(out_b) if e["kind"] == "assign"]
h.check(events and events[0]["first_step"] == K and events[0]["controller"] == "joint_pd_b", "the swap is an event in the log")
h.done()
