"""Shared bits of the benchmark scripts: machine description and robust statistics."""
import os
import platform
import statistics


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo."""
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def machine() -> str:
    return (f"{cpu_model()}, {os.cpu_count()} vCPUs, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def summary(values) -> str:
    """Median and spread (min..max) of repeated measurements."""
    v = sorted(values)
    return f"{statistics.median(v):10.1f}  ({v[0]:.1f}..{v[-1]:.1f})"


def machine_info() -> dict:
    """The machine and library versions as a dict (the reports' and the JSON artefacts' "machine")."""
    from importlib.metadata import version

    import numpy as np
    import torch

    return {"cpu": cpu_model(), "nproc": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "torch": torch.__version__, "pybullet": version("pybullet"),
            "numpy": np.__version__}


def git(*args, cwd=None) -> str:
    """Output of a git command in the repository ('' where git is missing or fails)."""
    import subprocess

    try:
        return subprocess.run(["git", *args], cwd=cwd or os.path.dirname(os.path.abspath(__file__)),
                              capture_output=True, text=True, timeout=20).stdout.strip()
    except Exception:  # noqa: BLE001
        return ""


def git_commit() -> str:
    import subprocess

    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=10,
                              cwd=os.path.dirname(os.path.abspath(__file__))).stdout.strip()
    except Exception:  # noqa: BLE001
        return ""


def write_json(path, benchmark: str, args, data: dict) -> None:
    """The artefact behind a benchmark's README figures: the raw measurements, the machine, the
    date, the commit and the arguments (README figures are generated from it: scripts/readme_figures.py)."""
    import datetime
    import json
    import pathlib

    out = {"benchmark": benchmark, "date": datetime.datetime.now().isoformat(timespec="seconds"),
           "machine": machine(), "commit": git_commit(), "args": {k: str(v) for k, v in vars(args).items()}, **data}
    p = pathlib.Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(out, indent=1))
    print(f"wrote {p}")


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
