"""launch/substitutions/: TextSubstitution, LaunchConfiguration, PathJoinSubstitution."""
from __future__ import annotations

import os

from .substitution import Substitution
from .utilities import normalize_to_list_of_substitutions, perform_substitutions


class SubstitutionFailure(Exception):
    """launch/substitutions/substitution_failure.py."""


class TextSubstitution(Substitution):
    def __init__(self, *, text: str):
        self.text = text

    def perform(self, context) -> str:
        return self.text

    def describe(self) -> str:
        return repr(self.text)


class LaunchConfiguration(Substitution):
    """launch_configuration.py: the value set by a launch argument (`name:=value` or the
    argument's default, both strings), else `default`, else SubstitutionFailure."""

    def __init__(self, variable_name, *, default=None):
        self.variable_name = normalize_to_list_of_substitutions(variable_name)
        if default is None or isinstance(default, (str, Substitution)):
            self.default = None if default is None else normalize_to_list_of_substitutions(default)
        elif isinstance(default, (list, tuple)):
            self.default = normalize_to_list_of_substitutions(
                [d if isinstance(d, Substitution) else str(d) for d in default])
        else:  # e.g. ExecuteLocal's LaunchConfiguration('sigterm_timeout', default=5)
            self.default = normalize_to_list_of_substitutions(str(default))

    def perform(self, context) -> str:
        name = perform_substitutions(context, self.variable_name)
        if name in context.launch_configurations:
            return context.launch_configurations[name]
        if self.default is not None:
            return perform_substitutions(context, self.default)
        raise SubstitutionFailure(f"launch configuration '{name}' does not exist")

    def describe(self) -> str:
        return "LaunchConfig('" + "".join(s.describe() for s in self.variable_name) + "')"


class PathJoinSubstitution(Substitution):
    """path_join_substitution.py (launch 3.4.3, Jazzy): os.path.join of the performed parts. Each part
    is ONE str or Substitution: Jazzy normalizes the list as a whole, so a nested list as one path
    component (`[LaunchConfiguration("x"), ".yaml"]`) is a TypeError at load time. Only later launch
    releases accept it; the shim once did, and hid a launch file that Jazzy refused."""

    def __init__(self, substitutions):
        self.substitutions = normalize_to_list_of_substitutions(substitutions)

    def perform(self, context) -> str:
        return os.path.join(*[s.perform(context) for s in self.substitutions])
