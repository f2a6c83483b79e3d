"""launch_ros/utilities/normalize_parameters.py and evaluate_parameters.py (scalars).

Mirrors normalize_parameter_dict() / evaluate_parameter_dict(): a dict value that is a
substitution is performed to a string and then yaml.safe_load-ed (an empty string
becomes "''", so stays ''); a plain str goes through yaml.dump first, so it stays a
str; int, float and bool stay as they are; a ParameterValue is evaluated with its own
value_type; nested dicts are flattened with '.'. Anything else in the list of parameters
is a parameter file path (substitutions allowed), passed on as it is.
"""
from __future__ import annotations

import pathlib
from collections.abc import Mapping

import yaml

from .parameter_descriptions import ParameterValue
from launch.substitution import Substitution
from launch.utilities import normalize_to_list_of_substitutions, perform_substitutions


class ParameterFile:
    """parameter_descriptions.ParameterFile without allow_substs (unused here)."""

    def __init__(self, param_file):
        self.param_file = normalize_to_list_of_substitutions(
            str(param_file) if isinstance(param_file, pathlib.Path) else param_file)

    def evaluate(self, context) -> pathlib.Path:
        return pathlib.Path(perform_substitutions(context, self.param_file))


def normalize_parameter_dict(parameters, *, _prefix=None) -> dict:
    if not isinstance(parameters, Mapping):
        raise TypeError("expected dict")
    normalized = {}
    for name, value in parameters.items():
        name = normalize_to_list_of_substitutions(name)
        if _prefix:
            name = [*_prefix, *normalize_to_list_of_substitutions("."), *name]
        if isinstance(value, Mapping):
            normalized.update(normalize_parameter_dict(value, _prefix=name))
        elif isinstance(value, ParameterValue):
            normalized[tuple(name)] = value
        elif isinstance(value, str):
            normalized[tuple(name)] = tuple(normalize_to_list_of_substitutions(yaml.dump(value)))
        elif isinstance(value, Substitution):
            normalized[tuple(name)] = tuple(normalize_to_list_of_substitutions(value))
        elif isinstance(value, (float, bool, int, bytes)):
            normalized[tuple(name)] = value
        else:
            raise NotImplementedError(f"launchshim: parameter value {value!r} (lists are not used here)")
    return normalized


def normalize_parameters(parameters) -> tuple:
    if isinstance(parameters, str) or not isinstance(parameters, (list, tuple)):
        raise TypeError(f"Expecting list of parameters, got {parameters}")
    return tuple(normalize_parameter_dict(p) if isinstance(p, Mapping) else ParameterFile(p) for p in parameters)


def evaluate_parameter_dict(context, parameters) -> dict:
    out = {}
    for name, value in parameters.items():
        evaluated_name = perform_substitutions(context, list(name))
        if isinstance(value, tuple) and value and isinstance(value[0], Substitution):
            text = perform_substitutions(context, list(value))
            if len(text) == 0:
                text = "''"
            try:
                evaluated = yaml.safe_load(text)
            except yaml.YAMLError:
                raise TypeError(f"Unable to parse the value of parameter {evaluated_name} as yaml. If the "
                                "parameter is meant to be a string, try wrapping it in "
                                "launch_ros.parameter_descriptions.ParameterValue(value, value_type=str)") from None
            if isinstance(evaluated, list):
                raise NotImplementedError(f"launchshim: {evaluated_name} is a list (unused here)")
            if type(evaluated) not in (bool, int, float, str, bytes):
                raise TypeError(f"Allowed value types are bytes, bool, int, float, str, Sequence[...]. Got "
                                f"{type(evaluated)} for \"{evaluated_name}\". If the parameter is meant to be a "
                                "string, try wrapping it in launch_ros.parameter_descriptions.ParameterValue"
                                "(value, value_type=str)")
        elif isinstance(value, ParameterValue):
            evaluated = value.evaluate(context)
        else:
            evaluated = value
        out[evaluated_name] = evaluated
    return out


def evaluate_parameters(context, parameters) -> tuple:
    """Paths (pathlib.Path) and dicts of evaluated values, in the order given."""
    return tuple(p.evaluate(context) if isinstance(p, ParameterFile) else evaluate_parameter_dict(context, p)
                 for p in parameters)
