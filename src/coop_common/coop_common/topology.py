"""Communication graphs of N arms (docs/control.md D7). No rclpy.

An arm i hears the estimates of its neighbours N(i), and e_s,i is the degree-normalised Laplacian
sum over them (coop_annr_controller.laws.sync_error). Graphs are undirected and unweighted (a_ij = 1):
an edge means both arms exchange estimates. For N = 2 every topology is the paper's single edge.

    complete   every pair
    ring       1-2-..-N-1
    line       1-2-..-N
    explicit   "1-2,2-3,3-1" (an edge list)
"""
from __future__ import annotations

from coop_common.spec import ParameterError

TOPOLOGIES = ("complete", "ring", "line")


def edges(n: int, topology: str = "complete") -> list:
    """Edges (i, j), i < j, of the named topology on arms 1..n, or of an explicit list "i-j,k-l"."""
    if not (isinstance(n, int) and n >= 2):
        raise ParameterError(f"a communication graph needs at least 2 arms, got {n!r}")
    if topology == "complete":
        out = [(i, j) for i in range(1, n + 1) for j in range(i + 1, n + 1)]
    elif topology == "ring":
        out = sorted({tuple(sorted((i, i % n + 1))) for i in range(1, n + 1)})
    elif topology == "line":
        out = [(i, i + 1) for i in range(1, n)]
    else:
        out = parse_edges(topology, n)
    check_connected(n, out)
    return out


def parse_edges(text: str, n: int) -> list:
    out = set()
    for part in str(text).replace(" ", "").split(","):
        try:
            i, j = (int(v) for v in part.split("-"))
        except ValueError:
            raise ParameterError(f"topology: '{text}' is neither one of {TOPOLOGIES} nor an edge list like "
                                 f"'1-2,2-3'") from None
        if not (1 <= i <= n and 1 <= j <= n) or i == j:
            raise ParameterError(f"topology: edge {part} is not between two different arms of 1..{n}")
        out.add((min(i, j), max(i, j)))
    return sorted(out)


def neighbours(n: int, topology: str = "complete") -> dict:
    """{arm: tuple of its neighbours, ascending}."""
    nb = {a: [] for a in range(1, n + 1)}
    for i, j in edges(n, topology):
        nb[i].append(j)
        nb[j].append(i)
    return {a: tuple(sorted(v)) for a, v in nb.items()}


def check_connected(n: int, edge_list) -> None:
    """Refuse a graph on which the base errors cannot reach consensus (docs/control.md D7)."""
    seen, todo = {1}, [1]
    while todo:
        a = todo.pop()
        for i, j in edge_list:
            for x, y in ((i, j), (j, i)):
                if x == a and y not in seen:
                    seen.add(y)
                    todo.append(y)
    missing = sorted(set(range(1, n + 1)) - seen)
    if missing:
        raise ParameterError(f"the communication graph {list(edge_list)} is not connected: arm(s) {missing} cannot "
                             f"be reached from arm 1")


def check_peers(arm: int, peers, arms) -> None:
    """A controller's peer list against the sim's layout (`arms`, from its RunInfo)."""
    arms = set(int(a) for a in arms)
    if arm not in arms:
        raise ParameterError(f"arm {arm} is not in the sim's layout (arms {sorted(arms)})")
    bad = sorted(set(int(p) for p in peers) - arms)
    if bad:
        raise ParameterError(f"arm {arm}: peer(s) {bad} do not exist in the sim's layout (arms {sorted(arms)})")
