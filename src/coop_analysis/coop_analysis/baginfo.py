"""`ros2 bag info` for a bag, read through rosbags (an independent reader: what it sees is what other tools see)."""
from __future__ import annotations


def info_text(bag: str) -> str:
    """`ros2 bag info` for one bag, read through rosbags (what `ros2 bag info` prints, in its layout)."""
    from pathlib import Path
    from rosbags.highlevel import AnyReader
    try:
        with AnyReader([Path(bag)]) as r:
            conns = sorted(r.connections, key=lambda c: c.topic)
            dur, start, end, n = r.duration, r.start_time, r.end_time, r.message_count
            size = sum(f.stat().st_size for f in Path(bag).iterdir() if f.is_file())
            lines = [f"Files:             {', '.join(sorted(p.name for p in Path(bag).glob('*.mcap')))}",
                     f"Bag size:          {size / 2**20:.1f} MiB", "Storage id:        mcap",
                     f"Duration:          {dur / 1e9:.9f}s", f"Start:             {start} (ns)",
                     f"End:               {end} (ns)", f"Messages:          {n}",
                     f"Topic information: {len(conns)} topics"]
            lines += [f"  Topic: {c.topic} | Type: {c.msgtype} | Count: {c.msgcount} | Serialization Format: cdr"
                      for c in conns]
    except Exception as exc:                 # rosbags raises its own types: one line, never a traceback
        raise ValueError(f"cannot read {bag} with rosbags: {exc}") from None
    return "\n".join(lines)
