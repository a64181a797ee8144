"""tracker.py: the simulated object-pose sensor."""
import numpy as np
import pytest

from coop_common.spec import ParameterError
from coop_plant_sim.tracker import Tracker, TrackerParams


def _run(params, steps=1000, rate=250.0):
    t = Tracker(params, rate)
    out = []
    for k in range(steps):
        t.sample(k, [0.2, 0.8, 0.0])
        out += [(k, m) for m in t.deliver(k)]
    return t, out


def test_rate_latency_noise_and_reproducibility():
    t, out = _run(TrackerParams())                                   # 50 Hz, 20 ms, 1 mm / 1 mrad
    assert [m.step for _, m in out] == list(range(0, 995, 5))        # every 5th step; the last one still in flight
    assert all(k == m.step + 5 for k, m in out)                      # delivered 20 ms (5 steps) later
    err = np.array([m.pose - [0.2, 0.8, 0.0] for _, m in out])
    assert 0.8e-3 < err[:, 0].std() < 1.2e-3 and 0.8e-3 < err[:, 2].std() < 1.2e-3 and abs(err[:, 1].mean()) < 3e-4
    assert np.allclose(out[0][1].covariance, np.diag([1e-6, 1e-6, 1e-6]))
    _, again = _run(TrackerParams())
    assert all(np.array_equal(a.pose, b.pose) for (_, a), (_, b) in zip(out, again))   # keyed to the step
    _, other = _run(TrackerParams(seed=2))
    assert not np.array_equal(out[0][1].pose, other[0][1].pose)


def test_dropouts_and_outliers_are_what_was_asked_and_counted():
    t, out = _run(TrackerParams(dropout_start=[1.0, 3.0], dropout_length=0.5, outlier_fraction=0.1), steps=1250)
    steps = [m.step for _, m in out if m.available]
    assert not [k for k in steps if 250 <= k < 375 or 750 <= k < 875]           # nothing in [1, 1.5) or [3, 3.5) s
    assert t.dropped == 2 * 25 and t.taken == 250 - 50
    lost = [m for _, m in out if not m.available]                               # but a "no data" marker for each
    assert [m.step for m in lost] == [k for k in range(0, 1250, 5) if 250 <= k < 375 or 750 <= k < 875]
    assert all(np.all(np.isnan(m.pose)) and not m.outlier for m in lost)
    outl = [m for _, m in out if m.outlier]
    assert len(outl) == t.outliers and 10 <= len(outl) <= 35                    # ~10 % of 200
    off = [np.hypot(*(m.pose[:2] - [0.2, 0.8])) for m in outl]
    assert min(off) > 0.045 and max(off) < 0.055                                # 5 cm (+ 1 mm noise)


def test_bad_settings_are_refused():
    with pytest.raises(ParameterError, match="must divide the control rate"):
        Tracker(TrackerParams(rate=60.0), 250.0)
    with pytest.raises(ParameterError, match="outlier_fraction"):
        Tracker(TrackerParams(outlier_fraction=1.5), 250.0)


def test_the_tracker_health_warns_before_the_first_state_and_for_samples_lost_in_the_last_period():
    from types import SimpleNamespace

    from coop_common import diagnostics as D
    from coop_common.identity import RunBinding
    from coop_plant_sim.health import TrackerHealth
    node = SimpleNamespace(tracker=Tracker(TrackerParams(dropout_start=[1.0], dropout_length=0.5), 250.0),
                           run=RunBinding(), last_step=-1, finished=False)
    health = TrackerHealth(node, "object_tracker")
    levels = []
    for k in range(0, 500, 125):                       # one report per 0.5 s of states; the burst is [1, 1.5) s
        (r,) = health.reports()
        levels.append((r.level, r.message))
        for j in range(k, k + 125):
            node.tracker.sample(j, [0.2, 0.8, 0.0])
            node.last_step = j
    (r,) = health.reports()
    levels.append((r.level, r.message))
    assert levels == [(D.WARN, "waiting for the sim's states"), (D.OK, "measuring"), (D.OK, "measuring"),
                      (D.WARN, "25 dropped since the last report"), (D.OK, "measuring")]
    assert r.hardware_id == "tracker" and dict(r.values)["measurements"] == "75" and dict(r.values)["dropped"] == "25"
    node.finished = True
    assert health.reports()[0].message == "finished"
    node.run.accept("a" * 32)
    node.run.accept("b" * 32)                          # another run's state: counted, WARN
    (r,) = health.reports()
    assert (r.level, r.message) == (D.WARN, "1 other run states since the last report")
