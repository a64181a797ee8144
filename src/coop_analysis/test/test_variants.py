"""Each working-variant deviation, demonstrated on the coupled plant by the batch runner (same cores as the nodes)."""
import numpy as np

from coop_analysis.batch import Scenario, diverged, run
from coop_analysis.batch_cli import run_to_metrics


def metrics(variant, duration=3.0, **gains):
    sc = Scenario(law="annr", variant=variant, duration=duration, gains=gains)
    plant, _, rec = run(sc)
    rec["saturated"] = plant.saturated
    return rec, sc


def test_literal_law_diverges_and_d1_alone_rescues_it():
    rec, sc = metrics("literal", 1.0)
    # Eq. 25 as printed blows up: the law's own torque goes non-finite within 0.8 s (step 192 since link 2's inertia
    # is m l^2/12 = 0.03 kg m^2, step 158-174 with the 0.0833 it had before; the drives clip it to their limits
    # first, so the plant stays bounded until then; without limits the plant diverged by step 50)
    assert diverged(rec, sc) and len(rec["t"]) < 200 and min(rec["saturated"]) > 0
    rec, sc = metrics("literal", 3.0, base_law_uses_e_s=True)          # + D1 only
    assert not diverged(rec, sc)
    rel = rec["base2"][-1] - rec["base1"][-1]
    assert np.max(np.abs(rel - [0.8, 0.0])) < 1e-4                     # and it calibrates


def test_d2_damped_pseudo_inverse_removes_the_chatter():
    s_d1, _ = metrics("working", 3.0, w1_damping=0.0)                   # literal + D1
    s_d12, _ = metrics("working", 3.0)                                  # + D2
    ch = lambda rec: run_to_metrics(rec)["joint_velocity_chatter"]["arm1"]   # noqa: E731
    assert ch(s_d1) > 100 * ch(s_d12)
    assert ch(s_d12) < 1e-4


def test_working_variant_tracks_x_and_r():
    rec, _ = metrics("working", 4.0)
    m = run_to_metrics(rec)["tracking"]
    assert m["x"]["rms_window"] < 1e-3 and m["R"]["rms_window"] < 1e-3
