#!/usr/bin/env python3
"""Reproduce every table and figure of Choi & Yoon (2019) in one command: `make reproduce`.

A thin entry point: the pipeline is the package intuphys_agent.reproduction (ros_ws/src/intuphys_agent/
intuphys_agent/reproduction/: study, jobs, executor, aggregation, figures, report, cli), imported from
the installed workspace: run it with `. scripts/env.sh` (make reproduce does). `--help` lists the options;
`python -m intuphys_agent.reproduction` is the same command.
"""
import sys

from intuphys_agent.reproduction.cli import main

if __name__ == "__main__":
    sys.exit(main())
