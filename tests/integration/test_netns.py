"""One run across "hosts": the plant, the orchestrator and each controller in its own network
namespace, each with its own address (10.77.0.x) on a veth link to a bridge that lives in a
namespace of its own, no multicast, explicit peers (scripts/dds_peers.sh writes each node's
Cyclone DDS configuration). configs/pd_reach.json gives the same state_log_sha256 as on one
host; a controller killed there (SIGKILL) is handled by its channel's policy as on one host
(abort: fault naming it; hold: completed). With the localhost-only configuration the same
namespaces never meet, so the run above really went over the links.

Needs root (ip netns). A machine where namespaces cannot be made FAILS this test. Every
namespace is removed at the end, also on failure or Ctrl-C."""
import atexit
import copy
import os
import signal
import subprocess
import sys
import time

import harness as h

TAG = str(os.getpid())
SWITCH = "ffsr_sw_" + TAG
NODES = [("plant", 1), ("orchestrator", 2), ("attitude_pd", 3), ("joint_pd", 4)]
ADDR = {name: "10.77.0.%d" % n for name, n in NODES}
NS = {name: "ffsr_n%d_%s" % (n, TAG) for name, n in NODES}
created = []
live = []


def ip(*args):
    p = subprocess.run(["ip"] + list(args), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if p.returncode != 0:
        raise RuntimeError("ip %s: %s" % (" ".join(args), p.stdout.strip()))
    return p.stdout


def cleanup():
    for p in live:
        if p.poll() is None:
            p.kill()
            p.wait()
    for ns in reversed(created):
        subprocess.run(["ip", "netns", "del", ns], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    created.clear()


atexit.register(cleanup)
for sig in (signal.SIGINT, signal.SIGTERM):
    signal.signal(sig, lambda *_: sys.exit(130))


def make_network():
    ip("netns", "add", SWITCH)
    created.append(SWITCH)
    ip("-n", SWITCH, "link", "set", "lo", "up")
    ip("-n", SWITCH, "link", "add", "br0", "type", "bridge")
    ip("-n", SWITCH, "link", "set", "br0", "up")
    for name, n in NODES:
        ns = NS[name]
        ip("netns", "add", ns)
        created.append(ns)
        # Both ends are made inside namespaces: nothing is added to the host's own network.
        ip("-n", SWITCH, "link", "add", "vsw%d" % n, "type", "veth", "peer", "name", "eth0", "netns", ns)
        ip("-n", SWITCH, "link", "set", "vsw%d" % n, "master", "br0", "up")
        ip("-n", ns, "addr", "add", ADDR[name] + "/24", "dev", "eth0")
        ip("-n", ns, "link", "set", "eth0", "up")
        ip("-n", ns, "link", "set", "lo", "up")


d = h.scratch("netns")
try:
    make_network()
    h.check(True, "namespaces %s and %s made, joined by veth links to a bridge" % (SWITCH, ", ".join(NS.values())))
except (RuntimeError, OSError) as e:
    h.check(False, "make network namespaces and veth links (this test needs root and `ip netns`)", e)
    h.done()

# One configuration per node: its own address, every node as a peer, no multicast.
configs = {}
for name in ADDR:
    p = subprocess.run(["bash", os.path.join(h.ROOT, "scripts", "dds_peers.sh"), "--address", ADDR[name]]
                       + list(ADDR.values()), stdout=subprocess.PIPE, text=True, check=True)
    configs[name] = os.path.join(d, "dds_%s.xml" % name)
    with open(configs[name], "w") as f:
        f.write(p.stdout)
h.check(all("<AllowMulticast>false</AllowMulticast>" in open(c).read() and 'address="%s"' % ADDR[n] in open(c).read()
            for n, c in configs.items()), "each node's DDS configuration: its own interface address, peers, no multicast")


def eth0_packets(name):
    out = ip("-n", NS[name], "-s", "link", "show", "eth0").split("\n")
    rx = int(out[out.index([l for l in out if "RX:" in l][0]) + 1].split()[1])
    tx = int(out[out.index([l for l in out if "TX:" in l][0]) + 1].split()[1])
    return rx, tx


def start(scenario_path, out, rid, config=None):
    """Starts every process of the run in its own namespace; returns {name: Popen}."""
    procs = {}
    for name in ["orchestrator", "plant", "attitude_pd", "joint_pd"]:
        if name == "orchestrator":
            cmd = ["ffsr-orchestrator", "--out", out]
        elif name == "plant":
            cmd = ["ffsr-plant"]
        else:
            cmd = ["ffsr-controller", "--id", name]
        env = dict(h.ENV)
        env["CYCLONEDDS_URI"] = "file://" + (config or configs[name])
        log = open(os.path.join(d, "%s_%s.log" % (os.path.basename(out), name)), "w")
        p = subprocess.Popen(["ip", "netns", "exec", NS[name], os.path.join(h.BIN, cmd[0]), "--scenario", scenario_path,
                              "--run-id", rid] + cmd[1:], env=env, stdout=log, stderr=subprocess.STDOUT)
        live.append(p)
        procs[name] = p
    return procs


def finish(procs, timeout=120):
    """Waits for the orchestrator, then for the others to leave by themselves; returns exit codes."""
    try:
        procs["orchestrator"].wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        procs["orchestrator"].kill()
    codes = {}
    for name, p in procs.items():
        try:
            codes[name] = p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            codes[name] = "hung"
    return codes


def logs(out):
    text = ""
    for name in NS:
        path = os.path.join(d, "%s_%s.log" % (os.path.basename(out), name))
        if os.path.exists(path):
            text += "--- %s\n%s" % (name, open(path).read()[-1500:])
    return text


# ---- the same scenario on one host and across the namespaces ----
scenario = os.path.join(h.ROOT, "configs", "pd_reach.json")
code, ref, out = h.run(scenario, os.path.join(d, "host"), tag="nsref")
h.check(code == 0 and ref and ref["end_reason"] == "completed", "single-host reference run completes", out)

before = {name: eth0_packets(name) for name in NS}
out = os.path.join(d, "across")
procs = start(scenario, out, h.run_id("nsrun"))
codes = finish(procs)
s = h.read_summary(out)
h.check(s and s["end_reason"] == "completed", "across namespaces: pd_reach completes", logs(out))
h.check(all(c == 0 for c in codes.values()), "across namespaces: every process exits 0 (%s)" % codes)
h.check(s and ref and s["state_log_sha256"] == ref["state_log_sha256"],
        "across namespaces: same state_log_sha256 as the single-host run (%s)" % (ref["state_log_sha256"][:16] if ref else None),
        "across %s, host %s" % (s and s["state_log_sha256"], ref and ref["state_log_sha256"]))
h.check(s and s["rejected_samples"] == 0 and s["faults"] == [] and set(s["participants"]) == {"plant", "attitude_pd", "joint_pd"},
        "across namespaces: no rejected sample, no fault, exactly the run's participants")
after = {name: eth0_packets(name) for name in NS}
moved = {name: (after[name][0] - before[name][0], after[name][1] - before[name][1]) for name in NS}
h.check(all(rx > 1000 and tx > 1000 for rx, tx in moved.values()),
        "the samples went over the veth links (eth0 rx/tx packets per node: %s)" % moved)

# ---- control: the localhost-only configuration cannot cross the namespaces ----
control = h.load_default()
control["runtime"]["start_timeout_s"] = 3
control_path = h.write_scenario(d, "control", control)
out = os.path.join(d, "control")
procs = start(control_path, out, h.run_id("nsctl"), config=os.path.join(h.ROOT, "configs", "dds", "localhost.xml"))
codes = finish(procs, timeout=30)
s = h.read_summary(out)
h.check(codes["orchestrator"] != 0 and (not s or s["end_reason"] != "completed" and s["steps"] == 0),
        "control: with localhost.xml the namespaces never meet (orchestrator exit %s, %s)" %
        (codes["orchestrator"], s and (s["end_reason"] + ": " + s["end_detail"])))

# ---- a controller killed across the namespaces: its policy applies as on one host ----
long_run = h.load_default()
long_run["phases"] = [{"name": "reach", "assign": {"wheels": "attitude_pd", "joints": "joint_pd"},
                       "exits": [{"to": "end", "after_s": 100}]}]
long_run["max_time_s"] = 200
for policy in ("abort", "hold"):
    sc = copy.deepcopy(long_run)
    sc["channels"] = {"wheels": {"fault_policy": "abort"}, "joints": {"fault_policy": policy}}
    path = h.write_scenario(d, "kill_" + policy, sc)
    out = os.path.join(d, "kill_" + policy)
    procs = start(path, out, h.run_id("ns" + policy))
    try:
        pid = h.pid_of(out, "joint_pd")
        h.wait_rows(out, 800)
        os.kill(pid, signal.SIGKILL)
        t_kill = time.time()
        while procs["orchestrator"].poll() is None and not os.path.exists(os.path.join(out, "summary.json")):
            if time.time() - t_kill > 60:
                break
            time.sleep(0.005)
        dt = time.time() - t_kill
    except AssertionError as e:
        h.check(False, "%s: the run gets going across the namespaces" % policy, str(e) + "\n" + logs(out))
        finish(procs, timeout=5)
        continue
    codes = finish(procs)
    s = h.read_summary(out)
    f = s["faults"][0] if s and s["faults"] else {}
    h.check(f.get("participant") == "joint_pd" and f.get("policy") == policy,
            "%s: SIGKILL of joint_pd (in its own namespace) is recorded as a fault with policy %s (step %s)"
            % (policy, policy, f.get("step")), s and s["faults"])
    if policy == "abort":
        h.check(codes["orchestrator"] == 2 and s and s["end_reason"] == "fault" and "joint_pd" in s["end_detail"],
                "abort: the run ends `fault`, exit 2, naming joint_pd (%s)" % (s and s["end_detail"]), logs(out))
        # Decided within 2 s (the fault's unix_time_s, this machine's clock); the summary follows
        # once the nice-19 recorder has written everything out.
        decided = f["unix_time_s"] - t_kill if "unix_time_s" in f else float("inf")
        h.check(decided < 2.0 and dt < 30, "abort: decided within 2 s (%.2f s), summarised %.2f s after the kill" % (decided, dt))
    else:
        h.check(codes["orchestrator"] == 0 and s and s["end_reason"] == "completed",
                "hold: the run completes without joint_pd (exit %s)" % codes["orchestrator"], logs(out))
        joints = [a["controller"] for a in s["assignments"] if a["channel"] == "joints"] if s else []
        h.check(joints == ["joint_pd", "$hold"], "hold: joints driven by joint_pd, then $hold (%s)" % joints)
    others = {k: v for k, v in codes.items() if k not in ("joint_pd", "orchestrator")}
    h.check(all(v == 0 for v in others.values()), "%s: the other processes exit 0 by themselves (%s)" % (policy, others))

cleanup()
left = [ns for ns in subprocess.run(["ip", "netns", "list"], stdout=subprocess.PIPE, text=True).stdout.split()
        if ns.endswith("_" + TAG)]
h.check(not left, "every namespace of the test is removed (%s)" % (left or "none left"))
h.done()
