"""Absolute base calibration from the object sensor on the coupled plant (docs/control.md D8):
the batch runner, i.e. the same cores as the controller and tracker nodes."""
import numpy as np

from coop_batch.batch import Scenario, run


def bases(sc):
    _, ctrls, rec = run(sc)
    return rec, {a: tr.base - np.asarray(rec.true_base[a]) for a, tr in rec.arm.items()}, ctrls


def test_the_sensor_makes_the_absolute_base_observable():
    rec, err, ctrls = bases(Scenario(variant="working", duration=5.0, object_sensor={}, calibration={}))
    for a, e in err.items():                                   # believed: 5 mm too high on both arms (common mode)
        assert np.max(np.abs(e[-1])) < 1e-3                    # <= 1 mm by t = 5 s (measured: 0.14-0.16 mm)
    assert all(c.sensor.counters()["applied"] == 248 for c in ctrls)
    _, err0, _ = bases(Scenario(variant="working", duration=5.0))
    assert all(abs(e[-1, 1] - 0.005) < 2e-4 for e in err0.values())   # without it the common mode stays


def test_outliers_are_gated_and_a_dropout_holds_the_estimate():
    clean = dict(variant="learning", duration=8.0, calibration={})
    _, e_clean, _ = bases(Scenario(object_sensor={}, **clean))
    _, e_out, ctrls = bases(Scenario(object_sensor={"outlier_fraction": 0.01, "seed": 4}, **clean))
    assert sum(c.sensor.counters()["outliers"] for c in ctrls) >= 2  # 1 % of 400 samples per arm, all gated
    for a in e_clean:                                          # 1 % at 5 cm moves no base by more than 0.5 mm
        assert np.max(np.abs(e_out[a] - e_clean[a])) < 0.5e-3
    _, e_drop, ctrls = bases(Scenario(object_sensor={"dropout_start": [4.0], "dropout_length": 2.0}, **clean))
    assert all(c.sensor.counters()["markers"] == 100 for c in ctrls)   # 2 s at 50 Hz, each a "no data" marker
    k0, k1 = int(4.04 * 250), int(6.04 * 250)                  # the last sample before it is applied at 4.04 s
    for e in e_drop.values():
        assert np.max(np.abs(e[k0:k1] - e[k0])) < 0.2e-3       # held within 0.2 mm through the 2 s dropout


def test_base_yaw_relative_from_e_s_absolute_from_the_sensor():
    """D9: true yaws -2 and +3 deg, believed 0 (errors +2, -3 deg). Encoders + e_s: the relative yaw converges,
    the common mode (-0.5 deg) stays; with the sensor both yaws end within 0.05 deg and the tracking bars hold."""
    from coop_analysis.metrics import summarize
    d = np.deg2rad
    base = dict(variant="learning", duration=6.0, gains={"kappa_yaw": 5.0},
                plant={"arm1": {"base_yaw": d(-2.0)}, "arm2": {"base_yaw": d(3.0)}})
    out = {}
    for sensor in (False, True):
        _, _, rec = run(Scenario(object_sensor={} if sensor else None, calibration={"yaw": True} if sensor else None,
                                 **base))
        err = np.array([rec.arm[a].yaw - rec.true_yaw[a] for a in rec.arms]).T
        out[sensor] = (err, summarize(rec.to_run())["tracking"])
    (e0, _), (e1, tr) = out[False], out[True]
    assert abs(e0[0, 0] - e0[0, 1] - d(5.0)) < d(0.5)                  # it starts 5 deg apart
    assert abs(e0[-1, 0] - e0[-1, 1]) < d(0.15)                        # relative: observable from e_s (0.07 deg)
    assert abs(e0[-1].mean() - d(-0.5)) < d(0.05)                      # common mode: unobservable, stays
    assert np.max(np.abs(e1[-1])) < d(0.05)                            # absolute, with the sensor
    assert all(tr[k]["rms_window"] < 1e-3 for k in ("x", "y", "R"))
