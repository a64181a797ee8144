"""graph.py: settings that must agree across nodes are checked before anything starts, and a JSON
trajectory reaches every node as nested parameters with the sim started where the trajectory starts."""
import json
import os

import pytest

from coop_bringup import graph
from coop_annr_controller import trajectory as tr

SINE = {"type": "sinusoid", "offset": [0.0, 0.7, 0.0], "amplitude": [0.1, 0.0, 0.0], "frequency": [1.0, 0.0, 0.0]}


def _ctrl(**p):
    return {"rate": 250.0, **{k: v for k, v in tr.to_params("circle").items()}, **p}


def test_a_node_s_values_are_its_files_then_its_params_then_the_caller_s_and_its_argv_says_the_same(tmp_path):
    from coop_common.rosargs import command_line_values, params_file_values
    f = tmp_path / "a.yaml"
    f.write_text("/**:\n  ros__parameters:\n    rate: 100.0\n    trajectory:\n      type: straight\n    gains:\n"
                 "      K_P: [1.0, 2.0, 3.0]\n")
    node = graph.NodeArgs("coop_annr_controller", "controller", "controller", namespace="/arm2", files=[str(f)],
                          params={"rate": 250.0, "trajectory.offset": [0.0, 0.7, 0.0], "exit_with_sim": False,
                                  "checkpoint_file": "/tmp/a:b.npz"},
                          extra=["-p", "gains.K_P:=[4.0, 5.0, 6.0]", "-p", "plant_sim:rate:=9.0"])
    want = {"rate": 250.0, "trajectory.type": "straight", "gains.K_P": [4.0, 5.0, 6.0],
            "trajectory.offset": [0.0, 0.7, 0.0], "exit_with_sim": False, "checkpoint_file": "/tmp/a:b.npz"}
    assert node.values() == want                     # the other node's `plant_sim:rate` is not this node's
    argv = node.argv()
    assert argv[0].endswith("lib/coop_annr_controller/controller") and argv[1:4] == ["--ros-args", "-r", "__ns:=/arm2"]
    files = {argv[i + 1] for i, a in enumerate(argv) if a == "--params-file"}
    read = {}
    for path in files:
        read.update(params_file_values(path))
    read.update(command_line_values(argv, "controller"))
    assert read == want                              # what the node will read from its command line


def test_a_consistent_graph_passes_and_the_same_graph_a_millimetre_off_does_not():
    """Integers for floats and a start pose equal to round-off pass; the boundary is real: 1 mm off is refused."""
    ctrls = {"a": _ctrl(), "b": _ctrl(rate=250)}
    assert graph.check_consistency({"rate": 250, "initial_pose": [0.2 + 1e-12, 0.8, 0.0]}, ctrls) is None
    with pytest.raises(graph.GraphConfigError, match="initial_pose"):
        graph.check_consistency({"rate": 250.0, "initial_pose": [0.201, 0.8, 0.0]}, ctrls)


@pytest.mark.parametrize("sim,ctrls,match", [
    ({"rate": 500.0, "initial_pose": [0.2, 0.8, 0.0]}, {"a": _ctrl(), "b": _ctrl()}, "rate"),
    ({"rate": 250.0, "initial_pose": [0.2, 0.8, 0.0]}, {"a": _ctrl(), "b": _ctrl(**{"trajectory.type": "straight"})},
     "trajectory"),
    ({"rate": 250.0, "initial_pose": [0.2, 0.8, 0.0]}, {"a": _ctrl(**tr.to_params(SINE)), "b": _ctrl(**tr.to_params(SINE))},
     "initial_pose"),
])
def test_inconsistent_graphs_are_refused(sim, ctrls, match):
    with pytest.raises(graph.GraphConfigError, match=match):
        graph.check_consistency(sim, ctrls)


def test_cli_refuses_bad_json_and_inconsistent_settings(capsys):
    with pytest.raises(SystemExit) as exit_:
        graph.main(["--trajectory", "{not json", "--duration", "0.1"])
    assert exit_.value.code == 2 and "invalid JSON" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        graph.main(["--trajectory", json.dumps({"type": "spiral"}), "--duration", "0.1"])
    assert exit_.value.code == 2 and "unknown trajectory type 'spiral'" in capsys.readouterr().err


def test_a_realtime_graph_is_pinned_by_default_and_a_lockstep_one_is_not():
    ctrls = ["controller_arm1", "controller_arm2"]
    pinned = {"sim": [0], "controller_arm1": [1], "controller_arm2": [1]}
    assert graph.cpu_plan("realtime", None, ctrls, {0, 1}) == pinned
    assert graph.cpu_plan("lockstep", None, ctrls, {0, 1}) == {}
    assert graph.cpu_plan("realtime", False, ctrls, {0, 1}) == {}             # --no-pin
    assert graph.cpu_plan("lockstep", True, ctrls, {2, 3}) == {"sim": [2], "controller_arm1": [3],
                                                                "controller_arm2": [3]}
    assert graph.cpu_plan("realtime", None, ctrls, {0}) == {}                  # one CPU: nothing to separate


def test_json_trajectory_runs_the_graph_from_its_start_and_pin_places_the_nodes(tmp_path):
    bag, codes, _ = graph.run(trajectory=SINE, duration=0.2, name="sine", bag_root=str(tmp_path), timeout=120,
                              progress=False, pin=True)
    assert codes == {"sim": 0, "recorder": 0, "controller_arm1": 0, "controller_arm2": 0, "progress": 0}, codes
    assert "initial pose=[0.0, 0.7, 0.0]" in open(f"{bag}.logs/sim.log").read()
    cpus = sorted(os.sched_getaffinity(0))                 # --pin: the sim alone on one CPU, the controllers elsewhere
    if len(cpus) >= 2:
        for node, cpu in (("sim", cpus[0]), ("controller_arm1", cpus[1]), ("controller_arm2", cpus[1])):
            assert f"cpu_affinity: every thread on CPUs [{cpu}]" in open(f"{bag}.logs/{node}.log").read(), node
    from coop_analysis.metrics import load_bag
    run = load_bag(bag)
    assert len(run.t) == 51 and abs(run.xd[10, 0] - 0.1 * __import__("math").sin(10 * 0.004)) < 1e-12
    assert abs(run.pose[-1] - run.xd[-1]).max() < 0.02                                # it tracks the sinusoid


@pytest.mark.parametrize("args,needle", [
    (["--rate", "-250"], "rate"), (["--rate", "0"], "rate"), (["--duration", "nan"], "duration"),
    (["--duration", "1e308"], "duration"), (["--duration", "0"], "duration"), (["--variant", "bogus"], "variants"),
    (["--realtime-priority", "200"], "realtime_priority"), (["--name", "../escaped"], "bag name"),
    (["--name", "/abs/olute"], "bag name"), (["--telemetry-batch", "0"], "telemetry_batch"),
    (["--telemetry-batch", "50"], "must stay below flow_window 50 in lockstep"),
])
def test_bad_arguments_are_refused_in_one_line_before_any_process_starts(tmp_path, capsys, args, needle):
    assert graph.main([*args, "--bag-root", str(tmp_path / "bags")]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("[graph] refused: ") and needle in err[0], err
    assert not (tmp_path / "bags").exists()                     # nothing was started, nothing written


def test_a_bag_without_a_run_says_so_in_one_line_with_the_sim_s_exit_code(tmp_path, capsys, monkeypatch):
    """A sim that refused its parameters after it started leaves the recorder's bag empty: the runner names it
    and passes on the sim's code instead of failing in the summary."""
    from coop_recorder.bagio import BagWriter
    bag = tmp_path / "bags" / "empty"
    bag.parent.mkdir()
    BagWriter(str(bag)).close()
    codes = {"sim": 2, "controller_arm1": 0, "controller_arm2": 0, "progress": 0, "recorder": 0}
    monkeypatch.setattr(graph, "run", lambda *a, **k: (str(bag), codes, 1.0))
    assert graph.main(["--bag-root", str(tmp_path / "bags"), "--name", "empty"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("[graph] the bag holds no run (") and "empty.logs" in err[0], err


def test_a_bag_root_that_is_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "f").write_text("")
    assert graph.main(["--bag-root", str(tmp_path / "f")]) == 2
    assert "is not a directory" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["n", "Y", "on", "null", "a:b", "st"])
def test_a_string_parameter_that_rcl_would_read_as_another_type_is_quoted(name):
    """`graph --name n` once gave the recorder run_name False: rcl's parser reads y/n as booleans, PyYAML does not."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(args=["--ros-args", "-p", f"run_name:={graph._yaml_value(name)}"], context=ctx)
    try:
        node = rclpy.create_node("probe", context=ctx, automatically_declare_parameters_from_overrides=True)
        assert node.get_parameter("run_name").value == name
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
