"""The closed loop, composed from the parts: observe -> select -> (world push) -> loss -> reward ->
store -> train. The ROS nodes call the same parts (see the README), the no-ROS loop calls `Agent`:
`run_loop` with one World, `run_loop_many` with E of them (one batched choice and one loss pass a round)."""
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
from .overlap import make_worker
from .roles import ActorRole, PredictorRole, make_selector  # noqa: F401 - make_selector re-exported
from .seeding import seed_everything

OVERLAP_WORKERS = (None, "process", "thread")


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
    env: int = 0  # which of the E parallel environments made it (observe_many); 0 for observe


class Agent:
    """The whole learning agent of one scene, ROS-free: the predictor and actor roles of the ROS
    graph (core.roles) and the motivator between them, in one process.

    agent = Agent(config, world.initial_position, world.radii, world.masses)
    choice = agent.act(pos, vel); force = agent.force(choice)
    info = agent.observe(choice, before_pos, before_vel, after_pos, after_vel, reset)
    """

    def __init__(self, config: AgentConfig, initial_position, radii, masses, train_overlap: str | None = None):
        """`train_overlap`: None trains the two networks one after the other; 'process' or 'thread' runs each
        predictor step in a worker of that kind while the DQN steps of the same interaction or round run, on
        a second core (core/overlap.py: 'process' is a forked child on the predictor's weights in shared
        memory, a thread where the platform cannot fork; a 'thread' shares the GIL with the DQN's steps, which
        on 3 objects took 1.8x their time alone beside it, 1.2x beside the process, bench_overlap.py). The
        same choices and weights as one after the other (the batches are drawn first, in the same order).
        Opt-in, this loop only (the ROS graph's predictor and actor are processes of their own), so not a
        config field: the parallel-environments study's speed runs (bench_envs, bench_75k) set it."""
        config.validate()
        if train_overlap not in OVERLAP_WORKERS:
            raise ValueError(f"train_overlap must be one of {OVERLAP_WORKERS}, got {train_overlap!r}")
        if train_overlap and (config.dqn.refresh_reward or config.dqn.encoder == "predictor"):
            raise ValueError("train_overlap runs the predictor's step beside the DQN's, but "
                             + ("dqn.refresh_reward" if config.dqn.refresh_reward else "dqn.encoder 'predictor'")
                             + " makes the DQN read the predictor during its step: train_overlap None, "
                             "or turn that off (refresh_reward false, encoder 'own')")
        self.train_overlap = train_overlap
        self.config = config
        self.rng = seed_everything(config.seed)
        # One featurizer and one generator for both roles: what the nodes do in two processes,
        # in one, with the same random stream as a single learner would use.
        self.featurizer = Featurizer(initial_position, radii, masses)
        shared = dict(rng=self.rng, featurizer=self.featurizer)
        self.predictor_role = PredictorRole(config, initial_position, radii, masses, **shared)
        self.motivator = Motivator(config.motivator)
        encoder = self.predictor_role.predictor.net.encoder if config.dqn.encoder == "predictor" else None
        self.actor_role = ActorRole(config, initial_position, radii, masses, encoder=encoder, **shared)
        self.num_objects = self.actor_role.num_objects
        self.actions = self.actor_role.actions  # [A, 3] N
        self.num_actions = self.actor_role.num_actions
        self._worker = None  # train_overlap's worker (core/overlap.py), made on first use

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

    def act_many(self, pos, vel) -> list[Choice]:
        """Choices for E environments waiting in states (pos, vel) [E, N, 3], from one forward pass and
        distinct within the call (ActorRole.act_many); for E = 1 it is act."""
        return self.actor_role.act_many(pos, vel)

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

    def observe_many(self, choices, before_pos, before_vel, after_pos, after_vel, reset) -> list[StepInfo]:
        """The E transitions of a round of parallel environments (states [E, N, 3], reset [E]; E = 1 is
        observe): their losses in one predictor pass, all before any training on them (each measures how
        surprising its push was); rewards through the one motivator in environment order, as the
        transitions would arrive one by one; store all E; train as config.parallel_updates says:
        'per_transition' trains after each one is stored (E times a round, what E single observes would
        do), 'per_round' once after all E are stored, with the E newest in every batch, and
        'predictor_per_round' the predictor once so (its step is the round's cost) and the DQN E times
        (coverage follows the DQN's steps per interaction), every batch with the E newest."""
        e = len(choices)
        focus, relation, action = (np.array([c[k] for c in choices], np.int64) for k in range(3))  # [E] each
        forces = self.actions[action]  # [E, 3] N
        info = self.predictor_role.evaluate(before_pos, before_vel, after_pos, after_vel, focus, relation, forces)
        rewards = [float(self.motivator.reward(float(loss))) for loss in info.loss]  # info.loss: [E]
        per_round = self.config.predictor_per_round  # per_transition trains after each, below
        out = []
        for k in range(e):
            sample = (before_pos[k], before_vel[k], after_pos[k], after_vel[k], focus[k], relation[k], forces[k])
            tidx = self.predictor_role.store(*sample)
            new = self.actor_role.store(choices[k], before_pos[k], before_vel[k], rewards[k], after_pos[k],
                                        after_vel[k], bool(reset[k]), tidx)
            pl, dl = (float("nan"), float("nan")) if per_round else self.train()
            out.append(StepInfo(choices[k], float(info.loss[k]), rewards[k], float(info.pos_err[k]),
                                float(info.vel_err[k]), new, self.coverage.action_coverage(), pl, dl, k))
        if per_round:  # the round's training, reported with each of its transitions
            pl, dl = self.train(e, 1 if self.config.dqn_per_round else e)
            out = [i._replace(predictor_loss=pl, dqn_loss=dl) for i in out]
        return out

    def _refreshed_rewards(self, transitions: np.ndarray) -> np.ndarray:
        # R relabelled by the current predictor: a tried choice's reward falls as it is learned.
        batch = self.prediction_buffer.get(transitions)
        return self.motivator.reward(self.predictor.loss(batch).loss, update=False)

    def train(self, latest: int = 1, dqn_calls: int = 1) -> tuple[float, float]:
        """The training steps of one interaction (or of one round of E, latest = E, whose batches hold
        the E newest): predictor first (so fresh rewards see it), then `dqn_calls` times the DQN's.
        With train_overlap the predictor's batches are drawn first, as here, and its steps run in a worker
        of that kind during the DQN's: the same random stream and arithmetic, on two cores."""
        if not self.train_overlap:
            pl = self.predictor_role.train(latest)
            for _ in range(dqn_calls):
                dl = self.actor_role.train(self._refreshed_rewards, latest)
            return pl, dl
        if self._worker is None:
            self._worker = make_worker(self.predictor_role, self.train_overlap)
        # Neither network reads the other during its step (checked in __init__), so the predictor's step
        # runs beside the DQN's: in a forked process by default, whose shared weights the parent reads only
        # after result() (a thread of this process shares the GIL with the DQN's small steps: core/overlap.py).
        self._worker.submit(self.predictor_role.sample_batches(latest))
        try:
            for _ in range(dqn_calls):
                dl = self.actor_role.train(None, latest)
        finally:
            pl = self._worker.result()  # a failure in the worker is raised here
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

    def close(self) -> None:
        """Stop train_overlap's worker, if one runs (a process worker also stops when the agent is collected
        or the interpreter exits); the agent trains on, and starts a new one when it next needs it."""
        if self._worker is not None:
            self._worker.close()
            self._worker = None

    def load_state_dict(self, state: dict) -> None:
        self.close()  # the loaded optimizer state is new tensors: a process worker would step the old ones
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


def _result(agent: Agent, t0: float) -> RunResult:
    cov = agent.coverage
    return RunResult(agent.interactions, cov.full_at, cov.action_coverage(), cov.triple_fraction(),
                     time.perf_counter() - t0)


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
    return _result(agent, t0)


def run_loop_many(worlds, agent: Agent, max_interactions: int, stop_at_full_coverage: bool = True,
                  callback: Callable[[StepInfo], None] | None = None) -> RunResult:
    """Drive E World-like objects (each its own simulator) with one agent, in rounds: one batched
    choice for the E waiting states (act_many), a push in each world, then observe_many of the E
    transitions. Coverage is the agent's, counted once over all of them, so `interactions` is the sum
    over the environments and full_at the count at the transition that completed it. The last round
    is cut to what max_interactions leaves. With one world it is run_loop: the same choices, losses
    and full_at for a seed."""
    worlds = list(worlds)
    t0 = time.perf_counter()
    while agent.interactions < max_interactions:
        active = worlds[: max_interactions - agent.interactions]
        states = [w.state() for w in active]
        pos = np.stack([p for p, _ in states])  # [E, N, 3]
        vel = np.stack([v for _, v in states])  # [E, N, 3]
        choices = agent.act_many(pos, vel)
        results = [w.push(c.focus, agent.force(c)) for w, c in zip(active, choices)]
        infos = agent.observe_many(choices, *(np.stack([getattr(r, f) for r in results]) for f in (
            "before_position", "before_velocity", "after_position", "after_velocity")),  # [E, N, 3] each
            np.array([r.reset for r in results]))  # [E]
        if callback:
            for info in infos:
                callback(info)
        if stop_at_full_coverage and agent.coverage.full:
            break
    return _result(agent, t0)
