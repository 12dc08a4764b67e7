"""ffsr-bridge, the Foxglove WebSocket bridge, read by the reference client (@foxglove/ws-protocol's
FoxgloveClient over `ws`, in node; installed by scripts/setup.sh --tests into .tools/foxglove):
a run of the default scenario (the mission, 21894 steps) started paused, the bridge joined to it, the client subscribed, then the run
resumed. The client receives every step 0..N on /ffsr/state (step 0, sent before the bridge
joined, from the run's state.csv), each equal to its state.csv row; /tf and /scene are advertised
and delivered; the bridge exits by itself at the run's end; and the run's state log is the one of
the same scenario run without a bridge. A second client that stalls (it never reads) only loses
frames for itself."""
import base64
import json
import os
import re
import socket
import struct
import subprocess
import time

import harness as h

d = h.scratch("bridge")
SCENARIO = os.path.join(h.ROOT, "configs", "default.json")
NODE_PATH = os.path.join(h.ROOT, ".tools", "foxglove", "node_modules")
CLIENT = os.path.join(h.ROOT, "tests", "tools", "foxglove_client.mjs")
h.check(all(os.path.isdir(os.path.join(NODE_PATH, m)) for m in ("@foxglove/ws-protocol", "ws")),
        "the reference Foxglove client and ws are installed (.tools/foxglove, by scripts/setup.sh --tests)")

# The reference: the same scenario without any observer.
code, ref, text = h.run(SCENARIO, os.path.join(d, "reference"), "--in-process", tag="bridgeref", timeout=600)
h.check(code == 0 and ref and ref["end_reason"] == "completed", "the reference run completes", text[-2000:])

out = os.path.join(d, "run")
run, rid = h.start_run(SCENARIO, out, "--paused", tag="bridge")
h.wait_until_paused(rid, timeout=120)
QUEUE_BYTES = 2097152  # the stalled client overruns it in well under a second; the reading one, with /ffsr/commands too, never
bridge = subprocess.Popen([os.path.join(h.BIN, "ffsr-bridge"), "--run", rid, "--port", "0", "--queue-bytes", str(QUEUE_BYTES)], env=h.ENV,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
first = bridge.stdout.readline()
m = re.search(r"ws://127\.0\.0\.1:(\d+)", first)
h.check(m is not None, "the bridge says where it listens (%s)" % first.strip(), bridge.stderr.read() if not m else None)
if not m:
    h.done()
received = os.path.join(d, "client.jsonl")
client = subprocess.Popen(["node", CLIENT, "ws://127.0.0.1:%s" % m.group(1), received, "/ffsr/state", "/tf", "/scene",
                           "/ffsr/events", "/ffsr/commands"], env=dict(h.ENV, NODE_PATH=NODE_PATH), stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True)



def stalled_client(port):
    """A client that subscribes to every channel it is advertised, then never reads again (a small
    receive buffer, so that TCP holds little for it)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                  "Sec-WebSocket-Key: %s\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n"
                  % key).encode())
    data = b""
    while b"\r\n\r\n" not in data:
        data += sock.recv(4096)
    h.check(b" 101 " in data.split(b"\r\n")[0] and b"foxglove.websocket.v1" in data,
            "a raw client's handshake selects the subprotocol foxglove.websocket.v1")
    payload = json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": i} for i in range(1, 6)]}).encode()
    mask = os.urandom(4)
    frame = bytes([0x81, 0x80 | 126]) + struct.pack(">H", len(payload)) + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    sock.sendall(frame)
    return sock


def messages(topic):
    return [x for x in lines if x.get("topic") == topic and "data" in x]


def client_lines():
    try:
        with open(received) as f:
            return [json.loads(x) for x in f if x.endswith("\n")]
    except FileNotFoundError:
        return []


until = time.time() + 60
while time.time() < until and sum(1 for x in client_lines() if x.get("event") == "subscribed") < 5:
    time.sleep(0.1)
stalled = stalled_client(int(m.group(1)))
time.sleep(1.0)  # the subscribe requests reach the bridge
code, msg = h.ctl(rid, "resume")
h.check(code == 0, "the run resumes (%s)" % msg)
stdout, stderr = run.communicate(timeout=600)
h.check(run.returncode == 0, "the run completes with the bridge attached", (stdout + stderr)[-2000:])
try:
    b_out, b_err = bridge.communicate(timeout=60)
except subprocess.TimeoutExpired:
    bridge.kill()
    b_out, b_err = bridge.communicate()
h.check(bridge.returncode == 0, "the bridge exits by itself at the run's end", b_out + b_err)
served = {}
for line in b_out.splitlines():
    if line.startswith("ffsr-bridge: served "):
        served = json.loads(line[len("ffsr-bridge: served "):])
per_client = sorted(c["dropped"] for c in served.get("clients", []))
h.check(served.get("end") and served.get("connections") == 2 and len(per_client) == 2 and per_client[0] == 0
        and per_client[1] > 0 and served["dropped"] == per_client[1],
        "it prints what it served and dropped: only the stalled client lost frames (%s)" % served, b_out + b_err)
stalled.close()
try:
    client.wait(timeout=30)
except subprocess.TimeoutExpired:
    client.kill()
lines = client_lines()
done = [x for x in lines if x.get("done")]
h.check(bool(done), "the client saw the server close the connection", client.stdout.read())

s = h.read_summary(out)
h.check(s and ref and s["state_log_sha256"] == ref["state_log_sha256"],
        "the run's state log equals the one without a bridge (%s)" % (s or {}).get("state_log_sha256", "")[:16])

names, rows = h.read_state(out)
states = messages("/ffsr/state")
steps = [x["data"]["step"] for x in states]
h.check(steps == list(range(len(rows))) and len(rows) > 100,
        "the client received every step 0..%d on /ffsr/state, in order, once (%d messages)" % (len(rows) - 1, len(steps)),
        "first %s last %s" % (steps[:5], steps[-5:]))
cols = ["t", "base_qw", "base_x", "base_wz", "joint_angle_1", "ee_x", "L_z", "kinetic_energy", "joint_torque_2"]
bad = [(x["data"]["step"], c) for x in states for c in cols
       if x["data"]["step"] < len(rows) and x["data"][c] != rows[int(x["data"]["step"])][c]]
h.check(not bad and states and all(x["data"]["phase"] == rows[int(x["data"]["step"])]["phase"] for x in states),
        "each state message equals its state.csv row exactly (%s, phase)" % ", ".join(cols), bad[:5])
h.check(all(x["data"]["t_s"] == x["data"]["t"] and int(x["t_ns"]) == round(x["data"]["t"] * 1e9) for x in states),
        "each carries t_s and is stamped with the step's simulated time")
info = done[0] if done else {}
chans = {c["topic"]: c for c in info.get("channels", [])}
want = {"/ffsr/state": "ffsr.State", "/ffsr/commands": "ffsr.Command", "/ffsr/events": "ffsr.Event",
        "/tf": "foxglove.FrameTransforms", "/scene": "foxglove.SceneUpdate"}
h.check(all(t in chans and chans[t]["schemaName"] == n and chans[t]["encoding"] == "json"
            and chans[t]["schemaEncoding"] == "jsonschema" and chans[t]["schema_valid_json"] for t, n in want.items())
        and any(t.startswith("/ffsr/diagnostics/") for t in chans),
        "advertised: %s and /ffsr/diagnostics/<id>, JSON with JSON schemas" % ", ".join(want), sorted(chans))
tf = [x["data"] for x in messages("/tf")]
scene = [x["data"] for x in messages("/scene")]
frames = {t["child_frame_id"] for m in tf for t in m["transforms"]}
h.check(tf and {"base", "end_effector"} <= frames and all(t["parent_frame_id"] == "world" for m in tf for t in m["transforms"]),
        "/tf delivered %d FrameTransforms (world -> %s)" % (len(tf), sorted(frames)))
last_tf = tf[-1]["transforms"][0] if tf else None
h.check(scene and {e["id"] for e in scene[-1]["entities"]} >= {"base", "end_effector"}
        and scene[-1]["entities"][0]["cubes"],
        "/scene delivered %d SceneUpdates (a cube for the base, a sphere for the end-effector)" % len(scene))
h.check(last_tf and abs(last_tf["translation"]["x"] - rows[-1]["base_x"]) < 1.0,
        "the last base transform is where state.csv has the base")
# A command's role is its own step's (commands.csv, from State{k}'s assignment), also across the
# mission's phase changes, where the next State's assignment differs.
recorded = {(r["step"], r["controller"], r["channel"]): r["role"] for r in h.read_commands(out)}
sent = [x["data"] for x in messages("/ffsr/commands")]
key = lambda c: (c["step"], c["controller"], c["channel"])
# The answers to the run's last State: live they are the assignment's roles, the record calls
# them "unapplied" (the run ended there, nothing applied them).
wrong = [key(c) + (c["role"],) for c in sent
         if key(c) in recorded and c["step"] < len(rows) - 1 and recorded[key(c)] != c["role"]]
# Not in the record: answers to the last State that came after the record closed (a shadow's
# answers to integrated steps are drained at the end).
unrecorded = sorted({c["step"] for c in sent if key(c) not in recorded})
h.check(all(k == len(rows) - 1 for k in unrecorded), "the bridge sent no command the record lacks, but for the last State",
        unrecorded[:10])
phase_changes = [k for k in range(1, len(rows)) if rows[k]["phase"] != rows[k - 1]["phase"]]
h.check(len(sent) > 100 and not wrong and len(phase_changes) >= 2,
        "every /ffsr/commands message has its commands.csv role (%d messages, %d phase changes)" % (len(sent), len(phase_changes)),
        wrong[:5])
events = [x["data"] for x in messages("/ffsr/events")]
h.check(any(e.get("kind") == "end" for e in events), "the run's end event came on /ffsr/events")
h.done()
