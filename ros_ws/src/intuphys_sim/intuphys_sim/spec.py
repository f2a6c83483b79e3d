"""Settings declared once: default, description, range or choices, and the YAML rule a user's value follows.

launch_ros and `--ros-args -p name:=value` parse every value as YAML, so a user who
types `action_set:=75` gives an INTEGER, `max_force:=10` an INTEGER for a float, and
`scene:=123` an INTEGER for a name. A statically typed declaration would refuse all
of these at start ("expecting type 'STRING'"). Every setting whose meaning survives the
conversion is coerced here (`coerce`): an int for a float or a string, an integral float
for an int; a string quoted as YAML (`"'75'"`) is its content. A bool is never taken for a
number or a name: `true` for a scene is a typo, not a scene.

Plain Python, no ROS: the learning core's config classes use `Range` and `OneOf` too.
intuphys_sim.plumbing.params declares these specs as ROS parameters.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

_INT64 = 2**63 - 1


@dataclasses.dataclass(frozen=True)
class Range:
    """The interval a number must lie in (closed, or open at the low end)."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    integer: bool = False

    def accepts(self, v) -> bool:
        ok_type = isinstance(v, int) if self.integer else isinstance(v, (int, float))
        if isinstance(v, bool) or not ok_type or not math.isfinite(v):
            return False
        return (v > self.low if self.low_open else v >= self.low) and v <= self.high

    def describe(self) -> str:
        kind = "an integer" if self.integer else "a finite number"
        if math.isfinite(self.low) and math.isfinite(self.high):
            return f"{kind} in {'(' if self.low_open else '['}{_num(self.low)}, {_num(self.high)}]"
        if math.isfinite(self.low):
            return f"{kind} {'>' if self.low_open else '>='} {_num(self.low)}"
        if math.isfinite(self.high):
            return f"{kind} <= {_num(self.high)}"
        return kind

    def check(self, name: str, v) -> None:
        if not self.accepts(v):
            raise ValueError(f"{name} must be {self.describe()}, got {v!r}")


@dataclasses.dataclass(frozen=True)
class OneOf:
    """A value that must be one of a few choices."""

    values: tuple

    def accepts(self, v) -> bool:
        return v in self.values

    def describe(self) -> str:
        return "one of " + ", ".join(repr(x) for x in self.values)

    def check(self, name: str, v) -> None:
        if v not in self.values:
            raise ValueError(f"{name} must be one of {self.values}, got {v!r}")


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(x)


@dataclasses.dataclass(frozen=True)
class Spec:
    """One ROS parameter: its default (which fixes its type), description and constraint."""

    default: Any
    description: str
    constraint: Range | OneOf | None = None
    read_only: bool = True


def unquoted(text: str) -> str:
    """A string as its YAML string content: users who learned the YAML rule quote what they mean as text
    (`action_set:="'75'"`), and a launch argument wrapped as a string parameter (ParameterValue, str), or a
    params file value written `"'75'"`, then brings the quotes along. One pair of matching quotes around
    the whole value is taken off; a value with quotes inside it stays as it is."""
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    return text


def coerce(name: str, value, default):
    """The value meant by `value` (as YAML parsed it) for a parameter whose default is `default`.

    Raises ValueError with what was given and what is accepted."""
    def refuse(what):
        raise ValueError(f"parameter {name}: {value!r} ({type(value).__name__}) is not {what}")

    if isinstance(default, bool):
        if not isinstance(value, bool):
            refuse("a bool (true or false)")
        return value
    if isinstance(default, int):
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            refuse("an integer")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            refuse("a number")
        return float(value)
    if isinstance(default, str):
        # 27, 1e-3 typed for a string parameter: YAML made a number of what the user meant as text.
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return str(value)
        if not isinstance(value, str):
            refuse("a string (quote it: name:=\"'value'\")")
        return unquoted(value)
    if isinstance(default, (list, tuple)):
        if isinstance(value, str):  # one topic given where a list is expected
            return [unquoted(value)]
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            refuse("a list of strings")
        return [unquoted(v) for v in value]
    return value


def validate(name: str, value, spec: Spec):
    """Coerced and checked value of one parameter (ValueError if it is not accepted)."""
    value = coerce(name, value, spec.default)
    if spec.constraint is not None:
        spec.constraint.check(name, value)
    return value
