"""Small helpers shared by every intuphys node (rclpy nodes passed in; no import of rclpy here)."""
from __future__ import annotations


def warn_unknown_parameters(node) -> list[str]:
    """Log every parameter given to the node (params file, -p) that it does not declare.

    ROS ignores such overrides silently, so a typo in a YAML file (`dqn.lrr`) would
    otherwise leave the default in force without a word."""
    unknown = sorted(name for name in getattr(node, "_parameter_overrides", {})
                     if not node.has_parameter(name) and name != "use_sim_time")
    for name in unknown:
        node.get_logger().warning(f"parameter {name!r} was given but {node.get_name()} has no such parameter "
                                  f"(ignored); `ros2 param list /{node.get_name()}` shows the accepted ones")
    return unknown


def quiet_events(node) -> int:
    """Keep the QoS event handlers rclpy gives every publisher and subscription by default (a warning on
    an incompatible QoS or type) out of the executor's wait set; returns how many.

    Each is a waitable that rclpy's executor adds to, and checks in, the wait set it builds anew at
    every wake-up, with a list lookup per waitable: a node with E environments' topics had dozens, and
    a trivial echo spent a third of its CPU per message on them (measured here: 30 subscriptions,
    1.0 ms a message with them, 0.66 ms without). They stay the node's (destroyed with their publisher
    or subscription) in a callback group that never runs, which the executor leaves out. The graph's
    publishers offer the most accepting QoS (reliable, and transient local where latched), so what
    these handlers would warn of does not arise between its own nodes. Call it again after creating an
    entity later (the recorder does)."""
    from rclpy.event_handler import EventHandler

    never = quiet_events_group()
    handlers = [w for w in node.waitables if isinstance(w, EventHandler) and w.callback_group is not never]
    for h in handlers:
        h.callback_group = never
    return len(handlers)


_NEVER = []


def quiet_events_group():
    """The one callback group of the process whose entities no executor waits on (quiet_events)."""
    if not _NEVER:
        from rclpy.callback_groups import CallbackGroup

        class Never(CallbackGroup):
            def can_execute(self, entity) -> bool:
                return False

            def beginning_execution(self, entity) -> bool:
                return False

            def ending_execution(self, entity) -> None:
                pass

        _NEVER.append(Never())
    return _NEVER[0]


def run_nodes(factories, name: str, args=None, errors: tuple = (), poll: float | None = None) -> None:
    """Create the nodes (in order) and spin them on one executor until Ctrl-C, SIGTERM or shutdown.

    One main for every intuphys executable. SIGINT and SIGTERM (what `kill`, systemd,
    `docker stop` and launch's escalation send) are left to rclpy's own handlers: they
    run in C and wake the executor even while it waits in rcl, where a Python handler
    would not run until the next message (an idle simulator ignored SIGTERM that way).
    Each node's destroy_node() then writes its last checkpoint or closes its file,
    once, even if signalled again meanwhile; a node logs its last line after its own
    destroy, when the context is gone and the line goes to the console, not rosout.
    Bad parameters (ValueError, rclpy's ParameterException, or `errors`) exit with
    status 2 and one line that says what was wrong.

    With `poll` (seconds) the executor does not wait for each message: it takes everything that has
    arrived every `poll` seconds (LeanExecutor.drain). On these VMs a process woken for each message
    spent about 0.8 ms of CPU a message (threads woken, the vCPU back from idle), against about 0.2
    ms when it took them every 0.25 s (an AgentStatus at 70 Hz). For a node off the lockstep's path
    only (the recorder), whose readers keep every sample (KEEP_ALL) so that none is lost meanwhile.
    """
    import signal
    import sys
    import time

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    from intuphys_sim.plumbing.executor import LeanExecutor

    # rclpy's handlers (installed by init) shut the context down, which wakes the executor, and then
    # call the handler that was there before. A no-op here: Python's default SIGINT handler would
    # also raise KeyboardInterrupt at whatever line a callback was on, which can leave the shutdown
    # half done (the likely cause of a motivator that did not stop within 15 s of SIGINT, seen once).
    signal.signal(signal.SIGINT, lambda *_: None)
    signal.signal(signal.SIGTERM, lambda *_: None)
    rclpy.init(args=args)
    executor = LeanExecutor()
    nodes = []
    try:
        for factory in factories:
            nodes.append(factory())
            warn_unknown_parameters(nodes[-1])
            quiet_events(nodes[-1])
            executor.add_node(nodes[-1])
        if poll is None:
            executor.spin()
        else:
            while rclpy.ok():  # a signal shuts the context down (rclpy's handlers), which ends the loop
                executor.drain()
                time.sleep(poll)
    except (ValueError, ParameterException, *errors) as err:
        print(f"[{name}] error: {err}", file=sys.stderr)
        sys.exit(2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # rclpy's handler shut the context down while a callback ran, and the callback's next
        # publish raised: that is the shutdown that was asked for, not a failure (exit 0).
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # one clean shutdown, even if signalled twice
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        for node in reversed(nodes):
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def subscribe_decoded(node, msg_type, topic: str, callback, qos):
    """Subscribe to Transition or SceneState raw and decode with plumbing.cdr (27 against 413 us to take a
    Transition of 8 spheres with its arrays, measured here): `callback` gets a message-like object whose
    ObjectState[] is a cdr.ObjectStates. Bytes that are no whole message of the type are refused through the node's
    `health` (counted, rate-limited), never raised into the executor."""
    from intuphys_sim.plumbing import cdr

    decode = {"Transition": cdr.decode_transition, "SceneState": cdr.decode_scene_state}[msg_type.__name__]

    def take(data: bytes) -> None:
        try:
            msg = decode(data)
        except cdr.CdrError as err:
            return node.health.reject(topic, "malformed", str(err))
        callback(msg)

    return node.create_subscription(msg_type, topic, take, qos, raw=True)
