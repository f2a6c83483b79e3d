"""The pybullet world of intuphys: spheres on a plane, pushed one frame at a time.

ROS-free on purpose (no rclpy import): the simulator node, the no-ROS loop, the
offline evaluation sets and the tests all drive this one class.

Physics, as the paper sets it up (Choi & Yoon, Sec. "Experiment Setup"):
pybullet, time step 1/240 s, 30 frames per second, so one frame is 8 physics
steps. A push applies the commanded force to the centre of the focus object
during the first of those 8 steps only (pybullet clears external forces after
every `stepSimulation`), so the impulse is force / 240 [N s]: a 400 N push
gives a resting 0.25 kg sphere 6.67 m/s less floor friction.

Determinism: the scene is built once, left to settle on the floor, and saved
with `saveState`; every reset is a `restoreState` of that snapshot. Restoring
the snapshot (rather than resetting poses and velocities by hand) also restores
the contact cache, which is what makes rollouts bit-identical (measured in
shared/perf-facts.md). The same scene and the same commands therefore give the
same transitions, in this process or any other.

`reset_jitter` (off by default) moves the spheres at each reset to a layout drawn from
(reset_seed, episode): the episodes differ, and the same seed still gives the same transitions.
The first episode is the scene file's layout.
"""
from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
import pybullet

from .scenes import Scene

STATIONARY = "stationary"
NON_STATIONARY = "non_stationary"
MODES = (STATIONARY, NON_STATIONARY)
MAX_RESET_JITTER = 0.5  # [m]; well inside the 3 m bounds, so a reset layout never starts out of them
RESET_MIN_GAP = 0.005  # [m] surface to surface between any two spheres of a reset layout (as evaluation's jitter sets)
RESET_TRIES = 1000  # layouts drawn before a reset gives up on the gap (then the jitter is too large for the scene)
RESET_MIN_SHARE = 0.05  # of draws that must keep the gaps: then a reset fails with probability below 0.95 ** 1000


class CommandError(ValueError):
    """A push the world refuses; the message says what was wrong and what is accepted."""


@dataclasses.dataclass
class WorldConfig:
    """Physics settings of a world (defaults are the paper's)."""

    mode: str = STATIONARY
    """'stationary': every interaction is followed by a reset (the multi-armed bandit);
    'non_stationary': reset only when an object leaves the bounds."""
    time_step: float = 1.0 / 240.0
    """Physics step [s] (paper: 1/240 s)."""
    steps_per_frame: int = 8
    """Physics steps per frame: 8 x 1/240 s = 1/30 s, the paper's 30 fps."""
    gravity: float = -9.81
    """Gravity along z [m/s^2]."""
    bounds: float = 3.0
    """Side of the square, centred on the scene's initial centroid, that objects must stay in [m]
    (paper: 3 m x 3 m, non-stationary problem)."""
    max_force: float = 400.0
    """Largest accepted magnitude of each force component [N] (paper: 400 N)."""
    settle_steps: int = 240
    """Physics steps the spheres rest on the floor before the initial snapshot (contacts settle)."""
    gui: bool = False
    """Open pybullet's GUI window instead of DIRECT mode (needs a display)."""
    reset_jitter: float = 0.0
    """At every reset, move each sphere by uniform(-reset_jitter, reset_jitter) in x and y [m] from the
    scene file's resting layout (0: the paper's fixed layout, every episode the same)."""
    reset_seed: int = 0
    """Seed of the reset layouts: episode k's layout is drawn from (reset_seed, k) alone, so it does not
    depend on the pushes before it."""

    def validate(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        for name in ("time_step", "bounds", "max_force"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.steps_per_frame, int) and self.steps_per_frame >= 1):
            raise ValueError(f"steps_per_frame must be an integer >= 1, got {self.steps_per_frame!r}")
        if not (isinstance(self.settle_steps, int) and self.settle_steps >= 0):
            raise ValueError(f"settle_steps must be an integer >= 0, got {self.settle_steps!r}")
        if not math.isfinite(self.gravity):
            raise ValueError(f"gravity must be finite, got {self.gravity!r}")
        if not (isinstance(self.reset_jitter, (int, float)) and math.isfinite(self.reset_jitter)
                and 0.0 <= self.reset_jitter <= MAX_RESET_JITTER):
            raise ValueError(f"reset_jitter must be a number in [0, {MAX_RESET_JITTER}] m, got {self.reset_jitter!r}")
        if isinstance(self.reset_seed, bool) or not (isinstance(self.reset_seed, int) and self.reset_seed >= 0):
            raise ValueError(f"reset_seed must be an integer >= 0, got {self.reset_seed!r}")


class StepResult(NamedTuple):
    """What one push did. Arrays are [N, 3] in the world frame, both taken before any reset."""

    before_position: np.ndarray  # [N, 3] m
    before_velocity: np.ndarray  # [N, 3] m/s
    after_position: np.ndarray  # [N, 3] m
    after_velocity: np.ndarray  # [N, 3] m/s
    reset: bool  # the world was reset after `after`
    episode: int  # episode the push happened in
    sim_time: float  # simulation time of `after` [s]


def _count(name: str, value) -> int:
    """value as an int if it is an integer >= 0 (a bool is not), else ValueError naming it."""
    if isinstance(value, bool) or not (isinstance(value, (int, np.integer)) and value >= 0):
        raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)


class World:
    """A scene of spheres in pybullet, stepped one push (one frame) at a time."""

    def __init__(self, scene: Scene, config: WorldConfig | None = None):
        self.scene = scene
        self.config = config or WorldConfig()
        self.config.validate()
        self.num_objects = scene.num_objects
        self.radii = np.array([o.radius for o in scene.objects], dtype=np.float64)  # [N] m
        self.masses = np.array([o.mass for o in scene.objects], dtype=np.float64)  # [N] kg
        self.colors = np.array([o.color for o in scene.objects], dtype=np.float64)  # [N, 4]
        self._client = pybullet.connect(pybullet.GUI if self.config.gui else pybullet.DIRECT)
        if self._client < 0:
            raise RuntimeError("pybullet.connect failed (GUI mode needs a display)")
        self._build()
        if self.config.reset_jitter > 0.0:
            self._check_room()
        self.episode = 0
        self.frame = 0  # frames stepped since construction (sim time = frame / fps)
        self.interactions = 0

    # -- construction -------------------------------------------------------------
    def _build(self) -> None:
        cid = self._client
        cfg = self.config
        pybullet.resetSimulation(physicsClientId=cid)
        pybullet.setGravity(0.0, 0.0, cfg.gravity, physicsClientId=cid)
        pybullet.setTimeStep(cfg.time_step, physicsClientId=cid)
        # One stepSimulation = one physics step; no substeps, so a force acts for one step.
        pybullet.setPhysicsEngineParameter(numSubSteps=0, deterministicOverlappingPairs=1, physicsClientId=cid)
        plane_shape = pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=cid)
        self._plane = pybullet.createMultiBody(0.0, plane_shape, physicsClientId=cid)
        self._bodies = []
        for obj in self.scene.objects:
            col = pybullet.createCollisionShape(pybullet.GEOM_SPHERE, radius=obj.radius, physicsClientId=cid)
            vis = pybullet.createVisualShape(
                pybullet.GEOM_SPHERE, radius=obj.radius, rgbaColor=list(obj.color), physicsClientId=cid
            )
            body = pybullet.createMultiBody(
                baseMass=obj.mass,
                baseCollisionShapeIndex=col,
                baseVisualShapeIndex=vis,
                basePosition=[obj.position[0], obj.position[1], obj.radius],
                physicsClientId=cid,
            )
            self._bodies.append(body)
        for body in [self._plane, *self._bodies]:
            pybullet.changeDynamics(
                body,
                -1,
                lateralFriction=self.scene.lateral_friction,
                rollingFriction=self.scene.rolling_friction,
                restitution=self.scene.restitution,
                physicsClientId=cid,
            )
        # Let contacts settle, then start from rest: the snapshot is a true resting state.
        for _ in range(cfg.settle_steps):
            pybullet.stepSimulation(physicsClientId=cid)
        for body in self._bodies:
            pybullet.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=cid)
        self._snapshot = pybullet.saveState(physicsClientId=cid)
        self.initial_position, _ = self.state()  # [N, 3] m
        self.centre = self.initial_position[:, :2].mean(axis=0)  # [2] m, centre of the bounds

    # -- reading ------------------------------------------------------------------
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions [N, 3] m and linear velocities [N, 3] m/s of every sphere, world frame."""
        cid = self._client
        pos = np.empty((self.num_objects, 3), dtype=np.float64)
        vel = np.empty((self.num_objects, 3), dtype=np.float64)
        for k, body in enumerate(self._bodies):
            pos[k] = pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)[0]
            vel[k] = pybullet.getBaseVelocity(body, physicsClientId=cid)[0]
        return pos, vel

    @property
    def sim_time(self) -> float:
        """Simulation time [s]: frames stepped x frame duration."""
        return self.frame * self.config.steps_per_frame * self.config.time_step

    def out_of_bounds(self, position: np.ndarray) -> bool:
        """True if any sphere centre left the bounds square (the non-stationary reset rule)."""
        half = 0.5 * self.config.bounds
        return bool(np.any(np.abs(position[:, :2] - self.centre) > half))

    # -- acting -------------------------------------------------------------------
    def check_command(self, focus, force) -> np.ndarray:
        """Validate a push; return the force as a float array [3] N or raise CommandError."""
        if isinstance(focus, bool) or not isinstance(focus, (int, np.integer)) or not 0 <= focus < self.num_objects:
            raise CommandError(f"focus index {focus!r} is not an object of this scene "
                               f"(valid: 0..{self.num_objects - 1})")
        f = np.asarray(force, dtype=np.float64)
        if f.shape != (3,):
            raise CommandError(f"force must have 3 components [N], got shape {f.shape}")
        if not np.all(np.isfinite(f)):
            raise CommandError(f"force must be finite, got {f.tolist()}")
        if np.any(np.abs(f) > self.config.max_force):
            raise CommandError(
                f"force {f.tolist()} N has a component beyond max_force {self.config.max_force} N "
                f"(each component must lie in [-{self.config.max_force}, {self.config.max_force}])"
            )
        return f

    def push(self, focus: int, force) -> StepResult:
        """Apply `force` [N] to sphere `focus` for the first physics step of one frame, step the frame.

        Resets afterwards if the mode says so (always in stationary mode, when an
        object left the bounds in non-stationary mode). Raises CommandError, and
        changes nothing, if the command is invalid.
        """
        f = self.check_command(focus, force)
        cid = self._client
        before_pos, before_vel = self.state()
        body = self._bodies[int(focus)]
        pybullet.applyExternalForce(body, -1, f.tolist(), before_pos[int(focus)].tolist(), pybullet.WORLD_FRAME,
                                    physicsClientId=cid)
        for _ in range(self.config.steps_per_frame):
            pybullet.stepSimulation(physicsClientId=cid)
        after_pos, after_vel = self.state()
        self.frame += 1
        self.interactions += 1
        episode = self.episode
        sim_time = self.sim_time
        reset = self.config.mode == STATIONARY or self.out_of_bounds(after_pos)
        if reset:
            self.reset()
        return StepResult(before_pos, before_vel, after_pos, after_vel, reset, episode, sim_time)

    def step_free(self, frames: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Step `frames` frames with no push (rollouts); returns the state after them."""
        for _ in range(frames * self.config.steps_per_frame):
            pybullet.stepSimulation(physicsClientId=self._client)
        self.frame += frames
        return self.state()

    def reset(self) -> None:
        """Put every sphere back to its initial resting state (a restore of the snapshot), moved by
        `reset_jitter` in x and y if it is set (issue 10's "richer experience": a layout per episode)."""
        pybullet.restoreState(self._snapshot, physicsClientId=self._client)
        self.episode += 1
        if self.config.reset_jitter > 0.0:
            self._place(self.reset_layout(self.episode))

    def begin_episode(self, episode: int) -> None:
        """Rest at the start of `episode` and count on from it: what a restarted simulator does, so that it
        does not begin its run's episode numbers again (with reset_jitter, episode k is a layout, and a
        restart from 0 would replay the run's first ones). Episode 0 is the scene's layout, as always."""
        episode = _count("episode", episode)
        pybullet.restoreState(self._snapshot, physicsClientId=self._client)
        self.episode = episode
        if self.config.reset_jitter > 0.0 and self.episode > 0:
            self._place(self.reset_layout(self.episode))

    def continue_time(self, frame: int) -> None:
        """Count simulation time on from `frame` (sim_time = frame x frame duration): what a restarted simulator
        does, so that its stamps and /clock go on from its predecessor's instead of beginning again at 0."""
        self.frame = _count("frame", frame)

    def reset_layout(self, episode: int) -> np.ndarray:
        """[N, 3] m: the resting positions of `episode`'s layout (drawn from (reset_seed, episode) only),
        no two spheres closer than RESET_MIN_GAP surface to surface. Raises ValueError if none is found."""
        rng = np.random.default_rng((self.config.reset_seed, episode))
        j = self.config.reset_jitter
        for _ in range(RESET_TRIES):
            new = self.initial_position.copy()  # [N, 3] m; z stays the resting height
            new[:, :2] += rng.uniform(-j, j, size=(self.num_objects, 2))
            if self._gaps_kept(new[None, :, :2])[0]:
                return new
        raise ValueError(f"reset_jitter {j} m: no layout of scene {self.scene.name!r} with every gap >= "
                         f"{RESET_MIN_GAP} m in {RESET_TRIES} draws; use a smaller jitter")

    def _gaps_kept(self, xy: np.ndarray) -> np.ndarray:
        """[L] bool: for layouts xy [L, N, 2] m, whether every gap is at least RESET_MIN_GAP."""
        d = np.linalg.norm(xy[:, :, None] - xy[:, None], axis=-1) - self.radii[:, None] - self.radii[None]  # [L, N, N]
        return np.all(d[:, *np.triu_indices(self.num_objects, 1)] >= RESET_MIN_GAP, axis=1)  # one sphere: no pair, True

    def _check_room(self) -> None:
        """Refuse, when the world is built, a jitter that keeps the gaps in fewer than RESET_MIN_SHARE of its
        draws: a reset of a long run could then find no layout and stop the simulator mid-run."""
        j = self.config.reset_jitter
        draws = np.random.default_rng(0).uniform(-j, j, size=(RESET_TRIES, self.num_objects, 2))  # [L, N, 2] m
        share = float(self._gaps_kept(self.initial_position[None, :, :2] + draws).mean())
        if share < RESET_MIN_SHARE:
            raise ValueError(f"reset_jitter {j} m: only {100 * share:.1f} % of the layouts of scene "
                             f"{self.scene.name!r} keep every gap >= {RESET_MIN_GAP} m "
                             f"(at least {100 * RESET_MIN_SHARE:g} % needed); use a smaller jitter")

    def _place(self, position: np.ndarray) -> None:
        for body, p in zip(self._bodies, position):
            pybullet.resetBasePositionAndOrientation(body, p.tolist(), [0.0, 0.0, 0.0, 1.0],
                                                     physicsClientId=self._client)
            pybullet.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=self._client)

    def close(self) -> None:
        if self._client is not None and self._client >= 0:
            try:
                pybullet.disconnect(physicsClientId=self._client)
            except pybullet.error:
                pass
            self._client = -1

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # best effort; explicit close() is preferred
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass
