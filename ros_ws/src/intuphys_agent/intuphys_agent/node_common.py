"""What every agent node shares: its parameters from the core config, checkpoints, main()."""
from __future__ import annotations

import pathlib
import signal
import sys

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException

from intuphys_sim.node_utils import warn_unknown_parameters

from .core.config import AgentConfig
from .ros_params import declare_config

COMMON = {  # name: (default, description)
    "checkpoint_dir": ("", "folder of this node's checkpoint (<dir>/<node>.pt); '' = no checkpoints"),
    "checkpoint_every": (500, "interactions between checkpoints (also written on shutdown)"),
    "resume": (True, "start from <checkpoint_dir>/<node>.pt if it exists"),
}


def declare_agent_config(node, skip_prefixes=()) -> AgentConfig:
    """Declare the AgentConfig fields this node uses as ROS parameters (dotted names) and validate them."""
    from .ros_params import flatten

    skip = {name for name in flatten(AgentConfig()) if name.startswith(tuple(skip_prefixes))}
    return declare_config(node, AgentConfig(), skip=skip)


def declare_common(node) -> dict:
    return {name: node.declare_parameter(name, default, ParameterDescriptor(description=desc)).value
            for name, (default, desc) in COMMON.items()}


def checkpoint_path(params: dict, name: str) -> pathlib.Path | None:
    return pathlib.Path(params["checkpoint_dir"]) / f"{name}.pt" if params["checkpoint_dir"] else None


def run(node_factory, args=None) -> None:
    """Spin one node until Ctrl-C / SIGTERM / shutdown; bad parameters exit 2 with one clear line."""
    rclpy.init(args=args)
    # SIGTERM (what `kill`, systemd and launch's escalation send) shuts down cleanly like SIGINT,
    # so the node's destroy_node() writes its last checkpoint / closes its files.
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    node = None
    try:
        node = node_factory()
        warn_unknown_parameters(node)
        rclpy.spin(node)
    except (ValueError, ParameterException) as err:
        print(f"[{getattr(node_factory, 'NODE_NAME', 'node')}] error: {err}", file=sys.stderr)
        sys.exit(2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
