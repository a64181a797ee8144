#!/usr/bin/env python3
"""Recorder capacity (issue #12; bench/recorder_capacity.json), in one run:

A. the recorder's own work per message, in process (RecorderNode.on_msg on raw ControllerStatus CDR of the bound
   run, bag writes included, no middleware): the run-id check by CDR bytes against full deserialisation;
B. end to end: one feeder process publishes ControllerStatus of one run at a stepped rate to a real recorder process
   (default niceness), 4 s per step; what the bag holds per step, and the highest rate kept with zero loss; once on
   the quiet host and once beside two CPU-bound processes (a stand-in for the graph, which uses both cores at 1 kHz).

  python bench/recorder_capacity.py [--rates 4000,8000,14000,20000,28000] [--seconds 4]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def per_message_cost(n=5000):
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message
    from coop_msgs.msg import ControllerStatus
    from coop_recorder.recorder_node import RecorderNode
    rclpy.init()
    out = {}
    try:
        with tempfile.TemporaryDirectory() as d:
            node = RecorderNode(parameter_overrides=[Parameter("bag_root", value=d), Parameter("run_name", value="a")])
            m = ControllerStatus(arm=1, run_id="0123456789abcdef0123456789abcdef", law="annr", variant="working")
            raw = serialize_message(m)
            node.on_msg("/arm1/status", raw)                      # binds the run
            for name, fast in (("deserialise", False), ("cdr_bytes", True), ("deserialise_again", False)):
                ts = []
                for _ in range(n):
                    if not fast:
                        node.run_cdr = b""
                    t0 = time.perf_counter()
                    node.on_msg("/arm1/status", raw)
                    ts.append(time.perf_counter() - t0)
                out[name] = {"median_us": float(np.median(ts) * 1e6), "p99_us": float(np.percentile(ts, 99) * 1e6)}
            node.finalize()
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    out["ratio_deserialise_to_cdr_bytes"] = out["deserialise"]["median_us"] / out["cdr_bytes"]["median_us"]
    return out


FEEDER = r'''
import sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
from coop_msgs.msg import ControllerStatus
from coop_common.runtime import make_executor
rates, seconds = [float(r) for r in sys.argv[1].split(",")], float(sys.argv[2])
rclpy.init(); n = rclpy.create_node("capacity_feeder")
pub = n.create_publisher(ControllerStatus, "/arm1/status", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                                                      history=HistoryPolicy.KEEP_LAST))
ex = make_executor(); ex.add_node(n)
t_end = time.monotonic() + 30
while pub.get_subscription_count() < 1 and time.monotonic() < t_end:
    ex.spin_once(timeout_sec=0.05)
time.sleep(0.5)
m = ControllerStatus(arm=1, run_id="0123456789abcdef0123456789abcdef", law="annr", variant="working")
for stage, rate in enumerate(rates):
    sent, t0, period = 0, time.perf_counter(), 1.0 / rate
    while time.perf_counter() - t0 < seconds:
        while time.perf_counter() < t0 + sent * period:
            pass
        m.header.stamp.sec, m.step = stage, sent
        pub.publish(m)
        sent += 1
    print(stage, rate, sent, sent / (time.perf_counter() - t0), flush=True)
    time.sleep(1.0)
'''


def end_to_end(rates, seconds):
    from ament_index_python.packages import get_package_prefix
    from coop_recorder.bagio import read_raw
    from rclpy.serialization import deserialize_message
    from coop_msgs.msg import ControllerStatus
    exe = os.path.join(get_package_prefix("coop_recorder"), "lib", "coop_recorder", "recorder")
    with tempfile.TemporaryDirectory() as d:
        rec = subprocess.Popen([exe, "--ros-args", "-p", f"bag_root:={d}", "-p", "run_name:=cap", "-p",
                                "topics:=['/arm1/status|coop_msgs/msg/ControllerStatus']", "-p", "exit_with_sim:=false"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        feed = subprocess.run(["python", "-c", FEEDER, ",".join(str(r) for r in rates), str(seconds)],
                              capture_output=True, text=True, timeout=60 + len(rates) * (seconds + 5))
        time.sleep(1.0)
        rec.send_signal(2)
        rec.wait(timeout=60)
        sent = {int(s): (float(r), int(n), float(a)) for s, r, n, a in (ln.split() for ln in feed.stdout.split("\n") if ln)}
        got = {}
        for topic, _, _, data in read_raw(os.path.join(d, "cap")):
            st = deserialize_message(data, ControllerStatus).header.stamp.sec
            got[st] = got.get(st, 0) + 1
    rows = [{"offered_msgs_per_s": a, "sent": n, "recorded": got.get(s, 0), "lost": n - got.get(s, 0)}
            for s, (r, n, a) in sorted(sent.items())]
    ok = [r["offered_msgs_per_s"] for r in rows if r["lost"] == 0]
    return {"stages": rows, "max_zero_loss_msgs_per_s": max(ok) if ok else None, "feeder_stderr": feed.stderr[-500:]}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rates", default="4000,8000,14000,20000,28000")
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "recorder_capacity.json"))
    a = ap.parse_args()
    rates = [float(r) for r in a.rates.split(",")]
    R = {"per_message": per_message_cost(), "end_to_end": end_to_end(rates, a.seconds)}
    hogs = [subprocess.Popen(["python", "-c", "while 1: pass"]) for _ in range(2)]
    try:
        R["end_to_end_beside_2_busy_loops"] = end_to_end(rates, a.seconds)
    finally:
        for h in hogs:
            h.kill()
    R.update({
         "target": "14000 msg/s (the 1 kHz graph), zero loss",
         "_machine": {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpus": os.cpu_count(),
                      "loadavg": os.getloadavg()}})
    json.dump(R, open(a.out, "w"), indent=2)
    print(json.dumps(R, indent=1))


if __name__ == "__main__":
    main()
