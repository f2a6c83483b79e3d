"""launch/events/shutdown.py: the event that ends the launch."""


class Event:
    name = "launch.events.Event"


class Shutdown(Event):
    name = "launch.events.Shutdown"

    def __init__(self, *, reason: str = "reason not given", due_to_sigint: bool = False):
        self.reason = reason
        self.due_to_sigint = due_to_sigint
