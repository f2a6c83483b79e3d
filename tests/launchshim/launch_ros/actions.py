"""launch_ros/actions/node.py: Node, down to the command line it runs.

The command mirrors Node.__init__ / _perform_substitutions / execute of launch_ros 0.26:

    <prefix>/lib/<package>/<executable> [arguments] [--ros-args ros_arguments]
        --ros-args [-r __node:=<name>] [-r __ns:=<namespace>]
        --params-file <file> ...   (one per entry of `parameters`, in order)
        [-r <from>:=<to> ...]

A parameter file given as a path (or substitution) is passed as it is, or skipped with
a warning if it is not a file; a dict is evaluated (launch_ros.utilities) and written by
_create_params_file_from_dict() to a NamedTemporaryFile('launch_params_*') as
{'/**': {'ros__parameters': {...}}} (under the node's full name instead only when both a
name and a namespace are given: Node.is_node_name_fully_specified()).
"""
from __future__ import annotations

import dataclasses
import os
import warnings
from tempfile import NamedTemporaryFile

import yaml

from .substitutions import ExecutableInPackage
from .utilities import evaluate_parameters, normalize_parameters
from launch.actions import Action
from launch.utilities import (
    normalize_to_list_of_substitutions,
    normalize_typed_substitution,
    perform_substitutions,
    perform_typed_substitution,
)


@dataclasses.dataclass
class Process:
    """Not in launch_ros: what the shim's Node.execute() would hand to the process runner."""

    action: "Node"
    package: str
    executable: str
    node_name: str  # the full name, e.g. /actor
    cmd: list
    params_files: list
    output: str
    respawn: bool
    respawn_delay: float | None


class Node(Action):
    def __init__(self, *, executable, package=None, name=None, namespace=None, exec_name=None,
                 parameters=None, remappings=None, ros_arguments=None, arguments=None,
                 output="log", respawn=False, respawn_delay=None, condition=None, **kwargs):
        unknown = set(kwargs) - {"emulate_tty", "sigterm_timeout", "sigkill_timeout", "cwd", "env",
                                 "additional_env", "shell", "on_exit", "cached_output", "log_cmd"}
        if unknown:
            raise TypeError(f"Node() got unexpected keyword arguments {sorted(unknown)}")
        super().__init__(condition=condition)
        self.__package = package
        self.__executable = executable
        self.__name = name
        self.__namespace = namespace
        self.__parameters = None if parameters is None else normalize_parameters(parameters)
        self.__remappings = list(remappings or [])
        self.__ros_arguments = ros_arguments
        self.__arguments = arguments
        self.__output = normalize_to_list_of_substitutions(output)
        # ExecuteLocal: a bool, or a substitution that performs to a YAML bool ('true'/'false').
        self.__respawn = normalize_typed_substitution(respawn, bool)
        self.__respawn_delay = respawn_delay
        self.__final_node_name = None
        self.__executed = False

    @property
    def node_name(self):
        if self.__final_node_name is None:
            raise RuntimeError("cannot access 'node_name' before executing action")
        return self.__final_node_name

    @property
    def node_package(self):
        return self.__package

    @property
    def node_executable(self):
        return self.__executable

    @property
    def parameters(self):
        """The normalized parameters (launch_ros.utilities), before evaluation."""
        return self.__parameters

    def _create_params_file_from_dict(self, params, key):
        with NamedTemporaryFile(mode="w", prefix="launch_params_", delete=False) as h:
            yaml.dump({key: {"ros__parameters": params}}, h, default_flow_style=False)
            return h.name

    def execute(self, context):
        from rclpy.validate_namespace import validate_namespace
        from rclpy.validate_node_name import validate_node_name

        if self.__executed:
            raise RuntimeError("ExecuteLocal action executed more than once")
        self.__executed = True
        sub = lambda x: perform_substitutions(context, normalize_to_list_of_substitutions(x))  # noqa: E731
        package = sub(self.__package) if self.__package is not None else None
        executable = sub(self.__executable)
        cmd = [ExecutableInPackage(executable, package).perform(context) if package else executable]
        cmd += [sub(a) for a in self.__arguments or []]
        if self.__ros_arguments:
            cmd += ["--ros-args", *[sub(a) for a in self.__ros_arguments]]
        cmd += ["--ros-args"]
        name = "<node_name_unspecified>"
        if self.__name is not None:
            name = sub(self.__name)
            validate_node_name(name)
            cmd += ["-r", f"__node:={name}"]
        namespace = sub(self.__namespace) if self.__namespace is not None else None
        base = context.launch_configurations.get("ros_namespace")
        if base or namespace:
            namespace = "/" + "/".join(p.strip("/") for p in (base, namespace) if p and p.strip("/"))
            validate_namespace(namespace)
            cmd += ["-r", f"__ns:={namespace}"]
        self.__final_node_name = (namespace.rstrip("/") if namespace else "") + "/" + name
        fully_specified = self.__name is not None and namespace is not None
        params_files = []
        for params in evaluate_parameters(context, self.__parameters or ()):
            if isinstance(params, dict):
                path = self._create_params_file_from_dict(params, self.__final_node_name if fully_specified else "/**")
            else:
                path = str(params)
                if not os.path.isfile(path):
                    warnings.warn(f"Parameter file path is not a file: {path}")
                    continue
            params_files.append(path)
            cmd += ["--params-file", path]
        for src, dst in self.__remappings:
            cmd += ["-r", f"{sub(src)}:={sub(dst)}"]
        respawn = perform_typed_substitution(context, self.__respawn, bool)
        context.processes.append(Process(self, package, executable, self.__final_node_name, cmd, params_files,
                                         perform_substitutions(context, self.__output), respawn,
                                         self.__respawn_delay))
        return None


__all__ = ["Node", "Process"]
