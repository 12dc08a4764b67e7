"""DDS Security as a shipped mode. `ffsr keys init` makes a CA, an identity per participant of
pd_reach (plus launcher, ctl, observer) and signed governance and permissions; `ffsr run --secure`
then completes with the state log of a plain run. While it runs, a participant without
credentials and one with a certificate of another CA (itself signed for `orchestrator`) each
listen on every topic and try to forge: neither ever matches, receives or affects anything,
while an `observer` of the run's own CA does receive its states. A controller's identity cannot
create a Grant (or State, or RunStatus) writer: NOT_ALLOWED_BY_SECURITY. A missing key file is a
one-line error naming it, and so is another identity's key. Plain and secure runs (and the
skeleton lockstep of ffsr-wire-bench) are interleaved and timed, for docs/deployment.md
"Security"; the machine is loaded and shared, so nothing is asserted on the figures."""
import json
import os
import shutil
import signal
import stat
import subprocess
import time

import harness as h

d = h.scratch("secure")
scenario = os.path.join(h.ROOT, "configs", "pd_reach.json")
ROGUE = os.path.join(h.BIN, "ffsr-rogue")

# ---- keys ----
keys, other = os.path.join(d, "keys"), os.path.join(d, "other_ca")
r = h.ffsr("keys", "init", keys, "--scenario", scenario, timeout=60)
h.check(r.returncode == 0, "ffsr keys init makes the keys of pd_reach: " + r.stdout.strip().splitlines()[0] if r.stdout else "",
        r.stdout + r.stderr)
identities = ["plant", "orchestrator", "attitude_pd", "joint_pd", "launcher", "ctl", "observer"]
modes = {f: stat.S_IMODE(os.stat(os.path.join(keys, "identities", f)).st_mode)
         for f in os.listdir(os.path.join(keys, "identities"))}
h.check(sorted(modes) == sorted([i + s for i in identities for s in (".pem", ".key")])
        and all(m == 0o600 for f, m in modes.items() if f.endswith(".key"))
        and stat.S_IMODE(os.stat(os.path.join(keys, "ca.key")).st_mode) == 0o600,
        "one certificate and key per identity, every key mode 0600", modes)
h.check(all(os.path.exists(os.path.join(keys, f)) for f in ("ca.pem", "governance.p7s", "permissions.p7s")),
        "a CA and the signed governance and permissions documents")
r = h.ffsr("keys", "init", keys, "--scenario", scenario)
h.check(r.returncode == 1 and "not replacing that CA" in r.stderr, "keys init never replaces a CA: " + r.stderr.strip())
r = h.ffsr("keys", "init", other, "--scenario", scenario, timeout=60)
h.check(r.returncode == 0, "a second, unrelated CA's keys", r.stderr)

# ---- a missing key file: one line naming it ----
broken = os.path.join(d, "broken_keys")
shutil.copytree(keys, broken)
os.remove(os.path.join(broken, "identities", "plant.key"))
p = subprocess.run([os.path.join(h.BIN, "ffsr-plant"), "--scenario", scenario, "--run-id", h.run_id("broken"), "--secure", broken],
                   env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=30)
first = p.stderr.strip().splitlines()[0] if p.stderr.strip() else ""
h.check(p.returncode == 1 and os.path.join(broken, "identities", "plant.key") in first,
        "a hand-started plant with its key missing says so in one line: " + first, p.stderr)
shutil.copy(os.path.join(broken, "identities", "joint_pd.key"), os.path.join(broken, "identities", "plant.key"))
p = subprocess.run([os.path.join(h.BIN, "ffsr-plant"), "--scenario", scenario, "--run-id", h.run_id("broken"), "--secure", broken],
                   env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=30)
first = p.stderr.strip().splitlines()[0] if p.stderr.strip() else ""
h.check(p.returncode == 1 and "plant.key is not the key of" in first and "plant.pem" in first,
        "a hand-started plant given another identity's key says so in one line: " + first, p.stderr)
r = h.ffsr("run", scenario, "--secure", os.path.join(d, "no_such_keys"), "--out", os.path.join(d, "never"), "--quiet")
h.check(r.returncode == 1 and "no_such_keys" in r.stderr and not os.path.exists(os.path.join(d, "never")),
        "ffsr run --secure with no keys folder stops before anything starts: " + r.stderr.strip())


def rogue(*args, name):
    return subprocess.Popen([ROGUE, "--name", name] + list(args), env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def last_json(text):
    for line in reversed(text.strip().splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    return {}


def timed_run(tag, *extra):
    out = os.path.join(d, tag)
    t0 = time.time()
    code, summary, text = h.run(scenario, out, *extra, tag=tag)
    return code, summary, text, time.time() - t0, out


figures = {"plain": [], "secure": []}


def record(kind, summary, wall):
    if summary:
        figures[kind].append((summary["steps"], summary["wall_time_s"], wall))


code, ref, text, wall, _ = timed_run("plain1")
h.check(code == 0 and ref and ref["end_reason"] == "completed", "a plain run of pd_reach completes", text)

# ---- the secure run, watched by three listeners and two forgers ----
rid = h.run_id("secure")
listeners = {
    "no credentials": rogue("--run-id", rid, "--attack", "listen", "--listen-s", "120", name="rogue_plain"),
    "another CA": rogue("--run-id", rid, "--attack", "listen", "--listen-s", "120", "--keys", other, "--secure-identity", "observer",
                        name="rogue_other_ca"),
    "observer": rogue("--run-id", rid, "--attack", "listen", "--listen-s", "120", "--keys", keys, "--secure-identity", "observer",
                      name="observer"),
}
for name, p in listeners.items():
    line = p.stdout.readline().strip()
    h.check(line == "listening", "the %s listener is up" % name, line + p.stderr.read() if line != "listening" else None)
forgers = {
    "no credentials": rogue("--run-id", rid, "--attack", "forge", "--timeout", "20", name="rogue_forge"),
    "another CA's orchestrator": rogue("--run-id", rid, "--attack", "forge", "--timeout", "20", "--keys", other,
                                       "--secure-identity", "orchestrator", name="rogue_forge_other_ca"),
}
out = os.path.join(d, "secure1")
# Paused at the start: the run of about a second could otherwise end before a fresh `ffsr ctl`
# (or the observer) has finished its handshakes on a busy machine. A pause changes no state.
p = subprocess.Popen([os.path.join(h.BIN, "ffsr"), "run", scenario, "--out", out, "--run-id", rid, "--quiet", "--no-plot",
                      "--paused", "--secure", keys], env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
try:
    h.wait_until_paused(rid, timeout=120)
    c = h.ffsr("ctl", "status", "--run", rid, timeout=30)
    h.check(c.returncode == 0 and c.stdout.startswith("run %s: " % rid),
            "ffsr ctl reaches the secure run with the keys named in its run.json (as ctl): " + c.stdout.strip(), c.stderr)
    code, msg = h.ctl(rid, "resume")
    h.check(code == 0, "the secure run resumes (%s)" % msg)
except AssertionError as e:
    h.check(False, "the secure run got going", str(e))
stdout, stderr = p.communicate(timeout=180)
sec = h.read_summary(out)
h.check(p.returncode == 0 and sec and sec["end_reason"] == "completed", "ffsr run --secure completes", stdout + stderr)
h.check(bool(sec and ref) and sec["state_log_sha256"] == ref["state_log_sha256"],
        "the secure run's state log is bit-identical to the plain run's (%s)" % (sec and sec["state_log_sha256"][:16]))
h.check(bool(sec) and sec.get("rejected_samples", 0) == 0 and not sec.get("rejected_by_sender"),
        "no sample was even rejected in the secure run: no forgery reached a reader", sec and sec.get("rejected_by_sender"))
with open(os.path.join(out, "run.json")) as f:
    h.check(json.load(f).get("secure") == os.path.realpath(keys), "run.json names the run's keys folder")

for name, f in forgers.items():
    fo, fe = f.communicate(timeout=60)
    h.check(f.returncode == 1 and "never matched" in fe,
            "a forger with %s never matches a reader of the run" % name, fo + fe)
for name, l in listeners.items():
    l.send_signal(signal.SIGTERM)
heard = {}
for name, l in listeners.items():
    lo, le = l.communicate(timeout=30)
    heard[name] = last_json(lo)
for name in ("no credentials", "another CA"):
    h.check(heard[name].get("total") == 0, "a participant with %s receives no sample of the secure run" % name, heard[name])
# An observer does not hold the run: its handshake with the plant may end after the first steps on
# a busy machine (in one CI run it missed about 130 of the 1251 States, while every Grant, from the
# orchestrator, reached it). From its match on it must get every State.
obs = heard["observer"].get("received", {})
first, last = heard["observer"].get("first_state_step", -1), heard["observer"].get("last_state_step", -1)
h.check(bool(sec) and first >= 0 and obs.get("ffsr_command", 0) > 0 and last == sec["steps"]
        and heard["observer"].get("state_steps") == last - first + 1,
        "the run's own observer identity does receive it: every State from step %d (its match) to the last, %d (%s)"
        % (first, last, obs), heard["observer"])

# ---- permissions: a controller's identity may write Commands, never Grants ----
w = subprocess.run([ROGUE, "--run-id", h.run_id("perm"), "--attack", "writers", "--keys", keys, "--secure-identity", "joint_pd",
                    "--topics", "ffsr_grant,ffsr_status,ffsr_state,ffsr_command,ffsr_announce"],
                   env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=30)
wr = last_json(w.stdout).get("writers", {})
h.check(all(wr.get(t, {}).get("rc") == -13 for t in ("ffsr_grant", "ffsr_status", "ffsr_state"))
        and all(wr.get(t, {}).get("rc") == 0 for t in ("ffsr_command", "ffsr_announce")),
        "joint_pd's identity cannot create a Grant, RunStatus or State writer (NOT_ALLOWED_BY_SECURITY, -13), "
        "only its Command and Announcement writers: %s" % {t: v.get("result") for t, v in wr.items()}, w.stdout + w.stderr)
w = subprocess.run([ROGUE, "--run-id", h.run_id("perm"), "--attack", "writers", "--keys", keys, "--secure-identity", "observer",
                    "--topics", "ffsr_grant,ffsr_command,ffsr_control"],
                   env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=30)
wr = last_json(w.stdout).get("writers", {})
h.check(len(wr) == 3 and all(v.get("rc") == -13 for v in wr.values()), "the observer identity may write nothing", w.stdout + w.stderr)

# ---- plain vs secure, interleaved: wall time and steps per second ----
hashes = set()
for i in (2, 3, 4):  # the figures: these runs only (the first secure run paused)
    for kind, extra in (("secure", ["--secure", keys]), ("plain", [])):
        code, again, _, wall, _ = timed_run("%s%d" % (kind, i), *extra)
        record(kind, again, wall)
        hashes.add(again and again["state_log_sha256"])
h.check(hashes == {ref["state_log_sha256"]}, "three more secure and plain runs, interleaved, give the same state log again", hashes)


def skeleton(*extra, steps=2000):
    """The step's messages alone (ffsr-wire-bench --skeleton, no work): the plant's period is
    about one State -> Command/Grant round trip. Returns its JSON line, or {}."""
    exe = os.path.join(h.BIN, "ffsr-wire-bench")
    base = [exe, "--scenario", scenario, "--run-id", h.run_id("skeleton"), "--skeleton"]
    others = [subprocess.Popen(base + [role] + list(extra), env=h.ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
              for role in ("orchestrator", "controller")]
    r = subprocess.run(base + ["plant", "--steps", str(steps), "--work-us", "0"] + list(extra), env=h.ENV,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=60)
    for o in others:
        try:
            o.wait(timeout=10)
        except subprocess.TimeoutExpired:
            o.kill()
    return last_json(r.stdout)


rtt = {"plain": [], "secure": []}
for _ in range(3):
    for kind, extra in (("plain", []), ("secure", ["--secure", keys])):
        j = skeleton(*extra)
        if j:
            rtt[kind].append(j["period_us"])
h.check(len(rtt["plain"]) == len(rtt["secure"]) == 3, "the skeleton lockstep runs plain and secure", rtt)
for kind, periods in rtt.items():
    print("  benchmark %-6s skeleton lockstep (State -> Command + Grant round trip): %s us per step (median %.0f)"
          % (kind, ", ".join("%.0f" % x for x in periods), sorted(periods)[len(periods) // 2] if periods else 0), flush=True)
for kind, runs in figures.items():
    for steps, loop_s, launcher_s in runs:
        print("  benchmark %-6s steps %d  loop %.2f s  %.0f steps/s  %.0f us/step  (ffsr run, start to end: %.2f s)"
              % (kind, steps, loop_s, steps / loop_s, 1e6 * loop_s / steps, launcher_s), flush=True)
    rates = sorted(steps / loop_s for steps, loop_s, _ in runs)
    if rates:
        print("  benchmark %-6s pd_reach median %.0f steps/s over %d runs" % (kind, rates[len(rates) // 2], len(rates)), flush=True)
h.done()
