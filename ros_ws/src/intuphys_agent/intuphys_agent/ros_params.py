"""ROS parameters from the core's config dataclasses: declared once, described, validated.

Every leaf field of a config dataclass becomes one ROS parameter named by its
dotted path (`dqn.lr`, `motivator.upper_bound`, ...), with the field's default,
its type (inferred from the default, so a wrong type is refused by rclpy) and its
docstring as the description (`ros2 param describe /actor dqn.lr`). The values
read back go through the dataclass's own `from_dict`/`validate`, so a bad value
fails at start with the config's message.

No rclpy import: the node passes itself in.
"""
from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import textwrap


@functools.lru_cache(maxsize=None)
def field_docs(cls) -> dict[str, str]:
    """The docstrings written under each field of a dataclass (CleanRL style)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError):
            continue
        body = tree.body[0].body
        for node, nxt in zip(body, body[1:]):
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) \
                    and isinstance(nxt, ast.Expr) and isinstance(getattr(nxt, "value", None), ast.Constant) \
                    and isinstance(nxt.value.value, str):
                docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


def flatten(config, prefix: str = "") -> dict[str, tuple[object, str]]:
    """{dotted name: (default, description)} for every leaf field of a dataclass instance."""
    out: dict[str, tuple[object, str]] = {}
    docs = field_docs(type(config))
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        name = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            out.update(flatten(value, name + "."))
        else:
            out[name] = (value, docs.get(f.name, ""))
    return out


def declare_config(node, config, skip=(), prefix: str = "") -> object:
    """Declare every leaf of `config` as a ROS parameter `<prefix><dotted name>` of `node`;
    return the config built (and validated) from the values."""
    from rcl_interfaces.msg import ParameterDescriptor

    values = {}
    for name, (default, description) in flatten(config).items():
        if name in skip:
            continue
        values[name] = node.declare_parameter(prefix + name, default,
                                              ParameterDescriptor(description=description)).value
    return type(config).from_dict(values)
