"""Scene files: YAML descriptions of the spheres of an experiment.

A scene is a YAML file named `<scene>.yaml` in a scene directory (by default the
package's installed `share/intuphys_sim/scenes/`, or `scenes/` beside this
package in a source checkout). A user adds a scene by adding a file:

    description: free text
    objects:
      - {name: red_large, mass: 1.0, radius: 0.075, color: red, position: [0.0, 0.0]}
      - ...
    # optional surface properties (pybullet's defaults otherwise)
    lateral_friction: 0.5
    rolling_friction: 0.0
    restitution: 0.0

`position` is the xy centre on the floor [m]; each sphere starts resting on the
floor (z = radius). Colours name the paper's mass code (red 1 kg, green 0.75 kg,
blue 0.5 kg, white 0.25 kg) or are an RGBA list.
"""
from __future__ import annotations

import dataclasses
import math
import os
import pathlib
from typing import Sequence

import yaml

DEFAULT_SCENE = "three_objects"
"""The scene of every entry point's default run (the simulator's `scene`, AgentConfig.scene, experiment
--scene, the launch files' `scene`): one definition, the others read it or a test compares them."""

#: The paper's colour code for masses (Choi & Yoon, Sec. "Experiment Setup").
COLORS = {
    "red": (1.0, 0.0, 0.0, 1.0),
    "green": (0.0, 0.8, 0.0, 1.0),
    "blue": (0.0, 0.2, 1.0, 1.0),
    "white": (1.0, 1.0, 1.0, 1.0),
}


class SceneError(ValueError):
    """A scene name or scene file that cannot be used; the message says why."""


@dataclasses.dataclass(frozen=True)
class SphereSpec:
    """One sphere of a scene."""

    name: str
    """Human-readable name, unique in the scene."""
    mass: float
    """Mass [kg], > 0."""
    radius: float
    """Radius [m], > 0."""
    color: tuple[float, float, float, float]
    """RGBA colour in [0, 1], for markers and the GUI."""
    position: tuple[float, float]
    """Initial xy centre on the floor [m]."""


@dataclasses.dataclass(frozen=True)
class Scene:
    """A named set of spheres and the surface properties they share."""

    name: str
    objects: tuple[SphereSpec, ...]
    description: str = ""
    lateral_friction: float = 0.5
    rolling_friction: float = 0.0
    restitution: float = 0.0

    @property
    def num_objects(self) -> int:
        return len(self.objects)


def default_scene_dirs() -> list[pathlib.Path]:
    """Where scenes are looked up: $INTUPHYS_SCENE_PATH, then the installed share dir, then the source dir."""
    dirs: list[pathlib.Path] = []
    for entry in os.environ.get("INTUPHYS_SCENE_PATH", "").split(os.pathsep):
        if entry:
            dirs.append(pathlib.Path(entry))
    try:  # installed package (ament index); absent in a bare source checkout
        from ament_index_python.packages import get_package_share_directory

        dirs.append(pathlib.Path(get_package_share_directory("intuphys_sim")) / "scenes")
    except Exception:  # noqa: BLE001 - any failure just means "not installed"
        pass
    dirs.append(pathlib.Path(__file__).resolve().parent.parent / "scenes")
    return [d for d in dirs if d.is_dir()]


def available_scenes(scene_dirs: Sequence[pathlib.Path] | None = None) -> list[str]:
    """Names of every scene file found, sorted."""
    dirs = default_scene_dirs() if scene_dirs is None else list(scene_dirs)
    return sorted({p.stem for d in dirs for p in pathlib.Path(d).glob("*.yaml")})


def load_scene(name_or_path: str, scene_dirs: Sequence[pathlib.Path] | None = None) -> Scene:
    """Load a scene by name (looked up in the scene dirs) or by path to a YAML file."""
    path = pathlib.Path(name_or_path)
    if path.suffix in (".yaml", ".yml") and path.is_file():
        return parse_scene(path.stem, yaml.safe_load(path.read_text()), source=str(path))
    dirs = default_scene_dirs() if scene_dirs is None else list(scene_dirs)
    for d in dirs:
        candidate = pathlib.Path(d) / f"{name_or_path}.yaml"
        if candidate.is_file():
            return parse_scene(name_or_path, yaml.safe_load(candidate.read_text()), source=str(candidate))
    known = ", ".join(available_scenes(dirs)) or "(none)"
    raise SceneError(f"unknown scene {name_or_path!r}; known scenes: {known} (or give a path to a .yaml file)")


def _number(value, what: str, source: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SceneError(f"{source}: {what} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise SceneError(f"{source}: {what} must be > 0, got {value!r}")
    return float(value)


def parse_scene(name: str, data, source: str = "<scene>") -> Scene:
    """Validate the parsed YAML of a scene; every problem is reported with its file and field."""
    if not isinstance(data, dict) or not isinstance(data.get("objects"), list) or not data["objects"]:
        raise SceneError(f"{source}: a scene needs a non-empty list 'objects'")
    objects = []
    for k, obj in enumerate(data["objects"]):
        where = f"{source}: objects[{k}]"
        if not isinstance(obj, dict):
            raise SceneError(f"{where} must be a mapping with mass, radius, color, position")
        color = obj.get("color", "white")
        if isinstance(color, str):
            if color not in COLORS:
                raise SceneError(f"{where}.color {color!r} unknown; use one of {sorted(COLORS)} or [r, g, b, a]")
            rgba = COLORS[color]
        elif isinstance(color, list) and len(color) == 4:
            rgba = tuple(_number(c, "color component", where) for c in color)
        else:
            raise SceneError(f"{where}.color must be a name or [r, g, b, a], got {color!r}")
        pos = obj.get("position")
        if not isinstance(pos, list) or len(pos) != 2:
            raise SceneError(f"{where}.position must be [x, y] in metres, got {pos!r}")
        objects.append(
            SphereSpec(
                name=str(obj.get("name", f"object_{k}")),
                mass=_number(obj.get("mass"), "mass [kg]", where, positive=True),
                radius=_number(obj.get("radius"), "radius [m]", where, positive=True),
                color=rgba,
                position=(_number(pos[0], "position x [m]", where), _number(pos[1], "position y [m]", where)),
            )
        )
    for a in range(len(objects)):
        for b in range(a + 1, len(objects)):
            oa, ob = objects[a], objects[b]
            gap = math.dist(oa.position, ob.position) - oa.radius - ob.radius
            if gap < 0:
                raise SceneError(f"{source}: objects {oa.name!r} and {ob.name!r} overlap by {-gap:.4f} m")
    return Scene(
        name=name,
        objects=tuple(objects),
        description=str(data.get("description", "")),
        lateral_friction=_number(data.get("lateral_friction", 0.5), "lateral_friction", source),
        rolling_friction=_number(data.get("rolling_friction", 0.0), "rolling_friction", source),
        restitution=_number(data.get("restitution", 0.0), "restitution", source),
    )
