"""ros2_lite.py's layout helpers, without a graph: what `ros2 topic echo`, `ros2 topic hz`, `ros2 param get` and
`ros2 param describe` print."""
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
