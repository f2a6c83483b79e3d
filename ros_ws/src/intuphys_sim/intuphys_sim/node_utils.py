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


def run_nodes(factories, name: str, args=None, errors: tuple = ()) -> None:
    """Create the nodes (in order) and spin them on one executor until Ctrl-C, SIGTERM or shutdown.

    One main for every intuphys executable: SIGTERM (what `kill`, systemd and launch's
    escalation send) ends the spin like SIGINT, so each node's destroy_node() writes its
    last checkpoint or closes its file, once, even if signalled again meanwhile. Bad
    parameters (ValueError, rclpy's ParameterException, or `errors`) exit with status 2
    and one line that says what was wrong.
    """
    import signal
    import sys

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    def terminate(signum, frame):
        raise KeyboardInterrupt

    # Before rclpy.init: rclpy's own handler then wakes the executor and chains to this one; set
    # after it, a node without a timer (simulator, predictor, motivator) never woke to stop.
    signal.signal(signal.SIGTERM, terminate)
    rclpy.init(args=args)
    executor = SingleThreadedExecutor()
    nodes = []
    try:
        for factory in factories:
            nodes.append(factory())
            warn_unknown_parameters(nodes[-1])
            executor.add_node(nodes[-1])
        executor.spin()
    except (ValueError, ParameterException, *errors) as err:
        print(f"[{name}] error: {err}", file=sys.stderr)
        sys.exit(2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # one clean shutdown, even if signalled twice
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        for node in reversed(nodes):
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
