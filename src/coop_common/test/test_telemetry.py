import pytest

from coop_common.telemetry import BATCH_RATE_HZ, Batcher, BatchError, batch_problem, default_batch, expand


def _fill(b, steps, first=0):
    """Two entries per step, as a node adds them; the batches handed out."""
    out = []
    for k in range(first, first + steps):
        b.add(k, "/a", bytes([k % 256]) * 3, 1000 + k)
        b.add(k, "/b", bytes([k % 256]) * (k % 4), 2000 + k)
        ready = b.end_step()
        if ready is not None:
            out.append(ready)
    return out


def test_a_batch_leaves_every_n_steps_and_expands_into_the_messages_in_their_order():
    b = Batcher(10)
    batches = _fill(b, 35)
    batches.append(b.flush())                           # the partial batch at the end: steps 30..34
    assert [x.first_step for x in batches] == [0, 10, 20, 30]
    assert b.flush() is None and b.sent == 4 and b.entries == 70
    got = [e for x in batches for e in expand(x.topics, x.offsets, x.publish_ns, bytes(x.data))]
    want = [e for k in range(35) for e in (("/a", bytes([k]) * 3, 1000 + k), ("/b", bytes([k]) * (k % 4), 2000 + k))]
    assert got == want                                  # nothing lost, reordered or altered; empty entries too


def test_a_batch_of_one_step_is_every_step():
    b = Batcher(1)
    assert [x.first_step for x in _fill(b, 3)] == [0, 1, 2]
    assert b.end_step() is None                          # a step without telemetry sends nothing


@pytest.mark.parametrize("topics, offsets, stamps, data, why", [
    (["/a"], [0], [1], b"", "1 topics need 2 offsets"),
    (["/a"], [0, 1], [], b"x", "1 publish times"),
    (["/a"], [1, 1], [1], b"x", "offsets run from 1"),
    (["/a"], [0, 2], [1], b"x", "the data has 1 bytes"),
    (["/a", "/b"], [0, 2, 1], [1, 2], b"x", "entry 1 (/b) ends at 1 before it starts at 2"),
])
def test_a_malformed_batch_is_refused_whole(topics, offsets, stamps, data, why):
    with pytest.raises(BatchError, match=why.replace("(", r"\(").replace(")", r"\)")):
        expand(topics, offsets, stamps, data)


def test_an_empty_batch_has_no_entries_and_a_batch_spans_at_least_one_step():
    assert expand([], [0], [], b"") == []
    with pytest.raises(ValueError):
        Batcher(0)


def test_the_graph_batches_about_100_times_a_second_in_realtime_and_never_in_lockstep():
    assert BATCH_RATE_HZ == 100.0
    assert [default_batch("realtime", r) for r in (100.0, 250.0, 500.0, 1000.0)] == [1, 2, 5, 10]
    assert default_batch("realtime", 50.0) == 1 and default_batch("lockstep", 1000.0) == 1


def test_a_lockstep_batch_must_stay_below_the_flow_window_and_realtime_or_no_window_takes_any():
    assert batch_problem("lockstep", 50, 49) is None
    assert "telemetry_batch 50 must stay below flow_window 50" in batch_problem("lockstep", 50, 50)
    assert batch_problem("lockstep", 0, 500) is None                   # flow control off: nothing waits
    assert batch_problem("realtime", 50, 500) is None                  # realtime never waits for the recorder
