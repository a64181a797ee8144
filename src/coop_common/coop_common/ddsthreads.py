"""The middleware's share of the real-time thread layout (coop_common.rtsched), as Fast DDS's own XML thread settings,
so each DDS thread gets its scheduling when Fast DDS creates it; and the discovery range that leaves a loopback-only
profile as it is written (`local_discovery_range`). No rclpy.

For a node at `realtime_priority` P > 1, the default participant profile gets:
- its transports as explicit descriptors (UDPv4 and shared memory, or UDPv4 alone when FASTDDS_BUILTIN_TRANSPORTS
  says so; `useBuiltinTransports` false), each with `default_reception_threads` at SCHED_FIFO P - 1: the receive
  threads wake the loop thread without ever preempting it. Fast DDS 2.14 parses the participant's
  `builtin_transports_reception_threads` but does not pass it through the DDS layer that rmw_fastrtps uses
  (QosConverters copies the other thread settings, not that one), so the descriptors are the way that works;
- `timed_events_thread` (heartbeats, lease checks), `builtin_controllers_sender_thread` (asynchronous writers),
  `discovery_server_thread` and `security_log_thread`: normal scheduling (SCHED_OTHER), so nothing that can spin or
  poll runs at a FIFO priority.
What the base profile already sets is kept: its thread settings, and its transports if it chooses them. Its own
descriptors (`userTransports`, as in config/fastdds.xml) each get `default_reception_threads` unless they set it;
a base that asks for the builtin transports (`useBuiltinTransports` alone) is left as it is. The user's explicit
choice wins. The base is the profile file the
process would have used (FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE), so its other settings
(heartbeats, leases) are unchanged. `rtsched.apply` still checks every thread by name afterwards.
"""
from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET

NS = "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"
SCHED_OTHER = 0                          # Fast DDS takes the POSIX policy numbers (sched.h)
SCHED_FIFO = 1
NORMAL_THREADS = ("timed_events_thread", "builtin_controllers_sender_thread", "discovery_server_thread",
                  "security_log_thread")
RECEIVE_THREADS = "default_reception_threads"        # of each transport descriptor
ENV_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


TRANSPORTS = {"DEFAULT": (("coop_udp", "UDPv4"), ("coop_shm", "SHM")), "UDPv4": (("coop_udp", "UDPv4"),)}


def settings(priority: int) -> dict:
    """{thread element: (policy, priority)} for a loop at FIFO `priority`; {} when there is nothing to set.
    RECEIVE_THREADS stands for each transport's `default_reception_threads`."""
    if priority <= 1:                    # no room below the loop thread: rtsched leaves the receive threads normal
        return {}
    out = {name: (SCHED_OTHER, 0) for name in NORMAL_THREADS}
    out[RECEIVE_THREADS] = (SCHED_FIFO, priority - 1)
    return out


def _thread(parent, tag: str, policy: int, prio: int):
    el = ET.SubElement(parent, _q(tag))
    ET.SubElement(el, _q("scheduling_policy")).text = str(policy)
    ET.SubElement(el, _q("priority")).text = str(prio)


def _q(tag: str) -> str:
    return f"{{{NS}}}{tag}"


def with_threads(base_xml: str | None, priority: int, builtin: str = "DEFAULT") -> str:
    """The profiles document `base_xml` (None: an empty one) with `settings(priority)` in its default participant
    profile (created if it has none). `builtin`: FASTDDS_BUILTIN_TRANSPORTS (which transports to describe; another
    value leaves the transports as they are). ValueError if `base_xml` is not a Fast DDS profiles document."""
    ET.register_namespace("", NS)
    try:
        root = ET.fromstring(base_xml) if base_xml else ET.Element(_q("profiles"))
    except ET.ParseError as exc:
        raise ValueError(f"not XML: {exc}") from exc
    root = _profiles(root)
    if root is None:
        raise ValueError("no <profiles> element in the Fast DDS namespace")
    part = _default_participant(root)
    if part is None:
        part = ET.SubElement(root, _q("participant"), profile_name="coop_realtime_participant",
                             is_default_profile="true")
    rtps = part.find(_q("rtps"))
    if rtps is None:
        rtps = ET.SubElement(part, _q("rtps"))
    wanted = settings(priority)
    for name, (policy, prio) in wanted.items():
        if name != RECEIVE_THREADS and rtps.find(_q(name)) is None:
            _thread(rtps, name, policy, prio)
    if not wanted:
        return ET.tostring(root, encoding="unicode", xml_declaration=True)
    users = rtps.find(_q("userTransports"))
    if users is not None:                # the base's own descriptors: each gets the receive threads it does not set
        descriptors = _descriptors(root)
        for tid in {t.text for t in users.findall(_q("transport_id"))}:
            d = descriptors.get(tid)
            if d is not None and d.find(_q(RECEIVE_THREADS)) is None:
                _thread(d, RECEIVE_THREADS, *wanted[RECEIVE_THREADS])
    elif rtps.find(_q("useBuiltinTransports")) is None and builtin in TRANSPORTS:
        descriptors = root.find(_q("transport_descriptors"))
        if descriptors is None:
            descriptors = ET.Element(_q("transport_descriptors"))
            root.insert(0, descriptors)
        ids = ET.SubElement(rtps, _q("userTransports"))
        for tid, kind in TRANSPORTS[builtin]:
            d = ET.SubElement(descriptors, _q("transport_descriptor"))
            ET.SubElement(d, _q("transport_id")).text = tid
            ET.SubElement(d, _q("type")).text = kind
            _thread(d, RECEIVE_THREADS, *wanted[RECEIVE_THREADS])
            ET.SubElement(ids, _q("transport_id")).text = tid
        ET.SubElement(rtps, _q("useBuiltinTransports")).text = "false"
    return ET.tostring(root, encoding="unicode", xml_declaration=True)


def install(priority: int, environ=None) -> str | None:
    """Write the merged profile of this process (before rclpy.init) and point FASTRTPS_DEFAULT_PROFILES_FILE at it;
    return its path, or None when there is nothing to set. OSError/ValueError: the base profile cannot be read."""
    env = os.environ if environ is None else environ
    if not settings(priority):
        return None
    base_path = next((env[v] for v in ENV_VARS if env.get(v)), None)
    base = None
    if base_path:
        with open(base_path, encoding="utf-8") as f:
            base = f.read()
    text = with_threads(base, priority, env.get("FASTDDS_BUILTIN_TRANSPORTS", "DEFAULT") or "DEFAULT")
    fd, path = tempfile.mkstemp(prefix=f"coop_fastdds_{os.getpid()}_", suffix=".xml")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = path
    env.pop("FASTDDS_DEFAULT_PROFILES_FILE", None)
    return path


def local_discovery_range(environ=None) -> str:
    """ROS_AUTOMATIC_DISCOVERY_RANGE for a graph kept on this host: SYSTEM_DEFAULT when the process's Fast DDS
    profile confines its default participant to UDPv4 on the loopback interface (config/fastdds.xml), LOCALHOST
    otherwise. With LOCALHOST rmw_fastrtps appends its own shared-memory and UDPv4 transports to the profile's, so a
    profile that keeps traffic on the loopback alone needs SYSTEM_DEFAULT to be taken as it is written."""
    env = os.environ if environ is None else environ
    path = next((env[v] for v in ENV_VARS if env.get(v)), None)
    if path is None:
        return "LOCALHOST"
    try:
        with open(path, encoding="utf-8") as f:
            root = ET.fromstring(f.read())
    except (OSError, ET.ParseError):
        return "LOCALHOST"
    root = _profiles(root)
    part = None if root is None else _default_participant(root)
    rtps = None if part is None else part.find(_q("rtps"))
    if rtps is None or rtps.findtext(_q("useBuiltinTransports"), "").strip() != "false":
        return "LOCALHOST"
    used = [t.text for t in rtps.findall(f"{_q('userTransports')}/{_q('transport_id')}")]
    descriptors = _descriptors(root)
    if used and all(_on_loopback_alone(descriptors.get(tid)) for tid in used):
        return "SYSTEM_DEFAULT"
    return "LOCALHOST"


def _profiles(root):
    """The <profiles> element of a Fast DDS XML document (itself, or inside <dds>), or None."""
    if root.tag == _q("dds"):
        root = root.find(_q("profiles"))
    return root if root is not None and root.tag == _q("profiles") else None


def _default_participant(profiles):
    """The <participant is_default_profile="true"> of a <profiles> element, or None."""
    return next((p for p in profiles.findall(_q("participant")) if p.get("is_default_profile") == "true"), None)


def _descriptors(profiles) -> dict:
    """{transport_id: <transport_descriptor>} of a <profiles> element."""
    path = f"{_q('transport_descriptors')}/{_q('transport_descriptor')}"
    return {d.findtext(_q("transport_id")): d for d in profiles.findall(path)}


def _on_loopback_alone(descriptor) -> bool:
    """A UDPv4 transport descriptor whose interface whitelist names loopback addresses only."""
    if descriptor is None or descriptor.findtext(_q("type")) != "UDPv4":
        return False
    allowed = [a.text or "" for a in descriptor.findall(f"{_q('interfaceWhiteList')}/{_q('address')}")]
    return bool(allowed) and all(a.startswith("127.") for a in allowed)
