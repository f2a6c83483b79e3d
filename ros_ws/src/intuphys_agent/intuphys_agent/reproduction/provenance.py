"""Where a run came from: the repository root, the machine and library versions, the git commit of
the code (and of core/), and JSON for numpy values. benchmarks/common.py takes its
machine_info, git and jsonable (results.json's "machine" and "git"), here so that the package needs
nothing outside it."""
from __future__ import annotations

import os
import pathlib
import platform
import subprocess


def _root() -> pathlib.Path:
    """The repository: $INTUPHYS_ROOT (scripts/env.sh sets it), else the checkout this source file
    lies in (ros_ws/src/intuphys_agent/...), else the current directory (an installed copy elsewhere)."""
    env = os.environ.get("INTUPHYS_ROOT")
    if env and (pathlib.Path(env) / "ros_ws").is_dir():
        return pathlib.Path(env).resolve()
    for p in pathlib.Path(__file__).resolve().parents:
        if (p / "ros_ws" / "src").is_dir():
            return p
    return pathlib.Path.cwd()


ROOT = _root()
CORE = "ros_ws/src/intuphys_agent/intuphys_agent/core"


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def machine() -> dict:
    from importlib.metadata import version

    import numpy as np
    import torch

    return {"cpu": cpu_model(), "nproc": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "torch": torch.__version__, "pybullet": version("pybullet"),
            "numpy": np.__version__}


def git(*args) -> str:
    """Output of a git command in the repository ('' where git is missing or fails)."""
    try:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=20).stdout.strip()
    except Exception:  # noqa: BLE001
        return ""


def git_info() -> dict:
    dirty = git("status", "--porcelain", "--", CORE)
    return {"commit": git("rev-parse", "--short", "HEAD"), "core_commit": git("log", "-1", "--format=%h", "--", CORE),
            "core_dirty": bool(dirty), "core_status": dirty}


def jsonable(o):
    """json.dumps's default= for numpy scalars and arrays."""
    import numpy as np

    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))
