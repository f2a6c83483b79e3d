"""launch/utilities/: normalize_to_list_of_substitutions, perform_substitutions and
type_utils (normalize_typed_substitution, perform_typed_substitution, coerce_to_type)."""
from __future__ import annotations

import collections.abc

import yaml

from .substitution import Substitution

SCALAR_TYPES = (int, float, bool, str)


def normalize_to_list_of_substitutions(subs) -> list[Substitution]:
    """normalize_to_list_of_substitutions_impl.py: a str is a TextSubstitution, a
    Substitution itself, an iterable of both a list of them."""
    from .substitutions import TextSubstitution

    def one(x):
        if isinstance(x, str):
            return TextSubstitution(text=x)
        if isinstance(x, Substitution):
            return x
        raise TypeError(f"Failed to normalize given item of type '{type(x)}', when only 'str' or "
                        f"'launch.Substitution' were expected.")

    if isinstance(subs, (str, Substitution)):
        return [one(subs)]
    if isinstance(subs, collections.abc.Iterable):
        return [one(x) for x in subs]
    raise TypeError(f"'{subs}' is not a valid substitution type: {type(subs)}")


def perform_substitutions(context, subs) -> str:
    """perform_substitutions_impl.py: the performed strings joined."""
    return "".join(s.perform(context) for s in subs)


def is_substitution(x) -> bool:
    return isinstance(x, Substitution) or (
        isinstance(x, collections.abc.Iterable) and not isinstance(x, str) and len(x) > 0
        and all(isinstance(i, (Substitution, str)) for i in x) and any(isinstance(i, Substitution) for i in x))


def normalize_typed_substitution(value, data_type):
    """type_utils.normalize_typed_substitution for scalars: a scalar must already be of
    `data_type` (so respawn="true", a str, is refused as in Jazzy), a substitution is kept."""
    if isinstance(value, SCALAR_TYPES):
        if data_type is not None and not isinstance(value, data_type):
            raise TypeError(f"value='{value}' is not an instance of {data_type}")
        return value
    if is_substitution(value):
        return normalize_to_list_of_substitutions(value)
    raise NotImplementedError(f"launchshim: list values are not used by our launch files ({value!r})")


def coerce_to_type(value: str, data_type):
    """type_utils.coerce_to_type (scalars): str stays as is, int/float by the Python
    constructor, bool and no type by yaml.safe_load."""
    if not isinstance(value, str):
        raise TypeError(f"coerce_to_type: expected a str, got {type(value)}")
    if data_type is str:
        return value
    if data_type in (int, float):
        return data_type(value)
    try:
        output = yaml.safe_load(value)
    except Exception as err:
        raise ValueError(f"Failed to convert '{value}' using yaml rules: {err}") from None
    if data_type is bool and not isinstance(output, bool):
        raise ValueError(f"Cannot convert value '{value}' to '{bool}'")
    if data_type is None and not isinstance(output, SCALAR_TYPES):
        raise ValueError(f"Failed to convert '{value}' using yaml rules: output type is not allowed, "
                         f"got {type(output)}")
    return output


def perform_typed_substitution(context, value, data_type):
    """type_utils.perform_typed_substitution for scalars."""
    if isinstance(value, SCALAR_TYPES):
        return value
    return coerce_to_type(perform_substitutions(context, value), data_type)
