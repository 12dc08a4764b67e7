"""Telemetry for outside tools: a client built against another DDS vendor (Fast DDS 2.9) from
idl/ffsr.idl alone subscribes to a run's state and receives exactly what state.csv records."""
import os
import subprocess
import time

import harness as h

d = h.scratch("interop")
listener_exe = os.path.join(h.BIN, "ffsr-fastdds-listener")
h.check(os.path.exists(listener_exe), "the Fast DDS client is built (needs libfastrtps-dev and fastddsgen)")
if not os.path.exists(listener_exe):
    h.done()

# Another vendor's participant cannot carry Cyclone's discovery tag: the run is discovered by
# the whole domain ("discovery": "domain"), as docs/wire.md says for such tools.
pd_reach = h.load_default()
pd_reach.setdefault("runtime", {})["discovery"] = "domain"
scenario = h.write_scenario(d, "pd_reach_domain", pd_reach)
out = os.path.join(d, "run")
p, rid = h.start_run(scenario, out, "--paused", tag="fdds")
h.pid_of(out, "plant")
samples_path = os.path.join(d, "fastdds_samples.csv")  # a file: a pipe would fill up and stall the client
listener = subprocess.Popen([listener_exe, rid, "1250", "60"], env=h.ENV, stdout=open(samples_path, "w"),
                            stderr=subprocess.PIPE, text=True)
# Start once the other vendor's reader has matched the plant's writer (it prints "matched").
until = time.time() + 30
matched = False
while time.time() < until and not matched:
    line = listener.stderr.readline()
    matched = "matched" in line
    if line and not matched: print("listener: " + line.strip())
h.check(matched, "the Fast DDS reader matches the Cyclone DDS plant's state writer")
h.wait_until_paused(rid)
h.ffsr("ctl", "resume", "--run", rid, check=True)
stdout, stderr = p.communicate(timeout=120)
err = listener.communicate(timeout=90)[1]
got = open(samples_path).read()
received_steps = sorted(int(l.split(",")[0]) for l in got.splitlines() if l.count(",") == 4)
print("received steps: %d..%d, %d gaps" % (received_steps[0], received_steps[-1], sum(1 for a, b in zip(received_steps, received_steps[1:]) if b != a + 1)) if received_steps else "none")
s = h.read_summary(out)
h.check(s and s["end_reason"] == "completed", "the run completes with a foreign observer attached", stdout + stderr)
names, rows = h.read_state(out)
by_step = {int(r["step"]): r for r in rows}
samples = [l.split(",") for l in got.splitlines() if l.count(",") == 4]
h.check(len(samples) >= 0.95 * len(rows), "the observer received %d of %d states (best-effort)" % (len(samples), len(rows)), err)
exact = all(int(st) in by_step and int(t_ns) == round(by_step[int(st)]["t"] * 1e9)
            and float(q1) == by_step[int(st)]["joint_angle_1"] and float(ex) == by_step[int(st)]["ee_x"]
            and float(lz) == by_step[int(st)]["L_z"] for st, t_ns, q1, ex, lz in samples)
h.check(samples and exact, "every value it decoded equals state.csv exactly (step, t_ns, joint angle, ee_x, L_z)")
h.done()
