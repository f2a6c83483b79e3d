#!/usr/bin/env python3
"""`make test` as a new user runs it, recorded for the README (its make_test block).

    python benchmarks/record_make_test.py [--checkout DIR] [--out docs/make_test]

Runs `make test` in DIR (default: this checkout; a clean `git worktree add` of a commit records that
commit without anyone's unfinished edits) and writes to --out: `output.txt`, what the command printed,
and `machine.json`: the machine, the commit it ran at, when, the wall time and the exit code.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import pathlib
import subprocess
import sys
import time

from common import machine

ROOT = pathlib.Path(__file__).resolve().parents[1]


def fresh_env() -> dict:
    """A new user's shell: a login shell's PATH (the machine's python3 as users get it), no venv, no workspace
    overlay, no ROS variables; make test brings its own up."""
    path = subprocess.run(["bash", "-lc", "echo $PATH"], capture_output=True, text=True, check=True,
                          env={"HOME": os.environ.get("HOME", "/root")}).stdout.strip()
    keep = {k: os.environ[k] for k in ("HOME", "USER", "TMPDIR") if k in os.environ}
    return {"PATH": path, "LANG": "C.UTF-8", **keep}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkout", type=pathlib.Path, default=ROOT)
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "docs" / "make_test")
    args = ap.parse_args(argv)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=args.checkout, capture_output=True,
                            text=True, check=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=args.checkout,
                           capture_output=True, text=True, check=True).stdout.strip()
    started = datetime.datetime.now(datetime.timezone.utc)
    t0 = time.monotonic()
    p = subprocess.run(["make", "test"], cwd=args.checkout, capture_output=True, text=True, env=fresh_env())
    wall = time.monotonic() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "output.txt").write_text(p.stdout + p.stderr)
    (args.out / "machine.json").write_text(json.dumps({
        "machine": machine(), "commit": commit, "clean_checkout": not dirty, "started_utc": started.isoformat(),
        "wall_s": round(wall, 1), "returncode": p.returncode}, indent=1) + "\n")
    print(f"make test at {commit}: exit {p.returncode} after {wall / 60:.1f} min; {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
