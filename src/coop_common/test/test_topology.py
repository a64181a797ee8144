"""topology.py: the communication graphs of N arms."""
import pytest

from coop_common import topology as T
from coop_common.spec import ParameterError


def test_named_graphs():
    assert T.edges(2, "ring") == T.edges(2, "line") == T.edges(2, "complete") == [(1, 2)]   # the paper's one edge
    assert T.edges(4, "ring") == [(1, 2), (1, 4), (2, 3), (3, 4)]
    assert T.edges(4, "line") == [(1, 2), (2, 3), (3, 4)]
    assert len(T.edges(6, "complete")) == 15
    assert T.neighbours(4, "ring") == {1: (2, 4), 2: (1, 3), 3: (2, 4), 4: (1, 3)}
    assert T.neighbours(3, "1-2, 3-2") == {1: (2,), 2: (1, 3), 3: (2,)}


@pytest.mark.parametrize("topo, match", [("1-2,3-4", "not connected: arm"), ("1-5", "not between two different"),
                                          ("1-1", "not between"), ("star", "neither one of"), ("1-2,2", "neither")])
def test_bad_graphs_are_refused(topo, match):
    with pytest.raises(ParameterError, match=match):
        T.edges(4, topo)


def test_peers_must_exist_in_the_layout():
    T.check_peers(3, [1, 2], [1, 2, 3])
    with pytest.raises(ParameterError, match=r"peer\(s\) \[4\] do not exist"):
        T.check_peers(3, [2, 4], [1, 2, 3])
    with pytest.raises(ParameterError, match="arm 5 is not in the sim's layout"):
        T.check_peers(5, [1], [1, 2, 3])
