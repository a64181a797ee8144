"""Fast DDS's XML thread settings for a real-time node: the profile keeps the base's settings and the user's explicit
choices, and a real participant created with it has its receive threads at FIFO P - 1 and its event and
asynchronous-writer threads under normal scheduling, before anything places a thread by name; it still talks to a
participant with Fast DDS's default transports. The project's profile uses no shared memory."""
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from coop_common import ddsthreads, rtsched

Q = "{" + ddsthreads.NS + "}"
BASE = os.path.join(os.path.dirname(__file__), os.pardir, "config", "fastdds.xml")


def _threads_of(text):
    rtps = ET.fromstring(text).find(f"{Q}participant[@is_default_profile='true']/{Q}rtps")
    return {el.tag[len(Q):]: (int(el.find(f"{Q}scheduling_policy").text), int(el.find(f"{Q}priority").text))
            for el in rtps if el.find(f"{Q}scheduling_policy") is not None}


def _transports_of(text):
    root = ET.fromstring(text)
    rtps = root.find(f"{Q}participant[@is_default_profile='true']/{Q}rtps")
    used = [t.text for t in rtps.findall(f"{Q}userTransports/{Q}transport_id")]
    out = {}
    for d in root.findall(f"{Q}transport_descriptors/{Q}transport_descriptor"):
        th = d.find(f"{Q}default_reception_threads")
        out[d.find(f"{Q}transport_id").text] = (d.find(f"{Q}type").text, int(th.find(f"{Q}scheduling_policy").text),
                                                  int(th.find(f"{Q}priority").text))
    builtin = rtps.find(f"{Q}useBuiltinTransports")
    return used, out, None if builtin is None else builtin.text


def test_the_base_profile_keeps_its_settings_and_gains_the_thread_layout():
    base = open(BASE).read()
    text = ddsthreads.with_threads(base, 50)
    assert _threads_of(text) == {"timed_events_thread": (0, 0), "builtin_controllers_sender_thread": (0, 0),
                                 "discovery_server_thread": (0, 0), "security_log_thread": (0, 0)}
    # the base's own UDPv4 descriptor gets the receive threads; no transport is added, whatever the environment says
    assert _transports_of(text) == (["coop_udp"], {"coop_udp": ("UDPv4", 1, 49)}, "false")
    assert _transports_of(ddsthreads.with_threads(base, 50, "DEFAULT")) == _transports_of(text)
    root = ET.fromstring(text)
    assert root.find(f".//{Q}leaseDuration/{Q}sec").text == "5"                  # the base's settings are kept
    assert root.find(f".//{Q}publisher/{Q}times/{Q}heartbeatPeriod/{Q}nanosec").text == "100000000"


def test_a_base_without_transports_gets_the_builtin_ones_as_descriptors():
    empty = f'<profiles xmlns="{ddsthreads.NS}"/>'
    assert _transports_of(ddsthreads.with_threads(empty, 50)) == (
        ["coop_udp", "coop_shm"], {"coop_udp": ("UDPv4", 1, 49), "coop_shm": ("SHM", 1, 49)}, "false")
    # FASTDDS_BUILTIN_TRANSPORTS=UDPv4 (no shared memory): so are the descriptors
    assert _transports_of(ddsthreads.with_threads(empty, 50, "UDPv4"))[:2] == (["coop_udp"],
                                                                              {"coop_udp": ("UDPv4", 1, 49)})


def test_an_explicit_choice_of_the_user_wins_and_no_profile_gets_a_default_participant():
    user = (f'<profiles xmlns="{ddsthreads.NS}"><participant profile_name="mine" is_default_profile="true"><rtps>'
            "<timed_events_thread><scheduling_policy>1</scheduling_policy><priority>7</priority></timed_events_thread>"
            "<useBuiltinTransports>true</useBuiltinTransports></rtps></participant></profiles>")
    text = ddsthreads.with_threads(user, 50)
    assert _threads_of(text)["timed_events_thread"] == (1, 7)                    # the user's thread setting
    assert _transports_of(text) == ([], {}, "true")                               # the user's transports
    own = (f'<profiles xmlns="{ddsthreads.NS}"><transport_descriptors>'
           "<transport_descriptor><transport_id>a</transport_id><type>UDPv4</type><default_reception_threads>"
           "<scheduling_policy>1</scheduling_policy><priority>3</priority></default_reception_threads>"
           "</transport_descriptor><transport_descriptor><transport_id>b</transport_id><type>SHM</type>"
           "</transport_descriptor></transport_descriptors><participant profile_name=\"mine\" is_default_profile=\"true\">"
           "<rtps><userTransports><transport_id>a</transport_id><transport_id>b</transport_id></userTransports>"
           "<useBuiltinTransports>false</useBuiltinTransports></rtps></participant></profiles>")
    assert _transports_of(ddsthreads.with_threads(own, 50)) == (["a", "b"], {"a": ("UDPv4", 1, 3),
                                                                             "b": ("SHM", 1, 49)}, "false")
    assert _transports_of(ddsthreads.with_threads(None, 20))[1]["coop_shm"] == ("SHM", 1, 19)
    assert _transports_of(ddsthreads.with_threads(None, 20, "LARGE_DATA")) == ([], {}, None)   # not ours to map


def test_nothing_is_set_without_room_below_the_loop_and_a_bad_base_is_refused():
    assert ddsthreads.settings(0) == {} and ddsthreads.settings(1) == {}
    env = {"FASTRTPS_DEFAULT_PROFILES_FILE": BASE}
    assert ddsthreads.install(1, env) is None and env == {"FASTRTPS_DEFAULT_PROFILES_FILE": BASE}
    with pytest.raises(ValueError, match="not XML"):
        ddsthreads.with_threads("<profiles", 50)
    with pytest.raises(ValueError, match="no <profiles>"):
        ddsthreads.with_threads("<html/>", 50)


PROBE = """
import json, os, sys
from coop_common import ddsthreads, rtsched
path = ddsthreads.install(50)
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("probe")
node.create_subscription(String, "chatter", lambda m: None, 10)
node.create_publisher(String, "chatter", 10)
out = {}
for tid, name in rtsched.threads().items():
    out[name] = [os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority]
got = []
node.create_subscription(String, "coop_ddsthreads_talk", got.append, 10)
import time
end = time.monotonic() + 30
while not got and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.1)
out["heard"] = [len(got), 0]
print(json.dumps(out))
node.destroy_node()
rclpy.try_shutdown()
os.unlink(path)
"""


TALKER = """
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("talker")
pub = node.create_publisher(String, "coop_ddsthreads_talk", 10)
node.create_timer(0.1, lambda: pub.publish(String(data="hi")))
rclpy.spin(node)
"""


@pytest.mark.skipif(not rtsched.fifo_permitted(50), reason="SCHED_FIFO 50 not permitted here")
def test_a_real_participant_creates_its_threads_with_the_layout_and_hears_a_builtin_one():
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=os.path.abspath(BASE))
    builtin = {k: v for k, v in os.environ.items() if k not in ddsthreads.ENV_VARS + ("FASTDDS_BUILTIN_TRANSPORTS",)}
    talker = subprocess.Popen([sys.executable, "-c", TALKER], env=builtin, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        r = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120, env=env)
    finally:
        talker.kill()
        talker.wait()
    assert r.returncode == 0, r.stderr
    threads = json.loads(r.stdout.strip().splitlines()[-1])
    assert threads.pop("heard")[0] >= 1                       # the profile's UDPv4 talks to Fast DDS's defaults
    receive = {n: v for n, v in threads.items() if rtsched.is_receive_thread(n)}
    assert receive and all(v == [os.SCHED_FIFO, 49] for v in receive.values()), threads
    others = {n: v for n, v in threads.items() if n.startswith(("dds.ev", "dds.asyn"))}
    assert others and all(v == [os.SCHED_OTHER, 0] for v in others.values()), threads
    assert all(v[0] == os.SCHED_OTHER for n, v in threads.items() if n not in receive), threads   # loop: not yet


MAPS = """
import json, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("maps")
pub = node.create_publisher(String, "coop_ddsthreads_maps", 10)
node.create_subscription(String, "coop_ddsthreads_maps", lambda m: None, 10)
for _ in range(5):
    pub.publish(String(data="x"))
    rclpy.spin_once(node, timeout_sec=0.1)
print(json.dumps(sorted({line.split()[-1] for line in open("/proc/self/maps") if "/dev/shm/fastrtps" in line})))
"""


def _shm_mapped(env):
    r = subprocess.run([sys.executable, "-c", MAPS], capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_participant_with_the_profile_uses_no_shared_memory_and_one_without_it_does():
    """The profile's transports hold in a real participant: Fast DDS's own defaults map /dev/shm segments (its
    shared-memory ports), and so does the profile under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (rmw_fastrtps adds
    shared memory then); the profile under the range local_discovery_range picks for it maps none, so a process
    restarted after a SIGKILL cannot reuse a dead one's port."""
    builtin = {k: v for k, v in os.environ.items() if k not in ddsthreads.ENV_VARS + ("FASTDDS_BUILTIN_TRANSPORTS",)}
    ours = dict(builtin, FASTRTPS_DEFAULT_PROFILES_FILE=os.path.abspath(BASE))
    assert any("fastrtps" in m for m in _shm_mapped(dict(builtin, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")))
    assert any("fastrtps" in m for m in _shm_mapped(dict(ours, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")))
    assert _shm_mapped(dict(ours, ROS_AUTOMATIC_DISCOVERY_RANGE=ddsthreads.local_discovery_range(ours))) == []


def test_the_discovery_range_is_the_profiles_own_only_for_a_profile_on_the_loopback_alone(tmp_path):
    ours = {"FASTRTPS_DEFAULT_PROFILES_FILE": os.path.abspath(BASE)}
    assert ddsthreads.local_discovery_range(ours) == "SYSTEM_DEFAULT"
    network = os.path.join(os.path.dirname(BASE), "fastdds_network.xml")        # UDPv4 on every interface
    assert ddsthreads.local_discovery_range({"FASTDDS_DEFAULT_PROFILES_FILE": network}) == "LOCALHOST"
    assert ddsthreads.local_discovery_range({}) == "LOCALHOST"
    assert ddsthreads.local_discovery_range({"FASTRTPS_DEFAULT_PROFILES_FILE": str(tmp_path / "none.xml")}) == "LOCALHOST"
    realtime = dict(ours)                                 # a real-time node's own profile, derived from ours
    path = ddsthreads.install(50, realtime)
    try:
        assert ddsthreads.local_discovery_range(realtime) == "SYSTEM_DEFAULT"
    finally:
        os.unlink(path)
    mixed = tmp_path / "mixed.xml"                        # the loopback UDPv4 and shared memory as well
    text = open(BASE).read().replace("<transport_id>coop_udp</transport_id>\n      </userTransports>",
                                     "<transport_id>coop_udp</transport_id><transport_id>shm</transport_id>"
                                     "</userTransports>")
    mixed.write_text(text.replace("</transport_descriptors>", "<transport_descriptor><transport_id>shm</transport_id>"
                                  "<type>SHM</type></transport_descriptor></transport_descriptors>"))
    assert text != open(BASE).read()
    assert ddsthreads.local_discovery_range({"FASTRTPS_DEFAULT_PROFILES_FILE": str(mixed)}) == "LOCALHOST"
