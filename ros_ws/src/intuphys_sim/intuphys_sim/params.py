"""ROS parameters declared once: default, description, range or choices, read-only, and the YAML rule.

launch_ros and `--ros-args -p name:=value` parse every value as YAML, so a user who
types `action_set:=75` gives an INTEGER, `max_force:=10` an INTEGER for a float, and
`scene:=123` an INTEGER for a name. A statically typed declaration would refuse all
of these at start ("expecting type 'STRING'"). Here every parameter whose meaning
survives the conversion is declared with dynamic typing and coerced (`coerce`):
an int for a float or a string, an integral float for an int. A bool is never taken
for a number or a name: `true` for a scene is a typo, not a scene.

Every parameter is read-only unless the node says it honours a change at run time:
`ros2 param set` on one it would ignore is refused, not silently accepted. Ranges
and choices go into the descriptor (`ros2 param describe` shows them) and are checked
here with one message that names the parameter, the value and what is accepted.

No rclpy import at module level: the core's config classes use `Range` and `OneOf`.
"""
from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any, Callable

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


def descriptor(spec: Spec):
    """The rcl_interfaces ParameterDescriptor of a spec (range or choices included)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    c = spec.constraint
    # Typed dynamically so that the YAML rule cannot refuse what a user meant (module docstring);
    # coerce() is the type check, with a message that says what is accepted.
    d.dynamic_typing = True
    if isinstance(c, Range):
        if c.integer or (isinstance(spec.default, int) and not isinstance(spec.default, bool)):
            low = int(c.low) + (1 if c.low_open else 0) if math.isfinite(c.low) else -_INT64
            high = int(c.high) if math.isfinite(c.high) else _INT64
            d.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
        else:
            low = c.low if math.isfinite(c.low) else -sys.float_info.max
            high = c.high if math.isfinite(c.high) else sys.float_info.max
            d.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
        d.additional_constraints = c.describe()
    elif isinstance(c, OneOf):
        d.additional_constraints = c.describe()
    return d


def declare(node, specs: dict[str, Spec], prefix: str = "",
            on_change: Callable[[str, Any], None] | None = None) -> dict[str, Any]:
    """Declare `specs` on `node`; return {name: validated value}.

    The returned dict stays live: a run-time change of a parameter that is not read-only
    is validated the same way (a bad one is refused with the reason) and written into it,
    then `on_change(name, value)` is called."""
    from rcl_interfaces.msg import ParameterDescriptor

    values: dict[str, Any] = {}
    for name, spec in specs.items():
        full = descriptor(spec)
        # Declared first without range and read-only, so that a bad value given at start is
        # refused by our check (which names the parameter and what it accepts), not by rclpy's
        # "out of range Min: 0.0, Max: 1.797e+308"; then the full descriptor goes on.
        bare = ParameterDescriptor(description=full.description, dynamic_typing=full.dynamic_typing)
        raw = node.declare_parameter(prefix + name, spec.default, bare).value
        values[name] = validate(prefix + name, raw, spec)
        if type(values[name]) is not type(raw) or values[name] != raw:
            # `ros2 param get` must show what the node uses ('75', not 75 or "'75'"): store the coerced value.
            from rclpy.parameter import Parameter

            node.set_parameters([Parameter(prefix + name, value=values[name])])
        node.set_descriptor(prefix + name, full)
    live = {prefix + n: n for n, s in specs.items() if not s.read_only}
    if live:
        from rcl_interfaces.msg import SetParametersResult

        def on_set(params):
            checked = {}
            for p in params:
                if p.name in live:
                    try:
                        checked[live[p.name]] = validate(p.name, p.value, specs[live[p.name]])
                    except ValueError as err:
                        return SetParametersResult(successful=False, reason=str(err))
            values.update(checked)
            for n, v in checked.items():
                if on_change:
                    on_change(n, v)
            return SetParametersResult(successful=True)

        node.add_on_set_parameters_callback(on_set)
    return values
