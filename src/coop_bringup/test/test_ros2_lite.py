"""ros2_lite.py's layout helpers, without a graph: what `ros2 topic echo`, `ros2 topic hz`, `ros2 param get` and
`ros2 param describe` print."""
import os

import yaml
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterValue
from sensor_msgs.msg import JointState

from coop_bringup.ros2_lite import Rate, describe_text, message_yaml, value_text


def test_echo_prints_nested_fields_in_order_and_arrays_as_lists():
    m = JointState(name=["arm1_joint1", "arm1_joint2"], position=[0.5, -0.25])
    m.header.stamp.sec, m.header.frame_id = 3, "plane"
    text = message_yaml(m)
    assert text.splitlines()[:4] == ["header:", "  stamp:", "    sec: 3", "    nanosec: 0"]
    assert yaml.safe_load(text) == {"header": {"stamp": {"sec": 3, "nanosec": 0}, "frame_id": "plane"},
                                    "name": ["arm1_joint1", "arm1_joint2"], "position": [0.5, -0.25],
                                    "velocity": [], "effort": []}


def test_hz_reports_the_rate_and_spread_of_the_window():
    r = Rate(window=3)
    assert r.text() is None
    for t in (0.0, 0.004, 0.008, 0.012, 0.020):
        r.tick(t)
    assert r.text() == "average rate: 187.500\n\tmin: 0.004s max: 0.008s std dev: 0.00189s window: 3"


def test_param_get_and_describe_print_as_ros2cli_does():
    assert value_text(ParameterValue(type=4, string_value="annr")) == "String value is: annr"
    assert value_text(ParameterValue(type=3, double_value=250.0)) == "Double value is: 250.0"
    assert value_text(ParameterValue(type=8, double_array_value=[8000.0, 3000.0])) == \
        "Double values are: [8000.0, 3000.0]"
    assert value_text(ParameterValue(type=0)) == "Parameter not set."
    d = ParameterDescriptor(name="rate", type=3, description="control rate [Hz]", read_only=True,
                            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=10000.0)])
    assert describe_text(d) == ("Parameter name: rate\n  Type: double\n  Description: control rate [Hz]\n"
                                "  Constraints:\n    Read only: true\n    Min value: 0.0\n    Max value: 10000.0")


RUNS = 10


def test_ctrl_c_ends_hz_with_0_even_when_it_lands_in_a_callback(rclpy_ctx):
    """`ros2 topic hz` on a fast topic spends much of its time in subscription callbacks called from C++; a Ctrl-C
    there must still end it with 0 and no traceback (a KeyboardInterrupt raised inside such a call came out of
    pybind11 as "Unable to convert call argument '0' to Python object", exit 1, in about 1 of 10 runs here)."""
    import signal
    import subprocess
    import sys
    import time
    from coop_msgs.msg import SimStatus                # many fields: its conversion to Python takes a while
    node = rclpy_ctx.create_node("lite_fast_publisher")
    pub = node.create_publisher(SimStatus, "/lite/fast", 10)
    msg = SimStatus(run_id="0" * 32)

    def publish():
        for _ in range(200):
            pub.publish(msg)

    argv = [sys.executable, "-m", "coop_bringup.ros2_lite", "topic", "hz", "/lite/fast"]
    hz = [subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT) for _ in range(RUNS)]
    outs = [b""] * RUNS
    try:
        for p in hz:
            os.set_blocking(p.stdout.fileno(), False)
        end = time.monotonic() + 60
        while not all(b"average rate:" in out for out in outs) and time.monotonic() < end:
            publish()
            outs = [out + (p.stdout.read() or b"") for p, out in zip(hz, outs)]
        for p in hz:                                  # one at a time, each while the topic is busy
            p.send_signal(signal.SIGINT)
            publish()
        while any(p.poll() is None for p in hz) and time.monotonic() < end:
            publish()
        for p in hz:
            os.set_blocking(p.stdout.fileno(), True)
        runs = [(p.wait(timeout=30), out + p.stdout.read()) for p, out in zip(hz, outs)]
    finally:
        for p in hz:
            p.kill()
        node.destroy_node()
    assert all(b"average rate:" in out for _, out in runs), runs
    assert [(code, b"Traceback" in out) for code, out in runs] == [(0, False)] * RUNS, runs
