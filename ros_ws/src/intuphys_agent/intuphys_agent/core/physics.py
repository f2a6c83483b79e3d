"""An analytic free-flight model of the simulator's spheres (numpy, no learning).

Each sphere alone on the floor plane: no sphere-sphere contacts. Used as a reference row by the
transfer benchmark (evaluation.FreeFlight) and, opt-in, as the prior the predictor learns a residual
over (PredictorConfig.prior = 'free_flight'). Its constants are the simulator's defaults
(intuphys_sim.world.WorldConfig and the scene files): time step 1/240 s, 8 steps per frame, gravity
-9.81 m/s^2, lateral friction 0.5 on the spheres and on the plane, no rolling friction, no restitution.
Bullet combines the two bodies' frictions as their product, so the friction between a sphere and the
floor is 0.25 (measured: a 400 N push along x loses 0.0109 m/s per step, 0.25 g dt).
Not modelled: pybullet also slows a rolling sphere, by about 0.006 v^2 m/s per frame at v m/s (measured
here from 0.5 to 4 m/s; its contact with the plane, not a friction coefficient of the scene), which the
predictor's network learns with the rest of the residual.
"""
from __future__ import annotations

import numpy as np

TIME_STEP = 1.0 / 240.0  # s
STEPS_PER_FRAME = 8
GRAVITY = -9.81  # m/s^2
FRICTION = 0.5 * 0.5  # sphere x plane: Bullet's combined friction is the product
CONTACT_MARGIN = 1e-3  # m: a sphere whose centre is within radius + this of the floor touches it


def free_flight(pos, vel, forces, radii, masses, frames: int = 1, friction: float = FRICTION,
                gravity: float = GRAVITY, time_step: float = TIME_STEP, steps_per_frame: int = STEPS_PER_FRAME,
                contact_margin: float = CONTACT_MARGIN, spin: str = "rolling", roll=None,
                return_roll: bool = False):
    """(pos, vel) after `frames` frames; pos, vel, forces [..., N, 3] (m, m/s, N), radii, masses [..., N].

    Per physics step, as pybullet orders it: v += (g + F / m) dt (the push in the first step of the first
    frame only); on the floor (z <= r + contact_margin) a downward vz is cancelled (no bounce) and the
    normal impulse m (-vz) bounds the Coulomb friction, which drives the slip of a solid sphere (v_xy plus
    spin; effective slip mass 2 m / 7) towards rolling; then x += v dt. A rolling sphere keeps its speed
    (no rolling friction). The state has no spin, so `spin` says what the spheres start with: 'rolling'
    (no slip) or 'none' (not spinning: a moving sphere slides, its slip is v_xy). The two agree for
    spheres at rest. `roll` [..., N, 2] m/s, when given, is the spin itself, as the horizontal velocity
    at which each sphere's spin would roll it (`spin` is then ignored); with `return_roll` the result is
    (pos, vel, roll) with the spin the spheres end with, so that a rollout can carry it frame to frame."""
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
    for step in range(int(frames) * int(steps_per_frame)):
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
