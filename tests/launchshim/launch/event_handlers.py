"""launch/event_handlers/on_process_exit.py: OnProcessExit (what it holds; the shim runs
no processes, so it never fires)."""
from __future__ import annotations


class OnProcessExit:
    def __init__(self, *, target_action=None, on_exit=None, **kwargs):
        if on_exit is None:
            raise TypeError("OnProcessExit requires on_exit")
        # The real handler also takes a callable matcher; ours name the action itself.
        self.target_action = target_action
        self.on_exit = on_exit if callable(on_exit) else list(on_exit)

    def matches_process(self, action) -> bool:
        return self.target_action is None or self.target_action is action
