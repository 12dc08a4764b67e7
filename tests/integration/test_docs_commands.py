"""Every ```sh block of README.md and docs/*.md is run: by this test, in a sandbox folder that
sees the project's build/, configs/ and scripts/ (so `results/...` lands in the sandbox), or, for
a block that needs what this test cannot give (podman images, network namespaces, the DDS
Security keys and a second user), by the named test that runs exactly that recipe. A block this
test does not know fails it: a new example in the docs must be run somewhere."""
import os
import re
import subprocess

import harness as h

d = h.scratch("docs_commands")
for name in ("build", "configs", "scripts", "docker", "tests"):
    os.symlink(os.path.join(h.ROOT, name), os.path.join(d, name))

# The blocks another test runs, by their first line, with the test that runs them and why not here.
ELSEWHERE = {
    "bash scripts/run.sh": ("test_main_job + setup.fresh_machine", "the main job, set-up included, on a fresh machine"),
    "docker build -f docker/Dockerfile": ("test_containers", "builds the image (podman here; no Docker engine on this machine)"),
    "bash scripts/container_compose.sh": ("test_containers", "writes docker/compose.yaml and checks it is up to date"),
    "bash scripts/container_image.sh && source scripts/container_env.sh": ("test_containers", "the podman-compose recipe"),
    "# podman (tested here)": ("test_containers", "the podman-compose recipe (the Docker lines: no Docker engine here)"),
    "docker compose -f docker/compose.yaml up": ("test_containers", "the same compose file under podman-compose (no Docker engine here)"),
    "bash scripts/container_test.sh": ("test_containers", "runs scripts/container_test.sh"),
    "# on each host": ("test_netns", "the multi-host recipe, one network namespace per host"),
    "build/bin/ffsr keys init": ("test_secure", "keys, a --secure run, ctl with the run's keys"),
    "# by hand, on one host or several": ("test_secure", "hand-started --secure processes"),
    "TMPDIR=/tmp/mine python3 tests/integration/test_secure.py": ("test_secure", "it is that test"),
    "# a single-node Slurm cluster on this host": ("test_slurm_cluster", "starts the cluster, sweeps through it, stops it"),
}


def blocks():
    for doc in ["README.md"] + sorted("docs/" + f for f in os.listdir(os.path.join(h.ROOT, "docs")) if f.endswith(".md")):
        text = open(os.path.join(h.ROOT, doc)).read()
        for m in re.finditer(r"^```sh\n(.*?)^```", text, re.S | re.M):
            yield doc, m.group(1)


count = 0
for doc, block in blocks():
    count += 1
    first = block.strip().splitlines()[0]
    where = next((v for k, v in ELSEWHERE.items() if first.startswith(k)), None)
    if where:
        print("  ..   %s: %r is run by %s (%s)" % (doc, first[:60], where[0], where[1]))
        continue
    # Run the block as a script (set -e: every line must succeed), against this build.
    p = subprocess.run(["bash", "-e", "-c", block], cwd=d, env=h.ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True, timeout=600)
    h.check(p.returncode == 0, "%s: the block starting %r runs (exit %d)" % (doc, first[:70], p.returncode), p.stdout[-3000:])

# What the blocks claim, checked on what they left.
summary = os.path.join(d, "results", "by_hand", "summary.json")
h.check(os.path.exists(summary) and '"completed"' in open(summary).read(), "README: the hand-started processes complete a run")
h.check(os.path.exists(os.path.join(d, "results", "mine", "summary.json")), "README: ffsr run ... --out results/mine writes its folder")
h.check(count >= 13, "every sh block of README.md and docs/ was found (%d)" % count)
h.done()
