#!/usr/bin/env python3
"""Reproduce every table and figure of Choi & Yoon (2019) in one command: `make reproduce`.

A thin entry point: the pipeline is the package intuphys_agent.reproduction (ros_ws/src/intuphys_agent/
intuphys_agent/reproduction/: study, jobs, executor, aggregation, figures, report, cli), imported from
this checkout's source, so it runs before and without a colcon build. `--help` lists the options;
`python -m intuphys_agent.reproduction` is the same command from the installed workspace.
"""
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
for _pkg in ("intuphys_sim", "intuphys_agent"):
    sys.path.insert(0, str(ROOT / "ros_ws" / "src" / _pkg))

from intuphys_agent.reproduction.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
