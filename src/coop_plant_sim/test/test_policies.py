"""policies.py: each stepping policy alone, with explicit clock readings (no plant, no ROS)."""
import dataclasses

import numpy as np
import pytest

from coop_plant_sim.policies import (SPECS, CommandGate, FlowControl, SafeHold, SilenceDetector, StepperSettings,
                                     Watchdog)

P = 4_000_000
NAMES = [[f"arm{a}_joint{j}" for j in (1, 2, 3)] for a in (1, 2)]
RUN = "r" * 32


class Log:
    def __init__(self):
        self.lines = []

    def info(self, m, **kw):
        self.lines.append(m)

    warning = error = info


def test_every_setting_is_one_spec_with_the_dataclass_default_and_only_mode_is_read_only():
    fields = {f.name: f.default for f in dataclasses.fields(StepperSettings)}
    assert {s.name: s.default for s in SPECS} == {k: list(v) if isinstance(v, tuple) else v for k, v in fields.items()}
    assert [s.name for s in SPECS if s.read_only] == ["mode", "flow_window"]
    with pytest.raises(ValueError, match="mode"):
        StepperSettings(mode="fast")


def gate(mode="lockstep", now=None):
    t = now if now is not None else [0.0]
    return CommandGate(StepperSettings(mode=mode), NAMES, P, RUN, Log(), lambda: t[0]), t


def test_the_gate_takes_one_valid_answer_per_step_and_counts_every_refusal_by_kind():
    g, _ = gate()
    assert g.take(0, 5, 5 * P, [1.0, 2.0, 3.0], NAMES[0], RUN, 7)
    assert g.cmd_step[0] == 5 and g.cmd[0].tolist() == [1.0, 2.0, 3.0]
    assert not g.take(0, 5, 5 * P, [9.0, 9.0, 9.0], NAMES[0], RUN, 7) and g.duplicates[0] == 1   # the first counts
    refused = [(5 * P, [1.0, 2.0, 3.0], NAMES[0], "b" * 32, 7, "foreign_run"),
               (5 * P, [1.0, 2.0, 3.0], NAMES[0], RUN, 8, "foreign_instance"),
               (6 * P, [1.0, 2.0, 3.0], NAMES[0], RUN, 7, "future"),
               (5 * P + 1, [1.0, 2.0, 3.0], NAMES[0], RUN, 7, "future"),
               (4 * P, [1.0, 2.0, 3.0], NAMES[0], RUN, 7, "stale")]
    for stamp, eff, names, run, inst, _ in refused:
        assert not g.take(0, 5, stamp, eff, names, run, inst)
    assert g.kinds == {(0, "foreign_run"): 1, (0, "foreign_instance"): 1, (0, "future"): 2, (0, "stale"): 1}
    assert g.rejected == [5, 0] and g.cmd[0].tolist() == [1.0, 2.0, 3.0]


def test_lockstep_garbage_for_the_current_step_answers_it_with_the_last_valid_command():
    g, _ = gate()
    g.take(0, 0, 0, [1.0, 2.0, 3.0], NAMES[0], RUN, 7)
    for eff, names, kind in (([np.nan, 0.0, 0.0], NAMES[0], "non_finite"), ([1.0, 2.0], NAMES[0], "wrong_length"),
                             ([1.0, 2.0, 3.0], NAMES[1], "unknown_arm")):
        g2, _ = gate()
        g2.take(0, 0, 0, [1.0, 2.0, 3.0], NAMES[0], RUN, 7)
        assert g2.take(0, 1, P, eff, names, RUN, 7)                     # answered, held at the last command
        assert g2.cmd_step[0] == 1 and g2.cmd[0].tolist() == [1.0, 2.0, 3.0] and g2.kinds == {(0, kind): 1}


def test_realtime_garbage_keeps_the_zero_order_hold_and_an_old_answer_is_late():
    g, _ = gate("realtime")
    g.take(0, 0, 0, [1.0, 2.0, 3.0], NAMES[0], RUN, 7)
    assert not g.take(0, 1, P, [np.inf, 0.0, 0.0], NAMES[0], RUN, 7) and g.cmd_step[0] == 0
    assert g.take(0, 3, 2 * P, [4.0, 5.0, 6.0], NAMES[0], RUN, 7) and g.late == [1, 0]     # answers 2 at step 3
    assert not g.take(0, 3, 2 * P, [4.0, 5.0, 6.0], NAMES[0], RUN, 7) and g.kinds[(0, "stale")] == 1


def test_a_new_instance_is_taken_only_after_the_bound_one_was_silent_for_rebind_after():
    g, t = gate()
    g.take(0, 0, 0, [1.0, 2.0, 3.0], NAMES[0], RUN, 7)
    t[0] = g.settings.rebind_after - 0.01
    assert not g.take(0, 0, 0, [1.0, 2.0, 3.0], NAMES[0], RUN, 9)
    t[0] = g.settings.rebind_after
    assert g.take(0, 1, P, [1.0, 2.0, 3.0], NAMES[0], RUN, 9) and g.instances.rebinds == [1, 0]


def test_flow_control_waits_at_the_window_and_gives_up_once_after_the_timeout():
    f = FlowControl(StepperSettings(flow_window=3, flow_timeout=2.0), Log())
    assert f.allows(10, 0.0)                                          # no recorder heard of: never waits
    f.progress(5)
    assert f.allows(7, 0.0) and not f.allows(8, 0.0) and f.waits == 1   # 9 - 5 = 4 > 3
    f.progress(6)
    assert f.allows(8, 0.5) and f.wait_s == 0.5
    assert not f.allows(9, 1.0) and not f.allows(9, 3.0) and f.allows(9, 3.01) and f.off and f.waits == 2
    assert f.allows(100, 3.1)


def test_the_watchdog_holds_after_missing_or_late_periods_and_releases_after_fresh_ones():
    w = Watchdog(StepperSettings(watchdog_timeout=0.008, late_timeout=0.012, command_delay_margin=0.004,
                                 release_periods=2), 1, 4_000_000)
    assert w.tick(0, 1, False, 0, False) is None
    assert w.tick(0, 2, False, 0, False)[0] == "hold" and w.missing == [2]
    assert w.tick(0, 3, True, 3, True) is None and w.tick(0, 4, True, 4, True) == ("release", "")
    late = Watchdog(StepperSettings(watchdog_timeout=0.4, late_timeout=0.012, command_delay_margin=0.004), 1,
                    4_000_000)
    verdicts = [late.tick(0, k, True, k - 2, False) for k in range(2, 5)]     # fresh, but 2 periods old
    assert verdicts[:2] == [None, None] and verdicts[2][0] == "hold" and "delay margin" in verdicts[2][1]
    assert w.ages == [[2, 0, 0]] and late.ages == [[0, 0, 3]]                 # fresh commands counted by age


@pytest.mark.parametrize("rate_hz, margin, beyond_for", [(250.0, 2, 5), (500.0, 4, 10), (1000.0, 8, 20)])
def test_the_delay_margin_and_the_late_timeout_are_times_whatever_the_rate(rate_hz, margin, beyond_for):
    """8 ms of margin and 20 ms beyond it before the hold, at every rate: the measured margin is a time."""
    period_ns = int(round(1e9 / rate_hz))
    inside = Watchdog(StepperSettings(), 1, period_ns)
    assert inside.margin_periods() == margin
    assert all(inside.tick(0, k, True, k - margin, False) is None for k in range(margin, margin + 1000))
    assert inside.ages[0][margin] == 1000 and len(inside.ages[0]) == margin + 2
    beyond = Watchdog(StepperSettings(), 1, period_ns)
    verdicts = [beyond.tick(0, k, True, k - margin - 1, False) for k in range(margin + 1, margin + 1 + beyond_for)]
    assert verdicts[:-1] == [None] * (beyond_for - 1)
    assert verdicts[-1][0] == "hold" and "20 ms; beyond the 8 ms delay margin" in verdicts[-1][1], verdicts[-1]
    assert beyond.ages[0][-1] == beyond_for


class Plant:
    def joint_state(self, i):
        return np.full(3, float(i)), np.zeros(3)

    def hold_torque(self, a, q_hold, kp, kd):
        return np.asarray(kp) * (np.asarray(q_hold) - (a + 1)) + 100.0 + a


def test_the_hold_is_coordinated_keeps_the_pose_of_the_fault_and_ramps_out_linearly():
    h = SafeHold(StepperSettings(release_ramp=3, hold_stiffness=(10.0, 10.0, 10.0)), 2)
    cmds = [np.full(3, 4.0), np.full(3, 8.0)]
    assert [t.tolist() for t in h.torques(Plant(), cmds)] == [[4.0] * 3, [8.0] * 3]
    assert h.engage(0) and not h.engage(1) and h.holds == 1
    h.changed(True)
    held = h.torques(Plant(), cmds)                                     # both arms held, about their own pose
    assert [t.tolist() for t in held] == [[100.0] * 3, [101.0] * 3] and [q[0] for q in h.q_hold] == [1.0, 2.0]
    h.release(0)
    h.release(1)
    h.changed(False)
    blend = [h.torques(Plant(), cmds)[0][0] for _ in range(4)]
    assert blend == pytest.approx([100 + (4 - 100) * w for w in (0.25, 0.5, 0.75)] + [4.0])
    assert h.held_steps == 1 and h.q_hold is None


def test_silence_is_reported_once_per_arm_until_it_is_heard_again():
    s = SilenceDetector(StepperSettings(silence_timeout=2.0), 2, 0.0)
    assert s.new_silent(1.9, [0, 1], 0.0) == ([], [])
    assert s.new_silent(2.1, [0, 1], 0.0) == ([0, 1], [0, 1])
    s.reported |= {0, 1}
    assert s.new_silent(3.0, [0, 1], 0.0) == ([0, 1], [])
    s.heard[0] = 3.0
    assert s.new_silent(3.5, [0, 1], 0.0) == ([1], [])
    assert s.new_silent(5.1, [0, 1], 0.0) == ([0, 1], [0])
    assert SilenceDetector(StepperSettings(silence_timeout=0.0), 1, 0.0).new_silent(1e9, [0], 0.0) == ([], [])


def test_with_a_run_key_only_signed_commands_bind_and_a_silent_arm_is_never_rebound_to_an_unsigned_one(tmp_path):
    from coop_common import auth
    a = auth.from_file(auth.create_key(str(tmp_path / "run.key")))
    t = [0.0]
    g = CommandGate(StepperSettings(mode="realtime"), NAMES, P, RUN, Log(), lambda: t[0], a)

    def signed(k, inst, eff=(1.0, 2.0, 3.0)):
        return g.take(0, k, k * P, list(eff), NAMES[0], RUN, inst, a.command_mac(RUN, inst, k * P, NAMES[0], eff))

    assert not g.take(0, 0, 0, [1.0, 2.0, 3.0], NAMES[0], RUN, 9)            # no MAC: cannot bind
    assert g.instances.bound[0] is None and signed(0, 7) and g.instances.bound[0] == 7
    t[0] = 10.0                                                               # the bound controller is silent
    forged = a.command_mac(RUN, 9, P, NAMES[0], (1.0, 2.0, 3.0))             # a MAC of another command
    assert not g.take(0, 1, P, [300.0, 300.0, 300.0], NAMES[0], RUN, 9, forged)
    assert not g.take(0, 1, P, [300.0, 300.0, 300.0], NAMES[0], RUN, 9, b"")
    assert g.instances.bound[0] == 7 and g.cmd[0].tolist() == [1.0, 2.0, 3.0]
    assert g.kinds == {(0, "unauthenticated"): 3} and g.rejected == [3, 0]
    assert signed(1, 8) and g.instances.bound[0] == 8                         # a restart that holds the key


def test_the_wait_before_the_start_names_what_is_missing():
    """Before the start the sim says what it waits for, in words a user can act on: with extra_subscribers:=1 and no
    recorder it names the recorder, not subscriber counts."""
    from coop_plant_sim.policies import graph_missing
    assert graph_missing([1, 2], [1, 1], [1, 1], 0, [0, 0, 0]) == []
    assert graph_missing([1, 2], [2, 2], [1, 1], 1, [1, 1, 1]) == []
    no_recorder = ("no recorder yet (extra_subscribers:=1 expects 1 more subscriber(s) on every topic): start one, or "
                   "drop extra_subscribers:=1 to run without one")
    assert graph_missing([1, 2], [1, 1], [1, 1], 1, [0, 0, 0]) == [no_recorder]
    assert graph_missing([1, 2], [2, 2], [1, 1], 1, [1, 0, 1]) == [no_recorder]      # one topic not yet matched
    assert graph_missing([1, 2], [1, 0], [1, 0], 0, []) == ["no controller yet on arm 2 (no command publisher)"]
    assert graph_missing([1, 2, 3], [2, 1, 1], [1, 0, 0], 1, [1]) == [
        "no controller yet on arm 2, 3 (no command publisher)"]                           # the recorder is there
    assert graph_missing([1, 2], [1, 1], [1, 2], 0, []) == [
        "more than one command publisher (arm2: 2): waiting for exactly 1 per arm"]
    assert graph_missing([1, 2], [1, 0], [1, 1], 0, []) == [
        "arm 2: a command publisher but no joint_states subscriber yet"]
