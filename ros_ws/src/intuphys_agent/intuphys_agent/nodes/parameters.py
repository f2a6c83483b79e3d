"""ROS parameters from the core's config dataclasses: declared once, described, validated.

Every leaf field of a config dataclass becomes one ROS parameter named by its
dotted path (`dqn.lr`, `motivator.upper_bound`, ...), with the field's default,
its docstring as the description and the field's range or choices
(`ros2 param describe /actor dqn.lr`), read-only. Values typed on the command line
follow the YAML rule (intuphys_sim.spec: `dqn.lr:=1` is a float, `action_set:=75`
the string '75'). The values read back go through the dataclass's own
`from_dict`/`validate`, so a bad value fails at start with the config's message.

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
    return {name: (spec.default, spec.description) for name, spec in specs(config, prefix).items()}


def specs(config, prefix: str = "") -> dict:
    """{dotted name: intuphys_sim.spec.Spec} for every leaf field: default, docstring, the
    field's range or choices (the config class's CONSTRAINTS). Read-only: a node builds its
    networks and buffers from these once, so a change at run time would be ignored."""
    from intuphys_sim.spec import Spec

    out = {}
    docs = field_docs(type(config))
    constraints = getattr(config, "CONSTRAINTS", {})
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        name = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            out.update(specs(value, name + "."))
        else:
            out[name] = Spec(value, docs.get(f.name, ""), constraints.get(f.name))
    return out


def declare_config(node, config, skip=(), prefix: str = "") -> object:
    """Declare every leaf of `config` as a ROS parameter `<prefix><dotted name>` of `node`;
    return the config built (and validated) from the values."""
    from intuphys_sim.plumbing.params import declare

    wanted = {name: spec for name, spec in specs(config).items() if name not in skip}
    return type(config).from_dict(declare(node, wanted, prefix=prefix))


# Parameter files are keyed `/**/<node>`, not `<node>`: rcl applies a bare key only to a node in the
# root namespace, so under `-r __ns:=/env0` (one simulator per environment) a `simulator:` section
# is silently ignored and every parameter falls back to its default. `/**/simulator` matches a node
# named simulator in any namespace. Measured with rclpy 7.1 (tests/graph/test_envs.py): a bare key
# still applies without a namespace (old user files keep working there); when a file has both a
# `/**/simulator` and a `/env0/simulator` section, the later one in the file wins for that node.
ANY_NAMESPACE = "/**/"


def section_key(node: str) -> str:
    """The key of `node`'s section in a parameter file: `/**/<node>` (any namespace)."""
    return ANY_NAMESPACE + node


def node_of_key(key: str) -> str:
    """The node name a section key is for: `/**/actor` and `actor` are `actor`; a full name
    (`/env0/simulator`) stays as it is."""
    return key[len(ANY_NAMESPACE):] if key.startswith(ANY_NAMESPACE) else key


def read_sections(data: dict | None) -> dict[str, dict]:
    """{node: ros__parameters} of a parsed parameter file, `/**/node` and `node` alike (in file order,
    the later section updating the earlier)."""
    out: dict[str, dict] = {}
    for key, section in (data or {}).items():
        out.setdefault(node_of_key(str(key)), {}).update((section or {}).get("ros__parameters", {}) or {})
    return out


def node_skips() -> dict[str, tuple[str, ...]]:
    """The AgentConfig prefixes the actor and predictor nodes do not declare: their roles' UNUSED, the lists
    the nodes themselves skip (one definition, core.roles)."""
    from intuphys_agent.core.roles import ActorRole, PredictorRole

    return {"actor": ActorRole.UNUSED, "predictor": PredictorRole.UNUSED}


def preset_params(name: str) -> dict[str, dict]:
    """A core preset (core.presets) as ROS parameters, {node: {parameter: value}}, with the values
    the graph can run (the preset's GRAPH_EXCEPTIONS): each field goes to every node that declares it."""
    from intuphys_agent.core import AgentConfig
    from intuphys_agent.core.presets import preset_overrides

    overrides = preset_overrides(name, graph=True)
    declared = {node: {k for k in flatten(AgentConfig()) if not k.startswith(skip)}
                for node, skip in node_skips().items()}
    declared["motivator"] = {f"motivator.{k}" for k in flatten(AgentConfig().motivator)}
    out: dict[str, dict] = {}
    for key, value in overrides.items():
        nodes = [node for node, names in declared.items() if key in names]
        if not nodes:
            raise ValueError(f"preset {name!r}: no node declares {key!r}")
        for node in nodes:
            out.setdefault(node, {})[key] = value
    return out


def preset_file_text(name: str) -> str:
    """The ROS parameter file of a preset (config/presets/<name>.yaml, installed; the launch file's
    `preset:=<name>`). Generated: `python -m intuphys_agent.nodes.parameters --write-presets`."""
    import yaml

    from intuphys_agent.core.presets import GRAPH_EXCEPTIONS, PRESETS

    head = [f"# Preset {name!r} as ROS parameters: generated from intuphys_agent/core/presets.py by",
            "# `python -m intuphys_agent.nodes.parameters --write-presets`; do not edit (a test compares them).",
            "# The launch file applies it on top of params_file: `preset:=" + name + "`.",
            "# Sections are keyed /**/<node>, so they apply in any namespace."]
    for key, value in GRAPH_EXCEPTIONS.get(name, {}).items():
        head.append(f"# Graph exception: {key} = {value!r} (the preset's {PRESETS[name][key].value!r} needs the "
                    "no-ROS loop).")
    if name == "none":
        # A parameter file must set something: checkpoint_dir, which the launch file sets after it anyway.
        head.append("# No overrides: each section sets checkpoint_dir, which the launch file overrides in turn.")
        body = {section_key(node): {"ros__parameters": {"checkpoint_dir": ""}}
                for node in ("actor", "motivator", "predictor")}
    else:
        body = {section_key(node): {"ros__parameters": params} for node, params in preset_params(name).items()}
    return "\n".join(head) + "\n" + yaml.safe_dump(body, sort_keys=True)


if __name__ == "__main__":
    import pathlib
    import sys

    from intuphys_agent.core.presets import PRESETS

    if sys.argv[1:] != ["--write-presets"]:
        sys.exit("usage: python -m intuphys_agent.nodes.parameters --write-presets")
    folder = pathlib.Path(__file__).resolve().parents[2] / "config" / "presets"  # the package root, in the source tree
    folder.mkdir(exist_ok=True)
    for preset in ("none", *PRESETS):
        (folder / f"{preset}.yaml").write_text(preset_file_text(preset))
        print(folder / f"{preset}.yaml")
