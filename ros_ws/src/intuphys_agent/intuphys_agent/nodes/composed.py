"""`graph`: the same node classes in one process on one executor (the composed mode, for speed).

    ros2 run intuphys_agent graph --nodes simulator,predictor,motivator,actor,recorder \
        --ros-args --params-file params.yaml

Each node keeps its own name, parameters (the params file is keyed by node name)
and topics, exactly as when they run as separate processes; only the transport
changes (intra-process hops, one thread: the learners no longer run in parallel).
"""
from __future__ import annotations

import argparse
import sys

from rclpy.utilities import remove_ros_args

from intuphys_sim.plumbing.node_utils import run_nodes


def factories():
    from intuphys_agent.nodes.actor import ActorNode
    from intuphys_agent.nodes.motivator import MotivatorNode
    from intuphys_agent.nodes.predictor import PredictorNode
    from intuphys_agent.nodes.recorder import RecorderNode
    from intuphys_sim.nodes.simulator import SimulatorNode

    return {"simulator": SimulatorNode, "predictor": PredictorNode, "motivator": MotivatorNode, "actor": ActorNode,
            "recorder": RecorderNode}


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
    run_nodes([known[n] for n in names], "graph", args, errors=(FileExistsError,))


if __name__ == "__main__":
    main()
