"""trajectory.py: the paper's trajectories, their derivatives, and the nested-parameter form."""
import json
import math

import numpy as np
import pytest

from coop_annr_controller import trajectory as tr
from coop_common.spec import ParameterError


def test_trajectories_match_paper_and_derivatives(ref):
    c, s = tr.circle(), tr.straight()
    assert np.allclose(c(0)[0], [0.2, 0.8, 0]) and np.allclose(s(0)[0], [0.0, 0.6, 0])
    for traj in (c, s, tr.hold()):
        for t in (0.3, 2.0, 7.7):
            x, v, a = traj(t)
            h = 1e-5
            assert np.allclose(v, (traj(t + h)[0] - traj(t - h)[0]) / (2 * h), atol=1e-8)
            assert np.allclose(a, (traj(t + h)[1] - traj(t - h)[1]) / (2 * h), atol=1e-6)
    for t in (0.0, 3.1, 9.9):
        for got, want in zip(c(t), ref.circle(t)):
            assert np.allclose(got, want, atol=1e-15)
    t = 3.1
    assert np.allclose(s(t)[0], [0, 0.8 - 0.2 * math.cos(0.2 * math.pi * t), 0])
    user = tr.make({"type": "sinusoid", "offset": [0, 0.7, 0], "amplitude": [0.1, 0, 0], "frequency": [1, 0, 0]})
    assert np.isclose(user(math.pi / 2)[0][0], 0.1)
    with pytest.raises(ValueError):
        tr.make("spiral")


def test_nested_parameters_round_trip_and_refuse_misplaced_fields():
    spec = {"type": "sinusoid", "offset": [0.0, 0.7, 0.0], "amplitude": [0.1, 0.0, 0.0], "frequency": [1.0, 0.0, 0.0]}
    p = tr.to_params(spec)
    assert p["trajectory.type"] == "sinusoid" and p["trajectory.offset"] == [0.0, 0.7, 0.0]
    back = tr.from_params({**{s.name: s.default for s in tr.SPECS}, **p})
    assert back == spec                                          # the default phase is dropped
    assert tr.from_params({"trajectory.type": "circle"}) == {"type": "circle"}
    held = tr.from_params({"trajectory.type": "hold", "trajectory.offset": (0.1, 0.7, 0.0)})
    assert np.allclose(tr.make(held)(5.0)[0], [0.1, 0.7, 0.0])
    with pytest.raises(ParameterError, match="takes no"):       # a field that a circle would ignore
        tr.from_params({"trajectory.type": "circle", "trajectory.amplitude": (0.1, 0.0, 0.0)})
    with pytest.raises(ParameterError, match="only offset"):
        tr.from_params({"trajectory.type": "hold", "trajectory.frequency": (1.0, 0.0, 0.0)})


def test_a_sim_that_starts_the_disc_off_the_trajectory_is_named_with_both_poses():
    assert tr.start_mismatch("circle", (0.2, 0.8, 0.0)) is None
    assert tr.start_mismatch("straight", (0.0, 0.6, 1e-10)) is None       # within START_TOL
    why = tr.start_mismatch("straight", (0.2, 0.8, 0.0))
    assert why == "the sim starts the disc at [0.2, 0.8, 0] but the trajectory straight starts at [0, 0.6, 0] (0.2 off)"
    sine = {"type": "sinusoid", "offset": [0.1, 0.7, 0.0], "amplitude": [0.0, 0.0, 0.1], "frequency": [0.0, 0.0, 1.0]}
    why = tr.start_mismatch(sine, (0.1, 0.7, 0.001))
    assert why.endswith(f"the trajectory {json.dumps(sine, separators=(', ', ': '))} starts at [0.1, 0.7, 0] (0.001 off)")
