"""Recorder and bags: an end-to-end 4-process run, three independent readers, message counts,
SIGINT/SIGTERM finalisation, kill -9 survival, and refusal of bad situations."""
import os
import re
import signal
import stat
import subprocess
import sys
import time

import pytest
import numpy as np
import yaml
from ament_index_python.packages import get_package_prefix

from graphutil import ProgressWatch, cfg, distinct_steps, exe, spin_until, wait_or_explain

RECORDER = os.path.join(get_package_prefix("coop_recorder"), "lib", "coop_recorder", "recorder")
COOP_BAG = os.path.join(get_package_prefix("coop_analysis"), "lib", "coop_analysis", "coop_bag")


@pytest.fixture(scope="module")
def e2e_bag(tmp_path_factory):
    from coop_bringup import graph
    root = tmp_path_factory.mktemp("bags")
    bag, codes, wall = graph.run(law="annr", trajectory="circle", duration=1.0, name="e2e", bag_root=str(root),
                                 timeout=120, progress=False)
    return bag, codes


def test_telemetry_in_batches_gives_the_same_bag_message_for_message(e2e_bag, tmp_path):
    """The same 1 s lockstep run with the sim's and the controllers' telemetry in batches of 10 steps: every per-step
    topic has the same messages, equal field for field where they carry no run identity (CDR padding bytes are not
    defined), at the same steps; the batch topics themselves are expanded, not recorded."""
    from coop_bringup import graph
    from coop_common.schema import get_message
    from coop_recorder.bagio import read_raw
    from rclpy.serialization import deserialize_message
    plain, _ = e2e_bag
    bag, codes, _ = graph.run(law="annr", trajectory="circle", duration=1.0, name="batched", bag_root=str(tmp_path),
                              timeout=120, progress=False, telemetry_batch=10)
    assert all(c == 0 for c in codes.values()), codes

    def per_topic(b):
        out = {}
        for topic, typ, _, data in read_raw(b):
            out.setdefault(topic, []).append(deserialize_message(data, get_message(typ)))
        return out

    a, b = per_topic(plain), per_topic(bag)
    assert not any(t.endswith("/telemetry") for t in b), sorted(b)
    identical = ["/object/pose", "/object/internal_force", "/arm1/grasp_wrench", "/arm2/grasp_wrench",
                 "/arm1/joint_states", "/arm2/joint_states", "/clock"]
    for t in identical:
        assert len(a[t]) == 251 and a[t] == b[t], (t, len(a[t]), len(b[t]))
    steps = distinct_steps(bag)
    for t in ("/sim/status", "/arm1/status", "/arm2/status"):
        assert steps[t] == distinct_steps(plain)[t] and steps[t][1] >= 251, (t, steps[t])


def test_e2e_four_processes_bag_and_summary(e2e_bag):
    bag, codes = e2e_bag
    assert codes == {"sim": 0, "recorder": 0, "controller_arm1": 0, "controller_arm2": 0, "progress": 0}
    meta = yaml.safe_load(open(os.path.join(bag, "metadata.yaml")))["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["relative_file_paths"] == ["e2e_0.mcap"]
    # one time axis: graph runs a lockstep graph on the sim's clock, so the 1 s run is a bag from 0 to 1.0 s exactly
    # (what came before the first /clock is logged at 0, the last message at the last step's time)
    assert meta["starting_time"]["nanoseconds_since_epoch"] == 0, meta["starting_time"]
    assert meta["duration"]["nanoseconds"] == 1_000_000_000, meta["duration"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert len(counts) == 23
    counts.pop("/parameter_events")       # declarations made before the recorder matched are not in it: 0 or more
    # /diagnostics from every node, the recorder's own included, with the standard levels
    from coop_recorder.bagio import read_raw
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    diag = [deserialize_message(d, DiagnosticArray) for topic, _, _, d in read_raw(bag) if topic == "/diagnostics"]
    assert len(diag) == counts.pop("/diagnostics")
    names = {s.name for m in diag for s in m.status}
    assert {"plant_sim: run", "plant_sim: arm1 commands", "plant_sim: arm2 commands", "arm1/controller: loop",
            "arm2/controller: loop", "recorder: bag"} <= names, names
    assert {s.level for m in diag for s in m.status} <= {b"\x00", b"\x01"}     # OK or WARN (waiting), never ERROR
    last_run = [s for m in diag for s in m.status if s.name == "plant_sim: run"][-1]
    assert (last_run.level, last_run.message) == (b"\x00", "finished"), last_run   # the sim's final report
    # 3D views: world -> plane and each arm's URDF latched once; /tf and /markers every 5th step (50 Hz)
    # from the sim and each controller
    view = {t: counts.pop(t) for t in ("/tf", "/tf_static", "/markers", "/arm1/robot_description",
                                       "/arm2/robot_description")}
    assert view == {"/tf": 3 * 51, "/tf_static": 1, "/markers": 3 * 51, "/arm1/robot_description": 1,
                    "/arm2/robot_description": 1}
    # lockstep: the sim published states 0..250 on each topic, the controllers answered each one; the run's
    # identity once and its state twice (start, finished; no hold in lockstep), latched
    latched = {t: counts.pop(t) for t in ("/sim/run", "/sim/run_state")}
    assert latched == {"/sim/run": 1, "/sim/run_state": 2}                 # the run state at start and at the end
    # a state the sim re-sent (resend_period: a controller silent for 0.5 s, e.g. a loaded host at start-up) is
    # recorded again, and answered again: as many extra messages as the sim says it re-sent, never fewer than 251
    resends = int(re.search(r"resends=(\d+)", open(f"{bag}.logs/sim.log").read()).group(1))
    assert min(counts.values()) == 251 and max(counts.values()) <= 251 + resends, (counts, resends)
    assert meta["custom_data"]["rejected_other_run"] == "{}" and len(meta["custom_data"]["run_id"]) == 32
    assert meta["custom_data"]["dropped_or_failed"] == "false"                    # JSON, not a Python repr
    for node in codes:                    # every node's last messages were acknowledged before it exited
        log = open(f"{bag}.logs/{node}.log").read()
        assert "not acknowledged" not in log, log
    out = subprocess.run([COOP_BAG, "summary", bag, "--json"], capture_output=True, text=True, check=True)
    import json
    s = json.loads(out.stdout)
    assert s["steps"] == 251 and s["bounded"] and s["law"] == "annr"
    assert set(s["timing"]["lost_messages"].values()) == {0} and len(s["timing"]["lost_messages"]) == 8   # /clock too
    assert s["timing"]["missing_steps"] == {}
    assert s["tracking"]["x"]["max_all"] < 2e-3
    assert s["base"]["relative"]["within_1mm_time"] is not None and s["base"]["relative"]["within_1mm_time"] < 1.0


def test_three_independent_readers_agree(e2e_bag):
    bag, _ = e2e_bag
    from mcap.reader import make_reader
    from mcap_ros2.reader import read_ros2_messages
    from rclpy.serialization import deserialize_message
    from coop_msgs.msg import ControllerStatus
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    from pathlib import Path
    path = os.path.join(bag, "e2e_0.mcap")
    # 1. plain mcap + rclpy deserialisation
    with open(path, "rb") as f:
        r = make_reader(f)
        assert r.get_header().profile == "ros2"
        a = []
        for schema, ch, msg in r.iter_messages(topics=["/arm1/status"]):
            assert schema.name == "coop_msgs/msg/ControllerStatus" and schema.encoding == "ros2msg"
            assert ch.message_encoding == "cdr" and "offered_qos_profiles" in ch.metadata
            assert "MSG: std_msgs/Header" in schema.data.decode()
            m = deserialize_message(msg.data, ControllerStatus)
            a.append((m.step, m.law, tuple(m.e), tuple(m.base_estimate)))
    # 2. mcap_ros2 (its own decoder, from the schema text)
    b = [(m.ros_msg.step, m.ros_msg.law, tuple(m.ros_msg.e), tuple(m.ros_msg.base_estimate))
         for m in read_ros2_messages(path, topics=["/arm1/status"])]
    # 3. rosbags AnyReader on the bag directory (uses metadata.yaml + schema text)
    ts = get_typestore(Stores.ROS2_JAZZY)
    c = []
    with AnyReader([Path(bag)], default_typestore=ts) as reader:
        conns = [x for x in reader.connections if x.topic == "/arm1/status"]
        for conn, _, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, conn.msgtype)
            c.append((m.step, m.law, tuple(m.e), tuple(m.base_estimate)))
    assert len(a) == 251
    assert [x[0] for x in a] == list(range(251))
    assert a == b == c
    # status carries the base AFTER step 0's Eq. 25 update: -0.39 - dt kappa Y_b,x e_s,x with e_s,x = 2 cm
    assert a[0][1] == "annr" and abs(a[0][3][0] - (-0.39 - 0.004 * 0.05 * 1200 * 0.02)) < 1e-9


def _publisher_node(rclpy, topic, depth=100):
    from sensor_msgs.msg import JointState
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    n = rclpy.create_node("feeder")
    pub = n.create_publisher(JointState, topic, QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE))
    return n, pub, JointState


def _record(procs, tmp_path, name, topic):
    """The installed recorder, recording one JointState topic into tmp_path/name."""
    return procs([RECORDER, "--ros-args", "-p", f"bag_root:={tmp_path}", "-p", f"run_name:={name}",
                  "-p", f"topics:=['{topic}|sensor_msgs/msg/JointState']"])


def _feed(rclpy, pub, JS, node, seconds, rate=200.0):
    from coop_common.runtime import make_executor
    ex = make_executor()
    ex.add_node(node)
    sent = []
    t0 = time.monotonic()
    i = 0
    while time.monotonic() - t0 < seconds:
        m = JS(position=[float(i), 0.0, 0.0])
        m.header.stamp.sec = i
        pub.publish(m)
        sent.append((i, time.time_ns()))
        i += 1
        ex.spin_once(timeout_sec=1.0 / rate)
    ex.shutdown()
    return sent


def _wait_matched(rclpy, node, pub, timeout=20.0):
    from coop_common.runtime import make_executor
    ex = make_executor()
    ex.add_node(node)
    ok = spin_until(ex, lambda: pub.get_subscription_count() >= 1, timeout)
    ex.shutdown()
    return ok


def _recorded_positions(bag):
    from coop_recorder.bagio import read_raw
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    return [deserialize_message(d, JointState).position[0] for _, _, _, d in read_raw(bag)]


def test_kill_9_keeps_what_was_recorded_up_to_a_second_before(rclpy_ctx, procs, tmp_path):
    node, pub, JS = _publisher_node(rclpy_ctx, "/feed/js")
    p = _record(procs, tmp_path, "killed", "/feed/js")
    assert _wait_matched(rclpy_ctx, node, pub)
    sent = _feed(rclpy_ctx, pub, JS, node, 2.5)
    t_kill = time.time_ns()
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    bag = os.path.join(tmp_path, "killed")
    assert not os.path.exists(os.path.join(bag, "metadata.yaml"))           # it really died unfinalised
    got = _recorded_positions(bag)
    must = [i for i, ns in sent if ns < t_kill - 1_000_000_000]
    assert len(must) > 100
    assert got[:len(must)] == [float(i) for i in must]                       # everything up to 1 s before
    node.destroy_node()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_finalises_bag_and_exits_0(rclpy_ctx, procs, tmp_path, sig):
    node, pub, JS = _publisher_node(rclpy_ctx, "/feed/js")
    p = _record(procs, tmp_path, "clean", "/feed/js")
    assert _wait_matched(rclpy_ctx, node, pub)
    sent = _feed(rclpy_ctx, pub, JS, node, 0.5)
    time.sleep(0.3)
    p.send_signal(sig)
    assert p.wait(timeout=15) == 0
    bag = os.path.join(tmp_path, "clean")
    meta = yaml.safe_load(open(os.path.join(bag, "metadata.yaml")))["rosbag2_bagfile_information"]
    assert meta["message_count"] == len(sent)
    from mcap.reader import make_reader
    with open(os.path.join(bag, "clean_0.mcap"), "rb") as f:
        summ = make_reader(f).get_summary()                                 # summary + index written
        assert summ.statistics.message_count == len(sent)
        assert summ.chunk_indexes
    assert _recorded_positions(bag) == [float(i) for i, _ in sent]
    node.destroy_node()


def test_signal_right_after_a_burst_still_records_every_message(rclpy_ctx, procs, tmp_path):
    """SIGINT while messages are still queued for the recorder (a burst, no grace period): it drains what
    the middleware already delivered before it finalises, so the tail of a run is not lost."""
    n = 800                                    # within both histories (ours 1000, the recorder's 1000)
    node, pub, JS = _publisher_node(rclpy_ctx, "/feed/burst", depth=1000)
    p = _record(procs, tmp_path, "burst", "/feed/burst")
    assert _wait_matched(rclpy_ctx, node, pub)
    for i in range(n):
        m = JS(position=[float(i), 0.0, 0.0])
        m.header.stamp.sec = i
        pub.publish(m)
    assert pub.wait_for_all_acked(rclpy_ctx.duration.Duration(seconds=10))   # all of it reached the recorder
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=30) == 0
    assert _recorded_positions(os.path.join(tmp_path, "burst")) == [float(i) for i in range(n)]
    node.destroy_node()


def test_flush_publishers_waits_for_a_frozen_subscriber(rclpy_ctx, procs, tmp_path):
    """What every node does before it exits (runtime.flush_publishers): a subscriber that cannot acknowledge
    (its process is stopped) is reported by topic; once it runs again, all of it arrives and is acked."""
    from coop_common.runtime import flush_publishers
    node, pub, JS = _publisher_node(rclpy_ctx, "/feed/flush")
    p = _record(procs, tmp_path, "flush", "/feed/flush")
    assert _wait_matched(rclpy_ctx, node, pub)
    assert flush_publishers(node, 5.0) == []                # nothing published yet: nothing pending
    os.kill(p.pid, signal.SIGSTOP)
    for i in range(20):
        pub.publish(JS(position=[float(i), 0.0, 0.0]))
    assert flush_publishers(node, 0.5) == ["/feed/flush"]   # frozen reader: named, bounded wait
    os.kill(p.pid, signal.SIGCONT)
    assert flush_publishers(node, 10.0) == []               # it resumes and acknowledges everything
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=30) == 0
    assert _recorded_positions(os.path.join(tmp_path, "flush")) == [float(i) for i in range(20)]
    node.destroy_node()


def test_existing_bag_is_never_overwritten(procs, tmp_path):
    bag = tmp_path / "taken"
    bag.mkdir()
    (bag / "precious.txt").write_text("keep me")
    p = procs([RECORDER, "--ros-args", "-p", f"bag_root:={tmp_path}", "-p", "run_name:=taken"])
    assert p.wait(timeout=30) == 2
    assert b"already exists" in p.stdout.read()
    assert sorted(os.listdir(bag)) == ["precious.txt"] and (bag / "precious.txt").read_text() == "keep me"


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_unwritable_directory_is_a_clear_error(procs, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
    p = procs([RECORDER, "--ros-args", "-p", f"bag_root:={ro}", "-p", "run_name:=x"])
    assert p.wait(timeout=30) == 2
    assert b"not writable" in p.stdout.read()
    assert os.listdir(ro) == []


def test_missing_or_full_target_is_a_clear_error(tmp_path):
    from coop_recorder.bagio import BagWriter
    with pytest.raises(OSError, match="does not exist"):
        BagWriter(str(tmp_path / "nope" / "bag"))
    with pytest.raises(OSError, match="MB free"):
        BagWriter(str(tmp_path / "bag"), min_free_bytes=10**18)              # "full disk"
    assert os.listdir(tmp_path) == []


def test_unwritable_directory_check_in_process(tmp_path, monkeypatch):
    """The same check without relying on file modes (which root ignores)."""
    from coop_recorder import bagio
    monkeypatch.setattr(bagio.os, "access", lambda p, mode: False)
    with pytest.raises(PermissionError, match="not writable"):
        bagio.BagWriter(str(tmp_path / "bag"))
    assert os.listdir(tmp_path) == []


def test_killed_bag_still_loads_for_analysis(tmp_path):
    """A bag whose writer died (no summary, no metadata.yaml) still loads through the analysis path."""
    from coop_batch.batch import Scenario, run
    from coop_batch.batch_bag import write_bag
    from coop_analysis.metrics import load_bag
    _, _, rec = run(Scenario(law="annr", duration=3.0))                     # several 256 kB chunks
    bag = write_bag(rec, str(tmp_path / "b"))
    path = os.path.join(bag, "b_0.mcap")
    data = open(path, "rb").read()
    open(path, "wb").write(data[: int(len(data) * 0.5)])                    # chop the tail: no summary, no footer
    r = load_bag(bag)
    assert 0 < len(r.t) < 750 and r.t[0] == 0.0                             # the intact prefix is there
    assert np.array_equal(r.t, np.arange(len(r.t)) / 250.0)                 # contiguous, no garbage
    assert any("incomplete bag" in w for w in r.warnings)                   # and the summary says so


def test_reindex_makes_a_killed_bag_complete_for_every_reader(tmp_path):
    """`coop_bag reindex`, like `ros2 bag reindex`: rosbags' AnyReader cannot open a killed bag; after the
    reindex it can, with every intact message, and the damaged file is kept."""
    from rosbags.highlevel import AnyReader
    from pathlib import Path
    from coop_batch.batch import Scenario, run
    from coop_batch.batch_bag import write_bag
    from coop_recorder.bagio import is_complete, read_raw
    from coop_analysis.metrics import load_bag
    _, _, rec = run(Scenario(law="annr", duration=2.0))
    bag = write_bag(rec, str(tmp_path / "k"))
    path = os.path.join(bag, "k_0.mcap")
    data = open(path, "rb").read()
    open(path, "wb").write(data[: int(len(data) * 0.6)])
    os.remove(os.path.join(bag, "metadata.yaml"))                          # what a kill -9 leaves
    before = list(read_raw(bag))
    with pytest.raises(Exception):
        with AnyReader([Path(bag)]) as r:
            list(r.messages())
    out = subprocess.run([COOP_BAG, "reindex", bag], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and f"{len(before)} messages" in out.stdout, out.stdout + out.stderr
    assert is_complete(bag) and os.path.exists(path + ".damaged")
    with AnyReader([Path(bag)]) as r:
        n = sum(1 for _ in r.messages())
        assert n == len(before) == r.message_count
    assert [d for *_, d in read_raw(bag)] == [d for *_, d in before]        # the same bytes, in the same order
    # the cut fell inside one step's messages: that step is on some of the sim's topics and missing from the others,
    # and the summary says exactly which (at most one message of each of the 7 sim topics); the sim's 'finished'
    # run state was cut off with the tail, so the run did not finish; nothing else is wrong
    lost = _reported_equals_truth(bag, sim_topics=7)
    warnings = load_bag(bag).warnings
    assert lost < 7 and all(w.startswith(("the recorder lost", "steps missing per topic", "run did not finish: t = "))
                            for w in warnings)
    unfinished = [w for w in warnings if w.startswith("run did not finish: t = ")]
    assert len(warnings) == (2 if lost else 0) + 1 and len(unfinished) == 1, warnings
    assert "of 2 s (the sim's last status" in unfinished[0], warnings
    again = subprocess.run([COOP_BAG, "reindex", bag], capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and "nothing to reindex" in again.stderr


def _processes_with(text):
    """PIDs whose command line contains `text` (a /proc scan; no pgrep needed)."""
    out = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmd = open(f"/proc/{pid}/cmdline", "rb").read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmd and int(pid) != os.getpid():
            out.append(int(pid))
    return out


@pytest.mark.parametrize("sig,rc", [(signal.SIGTERM, 130), (signal.SIGKILL, -9)])
def test_graph_runner_interrupted_stops_every_node_and_keeps_the_bag(procs, tmp_path, sig, rc):
    import sys
    p = procs([sys.executable, "-m", "coop_bringup.graph", "--name", "intr", "--bag-root", str(tmp_path),
               "--duration", "60"])
    from coop_bringup.progress import latest
    watched = str(tmp_path / "intr.logs" / "progress.log")                   # the runner's /sim/progress samples
    end = time.time() + 60
    while time.time() < end and latest(watched) is None:
        time.sleep(0.2)
    assert latest(watched)["t"] >= 1.0                                       # the run is under way
    assert len(_processes_with(str(tmp_path))) >= 2                          # runner + recorder visible to the scan
    p.send_signal(sig)
    assert p.wait(timeout=30) == rc
    end = time.time() + 15                 # the nodes flush (<= 4 s) and the recorder drains (<= 2 s) first
    while time.time() < end and _processes_with(str(tmp_path)):
        time.sleep(0.2)
    assert _processes_with(str(tmp_path)) == []                              # nothing orphaned (recorder's bag_root)
    assert os.path.exists(tmp_path / "intr" / "metadata.yaml")              # the recorder finalised


def test_disk_full_mid_run_keeps_what_was_flushed(rclpy_ctx, tmp_path):
    """ENOSPC while recording: the recorder stops writing, says so, never raises into the executor, and
    every message flushed before the disk filled stays readable, in order and complete."""
    import errno
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from coop_recorder.bagio import read_raw
    from coop_recorder.recorder_node import RecorderNode
    from coop_common.runtime import make_executor
    from rclpy.serialization import deserialize_message

    class FullDisk:                          # the bag file, until the disk "fills up"
        def __init__(self, f):
            self.f, self.full = f, False

        def write(self, b):
            if self.full:
                raise OSError(errno.ENOSPC, "No space left on device")
            return self.f.write(b)

        def __getattr__(self, name):
            return getattr(self.f, name)

    topic = "/enospc/js"
    rec = RecorderNode(parameter_overrides=[
        Parameter("bag_root", value=str(tmp_path)), Parameter("run_name", value="full"),
        Parameter("topics", value=[f"{topic}|sensor_msgs/msg/JointState"]), Parameter("flush_period", value=0.1),
        Parameter("niceness", value=0)])
    disk = FullDisk(rec.bag.f)
    rec.bag.f = disk
    rec.bag.w._Writer__stream = disk
    feeder = rclpy_ctx.create_node("enospc_feeder")
    pub = feeder.create_publisher(JointState, topic, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    ex = make_executor()
    ex.add_node(rec)
    ex.add_node(feeder)
    try:
        assert spin_until(ex, lambda: pub.get_subscription_count() >= 1, 10.0)

        def send(lo, hi):
            for i in range(lo, hi):
                pub.publish(JointState(name=["a"], position=[float(i)]))

        send(0, 100)
        assert spin_until(ex, lambda: rec.bag.counts.get(topic, 0) == 100, 10.0)
        rec.flush()                                                 # 0..99 are on disk
        disk.full = True
        send(100, 150)
        assert spin_until(ex, lambda: rec.failed is not None, 10.0)  # the next flush hits ENOSPC
        assert rec.failed.errno == errno.ENOSPC
        send(150, 200)                                              # ignored now, without an exception
        for _ in range(20):
            ex.spin_once(timeout_sec=0.01)
        rec.finalize()                                              # cannot write the summary: logged, not raised
    finally:
        ex.shutdown()
        rec.destroy_node()
        feeder.destroy_node()
    got = [deserialize_message(data, JointState).position[0] for t, _, _, data in read_raw(str(tmp_path / "full"))]
    assert got == [float(i) for i in range(100)]


def test_telemetry_batches_are_expanded_at_their_publish_times_and_a_malformed_one_is_refused_whole(rclpy_ctx,
                                                                                                    tmp_path):
    import array
    from geometry_msgs.msg import PoseStamped
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message, serialize_message
    from coop_common import contract as C, qos
    from coop_common.runtime import make_executor
    from coop_msgs.msg import MessageBatch
    from coop_recorder.bagio import read_raw
    from coop_recorder.recorder_node import RecorderNode
    rec = RecorderNode(parameter_overrides=[
        Parameter("bag_root", value=str(tmp_path)), Parameter("run_name", value="batches"),
        Parameter("topics", value=[f"{C.OBJECT_POSE}|geometry_msgs/msg/PoseStamped"]), Parameter("niceness", value=0)])
    feeder = rclpy_ctx.create_node("batch_feeder")
    pub = feeder.create_publisher(MessageBatch, C.SIM_TELEMETRY, qos.STEP)
    ex = make_executor()
    ex.add_node(rec)
    ex.add_node(feeder)
    poses = [PoseStamped() for _ in range(3)]
    for k, m in enumerate(poses):
        m.header.stamp.nanosec, m.pose.position.x = 4_000_000 * k, 0.1 * k
    entries = [(C.OBJECT_POSE, serialize_message(m)) for m in poses] + [("/not/recorded", serialize_message(poses[0]))]
    data = b"".join(d for _, d in entries)
    offsets = [0]
    for _, d in entries:
        offsets.append(offsets[-1] + len(d))
    good = MessageBatch(topics=[t for t, _ in entries], offsets=offsets, publish_ns=[111, 222, 333, 444],
                        data=array.array("B", data))
    bad = MessageBatch(topics=[C.OBJECT_POSE, C.OBJECT_POSE], offsets=[0, 5, 3], publish_ns=[1, 2],
                       data=array.array("B", data[:3]))
    try:
        assert spin_until(ex, lambda: pub.get_subscription_count() >= 1, 10.0)
        pub.publish(bad)
        pub.publish(good)
        assert spin_until(ex, lambda: rec.batches.batches == 1 and rec.batches.bad == 1, 10.0)
        rec.finalize()
    finally:
        ex.shutdown()
        rec.destroy_node()
        feeder.destroy_node()
    got = [(t, log_ns, deserialize_message(d, PoseStamped)) for t, _, log_ns, d in read_raw(str(tmp_path / "batches"))]
    assert [(t, log_ns) for t, log_ns, _ in got] == [(C.OBJECT_POSE, 111), (C.OBJECT_POSE, 222), (C.OBJECT_POSE, 333)]
    assert [m for _, _, m in got] == poses and rec.unrecorded == 1


def _graph_with_a_frozen_recorder(rclpy, procs, tmp_path, name, *sim_args, mode="lockstep", freeze=2.0, hogs=0,
                                  rec_args=(), recorder_codes=(0,)):
    """Recorder, two controllers and a lockstep sim that waits for the recorder (extra_subscribers:=1), 6 s of sim
    time; the recorder is SIGSTOPped for 2 s once the run is under way (about 1400 steps at this host's lockstep
    speed: far beyond the writers' 100-sample histories). Returns the bag's per-topic counts, the sim's log and the
    recorder's."""
    for _ in range(hogs):                            # CPU-bound neighbours, killed with the rest at the end
        procs([sys.executable, "-c", "while 1: pass"])
    rec = procs([RECORDER, "--ros-args", "-p", f"bag_root:={tmp_path}", "-p", f"run_name:={name}", *rec_args])
    m = ("-p", f"mode:={mode}")
    ctrls = [procs([exe("coop_annr_controller", "controller"), "--ros-args", "-r", f"__ns:=/arm{a}", "--params-file",
                    cfg("coop_annr_controller", f"arm{a}.yaml"), "-p", "extra_subscribers:=1", *m]) for a in (1, 2)]
    sim = procs([exe("coop_plant_sim", "sim"), "--ros-args", "--params-file", cfg("coop_plant_sim", "circle.yaml"),
                 "-p", "duration:=6.0", "-p", "extra_subscribers:=1", *m, *sim_args])
    watch = ProgressWatch(rclpy)
    try:
        assert watch.until_t(1.0, 90.0, stop=lambda: sim.poll() is not None), sim.stdout.read()[-3000:]
    finally:
        watch.close()
    os.kill(rec.pid, signal.SIGSTOP)
    time.sleep(freeze)
    os.kill(rec.pid, signal.SIGCONT)
    assert wait_or_explain(sim, 120) == 0
    for p in (rec, *ctrls):                          # every node leaves with the sim (exit_with_sim)
        assert wait_or_explain(p, 60) in (recorder_codes if p is rec else (0,)), p.stdout.read()[-3000:]
    steps = {t: d for t, (_, d) in distinct_steps(os.path.join(tmp_path, name)).items()}
    return steps, sim.stdout.read().decode(errors="replace"), rec.stdout.read().decode(errors="replace")


def _recorder_says_lost(log) -> tuple:
    """(the sim messages the recorder said it never received, whether it saw the run's end) from its log."""
    said = re.search(r"the sim's messages this recorder never received: (\d+)", log)
    return (int(said.group(1)) if said else 0), "the sim says the run is over" in log


def test_a_recorder_frozen_for_2_s_in_lockstep_loses_nothing_the_sim_waits_for_it(rclpy_ctx, procs, tmp_path):
    """(the CPU-contention test): beside two CPU-bound processes, the lockstep sim never runs more
    than flow_window steps ahead of the recorder's progress, so a stalled recorder stalls the run instead of losing
    samples: every step 0..1500 on every per-step topic, /clock included."""
    steps, log, rec_log = _graph_with_a_frozen_recorder(rclpy_ctx, procs, tmp_path, "flow", hogs=2)
    for t in ("/sim/run", "/sim/run_state"):
        steps.pop(t)
    assert len(steps) == 14 and set(steps.values()) == {1501}, steps
    assert _recorder_says_lost(rec_log) == (0, True)
    # the sim stalled instead: it cannot finish while the recorder is stopped (at most flow_window steps ahead), so
    # its loop lasted at least the 2 s freeze less the time of those 50 steps (on a host too slow for that bound to
    # bite, the 1500 steps alone take longer). Whether flow control or the middleware's back-pressure stalled it
    # first depends on the host: the waits are reported, not asserted.
    done = re.search(r"done: 1500 steps in ([0-9.]+) s wall .* recorder waits=(\d+) \(([0-9.]+) s\)", log)
    assert done, log[-3000:]
    assert float(done.group(1)) >= 1.0, done.group(0)
    print(done.group(0))


@pytest.mark.wallclock
def test_without_flow_control_the_same_freeze_loses_samples(rclpy_ctx, procs, tmp_path):
    """The control for the test above: with flow_window:=0 the same 2 s freeze loses samples on the sim's topics
   , so the test above can fail."""
    # Without flow control a frozen recorder can also miss the end of the run: once in a clean-clone CI run
    # (2026-12-15) it received nothing after SIGCONT (the middleware's shared-memory delivery to a stopped reader)
    # and waited for the graph forever; here it gives up after 5 s of silence (exit 4, the bag finalised).
    steps, log, rec_log = _graph_with_a_frozen_recorder(rclpy_ctx, procs, tmp_path, "noflow", "-p", "flow_window:=0",
                                                        rec_args=(
        "-p", "graph_timeout:=5.0", "-p", "on_graph_lost:=exit"), recorder_codes=(0, 4))
    speed = re.search(r"\((\d+) steps/s\)", log)
    if steps["/sim/status"] == 1501 and speed and int(speed.group(1)) < 400:
        pytest.skip(f"host too slow ({speed.group(1)} steps/s): the 2 s freeze did not outrun the middleware's buffers, "
                    "so this control cannot show the loss here (it did at 500-700 steps/s)")
    done = re.search(r"done: .*", log)
    assert steps["/sim/status"] < 1501 and steps["/clock"] < 1501, (steps, done and done.group(0))
    bag = os.path.join(tmp_path, "noflow")
    truth = _reported_equals_truth(bag)
    said, saw_the_end = _recorder_says_lost(rec_log)
    print(f"the bag lacks {truth} of the sim's messages; the recorder counted {said} (saw the end: {saw_the_end})")
    # counted live, exactly: the gaps, and the tail once the sim named the last step; without that, the gaps only
    if saw_the_end:
        assert said == truth, (said, truth)
    else:
        assert said <= truth, (said, truth)
    if truth == 0:                                  # every gap was the end: the recorder missed the run's last states
        import json
        out = subprocess.run([COOP_BAG, "summary", bag, "--json"], capture_output=True, text=True, check=True)
        assert any(w.startswith("run did not finish") for w in json.loads(out.stdout)["warnings"]), out.stdout[-2000:]


def _shape(v):
    """The structure of a YAML value: mapping keys (recursively), list element shapes, scalar types."""
    if isinstance(v, dict):
        return {k: _shape(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_shape(v[0])] if v else []
    return "number" if isinstance(v, (int, float)) and not isinstance(v, bool) else type(v).__name__


def test_metadata_and_the_mcap_record_have_the_structure_rosbags_v9_writer_gives(e2e_bag, tmp_path):
    """metadata.yaml key for key as rosbags' Writer(version=9, MCAP) writes it (QoS profiles a list
    of mappings with enum names, RIHS01 type hashes), and the MCAP file carries the same metadata in a 'rosbag2'
    metadata record; rosbags, mcap_ros2 and the mcap reader read both bags."""
    from mcap.reader import make_reader
    from mcap_ros2.reader import read_ros2_messages
    from pathlib import Path
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from coop_recorder.bagio import mcap_path
    bag, _ = e2e_bag
    ts = get_typestore(Stores.ROS2_JAZZY)
    ref = tmp_path / "ref"
    inf = QosTime(9223372036, 854775807)
    qos = Qos(QosHistory.KEEP_LAST, 100, QosReliability.RELIABLE, QosDurability.VOLATILE, inf, inf,
              QosLiveliness.AUTOMATIC, inf, False)
    with Writer(ref, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        w.set_custom_data("run_id", "x")
        c = w.add_connection("/arm1/joint_states", "sensor_msgs/msg/JointState", typestore=ts, offered_qos_profiles=[qos])
        msg = ts.types["sensor_msgs/msg/JointState"]
        stamp = ts.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
        hdr = ts.types["std_msgs/msg/Header"](stamp=stamp, frame_id="")
        w.write(c, 1, ts.serialize_cdr(msg(header=hdr, name=["a"], position=np.zeros(1), velocity=np.zeros(1),
                                           effort=np.zeros(1)), "sensor_msgs/msg/JointState"))
    ours = yaml.safe_load(open(os.path.join(bag, "metadata.yaml")))
    theirs = yaml.safe_load(open(ref / "metadata.yaml"))
    a, b = _shape(ours)["rosbag2_bagfile_information"], _shape(theirs)["rosbag2_bagfile_information"]
    a["custom_data"] = b["custom_data"] = "mapping"                     # its keys are each writer's own
    assert a == b
    info = ours["rosbag2_bagfile_information"]
    js = next(t["topic_metadata"] for t in info["topics_with_message_count"] if t["topic_metadata"]["name"] ==
              "/arm1/joint_states")
    ref_js = theirs["rosbag2_bagfile_information"]["topics_with_message_count"][0]["topic_metadata"]
    assert js["type_description_hash"] == ref_js["type_description_hash"]            # rosidl's hash = rosbags' own
    q = js["offered_qos_profiles"][0]        # as discovered: DDS discovery carries no history, so (as rosbag2) unknown
    assert q["history"] in ("unknown", "keep_last") and q["reliability"] == "reliable" and q["durability"] == "volatile"
    latched = next(t["topic_metadata"] for t in info["topics_with_message_count"] if t["topic_metadata"]["name"] ==
                   "/sim/run")
    assert latched["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert all(t["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
               for t in info["topics_with_message_count"])
    for path in (mcap_path(bag), str(next(ref.glob("*.mcap")))):
        with open(path, "rb") as f:
            records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
        assert set(records) == {"rosbag2"} and "serialized_metadata" in records["rosbag2"]
        inner = yaml.safe_load(records["rosbag2"]["serialized_metadata"])
        assert inner["version"] == 9 and inner["message_count"] >= 1
        assert sum(1 for _ in read_ros2_messages(path)) == inner["message_count"]
    with AnyReader([Path(bag), ref]) as r:
        assert sum(1 for _ in r.messages()) == info["message_count"] + 1


def _reported_equals_truth(bag, sim_topics=8):
    """The summary's per-topic loss (sim topics and /clock: 8 topics for two arms; a batch bag has no /clock)
    equals what the bag really lacks; returns the loss."""
    import json
    out = subprocess.run([COOP_BAG, "summary", bag, "--json"], capture_output=True, text=True, check=True)
    tm = json.loads(out.stdout)["timing"]
    truth = {t: tm["sim_steps"] + 1 - d for t, (_, d) in distinct_steps(bag).items() if t in tm["lost_messages"]}
    assert len(truth) == sim_topics and tm["lost_messages"] == truth, (tm["lost_messages"], truth)
    assert set(tm["missing_steps"]) >= {t for t, n in truth.items() if n}          # every gap is named
    return sum(truth.values())


@pytest.mark.wallclock
def test_a_recorder_frozen_for_half_a_second_in_realtime_reports_exactly_the_gap_it_has(rclpy_ctx, procs, tmp_path):
    """Realtime cannot wait for the recorder: frozen for 0.5 s (125 steps) it must report exactly what the bag lacks.
    (Measured: it lacked nothing, the middleware buffered what the writers' 100-sample histories could not; frozen
    for 3 s the recorder missed the sim's latched 'finished' run state and waited: left open.)"""
    _, _, rec_log = _graph_with_a_frozen_recorder(rclpy_ctx, procs, tmp_path, "rt", mode="realtime", freeze=0.5)
    truth = _reported_equals_truth(os.path.join(tmp_path, "rt"))
    assert _recorder_says_lost(rec_log) == (truth, True)              # and counted live by the recorder, exactly


def test_the_run_check_by_cdr_bytes_keeps_ours_and_still_rejects_another_run(rclpy_ctx, tmp_path):
    """Once bound, a per-step message is accepted by its run id's CDR bytes without deserialising; a message of
    another run is still decoded, counted as foreign and not written (docs/architecture.md "Recorder capacity")."""
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message
    from coop_msgs.msg import ControllerStatus
    from coop_recorder import recorder_node
    from coop_recorder.bagio import read_raw
    node = recorder_node.RecorderNode(parameter_overrides=[Parameter("bag_root", value=str(tmp_path)),
                                                           Parameter("run_name", value="cdr")])
    ours, theirs = "a" * 32, "b" * 32
    raw = lambda rid, k: serialize_message(ControllerStatus(arm=1, run_id=rid, step=k))   # noqa: E731
    decoded, real = [], recorder_node.deserialize_message
    recorder_node.deserialize_message = lambda d, c: decoded.append(c) or real(d, c)
    try:
        node.on_msg("/arm1/status", raw(ours, 0))                   # binds (decoded once)
        assert node.run_cdr == b"\x21\0\0\0" + ours.encode() + b"\0"
        for k in range(1, 50):
            node.on_msg("/arm1/status", raw(ours, k))
        node.on_msg("/arm1/status", raw(theirs, 50))                # another run's: decoded and refused
    finally:
        recorder_node.deserialize_message = real
    assert len(decoded) == 2 and node.foreign == {"/arm1/status": 1}
    node.finalize()
    node.destroy_node()
    assert sum(1 for t, *_ in read_raw(str(tmp_path / "cdr")) if t == "/arm1/status") == 50


def test_the_recorders_health_report_warns_for_lost_and_other_runs_messages_and_errors_once_recording_stopped(
        tmp_path):
    from types import SimpleNamespace

    from coop_common import diagnostics as D
    from coop_recorder.health import RecorderHealth
    rec = SimpleNamespace(bag=SimpleNamespace(counts={"/sim/status": 3, "/arm1/status": 2}, dir=str(tmp_path)),
                          received=6, foreign={}, failed=None, lost=False, cursor=None,
                          batches=SimpleNamespace(batches=0, bad=0))
    never = {}
    rec.lost_sim_messages = lambda: dict(never)
    health = RecorderHealth(rec)
    (r,) = health.reports()
    v = dict(r.values)
    assert (r.name, r.level, r.message) == ("recorder: bag", D.OK, "recording")
    assert (v["received"], v["written"], v["topics"], v["every_topic_up_to_step"]) == ("6", "5", "2", "-1")
    rec.foreign = {"/sim/status": 4}
    (r,) = health.reports()
    assert r.level == D.WARN and r.message == "4 other run messages since the last report (not written)"
    assert health.reports()[0].level == D.OK
    rec.batches.bad = 2
    (r,) = health.reports()
    assert r.level == D.WARN and r.message == "2 malformed batches since the last report (not written)"
    assert dict(r.values)["malformed_batches"] == "2" and health.reports()[0].level == D.OK
    never.update({"/sim/status": 3, "/arm1/joint_states": 2})      # states that skipped steps on their way here
    (r,) = health.reports()
    assert r.level == D.WARN
    assert r.message == "5 sim messages never received since the last report (the bag lacks those steps)"
    assert dict(r.values)["sim_messages_never_received"] == "5" and health.reports()[0].level == D.OK
    rec.failed = OSError(28, "No space left on device")
    (r,) = health.reports()
    assert r.level == D.ERROR and r.message.startswith("recording stopped")


def test_custom_data_values_are_text_or_json():
    """rosbag2's custom_data is a string map: text is stored as it is, every other value as JSON, never a repr."""
    from coop_recorder.bagio import custom_value
    assert custom_value("run 1") == "run 1"
    assert custom_value(False) == "false"
    counts = {"/arm2/estimate": 2, "/arm1/effort_command": 1}
    assert custom_value(counts) == '{"/arm1/effort_command": 1, "/arm2/estimate": 2}'
