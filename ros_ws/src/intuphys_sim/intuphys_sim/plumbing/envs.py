"""Parallel environments: E simulators in namespaces env0 .. env{E-1}, one learner for all.

With E = 1 nothing changes: one simulator in the graph's own namespace and the topic
names of today (`scene_state`, `transition`, ...). With E > 1 simulator k runs with
`-r __ns:=/env<k>` (its relative topics become `/env<k>/scene_state`, ...), and the
actor, predictor, motivator and recorder, which stay in the graph's namespace, take an
`envs` parameter and subscribe and publish `env<k>/<topic>` for every k (relative names,
so a whole graph pushed into a namespace keeps working).

The topics of one environment (ENV_TOPICS) go to its namespace; agent_status (one
agent), /clock and /diagnostics do not. No rclpy import here.
"""
from __future__ import annotations

from intuphys_sim.spec import Range, Spec

MAX_ENVS = 64
ENV_TOPICS = ("scene_state", "force_command", "transition", "prediction_loss", "intrinsic_reward", "markers")

ENVS = Spec(1, "environments served: 1 = one simulator in this node's namespace (topics scene_state, ...); "
               f"E > 1 = simulators in namespaces env0 .. env<E-1> (topics env<k>/scene_state, ...), at most "
               f"{MAX_ENVS}", Range(1, MAX_ENVS, integer=True))


def namespace(envs: int, k: int) -> str:
    """The namespace of environment k ('' when there is one environment)."""
    return "" if envs == 1 else f"env{k}"


def topic(envs: int, k: int, name: str) -> str:
    """The relative name of environment k's topic `name` as the learner nodes see it."""
    ns = namespace(envs, k)
    return f"{ns}/{name}" if ns else name


STATE_ID = "state interaction_id"  # the /diagnostics key: the interaction a node's latest scene_state names


def state_key(envs: int, k: int) -> str:
    """The /diagnostics key under which a learner says which interaction environment k's latest
    scene_state names (the actor reads it to know the learners have seen a restarted simulator)."""
    return STATE_ID if envs == 1 else f"{namespace(envs, k)} {STATE_ID}"


def label(envs: int, k: int) -> str:
    """'env1: ' for log lines of one environment; '' with one environment (today's lines)."""
    return f"{namespace(envs, k)}: " if envs > 1 else ""


def expand(envs: int, name: str) -> list[str]:
    """The topics `name` stands for: one per environment if it is an environment's topic
    (`scene_state` -> `env0/scene_state`, `env1/scene_state`, ...), else itself."""
    if name in ENV_TOPICS:
        return [topic(envs, k, name) for k in range(envs)]
    return [name]
