"""Shared bits of the benchmark scripts: machine description and robust statistics."""
import os
import pathlib
import platform
import statistics
import sys

# One definition of the machine description and the JSON of numpy values, the reproduction's
# (intuphys_agent.reproduction.provenance), so that a benchmark's artefact and a report agree.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "ros_ws" / "src" / "intuphys_agent"))
from intuphys_agent.reproduction.provenance import cpu_model, jsonable  # noqa: E402,F401
from intuphys_agent.reproduction.provenance import machine as machine_info  # noqa: E402,F401


def machine() -> str:
    return (f"{cpu_model()}, {os.cpu_count()} vCPUs, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def summary(values) -> str:
    """Median and spread (min..max) of repeated measurements."""
    v = sorted(values)
    return f"{statistics.median(v):10.1f}  ({v[0]:.1f}..{v[-1]:.1f})"


def git(*args, cwd=None) -> str:
    """Output of a git command in the repository ('' where git is missing or fails)."""
    import subprocess

    try:
        return subprocess.run(["git", *args], cwd=cwd or os.path.dirname(os.path.abspath(__file__)),
                              capture_output=True, text=True, timeout=20).stdout.strip()
    except Exception:  # noqa: BLE001
        return ""


def git_commit() -> str:
    """The short commit of HEAD now ('' without git)."""
    return git("rev-parse", "--short", "HEAD")


# A benchmark runs for minutes to hours while commits may land: its artefact names the code it ran,
# which is the commit when it started (read at import, before any measurement), not when it wrote.
STARTED_AT_COMMIT = git_commit()


def commit_fields() -> dict:
    """The artefact's commit: the one the run started at, and the one at writing only where they differ."""
    now = git_commit()
    return {"commit": STARTED_AT_COMMIT, **({"commit_at_write": now} if now != STARTED_AT_COMMIT else {})}


def write_json(path, benchmark: str, args, data: dict, quiet: bool = False) -> None:
    """The artefact behind a benchmark's README figures: the raw measurements, the machine, the
    date, the commit and the arguments (README figures are generated from it: scripts/readme_figures.py)."""
    import datetime
    import json
    import pathlib

    out = {"benchmark": benchmark, "date": datetime.datetime.now().isoformat(timespec="seconds"),
           "machine": machine(), **commit_fields(), "args": {k: str(v) for k, v in vars(args).items()}, **data}
    p = pathlib.Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")  # a reader (or a kill) never sees half a file
    tmp.write_text(json.dumps(out, indent=1))
    tmp.replace(p)
    if not quiet:
        print(f"wrote {p}")
