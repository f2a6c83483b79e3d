"""The predictor: the graph physics network, its optimiser, the paper's loss, rollouts."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

from .adam import FusedAdam, clip_grad_norm, zero_grad
from .config import PredictorConfig
from .features import CONTACT_DIM, Featurizer, contact_features, pair_mask, unique_states
from .networks import GraphPhysicsNetwork
from .physics import DAMPING, STEPS_PER_FRAME, TIME_STEP, free_flight


class PredictionBatch(NamedTuple):
    """Transitions as numpy arrays (one push each: force on `focus`, zero on the others)."""

    before_pos: np.ndarray  # [B, N, 3] m
    before_vel: np.ndarray  # [B, N, 3] m/s
    after_pos: np.ndarray  # [B, N, 3] m
    after_vel: np.ndarray  # [B, N, 3] m/s
    focus: np.ndarray  # [B] int
    relation: np.ndarray  # [B] int
    force: np.ndarray  # [B, 3] N
    before_roll: np.ndarray | None = None  # [B, N, 2] m/s: the spin each sphere starts with (prior_spin 'carried')


class LossInfo(NamedTuple):
    """Per-sample errors over the focus and relation object (numpy, [B] each)."""

    loss: np.ndarray  # paper's loss: sum over {i, r} of ||dpos-dpos'|| [m] + ||dvel-dvel'|| [m/s]
    pos_err: np.ndarray  # mean over {i, r} of ||dpos - dpos'||_2 [m]
    vel_err: np.ndarray  # mean over {i, r} of ||dvel - dvel'||_2 [m/s]
    scaled: np.ndarray  # the training objective: the same sum in scaled units


def _norm(x: torch.Tensor) -> torch.Tensor:
    # sqrt(. + tiny): the L2 norm with a finite gradient at 0 (a memorised transition).
    return torch.sqrt((x * x).sum(-1) + 1e-12)


# forward_one_push's extra gathers cost about what it saves at 3 objects (a training step 0.86-1.02x as
# fast as the other path, at 0.67-0.68 of the relations), so it is taken at half of them or fewer, where
# steps measured 1.72-3.45x faster (6 and 8 objects; benchmarks/bench_one_push.py, docs/bench/one_push.json).
# 0: never.
ONE_PUSH_AT = 0.5


def one_push_share(rows: np.ndarray, states: int, n: int) -> float:
    """Relations forward_one_push decodes over forward_objects' for _errors' distinct rows [R, 6] (state,
    pushed object, object asked, force) of `states` distinct states: one table of U N (N-1), N-1 per row
    of the pushed object and one per other row, against N-1 per row."""
    own = int((rows[:, 1] == rows[:, 2]).sum())
    return (states * n * (n - 1) + own * (n - 1) + (len(rows) - own)) / (len(rows) * (n - 1))


def _others(objects: np.ndarray, n: int) -> np.ndarray:
    """[B, N-2]: per row of objects [B, 2] (focus, relation: distinct), the other objects in index order."""
    keep = np.ones((len(objects), n), bool)  # [B, N]
    keep[np.arange(len(objects))[:, None], objects] = False
    return np.nonzero(keep)[1].reshape(len(objects), n - 2)


def unique_rows(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """np.unique(key, axis=0, return_inverse=True), 10x faster: a lexsort of the columns instead
    of a sort of the rows' bytes (which took 40% of a 3-object training step)."""
    order = np.lexsort(key.T[::-1])
    ordered = key[order]
    new = np.empty(len(key), bool)
    new[0] = True
    np.any(ordered[1:] != ordered[:-1], axis=1, out=new[1:])
    inverse = np.empty(len(key), np.int64)
    inverse[order] = np.cumsum(new) - 1
    return ordered[new], inverse


def as_batch(before_pos, before_vel, after_pos, after_vel, focus, relation, force,
             before_roll=None) -> PredictionBatch:
    """One transition or many as a PredictionBatch (adds the batch axis if missing)."""
    bp = np.asarray(before_pos, np.float64)
    one = bp.ndim == 2

    def f(a, dt=np.float64):
        return np.asarray(a, dt)[None] if one else np.asarray(a, dt)

    return PredictionBatch(f(bp), f(before_vel), f(after_pos), f(after_vel),
                           f(focus, np.int64).reshape(-1), f(relation, np.int64).reshape(-1), f(force).reshape(-1, 3),
                           None if before_roll is None else f(before_roll))


class Predictor:
    """Holds the graph physics network and its Adam optimiser.

    `loss(batch)` evaluates without training (the predictor node calls it on a new
    transition before `train_step`, so the reward measures novelty); `train_step(batch)`
    does one gradient step on the mean of the paper's loss in scaled units;
    `predict(pos, vel, forces, frames)` rolls the model out for all objects.
    """

    def __init__(self, featurizer: Featurizer, config: PredictorConfig | None = None):
        self.config = config or PredictorConfig()
        self.config.validate()
        self.featurizer = featurizer
        self.num_objects = featurizer.num_objects
        c = self.config
        self.net = GraphPhysicsNetwork(self.num_objects, c.relation_dim, c.hidden, c.layers, c.frame,
                                       CONTACT_DIM if c.contact == "sweep" else 0)
        self._params = list(self.net.parameters())  # once: each step zeroes and clips these
        # fused: one kernel for all parameters, 2.7x faster than the per-tensor loop on this CPU.
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=c.lr, fused=True)
        self._adam = FusedAdam()
        self.updates = 0

    # -- core computation -------------------------------------------------------------
    def _mask(self, pos, vel):
        """[U, N, N-1] which pairs of each distinct state interact (PredictorConfig.reach), None: every pair."""
        if self.config.reach <= 0:
            return None
        return pair_mask(pos, vel, self.featurizer.radii, self.net.pairs, self.config.reach,
                         TIME_STEP * STEPS_PER_FRAME)

    @property
    def carries_spin(self) -> bool:
        """True when the prior's spin is a state carried from frame to frame (PredictorConfig.prior_spin), and
        anything uses the prior (prior 'free_flight' or the contact features, which sweep its motion)."""
        c = self.config
        return c.prior_spin == "carried" and (c.prior != "none" or c.contact != "none")

    def _prior(self, pos, vel, forces, objects=None, roll=None, return_roll: bool = False):
        """The prior's change (dpos, dvel) [m, m/s] of the objects given ([..., K, 3] states and forces;
        `objects` [..., K] their indices, for radii and masses; None: all N, in order); `roll` [..., K, 2]
        m/s their spin with prior_spin 'carried' (None: no spin). With return_roll also the spin they
        end the frame with ([..., K, 2]; for 'rolling' what the next frame assumes again)."""
        fz = self.featurizer
        radii = fz.radii if objects is None else fz.radii[objects]
        masses = fz.masses if objects is None else fz.masses[objects]
        damping = DAMPING if self.config.prior_damping else 0.0
        if self.carries_spin:
            roll = np.zeros(np.shape(vel)[:-1] + (2,)) if roll is None else roll
            p1, v1, roll1 = free_flight(pos, vel, forces, radii, masses, roll=roll, return_roll=True, damping=damping)
        else:
            p1, v1 = free_flight(pos, vel, forces, radii, masses, spin="rolling", damping=damping)  # 'rolling'
            roll1 = v1[..., :2]
        return (p1 - pos, v1 - vel, roll1) if return_roll else (p1 - pos, v1 - vel)

    def next_roll(self, batch: PredictionBatch) -> np.ndarray:
        """[B, N, 2] m/s: the spin the prior gives each sphere at the end of each transition, from the spin
        it started with (batch.before_roll, None: none). The network's correction of the velocities (the
        contacts) acts at the spheres' centres, so it leaves their spin as the prior left it. Without
        prior_spin 'carried', zeros: nothing is carried."""
        if not self.carries_spin:
            return np.zeros(batch.before_pos.shape[:-1] + (2,))
        forces = np.zeros_like(batch.before_pos)  # [B, N, 3] N
        forces[np.arange(len(batch.focus)), batch.focus] = batch.force
        return self._prior(batch.before_pos, batch.before_vel, forces, roll=batch.before_roll, return_roll=True)[2]

    def _contact(self, pos, motion, objects):
        """[R, K, N-1, C] contact features of rows (PredictorConfig.contact), None when off: pos [R, N, 3] m,
        motion [R, N, 3] m (every sphere's free-flight change over the frame), objects [R, K]."""
        if self.config.contact == "none":
            return None
        c = self.featurizer.scales
        return contact_features(pos, motion, self.featurizer.radii, self.net.pairs, objects,
                                TIME_STEP * STEPS_PER_FRAME, c.position_scale, c.velocity_scale)

    def _row_priors(self, pos, vel, rows, roll=None):
        """The prior's change per distinct row of _errors (rows [R, 6]: state, pushed object, object asked,
        force; pos, vel [U, N, 3] the distinct states, roll [U, N, 2] their spin or None): of the object asked
        (dpos, dvel [R, 3] m, m/s) and, with contact features, of the pushed object (dpos [R, 3] m; else None).
        Per row, not per sample: free flight moves each sphere on its own, and a stationary batch of 1024 has
        a few dozen rows."""
        u, pushed, asked = (rows[:, k].astype(np.int64) for k in range(3))
        objs = np.stack([asked, pushed], 1) if self.config.contact != "none" else asked[:, None]  # [R, 1 or 2]
        f = np.zeros(objs.shape + (3,))  # [R, 1 or 2, 3] N
        f[:, 0] = np.where((asked == pushed)[:, None], rows[:, 3:6], 0.0)
        if objs.shape[1] == 2:
            f[:, 1] = rows[:, 3:6]
        ppos, pvel = self._prior(pos[u[:, None], objs], vel[u[:, None], objs], f, objs,
                                 None if roll is None else roll[u[:, None], objs])  # [R, 1 or 2, 3] each
        return ppos[:, 0], pvel[:, 0], (ppos[:, 1] if objs.shape[1] == 2 else None)

    def _row_contact(self, pos, vel, rows, pushed_motion, roll=None):
        """Contact features of _errors' distinct rows [R, 1, N-1, C], and of every pair of each distinct
        state with no push [U, N, N-1, C] (GraphPhysicsNetwork.forward_one_push's table); (None, None) when
        off. From the distinct states pos, vel [U, N, 3] and the pushed sphere's free-flight change per row
        [R, 3] (_row_priors): every state's unpushed motion is computed once, and the pushed sphere's
        replaces its own per row."""
        if self.config.contact == "none":
            return None, None
        u, pushed = rows[:, 0].astype(np.int64), rows[:, 1].astype(np.int64)
        rest = self._prior(pos, vel, np.zeros_like(pos), roll=roll)[0]  # rest: [U, N, 3] m
        motion = rest[u]  # motion: [R, N, 3] m
        motion[np.arange(len(rows)), pushed] = pushed_motion
        every = np.broadcast_to(np.arange(self.num_objects), pos.shape[:2])  # [U, N]
        return (self._contact(pos[u], motion, rows[:, 2:3].astype(np.int64)),  # [R, 1, N-1, C]
                self._contact(pos, rest, every))  # [U, N, N-1, C]

    def _errors(self, batch: PredictionBatch, every_object: bool = False):
        """Scaled errors of focus and relation: (pos [B, 2], vel [B, 2]); with every_object, of focus,
        relation and then every other object in index order: (pos [B, N], vel [B, N]).

        The network's rows are computed once per distinct (state, pushed object, force,
        object asked for): in the stationary problem a batch of 1024 draws on at most
        N |A| distinct pushes, so most rows repeat. Gathering the distinct rows' outputs
        back to the samples gives the same loss and, through the gather, the same gradient
        (duplicates' contributions are summed) as computing every row.
        """
        fz = self.featurizer
        roll = batch.before_roll if self.carries_spin else None  # [B, N, 2] or None
        first, inverse = unique_states(batch.before_pos, batch.before_vel if roll is None else
                                       np.concatenate([batch.before_vel, roll], -1))  # a state is its spin too
        d, p = fz(batch.before_pos[first], batch.before_vel[first])  # d: [U, N, 8], p: [U, N, 3]
        b = len(batch.focus)
        objects = np.stack([batch.focus, batch.relation], axis=1)  # [B, 2]
        if every_object:  # the others after focus and relation, so columns 0-1 stay the paper's two
            objects = np.concatenate([objects, _others(objects, self.num_objects)], 1)  # [B, N]
        k = objects.shape[1]
        key = np.concatenate([np.repeat(np.stack([inverse, batch.focus], 1)[:, None], k, 1), objects[..., None],
                              np.repeat(batch.force[:, None], k, 1)], -1).reshape(k * b, 6)  # [KB, 6]
        rows, row_of = unique_rows(key)  # rows: [R, 6], row_of: [KB]
        r = len(rows)
        forces = torch.zeros(r, self.num_objects, 3)  # [R, N, 3]
        forces[torch.arange(r), torch.as_tensor(rows[:, 1].astype(np.int64))] = fz.scale_force(rows[:, 3:])
        states = batch.before_pos[first], batch.before_vel[first]  # [U, N, 3] each
        roll_u = None if roll is None else roll[first]  # [U, N, 2] or None
        wanted = self.config.prior != "none" or self.config.contact != "none"
        priors = self._row_priors(*states, rows, roll_u) if wanted else None  # ([R, 3], [R, 3], [R, 3] or None)
        contact, contact_rest = (None, None) if priors is None else self._row_contact(*states, rows, priors[2], roll_u)
        state_t, pushed_t = (torch.as_tensor(rows[:, c].astype(np.int64)) for c in (0, 1))  # [R] each
        asked_t = torch.as_tensor(rows[:, 2:3].astype(np.int64))  # [R, 1]
        # 6 and 8 objects of the stationary problem take the table, never a non-stationary batch of distinct states
        if one_push_share(rows, len(first), self.num_objects) <= ONE_PUSH_AT:
            dpos, dvel = self.net.forward_one_push(d, p, state_t, pushed_t, asked_t, forces[torch.arange(r), pushed_t],
                                                   self._mask(*states), contact, contact_rest)  # [R, 1, 3] each
        else:
            dpos, dvel = self.net.forward_objects(d, p, state_t, asked_t, forces, self._mask(*states),
                                                  contact)  # [R, 1, 3] each
        gather = torch.as_tensor(row_of.reshape(-1))
        dpos = dpos[gather, 0].view(b, k, 3)  # [B, K, 3]
        dvel = dvel[gather, 0].view(b, k, 3)  # [B, K, 3]
        idx = np.arange(b)[:, None]
        true_dpos = batch.after_pos[idx, objects] - batch.before_pos[idx, objects]  # [B, K, 3] m
        true_dvel = batch.after_vel[idx, objects] - batch.before_vel[idx, objects]  # [B, K, 3] m/s
        if self.config.prior != "none":  # the decoders learn the residual over the prior
            ppos, pvel = priors[0][row_of].reshape(b, k, 3), priors[1][row_of].reshape(b, k, 3)  # [B, K, 3] each
            true_dpos, true_dvel = true_dpos - ppos, true_dvel - pvel
        tpos, tvel = fz.scale_delta(true_dpos, true_dvel)  # [B, K, 3] each
        return _norm(dpos - tpos), _norm(dvel - tvel)  # [B, K] each

    def loss(self, batch: PredictionBatch) -> LossInfo:
        """Paper's loss (Sec. "Position & Velocity Decoders") per sample, without training."""
        with torch.inference_mode():
            ep, ev = self._errors(batch)
        ep = ep.double().numpy()
        ev = ev.double().numpy()
        c = self.featurizer.scales
        pos_m = ep * c.position_scale
        vel_ms = ev * c.velocity_scale
        return LossInfo(loss=(pos_m + vel_ms).sum(1), pos_err=pos_m.mean(1), vel_err=vel_ms.mean(1),
                        scaled=(ep + ev).sum(1))

    def train_step(self, batch: PredictionBatch) -> float:
        """One Adam step on the batch mean of the training loss (PredictorConfig.train_loss); returns it."""
        self.net.train()
        ep, ev = self._errors(batch, every_object=self.config.train_objects == "all")  # ep, ev: [B, 2 or N], scaled
        if self.config.train_loss == "scaled":
            loss = (ep + ev).sum(1).mean()
        else:
            c = self.featurizer.scales
            ep, ev = ep * c.position_scale, ev * c.velocity_scale  # [m], [m/s]
            loss = (ep + ev).sum(1).mean() if self.config.train_loss == "paper" else (ep ** 2 + ev ** 2).sum(1).mean()
        zero_grad(self._params)
        loss.backward()
        if self.config.grad_clip > 0:
            clip_grad_norm(self._params, self.config.grad_clip)
        self._adam.step(self.optimizer)  # optimizer.step() to the bit, without torch._dynamo (core/adam.py)
        self.updates += 1
        return float(loss.detach())

    def predict(self, pos, vel, forces, frames: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Roll out `frames` frames for every object.

        pos, vel [N, 3] or [B, N, 3] (m, m/s, world frame); forces [N, 3] or [B, N, 3] in N on
        any number of objects, applied in the first frame only (a push lasts one frame).
        Returns the predicted (pos, vel) after `frames`, same shape as the input. With prior_spin
        'carried' the spheres start without spin and the prior carries it through the frames.
        """
        if frames < 1:
            return np.array(pos, np.float64), np.array(vel, np.float64)
        pos, vel = (a[..., -1, :, :] for a in self.rollout(pos, vel, forces, frames))
        return pos, vel

    def rollout(self, pos, vel, forces, frames: int = 1, roll=None) -> tuple[np.ndarray, np.ndarray]:
        """Every frame of `predict`'s rollout: (pos, vel) [T, N, 3] or [B, T, N, 3] for frames 1..T;
        roll [N, 2] or [B, N, 2] m/s: the spin the spheres start with (prior_spin 'carried'; None: none)."""
        pos = np.asarray(pos, np.float64)
        one = pos.ndim == 2
        pos = pos[None] if one else pos.copy()
        vel = np.asarray(vel, np.float64)
        vel = vel[None] if one else vel.copy()
        forces = np.asarray(forces, np.float64)
        forces = np.broadcast_to(forces[None] if forces.ndim == 2 else forces, pos.shape)
        fz = self.featurizer
        b, n = pos.shape[:2]
        objects = torch.arange(n).expand(b, n)  # [B, N]: every object
        if roll is not None and self.carries_spin:
            roll = np.broadcast_to(np.asarray(roll, np.float64), (b, n, 2))
        else:
            roll = None
        out_p, out_v = [], []
        with torch.inference_mode():
            for t in range(frames):
                first, inverse = unique_states(pos, vel if roll is None else np.concatenate([vel, roll], -1))
                d, p = fz(pos[first], vel[first])
                f = fz.scale_force(forces) if t == 0 else torch.zeros(b, n, 3)
                ppos, pvel, roll = (self._prior(pos, vel, forces if t == 0 else np.zeros_like(pos), roll=roll,
                                                return_roll=True)
                                    if self.config.prior != "none" or self.config.contact != "none"
                                    else (None, None, None))
                dpos, dvel = self.net.forward_objects(d, p, torch.as_tensor(inverse), objects, f,
                                                      self._mask(pos[first], vel[first]),
                                                      self._contact(pos, ppos, objects.numpy()))  # [B, N, 3] each
                if self.config.prior != "none":
                    pos, vel = pos + ppos, vel + pvel
                pos = pos + dpos.double().numpy() * fz.scales.position_scale
                vel = vel + dvel.double().numpy() * fz.scales.velocity_scale
                if not self.carries_spin:
                    roll = None  # each frame starts again from prior_spin's assumption
                out_p.append(pos)
                out_v.append(vel)
        pos, vel = np.stack(out_p, 1), np.stack(out_v, 1)  # [B, T, N, 3] each
        return (pos[0], vel[0]) if one else (pos, vel)

    # -- persistence ------------------------------------------------------------------
    def state_dict(self) -> dict:
        # frame and reach have no weights, so the net's state dict loads whatever they are: record them.
        return {"net": self.net.state_dict(), "optimizer": self.optimizer.state_dict(), "updates": self.updates,
                "frame": self.config.frame, "reach": self.config.reach, "contact": self.config.contact,
                "prior_spin": self.config.prior_spin, "prior_damping": self.config.prior_damping}

    def load_state_dict(self, state: dict) -> None:
        # a state without them predates the options: world frame, every pair, no contact features
        c = self.config
        got = (state.get("frame", "world"), float(state.get("reach", 0.0)), state.get("contact", "none"),
               state.get("prior_spin", "rolling"), bool(state.get("prior_damping", False)))
        uses_prior = c.prior != "none" or c.contact != "none"  # else spin and damping mean nothing (the paper preset)
        want = (c.frame, float(c.reach), c.contact, c.prior_spin if uses_prior else got[3],
                bool(c.prior_damping) if uses_prior else got[4])
        if got != want:
            raise ValueError(f"this predictor state was trained with predictor.frame {got[0]!r}, reach {got[1]}, "
                             f"contact {got[2]!r}, prior_spin {got[3]!r} and prior_damping {got[4]}, but the config "
                             f"asks for frame {c.frame!r}, reach {c.reach}, contact {c.contact!r}, prior_spin "
                             f"{c.prior_spin!r} and prior_damping {c.prior_damping}: its weights mean something "
                             "else there; load it with the options it was trained with")
        self.net.load_state_dict(state["net"])
        self.optimizer.load_state_dict(state["optimizer"])
        self._adam.reset()  # the loaded state is new tensors
        self.updates = int(state["updates"])
