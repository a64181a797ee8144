"""`ros2 bag info` for a bag, read through rosbags (an independent reader: what it sees is what other tools see):
a rosbag2 directory in either storage (mcap or sqlite3, named from its metadata.yaml), or a ROS 1 bag file."""
from __future__ import annotations

from pathlib import Path

ROS1_STORAGE = "rosbag (ROS 1)"


def storage_of(bag: Path) -> tuple:
    """(storage id, file names) of a bag, from what rosbag2 wrote next to it (metadata.yaml), or from the file."""
    if bag.is_file():
        return (ROS1_STORAGE if bag.suffix == ".bag" else bag.suffix.lstrip(".")), [bag.name]
    import yaml
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return meta["storage_identifier"], list(meta.get("relative_file_paths") or [])


def info_text(bag: str) -> str:
    """`ros2 bag info` for one bag, read through rosbags (what `ros2 bag info` prints, in its layout)."""
    from rosbags.highlevel import AnyReader
    path = Path(bag)
    try:
        storage, files = storage_of(path)
        with AnyReader([path]) as r:
            conns = sorted(r.connections, key=lambda c: c.topic)
            dur, start, end, n = r.duration, r.start_time, r.end_time, r.message_count
    except Exception as exc:                 # rosbags and yaml raise their own types: one line, never a traceback
        raise ValueError(f"cannot read {bag} with rosbags: {exc}") from None
    size = path.stat().st_size if path.is_file() else sum(f.stat().st_size for f in path.iterdir() if f.is_file())
    lines = [f"Files:             {', '.join(files)}", f"Bag size:          {size / 2**20:.1f} MiB",
             f"Storage id:        {storage}", f"Duration:          {dur / 1e9:.9f}s", f"Start:             {start} (ns)",
             f"End:               {end} (ns)", f"Messages:          {n}", f"Topic information: {len(conns)} topics"]
    lines += [f"  Topic: {c.topic} | Type: {c.msgtype} | Count: {c.msgcount} | Serialization Format: "
              f"{getattr(c.ext, 'serialization_format', 'ros1')}" for c in conns]
    return "\n".join(lines)
