"""Conversions between intuphys messages and numpy arrays.

No rclpy here (only message classes), so the agent's nodes and the offline
tools (MCAP readers decode into these same classes) share one definition of how
an ObjectState[] maps to arrays.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from geometry_msgs.msg import Point, Vector3

from intuphys_msgs.msg import ObjectState


def object_states(position, velocity, initial_position, radii, masses) -> list:
    """ObjectState[] from arrays: position, velocity, initial_position [N, 3], radii, masses [N]."""
    out = []
    for k in range(len(radii)):
        p, v, p0 = position[k], velocity[k], initial_position[k]
        out.append(
            ObjectState(
                id=k,
                position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                velocity=Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2])),
                initial_position=Point(x=float(p0[0]), y=float(p0[1]), z=float(p0[2])),
                radius=float(radii[k]),
                mass=float(masses[k]),
            )
        )
    return out


def arrays(objects: Sequence) -> dict[str, np.ndarray]:
    """Arrays from ObjectState[] (any object with the same fields, e.g. decoded from MCAP).

    Returns position, velocity, initial_position [N, 3] and radius, mass [N].
    """
    fast = getattr(objects, "as_arrays", None)  # cdr.ObjectStates, taken raw: already one block
    if fast is not None:
        return fast()
    n = len(objects)
    pos = np.empty((n, 3))
    vel = np.empty((n, 3))
    init = np.empty((n, 3))
    radius = np.empty(n)
    mass = np.empty(n)
    for k, o in enumerate(objects):
        pos[k] = (o.position.x, o.position.y, o.position.z)
        vel[k] = (o.velocity.x, o.velocity.y, o.velocity.z)
        init[k] = (o.initial_position.x, o.initial_position.y, o.initial_position.z)
        radius[k] = o.radius
        mass[k] = o.mass
    return {"position": pos, "velocity": vel, "initial_position": init, "radius": radius, "mass": mass}


def vector3(values) -> Vector3:
    return Vector3(x=float(values[0]), y=float(values[1]), z=float(values[2]))


def vector_array(v) -> np.ndarray:
    return np.array((v.x, v.y, v.z), dtype=np.float64)
