"""What every agent node shares: its parameters from the core config, checkpoints, main()."""
from __future__ import annotations

import pathlib

from intuphys_agent.core.config import AgentConfig
from intuphys_agent.nodes.parameters import declare_config
from intuphys_sim.plumbing.node_utils import run_nodes
from intuphys_sim.plumbing.params import declare
from intuphys_sim.spec import Range, Spec

COMMON = {
    "checkpoint_dir": Spec("", "folder of this node's checkpoint (<dir>/<node>.pt; the motivator's "
                               "<dir>/motivator.json); '' = no checkpoints"),
    "checkpoint_every": Spec(500, "interactions between checkpoints (also written on shutdown)",
                             Range(1, integer=True)),
    "resume": Spec(True, "start from this node's checkpoint in checkpoint_dir if it exists"),
}


def declare_agent_config(node, skip_prefixes=()) -> AgentConfig:
    """Declare the AgentConfig fields this node uses as ROS parameters (dotted names) and validate them."""
    from intuphys_agent.nodes.parameters import flatten

    skip = {name for name in flatten(AgentConfig()) if name.startswith(tuple(skip_prefixes))}
    return declare_config(node, AgentConfig(), skip=skip)


def declare_common(node) -> dict:
    return declare(node, COMMON)


def checkpoint_path(params: dict, name: str) -> pathlib.Path | None:
    return pathlib.Path(params["checkpoint_dir"]) / f"{name}.pt" if params["checkpoint_dir"] else None


def run(node_factory, args=None) -> None:
    """The main of an agent node (intuphys_sim.plumbing.node_utils.run_nodes)."""
    run_nodes([node_factory], node_factory.NODE_NAME, args)
