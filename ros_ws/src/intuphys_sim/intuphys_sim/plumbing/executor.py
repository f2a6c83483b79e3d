"""The executor every intuphys process spins: rclpy's SingleThreadedExecutor, with a leaner wake-up.

At every wake-up rclpy's executor gathers each node's entities through their callback groups, enters
a context manager per handle, builds a new wait set, checks every waitable against a list, and wraps
each ready callback in a Task. In the lockstep graph a node wakes for every message, one or two at a
time, so that work is paid per message: the recorder, with E environments' topics, spent most of its
CPU in it (a py-spy profile, 8 objects / 75 actions, E = 4). LeanExecutor builds the wait set of the
same entities directly and runs the ready callbacks in rclpy's order (timers, subscriptions, guard
conditions, services), each through rclpy's own take functions, without Tasks. Measured here: an echo
node with 30 subscriptions, 0.45-0.52 ms of CPU a message against 0.77-0.85 with rclpy's executor.

It serves what the graph's nodes use: subscriptions, timers, services, guard conditions, and the QoS
event handlers that plumbing.node_utils.quiet_events keeps out of the wait set. Whatever else a node
has (a client, another waitable, a task or coroutine callback) makes it hand that wake-up to rclpy's
own implementation, so nothing is silently left unserved. Single-threaded, as the nodes are.
"""
from __future__ import annotations

from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy


def _run(execute) -> None:
    """Run one of rclpy's `_execute` coroutines of a plain (not async) callback to its end."""
    if execute is None:
        return
    coroutine = execute()
    try:
        coroutine.send(None)
    except StopIteration:
        return
    coroutine.close()
    raise RuntimeError("a callback awaited something: LeanExecutor runs plain callbacks only")


class LeanExecutor(SingleThreadedExecutor):
    ran = -1  # callbacks the last wake-up ran (-1: it went to rclpy's own, which does not say)

    def drain(self, most: int = 100_000) -> int:
        """Run what is ready now, again and again (each wake-up takes one message per subscription) until a
        wake-up finds nothing: for a node that polls (node_utils.run_nodes(poll=...)) instead of waking for
        each message. Returns the wake-ups that ran something."""
        for k in range(most):
            self.spin_once(timeout_sec=0.0)
            if self.ran <= 0:  # nothing was ready (or rclpy's own wake-up ran, which does not say what)
                return k
        return most

    def _lean(self, nodes) -> bool:
        from intuphys_sim.plumbing.node_utils import quiet_events_group

        never = quiet_events_group()
        with self._tasks_lock:
            if self._tasks:
                return False
        return all(not list(n.clients) and all(w.callback_group is never for w in n.waitables) for n in nodes)

    def _spin_once_impl(self, timeout_sec=None, wait_condition=lambda: False) -> None:
        nodes = self.get_nodes()
        if not (timeout_sec is None or isinstance(timeout_sec, (int, float))) or not self._lean(nodes):
            self.ran = -1
            return super()._spin_once_impl(timeout_sec, wait_condition)
        self.ran = 0
        timers = [t for n in nodes for t in n.timers]
        subs = [s for n in nodes for s in n.subscriptions]
        services = [s for n in nodes for s in n.services]
        guards = [g for n in nodes for g in n.guards] + [self._guard, self._sigint_gc]
        wait_set = _rclpy.WaitSet(len(subs), len(guards), len(timers), 0, len(services), 0, self._context.handle)
        wait_set.clear_entities()
        for s in subs:
            wait_set.add_subscription(s.handle)
        for s in services:
            wait_set.add_service(s.handle)
        for t in timers:
            wait_set.add_timer(t.handle)
        for g in guards:
            wait_set.add_guard_condition(g.handle)
        timeout_ns = -1 if timeout_sec is None or timeout_sec < 0 else int(timeout_sec * 1e9)
        wait_set.wait(timeout_ns)
        if self._is_shutdown:
            return  # rclpy's own executor ends its wake-up quietly then too
        if not self._context.ok():
            raise ExternalShutdownException()
        # Which entities are ready, all looked up before any callback runs (a callback may destroy one).
        ready = {kind: set(wait_set.get_ready_entities(kind))
                 for kind in ("timer", "subscription", "guard_condition", "service")}
        due = []
        for kind, entities, take in (("timer", timers, self._take_timer),
                                     ("subscription", subs, self._take_subscription),
                                     ("guard_condition", guards, self._take_guard_condition),
                                     ("service", services, self._take_service)):
            for e in entities:
                try:
                    if e.handle.pointer in ready[kind]:
                        due.append((take, e))
                except InvalidHandle:
                    continue
        for take, e in due:
            if take == self._take_guard_condition and e.callback is None:
                e._executor_triggered = False  # the executor's own guards: they only wake it
                continue
            self.ran += 1
            _run(take(e))
