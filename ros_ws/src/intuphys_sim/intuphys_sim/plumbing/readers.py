"""A publisher that waits for its readers before its first message goes out.

Every stream topic of the graph is reliable and volatile (intuphys_sim.plumbing.qos.STREAM): a
message published before a reader has matched the publisher never reaches that reader
(no history is kept for a late match). At the start of a run, and after a restart (a
new process is a new DDS writer), readers match a publisher at different moments. A
fast publisher then loses its first messages to a slow reader: a recorder missed a
restarted simulator's first transitions, the runner's monitor missed the first
prediction_loss messages of a run (287 of 300 in losses.csv) and the recorder its
first force_command.

A node given `<topic>_readers` N > 0 wraps that publisher in a ReaderGate: what it
publishes is held, in order, until the publisher has matched N readers (its own count,
so it holds on a Fast DDS Discovery Server too), or READERS_TIMEOUT has passed since the
first of them matched; then the held messages go out and the gate stays open for good (a
reader that restarts later is the recorder's gap, not a reason to stall the graph). While
no reader at all has matched, the gate waits as long as it takes, and says so every
READERS_TIMEOUT: with the graph split over two hosts (role learner / simulators) either side
may come up minutes before the other, and opening on a clock then would lose the first
messages to the late side. 0 = publish at once, what `ros2 run` gives a user who starts nodes
by hand.
"""
from __future__ import annotations

import collections
import time

from rclpy.clock import Clock, ClockType

from intuphys_sim.spec import Range, Spec

READERS_TIMEOUT = 30.0  # [s] after its first reader matched, a gate opens without the others it waits for
POLL = 0.05  # [s] between two looks at the publisher's match count while it waits
HELD_MAX = 1000  # messages held at most (the lockstep graph holds a few); beyond, the oldest go, counted


def readers_spec(topic: str, who: str) -> Spec:
    """The `<topic>_readers` parameter of a node (one description for every node that has one)."""
    return Spec(0, f"hold {topic} until its publisher has matched this many readers ({who}), at most "
                   f"{READERS_TIMEOUT:.0f} s after the first of them (with none, as long as it takes), so that "
                   "none misses the first messages (0 = publish at once)",
                Range(0, integer=True))


class ReaderGate:
    """Wraps `publisher`: `publish()` holds messages until `want` readers have matched it (or
    `timeout` seconds since the first of them matched; with none matched it waits on), then
    publishes them in order; `on_open` is called
    once, when the gate opens. More than `held_max` held messages drop the oldest: `dropped` counts them,
    and the gate says how many when it opens (a memory bound, never a silent loss)."""

    def __init__(self, node, publisher, want: int, *, timeout: float = READERS_TIMEOUT, on_open=None,
                 held_max: int = HELD_MAX):
        self.node, self.pub, self.want, self.timeout, self.on_open = node, publisher, int(want), timeout, on_open
        self.held: collections.deque = collections.deque(maxlen=int(held_max))
        self.dropped = 0
        self.started = time.monotonic()
        self.first_reader: float | None = None  # when the first reader matched: the timeout counts from there
        self.told = self.started  # when the log last said what the gate waits for
        self.is_open = False
        self.timer = None
        if not self.ready():
            node.get_logger().info(f"{self.topic}: waiting for {self.want} readers before the first message "
                                   f"(as long as it takes for the first, then at most {timeout:.0f} s for the rest)")
            self.timer = node.create_timer(POLL, self.ready, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def hold_again(self, want: int, timeout: float) -> None:
        """Hold what is published from now on until `want` readers have matched, at most `timeout` s: a
        node that finds itself joining a running graph (a simulator started again by hand, with
        `transition_readers` 0) must not publish before the readers already there have matched its new
        writer, or they miss that message for good."""
        if self.pub.get_subscription_count() >= want:
            return
        self.want, self.timeout, self.is_open = int(want), timeout, False
        self.started = self.first_reader = time.monotonic()
        if self.timer is None:
            self.timer = self.node.create_timer(POLL, self.ready, clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def topic(self) -> str:
        return self.pub.topic_name

    def get_subscription_count(self) -> int:
        return self.pub.get_subscription_count()

    def ready(self) -> bool:
        """True once open; opens the gate (publishing what it holds) when its readers are in."""
        if self.is_open:
            return True
        now = time.monotonic()
        have, waited = self.pub.get_subscription_count(), now - self.started
        if have and self.first_reader is None:
            self.first_reader = now
        if have < self.want and (self.first_reader is None or now - self.first_reader < self.timeout):
            if self.first_reader is None and now - self.told >= self.timeout:
                self.told = now
                self.node.get_logger().info(f"{self.topic}: still waiting for its {self.want} readers after "
                                            f"{waited:.0f} s (none has matched yet)")
            return False
        log = self.node.get_logger()
        if have < self.want:
            log.warning(f"{self.topic} has {have} of the {self.want} readers it waits for after {waited:.0f} s; "
                        "publishing anyway (a reader that has not matched yet misses the first messages)")
        elif self.timer is not None:
            log.info(f"{self.topic} has {have} readers after {waited:.1f} s; publishing")
        self.is_open = True
        if self.timer is not None:
            self.timer.cancel()
            self.node.destroy_timer(self.timer)
            self.timer = None
        if self.dropped:
            log.warning(f"{self.topic}: {self.dropped} of the first messages were dropped while the gate held "
                        f"them (it holds at most {self.held.maxlen}, the newest); their readers never get them")
        while self.held:
            self.pub.publish(self.held.popleft())
        if self.on_open is not None:
            self.on_open()
        return True

    def publish(self, msg) -> None:
        if self.ready():
            self.pub.publish(msg)
        else:
            self.dropped += len(self.held) == self.held.maxlen  # the deque drops its oldest to take this one
            self.held.append(msg)
