"""Checks of every message the graph takes: shapes, object counts against the scene served,
finiteness, ranges and ids. Plain numpy; each check returns None or (reason, detail).

`reason` is one of a fixed vocabulary (it keys the rejection counters, so a fuzzer
cannot grow them); `detail` says what was wrong and what is accepted.

The scene a node serves is fixed by the simulator's latched scene_state (`SceneRef`);
a transition, state or command that does not fit it is refused, never taken as a
new scene.
"""
from __future__ import annotations

import dataclasses

import numpy as np

MODES = ("stationary", "non_stationary")
# Far outside anything the 3 m x 3 m scenes produce, and still catches a 1e300 from a fuzzer.
MAX_ABS_POSITION = 1e4  # [m]
MAX_ABS_VELOCITY = 1e4  # [m/s]
# The paper's scenes have 3 to 8 spheres; a node builds networks and a coverage matrix of
# N (N-1) |A| entries for a scene, so a rogue scene of 10^4 objects must not get that far.
MAX_OBJECTS = 64

Problem = tuple[str, str] | None


@dataclasses.dataclass(frozen=True)
class SceneRef:
    """What identifies a scene: its name and its spheres (initial positions, radii, masses)."""

    name: str
    initial_position: np.ndarray  # [N, 3] m
    radius: np.ndarray  # [N] m
    mass: np.ndarray  # [N] kg

    @property
    def num_objects(self) -> int:
        return len(self.radius)

    @classmethod
    def of(cls, name: str, objects: dict) -> "SceneRef":
        return cls(name, objects["initial_position"], objects["radius"], objects["mass"])

    def same(self, other: "SceneRef | None") -> bool:
        return (other is not None and self.name == other.name and self.num_objects == other.num_objects
                and np.allclose(self.initial_position, other.initial_position, atol=1e-6)
                and np.allclose(self.radius, other.radius) and np.allclose(self.mass, other.mass))


def check_objects(objects: dict, ids, ref: SceneRef | None = None, what: str = "objects") -> Problem:
    """An ObjectState[] as arrays (intuphys_sim.plumbing.conversions.arrays) and its ids."""
    n = len(objects["radius"])
    if ref is not None and n != ref.num_objects:
        return "object count", f"{what}: {n} objects, the scene {ref.name!r} has {ref.num_objects}"
    if not 2 <= n <= MAX_OBJECTS:
        return "object count", f"{what}: {n} objects; a scene has 2 to {MAX_OBJECTS}"
    if list(ids) != list(range(n)):
        return "object ids", f"{what}: ids {list(ids)[:10]} are not 0..{n - 1} in order"
    for key in ("position", "velocity", "initial_position", "radius", "mass"):
        if not np.all(np.isfinite(objects[key])):
            return "non-finite value", f"{what}: {key} is not finite"
    if np.any(np.abs(objects["position"]) > MAX_ABS_POSITION) or np.any(np.abs(objects["initial_position"])
                                                                       > MAX_ABS_POSITION):
        return "out of range", f"{what}: a position beyond {MAX_ABS_POSITION:g} m"
    if np.any(np.abs(objects["velocity"]) > MAX_ABS_VELOCITY):
        return "out of range", f"{what}: a velocity beyond {MAX_ABS_VELOCITY:g} m/s"
    if np.any(objects["radius"] <= 0) or np.any(objects["mass"] <= 0):
        return "out of range", f"{what}: radii and masses must be > 0"
    if ref is not None and not SceneRef.of(ref.name, objects).same(ref):
        return "other scene", f"{what}: spheres differ from the scene {ref.name!r} (initial positions, radii, masses)"
    return None


def check_scene_state(scene: str, mode: str, max_force: float, objects: dict, ids) -> Problem:
    """A scene_state on its own (it defines the scene, so there is no reference to hold it to)."""
    if not scene:
        return "bad field", "scene name is empty"
    if mode not in MODES:
        return "bad field", f"mode {mode!r} is not one of {MODES}"
    if not (np.isfinite(max_force) and max_force > 0):
        return "bad field", f"max_force {max_force!r} must be finite and > 0 [N]"
    return check_objects(objects, ids, what="scene_state")


def ids(objects) -> list[int]:
    """The ids of an ObjectState[] (or of a cdr.ObjectStates, without building its messages)."""
    fast = getattr(objects, "ids", None)
    return list(fast) if fast is not None else [o.id for o in objects]


def read_scene_state(msg, arrays) -> tuple[Problem, SceneRef | None, dict]:
    """(problem, scene, arrays of its objects) of a scene_state message (any object with its fields)."""
    objects = arrays(msg.objects)
    problem = check_scene_state(msg.scene, msg.mode, msg.max_force, objects, ids(msg.objects))
    return problem, (None if problem else SceneRef.of(msg.scene, objects)), objects


def check_choice(focus: int, relation: int, num_objects: int) -> Problem:
    if not 0 <= focus < num_objects:
        return "bad focus", f"focus {focus} is not an object index 0..{num_objects - 1}"
    if not 0 <= relation < num_objects or relation == focus:
        return "bad relation", (f"relation {relation} must be an object index 0..{num_objects - 1} "
                                f"other than focus {focus}")
    return None


def check_force(force: np.ndarray, max_force: float) -> Problem:
    if not np.all(np.isfinite(force)):
        return "non-finite value", f"force {force.tolist()} is not finite"
    if np.any(np.abs(force) > max_force):
        return "out of range", f"force {force.tolist()} N exceeds max_force {max_force} N per component"
    return None


class TransitionGate:
    """Which transitions a node takes: those of the scene the simulator's scene_state names, and
    of the interaction it runs, each once. Shared by the predictor and the motivator.

    `on_state` takes each (already checked) scene_state and returns True when the
    interaction ids start again (another scene, or a restarted simulator). `offer` takes a
    transition (any object with the message's fields) and `release` is called after each
    state; both return the verdicts now due: (message, problem or None, before, after
    arrays). A transition ahead of the latest state this node has seen is held, not refused:
    its scene_state can still be queued behind others (a flood of bad states delayed the real
    one by seconds, and its transition came first). At most HOLD are held; past that the one
    farthest ahead is refused, so a flood of far-future ids cannot push a real one out."""

    HOLD = 16

    def __init__(self):
        self.scene: SceneRef | None = None
        self.state_id: int | None = None
        self.max_force = 0.0
        self.last_id: int | None = None  # interaction id of the last transition taken
        self.held: dict[int, list] = {}  # interaction id -> transitions waiting for their state

    def on_state(self, scene: SceneRef, interaction_id: int, max_force: float) -> bool:
        restarted = not scene.same(self.scene) or (self.state_id is not None and interaction_id < self.state_id)
        if restarted:
            self.last_id = None
        self.scene, self.state_id, self.max_force = scene, interaction_id, max_force
        return restarted

    def _malformed(self, msg, arrays):
        """What is wrong with a transition whatever the timing, and its arrays."""
        c = msg.command
        if c.interaction_id != msg.interaction_id:
            return ("bad field", f"command.interaction_id {c.interaction_id} != interaction_id "
                                 f"{msg.interaction_id}"), None, None
        b, a = arrays(msg.before), arrays(msg.after)
        force = np.array((c.force.x, c.force.y, c.force.z), dtype=np.float64)
        return (check_objects(b, ids(msg.before), self.scene, "before")
                or check_objects(a, ids(msg.after), self.scene, "after")
                or check_choice(c.focus, c.relation, self.scene.num_objects)
                or check_force(force, self.max_force)), b, a

    def _take(self, msg, arrays) -> tuple:
        problem, b, a = self._malformed(msg, arrays)
        k = msg.interaction_id
        if problem is None and self.last_id is not None and k <= self.last_id:
            problem = "stale interaction_id", f"interaction {k} is not after the last one taken, {self.last_id}"
        # Transition k comes between scene_state k and k+1, in either order with the latter.
        if problem is None and k < self.state_id - 1:
            problem = "not running", f"interaction {k} is older than the one the simulator runs ({self.state_id})"
        if problem is None:
            self.last_id = k
        return (msg, problem, b, a) if problem is None else (msg, problem, None, None)

    def _hold(self, msg) -> list:
        self.held.setdefault(msg.interaction_id, []).append(msg)
        if sum(map(len, self.held.values())) <= self.HOLD:
            return []
        far = max(self.held)
        out = self.held[far].pop()
        if not self.held[far]:
            del self.held[far]
        return [(out, ("not running", f"interaction {out.interaction_id} is ahead of every state of the simulator "
                                      f"(it expects {self.state_id})"), None, None)]

    def offer(self, msg, arrays) -> list:
        if self.scene is None:
            return self._hold(msg)
        if msg.interaction_id > self.state_id:
            problem, _, _ = self._malformed(msg, arrays)
            return [(msg, problem, None, None)] if problem else self._hold(msg)
        return [self._take(msg, arrays)]

    def release(self, arrays) -> list:
        if self.scene is None:
            return []
        ready = sorted(k for k in self.held if k <= self.state_id)
        return [self._take(m, arrays) for k in ready for m in self.held.pop(k)]

    @property
    def holding(self) -> int:
        return sum(map(len, self.held.values()))


def check_interaction_id(got: int, expected: int) -> Problem:
    if got < expected:
        return "stale interaction_id", f"interaction_id {got} is older than the expected {expected}"
    if got > expected:
        return "future interaction_id", f"interaction_id {got} is ahead of the expected {expected}"
    return None


def check_nonnegative(**values) -> Problem:
    """Finite and >= 0 (and not -0.0: no loss or error, a sum of norms, is ever negative zero)."""
    for name, v in values.items():
        if not np.isfinite(v):
            return "non-finite value", f"{name} {v!r} is not finite"
        if np.signbit(v):
            return "out of range", f"{name} {v!r} is negative; accepted: finite and >= 0"
    return None


def check_unit(**values) -> Problem:
    """In [0, 1] (the normalized reward, paper Eq. normR)."""
    for name, v in values.items():
        if not (np.isfinite(v) and 0.0 <= v <= 1.0) or np.signbit(v):
            return "out of range", f"{name} {v!r} is not in [0, 1]"
    return None
