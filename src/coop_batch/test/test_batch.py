"""batch.py on the real plant: the drive limits the paper's study never reaches, and the safe hold after motion."""
import numpy as np
import pytest

from coop_batch.batch import Scenario, run


def test_paper_study_never_hits_the_default_limits():
    for traj in ("circle", "straight"):
        for law, variant in (("annr", "working"), ("pid", ""), ("erc", "")):
            plant, _, rec = run(Scenario(law=law, variant=variant, trajectory=traj, duration=15.0))
            clipped = [tr.clipped for tr in rec.arm.values()]
            assert clipped == [0, 0] and plant.saturated == [0, 0] and plant.k == 3750, (traj, law)


def test_a_gap_of_lost_commands_keeps_the_last_command_and_changes_nothing_before_it():
    """Scenario.command_gaps (250, 8): steps 250-257 and 500-507 of a 2.2 s run lose their commands, the plant
    keeps the one it applied at step 249 (and 499); before the first gap the run is the gap-free one, bit for bit."""
    from coop_batch.batch import in_gap
    assert [k for k in range(560) if in_gap(k, (250, 8))] == [*range(250, 258), *range(500, 508)]
    assert not in_gap(0, (250, 8)) and not in_gap(300, ())
    _, _, ref = run(Scenario(duration=2.2))
    _, _, gap = run(Scenario(duration=2.2, command_gaps=(250, 8)))
    assert np.array_equal(gap.pose[:251], ref.pose[:251])          # state 250 is the last one the gap cannot reach
    assert not np.array_equal(gap.pose[251:], ref.pose[251:])
    for a in (1, 2):                                 # the effort that brought states 251-258: the one of state 250
        assert all(np.array_equal(gap.arm[a].applied[k + 1], gap.arm[a].applied[250]) for k in range(250, 258))
    assert np.abs(gap.pose[:, :2] - ref.pose[:, :2]).max() < 1e-4   # 32 ms without commands: < 0.1 mm


def _hold_after_motion(with_feedforward=True, seconds=10.0):
    plant, _, _ = run(Scenario(law="annr", duration=2.0), record=False)       # carrying the disc at ~0.13 m/s
    x0 = plant.y[6:9].copy()
    q_hold = [plant.joint_state(1)[0], plant.joint_state(2)[0]]
    worst = 0.0
    for _ in range(int(seconds * 250)):
        taus = [plant.hold_torque(a, q_hold[a], (3000.0, 3000.0, 1000.0), (60.0, 60.0, 30.0)) for a in (0, 1)]
        if not with_feedforward:
            taus = [-np.array([60.0, 60.0, 30.0]) * plant.joint_state(a)[1] for a in (1, 2)]
        plant.advance(*taus)
        worst = max(worst, float(np.abs(plant.y[6:8] - x0[:2]).max()))
    return worst, plant


def test_safe_hold_keeps_the_disc_where_it_was():
    worst, plant = _hold_after_motion()
    assert worst < 5e-3                                           # < 5 mm over 10 s, braking included
    assert np.abs(plant.y[15:18]).max() < 1e-3                    # and at rest


def test_damping_only_hold_drops_the_disc():
    """The control of the test above: the old hold (damping, no stiffness, no gravity) lets the load fall."""
    worst, _ = _hold_after_motion(with_feedforward=False, seconds=3.0)
    assert worst > 0.05


@pytest.mark.parametrize("item, said", [
    ("nope=1", "--set nope: unknown key; valid: "), ("gains.nope=1", "--set gains.nope: unknown annr gain; valid: "),
    ("plant.nope=1", "--set plant.nope: unknown plant parameter; valid: "), ("gains.kappa=abc", "is not JSON"),
    ("gains.kappa", "expected KEY=JSON"), ("gains.kappa=-1.0", "kappa"),
    ("believed_bases.x=[0, 0]", "--set believed_bases.x: expected believed_bases.<arm>")])
def test_batch_run_refuses_bad_overrides_in_one_line(item, said, capsys):
    """unknown --set keys are refused with the valid ones listed; bad values are one line, exit 2."""
    from coop_batch.batch_cli import main
    assert main(["run", "--duration", "0.02", "--set", item]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("batch: error: ") and said in err and "\n" not in err and "Traceback" not in err, err
    if "valid" in said:
        assert ("kappa" in err) if "gain" in said else ("duration" in err or "object_mass" in err)


@pytest.mark.parametrize("args,said", [(["--duration", "-1"], "--duration -1.0"), (["--duration", "nan"], "--duration"),
                                       (["--trajectory", '{"type": "spiral"}'], "spiral"),
                                       (["--trajectory", "{not json"], "invalid JSON")])
def test_bad_run_arguments_are_one_line_and_exit_2(capsys, args, said):
    from coop_batch.batch_cli import main
    assert main(["run", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("batch: error: ") and said in err and "\n" not in err, err


def test_every_arm_s_believed_base_is_one_key_and_a_sweep_row_names_each_arm_s():
    """believed_bases.<arm> sets any arm's believed base, the first two as the rest; a sweep row has b<arm>x/y for
    every arm of the layout, and its common mode is the mean of (believed - true) over them."""
    from coop_batch.batch import Scenario
    from coop_batch.overrides import apply_overrides
    from coop_batch.sweeps import one
    from coop_common import defaults as D
    sc = apply_overrides(Scenario(arms=3), {"believed_bases.1": [-0.41, 0.02], "believed_bases.3": [0.0, -0.5]})
    assert sc.believed_base(1) == (-0.41, 0.02) and sc.believed_base(3) == (0.0, -0.5)
    assert sc.believed_base(2) == D.believed_base(2)
    row = one((0, dict(Scenario(arms=3, duration=0.1, believed_bases=sc.believed_bases).__dict__)))
    assert row["status"] == "ok" and (row["b1x"], row["b1y"], row["b3x"], row["b3y"]) == (-0.41, 0.02, 0.0, -0.5)
    assert (row["b2x"], row["b2y"]) == D.believed_base(2) and "b4x" not in row
    want = np.mean([np.subtract(sc.believed_base(a), D.true_base(a)) for a in (1, 2, 3)], axis=0) * 1e3
    assert (row["common_mode_err_x_mm"], row["common_mode_err_y_mm"]) == pytest.approx(tuple(want), abs=1e-9)


def test_an_existing_bag_is_refused_before_the_run(tmp_path, capsys):
    from coop_batch.batch_cli import main
    (tmp_path / "b").mkdir()
    assert main(["run", "--duration", "60", "--bag", str(tmp_path / "b")]) == 2       # at once: no 60 s run first
    assert "exists" in capsys.readouterr().err and list((tmp_path / "b").iterdir()) == []


def test_a_json_trajectory_runs_as_in_the_graph_and_an_unbounded_run_exits_3(capsys):
    from coop_batch.batch_cli import main
    sine = '{"type": "sinusoid", "offset": [0, 0.7, 0], "amplitude": [0.1, 0, 0], "frequency": [1, 0, 0]}'
    assert main(["run", "--duration", "0.2", "--trajectory", sine, "--json"]) == 0
    assert main(["run", "--duration", "2", "--variant", "literal", "--json"]) == 3     # Eq. 25 as printed diverges
    assert main(["run", "--duration", "2", "--set", "gains.K_P=[1e12, 1e12, 1e12]", "--json"]) == 2   # out of range


def test_set_at_changes_a_gain_from_its_step_on_and_bad_ones_are_refused():
    """--set-at: the same run up to the step, another one after it; an arm can be picked; only run-time gains."""
    from coop_batch.overrides import BadInput, parse_set_at
    base = Scenario(duration=0.6)
    _, _, a = run(base)
    sc = parse_set_at(Scenario(duration=0.6), ["75:arm1.gains.K_P=[100.0, 100.0, 100.0]"])
    assert sc.set_at == ((75, 1, {"K_P": (100.0, 100.0, 100.0)}),)
    _, _, b = run(sc)
    assert np.array_equal(a.arm[1].tau[:75], b.arm[1].tau[:75]) and np.array_equal(a.arm[2].tau[:75], b.arm[2].tau[:75])
    assert not np.allclose(a.arm[1].tau[75], b.arm[1].tau[75])             # arm 1 from state 75 on
    assert np.array_equal(a.arm[2].tau[75], b.arm[2].tau[75])              # arm 2 only once the plant differs
    every = parse_set_at(Scenario(duration=0.6), ["10:gains.kappa=0.2"])
    assert every.set_at == ((10, 0, {"kappa": 0.2}),)
    for bad, why in (("10:gains.rbf_grid=5", "cannot change while running"), ("x:gains.kappa=1", "expected STEP"),
                     ("10:gains.kappa=fast", "not JSON"), ("10:arm.gains.kappa=1", "expected STEP")):
        with pytest.raises(BadInput, match=why):
            parse_set_at(Scenario(), [bad])


def test_the_sweep_figures_read_alone_with_bins_for_the_sample_count():
    """20 runs get 6 histogram bins (Sturges), not 30; every panel has its title and labels."""
    import pandas as pd

    from coop_analysis.plots import reading_problems
    from coop_batch.sweeps import histogram_bins, histogram_figure, scatter_figure
    rng = np.random.default_rng(3)
    ok = pd.DataFrame({k: rng.normal(1.0, 0.2, 20) for k in ("rms_dx_mm", "rms_dy_mm", "rms_dR_mrad",
                                                            "common_mode_err_x_mm", "common_mode_err_y_mm")})
    assert [histogram_bins(n) for n in (1, 20, 100, 1000)] == [1, 6, 8, 11]
    hist = histogram_figure(ok)
    assert [len(a.patches) for a in hist.axes] == [6, 6, 6]
    assert [int(sum(p.get_height() for p in a.patches)) for a in hist.axes] == [20, 20, 20]
    for fig in (hist, scatter_figure(ok)):
        assert reading_problems(fig) == [] and fig.get_suptitle()
