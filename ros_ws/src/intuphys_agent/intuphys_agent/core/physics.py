"""An analytic free-flight model of the simulator's spheres (numpy, no learning).

Each sphere alone on the floor plane: no sphere-sphere contacts. Used as a reference row by the
transfer benchmark (evaluation.FreeFlight) and, opt-in, as the prior the predictor learns a residual
over (PredictorConfig.prior = 'free_flight'). Its constants are the simulator's defaults
(intuphys_sim.world.WorldConfig and the scene files): time step 1/240 s, 8 steps per frame, gravity
-9.81 m/s^2, lateral friction 0.5 on the spheres and on the plane, no rolling friction, no restitution.
Bullet combines the two bodies' frictions as their product, so the friction between a sphere and the
floor is 0.25 (measured: a 400 N push along x loses 0.0109 m/s per step, 0.25 g dt).
pybullet also damps every body's velocity: each step its Featherstone base gets the force
-m v (k1 + k2 |v|) and the torque -I w (k1 + k2 |w|), with k1 = k2 = 0.04, pybullet's default for a body
created by createMultiBody, which the simulator does not change (Bullet's btMultiBody.cpp). On a rolling
sphere that is about 0.006 v^2 m/s per frame at v m/s, more for a smaller sphere (the spin's |w| = v / r).
`damping` models it (pass DAMPING): then a lone sphere's 45 frames of rolling, sliding or being pushed
along the floor repeat pybullet's to about 1e-8 m. The default (0) leaves it out, as the free-flight prior
and the reference row always have, for the network to learn with the rest of the residual.
"""
from __future__ import annotations

import numpy as np

TIME_STEP = 1.0 / 240.0  # s
STEPS_PER_FRAME = 8
GRAVITY = -9.81  # m/s^2
FRICTION = 0.5 * 0.5  # sphere x plane: Bullet's combined friction is the product
DAMPING = 0.04  # pybullet's linear and angular damping of a multibody (k1 = k2), as the simulator leaves it
CONTACT_MARGIN = 1e-3  # m: a sphere whose centre is within radius + this of the floor touches it


def free_flight(pos, vel, forces, radii, masses, frames: int = 1, friction: float = FRICTION,
                gravity: float = GRAVITY, time_step: float = TIME_STEP, steps_per_frame: int = STEPS_PER_FRAME,
                contact_margin: float = CONTACT_MARGIN, spin: str = "rolling", roll=None,
                return_roll: bool = False, damping: float = 0.0):
    """(pos, vel) after `frames` frames; pos, vel, forces [..., N, 3] (m, m/s, N), radii, masses [..., N].

    Per physics step, as pybullet orders it: v += (g + F / m) dt (the push in the first step of the first
    frame only); on the floor (z <= r + contact_margin) a downward vz is cancelled (no bounce) and the
    normal impulse m (-vz) bounds the Coulomb friction, which drives the slip of a solid sphere (v_xy plus
    spin; effective slip mass 2 m / 7) towards rolling; then x += v dt. A rolling sphere keeps its speed
    (no rolling friction). The state has no spin, so `spin` says what the spheres start with: 'rolling'
    (no slip) or 'none' (not spinning: a moving sphere slides, its slip is v_xy). The two agree for
    spheres at rest. `roll` [..., N, 2] m/s, when given, is the spin itself, as the horizontal velocity
    at which each sphere's spin would roll it (`spin` is then ignored); with `return_roll` the result is
    (pos, vel, roll) with the spin the spheres end with, so that a rollout can carry it frame to frame.
    `damping` k (pybullet's DAMPING; 0: none) first slows, per step, v by dt k (1 + |v|) v and the spin
    (as its roll velocity u, |w| = |u| / r) by dt k (1 + |u| / r) u, from the step's starting state."""
    pos = np.array(pos, np.float64)
    vel = np.array(vel, np.float64)
    f = np.broadcast_to(np.asarray(forces, np.float64), pos.shape)
    r = np.asarray(radii, np.float64)
    m = np.asarray(masses, np.float64)[..., None]
    dt = float(time_step)
    if spin not in ("rolling", "none"):
        raise ValueError(f"spin must be 'rolling' or 'none', got {spin!r}")
    if roll is not None:
        slip = vel[..., :2] - np.broadcast_to(np.asarray(roll, np.float64), vel[..., :2].shape)
    else:
        slip = np.zeros_like(vel[..., :2]) if spin == "rolling" else vel[..., :2].copy()  # contact-point velocity
    k = float(damping)
    for step in range(int(frames) * int(steps_per_frame)):
        if k:
            # Bullet's damping forces join gravity in the step's free acceleration (before the contacts)
            roll = vel[..., :2] - slip  # [..., N, 2] m/s
            dvel = -dt * k * (1.0 + np.linalg.norm(vel, axis=-1, keepdims=True)) * vel  # dvel: [..., N, 3]
            droll = -dt * k * (1.0 + np.linalg.norm(roll, axis=-1, keepdims=True) / r[..., None]) * roll  # [..., N, 2]
            vel = vel + dvel
            slip = slip + dvel[..., :2] - droll
        vel[..., 2] += gravity * dt
        if step == 0:
            vel += f / m * dt
            slip = slip + f[..., :2] / m * dt  # the push acts at the centre: v changes, the spin does not
        floor = pos[..., 2] <= r + contact_margin  # [..., N]
        down = floor & (vel[..., 2] < 0)
        jn = np.where(down, -vel[..., 2], 0.0)  # normal impulse / m [m/s]
        vel[..., 2] = np.where(down, 0.0, vel[..., 2])
        s = np.linalg.norm(slip, axis=-1)
        dv = np.minimum(friction * jn, s / 3.5) * floor  # friction's change of v_xy; the slip falls 3.5x as fast
        unit = np.divide(slip, s[..., None], out=np.zeros_like(slip), where=s[..., None] > 0)
        vel[..., :2] -= dv[..., None] * unit
        slip = slip - 3.5 * dv[..., None] * unit
        pos = pos + vel * dt
    if return_roll:
        return pos, vel, vel[..., :2] - slip
    return pos, vel


def rolling_spin(vel, radii) -> np.ndarray:
    """[..., N, 3] rad/s: the angular velocity of spheres rolling without slip at vel [..., N, 3] m/s on the
    floor (their contact point at rest), radii [..., N] m."""
    vel = np.asarray(vel, np.float64)
    r = np.asarray(radii, np.float64)[..., None]
    return np.stack([-vel[..., 1], vel[..., 0], np.zeros(vel.shape[:-1])], -1) / r
