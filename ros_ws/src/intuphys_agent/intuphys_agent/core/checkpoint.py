"""Checkpoints: networks, optimisers, buffers, counters and RNG states, so a resumed run makes
exactly the choices the uninterrupted run would have made."""
from __future__ import annotations

import os
import pathlib

import torch

from .agent import Agent
from .config import AgentConfig


def save(agent: Agent, path, extra: dict | None = None) -> pathlib.Path:
    """Write the agent's full state (atomically: a temporary file, then a rename)."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = agent.state_dict()
    state["scene"] = {"initial_position": agent.featurizer.initial_position, "radii": agent.featurizer.radii,
                      "masses": agent.featurizer.masses}
    state["extra"] = extra or {}
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)
    return path


def load(path) -> tuple[Agent, dict]:
    """Rebuild an Agent from a checkpoint; returns (agent, extra)."""
    state = torch.load(pathlib.Path(path), weights_only=False)
    scene = state["scene"]
    agent = Agent(AgentConfig.from_dict(state["config"]), scene["initial_position"], scene["radii"],
                  scene["masses"])
    agent.load_state_dict(state)
    return agent, state.get("extra", {})
