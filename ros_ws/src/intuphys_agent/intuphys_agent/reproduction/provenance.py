"""Where a run came from: the repository root, the machine and library versions, the git commit of
the code (and of core/), and JSON for numpy values; and a benchmark's artefact, which names all of
that beside its figures (write_json). The benchmarks (benchmarks/common.py) take them from here, so
that the package needs nothing outside it."""
from __future__ import annotations

import functools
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


def machine_line() -> str:
    """The machine in one line, as a benchmark prints it and its artefact's "machine" holds it."""
    return (f"{cpu_model()}, {os.cpu_count()} vCPUs, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def git_commit() -> str:
    """The short commit of HEAD now ('' without git)."""
    return git("rev-parse", "--short", "HEAD")


@functools.lru_cache(maxsize=1)
def started_at_commit() -> str:
    """The commit when this process first asked. A benchmark runs for minutes to hours while commits may
    land: its artefact names the code it ran, so it asks when it starts (benchmarks/common.py, at import),
    before any measurement, not when it writes."""
    return git_commit()


def commit_fields() -> dict:
    """The artefact's commit: the one the run started at, and the one at writing only where they differ."""
    start, now = started_at_commit(), git_commit()
    return {"commit": start, **({"commit_at_write": now} if now != start else {})}


def write_json(path, benchmark: str, args, data: dict, quiet: bool = False) -> None:
    """The artefact behind a benchmark's figures: the raw measurements, the machine, the date, the commit
    and the arguments (the docs' figures are generated from it). Written whole or not at all: a reader, or
    a kill, never sees half a file."""
    import datetime
    import json

    out = {"benchmark": benchmark, "date": datetime.datetime.now().isoformat(timespec="seconds"),
           "machine": machine_line(), **commit_fields(), "args": {k: str(v) for k, v in vars(args).items()}, **data}
    p = pathlib.Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(json.dumps(out, indent=1))
    tmp.replace(p)
    if not quiet:
        print(f"wrote {p}")
