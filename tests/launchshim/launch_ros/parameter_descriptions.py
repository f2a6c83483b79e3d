"""launch_ros/parameter_descriptions.py: ParameterValue (scalars)."""
from __future__ import annotations

from launch.utilities import normalize_typed_substitution, perform_typed_substitution


class ParameterValue:
    """A parameter value whose substitution is coerced to `value_type` instead of being
    read as YAML: `value_type=str` keeps `27` the string '27' (coerce_to_type returns a
    str as it is); None means YAML rules."""

    def __init__(self, value, *, value_type=None):
        self.__value = normalize_typed_substitution(value, value_type)
        self.__value_type = value_type
        self.__evaluated = None

    @property
    def value(self):
        return self.__evaluated if self.__evaluated is not None else self.__value

    @property
    def value_type(self):
        return self.__value_type

    def evaluate(self, context):
        self.__evaluated = perform_typed_substitution(context, self.value, self.value_type)
        return self.__evaluated
