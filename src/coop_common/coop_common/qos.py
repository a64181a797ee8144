"""The QoS of every topic of the graph: one profile per kind of traffic, used by every node and every test.

- STEP: the per-step writers and readers (joint states, estimates, status, ground truth): reliable, KEEP_LAST
  flow.WRITER_DEPTH, so a lockstep sample the recorder has not taken is still in the history (coop_common.flow).
- NEWEST: a realtime controller's reader of its joint states: reliable, KEEP_LAST 1, so a controller that was late
  (stalled, descheduled) answers only the newest state and never works through a backlog of old ones.
- COMMAND: the sim's command readers: reliable, KEEP_ALL, so no command of a flood is dropped uncounted.
- EXCHANGE: a controller's readers of its peers' estimates: reliable, KEEP_ALL, so a foreign writer's flood can
  never evict the bound peer's samples from the reader's history (each one is checked and refused in turn).
- RECORD: the recorder's readers: reliable, KEEP_LAST 1000 (ten writer histories).
- LATCHED: /sim/run, /sim/run_state and /sim/progress, /tf_static and the robot descriptions: reliable, transient
  local, depth 1, so a late joiner gets the last sample (as robot_state_publisher does).
- VIEW: /tf and /markers at viz_rate: reliable, KEEP_LAST 100.
- STREAM: what the live viewer forwards: best effort, KEEP_LAST 10 (it never slows a writer).
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .flow import WRITER_DEPTH

RECORD_DEPTH = 1000
VIEW_DEPTH = 100
STREAM_DEPTH = 10

STEP = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=WRITER_DEPTH,
                  durability=DurabilityPolicy.VOLATILE)
NEWEST = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                    durability=DurabilityPolicy.VOLATILE)
COMMAND = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL)
EXCHANGE = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL)
RECORD = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH)
LATCHED = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST, depth=1)
VIEW = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=VIEW_DEPTH)
STREAM = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH)
DIAGNOSTICS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH)
