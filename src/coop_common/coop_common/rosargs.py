"""A node's parameters as rcl reads them from its command line, without rclpy: the `-p name:=value` arguments of its
`--ros-args` sections and its `--params-file`s. The nodes check their command line with it (params.check_overrides),
and `graph` reads the parameters it gives each node with it."""
from __future__ import annotations

import yaml


def _ros_args(argv):
    """(argument, the one after it or None) for each argument inside `argv`'s `--ros-args` sections."""
    inside = False
    args = list(argv or [])
    for i, a in enumerate(args):
        if a == "--ros-args":
            inside = True
        elif a == "--":
            inside = False
        elif inside:
            yield a, args[i + 1] if i + 1 < len(args) else None


def command_line_values(argv, node_name: str) -> dict:
    """{name: value} of the `-p name:=value` (or `--param`) arguments in `argv`'s `--ros-args` sections that apply
    to `node_name`, each value read as rcl reads it (YAML)."""
    out = {}
    for a, value in _ros_args(argv):
        if a in ("-p", "--param") and value is not None and ":=" in value:
            name, _, text = value.partition(":=")
            target, _, param = name.rpartition(":")
            if target and target != node_name:
                continue
            try:
                out[param] = yaml.safe_load(text)
            except yaml.YAMLError:
                out[param] = text
    return out


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def params_file_values(path: str) -> dict:
    """{name: value} of a params file's `ros__parameters`, nested names joined with '.' (`trajectory.type`), every
    section's (`/**` and node-named ones) in file order."""
    with open(path) as f:
        doc = yaml.safe_load(f) or {}
    out = {}
    for section in doc.values():
        out.update(_flatten((section or {}).get("ros__parameters", {})))
    return out


def argv_values(argv, node_name: str) -> dict:
    """{name: value} rcl gives `node_name` from its whole command line: every `--params-file` of its `--ros-args`
    sections in order, then the `-p` arguments, which win."""
    out = {}
    for a, path in _ros_args(argv):
        if a == "--params-file" and path is not None:
            out.update(params_file_values(path))
    out.update(command_line_values(argv, node_name))
    return out
