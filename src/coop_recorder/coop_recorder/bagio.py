"""rosbag2-style MCAP bag directories: writing (recorder, batch runner) and reading (analysis).

Layout, as rosbag2 (Jazzy) writes it:  bags/<name>/<name>_0.mcap  +  bags/<name>/metadata.yaml
MCAP: profile 'ros2', schema 'pkg/msg/Type' with encoding 'ros2msg' and the full dependency text,
message encoding 'cdr', channel metadata 'offered_qos_profiles', zstd-compressed chunks.
No rclpy import here: callers pass CDR bytes in (rclpy.serialization.serialize_message).
"""
from __future__ import annotations

import json
import os
import shutil

import yaml
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

ROS_DISTRO = "jazzy"

_INF = "\n    sec: 9223372036\n    nsec: 854775807"
DEFAULT_QOS_YAML = (                   # rosbag2 version-9 encoding: enum names, not the version-8 integers
    "- history: keep_last\n  depth: 100\n  reliability: reliable\n  durability: volatile\n"
    f"  deadline:{_INF}\n  lifespan:{_INF}\n  liveliness: automatic\n  liveliness_lease_duration:{_INF}\n"
    "  avoid_ros_namespace_conventions: false\n")


class BagExistsError(FileExistsError):
    pass


def check_bag_name(name: str) -> str:
    """A bag name: one directory name (no path separator, not '.' or '..'), so the bag lands inside its root."""
    if not name or "/" in name or os.sep in name or name in (".", ".."):
        raise ValueError(f"bag name '{name}' must be one directory name inside the bag root (no '/', not '..')")
    return name


def check_bag_root(root: str) -> str:
    """A bag root: a directory, or a path that can be created as one."""
    if os.path.exists(root) and not os.path.isdir(root):
        raise ValueError(f"bag root '{root}' is not a directory")
    return root


class BagWriter:
    """Write a bag directory. Never overwrites: an existing directory is an error."""

    def __init__(self, bag_dir: str, chunk_size: int = 256 * 1024, min_free_bytes: int = 16 * 1024 * 1024,
                 file_name: str | None = None):
        self.dir = os.path.abspath(bag_dir)
        if os.path.exists(self.dir):
            raise BagExistsError(f"bag '{self.dir}' already exists; refusing to overwrite it (choose another run name)")
        parent = os.path.dirname(self.dir)
        if not os.path.isdir(parent):
            raise OSError(f"bag parent directory '{parent}' does not exist")
        if not os.access(parent, os.W_OK):
            raise PermissionError(f"bag parent directory '{parent}' is not writable")
        free = shutil.disk_usage(parent).free
        if free < min_free_bytes:
            raise OSError(f"only {free / 1e6:.1f} MB free under '{parent}', need {min_free_bytes / 1e6:.1f} MB")
        os.mkdir(self.dir)
        self.name = os.path.basename(self.dir)
        self.file_name = file_name or f"{self.name}_0.mcap"
        self.f = open(os.path.join(self.dir, self.file_name), "wb")
        self.w = Writer(self.f, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self.w.start(profile="ros2", library="coop_recorder")
        self.schemas = {}
        self.channels = {}       # topic -> (channel id, type)
        self.counts = {}
        self.first_ns = None
        self.last_ns = None
        self.closed = False

    def add_topic(self, topic: str, type_name: str, schema_text: str, qos_yaml: str = DEFAULT_QOS_YAML,
                  type_hash: str = ""):
        """`qos_yaml`: the publishers' QoS profiles as rosbag2 v9 YAML text (`qos_yaml(profile)`); `type_hash`: the
        type's RIHS01 hash (schema.type_hash)."""
        if topic in self.channels:
            return self.channels[topic][0]
        if type_name not in self.schemas:
            self.schemas[type_name] = self.w.register_schema(name=type_name, encoding="ros2msg",
                                                             data=schema_text.encode())
        cid = self.w.register_channel(topic=topic, message_encoding="cdr", schema_id=self.schemas[type_name],
                                      metadata={"offered_qos_profiles": qos_yaml, "topic_type_hash": type_hash})
        self.channels[topic] = (cid, type_name, qos_yaml, type_hash)
        self.counts[topic] = 0
        return cid

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None):
        cid = self.channels[topic][0]
        self.w.add_message(channel_id=cid, log_time=int(log_time_ns), data=data,
                           publish_time=int(publish_time_ns if publish_time_ns is not None else log_time_ns),
                           sequence=self.counts[topic])
        self.counts[topic] += 1
        self.first_ns = log_time_ns if self.first_ns is None else min(self.first_ns, log_time_ns)
        self.last_ns = log_time_ns if self.last_ns is None else max(self.last_ns, log_time_ns)

    def flush(self):
        """Close the open chunk and push it to the OS, so a kill -9 loses at most what came after."""
        self.w.flush()
        self.f.flush()

    def close(self, custom_data: dict | None = None):
        if self.closed:
            return
        self.closed = True
        info = self.metadata(custom_data or {})
        # rosbag2's MCAP storage keeps the same metadata in the file, as a 'rosbag2' metadata record
        self.w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(info["rosbag2_bagfile_information"],
                                                                              sort_keys=False),
                                        "ros_distro": ROS_DISTRO})
        self.w.finish()
        self.f.close()
        tmp = os.path.join(self.dir, "metadata.yaml.tmp")
        with open(tmp, "w") as f:
            yaml.safe_dump(info, f, sort_keys=False)
        os.replace(tmp, os.path.join(self.dir, "metadata.yaml"))

    def metadata(self, custom_data: dict) -> dict:
        """metadata.yaml as rosbag2 Jazzy writes it (version 9: QoS profiles as a list of mappings with enum names)."""
        start = self.first_ns or 0
        dur = (self.last_ns - start) if self.last_ns is not None else 0
        total = sum(self.counts.values())
        topics = [{"topic_metadata": {"name": t, "type": typ, "serialization_format": "cdr",
                                      "offered_qos_profiles": yaml.safe_load(qos) or [],
                                      "type_description_hash": th},
                   "message_count": self.counts[t]} for t, (_, typ, qos, th) in self.channels.items()]
        return {"rosbag2_bagfile_information": {
            "version": 9, "storage_identifier": "mcap",
            "duration": {"nanoseconds": int(dur)}, "starting_time": {"nanoseconds_since_epoch": int(start)},
            "message_count": total, "topics_with_message_count": topics,
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": int(start)},
                       "duration": {"nanoseconds": int(dur)}, "message_count": total}],
            "custom_data": {k: custom_value(v) for k, v in custom_data.items()}, "ros_distro": ROS_DISTRO}}


def custom_value(v) -> str:
    """One value of the bag's custom_data, a string map as in rosbag2: text as it is, anything else as JSON (`false`,
    `{"/arm1/joint_states": 3}`), so any reader can parse it back."""
    return v if isinstance(v, str) else json.dumps(v, sort_keys=True)


def qos_yaml(q) -> str:
    """A publisher's QoS profile (rclpy QoSProfile) in rosbag2's version-9 YAML: policies by their lower-case enum
    names (keep_last, reliable, transient_local, automatic, ...), as rosbag2 Jazzy and rosbags' v9 writer write them."""
    def dur(d):
        ns = d.nanoseconds
        return f"\n    sec: {ns // 10**9}\n    nsec: {ns % 10**9}"
    name = lambda e: e.name.lower()                         # noqa: E731
    return (f"- history: {name(q.history)}\n  depth: {q.depth}\n  reliability: {name(q.reliability)}\n"
            f"  durability: {name(q.durability)}\n  deadline:{dur(q.deadline)}\n  lifespan:{dur(q.lifespan)}\n"
            f"  liveliness: {name(q.liveliness)}\n  liveliness_lease_duration:{dur(q.liveliness_lease_duration)}\n"
            f"  avoid_ros_namespace_conventions: {str(bool(q.avoid_ros_namespace_conventions)).lower()}\n")


def mcap_path(bag: str) -> str:
    """The .mcap file of a bag directory (or the file itself)."""
    if os.path.isfile(bag):
        return bag
    files = sorted(p for p in os.listdir(bag) if p.endswith(".mcap"))
    if not files:
        raise FileNotFoundError(f"no .mcap file in bag '{bag}'")
    return os.path.join(bag, files[0])


def _summary(f):
    """The file's MCAP summary, or None when the writer died before writing it."""
    try:
        return make_reader(f).get_summary()
    except Exception:           # noqa: BLE001 - missing or truncated footer
        return None
    finally:
        f.seek(0)


def _intact_records(f):
    """Every record of an MCAP file in file order, stopping quietly at a truncated tail."""
    from mcap.stream_reader import StreamReader
    try:
        yield from StreamReader(f, skip_magic=False, emit_chunks=False).records
    except Exception:           # noqa: BLE001 - truncated tail: stop at the last intact record
        return


def read_raw(bag: str):
    """Yield (topic, schema name, log_time_ns, cdr bytes) in file order (per topic: publish order); a bag
    whose writer was killed (no summary) is read sequentially up to the damage."""
    from mcap.records import Channel, Message, Schema
    with open(mcap_path(bag), "rb") as f:
        if _summary(f) is not None:
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):   # callers key by stamp
                yield channel.topic, schema.name, message.log_time, message.data
            return
        schemas, channels = {}, {}
        for rec in _intact_records(f):
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                ch = channels[rec.channel_id]
                yield ch.topic, schemas[ch.schema_id].name, rec.log_time, rec.data


def read_schemas(bag: str) -> dict:
    """Schema records by name: from the summary, or by a sequential scan when there is none."""
    from mcap.records import Schema
    with open(mcap_path(bag), "rb") as f:
        summary = _summary(f)
        if summary is not None:
            return {s.name: s for s in summary.schemas.values()}
        return {rec.name: rec for rec in _intact_records(f) if isinstance(rec, Schema)}


def is_complete(bag: str) -> bool:
    """A bag whose recorder finished: metadata.yaml written and the MCAP summary (index) present."""
    if os.path.isdir(bag) and not os.path.exists(os.path.join(bag, "metadata.yaml")):
        return False
    with open(mcap_path(bag), "rb") as f:
        return _summary(f) is not None


def reindex(bag: str) -> dict:
    """Rewrite a crashed bag (recorder killed: no MCAP summary, no metadata.yaml) into a complete one, like
    `ros2 bag reindex`: every intact message, in file order, into a new indexed MCAP with metadata.yaml, so every
    reader (rosbags, mcap, ros2 bag) opens it. The damaged file is kept beside it as `<file>.damaged`; nothing is
    deleted. Returns {"messages": n, "topics": {...}, "kept": path of the damaged file}."""
    from mcap.records import Channel, Message, Schema
    bag = os.path.abspath(bag.rstrip("/"))
    src = mcap_path(bag)
    if is_complete(bag):
        raise ValueError(f"bag '{bag}' is complete (summary and metadata.yaml present); nothing to reindex")
    tmp = bag + ".reindex.tmp"
    if os.path.exists(tmp):
        shutil.rmtree(tmp)
    out = BagWriter(tmp, min_free_bytes=0, file_name=os.path.basename(src))   # the name it will have in the bag
    schemas, channels, n = {}, {}, 0
    try:
        with open(src, "rb") as f:
            for rec in _intact_records(f):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    ch = channels[rec.channel_id]
                    sc = schemas[ch.schema_id]
                    out.add_topic(ch.topic, sc.name, sc.data.decode(),
                                  ch.metadata.get("offered_qos_profiles", DEFAULT_QOS_YAML),
                                  ch.metadata.get("topic_type_hash", ""))
                    out.write(ch.topic, rec.data, rec.log_time, rec.publish_time)
                    n += 1
        for ch in channels.values():                              # topics that never carried a message
            sc = schemas[ch.schema_id]
            out.add_topic(ch.topic, sc.name, sc.data.decode(), ch.metadata.get("offered_qos_profiles", DEFAULT_QOS_YAML),
                          ch.metadata.get("topic_type_hash", ""))
        out.close({"reindexed_from": os.path.basename(src)})
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    kept = src + ".damaged"
    os.replace(src, kept)
    os.replace(os.path.join(tmp, out.file_name), src)
    os.replace(os.path.join(tmp, "metadata.yaml"), os.path.join(bag, "metadata.yaml"))
    shutil.rmtree(tmp, ignore_errors=True)
    return {"messages": n, "topics": dict(out.counts), "kept": kept}
