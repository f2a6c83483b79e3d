"""The closed loop, composed from the parts: observe -> select -> (world push) -> loss -> reward ->
store -> train. The ROS nodes call the same parts (see the README), the no-ROS loop calls `Agent`."""
from __future__ import annotations

import random
import time
from typing import Callable, NamedTuple

import numpy as np
import torch

from .actions import Choice, action_set
from .baselines import DQNSelector, RandomSelector, Selector, SweepSelector, UCB1Selector
from .buffers import ActorBuffer, PredictionBuffer
from .config import AgentConfig
from .coverage import Coverage
from .dqn import DQNLearner
from .features import Featurizer
from .motivator import Motivator
from .predictor import Predictor, as_batch
from .seeding import seed_everything, set_torch_threads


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


def make_selector(config: AgentConfig, learner: DQNLearner | None, num_objects: int, num_actions: int,
                  rng: np.random.Generator) -> Selector:
    """The selector named by config.selector."""
    name = config.selector
    if name in ("agent", "epsilon_greedy"):
        return DQNSelector(learner)
    if name == "random":
        return RandomSelector(num_objects, num_actions, rng)
    if name == "sweep":
        return SweepSelector(num_objects, num_actions, rng)
    if name == "ucb1":
        return UCB1Selector(num_objects, num_actions, rng, c=config.ucb_c)
    raise ValueError(f"unknown selector {name!r}")


class Agent:
    """The whole learning agent of one scene, ROS-free.

    agent = Agent(config, world.initial_position, world.radii, world.masses)
    choice = agent.act(pos, vel); force = agent.force(choice)
    info = agent.observe(choice, before_pos, before_vel, after_pos, after_vel, reset)
    """

    def __init__(self, config: AgentConfig, initial_position, radii, masses):
        config.validate()
        self.config = config
        self.rng = seed_everything(config.seed)
        self.num_objects = n = len(radii)
        self.actions = action_set(config.action_set, config.max_force)  # [A, 3] N
        self.num_actions = a = len(self.actions)
        self.featurizer = Featurizer(initial_position, radii, masses, config.features)
        self.predictor = Predictor(self.featurizer, config.predictor)
        self.motivator = Motivator(config.motivator)
        self.coverage = Coverage(n, a)
        stationary = config.mode == "stationary"
        self.learner: DQNLearner | None = None
        if config.selector in ("agent", "epsilon_greedy"):
            dqn_cfg = config.dqn
            if config.selector == "epsilon_greedy":
                # The baseline: unnormalized Q, random choice with probability epsilon (0.1 unless set).
                dqn_cfg = type(dqn_cfg).from_dict({**dqn_cfg.to_dict(), "normalize": "none",
                                                   "epsilon": dqn_cfg.epsilon or 0.1})
            self.learner = DQNLearner(self.featurizer, a, dqn_cfg, stationary, self.rng)
        self.selector = make_selector(config, self.learner, n, a, self.rng)
        b = config.buffers
        self.prediction_buffer = PredictionBuffer(b.prediction_capacity, n)
        self.actor_buffer = ActorBuffer(b.actor_capacity, n, b.stratified) if self.learner is not None else None
        self.interactions = 0

    # -- acting -------------------------------------------------------------------------
    def act(self, pos, vel) -> Choice:
        """The selector's choice in state (pos, vel) [N, 3] (world frame)."""
        set_torch_threads(self.config.act_threads)
        return self.selector.select(pos, vel)

    def force(self, choice: Choice) -> np.ndarray:
        """The force [3] N of a choice's action."""
        return self.actions[choice[2]].copy()

    # -- learning -----------------------------------------------------------------------
    def observe(self, choice: Choice, before_pos, before_vel, after_pos, after_vel, reset: bool) -> StepInfo:
        """Loss of the new transition before training on it -> reward -> store -> train both networks."""
        focus, relation, action = choice
        force = self.actions[action]
        set_torch_threads(self.config.train_threads)
        info = self.predictor.loss(as_batch(before_pos, before_vel, after_pos, after_vel, focus, relation, force))
        loss = float(info.loss[0])
        reward = float(self.motivator.reward(loss))
        tidx = self.prediction_buffer.add(before_pos, before_vel, after_pos, after_vel, focus, relation, force)
        if self.actor_buffer is not None:
            self.actor_buffer.add(before_pos, before_vel, focus, relation, action, reward, after_pos, after_vel,
                                  reset, tidx)
        self.selector.update(choice, reward)
        new = self.coverage.record(focus, relation, action)
        self.interactions += 1
        pl, dl = self.train()
        return StepInfo(choice, loss, reward, float(info.pos_err[0]), float(info.vel_err[0]), new,
                        self.coverage.action_coverage(), pl, dl)

    def train(self) -> tuple[float, float]:
        """The training steps of one interaction: predictor first (so fresh rewards see it), then DQN."""
        pc = self.config.predictor
        pl = dl = float("nan")
        for _ in range(pc.updates_per_step):
            pl = self.predictor.train_step(self.prediction_buffer.sample(pc.batch_size, self.rng, pc.include_latest))
        if self.learner is not None:
            dc = self.learner.config
            for _ in range(dc.updates_per_step):
                obj, slot = self.actor_buffer.sample_slots(dc.batch_size, self.rng, dc.include_latest)
                batch = self.actor_buffer.get(obj, slot)
                reward = None
                if dc.refresh_reward:
                    # R relabelled by the current predictor: a tried choice's reward falls as it is learned.
                    tr = self.prediction_buffer.get(self.actor_buffer.transition[obj, slot])
                    reward = self.motivator.reward(self.predictor.loss(tr).loss, update=False)
                dl = self.learner.train_step(batch, reward)
        return pl, dl

    # -- persistence --------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "config": self.config.to_dict(),
            "predictor": self.predictor.state_dict(),
            "learner": self.learner.state_dict() if self.learner is not None else None,
            "motivator": self.motivator.state_dict(),
            "prediction_buffer": self.prediction_buffer.state_dict(),
            "actor_buffer": self.actor_buffer.state_dict() if self.actor_buffer is not None else None,
            "coverage": self.coverage.state_dict(),
            "selector": self.selector.state_dict(),
            "interactions": self.interactions,
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "py_rng": random.getstate(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.predictor.load_state_dict(state["predictor"])
        if self.learner is not None:
            self.learner.load_state_dict(state["learner"])
        self.motivator.load_state_dict(state["motivator"])
        self.prediction_buffer.load_state_dict(state["prediction_buffer"])
        if self.actor_buffer is not None:
            self.actor_buffer.load_state_dict(state["actor_buffer"])
        self.coverage.load_state_dict(state["coverage"])
        self.selector.load_state_dict(state["selector"])
        self.interactions = int(state["interactions"])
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
