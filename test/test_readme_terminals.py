"""The README's four-terminal block, run as written: each `ros2 run` line in its own shell after
`source scripts/env.sh` (the `ros2` shim on a wheels install, the real CLI on /opt/ros/jazzy), in the README's
order; every node must exit by itself once the sim has finished, and the bag must be complete."""
import os
import re
import shutil
import signal
import subprocess
import time
import uuid

import pytest
import yaml

from graphutil import distinct_steps

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def readme_block():
    text = open(os.path.join(ROOT, "README.md")).read()
    section = text.split("## Running the nodes in separate terminals", 1)[1]
    block = section.split("```bash", 1)[1].split("```", 1)[0]
    return [ln.strip() for ln in block.replace("\\\n", " ").splitlines() if ln.strip() and not ln.startswith("#")]


def shell(procs, line):
    return procs(["bash", "-c", f"source scripts/env.sh && {line}"], cwd=ROOT)


def test_the_four_terminal_block_runs_as_written_and_every_node_exits_by_itself(procs):
    lines = readme_block()
    nodes = [ln for ln in lines if ln.startswith("ros2 run")]
    after = [ln for ln in lines if not ln.startswith("ros2 run")]
    assert [n.split()[3] for n in nodes] == ["recorder", "controller", "controller", "sim"], nodes
    name = f"readme_{uuid.uuid4().hex[:8]}"                   # the block's my_run, made unique for this test
    bag = os.path.join(ROOT, "bags", name)
    started = []
    try:
        for ln in nodes:
            started.append(shell(procs, re.sub(r"\bmy_run\b", name, ln)))
            time.sleep(0.5)
        end = time.monotonic() + 120
        while time.monotonic() < end and any(p.poll() is None for p in started):
            time.sleep(0.2)
        outs = [p.stdout.read().decode(errors="replace") + ("" if p.poll() is not None else "(still running)")
                for p in started]
        assert [p.poll() for p in started] == [0, 0, 0, 0], "\n\n".join(o[-1500:] for o in outs)
        assert "the sim says" in outs[0] and all("the sim says run" in o for o in outs[1:3])   # they left by themselves
        meta = yaml.safe_load(open(os.path.join(bag, "metadata.yaml")))["rosbag2_bagfile_information"]
        counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
        latched = {t: counts.pop(t) for t in ("/sim/run", "/sim/run_state")}
        assert latched == {"/sim/run": 1, "/sim/run_state": 2}               # the start and the finish
        # 15 s at 250 Hz: steps 0..3750 on each, none lost: the lockstep sim waits for the recorder;
        # a re-sent state (nobody answered it within resend_period, on a loaded host) is one more message of a step
        steps = {t: d for t, (_, d) in distinct_steps(bag).items() if t in counts}
        assert set(steps.values()) == {3751}, (steps, counts)
        for ln in after:                                                    # ros2 bag info, coop_bag summary
            r = subprocess.run(["bash", "-c", f"source scripts/env.sh && {re.sub(r'my_run', name, ln)}"], cwd=ROOT,
                               capture_output=True, text=True, timeout=120)
            assert r.returncode == 0, r.stderr
            if ln.startswith("ros2 bag info"):
                assert "Topic information: 23 topics" in r.stdout and f"Messages:          {sum(counts.values()) + 3}" \
                    in r.stdout, r.stdout
    finally:
        shutil.rmtree(bag, ignore_errors=True)                  # the procs fixture kills what is still running


def ros2(line, timeout=120):
    return subprocess.run(["bash", "-c", f"source scripts/env.sh && ros2 {line}"], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def test_ros2_topic_and_param_work_on_a_running_graph(procs):
    """What a user reaches for first, as typed: `ros2 topic echo/list/info/hz` and `ros2 param list/get/set/describe`
    (the shim on a wheels install, the real ros2cli on /opt/ros/jazzy)."""
    from graphutil import cfg, exe, wait_or_explain
    ctrl = [procs([exe("coop_annr_controller", "controller"), "--ros-args", "-r", f"__ns:=/arm{a}", "--params-file",
                   cfg("coop_annr_controller", f"arm{a}.yaml")]) for a in (1, 2)]
    sim = procs([exe("coop_plant_sim", "sim"), "--ros-args", "--params-file", cfg("coop_plant_sim", "circle.yaml"),
                 "-p", "duration:=0.0"])
    r = ros2("topic echo /sim/status --once")
    assert r.returncode == 0, r.stderr
    first = yaml.safe_load(r.stdout.split("\n---", 1)[0])
    assert re.fullmatch(r"[0-9a-f]{32}", first["run_id"]) and first["step"] >= 0 and len(first["object_twist"]) == 6
    assert first["header"]["stamp"]["sec"] * 10**9 + first["header"]["stamp"]["nanosec"] == first["step"] * 4_000_000
    shim = not os.path.exists("/opt/ros/jazzy/bin/ros2")
    r = ros2("param get /arm1/controller law")
    assert (r.returncode, r.stdout.strip()) == (0, "String value is: annr"), r.stderr
    assert ros2("param get /arm1/controller variant").stdout.strip() == "String value is: working"
    assert ros2("param get /plant_sim rate").stdout.strip() == "Double value is: 250.0"
    r = ros2("param set /arm1/controller law pid")
    assert "Setting parameter failed" in r.stdout and "read-only" in r.stdout, (r.stdout, r.stderr)
    assert r.returncode == 1 or not shim
    r = ros2("param describe /arm1/controller rate")
    assert "Parameter name: rate" in r.stdout and "Type: double" in r.stdout and "Read only: true" in r.stdout, r.stdout
    assert "  law" in ros2("param list /arm1/controller").stdout.splitlines()
    assert {"/sim/status", "/arm1/effort_command", "/diagnostics"} <= set(ros2("topic list").stdout.split())
    r = ros2("topic info /arm1/effort_command")
    assert "Type: coop_msgs/msg/EffortCommand" in r.stdout and "Publisher count: 1" in r.stdout, r.stdout
    hz = procs(["bash", "-c", "source scripts/env.sh && exec ros2 topic hz /sim/status"], cwd=ROOT)
    deadline = time.monotonic() + 60
    out = b""
    while b"average rate:" not in out and time.monotonic() < deadline:
        out += hz.stdout.read()
        time.sleep(0.2)
    hz.send_signal(signal.SIGINT)
    assert hz.wait(timeout=30) == 0, out + hz.stdout.read()
    rate = float(re.search(rb"average rate: ([0-9.]+)", out).group(1))
    assert rate > 10.0, out                                  # a lockstep run: as fast as the host steps it
    r = ros2("param get /no_such_node law", timeout=60)
    assert r.returncode == 1 and "Node not found" in (r.stdout + r.stderr), (r.stdout, r.stderr)
    sim.send_signal(signal.SIGINT)
    assert wait_or_explain(sim, 45) == 0
    for c in ctrl:                                              # they leave with their sim; a hang says where
        assert wait_or_explain(c, 45) == 0


def test_the_shim_says_what_it_cannot_do():
    r = ros2("service list", timeout=30)
    if os.path.exists("/opt/ros/jazzy/bin/ros2"):
        pytest.skip("a real ros2cli is installed: the shim is not used")
    assert r.returncode == 2 and "implements 'ros2 run" in r.stderr
    r = subprocess.run(["bash", "-c", "source scripts/env.sh && ros2 run coop_plant_sim nope"], cwd=ROOT,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "no executable 'nope' in package 'coop_plant_sim'" in r.stderr and "sim" in r.stderr
