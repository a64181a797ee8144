"""Each working-variant deviation, demonstrated on the coupled plant by the batch runner (same cores as the nodes)."""
import numpy as np

from coop_batch.batch import Scenario, diverged, run
from coop_analysis.metrics import summarize


def metrics(variant, duration=3.0, **gains):
    sc = Scenario(law="annr", variant=variant, duration=duration, gains=gains)
    plant, _, rec = run(sc)
    return rec, sc, plant.saturated


def test_literal_law_diverges_and_d1_alone_rescues_it():
    rec, sc, saturated = metrics("literal", 1.0)
    # Eq. 25 as printed blows up: the law's own torque goes non-finite within 0.8 s (step 192 since link 2's inertia
    # is m l^2/12 = 0.03 kg m^2, step 158-174 with the 0.0833 it had before; each controller clips it to the drive
    # limits before sending, so the plant stays bounded until then and its drives never saturate; without limits
    # the plant diverged by step 50)
    assert diverged(rec, sc) and rec.steps < 200 and min(tr.clipped for tr in rec.arm.values()) > 0
    assert saturated == [0, 0]
    rec, sc, _ = metrics("literal", 3.0, base_law_uses_e_s=True)          # + D1 only
    assert not diverged(rec, sc)
    rel = rec.arm[2].base[-1] - rec.arm[1].base[-1]
    assert np.max(np.abs(rel - [0.8, 0.0])) < 1e-4                     # and it calibrates


def test_d2_damped_pseudo_inverse_removes_the_chatter():
    s_d1, _, _ = metrics("working", 3.0, w1_damping=0.0)                # literal + D1
    s_d12, _, _ = metrics("working", 3.0)                               # + D2
    ch = lambda rec: summarize(rec.to_run())["joint_velocity_chatter"]["arm1"]   # noqa: E731
    assert ch(s_d1) > 100 * ch(s_d12)
    assert ch(s_d12) < 1e-4


def test_working_variant_tracks_x_and_r():
    rec, _, _ = metrics("working", 4.0)
    m = summarize(rec.to_run())["tracking"]
    assert m["x"]["rms_window"] < 1e-3 and m["R"]["rms_window"] < 1e-3


def test_learning_network_carries_the_load_and_the_sag_goes():
    """Variant `learning` (docs/control.md L1-L4): the network's torque takes over the gravity load of the arms and
    the disc, so the steady ΔY is the unobservable common-mode base error (+5 mm believed on both arms) alone."""
    from coop_plant_sim import dynamics as dyn
    from coop_annr_controller.annr import AnnrController
    seen, step = {}, AnnrController.step

    def spy(self, t, q, qd, own, peer):              # h_hat as the law applies it (the weights before the update)
        h = self.Theta.T @ self.rbf(np.asarray(q) / np.pi) if self.joint_inputs else np.zeros(3)
        seen.setdefault(self.arm, []).append(h)
        return step(self, t, q, qd, own, peer)
    out = {}
    for variant in ("working", "learning"):
        seen.clear()
        AnnrController.step = spy
        try:
            plant, _, rec = run(Scenario(law="annr", variant=variant, duration=8.0))
        finally:
            AnnrController.step = step
        p = plant.params
        ey = (rec.pose[:, 1] - rec.xd[:, 1])[rec.t >= 3.0]
        carried = load = 0.0                              # vertical force at the tips, summed over arms and steps
        for i, (a, _) in enumerate(p.arms):
            for k in range(int(3.0 * 250), rec.steps, 25):
                q = rec.arm[a].q[k]
                _, _, G = dyn.arm_dynamics(q, np.zeros(3), plant.aps[i], p.gravity)
                _, J, _ = dyn.arm_tip(q, np.zeros(3), plant.aps[i])
                carried += np.linalg.solve(J.T, seen[a][k])[1]
                load += np.linalg.solve(J.T, G)[1] + p.object_mass * p.gravity / 2
        out[variant] = (ey.mean() + 0.005, carried / load, np.abs(rec.arm[1].tau).max())
    (sag_w, share_w, _), (sag_l, share_l, tau_l) = out["working"], out["learning"]
    assert sag_w < -0.002 and abs(share_w) < 0.01          # working: the printed net is silent, 2.7 mm of sag
    # learning (2026-12-15): sag -0.51 mm, the network carries 81 % of the vertical load over [3, 8] s
    assert abs(sag_l) < 0.8e-3 and 0.7 < share_l < 1.2
    assert tau_l < 300.0
