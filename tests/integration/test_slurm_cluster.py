"""Parameter sweeps go through Slurm (`sbatch --array`): a single-node cluster on this host
(scripts/slurm_local.sh via slurm_cluster.SlurmCluster: its own munged, slurmctld, slurmd, a
generated slurm.conf) runs an `sbatch --array=0-5%2 --wait` job whose six tasks each write a file
with their $SLURM_ARRAY_TASK_ID; a task that fails makes `sbatch --wait` exit non-zero; a second
cluster, in a folder whose path is too long for a unix socket, runs beside the first; `ffsr sweep
--slurm` runs a sweep through it as one array job and gives the local sweep's sweep.csv; a start
that cannot succeed (a slurmd that dies) fails naming slurmd and showing its log; after each
stop no process of the cluster is left.

Needs root and the packages slurm-wlm and munge (bash scripts/setup.sh --tests). A machine where
the cluster cannot start FAILS this test, with the daemon and the tail of its log."""
import json
import os
import re
import subprocess
import time

import harness as h
from slurm_cluster import SlurmCluster, SlurmClusterError, processes_of

# Generous: the test must hold on a busy 2-core machine. sbatch --wait polls the controller every
# few seconds, so even an array of instant tasks takes about 10 s to report.
JOB_TIMEOUT = 300


def system_munged():
    """The pid of a system-wide munged (Debian's package starts one where services may start)."""
    try:
        with open("/run/munge/munged.pid") as f:
            pid = int(f.read().strip())
        os.kill(pid, 0)
        return pid
    except (OSError, ValueError):
        return None


def check_gone(folder, what):
    """No process of the cluster in `folder` left (a few seconds' grace for the kernel to reap)."""
    left = processes_of(folder)
    until = time.time() + 10
    while left and time.time() < until:
        time.sleep(0.5)
        left = processes_of(folder)
    h.check(not left, "no process of %s left after stop" % what, left)


def task_states(cluster, job):
    """{array task id: (JobState, ExitCode)} from `scontrol show job` (there is no accounting:
    sacct says "Slurm accounting storage is disabled"; slurmctld keeps finished jobs for MinJobAge,
    set to an hour by slurm_local.sh)."""
    p = cluster.run("scontrol", "-o", "show", "job", str(job), timeout=60)
    states = {}
    for line in p.stdout.splitlines():
        task = re.search(r"\bArrayTaskId=(\d+)\b", line)
        state = re.search(r"\bJobState=(\S+)", line)
        code = re.search(r"\bExitCode=(\S+)", line)
        if task and state and code:
            states[int(task.group(1))] = (state.group(1), code.group(1))
    return states, p.stdout + p.stderr


def submit_array(cluster, folder, array, script):
    """sbatch --wait --array=ARRAY in `folder`; returns (exit code, job id or None, output)."""
    os.makedirs(folder, exist_ok=True)
    p = cluster.run("sbatch", "--wait", "--parsable", "--array=" + array, "-J", "ffsr-sweep", "-D", folder,
                    "-o", "slurm-%A_%a.out", "--wrap", script, timeout=JOB_TIMEOUT)
    m = re.match(r"(\d+)", p.stdout.strip())
    return p.returncode, int(m.group(1)) if m else None, (p.stdout + p.stderr).strip()


base = h.scratch("slurm_cluster")
sys_munged = system_munged()

# 1. A start that cannot succeed fails loudly: a slurmd that dies at once is named, with its output.
fake_bin = os.path.join(base, "fake-bin")
os.makedirs(fake_bin)
with open(os.path.join(fake_bin, "slurmd"), "w") as f:
    f.write("#!/bin/sh\necho 'slurmd: fatal: ffsr-test broken slurmd' >&2\nexit 1\n")
os.chmod(os.path.join(fake_bin, "slurmd"), 0o755)
broken_dir = os.path.join(base, "broken")
broken = SlurmCluster(broken_dir, timeout=60, base_env=dict(os.environ, PATH=fake_bin + ":" + os.environ["PATH"]))
try:
    broken.start()
    h.check(False, "a cluster whose slurmd dies does not start")
    broken.stop()
except SlurmClusterError as e:
    msg = str(e)
    h.check("slurmd failed" in msg and "ffsr-test broken slurmd" in msg,
            "a cluster whose slurmd dies: start fails naming slurmd, with the tail of its log", msg)
check_gone(broken_dir, "the failed start (its munged and slurmctld)")

# 2. The cluster, a sweep through it, a failing task, a second cluster beside it.
folder = os.path.join(base, "cluster")
cluster = SlurmCluster(folder, timeout=60)
try:
    cluster.start()
    h.check(True, "single-node cluster started in %s" % folder)
except SlurmClusterError as e:
    h.check(False, "single-node Slurm cluster starts (munged, slurmctld, slurmd; a probe job runs)", e)
    h.done()

try:
    p = cluster.run("sinfo", "-h", "-o", "%P %t %c")
    h.check(p.returncode == 0 and "idle" in p.stdout, "sinfo: the node is idle", p.stdout + p.stderr)

    # Six tasks, at most two at a time; each writes its own file.
    out = os.path.join(base, "sweep")
    code, job, msg = submit_array(cluster, out, "0-5%2",
                                  'echo "$SLURM_ARRAY_TASK_ID" > "task_$SLURM_ARRAY_TASK_ID.txt"')
    h.check(code == 0 and job, "sbatch --array=0-5%%2 --wait exits 0 (job %s)" % job, msg + "\n" + cluster.log_tails())
    contents = {}
    for i in range(6):
        path = os.path.join(out, "task_%d.txt" % i)
        if os.path.exists(path):
            with open(path) as f:
                contents[i] = f.read().strip()
    h.check(contents == {i: str(i) for i in range(6)}, "all 6 tasks wrote their file with $SLURM_ARRAY_TASK_ID",
            "%s; folder: %s" % (contents, sorted(os.listdir(out)) if os.path.isdir(out) else None))
    states, raw = task_states(cluster, job)
    h.check(states == {i: ("COMPLETED", "0:0") for i in range(6)},
            "scontrol show job: every task COMPLETED, ExitCode=0:0", raw)
    h.check("ArrayTaskThrottle=2" in raw, "the array is throttled to 2 tasks at a time (%2)", raw)

    # A failing task: sbatch --wait waits for the whole array and exits with the highest exit
    # code of its tasks (3 here); the other tasks still run. Per task (no sacct without
    # accounting): scontrol show job JOBID gives each task's JobState (FAILED) and ExitCode (3:0).
    out = os.path.join(base, "sweep_fail")
    code, job, msg = submit_array(cluster, out, "0-3%2",
                                  'touch "task_$SLURM_ARRAY_TASK_ID.txt"; [ "$SLURM_ARRAY_TASK_ID" != 2 ] || exit 3')
    h.check(code == 3, "a task exiting 3: sbatch --array --wait exits 3 (got %d)" % code, msg)
    h.check(all(os.path.exists(os.path.join(out, "task_%d.txt" % i)) for i in range(4)),
            "the other tasks of the array still ran", sorted(os.listdir(out)) if os.path.isdir(out) else None)
    states, raw = task_states(cluster, job)
    h.check(states.get(2) == ("FAILED", "3:0") and all(states.get(i) == ("COMPLETED", "0:0") for i in (0, 1, 3)),
            "scontrol show job: task 2 FAILED with ExitCode=3:0, the others COMPLETED", raw)
    p = cluster.run("squeue", "-h", "-t", "all", "-j", str(job), "-o", "%K %T")
    h.check(p.returncode == 0 and "2 FAILED" in p.stdout.splitlines(), "squeue -t all lists task 2 FAILED",
            p.stdout + p.stderr)

    # A second cluster at the same time, in a folder whose socket paths would pass the 107-byte
    # limit of a unix socket: its own ports, its own munge; both answer.
    long_dir = os.path.join(base, "a-folder-name-long-enough-that-unix-socket-paths-in-it-would-be-too-long", "second")
    with SlurmCluster(long_dir, timeout=60) as second:
        p = second.run("sbatch", "--wait", "-D", long_dir, "-o", "second.out", "--wrap", "echo second", timeout=JOB_TIMEOUT)
        ok = p.returncode == 0 and open(os.path.join(long_dir, "second.out")).read().strip() == "second"
        h.check(ok, "a second cluster (socket folder %s) runs a job beside the first" % os.path.realpath(os.path.join(long_dir, "run")),
                p.stdout + p.stderr + "\n" + second.log_tails())
        ports = [open(os.path.join(d, "ports")).read().strip() for d in (folder, long_dir)]
        h.check(ports[0] != ports[1], "the two clusters use different ports", ports)
    check_gone(long_dir, "the second cluster")
    p = cluster.run("sinfo", "-h", "-o", "%t")
    h.check(p.returncode == 0 and p.stdout.strip() == "idle", "the first cluster is still up after the second stopped",
            p.stdout + p.stderr)

    # `ffsr sweep --slurm`: one array job (two tasks at a time, one of them a block of two
    # variants), the same sweep.csv as the local sweep, byte for byte (so the same state logs),
    # a diverging variant recorded as it is locally.
    sweep_file = os.path.join(base, "slurm_sweep.json")
    with open(sweep_file, "w") as f:
        json.dump({"name": "slurm_sweep", "base": os.path.join(h.ROOT, "configs", "ch4_setpoint_csmc.json"), "seed": 11, "draws": 3,
                   "grid": [{"name": "duration", "pointer": "/phases/0/exits/0/after_s", "values": [1]},
                            {"name": "gain", "pointers": ["/controllers/0/params/lambda", "/controllers/0/params/M"], "scale": True,
                             "values": [1, 100]}],
                   "random": [{"name": "base_scale", "pointers": ["/robot/base/mass_kg", "/robot/base/inertia_kgm2"], "scale": True,
                               "uniform": {"min": 0.9, "max": 1.1}}]}, f)
    ffsr = os.path.join(h.BIN, "ffsr")
    env = dict(cluster.env, CYCLONEDDS_URI=h.ENV["CYCLONEDDS_URI"])
    local, remote = os.path.join(base, "sweep_local"), os.path.join(base, "sweep_slurm")
    p = subprocess.run([ffsr, "sweep", sweep_file, "--out", local, "--no-plot", "--quiet"], env=env, stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True, timeout=JOB_TIMEOUT)
    h.check(p.returncode == 0, "the local sweep of 6 variants ends", p.stdout + p.stderr)
    p = subprocess.run([ffsr, "sweep", sweep_file, "--out", remote, "--slurm", "--max-parallel", "2", "--block", "2", "--no-plot"],
                       env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=JOB_TIMEOUT)
    h.check(p.returncode == 0, "ffsr sweep --slurm --max-parallel 2 --block 2 ends (exit 0)", p.stdout + p.stderr + "\n" + cluster.log_tails())
    with open(os.path.join(remote, "slurm", "array.sbatch")) as f:
        script = f.read()
    h.check("#SBATCH --array=0-2%2" in script, "one array job of 3 tasks (2 variants each), 2 at a time", script)
    with open(os.path.join(local, "sweep.csv")) as a, open(os.path.join(remote, "sweep.csv")) as b:
        lc, rc = a.read(), b.read()
    h.check(lc == rc and lc.count("\n") == 7, "the Slurm sweep's sweep.csv is the local one, byte for byte", lc + "\n---\n" + rc)
    h.check(lc.count(",completed,") == 3 and lc.count("plant diverged") == 3, "the gain-100 variants diverge there as here", lc)
    with open(os.path.join(remote, "sweep.json")) as f:
        session = json.load(f)["sessions"][-1]
    h.check(session["runner"] == "slurm" and session["variants_run"] == 6, "sweep.json records the Slurm session", session)
    alone = os.path.join(base, "alone_4")
    rc_, summary, said = h.run(os.path.join(remote, "variants", "0004.json"), alone, "--in-process", tag="slurm_alone")
    row = [r for r in lc.splitlines() if r.startswith("4,")][0]
    h.check(summary and summary["state_log_sha256"] in row, "variant 4 run alone gives the Slurm row's state log sha256", row)

    # A job still running at stop: cancelled, its processes gone with the cluster.
    p = cluster.run("sbatch", "-D", base, "-o", "/dev/null", "--wrap", "sleep 600")
    h.check(p.returncode == 0, "a long job submitted before stop", p.stdout + p.stderr)
finally:
    try:
        cluster.stop()
        h.check(True, "cluster stopped")
    except SlurmClusterError as e:
        h.check(False, "cluster stops", e)
check_gone(folder, "the cluster (daemons, slurmstepd, the running job)")
try:
    cluster.stop()
    h.check(True, "stop again: nothing to do, exit 0")
except SlurmClusterError as e:
    h.check(False, "stop is idempotent", e)
if sys_munged:
    h.check(system_munged() == sys_munged, "the system-wide munged (pid %d) is untouched" % sys_munged)
h.done()
