"""The agent split the way the ROS graph splits it (paper Fig. 1): a predictor and an actor.

`PredictorRole` owns the graph physics network and the prediction replay buffer;
`ActorRole` owns the object-oriented DQN (or a baseline selector), the actor
replay buffer and the coverage matrix. The motivator between them is
`core.motivator.Motivator`. Each role is what one node holds, so the predictor
and actor nodes stay thin adapters and their checkpoints are independent: a
restarted actor resumes from its own checkpoint while the predictor goes on.
The in-process `Agent` (core.agent) composes the same parts.
"""
from __future__ import annotations

import collections
import os
import pathlib
import random

import numpy as np
import torch

from .actions import Choice, action_set
from .baselines import DQNSelector, RandomSelector, Selector, SweepSelector, UCB1Selector
from .buffers import ActorBuffer, PredictionBuffer
from .config import AgentConfig
from .coverage import Coverage
from .dqn import DQNLearner
from .features import Featurizer
from .predictor import LossInfo, PredictionBatch, Predictor, as_batch
from .seeding import denormals_flushed, seed_everything, set_torch_threads


def make_selector(config: AgentConfig, learner: DQNLearner | None, num_objects: int, num_actions: int,
                  rng: np.random.Generator, tried=None) -> Selector:
    """The selector named by config.selector; `tried()` gives the DQN selectors the coverage matrix
    (DQNConfig.untried_margin)."""
    name = config.selector
    if name in ("agent", "epsilon_greedy"):
        return DQNSelector(learner, tried)
    if name == "random":
        return RandomSelector(num_objects, num_actions, rng)
    if name == "sweep":
        return SweepSelector(num_objects, num_actions, rng)
    if name == "ucb1":
        return UCB1Selector(num_objects, num_actions, rng, c=config.ucb_c)
    raise ValueError(f"unknown selector {name!r}")


def _rng_state(rng: np.random.Generator) -> dict:
    return {"rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(), "py_rng": random.getstate()}


def _set_rng_state(rng: np.random.Generator, state: dict) -> None:
    rng.bit_generator.state = state["rng"]
    torch.set_rng_state(state["torch_rng"])
    random.setstate(state["py_rng"])


def _without(config: dict, prefixes: tuple[str, ...], prefix: str = "") -> dict:
    """The nested config dict without the dotted fields that start with one of the prefixes."""
    out = {}
    for key, value in config.items():
        name = prefix + key
        if isinstance(value, dict):
            value = _without(value, prefixes, name + ".")
            if value:
                out[key] = value
        elif not name.startswith(prefixes):
            out[key] = value
    return out


class _Role:
    """Shared persistence: the scene arrays, config and a state dict saved atomically."""

    UNUSED: tuple[str, ...] = ()
    """Dotted AgentConfig prefixes this role never reads: its node does not declare them as parameters,
    so they hold defaults, not the run's values, and its checkpoint leaves them out (a reader of
    actor.pt must not take the defaults for the predictor node's settings); they load as defaults."""

    def __init__(self, config: AgentConfig, initial_position, radii, masses, rng=None, featurizer=None):
        """`rng`/`featurizer` are shared when one process holds both roles (core.agent.Agent);
        a role alone (a node) seeds its own."""
        config.validate()
        self.config = config
        self.scene = {"initial_position": np.asarray(initial_position, np.float64),
                      "radii": np.asarray(radii, np.float64), "masses": np.asarray(masses, np.float64)}
        self.num_objects = len(radii)
        self.rng = rng if rng is not None else seed_everything(config.seed)
        self.featurizer = featurizer or Featurizer(initial_position, radii, masses)
        self.interactions = 0

    def matches(self, initial_position, radii, masses) -> bool:
        """True if this role was built for the scene described by these arrays."""
        return (len(radii) == self.num_objects
                and np.allclose(initial_position, self.scene["initial_position"], atol=1e-6)
                and np.allclose(radii, self.scene["radii"]) and np.allclose(masses, self.scene["masses"]))

    def save(self, path) -> pathlib.Path:
        path = pathlib.Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        state = {"kind": type(self).__name__, "config": _without(self.config.to_dict(), self.UNUSED),
                 "scene": self.scene, "interactions": self.interactions, **_rng_state(self.rng), **self.state_dict()}
        tmp = path.with_suffix(path.suffix + ".tmp")
        torch.save(state, tmp)
        os.replace(tmp, path)  # atomic: a kill mid-save leaves the previous checkpoint intact
        return path

    @classmethod
    def load(cls, path):
        state = torch.load(pathlib.Path(path), weights_only=False)
        if state.get("kind") != cls.__name__:
            raise ValueError(f"{path}: a {state.get('kind')} checkpoint, not a {cls.__name__} one")
        s = state["scene"]
        role = cls(AgentConfig.from_dict(state["config"]), s["initial_position"], s["radii"], s["masses"])
        role.load_state_dict(state)
        role.interactions = int(state["interactions"])
        _set_rng_state(role.rng, state)
        return role


class PredictorRole(_Role):
    """The predictor node's core: loss of each new transition before training on it, store, train."""

    UNUSED = ("dqn.", "motivator.", "ucb_c", "selector")

    def __init__(self, config: AgentConfig, initial_position, radii, masses, rng=None, featurizer=None):
        super().__init__(config, initial_position, radii, masses, rng, featurizer)
        self.predictor = Predictor(self.featurizer, config.predictor)
        self.buffer = PredictionBuffer(config.buffers.prediction_capacity, self.num_objects,
                                       spin=self.predictor.carries_spin)
        self.last_train_loss = float("nan")
        # prior_spin 'carried': the spin the prior left each recent after-state with, keyed by that state's
        # bytes. A transition whose before-state is one of them continues that episode (the non-stationary
        # problem; any of E environments); any other (a reset, the stationary problem's resting state, a
        # first message) starts without spin. No environment index is needed, so nodes and replays alike
        # get the same spins from the same transitions in the same order. The value is the transition
        # itself until a later one asks for it (then its end spin [N, 2]): the stationary problem, whose
        # after-states never come back, pays a dictionary entry, not a prior step.
        self._spins: collections.OrderedDict[bytes, object] = collections.OrderedDict()

    def carried_to(self, initial_position, radii, masses, scene: str | None = None) -> "PredictorRole":
        """A role for another scene that starts from this one's trained network (zero-shot, issue 10): the
        same options, the network's and the optimiser's state (GraphPhysicsNetwork's weights do not depend
        on the object count: evaluation.predictor_for_scene), with an empty buffer and no spins; `scene`
        names it in its config."""
        data = self.config.to_dict()
        if scene:
            data["scene"] = scene
        role = PredictorRole(AgentConfig.from_dict(data), initial_position, radii, masses)
        role.predictor.load_state_dict(self.predictor.state_dict())
        return role

    # After-states remembered. Only each environment's newest is ever continued, so this is far more than
    # the environments that run at once, and it bounds what a stationary run's checkpoint carries.
    SPIN_MEMORY = 64

    @staticmethod
    def _state_key(pos, vel) -> bytes:
        return np.ascontiguousarray(np.concatenate([np.ravel(pos), np.ravel(vel)]), np.float64).tobytes()

    def start_spin(self, before_pos, before_vel) -> np.ndarray | None:
        """The spin [N, 2] (or [B, N, 2] for [B, N, 3] states) m/s that the prior starts these states with:
        what it left the same state with at the end of a stored transition, else none; None without
        prior_spin 'carried'."""
        if not self.predictor.carries_spin:
            return None
        bp, bv = np.asarray(before_pos, np.float64), np.asarray(before_vel, np.float64)
        if bp.ndim != 2:
            return np.stack([self.start_spin(p, v) for p, v in zip(bp, bv)])
        key = self._state_key(bp, bv)
        end = self._spins.get(key)
        if end is None:
            return np.zeros((bp.shape[0], 2))
        if isinstance(end, PredictionBatch):  # first asked for: the prior's end spin of that transition
            end = self._spins[key] = self.predictor.next_roll(end)[0]
        return end.copy()

    def _remember(self, one: PredictionBatch) -> None:
        """Keep a stored transition (one, with its start spin) for the episode it may continue."""
        self._spins[self._state_key(one.after_pos[0], one.after_vel[0])] = one
        while len(self._spins) > self.SPIN_MEMORY:
            self._spins.popitem(last=False)

    def evaluate(self, before_pos, before_vel, after_pos, after_vel, focus, relation, force) -> LossInfo:
        """The paper's loss of one or many transitions under the current network (no training)."""
        set_torch_threads()
        return self.predictor.loss(as_batch(before_pos, before_vel, after_pos, after_vel, focus, relation, force,
                                            self.start_spin(before_pos, before_vel)))

    def store(self, before_pos, before_vel, after_pos, after_vel, focus, relation, force, before_roll=None) -> int:
        """Add a transition to the prediction buffer; returns its buffer index. With prior_spin 'carried'
        it keeps the transition's start spin (before_roll [N, 2] m/s, None: start_spin's), and remembers
        the spin its after-state ends with."""
        if not self.predictor.carries_spin:
            roll = None
        else:
            roll = (self.start_spin(before_pos, before_vel) if before_roll is None
                    else np.asarray(before_roll, np.float64))
        index = self.buffer.add(before_pos, before_vel, after_pos, after_vel, focus, relation, force, roll)
        if roll is not None:
            self._remember(as_batch(before_pos, before_vel, after_pos, after_vel, focus, relation, force, roll))
        self.interactions += 1
        return index

    def with_spins(self, batch):
        """A recorded sequence of transitions (a PredictionBatch, in the order they happened) with the start
        spin of each, as store would give them one by one (train_offline); the batch itself without
        prior_spin 'carried'. Leaves this role's own memory of spins as it was."""
        if not self.predictor.carries_spin:
            return batch
        saved, self._spins = self._spins, collections.OrderedDict()
        try:
            rolls = np.zeros(batch.before_pos.shape[:-1] + (2,))
            for k in range(len(batch.focus)):
                rolls[k] = self.start_spin(batch.before_pos[k], batch.before_vel[k])
                self._remember(as_batch(*(a[k] for a in batch[:7]), rolls[k]))
        finally:
            self._spins = saved
        return batch._replace(before_roll=rolls)

    def observe(self, before_pos, before_vel, after_pos, after_vel, focus, relation, force) -> LossInfo:
        """Loss first (so it measures how surprising the push was), then store and train."""
        info = self.evaluate(before_pos, before_vel, after_pos, after_vel, focus, relation, force)
        self.store(before_pos, before_vel, after_pos, after_vel, focus, relation, force)
        self.train()
        return info

    def train(self, latest: int = 1) -> float:
        """`updates_per_step` predictor steps; with include_latest each batch holds the `latest` newest
        transitions (a round of E parallel environments trained once: latest = E)."""
        return self.train_batches(self.sample_batches(latest))

    def sample_batches(self, latest: int = 1) -> list:
        """The batches of one `train(latest)`, drawn now (Agent's train_overlap draws them before the
        DQN's, in train's order, and trains on them in a worker)."""
        pc = self.config.predictor
        return [self.buffer.sample(pc.batch_size, self.rng, pc.include_latest, latest)
                for _ in range(pc.updates_per_step)]

    def train_batches(self, batches) -> float:
        """One predictor step per batch; returns the last step's loss."""
        set_torch_threads()
        # in the thread that trains (train_overlap's worker thread or process)
        with denormals_flushed():
            for batch in batches:
                self.last_train_loss = self.predictor.train_step(batch)
        return self.last_train_loss

    def state_dict(self) -> dict:
        return {"predictor": self.predictor.state_dict(), "buffer": self.buffer.state_dict(),
                "spins": list(self._spins.items())}

    def load_state_dict(self, state: dict) -> None:
        self.predictor.load_state_dict(state["predictor"])
        self.buffer.load_state_dict(state["buffer"])
        # a resumed episode keeps its spin
        self._spins = collections.OrderedDict(state.get("spins", []))


class ActorRole(_Role):
    """The actor node's core: greedy choice, experience store, DQN training, coverage."""

    UNUSED = ("predictor.", "motivator.")

    def __init__(self, config: AgentConfig, initial_position, radii, masses, rng=None, featurizer=None,
                 encoder=None):
        """`encoder`: the predictor's relation encoder, for DQNConfig.encoder = 'predictor' (in-process only)."""
        super().__init__(config, initial_position, radii, masses, rng, featurizer)
        self.actions = action_set(config.action_set, config.max_force)  # [A, 3] N
        self.num_actions = len(self.actions)
        self.coverage = Coverage(self.num_objects, self.num_actions)
        self.learner = None
        if config.selector in ("agent", "epsilon_greedy"):
            dqn_cfg = config.dqn
            if config.selector == "epsilon_greedy":
                # The baseline is plain epsilon-greedy on raw Q: no tie-break toward untried triples.
                dqn_cfg = type(dqn_cfg).from_dict({**dqn_cfg.to_dict(), "normalize": "none",
                                                   "epsilon": dqn_cfg.epsilon or 0.1, "untried_margin": 0.0})
            self.learner = DQNLearner(self.featurizer, self.num_actions, dqn_cfg, config.mode == "stationary",
                                      self.rng, encoder)
        self.selector = make_selector(config, self.learner, self.num_objects, self.num_actions, self.rng,
                                      tried=self.tried)
        self.buffer = (ActorBuffer(config.buffers.actor_capacity, self.num_objects, config.buffers.stratified)
                       if self.learner else None)
        self.last_train_loss = float("nan")

    def tried(self) -> np.ndarray:
        """The coverage matrix M [N, N-1, A]: the triples tried so far (DQNConfig.untried_margin)."""
        return self.coverage.counts > 0

    def act(self, pos, vel) -> Choice:
        set_torch_threads()
        return self.selector.select(pos, vel)

    def act_many(self, pos, vel) -> list[Choice]:
        """Choices for E waiting environments' states [E, N, 3], distinct within the call (Selector.select_many)."""
        set_torch_threads()
        return self.selector.select_many(pos, vel)

    def force(self, choice: Choice) -> np.ndarray:
        return self.actions[choice[2]].copy()

    def store(self, choice, before_pos, before_vel, reward: float, after_pos, after_vel, reset: bool,
              transition: int = -1) -> bool:
        """Store one experience and record coverage; True if the (i, r, a) triple was new.
        `transition` is the index of the same push in an in-process prediction buffer (refresh_reward)."""
        focus, relation, action = (int(c) for c in choice)
        if self.buffer is not None:
            self.buffer.add(before_pos, before_vel, focus, relation, action, reward, after_pos, after_vel, reset,
                            transition)
        self.selector.update(Choice(focus, relation, action), reward)
        new = self.coverage.record(focus, relation, action)
        self.interactions += 1
        return new

    def observe(self, choice, before_pos, before_vel, reward: float, after_pos, after_vel, reset: bool) -> bool:
        """Store one experience, record coverage, train (the actor node's step)."""
        new = self.store(choice, before_pos, before_vel, reward, after_pos, after_vel, reset)
        self.train()
        return new

    def train(self, reward_fn=None, latest: int = 1) -> float:
        """`updates_per_step` DQN steps; `reward_fn(transition indices) -> R` relabels the sampled
        rewards (refresh_reward, only where the predictor lives in the same process); with
        include_latest each batch holds the `latest` newest experiences (a round of E: latest = E)."""
        if self.learner is None:
            return self.last_train_loss
        dc = self.learner.config
        set_torch_threads()
        with denormals_flushed():
            for _ in range(dc.updates_per_step):
                obj, slot = self.buffer.sample_slots(dc.batch_size, self.rng, dc.include_latest, latest)
                reward = reward_fn(self.buffer.transition[obj, slot]) if reward_fn and dc.refresh_reward else None
                batch = self.buffer.get(obj, slot, next_state=not self.learner.stationary)
                self.last_train_loss = self.learner.train_step(batch, reward)
        return self.last_train_loss

    def state_dict(self) -> dict:
        # `is not None`: an empty ActorBuffer is falsy (len 0), and was saved as None.
        return {"learner": self.learner.state_dict() if self.learner is not None else None,
                "buffer": self.buffer.state_dict() if self.buffer is not None else None,
                "coverage": self.coverage.state_dict(), "selector": self.selector.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        if self.learner is not None:
            self.learner.load_state_dict(state["learner"])
            if state["buffer"] is not None:  # None: an empty buffer, as checkpoints before the fix above saved it
                self.buffer.load_state_dict(state["buffer"])
        self.coverage.load_state_dict(state["coverage"])
        self.selector.load_state_dict(state["selector"])


class RoleCache:
    """The roles of the scenes a node has served, newest last (at most `limit`).

    A node switches scene only on the simulator's word (its latched scene_state), but
    that word can be a rogue message or a short-lived simulator of another scene: the
    role of the scene it left stays here, so switching back finds everything it had
    learned instead of starting over."""

    def __init__(self, make, limit: int = 4):
        self.make, self.limit, self.roles = make, limit, []

    def add(self, role) -> None:
        self.roles = [r for r in self.roles if r is not role][-(self.limit - 1):] + [role]

    def get(self, initial_position, radii, masses, **make_args):
        """(the role of this scene, True if it was made now); `make_args` go to `make` for a new one."""
        for role in self.roles:
            if role.matches(initial_position, radii, masses):
                self.add(role)
                return role, False
        role = self.make(initial_position, radii, masses, **make_args)
        self.add(role)
        return role, True
