#!/usr/bin/env python3
"""What a connected live view costs a realtime graph (issue #28: at most 2x the late commands of a run without it;
bench/live_view.json): the same 250 Hz realtime run (sim, 2 controllers, recorder), without the viewer and with
`graph --live` and a Foxglove-protocol client subscribed to every channel, interleaved `--pairs` times in one run.
Late commands, holds and held time from each bag's own summary; each run has a wall-clock limit.

  python bench/live_view.py [--pairs 3] [--duration 14]
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import struct
import tempfile
import threading
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _client(port, running, counts):
    """Subscribe to every channel the viewer advertises and count what arrives, until the run is over."""
    import websockets
    while running():
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"])
            break
        except OSError:
            await asyncio.sleep(0.1)
    else:
        return
    async with ws:
        subs = {}
        while running():
            try:
                m = await asyncio.wait_for(ws.recv(), 1.0)
            except asyncio.TimeoutError:
                continue
            except websockets.exceptions.ConnectionClosed:
                break
            if isinstance(m, str):
                j = json.loads(m)
                if j["op"] == "advertise":
                    new = [c for c in j["channels"] if c["id"] not in subs.values()]
                    start = len(subs) + 1
                    subs.update({start + i: c["id"] for i, c in enumerate(new)})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": start + i, "channelId": c["id"]} for i, c in enumerate(new)]}))
                continue
            op, sid, _ = struct.unpack_from("<BIQ", m)
            counts[sid] = counts.get(sid, 0) + 1


def one_run(name, d, duration, live):
    from coop_analysis.metrics import load_bag, summarize
    from coop_bringup import graph
    out, counts = {}, {}
    port = _free_port() if live else None
    th = threading.Thread(target=lambda: out.update(result=graph.run(
        duration=duration, name=name, bag_root=d, mode="realtime", timeout=duration * 4 + 120, progress=False,
        live=port)))
    th.start()
    if live:
        asyncio.run(_client(port, th.is_alive, counts))
    th.join()
    bag, codes, _ = out["result"]
    tm = summarize(load_bag(bag))["timing"]
    return {"late": int(sum(tm["late_commands"])), "missing": int(sum(tm["missing_commands"])),
            "holds": int(tm.get("holds", 0)), "held_s": float(tm.get("held_time", 0.0)),
            "codes_ok": all(c == 0 for n, c in codes.items() if n != "graph"), "client_messages": sum(counts.values())}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--duration", type=float, default=14.0)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "live_view.json"))
    a = ap.parse_args()
    runs = {"no_viewer": [], "live_with_client": []}
    with tempfile.TemporaryDirectory() as d:
        for i in range(a.pairs):
            for name, live in (("no_viewer", False), ("live_with_client", True)):
                r = one_run(f"{name}_{i}", d, a.duration, live)
                runs[name].append(r)
                print(f"bench: {name} #{i}: {r}", flush=True)
    med = {k: float(np.median([r["late"] for r in v])) for k, v in runs.items()}
    R = {"runs": runs, "median_late": med, "ratio": med["live_with_client"] / max(med["no_viewer"], 1.0),
         "target": "a realtime 250 Hz run with a connected client has at most 2x the late commands of one without",
         "_machine": {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpus": os.cpu_count(),
                      "loadavg": os.getloadavg()}}
    R["met"] = R["ratio"] <= 2.0 and all(r["codes_ok"] for v in runs.values() for r in v) and all(
        r["client_messages"] > 0 for r in runs["live_with_client"])
    json.dump(R, open(a.out, "w"), indent=2)
    print(json.dumps({k: v for k, v in R.items() if k != "runs"}, indent=1))


if __name__ == "__main__":
    main()
