"""Declare parameters on a node with descriptions, and read them back type-checked.

Float parameters (and float arrays) accept integers too (`duration: 15`, `K_P: [8000, 8000, 3000]`),
the usual YAML pitfall; anything else of the wrong type is a clear start-up error.
"""
from __future__ import annotations


from rcl_interfaces.msg import ParameterDescriptor


def declare(node, name, default, description):
    value = list(default) if isinstance(default, tuple) else default
    is_float = isinstance(value, float) or (isinstance(value, list) and value and isinstance(value[0], float))
    if isinstance(value, list):
        value = [float(v) for v in value] if is_float else value
    desc = ParameterDescriptor(description=description, dynamic_typing=is_float)
    got = node.declare_parameter(name, value, desc).value
    if not is_float:
        return got
    try:
        if isinstance(value, list):
            if isinstance(got, (str, bytes, bool)) or not hasattr(got, "__len__") or any(isinstance(v, bool) for v in got):
                raise TypeError
            return [float(v) for v in got]
        if isinstance(got, bool):
            raise TypeError
        return float(got)
    except (TypeError, ValueError):
        raise ValueError(f"parameter '{name}' must be {'a list of numbers' if isinstance(value, list) else 'a number'}"
                         f", got {got!r}") from None
