"""Absolute base calibration from the object sensor on the coupled plant (issue #15 part 2, docs/control.md D8):
the batch runner, i.e. the same cores as the controller and tracker nodes."""
import numpy as np

from coop_analysis.batch import Scenario, run


def bases(sc):
    _, ctrls, rec = run(sc)
    return rec, {a: rec[f"base{a}"] - np.asarray(tb) for a, tb in zip(rec["arms"], rec["true_base"])}, ctrls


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
