"""launch/launch_description.py: LaunchDescription."""


class LaunchDescription:
    def __init__(self, initial_entities=None, *, deprecated_reason=None):
        self.__entities = list(initial_entities) if initial_entities is not None else []

    @property
    def entities(self):
        return self.__entities

    def add_action(self, action) -> None:
        self.__entities.append(action)

    def get_launch_arguments(self):
        from .actions import DeclareLaunchArgument

        return [e for e in self.__entities if isinstance(e, DeclareLaunchArgument)]
