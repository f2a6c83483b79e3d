"""Evaluate a launch file with the test-only launch/launch_ros stand-ins, as `ros2 launch` would.

    launch = evaluate(path, ["scene:=six_objects", "actions:=75"])
    launch.processes   # what would be started: full command lines, parameter files, respawn
    launch.event_handlers

Mirrors ros2launch's parse_launch_arguments() (api.py: `name:=value`, split at the first
':=', the last one of a name wins), load_python_launch_file_as_module() +
generate_launch_description(), and the LaunchService's visit of the entities in order
(each action visited only if its condition holds). Processes are not started here: the
tests start Process.cmd themselves.
"""
from __future__ import annotations

import dataclasses
import importlib.util
import pathlib

import launch

# pytest.ini puts this folder on the path; a real `launch` ahead of it would be tested instead of the shim.
SHIM = pathlib.Path(__file__).resolve().parent
assert pathlib.Path(launch.__file__).resolve().is_relative_to(SHIM), \
    f"`launch` resolved to {launch.__file__}, not the shim (tests/launchshim first on the path: pytest.ini)"


def parse_launch_arguments(arguments) -> dict[str, str]:
    parsed = {}
    for argument in arguments:
        count = argument.count(":=")
        if count == 0 or argument.startswith(":=") or (count == 1 and argument.endswith(":=")):
            raise RuntimeError(f"malformed launch argument '{argument}', expected format '<name>:=<value>'")
        name, value = argument.split(":=", maxsplit=1)
        parsed[name] = value
    return parsed


def load(path):
    """The LaunchDescription of a Python launch file."""
    path = pathlib.Path(path)
    spec = importlib.util.spec_from_file_location(path.name.replace(".", "_"), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


@dataclasses.dataclass
class Launch:
    description: launch.LaunchDescription
    context: launch.LaunchContext

    @property
    def processes(self):
        return self.context.processes

    @property
    def event_handlers(self):
        return self.context.event_handlers

    def process(self, executable: str):
        (p,) = [p for p in self.processes if p.executable == executable]
        return p


def visit(entities, context) -> None:
    from launch import LaunchDescription

    for entity in entities:
        if isinstance(entity, LaunchDescription):
            visit(entity.entities, context)
            continue
        sub = entity.visit(context)
        if sub:
            visit(sub, context)


def evaluate(path, arguments=()) -> Launch:
    description = load(path)
    context = launch.LaunchContext(argv=list(arguments))
    context.launch_configurations.update(parse_launch_arguments(arguments))
    visit(description.entities, context)
    return Launch(description, context)
