"""Preallocated numpy ring buffers (paper Sec. "Replay Buffers"), like SB3's common/buffers.py.

O(1) insert, vectorised sampling, typed NamedTuple samples of numpy arrays; torch
only appears at the learners' boundary. Arrays are allocated with np.zeros, which
the OS maps lazily, so a 2.5e6-transition buffer costs memory only as it fills.
"""
from __future__ import annotations

import collections
import itertools

import numpy as np

from .dqn import ActorBatch
from .predictor import PredictionBatch


class PredictionBuffer:
    """Transitions for the predictor; float32 states.

    Bytes per transition: 4 * (12 N + 3) + 2 * 2 (four [N, 3] float32 states, a float32
    force, two int16 indices), i.e. 160 B for 3 objects and 400 B for 8, so the paper's
    2.5e6 transitions take 0.40 GB (3 objects) to 1.0 GB (8 objects). With `spin` (the predictor's
    prior_spin 'carried') each transition also keeps its start spin, [N, 2] float32: 8 N B more.
    """

    def __init__(self, capacity: int, num_objects: int, spin: bool = False):
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.num_objects = n = int(num_objects)
        shape = (self.capacity, n, 3)
        self.before_pos = np.zeros(shape, np.float32)
        self.before_vel = np.zeros(shape, np.float32)
        self.after_pos = np.zeros(shape, np.float32)
        self.after_vel = np.zeros(shape, np.float32)
        self.focus = np.zeros(self.capacity, np.int16)
        self.relation = np.zeros(self.capacity, np.int16)
        self.force = np.zeros((self.capacity, 3), np.float32)
        self.before_roll = np.zeros((self.capacity, n, 2), np.float32) if spin else None
        self._arrays = self._ARRAYS + (("before_roll",) if spin else ())
        self.pos = 0  # next write index
        self.size = 0
        self.total = 0  # transitions ever added

    @staticmethod
    def bytes_per_transition(num_objects: int) -> int:
        return 4 * (12 * num_objects + 3) + 2 * 2

    def __len__(self) -> int:
        return self.size

    def add(self, before_pos, before_vel, after_pos, after_vel, focus, relation, force, before_roll=None) -> int:
        """Store one transition (before_roll [N, 2] m/s: its start spin, kept when the buffer has `spin`;
        None: none); returns its slot index."""
        i = self.pos
        self.before_pos[i] = before_pos
        self.before_vel[i] = before_vel
        self.after_pos[i] = after_pos
        self.after_vel[i] = after_vel
        self.focus[i] = focus
        self.relation[i] = relation
        self.force[i] = force
        if self.before_roll is not None:
            self.before_roll[i] = 0.0 if before_roll is None else before_roll
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.total += 1
        return i

    @property
    def latest(self) -> int:
        return (self.pos - 1) % self.capacity

    def get(self, idx: np.ndarray) -> PredictionBatch:
        idx = np.asarray(idx)
        return PredictionBatch(self.before_pos[idx].astype(np.float64), self.before_vel[idx].astype(np.float64),
                               self.after_pos[idx].astype(np.float64), self.after_vel[idx].astype(np.float64),
                               self.focus[idx].astype(np.int64), self.relation[idx].astype(np.int64),
                               self.force[idx].astype(np.float64),
                               None if self.before_roll is None else self.before_roll[idx].astype(np.float64))

    def newest(self, k: int = 1) -> np.ndarray:
        """Slot indices [k'] of the k newest transitions, newest first (k' = min(k, size))."""
        return (self.pos - 1 - np.arange(min(int(k), self.size))) % self.capacity

    def sample_indices(self, batch_size: int, rng: np.random.Generator, include_latest: bool = False,
                       latest: int = 1) -> np.ndarray:
        """Uniform draw [batch_size]; with include_latest its first entries are the `latest` newest
        transitions (a round of E parallel environments: latest = E), newest first."""
        if self.size == 0:
            raise ValueError("cannot sample an empty buffer")
        idx = rng.integers(0, self.size, size=batch_size)
        if include_latest:
            new = self.newest(min(latest, batch_size))
            idx[: len(new)] = new
        return idx

    def sample(self, batch_size: int, rng: np.random.Generator, include_latest: bool = False,
               latest: int = 1) -> PredictionBatch:
        """Uniform sample with replacement (paper: uniform sampling)."""
        return self.get(self.sample_indices(batch_size, rng, include_latest, latest))

    _ARRAYS = ("before_pos", "before_vel", "after_pos", "after_vel", "focus", "relation", "force")

    def state_dict(self) -> dict:
        # Only the filled slots: a ring that has not wrapped holds them in 0..size-1, so a
        # checkpoint after 200 interactions is kilobytes, not the 0.4 GB of the whole capacity.
        return {k: getattr(self, k)[: self.size].copy() for k in self._arrays} | {
            "pos": self.pos, "size": self.size, "total": self.total, "capacity": self.capacity}

    def load_state_dict(self, state: dict) -> None:
        capacity = int(state.get("capacity", len(state["focus"])))
        spin = self.before_roll is not None
        if capacity != self.capacity:
            self.__init__(capacity, self.num_objects, spin)
        size = int(state["size"])
        for k in self._ARRAYS:
            getattr(self, k)[:size] = state[k][:size]
        if spin:  # a state saved without spins: every transition starts without spin
            self.before_roll[:size] = state["before_roll"][:size] if "before_roll" in state else 0.0
        self.pos, self.size, self.total = int(state["pos"]), size, int(state["total"])


class ActorBuffer:
    """Experiences (state, focus, relation, action, reward, next state, reset) for the DQN.

    One ring per focus object (capacity // N each), so stratified sampling (paper:
    "samples experiences of every object") is a vectorised draw: an equal share of the
    batch per object that has experiences, the remainder spread at random. `transition`
    keeps the prediction-buffer index of each experience (for fresh rewards).
    """

    RECENT = 1024  # newest experiences remembered for include_latest (the largest `latest` served)

    def __init__(self, capacity: int, num_objects: int, stratified: bool = True):
        n = int(num_objects)
        self.num_objects = n
        self.per_object = max(1, int(capacity) // n)
        self.stratified = stratified
        shape = (n, self.per_object)
        self.pos_ = np.zeros(shape + (n, 3), np.float32)
        self.vel_ = np.zeros(shape + (n, 3), np.float32)
        self.next_pos = np.zeros(shape + (n, 3), np.float32)
        self.next_vel = np.zeros(shape + (n, 3), np.float32)
        self.relation = np.zeros(shape, np.int16)
        self.action = np.zeros(shape, np.int16)
        self.reward = np.zeros(shape, np.float32)
        self.reset = np.zeros(shape, bool)
        self.transition = np.full(shape, -1, np.int64)
        self.head = np.zeros(n, np.int64)  # next write slot per object
        self.sizes = np.zeros(n, np.int64)
        self.total = 0
        self.last = (-1, -1)  # (object, slot) of the newest experience
        # (object, slot) of the newest experiences, newest last: include_latest of a round of E
        # environments puts all E into a batch. Bounded: a round is at most a few hundred.
        self.recent: collections.deque = collections.deque([], maxlen=self.RECENT)
        # The stationary problem stores one before-state for every experience. While that holds, `get`
        # hands out that state broadcast over the batch (a view, the same values) instead of copying it
        # B times, and unique_states sees at once that it is one state: a tenth of a DQN step's time.
        self.one_state: tuple[np.ndarray, np.ndarray] | None = None  # (pos [N, 3], vel [N, 3]) float32
        self.mixed = False  # some stored before-states differ (then one_state is None for good)

    def __len__(self) -> int:
        return int(self.sizes.sum())

    def _note_state(self, o: int, s: int) -> None:
        if self.mixed:
            return
        pos, vel = self.pos_[o, s], self.vel_[o, s]
        if self.one_state is None:
            self.one_state = (pos.copy(), vel.copy())
        elif not (np.array_equal(pos, self.one_state[0]) and np.array_equal(vel, self.one_state[1])):
            self.one_state, self.mixed = None, True

    def add(self, pos, vel, focus, relation, action, reward, next_pos, next_vel, reset, transition=-1) -> None:
        o = int(focus)
        s = int(self.head[o])
        self.pos_[o, s] = pos
        self.vel_[o, s] = vel
        self.next_pos[o, s] = next_pos
        self.next_vel[o, s] = next_vel
        self.relation[o, s] = relation
        self.action[o, s] = action
        self.reward[o, s] = reward
        self.reset[o, s] = reset
        self.transition[o, s] = transition
        self._note_state(o, s)
        self.head[o] = (s + 1) % self.per_object
        self.sizes[o] = min(self.sizes[o] + 1, self.per_object)
        self.total += 1
        self.last = (o, s)
        self.recent.append(self.last)

    def newest(self, k: int = 1) -> list[tuple[int, int]]:
        """(object, slot) of the k newest experiences still held, newest first."""
        # Where an object's ring is shorter than its share of the k, an older entry names a slot a newer
        # one took: that experience comes twice, which only repeats a sample.
        k = min(int(k), len(self.recent), int(self.sizes.sum()))
        return list(itertools.islice(reversed(self.recent), k))

    def sample_slots(self, batch_size: int, rng: np.random.Generator, include_latest: bool = False,
                     latest: int = 1):
        """(object [B], slot [B]) of a sample; with include_latest its first entries are the `latest`
        newest experiences (latest = E for a round of E parallel environments), newest first."""
        present = np.flatnonzero(self.sizes)
        if len(present) == 0:
            raise ValueError("cannot sample an empty buffer")
        if self.stratified:
            base, extra = divmod(batch_size, len(present))
            counts = np.full(len(present), base)
            if extra:  # a draw of none consumes no randomness (the same stream), and costs a tenth of a sample
                counts[rng.choice(len(present), size=extra, replace=False)] += 1
            obj = np.repeat(present, counts)
        else:  # uniform over all experiences
            flat = rng.integers(0, self.sizes.sum(), size=batch_size)
            obj = np.searchsorted(np.cumsum(self.sizes), flat, side="right")
        slot = (rng.random(batch_size) * self.sizes[obj]).astype(np.int64)
        if include_latest and self.last[0] >= 0:
            new = self.newest(min(latest, batch_size)) if latest > 1 else [self.last]
            obj[: len(new)], slot[: len(new)] = zip(*new)  # obj, slot: [B]
        return obj, slot

    def get(self, obj, slot, next_state: bool = True) -> ActorBatch:
        """The experiences at (obj, slot); states as stored (float32: the featurizer's dtype, so no
        conversion changes a value). next_state False leaves next_pos, next_vel None: the stationary
        target is R alone, and those two copies were a third of a DQN step's sampling."""
        obj = np.asarray(obj, np.int64)
        flat = obj * self.per_object + np.asarray(slot, np.int64)  # [B] into each [N, per_object] array, raveled
        nxt = (self.next_pos[obj, slot], self.next_vel[obj, slot]) if next_state else (None, None)
        if self.one_state is not None:  # every stored before-state is this one: a read-only view of it
            b = len(obj)
            pos, vel = (np.broadcast_to(x, (b,) + x.shape) for x in self.one_state)  # [B, N, 3] each
        else:
            pos, vel = self.pos_[obj, slot], self.vel_[obj, slot]  # [B, N, 3] each
        # take on the raveled arrays: the same entries as [obj, slot], without forming the index twice each
        return ActorBatch(pos, vel, obj, self.relation.ravel().take(flat).astype(np.int64),
                          self.action.ravel().take(flat).astype(np.int64),
                          self.reward.ravel().take(flat).astype(np.float64), *nxt, self.reset.ravel().take(flat))

    def sample(self, batch_size: int, rng: np.random.Generator, include_latest: bool = False,
               latest: int = 1) -> ActorBatch:
        return self.get(*self.sample_slots(batch_size, rng, include_latest, latest))

    _ARRAYS = ("pos_", "vel_", "next_pos", "next_vel", "relation", "action", "reward", "reset", "transition",
               "head", "sizes")

    def state_dict(self) -> dict:
        # Only the slots in use (each object's ring fills from slot 0), not the whole capacity.
        used = int(self.sizes.max()) if self.sizes.size else 0
        return {k: (getattr(self, k)[:, :used].copy() if getattr(self, k).ndim >= 2 and k not in ("head", "sizes")
                    else getattr(self, k).copy()) for k in self._ARRAYS} | {
            "total": self.total, "last": self.last, "recent": list(self.recent), "stratified": self.stratified,
            "per_object": self.per_object}

    def load_state_dict(self, state: dict) -> None:
        per_object = int(state.get("per_object", state["relation"].shape[1]))
        if per_object != self.per_object:
            raise ValueError(f"actor buffer checkpoint holds {per_object} slots per object, this buffer "
                             f"{self.per_object}; build it with the checkpoint's buffers.actor_capacity")
        for k in self._ARRAYS:
            value = np.asarray(state[k])
            target = getattr(self, k)
            if k in ("head", "sizes") or target.ndim < 2:
                setattr(self, k, value.copy())
            else:
                target[:, : value.shape[1]] = value
        self.total = int(state["total"])
        self.last = tuple(int(x) for x in state["last"])
        # Checkpoints from before `recent` hold only the newest experience.
        recent = state.get("recent", [self.last] if self.last[0] >= 0 else [])
        self.recent = collections.deque((tuple(int(x) for x in r) for r in recent), maxlen=self.RECENT)
        self.stratified = bool(state["stratified"])
        self.per_object = self.relation.shape[1]
        held = [(self.pos_[o, :k], self.vel_[o, :k]) for o, k in enumerate(self.sizes.tolist()) if k]
        self.one_state, self.mixed = None, False
        if held:
            first = (held[0][0][0].copy(), held[0][1][0].copy())
            if all(np.array_equal(p, np.broadcast_to(first[0], p.shape))
                   and np.array_equal(v, np.broadcast_to(first[1], v.shape)) for p, v in held):
                self.one_state = first
            else:
                self.mixed = True
