"""launch/launch_context.py, the parts the launch files reach."""


class LaunchContext:
    def __init__(self, argv=()):
        self.argv = list(argv)
        self.launch_configurations: dict[str, str] = {}
        self.is_shutdown = False
        self._event_handlers = []
        # Not in the real class: what launch would start, in the order it would start it
        # (launchshim.evaluate() reads it).
        self.processes = []

    def register_event_handler(self, event_handler) -> None:
        # The real context keeps a deque with the newest handler first.
        self._event_handlers.insert(0, event_handler)

    @property
    def event_handlers(self):
        return tuple(self._event_handlers)
