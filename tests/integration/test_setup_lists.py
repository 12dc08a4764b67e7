"""The set-up's lists (scripts/packages-run.txt, packages-test.txt, tools.txt) and their check
(scripts/check_tools.sh): the check passes after `setup.sh --tests`; it names a tool whose
package was dropped from a list even where the package is still installed, and a tool that is
missing with the package that should bring it; and what a run installs (the dependency
closure of packages-run.txt, without recommends) has none of the tests' heavy tools."""
import os
import shutil
import subprocess

import harness as h

SCRIPTS = os.path.join(h.ROOT, "scripts")


def check(scripts_dir, mode="test"):
    p = subprocess.run(["bash", os.path.join(scripts_dir, "check_tools.sh"), mode], stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True)
    return p.returncode, p.stdout


def packages(path):
    with open(path) as f:
        return [l.split("#")[0].split()[0] for l in f if l.split("#")[0].strip()]


code, out = check(SCRIPTS)
h.check(code == 0, "check_tools.sh test passes after setup.sh --tests", out)
code, out = check(SCRIPTS, "run")
h.check(code == 0, "check_tools.sh run passes", out)

# A copy of scripts/ with cmake dropped from the run's list: named, though cmake is installed.
d = h.scratch("setup_lists")
copy = os.path.join(d, "scripts")
shutil.copytree(SCRIPTS, copy)
path = os.path.join(copy, "packages-run.txt")
with open(path) as f:
    lines = f.readlines()
with open(path, "w") as f:
    f.writelines(l for l in lines if not l.startswith("cmake "))
code, out = check(copy, "run")
h.check(code != 0 and "cmake needs package cmake, which scripts/packages-run.txt does not list" in out,
        "a package dropped from packages-run.txt is named with its tool", out)

# A tool that is not on this machine: named with its package and set.
shutil.copy(os.path.join(SCRIPTS, "packages-run.txt"), path)
with open(os.path.join(copy, "tools.txt"), "a") as f:
    f.write("ffsr-no-such-tool     gcc                run    (this test)\n")
code, out = check(copy, "run")
h.check(code != 0 and "missing ffsr-no-such-tool (package gcc, run set)" in out,
        "a missing executable is named with the package that should bring it", out)

# The run's packages, with everything they depend on (no recommends, as setup.sh installs them).
run_pkgs = packages(os.path.join(SCRIPTS, "packages-run.txt"))
p = subprocess.run(["apt-cache", "depends", "--recurse", "--no-recommends", "--no-suggests", "--no-conflicts",
                    "--no-breaks", "--no-replaces", "--no-enhances", "--no-pre-depends"] + run_pkgs,
                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
closure = {l.strip().split(":")[-1].strip().strip("<>") for l in p.stdout.splitlines()} - {""}
h.check(p.returncode == 0 and len(closure) > len(run_pkgs), "apt-cache resolves the run's packages (%d in the closure)"
        % len(closure), p.stdout[-2000:])
heavy = sorted(x for x in closure if x in ("podman", "podman-compose", "debootstrap", "fastddsgen", "libgtest-dev",
                                          "nodejs", "npm", "slurm-wlm", "slurmctld", "slurmd", "slurm-client", "munge")
               or x.startswith(("libfastrtps", "openjdk-", "default-jre")))
h.check(not heavy, "a run installs no test-only package (podman, debootstrap, Fast DDS, Java, GoogleTest, Slurm)", heavy)
test_pkgs = packages(os.path.join(SCRIPTS, "packages-test.txt"))
h.check(not set(run_pkgs) & set(test_pkgs), "no package is in both lists", set(run_pkgs) & set(test_pkgs))
h.check("libgmock-dev" not in run_pkgs + test_pkgs, "libgmock-dev (no test uses gmock) is not installed")
h.done()
