"""use_sim_time:=true on every node: the sim never waits on the sim time it produces itself, the
controllers run as before, and the recorder stamps every message with sim time (/clock) as its log time."""
import os
import re
import time

import yaml
from ament_index_python.packages import get_package_share_directory

from graphutil import distinct_steps, exe, where


def test_use_sim_time_everywhere_runs_and_the_bag_is_in_sim_time(procs, tmp_path):
    from coop_recorder.bagio import read_raw
    from rclpy.serialization import deserialize_message
    from coop_msgs.msg import SimStatus
    st = ("-p", "use_sim_time:=true", "-p", "extra_subscribers:=1")
    cfg = os.path.join(get_package_share_directory("coop_annr_controller"), "config")
    rec = procs([exe("coop_recorder", "recorder"), "--ros-args", "-p", f"bag_root:={tmp_path}", "-p", "run_name:=st",
                 "-p", "use_sim_time:=true"])
    ctrl = [procs([exe("coop_annr_controller", "controller"), "--ros-args", "-r", f"__ns:=/arm{a}", "--params-file",
                   os.path.join(cfg, f"arm{a}.yaml"), *st]) for a in (1, 2)]
    sim = procs([exe("coop_plant_sim", "sim"), "--ros-args", "--params-file",
                 os.path.join(get_package_share_directory("coop_plant_sim"), "config", "circle.yaml"),
                 "-p", "duration:=1.0", *st])
    end = time.monotonic() + 90
    nodes = [rec, *ctrl, sim]
    while time.monotonic() < end and any(p.poll() is None for p in nodes):
        time.sleep(0.2)
    outs = [p.stdout.read().decode(errors="replace") if p.poll() is not None else f"(running) {where(p)}"
            for p in nodes]
    assert [p.poll() for p in nodes] == [0, 0, 0, 0], "\n\n".join(o[-1500:] for o in outs)   # each left by itself
    bag = os.path.join(tmp_path, "st")
    meta = yaml.safe_load(open(os.path.join(bag, "metadata.yaml")))["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    steps = distinct_steps(bag)
    resends = int(re.search(r"resends=(\d+)", outs[3]).group(1))   # a loaded host: states re-sent (resend_period)
    assert steps["/sim/status"] == (251 + resends, 251) and steps["/arm2/status"][1] == 251, (steps, resends)
    assert 250 + resends <= counts["/clock"] <= 251 + resends     # (/clock is not waited for: step 0's may be early)
    # log time = the sim time the recorder had when the message came: about the state's stamp (its /clock comes
    # right after it, so usually one step behind), never the wall clock (which is ~1.8e18 ns away)
    lag = []
    for topic, _, log_ns, data in read_raw(bag):
        if topic == "/sim/status":
            m = deserialize_message(data, SimStatus)
            lag.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec - log_ns)
    assert len(lag) == 251 + resends and all(-5e9 <= d <= 5e9 for d in lag), (min(lag), max(lag))
