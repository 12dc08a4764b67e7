"""A diverging simulation says so (issue 14, item 7): Chapter 4's ASMC driving the wheels of
`configs/ch4_shadow_asmc.json` (`ffsr ctl assign wheels asmc` mid-run, as a user would) blows the
plant up within a couple of seconds. The plant publishes its last state and a `diverged` event
naming the quantity, its value, the bound and the step; the run ends `error` with that message
in summary.json, events.jsonl and on the launcher's terminal (exit status 1), and state.csv is
whole up to that last state. The in-process mode ends the same way, with the same state log.
A bound set in the scenario (`plant.max_base_rate_rad_s`) is the one applied and named."""
import copy
import json
import os

import harness as h

d = h.scratch("diverge")
with open(os.path.join(h.ROOT, "configs", "ch4_shadow_asmc.json")) as f:
    shadow = json.load(f)


def check_diverged(name, out, code, text, quantity=None, bound_key=None):
    """The common assertions on a diverged run; returns its diverged event (or {})."""
    s = h.read_summary(out) or {}
    diverged = [e for e in h.read_events(out) if e.get("kind") == "diverged"]
    e = diverged[0] if diverged else {}
    h.check(code == 1 and s.get("end_reason") == "error", "%s: the run ends `error`, exit status 1 (got %s, %s)"
            % (name, code, s.get("end_reason")), text[-2000:])
    h.check(len(diverged) == 1 and e.get("step") == e.get("last_state_step") and e.get("quantity") and
            e.get("bound_key", "").startswith("plant.max_") and abs(e.get("value", 0)) > e.get("bound", 1e300),
            "%s: one diverged event naming quantity, value, bound and step: %s = %s > %s at step %s"
            % (name, e.get("quantity"), e.get("value"), e.get("bound"), e.get("step")), diverged)
    if quantity:
        h.check(e.get("quantity") == quantity and e.get("bound_key") == bound_key,
                "%s: the quantity is %s, bounded by %s" % (name, quantity, bound_key), e)
    detail = s.get("end_detail", "")
    step = e.get("step", -1)
    h.check(detail == e.get("message") and ("step %d" % step) in detail and str(e.get("quantity")) in detail,
            "%s: end_detail names the quantity and the step: %s" % (name, detail), s)
    h.check(detail and detail in text, "%s: the launcher's terminal shows it" % name, text[-2000:])
    problems = h.whole_rows_problems(out)
    names, rows = h.read_state(out)
    h.check(not problems and rows and rows[-1]["step"] == step and len(rows) == step + 1 and
            s.get("states_recorded") == step + 1 and s.get("steps") == step,
            "%s: state.csv is whole, steps 0..%d, the last the diverged state" % (name, step),
            (problems, rows[-1]["step"] if rows else None, len(rows), s.get("states_recorded")))
    return e


# 1. As the issue tells it: the shadow run, then `ffsr ctl assign wheels asmc` while it runs.
path = h.write_scenario(d, "ch4_shadow_asmc", shadow)
out_live = os.path.join(d, "live")
p, rid = h.start_run(path, out_live, "--paused", tag="divlive", quiet=False)
h.wait_until_paused(rid)
code, msg = h.ctl(rid, "assign", "wheels", "asmc", "--at-step", "20")
h.check(code == 0, "ctl assign wheels asmc --at-step 20 accepted: " + msg)
code, msg = h.ctl(rid, "resume")
h.check(code == 0, "ctl resume accepted: " + msg)
stdout, stderr = p.communicate(timeout=120)
e_live = check_diverged("ctl assign", out_live, p.returncode, stdout + stderr)
with open(os.path.join(out_live, "logs", "plant.log")) as f:
    plant_log = f.read()
h.check(e_live.get("message", "?") in plant_log, "ctl assign: plant.log says why it stopped", plant_log[-1000:])

# 2. The same swap scheduled, in processes and in one process: the same end, the same state log.
scheduled = copy.deepcopy(shadow)
scheduled["schedule"] = [{"step": 20, "channel": "wheels", "controller": "asmc"}]
path = h.write_scenario(d, "scheduled", scheduled)
code_p, _, text_p = h.run(path, os.path.join(d, "processes"), tag="divproc")
e_p = check_diverged("scheduled", os.path.join(d, "processes"), code_p, text_p)
code_i, _, text_i = h.run(path, os.path.join(d, "in_process"), "--in-process", tag="divip")
e_i = check_diverged("in-process", os.path.join(d, "in_process"), code_i, text_i)
with open(os.path.join(d, "processes", "state.csv"), "rb") as a, open(os.path.join(d, "in_process", "state.csv"), "rb") as b:
    same = a.read() == b.read()
h.check(same and e_p == e_i and e_p.get("step") == e_live.get("step"),
        "in-process: the same diverged event and state log as the processes and the live swap (step %s)" % e_i.get("step"),
        (e_p, e_i, e_live.get("step")))

# 3. A bound of the scenario's own: the base rate, well before the default's joint rate trips.
tight = copy.deepcopy(scheduled)
tight["plant"]["max_base_rate_rad_s"] = 0.5
code_t, _, text_t = h.run(h.write_scenario(d, "tight", tight), os.path.join(d, "tight"), "--in-process", tag="divt")
e_t = check_diverged("max_base_rate_rad_s 0.5", os.path.join(d, "tight"), code_t, text_t, "base_rate",
                     "plant.max_base_rate_rad_s")
h.check(0 < e_t.get("step", 0) < e_i.get("step", 0) and e_t.get("bound") == 0.5,
        "max_base_rate_rad_s 0.5: trips earlier (step %s < %s) with the bound 0.5" % (e_t.get("step"), e_i.get("step")))

# 4. The undisturbed shadow run stays within every default bound for its 10 s.
code_s, s_s, text_s = h.run(h.write_scenario(d, "healthy", shadow), os.path.join(d, "healthy"), "--in-process", tag="divok")
h.check(code_s == 0 and s_s and s_s["end_reason"] == "completed", "the shadow run itself completes", text_s[-1000:])
h.done()
