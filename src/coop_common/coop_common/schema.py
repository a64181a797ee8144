"""Complete ros2msg schema text for a message type, as rosbag2 writes it into MCAP:
the type's own .msg text, then each dependency once after a line of 80 '=' and 'MSG: pkg/Type'."""
from __future__ import annotations

import importlib
import os
import re

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
              "uint32", "int64", "uint64", "string", "wstring"}
SEP = "=" * 80


def _msg_path(pkg: str, name: str) -> str:
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory(pkg), "msg", name + ".msg")


def _deps(pkg: str, text: str):
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        typ = line.split()[0]
        base = re.sub(r"(\[.*\]|<=\d+)$", "", typ)
        base = re.sub(r"<=\d+", "", base)
        if base in PRIMITIVES:
            continue
        if base == "Header":
            out.append(("std_msgs", "Header"))
        elif "/" in base:
            parts = base.split("/")
            out.append((parts[0], parts[-1]))
        else:
            out.append((pkg, base))
    return out


def full_text(type_name: str) -> str:
    """type_name: 'pkg/msg/Type' (or 'pkg/Type')."""
    parts = type_name.split("/")
    pkg, name = parts[0], parts[-1]
    root = open(_msg_path(pkg, name)).read()
    seen, order = set(), []

    def visit(p, n, text):
        for dp, dn in _deps(p, text):
            if (dp, dn) in seen:
                continue
            seen.add((dp, dn))
            t = open(_msg_path(dp, dn)).read()
            order.append((dp, dn, t))
            visit(dp, dn, t)

    visit(pkg, name, root)
    chunks = [root.rstrip("\n") + "\n"]
    for dp, dn, t in order:
        chunks.append(f"{SEP}\nMSG: {dp}/{dn}\n{t.rstrip(chr(10))}\n")
    return "".join(chunks)


def type_hash(type_name: str) -> str:
    """The type's RIHS01 type description hash (REP-2011), as rosidl generated it into share/<pkg>/msg/<Type>.json;
    '' if there is none (an interface built without type descriptions)."""
    import json
    parts = type_name.split("/")
    pkg, name = parts[0], parts[-1]
    try:
        path = os.path.join(os.path.dirname(_msg_path(pkg, name)), name + ".json")
        for h in json.load(open(path)).get("type_hashes", []):
            if h.get("type_name") == f"{pkg}/msg/{name}":
                return h.get("hash_string", "")
    except (OSError, ValueError, LookupError):
        pass
    return ""


def get_message(type_name: str):
    """'pkg/msg/Type' -> the generated Python class."""
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise ValueError(f"type '{type_name}' must be 'pkg/msg/Type'")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        raise ValueError(f"unknown message type '{type_name}'") from None


def topic_specs(specs) -> list:
    """['name|pkg/msg/Type', ...] -> [(name, type, class, full schema text)], every one validated (ValueError on the
    first bad one), so a node refuses a bad list before it creates anything (the recorder, the viewer)."""
    out = []
    for spec in specs:
        topic, _, typ = spec.partition("|")
        if not typ:
            raise ValueError(f"topic spec '{spec}' must be 'name|pkg/msg/Type'")
        out.append((topic, typ, get_message(typ), full_text(typ)))
    return out
