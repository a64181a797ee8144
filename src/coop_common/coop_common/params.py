"""Declare `Spec`s on a node with rclpy's own ParameterDescriptor, read them back validated, and
accept or refuse run-time changes (the generate_parameter_library style, without code generation).

* type: floats (and float arrays) are declared with dynamic typing so that YAML integers are accepted
  (`duration: 15`), then coerced; anything else of the wrong type is a clear error;
* range: `FloatingPointRange` / `IntegerRange` on scalars where a range exists (what `ros2 param
  describe` shows); `Spec.check` enforces it for every type, arrays included;
* read_only: everything that cannot change while running. rclpy refuses a change to it with the
  reason "Trying to set a read-only parameter"; the rest goes through `watch`, which validates the new
  value against its spec and applies it, or refuses it with the spec's reason.
"""
from __future__ import annotations

import difflib
import math
import sys


from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter

from .rosargs import command_line_values
from .spec import ParameterError, Spec

_ARRAY_TYPES = {"int_array": Parameter.Type.INTEGER_ARRAY, "float_array": Parameter.Type.DOUBLE_ARRAY,
                "str_array": Parameter.Type.STRING_ARRAY}


def descriptor(spec: Spec) -> ParameterDescriptor:
    k = spec.kind
    d = ParameterDescriptor(description=spec.full_description(), read_only=spec.read_only,
                            additional_constraints=spec.bounds_text(),
                            dynamic_typing=k in ("float", "float_array"))
    if spec.lo is not None or spec.hi is not None:
        lo = -math.inf if spec.lo is None else spec.lo
        hi = math.inf if spec.hi is None else spec.hi
        if k == "float":
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        elif k == "int" and math.isfinite(lo) and math.isfinite(hi):
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    return d


def declare(node, specs) -> dict:
    """Declare every spec on `node`; return {name: validated value}. Raises ParameterError."""
    out = {}
    for spec in specs:
        default = spec.default
        if isinstance(default, tuple):
            default = list(default)
        if spec.kind == "float_array":
            default = [float(v) for v in default]
        d = descriptor(spec)
        if isinstance(default, list) and not default:
            default = _ARRAY_TYPES[spec.kind]            # an empty array needs its type spelled out (and then
            d.dynamic_typing = False                     # rclpy refuses dynamic typing: a float array stays one)
        try:
            value = node.declare_parameter(spec.name, default, d).value
        except (ParameterException, TypeError, ValueError) as exc:   # wrong type or out of range
            raise ParameterError(f"parameter '{spec.name}': {exc} (expected: {spec.bounds_text() or spec.kind})") \
                from None
        if value is None and spec.kind.endswith("_array"):
            value = []
        out[spec.name] = spec.check(value)
    return out


def _same(a, b) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def check_overrides(node, argv=None) -> None:
    """Every parameter given on the command line or in a params file for this node is one it declares: an unknown
    name (a typo such as `ratee`, a gain of another law) is a ParameterError naming the valid ones. And a `-p`
    value took effect: rcl keeps a params file's value when a `-p` value has another type (`-p rate:=fast` over
    a file's `rate: 250.0`), which is an error here, not a fallback to the file."""
    for name, given in command_line_values(sys.argv if argv is None else argv, node.get_name()).items():
        if name in node._parameters and not _same(node.get_parameter(name).value, given):
            raise ParameterError(f"parameter '{name}': -p {name}:={given!r} has the wrong type for it (the value in "
                                 f"effect would be {node.get_parameter(name).value!r})")
    declared = set(node._parameters)
    unknown = sorted(set(node._parameter_overrides) - declared)
    if not unknown:
        return
    hints = []
    for name in unknown:
        close = difflib.get_close_matches(name, sorted(declared), n=3)
        hints.append(f"'{name}'" + (f" (did you mean {', '.join(close)}?)" if close else ""))
    raise ParameterError(f"unknown parameter {'; '.join(hints)}; this node's parameters: {', '.join(sorted(declared))}")


def watch(node, specs, apply) -> None:
    """Accept run-time changes to the non-read-only `specs`: each new value is checked against its
    spec, all of them before any is applied; then `apply(name, value)` makes each take effect."""
    table = {s.name: s for s in specs if not s.read_only}

    def on_set(params):
        checked = []
        for p in params:
            spec = table.get(p.name)
            if spec is None:
                continue                                    # read-only ones are refused by rclpy itself
            try:
                checked.append((p.name, spec.check(p.value)))
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        for name, value in checked:
            apply(name, value)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
