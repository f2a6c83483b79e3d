"""The actor learner: object-oriented DQN with intrinsic reward normalization (paper Sec. "Intrinsic
Reward Normalization" and "Deep Q Network"). No target network, as in the paper."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

from . import qgrad
from .actions import Choice, distinct_argmax
from .adam import FusedAdam, clip_grad_norm, zero_grad
from .config import DQNConfig
from .features import Featurizer, PairIndex, broadcast_one_state, unique_states
from .networks import ObjectQNetwork


class ActorBatch(NamedTuple):
    """Experiences as numpy arrays."""

    pos: np.ndarray  # [B, N, 3] state the choice was made in
    vel: np.ndarray  # [B, N, 3]
    focus: np.ndarray  # [B] int, object index
    relation: np.ndarray  # [B] int, object index (!= focus)
    action: np.ndarray  # [B] int, action index
    reward: np.ndarray  # [B] float in [0, 1]
    next_pos: np.ndarray | None  # [B, N, 3] state after (before any reset); None where unused (stationary)
    next_vel: np.ndarray | None  # [B, N, 3]
    reset: np.ndarray  # [B] bool, a reset followed


def normalize_q(q: torch.Tensor, mode: str = "all", scale_by_count: bool = True) -> torch.Tensor:
    """Normalized Q (paper Eq. normQ, a Boltzmann distribution) of q [..., N, N-1, A].

    mode 'action': softmax over the action set of each (i, r) (n = |A|); 'all': over every
    (i, r, a) the greedy argmax chooses from (n = N (N-1) |A|); 'none': q unchanged.
    With scale_by_count the softmax is multiplied by n: its mean is 1, so an untried
    choice (never trained) sits at about 1 and every reward R < 1 that a tried choice is
    trained toward pulls that choice below the untried ones. The literal softmax puts
    every entry near 1/n, below almost any R, so training raises what was tried.
    """
    if mode == "none":
        return q
    if mode == "action":
        out = torch.softmax(q, dim=-1)
        n = q.shape[-1]
    elif mode == "all":
        flat = q.flatten(start_dim=-3)  # [..., N (N-1) A]
        out = torch.softmax(flat, dim=-1).view(q.shape)
        n = flat.shape[-1]
    else:
        raise ValueError(f"normalize mode must be 'all', 'action' or 'none', got {mode!r}")
    return out * n if scale_by_count else out


def logit_spread(q: torch.Tensor, mode: str = "all") -> torch.Tensor:
    """Mean squared deviation of the raw logits q [..., N, N-1, A] from their mean over the softmax
    set of `mode` ('all': every (i, r, a) of a state; 'action': each (i, r)'s actions); 0 for 'none'.

    The normalized Q is n * softmax: once one logit leads the rest by ~100 its entry holds all
    the mass, d nq / d q underflows to 0 everywhere and no target can move it again. Penalising
    the spread keeps the softmax in the range where R still shapes it (DQNConfig.logit_penalty).
    """
    if mode == "none":
        return q.new_zeros(())
    dims = (-3, -2, -1) if mode == "all" else (-1,)
    return ((q - q.mean(dim=dims, keepdim=True)) ** 2).mean()


def entry_index(shape, inverse, focus, slot, action) -> torch.Tensor:
    """Flat indices [B] into Q.reshape(-1) (Q of shape [U, N, N-1, A]) of the entries [inverse, focus, slot, action]."""
    _, n, n1, a = shape
    flat = ((np.asarray(inverse) * n + np.asarray(focus)) * n1 + np.asarray(slot)) * a + np.asarray(action)  # [B]
    return torch.as_tensor(flat)


def q_loss(q: torch.Tensor, inverse, focus, slot, action, y: torch.Tensor, config: DQNConfig) -> torch.Tensor:
    """The DQN's training loss from the raw Q of the distinct states q [U, N, N-1, A]: mean squared
    error of the sampled normalized entries (state inverse [B], focus [B], slot [B], action [B])
    against y [B], plus config.logit_penalty * logit_spread(q)."""
    nq = normalize_q(q, config.normalize, config.scale_by_count)  # nq: [U, N, N-1, A]
    pred = nq.reshape(-1).index_select(0, entry_index(q.shape, inverse, focus, slot, action))  # pred: [B]
    loss = torch.mean((pred - y) ** 2)
    if config.logit_penalty:
        loss = loss + config.logit_penalty * logit_spread(q, config.normalize)
    return loss


def stationary_target(reward) -> np.ndarray:
    """y = R (paper: the stationary problem has a single state)."""
    return np.asarray(reward, np.float64)


def td_target(reward, reset, next_max, gamma: float, form: str = "clipped") -> np.ndarray:
    """y = R if a reset follows, else (form 'clipped', paper Eq. dqn) min(1, R + gamma * max_a' Q(s_{t+1}))
    or (form 'saturating') 1 - (1 - R)(1 - gamma * min(1, max_a' Q(s_{t+1}))).

    Both lie in [0, 1] for R in [0, 1]. The saturating form is R + gamma V' (1 - R): the paper's sum
    while R and V' are small, increasing in R everywhere, and 1 only when R is. It exists because our
    n-scaled normalized Q has max >= ~1 while untried choices remain (DQNConfig.ns_target).
    """
    reward = np.asarray(reward, np.float64)
    next_max = np.asarray(next_max, np.float64)
    if form == "clipped":
        boot = np.minimum(1.0, reward + gamma * next_max)
    elif form == "saturating":
        boot = 1.0 - (1.0 - reward) * (1.0 - gamma * np.minimum(1.0, next_max))
    else:
        raise ValueError(f"ns_target must be 'clipped' or 'saturating', got {form!r}")
    return np.where(np.asarray(reset, bool), reward, boot)


GRADIENTS = ("written", "autograd")


class DQNLearner:
    """Holds the object-oriented Q network and its optimiser; selects greedily; trains toward R.

    Usable on its own from numpy states: `q_values(pos, vel)`, `normalized_q(pos, vel)`,
    `select(pos, vel)`, `targets(batch)`, `train_step(batch)`.
    """

    def __init__(self, featurizer: Featurizer, num_actions: int, config: DQNConfig | None = None,
                 stationary: bool = True, rng: np.random.Generator | None = None, encoder=None,
                 gradient: str = "written"):
        """`gradient`: how a training step's gradient is computed, 'written' (core/qgrad.py: autograd's own
        kernels called in autograd's order, without its graph; the same bits, and faster where the step is
        all overhead, as in the stationary problem) or 'autograd', the reference the tests and
        benchmarks/bench_dqn_step.py compare it with. The shared encoder (encoder 'predictor') always
        takes autograd. Not a config field: the two give the same run (tests/core/test_qgrad.py)."""
        if gradient not in GRADIENTS:
            raise ValueError(f"gradient must be one of {GRADIENTS}, got {gradient!r}")
        self.config = config or DQNConfig()
        self.config.validate()
        c = self.config
        self.featurizer = featurizer
        self.num_objects = featurizer.num_objects
        self.num_actions = int(num_actions)
        self.stationary = stationary
        self.pairs = PairIndex(self.num_objects)
        if c.encoder == "predictor" and encoder is None:
            raise ValueError("DQNConfig.encoder = 'predictor' needs the predictor's relation encoder in this "
                             "process (the no-ROS loop, core.Agent); in the ROS graph the actor and the predictor "
                             "are separate processes: use encoder 'own' there")
        self.net = ObjectQNetwork(self.num_objects, self.num_actions, c.relation_dim, c.hidden, c.layers,
                                  c.init_logit_std, c.activation, encoder if c.encoder == "predictor" else None)
        self.clipped_targets = 0  # non-stationary targets that reached exactly 1 while R < 1
        self.bootstrapped_targets = 0  # non-stationary targets with no reset (the ones that bootstrap)
        self._params = list(self.net.parameters())  # once: each step zeroes and clips these
        self._written = gradient == "written" and qgrad.supported(self.net)  # else autograd (core/qgrad.py)
        self._one_input = None  # (state key, (d, p, x)) of the last broadcast one-state batch (_written_input)
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=c.lr, fused=True)  # one kernel: 2.7x faster here
        self._adam = FusedAdam()  # optimizer.step() by its kernel, without torch._dynamo (core/adam.py)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.updates = 0

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.num_objects, self.num_objects - 1, self.num_actions)

    def _features(self, pos, vel):
        """Features d [U, N, 8], p [U, N, 3] of the distinct states and the inverse map [B]."""
        pos, vel = np.asarray(pos), np.asarray(vel)  # float32 (a buffer's) or float64: the featurizer casts
        first, inverse = unique_states(pos, vel)
        d, p = self.featurizer(pos[first], vel[first])
        return d, p, inverse

    def _written_input(self, pos, vel):
        """_features and qgrad.encoder_input for the written gradient. A batch that is one stored state
        broadcast (ActorBuffer.get in the stationary problem) is the same state at every step, so its
        features and encoder rows are made once and kept while the state stays: a tenth of a step."""
        pos, vel = np.asarray(pos), np.asarray(vel)
        one = broadcast_one_state(pos, vel)
        key = (pos[0].tobytes(), vel[0].tobytes(), str(pos.dtype), str(vel.dtype)) if one else None
        if one and self._one_input is not None and self._one_input[0] == key:
            d, p, x = self._one_input[1]
            return d, p, np.zeros(len(pos), np.int64), x
        d, p, inverse = self._features(pos, vel)
        x = qgrad.encoder_input(self.net, d, p)
        if one:
            self._one_input = (key, (d, p, x))
        return d, p, inverse, x

    def _q(self, pos, vel):
        """Q [U, N, N-1, A] of the distinct states and the inverse map [B]."""
        d, p, inverse = self._features(pos, vel)
        return self.net(d, p), inverse

    def q_values(self, pos, vel) -> np.ndarray:
        """Raw Q: [N, N-1, A] for one state [N, 3], [B, N, N-1, A] for a batch."""
        pos = np.asarray(pos)
        one = pos.ndim == 2
        with torch.inference_mode():
            q, inv = self._q(pos[None] if one else pos, np.asarray(vel)[None] if one else vel)
        q = q.numpy()[inv]
        return q[0] if one else q

    def normalized_q(self, pos, vel) -> np.ndarray:
        """Normalized Q (see normalize_q), same shapes as q_values."""
        pos = np.asarray(pos)
        one = pos.ndim == 2
        with torch.inference_mode():
            q, inv = self._q(pos[None] if one else pos, np.asarray(vel)[None] if one else vel)
            nq = normalize_q(q, self.config.normalize, self.config.scale_by_count).numpy()[inv]
        return nq[0] if one else nq

    def scores(self, normalized: np.ndarray, tried=None) -> np.ndarray:
        """What the greedy choice takes the argmax of: the normalized Q [..., N, N-1, A], with every
        untried entry raised by config.untried_margin where `tried` (a bool [N, N-1, A] mask, the
        coverage matrix M) is given. An untried triple then wins over a tried one exactly when its
        normalized Q is within the margin of it: a tie-break among near-equal normalized Q, not a
        count bonus that grows (the untried ones keep the normalized Q's order among themselves)."""
        margin = self.config.untried_margin
        if not margin or tried is None:
            return normalized
        return normalized + margin * ~np.asarray(tried, bool)  # [N, N-1, A] broadcasts over a batch

    def greedy(self, normalized: np.ndarray, tried=None) -> Choice:
        """argmax_{i, r, a} of scores(normalized, tried) of a [N, N-1, A] array (first index on ties) as
        (focus, relation object, action)."""
        i, k, a = np.unravel_index(int(np.argmax(self.scores(normalized, tried))), normalized.shape)
        return Choice(i, int(self.pairs.relation(i, k)), a)

    def select(self, pos, vel, tried=None) -> Choice:
        """Greedy choice in state (pos, vel) [N, 3] (`tried`: see scores); uniform random with probability
        epsilon."""
        if self.config.epsilon > 0 and self.rng.random() < self.config.epsilon:
            n, n1, a = self.shape
            i = int(self.rng.integers(n))
            return Choice(i, int(self.pairs.relation(i, self.rng.integers(n1))), int(self.rng.integers(a)))
        return self.greedy(self.normalized_q(pos, vel), tried)

    def select_many(self, pos, vel, tried=None) -> list[Choice]:
        """Choices for E states pos, vel [E, N, 3] from one forward pass, distinct within the call
        (baselines.distinct_argmax); each is uniform random with probability epsilon, drawn in the
        order select draws it, so E = 1 gives select's choice and random stream. `tried`: see scores
        (the mask before the round: a round's choices are distinct anyway)."""
        pos, vel = np.asarray(pos, np.float64), np.asarray(vel, np.float64)
        n, n1, a = self.shape
        explore = [self.config.epsilon > 0 and self.rng.random() < self.config.epsilon for _ in range(len(pos))]
        greedy = [e for e in range(len(pos)) if not explore[e]]
        flats = iter(distinct_argmax(self.scores(self.normalized_q(pos[greedy], vel[greedy]), tried)
                                     .reshape(len(greedy), -1))
                     if greedy else [])  # normalized_q: [E', N, N-1, A], one forward pass
        out = []
        for e in range(len(pos)):
            if explore[e]:
                i = int(self.rng.integers(n))
                out.append(Choice(i, int(self.pairs.relation(i, self.rng.integers(n1))), int(self.rng.integers(a))))
            else:
                i, k, act = np.unravel_index(next(flats), self.shape)
                out.append(Choice(i, int(self.pairs.relation(i, k)), act))
        return out

    def targets(self, batch: ActorBatch, reward=None) -> np.ndarray:
        """Training targets y [B]: R (stationary) or the clipped TD target (non-stationary)."""
        reward = batch.reward if reward is None else reward
        if self.stationary:
            return stationary_target(reward)
        nq = self.normalized_q(batch.next_pos, batch.next_vel)  # [B, N, N-1, A]
        next_max = nq[np.arange(len(batch.focus)), batch.focus].reshape(len(batch.focus), -1).max(1)
        y = td_target(reward, batch.reset, next_max, self.config.gamma, self.config.ns_target)
        boot = ~np.asarray(batch.reset, bool)
        self.bootstrapped_targets += int(boot.sum())
        self.clipped_targets += int((boot & (y >= 1.0) & (np.asarray(reward) < 1.0)).sum())
        return y

    def train_step(self, batch: ActorBatch, reward=None) -> float:
        """One Adam step: normalized Q of the sampled (i, r, a) toward y (paper: Q trained toward R),
        plus logit_penalty * logit_spread of every encoded state's Q (not in the paper; see logit_spread).

        Only the sampled entries enter the loss, and each distinct state is encoded once.
        `reward` overrides batch.reward (fresh rewards from the current predictor).
        """
        y = torch.as_tensor(self.targets(batch, reward), dtype=torch.float32)  # [B]
        slot = self.pairs.slot(batch.focus, batch.relation)
        if self._written:
            d, p, inverse, x = self._written_input(batch.pos, batch.vel)  # d: [U, N, 8], p: [U, N, 3]
            index = entry_index((len(d), *self.shape), inverse, batch.focus, slot, batch.action)  # [B]
            loss, grads = qgrad.loss_and_grads(self.net, d, p, index, y, self.config, x)
            for param in self._params:
                param.grad = grads[param]
        else:
            q, inverse = self._q(batch.pos, batch.vel)  # q: [U, N, N-1, A]
            loss = q_loss(q, inverse, batch.focus, slot, batch.action, y, self.config)
            zero_grad(self._params)
            loss.backward()
        if self.config.grad_clip:
            with torch.inference_mode(self._written):  # the written gradients are inference tensors (qgrad)
                clip_grad_norm(self._params, self.config.grad_clip)
        self._adam_step()
        self.updates += 1
        return float(loss.detach())

    def _adam_step(self) -> None:
        """optimizer.step() to the bit, by its fused kernel (core/adam.py)."""
        self._adam.step(self.optimizer)

    def state_dict(self) -> dict:
        return {"net": self.net.state_dict(), "optimizer": self.optimizer.state_dict(), "updates": self.updates}

    def load_state_dict(self, state: dict) -> None:
        self.net.load_state_dict(state["net"])
        self.optimizer.load_state_dict(state["optimizer"])
        self._adam.reset()  # the loaded state is new tensors: found again on the next step
        self.updates = int(state["updates"])
