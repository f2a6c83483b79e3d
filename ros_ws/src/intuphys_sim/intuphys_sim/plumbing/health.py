"""What a node tells about itself: rejected messages per topic and reason, rates, its state.

A topic is an open door: any process on the domain can publish anything on it. So
every subscriber of the graph checks what it takes (intuphys_sim.plumbing.validation), and
each refusal goes through `Rejections`: counted per (topic, reason), logged at
most once a second per reason (with how many came since the last line), and
reported on /diagnostics. The cost of a refusal is O(1): no republishing, no
unbounded log, no growth (reasons are a fixed vocabulary; the detail of only the
latest one is kept).

`Rejections` and `Rates` are plain Python; `NodeHealth` adds the ROS side (the
/diagnostics publisher, diagnostic_msgs/DiagnosticArray at 1 Hz on a steady
clock, so it runs with use_sim_time too). rclpy is imported only inside it.
"""
from __future__ import annotations

import collections
import os
import socket
import time
from typing import Callable


class Rejections:
    """Counts of refused messages per (topic, reason), with a per-reason log throttle."""

    def __init__(self, log_period: float = 1.0, clock: Callable[[], float] = time.monotonic):
        self.counts: collections.Counter = collections.Counter()  # (topic, reason) -> count
        self.last_detail: dict[tuple[str, str], str] = {}
        self.log_period = log_period
        self._clock = clock
        self._last_logged: dict[tuple[str, str], tuple[float, int]] = {}  # key -> (time, count then)

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def by_topic(self) -> dict[str, int]:
        out: collections.Counter = collections.Counter()
        for (topic, _), n in self.counts.items():
            out[topic] += n
        return dict(out)

    def add(self, topic: str, reason: str, detail: str = "") -> str | None:
        """Count one refusal; return the line to log, or None while this reason is throttled."""
        key = (topic, reason)
        self.counts[key] += 1
        self.last_detail[key] = detail
        n = self.counts[key]
        now = self._clock()
        last = self._last_logged.get(key)
        if last is not None and now - last[0] < self.log_period:
            return None
        since = n - (last[1] if last else 0) - 1
        self._last_logged[key] = (now, n)
        more = f" (+{since} more since the last line)" if since > 0 else ""
        return f"rejected {topic} message #{n} ({reason}): {detail}{more}"


class Rates:
    """Events per second of named counters, measured between two reports."""

    def __init__(self, clock: Callable[[], float] = time.monotonic):
        self.counts: collections.Counter = collections.Counter()
        self._clock = clock
        self._last = (clock(), collections.Counter())

    def add(self, name: str, n: int = 1) -> None:
        self.counts[name] += n

    def rates(self) -> dict[str, float]:
        now = self._clock()
        t0, before = self._last
        dt = max(1e-9, now - t0)
        self._last = (now, collections.Counter(self.counts))
        return {name: (self.counts[name] - before[name]) / dt for name in self.counts}


INSTANCE = "instance"  # the /diagnostics key naming a node's process (NodeHealth)
NOW_PERIOD = 0.2  # [s] NodeHealth.publish_now publishes at most this often
WAIT_LOG_AFTER = 5.0  # [s] a "waiting for ..." state that lasts this long is said in the log
WAIT_LOG_PERIOD = 30.0  # [s] and again this often while it lasts


class WaitLog:
    """Says in the log what a node waits for, once it has waited WAIT_LOG_AFTER seconds and then every
    WAIT_LOG_PERIOD: a learner started minutes before its simulators on another host (or the other way
    round) tells why nothing happens, and a stalled lockstep names the interaction it is stuck on.
    `seen(message)` takes the node's state message once a second; it returns the line to log or None."""

    def __init__(self, clock: Callable[[], float] = time.monotonic):
        self._clock = clock
        self._state: str | None = None
        self._since = self._told = 0.0

    def seen(self, message: str) -> str | None:
        now = self._clock()
        if message != self._state:
            self._state, self._since, self._told = message, now, 0.0
        if not message.startswith("waiting") or now - self._since < WAIT_LOG_AFTER:
            return None
        if self._told and now - self._told < WAIT_LOG_PERIOD:
            return None
        self._told = now
        return f"{message} (for {now - self._since:.0f} s)"


class NodeHealth:
    """Rejections, rates and state of one node, published on /diagnostics once a second.

    `status()` returns (level, message, {key: value}) of the node's own state; the
    level is raised to WARN while messages are being rejected. A "waiting for ..." state
    that lasts is said in the log too (WaitLog). Every status names its process (`instance`:
    host, pid, start time), so a peer can tell a node restarted by hand from the one before it:
    the actor then stops waiting for a reward the dead one would have sent."""

    def __init__(self, node, status: Callable[[], tuple[str, str, dict]], period: float = 1.0):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.clock import Clock, ClockType

        from intuphys_sim.plumbing.qos import STREAM

        self.node = node
        self.rejections = Rejections()
        self.rates = Rates()
        self._status = status
        self._rejected_at_last = 0
        self.waits = WaitLog()
        self.instance = f"{socket.gethostname()}:{os.getpid()}:{time.time_ns()}"
        self.pub = node.create_publisher(DiagnosticArray, "/diagnostics", STREAM)
        self.timer = node.create_timer(period, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def reject(self, topic: str, reason: str, detail: str = "") -> None:
        line = self.rejections.add(topic, reason, detail)
        if line:
            self.node.get_logger().warning(line)

    def report(self):
        """The DiagnosticArray of now (also what publish() sends)."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        level, message, values = self._status()
        line = self.waits.seen(message)
        if line:
            self.node.get_logger().info(line)
        rejected = self.rejections.total
        fresh = rejected - self._rejected_at_last
        self._rejected_at_last = rejected
        levels = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN, "ERROR": DiagnosticStatus.ERROR}
        lvl = levels[level]
        if fresh and lvl == DiagnosticStatus.OK:
            lvl, message = DiagnosticStatus.WARN, f"{message}; {fresh} messages rejected in the last period"
        kv = [KeyValue(key=k, value=_fmt(v)) for k, v in values.items()]
        kv += [KeyValue(key=f"rate {name} [1/s]", value=f"{r:.3g}") for name, r in sorted(self.rates.rates().items())]
        kv.append(KeyValue(key="rejected [count]", value=str(rejected)))
        kv.append(KeyValue(key=INSTANCE, value=self.instance))
        for topic, n in sorted(self.rejections.by_topic().items()):
            kv.append(KeyValue(key=f"rejected {topic} [count]", value=str(n)))
        for (topic, reason), n in sorted(self.rejections.counts.items()):
            kv.append(KeyValue(key=f"rejected {topic}: {reason} [count]", value=str(n)))
            kv.append(KeyValue(key=f"rejected {topic}: {reason} (latest)",
                               value=self.rejections.last_detail[(topic, reason)][:200]))
        st = DiagnosticStatus(level=lvl, name=f"intuphys: {self.node.get_fully_qualified_name()}",
                              message=message, hardware_id="intuphys", values=kv)
        out = DiagnosticArray(status=[st])
        out.header.stamp = self.node.get_clock().now().to_msg()
        return out

    def publish(self) -> None:
        self._published = time.monotonic()
        self.pub.publish(self.report())

    def publish_now(self) -> None:
        """Publish at once what changed (a scene or a restart a peer waits to hear of), but at most every
        NOW_PERIOD: a stream of rogue messages that each look like such a change cannot make a flood of it."""
        if time.monotonic() - getattr(self, "_published", -NOW_PERIOD) >= NOW_PERIOD:
            self.publish()


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)
