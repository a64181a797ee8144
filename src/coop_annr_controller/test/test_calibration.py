"""calibration.py: the absolute-base filter (docs/control.md D8), on synthetic samples with a fake clock."""
import numpy as np
import pytest

from coop_annr_controller.calibration import BaseCalibration, CalibrationParams
from coop_annr_controller.laws import Estimate
from coop_common.spec import ParameterError

TRUE_BASE, BELIEVED = np.array([-0.4, 0.0]), np.array([-0.4, 0.005])


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def own_history(steps, believed=BELIEVED, obj=(0.2, 0.8)):
    """The law's estimates: x_hat = true object + (believed base - true base) (Eq. 3's identity block)."""
    return {k: Estimate(1, k, np.array([*(np.array(obj) + believed - TRUE_BASE), 0.0]), np.zeros(3), believed.copy())
            for k in steps}


def test_the_filter_finds_the_true_base_and_gates_outliers():
    cal = BaseCalibration(CalibrationParams(), 250.0, BELIEVED)
    assert cal.every == 5 and cal.delay == 10 and np.isclose(cal.gate, 13.8155, atol=1e-4)   # chi2(2), 0.999
    rng = np.random.default_rng(0)
    own = own_history(range(0, 1300))
    for j in range(0, 1250, 5):
        z = np.array([0.2, 0.8]) + rng.normal(size=2) * 1e-3
        if j == 600:
            z += [0.05, 0.0]                                    # a 5 cm outlier, after the filter has converged
        assert cal.put(j, z, np.eye(3) * 1e-6) is None
    cal.apply_due(1259, own)
    c = cal.counters()
    # the outlier, and at 0.999 about 0.25 of the 249 good ones (here 2: the gate's false-alarm rate, by design)
    assert c["applied"] + c["outliers"] == 250 and 1 <= c["outliers"] <= 3 and c["markers"] == 0
    assert np.max(np.abs(cal.b - TRUE_BASE)) < 0.3e-3
    # the random walk keeps the filter awake: steady state P = sqrt(Q dt R) (1e-8 m^2/s, 20 ms, 1 mm): 0.119 mm
    assert np.isclose(c["sigma"], (1e-8 * 0.02 * 1e-6) ** 0.25, rtol=0.05)
    assert np.allclose(cal.pull(BELIEVED), -5.0 * (BELIEVED - cal.b))


def test_a_5cm_outlier_is_refused_from_the_first_sample():
    cal = BaseCalibration(CalibrationParams(), 250.0, BELIEVED)
    cal.put(0, [0.25, 0.8], np.eye(2) * 1e-6)                  # S = (1 cm)^2 + (1 mm)^2: d^2 = 24.7 > 13.8
    cal.apply_due(10, own_history([0]))
    assert cal.counters()["outliers"] == 1 and np.array_equal(cal.b, BELIEVED) and not cal.pull(BELIEVED).any()


def test_markers_hold_the_estimate_and_lockstep_waits_for_due_samples_only():
    clock = Clock()
    cal = BaseCalibration(CalibrationParams(wait_timeout=1.0), 250.0, BELIEVED, clock=clock)
    own = own_history(range(0, 100))
    assert not cal.waiting(0) and not cal.waiting(9)            # from step 0; sample 0 is due at step 10
    assert cal.waiting(10)                                      # ... and not in yet: wait
    cal.put(0, None)                                            # a dropout's "no data" marker
    assert not cal.waiting(10)
    cal.apply_due(10, own)
    assert cal.counters()["markers"] == 1 and np.array_equal(cal.b, BELIEVED)
    assert cal.waiting(15)                                      # sample 5 now
    clock.t = 0.5
    assert cal.waiting(15)
    clock.t = 1.01                                              # given up after wait_timeout: counted, not waited for
    assert not cal.waiting(15) and cal.counters()["missed"] == 1
    assert cal.waiting(20)                                      # the next one is waited for again


def test_a_restarted_controller_expects_samples_from_its_first_step_and_late_ones_are_counted():
    cal = BaseCalibration(CalibrationParams(), 250.0, BELIEVED)
    assert not cal.waiting(503)                                 # joined at 503: first expected sample is 505
    assert cal.next_due == 505
    cal.put(505, [0.2, 0.8], np.eye(2) * 1e-6)
    cal.apply_due(515, own_history(range(400, 520)))
    assert cal.counters()["applied"] == 1
    cal.put(500, [0.2, 0.8], np.eye(2) * 1e-6)                  # realtime: arrives after a newer one was applied
    assert cal.counters()["late"] == 1


@pytest.mark.parametrize("step, pose, cov, why", [
    (3, [0.2, 0.8], np.eye(2), "grid"), (5, [np.nan, 0.8], np.eye(2), "unusable"),
    (5, [0.2, 0.8], -np.eye(2), "unusable"), (5, [0.2, 0.8], np.full((2, 2), np.inf), "unusable")])
def test_bad_samples_are_refused_with_a_reason(step, pose, cov, why):
    cal = BaseCalibration(CalibrationParams(), 250.0, BELIEVED)
    assert why in cal.put(step, pose, cov) and not cal.inbox


def test_bad_settings_are_refused():
    with pytest.raises(ParameterError, match="must divide"):
        BaseCalibration(CalibrationParams(rate=60.0), 250.0, BELIEVED)
    with pytest.raises(ParameterError, match="gate_alpha"):
        BaseCalibration(CalibrationParams(gate_alpha=0.0), 250.0, BELIEVED)


def test_with_yaw_the_filter_finds_base_and_yaw_from_position_and_angle():
    """D9: state [B_x, B_y, yaw]; the estimate of a yawed arm is rotated about its believed base, H linearises it."""
    from coop_annr_controller.kinematics import ArmModel, theta_B
    from coop_annr_controller.laws import kinematic_estimate
    true_b, true_yaw, bel_b, bel_yaw = np.array([-0.4, 0.0]), 0.0, np.array([-0.4, 0.005]), np.deg2rad(2.0)
    cal = BaseCalibration(CalibrationParams(yaw=True), 250.0, bel_b, bel_yaw)
    assert np.isclose(cal.gate, 16.266, atol=1e-3)                # chi2(3), 0.999
    truth, belief = ArmModel(0.2, 0.0, true_yaw), ArmModel(0.2, 0.0, bel_yaw)
    rng, own = np.random.default_rng(1), {}
    for k in range(0, 1000, 5):                                   # the arm moves: q varies
        q = np.array([2.3 + 0.2 * np.sin(k / 100), -1.6 + 0.1 * np.cos(k / 70), -0.7])
        own[k], _ = kinematic_estimate(belief, 1, k, q, np.zeros(3), theta_B(bel_b))
        x = truth.regressor(q) @ theta_B(true_b)
        cal.put(k, x + rng.normal(size=3) * 1e-3, np.eye(3) * 1e-6)
    cal.apply_due(1100, own)
    assert cal.counters()["applied"] >= 198 and "sigma_yaw" in cal.counters()
    # the belief stays at 2 deg here (in the loop D8.3 pulls it in): H's linearisation leaves ~0.4 mm in the base
    assert np.max(np.abs(cal.b[:2] - true_b)) < 1e-3 and abs(cal.b[2] - true_yaw) < np.deg2rad(0.02)
    assert cal.pull_yaw(bel_yaw) < 0 and np.isclose(cal.pull_yaw(bel_yaw), -5.0 * (bel_yaw - cal.b[2]))
