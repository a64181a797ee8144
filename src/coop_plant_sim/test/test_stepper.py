"""stepper.py without DDS: the command gate, the lockstep and realtime schedulers and the watchdog,
driven by a fake clock and a fake plant that records every torque it was asked to integrate."""
import numpy as np
import pytest

from coop_plant_sim.stepper import Stepper, StepperSettings

P = 4_000_000          # 250 Hz
NAMES = [[f"arm{a}_joint{j}" for j in (1, 2, 3)] for a in (1, 2)]


class FakePlant:
    def __init__(self):
        self.k, self.t, self.y = 0, 0.0, np.zeros(18)
        self.y[9:15] = [0.1, -0.2, 0.3, 0.4, 0.5, -0.6]        # joint velocities of both arms
        self.applied, self.blow_up_at, self.saturated = [], None, [0, 0]

    def joint_state(self, i):
        o = 3 * (i - 1)
        return self.y[o:o + 3].copy(), self.y[9 + o:12 + o].copy()

    def hold_torque(self, a, q_hold, kp, kd):
        q, qd = self.joint_state(a + 1)
        return np.asarray(kp) * (np.asarray(q_hold) - q) - np.asarray(kd) * qd + 100.0     # + a "gravity" marker

    def advance(self, *taus):
        self.applied.append([np.array(t) for t in taus])
        self.k += 1
        self.t = self.k * P * 1e-9
        if self.blow_up_at == self.k:
            self.y[0] = np.nan


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Log:
    def __init__(self):
        self.lines = []

    def info(self, m, **kw):
        self.lines.append(("info", m))

    def warning(self, m, **kw):
        self.lines.append(("warning", m))

    def error(self, m, **kw):
        self.lines.append(("error", m))


def make(mode="lockstep", n_steps=10, ready=True, run_id="", on_run_state=None, on_run_progress=None, **kw):
    plant, clock, log, pubs = FakePlant(), Clock(), Log(), []
    settings = StepperSettings(mode=mode, **kw)
    st = Stepper(plant, NAMES, settings, P, n_steps, lambda: pubs.append(plant.k), lambda: ready, log, run_id=run_id,
                 on_run_state=on_run_state, on_run_progress=on_run_progress, clock=clock)
    return st, plant, clock, log, pubs


def cmd(st, a, k, eff=(1.0, 2.0, 3.0), names=None):
    st.command(a, k * P, list(eff), NAMES[a] if names is None else names)


def rt_start(st):
    """Realtime: the first tick publishes state 0, and both arms answer it (1, 2, 3 N m), so the clock runs."""
    st.realtime_tick()
    cmd(st, 0, 0)
    cmd(st, 1, 0)


def test_lockstep_waits_for_every_arm_then_advances_once():
    st, plant, clock, log, pubs = make()
    st.lockstep_tick()
    assert pubs == [0] and st.started                      # step 0 published once the graph is ready
    cmd(st, 0, 0)
    assert plant.k == 0                                     # arm 2 has not answered
    cmd(st, 1, 0, (4.0, 5.0, 6.0))
    assert plant.k == 1 and pubs == [0, 1]
    assert [t.tolist() for t in plant.applied[0]] == [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    cmd(st, 1, 1)
    cmd(st, 1, 1)                                           # a duplicate answer is not a second step
    assert plant.k == 1 and st.duplicates == [0, 1]
    cmd(st, 1, 1, (9.0, 9.0, 9.0))                          # nor does it replace the first answer
    cmd(st, 0, 1)
    assert plant.k == 2 and plant.applied[1][1].tolist() == [1.0, 2.0, 3.0]


def test_lockstep_does_not_start_before_the_graph_is_ready():
    st, plant, clock, log, pubs = make(ready=False)
    for _ in range(5):
        st.lockstep_tick()
    assert pubs == [] and not st.started
    cmd(st, 0, 0)
    cmd(st, 1, 0)
    assert plant.k == 0                                     # commands before the start do not step the plant


def test_lockstep_resends_an_unanswered_state_after_the_resend_period():
    st, plant, clock, log, pubs = make(resend_period=0.5)
    st.lockstep_tick()
    clock.t += 0.4
    st.lockstep_tick()
    assert pubs == [0]
    clock.t += 0.2
    st.lockstep_tick()
    assert pubs == [0, 0] and st.resends == 1
    st.set("resend_period", 2.0)                            # a run-time change takes effect
    clock.t += 1.0
    st.lockstep_tick()
    assert st.resends == 1


def test_lockstep_finishes_after_n_steps():
    st, plant, clock, log, pubs = make(n_steps=3)
    st.lockstep_tick()
    for k in range(5):
        cmd(st, 0, k)
        cmd(st, 1, k)
    assert plant.k == 3 and st.done and pubs == [0, 1, 2, 3]
    assert any("done: 3 steps" in m for _, m in log.lines)


def test_progress_is_reported_once_per_simulated_second_and_at_the_end():
    reports = []
    st, plant, clock, log, pubs = make(n_steps=600, on_run_progress=lambda *a: reports.append(a))
    st.lockstep_tick()
    for k in range(600):
        cmd(st, 0, k)
        cmd(st, 1, k)
    assert reports == [(250, 600, 0.0, False), (500, 600, 0.0, False), (600, 600, 0.0, True)]


@pytest.mark.parametrize("stamp,kind", [(P // 2, "future"), (2 * P, "future")])
def test_gate_refuses_off_grid_and_future_stamps(stamp, kind):
    st, plant, *_ = make()
    st.lockstep_tick()
    st.command(0, stamp, [0.0, 0.0, 0.0], NAMES[0])
    assert st.reject_kinds == {(0, kind): 1} and st.cmd_step[0] == -1


def test_gate_refuses_stale_commands_in_lockstep():
    st, plant, *_ = make()
    st.lockstep_tick()
    cmd(st, 0, 0)
    cmd(st, 1, 0)
    cmd(st, 0, 0)                                           # answers step 0 again, now at step 1: a duplicate
    assert st.reject_kinds == {} and st.duplicates == [1, 0] and plant.k == 1
    cmd(st, 0, 1)
    cmd(st, 1, 1)
    cmd(st, 0, 0)                                           # an answer to a step older than its last: stale
    assert st.reject_kinds == {(0, "stale"): 1} and plant.k == 2


@pytest.mark.parametrize("eff,names,kind", [((np.nan, 0.0, 0.0), None, "non_finite"), ((1.0, 2.0), None, "wrong_length"),
                                            ((0.0, 0.0, 0.0), NAMES[1], "unknown_arm")])
def test_lockstep_garbage_answer_holds_the_last_valid_command(eff, names, kind):
    st, plant, *_ = make()
    st.lockstep_tick()
    cmd(st, 0, 0, (7.0, 8.0, 9.0))
    cmd(st, 1, 0)
    cmd(st, 0, 1, eff, names)                               # garbage, but it does answer step 1
    cmd(st, 1, 1)
    assert st.reject_kinds == {(0, kind): 1} and st.rejected == [1, 0]
    assert plant.k == 2 and plant.applied[1][0].tolist() == [7.0, 8.0, 9.0]


def test_realtime_starts_its_clock_only_when_every_arm_has_answered_step_0():
    st, plant, clock, log, pubs = make("realtime", n_steps=-1, resend_period=0.5)
    assert st.poll() == 0.005 and st.started and pubs == [0]   # the graph is ready: state 0 goes out
    cmd(st, 1, 0)
    for _ in range(60):                                     # 0.6 s with arm 1 still silent
        clock.t += 0.01
        assert st.poll() == 0.005
    assert plant.k == 0 and st.missing == [0, 0] and st.holds == 0     # nothing integrated, nothing held
    assert pubs == [0, 0] and st.resends == 1               # state 0 re-sent after resend_period
    clock.t += 0.01
    cmd(st, 0, 0, (7.0, 8.0, 9.0))                          # the last arm answers: the clock starts now
    assert ("info", "realtime: every arm answered step 0 0.610 s after it went out; the clock starts") in log.lines
    assert st.poll() == pytest.approx(0.004)
    clock.t += 0.004
    st.poll()
    assert plant.k == 1 and [t.tolist() for t in plant.applied[0]] == [[7.0, 8.0, 9.0], [1.0, 2.0, 3.0]]
    assert st.late == [0, 0] and st.missing == [0, 0]       # both answers of step 0 were on time


def test_realtime_deadlines_and_overruns():
    st, plant, clock, log, pubs = make("realtime", n_steps=-1)
    assert st.poll() == 0.005 and st.started and pubs == [0]   # first tick starts the run
    cmd(st, 0, 0)
    cmd(st, 1, 0)                                           # every arm answered step 0: the clock starts
    clock.t += 0.001
    assert st.poll() == pytest.approx(0.003)               # next deadline at +4 ms
    clock.t += 0.003
    st.poll()
    assert plant.k == 1                                     # a period passed: one step, zero-order hold
    clock.t += 0.1                                          # a 100 ms stall: one step, counted, re-phased
    st.poll()
    assert plant.k == 2 and st.overruns == 1
    assert st.poll() == pytest.approx(0.004)


def test_watchdog_holds_every_arm_about_its_pose_at_the_fault_and_releases_them():
    st, plant, clock, log, pubs = make("realtime", n_steps=-1, watchdog_timeout=0.012, hold_stiffness=(10.0, 10.0, 10.0),
                                       hold_damping=(20.0, 20.0, 5.0), release_periods=1, release_ramp=0)
    st.realtime_tick()                                      # start
    for k in range(8):
        if k < 2 or k >= 6:
            cmd(st, 0, plant.k)
        cmd(st, 1, plant.k)
        if k == 5:
            plant.y[0] += 0.01                              # the held arm is pushed after the fault
        st.realtime_tick()
    assert st.hold == [False, False] and st.missing == [4, 0] and st.q_hold is None
    arm1 = [tau[0].tolist() for tau in plant.applied]
    arm2 = [tau[1].tolist() for tau in plant.applied]
    assert arm1[:4] == [[1.0, 2.0, 3.0]] * 4                # silent for 1, 2 periods: zero-order hold
    hold1 = (-np.array([20.0, 20.0, 5.0]) * [0.1, -0.2, 0.3] + 100.0).tolist()
    hold2 = (-np.array([20.0, 20.0, 5.0]) * [0.4, 0.5, -0.6] + 100.0).tolist()
    assert arm1[4] == hold1                                  # 3rd silent period: held about its pose then
    assert np.allclose(arm1[5], np.array(hold1) + [-0.1, 0.0, 0.0])   # the push is resisted by the stiffness
    assert arm2[4:6] == [hold2] * 2                          # coordinated: the healthy arm is held too
    assert arm1[6] == [1.0, 2.0, 3.0] and arm2[6] == [1.0, 2.0, 3.0]  # commands again once arm 1 is back
    assert [m for lvl, m in log.lines if "safe hold" in m or "released" in m] == [
        "arm1: no commands for 12 ms (3 periods), safe hold (every arm holds its pose at this moment)",
        "arm1: commands resumed, watchdog hold released",
        "safe hold released at step 6 after 0.008 s of holds in all; blending into the commands over 0 periods"]


def test_the_health_report_of_a_silent_arm_is_an_error_while_the_watchdog_holds_it():
    """The arm whose commands stopped is ERROR for as long as it is held; the healthy arm, held with it
    (the hold is coordinated), is not; both are back below ERROR once commands resume."""
    from coop_common import diagnostics as D
    from coop_plant_sim.health import SimHealth
    st, plant, *_ = make("realtime", n_steps=-1, watchdog_timeout=0.012, release_periods=1, release_ramp=0)
    health = SimHealth(st, "plant_sim")
    st.realtime_tick()                                      # start
    levels = []
    for k in range(8):
        if k < 2 or k >= 6:
            cmd(st, 0, plant.k)
        cmd(st, 1, plant.k)
        st.realtime_tick()
        run, arm1, arm2 = health.reports()
        levels.append((run.level, arm1.level, arm2.level, dict(arm1.values)["held"]))
    E, W, O = D.ERROR, D.WARN, D.OK
    assert [lv[:3] for lv in levels] == [(O, O, O), (O, O, O), (O, W, O), (O, W, O), (W, E, O), (W, E, O),
                                         (O, O, O), (O, O, O)], levels
    assert [lv[3] for lv in levels] == ["false"] * 4 + ["true"] * 2 + ["false"] * 2
    assert health.reports()[1].message == "every command valid and in time"


def test_the_watchdog_timeout_changes_at_run_time():
    st, plant, clock, log, pubs = make("realtime", n_steps=-1, watchdog_timeout=0.012)
    st.set("watchdog_timeout", 0.004)
    assert log.lines[-1] == ("info", "step 0: watchdog_timeout = 0.004 (was 0.012), from this step on")
    rt_start(st)
    st.realtime_tick()                                      # step 0 integrated with both answers
    cmd(st, 1, plant.k)
    st.realtime_tick()
    assert st.hold == [True, False]


def test_realtime_late_and_stale_commands():
    st, plant, *_ = make("realtime", n_steps=-1)
    rt_start(st)
    st.realtime_tick()
    st.realtime_tick()                                      # now at step 2
    cmd(st, 0, 1)                                           # answers step 1: late, still used
    assert st.late == [1, 0] and st.cmd_step[0] == 1
    cmd(st, 0, 1)                                           # again: stale
    assert st.reject_kinds == {(0, "stale"): 1}


def test_a_standard_command_answers_the_newest_state_and_the_last_one_received_is_applied():
    """ros2_control's commands name no step: each is taken for the newest state, and a second one in the same period
    replaces the first (JointGroupEffortController applies the last it received); a coop command there is stale."""
    import coop_common.contract as C
    st, plant, *_ = make("realtime", n_steps=-1)
    rt_start(st)
    st.realtime_tick()
    st.realtime_tick()                                      # now at step 2
    stamp = C.step_ns(plant.k, st.period_ns)
    st.command(0, stamp, [1.0, 1.0, 1.0], (), st.gate.run_id, 0, newest=True)
    st.command(0, stamp, [2.0, 2.0, 2.0], (), st.gate.run_id, 0, newest=True)
    assert st.cmd_step[0] == 2 and st.gate.cmd[0].tolist() == [2.0, 2.0, 2.0] and st.reject_kinds == {}
    st.command(0, stamp, [3.0, 3.0, 3.0], (), st.gate.run_id, 0)
    assert st.reject_kinds == {(0, "stale"): 1} and st.gate.cmd[0].tolist() == [2.0, 2.0, 2.0]


def test_divergence_stops_the_run():
    st, plant, clock, log, pubs = make(n_steps=100)
    plant.blow_up_at = 2
    st.lockstep_tick()
    for k in range(5):
        cmd(st, 0, k)
        cmd(st, 1, k)
    assert st.diverged and st.done and plant.k == 2 and pubs == [0, 1]
    assert any(lvl == "error" and "diverged at step 2" in m for lvl, m in log.lines)


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_silent_arm_stops_the_run_with_on_silence_stop(mode):
    st, plant, clock, log, pubs = make(mode, n_steps=-1, silence_timeout=2.0, on_silence="stop")
    tick = st.lockstep_tick if mode == "lockstep" else st.realtime_tick
    tick()
    t0, stopped_at = clock.t, None
    for _ in range(30):                                    # arm 2 answers, arm 1 is dead
        clock.t += 0.1
        cmd(st, 1, plant.k)
        tick()
        if st.done and stopped_at is None:
            stopped_at = clock.t - t0
    assert st.lost and st.done and 2.0 < stopped_at < 2.15
    assert [m for lvl, m in log.lines if lvl == "error"] == [
        f"arm1: no valid command for 2 s (at step {plant.k}); stopping the run (on_silence: stop)"]


def test_a_silent_arm_is_reported_once_with_on_silence_wait_and_the_run_goes_on():
    st, plant, clock, log, pubs = make(n_steps=-1, silence_timeout=2.0, on_silence="wait")
    st.lockstep_tick()
    cmd(st, 1, 0)
    for _ in range(50):
        clock.t += 0.1
        st.lockstep_tick()
    warn = [m for lvl, m in log.lines if "no valid command" in m]
    assert warn == ["arm1: no valid command for 2 s (at step 0); waiting for it (on_silence: wait)"]
    assert not st.done and not st.lost
    cmd(st, 0, 0)                                          # it is back: the run goes on
    assert plant.k == 1
    st.set("on_silence", "stop")                           # a run-time change takes effect
    for _ in range(25):
        clock.t += 0.1
        cmd(st, 0, plant.k)
        st.lockstep_tick()
    assert st.lost and "arm2" in [m for lvl, m in log.lines if lvl == "error"][0]


def _late_run(age, periods, **kw):
    """Realtime ticks where arm 1 always answers the state `age` periods old; arm 2 is on time (both answered step
    0 at the start)."""
    st, plant, clock, log, pubs = make("realtime", n_steps=-1, **kw)
    rt_start(st)
    held = []
    for _ in range(periods):
        if plant.k - age > 0:
            cmd(st, 0, plant.k - age)
        cmd(st, 1, plant.k)
        st.realtime_tick()
        held.append(st.hold[0])
    return st, held, log


@pytest.mark.parametrize("age", [1, 2])
def test_commands_one_or_two_periods_late_are_within_the_delay_margin(age):
    st, held, log = _late_run(age, 100)
    # every answer after step 0 is late (steps 1 .. 99 - age); step 0 was answered at the start
    assert not any(held) and st.late[0] == 99 - age and st.holds == 0 and st.late[1] == 0


def test_commands_beyond_the_delay_margin_put_the_graph_in_the_safe_hold():
    st, held, log = _late_run(3, 30, late_timeout=0.02, watchdog_timeout=0.04)
    first = held.index(True)
    assert first == 7                           # age 3 at the ticks of steps 3 .. 7: 5 in a row, 20 ms
    assert all(held[first:]) and st.holds == 1
    assert any("commands 3+ periods old for 5 periods (20 ms; beyond the 8 ms delay margin), safe hold" in m
               for _, m in log.lines)


def test_a_hold_is_released_only_after_release_periods_of_fresh_commands():
    st, plant, clock, log, pubs = make("realtime", n_steps=-1, watchdog_timeout=0.012, release_periods=10)
    st.realtime_tick()
    for k in range(30):
        if not 3 <= k < 8:
            cmd(st, 0, plant.k)
        cmd(st, 1, plant.k)
        st.realtime_tick()
        if k == 8 + 8:
            assert st.hold[0]                   # 9 fresh periods: still held
    assert not st.hold[0]
    rel = [m for _, m in log.lines if "watchdog hold released" in m]
    assert rel == ["arm1: commands resumed, watchdog hold released"]


# -- identity (coop_common.identity): the run id, the bound instance, one answer per arm per step ---------------
def ident(st, a, k, run="r" * 32, inst=11, eff=(1.0, 2.0, 3.0)):
    st.command(a, k * P, list(eff), NAMES[a], run, inst)


def test_commands_of_another_run_are_rejected_and_never_answer():
    st, plant, *_ = make(run_id="r" * 32)
    st.lockstep_tick()
    ident(st, 0, 0, run="x" * 32)
    ident(st, 0, 0, run="")
    ident(st, 1, 0)
    assert plant.k == 0 and st.reject_kinds == {(0, "foreign_run"): 2}
    ident(st, 0, 0)
    assert plant.k == 1


def test_a_stray_instance_never_counts_while_the_bound_controller_is_alive():
    st, plant, clock, log, _ = make(run_id="r" * 32, rebind_after=0.5)
    st.lockstep_tick()
    ident(st, 0, 0, inst=11)                     # binds arm 1 to instance 11
    for k in range(5):
        ident(st, 0, k, inst=99, eff=(50.0, 50.0, 50.0))   # a stray answering first, on time, every step
        ident(st, 1, k)
        if k:
            ident(st, 0, k, inst=11)
        clock.t += 0.004
    assert plant.k == 5 and st.reject_kinds == {(0, "foreign_instance"): 5}
    assert all(t[0].tolist() == [1.0, 2.0, 3.0] for t in plant.applied)     # only the bound controller's torques


def test_a_restarted_controller_is_bound_once_the_old_instance_is_silent():
    st, plant, clock, log, _ = make(run_id="r" * 32, rebind_after=0.5)
    st.lockstep_tick()
    ident(st, 0, 0, inst=11)
    ident(st, 1, 0)
    clock.t += 0.3
    ident(st, 0, 1, inst=12)                     # 0.3 s after the last command of 11: still foreign
    assert st.reject_kinds == {(0, "foreign_instance"): 1} and st.gate.instances.rebinds == [0, 0]
    clock.t += 0.2
    ident(st, 0, 1, inst=12)                     # 0.5 s: a restart, taken over
    ident(st, 1, 1)
    assert plant.k == 2 and st.gate.instances.bound[0] == 12 and st.gate.instances.rebinds == [1, 0]
    assert any("now bound to instance 0xc (a restart)" in m for _, m in log.lines)
    ident(st, 0, 2, inst=11)                     # the old one, come back, is the stray now
    assert st.reject_kinds[(0, "foreign_instance")] == 2


def test_release_is_a_linear_blend_from_the_hold_into_the_commands_and_holds_are_reported():
    reports = []
    st, plant, clock, log, _ = make("realtime", n_steps=-1, watchdog_timeout=0.004, release_periods=1, release_ramp=3,
                                    hold_stiffness=(0.0, 0.0, 0.0), hold_damping=(0.0, 0.0, 0.0),
                                    on_run_state=lambda *a: reports.append(a))
    rt_start(st)                                 # start: reported (step 0, no hold)
    st.realtime_tick()                           # step 0 integrated with both answers
    st.realtime_tick()                           # silent: held (the fake hold torque is the 100 marker)
    for _ in range(5):
        cmd(st, 0, plant.k, (200.0, 200.0, 200.0))
        cmd(st, 1, plant.k, (200.0, 200.0, 200.0))
        st.realtime_tick()
    arm1 = [t[0][0] for t in plant.applied]
    assert arm1 == [1.0, 100.0, 125.0, 150.0, 175.0, 200.0, 200.0]    # w = 1/4, 2/4, 3/4, then the commands
    period = P * 1e-9
    # every report carries the bound instances (instance 0 here, once each arm's first command bound it) and the
    # rebinds (none); a first binding is not a change of the run state, a rebind is (test_policies, test_faults)
    assert reports == [(0, False, 0.0, 0, False, [None, None], [0, 0]), (1, True, 0.0, 1, False, [0, 0], [0, 0]),
                       (2, False, period, 1, False, [0, 0], [0, 0])]
    st.finish()
    assert reports[-1] == (7, False, period, 1, True, [0, 0], [0, 0])  # the end of the run is reported too
    assert st.held_time == period


def test_a_release_blends_from_the_last_hold_torque_and_a_new_hold_keeps_the_pose_of_its_own_moment():
    """Bumpless both ways: after a release the blend starts from the hold torque last applied (frozen), not from a PD
    about the old pose that would pull back the arms the controllers move on; a hold that engages again in the middle
    of a blend holds the pose of that moment (a stale pose there gave 89 N m steps in the realtime restart test)."""
    st, plant, clock, log, _ = make("realtime", n_steps=-1, watchdog_timeout=0.004, release_periods=1, release_ramp=3,
                                    hold_stiffness=(10.0, 10.0, 10.0), hold_damping=(0.0, 0.0, 0.0))
    rt_start(st)
    st.realtime_tick()                           # step 0 integrated with both answers
    st.realtime_tick()                           # silent: held about q = 0 (fake hold torque 10 (q_hold - q) + 100)
    plant.y[0] = 0.1                             # arm 1, joint 1 pushed while held: the hold pulls back
    st.realtime_tick()
    for q in (0.2, 0.3):                         # commands again: released, blended; the arm moves on
        cmd(st, 0, plant.k, (200.0, 200.0, 200.0))
        cmd(st, 1, plant.k, (200.0, 200.0, 200.0))
        plant.y[0] = q
        st.realtime_tick()
    st.realtime_tick()                           # silent in the middle of the blend: held again, here
    arm1 = [round(float(t[0][0]), 9) for t in plant.applied]
    assert arm1 == [1.0, 100.0, 99.0, 0.75 * 99.0 + 0.25 * 200.0, 0.5 * 99.0 + 0.5 * 200.0, 100.0]
    assert st.holds == 2 and st.q_hold[0][0] == 0.3


def test_lockstep_waits_for_the_recorder_within_the_window_and_gives_up_on_a_dead_one():
    """Flow control: with every arm answered, step k+1 goes out only while k+1 - progress <= flow_window;
    a recorder silent for flow_timeout s is given up on once, with an error line, and the run goes on."""
    st, plant, clock, log, pubs = make(n_steps=100, flow_window=3, flow_timeout=2.0)
    st.lockstep_tick()
    for k in range(3):                                       # no recorder heard of yet: no gating
        cmd(st, 0, k)
        cmd(st, 1, k)
    assert plant.k == 3
    st.on_progress(0)                                        # the recorder has everything up to step 0
    cmd(st, 0, 3)
    cmd(st, 1, 3)
    assert plant.k == 3 and st.deferred and st.flow.waits == 1   # step 4 would be 4 ahead: wait
    clock.t += 0.5
    st.lockstep_tick()
    assert plant.k == 3 and st.resends == 0                  # nobody owes an answer: no re-send either
    st.on_progress(1)                                        # 4 - 1 = 3: allowed
    assert plant.k == 4 and not st.deferred and st.flow.wait_s == 0.5
    cmd(st, 0, 4)
    cmd(st, 1, 4)
    assert plant.k == 4
    clock.t += 2.5                                           # the recorder died
    st.lockstep_tick()
    assert plant.k == 5 and st.flow.off
    assert any(lvl == "error" and "the recorder has made no progress for 2 s" in m for lvl, m in log.lines)
    cmd(st, 0, 5)
    cmd(st, 1, 5)
    assert plant.k == 6                                      # no more waiting


def test_the_health_report_warns_for_rejected_commands_in_the_last_period_and_for_the_hold():
    from coop_common import diagnostics as D
    from coop_plant_sim.health import SimHealth
    st, plant, clock, log, pubs = make()
    health = SimHealth(st, "plant_sim")
    run, arm1, arm2 = health.reports()
    assert (run.name, run.level, run.message) == ("plant_sim: run", D.WARN, "waiting for the graph")
    assert (arm1.name, arm1.hardware_id, arm2.name) == ("plant_sim: arm1 commands", "arm1", "plant_sim: arm2 commands")
    st.lockstep_tick()
    cmd(st, 0, 0, eff=(float("nan"), 0.0, 0.0))
    cmd(st, 0, 0)
    cmd(st, 1, 0)
    run, arm1, arm2 = health.reports()
    assert run.level == D.OK and dict(run.values)["step"] == "1" and run.message == "stepping"
    assert arm1.level == D.WARN and arm1.message == "1 rejected since the last report"
    assert dict(arm1.values)["rejected"] == "1" and arm2.level == D.OK
    run, arm1, arm2 = health.reports()
    assert arm1.level == D.OK and dict(arm1.values)["rejected"] == "1"
    st.diverged = True
    assert health.reports()[0].level == D.ERROR
