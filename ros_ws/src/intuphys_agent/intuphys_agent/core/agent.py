"""The closed loop, composed from the parts: observe -> select -> (world push) -> loss -> reward ->
store -> train. The ROS nodes call the same parts (see the README), the no-ROS loop calls `Agent`."""
from __future__ import annotations

import random
import time
from typing import Callable, NamedTuple

import numpy as np
import torch

from .actions import Choice
from .config import AgentConfig
from .features import Featurizer
from .motivator import Motivator
from .roles import ActorRole, PredictorRole, make_selector  # noqa: F401 - make_selector re-exported
from .seeding import seed_everything


class StepInfo(NamedTuple):
    """What `Agent.observe` did with one interaction."""

    choice: Choice
    loss: float  # paper's loss of the transition before training on it [m + m/s]
    reward: float  # R = phi(loss) / U
    pos_err: float  # [m], mean over focus and relation
    vel_err: float  # [m/s]
    new_triple: bool  # first time this (i, r, a) was tried
    coverage: float  # action coverage after this interaction
    predictor_loss: float  # mean scaled training loss of the last predictor step (nan if none)
    dqn_loss: float  # last DQN step's loss (nan if none)


class Agent:
    """The whole learning agent of one scene, ROS-free: the predictor and actor roles of the ROS
    graph (core.roles) and the motivator between them, in one process.

    agent = Agent(config, world.initial_position, world.radii, world.masses)
    choice = agent.act(pos, vel); force = agent.force(choice)
    info = agent.observe(choice, before_pos, before_vel, after_pos, after_vel, reset)
    """

    def __init__(self, config: AgentConfig, initial_position, radii, masses):
        config.validate()
        self.config = config
        self.rng = seed_everything(config.seed)
        # One featurizer and one generator for both roles: what the nodes do in two processes,
        # in one, with the same random stream as a single learner would use.
        self.featurizer = Featurizer(initial_position, radii, masses, config.features)
        shared = dict(rng=self.rng, featurizer=self.featurizer)
        self.predictor_role = PredictorRole(config, initial_position, radii, masses, **shared)
        self.motivator = Motivator(config.motivator)
        encoder = self.predictor_role.predictor.net.encoder if config.dqn.encoder == "predictor" else None
        self.actor_role = ActorRole(config, initial_position, radii, masses, encoder=encoder, **shared)
        self.num_objects = self.actor_role.num_objects
        self.actions = self.actor_role.actions  # [A, 3] N
        self.num_actions = self.actor_role.num_actions

    # The parts, by the names the experiments and tests use.
    predictor = property(lambda self: self.predictor_role.predictor)
    prediction_buffer = property(lambda self: self.predictor_role.buffer)
    learner = property(lambda self: self.actor_role.learner)
    selector = property(lambda self: self.actor_role.selector)
    actor_buffer = property(lambda self: self.actor_role.buffer)
    coverage = property(lambda self: self.actor_role.coverage)
    interactions = property(lambda self: self.actor_role.interactions)

    # -- acting -------------------------------------------------------------------------
    def act(self, pos, vel) -> Choice:
        """The selector's choice in state (pos, vel) [N, 3] (world frame)."""
        return self.actor_role.act(pos, vel)

    def force(self, choice: Choice) -> np.ndarray:
        """The force [3] N of a choice's action."""
        return self.actor_role.force(choice)

    # -- learning -----------------------------------------------------------------------
    def observe(self, choice: Choice, before_pos, before_vel, after_pos, after_vel, reset: bool) -> StepInfo:
        """Loss of the new transition before training on it -> reward -> store -> train both networks
        (the order of the graph: predictor, motivator, actor)."""
        focus, relation, action = choice
        sample = (before_pos, before_vel, after_pos, after_vel, focus, relation, self.actions[action])
        info = self.predictor_role.evaluate(*sample)
        loss = float(info.loss[0])
        reward = float(self.motivator.reward(loss))
        tidx = self.predictor_role.store(*sample)
        new = self.actor_role.store(choice, before_pos, before_vel, reward, after_pos, after_vel, reset, tidx)
        pl, dl = self.train()
        return StepInfo(choice, loss, reward, float(info.pos_err[0]), float(info.vel_err[0]), new,
                        self.coverage.action_coverage(), pl, dl)

    def _refreshed_rewards(self, transitions: np.ndarray) -> np.ndarray:
        # R relabelled by the current predictor: a tried choice's reward falls as it is learned.
        batch = self.prediction_buffer.get(transitions)
        return self.motivator.reward(self.predictor.loss(batch).loss, update=False)

    def train(self) -> tuple[float, float]:
        """The training steps of one interaction: predictor first (so fresh rewards see it), then DQN."""
        pl = self.predictor_role.train()
        dl = self.actor_role.train(self._refreshed_rewards)
        return pl, dl

    # -- persistence --------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "config": self.config.to_dict(),
            "predictor_role": self.predictor_role.state_dict(),
            "actor_role": self.actor_role.state_dict(),
            "predictor_interactions": self.predictor_role.interactions,
            "interactions": self.actor_role.interactions,
            "motivator": self.motivator.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "py_rng": random.getstate(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.predictor_role.load_state_dict(state["predictor_role"])
        self.actor_role.load_state_dict(state["actor_role"])
        self.predictor_role.interactions = int(state["predictor_interactions"])
        self.actor_role.interactions = int(state["interactions"])
        self.motivator.load_state_dict(state["motivator"])
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        random.setstate(state["py_rng"])


class RunResult(NamedTuple):
    interactions: int  # interactions done
    full_at: int | None  # interaction count at which coverage first reached 1
    coverage: float
    triple_fraction: float
    seconds: float


def run_loop(world, agent: Agent, max_interactions: int, stop_at_full_coverage: bool = True,
             callback: Callable[[StepInfo], None] | None = None) -> RunResult:
    """Drive a World-like object (`state()`, `push(focus, force)` -> StepResult) with the agent."""
    t0 = time.perf_counter()
    while agent.interactions < max_interactions:
        pos, vel = world.state()
        choice = agent.act(pos, vel)
        r = world.push(choice.focus, agent.force(choice))
        info = agent.observe(choice, r.before_position, r.before_velocity, r.after_position, r.after_velocity,
                             r.reset)
        if callback:
            callback(info)
        if stop_at_full_coverage and agent.coverage.full:
            break
    cov = agent.coverage
    return RunResult(agent.interactions, cov.full_at, cov.action_coverage(), cov.triple_fraction(),
                     time.perf_counter() - t0)
