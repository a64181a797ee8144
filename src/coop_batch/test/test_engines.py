"""MuJoCo as a second plant engine, cross-validated against the builtin (docs/physics.md, "MuJoCo as a second
plant"): open loop under the same torques, and closed loop under every law."""
import sys

import numpy as np
import pytest

from coop_batch.batch import Scenario, run
from coop_plant_sim.engines import make_plant
from coop_plant_sim.params import ParameterError, PlantParams

WEIGHT = PlantParams().object_mass * PlantParams().gravity


def _rms(rec, t0=2.0, t1=15.0):
    """[dX, dY, dR] rms of the disc's error over [t0, t1] s."""
    m = (rec.t >= t0) & (rec.t <= t1)
    return np.sqrt(np.mean((rec.pose[m] - rec.xd[m]) ** 2, axis=0))


def test_open_loop_both_engines_move_the_disc_alike_under_the_circle_runs_torques():
    """The first 1 s of the paper's circle run (ANNR, builtin), its commands replayed on both engines: the disc's
    pose within 1 mm and 1 mrad at every step; the grasp forces within 5 % of the disc's weight once the start
    transient (the first 0.1 s, where the builtin's springs and MuJoCo's welds ring differently) is over."""
    sc = Scenario(law="annr", duration=1.0)
    _, _, rec = run(sc)
    plants = [make_plant(e, PlantParams(), sc.start_pose(), sc.rate_hz) for e in ("builtin", "mujoco")]
    dpos, dR, dF = [], [], []
    for k in range(rec.steps):
        for p in plants:
            p.advance(rec.arm[1].tau[k], rec.arm[2].tau[k])
        (b, m) = (p.object_state[0] for p in plants)
        dpos.append(np.hypot(*(b[:2] - m[:2])))
        dR.append(abs(b[2] - m[2]))
        wb, wm = (p.output().wrench_on_object for p in plants)
        dF.append(max(np.abs(x[:2] - y[:2]).max() for x, y in zip(wb, wm)))
    assert rec.steps == 250 and max(dpos) < 1e-3 and max(dR) < 1e-3, (max(dpos), max(dR))
    settled = int(0.1 * sc.rate_hz)
    assert max(dF[settled:]) < 0.05 * WEIGHT, max(dF[settled:])
    print(f"open loop: |dxy| {max(dpos) * 1e3:.3f} mm, |dR| {max(dR) * 1e3:.3f} mrad, grasp force from 0.1 s "
          f"{max(dF[settled:]):.3f} N ({max(dF[settled:]) / WEIGHT:.1%} of the weight), before {max(dF[:settled]):.1f} N")


@pytest.mark.parametrize("law, variant, sensor, dY", [("annr", "working", False, None), ("annr", "learning", True, 1e-3)])
def test_closed_loop_annr_tracks_on_mujoco_as_on_the_builtin(law, variant, sensor, dY):
    """ANNR on the circle, 15 s, on MuJoCo: dX <= 1 mm and dR <= 1 mrad rms over [2, 15] s; learning with the
    object sensor also dY <= 1 mm; and within 20 % (+ 0.05 mm, 0.05 mrad) of the same run on the builtin."""
    kw = dict(object_sensor={}, calibration={}) if sensor else {}
    err = {e: _rms(run(Scenario(law=law, variant=variant, duration=15.0, engine=e, **kw))[2])
           for e in ("builtin", "mujoco")}
    mj, b = err["mujoco"], err["builtin"]
    assert mj[0] <= 1e-3 and mj[2] <= 1e-3 and (dY is None or mj[1] <= dY), mj
    assert np.all(mj <= 1.2 * b + np.array([5e-5, 5e-5, 5e-5])), (mj, b)
    print(f"{law}/{variant}{' + sensor' if sensor else ''}: mujoco dX, dY, dR {np.round(mj * 1e3, 3)}, "
          f"builtin {np.round(b * 1e3, 3)} (mm, mm, mrad)")


def test_an_unknown_engine_or_a_missing_mujoco_is_refused_in_one_line(monkeypatch):
    with pytest.raises(ParameterError, match="engine must be one of"):
        make_plant("bullet", PlantParams(), (0.2, 0.8, 0.0), 250.0)
    monkeypatch.setitem(sys.modules, "mujoco", None)             # import mujoco then raises ImportError
    with pytest.raises(ParameterError, match="engine 'mujoco': the mujoco package cannot be imported"):
        make_plant("mujoco", PlantParams(), (0.2, 0.8, 0.0), 250.0)
