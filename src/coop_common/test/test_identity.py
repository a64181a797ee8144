"""identity.py: run ids, the first-run-id binding, the sim's per-arm instance gate (fake clock)."""
from coop_common.identity import InstanceGate, RunBinding, new_instance, new_run_id


def test_run_ids_and_instances_are_random_and_well_formed():
    ids = {new_run_id() for _ in range(100)}
    assert len(ids) == 100 and all(len(i) == 32 and int(i, 16) >= 0 for i in ids)
    inst = {new_instance() for _ in range(100)}
    assert len(inst) == 100 and all(0 < i < 2 ** 63 for i in inst)


def test_the_first_run_id_seen_binds_and_every_other_is_rejected_and_counted():
    b = RunBinding()
    assert not b.bound and not b.accept("")              # an empty id never binds
    assert b.accept("a" * 32) and b.bound and b.run_id == "a" * 32
    assert b.accept("a" * 32)
    assert not b.accept("b" * 32) and not b.accept("")
    assert b.rejected == 3 and b.foreign == {"b" * 32, ""}
    assert not b.bind("c" * 32) and b.run_id == "a" * 32


class Clock:
    t = 0.0

    def __call__(self):
        return self.t


def test_instance_gate_binds_rejects_strays_and_rebinds_after_silence():
    c = Clock()
    g = InstanceGate(2, rebind_after=0.5, clock=c)
    assert g.admit(0, 7) == "bound" and g.admit(0, 7) == "ok"
    g.heard(0)
    c.t = 0.49
    assert g.admit(0, 8) == "foreign"                    # the bound one is alive (0.49 s < 0.5 s)
    g.heard(0)                                           # ... and speaks again at 0.49 s
    c.t = 0.9
    assert g.admit(0, 8) == "foreign"                    # 0.41 s since
    c.t = 1.0
    assert g.admit(0, 8) == "rebound" and g.bound == [8, None] and g.rebinds == [1, 0]
    assert g.admit(0, 7) == "foreign"                    # the old instance has become the stray
    assert g.admit(1, 7) == "bound"                      # arms are independent


def test_a_silent_instance_still_on_the_graph_is_never_replaced_one_that_left_is():
    from coop_common.identity import InstanceGate
    t, writers = [0.0], [1]
    g = InstanceGate(1, 2.0, lambda: t[0], lambda a: writers[0])
    assert g.admit(0, 7) == "bound"
    t[0], writers[0] = 5.0, 2                      # silent for 5 s, but its writer is still matched (a stalled one)
    assert g.admit(0, 8) == "still_there" and g.bound == [7] and g.held_off == [1]
    writers[0] = 1                                 # its participant's lease expired: only the new writer is left
    assert g.admit(0, 8) == "rebound" and g.bound == [8] and g.rebinds == [1]
    assert g.admit(0, 7) == "foreign"              # the old one back from the dead: it lost the arm


def test_a_controller_loses_its_arm_only_when_it_is_rebound_to_another_instance_after_it_joined():
    from coop_common.identity import Ownership
    original = Ownership(7)
    assert not original.update(0, 0) and not original.update(7, 0)   # the run state at start, then a hold change
    assert original.update(9, 1) and original.lost_to == 9              # rebound to 9 while 7 was stalled: lost
    assert not original.update(9, 1)                                    # said once
    joined = Ownership(9)                          # the restart, joining while the old instance 7 is still shown bound
    assert not joined.update(7, 0) and not joined.update(7, 0)          # a hold change before its rebind: not a loss
    assert not joined.update(9, 1) and joined.lost_to is None           # rebound to it
    assert joined.update(5, 2) and joined.lost_to == 5                  # then to a third one: lost
