"""`graph`: the same node classes in one process on one executor (the composed mode, for speed).

    ros2 run intuphys_agent graph --nodes simulator,predictor,motivator,actor,recorder \
        --ros-args --params-file params.yaml

Each node keeps its own name, parameters (the params file is keyed by node name)
and topics, exactly as when they run as separate processes; only the transport
changes (intra-process hops, one thread: the learners no longer run in parallel).
"""
from __future__ import annotations

import argparse
import signal
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.utilities import remove_ros_args

from intuphys_sim.node_utils import warn_unknown_parameters


def factories():
    from intuphys_sim.simulator_node import SimulatorNode

    from .actor_node import ActorNode
    from .motivator_node import MotivatorNode
    from .predictor_node import PredictorNode

    out = {"simulator": SimulatorNode, "predictor": PredictorNode, "motivator": MotivatorNode, "actor": ActorNode}
    try:
        from .recorder_node import RecorderNode

        out["recorder"] = RecorderNode
    except ImportError:  # pragma: no cover - the recorder is optional here
        pass
    return out


def main(args=None):
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    ap = argparse.ArgumentParser(prog="graph", description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", default="simulator,predictor,motivator,actor,recorder",
                    help="comma-separated nodes to run, in start order")
    opts = ap.parse_args(argv)
    known = factories()
    names = [n for n in opts.nodes.split(",") if n]
    unknown = [n for n in names if n not in known]
    if unknown:
        sys.exit(f"graph: unknown node(s) {unknown}; known: {', '.join(known)}")
    rclpy.init(args=args)
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    executor = SingleThreadedExecutor()
    nodes = []
    try:
        for n in names:
            nodes.append(known[n]())
            warn_unknown_parameters(nodes[-1])
            executor.add_node(nodes[-1])
        executor.spin()
    except (ValueError, ParameterException) as err:
        print(f"[graph] error: {err}", file=sys.stderr)
        sys.exit(2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    main()
