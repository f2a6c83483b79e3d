"""launch/conditions/: IfCondition and UnlessCondition over evaluate_condition_expression."""
from __future__ import annotations

from .utilities import normalize_to_list_of_substitutions, perform_substitutions

VALID_TRUE_EXPRESSIONS = ["true", "1"]
VALID_FALSE_EXPRESSIONS = ["false", "0"]


class InvalidConditionExpressionError(ValueError):
    """invalid_condition_expression_error.py: a ValueError, with launch's own wording."""

    def __init__(self, expression, substitutions, valid_expressions):
        super().__init__(f"invalid condition expression, expected one of [{', '.join(valid_expressions)}] but got "
                         f"'{expression}', expanded from '{' + '.join(str(s) for s in substitutions)}'")


def evaluate_condition_expression(context, expression) -> bool:
    """evaluate_condition_expression_impl.py: stripped and lower-cased, 'true'/'1' or
    'false'/'0'; anything else (the empty string too) is an error."""
    expanded = perform_substitutions(context, expression).strip().lower()
    if expanded in VALID_TRUE_EXPRESSIONS:
        return True
    if expanded in VALID_FALSE_EXPRESSIONS:
        return False
    raise InvalidConditionExpressionError(expanded, expression, VALID_TRUE_EXPRESSIONS + VALID_FALSE_EXPRESSIONS)


class Condition:
    def __init__(self, *, predicate):
        self._predicate = predicate

    def evaluate(self, context) -> bool:
        return self._predicate(context)


class IfCondition(Condition):
    def __init__(self, predicate_expression):
        self.__expression = normalize_to_list_of_substitutions(predicate_expression)
        super().__init__(predicate=lambda context: evaluate_condition_expression(context, self.__expression))


class UnlessCondition(Condition):
    def __init__(self, predicate_expression):
        self.__expression = normalize_to_list_of_substitutions(predicate_expression)
        super().__init__(predicate=lambda context: not evaluate_condition_expression(context, self.__expression))
