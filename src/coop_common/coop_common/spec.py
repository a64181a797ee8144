"""One spec per parameter: default, type, range, description and unit, in one place. No rclpy.

A spec either stands alone (`Spec(...)`) or sits in a dataclass field's metadata (`field(default=...,
metadata=doc("...", unit="m", lo=0))`), so a core's dataclass carries its own parameter documentation
and the node derives its declarations from it (`specs_of`). `Spec.check` is the one validation: the
node uses it at start-up and for every run-time change, the batch runner for its scenarios.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, is_dataclass
import math


# rcl_interfaces/ParameterValue: its `type` -> (type name, the field that holds a value of that type)
PARAMETER_VALUE_FIELDS = {1: ("boolean", "bool_value"), 2: ("integer", "integer_value"), 3: ("double", "double_value"),
                          4: ("string", "string_value"), 5: ("byte array", "byte_array_value"),
                          6: ("boolean array", "bool_array_value"), 7: ("integer array", "integer_array_value"),
                          8: ("double array", "double_array_value"), 9: ("string array", "string_array_value")}


def parameter_value(value):
    """The plain value of a ParameterValue message (arrays as lists), None when it is not set."""
    kind = PARAMETER_VALUE_FIELDS.get(int(value.type))
    if kind is None:
        return None
    v = getattr(value, kind[1])
    return list(v.tolist() if hasattr(v, "tolist") else v) if int(value.type) >= 5 else v


class ParameterError(ValueError):
    """A parameter is invalid (raised at start-up, before anything runs, or for a rejected change)."""


@dataclass(frozen=True)
class Spec:
    name: str
    default: object
    description: str
    unit: str = ""
    lo: float | None = None        # lower bound (inclusive unless lo_open)
    hi: float | None = None        # upper bound (inclusive)
    lo_open: bool = False
    choices: tuple = ()
    length: int | None = None      # arrays: exact length (None: the default's length; -1: any)
    read_only: bool = True
    optional: bool = False         # an array that may be left empty ([] = "not given")
    elem: str = ""                 # arrays: element type "int" | "float" | "str" (needed for an empty default)

    @property
    def kind(self) -> str:
        d = self.default
        if isinstance(d, bool):
            return "bool"
        if isinstance(d, int):
            return "int"
        if isinstance(d, float):
            return "float"
        if isinstance(d, str):
            return "str"
        if isinstance(d, (list, tuple)):
            elem = self.elem or ("str" if d and all(isinstance(v, str) for v in d) else
                                 "int" if d and all(isinstance(v, int) and not isinstance(v, bool) for v in d)
                                 else "float")
            return f"{elem}_array"
        raise TypeError(f"parameter '{self.name}': unsupported default {d!r}")

    def bounds_text(self) -> str:
        parts = []
        if self.choices:
            parts.append("one of " + ", ".join(str(c) for c in self.choices))
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"<= {self.hi:g}")
        n = self._length()
        if n is not None:
            parts.append(f"{n} values")
        return "; ".join(parts)

    def full_description(self) -> str:
        return self.description + (f" [{self.unit}]" if self.unit else "")

    def _length(self):
        if self.kind not in ("float_array", "int_array", "str_array") or self.length == -1:
            return None
        return self.length if self.length is not None else len(self.default)

    def _fail(self, value, why):
        raise ParameterError(f"parameter '{self.name}' = {value!r}: {why}")

    def _number(self, v, integer: bool):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self._fail(v, "must be an integer" if integer else "must be a number")
        if integer and not isinstance(v, int):
            self._fail(v, "must be an integer")
        v = int(v) if integer else float(v)
        if not integer and not math.isfinite(v):
            self._fail(v, "must be finite")
        if self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo):
            self._fail(v, f"must be {'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None and v > self.hi:
            self._fail(v, f"must be <= {self.hi:g}")
        return v

    def check(self, value):
        """The value, coerced to the spec's type (ints accepted for floats), or ParameterError."""
        k = self.kind
        if k == "bool":
            if not isinstance(value, bool):
                self._fail(value, "must be true or false")
            out = value
        elif k in ("int", "float"):
            out = self._number(value, k == "int")
        elif k == "str":
            if not isinstance(value, str):
                self._fail(value, "must be a string")
            out = value
        else:
            if isinstance(value, (str, bytes, bool)) or not hasattr(value, "__len__"):
                self._fail(value, "must be a list")
            n = self._length()
            if self.optional and len(value) == 0:
                return ()
            if n is not None and len(value) != n:
                self._fail(list(value), f"needs {n} values, got {len(value)}")
            if k == "str_array":
                if not all(isinstance(v, str) for v in value):
                    self._fail(list(value), "must be a list of strings")
                out = tuple(value)
            else:
                out = tuple(self._number(v, k == "int_array") for v in value)
        if self.choices and out not in self.choices:
            self._fail(value, "must be one of " + ", ".join(str(c) for c in self.choices))
        return out


def doc(description: str, unit: str = "", **kw) -> dict:
    """Dataclass field metadata that makes the field a parameter spec (see `specs_of`)."""
    return {"spec": dict(description=description, unit=unit, **kw)}


def specs_of(obj, prefix: str = "") -> list:
    """Specs of every documented field of a dataclass (instance values become the defaults); nested
    dataclasses become `prefix.field.sub`."""
    if not is_dataclass(obj):
        raise TypeError(f"{obj!r} is not a dataclass")
    out = []
    for f in fields(obj):
        value = getattr(obj, f.name) if not isinstance(obj, type) else f.default
        if is_dataclass(value):
            out += specs_of(value, f"{prefix}{f.name}.")
            continue
        meta = f.metadata.get("spec")
        if meta is None:
            continue
        default = list(value) if isinstance(value, tuple) else value
        out.append(Spec(name=prefix + f.name, default=default, **meta))
    return out


def check_all(specs, values: dict) -> dict:
    """Validate a {name: value} mapping against specs: unknown names are refused with the valid list."""
    table = {s.name: s for s in specs}
    unknown = sorted(set(values) - set(table))
    if unknown:
        raise ParameterError(f"unknown parameter(s) {unknown}; valid: {sorted(table)}")
    return {n: table[n].check(v) for n, v in values.items()}
