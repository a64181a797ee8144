"""The live view over a real graph: `graph.run(live=port)` starts the viewer process next to
the sim, controllers and recorder; a WebSocket client speaking the Foxglove protocol (foxglove.sdk.v1: JSON
serverInfo/advertise/subscribe, binary message data) connects during the run, subscribes to /tf, /markers,
/tf_static and arm 1's URDF, and decodes every message it receives with the advertised ros2msg schema's type."""
import asyncio
import json
import socket
import struct
import threading
import time

import numpy as np

WANT = ("/tf", "/markers", "/tf_static", "/arm1/robot_description", "/object/pose")


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _client(port, running, deadline):
    import websockets
    while True:                                          # the viewer process is starting: retry until it serves
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"])
            break
        except OSError:
            if time.monotonic() > deadline or not running():
                raise
            await asyncio.sleep(0.1)
    got, channels, subs = {t: [] for t in WANT}, {}, {}
    async with ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        while time.monotonic() < deadline:
            try:
                m = await asyncio.wait_for(ws.recv(), 1.0)
            except asyncio.TimeoutError:
                if not running() and all(got.values()):
                    break
                continue
            except websockets.exceptions.ConnectionClosed:      # the run is over: the graph stopped the viewer
                break
            if isinstance(m, str):
                j = json.loads(m)
                if j["op"] == "advertise":
                    new = [c for c in j["channels"] if c["topic"] in WANT and c["topic"] not in channels.values()]
                    for c in new:
                        channels[c["id"]] = c["topic"]
                        subs[len(subs) + 1] = c
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": sid, "channelId": c["id"]} for sid, c in subs.items() if c in new]}))
                continue
            op, sid, log_ns = struct.unpack_from("<BIQ", m)
            assert op == 1                                   # message data
            c = subs[sid]
            got[c["topic"]].append((log_ns, c, bytes(m[13:])))
            if len(got["/tf"]) >= 90 and len(got["/markers"]) >= 90 and all(got.values()):
                break
    return got


def test_a_foxglove_client_receives_decodable_tf_markers_and_urdf_during_a_run(tmp_path):
    """The sim and the controllers batch their telemetry (5 steps a batch), so /object/pose reaches the client only
    because the viewer expands the batches."""
    from coop_bringup import graph
    from coop_common.schema import full_text, get_message
    from coop_plant_sim.frames import urdf
    from coop_plant_sim.params import PlantParams
    from rclpy.serialization import deserialize_message
    port, out = _free_port(), {}
    th = threading.Thread(target=lambda: out.update(result=graph.run(
        duration=6.0, name="live", bag_root=str(tmp_path), timeout=240, progress=False, live=port,
        telemetry_batch=5)))
    th.start()
    try:
        got = asyncio.run(_client(port, th.is_alive, time.monotonic() + 150))
    finally:
        th.join()
    bag, codes, _ = out["result"]
    assert codes.get("viewer") == 0 and all(c == 0 for n, c in codes.items() if n != "graph"), codes
    print({t: len(v) for t, v in got.items()})
    assert len(got["/tf"]) >= 45 and len(got["/markers"]) >= 45, {t: len(v) for t, v in got.items()}   # >= 15 views
    viewer_log = open(f"{bag}.logs/viewer.log").read()
    for topic, msgs in got.items():
        assert msgs, f"nothing received on {topic}; the viewer's log:\n{viewer_log[-3000:]}"
        c = msgs[0][1]
        assert c["encoding"] == "cdr" and c["schemaEncoding"] == "ros2msg"
        assert c["schema"] == full_text(c["schemaName"])        # what Foxglove needs to decode it
    decode = lambda topic: [deserialize_message(d, get_message(c["schemaName"])) for _, c, d in got[topic]]  # noqa: E731
    tfs = decode("/tf")
    frames = {t.child_frame_id for m in tfs for t in m.transforms}
    assert {"object", "arm1_gripper", "arm2_gripper", "arm1_base_estimate", "arm2_base_estimate"} <= frames
    stamps = [t for t, _, _ in got["/tf"]]
    assert stamps == sorted(stamps) and stamps[-1] > 0           # log times are sim time, in order
    marks = {(mk.ns, mk.id) for m in decode("/markers") for mk in m.markers}
    assert {("disc", 0), ("trail", 0), ("internal_force", 0), ("estimate", 1), ("estimate", 2)} <= marks
    static = decode("/tf_static")[0].transforms[0]                 # latched: sent again to a late subscriber
    assert (static.header.frame_id, static.child_frame_id) == ("world", "plane")
    assert decode("/arm1/robot_description")[0].data == urdf(1, dict(PlantParams().arms)[1])
    xs = [t.transform.translation.x for m in tfs for t in m.transforms if t.child_frame_id == "object"]
    assert np.ptp(xs) > 1e-3                                     # the disc moved on the circle while we watched
    poses = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in decode("/object/pose")]
    assert len(poses) >= 10 and poses == sorted(poses), poses[:20]   # from the batches, in step order
