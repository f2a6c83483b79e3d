"""launch/actions/: Action, DeclareLaunchArgument, RegisterEventHandler, EmitEvent, OpaqueFunction."""
from __future__ import annotations

from .utilities import normalize_to_list_of_substitutions, perform_substitutions


class Action:
    """launch/action.py: an action runs only if its condition holds (Action.visit)."""

    def __init__(self, *, condition=None):
        self.__condition = condition

    @property
    def condition(self):
        return self.__condition

    def visit(self, context):
        if self.__condition is None or self.__condition.evaluate(context):
            return self.execute(context)
        return None

    def execute(self, context):
        return None


class DeclareLaunchArgument(Action):
    """declare_launch_argument.py: on execution, the default (performed to a string) is set
    only if the argument was not given; an argument with no default must be given, and a
    value outside `choices` is an error."""

    def __init__(self, name, *, default_value=None, description=None, choices=None, **kwargs):
        super().__init__(**kwargs)
        self.__name = name
        self.__default_value = None if default_value is None else normalize_to_list_of_substitutions(default_value)
        self.__description = description
        self.__choices = choices

    @property
    def name(self):
        return self.__name

    @property
    def default_value(self):
        return self.__default_value

    @property
    def description(self):
        return self.__description

    def execute(self, context):
        if self.__name not in context.launch_configurations:
            if self.__default_value is None:
                raise RuntimeError(f"Required launch argument '{self.__name}' (description: "
                                   f"'{self.__description}') was not provided")
            context.launch_configurations[self.__name] = perform_substitutions(context, self.__default_value)
        value = context.launch_configurations[self.__name]
        if self.__choices is not None and value not in self.__choices:
            raise RuntimeError(f"Argument '{self.__name}' provided value '{value}' is not valid. "
                               f"Valid options are: {self.__choices}")
        return None


class RegisterEventHandler(Action):
    def __init__(self, event_handler, **kwargs):
        super().__init__(**kwargs)
        self.__event_handler = event_handler

    @property
    def event_handler(self):
        return self.__event_handler

    def execute(self, context):
        context.register_event_handler(self.__event_handler)
        return None


class EmitEvent(Action):
    def __init__(self, *, event, **kwargs):
        super().__init__(**kwargs)
        self.__event = event

    @property
    def event(self):
        return self.__event

    def execute(self, context):
        raise NotImplementedError("launchshim runs no event loop: EmitEvent is only described")


class OpaqueFunction(Action):
    """opaque_function.py: on execution, `function(context, *args, **kwargs)` is called; what it
    returns (None or a list of launch entities) is visited next, in order."""

    def __init__(self, *, function, args=None, kwargs=None, **kw):
        super().__init__(**kw)
        if not callable(function):
            raise TypeError(f"OpaqueFunction expected a callable for 'function', got '{type(function)}'")
        self.__function = function
        self.__args = list(args or [])
        self.__kwargs = dict(kwargs or {})

    def execute(self, context):
        return self.__function(context, *self.__args, **self.__kwargs)


class LogInfo(Action):
    """log_info.py: logs `msg` (performed) at info level when executed."""

    def __init__(self, *, msg, **kwargs):
        super().__init__(**kwargs)
        self.__msg = normalize_to_list_of_substitutions(msg)

    @property
    def msg(self):
        return self.__msg

    def execute(self, context):
        import logging

        logging.getLogger("launch").info(perform_substitutions(context, self.__msg))
        return None
