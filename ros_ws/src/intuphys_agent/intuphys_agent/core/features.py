"""Object features in the paper's object-centric frame (Eq. 1) and the pair indexing of the graph.

d_i = [x, y, z, vx, vy, vz, r, m]: xy measured from object i's own initial centre,
z from its initial height (paper Sec. "Representation"), all scaled (FeatureScales).
Two object-centric vectors cannot tell the relation encoder how far apart two
spheres are, so `Featurizer` also gives the world-frame positions, from which the
encoder takes the displacement p_j - p_i of every pair.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import torch

FEATURE_DIM = 8


@dataclasses.dataclass(frozen=True)
class FeatureScales:
    """What the network inputs d_i = [x, y, z, vx, vy, vz, r, m] (paper Eq. 1) and its outputs are divided by,
    so that each is of order 1. Constants, not config fields: nothing but a test ever set them (issue 39), and
    a predictor's weights mean something only with the scales it was trained with."""

    position_scale: float = 0.05
    """Object-centric positions and position changes [m]."""
    velocity_scale: float = 3.0
    """Velocities and velocity changes [m/s] (a 400 N push gives ~6.7 m/s)."""
    displacement_scale: float = 0.2
    """World-frame displacement between two objects (relation encoder input) [m]."""
    radius_scale: float = 0.1
    """Radii [m]."""
    mass_scale: float = 1.0
    """Masses [kg]."""
    force_scale: float = 400.0
    """Forces (decoder input) [N]: the paper's max force, so an action's components lie in [-1, 1]."""


class PairIndex:
    """Index arrays of the N (N-1) ordered pairs (i, j), i major, j != i in increasing order.

    A relation slot k of object i names partner `partner[i, k]` (k-th object other than i),
    so the Q block of object i is [N-1, |A|] with rows in slot order.
    """

    def __init__(self, num_objects: int):
        if num_objects < 2:
            raise ValueError(f"a scene needs at least 2 objects, got {num_objects}")
        n = num_objects
        self.n = n
        self.partner = np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=np.int64)  # [N, N-1]
        self.recv = np.repeat(np.arange(n), n - 1)  # [P] i of each pair
        self.send = self.partner.reshape(-1)  # [P] j of each pair
        self.partner_t = torch.as_tensor(self.partner)
        self.recv_t = torch.as_tensor(self.recv)
        self.send_t = torch.as_tensor(self.send)

    def slot(self, i, j):
        """Slot k of partner j in object i's block (vectorised over arrays)."""
        i = np.asarray(i)
        j = np.asarray(j)
        if np.any(i == j):
            raise ValueError("relation object must differ from the focus object")
        return np.where(j < i, j, j - 1)

    def relation(self, i, k):
        """Object index of slot k of object i (vectorised)."""
        i = np.asarray(i)
        k = np.asarray(k)
        return np.where(k < i, k, k + 1)


class Featurizer:
    """Turns world-frame states into scaled network inputs for one scene."""

    def __init__(self, initial_position, radii, masses, scales: FeatureScales | None = None):
        self.scales = c = scales or FeatureScales()
        self.initial_position = np.asarray(initial_position, dtype=np.float64)  # [N, 3]
        self.radii = np.asarray(radii, dtype=np.float64)  # [N]
        self.masses = np.asarray(masses, dtype=np.float64)  # [N]
        n = len(self.radii)
        if self.initial_position.shape != (n, 3) or self.masses.shape != (n,):
            raise ValueError("initial_position must be [N, 3] and radii, masses [N]")
        self.num_objects = n
        static = np.stack([self.radii / c.radius_scale, self.masses / c.mass_scale], axis=-1)  # [N, 2]
        self._static = torch.as_tensor(static, dtype=torch.float32)
        self._origin = torch.as_tensor(self.initial_position, dtype=torch.float32)

    def __call__(self, pos, vel) -> tuple[torch.Tensor, torch.Tensor]:
        """(d [B, N, 8] scaled object-centric features, p [B, N, 3] world positions / displacement_scale)."""
        c = self.scales
        pos = torch.as_tensor(np.asarray(pos), dtype=torch.float32)  # [B, N, 3]
        vel = torch.as_tensor(np.asarray(vel), dtype=torch.float32)  # [B, N, 3]
        rel = (pos - self._origin) / c.position_scale  # [B, N, 3] object-centric (paper Sec. Representation)
        static = self._static.expand(pos.shape[0], -1, -1)  # [B, N, 2]
        d = torch.cat([rel, vel / c.velocity_scale, static], dim=-1)  # [B, N, 8]
        return d, pos / c.displacement_scale

    def scale_delta(self, dpos, dvel) -> tuple[torch.Tensor, torch.Tensor]:
        """Physical changes [.., 3] -> the network's output scale."""
        c = self.scales
        return (torch.as_tensor(np.asarray(dpos), dtype=torch.float32) / c.position_scale,
                torch.as_tensor(np.asarray(dvel), dtype=torch.float32) / c.velocity_scale)

    def scale_force(self, force) -> torch.Tensor:
        return torch.as_tensor(np.array(force, dtype=np.float32)) / self.scales.force_scale


def pair_mask(pos, vel, radii, pairs: PairIndex, reach: float, frame_time: float) -> torch.Tensor:
    """[U, N, N-1] float32: 1 where pair (i, k-th partner) can touch within one frame, else 0.

    pos, vel [U, N, 3] (m, m/s), radii [N] m. A pair can touch when the gap between the surfaces, less
    the distance both spheres cover in a frame at their speeds, is at most `reach` [m] (which covers
    what a push adds: 400 N on 0.25 kg moves a sphere 0.22 m in a 1/30 s frame). A far pair then
    changes nothing, so the network's sums over partners do not grow with the object count (GNS's
    connectivity radius, Sanchez-Gonzalez et al. 2020)."""
    pos = np.asarray(pos, np.float64)
    vel = np.asarray(vel, np.float64)
    radii = np.asarray(radii, np.float64)
    dist = np.linalg.norm(pos[:, pairs.send] - pos[:, pairs.recv], axis=-1)  # [U, P] m
    speed = np.linalg.norm(vel, axis=-1)  # [U, N] m/s
    gap = (dist - radii[pairs.send] - radii[pairs.recv]
           - (speed[:, pairs.send] + speed[:, pairs.recv]) * frame_time)  # [U, P] m
    return torch.as_tensor((gap <= reach).reshape(len(pos), pairs.n, pairs.n - 1), dtype=torch.float32)


CONTACT_DIM = 4
CONTACT_GAP_RANGE = (-0.1, 0.2)  # m: deeper than 10 cm or farther than 20 cm says nothing more about a contact


def contact_features(pos, motion, radii, pairs: PairIndex, objects, frame_time: float,
                     position_scale: float, velocity_scale: float) -> torch.Tensor:
    """[R, K, N-1, CONTACT_DIM] float32: where the free-flight sweep of each pair (i, k-th partner) over a
    frame brings the two surfaces (PredictorConfig.contact 'sweep'; not in the paper).

    pos [R, N, 3] m, motion [R, N, 3] m (each sphere's free-flight displacement over the frame, the push
    included), radii [N] m, objects [R, K] the objects i asked for. Both centres taken to move on straight
    lines over the frame, per pair: the smallest gap between the surfaces [position_scale], the fraction of
    the frame at which it falls, the gap at the frame's end [position_scale], and the closing speed along
    the line of centres [velocity_scale] (positive when they approach). A contact inside a frame is a
    threshold in these (gap < 0 before the frame ends) that a ReLU network given only states and forces
    must carve out of products of them. Every one is a distance or a dot product: the same in any frame
    turned or mirrored about the gravity axis, and for any object count."""
    pos = np.asarray(pos, np.float64)
    motion = np.asarray(motion, np.float64)
    radii = np.asarray(radii, np.float64)
    objects = np.asarray(objects, np.int64)
    r = np.arange(len(pos))[:, None, None]  # [R, 1, 1]
    i = objects[..., None]  # [R, K, 1]
    j = pairs.partner[objects]  # [R, K, N-1]
    d0 = pos[r, j] - pos[r, i]  # d0: [R, K, N-1, 3] from i to j at the frame's start
    dm = motion[r, j] - motion[r, i]  # dm: [R, K, N-1, 3] relative sweep over the frame
    sq = (dm * dm).sum(-1)  # [R, K, N-1]
    s = np.clip(-(d0 * dm).sum(-1) / np.maximum(sq, 1e-12), 0.0, 1.0)  # s: [R, K, N-1] fraction of the frame
    touch = radii[i] + radii[j]  # [R, K, N-1] m
    low, high = CONTACT_GAP_RANGE
    gap_min = np.clip(np.linalg.norm(d0 + s[..., None] * dm, axis=-1) - touch, low, high)  # [R, K, N-1] m
    gap_end = np.clip(np.linalg.norm(d0 + dm, axis=-1) - touch, low, high)  # [R, K, N-1] m
    dist = np.linalg.norm(d0, axis=-1)  # [R, K, N-1] m
    closing = -(d0 * dm).sum(-1) / np.maximum(dist, 1e-9) / frame_time  # [R, K, N-1] m/s
    out = np.stack([gap_min / position_scale, s, gap_end / position_scale, closing / velocity_scale], -1)
    return torch.as_tensor(out, dtype=torch.float32)  # [R, K, N-1, CONTACT_DIM]


def broadcast_one_state(pos: np.ndarray, vel: np.ndarray) -> bool:
    """True for a batch that is one state broadcast over its rows (ActorBuffer.get in the stationary
    problem: a read-only view, stride 0 along the batch)."""
    return len(pos) > 0 and pos.strides[0] == 0 and vel.strides[0] == 0


def unique_states(pos: np.ndarray, vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the distinct states of a batch and, per sample, which one it is.

    Every sample of the stationary problem has the same `before` state, so the
    encoders run once per batch instead of once per sample; the result is exactly
    the same as encoding each sample on its own.
    Returns (first [U] sample index of each distinct state, inverse [B] in 0..U-1).
    """
    if len(pos) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    if broadcast_one_state(pos, vel):
        return np.zeros(1, np.int64), np.zeros(len(pos), np.int64)
    if (pos == pos[0]).all() and (vel == vel[0]).all():  # the stationary case, without the copy below
        return np.zeros(1, np.int64), np.zeros(len(pos), np.int64)
    # float64 rows whatever the input: the order of the distinct states (np.unique sorts the bytes) is
    # then the same for a buffer's float32 states as for the float64 they were once converted to.
    flat = np.ascontiguousarray(np.concatenate([pos.reshape(len(pos), -1), vel.reshape(len(vel), -1)], axis=1),
                                dtype=np.float64)
    rows = flat.view(np.dtype((np.void, flat.dtype.itemsize * flat.shape[1]))).ravel()
    _, first, inverse = np.unique(rows, return_index=True, return_inverse=True)
    return first.astype(np.int64), inverse.reshape(-1).astype(np.int64)
