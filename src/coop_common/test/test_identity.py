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


def test_a_controller_loses_its_arm_only_after_it_owned_it():
    from coop_common.identity import Ownership
    joined = Ownership(9)                          # a restart that sees the old instance 7 still bound
    assert not joined.update(7) and not joined.update(0) and joined.lost_to is None
    assert not joined.update(9) and joined.owned    # the sim rebound the arm to it
    assert joined.update(5) and joined.lost_to == 5 # then to someone else: lost, said once
    assert not joined.update(5)
