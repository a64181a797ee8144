"""supervision.py: trajectory time through holds, the frozen law state during a hold, checkpoints."""
import numpy as np
import pytest

from coop_annr_controller.factory import make_controller
from coop_annr_controller.laws import get_state
from coop_annr_controller.supervision import Supervisor
from coop_annr_controller.trajectory import make

RUN = "f" * 32
Q = np.array([2.139, -1.626, -0.513])


def law(arm=1, law="annr"):
    return make_controller(arm, law, "", None, [-0.4, 0.0] if arm == 1 else [0.4, 0.0], make("circle"), 250.0)


def test_trajectory_time_freezes_in_a_hold_and_resumes_re_timed():
    s = Supervisor(law(), 250.0)
    assert s.trajectory_time(500) == 2.0
    assert s.on_run_state(RUN, 500, True, 0.0, 1)
    assert s.trajectory_time(500) == s.trajectory_time(900) == 2.0          # frozen at the hold's first step
    assert s.on_run_state(RUN, 750, False, 1.0, 1)                          # released after 250 steps = 1 s
    assert s.trajectory_time(750) == 2.0 and s.trajectory_time(1000) == 3.0  # continuous, then t - 1 s
    assert not s.on_run_state("0" * 32, 800, True, 0.0, 2)                  # another run's state: ignored
    assert not s.hold and s.run.rejected == 1


def _step(s, c, k):
    own = c.estimate(k, Q, np.zeros(3))
    peer = own.__class__(2, max(k - 1, 0), own.pose + 1e-3, np.zeros(3), np.zeros(2))
    c.estimate(max(k - 1, 0), Q, np.zeros(3)) if k else None
    return s.step(k, lambda: c.step(s.trajectory_time(k), Q, np.zeros(3), c.estimate(k, Q, np.zeros(3)), peer))


def test_a_hold_undoes_the_laws_adaptation_and_a_normal_step_keeps_it():
    c = law()
    s = Supervisor(c, 250.0)
    s.run.bind(RUN)
    s.on_run_state(RUN, 0, True, 0.0, 1)
    before = get_state(c)
    res = _step(s, c, 1)
    assert np.all(np.isfinite(res.tau))
    assert all(np.array_equal(before[k], v) for k, v in get_state(c).items())     # nothing adapted while held
    s.on_run_state(RUN, 1, False, 0.004, 1)
    _step(s, c, 2)
    assert not np.array_equal(before["Theta"], get_state(c)["Theta"])              # adapted again


@pytest.mark.parametrize("name", ["annr", "pid", "erc"])
def test_checkpoint_round_trip_resumes_the_same_law_state_only_in_the_same_run(tmp_path, name):
    f = str(tmp_path / "arm1.npz")
    c = law(law=name)
    s = Supervisor(c, 250.0, f, checkpoint_period=0.004)
    s.run.bind(RUN)
    for k in range(1, 4):
        _step(s, c, k)
    state = get_state(c)
    assert s.saved >= 1
    s.save_last(3)
    c2 = law(law=name)
    s2 = Supervisor(c2, 250.0, f)
    s2.run.bind(RUN)
    assert s2.resume() == 3
    assert all(np.array_equal(state[k], v) for k, v in get_state(c2).items())
    c3 = law(law=name)
    s3 = Supervisor(c3, 250.0, f)
    s3.run.bind("0" * 32)                                                  # another run: the checkpoint is ignored
    assert s3.resume() is None and all(np.array_equal(get_state(law(law=name))[k], v) for k, v in get_state(c3).items())
    c4 = law(arm=2, law=name)
    s4 = Supervisor(c4, 250.0, f)
    s4.run.bind(RUN)
    assert s4.resume() is None                                             # another arm's checkpoint: ignored


def test_checkpoint_in_a_missing_directory_is_refused_and_a_failing_write_stops_checkpoints(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="does not exist"):
        Supervisor(law(), 250.0, str(tmp_path / "nope" / "a.npz"))
    (tmp_path / "a.npz").mkdir()                                          # the target is a directory: the write fails
    s = Supervisor(law(), 250.0, str(tmp_path / "a.npz"))
    s.save(1)
    assert s.file == "" and s.saved == 0                                   # logged once, checkpoints stop, control goes on
    s.save(2)
    assert s.saved == 0 and sorted(p.name for p in tmp_path.iterdir()) == ["a.npz"]   # nothing written anywhere


def test_a_law_returning_non_finite_torques_counts_as_failing_until_it_has_diverged():
    """A NaN torque is a failure like an exception: the count of failures in a row must not be reset by it (the
    literal law returned NaN at step 192 and its controller logged '1 in a row' forever while the sim re-sent)."""
    from types import SimpleNamespace
    s = Supervisor(law(), 250.0, max_law_failures=3)
    nan = lambda: SimpleNamespace(tau=np.array([np.nan, 0.0, 0.0]))     # noqa: E731
    verdicts = []
    for _ in range(3):
        with pytest.raises(ValueError, match="non-finite torque"):
            s.step(192, nan)
        verdicts.append(s.law_failed(192, "nan"))
    assert verdicts == [False, False, True]
    s.step(193, lambda: SimpleNamespace(tau=np.zeros(3)))               # a good step resets it
    assert s.failures == 0
