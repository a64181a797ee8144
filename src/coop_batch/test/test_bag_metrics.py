"""Bag metrics on synthetic runs whose answers are known, through a real bag round trip."""
import json
import math

import numpy as np
import pytest

from coop_annr_controller.laws import Estimate, StepResult
from coop_batch.batch_bag import write_bag
from coop_batch.record import ArmTrace, Record
from coop_analysis.cli import main as cli_main
from coop_analysis.metrics import decode_bag, load_bag, summarize

N = 3751            # 15 s at 250 Hz, steps 0..3750


def synthetic():
    t = np.arange(N) / 250.0
    xd = np.column_stack((0.2 * np.cos(0.2 * np.pi * t), 0.8 + 0.2 * np.sin(0.2 * np.pi * t), np.zeros(N)))
    err = np.column_stack((np.full(N, 1e-3), np.where(t < 3.0, 5e-3, 0.0), 2e-3 * np.sin(2 * np.pi * t)))
    pose = xd + err
    qd = np.zeros((N, 3))
    qd[:, 0] = 0.01 * (-1.0) ** np.arange(N)
    b1 = np.tile([-0.401, 0.002], (N, 1))
    b2 = np.tile([0.4, 0.0], (N, 1))
    res = [[StepResult(tau=np.array([1.0, -2.0, 3.0 * (a == 2)]), x_desired=xd[k], x_estimate=xd[k], e=np.zeros(3),
                       base=(b1 if a == 1 else b2)[k]) for k in range(N)] for a in (1, 2)]
    est = [[Estimate(a, k, xd[k], np.zeros(3), (b1 if a == 1 else b2)[k]) for k in range(N)] for a in (1, 2)]
    internal = np.column_stack((t, np.zeros(N), np.zeros(N), t))
    arm = {a: ArmTrace(q=np.zeros((N, 3)), qd=qd, tau=np.array([r.tau for r in res[a - 1]]), applied=np.zeros((N, 3)),
                       base=(b1, b2)[a - 1], wrench=np.zeros((N, 3)), results=res[a - 1], estimates=est[a - 1])
           for a in (1, 2)}
    return Record(t=t, pose=pose, twist=np.zeros((N, 3)), xd=xd, internal=internal, internal_norm=np.zeros(N),
                  pair_squeeze=np.zeros((N, 1)), peer_step=np.maximum(np.arange(N) - 1, 0), arm=arm, law="annr",
                  variant="synthetic", edges=[(1, 2)], pairs=[(1, 2)], true_base={1: (-0.4, 0.0), 2: (0.4, 0.0)},
                  true_yaw={1: 0.0, 2: 0.0}, rate_hz=250.0, duration=15.0)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return write_bag(synthetic(), str(tmp_path_factory.mktemp("b") / "synthetic"))


@pytest.fixture(scope="module")
def loaded(bag):
    return load_bag(bag)


@pytest.fixture(scope="module")
def decoded(bag):
    """The bag decoded once; a test that drops messages takes its own copy of the lists (`_lists`)."""
    return decode_bag(bag)


def _lists(decoded):
    return {t: list(v) for t, v in decoded.items()}


def test_known_answers_through_a_bag(loaded):
    s = summarize(loaded)
    assert s["steps"] == N and s["law"] == "annr" and s["variant"] == "synthetic"
    tr = s["tracking"]
    assert tr["x"]["rms_window"] == pytest.approx(1e-3, rel=1e-9)
    assert tr["x"]["max_all"] == pytest.approx(1e-3, rel=1e-9)
    assert tr["x"]["settle_time"] is None                               # never below 1 mm
    assert tr["y"]["settle_time"] == pytest.approx(3.0)                 # 5 mm until t = 3 s, then 0
    assert tr["y"]["rms_window"] == pytest.approx(5e-3 * math.sqrt(250 / (13 * 250 + 1)), rel=1e-6)
    assert tr["R"]["rms_window"] == pytest.approx(2e-3 / math.sqrt(2), rel=1e-3)
    fi = s["internal_force"]
    assert fi["mean_window"] == pytest.approx(8.5, rel=1e-12)            # |f_int| = t, mean over [2, 15]
    assert fi["max_window"] == pytest.approx(15.0)
    b = s["base"]
    assert b["arm1"]["error"] == pytest.approx([-1e-3, 2e-3], abs=1e-12)
    assert b["relative"]["error"] == pytest.approx([1e-3, -2e-3], abs=1e-12)
    assert b["relative"]["within_1mm_time"] is None
    assert s["joint_velocity_chatter"]["arm1"] == pytest.approx(0.04, rel=1e-9)     # +-0.01 reversals: 2nd diff +-0.04
    assert s["max_abs_torque"] == pytest.approx(3.0)



def test_cli_summary_json_and_compare(bag, capsys):
    assert cli_main(["summary", bag, "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["schema_version"] == 1 and set(s) >= {"tracking", "internal_force", "base", "timing", "joint_velocity_chatter"}
    assert cli_main(["compare", bag, bag]) == 0
    out = capsys.readouterr().out
    assert out.count("| synthetic |") == 2 and "1.000" in out
    assert cli_main(["summary", "/nonexistent/bag"]) == 2


def test_plot_writes_figures(bag, tmp_path, capsys):
    assert cli_main(["plot", bag, "--out", str(tmp_path)]) == 0
    files = capsys.readouterr().out.split()
    assert len(files) == 3 and all(f.endswith(".png") for f in files)
    for f in files:
        assert open(f, "rb").read(8) == b"\x89PNG\r\n\x1a\n"


def test_batch_bag_round_trip_matches_direct_metrics(tmp_path):
    from coop_batch.batch import Scenario, run
    _, _, rec = run(Scenario(law="annr", duration=1.0))
    direct = summarize(rec.to_run())
    via_bag = summarize(load_bag(write_bag(rec, str(tmp_path / "b"))))
    for ax in ("x", "y", "R"):
        assert via_bag["tracking"][ax]["rms_all"] == pytest.approx(direct["tracking"][ax]["rms_all"], rel=1e-12)
    assert via_bag["base"]["relative"]["final"] == pytest.approx(direct["base"]["relative"]["final"], abs=1e-15)


def test_run_identity_and_holds_reach_the_summary(loaded, decoded):
    from coop_analysis.metrics import run_from_messages
    from coop_common import contract as C, messages as M
    run = loaded
    assert len(run.timing["run_id"]) == 32 and run.timing["holds"] == 0 and not run.warnings   # batch: one run id
    # a bag holding two runs and a hold: both are said
    by_topic = _lists(decoded)
    by_topic[C.RUN_STATE] += [(0, M.run_state(M.stamp(0), run.timing["run_id"], 500, False, 1.5, 2))]
    by_topic[C.RUN_INFO] += [(0, M.run_info("0" * 32, 0, "lockstep", 250.0, [1, 2], "h", 1, 0, (0.2, 0.8, 0.0)))]
    w = run_from_messages(by_topic).warnings
    assert any("2 runs in one bag" in x for x in w) and any("safe hold 2 times" in x and "1.500 s" in x for x in w)


def test_lost_steps_are_counted_per_topic_named_and_bridged_by_the_chatter_metric(loaded, decoded):
    """a recorder that loses steps 973-981 of arm 1's joint states (as a lockstep demo once did) and
    three /object/pose samples: the loss is counted exactly per topic, from the step numbers, the gaps are named,
    and the chatter metric (rms second difference) uses consecutive steps only, so it does not change."""
    from coop_analysis.metrics import run_from_messages
    from coop_common import contract as C
    clean = summarize(loaded)
    by_topic = _lists(decoded)
    js = C.arm_topic(1, C.JOINT_STATES)
    step = lambda m: (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // 4_000_000      # noqa: E731
    by_topic[js] = [(ns, m) for ns, m in by_topic[js] if not 973 <= step(m) <= 981]
    by_topic[C.OBJECT_POSE] = [(ns, m) for ns, m in by_topic[C.OBJECT_POSE] if step(m) not in (5, 6, 3000)]
    by_topic[C.arm_topic(2, C.STATUS)] = [(ns, m) for ns, m in by_topic[C.arm_topic(2, C.STATUS)] if step(m) != 77]
    run = run_from_messages(by_topic)
    s = summarize(run)
    lost = s["timing"]["lost_messages"]
    assert lost[js] == 9 and lost[C.OBJECT_POSE] == 3 and sum(lost.values()) == 12
    assert C.arm_topic(2, C.STATUS) not in lost                     # a controller topic: missing, not necessarily lost
    assert s["timing"]["missing_steps"] == {js: "973-981", C.OBJECT_POSE: "5-6, 3000", C.arm_topic(2, C.STATUS): "77"}
    assert any("/arm1/joint_states: 973-981" in w for w in s["warnings"])
    assert clean["joint_velocity_chatter"]["arm1"] == pytest.approx(0.04, rel=1e-12)   # |+-0.01 alternating| * 4
    assert s["joint_velocity_chatter"]["arm1"] == pytest.approx(clean["joint_velocity_chatter"]["arm1"], rel=1e-12)
    inw = (run.q_steps[1] >= 500) & (run.q_steps[1] <= 3750)        # what the old metric did: diff across the gap
    naive = float(np.max(np.sqrt(np.mean(np.diff(run.qd[1][inw], 2, axis=0) ** 2, axis=0))))
    assert naive != pytest.approx(0.04, rel=1e-6)


def test_a_lost_tail_is_counted_from_the_sims_finished_run_state(decoded):
    """A recorder that fell behind and lost the run's last 40 steps on every topic (realtime over a network, issue
    14): the sim's latched 'finished' run state names the last step, so the tail counts as lost, per topic."""
    from types import SimpleNamespace
    from coop_analysis.metrics import run_from_messages
    from coop_common import contract as C
    by_topic = _lists(decoded)
    step = lambda m: (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // 4_000_000      # noqa: E731
    last = max(step(m) for _, m in by_topic[C.SIM_STATUS])
    for t in list(by_topic):
        if t not in C.LATCHED_TOPICS:
            by_topic[t] = [(ns, m) for ns, m in by_topic[t] if step(m) <= last - 40]
    fin = [m for _, m in by_topic.get(C.RUN_STATE, []) if m.finished]
    if not fin:                                                    # a batch bag's run state: add the sim's 'finished'
        by_topic.setdefault(C.RUN_STATE, []).append((0, SimpleNamespace(step=last, finished=True, holds=0,
                                                                         held_time=0.0, run_id="")))
    s = summarize(run_from_messages(by_topic))
    assert s["timing"]["sim_steps"] == last
    assert s["timing"]["lost_messages"][C.OBJECT_POSE] == 40 and s["timing"]["lost_messages"][C.SIM_STATUS] == 40


def test_a_run_that_did_not_finish_says_so_with_the_time_reached_and_the_last_steps(loaded, decoded):
    """A finished run (the batch bag ends with the sim's 'finished' run state) has no such warning; the same bag cut
    at step 1000, the way a killed sim or a truncated bag leaves it, says how far the run came."""
    from coop_analysis.metrics import run_from_messages
    from coop_common import contract as C
    assert not [w for w in summarize(loaded)["warnings"] if "did not finish" in w]
    by_topic = _lists(decoded)
    step = lambda m: (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // 4_000_000      # noqa: E731
    for t in list(by_topic):
        by_topic[t] = [(ns, m) for ns, m in by_topic[t] if t == C.RUN_INFO or
                       (t != C.RUN_STATE or not m.finished) and (t in C.LATCHED_TOPICS or step(m) <= 1000)]
    warn = [w for w in summarize(run_from_messages(by_topic))["warnings"] if "did not finish" in w]
    assert warn == ["run did not finish: t = 4.0 of 15 s (the sim's last status: step 1000; the recorder's newest step: "
                    "1000; no 'finished' run state was recorded)"], warn


def test_with_the_run_key_commands_and_estimates_of_a_foreign_writer_are_counted_and_left_out(bag, tmp_path):
    """Every command and estimate of the bag signed with the run key except 7 estimates of arm 2 and 3 commands of
    arm 1 (a forged writer's): the summary names them per topic and scores only the signed ones."""
    from coop_analysis.metrics import run_from_messages
    from coop_common import auth, contract as C
    key = auth.from_file(auth.create_key(str(tmp_path / "run.key")))
    by_topic = decode_bag(bag)
    cmds, ests = by_topic[C.arm_topic(1, C.EFFORT_COMMAND)], by_topic[C.arm_topic(2, C.ESTIMATE)]
    for topic in [C.arm_topic(a, t) for a in (1, 2) for t in (C.EFFORT_COMMAND, C.ESTIMATE)]:
        for i, (_, m) in enumerate(by_topic[topic]):
            if (topic, i % 500) in ((C.arm_topic(1, C.EFFORT_COMMAND), 3), (C.arm_topic(2, C.ESTIMATE), 7)):
                m.mac = b"\0" * auth.MAC_BYTES                     # forged
            elif C.EFFORT_COMMAND in topic:
                m.mac = key.command_mac(m.run_id, m.instance, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
                                        list(m.name), list(m.effort))
            else:
                m.mac = key.estimate_mac(m.run_id, m.instance, m.arm, m.step, m.pose, m.pose_rate, m.base_estimate)
    n_cmd, n_est = len(cmds), len(ests)
    s = summarize(run_from_messages(by_topic, key))
    forged_cmd, forged_est = len(range(3, n_cmd, 500)), len(range(7, n_est, 500))
    assert s["timing"]["unauthenticated"] == {C.arm_topic(1, C.EFFORT_COMMAND): forged_cmd,
                                              C.arm_topic(2, C.ESTIMATE): forged_est}
    assert [w for w in s["warnings"] if w.startswith("foreign writer")] == [
        f"foreign writer (no valid MAC of the run key), left out: /arm1/effort_command: {forged_cmd} messages; "
        f"/arm2/estimate: {forged_est} messages"]
    assert s["timing"]["messages"][C.arm_topic(2, C.ESTIMATE)] == n_est - forged_est


def test_the_summary_lists_run_time_parameter_changes_and_leaves_declarations_out():
    from types import SimpleNamespace as N

    from coop_analysis.metrics import parameter_changes
    value = lambda t, **kw: N(type=t, **kw)                                              # noqa: E731
    declared = N(node="/arm1/controller", stamp=N(sec=0, nanosec=0), changed_parameters=[],
                 new_parameters=[N(name="gains.K_P", value=value(8, double_array_value=[8000.0, 8000.0, 3000.0]))])
    changed = N(node="/arm1/controller", stamp=N(sec=1, nanosec=250_000_000), new_parameters=[],
                changed_parameters=[N(name="gains.K_P", value=value(8, double_array_value=[4000.0, 4000.0, 1500.0])),
                                    N(name="gains.kappa", value=value(3, double_value=0.2))])
    assert parameter_changes([(0, declared), (1, changed)]) == [
        {"t": 1.25, "node": "/arm1/controller", "name": "gains.K_P", "value": [4000.0, 4000.0, 1500.0]},
        {"t": 1.25, "node": "/arm1/controller", "name": "gains.kappa", "value": 0.2}]
