"""Every Chapter 4 and 5 scenario, run --in-process, gives the state_log_sha256 recorded in
state_log_hashes.json before the plant was generalised into a scenario-described spacecraft
(issue 13): the robots of Chapters 4 and 5 are scenarios of the same description, with their
state logs unchanged bit for bit. About 20 s."""
import json
import os

import harness as h

d = h.scratch("state_logs")
ref = json.load(open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "state_log_hashes.json")))["hashes"]
for name, sha in sorted(ref.items()):
    code, s, text = h.run(os.path.join(h.ROOT, "configs", name + ".json"), os.path.join(d, name), "--in-process", tag=name)
    got = s["state_log_sha256"] if s else None
    h.check(code == 0 and got == sha, "%s: state log unchanged (%s)" % (name, sha[:16]), "got %s\n%s" % (got, text[-2000:]))
h.done()
