"""More than two arms, in process: the acceptance numbers of the N-arm study on the batch path, which
steps the same cores and the same exchange as the DDS graph (docs/control.md D7, docs/physics.md P10)."""
import os

import numpy as np
import pytest

from coop_batch.batch import Scenario, run
from coop_common import defaults as D


def _window(rec, t0=2.0):
    m = rec.t >= t0
    return m, (rec.pose - rec.xd)[m]


def _base_errors(rec, k):
    return np.array([rec.arm[a].base[k] - rec.true_base[a] for a in rec.arms])


@pytest.fixture(scope="module")
def sag():
    """The mean tracking error of each N with exact believed bases: what gravity alone leaves (docs/control.md)."""
    out = {}
    for n in (2, 3, 4):
        exact = {a: D.TRUE_BASE[a] for a in range(1, n + 1)}
        _, _, rec = run(Scenario(arms=n, topology="ring", believed_bases=exact, duration=8.0))
        out[n] = _window(rec)[1].mean(axis=0)
    return out


@pytest.fixture(scope="module")
def two_arm_norm():
    """The N = 2 internal-force norm mean over [2, 15] s per trajectory (the acceptance's reference)."""
    out = {}
    for traj in ("circle", "straight"):
        _, _, two = run(Scenario(trajectory=traj))
        out[traj] = two.internal_norm[two.t >= 2.0].mean()
    return out


@pytest.mark.parametrize("n, topo, traj", [(3, "ring", "circle"), (4, "ring", "straight"), (4, "complete", "circle")])
def test_n_arms_track_synchronise_and_keep_the_internal_force(n, topo, traj, sag, two_arm_norm):
    _, _, rec = run(Scenario(arms=n, topology=topo, trajectory=traj))
    assert rec.steps == 3750 and rec.arms == tuple(range(1, n + 1))
    m, e = _window(rec)
    rms = np.sqrt((e ** 2).mean(axis=0))
    assert rms[0] <= 1e-3 and rms[2] <= 1e-3, rms                      # ΔX <= 1 mm, ΔR <= 1 mrad over [2, 15] s
    err2 = _base_errors(rec, 500)                                      # t = 2 s
    assert max(np.abs(err2[i] - err2[j]).max() for i in range(n) for j in range(n)) < 1e-3
    # the common mode (the mean base error: invariant on a regular graph) is unobservable and shows in the mean
    # error, with the sag of this N on top of it
    common = _base_errors(rec, 0).mean(axis=0)
    assert np.allclose(e[:, :2].mean(axis=0), -common + sag[n][:2], atol=3e-4), (e.mean(axis=0), common, sag[n])
    assert np.allclose(_base_errors(rec, -1).mean(axis=0), common, atol=1e-9)
    assert rec.internal_norm[m].mean() <= 2 * two_arm_norm[traj]


def test_pid_and_erc_carry_the_disc_with_three_arms_as_well_as_with_two():
    """The baselines use no peer; with a third arm under the disc they track the circle no worse than the paper's two
    arms do (max error after 1 s per axis: PID 4.7/6.5/10.8 mm, mm, mrad with two arms, 0.9/7.3/7.2 with three;
    ERC 114/32/48 and 67/35/20), and the internal force stays of the same order (2 arms: 248 and 113 N peak)."""
    for law in ("pid", "erc"):
        worst, fint = {}, {}
        for n in (2, 3):
            _, ctrls, rec = run(Scenario(arms=n, law=law, duration=3.0))
            assert rec.steps == 750 and not any(c.needs_peer for c in ctrls)
            m, err = _window(rec, 1.0)
            worst[n] = np.abs(err).max()
            fint[n] = rec.internal_norm[m].max()
        assert worst[3] <= 1.5 * worst[2] and fint[3] <= 2.0 * fint[2], (law, worst, fint)
    assert np.allclose(ctrls[0].f_d, [0.0, -1.5 * 9.8 / 3, 0.0])       # ERC's share is 1/N of the weight


def test_a_disconnected_graph_or_an_unreachable_layout_is_refused():
    from coop_common.spec import ParameterError
    with pytest.raises(ParameterError, match="not connected"):
        run(Scenario(arms=4, topology="1-2,3-4", duration=0.1))
    with pytest.raises(ParameterError, match="arm 3 cannot follow the object at t ="):
        run(Scenario(arms=3, plant={"arm3": {"base": [0.0, 2.5]}}, duration=15.0))


def test_a_four_arm_ring_bag_round_trips_into_the_n_arm_summary(tmp_path):
    from coop_batch.batch_bag import write_bag
    from coop_analysis.cli import summary_text
    from coop_analysis.metrics import load_bag, summarize
    _, _, rec = run(Scenario(arms=4, topology="ring", duration=2.2))
    direct = summarize(rec.to_run())
    run_ = load_bag(write_bag(rec, str(tmp_path / "n4")))
    s = summarize(run_)
    assert run_.arms == (1, 2, 3, 4) and run_.edges == [(1, 2), (1, 4), (2, 3), (3, 4)]
    assert sorted(s["base"]["pairs"]) == ["1-2", "1-3", "1-4", "2-3", "2-4", "3-4"]
    assert [p for p, v in s["base"]["pairs"].items() if v["edge"]] == ["1-2", "1-4", "2-3", "3-4"]
    for p, v in s["base"]["pairs"].items():
        assert v["error_at_2s"] == pytest.approx(direct["base"]["pairs"][p]["error_at_2s"], abs=1e-12) and \
            v["error_at_2s"] < 1e-3
    assert s["base"]["common_mode_error"] == pytest.approx([0.0, 0.0025], abs=2e-5)   # (10 + 0 + 10 - 10 mm) / 4
    assert s["internal_force"]["norm_mean_window"] == pytest.approx(direct["internal_force"]["norm_mean_window"])
    text = summary_text("n4", s)
    assert "relative base 1-4 (edge)" in text and "relative base 1-3:" in text and "common-mode base error" in text


def test_plots_draw_every_arm_and_every_pair(tmp_path):
    from coop_batch.batch_bag import write_bag
    from coop_analysis.metrics import load_bag
    from coop_analysis.plots import all_figures
    _, _, rec = run(Scenario(arms=3, topology="line", duration=0.5))
    r = load_bag(write_bag(rec, str(tmp_path / "n3")))
    paths = all_figures([r], ["n3"], str(tmp_path / "fig"))
    assert [os.path.basename(p) for p in paths] == ["fig2_5_errors.png", "fig3_4_joints.png", "fig6_base.png",
                                                     "fig_pairs_base.png"]
    assert all(os.path.getsize(p) > 10_000 for p in paths) and r.edges == [(1, 2), (2, 3)]
