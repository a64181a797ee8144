"""params.py on a real rclpy node: descriptors, start-up validation, read-only and run-time changes."""
import pytest
from rclpy.parameter import Parameter

from coop_common.params import declare, watch
from coop_common.spec import ParameterError, Spec

SPECS = [Spec("rate", 250.0, "control rate", "Hz", lo=0.0, lo_open=True, hi=1000.0),
         Spec("law", "annr", "law", choices=("annr", "pid")),
         Spec("gains.K_P", [1.0, 2.0, 3.0], "gain", lo=0.0),
         Spec("period", 3, "watchdog periods", lo=1, hi=100, read_only=False),
         Spec("peers", [2], "peers", length=-1, elem="int")]


def _node(rclpy, **overrides):
    return rclpy.create_node("p", parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


def test_declare_reads_validated_values_and_describes_them(rclpy_ctx):
    n = _node(rclpy_ctx, rate=500, **{"gains.K_P": [4, 5, 6]})
    v = declare(n, SPECS)
    assert v == {"rate": 500.0, "law": "annr", "gains.K_P": (4.0, 5.0, 6.0), "period": 3, "peers": (2,)}
    d = n.describe_parameter("rate")
    assert d.read_only and d.description == "control rate [Hz]" and d.floating_point_range[0].to_value == 1000.0
    assert "> 0" in d.additional_constraints
    assert n.describe_parameter("period").integer_range[0].from_value == 1
    n.destroy_node()


@pytest.mark.parametrize("bad,match", [(dict(rate=-5.0), "rate"), (dict(rate=-1), "> 0"), (dict(rate="fast"), "rate"),
                                       (dict(law="lqr"), "one of"), ({"gains.K_P": [1.0, 2.0]}, "needs 3"),
                                       (dict(period=0), "period")])
def test_bad_start_values_are_one_clear_error(rclpy_ctx, bad, match):
    n = _node(rclpy_ctx, **bad)
    with pytest.raises(ParameterError, match=match):
        declare(n, SPECS)
    n.destroy_node()


def test_read_only_is_refused_and_a_dynamic_change_is_checked_then_applied(rclpy_ctx):
    n = _node(rclpy_ctx)
    declare(n, SPECS)
    applied = []
    watch(n, SPECS, lambda name, value: applied.append((name, value)))
    r = n.set_parameters([Parameter("law", value="pid")])[0]
    assert not r.successful and "read-only" in r.reason and n.get_parameter("law").value == "annr"
    r = n.set_parameters([Parameter("period", value=0)])[0]
    assert not r.successful and "period" in r.reason and applied == []
    r = n.set_parameters([Parameter("period", value=7)])[0]
    assert r.successful and applied == [("period", 7)] and n.get_parameter("period").value == 7
    n.destroy_node()


def test_the_command_line_values_are_read_per_node_as_rcl_reads_them():
    from coop_common.rosargs import command_line_values
    argv = ["prog", "-p", "x:=1", "--ros-args", "-p", "rate:=fast", "--param", "peers:=[a, b]", "-p", "sim:ratee:=5",
            "-p", "other:rate:=1.0", "-r", "__ns:=/arm1", "--", "-p", "late:=2"]
    assert command_line_values(argv, "sim") == {"rate": "fast", "peers": ["a", "b"], "ratee": 5}
    assert command_line_values(argv, "other") == {"rate": 1.0, "peers": ["a", "b"]}


def test_the_whole_command_line_gives_the_params_files_in_order_and_the_p_arguments_last(tmp_path):
    from coop_common.rosargs import argv_values
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("/**:\n  ros__parameters:\n    realtime_priority: 10\n    rate: 250.0\n")
    b.write_text("controller:\n  ros__parameters:\n    realtime_priority: 20\n")
    argv = ["prog", "--ros-args", "-p", "realtime_priority:=50", "--params-file", str(a), "--params-file", str(b)]
    assert argv_values(argv, "controller") == {"realtime_priority": 50, "rate": 250.0}     # -p wins over the files
    assert argv_values(argv[:2] + argv[4:], "controller") == {"realtime_priority": 20, "rate": 250.0}  # file order
