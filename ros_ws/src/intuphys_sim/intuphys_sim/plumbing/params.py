"""ROS parameters declared once, from intuphys_sim.spec's specs: read-only unless live, ranges and
choices in the descriptor, and the YAML rule applied to what a user typed.

Every parameter is read-only unless the node says it honours a change at run time:
`ros2 param set` on one it would ignore is refused, not silently accepted. Ranges
and choices go into the descriptor (`ros2 param describe` shows them) and are checked
with one message that names the parameter, the value and what is accepted. Parameters are
declared with dynamic typing: intuphys_sim.spec.coerce is the type check (module docstring there).
"""
from __future__ import annotations

import math
import sys
from typing import Any, Callable

from intuphys_sim.spec import _INT64, OneOf, Range, Spec, validate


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
