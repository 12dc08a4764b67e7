"""A results folder on a disk that fills (a 600 kB tmpfs as --out): the run ends `error` at
once, not at the scenario's end, naming the cause ("No space left on device") and the file,
on the launcher's terminal and in summary.json, which is still written whole. Every file holds
whole rows only, and state.csv keeps every row up to the failure, bit for bit those of a run
on a roomy disk. The same in one process (--in-process), where the run may reach its end
before the first write fails."""
import hashlib
import os
import subprocess
import tempfile

import harness as h

# A tmpfs left mounted by an interrupted run would keep scratch() from making the folder anew.
subprocess.run(["umount", "-l", os.path.join(tempfile.gettempdir(), "ffsr-tests", "disk_full", "tmpfs")],
               stderr=subprocess.DEVNULL)
d = h.scratch("disk_full")
scenario = os.path.join(h.ROOT, "configs", "pd_reach.json")

# The reference: the same scenario on a disk with room (in one process: a bit-identical state
# log, tested by test_in_process, and twice as fast).
ref = os.path.join(d, "reference")
code, ref_summary, text = h.run(scenario, ref, "--in-process", tag="dfref")
h.check(code == 0 and ref_summary and ref_summary["end_reason"] == "completed", "the reference run completes", text)
with open(os.path.join(ref, "state.csv"), "rb") as f:
    ref_lines = f.read().split(b"\n")[:-1]


def check_full_run(label, out, code, s, text, rid=None, early=True):
    ctx = "%s: " % label
    h.check(code == 1 and s is not None and s["end_reason"] == "error", ctx + "ends `error`, exit 1 (got %s)" % code, text[-3000:])
    if not s:
        return
    detail = s["end_detail"]
    h.check("No space left on device" in detail and (out + "/") in detail,
            ctx + "end_detail names the cause and the file: %s" % detail)
    h.check("No space left on device" in text and (out + "/") in text, ctx + "so does the launcher's terminal", text[-2000:])
    e = s.get("io_error") or {}
    h.check(e.get("error") == "No space left on device" and e.get("path", "").startswith(out + "/"),
            ctx + "summary.json's io_error gives the file and the cause (%s)" % e)
    if early:
        h.check(s["steps"] < ref_summary["steps"],
                ctx + "the run ends at step %d, not at the scenario's end (%d)" % (s["steps"], ref_summary["steps"]))
    if "wall_time_s" in e:
        print("  info: %s: the failed write %.3f s into the run, its end at %.3f s, step %d; %d states recorded"
              % (label, e["wall_time_s"], s["wall_time_s"], s["steps"], s["states_recorded"]))
    problems = h.whole_rows_problems(out)
    h.check(not problems, ctx + "every file of the folder holds whole rows only (%s)" % sorted(os.listdir(out)), problems)
    h.check(not os.path.exists(os.path.join(out, "summary.json.tmp")), ctx + "the space reserved for the summary became summary.json")
    with open(os.path.join(out, "state.csv"), "rb") as f:
        data = f.read()
    lines = data.split(b"\n")[:-1]
    h.check(len(lines) > 1 and lines == ref_lines[:len(lines)],
            ctx + "state.csv's %d rows are, bit for bit, the first rows of the reference run's" % (len(lines) - 1))
    h.check(s["states_recorded"] == len(lines) - 1 and s["state_log_sha256"] == hashlib.sha256(data).hexdigest(),
            ctx + "summary.json's states_recorded (%d) and state_log_sha256 describe state.csv as it is on disk"
            % s["states_recorded"])
    if rid:
        left = h.processes_of(rid)
        h.check(not left, ctx + "no process of the run is left (%s)" % left)


mnt = os.path.join(d, "tmpfs")
os.makedirs(mnt)
subprocess.run(["mount", "-t", "tmpfs", "-o", "size=600k", "tmpfs", mnt], check=True)
try:
    out = os.path.join(mnt, "run")
    p, rid = h.start_run(scenario, out, tag="dfull")
    stdout, stderr = p.communicate(timeout=180)
    check_full_run("lockstep", out, p.returncode, h.read_summary(out), stdout + stderr, rid)
    events = h.read_events(out)
    print("  info: events.jsonl: %d lines, last %s" % (len(events), events[-1]["kind"] if events else None))
    subprocess.run(["rm", "-rf", out], check=True)

    out = os.path.join(mnt, "in_process")
    # In one process the loop may outrun the recorder's thread to the scenario's end before the
    # first write fails: then the end is `error` all the same, found when the files close.
    code, s, text = h.run(scenario, out, "--in-process", tag="dfinp")
    check_full_run("in-process", out, code, s, text, early=False)
finally:
    if subprocess.run(["umount", mnt]).returncode != 0:
        subprocess.run(["umount", "-l", mnt])
h.done()
