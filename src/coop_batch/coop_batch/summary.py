"""The summary (coop_analysis.metrics) of a batch run's record."""
from __future__ import annotations

import numpy as np

from coop_analysis.metrics import Run, summarize


def run_to_metrics(rec) -> dict:
    arms = list(rec.get("arms", (1, 2)))
    per = lambda k: {a: rec[f"{k}{a}"] for a in arms}                  # noqa: E731
    r = Run(t=rec["t"], pose=rec["pose"], xd=rec["xd"], internal=rec["internal"][:, 3] if len(rec["t"]) else np.zeros(0),
            q=per("q"), qd=per("qd"), tau=per("tau"), base=per("base"),
            yaw={a: np.array([r.yaw for r in rec[f"res{a}"]], float) for a in arms},
            true_base={a: np.asarray(b) for a, b in zip(arms, rec["true_base"])}, law=rec["law"], variant=rec["variant"],
            arms=tuple(arms), edges=list(rec.get("edges", [])), internal_norm=rec.get("internal_norm"))
    return summarize(r)
