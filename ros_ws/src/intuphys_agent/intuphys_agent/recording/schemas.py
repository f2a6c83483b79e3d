"""Message definitions and QoS as rosbag2 / MCAP want them: the `ros2msg` schema text with every
dependent definition, the RIHS01 type hash, and the offered QoS profiles of a channel."""
from __future__ import annotations

import json
import os
import pathlib
import re
from typing import Dict, Iterable, List, Sequence

import yaml

SEPARATOR = "=" * 80


PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}


# RMW_DURATION_INFINITE as rosbag2 Jazzy writes it ({sec, nsec} of 2**63 - 1 ns).
INFINITE_NS = 2**63 - 1


class DefinitionNotFound(LookupError):
    """No .msg file for a type in the ament prefixes searched."""


# ----------------------------------------------------------------- definitions
def _prefixes(extra: Sequence[os.PathLike | str] = ()) -> List[pathlib.Path]:
    env = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [pathlib.Path(p) for p in [*env, *extra]]


def _split_type(type_name: str, context: str = "") -> tuple[str, str, str]:
    """'pkg/msg/Name', 'pkg/Name' or 'Name' (in package `context`) -> (pkg, 'msg', Name)."""
    parts = type_name.split("/")
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 1 and type_name == "Header":
        return "std_msgs", "msg", "Header"
    if len(parts) == 1 and context:
        return context, "msg", type_name
    raise DefinitionNotFound(f"type name {type_name!r} is not pkg/msg/Name")


def _dependencies(text: str, package: str) -> List[str]:
    """Non-primitive field types of a .msg text, as 'pkg/Name', sorted, each once."""
    deps = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        base = re.sub(r"\[[^\]]*\]$", "", field_type)       # Foo[], Foo[3], Foo[<=3]
        base = re.sub(r"<=\d+$", "", base)                  # string<=10
        if base in PRIMITIVES:
            continue
        pkg, _, name = _split_type(base, package)
        deps.add(f"{pkg}/{name}")
    return sorted(deps)


def type_hash(type_name: str, prefixes: Sequence[os.PathLike | str] = ()) -> str:
    """The RIHS01 type hash of `type_name` from its share/<pkg>/msg/<Name>.json (rosidl's type
    description), or "" if no such file is found (the hash is optional metadata)."""
    pkg, kind, name = _split_type(type_name)
    for root in _prefixes(prefixes):
        path = root / "share" / pkg / kind / f"{name}.json"
        if path.is_file():
            for entry in json.loads(path.read_text()).get("type_hashes", []):
                if entry.get("type_name") == f"{pkg}/{kind}/{name}":
                    return str(entry.get("hash_string", ""))
    return ""


def message_definition(type_name: str, prefixes: Sequence[os.PathLike | str] = ()) -> str:
    """The ros2msg full definition of `type_name` ("intuphys_msgs/msg/Transition"), as rosbag2
    writes it, from share/<pkg>/msg/<Name>.msg under $AMENT_PREFIX_PATH and then `prefixes`."""
    roots = _prefixes(prefixes)
    cache: Dict[str, str] = {}

    def load(pkg: str, name: str) -> str:
        key = f"{pkg}/{name}"
        if key not in cache:
            for root in roots:
                path = root / "share" / pkg / "msg" / f"{name}.msg"
                if path.is_file():
                    cache[key] = path.read_text()
                    break
            else:
                raise DefinitionNotFound(
                    f"no share/{pkg}/msg/{name}.msg in any of {[str(r) for r in roots]} "
                    f"(needed for {type_name}); source the workspace or pass prefixes")
        return cache[key]

    pkg, _, name = _split_type(type_name)
    seen = set()

    def full_text(pkg: str, name: str, depth: int) -> str:
        if depth > 50:
            raise DefinitionNotFound(f"recursion too deep resolving {type_name}")
        text = load(pkg, name)
        out = text
        for dep in _dependencies(text, pkg):
            if dep in seen or dep == f"{pkg}/{name}":
                continue
            seen.add(dep)
            dpkg, dname = dep.split("/")
            out += f"\n{SEPARATOR}\nMSG: {dep}\n" + full_text(dpkg, dname, depth + 1)
        return out

    seen.add(f"{pkg}/{name}")
    return full_text(pkg, name, 0)


# ------------------------------------------------------------------------- QoS
def _duration(ns: int) -> dict:
    ns = min(int(ns), INFINITE_NS)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_profile(history: str = "keep_last", depth: int = 10, reliability: str = "reliable",
                durability: str = "volatile", deadline_ns: int = INFINITE_NS,
                lifespan_ns: int = INFINITE_NS, liveliness: str = "automatic",
                liveliness_lease_duration_ns: int = INFINITE_NS,
                avoid_ros_namespace_conventions: bool = False) -> dict:
    """One offered QoS profile in rosbag2 Jazzy's (metadata version 9) layout: policies as
    lower-case names ('keep_last', 'reliable', 'transient_local', ...), times as {sec, nsec}."""
    return {"history": history, "depth": int(depth), "reliability": reliability,
            "durability": durability, "deadline": _duration(deadline_ns),
            "lifespan": _duration(lifespan_ns), "liveliness": liveliness,
            "liveliness_lease_duration": _duration(liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions)}


def qos_profiles_yaml(profiles: Iterable[dict]) -> str:
    """The offered_qos_profiles string of a channel: a YAML list of `qos_profile` dicts."""
    profiles = list(profiles)
    return yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False) if profiles else ""
