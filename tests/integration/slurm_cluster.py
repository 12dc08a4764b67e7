"""A single-node Slurm cluster on this host for a test: scripts/slurm_local.sh start/stop.

    with SlurmCluster(folder) as c:
        subprocess.run(["sbatch", "--wait", ...], env=c.env)

`folder` is made (and may be anywhere: the sockets go elsewhere when its path is too long for
them); it keeps slurm.conf, the daemons' logs and state after the cluster stopped. A start that
fails raises SlurmClusterError with the script's output, which names the daemon that failed and
shows the tail of its log; the script has then already stopped what it started.
"""
import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "scripts", "slurm_local.sh")


class SlurmClusterError(RuntimeError):
    pass


class SlurmCluster:
    """start() / stop(), or a context manager. `env`: os.environ (or `base_env`) with SLURM_CONF
    set to the cluster's slurm.conf, for sbatch, squeue, scontrol, ... `timeout`: the bound of
    each wait of the start (SLURM_LOCAL_TIMEOUT, seconds)."""

    def __init__(self, folder, timeout=60, base_env=None):
        self.dir = os.path.abspath(folder)
        self.conf = os.path.join(self.dir, "slurm.conf")
        self.timeout = timeout
        self.env = dict(os.environ if base_env is None else base_env)
        self.env["SLURM_CONF"] = self.conf
        self.started = False

    def _script(self, command, timeout):
        env = dict(self.env, SLURM_LOCAL_TIMEOUT=str(self.timeout))
        env.pop("SLURM_CONF", None)
        try:
            p = subprocess.run(["bash", SCRIPT, command, self.dir], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as e:
            out = e.output.decode(errors="replace") if isinstance(e.output, bytes) else (e.output or "")
            return 124, "%s\nslurm_local.sh %s did not finish within %d s" % (out, command, timeout)
        return p.returncode, p.stdout

    def start(self):
        # four bounded waits (munged, slurmctld, the node idle, a probe job) and some slack
        code, out = self._script("start", 4 * self.timeout + 60)
        if code != 0:
            self._script("stop", 120)  # a start killed by the timeout above did not clean up
            raise SlurmClusterError("the Slurm cluster in %s did not start (exit %d):\n%s" % (self.dir, code, out.rstrip()))
        self.started = True
        self.start_output = out
        return self

    def stop(self):
        code, out = self._script("stop", 180)
        self.started = False
        if code != 0:
            raise SlurmClusterError("the Slurm cluster in %s did not stop (exit %d):\n%s" % (self.dir, code, out.rstrip()))
        return out

    def run(self, *args, timeout=120):
        """A Slurm client command against this cluster; returns CompletedProcess (text)."""
        return subprocess.run(list(args), env=self.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, timeout=timeout)

    def log_tails(self, lines=20):
        """The end of each daemon's log, for a failure message."""
        parts = []
        for name in ("munged.out", "slurmctld.log", "slurmd.log"):
            path = os.path.join(self.dir, name)
            if os.path.exists(path):
                with open(path, errors="replace") as f:
                    parts.append("----- %s -----\n%s" % (path, "".join(f.readlines()[-lines:])))
        return "\n".join(parts)

    def __enter__(self):
        return self.start()

    def __exit__(self, kind, value, tb):
        try:
            self.stop()
        except SlurmClusterError:
            if kind is None:
                raise
        return False


def processes_of(folder):
    """(pid, command line) of every live (not zombie) process that belongs to the cluster of
    `folder`: a munged/slurmctld/slurmd/slurmstepd with a file of the folder open or on its
    command line, or a job's process (SLURM_JOB_ID and SLURM_CONF=folder/slurm.conf)."""
    folder = os.path.abspath(folder)
    conf = os.path.join(folder, "slurm.conf").encode()
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        d = os.path.join("/proc", pid)
        try:
            with open(os.path.join(d, "stat")) as f:
                if f.read().rsplit(")", 1)[1].split()[0] == "Z":
                    continue
            with open(os.path.join(d, "comm")) as f:
                comm = f.read().strip()
            with open(os.path.join(d, "cmdline"), "rb") as f:
                cmdline = f.read().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            continue
        mine = False
        if comm in ("munged", "slurmctld", "slurmd", "slurmscriptd", "slurmstepd"):
            mine = folder in cmdline
            try:
                for fd in os.listdir(os.path.join(d, "fd")):
                    if os.readlink(os.path.join(d, "fd", fd)).startswith(folder + "/"):
                        mine = True
                        break
            except OSError:
                pass
        if not mine:
            try:
                with open(os.path.join(d, "environ"), "rb") as f:
                    env = f.read().split(b"\0")
                mine = b"SLURM_CONF=" + conf in env and any(e.startswith(b"SLURM_JOB_ID=") for e in env)
            except OSError:
                pass
        if mine:
            found.append((int(pid), cmdline or comm))
    return found
